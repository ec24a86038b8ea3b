//! Vision (paper Sec. II): from each frame, the ball's centre in normalized image
//! coordinates, and whether the thrower still holds it.
//!
//! Per frame, on one window (the dynamic RoI, or one stripe of the full-image search),
//! sampled every s-th pixel of every s-th row so that at most [`MAX_FRAME_SAMPLES`] pixels
//! are classified (s = 1 for the paper's 150×150 RoI):
//! 1. every sample to HLS and tested against the ball's and the glove's colour classes
//!    (`colour`): two bit masks;
//! 2. a 3×3 opening removes noise (`mask`) — at s = 1 only: a far ball 5 px across is
//!    two or three samples of a sampled window, which the opening would erase, and the
//!    area bound drops specks;
//! 3. connected components with their moments ([`blobs`]);
//! 4. ball candidates filtered by area, roundness and the window border; the one nearest
//!    the predicted position wins (the paper's neighbourhood criterion);
//! 5. its centroid is undistorted and normalized, then corrected for the sphere's
//!    projection bias: the image of a sphere is an ellipse whose centre s_e lies outward of
//!    the projection s of the sphere's centre, s = s_e / (1 + B²), B the ellipse's minor
//!    semi-axis in normalized units (exact for a perspective view of a sphere);
//! 6. the colour window adapts to the hue of the ball's own pixels ("equalized" test; at
//!    most [`MAX_ADAPT_SAMPLES`] of them), never beyond `max_hue_shift_deg` of the nominal
//!    hue;
//! 7. the RoI tracker and the release detector are updated.

pub mod blobs;
mod colour;
pub mod config;
pub mod frame;
mod mask;
pub mod release;
pub mod roi;

pub use blobs::{Blob, LabelError, MAX_BLOBS, MAX_RUNS};
pub use config::{ColourClass, MAX_ADAPT_SAMPLES, MAX_FRAME_SAMPLES, MAX_WINDOW_PIXELS, VisionConfig};
pub use frame::{BayerPattern, Channel, Frame, FrameError, PixelFormat};
pub use release::{Release, ReleaseDetector, Sighting};
pub use roi::{Tracker, Window};

use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

use crate::camera::{Intrinsics, LensError};
use crate::config::ConfigError;
use blobs::{Blobs, Labeller};
use colour::{Classifier, ColourTest, HlsPixel, row_rgb};
use config::MAX_WINDOW_WIDTH;
use mask::Mask;

/// The ball, measured in one frame.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Detection {
    /// Blob centroid, sensor pixels (distorted image, u right).
    pub u_px: f64,
    /// Blob centroid, sensor pixels (v down).
    pub v_px: f64,
    /// The projection of the ball's centre: undistorted, normalized, bias-corrected.
    pub s: Vector2<f64>,
    /// Blob area, px.
    pub area_px: u32,
    /// Semi-axes (major, minor) of the blob, px.
    pub semi_axes_px: (f64, f64),
    /// Middle of the frame's exposure, ns.
    pub t_mid_exposure_ns: u64,
}

/// Why a frame yielded no ball.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Miss {
    /// No pixel of the ball's colour survived noise removal.
    NoBallPixels,
    /// Blobs of the ball's colour, none ball-like (area, roundness or cut by the window).
    NoBallLikeBlob,
    /// Too many runs of ball colour to label within the bound: clutter.
    Clutter,
    /// The blob's centroid lies where the lens model cannot be inverted.
    OutsideLens,
}

/// Work done by one call, against its declared bounds.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Work {
    /// Pixels classified (≤ [`MAX_FRAME_SAMPLES`] a frame of the tracker's search).
    pub pixels: usize,
    /// Runs labelled, ball and glove masks (each ≤ [`MAX_RUNS`]).
    pub runs: [usize; 2],
    /// Blobs kept, ball and glove (each ≤ [`MAX_BLOBS`]), and blobs dropped over capacity.
    pub blobs: [usize; 2],
    /// Blobs over capacity, not kept.
    pub dropped_blobs: u32,
}

