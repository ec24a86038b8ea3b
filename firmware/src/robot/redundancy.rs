//! Redundancy resolution (7): q̇ = J⁺(q) T_c v_c + N_J K_r q̇_r, N_J = I − J⁺ J, with J⁺ the
//! damped, weighted pseudo-inverse J⁺ = D (J D)⁺, D = diag(1/√mᵢ) — the least-norm
//! solution in the metric M, so that a heavy joint (the slow track) takes a small share
//! of the task instead of saturating — and q̇_r = −∇H(q) for
//! ```text
//! H(q) = ½ Σᵢ wᵢ ((qᵢ − q̄ᵢ) / rᵢ)²  +  w_s / (σ_min(J(q))² + ε²)
//! ```
//! (q̄ᵢ, rᵢ the middle and half-range of joint i): the first term keeps the joints off
//! their limits — the track's weight is the largest, so the slow axis stays near the
//! middle of its rail — and the second keeps the arm away from singularities, its
//! gradient taken by forward differences of σ_min (N more bounded SVDs).

use nalgebra::{SMatrix, SVector, Vector6};

use super::{Chain, JointLimits};
use crate::linalg::{LinalgError, damped_pseudo_inverse, singular_values};

/// Below this smallest singular value the pseudo-inverse is damped.
pub const DAMPING_THRESHOLD: f64 = 0.05;
/// The damping at an exact singularity: ‖J⁺‖ ≤ 1/(2 λ_max) = 5.
pub const MAX_DAMPING: f64 = 0.1;
/// Sweeps allowed to the 7×6 SVD.
pub(super) const SVD_SWEEPS: u32 = 40;

/// The secondary task of (7): the cost H and its gain K_r.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NullSpaceCost<const N: usize> {
    /// K_r.
    pub gain: f64,
    /// wᵢ of the mid-range term.
    pub joint_weights: [f64; N],
    /// w_s of the singularity term (0: off, no extra SVDs).
    pub singularity_weight: f64,
    /// mᵢ of the metric M of the least-norm task solution (all 1: the plain J⁺).
    pub metric: [f64; N],
}

/// Step of the finite differences of σ_min, rad (or m).
const SIGMA_STEP: f64 = 1e-6;

/// T_c: the camera-frame twist `twist_c` in the world frame, at the camera's origin.
fn world_twist<const N: usize>(
    chain: &Chain<N>,
    q: &SVector<f64, N>,
    twist_c: &Vector6<f64>,
) -> Vector6<f64> {
    let rotation = chain.tool_pose(q).rotation;
    let mut twist_w = Vector6::zeros();
    twist_w.fixed_rows_mut::<3>(0).copy_from(&(rotation * twist_c.fixed_rows::<3>(0)));
    twist_w.fixed_rows_mut::<3>(3).copy_from(&(rotation * twist_c.fixed_rows::<3>(3)));
    twist_w
}

/// D = M^(-1/2) of the metric M: J D is the Jacobian in metric-scaled joints.
fn metric_scaling<const N: usize>(metric: &[f64; N]) -> SMatrix<f64, N, N> {
    SMatrix::from_diagonal(&SVector::from_fn(|i, _| 1.0 / libm::sqrt(metric[i])))
}

/// The damped least-norm inverse of `j` in the metric M = diag(`metric`): J⁺_M = D (J D)⁺,
/// and the smallest singular value of J D.
fn weighted_pseudo_inverse<const N: usize>(
    j: &SMatrix<f64, 6, N>,
    metric: &[f64; N],
) -> Result<(SMatrix<f64, N, 6>, f64), LinalgError> {
    let d = metric_scaling(metric);
    let (pinv_scaled, sigma_min) =
        damped_pseudo_inverse(&(j * d), DAMPING_THRESHOLD, MAX_DAMPING, SVD_SWEEPS)?;
    Ok((d * pinv_scaled, sigma_min))
}

