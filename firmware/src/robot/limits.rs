//! Joint limits and the saturation that keeps every command inside them: velocity and
//! acceleration limits scale the whole joint-velocity vector (its direction is kept), and
//! each joint may only move toward a position limit as fast as it can still stop before
//! it, commands in flight included: (|q̇ᵢ| + a_max,i T)² ≤ 2 a_max,i dᵢ.

use nalgebra::SVector;

/// Position, velocity and acceleration limits of `N` joints.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointLimits<const N: usize> {
    /// Lower position limits (rad, or m for a prismatic joint).
    pub position_min: [f64; N],
    /// Upper position limits.
    pub position_max: [f64; N],
    /// Speed limits, per second.
    pub velocity_max: [f64; N],
    /// Acceleration limits, per second².
    pub acceleration_max: [f64; N],
    /// How long the arm takes to answer a command (transport delay, velocity-loop lag and
    /// the age of the joint state), s: the braking bound reserves the distance covered
    /// meanwhile, or the real arm overshoots the limit the command respects.
    pub response_s: f64,
}

impl JointLimits<7> {
    /// The track and the Smart-Six (docs/design.md §5): data-sheet velocities, assumed
    /// accelerations.
    // ±6.28 rad is the data sheet's joint-6 range, not 2π.
    #[allow(clippy::approx_constant)]
    pub fn smart_six_on_track() -> Self {
        let deg = core::f64::consts::PI / 180.0;
        Self {
            position_min: [-1.0, -2.967, -1.4835, -2.967, -3.6651, -2.2689, -6.28],
            position_max: [1.0, 2.967, 2.7052, 0.0, 3.6651, 2.2689, 6.28],
            velocity_max: [1.0, 140.0 * deg, 160.0 * deg, 170.0 * deg, 450.0 * deg, 375.0 * deg, 550.0 * deg],
            acceleration_max: [3.0, 12.0, 12.0, 15.0, 30.0, 30.0, 40.0],
            // docs/design.md §6: commands act after 6 ± 1 ms, 15 ms loop lag, state 3 ms old.
            response_s: 0.025,
        }
    }
}

impl<const N: usize> JointLimits<N> {
    /// The fastest joint `i` at `q_i` may move in the direction of `v` and still stop at
    /// its limit: the commands in flight over the response time T may still be braking
    /// from up to a T faster, so (v + a T)² ≤ 2 a d, d the distance to that limit less
    /// `travel` (what the next tick covers).
    fn stopping_speed(&self, i: usize, q_i: f64, v: f64, travel: f64) -> f64 {
        let room = if v > 0.0 { self.position_max[i] - q_i } else { q_i - self.position_min[i] };
        let a = self.acceleration_max[i];
        (libm::sqrt(2.0 * a * (room - travel).max(0.0)) - a * self.response_s).max(0.0)
    }

    /// The velocities each joint may take in the next `dt_s` from position `q` after the
    /// command `previous`, as boxes [lo, hi]: its speed limit, one acceleration step from
    /// `previous`, and the braking bound toward either position limit. A box may be empty
    /// (lo > hi) where `previous` already breaks one of them: [`Self::saturate`] brakes.
    pub fn velocity_box(
        &self,
        q: &SVector<f64, N>,
        previous: &SVector<f64, N>,
        dt_s: f64,
    ) -> (SVector<f64, N>, SVector<f64, N>) {
        let mut lo = SVector::zeros();
        let mut hi = SVector::zeros();
        for i in 0..N {
            let (v, step, travel) =
                (self.velocity_max[i], self.acceleration_max[i] * dt_s, libm::fabs(previous[i]) * dt_s);
            hi[i] = v.min(previous[i] + step).min(self.stopping_speed(i, q[i], 1.0, travel));
            lo[i] = (-v).max(previous[i] - step).max(-self.stopping_speed(i, q[i], -1.0, travel));
        }
        (lo, hi)
    }

