//! The bounded reachability test of the interception choice: can the camera be placed at
//! a point with its optical axis along a direction, within the joint limits? A fixed
//! number of damped least-squares steps (the damped pseudo-inverse of the Jacobian),
//! clamped to the position limits after each; feasible if both errors end small.

use nalgebra::{SVector, Unit, Vector3, Vector6};

use super::redundancy::{DAMPING_THRESHOLD, MAX_DAMPING, SVD_SWEEPS};
use super::{Chain, JointLimits};
use crate::linalg::damped_pseudo_inverse;

/// A feasible placement's tolerances: position (m) and optical-axis angle (rad).
pub const REACH_POSITION_TOLERANCE_M: f64 = 0.005;
/// See [`REACH_POSITION_TOLERANCE_M`].
pub const REACH_AXIS_TOLERANCE_RAD: f64 = 0.03;

/// Joint values placing the tool at `position` with its z axis along `axis`, starting
/// from `q0`, in at most `iterations` steps; `None` if that does not converge.
pub fn reach<const N: usize>(
    chain: &Chain<N>,
    limits: &JointLimits<N>,
    q0: &SVector<f64, N>,
    position: &Vector3<f64>,
    axis: &Unit<Vector3<f64>>,
    iterations: u32,
) -> Option<SVector<f64, N>> {
    let mut q = *q0;
    for _ in 0..=iterations {
        let pose = chain.tool_pose(&q);
        let dp = position - pose.translation.vector;
        let z = pose.rotation * Vector3::z();
        // The rotation turning the tool's z onto the target axis (roll left free at 0).
        let dr = z.cross(axis);
        let angle = libm::atan2(dr.norm(), z.dot(axis));
        if dp.norm() <= REACH_POSITION_TOLERANCE_M && angle <= REACH_AXIS_TOLERANCE_RAD {
            return Some(q);
        }
        let dr = if dr.norm() > 0.0 { dr.normalize() * angle } else { dr };
        let error = Vector6::new(dp.x, dp.y, dp.z, dr.x, dr.y, dr.z);
        let (pinv, _) =
            damped_pseudo_inverse(&chain.jacobian(&q), DAMPING_THRESHOLD, MAX_DAMPING, SVD_SWEEPS).ok()?;
        q += pinv * error;
        for i in 0..N {
            q[i] = q[i].clamp(limits.position_min[i], limits.position_max[i]);
        }
        if q.iter().any(|x| !x.is_finite()) {
            return None;
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::{home, smart_six_on_track};

    #[test]
    fn a_pose_taken_from_fk_is_reached_and_a_far_one_is_not() {
        let (chain, limits) = (smart_six_on_track(), JointLimits::smart_six_on_track());
        let q_true = home() + SVector::<f64, 7>::from_column_slice(&[0.2, 0.3, 0.15, -0.2, 0.3, 0.2, 0.1]);
        let pose = chain.tool_pose(&q_true);
        let axis = Unit::new_normalize(pose.rotation * Vector3::z());
        let q = reach(&chain, &limits, &home(), &pose.translation.vector, &axis, 20).expect("reachable");
        let got = chain.tool_pose(&q);
        assert!((got.translation.vector - pose.translation.vector).norm() <= REACH_POSITION_TOLERANCE_M);
        assert!(limits.contains(&q));
        // 4 m away from the carriage: no joint values reach it.
        let far = Vector3::new(0.0, 1.0, 4.5);
        assert!(reach(&chain, &limits, &home(), &far, &axis, 20).is_none());
    }
}
