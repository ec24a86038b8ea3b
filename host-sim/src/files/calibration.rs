//! Camera intrinsics from the calibration files users already have: a ROS `camera_info`
//! YAML (`camera_calibration`'s output) or an OpenCV `FileStorage` YAML (`%YAML:1.0`,
//! `!!opencv-matrix`), read into [`Intrinsics`] and validated; and the `[camera]` TOML
//! table of an [`Intrinsics`] for pasting into a config file.
//!
//! Both layouts carry the same content:
//!
//! ```text
//! image_width: 640                        image_height: 480
//! camera_matrix:            data [fx 0 cx; 0 fy cy; 0 0 1]   (rows 3, cols 3)
//! distortion_coefficients:  data [k1 k2 p1 p2 [k3 [k4 k5 k6 [s1 s2 s3 s4 [τx τy]]]]]
//!                           (or dist_coeffs; 4, 5, 8, 12 or 14 numbers, 1×n or n×1)
//! distortion_model: plumb_bob | rational_polynomial           (ROS only; optional)
//! ```
//!
//! The firmware's lens is Brown–Conrady with k1 k2 p1 p2 k3, so a missing k3 is 0 and
//! every coefficient beyond k3 must be 0; a camera matrix with skew is refused too,
//! rather than silently dropping what the lens model cannot represent. Any other key
//! (`camera_name`, `rectification_matrix`, `projection_matrix`, `avg_reprojection_error`,
//! ...) is skipped without being interpreted.
//!
//! A small reader of the YAML subset these files use (`yaml`) feeds the mapping shared by
//! both layouts (`model`); errors name the key and the line.

use std::fmt;
use std::path::{Path, PathBuf};

use firmware::camera::Intrinsics;
use firmware::config::ConfigError;
use serde::Serialize;

use crate::files::{ReadError, SizeLimit, read_text_bounded};

mod model;
mod yaml;

pub use model::parse_calibration;

/// The largest calibration file read (a real one is under 2 KiB).
pub const MAX_FILE: SizeLimit = SizeLimit { kind: "a calibration file", bytes: 1 << 20 };

/// What is wrong at a place in a calibration file.
#[derive(Clone, Debug, PartialEq)]
pub enum Problem {
    /// The text is not the YAML subset these files use.
    Syntax(&'static str),
    /// A required key is absent.
    Missing,
    /// A key appears twice (the second occurrence is named).
    Duplicate,
    /// Expected a number.
    NotANumber {
        /// The text found.
        found: String,
    },
    /// Expected a non-negative integer.
    NotAnInteger {
        /// The text found.
        found: String,
    },
    /// Expected a matrix (a `data` list, optionally with `rows` and `cols`).
    NotAMatrix,
    /// `rows × cols` disagrees with the length of `data`.
    SizeMismatch {
        /// `rows`.
        rows: u32,
        /// `cols`.
        cols: u32,
        /// Numbers in `data`.
        len: usize,
    },
    /// The matrix has the wrong shape for what it holds.
    WrongShape {
        /// What it must be.
        expected: &'static str,
        /// Its rows, cols and number count, as found.
        found: String,
    },
    /// The camera matrix is not of the form [fx 0 cx; 0 fy cy; 0 0 1].
    NotACameraMatrix {
        /// Which entry and what it must be.
        requirement: &'static str,
        /// Its value.
        found: f64,
    },
    /// A distortion model the firmware's lens does not have.
    UnsupportedModel {
        /// The model named.
        model: String,
    },
    /// A distortion coefficient beyond k3 is not zero.
    ExtraCoefficient {
        /// Its name (k4, k5, k6, s1…s4, tau_x, tau_y).
        name: &'static str,
        /// Its value.
        value: f64,
    },
    /// The intrinsics read are out of range.
    Invalid(ConfigError),
}

impl fmt::Display for Problem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Syntax(what) => write!(f, "{what}"),
            Self::Missing => write!(f, "missing"),
            Self::Duplicate => write!(f, "appears twice"),
            Self::NotANumber { found } => write!(f, "expected a finite number, found \"{found}\""),
            Self::NotAnInteger { found } => write!(f, "expected a non-negative integer, found \"{found}\""),
            Self::NotAMatrix => write!(f, "expected a matrix (`rows`, `cols`, `data: [...]`)"),
            Self::SizeMismatch { rows, cols, len } => {
                write!(f, "rows × cols = {rows} × {cols}, but `data` has {len} numbers")
            }
            Self::WrongShape { expected, found } => write!(f, "expected {expected}, found {found}"),
            Self::NotACameraMatrix { requirement, found } => write!(f, "{requirement}, found {found}"),
            Self::UnsupportedModel { model } => write!(
                f,
                "distortion model \"{model}\" is not supported (plumb_bob, or rational_polynomial with \
                 k4 = k5 = k6 = 0)"
            ),
            Self::ExtraCoefficient { name, value } => write!(
                f,
                "{name} = {value}: the lens model has only k1 k2 p1 p2 k3, so every further coefficient \
                 must be 0"
            ),
            Self::Invalid(e) => write!(f, "{e}"),
        }
    }
}

