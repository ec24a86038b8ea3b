//! Where the ball will be: the estimated trajectory as the planner asks of it
//! (paper Sec. IV-C/D) — state and uncertainty at a time, when it crosses a plane, and
//! when it enters and leaves a sphere (the arm's reach).
//!
//! Crossings are found by scanning the integration grid for a sign change of the
//! crossing function and bisecting inside the bracketing step (one partial step per
//! bisection). For a sphere the scan also catches a passage that enters and leaves within
//! one grid step, from the sign change of d/dt ‖p − c‖².

use nalgebra::{Matrix3, SMatrix, Vector3};

use super::ballistics::Sweep;
use super::{BallEstimate, BallModel, EstimateError, FlightState, Params};

/// Bisection steps per bracket: a 50 ms step shrinks below 1e-12 s.
const BISECTION_STEPS: u32 = 48;

/// The ball's predicted state at one time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Prediction {
    /// Time since the first observation, s.
    pub t_s: f64,
    /// Position, m.
    pub p: Vector3<f64>,
    /// Velocity, m/s.
    pub v: Vector3<f64>,
    /// Covariance of p, propagated from the estimate's: J_p Σ J_pᵀ.
    pub position_covariance: Matrix3<f64>,
    /// Covariance of v: J_v Σ J_vᵀ.
    pub velocity_covariance: Matrix3<f64>,
}

/// A passage through a sphere.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpherePassage {
    /// When the ball enters (or the search start, if it is already inside), s.
    pub enter_s: f64,
    /// When it leaves; `None` if still inside at the end of the search.
    pub leave_s: Option<f64>,
}

/// An estimated flight: parameters, their covariance and the model that integrates them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Trajectory {
    model: BallModel,
    params: Params,
    covariance: SMatrix<f64, 7, 7>,
}

impl Trajectory {
    /// The flight of an estimate.
    pub fn from_estimate(model: BallModel, estimate: &BallEstimate) -> Self {
        Self { model, params: estimate.params, covariance: estimate.covariance }
    }

    /// A flight with given parameters and covariance (e.g. the statistical prior).
    pub fn new(model: BallModel, params: Params, covariance: SMatrix<f64, 7, 7>) -> Self {
        Self { model, params, covariance }
    }

    /// State and uncertainty at `t_s`.
    pub fn at(&self, t_s: f64) -> Result<Prediction, EstimateError> {
        Ok(self.prediction(&self.model.state_at(&self.params, t_s)?, t_s))
    }

    /// A walk along the flight answering increasing times at the cost of the grid steps
    /// between them: what the planner needs for its candidate times.
    pub fn walk(&self) -> Walk<'_> {
        Walk { trajectory: self, sweep: Sweep::new(&self.model, &self.params) }
    }

    fn prediction(&self, x: &FlightState, t_s: f64) -> Prediction {
        let (jp, jv) = (x.position_jacobian(), x.velocity_jacobian());
        Prediction {
            t_s,
            p: x.p,
            v: x.v,
            position_covariance: jp * self.covariance * jp.transpose(),
            velocity_covariance: jv * self.covariance * jv.transpose(),
        }
    }

    /// The first time in [t_from, t_to] at which nᵀp(t) = offset (either direction).
    pub fn plane_crossing(
        &self,
        normal: &Vector3<f64>,
        offset: f64,
        t_from: f64,
        t_to: f64,
    ) -> Result<Option<f64>, EstimateError> {
        let f = |x: &FlightState| normal.dot(&x.p) - offset;
        let mut found = None;
        self.scan(t_from, t_to, |cell, (ta, xa), (tb, xb)| {
            if f(xa) == 0.0 {
                found = Some(ta);
            } else if (f(xa) < 0.0) != (f(xb) < 0.0) {
                found = Some(root(cell, ta, tb, f(xa) < 0.0, f)?);
            }
            Ok(found.is_some())
        })?;
        Ok(found)
    }

    /// The first passage through the sphere (centre, radius) within [t_from, t_to].
    pub fn sphere_passage(
        &self,
        centre: &Vector3<f64>,
        radius: f64,
        t_from: f64,
        t_to: f64,
    ) -> Result<Option<SpherePassage>, EstimateError> {
        // f < 0 inside; f' ∝ (p − c)·v turns from − to + at the closest approach.
        let f = |x: &FlightState| (x.p - centre).norm_squared() - radius * radius;
        let df = |x: &FlightState| (x.p - centre).dot(&x.v);
        let (mut enter, mut leave) = (None, None);
        self.scan(t_from, t_to, |cell, (ta, xa), (tb, xb)| {
            if enter.is_none() {
                if f(xa) <= 0.0 {
                    enter = Some(ta);
                } else if f(xb) <= 0.0 {
                    enter = Some(root(cell, ta, tb, false, f)?);
                    return Ok(false);
                } else if df(xa) < 0.0 && df(xb) > 0.0 {
                    // Outside at both ends: the ball may still dip in between.
                    let t_min = root(cell, ta, tb, true, df)?;
                    if f(&cell.state_at(t_min)?) <= 0.0 {
                        enter = Some(root(cell, ta, t_min, false, f)?);
                        leave = Some(root(cell, t_min, tb, true, f)?);
                    }
                    return Ok(leave.is_some());
                } else {
                    return Ok(false);
                }
            }
            // Inside at t_a.
            if f(xb) > 0.0 {
                leave = Some(root(cell, ta, tb, true, f)?);
            }
            Ok(leave.is_some())
        })?;
        Ok(enter.map(|enter_s| SpherePassage { enter_s, leave_s: leave }))
    }

    /// Calls `visit(cell, (t_a, x_a), (t_b, x_b))` on consecutive points of t_from, the
    /// grid points between, t_to — until it returns true. `cell` is a sweep positioned so
    /// that any time in [t_a, t_b] costs one partial step. At most horizon/h + 1 visits.
    fn scan(
        &self,
        t_from: f64,
        t_to: f64,
        mut visit: impl FnMut(
            &mut Sweep<'_>,
            (f64, &FlightState),
            (f64, &FlightState),
        ) -> Result<bool, EstimateError>,
    ) -> Result<(), EstimateError> {
        let h = self.model.step_s();
        if !(t_from <= t_to && t_to <= self.model.horizon_s()) {
            return Err(EstimateError::TimeOutOfRange { t_s: t_to });
        }
        let mut sweep = Sweep::new(&self.model, &self.params);
        let mut xa = sweep.state_at(t_from)?;
        let mut ta = t_from;
        let mut k = libm::floor(t_from / h) as u32;
        while ta < t_to {
            k += 1;
            let tb = (k as f64 * h).min(t_to);
            let mut cell = sweep.clone();
            let xb = sweep.state_at(tb)?;
            if visit(&mut cell, (ta, &xa), (tb, &xb))? {
                break;
            }
            (ta, xa) = (tb, xb);
        }
        Ok(())
    }
}

