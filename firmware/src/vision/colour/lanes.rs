//! A colour class's test on 16 pixels at a time, in 8- and 16-bit lanes.
//!
//! RGB and BGR rows (in place, or every step-th pixel gathered) are classified 16 pixels
//! at a time: the same tests as exact 16-bit inequalities with no table lookup
//! ([`LaneTest`]), which the compiler vectorizes; a test checks them against the
//! per-pixel ones on every colour.

use super::hls::{ColourTest, SCALE};

/// Pixels classified together by [`classify_chunk`]: 16 bytes fill an SSE2 register.
pub(super) const CHUNK: usize = 16;

/// The (r, g, b) planes of a chunk of every S-th pixel of an interleaved row (3·S·CHUNK
/// bytes), red at byte R and blue at B.
#[inline(always)]
pub(super) fn deinterleave<const R: usize, const B: usize, const S: usize>(c: &[u8]) -> [[u8; CHUNK]; 3] {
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
pub(super) fn store_chunk(x: usize, [b, g]: [u32; 2], ball: &mut [u64], glove: &mut [u64]) {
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
///
/// [`Classifier::classify`]: super::Classifier::classify
#[inline(always)]
// Lane loops read clearest, and vectorize, with explicit indices.
#[allow(clippy::needless_range_loop)]
pub(super) fn classify_chunk([ball, glove]: &[LaneTest; 2], [r, g, b]: [[u8; CHUNK]; 3]) -> [u32; 2] {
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
pub(super) struct LaneTest {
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
    pub(super) fn new(t: &ColourTest) -> Option<Self> {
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
