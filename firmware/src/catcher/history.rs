//! The kinematic history: camera poses from the measured joint states, kept in a ring
//! buffer so that a frame — 10–15 ms old when it arrives — is paired with where the
//! camera was at its mid-exposure time (docs/design.md §3), not where it is now.

use heapless::Deque;
use nalgebra::{Isometry3, UnitQuaternion, Vector3};

/// Poses kept: 64 arm states at 2 ms cover 128 ms, several frame delays.
pub const HISTORY: usize = 64;

/// A camera pose at a time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StampedPose {
    /// When, ns (the controller's clock).
    pub t_ns: u64,
    /// Camera centre, m (world).
    pub c: Vector3<f64>,
    /// Camera-to-world rotation.
    pub r: UnitQuaternion<f64>,
}

/// The ring buffer, oldest first.
#[derive(Clone, Debug, Default)]
pub struct KinematicHistory {
    poses: Deque<StampedPose, HISTORY>,
}

impl KinematicHistory {
    /// Empty.
    pub const fn new() -> Self {
        Self { poses: Deque::new() }
    }

    /// Adds the pose at `t_ns`; one not newer than the last is ignored (a repeated state).
    pub fn push(&mut self, t_ns: u64, pose: &Isometry3<f64>) {
        if self.poses.back().is_some_and(|p| p.t_ns >= t_ns) {
            return;
        }
        if self.poses.is_full() {
            self.poses.pop_front();
        }
        // Not full after the pop: the push cannot fail.
        let _ = self.poses.push_back(StampedPose { t_ns, c: pose.translation.vector, r: pose.rotation });
    }

    /// Forgets everything.
    pub fn clear(&mut self) {
        self.poses.clear();
    }

    /// The newest pose.
    pub fn latest(&self) -> Option<&StampedPose> {
        self.poses.back()
    }

    /// The pose at `t_ns`: linear in position and spherical-linear in rotation between the
    /// two stamps around it; up to `max_extrapolation_ns` past the newest it holds that
    /// pose's neighbourhood by extrapolating the last interval. `None` outside.
    pub fn at(&self, t_ns: u64, max_extrapolation_ns: u64) -> Option<StampedPose> {
        let n = self.poses.len();
        let newest = self.poses.back()?;
        if t_ns > newest.t_ns.saturating_add(max_extrapolation_ns) {
            return None;
        }
        // Bound: HISTORY pairs.
        let (a, b) = if t_ns >= newest.t_ns {
            if n < 2 {
                return (t_ns == newest.t_ns).then_some(*newest);
            }
            (*self.poses.iter().nth(n - 2)?, *newest)
        } else {
            let mut pairs = self.poses.iter().zip(self.poses.iter().skip(1));
            let (a, b) = pairs.find(|(a, b)| a.t_ns <= t_ns && t_ns <= b.t_ns)?;
            (*a, *b)
        };
        let span = (b.t_ns - a.t_ns) as f64;
        // Integer differences first: no precision lost on large absolute times.
        let w = if t_ns >= a.t_ns { (t_ns - a.t_ns) as f64 / span } else { -((a.t_ns - t_ns) as f64) / span };
        let r = if w <= 1.0 {
            a.r.try_slerp(&b.r, w, 1e-12).unwrap_or(b.r)
        } else {
            // Past b: continue b's rotation rate for the extra fraction.
            let step = b.r * a.r.inverse();
            UnitQuaternion::from_scaled_axis(step.scaled_axis() * (w - 1.0)) * b.r
        };
        Some(StampedPose { t_ns, c: a.c + (b.c - a.c) * w, r })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Translation3;

    /// A camera moving at constant linear and angular velocity.
    fn pose(t_s: f64) -> Isometry3<f64> {
        Isometry3::from_parts(
            Translation3::new(0.1 + 0.8 * t_s, 1.0 - 0.3 * t_s, 0.9),
            UnitQuaternion::from_scaled_axis(Vector3::new(0.2, -1.1, 0.4) * t_s),
        )
    }

    #[test]
    fn interpolation_recovers_a_uniform_motion_between_and_past_the_stamps() {
        let mut h = KinematicHistory::new();
        for k in 0..100u64 {
            h.push(k * 2_000_000, &pose(k as f64 * 0.002));
        }
        // Older than the buffer: gone; between stamps: exact for uniform motion.
        assert!(h.at(10_000_000, 0).is_none());
        for t_ns in [150_000_000u64, 171_300_000, 198_000_000, 199_500_000] {
            let got = h.at(t_ns, 4_000_000).unwrap();
            let want = pose(t_ns as f64 * 1e-9);
            assert!((got.c - want.translation.vector).norm() < 1e-12, "{t_ns}");
            assert!(got.r.angle_to(&want.rotation) < 1e-9, "{t_ns}");
        }
        assert!(h.at(198_000_000 + 4_000_001, 4_000_000).is_none());
        // A repeated stamp is ignored.
        h.push(198_000_000, &pose(5.0));
        assert_eq!(h.latest().unwrap().c, pose(0.198).translation.vector);
    }
}
