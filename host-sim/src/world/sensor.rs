//! The hand camera as a device with timing (docs/design.md §2, §5, §6): a pure step model with
//! explicit state, written apart from the firmware so that it can test it.
//!
//! **Timing.** Exposure k starts at t_k = k P (P the frame period, t = 0 the camera's
//! first exposure), lasts E (global shutter) and is stamped at its middle,
//! t_mid = k P + ⌊E/2⌋. Its bytes reach the controller at
//!
//! ```text
//! t_available = max(k P + E + D + J_k, t_available of frame k − 1),   J_k uniform in [−J, J] ns
//! ```
//!
//! (D the transfer + processing delay, J its jitter, drawn per frame): one link carries
//! the frames, so they arrive in order. Delivered frames wait in a bounded queue; a frame
//! arriving at a full queue pushes out the oldest, which is counted as dropped.
//!
//! **Region of interest.** The sensor reads either the whole image or a fixed-size window.
//! A request made at t_r applies from the first exposure that *starts* after t_r (a sensor
//! latches its window registers at the start of an exposure), so the exposure under way
//! keeps its window. Offsets are clamped into the image and, for Bayer, rounded down to
//! even values (for YUYV the x offset), so the crop keeps the sensor's mosaic phase.
//!
//! **Pictures.** The caller supplies the world at mid-exposure ([`Exposure`]): the nominal
//! camera pose (from the arm's true joints), its velocity, the ball and the glove. The
//! camera composes its mount error ([`GivenCalibration::hand_camera_error`]), puts the
//! ball into its frame and renders with [`render_window`] through the *true* lens, only
//! the pixels read out. Motion blur uses the ball's velocity relative to the camera,
//!
//! ```text
//! ṗ_c = Rᵀ (v_ball − v_cam − ω × (p_ball − c)),
//! ```
//!
//! which includes the camera's own rotation for the ball; the background, the glove and
//! the distractors are not blurred (their contrast is low or they are not measured). The
//! background is the renderer's indoor scene, drawn per camera and fixed in the image
//! (it does not move as the camera turns: a known simplification). The distractors are
//! flat discs fixed in the world, facing the camera, of radius f r / z; the glove an
//! ellipse of its world size at its depth, drawn over the ball when it is nearer.
//!
//! **Lighting.** The global gain drifts along a throw as a sum of N sinusoids,
//!
//! ```text
//! g(t) = 1 + Σᵢ aᵢ sin(2π fᵢ t + φᵢ),   Σᵢ aᵢ = A,   fᵢ ∈ [f_min, f_max]
//! ```
//!
//! so |g − 1| ≤ A and |ġ| ≤ 2π A f_max hold by construction (smooth, bounded changes,
//! drawn per throw). The renderer's gradient across the image comes on top.
//!
//! **RNG streams.** The camera's stream draws, in order, the seeds of its timing stream
//! (jitter) and of its pixel noise, then the per-throw scene (background seed, light
//! drift, distractors). Frame k's noise is a pure function of (noise seed, k, pixel)
//! ([`NoiseKey`]), so it does not depend on earlier frames or on how many pixels they read.
//!
//! **Blur sub-frames** are spaced at most `blur_step_px` apart in the image (at most
//! `blur_subframes` of them): a far ball moving along the line of sight gets one or two,
//! a near fast one up to the bound.
//!
//! **Use.** Each tick: [`SimCamera::advance_to`]`(now, world)`, then
//! [`SimCamera::poll`]`(now)` until `None`; window requests at any time not before the
//! camera's. `world(t_mid)` is asked for exposures that have *ended* by `now`, in order,
//! so for times up to one advance step in the past.
//!
//! **Cost** (release, the shared 2-core machine): a 150 × 150 RoI frame ≈ 0.1 ms with
//! the ball at 3 m, ≈ 0.5 ms at 1 m, a few ms when the ball nearly touches the lens; a
//! full 500 × 375 frame ≈ 0.5–1 ms. The background, its lighting gradient and the lens's
//! inverse are prepared once per camera ([`Backdrop`]). `frame_costs_full_and_roi` prints
//! the costs; `cargo bench -p host-sim --bench throw` times frames and a whole throw.

use core::fmt;
use std::collections::VecDeque;

