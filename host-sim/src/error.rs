//! Everything a command can fail with, and the exit code each maps to.

use std::fmt;
use std::io;
use std::path::PathBuf;
use std::process::ExitCode;

use firmware::estimate::EstimateError;

use crate::config_file::ConfigFileError;
use crate::obs_csv::CsvError;

/// A command's failure; the message names the input and the problem.
#[derive(Debug)]
pub enum CliError {
    /// A malformed observation file.
    Csv(CsvError),
    /// A malformed or invalid config file.
    Config(ConfigFileError),
    /// The estimator found no solution.
    Estimate {
        /// What was estimated (a file, or the demo's sightings).
        input: String,
        /// The firmware's reason.
        error: EstimateError,
    },
    /// The default config could not be written as TOML.
    Toml(toml::ser::Error),
    /// An output file could not be written.
    Write {
        /// The file.
        path: PathBuf,
        /// Why.
        error: io::Error,
    },
    /// Standard output could not be written.
    Stdout(io::Error),
}

impl CliError {
    /// 2 for bad input files (as for bad arguments), 1 for everything else.
    pub fn exit_code(&self) -> ExitCode {
        match self {
            Self::Csv(_) | Self::Config(_) => ExitCode::from(2),
            Self::Estimate { .. } | Self::Toml(_) | Self::Write { .. } | Self::Stdout(_) => ExitCode::from(1),
        }
    }
}

impl fmt::Display for CliError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Csv(e) => write!(f, "{e}"),
            Self::Config(e) => write!(f, "{e}"),
            Self::Estimate { input, error } => write!(f, "{input}: estimation failed: {error}"),
            Self::Toml(e) => write!(f, "cannot write the config as TOML: {e}"),
            Self::Write { path, error } => write!(f, "cannot write {}: {error}", path.display()),
            Self::Stdout(e) => write!(f, "cannot write to standard output: {e}"),
        }
    }
}

impl std::error::Error for CliError {}

impl From<CsvError> for CliError {
    fn from(e: CsvError) -> Self {
        Self::Csv(e)
    }
}

impl From<ConfigFileError> for CliError {
    fn from(e: ConfigFileError) -> Self {
        Self::Config(e)
    }
}
