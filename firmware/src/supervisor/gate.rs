//! The command gate: the last check before a command leaves for the arm, after every
//! other part of the tick (libfranka's limit checks, docs/design.md §7). It differentiates
//! the commanded positions backward at the tick period and holds them to the joint limits
//! (the track's included), and to a jerk limit where the config states one, whatever
//! computed them: the servo laws, the plan or the safe stop. A velocity or acceleration past its limit by at most [`TOLERANCE`] is clamped
//! onto it and counted; beyond that, or not finite, or a position past its limit by more
//! than [`POSITION_TOLERANCE`], the command is refused and the catcher stops safely, the
//! cause named by a [`Violation`]. Positions are not clamped further: moving a target
//! onto its limit changes its velocity by a tick's travel, which the acceleration limit
//! may not allow (the plan's braking bound keeps targets inside).

use nalgebra::SVector;
use serde::{Deserialize, Serialize};

use crate::robot::JointLimits;

/// How far past a velocity or acceleration limit a command is clamped rather than
/// refused, as a fraction of the limit: rounding and the last step of a plan stay within
/// it; anything larger is a defect upstream, not noise.
pub const TOLERANCE: f64 = 0.05;

/// How far past a position limit a command is clamped, m or rad (moving it 1 µrad changes
/// the velocity by 5e-4 rad/s at 2 ms).
pub const POSITION_TOLERANCE: f64 = 1e-6;

/// A backward difference within this fraction of a limit of its velocity box is inside:
/// the plan's own velocities, differentiated back, differ from it by rounding alone.
const ROUNDING: f64 = 1e-9;

/// What a refused command broke.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Quantity {
    /// A position target or velocity is NaN or infinite.
    NotFinite,
    /// The position target lies outside the joint's limits.
    Position,
    /// The backward-difference velocity, or the feed-forward, exceeds the speed limit.
    Velocity,
    /// The backward-difference acceleration exceeds the acceleration limit.
    Acceleration,
    /// The backward-difference jerk exceeds the jerk limit. Last, so that logs written
    /// before it still decode (postcard numbers the variants).
    Jerk,
}

/// A refused command: which joint (0 the track) and what it broke.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Violation {
    /// The joint, 0 for the track.
    pub joint: u8,
    /// The limit it broke.
    pub quantity: Quantity,
}

/// The last command that left: its positions and their backward differences.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sent<const N: usize> {
    /// Positions.
    pub q: SVector<f64, N>,
    /// Velocities.
    pub v: SVector<f64, N>,
    /// Accelerations.
    pub a: SVector<f64, N>,
}

/// The gate's state: the jerk limit, what left last, and how many values it clamped.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct CommandGate<const N: usize> {
    jerk_max: Option<[f64; N]>,
    last: Option<Sent<N>>,
    clamped: u32,
}

impl<const N: usize> CommandGate<N> {
    /// A gate that has sent nothing yet, without a jerk limit.
    pub const fn new() -> Self {
        Self::with_jerk_limit(None)
    }

    /// A gate that has sent nothing yet, holding the jerk to `jerk_max` (per s³) if given.
    pub const fn with_jerk_limit(jerk_max: Option<[f64; N]>) -> Self {
        Self { jerk_max, last: None, clamped: 0 }
    }

    /// The last command that left, with its backward differences.
    pub fn last_sent(&self) -> Option<Sent<N>> {
        self.last
    }

    /// Values clamped so far (each joint's velocity, acceleration or position counts once
    /// per tick).
    pub fn clamped(&self) -> u32 {
        self.clamped
    }

