//! Pixels to colour classes: RGB from every frame format, and the HLS test of a colour
//! class, in integer arithmetic without a division per pixel.
//!
//! HLS (paper Sec. II) from max, min of (R, G, B) in DN: lightness L = (max + min)/2 and
//! hue as below; saturation is measured as chroma over value, S = d/max with d = max − min
//! (HSV's), not HLS's d/(510 − max − min) above L = ½: HLS saturation rises as a colour
//! brightens, so skin under a bright lamp (HLS 0.81) would pass for the orange ball
//! (0.84), while d/max stays at skin's 0.53 and the ball's 0.91 under any light. Hue:
//! hue H = 60° (k + f), k the sector of the channel ordering and f = num/d ∈ [0, 1] its
//! position inside it. A hue window becomes, per sector, bounds lo_k ≤ f ≤ hi_k, tested as
//! lo_k·d ≤ SCALE·num ≤ hi_k·d; the saturation band is tested the same way.
//!
//! RGB and BGR rows (in place, or every step-th pixel gathered) are classified 16 pixels
//! at a time: the same tests as exact 16-bit inequalities with no table lookup
//! ([`LaneTest`]), which the compiler vectorizes; a test checks them against the
//! per-pixel ones on every colour.

use super::config::{ColourClass, MAX_WINDOW_WIDTH};
use super::frame::{BayerPattern, Channel, Frame, PixelFormat};
use super::mask::{CELL_WORDS, Mask};
use super::roi::Window;

/// Fixed-point scale of a sector fraction.
const SCALE: i32 = 4096;

/// A pixel reduced to what every colour test needs. Built in two steps, because most
/// pixels of a scene fail the lightness and saturation tests, which need only max and min:
/// the hue sector is worked out only for the rest.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct HlsPixel {
    /// Hue sector 0..6 (60° each, from red through yellow, green, cyan, blue, magenta).
    sector: u8,
    /// Position in the sector: f = num / d.
    num: i32,
    /// Chroma d = max − min (0: grey, hue undefined).
    d: i32,
    /// The largest and the smallest channel (max + min = 2 L).
    max: u8,
    min: u8,
}

impl HlsPixel {
    /// Chroma and lightness only; [`Self::with_hue`] completes it.
    #[inline]
    pub(crate) fn chroma(r: u8, g: u8, b: u8) -> Self {
        Self::of_extremes(r.max(g).max(b), r.min(g).min(b))
    }

    /// Chroma and lightness from the pixel's largest and smallest channel.
    #[inline]
    fn of_extremes(max: u8, min: u8) -> Self {
        Self { sector: 0, num: 0, d: i32::from(max) - i32::from(min), max, min }
    }

    /// Adds the hue sector and position of the same (r, g, b), without a branch: the
    /// channel order picks the sector, and f rises with the middle channel in even sectors
    /// and falls in odd ones (see the module docs).
    #[inline]
    pub(crate) fn with_hue(self, r: u8, g: u8, b: u8) -> Self {
        let order = usize::from(r >= g) | usize::from(g >= b) << 1 | usize::from(r >= b) << 2;
        let sector = SECTOR_OF_ORDER[order];
        let (max, min) = (i32::from(self.max), i32::from(self.min));
        let mid = i32::from(r) + i32::from(g) + i32::from(b) - max - min;
        // Either way, the pixel's colours decide: no branch to mispredict.
        let num = core::hint::select_unpredictable(sector.is_multiple_of(2), mid - min, max - mid);
        Self { sector, num, ..self }
    }

    /// From 8-bit R, G, B.
    #[inline]
    pub(crate) fn new(r: u8, g: u8, b: u8) -> Self {
        Self::chroma(r, g, b).with_hue(r, g, b)
    }

    /// Hue, degrees in [0, 360), or `None` for a grey pixel.
    pub(crate) fn hue_deg(&self) -> Option<f64> {
        (self.d > 0).then(|| 60.0 * (f64::from(self.sector) + f64::from(self.num) / f64::from(self.d)))
    }
}

/// The hue sector of each channel order (r ≥ g) | (g ≥ b) << 1 | (r ≥ b) << 2, ties
/// broken toward the lower sector: 0 r ≥ g ≥ b, 1 g > r ≥ b, 2 g ≥ b > r, 3 b > g > r,
/// 4 b > r ≥ g, 5 r ≥ b > g. Orders 3 and 4 cannot occur.
const SECTOR_OF_ORDER: [u8; 8] = [3, 4, 2, 0, 0, 5, 1, 0];

