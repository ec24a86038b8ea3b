//! The camera's config (the `[world.camera]` table of a world file) and its validation:
//! timing, readout, the ball's and the glove's looks, lighting, noise, background,
//! distractors and the calibration error given to the firmware (docs/design.md §5, §6).

use firmware::camera::Intrinsics;
use firmware::vision::frame::PixelFormat;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use super::SensorError;
use crate::world::render::{BALL_ORANGE, BallLook, GLOVE_BLUE, Lighting, Rgb, SensorNoise};
use crate::world::{FieldError, require, within};

/// The paper's ≈130 fps as an integer period: ⌊10⁹/130⌉ ns.
pub const DEFAULT_FRAME_PERIOD_NS: u64 = 7_692_308;

/// Longest side of the simulated sensor, px.
pub const MAX_SIDE_PX: u32 = 4096;

/// Most pixels of the simulated sensor: a 5 MP machine-vision camera (2592 × 1944). The
/// world keeps about 110 bytes a pixel (canvases, lens map, backdrop), some 550 MB here.
pub const MAX_PIXELS: u64 = 2592 * 1944;

/// Largest number of sinusoids in the lighting drift.
pub const MAX_GAIN_COMPONENTS: u32 = 8;

/// Largest number of distractors.
pub const MAX_DISTRACTORS: u32 = 16;

/// Largest frame queue.
pub const MAX_QUEUE_CAPACITY: u32 = 64;

/// How the global light changes along a throw, and its fixed parts.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LightingConfig {
    /// Bound A on the relative gain change: |g(t) − 1| ≤ A (0.2: ±20 %).
    pub gain_amplitude: f64,
    /// Sinusoids N in the drift (0: constant gain).
    pub gain_components: u32,
    /// Lowest frequency of a sinusoid, Hz.
    pub gain_min_frequency_hz: f64,
    /// Highest frequency of a sinusoid, Hz (bounds the rate: |ġ| ≤ 2π A f_max).
    pub gain_max_frequency_hz: f64,
    /// The renderer's gradient across the image (see [`Lighting::gradient`]).
    #[serde(deserialize_with = "firmware::config::exact::array")]
    pub gradient: [f64; 2],
    /// Fraction of full light on the ball's unlit side.
    pub ambient: f64,
    /// Direction toward the light, world frame (need not be unit).
    #[serde(deserialize_with = "firmware::config::exact::array")]
    pub towards_light_world: [f64; 3],
}

impl Default for LightingConfig {
    /// ±20 % from 3 sinusoids of 0.2–1.5 Hz (a throw lasts ≈ 1 s); the renderer's default
    /// gradient and ambient; a ceiling light above, slightly behind the hand.
    fn default() -> Self {
        let l = Lighting::default();
        Self {
            gain_amplitude: 0.2,
            gain_components: 3,
            gain_min_frequency_hz: 0.2,
            gain_max_frequency_hz: 1.5,
            gradient: [l.gradient.x, l.gradient.y],
            ambient: l.ambient,
            towards_light_world: [-0.2, 1.0, -0.8],
        }
    }
}

/// The sensor's noise (read + shot, see [`SensorNoise`]).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NoiseConfig {
    /// Off: the exact scene, rounded.
    pub enabled: bool,
    /// Read noise, DN (1σ).
    pub read_sigma_dn: f64,
    /// Conversion gain, electrons per DN (shot-noise variance S/g DN²).
    pub electrons_per_dn: f64,
}

impl Default for NoiseConfig {
    /// On, with the renderer's default sensor: 3 DN read noise, 20 e⁻/DN.
    fn default() -> Self {
        let n = SensorNoise::default();
        Self { enabled: true, read_sigma_dn: n.read_sigma_dn, electrons_per_dn: n.electrons_per_dn }
    }
}

/// What is behind everything.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum BackgroundConfig {
    /// The renderer's indoor scene, its seed drawn per camera.
    Indoor,
    /// One colour (for measurements).
    Uniform(Rgb),
}

/// Flat coloured discs of nearby hue, fixed in the world, drawn per throw.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DistractorConfig {
    /// How many.
    pub count: u32,
    /// Corner of the box their centres are drawn in, world, m.
    #[serde(deserialize_with = "firmware::config::exact::array")]
    pub region_min_m: [f64; 3],
    /// Opposite corner, world, m.
    #[serde(deserialize_with = "firmware::config::exact::array")]
    pub region_max_m: [f64; 3],
    /// Smallest radius, m.
    pub radius_min_m: f64,
    /// Largest radius, m.
    pub radius_max_m: f64,
}