/// A problem, where it is: `line 7: key \`camera_matrix.data\`: ...`.
#[derive(Clone, Debug, PartialEq)]
pub struct ParseError {
    /// 1-based line, when the problem has one.
    pub line: Option<usize>,
    /// Dotted key, when the problem has one.
    pub key: Option<String>,
    /// What is wrong.
    pub problem: Problem,
}

impl fmt::Display for ParseError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if let Some(line) = self.line {
            write!(f, "line {line}: ")?;
        }
        if let Some(key) = &self.key {
            write!(f, "key `{key}`: ")?;
        }
        write!(f, "{}", self.problem)
    }
}

impl std::error::Error for ParseError {}

/// What went wrong with a calibration file.
#[derive(Debug)]
pub enum CalibrationErrorKind {
    /// The file could not be read.
    Read(ReadError),
    /// Its content is malformed or unsupported.
    Parse(ParseError),
}

/// A bad calibration file: `FILE:LINE: key \`KEY\`: problem`.
#[derive(Debug)]
pub struct CalibrationError {
    /// The file, as the user named it.
    pub path: PathBuf,
    /// What is wrong.
    pub kind: CalibrationErrorKind,
}

impl fmt::Display for CalibrationError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.path.display())?;
        match &self.kind {
            CalibrationErrorKind::Read(e) => write!(f, ": {e}"),
            CalibrationErrorKind::Parse(e) => {
                if let Some(line) = e.line {
                    write!(f, ":{line}")?;
                }
                if let Some(key) = &e.key {
                    write!(f, ": key `{key}`")?;
                }
                write!(f, ": {}", e.problem)
            }
        }
    }
}

impl std::error::Error for CalibrationError {}

/// Reads, parses and validates the calibration file at `path`.
pub fn load_calibration(path: &Path) -> Result<Intrinsics, CalibrationError> {
    let error = |kind| CalibrationError { path: path.to_path_buf(), kind };
    let text = read_text_bounded(path, MAX_FILE).map_err(|e| error(CalibrationErrorKind::Read(e)))?;
    parse_calibration(&text).map_err(|e| error(CalibrationErrorKind::Parse(e)))
}

/// The `[camera]` TOML table of `intrinsics`, every field written out.
pub fn camera_toml(intrinsics: &Intrinsics) -> Result<String, toml::ser::Error> {
    #[derive(Serialize)]
    struct CameraTable<'a> {
        camera: &'a Intrinsics,
    }
    toml::to_string(&CameraTable { camera: intrinsics })
}

fn error(line: usize, key: &str, problem: Problem) -> ParseError {
    ParseError { line: Some(line), key: Some(key.to_owned()), problem }
}

fn syntax(line: usize, what: &'static str) -> ParseError {
    ParseError { line: Some(line), key: None, problem: Problem::Syntax(what) }
}

#[cfg(test)]
mod tests;