use firmware::camera::Intrinsics;
use firmware::config::ConfigError;
use firmware::vision::Window;
use firmware::vision::frame::{Frame, FrameError, PixelFormat};
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector2, Vector3};
use rand::{Rng, RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::noise::{NoiseKey, mix64, uniform};
use super::render::{
    BALL_ORANGE, Backdrop, Background, BallLook, BallTruth, DISTRACTOR_PRESETS, Distractor, GLOVE_BLUE,
    GloveLook, Lighting, RenderError, Rgb, Scene, SensorNoise, Shape, encode, render_window, truth,
};

/// The paper's ≈130 fps as an integer period: ⌊10⁹/130⌉ ns.
pub const DEFAULT_FRAME_PERIOD_NS: u64 = 7_692_308;

/// Largest number of sinusoids in the lighting drift.
pub const MAX_GAIN_COMPONENTS: u32 = 8;

/// Largest number of distractors.
pub const MAX_DISTRACTORS: u32 = 16;

/// Largest frame queue.
pub const MAX_QUEUE_CAPACITY: u32 = 64;

/// Nearest a distractor or the glove may be to the camera plane and still be drawn, m.
const MIN_DRAW_DEPTH_M: f64 = 0.02;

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
    pub gradient: [f64; 2],
    /// Fraction of full light on the ball's unlit side.
    pub ambient: f64,
    /// Direction toward the light, world frame (need not be unit).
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
    pub region_min_m: [f64; 3],
    /// Opposite corner, world, m.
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
    pub ball_colour: Rgb,
    /// Peak of the ball's specular highlight, fraction of 255 DN (0: matte).
    pub ball_specular: f64,
    /// The glove's semi-axes (across, along image y), m.
    pub glove_semi_axes_m: [f64; 2],
    /// The glove's colour at full light.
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

/// Why the camera refused a config, a call or an exposure.
#[derive(Clone, Debug, PartialEq)]
pub enum SensorError {
    /// A config field is out of range.
    Config(ConfigError),
    /// The true intrinsics are invalid.
    Intrinsics(ConfigError),
    /// A call went back in time.
    TimeWentBackwards {
        /// The call's time, ns.
        now_ns: u64,
        /// The camera's time (or the last request's), ns.
        camera_ns: u64,
    },
    /// `poll` at another time than the camera was advanced to.
    PollTime {
        /// The call's time, ns.
        now_ns: u64,
        /// The camera's time, ns.
        camera_ns: u64,
    },
    /// Exposure times no longer fit in a u64 of ns.
    TimeOverflow,
    /// The world supplied for an exposure has a non-finite field.
    Exposure {
        /// The exposure's index k.
        index: u64,
        /// The field.
        field: &'static str,
    },
    /// The renderer refused the scene (a bug here, or a config it cannot draw).
    Render(RenderError),
}

impl fmt::Display for SensorError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Config(e) => write!(f, "world camera {e}"),
            Self::Intrinsics(e) => write!(f, "world camera true intrinsics: {e}"),
            Self::TimeWentBackwards { now_ns, camera_ns } => {
                write!(f, "world camera: time went backwards ({now_ns} ns after {camera_ns} ns)")
            }
            Self::PollTime { now_ns, camera_ns } => write!(
                f,
                "world camera: polled at {now_ns} ns but advanced to {camera_ns} ns (advance_to first)"
            ),
            Self::TimeOverflow => write!(f, "world camera: exposure time overflows u64 ns"),
            Self::Exposure { index, field } => {
                write!(f, "world camera exposure {index}: field `{field}` must be finite")
            }
            Self::Render(e) => write!(f, "world camera: {e}"),
        }
    }
}

impl std::error::Error for SensorError {}

/// `Ok` if `ok`, else the config error naming `field`.
fn require(ok: bool, field: &'static str, requirement: &'static str) -> Result<(), SensorError> {
    if ok { Ok(()) } else { Err(SensorError::Config(ConfigError { field, requirement })) }
}

fn finite_in(x: f64, lo: f64, hi: f64) -> bool {
    x.is_finite() && (lo..=hi).contains(&x)
}

