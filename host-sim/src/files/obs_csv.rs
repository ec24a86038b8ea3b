//! Observation files: one sighting per line, `t,cx,cy,cz,qw,qx,qy,qz,X,Y`.
//!
//! t is seconds since the first observation, c the camera centre (world, m), q the
//! camera-to-world rotation as a unit quaternion (w, x, y, z), (X, Y) the normalized image
//! point. Every value is written with Rust's shortest round-trip formatting, so a file
//! written here reads back bit for bit.

use std::fmt;
use std::io::{self, Write};
use std::path::{Path, PathBuf};

use firmware::estimate::observation::check_sequence;
use firmware::estimate::{EstimateError, Observation};
use nalgebra::{Quaternion, UnitQuaternion, Vector2, Vector3};

use crate::files::{ReadError, SizeLimit, read_bounded};

/// The column names, in order; the header line is exactly these joined by commas.
pub const COLUMNS: [&str; 10] = ["t", "cx", "cy", "cz", "qw", "qx", "qy", "qz", "X", "Y"];

/// A quaternion whose norm is further than this from 1 is an error, not a rounding.
pub const UNIT_TOLERANCE: f64 = 1e-6;

/// The largest observation file read: about 80 000 sightings, ten minutes of a 130 fps
/// camera.
pub const MAX_FILE: SizeLimit = SizeLimit { kind: "an observation file", bytes: 16 << 20 };

/// Within this of 1, ‖q‖² is unit to rounding: normalizing again would only move its last
/// bits, so the bits are kept (which makes write → read exact).
const UNIT_ROUNDING: f64 = 4.0 * f64::EPSILON;

/// What is wrong with an observation file, and where (lines and columns are 1-based).
#[derive(Debug)]
pub enum CsvErrorKind {
    /// The file could not be read, or is larger than [`MAX_FILE`].
    Read(ReadError),
    /// No header and no data.
    Empty,
    /// A line is not UTF-8 text.
    NotUtf8 {
        /// The line.
        line: usize,
    },
    /// The first line holds numbers, not the header.
    MissingHeader,
    /// The header has the wrong number of columns.
    HeaderColumnCount {
        /// Columns found.
        found: usize,
    },
    /// A header column has the wrong name.
    HeaderName {
        /// The column.
        column: usize,
        /// The name found there.
        found: String,
    },
    /// A blank line with data after it (only trailing blank lines are allowed).
    BlankLine {
        /// The line.
        line: usize,
    },
    /// A data line has the wrong number of fields.
    FieldCount {
        /// The line.
        line: usize,
        /// Fields found.
        found: usize,
    },
    /// A field does not parse as a number.
    NotANumber {
        /// The line.
        line: usize,
        /// The column.
        column: usize,
        /// The field's text.
        found: String,
    },
    /// A field is NaN or infinite.
    NonFinite {
        /// The line.
        line: usize,
        /// The column.
        column: usize,
        /// The field's text.
        found: String,
    },
    /// The quaternion's norm is not 1 (within [`UNIT_TOLERANCE`]).
    NotUnitQuaternion {
        /// The line.
        line: usize,
        /// Its norm.
        norm: f64,
    },
    /// The firmware rejects the sequence (time negative or going backwards).
    Sequence {
        /// The line of the offending observation.
        line: usize,
        /// The firmware's verdict.
        error: EstimateError,
    },
}

impl CsvErrorKind {
    /// The line the problem is on, if it is on one.
    pub fn line(&self) -> Option<usize> {
        match self {
            Self::Read(_) | Self::Empty => None,
            Self::MissingHeader | Self::HeaderColumnCount { .. } | Self::HeaderName { .. } => Some(1),
            Self::NotUtf8 { line }
            | Self::BlankLine { line }
            | Self::FieldCount { line, .. }
            | Self::NotANumber { line, .. }
            | Self::NonFinite { line, .. }
            | Self::NotUnitQuaternion { line, .. }
            | Self::Sequence { line, .. } => Some(*line),
        }
    }
}

/// The header name of a 1-based column.
fn column_name(column: usize) -> &'static str {
    COLUMNS.get(column.wrapping_sub(1)).copied().unwrap_or("?")
}

