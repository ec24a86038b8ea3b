//! Pixels to colour classes: RGB from every frame format, and the HLS test of a colour
//! class, in integer arithmetic without a division per pixel.
//!
//! By part: `hls` (a pixel's hue, lightness and saturation, and a colour class's test; paper
//! Sec. II), `lanes` (that test 16 pixels at a time, for RGB and BGR rows) and `formats`
//! (RGB from YUYV and Bayer). Here: [`Classifier`], both classes' tests fused over a
//! window's rows, and its pre-test of 2×2 cells.

use super::config::MAX_WINDOW_WIDTH;
use super::frame::{Channel, Frame, PixelFormat};
use super::mask::{CELL_WORDS, Mask};
use super::roi::Window;

mod formats;
mod hls;
mod lanes;

pub(crate) use formats::row_rgb;
pub(crate) use hls::{ColourTest, HlsPixel};

use formats::interleaved;
use hls::SCALE;
use lanes::{CHUNK, LaneTest, classify_chunk, deinterleave, store_chunk};

/// Both colour classes' tests fused for the per-pixel hot loop: one table load decides
/// lightness and saturation for both, and the hue is worked out only for pixels that pass.
pub(crate) struct Classifier<'t> {
    tests: [&'t ColourTest; 2],
    /// Per max: (lo, hi − lo) of the chroma d for the ball and the glove, so that
    /// d ∈ [lo, hi] is one unsigned compare, d − lo ≤ hi − lo; empty is (256, 0).
    chroma: [[u16; 4]; 256],
    /// Both tests in the form of [`classify_chunk`], if their hue windows have one (else
    /// every pixel takes the table path).
    lanes: Option<[LaneTest; 2]>,
}

impl<'t> Classifier<'t> {
    pub(crate) fn new(ball: &'t ColourTest, glove: &'t ColourTest) -> Self {
        let span = |(lo, hi): (u8, u8)| if lo <= hi { (u16::from(lo), u16::from(hi - lo)) } else { (256, 0) };
        let mut chroma = [[0; 4]; 256];
        for ((c, &b), &g) in chroma.iter_mut().zip(&ball.chroma).zip(&glove.chroma) {
            let ((bl, bs), (gl, gs)) = (span(b), span(g));
            *c = [bl, bs, gl, gs];
        }
        let lanes = LaneTest::new(ball).zip(LaneTest::new(glove)).map(<[_; 2]>::from);
        Self { tests: [ball, glove], chroma, lanes }
    }

    /// Sets bit x of `ball` and `glove` (window rows of whole words) for each pixel of
    /// `pixels` in the class.
    #[inline]
    fn classify(
        &self,
        pixels: impl Iterator<Item = [u8; 3]>,
        x_start: usize,
        ball: &mut [u64],
        glove: &mut [u64],
    ) {
        // The mask words being filled: (index, ball bits, glove bits), stored when full.
        let store = |(i, b, g): (usize, u64, u64), ball: &mut [u64], glove: &mut [u64]| {
            if let (Some(wb), Some(wg)) = (ball.get_mut(i), glove.get_mut(i)) {
                *wb |= b;
                *wg |= g;
            }
        };
        let mut words = (x_start / 64, 0, 0);
        for (x, [r, g, b]) in (x_start..).zip(pixels) {
            if x / 64 != words.0 {
                store(words, ball, glove);
                words = (x / 64, 0, 0);
            }
            let (max, min) = (r.max(g).max(b), r.min(g).min(b));
            let d = u16::from(max - min);
            let [bl, bs, gl, gs] = self.chroma[usize::from(max)];
            let (in_ball, in_glove) = (d.wrapping_sub(bl) <= bs, d.wrapping_sub(gl) <= gs);
            if in_ball || in_glove {
                let p = HlsPixel::of_extremes(max, min).with_hue(r, g, b);
                let hit =
                    |admitted: bool, test: &ColourTest| u64::from(admitted & test.admits_hue(&p)) << (x % 64);
                words.1 |= hit(in_ball, self.tests[0]);
                words.2 |= hit(in_glove, self.tests[1]);
            }
        }
        store(words, ball, glove);
    }

    /// [`Self::classify`] of `count` pixels of an interleaved row, every `step`-th from x0,
    /// red at byte R and blue at byte B of each: in lanes at steps 1 (the RoI, the hot path)
    /// and 2 (sampled windows), else pixel by pixel.
    #[allow(clippy::too_many_arguments)]
    #[inline]
    fn classify_interleaved<const R: usize, const B: usize>(
        &self,
        row: &[u8],
        x0: usize,
        step: usize,
        count: usize,
        x_start: usize,
        ball: &mut [u64],
        glove: &mut [u64],
    ) {
        let bytes = row.get(3 * x0..).unwrap_or(&[]);
        match (step, &self.lanes) {
            (0 | 1, Some(lanes)) => {
                self.classify_chunks::<R, B, 1>(lanes, bytes, count, x_start, ball, glove)
            }
            (2, Some(lanes)) => self.classify_chunks::<R, B, 2>(lanes, bytes, count, x_start, ball, glove),
            _ => self.classify_pixels::<R, B>(bytes, step, count, x_start, ball, glove),
        }
    }

