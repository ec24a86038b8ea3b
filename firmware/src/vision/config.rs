//! Vision parameters (paper Sec. II), with defaults for an orange ball on an ordinary
//! indoor scene and the paper's 150×150 RoI.

use serde::{Deserialize, Serialize};

use crate::config::{ConfigError, require};

/// A colour class in HLS: hue window, saturation band and lightness guard.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ColourClass {
    /// Nominal hue, degrees in [0, 360).
    pub hue_deg: f64,
    /// Half-width of the accepted hue window, degrees.
    pub hue_half_width_deg: f64,
    /// Farthest the adapted window centre may drift from the nominal hue, degrees
    /// (the "equalized" test; in a small RoI the background dominates any histogram).
    pub max_hue_shift_deg: f64,
    /// Fraction of the way to the histogram's mean hue the centre moves per frame.
    pub hue_adapt_rate: f64,
    /// Saturation band [min, max] of chroma over value, d/max, in [0, 1].
    pub saturation_min: f64,
    /// See `saturation_min`.
    pub saturation_max: f64,
    /// Lightness guard [min, max], in [0, 1]: rejects black and specular white.
    pub lightness_min: f64,
    /// See `lightness_min`.
    pub lightness_max: f64,
}

impl ColourClass {
    /// An orange ball: hue ≈ 15–30°, well saturated. Skin and brown wood share its hue;
    /// they are told apart by saturation d/max (light skin ≈ 0.53, dark skin ≈ 0.74, wood
    /// ≈ 0.5, the dyed ball ≈ 0.9).
    pub const ORANGE_BALL: Self = Self {
        hue_deg: 22.0,
        hue_half_width_deg: 12.0,
        max_hue_shift_deg: 6.0,
        hue_adapt_rate: 0.1,
        saturation_min: 0.8,
        saturation_max: 1.0,
        lightness_min: 0.12,
        lightness_max: 0.92,
    };

    /// A blue glove.
    pub const BLUE_GLOVE: Self = Self {
        hue_deg: 220.0,
        hue_half_width_deg: 20.0,
        max_hue_shift_deg: 8.0,
        hue_adapt_rate: 0.1,
        saturation_min: 0.35,
        saturation_max: 1.0,
        lightness_min: 0.1,
        lightness_max: 0.9,
    };

    fn validate(&self, name: Fields) -> Result<(), ConfigError> {
        let unit = |x: f64| (0.0..=1.0).contains(&x);
        require((0.0..360.0).contains(&self.hue_deg), name.hue, "must be in [0, 360)")?;
        require(
            self.hue_half_width_deg > 0.0 && self.hue_half_width_deg <= 60.0,
            name.half_width,
            "must be in (0, 60]",
        )?;
        require((0.0..=60.0).contains(&self.max_hue_shift_deg), name.max_shift, "must be in [0, 60]")?;
        require((0.0..=1.0).contains(&self.hue_adapt_rate), name.rate, "must be in [0, 1]")?;
        require(
            unit(self.saturation_min)
                && unit(self.saturation_max)
                && self.saturation_min < self.saturation_max,
            name.saturation,
            "must satisfy 0 <= saturation_min < saturation_max <= 1",
        )?;
        require(
            unit(self.lightness_min) && unit(self.lightness_max) && self.lightness_min < self.lightness_max,
            name.lightness,
            "must satisfy 0 <= lightness_min < lightness_max <= 1",
        )
    }
}

impl Default for ColourClass {
    fn default() -> Self {
        Self::ORANGE_BALL
    }
}

/// Field names of one colour class, for errors.
struct Fields {
    hue: &'static str,
    half_width: &'static str,
    max_shift: &'static str,
    rate: &'static str,
    saturation: &'static str,
    lightness: &'static str,
}

/// Everything the detector and the RoI tracker need.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct VisionConfig {
    /// The ball's colour.
    pub ball: ColourClass,
    /// The thrower's glove colour.
    pub glove: ColourClass,
    /// Smallest accepted ball blob, px (after noise removal).
    pub min_area_px: u32,
    /// Largest accepted ball blob, px (bigger is background).
    pub max_area_px: u32,
    /// Smallest accepted minor/major axis ratio of a ball blob.
    pub min_roundness: f64,
    /// Smallest glove blob, px.
    pub glove_min_area_px: u32,
    /// Remove isolated pixels and thin structures by a 3×3 opening before labelling.
    pub opening: bool,
    /// Side of the square dynamic RoI, px (the paper's 150).
    pub roi_px: u32,
    /// Each consecutive miss widens the RoI by this factor (up to 256 px), …
    pub roi_widen_factor: f64,
    /// … until this many misses, after which the whole frame is searched in stripes.
    pub misses_before_full_search: u32,
    /// Rows of one full-frame search tile (one tile per frame, so no call exceeds the
    /// pixel bound; tiles are at most 512 px wide); neighbours overlap by
    /// `stripe_overlap_rows`.
    pub stripe_rows: u32,
    /// Overlap of consecutive stripes, rows: a ball up to this tall is whole in one.
    pub stripe_overlap_rows: u32,
    /// Ball and glove centroids closer than this (px, plus the glove's radius) mean the
    /// ball is held.
    pub held_distance_px: f64,
    /// A ball moving at least this fast (px per frame) away from the glove is in flight.
    pub thrown_min_speed_px: f64,
    /// Consecutive frames that must agree before "thrown" is declared (debounce).
    pub thrown_debounce_frames: u32,
}

