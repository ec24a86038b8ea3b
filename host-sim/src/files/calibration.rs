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
//! Generic YAML parsers stumble on OpenCV's `%YAML:1.0` directive and `!!opencv-matrix`
//! tags (and the common Rust one is deprecated), so this is a small dedicated reader of
//! the YAML subset these files use: `key: value` lines nested by space indentation, block
//! sequences (`- item`), flow sequences and mappings (`[...]`, `{...}`, possibly over
//! several lines), comments, quoted scalars, tags (skipped), directives and document
//! markers (skipped). Errors name the key and the line.

use std::fmt;
use std::path::{Path, PathBuf};

use firmware::camera::Intrinsics;
use firmware::config::ConfigError;
use serde::Serialize;

/// Keys that may hold the camera matrix.
const CAMERA_MATRIX_KEYS: [&str; 2] = ["camera_matrix", "cameraMatrix"];
/// Keys that may hold the distortion coefficients.
const DISTORTION_KEYS: [&str; 3] = ["distortion_coefficients", "dist_coeffs", "distCoeffs"];
/// Names of OpenCV's coefficients after k3, in order.
const EXTRA_COEFFICIENTS: [&str; 9] = ["k4", "k5", "k6", "s1", "s2", "s3", "s4", "tau_x", "tau_y"];
/// Largest |skew| / fx, |K₂₁|, |K₃₁|, |K₃₂|, |K₃₃ − 1| read as exactly 0 (or 1): the
/// print precision of calibration tools, far below any real skew.
const MATRIX_TOLERANCE: f64 = 1e-9;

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
    Read(std::io::Error),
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
            CalibrationErrorKind::Read(e) => write!(f, ": cannot read: {e}"),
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
    let text = std::fs::read_to_string(path).map_err(|e| error(CalibrationErrorKind::Read(e)))?;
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

/// Parses calibration-file text of either layout and validates the intrinsics.
pub fn parse_calibration(text: &str) -> Result<Intrinsics, ParseError> {
    let lines = split_lines(text)?;
    let top = entries(&lines)?;
    let width = required(&top, &["image_width"])?;
    let height = required(&top, &["image_height"])?;
    let width_px = integer(&value_of(width)?, width.key)?;
    let height_px = integer(&value_of(height)?, height.key)?;

    let k_entry = required(&top, &CAMERA_MATRIX_KEYS)?;
    let k = matrix(&value_of(k_entry)?, k_entry.key)?;
    let data_key = format!("{}.data", k_entry.key);
    if k.data.len() != 9 || k.rows.is_some_and(|r| r != 3) || k.cols.is_some_and(|c| c != 3) {
        return Err(error(
            k.line,
            k_entry.key,
            Problem::WrongShape { expected: "a 3 × 3 matrix", found: k.shape() },
        ));
    }
    let [fx, skew, cx, k21, fy, cy, k31, k32, k33] = k.numbers();
    for (i, requirement, ok) in [
        (1, "the skew K₁₂ must be 0 (the lens model has none)", skew.abs() <= MATRIX_TOLERANCE * fx.abs()),
        (3, "K₂₁ must be 0", k21.abs() <= MATRIX_TOLERANCE),
        (6, "K₃₁ must be 0", k31.abs() <= MATRIX_TOLERANCE),
        (7, "K₃₂ must be 0", k32.abs() <= MATRIX_TOLERANCE),
        (8, "K₃₃ must be 1", (k33 - 1.0).abs() <= MATRIX_TOLERANCE),
    ] {
        if !ok {
            let (found, line) = k.data.get(i).copied().unwrap_or((f64::NAN, k.line));
            return Err(error(line, &data_key, Problem::NotACameraMatrix { requirement, found }));
        }
    }

    if let Some(model_entry) = optional(&top, &["distortion_model"])? {
        let model = value_of(model_entry)?;
        let name = match &model {
            Value::Scalar { text, .. } => *text,
            _ => "",
        };
        if name != "plumb_bob" && name != "rational_polynomial" {
            return Err(error(
                model.line(),
                model_entry.key,
                Problem::UnsupportedModel { model: name.to_owned() },
            ));
        }
    }
    let d_entry = required(&top, &DISTORTION_KEYS)?;
    let d = matrix(&value_of(d_entry)?, d_entry.key)?;
    let n = d.data.len();
    let vector = d.rows.zip(d.cols).is_none_or(|(r, c)| r == 1 || c == 1);
    if ![4, 5, 8, 12, 14].contains(&n) || !vector {
        return Err(error(
            d.line,
            d_entry.key,
            Problem::WrongShape { expected: "a vector of 4, 5, 8, 12 or 14 coefficients", found: d.shape() },
        ));
    }
    for (&(value, line), name) in d.data.iter().skip(5).zip(EXTRA_COEFFICIENTS) {
        if value != 0.0 {
            let key = format!("{}.data", d_entry.key);
            return Err(error(line, &key, Problem::ExtraCoefficient { name, value }));
        }
    }
    let coefficient = |i: usize| d.data.get(i).map_or(0.0, |&(v, _)| v);
    let intrinsics = Intrinsics {
        width_px,
        height_px,
        fx_px: fx,
        fy_px: fy,
        cx_px: cx,
        cy_px: cy,
        k1: coefficient(0),
        k2: coefficient(1),
        p1: coefficient(2),
        p2: coefficient(3),
        k3: coefficient(4),
    };
    intrinsics.validate().map_err(|e| {
        // Name the key the bad field came from.
        let entry = match e.field {
            "camera.width_px" => width,
            "camera.height_px" => height,
            f if f.starts_with("camera.k") || f.starts_with("camera.p") => d_entry,
            _ => k_entry,
        };
        error(entry.line, entry.key, Problem::Invalid(e))
    })?;
    Ok(intrinsics)
}