    /// [`Self::classify_interleaved`] of every S-th pixel of `bytes`, [`CHUNK`] at a time in
    /// lanes; the pixels after the last whole chunk one by one.
    #[inline]
    fn classify_chunks<const R: usize, const B: usize, const S: usize>(
        &self,
        lanes: &[LaneTest; 2],
        bytes: &[u8],
        count: usize,
        x_start: usize,
        ball: &mut [u64],
        glove: &mut [u64],
    ) {
        let mut done = 0;
        for c in bytes.chunks_exact(3 * S * CHUNK).take(count / CHUNK) {
            store_chunk(x_start + done, classify_chunk(lanes, deinterleave::<R, B, S>(c)), ball, glove);
            done += CHUNK;
        }
        let rest = bytes.get(3 * S * done..).unwrap_or(&[]);
        self.classify_pixels::<R, B>(rest, S, count - done, x_start + done, ball, glove)
    }

    /// [`Self::classify_interleaved`] pixel by pixel.
    #[inline]
    fn classify_pixels<const R: usize, const B: usize>(
        &self,
        bytes: &[u8],
        step: usize,
        count: usize,
        x_start: usize,
        ball: &mut [u64],
        glove: &mut [u64],
    ) {
        let rgb = |c: &[u8; 3]| [c[R], c[1], c[B]];
        // Exact 3-byte chunks where every pixel is read: the lanes' tails.
        if step <= 1 {
            let pixels = bytes.chunks_exact(3).take(count).filter_map(|c| c.first_chunk());
            self.classify(pixels.map(rgb), x_start, ball, glove)
        } else {
            self.classify(interleaved(bytes, 0, step).take(count).map(rgb), x_start, ball, glove)
        }
    }