impl CameraWorldConfig {
    /// Checks every field; the first violation is returned.
    pub fn validate(&self) -> Result<(), SensorError> {
        let i = &self.intrinsics;
        i.validate().map_err(SensorError::Intrinsics)?;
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
            finite_in(self.blur_step_px, 0.01, 100.0),
            "world.camera.blur_step_px",
            "must be in [0.01, 100] px",
        )?;
        require(
            finite_in(self.ball_radius_m, 1e-3, 1.0),
            "world.camera.ball_radius_m",
            "must be in [0.001, 1] m",
        )?;
        require(finite_in(self.ball_specular, 0.0, 1.0), "world.camera.ball_specular", "must be in [0, 1]")?;
        require(
            self.glove_semi_axes_m.iter().all(|&a| finite_in(a, 1e-3, 1.0)),
            "world.camera.glove_semi_axes_m",
            "must be in [0.001, 1] m",
        )?;
        let l = &self.lighting;
        require(
            finite_in(l.gain_amplitude, 0.0, 0.9),
            "world.camera.lighting.gain_amplitude",
            "must be in [0, 0.9]",
        )?;
        require(
            l.gain_components <= MAX_GAIN_COMPONENTS,
            "world.camera.lighting.gain_components",
            "must be at most 8",
        )?;
        require(
            finite_in(l.gain_min_frequency_hz, 0.0, 100.0),
            "world.camera.lighting.gain_min_frequency_hz",
            "must be in [0, 100] Hz",
        )?;
        require(
            finite_in(l.gain_max_frequency_hz, l.gain_min_frequency_hz, 100.0),
            "world.camera.lighting.gain_max_frequency_hz",
            "must be in [gain_min_frequency_hz, 100] Hz",
        )?;
        require(
            l.gradient.iter().all(|g| finite_in(*g, -2.0, 2.0)),
            "world.camera.lighting.gradient",
            "must be in [-2, 2]",
        )?;
        require(finite_in(l.ambient, 0.0, 1.0), "world.camera.lighting.ambient", "must be in [0, 1]")?;
        let towards = Vector3::from(l.towards_light_world);
        require(
            towards.iter().all(|c| c.is_finite()) && towards.norm_squared() > 0.0,
            "world.camera.lighting.towards_light_world",
            "must be finite and nonzero",
        )?;
        let n = &self.noise;
        require(
            finite_in(n.read_sigma_dn, 0.0, 255.0),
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
            finite_in(d.radius_min_m, 1e-3, 1.0),
            "world.camera.distractors.radius_min_m",
            "must be in [0.001, 1] m",
        )?;
        require(
            finite_in(d.radius_max_m, d.radius_min_m, 1.0),
            "world.camera.distractors.radius_max_m",
            "must be in [radius_min_m, 1] m",
        )?;
        let c = &self.calibration;
        require(
            finite_in(c.focal_relative, 0.0, 0.2),
            "world.camera.calibration.focal_relative",
            "must be in [0, 0.2]",
        )?;
        require(
            finite_in(c.principal_point_px, 0.0, 100.0),
            "world.camera.calibration.principal_point_px",
            "must be in [0, 100] px",
        )?;
        require(
            finite_in(c.k1_relative, 0.0, 1.0),
            "world.camera.calibration.k1_relative",
            "must be in [0, 1]",
        )?;
        require(
            finite_in(c.offset_m, 0.0, 0.1),
            "world.camera.calibration.offset_m",
            "must be in [0, 0.1] m",
        )?;
        require(
            finite_in(c.offset_angle_rad, 0.0, 0.1),
            "world.camera.calibration.offset_angle_rad",
            "must be in [0, 0.1] rad",
        )
    }

    /// The largest offset (x, y) a region of interest may have, after clamping and the
    /// format's alignment.
    fn max_roi_offset(&self) -> (u32, u32) {
        let (ax, ay) = self.alignment();
        let x = self.intrinsics.width_px - self.roi_width_px;
        let y = self.intrinsics.height_px - self.roi_height_px;
        (x - x % ax, y - y % ay)
    }

    /// Offsets are multiples of these: Bayer keeps its 2 × 2 phase, YUYV its pixel pairs.
    fn alignment(&self) -> (u32, u32) {
        match self.pixel_format {
            PixelFormat::Bayer8(_) => (2, 2),
            PixelFormat::Yuyv => (2, 1),
            PixelFormat::Rgb8 | PixelFormat::Bgr8 => (1, 1),
        }
    }
}

/// A point uniform in the ball of radius `r`: direction uniform on the sphere
/// (z = cos θ uniform in [−1, 1], φ uniform), radius r ∛u.
fn uniform_in_ball(rng: &mut impl Rng, r: f64) -> Vector3<f64> {
    let z = uniform(rng, -1.0, 1.0);
    let phi = uniform(rng, 0.0, 2.0 * core::f64::consts::PI);
    let rho = libm::sqrt((1.0 - z * z).max(0.0));
    let radius = r * libm::cbrt(rng.random::<f64>());
    Vector3::new(rho * libm::cos(phi), rho * libm::sin(phi), z) * radius
}

/// What the firmware is told about the camera, against the truth.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GivenCalibration {
    /// The intrinsics the firmware is *given*: the true ones with f_x, f_y scaled by
    /// 1 ± ε_f, c_x, c_y moved by ± ε_c px and k1 scaled by 1 ± ε_k (uniform, independent).
    pub given_intrinsics: Intrinsics,
    /// The mount error E: the true camera frame is the nominal one composed with it,
    /// T_world←true = T_world←nominal · E.
    pub hand_camera_error: Isometry3<f64>,
}

impl GivenCalibration {
    /// One draw for one campaign throw, from `config.calibration`.
    pub fn draw(config: &CameraWorldConfig, rng: &mut impl Rng) -> Result<Self, SensorError> {
        config.validate()?;
        let c = &config.calibration;
        let t = &config.intrinsics;
        let mut given = *t;
        given.fx_px = t.fx_px * (1.0 + uniform(rng, -c.focal_relative, c.focal_relative));
        given.fy_px = t.fy_px * (1.0 + uniform(rng, -c.focal_relative, c.focal_relative));
        given.cx_px = t.cx_px + uniform(rng, -c.principal_point_px, c.principal_point_px);
        given.cy_px = t.cy_px + uniform(rng, -c.principal_point_px, c.principal_point_px);
        given.k1 = t.k1 * (1.0 + uniform(rng, -c.k1_relative, c.k1_relative));
        let translation = uniform_in_ball(rng, c.offset_m);
        let rotation = UnitQuaternion::from_scaled_axis(uniform_in_ball(rng, c.offset_angle_rad));
        Ok(Self {
            given_intrinsics: given,
            hand_camera_error: Isometry3::from_parts(Translation3::from(translation), rotation),
        })
    }

