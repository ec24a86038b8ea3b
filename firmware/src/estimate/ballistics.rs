//! The ball's flight (10) and its exact sensitivities.
//!
//! ```text
//! ṗ = v,   v̇ = g − k_d ‖v‖ v,   k_d = c_w π r² ρ_a / (2 m)        (10), radius form
//! ```
//! Parameters θ = (p0, v0, k_d). Since the dynamics do not depend on p, ∂p/∂p0 = I and
//! ∂v/∂p0 = 0 exactly; only S = ∂(p, v)/∂(v0, k_d) is integrated, by the variational
//! equations
//! ```text
//! Ṡ_p = S_v,   Ṡ_v = A(v) S_v + [0 0 0 | −‖v‖ v],   A(v) = ∂v̇/∂v = −k_d (‖v‖ I + v vᵀ/‖v‖)
//! ```
//! together with the state by classic RK4 on the fixed grid t = k·h. Between grid points
//! the state is RK4's cubic Hermite dense output from the two neighbouring nodes (values
//! and derivatives), whose error, O(h⁴), is far below the integration's tolerance; the
//! sensitivities are interpolated the same way, so they stay the exact derivatives of the
//! computed state. The state at t is a function of (θ, t) alone, whatever else was asked.

use nalgebra::{SMatrix, SVector, Vector3};

use super::EstimateError;
use crate::config::EstimatorConfig;

/// θ = (p0, v0, k_d): position (m) and velocity (m/s) at t = 0, drag factor (1/m).
pub type Params = SVector<f64, 7>;

/// Sensitivity of a 3-vector to (v0, k_d).
pub type Sensitivity = SMatrix<f64, 3, 4>;

/// ∂p/∂θ for all seven parameters.
pub type PositionJacobian = SMatrix<f64, 3, 7>;

/// The ball's state at one time, with its sensitivities.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FlightState {
    /// Position, m (world).
    pub p: Vector3<f64>,
    /// Velocity, m/s (world).
    pub v: Vector3<f64>,
    /// ∂p/∂(v0, k_d).
    pub dp: Sensitivity,
    /// ∂v/∂(v0, k_d).
    pub dv: Sensitivity,
}

impl FlightState {
    /// The state at t = 0: S_p = 0, S_v = [I 0].
    pub fn initial(theta: &Params) -> Self {
        Self {
            p: theta.fixed_rows::<3>(0).into_owned(),
            v: theta.fixed_rows::<3>(3).into_owned(),
            dp: Sensitivity::zeros(),
            dv: Sensitivity::identity(),
        }
    }

    /// ∂p/∂θ = [I | S_p].
    pub fn position_jacobian(&self) -> PositionJacobian {
        let mut j = PositionJacobian::zeros();
        j.fixed_view_mut::<3, 3>(0, 0).fill_with_identity();
        j.fixed_view_mut::<3, 4>(0, 3).copy_from(&self.dp);
        j
    }

    /// ∂v/∂θ = [0 | S_v].
    pub fn velocity_jacobian(&self) -> PositionJacobian {
        let mut j = PositionJacobian::zeros();
        j.fixed_view_mut::<3, 4>(0, 3).copy_from(&self.dv);
        j
    }
}

/// The flight model (10) on its integration grid.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BallModel {
    gravity: Vector3<f64>,
    step_s: f64,
    max_steps: u32,
}

impl BallModel {
    /// The model of `config`, whose estimator fields are validated here.
    pub fn new(config: &EstimatorConfig) -> Result<Self, EstimateError> {
        config.validate()?;
        Ok(Self {
            gravity: config.gravity_m_s2,
            step_s: config.integration_step_s,
            // validate() bounds this to ≤ 100 000.
            max_steps: libm::ceil(config.max_horizon_s / config.integration_step_s) as u32,
        })
    }

    /// Gravity, m/s².
    pub fn gravity(&self) -> Vector3<f64> {
        self.gravity
    }

    /// The integration step h, s.
    pub fn step_s(&self) -> f64 {
        self.step_s
    }

    /// The longest time the model integrates to, s.
    pub fn horizon_s(&self) -> f64 {
        self.max_steps as f64 * self.step_s
    }

    /// The state at `t_s` (≥ 0) of the flight with parameters `theta`.
    pub fn state_at(&self, theta: &Params, t_s: f64) -> Result<FlightState, EstimateError> {
        Sweep::new(self, theta).state_at(t_s)
    }

