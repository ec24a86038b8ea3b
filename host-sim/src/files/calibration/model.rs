//! What both layouts mean: their keys read into an [`Intrinsics`], the camera matrix and
//! the distortion checked against what the firmware's lens model can represent.

use firmware::camera::Intrinsics;

use super::yaml::{Value, entries, integer, number, optional, required, split_lines, value_of};
use super::{ParseError, Problem, error};

/// Keys that may hold the camera matrix.
const CAMERA_MATRIX_KEYS: [&str; 2] = ["camera_matrix", "cameraMatrix"];
/// Keys that may hold the distortion coefficients.
const DISTORTION_KEYS: [&str; 3] = ["distortion_coefficients", "dist_coeffs", "distCoeffs"];
/// Names of OpenCV's coefficients after k3, in order.
const EXTRA_COEFFICIENTS: [&str; 9] = ["k4", "k5", "k6", "s1", "s2", "s3", "s4", "tau_x", "tau_y"];
/// Largest |skew| / fx, |K₂₁|, |K₃₁|, |K₃₂|, |K₃₃ − 1| read as exactly 0 (or 1): the
/// print precision of calibration tools, far below any real skew.
const MATRIX_TOLERANCE: f64 = 1e-9;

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
