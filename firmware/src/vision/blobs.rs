//! Connected components of a mask (8-connected), by runs: each row's runs of set bits are
//! joined to the overlapping runs of the row above with union–find, and each component's
//! moments are summed run by run in closed form. Fixed capacities: `MAX_RUNS` runs (more
//! is an error: a cluttered mask), `MAX_BLOBS` blobs (more keeps the largest and counts
//! the rest).

use heapless::Vec;

use super::mask::Mask;
use super::roi::Window;

/// Runs per mask.
pub const MAX_RUNS: usize = 4096;

/// Blobs kept per mask.
pub const MAX_BLOBS: usize = 32;

/// A horizontal run of set pixels [x0, x1] on row y, window coordinates.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Run {
    y: u16,
    x0: u16,
    x1: u16,
    parent: u16,
}

/// A connected component's area, bounding box and moments (window coordinates, pixel
/// centres at integers).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Blob {
    /// Pixels.
    pub area: u32,
    /// Bounding box, inclusive: x_min, y_min, x_max, y_max.
    pub bbox: [u16; 4],
    /// Σx, Σy, Σx², Σy², Σxy (exact: integers below 2⁵³).
    sums: [f64; 5],
}

impl Blob {
    /// The blob of a mask that sampled every `step`-th pixel of every `step`-th row of
    /// `window`, in the window's pixels: sample (i, j) is pixel (step·i, step·j) and stands
    /// for step² pixels (their area, and step²/12 px² of extent in each second moment);
    /// the box spans the sampled blocks, clipped to the window.
    pub(crate) fn upscaled(&self, step: u32, window: &Window) -> Self {
        if step <= 1 {
            return *self;
        }
        let (k, weight) = (f64::from(step), step * step);
        let area = self.area * weight;
        let a = f64::from(area);
        let last = |v: u16, extent: u32| ((u32::from(v) * step + step - 1).min(extent - 1)) as u16;
        let [sx, sy, sxx, syy, sxy] = self.sums;
        let extent = a * (k * k - 1.0) / 12.0;
        let (k3, k4) = (k * k * k, k * k * k * k);
        Self {
            area,
            bbox: [
                (u32::from(self.bbox[0]) * step) as u16,
                (u32::from(self.bbox[1]) * step) as u16,
                last(self.bbox[2], window.width),
                last(self.bbox[3], window.height),
            ],
            sums: [k3 * sx, k3 * sy, k4 * sxx + extent, k4 * syy + extent, k4 * sxy],
        }
    }

    /// Centroid (x, y), window coordinates.
    pub fn centroid(&self) -> (f64, f64) {
        let a = f64::from(self.area);
        (self.sums[0] / a, self.sums[1] / a)
    }

    /// Central second moments (μxx, μyy, μxy), px², including the 1/12 px² of each pixel's
    /// own extent so that a filled ellipse of semi-axes a, b has eigenvalues a²/4, b²/4.
    pub fn second_moments(&self) -> (f64, f64, f64) {
        let a = f64::from(self.area);
        let (cx, cy) = self.centroid();
        let pixel = 1.0 / 12.0;
        (self.sums[2] / a - cx * cx + pixel, self.sums[3] / a - cy * cy + pixel, self.sums[4] / a - cx * cy)
    }

    /// Semi-axes (major, minor) of the ellipse with the same second moments, px.
    pub fn semi_axes(&self) -> (f64, f64) {
        let (xx, yy, xy) = self.second_moments();
        let mean = 0.5 * (xx + yy);
        let dev = libm::sqrt(0.25 * (xx - yy) * (xx - yy) + xy * xy);
        (2.0 * libm::sqrt(mean + dev), 2.0 * libm::sqrt((mean - dev).max(0.0)))
    }

    /// Minor over major semi-axis: 1 for a disc.
    pub fn roundness(&self) -> f64 {
        let (major, minor) = self.semi_axes();
        if major > 0.0 { minor / major } else { 0.0 }
    }
}

/// A component's area, box and moments summed over its runs in integers: each run's in
/// closed form, exact, so their f64 values are exact too (all below 2⁵³).
#[derive(Clone, Copy)]
struct Moments {
    area: u32,
    bbox: [u16; 4],
    /// Σx, Σy, Σx², Σy², Σxy.
    sums: [u64; 5],
}

impl Moments {
    const EMPTY: Self = Self { area: 0, bbox: [u16::MAX, u16::MAX, 0, 0], sums: [0; 5] };

