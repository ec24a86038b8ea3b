//! A paper-like throw (Sec. V): released about 4.5 m in front of the robot at head
//! height, caught about 1.1 s later near the hand's home position.

use nalgebra::Vector3;
use rand::Rng;

use super::ball::{Ball, BallState, Flight};
use super::noise::uniform;

/// The world's gravity (y up), m/s².
pub const GRAVITY_M_S2: Vector3<f64> = Vector3::new(0.0, -9.81, 0.0);

/// Nominal drag coefficient; each throw draws c_w within ±15 % of it (DESIGN.md §6).
pub const NOMINAL_DRAG_COEFFICIENT: f64 = 0.45;

/// Bound on the aiming iterations (each shrinks the miss about tenfold).
const AIM_ITERATIONS: u32 = 30;

/// Aiming stops once the ball passes this close to the target, m.
const AIM_TOLERANCE_M: f64 = 1e-9;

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
}

impl Throw {
    /// A throw drawn from `rng`: release (±0.2, 1.7 ± 0.1, 4.5 ± 0.1) m, target
    /// (±0.1, 1.0 ± 0.1, 0.8 ± 0.05) m, flight 1.1 ± 0.05 s, c_w 0.45 ± 15 %.
    pub fn random(rng: &mut impl Rng) -> Self {
        let release_p = Vector3::new(uniform(rng, -0.2, 0.2), uniform(rng, 1.6, 1.8), uniform(rng, 4.4, 4.6));
        let target = Vector3::new(uniform(rng, -0.1, 0.1), uniform(rng, 0.9, 1.1), uniform(rng, 0.75, 0.85));
        let flight_s = uniform(rng, 1.05, 1.15);
        let c_w = NOMINAL_DRAG_COEFFICIENT * uniform(rng, 0.85, 1.15);
        Self::aimed(Ball::paper(c_w), release_p, target, flight_s)
    }

    /// The throw of `ball` from `release_p` that reaches `target` after `flight_s`.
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
        Self { ball, release: BallState { p: release_p, v }, target, flight_s }
    }

    /// The flight of this throw, at release.
    pub fn flight(&self) -> Flight {
        Flight::new(GRAVITY_M_S2, self.ball.drag_factor_per_m(), self.release)
    }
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
        }
    }
}