impl Default for DistractorConfig {
    /// Two, on the wall behind the thrower (z 4.8–5.5 m, 1.2–3 m high, ±1.5 m across),
    /// 4–10 cm in radius: 3–9 px at 4.5 m, where the ball is ≈ 3 px.
    fn default() -> Self {
        Self {
            count: 2,
            region_min_m: [-1.5, 1.2, 4.8],
            region_max_m: [1.5, 3.0, 5.5],
            radius_min_m: 0.04,
            radius_max_m: 0.10,
        }
    }
}

/// How far the calibration given to the firmware is from the truth (uniform draws).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CalibrationErrorConfig {
    /// Relative error of f_x and of f_y (drawn independently): ±this.
    pub focal_relative: f64,
    /// Error of c_x and of c_y, px: ±this.
    pub principal_point_px: f64,
    /// Relative error of k1: ±this (the other coefficients are given exactly).
    pub k1_relative: f64,
    /// Hand–camera translation error: uniform in the ball of this radius, m.
    pub offset_m: f64,
    /// Hand–camera rotation error: rotation vector uniform in the ball of this radius, rad.
    pub offset_angle_rad: f64,
}

impl Default for CalibrationErrorConfig {
    /// docs/design.md §6: focal ±0.5 %, principal point ±2 px, k1 ±10 %, 2 mm / 0.2°.
    fn default() -> Self {
        Self {
            focal_relative: 0.005,
            principal_point_px: 2.0,
            k1_relative: 0.10,
            offset_m: 0.002,
            offset_angle_rad: 0.2 * core::f64::consts::PI / 180.0,
        }
    }
}

/// The simulated hand camera (docs/design.md §5, §6).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CameraWorldConfig {
    /// The *true* lens and sensor (the firmware is given a perturbed copy).
    pub intrinsics: Intrinsics,
    /// The calibration the firmware is given instead of a drawn one: what `--config`'s
    /// `[camera]` table says, when it has one (logs record it here). The firmware believes
    /// it, and no intrinsics error is drawn.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub firmware_camera: Option<Intrinsics>,
    /// Time between exposure starts, ns.
    pub frame_period_ns: u64,
    /// Exposure time, ns (global shutter; stamped at its middle).
    pub exposure_ns: u64,
    /// Transfer + processing delay from the end of the exposure to delivery, ns.
    pub delay_ns: u64,
    /// Uniform jitter of that delay, ±ns, drawn per frame.
    pub delay_jitter_ns: u64,
    /// The bytes the camera delivers.
    pub pixel_format: PixelFormat,
    /// Width of a region of interest, px.
    pub roi_width_px: u32,
    /// Height of a region of interest, px.
    pub roi_height_px: u32,
    /// Delivered frames held for the controller; more push out the oldest.
    pub queue_capacity: u32,
    /// Most sub-frames averaged over an exposure (motion blur).
    pub blur_subframes: u32,
    /// Largest image step between sub-frames, px: an exposure gets ⌈L / step⌉ of them
    /// (at most `blur_subframes`), L the ball's image motion over the exposure.
    pub blur_step_px: f64,
    /// The ball's radius, m.
    pub ball_radius_m: f64,
    /// The ball's colour at full light.
    #[serde(deserialize_with = "firmware::config::exact::array")]
    pub ball_colour: Rgb,
    /// Peak of the ball's specular highlight, fraction of 255 DN (0: matte).
    pub ball_specular: f64,
    /// The glove's semi-axes (across, along image y), m.
    #[serde(deserialize_with = "firmware::config::exact::array")]
    pub glove_semi_axes_m: [f64; 2],
    /// The glove's colour at full light.
    #[serde(deserialize_with = "firmware::config::exact::array")]
    pub glove_colour: Rgb,
    /// Illumination.
    pub lighting: LightingConfig,
    /// Sensor noise.
    pub noise: NoiseConfig,
    /// What is behind everything.
    pub background: BackgroundConfig,
    /// Distractors.
    pub distractors: DistractorConfig,
    /// Calibration error given to the firmware.
    pub calibration: CalibrationErrorConfig,
}

