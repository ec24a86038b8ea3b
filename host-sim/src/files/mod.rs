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
//! and [`target`] checks where an output goes before the work that fills it. The TOML
//! kinds carry a format version ([`format`](mod@format)).
//!
//! Each kind has a largest size ([`SizeLimit`]), far above any real file of its kind: a
//! file is read through [`std::io::Read::take`] to one byte past it, so `/dev/zero`, a
//! FIFO or a mistaken multi-gigabyte file ends in an error naming the file and the limit,
//! not in memory exhaustion.

use std::fmt;
use std::io::{self, Read};
use std::path::{Path, PathBuf};

pub mod calibration;
pub mod config_file;
pub mod format;
pub mod image_io;
pub mod obs_csv;
pub mod robot_file;
pub mod scenario_file;
pub mod target;

#[cfg(test)]
mod tests;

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

/// The largest file of one kind that is read.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SizeLimit {
    /// The kind, for messages (`an observation file`).
    pub kind: &'static str,
    /// Bytes.
    pub bytes: u64,
}

impl fmt::Display for SizeLimit {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} MiB, the most {} may be", self.bytes >> 20, self.kind)
    }
}

/// Why a file's bytes could not be had.
#[derive(Debug)]
pub enum ReadError {
    /// The system refused (missing, a directory, no permission, …).
    Io(io::Error),
    /// More bytes than its kind's limit (or endless: /dev/zero, a FIFO).
    TooLarge(SizeLimit),
    /// A text file that is not UTF-8.
    NotUtf8 {
        /// Where the first invalid byte is, from 0.
        offset: usize,
    },
}

impl fmt::Display for ReadError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Io(e) => write!(f, "cannot read: {e}"),
            Self::TooLarge(limit) => write!(f, "too large: more than {limit}"),
            Self::NotUtf8 { offset } => write!(f, "not UTF-8 text (byte {offset})"),
        }
    }
}

/// The bytes of `path`, at most `limit.bytes` of them.
pub fn read_bounded(path: &Path, limit: SizeLimit) -> Result<Vec<u8>, ReadError> {
    let file = std::fs::File::open(path).map_err(ReadError::Io)?;
    let mut bytes = Vec::new();
    // One byte past the limit tells a file at the limit from a larger one.
    file.take(limit.bytes + 1).read_to_end(&mut bytes).map_err(ReadError::Io)?;
    if bytes.len() as u64 > limit.bytes {
        return Err(ReadError::TooLarge(limit));
    }
    Ok(bytes)
}

/// The text of `path` (UTF-8), at most `limit.bytes` of it.
pub fn read_text_bounded(path: &Path, limit: SizeLimit) -> Result<String, ReadError> {
    String::from_utf8(read_bounded(path, limit)?)
        .map_err(|e| ReadError::NotUtf8 { offset: e.utf8_error().valid_up_to() })
}
