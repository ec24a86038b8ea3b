//! A borrowed camera frame: the pixels of one exposure of a region of interest.
//!
//! Coordinates: a frame covers sensor pixels [offset_x, offset_x + width) ×
//! [offset_y, offset_y + height); every position the vision code reports is a sensor
//! (full-image) pixel coordinate, pixel centres at integers.

use serde::{Deserialize, Serialize};

/// Largest accepted frame side, px.
pub const MAX_FRAME_SIDE: u32 = 8192;

/// A Bayer colour-filter mosaic, named by its top-left 2×2 cell.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum BayerPattern {
    /// R G / G B
    Rggb,
    /// B G / G R
    Bggr,
    /// G R / B G
    Grbg,
    /// G B / R G
    Gbrg,
}

/// Colour channel of a mosaic cell.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Channel {
    /// Red filter.
    Red,
    /// Green filter.
    Green,
    /// Blue filter.
    Blue,
}

impl BayerPattern {
    /// The pattern seen from a window starting (dx, dy) pixels into this one: an odd offset
    /// in x swaps the columns of the 2×2 cell, an odd offset in y its rows.
    pub fn shifted(self, dx: u32, dy: u32) -> Self {
        use BayerPattern::*;
        let flip_x = |p| match p {
            Rggb => Grbg,
            Grbg => Rggb,
            Bggr => Gbrg,
            Gbrg => Bggr,
        };
        let flip_y = |p| match p {
            Rggb => Gbrg,
            Gbrg => Rggb,
            Bggr => Grbg,
            Grbg => Bggr,
        };
        let p = if dx % 2 == 1 { flip_x(self) } else { self };
        if dy % 2 == 1 { flip_y(p) } else { p }
    }

    /// The filter colour at (x, y) of a mosaic with this pattern at (0, 0).
    pub fn channel(self, x: u32, y: u32) -> Channel {
        use BayerPattern::*;
        let (odd_x, odd_y) = (x % 2 == 1, y % 2 == 1);
        // Red's position in the 2×2 cell; blue is diagonal to it; the rest is green.
        let red = match self {
            Rggb => (false, false),
            Grbg => (true, false),
            Gbrg => (false, true),
            Bggr => (true, true),
        };
        if (odd_x, odd_y) == red {
            Channel::Red
        } else if (odd_x != red.0) && (odd_y != red.1) {
            Channel::Blue
        } else {
            Channel::Green
        }
    }
}

/// How a frame's bytes encode its pixels.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PixelFormat {
    /// 3 bytes per pixel, R G B.
    Rgb8,
    /// 3 bytes per pixel, B G R.
    Bgr8,
    /// 4 bytes per 2 pixels, Y0 U Y1 V (BT.601, limited range): UVC cameras.
    Yuyv,
    /// 1 byte per pixel, a colour-filter mosaic; the pattern is the *sensor's*, at sensor
    /// pixel (0, 0) — the frame's own phase follows from its offset.
    Bayer8(BayerPattern),
}

impl PixelFormat {
    /// Bytes a row of `width` pixels needs.
    pub fn row_bytes(self, width: u32) -> usize {
        let w = width as usize;
        match self {
            Self::Rgb8 | Self::Bgr8 => 3 * w,
            Self::Yuyv => 2 * w,
            Self::Bayer8(_) => w,
        }
    }

    /// The format of a V4L2 / GenICam FourCC code, or an error naming it.
    pub fn from_fourcc(code: [u8; 4]) -> Result<Self, FrameError> {
        use BayerPattern::*;
        Ok(match &code {
            b"RGB3" => Self::Rgb8,
            b"BGR3" => Self::Bgr8,
            b"YUYV" => Self::Yuyv,
            b"RGGB" => Self::Bayer8(Rggb),
            b"BA81" => Self::Bayer8(Bggr),
            b"GRBG" => Self::Bayer8(Grbg),
            b"GBRG" => Self::Bayer8(Gbrg),
            _ => return Err(FrameError::UnknownFormat { fourcc: code }),
        })
    }
}

/// Why a frame was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FrameError {
    /// Width or height is 0 or above [`MAX_FRAME_SIDE`].
    BadSize {
        /// Width, px.
        width: u32,
        /// Height, px.
        height: u32,
    },
    /// The stride is shorter than a row.
    BadStride {
        /// Bytes per row given.
        stride: usize,
        /// Bytes a row needs.
        row_bytes: usize,
    },
    /// YUYV needs an even width (and an even x offset: chroma is shared by pixel pairs).
    OddYuyv {
        /// Width, px.
        width: u32,
        /// Offset x, px.
        offset_x: u32,
    },
    /// The buffer ends before the last row does.
    BufferTooShort {
        /// Bytes given.
        len: usize,
        /// Bytes needed.
        needed: usize,
    },
    /// The frame extends past the sensor.
    OutsideSensor {
        /// Offset x + width, px.
        right: u32,
        /// Offset y + height, px.
        bottom: u32,
    },
    /// A FourCC that names no format eyecatch reads.
    UnknownFormat {
        /// The code.
        fourcc: [u8; 4],
    },
}

/// One exposure: borrowed pixels plus where and when they were taken.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Frame<'a> {
    data: &'a [u8],
    width: u32,
    height: u32,
    stride: usize,
    format: PixelFormat,
    offset_x: u32,
    offset_y: u32,
    t_mid_exposure_ns: u64,
}

