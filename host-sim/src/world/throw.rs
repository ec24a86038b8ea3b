//! One throw: the ball, its spin and the air at release (t = 0 of the world), and the
//! thrower's glove around it.
//!
//! [`Throw::random`] is the original paper-like throw (Sec. V, drag only): released about
//! 4.5 m in front of the robot at head height, caught about 1.1 s later near the hand's
//! home position. The full default world, with spin and wind, is drawn by
//! the thrower's distribution (`world::thrower`).

use nalgebra::{Matrix3, Vector3};
use rand::Rng;

use super::ball::{Ball, BallState, Flight, Spin};
use super::noise::uniform;

/// The world's gravity (y up), m/s².
pub const GRAVITY_M_S2: Vector3<f64> = Vector3::new(0.0, -9.81, 0.0);

/// Nominal drag coefficient; each throw draws c_w within ±15 % of it (docs/design.md §6).
pub const NOMINAL_DRAG_COEFFICIENT: f64 = 0.45;

/// Bound on the aiming iterations (each shrinks the miss about tenfold).
const AIM_ITERATIONS: u32 = 30;

/// Aiming stops once the ball passes this close to the target, m.
const AIM_TOLERANCE_M: f64 = 1e-9;

/// Bound on the flights [`Throw::aimed_with`] integrates.
const AIM_MAX_FLIGHTS: u32 = 80;

/// Velocity step of the finite-difference Jacobian in [`Throw::aimed_with`], m/s: its
/// truncation (∝ δ) and rounding (∝ 1/δ) errors are both ~1e-8 relative, which only slows
/// Newton's convergence from quadratic to a tiny linear rate.
const AIM_JACOBIAN_STEP_M_S: f64 = 1e-6;

/// The thrower's underhand swing, in which the glove carries the ball to the release.
///
/// The glove moves on a circle of radius R (the arm) in the vertical plane of the release
/// velocity v, centred above the release point (the shoulder side), so that the circle's
/// tangent at release is v. Its angle φ along the circle runs with a smoothstep speed
/// profile, from rest to Ω = ‖v‖/R over the swing T and back to rest over the follow-through T_f:
///
/// ```text
/// swing,   τ = (t + T)/T:   φ̇ = Ω τ²(3 − 2τ),       φ = −Ω T (½ − τ³ + τ⁴/2)
/// follow,  τ = t/T_f:       φ̇ = Ω (1 − 3τ² + 2τ³),  φ = Ω T_f (τ − τ³ + τ⁴/2)
/// ```
///
/// φ = 0 at release, so position and velocity are continuous there; the glove rests before
/// the swing and after the follow-through, an arc of ΩT/2 behind and ΩT_f/2 ahead.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Windup {
    /// Swing duration T before release, s.
    pub duration_s: f64,
    /// Arc radius R (shoulder to glove), m.
    pub radius_m: f64,
    /// Follow-through T_f: the glove's time to stop after release, s.
    pub follow_through_s: f64,
}

impl Windup {
    /// 0.3 s of swing on a 0.7 m arm, stopping 0.15 s after release.
    pub const DEFAULT: Self = Self { duration_s: 0.3, radius_m: 0.7, follow_through_s: 0.15 };
}

impl Default for Windup {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// One throw: the ball and its state at release (t = 0 of the world).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Throw {
    /// The ball, with this throw's drag coefficient.
    pub ball: Ball,
    /// Position and velocity at release.
    pub release: BallState,
    /// Where the thrower aimed, m (world).
    pub target: Vector3<f64>,
    /// Time from release to the target, s.
    pub flight_s: f64,
    /// The ball's spin from release.
    pub spin: Spin,
    /// Constant wind, m/s (world).
    pub wind_m_s: Vector3<f64>,
    /// The glove's swing to the release.
    pub windup: Windup,
}

/// The glove's circle: centre, the unit vectors a (centre → glove at release) and b
/// (release direction), radius and angular speed at release.
struct Arc {
    centre: Vector3<f64>,
    a: Vector3<f64>,
    b: Vector3<f64>,
    radius_m: f64,
    omega_rad_s: f64,
}

