//! eyecatch on the host: the simulated world, and the `eyecatch` command line that
//! estimates, configures and demonstrates the firmware.
//!
//! - [`world`]: the simulated ball, thrower and hand camera (docs/design.md §6),
//! - [`obs_csv`]: observation files, [`config_file`]: TOML config files,
//! - [`calibration`]: camera intrinsics from ROS and OpenCV calibration files,
//!   [`image_io`]: PNG images,
//! - [`estimate`], [`demo`]: the commands; [`cli`]: arguments and exit codes.
#![deny(unsafe_code)]
#![deny(missing_docs)]
#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used, clippy::panic))]

pub mod campaign;
pub mod cli;
pub mod demo;
pub mod detect;
pub mod error;
pub mod files;
pub mod estimate;
pub mod fk;
pub mod free_run;
pub mod output;
pub mod plots;
pub mod replay;
pub mod rig;
pub mod rt_host;
pub mod rt_sim;
pub mod sim_log;
pub mod throw_run;
pub mod timing;
pub mod wcet;
pub mod world;
