use super::*;

/// What ROS's `camera_calibration` writes (`camera_calibration_parsers`), with the
/// numbers of a real wide-angle lens.
const ROS: &str = "\
image_width: 640
image_height: 480
camera_name: narrow_stereo
camera_matrix:
  rows: 3
  cols: 3
  data: [503.2119, 0.0, 321.0457, 0.0, 505.8830, 238.7725, 0.0, 0.0, 1.0]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [-0.283408, 0.0739591, 0.00019359, 1.76187e-05, 0.0]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1, 0, 0, 0, 1, 0, 0, 0, 1]
projection_matrix:
  rows: 3
  cols: 4
  data: [403.6, 0, 325.0, 0, 0, 446.9, 239.2, 0, 0, 0, 1, 0]
";

fn ros_intrinsics() -> Intrinsics {
    Intrinsics {
        width_px: 640,
        height_px: 480,
        fx_px: 503.2119,
        fy_px: 505.8830,
        cx_px: 321.0457,
        cy_px: 238.7725,
        k1: -0.283408,
        k2: 0.0739591,
        p1: 0.00019359,
        p2: 1.76187e-05,
        k3: 0.0,
    }
}

/// What OpenCV's calibration sample writes through `cv::FileStorage`.
const OPENCV: &str = "\
%YAML:1.0
---
calibration_time: \"Wed 08 Jun 2016 09:42:15 AM CEST\"
nframes: 21
image_width: 500
image_height: 375
board_width: 9
board_height: 6
square_size: 2.5e-02
flags: 0
camera_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 4.0124716e+02, 0., 2.4951207e+02, 0., 4.0287513e+02,
       1.8703110e+02, 0., 0., 1. ]
distortion_coefficients: !!opencv-matrix
   rows: 5
   cols: 1
   dt: d
   data: [ -2.8031447e-01, 9.0345612e-02, 1.0027e-03, -4.9913e-04,
       -1.0211786e-02 ]
avg_reprojection_error: 2.3812e-01
per_view_reprojection_errors: !!opencv-matrix
   rows: 3
   cols: 1
   dt: f
   data: [ 2.1e-01, 2.5e-01,
       2.4e-01 ]
extrinsic_parameters: !!opencv-matrix
   rows: 1
   cols: 6
   dt: d
   data: [ -1.1e-01, 2.3e-01, 3.1e+00, 4.5e+00, 1.2e+00,
       2.7e+01 ]
";

fn opencv_intrinsics() -> Intrinsics {
    Intrinsics {
        width_px: 500,
        height_px: 375,
        fx_px: 401.24716,
        fy_px: 402.87513,
        cx_px: 249.51207,
        cy_px: 187.03110,
        k1: -0.28031447,
        k2: 0.090345612,
        p1: 1.0027e-03,
        p2: -4.9913e-04,
        k3: -1.0211786e-02,
    }
}

#[test]
fn a_ros_camera_info_file_is_read() {
    assert_eq!(parse_calibration(ROS).unwrap(), ros_intrinsics());
    // CRLF line endings, a comment, and rational_polynomial with k4 = k5 = k6 = 0.
    let variant = ROS
        .replace("plumb_bob", "rational_polynomial  # from the 8-coefficient model")
        .replace("cols: 5", "cols: 8")
        .replace("0.0]\nrect", "0.0, 0.0, 0.0, 0.0]\nrect")
        .replace('\n', "\r\n");
    assert_eq!(parse_calibration(&variant).unwrap(), ros_intrinsics());
}

#[test]
fn an_opencv_file_storage_file_is_read() {
    assert_eq!(parse_calibration(OPENCV).unwrap(), opencv_intrinsics());
    // dist_coeffs, 4 coefficients (k3 = 0), one line each.
    let four = OPENCV.replace(
            "distortion_coefficients: !!opencv-matrix\n   rows: 5\n   cols: 1\n   dt: d\n   data: [ -2.8031447e-01, \
             9.0345612e-02, 1.0027e-03, -4.9913e-04,\n       -1.0211786e-02 ]",
            "dist_coeffs: !!opencv-matrix\n   rows: 1\n   cols: 4\n   dt: d\n   data: [ -2.8031447e-01, 9.0345612e-02, \
             1.0027e-03, -4.9913e-04 ]",
        );
    assert_ne!(four, OPENCV);
    assert_eq!(parse_calibration(&four).unwrap(), Intrinsics { k3: 0.0, ..opencv_intrinsics() });
    // 14 coefficients, the extras all 0.
    let fourteen = OPENCV
        .replace("rows: 5\n", "rows: 14\n")
        .replace("-1.0211786e-02 ]", "-1.0211786e-02, 0., 0., 0.,\n       0., 0., 0., 0., 0., 0. ]");
    assert_eq!(parse_calibration(&fourteen).unwrap(), opencv_intrinsics());
}

