//! `eyecatch detect`: the firmware's ball detector on PNG frames, one JSON line each.
//!
//! The firmware sees only a frame view; decoding happens here. Each file is searched
//! whole (in the detector's tiles) or within `--roi`, independently of the others.

use std::io::Write;
use std::path::{Path, PathBuf};

use firmware::camera::Intrinsics;
use firmware::vision::{Detector, Frame, Miss, PixelFormat, VisionError, Window};
use serde::Serialize;

use crate::error::CliError;
use crate::output::write_json_line;
use host_sim::files::calibration::load_calibration;
use host_sim::files::config_file::load_or_default;
use host_sim::files::image_io::read_png;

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
}

impl DetectionJson {
    fn miss(file: &Path, reason: String) -> Self {
        Self {
            file: file.display().to_string(),
            found: false,
            u: None,
            v: None,
            x: None,
            y: None,
            area: None,
            reason: Some(reason),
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

/// Detects in every frame; a frame that cannot be read gets a `found: false` line with
/// the reason and makes the command exit 2 after the others.
pub fn run(request: &DetectRequest<'_>, out: &mut impl Write) -> Result<(), CliError> {
    let file = load_or_default(request.config)?;
    let calibrated = match request.camera {
        Some(path) => Some(load_calibration(path).map_err(CliError::Calibration)?),
        None => request.config.map(|_| file.camera),
    };
    let mut unreadable = 0;
    for path in request.frames {
        let line = match read_png(path) {
            Err(e) => {
                unreadable += 1;
                DetectionJson::miss(path, format!("unreadable: {}", e.kind))
            }
            Ok(image) => {
                let (w, h) = (image.width(), image.height());
                // Without a calibration, the paper's lens centred on this image.
                let intrinsics = calibrated.unwrap_or(Intrinsics {
                    width_px: w,
                    height_px: h,
                    cx_px: (f64::from(w) - 1.0) / 2.0,
                    cy_px: (f64::from(h) - 1.0) / 2.0,
                    ..Intrinsics::default()
                });
                if (intrinsics.width_px, intrinsics.height_px) != (w, h) {
                    return Err(CliError::ImageSize {
                        path: path.clone(),
                        image: (w, h),
                        camera: (intrinsics.width_px, intrinsics.height_px),
                    });
                }
                let mut detector = Detector::new(&file.vision, &intrinsics).map_err(CliError::Firmware)?;
                let frame =
                    Frame::new(image.data(), w, h, 3 * w as usize, PixelFormat::Rgb8, (0, 0), (w, h), 0)
                        .map_err(|e| CliError::Frame { path: path.clone(), error: e })?;
                match detector.detect(&frame, request.roi) {
                    Err(VisionError::WindowOutsideFrame { .. }) => {
                        DetectionJson::miss(path, "roi_outside_image".into())
                    }
                    Err(e) => DetectionJson::miss(path, format!("{e:?}")),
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
                        },
                        Err(m) => DetectionJson::miss(path, miss_reason(m).into()),
                    },
                }
            }
        };
        write_json_line(out, &line).map_err(CliError::Stdout)?;
    }
    if unreadable > 0 { Err(CliError::UnreadableFrames { count: unreadable }) } else { Ok(()) }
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
