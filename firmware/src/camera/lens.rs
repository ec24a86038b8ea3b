//! The calibrated lens: pinhole intrinsics and Brown–Conrady distortion (OpenCV's
//! "plumb bob", coefficients in OpenCV order k1 k2 p1 p2 k3).
//!
//! ```text
//! r² = X² + Y²,  ρ = 1 + k1 r² + k2 r⁴ + k3 r⁶
//! x_d = X ρ + 2 p1 X Y + p2 (r² + 2X²),   y_d = Y ρ + p1 (r² + 2Y²) + 2 p2 X Y
//! u = fx x_d + cx,   v = fy y_d + cy          (pixel centres at integers, OpenCV)
//! ```
//! The inverse has no closed form: Newton's method on the 2×2 system, with an iteration
//! bound and an error when it does not converge (outside the lens's valid field).

use nalgebra::{Matrix2, Vector2};
use serde::{Deserialize, Serialize};

use crate::config::{ConfigError, require, within};

/// Newton steps allowed to [`Intrinsics::undistort`] (it needs 3–5 on real lenses).
const UNDISTORT_ITERATIONS: u32 = 20;

/// Normalized-coordinate residual accepted as converged.
const UNDISTORT_TOLERANCE: f64 = 1e-12;

/// The camera's calibration, as ROS `camera_info` or an OpenCV calibration file gives it.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Intrinsics {
    /// Full sensor image width, px.
    pub width_px: u32,
    /// Full sensor image height, px.
    pub height_px: u32,
    /// Focal length along u, px.
    pub fx_px: f64,
    /// Focal length along v, px.
    pub fy_px: f64,
    /// Principal point u, px.
    pub cx_px: f64,
    /// Principal point v, px.
    pub cy_px: f64,
    /// Radial distortion r².
    pub k1: f64,
    /// Radial distortion r⁴.
    pub k2: f64,
    /// Tangential distortion.
    pub p1: f64,
    /// Tangential distortion.
    pub p2: f64,
    /// Radial distortion r⁶.
    pub k3: f64,
}

impl Default for Intrinsics {
    /// The paper's camera (docs/design.md §5): 500×375, f = 400 px, centred, no distortion.
    fn default() -> Self {
        Self {
            width_px: 500,
            height_px: 375,
            fx_px: 400.0,
            fy_px: 400.0,
            cx_px: 249.5,
            cy_px: 187.0,
            k1: 0.0,
            k2: 0.0,
            p1: 0.0,
            p2: 0.0,
            k3: 0.0,
        }
    }
}

/// A pixel the lens model cannot map back.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum LensError {
    /// The pixel coordinates are not finite.
    NonFinite,
    /// Newton's method did not converge within its bound: the pixel lies outside the
    /// region where the distortion model is invertible.
    NotInvertible {
        /// u, px.
        u_px: f64,
        /// v, px.
        v_px: f64,
    },
}

impl Intrinsics {
    /// Checks every field against what a real camera can have; the first violation is
    /// returned. Focal lengths span a 170° to a 0.6° field of view; the principal point
    /// lies on the sensor; the distortion is bounded far beyond real lenses (|k1| < 1 and
    /// |p| < 0.01 are typical) and must map every corner of the image back.
    pub fn validate(&self) -> Result<(), ConfigError> {
        require(self.width_px > 0 && self.width_px <= 8192, "camera.width_px", "must be in 1..=8192")?;
        require(self.height_px > 0 && self.height_px <= 8192, "camera.height_px", "must be in 1..=8192")?;
        let (w, h) = (f64::from(self.width_px), f64::from(self.height_px));
        require(
            within(self.fx_px, 0.04 * w, 100.0 * w),
            "camera.fx_px",
            "must be in [0.04, 100] × width_px (a 170° to 0.6° field of view)",
        )?;
        require(
            within(self.fy_px / self.fx_px, 0.5, 2.0),
            "camera.fy_px",
            "must be within a factor 2 of fx_px (pixels are near square)",
        )?;
        require(within(self.cx_px, 0.0, w), "camera.cx_px", "must be on the sensor, in [0, width_px]")?;
        require(within(self.cy_px, 0.0, h), "camera.cy_px", "must be on the sensor, in [0, height_px]")?;
        for (x, field) in [(self.k1, "camera.k1"), (self.k2, "camera.k2"), (self.k3, "camera.k3")] {
            require(within(x, -100.0, 100.0), field, "must be in [-100, 100]")?;
        }
        for (x, field) in [(self.p1, "camera.p1"), (self.p2, "camera.p2")] {
            require(within(x, -1.0, 1.0), field, "must be in [-1, 1]")?;
        }
        let corners = [(0.0, 0.0), (w, 0.0), (0.0, h), (w, h)];
        require(
            corners.iter().all(|&(u, v)| self.undistort(&Vector2::new(u, v)).is_ok()),
            "camera.k1",
            "the distortion (k1, k2, k3, p1, p2) must be invertible out to the image corners",
        )
    }