/// What one frame gave.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FrameReport {
    /// The window searched (sensor pixels).
    pub window: Window,
    /// Its sampling step: every `step`-th pixel of every `step`-th row was classified.
    pub step: u32,
    /// The ball, or why not.
    pub ball: Result<Detection, Miss>,
    /// The largest glove blob, if any.
    pub glove: Option<Sighting>,
    /// The release decision after this frame.
    pub release: Release,
    /// Work done.
    pub work: Work,
}

/// A frame the detector cannot search.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum VisionError {
    /// The requested window and the frame do not overlap.
    WindowOutsideFrame {
        /// The window asked for.
        window: Window,
    },
    /// The window exceeds the per-call bound (pixels or row width).
    WindowTooLarge {
        /// The window asked for.
        window: Window,
    },
    /// The frame does not come from the calibrated sensor (larger than it).
    SensorMismatch {
        /// Frame offset + size.
        right: u32,
        /// Frame offset + size.
        bottom: u32,
    },
}

/// Smallest move of an adapted hue centre that rebuilds its test, degrees.
const HUE_REBUILD_DEG: f64 = 0.05;

/// An angle difference wrapped to [−180, 180], degrees.
fn wrap_deg(d: f64) -> f64 {
    if d > 180.0 {
        d - 360.0
    } else if d < -180.0 {
        d + 360.0
    } else {
        d
    }
}

/// The adaptive hue of one colour class, with its test for the current centre.
#[derive(Clone, Copy, Debug, PartialEq)]
struct AdaptiveHue {
    class: ColourClass,
    centre_deg: f64,
    /// The test, built for a centre within `HUE_REBUILD_DEG` of `centre_deg`.
    test: ColourTest,
    test_centre_deg: f64,
}

impl AdaptiveHue {
    fn new(class: ColourClass) -> Self {
        let c = class.hue_deg;
        Self { class, centre_deg: c, test: ColourTest::new(&class, c, 0.0), test_centre_deg: c }
    }

    /// Moves the centre toward the mean hue of the class's pixels in `window` — those
    /// passing the test widened by the allowed shift, at most [`MAX_ADAPT_SAMPLES`] of
    /// them — by `hue_adapt_rate`, within `max_hue_shift_deg` of nominal.
    fn adapt(&mut self, frame: &Frame<'_>, window: &Window, row: &mut [[u8; 3]; MAX_WINDOW_WIDTH]) {
        let wide = ColourTest::new(&self.class, self.centre_deg, self.class.max_hue_shift_deg);
        let (ox, oy) = frame.offset();
        let step = window.sampling_step(MAX_ADAPT_SAMPLES);
        let samples = (window.width.div_ceil(step) as usize).min(MAX_WINDOW_WIDTH);
        let (mut sum, mut n) = (0.0, 0u32);
        for y in (window.y..window.y + window.height).step_by(step as usize) {
            let px = &mut row[..samples];
            row_rgb(frame, y - oy, window.x - ox, step as usize, px);
            for &[r, g, b] in px.iter() {
                let p = HlsPixel::new(r, g, b);
                if let Some(h) = p.hue_deg().filter(|_| wide.contains(&p)) {
                    sum += wrap_deg(h - self.centre_deg);
                    n += 1;
                }
            }
        }
        if n > 0 {
            let moved = self.centre_deg + self.class.hue_adapt_rate * sum / f64::from(n);
            let offset = wrap_deg(moved - self.class.hue_deg)
                .clamp(-self.class.max_hue_shift_deg, self.class.max_hue_shift_deg);
            self.centre_deg = libm::fmod(self.class.hue_deg + offset + 360.0, 360.0);
            // The tables are only worth rebuilding for a visible move.
            if libm::fabs(wrap_deg(self.centre_deg - self.test_centre_deg)) >= HUE_REBUILD_DEG {
                self.test = ColourTest::new(&self.class, self.centre_deg, 0.0);
                self.test_centre_deg = self.centre_deg;
            }
        }
    }
}