impl<'a> Frame<'a> {
    /// A checked frame view. `offset` is where the frame's pixel (0, 0) lies on a sensor
    /// of `sensor` (width, height) pixels.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        data: &'a [u8],
        width: u32,
        height: u32,
        stride: usize,
        format: PixelFormat,
        offset: (u32, u32),
        sensor: (u32, u32),
        t_mid_exposure_ns: u64,
    ) -> Result<Self, FrameError> {
        if width == 0 || height == 0 || width > MAX_FRAME_SIDE || height > MAX_FRAME_SIDE {
            return Err(FrameError::BadSize { width, height });
        }
        let row_bytes = format.row_bytes(width);
        if stride < row_bytes {
            return Err(FrameError::BadStride { stride, row_bytes });
        }
        if format == PixelFormat::Yuyv && (width % 2 == 1 || offset.0 % 2 == 1) {
            return Err(FrameError::OddYuyv { width, offset_x: offset.0 });
        }
        // Rows are at most MAX_FRAME_SIDE and strides are usize: no overflow on 64 bits,
        // but checked so a 32-bit target reports instead of wrapping.
        let needed = stride
            .checked_mul(height as usize - 1)
            .and_then(|b| b.checked_add(row_bytes))
            .ok_or(FrameError::BufferTooShort { len: data.len(), needed: usize::MAX })?;
        if data.len() < needed {
            return Err(FrameError::BufferTooShort { len: data.len(), needed });
        }
        // Past u32::MAX is past any sensor.
        let (right, bottom) = (offset.0.checked_add(width), offset.1.checked_add(height));
        if right.is_none_or(|r| r > sensor.0) || bottom.is_none_or(|b| b > sensor.1) {
            let (right, bottom) = (right.unwrap_or(u32::MAX), bottom.unwrap_or(u32::MAX));
            return Err(FrameError::OutsideSensor { right, bottom });
        }
        Ok(Self {
            data,
            width,
            height,
            stride,
            format,
            offset_x: offset.0,
            offset_y: offset.1,
            t_mid_exposure_ns,
        })
    }

    /// Width, px.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Height, px.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// Sensor pixel of the frame's (0, 0).
    pub fn offset(&self) -> (u32, u32) {
        (self.offset_x, self.offset_y)
    }

    /// Pixel format.
    pub fn format(&self) -> PixelFormat {
        self.format
    }

    /// Middle of the exposure, ns of the controller's monotonic clock.
    pub fn t_mid_exposure_ns(&self) -> u64 {
        self.t_mid_exposure_ns
    }

    /// The bytes of row `y` (frame coordinates), exactly `row_bytes` long.
    pub fn row(&self, y: u32) -> &'a [u8] {
        let start = y as usize * self.stride;
        // In bounds by construction: y < height and the buffer holds every row.
        self.data.get(start..start + self.format.row_bytes(self.width)).unwrap_or(&[])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SENSOR: (u32, u32) = (500, 375);

    #[test]
    fn bad_frames_are_named() {
        let buf = [0u8; 100];
        let new = |w, h, stride, f, off| Frame::new(&buf, w, h, stride, f, off, SENSOR, 0);
        assert_eq!(
            new(0, 5, 30, PixelFormat::Rgb8, (0, 0)),
            Err(FrameError::BadSize { width: 0, height: 5 })
        );
        assert_eq!(
            new(10, 3, 29, PixelFormat::Rgb8, (0, 0)),
            Err(FrameError::BadStride { stride: 29, row_bytes: 30 })
        );
        assert_eq!(
            new(10, 4, 30, PixelFormat::Rgb8, (0, 0)),
            Err(FrameError::BufferTooShort { len: 100, needed: 120 })
        );
        assert_eq!(
            new(5, 2, 10, PixelFormat::Yuyv, (0, 0)),
            Err(FrameError::OddYuyv { width: 5, offset_x: 0 })
        );
        assert_eq!(
            new(10, 3, 10, PixelFormat::Bayer8(BayerPattern::Rggb), (495, 0)),
            Err(FrameError::OutsideSensor { right: 505, bottom: 3 })
        );
        assert!(new(10, 3, 30, PixelFormat::Rgb8, (490, 372)).is_ok());
        // Found by fuzzing (vision_frame): the right edge saturated at u32::MAX and passed.
        let huge = Frame::new(&buf, 10, 3, 30, PixelFormat::Rgb8, (u32::MAX - 4, 0), (u32::MAX, 9), 0);
        assert_eq!(huge, Err(FrameError::OutsideSensor { right: u32::MAX, bottom: 3 }));
        assert_eq!(PixelFormat::from_fourcc(*b"MJPG"), Err(FrameError::UnknownFormat { fourcc: *b"MJPG" }));
    }

    #[test]
    fn an_odd_offset_flips_the_bayer_phase() {
        use BayerPattern::*;
        for p in [Rggb, Bggr, Grbg, Gbrg] {
            for (dx, dy) in [(0, 0), (1, 0), (0, 1), (1, 1), (3, 2)] {
                // The colour at window (x, y) is the sensor's at (x + dx, y + dy).
                let q = p.shifted(dx, dy);
                for (x, y) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                    assert_eq!(q.channel(x, y), p.channel(x + dx, y + dy), "{p:?} shifted by ({dx}, {dy})");
                }
            }
            assert_eq!(p.shifted(1, 1).shifted(1, 1), p);
        }
        assert_eq!(Rggb.channel(0, 0), Channel::Red);
        assert_eq!(Rggb.channel(1, 1), Channel::Blue);
        assert_eq!(Rggb.channel(1, 0), Channel::Green);
    }
}
