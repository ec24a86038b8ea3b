//! The picture of one exposure (docs/design.md §5, §6): the world at mid-exposure put into
//! the true camera's frame, rendered in the window read out, and its arrival stamped.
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
//! **Blur sub-frames** are spaced at most `blur_step_px` apart in the image (at most
//! `blur_subframes` of them): a far ball moving along the line of sight gets one or two,
//! a near fast one up to the bound.
//!
//! **Cost** (release, the shared 2-core machine): a 150 × 150 RoI frame ≈ 0.1 ms with
//! the ball at 3 m, ≈ 0.5 ms at 1 m, a few ms when the ball nearly touches the lens; a
//! full 500 × 375 frame ≈ 0.5–1 ms. The background, its lighting gradient and the lens's
//! inverse are prepared once per camera ([`Backdrop`]). `frame_costs_full_and_roi` prints
//! the costs; `cargo bench -p host-sim --bench throw` times frames and a whole throw.
//!
//! [`GivenCalibration::hand_camera_error`]: super::GivenCalibration::hand_camera_error
//! [`Backdrop`]: crate::world::render::Backdrop

use firmware::vision::Window;
use firmware::vision::frame::{Frame, FrameError, PixelFormat};
use nalgebra::{Isometry3, Point3, Vector2, Vector3};
use rand::{Rng, RngExt};

use super::config::LightingConfig;
use super::{SensorError, SimCamera, finite3};
use crate::world::noise::{NoiseKey, uniform};
use crate::world::render::{
    BallLook, BallTruth, Distractor, GloveLook, Lighting, Scene, SensorNoise, Shape, encode, render_window,
    truth,
};

/// Nearest a distractor or the glove may be to the camera plane and still be drawn, m.
const MIN_DRAW_DEPTH_M: f64 = 0.02;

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

/// Smallest distance from the origin to the segment p + v t, |t| ≤ T/2.
fn closest_approach(p: &Vector3<f64>, v: &Vector3<f64>, half_exposure_s: f64) -> f64 {
    let vv = v.norm_squared();
    let t = if vv > 0.0 { (-p.dot(v) / vv).clamp(-half_exposure_s, half_exposure_s) } else { 0.0 };
    libm::sqrt((p + v * t).norm_squared())
}

impl SimCamera {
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
    pub(super) fn capture(
        &mut self,
        k: u64,
        mid_ns: u64,
        end_ns: u64,
        roi: Window,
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