/// The vision pipeline's state and scratch memory (all fixed-size).
#[derive(Clone, Debug)]
pub struct Detector {
    config: VisionConfig,
    intrinsics: Intrinsics,
    ball: AdaptiveHue,
    glove: AdaptiveHue,
    tracker: Tracker,
    release: ReleaseDetector,
    masks: [Mask; 3],
    /// Pre-test: candidate 2×2 cells, and its dilation scratch.
    cells: [Mask<{ mask::CELL_WORDS }>; 2],
    labeller: Labeller,
    row: [[u8; 3]; MAX_WINDOW_WIDTH],
}

impl Detector {
    /// A detector for a camera with these intrinsics.
    pub fn new(config: &VisionConfig, intrinsics: &Intrinsics) -> Result<Self, ConfigError> {
        config.validate()?;
        intrinsics.validate()?;
        Ok(Self {
            config: *config,
            intrinsics: *intrinsics,
            ball: AdaptiveHue::new(config.ball),
            glove: AdaptiveHue::new(config.glove),
            tracker: Tracker::new(),
            release: ReleaseDetector::new(),
            masks: [Mask::new(), Mask::new(), Mask::new()],
            cells: [Mask::new(), Mask::new()],
            labeller: Labeller::new(),
            row: [[0; 3]; MAX_WINDOW_WIDTH],
        })
    }

    fn sensor(&self) -> (u32, u32) {
        (self.intrinsics.width_px, self.intrinsics.height_px)
    }

    /// The window the next frame should cover (the camera's RoI request).
    pub fn next_window(&self) -> Window {
        self.tracker.window(&self.config, self.sensor())
    }

    /// The predicted ball centroid of the next frame, sensor pixels.
    pub fn prediction(&self) -> Option<(f64, f64)> {
        self.tracker.prediction(&self.config)
    }

    /// The current hue window centres (ball, glove), degrees.
    pub fn hue_centres_deg(&self) -> (f64, f64) {
        (self.ball.centre_deg, self.glove.centre_deg)
    }

    /// Forgets the ball and the release, for the next throw (colour adaptation is kept).
    pub fn reset(&mut self) {
        self.tracker = Tracker::new();
        self.release.reset();
    }

    /// Processes one frame: searches [`Self::next_window`] within it, updates the RoI
    /// tracker, the colour adaptation and the release decision.
    pub fn process(&mut self, frame: &Frame<'_>) -> Result<FrameReport, VisionError> {
        let window = self.next_window();
        let report = self.search(frame, window, self.prediction(), MAX_FRAME_SAMPLES)?;
        let found = report.ball.ok().map(|d| (d.u_px, d.v_px));
        self.tracker.update(&self.config, self.sensor(), found);
        let ball = report.ball.ok().map(|d| Sighting { u_px: d.u_px, v_px: d.v_px, area_px: d.area_px });
        let release = self.release.update(&self.config, ball.as_ref(), report.glove.as_ref());
        Ok(FrameReport { release, ..report })
    }

    /// Searches `window` of `frame` as [`Self::process`] would (sampled within
    /// [`MAX_FRAME_SAMPLES`]), without touching the tracker or the release decision: a
    /// second detector's count of the work a frame gave the tracker.
    pub fn search_as_tracked(
        &mut self,
        frame: &Frame<'_>,
        window: Window,
    ) -> Result<FrameReport, VisionError> {
        self.search(frame, window, None, MAX_FRAME_SAMPLES)
    }

