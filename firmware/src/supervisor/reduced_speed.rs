//! Reduced speed, for commissioning: the Cartesian speed of the hand and the elbow held to
//! a cap (ISO 10218-1's reduced speed, 250 mm/s at the tool, is what `--reduced-speed`
//! sets). Scaling the joint limits alone does not do it: a quarter of joint 1's speed still
//! moves a hand 1 m out at 0.6 m/s. Over each tick the palm centre, every point within
//! `hand_radius_m` of it (the fingertips: |v| ≤ |v_palm| + |ω|·r on a rigid hand) and the
//! elbow may move at most cap · dt; a command's step from the last one sent is shortened
//! as a whole where one would move further, so the arm keeps its path, slower.

use nalgebra::SVector;

use super::keep_out::ELBOW_FRAME;
use crate::robot::Chain;

/// Shortenings of the step: forward kinematics is not linear in it, so the shortened step
/// is measured again (each pass leaves at most the curvature's share over the cap).
const PASSES: u32 = 3;

/// How far the hand's fastest point and the elbow move from `from` to `to`, m: the larger.
fn travel<const N: usize>(
    chain: &Chain<N>,
    from: &SVector<f64, N>,
    to: &SVector<f64, N>,
    hand_radius_m: f64,
) -> f64 {
    let (frames_a, hand_a) = chain.frames(from);
    let (frames_b, hand_b) = chain.frames(to);
    let palm = (hand_b.translation.vector - hand_a.translation.vector).norm();
    let turn = (hand_b.rotation * hand_a.rotation.inverse()).angle();
    let elbow = match (frames_a.get(ELBOW_FRAME), frames_b.get(ELBOW_FRAME)) {
        (Some(a), Some(b)) => (b.translation.vector - a.translation.vector).norm(),
        _ => 0.0,
    };
    (palm + turn * hand_radius_m).max(elbow)
}

/// The command (`q`, `qdot`) after the last one sent, `last`, shortened so that no point of
/// the hand or the elbow moves faster than `cap_m_s` over `dt_s`.
pub fn cap_speed<const N: usize>(
    chain: &Chain<N>,
    last: &SVector<f64, N>,
    q: &SVector<f64, N>,
    qdot: &SVector<f64, N>,
    cap_m_s: f64,
    hand_radius_m: f64,
    dt_s: f64,
) -> (SVector<f64, N>, SVector<f64, N>) {
    let step = q - last;
    let allowed = cap_m_s * dt_s;
    let mut scale = 1.0_f64;
    for _ in 0..PASSES {
        let moved = travel(chain, last, &(last + step * scale), hand_radius_m);
        // Not finite: left for the gate to refuse.
        if moved.is_nan() || moved <= allowed {
            break;
        }
        scale *= allowed / moved;
    }
    (last + step * scale, qdot * scale)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::{JointLimits, smart_six_on_track};

    const DT: f64 = 0.002;

    #[test]
    fn a_fast_joint_1_turn_is_slowed_to_the_cap_at_the_hand_and_a_slow_one_is_untouched() {
        let chain = smart_six_on_track();
        let l = JointLimits::smart_six_on_track();
        let mut q = crate::robot::home();
        q[2] = 0.3;
        q[3] = -0.6;
        let mut step = SVector::<f64, 7>::zeros();
        step[1] = l.velocity_max[1] * DT;
        let (capped, qdot) = cap_speed(&chain, &q, &(q + step), &(step / DT), 0.25, 0.15, DT);
        // The second implementation: finite differences of the tool pose and the elbow.
        let (fa, ta) = chain.frames(&q);
        let (fb, tb) = chain.frames(&capped);
        let palm = (tb.translation.vector - ta.translation.vector).norm() / DT;
        let spin = (tb.rotation * ta.rotation.inverse()).angle() / DT;
        let elbow = (fb[ELBOW_FRAME].translation.vector - fa[ELBOW_FRAME].translation.vector).norm() / DT;
        let fastest = (palm + 0.15 * spin).max(elbow);
        assert!(fastest <= 0.25 * (1.0 + 1e-6) && fastest > 0.24, "{fastest} m/s");
        // Along the same path: only joint 1 moves, its feed-forward scaled alike.
        assert!((capped - q).iter().enumerate().all(|(i, d)| i == 1 || *d == 0.0));
        assert!((qdot[1] - (capped[1] - q[1]) / DT).abs() < 1e-9);
        // A crawl passes untouched.
        let slow = step * 0.01;
        assert_eq!(cap_speed(&chain, &q, &(q + slow), &(slow / DT), 0.25, 0.15, DT).0, q + slow);
    }
}
