//! RGB from every frame format: RGB8 and BGR8 as they are, YUYV through BT.601
//! limited-range integer coefficients, Bayer mosaics by a bilinear demosaic that mirrors
//! the frame's edges.

use crate::vision::frame::{BayerPattern, Frame, PixelFormat};

/// Writes the RGB of n frame pixels of row `y` (frame coordinates), every `step`-th from
/// x0, into `out`. Bayer mosaics are demosaiced bilinearly, mirroring the frame's edges.
pub(crate) fn row_rgb(frame: &Frame<'_>, y: u32, x0: u32, step: usize, out: &mut [[u8; 3]]) {
    let row = frame.row(y);
    let (x0, step) = (x0 as usize, step.max(1));
    match frame.format() {
        PixelFormat::Rgb8 => {
            for (px, c) in out.iter_mut().zip(interleaved(row, x0, step)) {
                *px = [c[0], c[1], c[2]];
            }
        }
        PixelFormat::Bgr8 => {
            for (px, c) in out.iter_mut().zip(interleaved(row, x0, step)) {
                *px = [c[2], c[1], c[0]];
            }
        }
        PixelFormat::Yuyv => {
            for (i, px) in out.iter_mut().enumerate() {
                let x = x0 + step * i;
                let pair = x & !1;
                let (y_, u, v) = match (row.get(2 * x), row.get(2 * pair + 1), row.get(2 * pair + 3)) {
                    (Some(&y_), Some(&u), Some(&v)) => (y_, u, v),
                    _ => (0, 128, 128),
                };
                *px = yuv_to_rgb(y_, u, v);
            }
        }
        PixelFormat::Bayer8(sensor) => {
            let (ox, oy) = frame.offset();
            let pattern = sensor.shifted(ox, oy);
            // Neighbours beyond an edge are mirrored about the edge pixel, which keeps the
            // mosaic's colour sites (replication would not).
            let h = frame.height();
            let up = frame.row(if y > 0 { y - 1 } else { 1.min(h - 1) });
            let down = frame.row(if y + 1 < h { y + 1 } else { y.saturating_sub(1) });
            demosaic_row(pattern, y, [up, row, down], x0, step, out);
        }
    }
}

/// The 3-byte pixels of an interleaved row, every `step`-th from pixel x0.
pub(super) fn interleaved(row: &[u8], x0: usize, step: usize) -> impl Iterator<Item = &[u8; 3]> {
    row.get(3 * x0..).unwrap_or(&[]).chunks(3 * step.max(1)).filter_map(|c| c.first_chunk())
}

/// BT.601 limited-range YCbCr to RGB, integer (×256) coefficients.
#[inline]
pub(super) fn yuv_to_rgb(y: u8, u: u8, v: u8) -> [u8; 3] {
    let c = 298 * (i32::from(y) - 16);
    let d = i32::from(u) - 128;
    let e = i32::from(v) - 128;
    let clamp = |x: i32| ((x + 128) >> 8).clamp(0, 255) as u8;
    [clamp(c + 409 * e), clamp(c - 100 * d - 208 * e), clamp(c + 516 * d)]
}

/// Bilinear demosaic of one row: each missing colour is the mean of the nearest sites of
/// that colour (2 or 4 of them), with the frame's edges mirrored. The site's colour
/// follows from the parities of x and y against the red site's. Interior pixels take a
/// fast path over 3×3 windows; the two edge columns, and every-`step`-th-pixel sampling,
/// take the general one.
fn demosaic_row(
    pattern: BayerPattern,
    y: u32,
    rows: [&[u8]; 3],
    x0: usize,
    step: usize,
    out: &mut [[u8; 3]],
) {
    let [up, mid, down] = rows;
    let n = mid.len();
    let span = step * out.len().saturating_sub(1) + 1;
    if n == 0 || up.len() != n || down.len() != n || x0 + span > n {
        // Rows of a checked frame always have its width; anything else reads as black.
        out.fill([0; 3]);
        return;
    }
    let (red_x, red_y) = match pattern {
        BayerPattern::Rggb => (0, 0),
        BayerPattern::Grbg => (1, 0),
        BayerPattern::Gbrg => (0, 1),
        BayerPattern::Bggr => (1, 1),
    };
    let red_row = y as usize % 2 == red_y;
    // The colour at a site from its 3×3 neighbourhood [up, mid, down] × [left, here, right].
    let site = |x: usize, u: [u16; 3], m: [u16; 3], d: [u16; 3]| -> [u8; 3] {
        let here = m[1];
        let horizontal = (m[0] + m[2]).div_ceil(2);
        let vertical = (u[1] + d[1]).div_ceil(2);
        let cross = (u[1] + d[1] + m[0] + m[2] + 2) / 4;
        let diagonal = (u[0] + u[2] + d[0] + d[2] + 2) / 4;
        let [r, g, b] = match (red_row, x % 2 == red_x) {
            (true, true) => [here, cross, diagonal],
            (false, false) => [diagonal, cross, here],
            // A green site on a red row has red left and right, blue above and below.
            (true, false) => [horizontal, here, vertical],
            (false, true) => [vertical, here, horizontal],
        };
        [r as u8, g as u8, b as u8]
    };
    let last = n - 1;
    let end = x0 + out.len();
    let (lo, hi) = (x0.max(1).min(end), end.min(last).max(x0.max(1).min(end)));
    // Edge columns: neighbours mirrored about the edge pixel.
    let general = |x: usize| {
        let l = if x > 0 { x - 1 } else { 1.min(last) };
        let r = if x < last { x + 1 } else { x.saturating_sub(1) };
        let at = |row: &[u8]| [row[l], row[x], row[r]].map(u16::from);
        site(x, at(up), at(mid), at(down))
    };
    if step > 1 {
        for (i, px) in out.iter_mut().enumerate() {
            *px = general(x0 + step * i);
        }
        return;
    }
    for x in (x0..lo).chain(hi..end) {
        out[x - x0] = general(x);
    }
    if lo < hi {
        let span = lo - 1..hi + 1;
        let neighbourhoods =
            up[span.clone()].windows(3).zip(mid[span.clone()].windows(3)).zip(down[span].windows(3));
        for (k, (px, ((u, m), d))) in out[lo - x0..hi - x0].iter_mut().zip(neighbourhoods).enumerate() {
            let w = |s: &[u8]| [u16::from(s[0]), u16::from(s[1]), u16::from(s[2])];
            *px = site(lo + k, w(u), w(m), w(d));
        }
    }
}