/// A non-blank line without its comment: 1-based number, indentation, text.
#[derive(Clone, Copy, Debug)]
struct Line<'a> {
    number: usize,
    indent: usize,
    text: &'a str,
}

/// `text` up to a `#` that starts a comment (at the start or after a space, outside quotes).
fn strip_comment(text: &str) -> &str {
    let mut quote = None;
    let mut previous = ' ';
    for (i, c) in text.char_indices() {
        match quote {
            Some(q) if c == q => quote = None,
            Some(_) => {}
            None if c == '"' || c == '\'' => quote = Some(c),
            None if c == '#' && previous.is_whitespace() => return &text[..i],
            None => {}
        }
        previous = c;
    }
    text
}

/// The lines that carry content; directives (`%YAML:1.0`) and document markers (`---`,
/// `...`) are dropped.
fn split_lines(text: &str) -> Result<Vec<Line<'_>>, ParseError> {
    let mut lines = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let number = i + 1;
        let raw = if i == 0 { raw.trim_start_matches('\u{feff}') } else { raw };
        let content = strip_comment(raw).trim_end();
        let body = content.trim_start_matches(' ');
        if body.is_empty() {
            continue;
        }
        if body.starts_with('\t') {
            return Err(syntax(number, "a tab in the indentation (YAML indents with spaces)"));
        }
        let indent = content.len() - body.len();
        if indent == 0
            && (body.starts_with('%') || body == "..." || body == "---" || body.starts_with("--- "))
        {
            continue;
        }
        lines.push(Line { number, indent, text: body });
    }
    Ok(lines)
}

/// `key: value` (or `key:`), the key possibly quoted; `None` if `text` is not such a line.
fn split_key(text: &str) -> Option<(&str, &str)> {
    let (key, rest) = match text.chars().next() {
        Some(q @ ('"' | '\'')) => {
            let end = text.get(1..)?.find(q)? + 1;
            (text.get(1..end)?, text.get(end + 1..)?.trim_start().strip_prefix(':')?)
        }
        Some('-' | '[' | '{') | None => return None,
        Some(_) => {
            let colon = text.char_indices().find(|&(i, c)| {
                c == ':' && text.get(i + 1..).is_some_and(|r| r.is_empty() || r.starts_with(' '))
            })?;
            (text.get(..colon.0)?.trim_end(), text.get(colon.0 + 1..)?)
        }
    };
    if key.is_empty() || !(rest.is_empty() || rest.starts_with(' ')) {
        return None;
    }
    Some((key, rest.trim()))
}

/// The value without a leading tag (`!!opencv-matrix`, `!foo`).
fn strip_tag(value: &str) -> &str {
    if value.starts_with('!') {
        value.split_once(' ').map_or("", |(_, rest)| rest.trim_start())
    } else {
        value
    }
}

fn is_seq_item(text: &str) -> bool {
    text == "-" || text.starts_with("- ")
}