/// `column N (name)` for a 1-based column.
fn column_label(column: usize) -> String {
    format!("column {column} ({})", column_name(column))
}

impl fmt::Display for CsvErrorKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let header = COLUMNS.join(",");
        match self {
            Self::Read(e) => write!(f, "{e}"),
            Self::Empty => write!(f, "empty file (expected the header `{header}`)"),
            Self::NotUtf8 { .. } => write!(f, "not UTF-8 text"),
            Self::MissingHeader => write!(f, "missing header: expected `{header}`, found a line of numbers"),
            Self::HeaderColumnCount { found } => {
                write!(f, "header has {found} columns, expected {} (`{header}`)", COLUMNS.len())
            }
            Self::HeaderName { column, found } => {
                write!(f, "header column {column}: expected `{}`, found `{found}`", column_name(*column))
            }
            Self::BlankLine { .. } => {
                write!(f, "blank line before more data (only trailing blank lines are allowed)")
            }
            Self::FieldCount { found, .. } => write!(f, "{found} fields, expected {}", COLUMNS.len()),
            Self::NotANumber { column, found, .. } => {
                write!(f, "{}: expected a number, found {found:?}", column_label(*column))
            }
            Self::NonFinite { column, found, .. } => {
                write!(f, "{}: expected a finite number, found {found:?}", column_label(*column))
            }
            Self::NotUnitQuaternion { norm, .. } => write!(
                f,
                "columns 5-8 (qw,qx,qy,qz): quaternion norm {norm} is not 1 (tolerance {UNIT_TOLERANCE:e})"
            ),
            Self::Sequence { error: EstimateError::OutOfOrder { index: 0, t_s, .. }, .. } => {
                write!(
                    f,
                    "{}: t = {t_s} s is negative (times count from the first observation)",
                    column_label(1)
                )
            }
            Self::Sequence { error: EstimateError::OutOfOrder { t_s, previous_s, .. }, .. } => {
                write!(f, "{}: t = {t_s} s is before the previous line's t = {previous_s} s", column_label(1))
            }
            Self::Sequence { error, .. } => write!(f, "{error}"),
        }
    }
}

/// A bad observation file: `FILE:LINE: problem`.
#[derive(Debug)]
pub struct CsvError {
    /// The file, as the user named it.
    pub path: PathBuf,
    /// What is wrong.
    pub kind: CsvErrorKind,
}

impl fmt::Display for CsvError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.kind.line() {
            Some(line) => write!(f, "{}:{line}: {}", self.path.display(), self.kind),
            None => write!(f, "{}: {}", self.path.display(), self.kind),
        }
    }
}

impl std::error::Error for CsvError {}

/// Reads and checks the observation file at `path`.
pub fn read_observations(path: &Path) -> Result<Vec<Observation>, CsvError> {
    let error = |kind| CsvError { path: path.to_path_buf(), kind };
    let bytes = read_bounded(path, MAX_FILE).map_err(|e| error(CsvErrorKind::Read(e)))?;
    parse_observations(&bytes).map_err(error)
}

/// Parses observation-file contents (LF or CRLF line endings).
pub fn parse_observations(bytes: &[u8]) -> Result<Vec<Observation>, CsvErrorKind> {
    let mut lines = Vec::new();
    for (i, raw) in bytes.split(|&b| b == b'\n').enumerate() {
        let raw = raw.strip_suffix(b"\r").unwrap_or(raw);
        let text = std::str::from_utf8(raw).map_err(|_| CsvErrorKind::NotUtf8 { line: i + 1 })?;
        lines.push(text);
    }
    // Trailing blank lines (including the empty piece after the final newline) are allowed.
    while lines.last().is_some_and(|l| l.is_empty()) {
        lines.pop();
    }
    let (header, data) = lines.split_first().ok_or(CsvErrorKind::Empty)?;
    check_header(header)?;

    let mut observations = Vec::with_capacity(data.len());
    for (i, text) in data.iter().enumerate() {
        observations.push(parse_line(i + 2, text)?);
    }
    // Line k + 2 holds observation k.
    check_sequence(&observations).map_err(|error| {
        let index = match error {
            EstimateError::OutOfOrder { index, .. } | EstimateError::NonFiniteObservation { index, .. } => {
                index
            }
            // check_sequence reports nothing else; the first line is the best guess.
            _ => 0,
        };
        CsvErrorKind::Sequence { line: index + 2, error }
    })?;
    Ok(observations)
}

