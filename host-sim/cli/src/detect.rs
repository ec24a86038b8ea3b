//! `eyecatch detect`: the firmware's ball detector on PNG frames, one JSON line each.
//!
//! The firmware sees only a frame view; decoding happens here. Each file is searched
//! whole (in the detector's tiles) or within `--roi`, independently of the others.

use std::fmt;
use std::io::Write;
use std::path::{Path, PathBuf};

use firmware::camera::Intrinsics;
use firmware::config::ConfigError;
use firmware::vision::{Detector, Frame, FrameError, Miss, PixelFormat, VisionConfig, VisionError, Window};
use serde::Serialize;

use crate::error::CliError;
use crate::output::write_json_line;
use host_sim::files::calibration::load_calibration;
use host_sim::files::config_file::load_or_default;
use host_sim::files::image_io::{ImageIoErrorKind, read_png};

/// What `eyecatch detect` needs.
#[derive(Debug)]
pub struct DetectRequest<'a> {
    /// Config file with `[vision]` and `[camera]`.
    pub config: Option<&'a Path>,
    /// A ROS camera_info or OpenCV calibration file, overriding `[camera]`.
    pub camera: Option<&'a Path>,
    /// The window to search, sensor pixels.
    pub roi: Option<Window>,
    /// The frames.
    pub frames: &'a [PathBuf],
}

/// One frame's line.
#[derive(Debug, PartialEq, Serialize)]
pub struct DetectionJson {
    /// The frame file.
    pub file: String,
    /// Whether a ball was found.
    pub found: bool,
    /// Pixel centroid, u right (only when found).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub u: Option<f64>,
    /// Pixel centroid, v down.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub v: Option<f64>,
    /// Normalized, undistorted, bias-corrected X.
    #[serde(rename = "X", skip_serializing_if = "Option::is_none")]
    pub x: Option<f64>,
    /// Normalized Y.
    #[serde(rename = "Y", skip_serializing_if = "Option::is_none")]
    pub y: Option<f64>,
    /// Blob area, px.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub area: Option<u32>,
    /// Why not found.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reason: Option<String>,
    /// A frame that could not be searched: `FILE: problem`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
}

impl DetectionJson {
    fn miss(file: &Path, reason: &str, error: Option<String>) -> Self {
        Self {
            file: file.display().to_string(),
            found: false,
            u: None,
            v: None,
            x: None,
            y: None,
            area: None,
            reason: Some(reason.into()),
            error,
        }
    }
}

/// The reason string of a miss (stable, snake_case).
fn miss_reason(m: Miss) -> &'static str {
    match m {
        Miss::NoBallPixels => "no_ball_pixels",
        Miss::NoBallLikeBlob => "no_ball_like_blob",
        Miss::Clutter => "clutter",
        Miss::OutsideLens => "outside_lens",
    }
}

/// Why a frame could not be searched at all; it fails alone, the others go on.
#[derive(Debug)]
enum FrameFailure {
    /// Not a readable PNG, or beyond the PNG limits.
    Unreadable(ImageIoErrorKind),
    /// Another size than the calibrated sensor's.
    WrongSize {
        /// The image's, px.
        image: (u32, u32),
        /// The camera's, px.
        camera: (u32, u32),
    },
    /// The firmware refused the lens made for this image (without a calibration).
    Camera(ConfigError),
    /// The decoded image made no valid frame.
    Frame(FrameError),
}

impl FrameFailure {
    /// The line's `reason`.
    fn reason(&self) -> &'static str {
        match self {
            Self::Unreadable(_) => "unreadable",
            Self::WrongSize { .. } => "wrong_size",
            Self::Camera(_) | Self::Frame(_) => "unsupported_image",
        }
    }
}

impl fmt::Display for FrameFailure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Unreadable(e) => write!(f, "{e}"),
            Self::WrongSize { image, camera } => write!(
                f,
                "the image is {}×{} px but the camera is calibrated for {}×{}",
                image.0, image.1, camera.0, camera.1
            ),
            Self::Camera(e) => write!(f, "{e}"),
            Self::Frame(e) => write!(f, "not a valid frame: {e:?}"),
        }
    }
}