/// See [`Trajectory::walk`].
#[derive(Clone, Debug)]
pub struct Walk<'t> {
    trajectory: &'t Trajectory,
    sweep: Sweep<'t>,
}

impl Walk<'_> {
    /// Same as [`Trajectory::at`]; increasing times cost only the steps between them.
    pub fn at(&mut self, t_s: f64) -> Result<Prediction, EstimateError> {
        Ok(self.trajectory.prediction(&self.sweep.state_at(t_s)?, t_s))
    }
}

/// The root of `f` in [lo, hi], where f < 0 at `lo` iff `negative_at_lo` and the sign is
/// the other at `hi`, by at most `BISECTION_STEPS` bisections.
fn root(
    cell: &mut Sweep<'_>,
    lo: f64,
    hi: f64,
    negative_at_lo: bool,
    f: impl Fn(&FlightState) -> f64,
) -> Result<f64, EstimateError> {
    let (mut lo, mut hi) = (lo, hi);
    for _ in 0..BISECTION_STEPS {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if (f(&cell.state_at(mid)?) < 0.0) == negative_at_lo {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Ok(0.5 * (lo + hi))
}

/// θ = (p0, v0, k_d) of the flight that passes through (`p`, `v`) at `t_s`: the flight
/// run back from there when `t_s` > 0. Run backward, a flight under gravity and drag k_d is
/// a forward flight from the reversed velocity with drag −k_d (w = −v(−t) obeys
/// ẇ = g + k_d ‖w‖ w), so the model's own integrator carries it.
pub fn params_through(
    model: &BallModel,
    t_s: f64,
    p: &Vector3<f64>,
    v: &Vector3<f64>,
    kd: f64,
) -> Result<Params, EstimateError> {
    let theta = |p: &Vector3<f64>, v: &Vector3<f64>, kd: f64| {
        Params::from_iterator(p.iter().chain(v.iter()).copied().chain([kd]))
    };
    if t_s <= 0.0 {
        let x = model.state_at(&theta(p, v, kd), -t_s)?;
        return Ok(theta(&x.p, &x.v, kd));
    }
    let x = model.state_at(&theta(p, &-v, -kd), t_s)?;
    Ok(theta(&x.p, &-x.v, kd))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::EstimatorConfig;

    /// Drag-free: every answer has a closed form.
    fn parabola() -> Trajectory {
        let config = EstimatorConfig::default();
        let params = Params::from_column_slice(&[0.2, 1.7, 4.5, -0.2, 3.0, -4.5, 0.0]);
        let mut cov = SMatrix::<f64, 7, 7>::identity() * 1e-4;
        cov[(6, 6)] = 0.0;
        Trajectory::new(BallModel::new(&config).unwrap(), params, cov)
    }

    #[test]
    fn the_flight_through_a_state_passes_through_it_with_drag_and_matches_the_parabola_without() {
        let model = BallModel::new(&EstimatorConfig::default()).unwrap();
        let (p, v) = (Vector3::new(0.1, 1.2, 0.9), Vector3::new(-0.3, -2.0, -6.0));
        for (t_s, kd) in [(0.8, 0.0), (0.8, 0.015), (-0.2, 0.015), (0.0, 0.015)] {
            let theta = params_through(&model, t_s, &p, &v, kd).unwrap();
            assert_eq!(theta[6], kd);
            let x = model.state_at(&theta, t_s.max(0.0)).unwrap();
            if t_s >= 0.0 {
                // Forward again with the model's own integrator: back where it started.
                assert!((x.p - p).norm() < 1e-9 && (x.v - v).norm() < 1e-9, "{t_s}, {kd}: {x:?}");
            }
            if kd == 0.0 {
                // Drag-free, the closed form: p0 = p − v t + ½ g t², v0 = v − g t.
                let g = EstimatorConfig::default().gravity_m_s2;
                let p0 = p - v * t_s + g * (0.5 * t_s * t_s);
                let v0 = v - g * t_s;
                assert!((theta.fixed_rows::<3>(0) - p0).norm() < 1e-9, "{theta}");
                assert!((theta.fixed_rows::<3>(3) - v0).norm() < 1e-9, "{theta}");
            }
        }
        // A state given before the origin is carried forward to it.
        let theta = params_through(&model, -0.2, &p, &v, 0.015).unwrap();
        let ahead =
            model.state_at(&Params::from_iterator(p.iter().chain(v.iter()).copied().chain([0.015])), 0.2);
        assert!((theta.fixed_rows::<3>(0) - ahead.unwrap().p).norm() < 1e-12);
    }

    #[test]
    fn plane_crossing_matches_the_closed_form() {
        // z(t) = 4.5 − 4.5 t = 0.8  ⇒  t = 3.7/4.5.
        let t = parabola().plane_crossing(&Vector3::z(), 0.8, 0.0, 2.0).unwrap().unwrap();
        assert!((t - 3.7 / 4.5).abs() < 1e-11, "{t}");
        // Height y(t) = 1.7 + 3 t − 4.905 t² = 1.0 on the way down.
        let t_y = parabola().plane_crossing(&Vector3::y(), 1.0, 0.5, 2.0).unwrap().unwrap();
        let want = (3.0 + libm::sqrt(9.0 + 4.0 * 4.905 * 0.7)) / (2.0 * 4.905);
        assert!((t_y - want).abs() < 1e-11, "{t_y} vs {want}");
        assert_eq!(parabola().plane_crossing(&Vector3::z(), -10.0, 0.0, 2.0).unwrap(), None);
    }

    #[test]
    fn sphere_passage_matches_the_closed_form() {
        let traj = parabola();
        let centre = traj.at(0.5).unwrap().p + Vector3::new(0.0, 0.0, 0.0);
        // Radius much smaller than the distance covered in one grid step (6.4 cm / 10 ms):
        // only the closest-approach test can see it.
        let r = 0.02;
        let passage = traj.sphere_passage(&centre, r, 0.0, 2.0).unwrap().unwrap();
        let (enter, leave) = (passage.enter_s, passage.leave_s.unwrap());
        for t in [enter, leave] {
            let d = (traj.at(t).unwrap().p - centre).norm();
            assert!((d - r).abs() < 1e-9, "distance {d} at {t}");
        }
        assert!(enter < 0.5 && 0.5 < leave && leave - enter < 0.01);
        // A big sphere around the start: inside from the start, leaves once.
        let start = traj.sphere_passage(&traj.at(0.0).unwrap().p, 1.0, 0.0, 2.0).unwrap().unwrap();
        assert_eq!(start.enter_s, 0.0);
        assert!(
            ((traj.at(start.leave_s.unwrap()).unwrap().p - traj.at(0.0).unwrap().p).norm() - 1.0).abs()
                < 1e-9
        );
        // Never reached.
        assert_eq!(traj.sphere_passage(&Vector3::new(10.0, 0.0, 0.0), 1.0, 0.0, 2.0).unwrap(), None);
    }

    #[test]
    fn uncertainty_propagates_linearly() {
        // Drag-free: p(t) = p0 + v0 t, so Σ_p = Σ_pp + t (Σ_pv + Σ_vp) + t² Σ_vv.
        let traj = parabola();
        let t = 0.7;
        let pred = traj.at(t).unwrap();
        let want = Matrix3::identity() * (1e-4 * (1.0 + t * t));
        assert!((pred.position_covariance - want).norm() < 1e-15);
        assert!((pred.velocity_covariance - Matrix3::identity() * 1e-4).norm() < 1e-15);
    }

    #[test]
    fn bad_ranges_are_errors() {
        let traj = parabola();
        assert!(traj.plane_crossing(&Vector3::z(), 0.8, 1.0, 0.5).is_err());
        assert!(traj.plane_crossing(&Vector3::z(), 0.8, 0.0, 1e6).is_err());
        assert!(traj.sphere_passage(&Vector3::zeros(), 1.0, f64::NAN, 1.0).is_err());
    }
}
