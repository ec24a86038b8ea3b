//! Where an output goes, checked before the work that fills it: a run that would fail to
//! write its result at the end, or overwrite a file it must not, fails at the start.

use std::fmt;
use std::path::{Path, PathBuf};

/// Whether an existing file may be replaced.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Existing {
    /// Yes: a result made again (a report, a summary).
    Replace,
    /// Only with `--force`: a recording, which nothing makes again.
    RefuseUnlessForced,
}

/// Why a file cannot be made at a path.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TargetProblem {
    /// The path is a directory.
    IsDirectory,
    /// Its directory does not exist.
    NoDirectory,
    /// A file is there, and [`Existing::RefuseUnlessForced`].
    Exists,
}

/// A file that cannot be made: `cannot write FILE: problem`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TargetError {
    /// The file, as given.
    pub path: PathBuf,
    /// What is wrong.
    pub problem: TargetProblem,
}

impl fmt::Display for TargetError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let problem = match self.problem {
            TargetProblem::IsDirectory => "it is a directory",
            TargetProblem::NoDirectory => "its directory does not exist",
            TargetProblem::Exists => "it exists; give --force to overwrite it",
        };
        write!(f, "cannot write {}: {problem}", self.path.display())
    }
}

impl std::error::Error for TargetError {}

/// Whether a file can be made at `path`: its directory exists, it is not a directory, and
/// if a file is there, `existing` allows replacing it.
pub fn check_target(path: &Path, existing: Existing) -> Result<(), TargetError> {
    let dir = path.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let problem = if path.is_dir() {
        Some(TargetProblem::IsDirectory)
    } else if !dir.is_dir() {
        Some(TargetProblem::NoDirectory)
    } else if existing == Existing::RefuseUnlessForced && path.symlink_metadata().is_ok() {
        Some(TargetProblem::Exists)
    } else {
        None
    };
    problem.map_or(Ok(()), |problem| Err(TargetError { path: path.to_path_buf(), problem }))
}

/// Where throw `index` of a `--record-dir` goes: `DIR/throw_NNNN.mcap`.
pub fn throw_log_path(dir: &Path, index: u64) -> PathBuf {
    dir.join(format!("throw_{index:04}.mcap"))
}

/// Whether throws `0..throws` can be recorded into `dir` (a directory made if missing):
/// without `existing` allowing it, the first log already there is refused, before any
/// throw runs.
pub fn check_record_dir(dir: &Path, throws: u64, existing: Existing) -> Result<(), TargetError> {
    if existing == Existing::Replace || !dir.is_dir() {
        return Ok(());
    }
    (0..throws).try_for_each(|index| {
        let path = throw_log_path(dir, index);
        match path.symlink_metadata() {
            Ok(_) => Err(TargetError { path, problem: TargetProblem::Exists }),
            Err(_) => Ok(()),
        }
    })
}