impl Throw {
    /// A throw drawn from `rng`: release (±0.2, 1.7 ± 0.1, 4.5 ± 0.1) m, target
    /// (±0.1, 1.0 ± 0.1, 0.8 ± 0.05) m, flight 1.1 ± 0.05 s, c_w 0.45 ± 15 %; no spin, no wind.
    pub fn random(rng: &mut impl Rng) -> Self {
        let release_p = Vector3::new(uniform(rng, -0.2, 0.2), uniform(rng, 1.6, 1.8), uniform(rng, 4.4, 4.6));
        let target = Vector3::new(uniform(rng, -0.1, 0.1), uniform(rng, 0.9, 1.1), uniform(rng, 0.75, 0.85));
        let flight_s = uniform(rng, 1.05, 1.15);
        let c_w = NOMINAL_DRAG_COEFFICIENT * uniform(rng, 0.85, 1.15);
        Self::aimed(Ball::paper(c_w), release_p, target, flight_s)
    }

    /// The throw of `ball` from `release_p` that reaches `target` after `flight_s`, without
    /// spin, in still air, with the default swing.
    pub fn aimed(ball: Ball, release_p: Vector3<f64>, target: Vector3<f64>, flight_s: f64) -> Self {
        let k = ball.drag_factor_per_m();
        // Start from the drag-free velocity, then shoot: correct v by the miss over the time.
        let mut v = (target - release_p - GRAVITY_M_S2 * (0.5 * flight_s * flight_s)) / flight_s;
        for _ in 0..AIM_ITERATIONS {
            let arrival = Flight::new(GRAVITY_M_S2, k, BallState { p: release_p, v }).advance_to(flight_s);
            let miss = target - arrival.p;
            if miss.norm() <= AIM_TOLERANCE_M {
                break;
            }
            v += miss / flight_s;
        }
        Self {
            ball,
            release: BallState { p: release_p, v },
            target,
            flight_s,
            spin: Spin::default(),
            wind_m_s: Vector3::zeros(),
            windup: Windup::DEFAULT,
        }
    }

    /// The throw of `ball` spinning by `spin` in `wind_m_s` from `release_p` that reaches
    /// `target` after `flight_s` (to 1e-9 m), with the default swing.
    ///
    /// Aims by Newton's method on the full flight model, v ← v + J⁻¹ (target − p(T; v)), J =
    /// ∂p(T)/∂v by forward differences, reused while each step at least halves the miss and
    /// renewed (with step halving) when not. Unlike [`Throw::aimed`]'s fixed-point shooting,
    /// this converges however strongly drag, lift and wind bend the path; should it still
    /// stall, the best velocity found is kept.
    pub fn aimed_with(
        ball: Ball,
        spin: Spin,
        wind_m_s: Vector3<f64>,
        release_p: Vector3<f64>,
        target: Vector3<f64>,
        flight_s: f64,
    ) -> Self {
        let k = ball.drag_factor_per_m();
        let mut v = (target - release_p - GRAVITY_M_S2 * (0.5 * flight_s * flight_s)) / flight_s;
        let windup = Windup::DEFAULT;
        if !(flight_s.is_finite() && flight_s > 0.0) {
            // No flight to aim (and an endless one not to integrate).
            return Self {
                ball,
                release: BallState { p: release_p, v },
                target,
                flight_s,
                spin,
                wind_m_s,
                windup,
            };
        }
        let flights = core::cell::Cell::new(0_u32);
        let arrive = |v: Vector3<f64>| {
            flights.set(flights.get() + 1);
            Flight::new(GRAVITY_M_S2, k, BallState { p: release_p, v })
                .with_wind(wind_m_s)
                .with_spin(&ball, spin)
                .advance_to(flight_s)
                .p
        };
        let mut miss = target - arrive(v);
        let mut inverse: Option<Matrix3<f64>> = None;
        while miss.norm() > AIM_TOLERANCE_M && flights.get() < AIM_MAX_FLIGHTS {
            let fresh = inverse.is_none();
            let j_inv = match inverse {
                Some(j_inv) => j_inv,
                None => {
                    let arrival = target - miss;
                    let mut j = Matrix3::zeros();
                    for axis in 0..3 {
                        let mut dv = Vector3::zeros();
                        dv[axis] = AIM_JACOBIAN_STEP_M_S;
                        j.set_column(axis, &((arrive(v + dv) - arrival) / AIM_JACOBIAN_STEP_M_S));
                    }
                    // Singular only in a degenerate world: fall back to the fixed-point step.
                    j.try_inverse().unwrap_or(Matrix3::identity() / flight_s)
                }
            };
            let step = j_inv * miss;
            let mut accepted = None;
            let mut scale = 1.0;
            for _ in 0..if fresh { 8 } else { 1 } {
                let candidate = v + step * scale;
                let candidate_miss = target - arrive(candidate);
                if candidate_miss.norm() < miss.norm() {
                    accepted = Some((candidate, candidate_miss));
                    break;
                }
                scale *= 0.5;
            }
            match accepted {
                Some((candidate, candidate_miss)) => {
                    let fast = candidate_miss.norm() <= 0.5 * miss.norm();
                    (v, miss) = (candidate, candidate_miss);
                    inverse = if fast { Some(j_inv) } else { None };
                }
                // A stale Jacobian is renewed; a fresh one that cannot improve means stalled.
                None if fresh => break,
                None => inverse = None,
            }
        }
        Self { ball, release: BallState { p: release_p, v }, target, flight_s, spin, wind_m_s, windup }
    }

