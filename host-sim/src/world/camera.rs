//! The hand camera of the simulated world: where it is, where it looks, what it sees.
//!
//! Camera frame (docs/design.md §2): z_c the optical axis, x_c image right, y_c image down;
//! R = [x_c y_c z_c] (columns in world coordinates) is the camera-to-world rotation and a
//! world point p is seen at s = (x/z, y/z) with (x, y, z) = Rᵀ (p − c).

use nalgebra::{Matrix3, Rotation3, Vector2, Vector3};

/// Focal length of the paper's camera, px: converts normalized units to pixels.
pub const FOCAL_PX: f64 = 400.0;

/// Frame rate of the paper's camera, frames/s.
pub const FRAME_RATE_HZ: f64 = 130.0;

/// The paper's baseline move (Sec. IV-A): a straight line travelled with a minimum-jerk
/// profile, starting at rest and ending at rest, then the camera keeps still.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BaselineMove {
    /// Camera centre at the start, m (world).
    pub start: Vector3<f64>,
    /// Displacement over the move, m (world).
    pub displacement: Vector3<f64>,
    /// Duration of the move, s.
    pub duration_s: f64,
}

impl BaselineMove {
    /// The paper's: 0.30 m along world x in 0.35 s.
    pub fn paper(start: Vector3<f64>) -> Self {
        Self { start, displacement: Vector3::new(0.30, 0.0, 0.0), duration_s: 0.35 }
    }

    /// Camera centre at `t_s` after the move began (before it: the start).
    pub fn position_at(&self, t_s: f64) -> Vector3<f64> {
        let tau = (t_s / self.duration_s).clamp(0.0, 1.0);
        // Minimum jerk: s(τ) = 10τ³ − 15τ⁴ + 6τ⁵, zero velocity and acceleration at both ends.
        let s = tau * tau * tau * (10.0 + tau * (-15.0 + 6.0 * tau));
        self.start + self.displacement * s
    }
}

/// The rotation that points the optical axis from `c` at `target`, with image-down as close
/// to world −y as possible; `None` if the two points coincide.
pub fn look_at(c: &Vector3<f64>, target: &Vector3<f64>) -> Option<Rotation3<f64>> {
    let d = target - c;
    let distance = libm::sqrt(d.dot(&d));
    if !(distance.is_finite() && distance > 0.0) {
        return None;
    }
    let z = d / distance;
    let down = Vector3::new(0.0, -1.0, 0.0);
    let mut y = down - z * z.dot(&down);
    if y.dot(&y) < 1e-18 {
        // Looking straight up or down: any image-down perpendicular to the axis will do.
        y = z.cross(&Vector3::x());
    }
    let y = y / libm::sqrt(y.dot(&y));
    let x = y.cross(&z);
    Some(Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z])))
}

/// Normalized image coordinates of world point `p` for a camera at `c` with rotation `r`;
/// `None` unless it is in front of the camera.
pub fn project(r: &Rotation3<f64>, c: &Vector3<f64>, p: &Vector3<f64>) -> Option<Vector2<f64>> {
    let p_c = r.inverse() * (p - c);
    (p_c.z > 0.0).then(|| Vector2::new(p_c.x / p_c.z, p_c.y / p_c.z))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn looking_at_a_point_centres_it_with_image_down_toward_the_floor() {
        let c = Vector3::new(0.0, 1.0, 0.8);
        let ball = Vector3::new(0.2, 1.9, 4.4);
        let r = look_at(&c, &ball).unwrap();
        let m = r.matrix();
        assert!((m.transpose() * m - Matrix3::identity()).norm() < 1e-15);
        assert!((m.determinant() - 1.0).abs() < 1e-15);
        let s = project(&r, &c, &ball).unwrap();
        assert!(s.norm() < 1e-15, "{s}");
        // Image down has no sideways component and points below the horizon.
        let (x_c, y_c) = (m.column(0), m.column(1));
        assert!(x_c.y.abs() < 1e-15 && y_c.y < 0.0);
        // Looking along +z (toward the thrower), image right is world −x, as at home.
        let r = look_at(&c, &(c + Vector3::z())).unwrap();
        assert!((r.matrix().column(0) - Vector3::new(-1.0, 0.0, 0.0)).norm() < 1e-15);
        assert!((r.matrix().column(1) - Vector3::new(0.0, -1.0, 0.0)).norm() < 1e-15);
    }

    #[test]
    fn off_axis_points_project_by_the_pinhole_model() {
        let c = Vector3::new(0.0, 1.0, 0.8);
        let r = look_at(&c, &(c + Vector3::z())).unwrap();
        // 2 m ahead, 0.2 m to world +x (image left) and 0.1 m up (image up).
        let s = project(&r, &c, &(c + Vector3::new(0.2, 0.1, 2.0))).unwrap();
        assert!((s - Vector2::new(-0.1, -0.05)).norm() < 1e-15, "{s}");
        assert!(project(&r, &c, &(c - Vector3::z())).is_none());
    }

    #[test]
    fn degenerate_directions() {
        let c = Vector3::new(0.0, 1.0, 0.8);
        assert!(look_at(&c, &c).is_none());
        let up = look_at(&c, &(c + Vector3::y())).unwrap();
        assert!((up.matrix().determinant() - 1.0).abs() < 1e-15);
        assert!(project(&up, &c, &(c + Vector3::y())).unwrap().norm() < 1e-15);
    }

    #[test]
    fn the_baseline_move_is_smooth_and_then_still() {
        let m = BaselineMove::paper(Vector3::new(0.0, 1.0, 0.8));
        assert_eq!(m.position_at(0.0), m.start);
        assert_eq!(m.position_at(-1.0), m.start);
        assert!((m.position_at(0.35) - Vector3::new(0.30, 1.0, 0.8)).norm() < 1e-15);
        assert_eq!(m.position_at(0.9), m.position_at(0.35));
        assert!((m.position_at(0.175).x - 0.15).abs() < 1e-15);
        // At rest at both ends: a tiny step moves it by O(h³).
        let h = 1e-4;
        assert!((m.position_at(h) - m.start).norm() < 1e-9);
        assert!((m.position_at(0.35 - h) - m.position_at(0.35)).norm() < 1e-9);
    }
}