impl Default for CameraWorldConfig {
    /// docs/design.md §5/§6: 500×375, f = 400 px, centred, true k1 = −0.05; 130 fps, 2 ms
    /// exposure, 6 ± 1 ms delay; RGB8; 150×150 RoI; a queue of 4; blur sub-frames
    /// ≤ 0.5 px apart, at most 16;
    /// the paper's orange ball, a blue glove; ±20 % light, noise on, indoor background,
    /// 2 distractors; the §6 calibration errors.
    fn default() -> Self {
        Self {
            intrinsics: Intrinsics { k1: -0.05, ..Default::default() },
            firmware_camera: None,
            frame_period_ns: DEFAULT_FRAME_PERIOD_NS,
            exposure_ns: 2_000_000,
            delay_ns: 6_000_000,
            delay_jitter_ns: 1_000_000,
            pixel_format: PixelFormat::Rgb8,
            roi_width_px: 150,
            roi_height_px: 150,
            queue_capacity: 4,
            blur_subframes: 16,
            blur_step_px: 0.5,
            ball_radius_m: 0.035,
            ball_colour: BALL_ORANGE,
            ball_specular: BallLook::default().specular,
            glove_semi_axes_m: [0.10, 0.12],
            glove_colour: GLOVE_BLUE,
            lighting: LightingConfig::default(),
            noise: NoiseConfig::default(),
            background: BackgroundConfig::Indoor,
            distractors: DistractorConfig::default(),
            calibration: CalibrationErrorConfig::default(),
        }
    }
}

impl CameraWorldConfig {
    /// Checks every field; the first violation is returned.
    pub fn validate(&self) -> Result<(), SensorError> {
        self.intrinsics.validate().map_err(SensorError::Intrinsics)?;
        if let Some(given) = &self.firmware_camera {
            given.validate().map_err(SensorError::Intrinsics)?;
            let (i, g) = (&self.intrinsics, given);
            if (g.width_px, g.height_px) != (i.width_px, i.height_px) {
                return Err(SensorError::Config(FieldError {
                    field: "camera.width_px, camera.height_px of --config".into(),
                    requirement: "must be the world camera's sensor size (a calibration of another camera)",
                }));
            }
        }
        self.validate_fields().map_err(SensorError::Config)
    }