/// Open brackets minus closed ones in `text`, outside quotes.
fn bracket_depth(text: &str) -> i64 {
    let mut quote = None;
    let mut depth = 0;
    for c in text.chars() {
        match (quote, c) {
            (Some(q), c) if c == q => quote = None,
            (Some(_), _) => {}
            (None, '"' | '\'') => quote = Some(c),
            (None, '[' | '{') => depth += 1,
            (None, ']' | '}') => depth -= 1,
            _ => {}
        }
    }
    depth
}

/// One `key: value` of a block mapping, with the lines that belong to it: deeper
/// indented ones, `- item`s at its own indentation, and the rest of a flow collection
/// opened on its line.
#[derive(Clone, Copy, Debug)]
struct Entry<'a> {
    key: &'a str,
    line: usize,
    value: &'a str,
    body: &'a [Line<'a>],
}

/// The entries of a block mapping whose keys are at the indentation of its first line.
fn entries<'a>(lines: &'a [Line<'a>]) -> Result<Vec<Entry<'a>>, ParseError> {
    let Some(indent) = lines.first().map(|l| l.indent) else { return Ok(Vec::new()) };
    let mut out = Vec::new();
    let mut i = 0;
    while let Some(line) = lines.get(i) {
        if line.indent != indent {
            return Err(syntax(line.number, "inconsistent indentation"));
        }
        let (key, value) =
            split_key(line.text).ok_or_else(|| syntax(line.number, "expected `key: value`"))?;
        let value = strip_tag(value);
        let mut depth = if value.starts_with(['[', '{']) { bracket_depth(value) } else { 0 };
        let mut end = i + 1;
        while let Some(next) = lines.get(end) {
            let belongs =
                depth > 0 || next.indent > indent || (next.indent == indent && is_seq_item(next.text));
            if !belongs {
                break;
            }
            if depth > 0 {
                depth += bracket_depth(next.text);
            }
            end += 1;
        }
        out.push(Entry { key, line: line.number, value, body: lines.get(i + 1..end).unwrap_or(&[]) });
        i = end;
    }
    Ok(out)
}

/// The entry under one of `names`, or `None`; an error if there are two.
fn optional<'a, 'b>(entries: &'b [Entry<'a>], names: &[&str]) -> Result<Option<&'b Entry<'a>>, ParseError> {
    let mut found = entries.iter().filter(|e| names.contains(&e.key));
    let first = found.next();
    if let Some(second) = found.next() {
        return Err(error(second.line, second.key, Problem::Duplicate));
    }
    Ok(first)
}

/// The entry under one of `names` (the first name is reported if there is none).
fn required<'a, 'b>(entries: &'b [Entry<'a>], names: &[&str]) -> Result<&'b Entry<'a>, ParseError> {
    optional(entries, names)?.ok_or_else(|| ParseError {
        line: None,
        key: Some(names.first().copied().unwrap_or_default().to_owned()),
        problem: Problem::Missing,
    })
}

/// A parsed YAML value; every part knows its line.
#[derive(Clone, Debug, PartialEq)]
enum Value<'a> {
    /// `key:` with nothing under it.
    Null { line: usize },
    /// A plain or quoted scalar (quotes removed, no escapes interpreted).
    Scalar { text: &'a str, line: usize },
    /// A block or flow sequence.
    Seq { items: Vec<Value<'a>>, line: usize },
    /// A block or flow mapping.
    Map { entries: Vec<(&'a str, Value<'a>)>, line: usize },
}

impl Value<'_> {
    fn line(&self) -> usize {
        match self {
            Self::Null { line }
            | Self::Scalar { line, .. }
            | Self::Seq { line, .. }
            | Self::Map { line, .. } => *line,
        }
    }
}

fn unquote(text: &str) -> &str {
    for q in ['"', '\''] {
        if let Some(inner) = text.strip_prefix(q).and_then(|t| t.strip_suffix(q)) {
            return inner;
        }
    }
    text
}

