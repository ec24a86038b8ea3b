//! Where the region of interest goes on the sensor, and copying it out of a full frame.

use std::vec::Vec;

use firmware::vision::{PixelFormat, Window};

/// A full sensor frame as the device delivers it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SensorLayout {
    /// Width, px.
    pub width: u32,
    /// Height, px.
    pub height: u32,
    /// Bytes from one row to the next (V4L2 `bytesperline`), ≥ the row's bytes.
    pub stride: usize,
    /// Pixel format.
    pub format: PixelFormat,
}

impl SensorLayout {
    /// A layout with rows packed tightly.
    pub fn packed(width: u32, height: u32, format: PixelFormat) -> Self {
        Self { width, height, stride: format.row_bytes(width), format }
    }

    /// Bytes a whole frame needs: the last row need not be padded to the stride.
    pub fn frame_bytes(&self) -> usize {
        let rows = self.height.saturating_sub(1) as usize;
        self.stride.saturating_mul(rows).saturating_add(self.format.row_bytes(self.width))
    }
}

/// The window of `roi` (width, height) pixels centred on `requested`, inside a sensor of
/// `sensor` pixels. The size is clamped to the sensor; for YUYV (chroma shared by pixel
/// pairs) the width is rounded down to even, at least 2, and x down to even. A window
/// reaching past an edge is shifted inside; the centre rounds towards the top left.
pub fn place_window(requested: Window, roi: (u32, u32), sensor: (u32, u32), format: PixelFormat) -> Window {
    let yuyv = format == PixelFormat::Yuyv;
    let mut width = roi.0.min(sensor.0).max(1);
    if yuyv {
        width = (width & !1).max(2).min(sensor.0 & !1);
    }
    let height = roi.1.min(sensor.1).max(1);
    // Twice the requested centre minus the size, halved: the left edge without rounding
    // the centre first; i64 so a window near the origin goes negative instead of wrapping.
    let start = |at: u32, len: u32, size: u32, limit: u32| -> u32 {
        let left = (2 * i64::from(at) + i64::from(len) - i64::from(size)).div_euclid(2);
        let max = i64::from(limit.saturating_sub(size));
        u32::try_from(left.clamp(0, max)).unwrap_or(0)
    };
    let mut x = start(requested.x, requested.width, width, sensor.0);
    if yuyv {
        x &= !1;
    }
    let y = start(requested.y, requested.height, height, sensor.1);
    Window { x, y, width, height }
}

/// Why a crop was not made: the frame is short (a truncated or corrupt buffer), or the
/// window is not inside it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CropError {
    /// The buffer holds fewer bytes than the window's last row needs.
    Short {
        /// Bytes given.
        len: usize,
        /// Bytes needed.
        needed: usize,
    },
    /// The window reaches past the sensor, or splits a YUYV pixel pair.
    Outside,
}

/// Copies `window` out of a full frame `src` of `layout` into `dst` (replaced; rows packed
/// tightly, so the stride is `format.row_bytes(window.width)`).
pub fn crop_into(
    src: &[u8],
    layout: &SensorLayout,
    window: Window,
    dst: &mut Vec<u8>,
) -> Result<(), CropError> {
    let format = layout.format;
    let right = window.x.checked_add(window.width).ok_or(CropError::Outside)?;
    let bottom = window.y.checked_add(window.height).ok_or(CropError::Outside)?;
    let odd_yuyv = format == PixelFormat::Yuyv && (window.x % 2 == 1 || window.width % 2 == 1);
    if window.width == 0 || window.height == 0 || right > layout.width || bottom > layout.height || odd_yuyv {
        return Err(CropError::Outside);
    }
    let row = format.row_bytes(window.width);
    let skip = format.row_bytes(window.x);
    let last_start = layout.stride.saturating_mul(bottom as usize - 1).saturating_add(skip);
    let needed = last_start.saturating_add(row);
    if src.len() < needed || layout.stride < format.row_bytes(layout.width) {
        return Err(CropError::Short { len: src.len(), needed });
    }
    dst.clear();
    dst.reserve(row * window.height as usize);
    for y in window.y..bottom {
        let start = y as usize * layout.stride + skip;
        // In bounds: checked against the last row above.
        dst.extend_from_slice(src.get(start..start + row).unwrap_or_default());
    }
    Ok(())
}