    /// No error: the firmware is given the true intrinsics and the camera sits where the
    /// nominal frame says.
    pub fn none(config: &CameraWorldConfig) -> Self {
        Self { given_intrinsics: config.intrinsics, hand_camera_error: Isometry3::identity() }
    }
}

/// The global light's drift along one throw, g(t) = 1 + Σ aᵢ sin(2π fᵢ t + φᵢ).
#[derive(Clone, Debug, PartialEq)]
pub struct LightingDrift {
    /// (aᵢ, 2π fᵢ in rad/s, φᵢ) per sinusoid.
    components: Vec<(f64, f64, f64)>,
}

impl LightingDrift {
    /// A drift from `config` (validated by the caller): weights wᵢ uniform in [0, 1],
    /// aᵢ = A wᵢ / Σw (so Σ aᵢ = A), fᵢ uniform in [f_min, f_max], φᵢ uniform.
    pub fn draw(config: &LightingConfig, rng: &mut impl Rng) -> Self {
        let n = config.gain_components as usize;
        let mut components: Vec<(f64, f64, f64)> = (0..n)
            .map(|_| {
                let w = rng.random::<f64>();
                let f = uniform(rng, config.gain_min_frequency_hz, config.gain_max_frequency_hz);
                let phase = uniform(rng, 0.0, 2.0 * core::f64::consts::PI);
                (w, 2.0 * core::f64::consts::PI * f, phase)
            })
            .collect();
        let total: f64 = components.iter().map(|c| c.0).sum();
        for c in &mut components {
            c.0 = if total > 0.0 { config.gain_amplitude * c.0 / total } else { 0.0 };
        }
        Self { components }
    }

    /// A constant gain of 1.
    pub fn constant() -> Self {
        Self { components: Vec::new() }
    }

    /// g(t), t in s from the camera's t = 0.
    pub fn gain(&self, t_s: f64) -> f64 {
        1.0 + self.components.iter().map(|&(a, w, phi)| a * libm::sin(w * t_s + phi)).sum::<f64>()
    }

    /// Bound on |ġ|, 1/s: Σ aᵢ 2π fᵢ.
    pub fn max_rate_per_s(&self) -> f64 {
        self.components.iter().map(|&(a, w, _)| a * w).sum()
    }
}

/// The camera's velocity at mid-exposure (of the nominal camera origin), world frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraVelocity {
    /// Linear velocity, m/s.
    pub linear_m_s: Vector3<f64>,
    /// Angular velocity, rad/s.
    pub angular_rad_s: Vector3<f64>,
}

/// The world at one exposure's middle, as the caller knows it (ground truth).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Exposure {
    /// The *nominal* camera frame (flange · nominal hand–camera transform) from the arm's
    /// true joints, camera → world. The camera composes its own mount error; do not.
    pub nominal_camera_to_world: Isometry3<f64>,
    /// The camera's velocity (`None`: still), for motion blur.
    pub camera_velocity: Option<CameraVelocity>,
    /// The ball's centre, world, m.
    pub ball_p: Vector3<f64>,
    /// The ball's velocity, world, m/s.
    pub ball_v: Vector3<f64>,
    /// The glove's centre, world, m (`None`: out of the picture).
    pub glove_p: Option<Vector3<f64>>,
}

/// What a frame truly shows (for tests and the judge; never for the firmware).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FrameTruth {
    /// The ball's centre at mid-exposure in the true camera frame and its pixel through
    /// the true lens (sensor coordinates); `None` when it is behind the camera or the
    /// lens is inside it.
    pub ball: Option<BallTruth>,
    /// The glove's centre pixel, if drawn.
    pub glove_px: Option<Vector2<f64>>,
    /// The global light gain g(t_mid).
    pub lighting_gain: f64,
    /// The true camera frame at mid-exposure, camera → world.
    pub camera_to_world: Isometry3<f64>,
}

/// One delivered frame: bytes of the window read out, where and when it was exposed.
#[derive(Clone, Debug, PartialEq)]
pub struct SimFrame {
    /// The bytes, `stride` per row.
    pub pixels: Vec<u8>,
    /// Bytes per row.
    pub stride: usize,
    /// Their encoding (a Bayer pattern is the sensor's, at sensor pixel (0, 0)).
    pub format: PixelFormat,
    /// Width, px.
    pub width: u32,
    /// Height, px.
    pub height: u32,
    /// Sensor column of the frame's column 0.
    pub offset_x: u32,
    /// Sensor row of the frame's row 0.
    pub offset_y: u32,
    /// Sensor size (width, height), px.
    pub sensor: (u32, u32),
    /// Exposure index k.
    pub index: u64,
    /// Middle of the exposure, ns: k P + ⌊E/2⌋.
    pub t_mid_exposure_ns: u64,
    /// When it reached the controller, ns.
    pub t_available_ns: u64,
    /// Ground truth.
    pub truth: FrameTruth,
}

