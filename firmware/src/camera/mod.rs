//! The camera: the pinhole projection in normalized coordinates, shared by every user of
//! it, and the calibrated lens ([`Intrinsics`]) between normalized coordinates and pixels.
//!
//! Camera frame C (docs/design.md §2): z along the optical axis, x image right, y image down.
//! A world point p seen from a camera at c with camera-to-world rotation R:
//!   p^c = Rᵀ (p − c),   s = (X, Y) = (x^c / z^c, y^c / z^c).

mod lens;

pub use lens::{Intrinsics, LensError};

use nalgebra::{Matrix2x3, Vector2, Vector3};

/// A point's normalized image coordinates and the derivative ∂s/∂p^c.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Projection {
    /// s = (X, Y).
    pub s: Vector2<f64>,
    /// ∂s/∂p^c = (1/z) [[1, 0, −X], [0, 1, −Y]].
    pub ds_dp: Matrix2x3<f64>,
}

/// Projects a point given in the camera frame; `None` when it is not in front of the
/// camera by at least `min_depth_m` (a point behind the camera has no image).
pub fn project(p_c: &Vector3<f64>, min_depth_m: f64) -> Option<Projection> {
    let z = p_c.z;
    // `!(z >= min)` also rejects NaN.
    if !(z >= min_depth_m) {
        return None;
    }
    let inv_z = 1.0 / z;
    let x = p_c.x * inv_z;
    let y = p_c.y * inv_z;
    Some(Projection {
        s: Vector2::new(x, y),
        ds_dp: Matrix2x3::new(inv_z, 0.0, -x * inv_z, 0.0, inv_z, -y * inv_z),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn derivative_matches_central_differences() {
        let p = Vector3::new(0.3, -0.2, 2.5);
        let pr = project(&p, 0.01).unwrap();
        let h = 1e-6;
        for j in 0..3 {
            let mut a = p;
            let mut b = p;
            a[j] += h;
            b[j] -= h;
            let fd = (project(&a, 0.01).unwrap().s - project(&b, 0.01).unwrap().s) / (2.0 * h);
            for i in 0..2 {
                assert!((fd[i] - pr.ds_dp[(i, j)]).abs() < 1e-8, "∂s{i}/∂p{j}");
            }
        }
    }

    #[test]
    fn behind_or_nan_has_no_image() {
        assert!(project(&Vector3::new(0.0, 0.0, -1.0), 0.01).is_none());
        assert!(project(&Vector3::new(0.0, 0.0, 0.005), 0.01).is_none());
        assert!(project(&Vector3::new(0.0, 0.0, f64::NAN), 0.01).is_none());
    }
}
