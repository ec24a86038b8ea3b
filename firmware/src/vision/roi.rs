//! The dynamic region of interest (paper Sec. II): after a detection, a square window
//! centred on a first-order prediction of the next centroid; each miss widens it and
//! extrapolates further; after `misses_before_full_search` misses the whole image is
//! searched in overlapping stripes, one per frame, so no call exceeds the pixel bound.

use serde::{Deserialize, Serialize};

use super::config::{MAX_ROI_SIDE, MAX_WINDOW_WIDTH, VisionConfig};

/// A rectangle of sensor pixels.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Window {
    /// Left column.
    pub x: u32,
    /// Top row.
    pub y: u32,
    /// Columns.
    pub width: u32,
    /// Rows.
    pub height: u32,
}

impl Window {
    /// Pixels covered.
    pub fn pixels(&self) -> usize {
        self.width as usize * self.height as usize
    }

    /// Samples taken when every `step`-th pixel of every `step`-th row is read, from the
    /// top-left corner.
    pub fn samples(&self, step: u32) -> usize {
        let step = step.max(1);
        self.width.div_ceil(step) as usize * self.height.div_ceil(step) as usize
    }

    /// The smallest step whose samples fit in `bound` (at least 1). Bounded by the
    /// window's longer side, whose step takes a single sample.
    pub fn sampling_step(&self, bound: usize) -> u32 {
        let longest = self.width.max(self.height).max(1);
        (1..longest).find(|&s| self.samples(s) <= bound).unwrap_or(longest)
    }

    /// The overlap with `other`, if any (a window past `u32::MAX` ends there).
    pub fn intersect(&self, other: &Window) -> Option<Window> {
        let (x0, y0) = (self.x.max(other.x), self.y.max(other.y));
        let x1 = self.x.saturating_add(self.width).min(other.x.saturating_add(other.width));
        let y1 = self.y.saturating_add(self.height).min(other.y.saturating_add(other.height));
        (x0 < x1 && y0 < y1).then(|| Window { x: x0, y: y0, width: x1 - x0, height: y1 - y0 })
    }
}

/// Where the ball was last seen and where to look next.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tracker {
    /// The last two centroids (u, v), newest first.
    last: Option<(f64, f64)>,
    previous: Option<(f64, f64)>,
    misses: u32,
    stripe: u32,
}

impl Default for Tracker {
    fn default() -> Self {
        Self::new()
    }
}

impl Tracker {
    /// Nothing seen: full-image search from the top stripe.
    pub const fn new() -> Self {
        Self { last: None, previous: None, misses: 0, stripe: 0 }
    }

    /// The predicted centroid of the next frame, if the ball is being tracked.
    pub fn prediction(&self, config: &VisionConfig) -> Option<(f64, f64)> {
        let last = self.last.filter(|_| self.misses <= config.misses_before_full_search)?;
        // Constant image velocity; each missed frame is one more step ahead.
        let steps = f64::from(self.misses + 1);
        Some(match self.previous {
            Some(p) => (last.0 + steps * (last.0 - p.0), last.1 + steps * (last.1 - p.1)),
            None => last,
        })
    }

    /// The window to search in the next frame, on a `sensor` (width, height) image.
    pub fn window(&self, config: &VisionConfig, sensor: (u32, u32)) -> Window {
        match self.prediction(config) {
            Some((u, v)) => {
                let grown =
                    f64::from(config.roi_px) * libm::pow(config.roi_widen_factor, f64::from(self.misses));
                let side = (grown.min(f64::from(MAX_ROI_SIDE)) as u32).min(sensor.0).min(sensor.1);
                // Centred on the prediction, clamped into the image.
                let start = |c: f64, extent: u32| {
                    let s = libm::round(c - f64::from(side) / 2.0).max(0.0) as u32;
                    s.min(extent - side)
                };
                Window { x: start(u, sensor.0), y: start(v, sensor.1), width: side, height: side }
            }
            None => stripe(config, sensor, self.stripe),
        }
    }

    /// Records a frame's result: the centroid found, or a miss.
    pub fn update(&mut self, config: &VisionConfig, sensor: (u32, u32), found: Option<(f64, f64)>) {
        match found {
            Some(c) => {
                self.previous = if self.misses == 0 { self.last } else { None };
                self.last = Some(c);
                self.misses = 0;
            }
            None if self.prediction(config).is_some() => {
                self.misses += 1;
                if self.misses > config.misses_before_full_search {
                    *self = Self { stripe: 0, ..Self::new() };
                }
            }
            None => self.stripe = (self.stripe + 1) % tile_count(config, sensor),
        }
    }
}

/// Number of overlapping spans of at most `span` covering `extent`, `overlap` apart.
fn span_count(extent: u32, span: u32, overlap: u32) -> u32 {
    if extent <= span { 1 } else { (extent - overlap).div_ceil(span - overlap) }
}

/// Tiles per image: rows of stripes, each stripe cut into columns no wider than the
/// window bound (a single column for sensors up to 512 px wide).
fn tile_count(config: &VisionConfig, sensor: (u32, u32)) -> u32 {
    let overlap = config.stripe_overlap_rows;
    span_count(sensor.0, MAX_WINDOW_WIDTH as u32, overlap) * span_count(sensor.1, config.stripe_rows, overlap)
}

