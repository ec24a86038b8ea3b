//! The user CLI `eyecatch`: it estimates throws from observation files, detects balls in
//! images, runs simulated throws and campaigns, replays and plots logs, and runs the
//! firmware on the simulated world in real time.
//!
//! - [`cli`]: the arguments and the dispatch, [`error`]: what a command can fail with and
//!   its exit code, [`output`]: reports on stdout and in files;
//! - the commands: [`estimate`], [`detect`], [`demo`], [`fk`], [`throw_run`],
//!   [`replay`], [`rt_sim`]; [`plots`]: a throw's plots.
#![deny(unsafe_code)]
#![deny(missing_docs)]
#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used, clippy::panic))]

pub mod cli;
pub mod demo;
pub mod detect;
pub mod error;
pub mod estimate;
pub mod fk;
pub mod output;
pub mod plots;
pub mod replay;
pub mod rt_sim;
pub mod throw_run;
