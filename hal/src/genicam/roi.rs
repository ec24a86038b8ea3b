//! Where the fixed-size RoI goes for a requested window: centred on it, inside the
//! sensor, on the camera's offset grid.

use firmware::vision::Window;

/// The offsets one axis of the camera accepts: `min + k·inc`, at most `max`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct OffsetGrid {
    /// Smallest offset, px.
    pub min: u32,
    /// Largest offset that keeps the RoI on the sensor, px.
    pub max: u32,
    /// Step, px (≥ 1).
    pub inc: u32,
}

impl OffsetGrid {
    /// The grid of an axis of `sensor` pixels for a RoI `roi` pixels long, from the
    /// camera's bounds and increment of the offset feature. A Bayer mosaic keeps its phase
    /// only on even offsets: `even` doubles an odd increment. `None` when no offset fits
    /// (the RoI is longer than the sensor, or the bounds are empty).
    pub fn new(bounds: (i64, i64), inc: i64, sensor: u32, roi: u32, even: bool) -> Option<Self> {
        let min = u32::try_from(bounds.0.max(0)).ok()?;
        let on_sensor = sensor.checked_sub(roi)?;
        let max = u32::try_from(bounds.1.max(0)).ok()?.min(on_sensor);
        let inc = u32::try_from(inc.max(1)).ok()?;
        let inc = if even && inc % 2 == 1 { inc.checked_mul(2)? } else { inc };
        (min <= max).then_some(Self { min, max, inc })
    }

    /// The grid point nearest `want` (which may lie off the sensor, even negative).
    pub fn snap(&self, want: i64) -> u32 {
        let (min, max, inc) = (i64::from(self.min), i64::from(self.max), i64::from(self.inc));
        let clamped = want.clamp(min, max);
        // Round to the nearest step; the last step may overshoot max: one step back.
        let k = (clamped - min + inc / 2) / inc;
        let mut offset = min + k * inc;
        if offset > max {
            offset -= inc;
        }
        // min ≤ offset ≤ max ≤ u32::MAX by construction.
        u32::try_from(offset).unwrap_or(self.min)
    }
}

/// The offsets of a `roi` (width, height) RoI centred on `window`. A window larger than
/// the RoI (the firmware's full-image search stripes) gets the RoI over its centre only:
/// with Width and Height fixed while acquiring, that is all one frame can cover.
pub fn place(window: Window, roi: (u32, u32), grid: (OffsetGrid, OffsetGrid)) -> (u32, u32) {
    // Twice the window's centre minus the RoI, halved: integer, no float rounding.
    let start = |pos: u32, len: u32, roi: u32| (2 * i64::from(pos) + i64::from(len) - i64::from(roi)) / 2;
    (grid.0.snap(start(window.x, window.width, roi.0)), grid.1.snap(start(window.y, window.height, roi.1)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_roi_is_centred_clamped_and_snapped() {
        let x = OffsetGrid::new((0, 2048), 4, 2048, 150, true).unwrap();
        let y = OffsetGrid::new((0, 2048), 1, 1536, 150, true).unwrap();
        assert_eq!((x.max, x.inc, y.max, y.inc), (1898, 4, 1386, 2));
        // Centred on (500, 400): 425, 325 → nearest multiples of 4 and 2.
        let w = Window { x: 480, y: 380, width: 40, height: 40 };
        assert_eq!(place(w, (150, 150), (x, y)), (424, 326));
        // Off the top-left corner: clamped to 0.
        assert_eq!(place(Window { x: 0, y: 0, width: 10, height: 10 }, (150, 150), (x, y)), (0, 0));
        // Off the bottom-right: the largest grid point that keeps the RoI on the sensor.
        let far = Window { x: 2040, y: 1530, width: 8, height: 6 };
        assert_eq!(place(far, (150, 150), (x, y)), (1896, 1386));
        // A full-image stripe wider than the RoI: its centre.
        let stripe = Window { x: 0, y: 0, width: 2048, height: 200 };
        assert_eq!(place(stripe, (150, 150), (x, y)), (948, 26));
        // Not a Bayer format: odd offsets are fine.
        let odd = OffsetGrid::new((0, 2048), 1, 2048, 150, false).unwrap();
        assert_eq!(odd.snap(101), 101);
        assert_eq!(x.snap(101), 100);
    }

    #[test]
    fn a_roi_that_cannot_fit_has_no_grid() {
        assert_eq!(OffsetGrid::new((0, 2048), 1, 100, 150, false), None);
        assert_eq!(OffsetGrid::new((10, 5), 1, 2048, 150, false), None);
        // The whole sensor: one position.
        let g = OffsetGrid::new((0, 0), 2, 150, 150, true).unwrap();
        assert_eq!((g.snap(-5), g.snap(70)), (0, 0));
        // A grid starting at an odd minimum stays on it.
        let g = OffsetGrid::new((3, 100), 4, 400, 150, false).unwrap();
        assert_eq!((g.snap(0), g.snap(8), g.snap(100)), (3, 7, 99));
    }
}
