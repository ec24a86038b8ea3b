//! Levenberg–Marquardt refinement of the reprojection error (9), one data pass per slice.
//!
//! ```text
//! min_θ ½ Σ_k ρ(‖r_k‖²),   r_k = π(R_kᵀ (p(t_k; θ) − c_k)) − s_k,   π(x, y, z) = (x/z, y/z)
//! ```
//! with p(t; θ) from the drag model (10) — plus, when k_d is estimated, a Gaussian prior
//! on k_d as one more residual. JᵀJ (7×7) and Jᵀr are accumulated observation
//! by observation, so memory does not depend on n. Each [`LevenbergMarquardt::iterate`]
//! call is one pass over a frozen prefix of the observations (the snapshot): the first
//! evaluates the start point, every later one solves the Marquardt-scaled system
//! (JᵀJ + λ D) δ = −Jᵀr, evaluates residuals *and* Jacobian at θ + δ, and keeps them if the
//! cost fell (λ then shrinks, Nielsen's rule) or drops them and raises λ. The static
//! schedule spreads a refinement over ticks this way.

use nalgebra::{Cholesky, SMatrix, SVector, Vector3};
use serde::{Deserialize, Serialize};

use super::ballistics::Sweep;
use super::observation::check_sequence;
use super::robust::BEHIND_CAMERA_ERROR_SQ;
use super::{BallModel, EstimateError, Observation, Params};
use crate::camera::project;
use crate::config::EstimatorConfig;

/// A 7 × 7 matrix over θ = (p0, v0, k_d).
pub type Matrix7 = SMatrix<f64, 7, 7>;
type Vector7 = SVector<f64, 7>;

/// Past this damping no step can make progress: the problem is broken, not converging.
const MAX_DAMPING: f64 = 1e30;

/// Why a refinement run stopped with a solution.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Termination {
    /// Every Jacobian column is orthogonal to the residual (within tolerance).
    GradientSmall,
    /// The scaled step became negligible against the parameters.
    StepSmall,
    /// The cost fell, or the local model predicts it can fall, by a negligible fraction.
    CostReductionSmall,
    /// The iteration bound was reached (the solution is the best so far).
    MaxIterations,
    /// Not a fit: the simulated world's true state (the oracle analysis).
    Oracle,
}

/// A refined trajectory estimate.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct BallEstimate {
    /// θ = (p0, v0, k_d).
    pub params: Params,
    /// σ̂² (JᵀJ)⁻¹ over the estimated parameters; the k_d row and column are zero when
    /// k_d is fixed.
    pub covariance: Matrix7,
    /// Root mean square of the reprojection residual components (normalized units).
    pub residual_rms: f64,
    /// σ̂, the residual standard deviation estimated from the fit (normalized units).
    pub sigma: f64,
    /// Data passes used.
    pub iterations: u32,
    /// Why the run stopped.
    pub termination: Termination,
    /// Observations in the snapshot.
    pub observations: usize,
}

impl BallEstimate {
    /// Position at t = 0, m.
    pub fn p0(&self) -> Vector3<f64> {
        self.params.fixed_rows::<3>(0).into_owned()
    }

    /// Velocity at t = 0, m/s.
    pub fn v0(&self) -> Vector3<f64> {
        self.params.fixed_rows::<3>(3).into_owned()
    }

    /// The 6×6 covariance of (p0, v0).
    pub fn covariance_p0_v0(&self) -> SMatrix<f64, 6, 6> {
        self.covariance.fixed_view::<6, 6>(0, 0).into_owned()
    }
}

/// What one slice did.
// The estimate is returned by value: no heap, and it is copied once per refinement run.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SliceOutcome {
    /// More slices are needed.
    Running,
    /// The run is over.
    Finished(BallEstimate),
}

/// The normal equations and cost at one θ.
#[derive(Clone, Copy, Debug, PartialEq)]
struct NormalEquations {
    /// Σ w JᵀJ.
    jtj: Matrix7,
    /// Σ w Jᵀr.
    jtr: Vector7,
    /// ½ Σ ρ(‖r‖²).
    cost: f64,
    /// Σ w ‖r‖².
    weighted_sq: f64,
    /// Σ ‖r‖².
    sum_sq: f64,
    /// The first observation this θ puts behind its camera, if any.
    first_behind: Option<usize>,
}

