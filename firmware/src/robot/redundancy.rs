//! Redundancy resolution (7): q̇ = J⁺(q) T_c v_c + N_J K_r q̇_r, N_J = I − J⁺ J, with J⁺ the
//! damped pseudo-inverse and q̇_r = −∇H(q) for
//! ```text
//! H(q) = ½ Σᵢ wᵢ ((qᵢ − q̄ᵢ) / rᵢ)²,   q̄ᵢ, rᵢ the middle and half-range of joint i,
//! ```
//! which keeps the joints off their limits; the track's weight is the largest, so the
//! slow axis stays near the middle of its rail.

use nalgebra::{SMatrix, SVector, Vector6};

use super::{Chain, JointLimits};
use crate::linalg::{LinalgError, damped_pseudo_inverse};

/// Below this smallest singular value the pseudo-inverse is damped.
pub const DAMPING_THRESHOLD: f64 = 0.05;
/// The damping at an exact singularity: ‖J⁺‖ ≤ 1/(2 λ_max) = 5.
pub const MAX_DAMPING: f64 = 0.1;
/// Sweeps allowed to the 7×6 SVD.
const SVD_SWEEPS: u32 = 40;

/// The joint velocities (7) that give the camera the twist `twist_c` = [ṗ_c; ω_c]
/// (camera frame), plus the null-space motion toward mid-range with gain `k_r` and
/// per-joint weights `weights`; and the Jacobian's smallest singular value.
pub fn joint_velocities<const N: usize>(
    chain: &Chain<N>,
    limits: &JointLimits<N>,
    q: &SVector<f64, N>,
    twist_c: &Vector6<f64>,
    k_r: f64,
    weights: &[f64; N],
) -> Result<(SVector<f64, N>, f64), LinalgError> {
    let j = chain.jacobian(q);
    let rotation = chain.tool_pose(q).rotation;
    // T_c: the camera-frame twist in the world frame, at the camera's origin.
    let mut twist_w = Vector6::zeros();
    twist_w.fixed_rows_mut::<3>(0).copy_from(&(rotation * twist_c.fixed_rows::<3>(0)));
    twist_w.fixed_rows_mut::<3>(3).copy_from(&(rotation * twist_c.fixed_rows::<3>(3)));
    let (pinv, sigma_min) = damped_pseudo_inverse(&j, DAMPING_THRESHOLD, MAX_DAMPING, SVD_SWEEPS)?;
    let null = SMatrix::<f64, N, N>::identity() - pinv * j;
    let gradient = SVector::<f64, N>::from_fn(|i, _| {
        let mid = 0.5 * (limits.position_max[i] + limits.position_min[i]);
        let half = 0.5 * (limits.position_max[i] - limits.position_min[i]);
        weights[i] * (q[i] - mid) / (half * half)
    });
    Ok((pinv * twist_w + null * (gradient * -k_r), sigma_min))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::{home, smart_six_on_track};

    const WEIGHTS: [f64; 7] = [10.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0];

    #[test]
    fn the_camera_gets_its_twist_and_the_null_space_recentres_the_joints() {
        let (chain, limits) = (smart_six_on_track(), JointLimits::smart_six_on_track());
        let mut q = home();
        q[0] = 0.6; // the track far off centre
        let twist = Vector6::new(0.3, -0.2, 0.5, 0.4, 0.1, -0.3);
        let (qdot, sigma_min) = joint_velocities(&chain, &limits, &q, &twist, 2.0, &WEIGHTS).unwrap();
        assert!(sigma_min > DAMPING_THRESHOLD, "home is well conditioned ({sigma_min})");
        // Realised camera twist, back in the camera frame.
        let r = chain.tool_pose(&q).rotation;
        let j = chain.jacobian(&q) * qdot;
        let realised = Vector6::from_iterator(
            (r.inverse() * j.fixed_rows::<3>(0))
                .iter()
                .chain((r.inverse() * j.fixed_rows::<3>(3)).iter())
                .copied(),
        );
        assert!((realised - twist).amax() <= 1e-9, "{}", (realised - twist).transpose());
        // With no task, the null-space motion lowers H: the track heads home.
        let (rest, _) = joint_velocities(&chain, &limits, &q, &Vector6::zeros(), 2.0, &WEIGHTS).unwrap();
        assert!(rest[0] < 0.0, "{}", rest.transpose());
    }

    #[test]
    fn at_the_straight_up_singularity_the_command_stays_bounded() {
        let (chain, limits) = (smart_six_on_track(), JointLimits::smart_six_on_track());
        let q = SVector::<f64, 7>::zeros(); // DESIGN.md §5: q = 0 is singular
        let twist = Vector6::new(0.1, 0.1, 0.1, 0.1, 0.1, 0.1);
        let (qdot, sigma_min) = joint_velocities(&chain, &limits, &q, &twist, 0.0, &WEIGHTS).unwrap();
        assert!(sigma_min < DAMPING_THRESHOLD);
        // ‖q̇‖ ≤ ‖J⁺‖ ‖v‖ ≤ ‖v‖ / (2 λ_max).
        assert!(qdot.norm() <= twist.norm() / (2.0 * MAX_DAMPING) + 1e-9, "{}", qdot.norm());
    }
}