    /// Checks the command (`q`, `qdot`) against `limits`, `dt_s` after the last one
    /// (before the first, after the arm's measured state `start`, at rest in acceleration). Returns the command to
    /// send, clamped where within tolerance, or the violation; a refused command leaves
    /// the gate as it was, so the safe stop continues from what was really sent.
    pub fn pass(
        &mut self,
        limits: &JointLimits<N>,
        start: (&SVector<f64, N>, &SVector<f64, N>),
        q: &SVector<f64, N>,
        qdot: &SVector<f64, N>,
        dt_s: f64,
    ) -> Result<(SVector<f64, N>, SVector<f64, N>), Violation> {
        let last = self.last.unwrap_or(Sent { q: *start.0, v: *start.1, a: SVector::zeros() });
        let refuse = |joint: usize, quantity| Err(Violation { joint: joint as u8, quantity });
        let (mut q_out, mut qdot_out) = (*q, *qdot);
        let mut clamped = 0;
        for i in 0..N {
            let finite = [q[i], qdot[i], last.q[i], last.v[i], last.a[i]].iter().all(|x| x.is_finite());
            if !finite {
                return refuse(i, Quantity::NotFinite);
            }
            let (v_max, a_max) = (limits.velocity_max[i], limits.acceleration_max[i]);
            let v = (q[i] - last.q[i]) / dt_s;
            let a = (v - last.v[i]) / dt_s;
            if libm::fabs(v) > v_max * (1.0 + TOLERANCE) || libm::fabs(qdot[i]) > v_max * (1.0 + TOLERANCE) {
                return refuse(i, Quantity::Velocity);
            }
            if libm::fabs(a) > a_max * (1.0 + TOLERANCE) {
                return refuse(i, Quantity::Acceleration);
            }
            if self.jerk_max.is_some_and(|j| libm::fabs((a - last.a[i]) / dt_s) > j[i] * (1.0 + TOLERANCE)) {
                return refuse(i, Quantity::Jerk);
            }
            // Within tolerance: onto the limits.
            let (lo, hi) = self.velocity_box(limits, &last, i, dt_s);
            let slack = ROUNDING * v_max;
            if v < lo - slack || v > hi + slack {
                let v = v.clamp(lo.min(hi), hi.max(lo));
                q_out[i] = last.q[i] + v * dt_s;
                qdot_out[i] = v;
                clamped += 1;
            }
            qdot_out[i] = qdot_out[i].clamp(-v_max, v_max);
            let (p_min, p_max) = (limits.position_min[i], limits.position_max[i]);
            if q_out[i] < p_min - POSITION_TOLERANCE || q_out[i] > p_max + POSITION_TOLERANCE {
                return refuse(i, Quantity::Position);
            }
            if q_out[i] < p_min || q_out[i] > p_max {
                q_out[i] = q_out[i].clamp(p_min, p_max);
                clamped += 1;
            }
        }
        let v = (q_out - last.q) / dt_s;
        self.last = Some(Sent { q: q_out, v, a: (v - last.v) / dt_s });
        self.clamped = self.clamped.saturating_add(clamped);
        Ok((q_out, qdot_out))
    }

    /// libfranka's rate limiter, for laws that know no jerk limit (the servo laws, the
    /// plan): the command moved, joint by joint, into the velocities the next tick may
    /// reach (the velocity box below), so that [`Self::pass`] takes it. Values that are
    /// not finite are left for `pass` to refuse.
    pub fn limit_rate(
        &self,
        limits: &JointLimits<N>,
        start: (&SVector<f64, N>, &SVector<f64, N>),
        q: &SVector<f64, N>,
        qdot: &SVector<f64, N>,
        dt_s: f64,
    ) -> (SVector<f64, N>, SVector<f64, N>) {
        let last = self.last.unwrap_or(Sent { q: *start.0, v: *start.1, a: SVector::zeros() });
        let (mut q_out, mut qdot_out) = (*q, *qdot);
        for i in 0..N {
            let (lo, hi) = self.velocity_box(limits, &last, i, dt_s);
            let v = (q[i] - last.q[i]) / dt_s;
            if v.is_finite() && (v < lo || v > hi) {
                let v = v.clamp(lo.min(hi), hi.max(lo));
                (q_out[i], qdot_out[i]) = (last.q[i] + v * dt_s, v);
            }
        }
        (q_out, qdot_out)
    }