/// Detects in every frame; a frame that cannot be searched gets a `found: false` line
/// naming the problem, and the command exits 2 after the others.
pub fn run(request: &DetectRequest<'_>, out: &mut impl Write) -> Result<(), CliError> {
    let file = load_or_default(request.config)?;
    let calibrated = match request.camera {
        Some(path) => Some(load_calibration(path).map_err(CliError::Calibration)?),
        None => request.config.map(|_| file.camera),
    };
    let mut failed = 0;
    for path in request.frames {
        let line = detect_one(&file.vision, calibrated, request.roi, path).unwrap_or_else(|e| {
            failed += 1;
            DetectionJson::miss(path, e.reason(), Some(format!("{}: {e}", path.display())))
        });
        write_json_line(out, &line).map_err(CliError::Stdout)?;
    }
    if failed > 0 { Err(CliError::FailedFrames { failed, total: request.frames.len() }) } else { Ok(()) }
}

/// The line of one frame, searched with a fresh detector.
fn detect_one(
    vision: &VisionConfig,
    calibrated: Option<Intrinsics>,
    roi: Option<Window>,
    path: &Path,
) -> Result<DetectionJson, FrameFailure> {
    let image = read_png(path).map_err(|e| FrameFailure::Unreadable(e.kind))?;
    let (w, h) = (image.width(), image.height());
    // Without a calibration, the paper's lens centred on this image.
    let intrinsics = calibrated.unwrap_or(Intrinsics {
        width_px: w,
        height_px: h,
        cx_px: (f64::from(w) - 1.0) / 2.0,
        cy_px: (f64::from(h) - 1.0) / 2.0,
        ..Intrinsics::default()
    });
    let camera = (intrinsics.width_px, intrinsics.height_px);
    if camera != (w, h) {
        return Err(FrameFailure::WrongSize { image: (w, h), camera });
    }
    let mut detector = Detector::new(vision, &intrinsics).map_err(FrameFailure::Camera)?;
    let frame = Frame::new(image.data(), w, h, 3 * w as usize, PixelFormat::Rgb8, (0, 0), (w, h), 0)
        .map_err(FrameFailure::Frame)?;
    Ok(match detector.detect(&frame, roi) {
        Err(VisionError::WindowOutsideFrame { .. }) => DetectionJson::miss(path, "roi_outside_image", None),
        Err(e) => DetectionJson::miss(path, &format!("{e:?}"), None),
        Ok(report) => match report.ball {
            Ok(d) => DetectionJson {
                file: path.display().to_string(),
                found: true,
                u: Some(d.u_px),
                v: Some(d.v_px),
                x: Some(d.s.x),
                y: Some(d.s.y),
                area: Some(d.area_px),
                reason: None,
                error: None,
            },
            Err(m) => DetectionJson::miss(path, miss_reason(m), None),
        },
    })
}

/// Parses `x,y,w,h`.
pub fn parse_roi(text: &str) -> Result<Window, String> {
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    let [x, y, width, height] = parts.as_slice() else {
        return Err(format!("expected x,y,w,h (four integers), found {text:?}"));
    };
    let int = |s: &str, name: &str| {
        s.parse::<u32>().map_err(|_| format!("{name} must be a non-negative integer, found {s:?}"))
    };
    let roi = Window { x: int(x, "x")?, y: int(y, "y")?, width: int(width, "w")?, height: int(height, "h")? };
    if roi.width == 0 || roi.height == 0 {
        return Err("w and h must be at least 1".into());
    }
    Ok(roi)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rois_parse_and_bad_ones_are_explained() {
        assert_eq!(parse_roi("10, 20,150,150"), Ok(Window { x: 10, y: 20, width: 150, height: 150 }));
        assert!(parse_roi("10,20,150").unwrap_err().contains("four integers"));
        assert!(parse_roi("10,-2,150,150").unwrap_err().contains("y must be"));
        assert!(parse_roi("1,2,0,5").is_err());
    }
}