    fn add(&mut self, run: &Run) {
        let (x0, x1, y) = (u64::from(run.x0), u64::from(run.x1), u64::from(run.y));
        let n = x1 - x0 + 1;
        let sx = n * (x0 + x1) / 2;
        self.area += u32::from(run.x1 - run.x0) + 1;
        self.bbox = [
            self.bbox[0].min(run.x0),
            self.bbox[1].min(run.y),
            self.bbox[2].max(run.x1),
            self.bbox[3].max(run.y),
        ];
        let s = &mut self.sums;
        s[0] += sx;
        s[1] += n * y;
        // Σx² over x0..=x1 = n (2 x0² + 2 x0 x1 + 2 x1² + x1 − x0) / 6.
        s[2] += n * (2 * (x0 * x0 + x0 * x1 + x1 * x1) + x1 - x0) / 6;
        s[3] += n * y * y;
        s[4] += sx * y;
    }

    fn blob(&self) -> Blob {
        Blob { area: self.area, bbox: self.bbox, sums: self.sums.map(|v| v as f64) }
    }
}

/// The components of one mask.
#[derive(Clone, Debug)]
pub struct Blobs {
    /// The largest components, at most `MAX_BLOBS`.
    pub kept: Vec<Blob, MAX_BLOBS>,
    /// Components beyond capacity, not kept.
    pub dropped: u32,
    /// Runs found (the work done).
    pub runs: usize,
}

impl Blobs {
    /// Every kept blob [`Blob::upscaled`].
    pub(crate) fn upscaled(mut self, step: u32, window: &Window) -> Self {
        for b in self.kept.iter_mut() {
            *b = b.upscaled(step, window);
        }
        self
    }
}

/// Why labelling gave up.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LabelError {
    /// More runs than `MAX_RUNS`: the mask is clutter, not a ball.
    TooManyRuns,
}

/// No blob slot for this root.
const NO_SLOT: u8 = u8::MAX;

/// Labelling scratch: the runs, their union–find forest, per-root areas and blob slots.
#[derive(Clone, Debug)]
pub(crate) struct Labeller {
    runs: [Run; MAX_RUNS],
    /// Runs in use, at most `MAX_RUNS`.
    len: usize,
    area: [u32; MAX_RUNS],
    slot: [u8; MAX_RUNS],
}

impl Labeller {
    pub(crate) const fn new() -> Self {
        Self {
            runs: [Run { y: 0, x0: 0, x1: 0, parent: 0 }; MAX_RUNS],
            len: 0,
            area: [0; MAX_RUNS],
            slot: [NO_SLOT; MAX_RUNS],
        }
    }

    fn find(&mut self, mut i: usize) -> usize {
        // Path halving; parents always have smaller indices, so this ends.
        while usize::from(self.runs[i].parent) != i {
            let grand = self.runs[usize::from(self.runs[i].parent)].parent;
            self.runs[i].parent = grand;
            i = usize::from(grand);
        }
        i
    }

    /// Appends run [x0, x1] of row `y` and joins it to the overlapping runs of the row
    /// above, `above` (advanced past the runs that cannot touch later runs of this row).
    /// Every root is its component's smallest index: deterministic, and parents precede
    /// children.
    #[inline(always)]
    fn push(
        &mut self,
        y: u16,
        x0: usize,
        x1: usize,
        above: &mut core::ops::Range<usize>,
    ) -> Result<(), LabelError> {
        let k = self.len;
        let Some(run) = self.runs.get_mut(k) else { return Err(LabelError::TooManyRuns) };
        *run = Run { y, x0: x0 as u16, x1: x1 as u16, parent: k as u16 };
        self.len = k + 1;
        let mut root = k;
        // 8-connected: above's [a0, a1] touches [x0, x1] iff a0 ≤ x1 + 1 and x0 ≤ a1 + 1.
        while above.start < above.end {
            let a = self.runs[above.start];
            if usize::from(a.x1) + 1 < x0 {
                above.start += 1;
                continue;
            }
            if usize::from(a.x0) > x1 + 1 {
                break;
            }
            let ra = self.find(above.start);
            if ra != root {
                let (r, child) = if ra < root { (ra, root) } else { (root, ra) };
                self.runs[child].parent = r as u16;
                root = r;
            }
            // A run of above reaching past this one may touch the next one too.
            if usize::from(a.x1) > x1 {
                break;
            }
            above.start += 1;
        }
        Ok(())
    }