impl SimFrame {
    /// The firmware's checked view of these bytes.
    pub fn frame(&self) -> Result<Frame<'_>, FrameError> {
        Frame::new(
            &self.pixels,
            self.width,
            self.height,
            self.stride,
            self.format,
            (self.offset_x, self.offset_y),
            self.sensor,
            self.t_mid_exposure_ns,
        )
    }
}

/// What the sensor reads out.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Readout {
    /// The whole image.
    Full,
    /// A window of the configured size at these (clamped, aligned) offsets.
    Roi {
        /// Left column, px.
        x: u32,
        /// Top row, px.
        y: u32,
    },
}

/// A distractor in the world.
#[derive(Clone, Copy, Debug, PartialEq)]
struct WorldDisc {
    centre: Vector3<f64>,
    radius_m: f64,
    colour: Rgb,
}

/// The simulated hand camera: exposures every period, a window register latched at each
/// exposure start, a delivery link with delay and jitter, a bounded queue.
#[derive(Clone)]
pub struct SimCamera {
    config: CameraWorldConfig,
    calibration: GivenCalibration,
    drift: LightingDrift,
    distractors: Vec<WorldDisc>,
    backdrop: Backdrop,
    background: Background,
    /// Largest normalized radius the sensor sees (culls objects outside the field).
    field: f64,
    timing_rng: ChaCha8Rng,
    /// The seed of the frames' sensor noise ([`NoiseKey`]: a frame's noise depends only on
    /// it, the frame's index and the pixel).
    noise_seed: u64,
    /// Time the camera was advanced to, ns.
    now_ns: u64,
    /// Time of the last window request, ns.
    last_request_ns: u64,
    /// The window in force for the next exposure to latch.
    readout: Readout,
    /// Requests not yet latched: (time, window), in time order.
    pending: VecDeque<(u64, Readout)>,
    /// Index of the next exposure to capture.
    next_index: u64,
    /// Arrival time of the last captured frame, ns.
    last_available_ns: u64,
    /// Captured, not yet arrived.
    in_flight: VecDeque<SimFrame>,
    /// Arrived, not yet polled.
    ready: VecDeque<SimFrame>,
    dropped: u64,
}

/// The largest normalized radius over the sensor's border (64 points per side), the
/// pinhole radius where the lens has no inverse.
fn field_radius(intrinsics: &Intrinsics) -> f64 {
    let (w, h) = (intrinsics.width_px as f64, intrinsics.height_px as f64);
    let mut field: f64 = 0.0;
    for k in 0..=64 {
        let t = k as f64 / 64.0;
        for (u, v) in
            [(t * w - 0.5, -0.5), (t * w - 0.5, h - 0.5), (-0.5, t * h - 0.5), (w - 0.5, t * h - 0.5)]
        {
            let pinhole = Vector2::new(
                (u - intrinsics.cx_px) / intrinsics.fx_px,
                (v - intrinsics.cy_px) / intrinsics.fy_px,
            );
            let s = intrinsics.undistort(&Vector2::new(u, v)).unwrap_or(pinhole);
            field = field.max(libm::sqrt(s.norm_squared())).max(libm::sqrt(pinhole.norm_squared()));
        }
    }
    field
}

fn finite3(v: &Vector3<f64>) -> bool {
    v.iter().all(|c| c.is_finite())
}

/// Smallest distance from the origin to the segment p + v t, |t| ≤ T/2.
fn closest_approach(p: &Vector3<f64>, v: &Vector3<f64>, half_exposure_s: f64) -> f64 {
    let vv = v.norm_squared();
    let t = if vv > 0.0 { (-p.dot(v) / vv).clamp(-half_exposure_s, half_exposure_s) } else { 0.0 };
    libm::sqrt((p + v * t).norm_squared())
}

