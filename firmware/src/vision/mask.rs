//! Binary masks of a search window, one bit per pixel, and the 3×3 opening that removes
//! noise (isolated pixels, lines thinner than 3 px) before labelling.

use super::config::{MAX_WINDOW_PIXELS, MAX_WINDOW_WIDTH};

/// Words of a window's mask: every row rounded up to whole words.
pub(crate) const WORDS: usize = MAX_WINDOW_PIXELS / 64 + 256;

/// Words of a mask of the window's 2×2 cells.
pub(crate) const CELL_WORDS: usize = WORDS / 4 + 64;

/// A `width × height` bit mask of at most `N` words, rows of whole `u64` words, bit i of
/// a row's word j is pixel 64 j + i.
#[derive(Clone, Debug)]
pub(crate) struct Mask<const N: usize = WORDS> {
    words: [u64; N],
    width: usize,
    height: usize,
    stride: usize,
}

impl<const N: usize> Mask<N> {
    pub(crate) const fn new() -> Self {
        Self { words: [0; N], width: 0, height: 0, stride: 0 }
    }

    /// Clears the mask to `width × height`; false if that exceeds the capacity.
    pub(crate) fn reset(&mut self, width: usize, height: usize) -> bool {
        let stride = width.div_ceil(64);
        if width > MAX_WINDOW_WIDTH || stride * height > N {
            return false;
        }
        (self.width, self.height, self.stride) = (width, height, stride);
        self.words[..stride * height].fill(0);
        true
    }

    pub(crate) fn width(&self) -> usize {
        self.width
    }

    pub(crate) fn height(&self) -> usize {
        self.height
    }

    /// Row `y`'s words.
    pub(crate) fn row(&self, y: usize) -> &[u64] {
        &self.words[y * self.stride..(y + 1) * self.stride]
    }

    pub(crate) fn row_mut(&mut self, y: usize) -> &mut [u64] {
        &mut self.words[y * self.stride..(y + 1) * self.stride]
    }

    /// Morphological opening with a 3×3 square (erosion, then dilation), using `scratch`.
    /// Pixels outside the window count as background.
    pub(crate) fn open(&mut self, scratch: &mut Mask<N>) {
        // An empty mask (the glove's, mostly) stays empty.
        if self.words[..self.stride * self.height].iter().all(|&w| w == 0) {
            return;
        }
        // A window this mask fits in also fits the scratch mask.
        scratch.reset(self.width, self.height);
        spread(self, scratch, |a, b| a & b, true);
        spread(scratch, self, |a, b| a | b, false);
    }
}

impl<const N: usize> Mask<N> {
    /// Morphological dilation with a 3×3 square, using `scratch`.
    pub(crate) fn dilate(&mut self, scratch: &mut Mask<N>) {
        scratch.reset(self.width, self.height);
        spread(self, scratch, |a, b| a | b, false);
        core::mem::swap(&mut self.words, &mut scratch.words);
    }
}

/// `dst` = the 3×3 neighbourhood of `src` combined by `op`: AND for erosion (`erode`),
/// OR for dilation; outside the window is 0.
fn spread<const N: usize>(src: &Mask<N>, dst: &mut Mask<N>, op: impl Fn(u64, u64) -> u64, erode: bool) {
    let (h, stride) = (src.height, src.stride);
    let tail = if src.width.is_multiple_of(64) { !0 } else { (1u64 << (src.width % 64)) - 1 };
    for y in 0..h {
        for j in 0..stride {
            let mut acc = if erode { !0 } else { 0 };
            for yy in [y.wrapping_sub(1), y, y + 1] {
                let row = if yy < h { Some(src.row(yy)) } else { None };
                let word = |k: usize| row.and_then(|r| r.get(k)).copied().unwrap_or(0);
                let (w, left, right) = (word(j), if j > 0 { word(j - 1) } else { 0 }, word(j + 1));
                // Pixel i's neighbours i − 1 and i + 1, across word boundaries.
                let west = (w << 1) | (left >> 63);
                let east = (w >> 1) | (right << 63);
                acc = op(acc, op(w, op(west, east)));
            }
            dst.row_mut(y)[j] = if j + 1 == stride { acc & tail } else { acc };
        }
    }
}

#[cfg(test)]
// Grid references are clearest with explicit indices.
#[allow(clippy::needless_range_loop)]
mod tests {
    use super::*;

    fn set(m: &mut Mask, x: usize, y: usize) {
        m.row_mut(y)[x / 64] |= 1 << (x % 64);
    }

    fn get(m: &Mask, x: usize, y: usize) -> bool {
        m.row(y)[x / 64] >> (x % 64) & 1 == 1
    }

    /// Reference opening on a plain boolean grid.
    fn reference_open(grid: &[[bool; 140]; 20]) -> [[bool; 140]; 20] {
        let at = |g: &[[bool; 140]; 20], x: i32, y: i32| {
            (0..20).contains(&y) && (0..140).contains(&x) && g[y as usize][x as usize]
        };
        let mut eroded = [[false; 140]; 20];
        for y in 0..20 {
            for x in 0..140 {
                eroded[y][x] = (-1..=1).all(|dy| (-1..=1).all(|dx| at(grid, x as i32 + dx, y as i32 + dy)));
            }
        }
        let mut out = [[false; 140]; 20];
        for y in 0..20 {
            for x in 0..140 {
                out[y][x] = (-1..=1).any(|dy| (-1..=1).any(|dx| at(&eroded, x as i32 + dx, y as i32 + dy)));
            }
        }
        out
    }

    #[test]
    fn opening_matches_the_reference_across_word_boundaries() {
        let mut state = 3u64;
        let mut grid = [[false; 140]; 20];
        let (mut m, mut scratch): (Mask, Mask) = (Mask::new(), Mask::new());
        assert!(m.reset(140, 20));
        for (y, row) in grid.iter_mut().enumerate() {
            for (x, cell) in row.iter_mut().enumerate() {
                state = state.wrapping_mul(6364136223846793005).wrapping_add(1);
                // Blocks plus noise: some structure survives, isolated pixels do not.
                *cell = (x / 7 + y / 5) % 3 == 0 || (state >> 60) == 0;
                if *cell {
                    set(&mut m, x, y);
                }
            }
        }
        m.open(&mut scratch);
        let want = reference_open(&grid);
        for y in 0..20 {
            for x in 0..140 {
                assert_eq!(get(&m, x, y), want[y][x], "({x}, {y})");
            }
        }
    }

    #[test]
    fn capacity_is_enforced() {
        let mut m: Mask = Mask::new();
        assert!(m.reset(MAX_WINDOW_WIDTH, MAX_WINDOW_PIXELS / MAX_WINDOW_WIDTH));
        assert!(m.reset(256, 256));
        assert!(!m.reset(MAX_WINDOW_WIDTH + 1, 1));
        assert!(!m.reset(64, WORDS + 1));
    }
}