    /// The components of `mask`: runs joined row by row, then three passes over them,
    /// O(runs).
    pub(crate) fn label(&mut self, mask: &Mask) -> Result<Blobs, LabelError> {
        self.len = 0;
        let width = mask.width();
        let mut above = 0..0;
        for y in 0..mask.height() {
            let start = self.len;
            let row = mask.row(y);
            let mut open: Option<usize> = None;
            for (j, &word) in row.iter().enumerate() {
                let base = 64 * j;
                // Bits past the width are not pixels.
                let mut w = if base + 64 > width { word & !(!0u64 << (width - base)) } else { word };
                // Each turn ends a run or leaves the word: at most 33 runs end in a word.
                for _ in 0..=64 {
                    let x0 = match open {
                        Some(x0) => x0,
                        None if w == 0 => break,
                        None => {
                            let x0 = base + w.trailing_zeros() as usize;
                            // Set the bits below the run so that it ends at the first clear bit.
                            w |= !(!0u64 << (x0 - base));
                            x0
                        }
                    };
                    let clear = !w;
                    if clear == 0 {
                        open = Some(x0);
                        break;
                    }
                    let end = clear.trailing_zeros() as usize;
                    open = None;
                    self.push(y as u16, x0, base + end - 1, &mut above)?;
                    w &= !0u64 << end;
                }
            }
            if let Some(x0) = open {
                self.push(y as u16, x0, width - 1, &mut above)?;
            }
            above = start..self.len;
        }
        let n = self.len;
        // 1. Flatten the forest (a parent's parent is already a root) and sum each
        //    root's area.
        for k in 0..n {
            let root = usize::from(self.runs[usize::from(self.runs[k].parent)].parent);
            self.runs[k].parent = root as u16;
            let len = u32::from(self.runs[k].x1 - self.runs[k].x0) + 1;
            if root == k { self.area[k] = len } else { self.area[root] += len }
        }
        // 2. The largest MAX_BLOBS roots get slots (ties: the earlier root).
        let mut roots: Vec<usize, MAX_BLOBS> = Vec::new();
        let mut dropped = 0;
        // The slot a larger root takes once all are full: the smallest kept, the latest
        // of equals; found again only when it is taken.
        let smallest = |roots: &[usize], area: &[u32]| {
            (0..roots.len()).min_by_key(|&i| (area[roots[i]], usize::MAX - roots[i])).unwrap_or(0)
        };
        // Found when the first root finds all slots full (none changes before that).
        let mut weakest = None;
        for k in (0..n).filter(|&k| usize::from(self.runs[k].parent) == k) {
            if roots.push(k).is_err() {
                dropped += 1;
                let w = *weakest.get_or_insert_with(|| smallest(&roots, &self.area));
                if self.area[roots[w]] < self.area[k] {
                    roots[w] = k;
                    weakest = Some(smallest(&roots, &self.area));
                }
            }
        }
        self.slot[..n].fill(NO_SLOT);
        for (i, &root) in roots.iter().enumerate() {
            self.slot[root] = i as u8;
        }
        // 3. Moments, run by run, into the slotted blobs.
        let mut moments = [Moments::EMPTY; MAX_BLOBS];
        for run in &self.runs[..n] {
            if let Some(m) = moments.get_mut(usize::from(self.slot[usize::from(run.parent)])) {
                m.add(run);
            }
        }
        let mut blobs = Blobs { kept: Vec::new(), dropped, runs: n };
        for m in &moments[..roots.len()] {
            // Capacities are equal: these pushes cannot fail.
            let _ = blobs.kept.push(m.blob());
        }
        Ok(blobs)
    }

    /// Blob `index` of the last [`Self::label`], its holes filled row by row (each row
    /// spans its leftmost to its rightmost pixel): a specular highlight or a shadowed
    /// patch inside the ball then cannot pull the centroid. Exact for convex shapes.
    pub(crate) fn filled(&mut self, index: usize) -> Option<Blob> {
        let slot = u8::try_from(index).ok().filter(|&s| s != NO_SLOT)?;
        let mut blob = Moments::EMPTY;
        let mut span: Option<Run> = None;
        for k in 0..self.len.min(MAX_RUNS) {
            if self.slot[self.find(k)] != slot {
                continue;
            }
            let run = self.runs[k];
            span = match span {
                Some(s) if s.y == run.y => Some(Run { x0: s.x0.min(run.x0), x1: s.x1.max(run.x1), ..s }),
                Some(s) => {
                    blob.add(&s);
                    Some(run)
                }
                None => Some(run),
            };
        }
        blob.add(&span?);
        Some(blob.blob())
    }
}

/// The first position ≥ `from` whose bit differs from `set` (i.e. the end of a run of
/// `set` bits), or the row's bit length.
pub(crate) fn scan(row: &[u64], from: usize, set: bool) -> usize {
    let bits = |j: usize| row.get(j).map_or(!0, |w| if set { !w } else { *w });
    let mut j = from / 64;
    let mut word = bits(j) & (!0u64 << (from % 64));
    // At most row.len() + 1 words: past the end, `bits` is all ones.
    loop {
        if word != 0 || j >= row.len() {
            return (64 * j + word.trailing_zeros() as usize).min(64 * row.len());
        }
        j += 1;
        word = bits(j);
    }
}

#[cfg(test)]
// Grid references are clearest with explicit indices.
#[allow(clippy::needless_range_loop)]
mod tests;