    /// Searches the whole of `frame` (or `window` of it), tile by tile, without
    /// touching the tracker or the release decision: one-shot detection (the CLI). The
    /// largest ball-like blob over all tiles wins.
    pub fn detect(&mut self, frame: &Frame<'_>, window: Option<Window>) -> Result<FrameReport, VisionError> {
        let (ox, oy) = frame.offset();
        let extent = Window { x: ox, y: oy, width: frame.width(), height: frame.height() };
        let area = match window {
            Some(w) => w.intersect(&extent).ok_or(VisionError::WindowOutsideFrame { window: w })?,
            None => extent,
        };
        if area.pixels() <= MAX_WINDOW_PIXELS {
            return self.search(frame, area, None, MAX_WINDOW_PIXELS);
        }
        let mut best: Option<FrameReport> = None;
        let mut work = Work::default();
        // The tallest tiles the bound allows, overlapping by half: unlike the tracker's
        // search for a far, small ball, a one-shot frame may show the ball large.
        let rows = (MAX_WINDOW_PIXELS / area.width.min(MAX_WINDOW_WIDTH as u32) as usize).min(256) as u32;
        let config = VisionConfig { stripe_rows: rows, stripe_overlap_rows: rows / 2, ..self.config };
        for s in roi::stripes(&config, (area.width, area.height)) {
            let w = Window { x: area.x + s.x, y: area.y + s.y, width: s.width, height: s.height };
            let r = self.search(frame, w, None, MAX_WINDOW_PIXELS)?;
            work.pixels += r.work.pixels;
            for k in 0..2 {
                work.runs[k] = work.runs[k].max(r.work.runs[k]);
                work.blobs[k] = work.blobs[k].max(r.work.blobs[k]);
            }
            work.dropped_blobs += r.work.dropped_blobs;
            let better = |a: &FrameReport, b: &FrameReport| match (&a.ball, &b.ball) {
                (Ok(x), Ok(y)) => x.area_px > y.area_px,
                (Ok(_), Err(_)) => true,
                _ => false,
            };
            let glove = match (r.glove, best.and_then(|b| b.glove)) {
                (Some(g), Some(h)) => Some(if g.area_px >= h.area_px { g } else { h }),
                (g, h) => g.or(h),
            };
            best = Some(match best {
                Some(b) if !better(&r, &b) => FrameReport { glove, ..b },
                _ => FrameReport { glove, ..r },
            });
        }
        Ok(FrameReport {
            window: area,
            work,
            ..best.ok_or(VisionError::WindowOutsideFrame { window: area })?
        })
    }

    /// One search of `window` in `frame`, sampled with the smallest step that classifies
    /// at most `samples` pixels (≤ [`MAX_WINDOW_PIXELS`]).
    fn search(
        &mut self,
        frame: &Frame<'_>,
        window: Window,
        prediction: Option<(f64, f64)>,
        samples: usize,
    ) -> Result<FrameReport, VisionError> {
        let (ox, oy) = frame.offset();
        let (right, bottom) = (ox + frame.width(), oy + frame.height());
        if right > self.intrinsics.width_px || bottom > self.intrinsics.height_px {
            return Err(VisionError::SensorMismatch { right, bottom });
        }
        let extent = Window { x: ox, y: oy, width: frame.width(), height: frame.height() };
        let w = window.intersect(&extent).ok_or(VisionError::WindowOutsideFrame { window })?;
        let step = w.sampling_step(samples.min(MAX_WINDOW_PIXELS));
        let (width, height) = (w.width.div_ceil(step) as usize, w.height.div_ceil(step) as usize);
        let sensor = self.sensor();
        let [ball_mask, glove_mask, scratch] = &mut self.masks;
        if width * height > MAX_WINDOW_PIXELS
            || !ball_mask.reset(width, height)
            || !glove_mask.reset(width, height)
        {
            return Err(VisionError::WindowTooLarge { window: w });
        }

        // 1. Classify.
        let classifier = Classifier::new(&self.ball.test, &self.glove.test);
        let words = width.div_ceil(64);
        let [cells, cell_scratch] = &mut self.cells;
        let local = Window { x: w.x - ox, y: w.y - oy, width: w.width, height: w.height };
        let pre_tested = step == 1 && classifier.candidate_cells(frame, &local, cells, cell_scratch);
        for y in 0..height {
            let (mut ball_row, mut glove_row) =
                ([0u64; MAX_WINDOW_WIDTH / 64], [0u64; MAX_WINDOW_WIDTH / 64]);
            let scratch_row = &mut self.row[..width];
            classifier.classify_row(
                frame,
                w.y - oy + step * y as u32,
                w.x - ox,
                step as usize,
                scratch_row,
                pre_tested.then(|| cells.row(y / 2)),
                &mut ball_row,
                &mut glove_row,
            );
            ball_mask.row_mut(y).copy_from_slice(&ball_row[..words]);
            glove_mask.row_mut(y).copy_from_slice(&glove_row[..words]);
        }
        // 2. Noise removal.
        if self.config.opening && step == 1 {
            ball_mask.open(scratch);
            glove_mask.open(scratch);
        }
        let mut work = Work { pixels: width * height, ..Work::default() };

        // 3.–4. Ball: label, filter, select.
        let ball = match self.labeller.label(ball_mask) {
            Err(LabelError::TooManyRuns) => Err(Miss::Clutter),
            Ok(blobs) => {
                let blobs = blobs.upscaled(step, &w);
                work.runs[0] = blobs.runs;
                work.blobs[0] = blobs.kept.len();
                work.dropped_blobs += blobs.dropped;
                // The chosen blob, holes filled, before the glove's labelling reuses the runs.
                select_ball(&self.config, &blobs, &w, sensor, prediction)
                    .map(|i| self.labeller.filled(i).map_or(blobs.kept[i], |b| b.upscaled(step, &w)))
            }
        };
        // Glove: the largest blob big enough.
        let glove = match self.labeller.label(glove_mask) {
            Err(LabelError::TooManyRuns) => None,
            Ok(blobs) => {
                let blobs = blobs.upscaled(step, &w);
                work.runs[1] = blobs.runs;
                work.blobs[1] = blobs.kept.len();
                work.dropped_blobs += blobs.dropped;
                blobs
                    .kept
                    .iter()
                    .filter(|b| b.area >= self.config.glove_min_area_px)
                    .max_by_key(|b| b.area)
                    .map(|b| {
                        let (cx, cy) = b.centroid();
                        Sighting { u_px: f64::from(w.x) + cx, v_px: f64::from(w.y) + cy, area_px: b.area }
                    })
            }
        };

        // 5. Measurement.
        let ball =
            ball.and_then(|blob| self.measure(&blob, &w, frame.t_mid_exposure_ns()).map(|d| (d, blob)));
        // 6. Colour adaptation on the ball's own pixels.
        if let Ok((_, blob)) = &ball {
            let bbox = Window {
                x: w.x + u32::from(blob.bbox[0]),
                y: w.y + u32::from(blob.bbox[1]),
                width: u32::from(blob.bbox[2] - blob.bbox[0]) + 1,
                height: u32::from(blob.bbox[3] - blob.bbox[1]) + 1,
            };
            self.ball.adapt(frame, &bbox, &mut self.row);
        }
        Ok(FrameReport {
            window: w,
            step,
            ball: ball.map(|(d, _)| d),
            glove,
            release: self.release.state(),
            work,
        })
    }