#[test]
fn block_sequences_flow_mappings_and_quotes_are_read() {
    let text = "\
# hand camera
\"image_width\": 640
image_height: '480'
camera_matrix: {rows: 3, cols: 3,
  data: [503.2119, 0, 321.0457, 0, 505.8830, 238.7725, 0, 0, 1]}
distortion_model: \"plumb_bob\"
distortion_coefficients:
  rows: 1
  cols: 5
  data:
  - -0.283408
  - 0.0739591
  - 0.00019359
  - 1.76187e-05
  - 0
";
    assert_eq!(parse_calibration(text).unwrap(), ros_intrinsics());
}

/// The error of `text`, as a file `cal.yaml` would report it.
fn message(text: &str) -> String {
    let e = parse_calibration(text).unwrap_err();
    CalibrationError { path: "cal.yaml".into(), kind: CalibrationErrorKind::Parse(e) }.to_string()
}

#[test]
fn missing_keys_are_named() {
    assert_eq!(message(&ROS.replace("image_height: 480\n", "")), "cal.yaml: key `image_height`: missing");
    assert_eq!(
        message(&OPENCV.replace("camera_matrix:", "camera_matrx:")),
        "cal.yaml: key `camera_matrix`: missing"
    );
    assert_eq!(
        message(&ROS.replace("distortion_coefficients:", "distortion:")),
        "cal.yaml: key `distortion_coefficients`: missing"
    );
    let no_data =
        ROS.replace("  data: [503.2119, 0.0, 321.0457, 0.0, 505.8830, 238.7725, 0.0, 0.0, 1.0]\n", "");
    assert_eq!(message(&no_data), "cal.yaml:4: key `camera_matrix.data`: missing");
    assert_eq!(message(&format!("{ROS}image_width: 640\n")), "cal.yaml:21: key `image_width`: appears twice");
}

#[test]
fn wrong_matrix_sizes_are_errors() {
    let eight = ROS.replace(", 0.0, 0.0, 1.0]", ", 0.0, 1.0]");
    assert_eq!(
        message(&eight),
        "cal.yaml:4: key `camera_matrix`: rows × cols = 3 × 3, but `data` has 8 numbers"
    );
    let three_by_four = OPENCV.replace("rows: 3\n   cols: 3", "rows: 1\n   cols: 9");
    assert_eq!(
        message(&three_by_four),
        "cal.yaml:11: key `camera_matrix`: expected a 3 × 3 matrix, found 1 × 9 with 9 numbers"
    );
    let six = OPENCV.replace("rows: 5\n", "rows: 6\n").replace("-1.0211786e-02 ]", "-1.0211786e-02, 0. ]");
    assert_eq!(
        message(&six),
        "cal.yaml:17: key `distortion_coefficients`: expected a vector of 4, 5, 8, 12 or 14 coefficients, \
             found 6 × 1 with 6 numbers"
    );
    // Four numbers, but as a 2 × 2 matrix: not a coefficient vector.
    let square = OPENCV.replace(
            "rows: 5\n   cols: 1\n   dt: d\n   data: [ -2.8031447e-01, 9.0345612e-02, 1.0027e-03, -4.9913e-04,\n       \
             -1.0211786e-02 ]",
            "rows: 2\n   cols: 2\n   dt: d\n   data: [ -2.8e-01, 9.0e-02, 1.0e-03, -4.9e-04 ]",
        );
    assert_ne!(square, OPENCV);
    assert_eq!(
        message(&square),
        "cal.yaml:17: key `distortion_coefficients`: expected a vector of 4, 5, 8, 12 or 14 coefficients, \
             found 2 × 2 with 4 numbers"
    );
}

#[test]
fn bad_numbers_are_named_with_their_line() {
    let text = OPENCV.replace("1.8703110e+02", "1.87O3110e+02");
    assert_eq!(
        message(&text),
        "cal.yaml:16: key `camera_matrix.data`: expected a finite number, found \"1.87O3110e+02\""
    );
    assert_eq!(
        message(&ROS.replace("image_width: 640", "image_width: 640.5")),
        "cal.yaml:1: key `image_width`: expected a non-negative integer, found \"640.5\""
    );
    assert_eq!(
        message(&ROS.replace("-0.283408", ".nan")),
        "cal.yaml:12: key `distortion_coefficients.data`: expected a finite number, found \".nan\""
    );
    assert_eq!(
        message(&ROS.replace("-0.283408", "nan")),
        "cal.yaml:12: key `distortion_coefficients.data`: expected a finite number, found \"nan\""
    );
}

#[test]
fn what_the_lens_model_cannot_represent_is_refused() {
    let skewed = ROS.replace("[503.2119, 0.0,", "[503.2119, 0.8,");
    assert_eq!(
        message(&skewed),
        "cal.yaml:7: key `camera_matrix.data`: the skew K₁₂ must be 0 (the lens model has none), found 0.8"
    );
    let not_k = ROS.replace("0.0, 0.0, 1.0]", "0.0, 0.0, 2.0]");
    assert_eq!(message(&not_k), "cal.yaml:7: key `camera_matrix.data`: K₃₃ must be 1, found 2");
    let fisheye = ROS.replace("plumb_bob", "equidistant");
    assert!(
        message(&fisheye).starts_with("cal.yaml:8: key `distortion_model`: distortion model \"equidistant\""),
        "{}",
        message(&fisheye)
    );
    let rational = ROS
        .replace("plumb_bob", "rational_polynomial")
        .replace("cols: 5", "cols: 8")
        .replace("0.0]\nrect", "0.0, 0.0, 0.002, 0.0]\nrect");
    assert_eq!(
        message(&rational),
        "cal.yaml:12: key `distortion_coefficients.data`: k5 = 0.002: the lens model has only k1 k2 p1 p2 k3, \
             so every further coefficient must be 0"
    );
}

