//! The files a user hands to eyecatch, each read by its own parser, every error naming
//! the file and the problem:
//!
//! - [`obs_csv`]: observation files (sightings with the camera's pose),
//! - [`config_file`]: the firmware's TOML config,
//! - [`scenario_file`]: scripted throws for the simulated world,
//! - [`robot_file`]: a user arm as a serial chain, from TOML or URDF,
//! - [`calibration`]: camera intrinsics from ROS and OpenCV calibration files,
//! - [`image_io`]: PNG images;
//!
//! and [`target`] checks where an output goes before the work that fills it.

use std::fmt;
use std::path::PathBuf;

pub mod calibration;
pub mod config_file;
pub mod image_io;
pub mod obs_csv;
pub mod robot_file;
pub mod scenario_file;
pub mod target;

/// A problem with a named input file; shown as `FILE: problem`.
#[derive(Debug)]
pub struct FileError<K> {
    /// The file, as the user named it.
    pub path: PathBuf,
    /// What is wrong.
    pub kind: K,
}

impl<K: fmt::Display> fmt::Display for FileError<K> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.path.display(), self.kind)
    }
}

impl<K: fmt::Display + fmt::Debug> std::error::Error for FileError<K> {}