    /// The flight of this throw, at release.
    pub fn flight(&self) -> Flight {
        Flight::new(GRAVITY_M_S2, self.ball.drag_factor_per_m(), self.release)
            .with_wind(self.wind_m_s)
            .with_spin(&self.ball, self.spin)
    }

    /// The ball at `t_s` (from release): held in the glove before release, flying after.
    /// Each call integrates from release; walk a [`Flight`] for many times in order.
    pub fn ball_state(&self, t_s: f64) -> BallState {
        if t_s < 0.0 {
            BallState { p: self.glove_position(t_s), v: self.glove_velocity(t_s) }
        } else {
            self.flight().advance_to(t_s)
        }
    }

    /// The glove's centre at `t_s`, m (world): the ball's centre until release (t = 0),
    /// then slowing to rest along the swing's circle ([`Windup`]). Valid for any time.
    pub fn glove_position(&self, t_s: f64) -> Vector3<f64> {
        let Some(arc) = self.arc() else { return self.release.p };
        let (phi, _) = self.glove_angle(&arc, t_s);
        arc.centre + (arc.a * libm::cos(phi) + arc.b * libm::sin(phi)) * arc.radius_m
    }

    /// The glove's velocity at `t_s`, m/s (world).
    pub fn glove_velocity(&self, t_s: f64) -> Vector3<f64> {
        let Some(arc) = self.arc() else { return Vector3::zeros() };
        let (phi, rate) = self.glove_angle(&arc, t_s);
        (arc.b * libm::cos(phi) - arc.a * libm::sin(phi)) * (arc.radius_m * rate)
    }

    /// The swing's circle, or none when there is no swing (no release speed or no arm).
    fn arc(&self) -> Option<Arc> {
        let v = self.release.v;
        let speed = v.norm();
        let radius_m = self.windup.radius_m;
        let valid = speed > 0.0 && speed.is_finite() && radius_m > 0.0 && radius_m.is_finite();
        if !valid {
            return None;
        }
        let b = v / speed;
        // The centre's side: up, square to v; toward the thrower's back for a vertical throw.
        let square = |e: Vector3<f64>| e - b * e.dot(&b);
        let mut n = square(Vector3::y());
        if n.norm() < 1e-6 {
            n = square(Vector3::z());
        }
        let n = n.normalize();
        Some(Arc { centre: self.release.p + n * radius_m, a: -n, b, radius_m, omega_rad_s: speed / radius_m })
    }