    /// Whether `q` is inside the position limits.
    pub fn contains(&self, q: &SVector<f64, N>) -> bool {
        (0..N).all(|i| (self.position_min[i]..=self.position_max[i]).contains(&q[i]))
    }

    /// The command closest in direction to `desired` that the arm can execute in the next
    /// `dt_s` from position `q` and previous command `previous`:
    /// 1. scale `desired` so that every joint respects its speed limit and its braking
    ///    bound toward the position limit it moves to;
    /// 2. scale the change from `previous` so that no joint exceeds its acceleration;
    /// 3. let any joint that could then no longer stop before its limit brake alone.
    ///
    /// Non-finite input gives `previous` decelerated toward zero within the limits (a safe
    /// command, never NaN).
    pub fn saturate(
        &self,
        q: &SVector<f64, N>,
        previous: &SVector<f64, N>,
        desired: &SVector<f64, N>,
        dt_s: f64,
    ) -> SVector<f64, N> {
        let finite = |v: &SVector<f64, N>| v.iter().all(|x| x.is_finite());
        let desired = if finite(desired) && finite(q) { *desired } else { SVector::zeros() };
        let previous = if finite(previous) { *previous } else { SVector::zeros() };
        let mut scale: f64 = 1.0;
        for i in 0..N {
            let v = desired[i];
            if v == 0.0 {
                continue;
            }
            let bound =
                self.velocity_max[i].min(self.stopping_speed(i, q[i], v, libm::fabs(previous[i]) * dt_s));
            scale = scale.min(bound / libm::fabs(v));
        }
        let target = desired * scale;
        let change = target - previous;
        let mut step: f64 = 1.0;
        for i in 0..N {
            if change[i] != 0.0 {
                step = step.min(self.acceleration_max[i] * dt_s / libm::fabs(change[i]));
            }
        }
        let mut next = previous + change * step;
        // 3. Safety over direction: a joint still faster than it can stop before its limit
        //    (the shared scale may have held its braking back) brakes on its own.
        for i in 0..N {
            let v = next[i];
            let bound = self.stopping_speed(i, q[i], v, libm::fabs(v) * dt_s);
            if libm::fabs(v) > bound {
                let slowest = (libm::fabs(previous[i]) - self.acceleration_max[i] * dt_s).max(0.0);
                next[i] = libm::copysign(bound.max(slowest), v);
            }
        }
        next
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lcg(state: &mut u64) -> f64 {
        *state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (*state >> 11) as f64 / (1u64 << 53) as f64
    }

    #[test]
    fn no_command_ever_exceeds_a_limit() {
        // Random wild targets for 20 000 ticks of 2 ms, integrated: every command within
        // the speed and acceleration limits, every position within its limits.
        let limits = JointLimits::smart_six_on_track();
        let dt = 0.002;
        let mut state = 17;
        let mut q = SVector::<f64, 7>::from_column_slice(&crate::robot::HOME);
        let mut qdot = SVector::<f64, 7>::zeros();
        let mut desired = SVector::<f64, 7>::zeros();
        for tick in 0..20_000 {
            if tick % 50 == 0 {
                desired = SVector::from_fn(|i, _| (lcg(&mut state) - 0.5) * 6.0 * limits.velocity_max[i]);
                if tick % 500 == 0 {
                    desired[3] = f64::NAN; // a broken upstream value now and then
                }
            }
            let next = limits.saturate(&q, &qdot, &desired, dt);
            for i in 0..7 {
                assert!(
                    next[i].abs() <= limits.velocity_max[i] * (1.0 + 1e-12),
                    "tick {tick} joint {i} speed"
                );
                assert!(
                    (next[i] - qdot[i]).abs() <= limits.acceleration_max[i] * dt * (1.0 + 1e-9),
                    "tick {tick} joint {i} accel"
                );
            }
            qdot = next;
            q += qdot * dt;
            assert!(limits.contains(&q), "tick {tick}: {q:?}");
        }
    }

    #[test]
    fn the_response_time_keeps_a_late_arm_inside_its_limits() {
        // An arm that executes each command 12 ticks (24 ms) late, driven at full speed at
        // its joint-5 limit from its own (late) position: with the response time reserved
        // it stops inside; without, it overshoots.
        let run = |response_s: f64| {
            let limits = JointLimits { response_s, ..JointLimits::smart_six_on_track() };
            let dt = 0.002;
            let mut q = SVector::<f64, 7>::from_column_slice(&crate::robot::HOME);
            let mut queue = [SVector::<f64, 7>::zeros(); 12];
            let mut command = SVector::<f64, 7>::zeros();
            let mut desired = SVector::<f64, 7>::zeros();
            desired[5] = -limits.velocity_max[5];
            let mut lowest = q[5];
            for tick in 0..1000 {
                command = limits.saturate(&q, &command, &desired, dt);
                let acting = queue[tick % 12];
                queue[tick % 12] = command;
                q += acting * dt;
                lowest = lowest.min(q[5]);
            }
            lowest - limits.position_min[5]
        };
        // Inside to within the continuous bound's error on 2 ms ticks (0.002°), and close.
        let margin = run(0.024);
        assert!((-4e-5..1e-2).contains(&margin), "{margin}");
        assert!(run(0.0) < -0.02, "{}", run(0.0));
    }

    #[test]
    fn the_velocity_box_holds_every_command_the_saturation_gives() {
        // Two statements of the same limits: whatever saturate() returns lies in the box
        // (where the box is not empty).
        let limits = JointLimits::smart_six_on_track();
        let mut state = 5;
        for _ in 0..2000 {
            let q = SVector::<f64, 7>::from_fn(|i, _| {
                limits.position_min[i] + lcg(&mut state) * (limits.position_max[i] - limits.position_min[i])
            });
            let previous =
                SVector::<f64, 7>::from_fn(|i, _| (lcg(&mut state) - 0.5) * limits.velocity_max[i]);
            let desired =
                SVector::<f64, 7>::from_fn(|i, _| (lcg(&mut state) - 0.5) * 4.0 * limits.velocity_max[i]);
            let (lo, hi) = limits.velocity_box(&q, &previous, 0.002);
            if (0..7).any(|i| lo[i] > hi[i]) {
                continue;
            }
            let out = limits.saturate(&q, &previous, &desired, 0.002);
            for i in 0..7 {
                // saturate()'s last braking check measures the tick's travel with the new
                // speed, the box with the previous one (≤ a dt² apart, amplified by the
                // bound's slope a / (v + a T) near a limit): 1e-3 rad/s covers it; a box
                // without the acceleration step or the braking bound is off by ≥ 1e-2.
                let slack = 1e-3;
                assert!(
                    lo[i] - slack <= out[i] && out[i] <= hi[i] + slack,
                    "joint {i}: {} not in [{}, {}]",
                    out[i],
                    lo[i],
                    hi[i]
                );
            }
        }
    }

    #[test]
    fn within_limits_the_direction_is_kept() {
        let limits = JointLimits::smart_six_on_track();
        let q = SVector::<f64, 7>::from_column_slice(&crate::robot::HOME);
        let previous = SVector::<f64, 7>::from_column_slice(&[0.1, 0.2, -0.1, 0.3, 0.0, 0.1, -0.2]);
        // Twice the speed limit of joint 1: the whole vector is halved.
        let mut desired = previous;
        desired[1] = 2.0 * limits.velocity_max[1];
        // From rest, with time for the acceleration: only the speed limit binds.
        let out = limits.saturate(&q, &SVector::zeros(), &desired, 1.0);
        let ratio = out[1] / desired[1];
        assert!((ratio - 0.5).abs() < 1e-12);
        assert!((out - desired * ratio).norm() < 1e-12, "direction kept");
    }
}
