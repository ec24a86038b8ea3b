//! The hand camera as a device with timing (docs/design.md §2, §5, §6): a pure step model with
//! explicit state, written apart from the firmware so that it can test it.
//!
//! By concern: `config` (the `[world.camera]` table and its validation), `calibration`
//! (what the firmware is told, drawn per throw), `readout` (timing, the window read out,
//! delivery) and `capture` (the picture of one exposure).
//!
//! **RNG streams.** The camera's stream draws, in order, the seeds of its timing stream
//! (jitter) and of its pixel noise, then the per-throw scene (background seed, light
//! drift, distractors). Frame k's noise is a pure function of (noise seed, k, pixel)
//! ([`NoiseKey`]), so it does not depend on earlier frames or on how many pixels they read.
//!
//! **Use.** Each tick: [`SimCamera::advance_to`]`(now, world)`, then
//! [`SimCamera::poll`]`(now)` until `None`; window requests at any time not before the
//! camera's. `world(t_mid)` is asked for exposures that have *ended* by `now`, in order,
//! so for times up to one advance step in the past.
//!
//! [`NoiseKey`]: super::noise::NoiseKey

use core::fmt;
use std::collections::VecDeque;

use firmware::config::ConfigError;
use nalgebra::{Vector2, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::noise::{mix64, uniform};
use super::render::{Backdrop, Background, DISTRACTOR_PRESETS, RenderError, Rgb, lens_field};
use super::{FieldError, finite3, require};

mod calibration;
mod capture;
mod config;
mod readout;

pub use calibration::GivenCalibration;
pub use capture::{CameraVelocity, Exposure, FrameTruth, LightingDrift, SimFrame};
pub use config::{
    BackgroundConfig, CalibrationErrorConfig, CameraWorldConfig, DEFAULT_FRAME_PERIOD_NS, DistractorConfig,
    LightingConfig, MAX_DISTRACTORS, MAX_GAIN_COMPONENTS, MAX_QUEUE_CAPACITY, NoiseConfig,
};
pub use readout::Readout;

/// Why the camera refused a config, a call or an exposure.
#[derive(Clone, Debug, PartialEq)]
pub enum SensorError {
    /// A config field is out of range.
    Config(FieldError),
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
            Self::Config(e) => write!(f, "world camera config field {e}"),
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
    ///
    /// [`NoiseKey`]: super::noise::NoiseKey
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
        )
        .map_err(SensorError::Config)?;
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
            field: lens_field(i),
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
}

#[cfg(test)]
mod tests;
