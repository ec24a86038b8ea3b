//! eyecatch's simulated world and what runs the firmware in it (docs/design.md §6):
//!
//! - [`world`]: the ball, thrower, arm, hand and hand camera, richer than the firmware's
//!   models, and the judge that reads only their ground truth;
//! - [`rig`]: one throw, the firmware ticking against the world through hal's devices;
//! - [`campaign`]: many throws from one seed, their summary and the fitted prior;
//! - [`sim_log`]: a throw's recording with the world's ground truth beside it;
//! - [`free_run`]: the world on a real clock, for `eyecatch rt-sim`;
//! - [`files`]: the files users hand over (observations, configs, scenarios, robots,
//!   calibrations, images).
#![deny(unsafe_code)]
#![deny(missing_docs)]
#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used, clippy::panic))]

pub mod campaign;
pub mod files;
pub mod free_run;
pub mod rig;
pub mod sim_log;
pub mod world;