/// One pass: residuals, Jacobians and their sums over time-ordered `observations`.
/// Sightings that θ puts behind their camera add a fixed penalty and no information; too
/// few left in front is an error.
fn accumulate(
    model: &BallModel,
    config: &EstimatorConfig,
    theta: &Params,
    observations: &[Observation],
) -> Result<NormalEquations, EstimateError> {
    let mut ne = NormalEquations {
        jtj: Matrix7::zeros(),
        jtr: Vector7::zeros(),
        cost: 0.0,
        weighted_sq: 0.0,
        sum_sq: 0.0,
        first_behind: None,
    };
    let mut behind = 0;
    let mut sweep = Sweep::new(model, theta);
    for (index, o) in observations.iter().enumerate() {
        let x = sweep.state_at(o.t_s)?;
        let rt = o.r.to_rotation_matrix().into_inner().transpose();
        let Some(proj) = project(&(rt * (x.p - o.c)), config.min_depth_m) else {
            // No residual exists: price it as a gross miss, so LM steps away from here.
            ne.cost += 0.5 * config.lm.robust_loss.evaluate(BEHIND_CAMERA_ERROR_SQ).0;
            ne.first_behind.get_or_insert(index);
            behind += 1;
            continue;
        };
        let r = proj.s - o.s;
        let s = r.norm_squared();
        let (rho, w) = config.lm.robust_loss.evaluate(s);
        // J = ∂s/∂p^c · Rᵀ · [I | S_p]
        let ds_dp = proj.ds_dp * rt;
        let mut j = SMatrix::<f64, 2, 7>::zeros();
        j.fixed_view_mut::<2, 3>(0, 0).copy_from(&ds_dp);
        j.fixed_view_mut::<2, 4>(0, 3).copy_from(&(ds_dp * x.dp));
        // Two rank-one updates of the symmetric JᵀJ (the lower half is copied at the end).
        for (row, r_i) in j.row_iter().zip(r.iter()) {
            let row = row.transpose();
            ne.jtj.syger(w, &row, &row, 1.0);
            ne.jtr.axpy(w * r_i, &row, 1.0);
        }
        ne.cost += 0.5 * rho;
        ne.weighted_sq += w * s;
        ne.sum_sq += s;
    }
    ne.jtj.fill_upper_triangle_with_lower_triangle();
    if config.lm.estimate_drag {
        // The k_d prior as one more residual, (k_d − k_d⁰) σ_s / σ_kd, in image units.
        let kd0 = config.ball.drag_factor_per_m();
        let w = libm::pow(config.lm.measurement_sigma / (config.lm.drag_prior_relative_sigma * kd0), 2.0);
        let dk = theta[6] - kd0;
        ne.jtj[(6, 6)] += w;
        ne.jtr[6] += w * dk;
        ne.cost += 0.5 * w * dk * dk;
        ne.weighted_sq += w * dk * dk;
    }
    if let Some(index) = ne.first_behind.filter(|_| observations.len() - behind < config.min_observations) {
        return Err(EstimateError::BehindCamera { index });
    }
    if ne.cost.is_finite() && ne.jtj.iter().all(|x| x.is_finite()) {
        Ok(ne)
    } else {
        Err(EstimateError::Diverged { iteration: 0 })
    }
}

/// Sliced LM solver state. Owns no data: every slice is handed the same observations.
#[derive(Clone, Debug)]
pub struct LevenbergMarquardt {
    theta: Params,
    snapshot: usize,
    current: Option<NormalEquations>,
    /// The step the next slice will try, solved as soon as the last pass was known.
    delta: Vector7,
    damping: f64,
    nu: f64,
    /// Marquardt's D: running maximum of diag JᵀJ.
    scale: Vector7,
    iterations: u32,
}

impl Default for LevenbergMarquardt {
    fn default() -> Self {
        Self::new()
    }
}

impl LevenbergMarquardt {
    /// An idle solver.
    pub fn new() -> Self {
        Self {
            theta: Params::zeros(),
            snapshot: 0,
            current: None,
            delta: Vector7::zeros(),
            damping: 0.0,
            nu: 2.0,
            scale: Vector7::zeros(),
            iterations: 0,
        }
    }