/// One colour class's test, its hue window centred on a given (possibly adapted) hue.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct ColourTest {
    /// Per sector, [lo, hi] of SCALE·f inside the window; lo > hi when the sector is out.
    sector_bounds: [(i32, i32); 6],
    /// Per max (0..=255), the chroma d in [lo, hi] that passes both the saturation band,
    /// S_min ≤ d/max ≤ S_max, and the lightness guard, L_min ≤ (2 max − d)/510 ≤ L_max —
    /// both linear in d for a given max — tabulated so a pixel costs two compares;
    /// empty is (255, 0).
    chroma: [(u8, u8); 256],
    /// SCALE · S_min and SCALE · S_max.
    saturation_min: i32,
    saturation_max: i32,
    /// 510 · L_min and 510 · L_max, bounds of max + min.
    sum_min: i32,
    sum_max: i32,
}

impl ColourTest {
    /// The test of `class` with its window centred at `centre_deg` and widened by
    /// `extra_deg` on each side.
    pub(crate) fn new(class: &ColourClass, centre_deg: f64, extra_deg: f64) -> Self {
        let half = class.hue_half_width_deg + extra_deg;
        let mut sector_bounds = [(1, 0); 6];
        for (k, bounds) in sector_bounds.iter_mut().enumerate() {
            let base = 60.0 * k as f64;
            // The window is at most 240° wide, so it meets a 60° sector in one interval.
            for wrap in [-360.0, 0.0, 360.0] {
                let lo = (centre_deg - half + wrap).max(base);
                let hi = (centre_deg + half + wrap).min(base + 60.0);
                if lo <= hi {
                    let to_fixed = |deg: f64| (deg - base) / 60.0 * f64::from(SCALE);
                    *bounds = (libm::floor(to_fixed(lo)) as i32, libm::ceil(to_fixed(hi)) as i32);
                }
            }
        }
        let fixed = |x: f64| libm::round(x * f64::from(SCALE)) as i32;
        let dn = |x: f64| libm::round(x * 510.0) as i32;
        let (s_min, s_max) = (fixed(class.saturation_min), fixed(class.saturation_max));
        let (sum_min, sum_max) = (dn(class.lightness_min), dn(class.lightness_max));
        let mut chroma = [(255, 0); 256];
        for (max, range) in (0i32..).zip(chroma.iter_mut()) {
            // SCALE·d ≥ s_min·max ⇔ d ≥ ⌈s_min·max / SCALE⌉; sum = 2 max − d.
            let lo = ((s_min * max + SCALE - 1) / SCALE).max(2 * max - sum_max).max(1);
            let hi = ((s_max * max) / SCALE).min(2 * max - sum_min).min(max);
            if lo <= hi {
                *range = (lo as u8, hi as u8);
            }
        }
        Self { sector_bounds, chroma, saturation_min: s_min, saturation_max: s_max, sum_min, sum_max }
    }

    /// Whether the pixel's lightness and saturation are in the class (needs only
    /// [`HlsPixel::chroma`]).
    #[inline]
    pub(crate) fn admits_chroma(&self, p: &HlsPixel) -> bool {
        let (lo, hi) = self.chroma[usize::from(p.max)];
        p.d >= i32::from(lo) && p.d <= i32::from(hi)
    }

    /// Whether the pixel's hue is in the window (needs [`HlsPixel::with_hue`]).
    #[inline]
    pub(crate) fn admits_hue(&self, p: &HlsPixel) -> bool {
        let (lo, hi) = self.sector_bounds[usize::from(p.sector)];
        let f = SCALE * p.num;
        (lo * p.d <= f) & (f <= hi * p.d)
    }

    /// Whether the pixel belongs to the class.
    pub(crate) fn contains(&self, p: &HlsPixel) -> bool {
        self.admits_chroma(p) && self.admits_hue(p)
    }
}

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

/// Pixels classified together by [`classify_chunk`]: 16 bytes fill an SSE2 register.
const CHUNK: usize = 16;

/// The (r, g, b) planes of a chunk of every S-th pixel of an interleaved row (3·S·CHUNK
/// bytes), red at byte R and blue at B.
#[inline(always)]
fn deinterleave<const R: usize, const B: usize, const S: usize>(c: &[u8]) -> [[u8; CHUNK]; 3] {
    let mut planes = [[0; CHUNK]; 3];
    for (i, px) in c.chunks_exact(3 * S).enumerate().take(CHUNK) {
        planes[0][i] = px[R];
        planes[1][i] = px[1];
        planes[2][i] = px[B];
    }
    planes
}