    /// (v̇, Ṡ_v) at velocity v with sensitivity S_v.
    fn rate(&self, kd: f64, v: &Vector3<f64>, dv: &Sensitivity) -> (Vector3<f64>, Sensitivity) {
        let speed = v.norm();
        let accel = self.gravity - v * (kd * speed);
        // A S_v = −k_d (‖v‖ S_v + v (vᵀ S_v)/‖v‖), without forming A; → 0 as v → 0.
        let mut d_dv: Sensitivity = if speed > 0.0 {
            (dv * speed + v * (v.transpose() * dv) / speed) * -kd
        } else {
            Sensitivity::zeros()
        };
        let mut col = d_dv.column_mut(3);
        col -= v * speed;
        (accel, d_dv)
    }

    /// A grid node: the state with its time derivatives.
    fn node(&self, kd: f64, x: FlightState) -> Node {
        let (a, ddv) = self.rate(kd, &x.v, &x.dv);
        Node { x, a, ddv }
    }

    /// One RK4 step of length h from node `n`, whose derivatives are the first stage.
    fn step(&self, kd: f64, n: &Node) -> Node {
        let (h, x) = (self.step_s, &n.x);
        let half = 0.5 * h;
        let (a1, s1) = (n.a, n.ddv);
        let (v2, dv2) = (x.v + a1 * half, x.dv + s1 * half);
        let (a2, s2) = self.rate(kd, &v2, &dv2);
        let (v3, dv3) = (x.v + a2 * half, x.dv + s2 * half);
        let (a3, s3) = self.rate(kd, &v3, &dv3);
        let (v4, dv4) = (x.v + a3 * h, x.dv + s3 * h);
        let (a4, s4) = self.rate(kd, &v4, &dv4);
        let sixth = h / 6.0;
        self.node(
            kd,
            FlightState {
                p: x.p + (x.v + (v2 + v3) * 2.0 + v4) * sixth,
                dp: x.dp + (x.dv + (dv2 + dv3) * 2.0 + dv4) * sixth,
                v: x.v + (a1 + (a2 + a3) * 2.0 + a4) * sixth,
                dv: x.dv + (s1 + (s2 + s3) * 2.0 + s4) * sixth,
            },
        )
    }
}

/// A grid node: state, acceleration and Ṡ_v (the derivatives the dense output needs).
#[derive(Clone, Copy, Debug, PartialEq)]
struct Node {
    x: FlightState,
    a: Vector3<f64>,
    ddv: Sensitivity,
}

/// Walks one flight forward along the grid, answering increasing times in O(1) amortized
/// steps each: what the LM does once per pass over time-ordered observations.
#[derive(Clone, Debug)]
pub struct Sweep<'m> {
    model: &'m BallModel,
    theta: Params,
    /// Nodes k and k + 1.
    lo: Node,
    hi: Node,
    k: u32,
}

impl<'m> Sweep<'m> {
    /// A sweep from t = 0.
    pub fn new(model: &'m BallModel, theta: &Params) -> Self {
        let kd = theta[6];
        let lo = model.node(kd, FlightState::initial(theta));
        Self { model, theta: *theta, hi: model.step(kd, &lo), lo, k: 0 }
    }