/// The header must be exactly [`COLUMNS`].
fn check_header(header: &str) -> Result<(), CsvErrorKind> {
    let names: Vec<&str> = header.split(',').collect();
    if names.iter().all(|n| n.parse::<f64>().is_ok()) {
        return Err(CsvErrorKind::MissingHeader);
    }
    if names.len() != COLUMNS.len() {
        return Err(CsvErrorKind::HeaderColumnCount { found: names.len() });
    }
    match names.iter().zip(COLUMNS).position(|(found, want)| *found != want) {
        Some(i) => Err(CsvErrorKind::HeaderName { column: i + 1, found: names[i].to_string() }),
        None => Ok(()),
    }
}

/// One data line into an observation; the quaternion is normalized if slightly off.
fn parse_line(line: usize, text: &str) -> Result<Observation, CsvErrorKind> {
    if text.is_empty() {
        return Err(CsvErrorKind::BlankLine { line });
    }
    let fields: Vec<&str> = text.split(',').collect();
    if fields.len() != COLUMNS.len() {
        return Err(CsvErrorKind::FieldCount { line, found: fields.len() });
    }
    let mut v = [0.0; 10];
    for (i, (field, value)) in fields.iter().zip(v.iter_mut()).enumerate() {
        let column = i + 1;
        let x: f64 =
            field.parse().map_err(|_| CsvErrorKind::NotANumber { line, column, found: field.to_string() })?;
        if !x.is_finite() {
            return Err(CsvErrorKind::NonFinite { line, column, found: field.to_string() });
        }
        *value = x;
    }
    let q = Quaternion::new(v[4], v[5], v[6], v[7]);
    let norm_sq = q.norm_squared();
    let norm = libm::sqrt(norm_sq);
    // Finite: every field was checked above.
    if libm::fabs(norm - 1.0) > UNIT_TOLERANCE {
        return Err(CsvErrorKind::NotUnitQuaternion { line, norm });
    }
    let r = if libm::fabs(norm_sq - 1.0) <= UNIT_ROUNDING {
        UnitQuaternion::new_unchecked(q)
    } else {
        UnitQuaternion::new_normalize(q)
    };
    Ok(Observation { t_s: v[0], c: Vector3::new(v[1], v[2], v[3]), r, s: Vector2::new(v[8], v[9]) })
}

