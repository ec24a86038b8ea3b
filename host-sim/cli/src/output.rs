//! Writing results: pretty JSON to a stream, and files whose errors name the file.

use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::Path;

use host_sim::files::target::{Existing, check_target};
use serde::Serialize;

use crate::error::CliError;

/// `value` as pretty JSON and a newline: for files people read.
pub fn write_json(out: &mut impl Write, value: &impl Serialize) -> io::Result<()> {
    serde_json::to_writer_pretty(&mut *out, value)?;
    writeln!(out)
}

/// `value` as JSON on one line: for standard output, one object per run.
pub fn write_json_line(out: &mut impl Write, value: &impl Serialize) -> io::Result<()> {
    serde_json::to_writer(&mut *out, value)?;
    writeln!(out)
}

/// Whether a file can be made at `path`, checked before the work that fills it
/// ([`host_sim::files::target`]): a campaign that would fail to write its result at the end
/// fails at the start, and a log is not overwritten unless `existing` allows it.
pub fn check_file_target(path: &Path, existing: Existing) -> Result<(), CliError> {
    check_target(path, existing).map_err(CliError::Target)
}

/// Creates the directory `dir` (and its parents) before the work whose files go there.
pub fn make_dir(dir: &Path) -> Result<(), CliError> {
    std::fs::create_dir_all(dir).map_err(|error| CliError::Write { path: dir.to_path_buf(), error })
}

/// Creates the file at `path` and fills it with `write`.
pub fn write_file(
    path: &Path,
    write: impl FnOnce(&mut BufWriter<File>) -> io::Result<()>,
) -> Result<(), CliError> {
    let result = File::create(path).and_then(|file| {
        let mut out = BufWriter::new(file);
        write(&mut out)?;
        out.flush()
    });
    result.map_err(|error| CliError::Write { path: path.to_path_buf(), error })
}