/// The value of an entry: a scalar, a flow collection, a block sequence or a block mapping.
fn value_of<'a>(entry: &Entry<'a>) -> Result<Value<'a>, ParseError> {
    if entry.value.starts_with(['[', '{']) {
        let pieces =
            std::iter::once((entry.line, entry.value)).chain(entry.body.iter().map(|l| (l.number, l.text)));
        return parse_flow(pieces, entry.line);
    }
    if !entry.value.is_empty() {
        if let Some(next) = entry.body.first() {
            return Err(syntax(next.number, "unexpected indented line after a value"));
        }
        return Ok(Value::Scalar { text: unquote(entry.value), line: entry.line });
    }
    let Some(first) = entry.body.first() else { return Ok(Value::Null { line: entry.line }) };
    if is_seq_item(first.text) {
        let items = entry
            .body
            .iter()
            .map(|l| {
                if l.indent != first.indent || !is_seq_item(l.text) {
                    return Err(syntax(l.number, "expected `- item`"));
                }
                let item = l.text.get(1..).unwrap_or_default().trim();
                if item.starts_with(['[', '{']) {
                    parse_flow(std::iter::once((l.number, item)), l.number)
                } else {
                    Ok(Value::Scalar { text: unquote(item), line: l.number })
                }
            })
            .collect::<Result<_, _>>()?;
        return Ok(Value::Seq { items, line: entry.line });
    }
    let entries =
        entries(entry.body)?.iter().map(|e| Ok((e.key, value_of(e)?))).collect::<Result<_, ParseError>>()?;
    Ok(Value::Map { entries, line: entry.line })
}

/// A token of a flow collection.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Token<'a> {
    /// `[ ] { } , :`
    Punct(char),
    /// Anything else, trimmed and unquoted.
    Scalar(&'a str),
}

/// Splits flow text, given piece by piece with each piece's line, into tokens.
fn tokenize<'a>(
    pieces: impl Iterator<Item = (usize, &'a str)>,
) -> Result<Vec<(usize, Token<'a>)>, ParseError> {
    let mut tokens = Vec::new();
    for (line, text) in pieces {
        let mut rest = text;
        while let Some(c) = rest.chars().next() {
            if c.is_whitespace() {
                rest = rest.trim_start();
            } else if "[]{},:".contains(c) {
                tokens.push((line, Token::Punct(c)));
                rest = rest.get(1..).unwrap_or_default();
            } else if c == '"' || c == '\'' {
                let end =
                    rest.get(1..).and_then(|r| r.find(c)).ok_or_else(|| syntax(line, "unclosed quote"))? + 1;
                tokens.push((line, Token::Scalar(rest.get(1..end).unwrap_or_default())));
                rest = rest.get(end + 1..).unwrap_or_default();
            } else {
                let end = rest.find(|c: char| "[]{},:".contains(c)).unwrap_or(rest.len());
                tokens.push((line, Token::Scalar(rest.get(..end).unwrap_or_default().trim_end())));
                rest = rest.get(end..).unwrap_or_default();
            }
        }
    }
    Ok(tokens)
}

/// Parses one flow collection spread over `pieces`; nothing may follow it.
fn parse_flow<'a>(
    pieces: impl Iterator<Item = (usize, &'a str)>,
    line: usize,
) -> Result<Value<'a>, ParseError> {
    let tokens = tokenize(pieces)?;
    let last_line = tokens.last().map_or(line, |&(l, _)| l);
    let mut parser = FlowParser { tokens: tokens.into_iter().peekable(), last_line };
    let value = parser.value()?;
    match parser.tokens.next() {
        None => Ok(value),
        Some((l, _)) => Err(syntax(l, "unexpected text after the end of the collection")),
    }
}

/// Recursive descent over flow tokens: value := `[` (value `,`)* `]` | `{` (key `:` value `,`)* `}` | scalar.
struct FlowParser<'a> {
    tokens: std::iter::Peekable<std::vec::IntoIter<(usize, Token<'a>)>>,
    last_line: usize,
}

impl<'a> FlowParser<'a> {
    fn next(&mut self) -> Result<(usize, Token<'a>), ParseError> {
        self.tokens.next().ok_or_else(|| syntax(self.last_line, "unclosed `[` or `{`"))
    }

    /// Consumes the closing `close` (true) or a `,` (false); anything else is an error.
    fn separator(&mut self, close: char) -> Result<bool, ParseError> {
        match self.next()? {
            (_, Token::Punct(',')) => Ok(false),
            (_, Token::Punct(c)) if c == close => Ok(true),
            (l, _) => {
                Err(syntax(l, if close == ']' { "expected `,` or `]`" } else { "expected `,` or `}`" }))
            }
        }
    }

    /// True (and consumed) if the next token closes the collection: `[]`, or a trailing `,`.
    fn closes(&mut self, close: char) -> bool {
        self.tokens.next_if(|(_, t)| *t == Token::Punct(close)).is_some()
    }