/// [`joint_velocities`], then saturation in the null space (after Flacco, De Luca and
/// Khatib, 2012, at the velocity level): while a joint leaves its box of
/// [`JointLimits::velocity_box`] for this tick, the most violating one is held at its
/// bound and the task is re-solved with the others (the null-space motion is dropped
/// then). At most N passes, one more joint held each, one bounded SVD each. Where no
/// split does the task inside the boxes, the last attempt is returned, and
/// [`JointLimits::saturate`] scales it down along its direction.
pub fn joint_velocities_within<const N: usize>(
    chain: &Chain<N>,
    limits: &JointLimits<N>,
    q: &SVector<f64, N>,
    twist_c: &Vector6<f64>,
    cost: &NullSpaceCost<N>,
    previous: &SVector<f64, N>,
    dt_s: f64,
) -> Result<SVector<f64, N>, LinalgError> {
    let (j, task) = (chain.jacobian(q), world_twist(chain, q, twist_c));
    let (mut qdot, _) = resolve(chain, limits, q, &j, &task, cost)?;
    let (lo, hi) = limits.velocity_box(q, previous, dt_s);
    if (0..N).any(|i| !(lo[i] <= hi[i])) {
        return Ok(qdot);
    }
    let mut held = [false; N];
    let mut held_qdot = SVector::<f64, N>::zeros();
    for _ in 0..N {
        // The free joint furthest outside its box, relative to its speed limit.
        let outside = |i: usize| (qdot[i] - hi[i]).max(lo[i] - qdot[i]) / limits.velocity_max[i];
        let worst = (0..N)
            .filter(|&i| !held[i] && outside(i) > 0.0)
            .max_by(|&a, &b| outside(a).total_cmp(&outside(b)));
        let Some(i) = worst else { break };
        held[i] = true;
        held_qdot[i] = qdot[i].clamp(lo[i], hi[i]);
        let mut free_j = j;
        for k in (0..N).filter(|&k| held[k]) {
            free_j.column_mut(k).fill(0.0);
        }
        let (pinv, _) = weighted_pseudo_inverse(&free_j, &cost.metric)?;
        let mut free = pinv * (task - j * held_qdot);
        for k in (0..N).filter(|&k| held[k]) {
            free[k] = 0.0;
        }
        qdot = held_qdot + free;
    }
    Ok(qdot)
}

/// The joint velocities (7) that give the camera the twist `twist_c` = [ṗ_c; ω_c]
/// (camera frame), plus the null-space motion down the gradient of `cost`; and the
/// Jacobian's smallest singular value.
pub fn joint_velocities<const N: usize>(
    chain: &Chain<N>,
    limits: &JointLimits<N>,
    q: &SVector<f64, N>,
    twist_c: &Vector6<f64>,
    cost: &NullSpaceCost<N>,
) -> Result<(SVector<f64, N>, f64), LinalgError> {
    resolve(chain, limits, q, &chain.jacobian(q), &world_twist(chain, q, twist_c), cost)
}

