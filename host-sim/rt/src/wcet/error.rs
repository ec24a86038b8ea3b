//! What the timing test can fail with before it times anything.

use std::fmt;
use std::path::PathBuf;

use firmware::config::ConfigError;
use hal::recording::LogError;
use host_sim::rig::RigError;

/// A source of inputs that could not be made: the message names it and the problem.
#[derive(Debug)]
pub enum WcetError {
    /// The firmware refused a log's configuration.
    Firmware(ConfigError),
    /// A log that cannot be read, or is damaged.
    Log {
        /// The log.
        path: PathBuf,
        /// What is wrong.
        error: LogError,
    },
    /// A simulated throw could not run.
    Rig(RigError),
    /// `--only-tick K:T` names a log the run does not have.
    NoSuchLog {
        /// K.
        log: usize,
        /// The logs the run has, times their variants.
        logs: usize,
    },
    /// `--only-tick K:T` names a tick log K does not reach.
    NoSuchTick {
        /// K.
        log: usize,
        /// T.
        tick: u64,
    },
    /// A log whose ticks carry no frame pixels (recorded with `--no-frames`, or without a
    /// camera): it gives the vision task no work, so timing it measures nothing.
    NoPixels {
        /// The log.
        path: PathBuf,
        /// Its ticks.
        ticks: usize,
        /// Its frames, without their pixels.
        frames: usize,
    },
    /// Nothing was timed: a timing gate passes only on evidence.
    NothingTimed,
}

impl fmt::Display for WcetError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Firmware(e) => write!(f, "{e}"),
            Self::Log { path, error } => write!(f, "{}: {error}", path.display()),
            Self::Rig(e) => write!(f, "{e}"),
            Self::NoSuchLog { log, logs } => {
                write!(f, "--only-tick {log}:…: there are {logs} logs (their variants), numbered from 0")
            }
            Self::NoSuchTick { log, tick } => {
                write!(f, "--only-tick {log}:{tick}: log {log} has no tick {tick}")
            }
            Self::NoPixels { path, ticks, frames } => write!(
                f,
                "{}: its 0 frame pixels ({frames} frames in {ticks} ticks, recorded without their pixels or without a camera) give the vision task no work: a timing gate over them measures nothing",
                path.display()
            ),
            Self::NothingTimed => write!(f, "no tick was timed: the logs hold no ticks to time"),
        }
    }
}

impl std::error::Error for WcetError {}