/// ORs the ball and glove bits of the chunk of pixels from x into the mask rows.
#[inline(always)]
fn store_chunk(x: usize, [b, g]: [u32; 2], ball: &mut [u64], glove: &mut [u64]) {
    let (i, shift) = (x / 64, x % 64);
    let (b, g) = (u128::from(b) << shift, u128::from(g) << shift);
    for (k, (b, g)) in [(b as u64, g as u64), ((b >> 64) as u64, (g >> 64) as u64)].into_iter().enumerate() {
        if let (Some(wb), Some(wg)) = (ball.get_mut(i + k), glove.get_mut(i + k)) {
            *wb |= b;
            *wg |= g;
        }
    }
}

/// [`Classifier::classify`] of a chunk of pixels, both classes at once in 8- and 16-bit
/// lanes: the chroma table and the hue sector's bounds become the linear tests they encode
/// (see [`LaneTest`]), so no per-pixel lookup keeps the compiler from vectorizing.
#[inline(always)]
// Lane loops read clearest, and vectorize, with explicit indices.
#[allow(clippy::needless_range_loop)]
fn classify_chunk([ball, glove]: &[LaneTest; 2], [r, g, b]: [[u8; CHUNK]; 3]) -> [u32; 2] {
    let mut lanes =
        ChunkLanes { max2: [0; CHUNK], d: [0; CHUNK], sum: [0; CHUNK], num: [0; CHUNK], sector: [0; CHUNK] };
    for i in 0..CHUNK {
        let (r, g, b) = (r[i], g[i], b[i]);
        let (max, min) = (r.max(g).max(b), r.min(g).min(b));
        let mid = r ^ g ^ b ^ max ^ min;
        // SECTOR_OF_ORDER in arithmetic (for the orders that occur, not 3 and 4): the
        // sectors 0..6 have orders 7, 6, 2, 0, 1, 5, and odd sectors an even number of
        // the three orderings true.
        let (rg, gb, rb) = (u8::from(r >= g), u8::from(g >= b), u8::from(r >= b));
        lanes.sector[i] = (3 + rg + 2 * (rb & !gb & 1)) - (gb + rb + 2 * (rg & gb));
        lanes.num[i] = u16::from(if (rg ^ gb ^ rb) == 0 { max - mid } else { mid - min });
        lanes.d[i] = u16::from(max - min);
        lanes.sum[i] = u16::from(max) + u16::from(min);
        lanes.max2[i] = 2 * u16::from(max);
    }
    [ball.bits(&lanes), glove.bits(&lanes)]
}

/// Per lane of a chunk, what both classes' tests need.
struct ChunkLanes {
    max2: [u16; CHUNK],
    d: [u16; CHUNK],
    sum: [u16; CHUNK],
    num: [u16; CHUNK],
    /// The hue sector, 0..6.
    sector: [u8; CHUNK],
}

/// A [`ColourTest`] in 8- and 16-bit arithmetic. Its chroma tests are SCALE·d ≥ s_min·max,
/// SCALE·d ≤ s_max·max, max + min in [sum_min, sum_max] and d ≥ 1 (what the chroma table
/// holds). Its hue window is one run of sectors, numbered s = 0, 1, … from its first, the
/// bounds of sector s being lo = max(start − SCALE·s, 0) and hi = min(end − SCALE·s,
/// SCALE): cheaper to work out than to pick from six. Then lo·d ≤ SCALE·num ≤ hi·d. Each
/// x·y / SCALE is the high half of 8x · 2y (x ≤ SCALE, y ≤ 255), its remainder zero if
/// the low half is, so every test is exact.
#[derive(Clone, Copy, Debug)]
struct LaneTest {
    /// 8 · s_min, 8 · s_max.
    s_min8: u16,
    s_max8: u16,
    sum_min: u16,
    sum_max: u16,
    /// 6 − the window's first sector, and its number of sectors.
    turn: u8,
    len: u8,
    /// SCALE times the window's start and end, in sectors from its first.
    start: u16,
    end: u16,
}

