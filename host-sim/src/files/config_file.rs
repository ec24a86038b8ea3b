//! Config files (TOML), read straight into the firmware's parameter structs through their
//! serde derives: every field is optional and defaults to the firmware's value, unknown
//! fields are errors (a typo is never silently ignored), and the dotted names that
//! [`firmware::config::EstimatorConfig::validate`] reports (`estimator.lm.max_iterations`,
//! ...) are the file's keys. A top-level `format` is the file's version ([`FORMAT`]).

use std::fmt;
use std::path::Path;

use firmware::camera::Intrinsics;
use firmware::catcher::CatcherConfig;
use firmware::config::ConfigError;

use crate::files::format::{FileFormat, FormatError, read_format};
use crate::files::{ReadError, SizeLimit, read_text_bounded};

/// The largest firmware config file read (the complete default is about 10 KiB).
pub const MAX_FILE: SizeLimit = SizeLimit { kind: "a config file", bytes: 1 << 20 };

/// The config file's format.
pub const FORMAT: FileFormat = FileFormat { kind: "config", current: 1 };

/// A whole config file: the firmware's own [`CatcherConfig`], one table per part.
pub type ConfigFile = CatcherConfig;

/// What went wrong with a config file.
#[derive(Debug)]
pub enum ConfigFileErrorKind {
    /// The file could not be read, or is larger than its kind's limit.
    Read(ReadError),
    /// A `format` this build does not read.
    Format(FormatError),
    /// Not TOML, or not our fields and types (the message has line and column).
    Parse(toml::de::Error),
    /// A value out of its valid range.
    Invalid(ConfigError),
}

/// A bad config file: `FILE: problem`.
pub type ConfigFileError = crate::files::FileError<ConfigFileErrorKind>;

impl fmt::Display for ConfigFileErrorKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Read(e) => write!(f, "{e}"),
            Self::Format(e) => write!(f, "{e}"),
            // toml's message spans lines and ends with a newline of its own.
            Self::Parse(e) => write!(f, "{}", e.to_string().trim_end()),
            Self::Invalid(e) => write!(f, "{e}"),
        }
    }
}

/// Parses and validates config-file text.
pub fn parse_config(text: &str) -> Result<ConfigFile, ConfigFileErrorKind> {
    let text = read_format(text, FORMAT).map_err(ConfigFileErrorKind::Format)?;
    let file: ConfigFile = toml::from_str(&text).map_err(ConfigFileErrorKind::Parse)?;
    file.validate().map_err(ConfigFileErrorKind::Invalid)?;
    Ok(file)
}

/// Reads, parses and validates the config file at `path`.
pub fn load_config(path: &Path) -> Result<ConfigFile, ConfigFileError> {
    let error = |kind| ConfigFileError { path: path.to_path_buf(), kind };
    let text = read_text_bounded(path, MAX_FILE).map_err(|e| error(ConfigFileErrorKind::Read(e)))?;
    parse_config(&text).map_err(error)
}

/// The config of `--config FILE` (or the defaults without one), and its `[camera]` if it
/// has that table: the calibration a user hands the simulated firmware.
pub fn load_with_camera(path: Option<&Path>) -> Result<(ConfigFile, Option<Intrinsics>), ConfigFileError> {
    let Some(path) = path else { return Ok((ConfigFile::default(), None)) };
    let error = |kind| ConfigFileError { path: path.to_path_buf(), kind };
    let text = read_text_bounded(path, MAX_FILE).map_err(|e| error(ConfigFileErrorKind::Read(e)))?;
    let config = parse_config(&text).map_err(error)?;
    let table: toml::Table = toml::from_str(&text).map_err(|e| error(ConfigFileErrorKind::Parse(e)))?;
    Ok((config, table.contains_key("camera").then_some(config.camera)))
}

/// The config of `--config FILE`, or the defaults without one.
pub fn load_or_default(path: Option<&Path>) -> Result<ConfigFile, ConfigFileError> {
    path.map_or(Ok(ConfigFile::default()), load_config)
}

/// `config` as a complete TOML file of the current format, every field written out.
pub fn to_toml(config: &ConfigFile) -> Result<String, toml::ser::Error> {
    let body = toml::to_string(config)?;
    Ok(format!(
        "{}# eyecatch configuration. Every field is optional; omitted ones take these defaults.\n\
         # estimator.lm.robust_loss: \"squared\", {{ huber = {{ scale = S }} }} or\n\
         # {{ cauchy = {{ scale = S }} }}, S in normalized image units (pixels / focal length).\n\n{body}",
        FORMAT.header()
    ))
}

/// `value` as TOML for a log's metadata; a value TOML cannot hold (never one of ours)
/// becomes a comment saying why, so the log is still written.
pub fn toml_or_note(value: &impl serde::Serialize) -> String {
    toml::to_string(value).unwrap_or_else(|e| format!("# not writable as TOML: {e}"))
}

/// Sets the number at a dotted `path` of any serde config (`servo.k_p`,
/// `catch.baseline_duration_s`, `throw.spin_max_rev_s`, …) by a round trip through TOML,
/// so every numeric field can be swept without a list to keep in step; the result is
/// validated by the caller.
pub fn set_path<T: serde::Serialize + serde::de::DeserializeOwned>(
    config: &T,
    path: &str,
    value: f64,
) -> Result<T, String> {
    let mut root = toml::Value::try_from(config).map_err(|e| e.to_string())?;
    let mut node = &mut root;
    for key in path.split('.') {
        node = node.get_mut(key).ok_or_else(|| format!("`{path}`: no field `{key}`"))?;
    }
    *node = match node {
        toml::Value::Integer(_) if value.fract() == 0.0 => toml::Value::Integer(value as i64),
        toml::Value::Float(_) | toml::Value::Integer(_) => toml::Value::Float(value),
        _ => return Err(format!("`{path}` is not a number")),
    };
    root.try_into().map_err(|e: toml::de::Error| format!("`{path}` = {value}: {e}"))
}

#[cfg(test)]
mod tests;