    /// Normalized coordinates → distorted normalized coordinates, with the Jacobian.
    fn distort_normalized(&self, s: &Vector2<f64>) -> (Vector2<f64>, Matrix2<f64>) {
        let (x, y) = (s.x, s.y);
        let r2 = x * x + y * y;
        let rho = 1.0 + r2 * (self.k1 + r2 * (self.k2 + r2 * self.k3));
        // dρ/d(r²)
        let drho = self.k1 + r2 * (2.0 * self.k2 + 3.0 * r2 * self.k3);
        let xd = x * rho + 2.0 * self.p1 * x * y + self.p2 * (r2 + 2.0 * x * x);
        let yd = y * rho + self.p1 * (r2 + 2.0 * y * y) + 2.0 * self.p2 * x * y;
        let j = Matrix2::new(
            rho + 2.0 * x * x * drho + 2.0 * self.p1 * y + 6.0 * self.p2 * x,
            2.0 * x * y * drho + 2.0 * self.p1 * x + 2.0 * self.p2 * y,
            2.0 * x * y * drho + 2.0 * self.p1 * x + 2.0 * self.p2 * y,
            rho + 2.0 * y * y * drho + 6.0 * self.p1 * y + 2.0 * self.p2 * x,
        );
        (Vector2::new(xd, yd), j)
    }

    /// The pixel (u, v) where normalized point s appears.
    pub fn distort(&self, s: &Vector2<f64>) -> Vector2<f64> {
        let (d, _) = self.distort_normalized(s);
        Vector2::new(self.fx_px * d.x + self.cx_px, self.fy_px * d.y + self.cy_px)
    }

    /// The normalized point s seen at pixel (u, v): the inverse of [`Self::distort`].
    pub fn undistort(&self, uv: &Vector2<f64>) -> Result<Vector2<f64>, LensError> {
        if !(uv.x.is_finite() && uv.y.is_finite()) {
            return Err(LensError::NonFinite);
        }
        let target = Vector2::new((uv.x - self.cx_px) / self.fx_px, (uv.y - self.cy_px) / self.fy_px);
        let mut s = target;
        for _ in 0..UNDISTORT_ITERATIONS {
            let (d, j) = self.distort_normalized(&s);
            let residual = d - target;
            if residual.amax() <= UNDISTORT_TOLERANCE {
                return Ok(s);
            }
            match j.try_inverse() {
                Some(inv) => s -= inv * residual,
                None => break,
            }
            if !(s.x.is_finite() && s.y.is_finite()) {
                break;
            }
        }
        Err(LensError::NotInvertible { u_px: uv.x, v_px: uv.y })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lens() -> Intrinsics {
        // A real wide-angle calibration's magnitude.
        Intrinsics { k1: -0.28, k2: 0.09, p1: 1e-3, p2: -5e-4, k3: -0.01, fy_px: 402.0, ..Default::default() }
    }

    #[test]
    fn undistort_inverts_distort_over_the_whole_image() {
        let l = lens();
        for i in 0..=20 {
            for j in 0..=20 {
                let uv = Vector2::new(i as f64 * 499.0 / 20.0, j as f64 * 374.0 / 20.0);
                let s = l.undistort(&uv).unwrap();
                assert!((l.distort(&s) - uv).amax() < 1e-8, "{uv:?}");
            }
        }
    }

    #[test]
    fn jacobian_matches_central_differences() {
        let l = lens();
        let s = Vector2::new(0.4, -0.3);
        let (_, j) = l.distort_normalized(&s);
        let h = 1e-7;
        for k in 0..2 {
            let mut a = s;
            let mut b = s;
            a[k] += h;
            b[k] -= h;
            let fd = (l.distort_normalized(&a).0 - l.distort_normalized(&b).0) / (2.0 * h);
            assert!((fd - j.column(k)).amax() < 1e-7, "column {k}");
        }
    }

    #[test]
    fn no_distortion_is_the_plain_pinhole() {
        let l = Intrinsics::default();
        let s = l.undistort(&Vector2::new(349.5, 87.0)).unwrap();
        assert!((s - Vector2::new(0.25, -0.25)).amax() < 1e-15);
    }

    #[test]
    fn pixels_outside_the_model_are_errors() {
        // Strong barrel distortion folds over beyond r ≈ 1: far pixels have no inverse.
        let l = Intrinsics { k1: -0.5, ..Default::default() };
        assert!(matches!(l.undistort(&Vector2::new(5000.0, 5000.0)), Err(LensError::NotInvertible { .. })));
        assert_eq!(l.undistort(&Vector2::new(f64::NAN, 0.0)), Err(LensError::NonFinite));
    }
}