impl LaneTest {
    /// The same test, its chroma bounds clamped to where they still decide (d ≤ max and
    /// max + min ≤ 510 always hold), or `None` if the sectors' hue bounds are not of
    /// the form above.
    fn new(t: &ColourTest) -> Option<Self> {
        let eight = |x: i32| 8 * x.clamp(0, SCALE) as u16;
        let sum = |x: i32| x.clamp(0, 511) as u16;
        let never = t.saturation_min > SCALE;
        let chroma = |first: usize, len: usize, start, end| Self {
            s_min8: eight(t.saturation_min),
            s_max8: eight(t.saturation_max),
            sum_min: if never { 511 } else { sum(t.sum_min) },
            sum_max: sum(t.sum_max),
            turn: (6 - first) as u8,
            len: len as u8,
            start,
            end,
        };
        let inside = |k: usize| t.sector_bounds.get(k % 6).is_some_and(|&(lo, hi)| lo <= hi);
        // The run from each first sector, as long as it goes; the first that reproduces
        // every sector's bounds.
        (0..6).filter(|&first| inside(first)).find_map(|first| {
            let len = (1..6).take_while(|&s| inside(first + s)).count() + 1;
            let (lo, _) = t.sector_bounds.get(first).copied()?;
            let (_, hi) = t.sector_bounds.get((first + len - 1) % 6).copied()?;
            let start = u16::try_from(lo).ok().filter(|&lo| lo <= SCALE as u16)?;
            let end = u16::try_from(hi + SCALE * (len as i32 - 1)).ok()?;
            let lanes = chroma(first, len, start, end);
            let agrees = (0..6u8).zip(&t.sector_bounds).all(|(k, &(lo, hi))| {
                let (s, bounds) = (lanes.number(k), lanes.bounds(lanes.number(k)));
                if s >= lanes.len { lo > hi } else { (i32::from(bounds.0), i32::from(bounds.1)) == (lo, hi) }
            });
            agrees.then_some(lanes)
        })
    }

    /// The number in the window of sector k (0..6), ≥ len outside it.
    #[inline(always)]
    fn number(&self, k: u8) -> u8 {
        let s = k + self.turn;
        if s >= 6 { s - 6 } else { s }
    }

    /// The (lo, hi) bounds of sector number s < len of the window.
    #[inline(always)]
    fn bounds(&self, s: u8) -> (u16, u16) {
        let at = u16::from(s) << 12;
        (self.start.saturating_sub(at), self.end.saturating_sub(at).min(SCALE as u16))
    }

    /// Bit i set for lane i of the chunk in the class.
    #[inline(always)]
    #[allow(clippy::needless_range_loop)]
    fn bits(&self, c: &ChunkLanes) -> u32 {
        // ⌊x·y / SCALE⌋ and ⌈x·y / SCALE⌉ of an 8x and a 2y.
        let floor = |x8: u16, y2: u16| ((u32::from(x8) * u32::from(y2)) >> 16) as u16;
        let ceil = |x8: u16, y2: u16| floor(x8, y2) + u16::from(x8.wrapping_mul(y2) != 0);
        let mut ok = [0u8; CHUNK];
        for i in 0..CHUNK {
            let (d, max2, num, sum) = (c.d[i], c.max2[i], c.num[i], c.sum[i]);
            let chroma = (d >= 1)
                & (self.sum_min <= sum)
                & (sum <= self.sum_max)
                & (d >= ceil(self.s_min8, max2))
                & (d <= floor(self.s_max8, max2));
            let s = self.number(c.sector[i]);
            let (lo, hi) = self.bounds(s);
            let hue = (s < self.len) & (num >= ceil(8 * lo, 2 * d)) & (num <= floor(8 * hi, 2 * d));
            ok[i] = u8::from(chroma & hue);
        }
        // One bit per byte, by multiplication: byte j's bit to bit 56 + j.
        let bits = |w: u64| (w.wrapping_mul(0x0102_0408_1020_4080) >> 56) as u32;
        let [low, high] = [&ok[..8], &ok[8..]].map(|h| u64::from_le_bytes(h.try_into().unwrap_or([0; 8])));
        bits(low) | bits(high) << 8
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
fn interleaved(row: &[u8], x0: usize, step: usize) -> impl Iterator<Item = &[u8; 3]> {
    row.get(3 * x0..).unwrap_or(&[]).chunks(3 * step.max(1)).filter_map(|c| c.first_chunk())
}

/// BT.601 limited-range YCbCr to RGB, integer (×256) coefficients.
#[inline]
fn yuv_to_rgb(y: u8, u: u8, v: u8) -> [u8; 3] {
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

#[cfg(test)]
// Grid references are clearest with explicit indices.
#[allow(clippy::needless_range_loop)]
mod tests;