    /// Classifies n samples of frame row `y`, every `step`-th pixel from x0, into the two
    /// mask rows, reading RGB and BGR rows in place and converting the other formats
    /// through `scratch` (n px). `cells` (from [`Self::candidate_cells`], step 1 only)
    /// limits the work, and a Bayer frame's demosaic, to the marked 2×2 cells.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn classify_row(
        &self,
        frame: &Frame<'_>,
        y: u32,
        x0: u32,
        step: usize,
        scratch: &mut [[u8; 3]],
        cells: Option<&[u64]>,
        ball: &mut [u64],
        glove: &mut [u64],
    ) {
        let n = scratch.len();
        let row = frame.row(y);
        let mut classify_span = |px0: usize, px1: usize| {
            let (from, count) = (x0 as usize + step * px0, px1 - px0);
            match frame.format() {
                PixelFormat::Rgb8 => {
                    self.classify_interleaved::<0, 2>(row, from, step, count, px0, ball, glove)
                }
                PixelFormat::Bgr8 => {
                    self.classify_interleaved::<2, 0>(row, from, step, count, px0, ball, glove)
                }
                PixelFormat::Yuyv | PixelFormat::Bayer8(_) => {
                    let span = &mut scratch[px0..px1];
                    row_rgb(frame, y, from as u32, step, span);
                    // Pixel by pixel: after a demosaic, chunks cost more than they save
                    // on a scene's few candidate cells.
                    self.classify(span.iter().copied(), px0, ball, glove)
                }
            }
        };
        let Some(cells) = cells else { return classify_span(0, n) };
        // Spans of marked cells, 2 px each.
        let (mut c, cell_count) = (0, n.div_ceil(2));
        while c < cell_count {
            let first = super::blobs::scan(cells, c, false);
            if first >= cell_count {
                break;
            }
            let end = super::blobs::scan(cells, first, true).min(cell_count);
            classify_span(2 * first, (2 * end).min(n));
            c = end;
        }
    }

    /// Marks in `cells` the 2×2 cells of the window `local` (frame coordinates) that may
    /// hold a pixel of either class — those whose mean colour (of an RGB cell's four
    /// pixels, or a Bayer cell's red, mean green and blue sites) has a saturation d/max of
    /// at least `CELL_SATURATION_FACTOR_PERCENT` % of the lower of the classes' S_min —
    /// grown by one cell, since an edge pixel (or a demosaiced one) draws on its
    /// neighbours. Background cells, most of a scene, then cost a quarter of a pixel's
    /// test (and no demosaic). False for YUYV, which is classified in full.
    pub(crate) fn candidate_cells(
        &self,
        frame: &Frame<'_>,
        local: &Window,
        cells: &mut Mask<CELL_WORDS>,
        scratch: &mut Mask<CELL_WORDS>,
    ) -> bool {
        let (x0, y0, width, height) = (local.x, local.y, local.width as usize, local.height as usize);
        let (cw, ch) = (width.div_ceil(2), height.div_ceil(2));
        if frame.format() == PixelFormat::Yuyv || !cells.reset(cw, ch) {
            return false;
        }
        // Each cell's mean (R, G, B) from the two rows it spans, at its left column x.
        let (ox, oy) = frame.offset();
        let layout = match frame.format() {
            PixelFormat::Bayer8(sensor) => {
                // Every whole cell of a row has the same layout: the positions (dx, dy) of
                // its red and blue sites follow from the parities; the other two are green.
                let pattern = sensor.shifted(ox, oy);
                let site_of = |c: Channel| {
                    let mut at = (0, 0);
                    for (dx, dy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                        if pattern.channel(x0 + dx, y0 + dy) == c {
                            at = (dx as usize, dy as usize);
                        }
                    }
                    at
                };
                CellLayout::Bayer { red: site_of(Channel::Red), blue: site_of(Channel::Blue) }
            }
            PixelFormat::Bgr8 => CellLayout::Interleaved { red: 2, blue: 0 },
            _ => CellLayout::Interleaved { red: 0, blue: 2 },
        };
        let threshold = (self.tests[0].saturation_min.min(self.tests[1].saturation_min)
            * CELL_SATURATION_FACTOR_PERCENT)
            / 100;
        let whole_cols = width / 2;
        for j in 0..ch {
            let mut bits = [0u64; MAX_CELL_WORDS];
            let y = y0 + 2 * j as u32;
            if 2 * j + 1 < height {
                let (first, last) = (x0 as usize, x0 as usize + 2 * whole_cols);
                let bytes = |row, per_px: usize| span(row, per_px * first, per_px * last);
                let keep = |[r, g, b]: [i32; 3]| {
                    // Saturation is scale-free: sums serve as well as means.
                    let (max, min) = (r.max(g).max(b), r.min(g).min(b));
                    max > min && SCALE * (max - min) >= threshold * max
                };
                let (top, bottom) = (frame.row(y), frame.row(y + 1));
                match layout {
                    CellLayout::Bayer { red, blue } => {
                        let pair = |dy: usize| if dy == 0 { bytes(top, 1) } else { bytes(bottom, 1) };
                        let (red_row, blue_row) = (pair(red.1).chunks_exact(2), pair(blue.1).chunks_exact(2));
                        for (i, (r2, b2)) in red_row.zip(blue_row).enumerate() {
                            // Green sites share the red's row at the blue's column and back.
                            let (r, b) = (i32::from(r2[red.0]), i32::from(b2[blue.0]));
                            let g = i32::from(r2[blue.0]) + i32::from(b2[red.0]);
                            bits[i / 64] |= u64::from(keep([2 * r, g, 2 * b])) << (i % 64);
                        }
                    }
                    CellLayout::Interleaved { red, blue } => {
                        let cells_of = |row| bytes(row, 3).chunks_exact(6);
                        for (i, (p, q)) in cells_of(top).zip(cells_of(bottom)).enumerate() {
                            let sum = |c: usize| {
                                i32::from(p[c]) + i32::from(p[3 + c]) + i32::from(q[c]) + i32::from(q[3 + c])
                            };
                            bits[i / 64] |= u64::from(keep([sum(red), sum(1), sum(blue)])) << (i % 64);
                        }
                    }
                }
            }
            // A cell clipped by the window's last row or column is incomplete: keep it.
            for i in (if 2 * j + 1 < height { whole_cols } else { 0 })..cw {
                bits[i / 64] |= 1 << (i % 64);
            }
            cells.row_mut(j).copy_from_slice(&bits[..cw.div_ceil(64)]);
        }
        cells.dilate(scratch);
        true
    }
}

/// Bytes a..b of `row`, or none if out of range (never, for a checked frame).
fn span(row: &[u8], a: usize, b: usize) -> &[u8] {
    row.get(a..b).unwrap_or(&[])
}

/// Where a 2×2 cell's colours are.
#[derive(Clone, Copy)]
enum CellLayout {
    /// Mosaic: (dx, dy) of the red and the blue site in the cell.
    Bayer { red: (usize, usize), blue: (usize, usize) },
    /// 3 bytes per pixel: the byte of red and of blue.
    Interleaved { red: usize, blue: usize },
}

/// The relaxed saturation of the cell pre-test, percent of the classes' S_min.
const CELL_SATURATION_FACTOR_PERCENT: i32 = 60;

/// Words of a row of cells.
const MAX_CELL_WORDS: usize = (MAX_WINDOW_WIDTH / 2).div_ceil(64);

#[cfg(test)]
// Grid references are clearest with explicit indices.
#[allow(clippy::needless_range_loop)]
mod tests;
