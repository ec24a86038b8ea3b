//! The safe stop under a jerk limit: the deceleration ramps up, holds and ramps back to
//! zero at rest, so that every command of the stop passes the gate's jerk check. Each
//! joint brakes on its own profile (the direction is not kept, as [`super::safe_stop`]
//! keeps it: from an arbitrary acceleration, keeping it would need the jerk to turn the
//! acceleration first).
//!
//! Per joint, in increments of velocity per tick δ = a·dt: the jerk bounds the change of δ
//! by h = j·dt², the acceleration bounds δ by A = a·dt. Each tick takes the strongest
//! braking δ from which the ramp back to zero (δ + h, δ + 2h, …) still ends at or before
//! rest; that condition holds again next tick, so the stop ends at rest with δ = 0.

use nalgebra::SVector;

use crate::robot::JointLimits;

/// Bisection steps for the strongest braking increment: 2⁻⁶⁴ of the jerk step.
const BISECTION_STEPS: u32 = 64;

/// Speed lost while a braking increment of size `y` (> 0) ramps back to zero in steps of
/// `h`: (y − h) + (y − 2h) + … over the positive terms.
fn ramp_loss(y: f64, h: f64) -> f64 {
    if y <= h {
        return 0.0;
    }
    let n = libm::ceil(y / h) - 1.0;
    n * y - h * n * (n + 1.0) / 2.0
}

/// One joint's next velocity and increment, from velocity `v` and last increment `d`.
fn brake(v: f64, d: f64, h: f64, a: f64) -> (f64, f64) {
    if v == 0.0 && libm::fabs(d) <= h {
        return (0.0, 0.0);
    }
    // Mirrored so that the joint moves (or, at v = 0, accelerates) in the + direction.
    let s = if v != 0.0 { libm::copysign(1.0, v) } else { libm::copysign(1.0, d) };
    let (u, d) = (s * v, s * d);
    let (lo, hi) = ((d - h).max(-a), (d + h).min(a));
    // Rest in one step, when the ramp allows it.
    if u <= h && lo <= -u && -u <= hi {
        return (0.0, -s * u);
    }
    // f(x) = u + x − loss(−x) rises with x: the smallest x in [lo, hi] with f(x) ≥ 0.
    let stops_in_time = |x: f64| u + x >= ramp_loss(-x, h);
    let x = if stops_in_time(lo) {
        lo
    } else if !stops_in_time(hi) {
        // Past rest whatever it does (braking too late, or a stop asked mid-reversal):
        // ramp down as fast as the jerk allows; the joint reverses and stops next.
        hi
    } else {
        let (mut bad, mut good) = (lo, hi);
        for _ in 0..BISECTION_STEPS {
            let mid = 0.5 * (bad + good);
            if stops_in_time(mid) { good = mid } else { bad = mid }
        }
        good
    };
    (s * (u + x), s * x)
}

/// The next command of the ramped stop: from the last one sent (`q`, velocity `v` and
/// acceleration `acc`, by backward differences), each joint braked within its acceleration
/// and `jerk_max` to rest.
pub fn ramped_stop<const N: usize>(
    limits: &JointLimits<N>,
    jerk_max: &[f64; N],
    q: &SVector<f64, N>,
    v: &SVector<f64, N>,
    acc: &SVector<f64, N>,
    dt_s: f64,
) -> (SVector<f64, N>, SVector<f64, N>) {
    let finite = |x: f64| if x.is_finite() { x } else { 0.0 };
    let mut q_next = *q;
    let mut v_next = SVector::<f64, N>::zeros();
    for i in 0..N {
        let h = jerk_max[i] * dt_s * dt_s;
        let (vi, _) = brake(finite(v[i]), finite(acc[i]) * dt_s, h, limits.acceleration_max[i] * dt_s);
        v_next[i] = vi;
        if q[i].is_finite() {
            q_next[i] = q[i] + vi * dt_s;
        }
    }
    (q_next, v_next)
}

#[cfg(test)]
mod tests {
    use super::*;

    const DT: f64 = 0.002;

    /// The time-optimal jerk-limited stop from speed v at zero acceleration (an
    /// independent, continuous-time expectation): T = v/A + A/J when the deceleration
    /// reaches A, else 2·√(v/J).
    fn analytic_stop_s(v: f64, a: f64, j: f64) -> f64 {
        if v >= a * a / j { v / a + a / j } else { 2.0 * libm::sqrt(v / j) }
    }

    /// Backward differences of a joint's stop: every step within the acceleration and jerk
    /// limits, at rest at the end; the ticks it took.
    fn stop_ticks(v0: f64, a0: f64, a: f64, j: f64) -> u32 {
        let (h, big_a) = (j * DT * DT, a * DT);
        let (mut v, mut d) = (v0, a0 * DT);
        let mut ticks = 0;
        while !(v == 0.0 && d == 0.0) {
            let (v1, d1) = brake(v, d, h, big_a);
            assert!((v1 - v - d1).abs() < 1e-12, "the increment is the velocity's change");
            assert!(d1.abs() <= big_a * (1.0 + 1e-9), "acceleration {} > {a}", d1 / DT);
            assert!((d1 - d).abs() <= h * (1.0 + 1e-9), "jerk {} > {j} at v {v}", (d1 - d) / DT / DT);
            (v, d) = (v1, d1);
            ticks += 1;
            assert!(ticks < 100_000, "no rest from v0 {v0}, a0 {a0}");
        }
        ticks
    }

    #[test]
    fn from_speed_at_zero_acceleration_the_stop_takes_the_time_optimal_time() {
        for (v0, a, j) in [(2.0, 12.0, 200.0), (0.05, 12.0, 200.0), (9.6, 40.0, 1000.0), (1.0, 3.0, 20.0)] {
            let ticks = stop_ticks(v0, 0.0, a, j);
            let t = analytic_stop_s(v0, a, j);
            // The discrete profile is within two ticks of the continuous optimum, and never faster.
            let (lo, hi) = (t - DT, t + 2.0 * DT);
            assert!((lo..=hi).contains(&(f64::from(ticks) * DT)), "{v0} m/s: {ticks} ticks, optimum {t} s");
            assert_eq!(stop_ticks(-v0, 0.0, a, j), ticks, "symmetric");
        }
    }

    #[test]
    fn from_any_state_within_the_limits_the_stop_stays_within_them_to_rest() {
        let (a, j) = (12.0, 300.0);
        let mut seed = 0x2545_f491_4f6c_dd1d_u64;
        let mut next = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        for _ in 0..2000 {
            // Accelerating away, braking hard near rest (it reverses), at rest, at full speed.
            stop_ticks(2.44 * next(), a * next(), a, j);
        }
        assert_eq!(stop_ticks(0.0, 0.0, a, j), 0);
    }

    #[test]
    fn non_finite_states_give_finite_commands() {
        let limits = JointLimits::smart_six_on_track();
        let nan = SVector::<f64, 7>::from_element(f64::NAN);
        let (q, v) = ramped_stop(&limits, &[100.0; 7], &SVector::zeros(), &nan, &nan, DT);
        assert!(q.iter().chain(v.iter()).all(|x| x.is_finite()));
    }
}