    /// Centroid → undistorted, normalized, bias-corrected measurement.
    fn measure(&self, blob: &Blob, w: &Window, t_ns: u64) -> Result<Detection, Miss> {
        let (cx, cy) = blob.centroid();
        let (u, v) = (f64::from(w.x) + cx, f64::from(w.y) + cy);
        let s_e = self.intrinsics.undistort(&Vector2::new(u, v)).map_err(|e| match e {
            LensError::NonFinite | LensError::NotInvertible { .. } => Miss::OutsideLens,
        })?;
        let (major, minor) = blob.semi_axes();
        // The minor semi-axis is perpendicular to the radial direction, where the local
        // magnification is the focal length (distortion's effect on it is second order).
        let b = minor / (0.5 * (self.intrinsics.fx_px + self.intrinsics.fy_px));
        Ok(Detection {
            u_px: u,
            v_px: v,
            s: s_e / (1.0 + b * b),
            area_px: blob.area,
            semi_axes_px: (major, minor),
            t_mid_exposure_ns: t_ns,
        })
    }
}

/// The ball among `blobs` of window `w` (its index): area and roundness in range, not cut
/// by a window edge inside the image; nearest the prediction, else the largest.
fn select_ball(
    config: &VisionConfig,
    blobs: &Blobs,
    w: &Window,
    sensor: (u32, u32),
    prediction: Option<(f64, f64)>,
) -> Result<usize, Miss> {
    if blobs.kept.is_empty() {
        return Err(Miss::NoBallPixels);
    }
    let last_x = (w.width - 1) as u16;
    let last_y = (w.height - 1) as u16;
    let cut = |b: &Blob| {
        (b.bbox[0] == 0 && w.x > 0)
            || (b.bbox[1] == 0 && w.y > 0)
            || (b.bbox[2] == last_x && w.x + w.width < sensor.0)
            || (b.bbox[3] == last_y && w.y + w.height < sensor.1)
    };
    let ball_like = |b: &&Blob| {
        (config.min_area_px..=config.max_area_px).contains(&b.area)
            && !cut(b)
            && b.roundness() >= config.min_roundness
    };
    let distance = |b: &Blob| {
        let (cx, cy) = b.centroid();
        prediction.map_or(0.0, |(u, v)| libm::hypot(f64::from(w.x) + cx - u, f64::from(w.y) + cy - v))
    };
    blobs
        .kept
        .iter()
        .enumerate()
        .filter(|(_, b)| ball_like(b))
        // Nearest the prediction; without one (or at equal distance), the largest.
        .min_by(|(_, a), (_, b)| distance(a).total_cmp(&distance(b)).then(b.area.cmp(&a.area)))
        .map(|(i, _)| i)
        .ok_or(Miss::NoBallLikeBlob)
}