#[test]
fn out_of_range_values_name_the_key_they_came_from() {
    assert_eq!(
        message(&ROS.replace("image_width: 640", "image_width: 0")),
        "cal.yaml:1: key `image_width`: config field `camera.width_px`: must be in 1..=8192"
    );
    assert_eq!(
        message(&ROS.replace("[503.2119,", "[-503.2119,")),
        "cal.yaml:4: key `camera_matrix`: config field `camera.fx_px`: must be in [0.04, 100] × width_px (a 170° to 0.6° field of view)"
    );
}

#[test]
fn syntax_errors_have_a_line() {
    assert_eq!(
        message(&ROS.replace("[503.2119, 0.0, 321.0457,", "[503.2119, 0.0 321.0457,")),
        "cal.yaml:7: key `camera_matrix.data`: expected a finite number, found \"0.0 321.0457\""
    );
    assert_eq!(
        message(&ROS.replace("[503.2119, 0.0, 321.0457,", "[503.2119, 0.0, [321.0457],")),
        "cal.yaml:7: key `camera_matrix.data`: expected a finite number, found \"a collection or nothing\""
    );
    assert_eq!(
        message(&ROS.replace("[503.2119, 0.0, 321.0457,", "[503.2119, 0.0, {a: 1} 2,")),
        "cal.yaml:7: expected `,` or `]`"
    );
    assert_eq!(message(&ROS.replace("0.0, 0.0, 1.0]", "0.0, 0.0, 1.0")), "cal.yaml:7: unclosed `[` or `{`");
    assert_eq!(
        message(&ROS.replace("camera_name: narrow", "camera_name narrow")),
        "cal.yaml:3: expected `key: value`"
    );
    assert_eq!(
        message(&ROS.replace("  cols: 3\n  data", "    cols: 3\n  data")),
        "cal.yaml:6: unexpected indented line after a value"
    );
    assert_eq!(
        message(&ROS.replace("  cols: 3\n  data", " cols: 3\n  data")),
        "cal.yaml:6: inconsistent indentation"
    );
    assert_eq!(
        message(&ROS.replace("  rows: 3\n  cols: 3\n  data: [503", "\trows: 3\n  cols: 3\n  data: [503")),
        "cal.yaml:5: a tab in the indentation (YAML indents with spaces)"
    );
    assert_eq!(message(""), "cal.yaml: key `image_width`: missing");
    let e = CalibrationError {
        path: "gone.yaml".into(),
        kind: CalibrationErrorKind::Read(crate::files::ReadError::Io(std::io::Error::from(
            std::io::ErrorKind::NotFound,
        ))),
    };
    assert!(e.to_string().starts_with("gone.yaml: cannot read"), "{e}");
}

#[test]
fn the_camera_table_parses_back_to_the_same_intrinsics() {
    #[derive(serde::Deserialize)]
    struct CameraTable {
        camera: Intrinsics,
    }
    let intrinsics = parse_calibration(OPENCV).unwrap();
    let text = camera_toml(&intrinsics).unwrap();
    assert!(text.starts_with("[camera]\nwidth_px = 500\nheight_px = 375\n"), "{text}");
    let back: CameraTable = toml::from_str(&text).unwrap();
    assert_eq!(back.camera, intrinsics);
}

#[test]
fn a_file_on_disk_is_named_in_its_errors() {
    let dir = std::env::temp_dir().join(format!("eyecatch-calibration-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let good = dir.join("ost.yaml");
    std::fs::write(&good, ROS).unwrap();
    assert_eq!(load_calibration(&good).unwrap(), ros_intrinsics());
    let bad = dir.join("bad.yaml");
    std::fs::write(&bad, ROS.replace("plumb_bob", "fisheye")).unwrap();
    let e = load_calibration(&bad).unwrap_err();
    assert!(e.to_string().starts_with(&format!("{}:8: key `distortion_model`", bad.display())), "{e}");
    std::fs::remove_dir_all(dir).unwrap();
}

/// 30 000 nested `[` in a 60 KB file overflowed the reader's stack (the process aborted):
/// nesting is bounded, and the error names the line.
#[test]
fn deep_nesting_is_an_error_naming_its_line_not_a_crash() {
    let deep = |n: usize| ROS.replace("data: [503.2119,", &format!("data: {}503.2119,", "[".repeat(n)));
    assert_eq!(message(&deep(30_000)), "cal.yaml:7: collections nested more than 16 deep");
    assert_eq!(message(&deep(17)), "cal.yaml:7: collections nested more than 16 deep");
    // Within the bound the reader goes on, to the next problem: the brackets left open.
    assert_eq!(message(&deep(16)), "cal.yaml:7: unclosed `[` or `{`");
}