impl SimCamera {
    /// A camera at t = 0 (no exposure taken yet), reading the full image. `rng` is the
    /// camera's stream of this throw (see the module doc for its use).
    pub fn new(
        config: &CameraWorldConfig,
        calibration: GivenCalibration,
        mut rng: ChaCha8Rng,
    ) -> Result<Self, SensorError> {
        config.validate()?;
        let e = &calibration.hand_camera_error;
        require(
            finite3(&e.translation.vector) && e.rotation.coords.iter().all(|c| c.is_finite()),
            "world.camera.calibration.hand_camera_error",
            "must be finite",
        )?;
        let timing_rng = ChaCha8Rng::from_seed(rng.random());
        // 32 bytes, as a ChaCha seed would take: the draws after it stay where they were.
        let noise_bytes: [u8; 32] = rng.random();
        let noise_seed = noise_bytes
            .chunks_exact(8)
            .fold(0, |h, c| mix64(h ^ u64::from_le_bytes([c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]])));
        let background = match config.background {
            BackgroundConfig::Indoor => Background::Indoor { seed: rng.random() },
            BackgroundConfig::Uniform(c) => Background::Uniform(c),
        };
        let drift = LightingDrift::draw(&config.lighting, &mut rng);
        let d = &config.distractors;
        let distractors = (0..d.count)
            .map(|_| {
                let centre = Vector3::from_fn(|i, _| uniform(&mut rng, d.region_min_m[i], d.region_max_m[i]));
                let radius_m = uniform(&mut rng, d.radius_min_m, d.radius_max_m);
                // A u32 draw: the same on 32- and 64-bit targets.
                let pick = rng.random_range(0..DISTRACTOR_PRESETS.len() as u32) as usize;
                let colour = DISTRACTOR_PRESETS.get(pick).copied().unwrap_or(DISTRACTOR_PRESETS[0]);
                WorldDisc { centre, radius_m, colour }
            })
            .collect();
        let i = &config.intrinsics;
        Ok(Self {
            config: config.clone(),
            calibration,
            drift,
            distractors,
            backdrop: Backdrop::new(background, *i, Vector2::from(config.lighting.gradient)),
            background,
            field: field_radius(i),
            timing_rng,
            noise_seed,
            now_ns: 0,
            last_request_ns: 0,
            readout: Readout::Full,
            pending: VecDeque::new(),
            next_index: 0,
            last_available_ns: 0,
            in_flight: VecDeque::new(),
            ready: VecDeque::new(),
            dropped: 0,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &CameraWorldConfig {
        &self.config
    }

    /// The calibration error this camera was built with (its `given_intrinsics` are what
    /// the firmware gets).
    pub fn calibration(&self) -> &GivenCalibration {
        &self.calibration
    }

    /// This throw's light drift.
    pub fn lighting_drift(&self) -> &LightingDrift {
        &self.drift
    }

    /// The time the camera was advanced to, ns.
    pub fn now_ns(&self) -> u64 {
        self.now_ns
    }

    /// The window the last exposure latched.
    pub fn readout(&self) -> Readout {
        self.readout
    }

    /// Frames pushed out of a full queue so far.
    pub fn dropped_frames(&self) -> u64 {
        self.dropped
    }

    /// Exposures captured so far.
    pub fn frames_captured(&self) -> u64 {
        self.next_index
    }

    /// Frames arrived and waiting for `poll`.
    pub fn queued(&self) -> usize {
        self.ready.len()
    }

    /// Start of exposure k, ns: k P.
    pub fn exposure_start_ns(&self, k: u64) -> Option<u64> {
        k.checked_mul(self.config.frame_period_ns)
    }

    /// Asks for a window at (`offset_x`, `offset_y`) from the first exposure starting after
    /// `now_ns`; returns the offsets that will be read out (clamped into the image, aligned
    /// for the format).
    pub fn request_roi(
        &mut self,
        now_ns: u64,
        offset_x: i64,
        offset_y: i64,
    ) -> Result<(u32, u32), SensorError> {
        let (max_x, max_y) = self.config.max_roi_offset();
        let (ax, ay) = self.config.alignment();
        let clamp = |v: i64, max: u32, a: u32| {
            let v = v.clamp(0, max as i64) as u32;
            v - v % a
        };
        let (x, y) = (clamp(offset_x, max_x, ax), clamp(offset_y, max_y, ay));
        self.request(now_ns, Readout::Roi { x, y })?;
        Ok((x, y))
    }

    /// Asks for the whole image from the first exposure starting after `now_ns`.
    pub fn request_full_frame(&mut self, now_ns: u64) -> Result<(), SensorError> {
        self.request(now_ns, Readout::Full)
    }

    fn request(&mut self, now_ns: u64, readout: Readout) -> Result<(), SensorError> {
        let latest = self.now_ns.max(self.last_request_ns);
        if now_ns < latest {
            return Err(SensorError::TimeWentBackwards { now_ns, camera_ns: latest });
        }
        self.last_request_ns = now_ns;
        // Only the last request before each exposure start matters: one that no exposure
        // start separates from its predecessor replaces it.
        let period = self.config.frame_period_ns;
        let next_start_after = |t: u64| (t / period).saturating_add(1);
        if let Some(last) = self.pending.back_mut()
            && next_start_after(last.0) == next_start_after(now_ns)
        {
            *last = (now_ns, readout);
            return Ok(());
        }
        self.pending.push_back((now_ns, readout));
        Ok(())
    }

    /// The window exposure k latches at its start `start_ns`: the last request before it.
    fn latch(&mut self, start_ns: u64) -> Readout {
        while let Some(&(t, r)) = self.pending.front() {
            if t >= start_ns {
                break;
            }
            self.readout = r;
            self.pending.pop_front();
        }
        self.readout
    }

    /// Runs the camera to `now_ns`: every exposure that has ended by then is captured, its
    /// world taken from `scene_at(t_mid_exposure_ns)`, and every frame that has arrived by
    /// then joins the queue.
    pub fn advance_to(
        &mut self,
        now_ns: u64,
        mut scene_at: impl FnMut(u64) -> Exposure,
    ) -> Result<(), SensorError> {
        if now_ns < self.now_ns {
            return Err(SensorError::TimeWentBackwards { now_ns, camera_ns: self.now_ns });
        }
        loop {
            let k = self.next_index;
            let start = self.exposure_start_ns(k).ok_or(SensorError::TimeOverflow)?;
            let end = start.checked_add(self.config.exposure_ns).ok_or(SensorError::TimeOverflow)?;
            if end > now_ns {
                break;
            }
            let mid = start + self.config.exposure_ns / 2;
            let readout = self.latch(start);
            let exposure = scene_at(mid);
            let frame = self.capture(k, mid, end, readout, &exposure)?;
            self.next_index += 1;
            self.in_flight.push_back(frame);
        }
        self.now_ns = now_ns;
        while self.in_flight.front().is_some_and(|f| f.t_available_ns <= now_ns) {
            let Some(frame) = self.in_flight.pop_front() else { break };
            if self.ready.len() >= self.config.queue_capacity as usize {
                self.ready.pop_front();
                self.dropped += 1;
            }
            self.ready.push_back(frame);
        }
        Ok(())
    }

    /// The oldest frame that has arrived and not been taken; `now_ns` must be the time
    /// the camera was advanced to (so that no frame arriving by then is missing).
    pub fn poll(&mut self, now_ns: u64) -> Result<Option<SimFrame>, SensorError> {
        if now_ns != self.now_ns {
            return Err(SensorError::PollTime { now_ns, camera_ns: self.now_ns });
        }
        Ok(self.ready.pop_front())
    }

    /// Sub-frames for a ball at `p` moving at `v` (camera frame): ⌈L / step⌉ in
    /// 1..=`blur_subframes`, with L = |u(p₊) − u(p₋)| + f R |1/z₊ − 1/z₋| the image motion
    /// of its centre plus the change of its radius between p± = p ± v E/2. The most when
    /// an end is near the camera plane or far outside the field (no cheap bound; such a
    /// ball is large or not in view). A ball still in the image gets one: blur costs only
    /// where there is blur.
    fn blur_subframes(&self, p: &Vector3<f64>, v: &Vector3<f64>) -> u32 {
        let c = &self.config;
        let (radius, max) = (c.ball_radius_m, c.blur_subframes);
        let half = 0.5 * c.exposure_ns as f64 * 1e-9;
        let (a, b) = (p - v * half, p + v * half);
        let image = |q: &Vector3<f64>| {
            let s = Vector2::new(q.x / q.z, q.y / q.z);
            (q.z > radius && libm::sqrt(s.norm_squared()) < 2.0 * self.field)
                .then(|| c.intrinsics.distort(&s))
        };
        let (Some(ua), Some(ub)) = (image(&a), image(&b)) else { return max };
        let growth = c.intrinsics.fx_px * radius * (1.0 / a.z - 1.0 / b.z).abs();
        let n = libm::ceil((libm::sqrt((ub - ua).norm_squared()) + growth) / c.blur_step_px);
        if n >= max as f64 { max } else { (n as u32).max(1) }
    }

    /// Renders exposure k and stamps its arrival.
    fn capture(
        &mut self,
        k: u64,
        mid_ns: u64,
        end_ns: u64,
        readout: Readout,
        e: &Exposure,
    ) -> Result<SimFrame, SensorError> {
        let bad = |field| SensorError::Exposure { index: k, field };
        let pose = &e.nominal_camera_to_world;
        let pose_finite =
            finite3(&pose.translation.vector) && pose.rotation.coords.iter().all(|c| c.is_finite());
        if !pose_finite {
            return Err(bad("nominal_camera_to_world"));
        }
        if !finite3(&e.ball_p) {
            return Err(bad("ball_p"));
        }
        if !finite3(&e.ball_v) {
            return Err(bad("ball_v"));
        }
        if e.glove_p.is_some_and(|g| !finite3(&g)) {
            return Err(bad("glove_p"));
        }
        if e.camera_velocity.is_some_and(|v| !finite3(&v.linear_m_s) || !finite3(&v.angular_rad_s)) {
            return Err(bad("camera_velocity"));
        }
        let c = &self.config;
        let intrinsics = c.intrinsics;
        let camera = pose * self.calibration.hand_camera_error;
        let centre = camera.translation.vector;
        let (v_cam, omega) = match e.camera_velocity {
            // The mounted camera's origin moves with the flange: v + ω × (c − c_nominal).
            Some(v) => {
                (v.linear_m_s + v.angular_rad_s.cross(&(centre - pose.translation.vector)), v.angular_rad_s)
            }
            None => (Vector3::zeros(), Vector3::zeros()),
        };
        let to_camera = |p: &Vector3<f64>| camera.inverse_transform_point(&Point3::from(*p)).coords;
        let ball_c = to_camera(&e.ball_p);
        let velocity_c =
            camera.inverse_transform_vector(&(e.ball_v - v_cam - omega.cross(&(e.ball_p - centre))));
        let exposure_s = c.exposure_ns as f64 * 1e-9;
        let radius = c.ball_radius_m;
        // A lens inside (or touching) the ball sees no ball to draw.
        let ball =
            (closest_approach(&ball_c, &velocity_c, 0.5 * exposure_s) > radius * (1.0 + 1e-9)).then(|| {
                BallLook {
                    centre_m: ball_c,
                    velocity_m_s: velocity_c,
                    radius_m: radius,
                    albedo: c.ball_colour,
                    specular: c.ball_specular,
                    ..Default::default()
                }
            });
        let fx = intrinsics.fx_px;
        // Flat objects at depth z: drawn if their angular extent reaches into the field.
        let place = |p_c: &Vector3<f64>, size_m: f64| -> Option<(Vector2<f64>, f64)> {
            if p_c.z < MIN_DRAW_DEPTH_M {
                return None;
            }
            let s = Vector2::new(p_c.x / p_c.z, p_c.y / p_c.z);
            let reach = size_m / p_c.z;
            (libm::sqrt(s.norm_squared()) <= self.field + reach).then(|| (intrinsics.distort(&s), fx * reach))
        };
        let distractors = self
            .distractors
            .iter()
            .filter_map(|d| {
                let (centre_px, radius_px) = place(&to_camera(&d.centre), d.radius_m)?;
                Some(Distractor { shape: Shape::Disc { centre_px, radius_px }, colour: d.colour })
            })
            .collect();
        let [ga, gb] = c.glove_semi_axes_m;
        let glove = e.glove_p.and_then(|g| {
            let g_c = to_camera(&g);
            let (centre_px, _) = place(&g_c, ga.max(gb))?;
            Some(GloveLook {
                centre_px,
                semi_axes_px: Vector2::new(fx * ga / g_c.z, intrinsics.fy_px * gb / g_c.z),
                angle_rad: 0.0,
                colour: c.glove_colour,
                in_front_of_ball: g_c.z < ball_c.z,
            })
        });
        let gain = self.drift.gain(mid_ns as f64 * 1e-9);
        let l = &c.lighting;
        let lighting = Lighting {
            gain,
            gradient: Vector2::from(l.gradient),
            ambient: l.ambient,
            towards_light: camera.inverse_transform_vector(&Vector3::from(l.towards_light_world)),
        };
        let noise = if c.noise.enabled {
            SensorNoise { read_sigma_dn: c.noise.read_sigma_dn, electrons_per_dn: c.noise.electrons_per_dn }
        } else {
            SensorNoise::NONE
        };
        let scene = Scene {
            intrinsics,
            ball,
            glove,
            distractors,
            lighting,
            background: self.background,
            noise,
            exposure_s,
            blur_subframes: self.blur_subframes(&ball_c, &velocity_c),
        };
        let roi = match readout {
            Readout::Full => Window { x: 0, y: 0, width: intrinsics.width_px, height: intrinsics.height_px },
            Readout::Roi { x, y } => Window { x, y, width: c.roi_width_px, height: c.roi_height_px },
        };
        let image = render_window(&scene, &self.backdrop, roi, NoiseKey { seed: self.noise_seed, frame: k })
            .map_err(SensorError::Render)?;
        // The window's own (0, 0) has the sensor's phase: offsets are aligned for the format.
        let encoded = encode(&image, c.pixel_format, image.window()).map_err(SensorError::Render)?;
        let j = c.delay_jitter_ns;
        let delay = c.delay_ns - j + self.timing_rng.random_range(0..=2 * j);
        let arrival = end_ns.checked_add(delay).ok_or(SensorError::TimeOverflow)?;
        let t_available_ns = arrival.max(self.last_available_ns);
        self.last_available_ns = t_available_ns;
        Ok(SimFrame {
            pixels: encoded.data,
            stride: encoded.stride,
            format: c.pixel_format,
            width: roi.width,
            height: roi.height,
            offset_x: roi.x,
            offset_y: roi.y,
            sensor: (intrinsics.width_px, intrinsics.height_px),
            index: k,
            t_mid_exposure_ns: mid_ns,
            t_available_ns,
            truth: FrameTruth {
                ball: if scene.ball.is_some() { truth(&scene) } else { None },
                glove_px: glove.map(|g| g.centre_px),
                lighting_gain: gain,
                camera_to_world: camera,
            },
        })
    }
}

#[cfg(test)]
mod tests;