/// Writes `observations` in the format [`parse_observations`] reads.
pub fn write_observations(out: &mut impl Write, observations: &[Observation]) -> io::Result<()> {
    writeln!(out, "{}", COLUMNS.join(","))?;
    for o in observations {
        let q = o.r.quaternion();
        writeln!(
            out,
            "{},{},{},{},{},{},{},{},{},{}",
            o.t_s, o.c.x, o.c.y, o.c.z, q.w, q.i, q.j, q.k, o.s.x, o.s.y
        )?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    const HEADER: &str = "t,cx,cy,cz,qw,qx,qy,qz,X,Y\n";
    const ROW0: &str = "0,0,1,0.8,1,0,0,0,0.01,-0.02\n";
    const ROW1: &str = "0.01,0.001,1,0.8,1,0,0,0,0.011,-0.021\n";

    fn parse(text: &str) -> Result<Vec<Observation>, CsvErrorKind> {
        parse_observations(text.as_bytes())
    }

    #[test]
    fn a_good_file_parses_with_lf_crlf_and_trailing_blank_lines() {
        let lf = format!("{HEADER}{ROW0}{ROW1}");
        let obs = parse(&lf).unwrap();
        assert_eq!(obs.len(), 2);
        assert_eq!(obs[1].t_s, 0.01);
        assert_eq!(obs[1].c, Vector3::new(0.001, 1.0, 0.8));
        assert_eq!(obs[1].s, Vector2::new(0.011, -0.021));
        assert_eq!(parse(&lf.replace('\n', "\r\n")).unwrap(), obs);
        assert_eq!(parse(&format!("{lf}\n\r\n\n")).unwrap(), obs);
        let no_final_newline = lf.trim_end();
        assert_eq!(parse(no_final_newline).unwrap(), obs);
        assert!(parse(HEADER).unwrap().is_empty());
    }

    #[test]
    fn empty_file() {
        assert!(matches!(parse(""), Err(CsvErrorKind::Empty)));
        assert!(matches!(parse("\n\r\n"), Err(CsvErrorKind::Empty)));
    }

    #[test]
    fn wrong_or_missing_header_names_what_differs() {
        assert!(matches!(parse(ROW0), Err(CsvErrorKind::MissingHeader)));
        let e = parse(&format!("t,cx,cy,cz,qw,qx,qy,qz,x,Y\n{ROW0}")).unwrap_err();
        assert!(matches!(&e, CsvErrorKind::HeaderName { column: 9, found } if found == "x"), "{e:?}");
        assert_eq!(e.to_string(), "header column 9: expected `X`, found `x`");
        let e = parse(&format!("t,cx,cy,cz,qw,qx,qy,qz,X\n{ROW0}")).unwrap_err();
        assert!(matches!(e, CsvErrorKind::HeaderColumnCount { found: 9 }));
        assert!(matches!(
            parse("t ,cx,cy,cz,qw,qx,qy,qz,X,Y\n"),
            Err(CsvErrorKind::HeaderName { column: 1, .. })
        ));
    }

    #[test]
    fn wrong_number_of_fields() {
        let e = parse(&format!("{HEADER}{ROW0}0.01,0,1,0.8,1,0,0,0,0.01\n")).unwrap_err();
        assert!(matches!(e, CsvErrorKind::FieldCount { line: 3, found: 9 }), "{e:?}");
        let e = parse(&format!("{HEADER}{ROW0},\n")).unwrap_err();
        assert!(matches!(e, CsvErrorKind::FieldCount { line: 3, .. }), "{e:?}");
    }

    #[test]
    fn blank_line_inside_the_data() {
        let e = parse(&format!("{HEADER}{ROW0}\n{ROW1}")).unwrap_err();
        assert!(matches!(e, CsvErrorKind::BlankLine { line: 3 }), "{e:?}");
    }

    #[test]
    fn not_a_number_names_line_and_column() {
        let e = parse(&format!("{HEADER}{ROW0}0.01,0,1,0.8,abc,0,0,0,0.01,0.02\n")).unwrap_err();
        assert!(
            matches!(&e, CsvErrorKind::NotANumber { line: 3, column: 5, found } if found == "abc"),
            "{e:?}"
        );
        let err = CsvError { path: "OBS.csv".into(), kind: e };
        assert_eq!(err.to_string(), r#"OBS.csv:3: column 5 (qw): expected a number, found "abc""#);
        // Empty fields and padded numbers are not numbers either.
        assert!(matches!(
            parse(&format!("{HEADER}0,,1,0.8,1,0,0,0,0,0\n")),
            Err(CsvErrorKind::NotANumber { column: 2, .. })
        ));
        assert!(matches!(
            parse(&format!("{HEADER}0, 0,1,0.8,1,0,0,0,0,0\n")),
            Err(CsvErrorKind::NotANumber { column: 2, .. })
        ));
    }

    #[test]
    fn non_finite_numbers() {
        for bad in ["NaN", "inf", "-inf", "infinity", "1e400"] {
            let e = parse(&format!("{HEADER}{ROW0}0.01,0,1,0.8,1,0,0,0,{bad},0.02\n")).unwrap_err();
            assert!(
                matches!(&e, CsvErrorKind::NonFinite { line: 3, column: 9, found } if found == bad),
                "{e:?}"
            );
        }
    }

    #[test]
    fn quaternions_must_be_unit_and_are_normalized_when_nearly() {
        let e = parse(&format!("{HEADER}0,0,1,0.8,1.00001,0,0,0,0,0\n")).unwrap_err();
        assert!(matches!(e, CsvErrorKind::NotUnitQuaternion { line: 2, .. }), "{e:?}");
        assert!(matches!(
            parse(&format!("{HEADER}0,0,1,0.8,0,0,0,0,0,0\n")),
            Err(CsvErrorKind::NotUnitQuaternion { .. })
        ));
        let obs = parse(&format!("{HEADER}0,0,1,0.8,0.6000004,0,0.8,0,0,0\n")).unwrap();
        let q = obs[0].r.quaternion();
        assert!((q.norm() - 1.0).abs() < 1e-15);
        assert!((q.w - 0.6).abs() < 1e-6 && (q.j - 0.8).abs() < 1e-6);
    }

    #[test]
    fn time_going_backwards_or_negative_names_the_line() {
        let e = parse(&format!("{HEADER}{ROW1}{ROW0}")).unwrap_err();
        assert!(
            matches!(
                e,
                CsvErrorKind::Sequence { line: 3, error: EstimateError::OutOfOrder { index: 1, .. } }
            ),
            "{e:?}"
        );
        assert_eq!(e.to_string(), "column 1 (t): t = 0 s is before the previous line's t = 0.01 s");
        let e = parse(&format!("{HEADER}-0.5,0,1,0.8,1,0,0,0,0,0\n")).unwrap_err();
        assert!(matches!(e, CsvErrorKind::Sequence { line: 2, .. }), "{e:?}");
        // Equal times are allowed, as in the firmware's buffer.
        assert_eq!(parse(&format!("{HEADER}{ROW0}{ROW0}")).unwrap().len(), 2);
    }

    #[test]
    fn not_utf8() {
        let mut bytes = format!("{HEADER}{ROW0}").into_bytes();
        bytes.extend_from_slice(b"0.1,\xff\n");
        assert!(matches!(parse_observations(&bytes), Err(CsvErrorKind::NotUtf8 { line: 3 })));
    }

    #[test]
    fn a_missing_file_is_named() {
        let e = read_observations(Path::new("/nonexistent/eyecatch/obs.csv")).unwrap_err();
        assert!(matches!(e.kind, CsvErrorKind::Read(_)));
        assert!(e.to_string().starts_with("/nonexistent/eyecatch/obs.csv: cannot read"), "{e}");
    }

    /// A value with any sign, exponent or class (including −0.0 and subnormals).
    fn wild(rng: &mut ChaCha8Rng) -> f64 {
        match rng.random_range(0..6) {
            0 => -0.0,
            1 => f64::from_bits(rng.random_range(1..1u64 << 52)),
            2 => -f64::from_bits(rng.random_range(1..1u64 << 52)),
            3 => rng.random::<f64>() * 1e300,
            _ => (rng.random::<f64>() - 0.5) * 10.0,
        }
    }

    #[test]
    fn written_observations_read_back_bit_identical() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let mut t = 0.0;
        let mut observations = Vec::new();
        for k in 0..500 {
            t += match k % 3 {
                0 => 0.0,
                1 => f64::from_bits(rng.random_range(1..1u64 << 52)),
                _ => rng.random::<f64>(),
            };
            let axis =
                Vector3::new(rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5);
            let mut r = UnitQuaternion::from_scaled_axis(axis * 6.0);
            if k % 7 == 0 {
                // Exact zeros with either sign and a subnormal in the quaternion too.
                r = UnitQuaternion::new_unchecked(Quaternion::new(-1.0, -0.0, 5e-324, 0.0));
            }
            let t_s = if k == 0 { -0.0 } else { t };
            observations.push(Observation {
                t_s,
                c: Vector3::new(wild(&mut rng), wild(&mut rng), wild(&mut rng)),
                r,
                s: Vector2::new(wild(&mut rng), wild(&mut rng)),
            });
        }
        let mut bytes = Vec::new();
        write_observations(&mut bytes, &observations).unwrap();
        let back = parse_observations(&bytes).unwrap();
        assert_eq!(back.len(), observations.len());
        let bits = |o: &Observation| {
            let q = o.r.quaternion();
            [o.t_s, o.c.x, o.c.y, o.c.z, q.w, q.i, q.j, q.k, o.s.x, o.s.y].map(f64::to_bits)
        };
        for (a, b) in observations.iter().zip(&back) {
            assert_eq!(bits(a), bits(b));
        }
    }
}
