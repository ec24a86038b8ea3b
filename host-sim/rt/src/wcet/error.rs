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
}

impl fmt::Display for WcetError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Firmware(e) => write!(f, "{e}"),
            Self::Log { path, error } => write!(f, "{}: {error}", path.display()),
            Self::Rig(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for WcetError {}