    /// Begins a run from `theta0` (the linear solution, or the previous estimate as a warm
    /// start) on the first `snapshot` observations.
    pub fn start(&mut self, theta0: Params, snapshot: usize) {
        *self = Self { theta: theta0, snapshot, ..Self::new() };
    }

    /// Data passes made in this run.
    pub fn iterations(&self) -> u32 {
        self.iterations
    }

    /// The current iterate.
    pub fn params(&self) -> &Params {
        &self.theta
    }

    /// One slice: exactly one pass over `observations[..snapshot]` — the start point's
    /// evaluation, or the trial of the prepared step — then the next step is solved and the
    /// run ends if that step, or its predicted gain, is negligible.
    pub fn iterate(
        &mut self,
        model: &BallModel,
        config: &EstimatorConfig,
        observations: &[Observation],
    ) -> Result<SliceOutcome, EstimateError> {
        let need = self.snapshot.max(config.min_observations);
        let snapshot = match observations.get(..self.snapshot) {
            Some(s) if s.len() >= config.min_observations => s,
            _ => return Err(EstimateError::TooFewObservations { have: observations.len(), need }),
        };
        let lm = &config.lm;
        let active = if lm.estimate_drag { 7 } else { 6 };
        self.iterations += 1;
        let ne = match self.current {
            None => {
                check_sequence(snapshot)?;
                if !plausible(config, &self.theta) {
                    return Err(EstimateError::Diverged { iteration: 0 });
                }
                let ne = accumulate(model, config, &self.theta, snapshot)?;
                self.scale = diagonal_scale(&ne.jtj, &Vector7::zeros(), active);
                self.damping = lm.initial_damping;
                ne
            }
            Some(current) => {
                let candidate = self.theta + self.delta;
                let trial = if plausible(config, &candidate) {
                    match accumulate(model, config, &candidate, snapshot) {
                        Ok(ne) => Some(ne),
                        // A step that hides the ball behind a camera or blows up is a bad step.
                        Err(EstimateError::BehindCamera { .. } | EstimateError::Diverged { .. }) => None,
                        Err(e) => return Err(e),
                    }
                } else {
                    None
                };
                let predicted = predicted_reduction(&current, &self.delta, &self.scale, self.damping);
                match trial.filter(|ne| ne.cost < current.cost) {
                    Some(ne) => {
                        // Nielsen's update from the gain ratio.
                        let gain = (current.cost - ne.cost) / predicted;
                        self.damping *= (1.0 - libm::pow(2.0 * gain - 1.0, 3.0)).max(1.0 / 3.0);
                        self.nu = 2.0;
                        self.theta = candidate;
                        self.scale = diagonal_scale(&ne.jtj, &self.scale, active);
                        ne
                    }
                    None => {
                        self.damping *= self.nu;
                        self.nu *= 2.0;
                        if !(self.damping <= MAX_DAMPING) {
                            return Err(EstimateError::Diverged { iteration: self.iterations });
                        }
                        current
                    }
                }
            }
        };
        self.current = Some(ne);
        self.delta = damped_step(&ne, &self.scale, self.damping, active);
        let termination = if gradient_small(&ne, &self.scale, lm.gradient_tolerance) {
            Some(Termination::GradientSmall)
        } else if scaled_norm(&self.delta, &self.scale)
            <= lm.step_tolerance * (scaled_norm(&self.theta, &self.scale) + lm.step_tolerance)
        {
            Some(Termination::StepSmall)
        } else if predicted_reduction(&ne, &self.delta, &self.scale, self.damping)
            <= lm.cost_tolerance * ne.cost
        {
            // The local model promises nothing more: at the minimum, to rounding.
            Some(Termination::CostReductionSmall)
        } else {
            None
        };
        self.finish_if(config, &ne, termination)
    }

