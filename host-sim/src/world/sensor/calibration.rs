//! The calibration the firmware is given, drawn per throw: the true intrinsics perturbed
//! and the hand–camera mount error (docs/design.md §6).

use firmware::camera::Intrinsics;
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, RngExt};

use super::SensorError;
use super::config::CameraWorldConfig;
use crate::world::noise::uniform;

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
    /// One draw for one campaign throw, from `config.calibration`; where the firmware's
    /// config gives its own `[camera]` (`config.firmware_camera`), that is what it is
    /// given instead of the drawn intrinsics. The mount error is drawn either way, from
    /// the same numbers.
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
        let given = config.firmware_camera.unwrap_or(given);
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