#[cfg(test)]
mod tests {
    use super::*;

    const W: u32 = 160;
    const H: u32 = 120;

    /// A flat disc of hue `hue_deg` (sector 0: red to yellow), S = 0.9, V = 230, radius
    /// 14 px at (80.3, 60.6) on mid grey.
    fn disc_frame(hue_deg: f64) -> [u8; (W * H * 3) as usize] {
        let (max, min) = (230.0, 23.0);
        let mid = min + (max - min) * hue_deg / 60.0;
        let ball = [max as u8, libm::round(mid) as u8, min as u8];
        let mut data = [0u8; (W * H * 3) as usize];
        for y in 0..H {
            for x in 0..W {
                let (dx, dy) = (f64::from(x) - 80.3, f64::from(y) - 60.6);
                let px = if dx * dx + dy * dy <= 14.0 * 14.0 { ball } else { [120, 118, 115] };
                let i = ((y * W + x) * 3) as usize;
                data[i..i + 3].copy_from_slice(&px);
            }
        }
        data
    }

    fn detector() -> Detector {
        let intrinsics =
            Intrinsics { width_px: W, height_px: H, cx_px: 79.5, cy_px: 59.5, ..Intrinsics::default() };
        Detector::new(&VisionConfig::default(), &intrinsics).unwrap()
    }

    #[test]
    fn the_hue_window_follows_the_ball_but_never_beyond_its_bound() {
        let nominal = ColourClass::ORANGE_BALL.hue_deg;
        for (offset, want) in [(3.0, 3.0), (10.0, ColourClass::ORANGE_BALL.max_hue_shift_deg)] {
            let data = disc_frame(nominal + offset);
            let frame =
                Frame::new(&data, W, H, (3 * W) as usize, PixelFormat::Rgb8, (0, 0), (W, H), 0).unwrap();
            let mut d = detector();
            for _ in 0..80 {
                assert!(d.detect(&frame, None).unwrap().ball.is_ok());
            }
            let shift = d.hue_centres_deg().0 - nominal;
            assert!((shift - want).abs() < 0.3, "ball at +{offset}°: window moved {shift:.2}°");
        }
    }

    #[test]
    fn a_flat_disc_is_measured_at_its_centre() {
        let data = disc_frame(25.0);
        let frame = Frame::new(&data, W, H, (3 * W) as usize, PixelFormat::Rgb8, (0, 0), (W, H), 0).unwrap();
        let report = detector().detect(&frame, None).unwrap();
        let ball = report.ball.unwrap();
        // A binary disc of radius 14: its pixel quantization moves the centroid < 0.1 px.
        assert!((ball.u_px - 80.3).abs() < 0.1 && (ball.v_px - 60.6).abs() < 0.1, "{ball:?}");
        // s = s_e / (1 + B²) with B = 14 / 400.
        let b = ball.semi_axes_px.1 / 400.0;
        let s_e = Vector2::new((ball.u_px - 79.5) / 400.0, (ball.v_px - 59.5) / 400.0);
        assert!((ball.s - s_e / (1.0 + b * b)).norm() < 1e-12);
        assert!((ball.semi_axes_px.1 - 14.0).abs() < 0.3);
    }
}
