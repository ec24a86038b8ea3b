//! The HLS test of a colour class, in integer arithmetic without a division per pixel.
//!
//! HLS (paper Sec. II) from max, min of (R, G, B) in DN: lightness L = (max + min)/2 and
//! hue as below; saturation is measured as chroma over value, S = d/max with d = max − min
//! (HSV's), not HLS's d/(510 − max − min) above L = ½: HLS saturation rises as a colour
//! brightens, so skin under a bright lamp (HLS 0.81) would pass for the orange ball
//! (0.84), while d/max stays at skin's 0.53 and the ball's 0.91 under any light. Hue:
//! hue H = 60° (k + f), k the sector of the channel ordering and f = num/d ∈ [0, 1] its
//! position inside it. A hue window becomes, per sector, bounds lo_k ≤ f ≤ hi_k, tested as
//! lo_k·d ≤ SCALE·num ≤ hi_k·d; the saturation band is tested the same way.

use crate::vision::config::ColourClass;

/// Fixed-point scale of a sector fraction.
pub(super) const SCALE: i32 = 4096;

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
    pub(super) fn of_extremes(max: u8, min: u8) -> Self {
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
    pub(super) sector_bounds: [(i32, i32); 6],
    /// Per max (0..=255), the chroma d in [lo, hi] that passes both the saturation band,
    /// S_min ≤ d/max ≤ S_max, and the lightness guard, L_min ≤ (2 max − d)/510 ≤ L_max —
    /// both linear in d for a given max — tabulated so a pixel costs two compares;
    /// empty is (255, 0).
    pub(super) chroma: [(u8, u8); 256],
    /// SCALE · S_min and SCALE · S_max.
    pub(super) saturation_min: i32,
    pub(super) saturation_max: i32,
    /// 510 · L_min and 510 · L_max, bounds of max + min.
    pub(super) sum_min: i32,
    pub(super) sum_max: i32,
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
