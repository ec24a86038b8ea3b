//! The format version of every TOML file kind eyecatch reads (config, world, scenario,
//! robot and cell files): a top-level key `format = N`. Logs carry their own
//! (`log_format`, `hal::recording`).
//!
//! - No `format` key: format 1, the layout of every file written before versions
//!   existed; such files read as they always did.
//! - `format` from 1 to the kind's [`FileFormat::current`]: read.
//! - Newer: [`FormatError::Newer`], never a guess at what a later build meant.
//! - 0, negative, or not an integer: [`FormatError::Invalid`], naming the key and the value.
//!
//! A kind's format goes up when one of its keys is renamed or removed, or changes its
//! meaning or unit; the reader then takes the older formats too, or refuses them by name.
//! Adding a key is not a new format: an older build already refuses an unknown key by
//! name. Every file eyecatch writes starts with [`FileFormat::header`].
//!
//! Only a top-level `format` counts: one inside a table is an unknown field as any other.
//! The version is read by a lenient pass of its own, so the parsed structs (the
//! firmware's `CatcherConfig` among them, whose layout is in every log) gain no field:
//! the kind's parser then reads the text with the `format` line blanked in place, and
//! its errors keep the file's lines and columns.

use std::borrow::Cow;
use std::fmt;

use serde::Deserialize;
use toml::{Spanned, Value};

/// One file kind's format.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FileFormat {
    /// The kind, for messages (`config` in `config file format 2 is newer …`).
    pub kind: &'static str,
    /// The newest format this build reads and the one it writes.
    pub current: u32,
}

impl FileFormat {
    /// The first line of every file of this kind that eyecatch writes.
    pub fn header(self) -> String {
        format!("format = {}\n", self.current)
    }
}

/// A `format` this build does not read.
#[derive(Debug, Clone, PartialEq)]
pub enum FormatError {
    /// Written by a later eyecatch.
    Newer {
        /// The file's kind and the newest format read.
        format: FileFormat,
        /// The file's format.
        found: i64,
    },
    /// Not a format at all.
    Invalid {
        /// The file's kind.
        format: FileFormat,
        /// The value as TOML (`"1"`, `1.5`, `0`).
        value: String,
    },
}

impl fmt::Display for FormatError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Newer { format, found } => write!(
                f,
                "{} file format {found} is newer than this eyecatch reads (newest: {})",
                format.kind, format.current
            ),
            Self::Invalid { format, value } => write!(
                f,
                "key `format`: `{value}` is not a {} file format (a whole number, 1 to {})",
                format.kind, format.current
            ),
        }
    }
}

/// The one key read before the kind's parser, the rest ignored.
#[derive(Deserialize)]
struct Header {
    format: Option<Spanned<Value>>,
}

/// Checks the `format` of `text`, a file of kind `format`, and returns the text with a
/// top-level `format = N` blanked to spaces: the same length, so the kind's parser reports
/// the file's own lines and columns.
pub fn read_format(text: &str, format: FileFormat) -> Result<Cow<'_, str>, FormatError> {
    // No key, or not TOML: the kind's parser reads it as before and says where it fails.
    let Ok(Header { format: Some(value) }) = toml::from_str(text) else { return Ok(Cow::Borrowed(text)) };
    match value.get_ref() {
        Value::Integer(n) if *n > i64::from(format.current) => {
            return Err(FormatError::Newer { format, found: *n });
        }
        Value::Integer(n) if *n >= 1 => {}
        other => return Err(FormatError::Invalid { format, value: other.to_string() }),
    }
    // An integer value: the key, `=` and it are alone on their line (TOML ends a pair with
    // a newline), and toml's spans are on `text`'s character boundaries.
    // Were they not, the line stays and the parser names `format` an unknown field.
    let span = value.span();
    let (Some(before), true) = (text.get(..span.start), text.is_char_boundary(span.end)) else {
        return Ok(Cow::Borrowed(text));
    };
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    let mut blanked = text.to_string();
    blanked.replace_range(line_start..span.end, &" ".repeat(span.end - line_start));
    Ok(Cow::Owned(blanked))
}