    /// The glove's angle φ along the arc and its rate φ̇ at `t_s` ([`Windup`]).
    fn glove_angle(&self, arc: &Arc, t_s: f64) -> (f64, f64) {
        let omega = arc.omega_rad_s;
        // A swing or follow-through of no (or no valid) duration leaves the glove at the release.
        let valid = |period: f64| period > 0.0 && period.is_finite();
        if t_s < 0.0 {
            let period = self.windup.duration_s;
            if !valid(period) {
                return (0.0, 0.0);
            }
            let tau = ((t_s + period) / period).max(0.0);
            let tau2 = tau * tau;
            (-omega * period * (0.5 - tau2 * tau + 0.5 * tau2 * tau2), omega * tau2 * (3.0 - 2.0 * tau))
        } else {
            let period = self.windup.follow_through_s;
            if !valid(period) {
                return (0.0, 0.0);
            }
            let tau = (t_s / period).min(1.0);
            let tau2 = tau * tau;
            (
                omega * period * (tau - tau2 * tau + 0.5 * tau2 * tau2),
                omega * (1.0 - 3.0 * tau2 + 2.0 * tau2 * tau),
            )
        }
    }
}

/// A scripted throw: the world's throw and, if given, its own seed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Scripted {
    /// The throw.
    pub throw: Throw,
    /// Its world's seed.
    pub seed: Option<u64>,
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn random_throws_hit_their_target_on_time() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for _ in 0..20 {
            let throw = Throw::random(&mut rng);
            let arrival = throw.flight().advance_to(throw.flight_s);
            assert!((arrival.p - throw.target).norm() < 1e-8);
            let c_w = throw.ball.drag_coefficient;
            assert!((0.3825..=0.5175).contains(&c_w), "{c_w}");
            // Paper-like: thrown toward the robot and upward, a few m/s.
            let v = throw.release.v;
            assert!(v.z < -3.0 && v.y > 0.0 && v.norm() < 8.0, "{v}");
            assert!(throw.spin.is_zero() && throw.wind_m_s == Vector3::zeros());
        }
    }

    fn spinning_throw_in_wind() -> Throw {
        let spin = Spin { rad_s: Vector3::new(18.0, 4.0, -2.0), decay_per_s: 0.2 };
        let wind = Vector3::new(-0.7, 0.0, 0.7);
        Throw::aimed_with(
            Ball::paper(0.5),
            spin,
            wind,
            Vector3::new(0.3, 1.8, 4.7),
            Vector3::new(-0.2, 1.1, 0.9),
            1.25,
        )
    }

    #[test]
    fn aiming_accounts_for_spin_and_wind() {
        let throw = spinning_throw_in_wind();
        let arrival = throw.flight().advance_to(throw.flight_s);
        assert!((arrival.p - throw.target).norm() < 1e-9, "{}", (arrival.p - throw.target).norm());
        // Without them, the same release misses by centimetres: they are really in the aim.
        let k = throw.ball.drag_factor_per_m();
        let drag_only = Flight::new(GRAVITY_M_S2, k, throw.release).advance_to(throw.flight_s);
        assert!((drag_only.p - throw.target).norm() > 0.05, "{}", (drag_only.p - throw.target).norm());
        // In still air without spin it agrees with the fixed-point aim.
        let (ball, from, to) = (Ball::paper(0.45), Vector3::new(0.1, 1.7, 4.5), Vector3::new(0.0, 1.0, 0.8));
        let newton = Throw::aimed_with(ball, Spin::default(), Vector3::zeros(), from, to, 1.1);
        let fixed_point = Throw::aimed(ball, from, to, 1.1);
        assert!((newton.release.v - fixed_point.release.v).norm() < 1e-8);
    }

    #[test]
    fn the_glove_carries_the_ball_continuously_into_the_flight() {
        let throw = spinning_throw_in_wind();
        let v = throw.release.v;
        // Held: the ball is the glove.
        let held = throw.ball_state(-0.1);
        assert_eq!(held.p, throw.glove_position(-0.1));
        assert_eq!(held.v, throw.glove_velocity(-0.1));
        // Continuous at release in position and velocity: the gap over ±ε is the flight's
        // own ‖v‖·2ε plus O(ε²).
        for eps in [1e-4, 1e-6] {
            let (before, after) = (throw.ball_state(-eps), throw.ball_state(eps));
            assert!((after.p - before.p - v * (2.0 * eps)).norm() < 100.0 * eps * eps, "ε {eps}");
            assert!((after.v - before.v).norm() < 200.0 * eps, "ε {eps}: {}", (after.v - before.v).norm());
        }
        assert!((throw.glove_position(0.0) - throw.release.p).norm() < 1e-15);
        assert!((throw.glove_velocity(0.0) - v).norm() < 1e-13);
        assert_eq!(throw.ball_state(0.0), throw.release);
        assert_eq!(throw.ball_state(0.7), throw.flight().advance_to(0.7));
    }

    #[test]
    fn the_glove_swings_from_rest_and_comes_to_rest() {
        let throw = spinning_throw_in_wind();
        let Windup { duration_s, radius_m, follow_through_s } = throw.windup;
        let speed = throw.release.v.norm();
        // Its velocity is the derivative of its position (central differences, h = 1 µs).
        for t in [-0.35, -0.29, -0.2, -0.05, 0.03, 0.1, 0.149, 0.3] {
            let h = 1e-6;
            let numeric = (throw.glove_position(t + h) - throw.glove_position(t - h)) / (2.0 * h);
            assert!((numeric - throw.glove_velocity(t)).norm() < 1e-6, "t {t}");
        }
        // At rest, and in place, before the swing and after the follow-through.
        let start = throw.glove_position(-duration_s);
        let stop = throw.glove_position(follow_through_s);
        for t in [-5.0, -1.0, -duration_s] {
            assert_eq!(throw.glove_position(t), start);
            assert!(throw.glove_velocity(t).norm() < 1e-12);
        }
        for t in [follow_through_s, 1.0, 9.0] {
            assert_eq!(throw.glove_position(t), stop);
            assert!(throw.glove_velocity(t).norm() < 1e-12);
        }
        // The swing's path is ‖v‖ T/2 long (mean of the smoothstep speed profile), on a
        // circle of the arm's radius: its chord is 2R sin(θ/2) for the arc angle θ = ‖v‖T/(2R).
        let n = 30_000;
        let mut length = 0.0;
        let mut last = start;
        for i in 1..=n {
            let p = throw.glove_position(-duration_s + duration_s * i as f64 / n as f64);
            length += (p - last).norm();
            last = p;
        }
        assert!((length - 0.5 * speed * duration_s).abs() < 1e-6, "{length}");
        let theta = 0.5 * speed * duration_s / radius_m;
        let chord = 2.0 * radius_m * libm::sin(0.5 * theta);
        assert!(((throw.release.p - start).norm() - chord).abs() < 1e-9);
        // Underhand: the swing starts behind (toward the thrower's back, +z) and below the release.
        assert!(start.z > throw.release.p.z + 0.3 && start.y < throw.release.p.y, "{start}");
    }

    #[test]
    fn a_throw_without_swing_or_speed_keeps_the_glove_at_the_release() {
        let mut throw = spinning_throw_in_wind();
        throw.windup = Windup { duration_s: 0.0, radius_m: 0.7, follow_through_s: f64::NAN };
        for t in [-0.1, 0.1] {
            assert!((throw.glove_position(t) - throw.release.p).norm() < 1e-15);
            assert_eq!(throw.glove_velocity(t), Vector3::zeros());
        }
        throw.release.v = Vector3::zeros();
        throw.windup = Windup::DEFAULT;
        assert_eq!(throw.glove_position(-0.1), throw.release.p);
        assert_eq!(throw.glove_velocity(-0.1), Vector3::zeros());
    }
}