impl Default for VisionConfig {
    fn default() -> Self {
        Self {
            ball: ColourClass::ORANGE_BALL,
            glove: ColourClass::BLUE_GLOVE,
            min_area_px: 12,
            max_area_px: 20_000,
            min_roundness: 0.5,
            glove_min_area_px: 150,
            opening: true,
            roi_px: 150,
            roi_widen_factor: 1.5,
            misses_before_full_search: 3,
            stripe_rows: 96,
            stripe_overlap_rows: 32,
            held_distance_px: 12.0,
            thrown_min_speed_px: 1.0,
            thrown_debounce_frames: 3,
        }
    }
}

/// Most pixels one detector call classifies, px: a 256×256 window, or a 500-px-wide
/// stripe of 128 rows, pixel by pixel (as the one-shot `detect` takes them). It fixes the
/// detector's scratch memory; the tracker's search of a frame is held to
/// [`MAX_FRAME_SAMPLES`].
pub const MAX_WINDOW_PIXELS: usize = 256 * 256;

/// Most pixels the tracker's search of one frame classifies: the paper's 150×150 RoI.
/// A larger window (a widened RoI, a search stripe) is sampled every s-th pixel of every
/// s-th row, s the smallest step that fits, so the vision task's worst case is set by this
/// bound and not by the window (docs/design.md §3).
pub const MAX_FRAME_SAMPLES: usize = 150 * 150;

/// Most pixels the colour adaptation reads per frame (the ball's box, sampled likewise):
/// a mean hue needs no more.
pub const MAX_ADAPT_SAMPLES: usize = 1024;

/// Widest window, px (a full 500-px row fits).
pub const MAX_WINDOW_WIDTH: usize = 512;

/// Largest RoI side, px.
pub const MAX_ROI_SIDE: u32 = 256;

impl VisionConfig {
    /// Checks every field; the first violation is returned.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.ball.validate(Fields {
            hue: "vision.ball.hue_deg",
            half_width: "vision.ball.hue_half_width_deg",
            max_shift: "vision.ball.max_hue_shift_deg",
            rate: "vision.ball.hue_adapt_rate",
            saturation: "vision.ball.saturation_min",
            lightness: "vision.ball.lightness_min",
        })?;
        self.glove.validate(Fields {
            hue: "vision.glove.hue_deg",
            half_width: "vision.glove.hue_half_width_deg",
            max_shift: "vision.glove.max_hue_shift_deg",
            rate: "vision.glove.hue_adapt_rate",
            saturation: "vision.glove.saturation_min",
            lightness: "vision.glove.lightness_min",
        })?;
        require(self.min_area_px >= 1, "vision.min_area_px", "must be >= 1")?;
        require(self.max_area_px > self.min_area_px, "vision.max_area_px", "must exceed min_area_px")?;
        require((0.0..=1.0).contains(&self.min_roundness), "vision.min_roundness", "must be in [0, 1]")?;
        require(self.glove_min_area_px >= 1, "vision.glove_min_area_px", "must be >= 1")?;
        require((16..=MAX_ROI_SIDE).contains(&self.roi_px), "vision.roi_px", "must be in 16..=256")?;
        require(
            (1.0..=4.0).contains(&self.roi_widen_factor),
            "vision.roi_widen_factor",
            "must be in [1, 4]",
        )?;
        require(self.misses_before_full_search <= 10, "vision.misses_before_full_search", "must be <= 10")?;
        require(
            self.stripe_rows > self.stripe_overlap_rows
                && self.stripe_rows as usize * MAX_WINDOW_WIDTH <= MAX_WINDOW_PIXELS,
            "vision.stripe_rows",
            "must exceed stripe_overlap_rows and be at most 128 (the window bound)",
        )?;
        require(
            self.held_distance_px.is_finite() && self.held_distance_px >= 0.0,
            "vision.held_distance_px",
            "must be finite and >= 0",
        )?;
        require(
            self.thrown_min_speed_px.is_finite() && self.thrown_min_speed_px >= 0.0,
            "vision.thrown_min_speed_px",
            "must be finite and >= 0",
        )?;
        require(
            (1..=30).contains(&self.thrown_debounce_frames),
            "vision.thrown_debounce_frames",
            "must be in 1..=30",
        )
    }
}