    /// The fields besides the intrinsics.
    fn validate_fields(&self) -> Result<(), FieldError> {
        let i = &self.intrinsics;
        // Before anything is allocated for the image.
        const SIDE: &str = "must be at most 4096 px, and the image at most 5038848 px (2592 × 1944)";
        require(i.width_px <= MAX_SIDE_PX, "world.camera.intrinsics.width_px", SIDE)?;
        require(i.height_px <= MAX_SIDE_PX, "world.camera.intrinsics.height_px", SIDE)?;
        require(
            u64::from(i.width_px) * u64::from(i.height_px) <= MAX_PIXELS,
            "world.camera.intrinsics",
            "width_px × height_px must be at most 5038848 px (2592 × 1944)",
        )?;
        require(
            (1_000_000..=1_000_000_000).contains(&self.frame_period_ns),
            "world.camera.frame_period_ns",
            "must be in [1 ms, 1 s]",
        )?;
        require(
            self.exposure_ns <= self.frame_period_ns,
            "world.camera.exposure_ns",
            "must be at most the frame period",
        )?;
        require(self.delay_ns <= 100_000_000, "world.camera.delay_ns", "must be at most 100 ms")?;
        require(
            self.delay_jitter_ns <= self.delay_ns,
            "world.camera.delay_jitter_ns",
            "must be at most the delay",
        )?;
        let yuyv = self.pixel_format == PixelFormat::Yuyv;
        require(
            !yuyv || i.width_px.is_multiple_of(2),
            "world.camera.pixel_format",
            "YUYV needs an even image width",
        )?;
        require(
            (1..=i.width_px).contains(&self.roi_width_px) && (!yuyv || self.roi_width_px.is_multiple_of(2)),
            "world.camera.roi_width_px",
            "must be in 1..=image width (even for YUYV)",
        )?;
        require(
            (1..=i.height_px).contains(&self.roi_height_px),
            "world.camera.roi_height_px",
            "must be in 1..=image height",
        )?;
        require(
            (1..=MAX_QUEUE_CAPACITY).contains(&self.queue_capacity),
            "world.camera.queue_capacity",
            "must be in 1..=64",
        )?;
        require((1..=64).contains(&self.blur_subframes), "world.camera.blur_subframes", "must be in 1..=64")?;
        require(
            within(self.blur_step_px, 0.01, 100.0),
            "world.camera.blur_step_px",
            "must be in [0.01, 100] px",
        )?;
        require(
            within(self.ball_radius_m, 1e-3, 1.0),
            "world.camera.ball_radius_m",
            "must be in [0.001, 1] m",
        )?;
        require(within(self.ball_specular, 0.0, 1.0), "world.camera.ball_specular", "must be in [0, 1]")?;
        require(
            self.glove_semi_axes_m.iter().all(|&a| within(a, 1e-3, 1.0)),
            "world.camera.glove_semi_axes_m",
            "must be in [0.001, 1] m",
        )?;
        let l = &self.lighting;
        require(
            within(l.gain_amplitude, 0.0, 0.9),
            "world.camera.lighting.gain_amplitude",
            "must be in [0, 0.9]",
        )?;
        require(
            l.gain_components <= MAX_GAIN_COMPONENTS,
            "world.camera.lighting.gain_components",
            "must be at most 8",
        )?;
        require(
            within(l.gain_min_frequency_hz, 0.0, 100.0),
            "world.camera.lighting.gain_min_frequency_hz",
            "must be in [0, 100] Hz",
        )?;
        require(
            within(l.gain_max_frequency_hz, l.gain_min_frequency_hz, 100.0),
            "world.camera.lighting.gain_max_frequency_hz",
            "must be in [gain_min_frequency_hz, 100] Hz",
        )?;
        require(
            l.gradient.iter().all(|g| within(*g, -2.0, 2.0)),
            "world.camera.lighting.gradient",
            "must be in [-2, 2]",
        )?;
        require(within(l.ambient, 0.0, 1.0), "world.camera.lighting.ambient", "must be in [0, 1]")?;
        let towards = Vector3::from(l.towards_light_world);
        require(
            towards.iter().all(|c| c.is_finite()) && towards.norm_squared() > 0.0,
            "world.camera.lighting.towards_light_world",
            "must be finite and nonzero",
        )?;
        let n = &self.noise;
        require(
            within(n.read_sigma_dn, 0.0, 255.0),
            "world.camera.noise.read_sigma_dn",
            "must be in [0, 255] DN",
        )?;
        require(
            n.electrons_per_dn.is_finite() && n.electrons_per_dn > 0.0,
            "world.camera.noise.electrons_per_dn",
            "must be finite and > 0",
        )?;
        let d = &self.distractors;
        require(d.count <= MAX_DISTRACTORS, "world.camera.distractors.count", "must be at most 16")?;
        let (lo, hi) = (d.region_min_m, d.region_max_m);
        require(
            lo.iter().zip(&hi).all(|(a, b)| a.is_finite() && b.is_finite() && a <= b),
            "world.camera.distractors.region_min_m",
            "must be finite and <= region_max_m",
        )?;
        require(
            within(d.radius_min_m, 1e-3, 1.0),
            "world.camera.distractors.radius_min_m",
            "must be in [0.001, 1] m",
        )?;
        require(
            within(d.radius_max_m, d.radius_min_m, 1.0),
            "world.camera.distractors.radius_max_m",
            "must be in [radius_min_m, 1] m",
        )?;
        let c = &self.calibration;
        require(
            within(c.focal_relative, 0.0, 0.2),
            "world.camera.calibration.focal_relative",
            "must be in [0, 0.2]",
        )?;
        require(
            within(c.principal_point_px, 0.0, 100.0),
            "world.camera.calibration.principal_point_px",
            "must be in [0, 100] px",
        )?;
        require(
            within(c.k1_relative, 0.0, 1.0),
            "world.camera.calibration.k1_relative",
            "must be in [0, 1]",
        )?;
        require(within(c.offset_m, 0.0, 0.1), "world.camera.calibration.offset_m", "must be in [0, 0.1] m")?;
        require(
            within(c.offset_angle_rad, 0.0, 0.1),
            "world.camera.calibration.offset_angle_rad",
            "must be in [0, 0.1] rad",
        )
    }
}
