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
    fn empty() -> Self {
        Self { area: 0, bbox: [u16::MAX, u16::MAX, 0, 0], sums: [0.0; 5] }
    }

    fn add(&mut self, run: &Run) {
        let (x0, x1, y) = (f64::from(run.x0), f64::from(run.x1), f64::from(run.y));
        let n = x1 - x0 + 1.0;
        // Σx and Σx² over x0..=x1 in closed form.
        let sx = n * (x0 + x1) / 2.0;
        let sq = |x: f64| x * (x + 1.0) * (2.0 * x + 1.0) / 6.0;
        let sxx = sq(x1) - sq(x0 - 1.0);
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
        s[2] += sxx;
        s[3] += n * y * y;
        s[4] += sx * y;
    }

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
    runs: Vec<Run, MAX_RUNS>,
    area: [u32; MAX_RUNS],
    slot: [u8; MAX_RUNS],
}

impl Labeller {
    pub(crate) const fn new() -> Self {
        Self { runs: Vec::new(), area: [0; MAX_RUNS], slot: [NO_SLOT; MAX_RUNS] }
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

    fn union(&mut self, a: usize, b: usize) {
        let (ra, rb) = (self.find(a), self.find(b));
        // The smaller index becomes the root: deterministic, and parents precede children.
        let (root, child) = if ra < rb { (ra, rb) } else { (rb, ra) };
        self.runs[child].parent = root as u16;
    }

    /// The components of `mask`: three passes over the runs, O(runs).
    pub(crate) fn label(&mut self, mask: &Mask) -> Result<Blobs, LabelError> {
        self.runs.clear();
        let mut above = 0..0;
        for y in 0..mask.height() {
            let start = self.runs.len();
            push_runs(mask, y, &mut self.runs)?;
            let here = start..self.runs.len();
            // Two-pointer merge with the previous row: 8-connected overlap.
            let (mut i, mut j) = (above.start, here.start);
            while i < above.end && j < here.end {
                let (a, b) = (self.runs[i], self.runs[j]);
                if u32::from(a.x0) <= u32::from(b.x1) + 1 && u32::from(b.x0) <= u32::from(a.x1) + 1 {
                    self.union(i, j);
                }
                if a.x1 < b.x1 { i += 1 } else { j += 1 }
            }
            above = here;
        }
        let n = self.runs.len();
        // 1. Area of each root.
        self.area[..n].fill(0);
        for k in 0..n {
            let root = self.find(k);
            self.area[root] += u32::from(self.runs[k].x1 - self.runs[k].x0) + 1;
        }
        // 2. The largest MAX_BLOBS roots get slots (ties: the earlier root).
        let mut roots: Vec<usize, MAX_BLOBS> = Vec::new();
        let mut dropped = 0;
        // The slot a larger root takes once all are full: the smallest kept, the latest
        // of equals; found again only when it is taken.
        let smallest = |roots: &[usize], area: &[u32]| {
            (0..roots.len()).min_by_key(|&i| (area[roots[i]], usize::MAX - roots[i])).unwrap_or(0)
        };
        let mut weakest = 0;
        for k in (0..n).filter(|&k| usize::from(self.runs[k].parent) == k) {
            if roots.push(k).is_err() {
                dropped += 1;
                if self.area[roots[weakest]] < self.area[k] {
                    roots[weakest] = k;
                    weakest = smallest(&roots, &self.area);
                }
            } else if roots.is_full() {
                weakest = smallest(&roots, &self.area);
            }
        }
        self.slot[..n].fill(NO_SLOT);
        for (i, &root) in roots.iter().enumerate() {
            self.slot[root] = i as u8;
        }
        // 3. Moments, run by run, into the slotted blobs.
        let mut blobs = Blobs { kept: Vec::new(), dropped, runs: n };
        for _ in 0..roots.len() {
            // Capacities are equal: these pushes cannot fail.
            let _ = blobs.kept.push(Blob::empty());
        }
        for k in 0..n {
            let slot = self.slot[self.find(k)];
            if let Some(blob) = blobs.kept.get_mut(usize::from(slot)) {
                blob.add(&self.runs[k]);
            }
        }
        Ok(blobs)
    }

    /// Blob `index` of the last [`Self::label`], its holes filled row by row (each row
    /// spans its leftmost to its rightmost pixel): a specular highlight or a shadowed
    /// patch inside the ball then cannot pull the centroid. Exact for convex shapes.
    pub(crate) fn filled(&mut self, index: usize) -> Option<Blob> {
        let slot = u8::try_from(index).ok().filter(|&s| s != NO_SLOT)?;
        let mut blob = Blob::empty();
        let mut span: Option<Run> = None;
        for k in 0..self.runs.len() {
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
        Some(blob)
    }
}

/// Appends row `y`'s runs of set bits, left to right.
fn push_runs(mask: &Mask, y: usize, runs: &mut Vec<Run, MAX_RUNS>) -> Result<(), LabelError> {
    let row = mask.row(y);
    let mut x = 0usize;
    let width = mask.width();
    while x < width {
        // Skip to the next set bit, then to the next clear bit.
        let next_set = scan(row, x, false);
        if next_set >= width {
            break;
        }
        let end = scan(row, next_set, true).min(width);
        let index = runs.len() as u16;
        runs.push(Run { y: y as u16, x0: next_set as u16, x1: (end - 1) as u16, parent: index })
            .map_err(|_| LabelError::TooManyRuns)?;
        x = end;
    }
    Ok(())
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
mod tests {
    use super::*;

    /// Reference: flood fill on a boolean grid (8-connected), areas and centroids.
    fn flood(grid: &[[bool; 130]; 40]) -> heapless::Vec<(u32, f64, f64), 512> {
        let mut seen = [[false; 130]; 40];
        let mut out = heapless::Vec::new();
        for y0 in 0..40 {
            for x0 in 0..130 {
                if !grid[y0][x0] || seen[y0][x0] {
                    continue;
                }
                let mut stack: heapless::Vec<(usize, usize), 5200> = heapless::Vec::new();
                stack.push((x0, y0)).unwrap();
                seen[y0][x0] = true;
                let (mut n, mut sx, mut sy) = (0u32, 0.0, 0.0);
                while let Some((x, y)) = stack.pop() {
                    n += 1;
                    sx += x as f64;
                    sy += y as f64;
                    for dy in -1i32..=1 {
                        for dx in -1i32..=1 {
                            let (xx, yy) = (x as i32 + dx, y as i32 + dy);
                            if (0..130).contains(&xx) && (0..40).contains(&yy) {
                                let (xx, yy) = (xx as usize, yy as usize);
                                if grid[yy][xx] && !seen[yy][xx] {
                                    seen[yy][xx] = true;
                                    stack.push((xx, yy)).unwrap();
                                }
                            }
                        }
                    }
                }
                out.push((n, sx / n as f64, sy / n as f64)).unwrap();
            }
        }
        out
    }

    fn mask_of(grid: &[[bool; 130]; 40]) -> Mask {
        let mut m: Mask = Mask::new();
        assert!(m.reset(130, 40));
        for (y, row) in grid.iter().enumerate() {
            for (x, &on) in row.iter().enumerate() {
                if on {
                    m.row_mut(y)[x / 64] |= 1 << (x % 64);
                }
            }
        }
        m
    }

    #[test]
    fn components_match_a_flood_fill() {
        let mut state = 99u64;
        let mut grid = [[false; 130]; 40];
        for row in grid.iter_mut() {
            for cell in row.iter_mut() {
                state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                *cell = (state >> 61) < 3; // ~37 % density: many shapes, merges, U-turns
            }
        }
        let mut labeller = Labeller::new();
        let blobs = labeller.label(&mask_of(&grid)).unwrap();
        let mut want = flood(&grid);
        want.sort_by_key(|w| core::cmp::Reverse(w.0));
        assert_eq!(blobs.kept.len() + blobs.dropped as usize, want.len());
        // The kept are the largest.
        let smallest_kept = blobs.kept.iter().map(|b| b.area).min().unwrap();
        assert!(smallest_kept >= want[MAX_BLOBS - 1].0);
        for blob in &blobs.kept {
            let (cx, cy) = blob.centroid();
            assert!(
                want.iter()
                    .any(|&(n, x, y)| n == blob.area && (x - cx).abs() < 1e-9 && (y - cy).abs() < 1e-9),
                "blob of {} px at ({cx}, {cy}) not in the flood fill",
                blob.area
            );
        }
    }

    #[test]
    fn a_filled_disc_has_its_radius_as_semi_axes() {
        let mut grid = [[false; 130]; 40];
        for (y, row) in grid.iter_mut().enumerate() {
            for (x, cell) in row.iter_mut().enumerate() {
                let (dx, dy) = (x as f64 - 60.3, y as f64 - 19.6);
                *cell = dx * dx + dy * dy <= 15.0 * 15.0;
            }
        }
        let blobs = Labeller::new().label(&mask_of(&grid)).unwrap();
        assert_eq!(blobs.kept.len(), 1);
        let (major, minor) = blobs.kept[0].semi_axes();
        assert!((major - 15.0).abs() < 0.3 && (minor - 15.0).abs() < 0.3, "{major} {minor}");
        assert!(blobs.kept[0].roundness() > 0.97);
        let (cx, cy) = blobs.kept[0].centroid();
        assert!((cx - 60.3).abs() < 0.1 && (cy - 19.6).abs() < 0.1);
    }

    #[test]
    fn a_sampled_disc_upscales_to_the_disc() {
        // A disc of radius 30 px centred at (131.7, 40.2) sampled every 3rd pixel and row
        // (the mask holds the samples): upscaled, it is the disc in window pixels.
        let (step, r) = (3usize, 30.0);
        let mut grid = [[false; 130]; 40];
        for (j, row) in grid.iter_mut().enumerate() {
            for (i, cell) in row.iter_mut().enumerate() {
                let (dx, dy) = ((step * i) as f64 - 131.7, (step * j) as f64 - 40.2);
                *cell = dx * dx + dy * dy <= r * r;
            }
        }
        let window = Window { x: 0, y: 0, width: 390, height: 120 };
        let blobs = Labeller::new().label(&mask_of(&grid)).unwrap().upscaled(step as u32, &window);
        let disc = blobs.kept[0];
        let (cx, cy) = disc.centroid();
        let area = core::f64::consts::PI * r * r;
        assert!((f64::from(disc.area) - area).abs() < 0.03 * area, "{} vs {area}", disc.area);
        assert!((cx - 131.7).abs() < 0.3 && (cy - 40.2).abs() < 0.3, "({cx}, {cy})");
        let (major, minor) = disc.semi_axes();
        assert!((major - r).abs() < 0.5 && (minor - r).abs() < 0.5, "{major} {minor}");
        // The box covers the sampled blocks: from the first sample to the last's block end.
        assert_eq!(disc.bbox, [102, 12, 161, 71]);
    }

    #[test]
    fn a_disc_with_a_hole_is_filled_back() {
        let mut grid = [[false; 130]; 40];
        for (y, row) in grid.iter_mut().enumerate() {
            for (x, cell) in row.iter_mut().enumerate() {
                let (dx, dy) = (x as f64 - 60.0, y as f64 - 20.0);
                let r2 = dx * dx + dy * dy;
                // A 12 px disc with an off-centre 4 px hole (a highlight).
                let (hx, hy) = (x as f64 - 55.0, y as f64 - 16.0);
                *cell = r2 <= 144.0 && hx * hx + hy * hy > 16.0;
            }
        }
        let mut labeller = Labeller::new();
        let blobs = labeller.label(&mask_of(&grid)).unwrap();
        let holed = blobs.kept[0].centroid();
        let filled = labeller.filled(0).unwrap().centroid();
        assert!((holed.0 - 60.0).abs() > 0.1, "the hole must matter: {holed:?}");
        assert!((filled.0 - 60.0).abs() < 1e-9 && (filled.1 - 20.0).abs() < 1e-9, "{filled:?}");
        assert!(labeller.filled(5).is_none());
    }

    #[test]
    fn too_many_runs_is_an_error() {
        // A checkerboard of 130 × 40 has 65 runs per row: 2600 < 4096; 2 px stripes of a
        // 512 × 128 mask would have 128 per row: 16384 > 4096.
        let mut m: Mask = Mask::new();
        assert!(m.reset(512, 128));
        for y in 0..128 {
            for w in m.row_mut(y) {
                *w = 0x5555_5555_5555_5555;
            }
        }
        assert_eq!(Labeller::new().label(&m).unwrap_err(), LabelError::TooManyRuns);
    }
}
