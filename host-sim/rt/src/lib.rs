//! The real-time host `eyecatch-rt`: [`rt_host`] runs the catcher on the cell a robot
//! file names (camera, arm, hand) at the 2 ms tick under SCHED_FIFO, and [`wcet`] is the
//! worst-case timing test of the firmware's tasks on adversarial inputs.
#![deny(unsafe_code)]
#![deny(missing_docs)]
#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used, clippy::panic))]

pub mod rt_host;
pub mod wcet;