    fn value(&mut self) -> Result<Value<'a>, ParseError> {
        match self.next()? {
            (line, Token::Scalar(text)) => Ok(Value::Scalar { text, line }),
            (line, Token::Punct('[')) => {
                let mut items = Vec::new();
                while !self.closes(']') {
                    items.push(self.value()?);
                    if self.separator(']')? {
                        break;
                    }
                }
                Ok(Value::Seq { items, line })
            }
            (line, Token::Punct('{')) => {
                let mut entries = Vec::new();
                while !self.closes('}') {
                    let key = match self.next()? {
                        (_, Token::Scalar(key)) => key,
                        (l, _) => return Err(syntax(l, "expected a key")),
                    };
                    match self.next()? {
                        (_, Token::Punct(':')) => {}
                        (l, _) => return Err(syntax(l, "expected `:` after the key")),
                    }
                    entries.push((key, self.value()?));
                    if self.separator('}')? {
                        break;
                    }
                }
                Ok(Value::Map { entries, line })
            }
            (line, Token::Punct(_)) => Err(syntax(line, "unexpected punctuation")),
        }
    }
}

/// The number a scalar holds.
fn number(value: &Value, key: &str) -> Result<(f64, usize), ParseError> {
    let line = value.line();
    match value {
        Value::Scalar { text, .. } => match text.parse::<f64>() {
            Ok(x) if x.is_finite() => Ok((x, line)),
            _ => Err(error(line, key, Problem::NotANumber { found: (*text).to_owned() })),
        },
        _ => Err(error(line, key, Problem::NotANumber { found: "a collection or nothing".to_owned() })),
    }
}

/// The non-negative integer a scalar holds.
fn integer(value: &Value, key: &str) -> Result<u32, ParseError> {
    let found = match value {
        Value::Scalar { text, .. } => match text.parse::<u32>() {
            Ok(n) => return Ok(n),
            Err(_) => (*text).to_owned(),
        },
        _ => "a collection or nothing".to_owned(),
    };
    Err(error(value.line(), key, Problem::NotAnInteger { found }))
}

/// A matrix as these files write it.
#[derive(Debug)]
struct Matrix {
    rows: Option<u32>,
    cols: Option<u32>,
    /// Row-major entries, each with its line.
    data: Vec<(f64, usize)>,
    /// The line of its key.
    line: usize,
}

impl Matrix {
    fn shape(&self) -> String {
        let side = |n: Option<u32>| n.map_or("?".to_owned(), |n| n.to_string());
        format!("{} × {} with {} numbers", side(self.rows), side(self.cols), self.data.len())
    }

    /// The 3 × 3 entries of a matrix already checked to have 9.
    fn numbers(&self) -> [f64; 9] {
        core::array::from_fn(|i| self.data.get(i).map_or(f64::NAN, |&(v, _)| v))
    }
}

/// A matrix: `{rows, cols, data}` (block or flow, any other field ignored, `rows` and
/// `cols` optional but checked against `data`), or a bare list of numbers.
fn matrix(value: &Value, key: &str) -> Result<Matrix, ParseError> {
    let line = value.line();
    let numbers =
        |items: &[Value], key: &str| items.iter().map(|v| number(v, key)).collect::<Result<Vec<_>, _>>();
    match value {
        Value::Seq { items, .. } => Ok(Matrix { rows: None, cols: None, data: numbers(items, key)?, line }),
        Value::Map { entries, .. } => {
            let field = |name: &str| -> Result<Option<&Value>, ParseError> {
                let mut found = entries.iter().filter(|(k, _)| *k == name);
                let first = found.next().map(|(_, v)| v);
                if let Some((_, second)) = found.next() {
                    return Err(error(second.line(), &format!("{key}.{name}"), Problem::Duplicate));
                }
                Ok(first)
            };
            let side = |name: &str| -> Result<Option<u32>, ParseError> {
                field(name)?.map(|v| integer(v, &format!("{key}.{name}"))).transpose()
            };
            let (rows, cols) = (side("rows")?, side("cols")?);
            let data_key = format!("{key}.data");
            let data = match field("data")? {
                Some(Value::Seq { items, .. }) => numbers(items, &data_key)?,
                Some(other) => return Err(error(other.line(), &data_key, Problem::NotAMatrix)),
                None => return Err(error(line, &data_key, Problem::Missing)),
            };
            if let (Some(r), Some(c)) = (rows, cols)
                && (r as usize).checked_mul(c as usize) != Some(data.len())
            {
                return Err(error(line, key, Problem::SizeMismatch { rows: r, cols: c, len: data.len() }));
            }
            Ok(Matrix { rows, cols, data, line })
        }
        _ => Err(error(line, key, Problem::NotAMatrix)),
    }
}

#[cfg(test)]
mod tests;