    /// Finishes with `termination`, or with `MaxIterations` at the bound; else `Running`.
    fn finish_if(
        &self,
        config: &EstimatorConfig,
        ne: &NormalEquations,
        termination: Option<Termination>,
    ) -> Result<SliceOutcome, EstimateError> {
        let termination = match termination {
            Some(t) => t,
            None if self.iterations >= config.lm.max_iterations => Termination::MaxIterations,
            None => return Ok(SliceOutcome::Running),
        };
        // A solution must explain every sighting.
        if let Some(index) = ne.first_behind {
            return Err(EstimateError::BehindCamera { index });
        }
        let active = if config.lm.estimate_drag { 7 } else { 6 };
        let n = self.snapshot;
        let prior = usize::from(config.lm.estimate_drag && config.lm.drag_prior_relative_sigma.is_finite());
        let dof = (2 * n + prior).saturating_sub(active).max(1);
        let sigma2 = ne.weighted_sq / dof as f64;
        let information = Cholesky::new(restrict(&ne.jtj, active)).ok_or(EstimateError::IllConditioned {
            condition: f64::INFINITY,
            limit: config.linear.max_condition,
        })?;
        let mut covariance = information.inverse() * sigma2;
        if active == 6 {
            covariance[(6, 6)] = 0.0;
        }
        Ok(SliceOutcome::Finished(BallEstimate {
            params: self.theta,
            covariance,
            residual_rms: libm::sqrt(ne.sum_sq / (2 * n) as f64),
            sigma: libm::sqrt(sigma2),
            iterations: self.iterations,
            termination,
            observations: n,
        }))
    }
}

/// JᵀJ with inactive parameters (index ≥ `active`) replaced by identity rows and columns,
/// so they stay fixed and the matrix stays invertible.
fn restrict(m: &Matrix7, active: usize) -> Matrix7 {
    Matrix7::from_fn(|i, j| match (i < active, j < active) {
        (true, true) => m[(i, j)],
        _ if i == j => 1.0,
        _ => 0.0,
    })
}

/// Marquardt's D: max(previous, diag JᵀJ) per active parameter, 1 for inactive ones or
/// columns with no information yet.
fn diagonal_scale(jtj: &Matrix7, previous: &Vector7, active: usize) -> Vector7 {
    Vector7::from_fn(|i, _| {
        let d = jtj[(i, i)].max(previous[i]);
        if i < active && d > 0.0 { d } else { 1.0 }
    })
}

/// δ solving (JᵀJ + λ D) δ = −Jᵀr over the active parameters; zero if the damped matrix
/// is not positive definite (the caller then rejects and raises λ).
fn damped_step(ne: &NormalEquations, scale: &Vector7, damping: f64, active: usize) -> Vector7 {
    let mut a = restrict(&ne.jtj, active);
    let mut b = -ne.jtr;
    for i in 0..7 {
        if i < active {
            a[(i, i)] += damping * scale[i];
        } else {
            b[i] = 0.0;
        }
    }
    Cholesky::new(a).map_or(Vector7::zeros(), |c| c.solve(&b))
}

/// The local quadratic model's predicted cost reduction for step δ: ½ δᵀ (λ D δ − Jᵀr)
/// (positive for any step solved from the damped system).
fn predicted_reduction(ne: &NormalEquations, delta: &Vector7, scale: &Vector7, damping: f64) -> f64 {
    0.5 * delta.dot(&(scale.component_mul(delta) * damping - ne.jtr))
}

/// ‖D^½ x‖.
fn scaled_norm(x: &Vector7, scale: &Vector7) -> f64 {
    libm::sqrt(x.component_mul(x).dot(scale))
}

/// MINPACK's gradient test: max_j |(Jᵀr)_j| / (‖J_j‖ ‖r‖) ≤ tolerance, or a zero residual.
fn gradient_small(ne: &NormalEquations, scale: &Vector7, tolerance: f64) -> bool {
    let r_norm = libm::sqrt(ne.weighted_sq);
    if r_norm == 0.0 {
        return true;
    }
    ne.jtr.iter().zip(scale.iter()).all(|(g, d)| libm::fabs(*g) <= tolerance * libm::sqrt(*d) * r_norm)
}

/// Finite and inside the configured speed and range.
fn plausible(config: &EstimatorConfig, theta: &Params) -> bool {
    let p0 = theta.fixed_rows::<3>(0).norm();
    let v0 = theta.fixed_rows::<3>(3).norm();
    theta.iter().all(|x| x.is_finite())
        && p0 <= config.max_range_m
        && v0 <= config.max_speed_m_s
        && theta[6] >= 0.0
}
