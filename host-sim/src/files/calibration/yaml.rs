//! The YAML subset calibration files use, read by lines into entries and values.
//!
//! Generic YAML parsers stumble on OpenCV's `%YAML:1.0` directive and `!!opencv-matrix`
//! tags (and the common Rust one is deprecated), so this is a small dedicated reader of
//! the YAML subset these files use: `key: value` lines nested by space indentation, block
//! sequences (`- item`), flow sequences and mappings (`[...]`, `{...}`, possibly over
//! several lines), comments, quoted scalars, tags (skipped), directives and document
//! markers (skipped). Errors name the key and the line.

use super::{ParseError, Problem, error, syntax};

/// A non-blank line without its comment: 1-based number, indentation, text.
#[derive(Clone, Copy, Debug)]
pub(super) struct Line<'a> {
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
pub(super) fn split_lines(text: &str) -> Result<Vec<Line<'_>>, ParseError> {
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
pub(super) struct Entry<'a> {
    pub(super) key: &'a str,
    pub(super) line: usize,
    value: &'a str,
    body: &'a [Line<'a>],
}

/// The entries of a block mapping whose keys are at the indentation of its first line.
pub(super) fn entries<'a>(lines: &'a [Line<'a>]) -> Result<Vec<Entry<'a>>, ParseError> {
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
pub(super) fn optional<'a, 'b>(
    entries: &'b [Entry<'a>],
    names: &[&str],
) -> Result<Option<&'b Entry<'a>>, ParseError> {
    let mut found = entries.iter().filter(|e| names.contains(&e.key));
    let first = found.next();
    if let Some(second) = found.next() {
        return Err(error(second.line, second.key, Problem::Duplicate));
    }
    Ok(first)
}

/// The entry under one of `names` (the first name is reported if there is none).
pub(super) fn required<'a, 'b>(
    entries: &'b [Entry<'a>],
    names: &[&str],
) -> Result<&'b Entry<'a>, ParseError> {
    optional(entries, names)?.ok_or_else(|| ParseError {
        line: None,
        key: Some(names.first().copied().unwrap_or_default().to_owned()),
        problem: Problem::Missing,
    })
}

/// A parsed YAML value; every part knows its line.
#[derive(Clone, Debug, PartialEq)]
pub(super) enum Value<'a> {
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
    pub(super) fn line(&self) -> usize {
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
pub(super) fn value_of<'a>(entry: &Entry<'a>) -> Result<Value<'a>, ParseError> {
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
    let value = parser.value(1)?;
    match parser.tokens.next() {
        None => Ok(value),
        Some((l, _)) => Err(syntax(l, "unexpected text after the end of the collection")),
    }
}

/// How deep flow collections may nest: calibration files nest two levels; the bound keeps the
/// recursive descent off the end of the stack on a hostile file.
const MAX_FLOW_DEPTH: usize = 16;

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

    /// A value at nesting `depth` (1 for the outermost collection).
    fn value(&mut self, depth: usize) -> Result<Value<'a>, ParseError> {
        match self.next()? {
            (line, Token::Scalar(text)) => Ok(Value::Scalar { text, line }),
            (line, Token::Punct('[' | '{')) if depth > MAX_FLOW_DEPTH => {
                Err(syntax(line, "collections nested more than 16 deep"))
            }
            (line, Token::Punct('[')) => {
                let mut items = Vec::new();
                while !self.closes(']') {
                    items.push(self.value(depth + 1)?);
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
                    entries.push((key, self.value(depth + 1)?));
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
pub(super) fn number(value: &Value, key: &str) -> Result<(f64, usize), ParseError> {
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
pub(super) fn integer(value: &Value, key: &str) -> Result<u32, ParseError> {
    let found = match value {
        Value::Scalar { text, .. } => match text.parse::<u32>() {
            Ok(n) => return Ok(n),
            Err(_) => (*text).to_owned(),
        },
        _ => "a collection or nothing".to_owned(),
    };
    Err(error(value.line(), key, Problem::NotAnInteger { found }))
}
