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
mod tests {
    use super::*;

    /// The mask of the top-left `width × height` of `grid`.
    fn mask_of_part<const W: usize, const H: usize>(
        grid: &[[bool; W]; H],
        width: usize,
        height: usize,
    ) -> Mask {
        let mut m: Mask = Mask::new();
        assert!(m.reset(width, height));
        for (y, row) in grid.iter().enumerate().take(height) {
            for (x, &on) in row.iter().enumerate().take(width) {
                if on {
                    m.row_mut(y)[x / 64] |= 1 << (x % 64);
                }
            }
        }
        m
    }

    fn mask_of(grid: &[[bool; 130]; 40]) -> Mask {
        mask_of_part(grid, 130, 40)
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
        let (components, _) = reference(&grid, 130, 40);
        let centroid = |c: &Component| {
            let n = f64::from(c.area);
            (c.area, c.sums[0] as f64 / n, c.sums[1] as f64 / n)
        };
        let mut want: heapless::Vec<(u32, f64, f64), 4800> = components.iter().map(centroid).collect();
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

    /// A reference component: area, box, integer moments.
    #[derive(Clone, Copy, Debug)]
    struct Component {
        area: u32,
        bbox: [u16; 4],
        sums: [u64; 5],
    }

    const W: usize = 200;
    const H: usize = 48;

    /// Flood fill (8-connected) of the top-left `width × height` of `grid` (at most W × H
    /// pixels), components in order of their first pixel in raster order, and the number
    /// of runs.
    fn reference<const GW: usize, const GH: usize>(
        grid: &[[bool; GW]; GH],
        width: usize,
        height: usize,
    ) -> (heapless::Vec<Component, 4800>, usize) {
        assert!(width * height <= W * H);
        let mut seen = [[false; GW]; GH];
        let mut out = heapless::Vec::new();
        let mut runs = 0;
        for y0 in 0..height {
            for x0 in 0..width {
                if grid[y0][x0] && (x0 == 0 || !grid[y0][x0 - 1]) {
                    runs += 1;
                }
                if !grid[y0][x0] || seen[y0][x0] {
                    continue;
                }
                let mut stack: heapless::Vec<(usize, usize), { W * H }> = heapless::Vec::new();
                stack.push((x0, y0)).unwrap();
                seen[y0][x0] = true;
                let mut c = Component { area: 0, bbox: [u16::MAX, u16::MAX, 0, 0], sums: [0; 5] };
                while let Some((x, y)) = stack.pop() {
                    let (xu, yu) = (x as u64, y as u64);
                    c.area += 1;
                    c.bbox = [
                        c.bbox[0].min(x as u16),
                        c.bbox[1].min(y as u16),
                        c.bbox[2].max(x as u16),
                        c.bbox[3].max(y as u16),
                    ];
                    for (s, v) in c.sums.iter_mut().zip([xu, yu, xu * xu, yu * yu, xu * yu]) {
                        *s += v;
                    }
                    for yy in y.saturating_sub(1)..=(y + 1).min(height - 1) {
                        for xx in x.saturating_sub(1)..=(x + 1).min(width - 1) {
                            if grid[yy][xx] && !seen[yy][xx] {
                                seen[yy][xx] = true;
                                stack.push((xx, yy)).unwrap();
                            }
                        }
                    }
                }
                out.push(c).unwrap();
            }
        }
        (out, runs)
    }

    #[test]
    fn labelling_matches_a_reference_on_random_masks() {
        let mut state = 7u64;
        let mut next = move || {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            state >> 33
        };
        let mut labeller = Labeller::new();
        let (mut overflowed, mut ties) = (0, 0);
        for case in 0..400 {
            let width = match case % 4 {
                0 => 64,
                1 => 128,
                _ => 1 + next() as usize % W,
            };
            let height = 1 + next() as usize % H;
            // Densities from sparse specks to near-solid; sometimes 1–3 px squares.
            let density = next() % 100;
            let squares = case % 3 == 0;
            let mut grid = [[false; W]; H];
            if squares {
                for _ in 0..(density as usize * width * height / 400) {
                    let (x, y, side) =
                        (next() as usize % width, next() as usize % height, 1 + next() as usize % 3);
                    for row in grid.iter_mut().take((y + side).min(height)).skip(y) {
                        for cell in row.iter_mut().take((x + side).min(width)).skip(x) {
                            *cell = true;
                        }
                    }
                }
            } else {
                for row in grid.iter_mut().take(height) {
                    for cell in row.iter_mut().take(width) {
                        *cell = next() % 100 < density;
                    }
                }
            }
            let mut m = mask_of_part(&grid, width, height);
            // Bits past the width are not pixels.
            if width % 64 != 0 && case % 2 == 1 {
                for y in 0..height {
                    m.row_mut(y)[width / 64] |= !0u64 << (width % 64);
                }
            }
            let (components, runs) = reference(&grid, width, height);
            let Ok(blobs) = labeller.label(&m) else {
                assert!(runs > MAX_RUNS, "case {case}: {runs} runs");
                continue;
            };
            assert_eq!(blobs.runs, runs, "case {case}");
            // The kept, in slot order: the first MAX_BLOBS components, then each larger than
            // the smallest kept (the latest of equals) takes its slot.
            let mut kept: heapless::Vec<usize, MAX_BLOBS> = heapless::Vec::new();
            for (i, c) in components.iter().enumerate() {
                if kept.push(i).is_err() {
                    let weakest = (0..MAX_BLOBS)
                        .min_by_key(|&s| (components[kept[s]].area, core::cmp::Reverse(kept[s])))
                        .unwrap();
                    if components[kept[weakest]].area < c.area {
                        kept[weakest] = i;
                    }
                }
            }
            // These are the largest, ties to the earlier.
            let mut order: heapless::Vec<usize, 4800> = (0..components.len()).collect();
            order.sort_unstable_by_key(|&i| (core::cmp::Reverse(components[i].area), i));
            let mut sorted = kept.clone();
            sorted.sort_unstable();
            let mut largest: heapless::Vec<usize, MAX_BLOBS> =
                order.iter().copied().take(MAX_BLOBS).collect();
            largest.sort_unstable();
            assert_eq!(sorted, largest, "case {case}");
            assert_eq!(blobs.dropped as usize, components.len() - kept.len(), "case {case}");
            assert_eq!(blobs.kept.len(), kept.len(), "case {case}");
            if components.len() > MAX_BLOBS {
                overflowed += 1;
                let last = components[order[MAX_BLOBS - 1]].area;
                ties += usize::from(components[order[MAX_BLOBS]].area == last);
            }
            for (blob, &i) in blobs.kept.iter().zip(&kept) {
                let c = components[i];
                assert_eq!(blob.area, c.area, "case {case}");
                assert_eq!(blob.bbox, c.bbox, "case {case}");
                assert_eq!(blob.sums, c.sums.map(|v| v as f64), "case {case}");
                assert!(blob.sums.iter().all(|v| v.is_sign_positive()));
            }
            // Filling keeps the box and never loses area.
            for i in 0..blobs.kept.len() {
                let filled = labeller.filled(i).unwrap();
                assert_eq!(filled.bbox, blobs.kept[i].bbox);
                assert!(filled.area >= blobs.kept[i].area);
            }
        }
        assert!(overflowed > 50 && ties > 10, "{overflowed} {ties}");
    }

    #[test]
    fn exactly_max_runs_is_not_an_error() {
        // 256 one-pixel runs per row of 512 px, rows apart: 16 rows are MAX_RUNS runs.
        for (rows, ok) in [(16, true), (17, false)] {
            let mut m: Mask = Mask::new();
            assert!(m.reset(512, 2 * rows));
            for y in 0..rows {
                for w in m.row_mut(2 * y) {
                    *w = 0x5555_5555_5555_5555;
                }
            }
            let got = Labeller::new().label(&m);
            assert_eq!(got.is_ok(), ok);
            if let Ok(blobs) = got {
                assert_eq!((blobs.runs, blobs.kept.len(), blobs.dropped), (MAX_RUNS, MAX_BLOBS, 4064));
            }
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