    /// Joint `i`'s velocities one tick after `last`: within the speed limit and one
    /// acceleration step, and one jerk step where the limit is stated and the two boxes
    /// meet (else the speed and acceleration limits win).
    fn velocity_box(&self, limits: &JointLimits<N>, last: &Sent<N>, i: usize, dt_s: f64) -> (f64, f64) {
        let (v_max, a_max) = (limits.velocity_max[i], limits.acceleration_max[i]);
        let lo = (-v_max).max(last.v[i] - a_max * dt_s);
        let hi = v_max.min(last.v[i] + a_max * dt_s);
        let Some(step) = self.jerk_max.map(|j| j[i] * dt_s * dt_s) else { return (lo, hi) };
        let (j_lo, j_hi) = (last.v[i] + last.a[i] * dt_s - step, last.v[i] + last.a[i] * dt_s + step);
        if j_lo.max(lo) <= j_hi.min(hi) { (j_lo.max(lo), j_hi.min(hi)) } else { (lo, hi) }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::supervisor::safe_stop;

    type J = SVector<f64, 7>;
    const DT: f64 = 0.002;

    fn limits() -> JointLimits<7> {
        JointLimits::smart_six_on_track()
    }

    /// A gate that last sent `q` at velocity `v`.
    fn gate_at(q: J, v: J) -> CommandGate<7> {
        let mut gate = CommandGate::new();
        gate.pass(&limits(), (&(q - v * DT), &v), &q, &v, DT).unwrap();
        gate
    }

    /// Mid-range of every joint.
    fn middle() -> J {
        let l = limits();
        J::from_fn(|i, _| 0.5 * (l.position_min[i] + l.position_max[i]))
    }

    #[test]
    fn a_command_within_the_limits_leaves_unchanged() {
        let (q, v) = (middle(), J::from_element(0.5));
        let mut gate = gate_at(q, v);
        let v1 = v + J::from_element(0.002);
        assert_eq!(gate.pass(&limits(), (&q, &v), &(q + v1 * DT), &v1, DT), Ok((q + v1 * DT, v1)));
        assert_eq!(gate.clamped(), 0);
    }

    #[test]
    fn a_velocity_within_the_tolerance_is_clamped_onto_the_limit_and_beyond_it_refused() {
        let l = limits();
        let v_max = l.velocity_max[2];
        let mut v = J::zeros();
        v[2] = v_max;
        let q = middle();
        // 0.7 % over the speed limit, at 10 rad/s² (within the acceleration limit).
        let mut over = v;
        over[2] = v_max + 0.02;
        let mut gate = gate_at(q, v);
        let (q1, qdot1) = gate.pass(&l, (&q, &v), &(q + over * DT), &over, DT).unwrap();
        assert!(((q1[2] - q[2]) / DT - v_max).abs() < 1e-9 && qdot1[2] == v_max, "{q1} {qdot1}");
        assert_eq!(gate.clamped(), 1);
        // 10 % over (at any acceleration): refused, the gate unchanged.
        over[2] = v_max * 1.10;
        let before = gate;
        assert_eq!(
            gate.pass(&l, (&q, &v), &(q1 + over * DT), &over, DT),
            Err(Violation { joint: 2, quantity: Quantity::Velocity })
        );
        assert_eq!(gate, before);
    }

    #[test]
    fn an_acceleration_past_its_tolerance_is_refused_naming_the_joint() {
        let l = limits();
        let (q, v) = (middle(), J::zeros());
        let mut gate = gate_at(q, v);
        // Track: 3 m/s² allowed; a step to 0.1 m/s in one tick is 50 m/s².
        let mut jump = J::zeros();
        jump[0] = 0.1;
        assert_eq!(
            gate.pass(&l, (&q, &v), &(q + jump * DT), &jump, DT),
            Err(Violation { joint: 0, quantity: Quantity::Acceleration })
        );
        // 4 % over the acceleration limit: clamped to one acceleration step.
        jump[0] = l.acceleration_max[0] * DT * 1.04;
        let (q1, _) = gate.pass(&l, (&q, &v), &(q + jump * DT), &jump, DT).unwrap();
        assert!(((q1[0] - q[0]) / DT - l.acceleration_max[0] * DT).abs() < 1e-12);
    }

    #[test]
    fn non_finite_and_out_of_range_targets_are_refused() {
        let l = limits();
        let (q, v) = (middle(), J::zeros());
        let mut nan = q;
        nan[4] = f64::NAN;
        assert_eq!(
            gate_at(q, v).pass(&l, (&q, &v), &nan, &v, DT),
            Err(Violation { joint: 4, quantity: Quantity::NotFinite })
        );
        let mut at_limit = q;
        at_limit[3] = l.position_max[3];
        // 10 µrad past it, at an acceleration within the limit.
        let mut past = at_limit;
        past[3] += 1e-5;
        assert_eq!(
            gate_at(at_limit, v).pass(&l, (&at_limit, &v), &past, &v, DT),
            Err(Violation { joint: 3, quantity: Quantity::Position })
        );
    }

    /// The safe stop, from the fastest state the limits allow, passes its own gate every
    /// tick without a clamp until the arm is at rest.
    #[test]
    fn the_safe_stop_passes_its_own_gate() {
        let l = limits();
        let v0 = J::from_fn(|i, _| if i % 2 == 0 { l.velocity_max[i] } else { -l.velocity_max[i] });
        let mut q = middle();
        let mut v = v0;
        let mut gate = gate_at(q, v);
        let mut ticks = 0;
        while v != J::zeros() && ticks < 10_000 {
            let (q1, v1) = safe_stop(&l, &q, &v, DT);
            (q, v) = gate.pass(&l, (&q, &v), &q1, &v1, DT).expect("the safe stop is refused");
            ticks += 1;
        }
        assert_eq!((v, gate.clamped()), (J::zeros(), 0));
        assert!(ticks > 10, "{ticks}");
    }
    const JERK: [f64; 7] = [20.0, 150.0, 150.0, 200.0, 400.0, 400.0, 600.0];

    #[test]
    fn a_jerk_past_its_tolerance_is_refused_and_within_it_clamped() {
        let l = limits();
        let (q, v) = (middle(), J::zeros());
        let mut gate = CommandGate::with_jerk_limit(Some(JERK));
        gate.pass(&l, (&q, &v), &q, &v, DT).unwrap();
        // Joint 2 from rest to 1 rad/s² in one tick: 500 rad/s³ against 150.
        let mut step = J::zeros();
        step[2] = 1.0 * DT;
        assert_eq!(
            gate.pass(&l, (&q, &v), &(q + step * DT), &step, DT),
            Err(Violation { joint: 2, quantity: Quantity::Jerk })
        );
        // 4 % over: clamped onto one jerk step, j·dt² of velocity.
        step[2] = JERK[2] * DT * DT * 1.04;
        let (q1, _) = gate.pass(&l, (&q, &v), &(q + step * DT), &step, DT).unwrap();
        assert!(((q1[2] - q[2]) / DT - JERK[2] * DT * DT).abs() < 1e-12);
        assert_eq!(gate.clamped(), 1);
        // Without the limit the same step passes untouched.
        let mut free = CommandGate::new();
        free.pass(&l, (&q, &v), &q, &v, DT).unwrap();
        step[2] = 1.0 * DT;
        assert_eq!(free.pass(&l, (&q, &v), &(q + step * DT), &step, DT), Ok((q + step * DT, step)));
    }

    /// Under a jerk limit the ramped stop, from full speed while accelerating away, passes
    /// its own gate every tick, without a clamp, to rest.
    #[test]
    fn the_ramped_stop_passes_a_jerk_limited_gate() {
        let l = limits();
        let v0 =
            J::from_fn(|i, _| if i % 2 == 0 { 0.8 * l.velocity_max[i] } else { -0.8 * l.velocity_max[i] });
        let a0 = J::from_fn(|i, _| 0.5 * l.acceleration_max[i] * v0[i].signum());
        let mut gate = CommandGate::with_jerk_limit(Some(JERK));
        let mut sent = Sent { q: middle(), v: v0, a: a0 };
        // The gate last sent that state.
        gate.last = Some(sent);
        let mut ticks = 0;
        while !(sent.v == J::zeros() && sent.a == J::zeros()) && ticks < 10_000 {
            let (q1, v1) = crate::supervisor::ramped_stop(&l, &JERK, &sent.q, &sent.v, &sent.a, DT);
            gate.pass(&l, (&sent.q, &sent.v), &q1, &v1, DT).expect("the ramped stop is refused");
            sent = gate.last_sent().unwrap();
            ticks += 1;
        }
        assert_eq!(gate.clamped(), 0);
        assert!((100..10_000).contains(&ticks), "{ticks}");
    }
}
