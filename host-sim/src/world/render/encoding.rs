//! A region of interest of a rendered image in a camera's byte format: RGB8, BGR8, YUYV
//! or Bayer8, ready for the firmware's [`Frame::new`].

use firmware::vision::Window;
use firmware::vision::frame::{BayerPattern, Frame, FrameError, PixelFormat};

use super::{RenderError, RgbImage};

/// A region of interest in a camera's byte format, with everything [`Frame::new`] needs.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct EncodedFrame {
    /// The bytes, `stride` per row.
    pub data: Vec<u8>,
    /// Width, px.
    pub width: u32,
    /// Height, px.
    pub height: u32,
    /// Bytes per row.
    pub stride: usize,
    /// The encoding (a Bayer pattern is the sensor's, at sensor pixel (0, 0)).
    pub format: PixelFormat,
    /// Sensor pixel of the frame's (0, 0).
    pub offset: (u32, u32),
    /// Sensor size (width, height), px.
    pub sensor: (u32, u32),
}

impl EncodedFrame {
    /// The firmware's checked view of these bytes, exposed at `t_mid_exposure_ns`.
    pub fn frame(&self, t_mid_exposure_ns: u64) -> Result<Frame<'_>, FrameError> {
        Frame::new(
            &self.data,
            self.width,
            self.height,
            self.stride,
            self.format,
            self.offset,
            self.sensor,
            t_mid_exposure_ns,
        )
    }
}

/// BT.601 limited range, 8 bit: Y = 16 + (65.481 R + 128.553 G + 24.966 B)/255 and
/// Cb, Cr = 128 + (…)/255 with R, G, B in DN; returns (Y, Cb, Cr) unrounded.
fn ycbcr(c: &[u8]) -> (f64, f64, f64) {
    let [r, g, b] = [0, 1, 2].map(|i| c.get(i).copied().map_or(0.0, f64::from) / 255.0);
    (
        16.0 + 65.481 * r + 128.553 * g + 24.966 * b,
        128.0 - 37.797 * r - 74.203 * g + 112.0 * b,
        128.0 + 112.0 * r - 93.786 * g - 18.214 * b,
    )
}

fn byte(v: f64) -> u8 {
    libm::round(v.clamp(0.0, 255.0)) as u8
}

/// The channel (0 R, 1 G, 2 B) of sensor pixel (x, y) under `pattern`, named by its
/// top-left 2×2 cell: R G / G B for `Rggb`, and so on.
fn bayer_channel(pattern: BayerPattern, x: u32, y: u32) -> usize {
    // Red's place in the cell; blue is diagonal to it; the other two are green.
    let red = match pattern {
        BayerPattern::Rggb => (0, 0),
        BayerPattern::Grbg => (1, 0),
        BayerPattern::Gbrg => (0, 1),
        BayerPattern::Bggr => (1, 1),
    };
    match ((x % 2 == red.0), (y % 2 == red.1)) {
        (true, true) => 0,
        (false, false) => 2,
        _ => 1,
    }
}

/// Crops `roi` out of `image` (the full sensor) and encodes it as a camera delivers it:
/// RGB8, BGR8, YUYV (BT.601 limited range; the two pixels of a pair share the average of
/// their chroma) or Bayer8, where the pattern is the sensor's at sensor pixel (0, 0), so a
/// crop at an odd offset starts on another phase ([`BayerPattern::shifted`]).
pub fn encode(image: &RgbImage, format: PixelFormat, roi: Window) -> Result<EncodedFrame, RenderError> {
    let right = roi.x.checked_add(roi.width);
    let bottom = roi.y.checked_add(roi.height);
    let inside = matches!((right, bottom), (Some(r), Some(b)) if r <= image.width && b <= image.height);
    if roi.width == 0 || roi.height == 0 || !inside {
        return Err(RenderError::Roi { roi, width: image.width, height: image.height });
    }
    if format == PixelFormat::Yuyv && (roi.x % 2 == 1 || roi.width % 2 == 1) {
        return Err(RenderError::OddYuyv { roi });
    }
    let stride = format.row_bytes(roi.width);
    let mut data = Vec::with_capacity(stride * roi.height as usize);
    for y in roi.y..roi.y + roi.height {
        let row = image.row(y);
        let pixels = row.get(3 * roi.x as usize..3 * (roi.x + roi.width) as usize).unwrap_or(&[]);
        match format {
            PixelFormat::Rgb8 => data.extend_from_slice(pixels),
            PixelFormat::Bgr8 => {
                for p in pixels.chunks_exact(3) {
                    data.extend(p.iter().rev());
                }
            }
            PixelFormat::Yuyv => {
                for pair in pixels.chunks_exact(6) {
                    let (y0, cb0, cr0) = ycbcr(&pair[..3]);
                    let (y1, cb1, cr1) = ycbcr(&pair[3..]);
                    data.extend([byte(y0), byte(0.5 * (cb0 + cb1)), byte(y1), byte(0.5 * (cr0 + cr1))]);
                }
            }
            PixelFormat::Bayer8(pattern) => {
                for (p, x) in pixels.chunks_exact(3).zip(roi.x..) {
                    data.push(p.get(bayer_channel(pattern, x, y)).copied().unwrap_or(0));
                }
            }
        }
    }
    Ok(EncodedFrame {
        data,
        width: roi.width,
        height: roi.height,
        stride,
        format,
        offset: (roi.x, roi.y),
        sensor: (image.width, image.height),
    })
}