/// [`joint_velocities`] for the world-frame task `twist_w`, with J = `j` at `q`.
fn resolve<const N: usize>(
    chain: &Chain<N>,
    limits: &JointLimits<N>,
    q: &SVector<f64, N>,
    j: &SMatrix<f64, 6, N>,
    twist_w: &Vector6<f64>,
    cost: &NullSpaceCost<N>,
) -> Result<(SVector<f64, N>, f64), LinalgError> {
    let d = metric_scaling(&cost.metric);
    let (pinv, sigma_min) = weighted_pseudo_inverse(j, &cost.metric)?;
    let null = SMatrix::<f64, N, N>::identity() - pinv * j;
    let mut gradient = SVector::<f64, N>::from_fn(|i, _| {
        let mid = 0.5 * (limits.position_max[i] + limits.position_min[i]);
        let half = 0.5 * (limits.position_max[i] - limits.position_min[i]);
        cost.joint_weights[i] * (q[i] - mid) / (half * half)
    });
    if cost.singularity_weight > 0.0 {
        // ∂/∂qᵢ w_s/(σ² + ε²) = −2 w_s σ ∂σ/∂qᵢ / (σ² + ε²)².
        let eps2 = DAMPING_THRESHOLD * DAMPING_THRESHOLD;
        let factor =
            -2.0 * cost.singularity_weight * sigma_min / libm::pow(sigma_min * sigma_min + eps2, 2.0);
        for i in 0..N {
            let mut qi = *q;
            qi[i] += SIGMA_STEP;
            // σ_min of the same (metric-scaled) Jacobian as σ_min above.
            let sigma_i = singular_values(&(chain.jacobian(&qi) * d).transpose(), SVD_SWEEPS)?.min();
            gradient[i] += factor * (sigma_i - sigma_min) / SIGMA_STEP;
        }
    }
    Ok((pinv * twist_w + null * (gradient * -cost.gain), sigma_min))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::{home, smart_six_on_track};

    const WEIGHTS: [f64; 7] = [10.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0];

    fn cost(gain: f64, singularity_weight: f64) -> NullSpaceCost<7> {
        NullSpaceCost { gain, joint_weights: WEIGHTS, singularity_weight, metric: [1.0; 7] }
    }

    #[test]
    fn a_saturated_joint_hands_its_share_of_the_task_to_the_others() {
        let (chain, limits) = (smart_six_on_track(), JointLimits::smart_six_on_track());
        let q = home();
        // 2.6 m/s along the track with the heavy-track metric: joint 1 is asked for more
        // than its speed limit.
        let r = chain.tool_pose(&q).rotation;
        let v = r.inverse() * (nalgebra::Vector3::x() * 2.6);
        let twist = Vector6::new(v.x, v.y, v.z, 0.0, 0.0, 0.0);
        let heavy = NullSpaceCost { metric: [25.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0], ..cost(0.0, 0.0) };
        // Already moving this way, and over 0.1 s: the acceleration step does not bind.
        let plain = joint_velocities(&chain, &limits, &q, &twist, &heavy).unwrap().0;
        let (previous, dt) = (plain, 0.1);
        let (lo, hi) = limits.velocity_box(&q, &previous, dt);
        assert!((0..7).any(|i| plain[i] > hi[i] || plain[i] < lo[i]), "{}", plain.transpose());
        let within = joint_velocities_within(&chain, &limits, &q, &twist, &heavy, &previous, dt).unwrap();
        // Every joint inside its box, the task done exactly: the track took up the rest.
        assert!(
            (0..7).all(|i| lo[i] - 1e-12 <= within[i] && within[i] <= hi[i] + 1e-12),
            "{}",
            within.transpose()
        );
        let task = world_twist(&chain, &q, &twist);
        let miss = (chain.jacobian(&q) * within - task).amax();
        assert!(miss < 1e-9, "task missed by {miss}: {}", within.transpose());
        assert!(within[0].abs() > plain[0].abs(), "the track moves more");
    }

    #[test]
    fn a_heavy_joint_takes_a_smaller_share_of_the_task() {
        let (chain, limits) = (smart_six_on_track(), JointLimits::smart_six_on_track());
        let q = home();
        // Along the track (world x) in the camera frame.
        let r = chain.tool_pose(&q).rotation;
        let v = r.inverse() * nalgebra::Vector3::x();
        let twist = Vector6::new(v.x, v.y, v.z, 0.0, 0.0, 0.0);
        let plain = joint_velocities(&chain, &limits, &q, &twist, &cost(0.0, 0.0)).unwrap().0;
        let heavy = NullSpaceCost { metric: [25.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0], ..cost(0.0, 0.0) };
        let weighted = joint_velocities(&chain, &limits, &q, &twist, &heavy).unwrap().0;
        // The same camera twist, with the track moving less.
        assert!((chain.jacobian(&q) * (weighted - plain)).amax() < 1e-9);
        assert!(weighted[0].abs() < 0.5 * plain[0].abs(), "{} vs {}", weighted[0], plain[0]);
        // It is the M-least-norm solution: any null-space change costs more in M.
        let m = |x: &SVector<f64, 7>| (0..7).map(|i| heavy.metric[i] * x[i] * x[i]).sum::<f64>();
        let (_, null_dir) = (0, plain - weighted);
        assert!(m(&weighted) <= m(&(weighted + null_dir * 0.1)) + 1e-12);
        assert!(m(&weighted) <= m(&(weighted - null_dir * 0.1)) + 1e-12);
        // With the singularity term on, its gradient is of the same scaled Jacobian's σ_min:
        // the null-space motion stays of the size of the task's (a mismatch once gave
        // thousands of rad/s from the finite difference of two different σ_min).
        let full = NullSpaceCost { singularity_weight: 1e-3, gain: 1.0, ..heavy };
        let with_null = joint_velocities(&chain, &limits, &q, &twist, &full).unwrap().0;
        assert!((with_null - weighted).norm() < 1.0, "{}", (with_null - weighted).transpose());
    }

    #[test]
    fn the_camera_gets_its_twist_and_the_null_space_recentres_the_joints() {
        let (chain, limits) = (smart_six_on_track(), JointLimits::smart_six_on_track());
        let mut q = home();
        q[0] = 0.6; // the track far off centre
        let twist = Vector6::new(0.3, -0.2, 0.5, 0.4, 0.1, -0.3);
        let (qdot, sigma_min) = joint_velocities(&chain, &limits, &q, &twist, &cost(2.0, 0.0)).unwrap();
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
        let (rest, _) = joint_velocities(&chain, &limits, &q, &Vector6::zeros(), &cost(2.0, 0.0)).unwrap();
        assert!(rest[0] < 0.0, "{}", rest.transpose());
    }

    #[test]
    fn at_the_straight_up_singularity_the_command_stays_bounded() {
        let (chain, limits) = (smart_six_on_track(), JointLimits::smart_six_on_track());
        let q = SVector::<f64, 7>::zeros(); // docs/design.md §5: q = 0 is singular
        let twist = Vector6::new(0.1, 0.1, 0.1, 0.1, 0.1, 0.1);
        let (qdot, sigma_min) = joint_velocities(&chain, &limits, &q, &twist, &cost(0.0, 0.0)).unwrap();
        assert!(sigma_min < DAMPING_THRESHOLD);
        // ‖q̇‖ ≤ ‖J⁺‖ ‖v‖ ≤ ‖v‖ / (2 λ_max).
        assert!(qdot.norm() <= twist.norm() / (2.0 * MAX_DAMPING) + 1e-9, "{}", qdot.norm());
    }

    #[test]
    fn the_singularity_term_moves_the_arm_away_from_a_singularity() {
        let (chain, limits) = (smart_six_on_track(), JointLimits::smart_six_on_track());
        // Near straight up (q = 0 is singular), the task at rest: only the null space moves.
        let q = SVector::<f64, 7>::from_column_slice(&[0.0, 0.1, 0.05, -0.05, 0.1, 0.05, 0.0]);
        let sigma = |q: &SVector<f64, 7>| singular_values(&chain.jacobian(q).transpose(), 40).unwrap().min();
        let (qdot, s0) = joint_velocities(&chain, &limits, &q, &Vector6::zeros(), &cost(1.0, 1e-3)).unwrap();
        assert!((s0 - sigma(&q)).abs() < 1e-12);
        let after = sigma(&(q + qdot * 0.002));
        assert!(after > s0, "σ_min {s0:.5} → {after:.5}");
        // Off: no such motion beyond the mid-range pull.
        let (plain, _) = joint_velocities(&chain, &limits, &q, &Vector6::zeros(), &cost(1.0, 0.0)).unwrap();
        assert!((qdot - plain).norm() > 1e-6);
    }
}