    /// The state at `t_s`. Times should come in increasing order; an earlier time restarts
    /// the sweep from t = 0 (same result, more steps). At most `horizon / h` + 1 grid
    /// steps per call.
    pub fn state_at(&mut self, t_s: f64) -> Result<FlightState, EstimateError> {
        let h = self.model.step_s;
        // `!(a <= b)` also catches NaN.
        if !(t_s >= 0.0 && t_s <= self.model.horizon_s()) {
            return Err(EstimateError::TimeOutOfRange { t_s });
        }
        let target = (libm::floor(t_s / h) as u32).min(self.model.max_steps);
        if target < self.k {
            *self = Self::new(self.model, &self.theta);
        }
        let kd = self.theta[6];
        while self.k < target {
            self.lo = self.hi;
            self.hi = self.model.step(kd, &self.lo);
            self.k += 1;
        }
        let tau = (t_s - self.k as f64 * h) / h;
        if tau == 0.0 {
            return Ok(self.lo.x);
        }
        // Cubic Hermite basis on [t_k, t_k + h].
        let (t2, t3) = (tau * tau, tau * tau * tau);
        let (h00, h01) = (2.0 * t3 - 3.0 * t2 + 1.0, 3.0 * t2 - 2.0 * t3);
        let (h10, h11) = ((t3 - 2.0 * t2 + tau) * h, (t3 - t2) * h);
        let (lo, hi) = (&self.lo, &self.hi);
        Ok(FlightState {
            p: lo.x.p * h00 + lo.x.v * h10 + hi.x.p * h01 + hi.x.v * h11,
            v: lo.x.v * h00 + lo.a * h10 + hi.x.v * h01 + hi.a * h11,
            dp: lo.x.dp * h00 + lo.x.dv * h10 + hi.x.dp * h01 + hi.x.dv * h11,
            dv: lo.x.dv * h00 + lo.ddv * h10 + hi.x.dv * h01 + hi.ddv * h11,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model(kd_step: f64) -> BallModel {
        let config = EstimatorConfig { integration_step_s: kd_step, ..Default::default() };
        BallModel::new(&config).unwrap()
    }

    fn theta(kd: f64) -> Params {
        Params::from_column_slice(&[0.1, 1.6, 4.5, 0.3, 3.2, -4.4, kd])
    }

    #[test]
    fn drag_free_flight_is_the_closed_form_parabola() {
        let m = model(0.01);
        let th = theta(0.0);
        let g = m.gravity();
        let mut sweep = Sweep::new(&m, &th);
        for i in 0..=150 {
            let t = i as f64 * 0.01 + 0.0037;
            let x = sweep.state_at(t).unwrap();
            let p0 = th.fixed_rows::<3>(0);
            let v0 = th.fixed_rows::<3>(3);
            let want = p0 + v0 * t + g * (0.5 * t * t);
            assert!((x.p - want).norm() <= 1e-9, "t = {t}: {}", (x.p - want).norm());
            assert!((x.v - (v0 + g * t)).norm() <= 1e-9);
        }
    }

    #[test]
    fn drag_flight_converges_under_step_refinement() {
        // Paper ball, 1.5 s flight: h = 10 ms against h/16.
        let kd = crate::config::BallConfig::default().drag_factor_per_m();
        let th = theta(kd);
        // On a grid node and between nodes (the dense output).
        for t in [1.5, 1.4963] {
            let coarse = model(0.01).state_at(&th, t).unwrap();
            let fine = model(0.01 / 16.0).state_at(&th, t).unwrap();
            let err = (coarse.p - fine.p).norm();
            assert!(err < 1e-4, "integration error {err} m over {t} s");
            assert!((coarse.v - fine.v).norm() < 1e-4);
        }
        // Drag must matter at all for this to be a test: it moves the ball by centimetres.
        let free = model(0.01).state_at(&theta(0.0), 1.5).unwrap();
        assert!((free.p - model(0.01).state_at(&th, 1.5).unwrap().p).norm() > 0.05);
    }

    #[test]
    fn sensitivities_match_central_differences() {
        let m = model(0.01);
        let th = theta(0.08);
        let t = 1.234;
        let x = m.state_at(&th, t).unwrap();
        let (jp, jv) = (x.position_jacobian(), x.velocity_jacobian());
        for j in 0..7 {
            let h = 1e-6 * (1.0 + th[j].abs());
            let (mut a, mut b) = (th, th);
            a[j] += h;
            b[j] -= h;
            let (xa, xb) = (m.state_at(&a, t).unwrap(), m.state_at(&b, t).unwrap());
            let fd_p = (xa.p - xb.p) / (2.0 * h);
            let fd_v = (xa.v - xb.v) / (2.0 * h);
            for i in 0..3 {
                assert!((fd_p[i] - jp[(i, j)]).abs() < 1e-7, "∂p{i}/∂θ{j}: {} vs {}", fd_p[i], jp[(i, j)]);
                assert!((fd_v[i] - jv[(i, j)]).abs() < 1e-7, "∂v{i}/∂θ{j}: {} vs {}", fd_v[i], jv[(i, j)]);
            }
        }
    }

    #[test]
    fn a_sweep_answers_exactly_as_a_fresh_integration() {
        let m = model(0.01);
        let th = theta(0.043);
        let mut sweep = Sweep::new(&m, &th);
        for t in [0.0, 0.005, 0.01, 0.33, 0.3301, 1.0, 0.2, 1.7] {
            assert_eq!(sweep.state_at(t).unwrap(), m.state_at(&th, t).unwrap(), "t = {t}");
        }
    }

    #[test]
    fn times_outside_the_horizon_are_errors() {
        let m = model(0.01);
        for t in [-1e-9, f64::NAN, m.horizon_s() + 1e-6, f64::INFINITY] {
            assert!(matches!(m.state_at(&theta(0.0), t), Err(EstimateError::TimeOutOfRange { .. })));
        }
    }
}
