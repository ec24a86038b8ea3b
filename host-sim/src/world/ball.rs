//! The ball's true flight, written apart from the firmware's model (DESIGN.md §6):
//!
//! ```text
//! ṗ = v,   v̇ = g − k ‖v‖ v,   k = c_w π r² ρ / (2 m)
//! ```
//! integrated by classical RK4 in equal steps of at most [`MAX_STEP_S`] that land exactly
//! on every requested time. The world draws c_w per throw; the estimator assumes 0.45.

use nalgebra::Vector3;

/// Longest integration step, s: far finer than the estimator's, so the truth is exact to
/// well below the measurement noise.
pub const MAX_STEP_S: f64 = 1e-4;

/// The paper's ball (Sec. V).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ball {
    /// Radius r, m.
    pub radius_m: f64,
    /// Mass m, kg.
    pub mass_kg: f64,
    /// Drag coefficient c_w of this throw.
    pub drag_coefficient: f64,
    /// Air density ρ, kg/m³.
    pub air_density_kg_m3: f64,
}

impl Ball {
    /// The paper's ball with drag coefficient `drag_coefficient`.
    pub fn paper(drag_coefficient: f64) -> Self {
        Self { radius_m: 0.035, mass_kg: 0.026, drag_coefficient, air_density_kg_m3: 1.293 }
    }

    /// k = c_w π r² ρ / (2 m), 1/m.
    pub fn drag_factor_per_m(&self) -> f64 {
        let area_m2 = core::f64::consts::PI * self.radius_m * self.radius_m;
        self.drag_coefficient * area_m2 * self.air_density_kg_m3 / (2.0 * self.mass_kg)
    }
}

/// Position and velocity of the ball.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BallState {
    /// Position, m (world).
    pub p: Vector3<f64>,
    /// Velocity, m/s (world).
    pub v: Vector3<f64>,
}

/// One flight, advanced forward in time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Flight {
    gravity_m_s2: Vector3<f64>,
    drag_factor_per_m: f64,
    t_s: f64,
    state: BallState,
}

impl Flight {
    /// A flight in `gravity_m_s2` with drag factor k, in `state` at time 0.
    pub fn new(gravity_m_s2: Vector3<f64>, drag_factor_per_m: f64, state: BallState) -> Self {
        Self { gravity_m_s2, drag_factor_per_m, t_s: 0.0, state }
    }

    /// The current time, s.
    pub fn t_s(&self) -> f64 {
        self.t_s
    }

    /// The state at the current time.
    pub fn state(&self) -> BallState {
        self.state
    }

    /// Advances to `t_s` in equal steps of at most [`MAX_STEP_S`]; an earlier time leaves
    /// the flight where it is (the world only runs forward).
    pub fn advance_to(&mut self, t_s: f64) -> BallState {
        let span_s = t_s - self.t_s;
        if span_s > 0.0 {
            let steps = libm::ceil(span_s / MAX_STEP_S);
            let h = span_s / steps;
            for _ in 0..steps as u64 {
                self.state = self.rk4_step(&self.state, h);
            }
            self.t_s = t_s;
        }
        self.state
    }

    /// v̇ = g − k ‖v‖ v.
    fn acceleration(&self, v: &Vector3<f64>) -> Vector3<f64> {
        let speed = libm::sqrt(v.x * v.x + v.y * v.y + v.z * v.z);
        self.gravity_m_s2 - v * (self.drag_factor_per_m * speed)
    }

    /// One classical Runge–Kutta step of length `h` for (p, v).
    fn rk4_step(&self, x: &BallState, h: f64) -> BallState {
        let (p1, v1) = (x.v, self.acceleration(&x.v));
        let (p2, v2) = {
            let v = x.v + v1 * (0.5 * h);
            (v, self.acceleration(&v))
        };
        let (p3, v3) = {
            let v = x.v + v2 * (0.5 * h);
            (v, self.acceleration(&v))
        };
        let (p4, v4) = {
            let v = x.v + v3 * h;
            (v, self.acceleration(&v))
        };
        BallState {
            p: x.p + (p1 + p2 * 2.0 + p3 * 2.0 + p4) * (h / 6.0),
            v: x.v + (v1 + v2 * 2.0 + v3 * 2.0 + v4) * (h / 6.0),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const G: Vector3<f64> = Vector3::new(0.0, -9.81, 0.0);

    fn throw() -> BallState {
        BallState { p: Vector3::new(0.1, 1.7, 4.5), v: Vector3::new(-0.1, 3.6, -3.4) }
    }

    #[test]
    fn without_drag_the_flight_is_the_closed_form_parabola() {
        let x0 = throw();
        let mut flight = Flight::new(G, 0.0, x0);
        for i in 1..=120 {
            let t = i as f64 * 0.0093;
            let x = flight.advance_to(t);
            let p = x0.p + x0.v * t + G * (0.5 * t * t);
            assert!((x.p - p).norm() < 1e-12, "t = {t}: {}", (x.p - p).norm());
            assert!((x.v - (x0.v + G * t)).norm() < 1e-12);
        }
        assert_eq!(flight.t_s(), 120.0 * 0.0093);
    }

    #[test]
    fn steps_land_exactly_on_the_requested_times_and_never_go_back() {
        let mut flight = Flight::new(G, 0.043, throw());
        let at = flight.advance_to(0.50005);
        assert_eq!(flight.t_s(), 0.50005);
        assert_eq!(flight.advance_to(0.2), at);
        assert_eq!(flight.t_s(), 0.50005);
        // Stopping on the way changes nothing beyond rounding.
        let mut direct = Flight::new(G, 0.043, throw());
        let mut stops = Flight::new(G, 0.043, throw());
        for t in [0.1, 0.33, 0.7777] {
            stops.advance_to(t);
        }
        assert!((direct.advance_to(1.0).p - stops.advance_to(1.0).p).norm() < 1e-12);
    }

    #[test]
    fn drag_converges_under_step_refinement_and_matters() {
        // Steps of 0.1 ms against steps of 0.01 ms (one per stop): RK4's error ∝ h⁴ is
        // far below the metre's 1e-10, what is left is rounding.
        let k = Ball::paper(0.45).drag_factor_per_m();
        let coarse = Flight::new(G, k, throw()).advance_to(1.1);
        let mut fine = Flight::new(G, k, throw());
        for i in 1..=110_000 {
            fine.advance_to(i as f64 * 1e-5);
        }
        let fine = fine.advance_to(1.1);
        assert!((coarse.p - fine.p).norm() < 1e-10, "{}", (coarse.p - fine.p).norm());
        let free = Flight::new(G, 0.0, throw()).advance_to(1.1);
        assert!((free.p - coarse.p).norm() > 0.03, "drag moves the ball {} m", (free.p - coarse.p).norm());
    }

    #[test]
    fn a_dropped_ball_reaches_terminal_speed() {
        let k = Ball::paper(0.45).drag_factor_per_m();
        let mut flight = Flight::new(G, k, BallState { p: Vector3::zeros(), v: Vector3::zeros() });
        let v = flight.advance_to(20.0).v;
        let terminal = libm::sqrt(9.81 / k);
        assert!((v.norm() - terminal).abs() < 1e-6 && v.y < 0.0, "{} vs {terminal}", v.norm());
    }

    #[test]
    fn paper_drag_factor() {
        // DESIGN.md §4: k ≈ 0.043 1/m for c_w = 0.45 in the radius form.
        assert!((Ball::paper(0.45).drag_factor_per_m() - 0.0430).abs() < 5e-4);
    }
}