/// Tile `k` of the full-image search, row-major: `stripe_rows` tall and at most 512 px
/// wide, overlapping its neighbours by `stripe_overlap_rows` so a ball up to that size is
/// whole in one of them.
pub fn stripe(config: &VisionConfig, sensor: (u32, u32), k: u32) -> Window {
    let overlap = config.stripe_overlap_rows;
    let (max_w, max_h) = (MAX_WINDOW_WIDTH as u32, config.stripe_rows);
    let columns = span_count(sensor.0, max_w, overlap);
    let (width, height) = (max_w.min(sensor.0), max_h.min(sensor.1));
    let (col, row) = (k % columns, k / columns);
    let x = (col * (max_w - overlap)).min(sensor.0 - width);
    let y = (row * (max_h - overlap)).min(sensor.1 - height);
    Window { x, y, width, height }
}

/// All tiles of the full image, top to bottom, left to right.
pub fn stripes(config: &VisionConfig, sensor: (u32, u32)) -> impl Iterator<Item = Window> + '_ {
    (0..tile_count(config, sensor)).map(move |k| stripe(config, sensor, k))
}

#[cfg(test)]
mod tests {
    use super::*;

    const SENSOR: (u32, u32) = (500, 375);

    #[test]
    fn windows_past_u32_max_intersect_without_overflow() {
        // Found by fuzzing (vision_frame): `x + width` overflowed.
        let edge = Window { x: u32::MAX - 4, y: 0, width: 4, height: 4 };
        let huge = Window { x: 2, y: 1, width: u32::MAX, height: u32::MAX };
        assert_eq!(edge.intersect(&huge), Some(Window { x: u32::MAX - 4, y: 1, width: 4, height: 3 }));
        assert_eq!(
            huge.intersect(&huge),
            Some(Window { x: 2, y: 1, width: u32::MAX - 2, height: u32::MAX - 1 })
        );
    }

    #[test]
    fn stripes_cover_the_image_with_overlap() {
        let config = VisionConfig::default();
        let mut covered = [0u8; 375];
        let mut last_y = None;
        for w in stripes(&config, SENSOR) {
            assert_eq!((w.x, w.width, w.height), (0, 500, config.stripe_rows));
            for row in &mut covered[w.y as usize..(w.y + w.height) as usize] {
                *row += 1;
            }
            if let Some(prev) = last_y {
                assert!(w.y > prev && w.y - prev <= config.stripe_rows - config.stripe_overlap_rows);
            }
            last_y = Some(w.y);
        }
        assert!(covered.iter().all(|&c| c >= 1));
    }

    #[test]
    fn a_wide_sensor_is_tiled_within_the_window_bound() {
        let config = VisionConfig::default();
        let sensor = (1280, 1024);
        let mut covered = [[false; 1280]; 1024];
        for w in stripes(&config, sensor) {
            assert!(w.width <= 512 && w.pixels() <= crate::vision::MAX_WINDOW_PIXELS);
            for row in &mut covered[w.y as usize..(w.y + w.height) as usize] {
                for c in &mut row[w.x as usize..(w.x + w.width) as usize] {
                    *c = true;
                }
            }
        }
        assert!(covered.iter().all(|r| r.iter().all(|&c| c)));
    }

    #[test]
    fn the_sampling_step_is_the_smallest_that_fits() {
        let bound = crate::vision::config::MAX_FRAME_SAMPLES;
        let w = |width, height| Window { x: 0, y: 0, width, height };
        for (width, height, step) in
            [(150, 150, 1), (151, 150, 2), (225, 225, 2), (256, 256, 2), (500, 96, 2)]
        {
            let win = w(width, height);
            assert_eq!(win.sampling_step(bound), step, "{width}×{height}");
            assert!(win.samples(step) <= bound && (step == 1 || win.samples(step - 1) > bound));
        }
        // Every pixel sampled once at step 1; one sample when the bound is 1.
        assert_eq!(w(37, 11).samples(1), 37 * 11);
        assert_eq!(w(37, 11).sampling_step(1), 37);
        assert_eq!(w(7, 5).samples(3), 3 * 2);
    }

    #[test]
    fn the_roi_follows_a_first_order_prediction_and_widens_on_misses() {
        let config = VisionConfig::default();
        let mut t = Tracker::new();
        t.update(&config, SENSOR, Some((100.0, 100.0)));
        t.update(&config, SENSOR, Some((110.0, 104.0)));
        assert_eq!(t.prediction(&config), Some((120.0, 108.0)));
        let w = t.window(&config, SENSOR);
        assert_eq!((w.x, w.y, w.width, w.height), (45, 33, 150, 150));
        t.update(&config, SENSOR, None);
        assert_eq!(t.prediction(&config), Some((130.0, 112.0)));
        assert_eq!(t.window(&config, SENSOR).width, 225);
        t.update(&config, SENSOR, None);
        assert_eq!(t.window(&config, SENSOR).width, 256);
        // Clamped into the image near a corner.
        let mut edge = Tracker::new();
        edge.update(&config, SENSOR, Some((495.0, 370.0)));
        let w = edge.window(&config, SENSOR);
        assert_eq!((w.x + w.width, w.y + w.height), SENSOR);
        // The third miss still widens (to the cap); the fourth returns to stripes.
        t.update(&config, SENSOR, None);
        assert_eq!(t.window(&config, SENSOR).width, 256);
        t.update(&config, SENSOR, None);
        assert_eq!(t.window(&config, SENSOR), stripe(&config, SENSOR, 0));
        t.update(&config, SENSOR, None);
        assert_eq!(t.window(&config, SENSOR), stripe(&config, SENSOR, 1));
    }
}
