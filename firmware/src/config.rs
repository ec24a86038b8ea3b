//! The estimator's parameters (the ball, the linear initialization, the LM) with the
//! paper's values as defaults (docs/design.md §5), and the [`ConfigError`] every config
//! check returns. The whole config file is `catcher::CatcherConfig`, which
//! gathers these with the vision's, the robot's, the hand's and the catch's.
//!
//! The host reads these from TOML through their serde derives (every field optional,
//! defaulting to the values here; unknown fields rejected); the firmware only checks
//! them: [`EstimatorConfig::validate`] names the first field that is out of range, so a
//! bad file never reaches the solver.

use nalgebra::Vector3;

use crate::estimate::ObservationBuffer;
use serde::{Deserialize, Serialize};

pub mod exact;

/// Standard gravity, m/s².
pub const STANDARD_GRAVITY_M_S2: f64 = 9.81;

/// The thrown ball (paper Sec. V).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BallConfig {
    /// Radius r, m.
    pub radius_m: f64,
    /// Mass m, kg.
    pub mass_kg: f64,
    /// Drag coefficient c_w.
    pub drag_coefficient: f64,
    /// Air density ρ_a, kg/m³.
    pub air_density_kg_m3: f64,
}

impl Default for BallConfig {
    fn default() -> Self {
        Self { radius_m: 0.035, mass_kg: 0.026, drag_coefficient: 0.45, air_density_kg_m3: 1.293 }
    }
}

impl BallConfig {
    /// k_d = c_w π r² ρ_a / (2 m), 1/m: the drag factor of (10) in the radius form
    /// (docs/design.md §4; ≈ 0.043 for the paper's ball).
    pub fn drag_factor_per_m(&self) -> f64 {
        self.drag_coefficient * core::f64::consts::PI * self.radius_m * self.radius_m * self.air_density_kg_m3
            / (2.0 * self.mass_kg)
    }
}

/// A robust loss ρ(‖r‖²) on each observation's reprojection error, so that one wrong
/// blob does not drag the solution (beyond the paper, which uses plain least squares).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase", deny_unknown_fields)]
pub enum RobustLoss {
    /// ρ(s) = s: the paper's least squares (9).
    Squared,
    /// Quadratic up to `scale`, linear beyond (normalized image units).
    Huber {
        /// Residual norm where the loss turns linear.
        scale: f64,
    },
    /// ρ(s) = k² ln(1 + s/k²): outliers' influence falls off as 1/‖r‖.
    Cauchy {
        /// k, normalized image units.
        scale: f64,
    },
}

/// Linear initialization (paper Sec. IV-A).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LinearInitConfig {
    /// Weight of the latest observation relative to the first; weights grow linearly in
    /// between (the paper's recency-weighted pseudo-inverse).
    pub recency_weight_ratio: f64,
    /// Largest accepted 2-norm condition number of the (weighted, column-scaled) system.
    pub max_condition: f64,
    /// Re-solves after the first, each correcting for drag and weighting rows by 1/depth
    /// and by the robust loss, all from the previous solution (see `linear_initialization`).
    pub reweighting_passes: u32,
}

impl Default for LinearInitConfig {
    fn default() -> Self {
        Self { recency_weight_ratio: 4.0, max_condition: 1e9, reweighting_passes: 2 }
    }
}

/// Levenberg–Marquardt refinement of (9).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LmConfig {
    /// Iterations (data passes) per refinement run: the work bound.
    pub max_iterations: u32,
    /// Stop when ‖D⁻¹ Jᵀr‖∞ falls below this.
    pub gradient_tolerance: f64,
    /// Stop when the scaled step ‖D δ‖ is below this times ‖D θ‖.
    pub step_tolerance: f64,
    /// Stop when the next step's predicted cost reduction is below this fraction.
    pub cost_tolerance: f64,
    /// Initial damping λ₀ (Marquardt: relative to diag JᵀJ).
    pub initial_damping: f64,
    /// Loss on each observation's reprojection error.
    pub robust_loss: RobustLoss,
    /// Estimate k_d as a 7th parameter instead of taking it from [`BallConfig`].
    pub estimate_drag: bool,
    /// With `estimate_drag`: 1σ of the Gaussian prior on k_d around [`BallConfig`]'s value,
    /// relative to it (0.087 ≈ c_w uniform within ±15 %); `inf` for no prior.
    pub drag_prior_relative_sigma: f64,
    /// Expected image noise per coordinate (normalized units), which weighs the k_d prior
    /// against the reprojection errors.
    pub measurement_sigma: f64,
}

impl Default for LmConfig {
    fn default() -> Self {
        Self {
            max_iterations: 30,
            gradient_tolerance: 1e-10,
            step_tolerance: 1e-10,
            cost_tolerance: 1e-12,
            initial_damping: 1e-6,
            robust_loss: RobustLoss::Squared,
            // The ball's c_w is never known to better than ~15 %: with k_d fixed, the
            // covariance is overconfident by far (docs/estimator.md, "Drag").
            estimate_drag: true,
            drag_prior_relative_sigma: 0.087,
            // 0.5 px at f = 400 px.
            measurement_sigma: 1.25e-3,
        }
    }
}

/// The trajectory estimator (paper Sec. IV).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EstimatorConfig {
    /// The ball, for the drag model (10).
    pub ball: BallConfig,
    /// Gravity in the world frame (y up), m/s².
    #[serde(deserialize_with = "exact::vector")]
    pub gravity_m_s2: Vector3<f64>,
    /// Fixed integration step h of the flight model, s.
    pub integration_step_s: f64,
    /// Longest time after the first observation the model is integrated to, s.
    pub max_horizon_s: f64,
    /// Fewest observations a solve accepts.
    pub min_observations: usize,
    /// A predicted ball closer to the camera plane than this is "behind the camera", m.
    pub min_depth_m: f64,
    /// A solution faster than this, m/s, or farther than `max_range_m`, has diverged.
    pub max_speed_m_s: f64,
    /// See `max_speed_m_s`, m.
    pub max_range_m: f64,
    /// Linear initialization.
    pub linear: LinearInitConfig,
    /// Nonlinear refinement.
    pub lm: LmConfig,
}

impl Default for EstimatorConfig {
    fn default() -> Self {
        Self {
            ball: BallConfig::default(),
            gravity_m_s2: Vector3::new(0.0, -STANDARD_GRAVITY_M_S2, 0.0),
            integration_step_s: 0.02,
            max_horizon_s: 4.0,
            min_observations: 6,
            min_depth_m: 0.02,
            max_speed_m_s: 60.0,
            max_range_m: 50.0,
            linear: LinearInitConfig::default(),
            lm: LmConfig::default(),
        }
    }
}

/// A parameter outside its valid range: names the field and why.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ConfigError {
    /// Dotted path of the field, as in the TOML file.
    pub field: &'static str,
    /// What is required of it.
    pub requirement: &'static str,
}

impl core::fmt::Display for ConfigError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "config field `{}`: {}", self.field, self.requirement)
    }
}

/// `Ok` if `ok`, else the error naming `field`.
pub(crate) fn require(ok: bool, field: &'static str, requirement: &'static str) -> Result<(), ConfigError> {
    if ok { Ok(()) } else { Err(ConfigError { field, requirement }) }
}

/// `x` is finite and > 0 (false for NaN).
fn positive(x: f64) -> bool {
    x.is_finite() && x > 0.0
}

/// `x` finite and in [lo, hi] (false for NaN): a range a real cell can have, not only
/// finiteness. The host's world checks its files with it too.
pub fn within(x: f64, lo: f64, hi: f64) -> bool {
    x.is_finite() && lo <= x && x <= hi
}

/// `lo < x <= hi` (false for NaN).
pub(crate) fn above_up_to(x: f64, lo: f64, hi: f64) -> bool {
    lo < x && x <= hi
}

impl EstimatorConfig {
    /// Checks every field; the first violation is returned.
    pub fn validate(&self) -> Result<(), ConfigError> {
        const SCALE: &str = "must be in (0, 1] (normalized units)";
        let b = &self.ball;
        require(within(b.radius_m, 0.005, 0.25), "estimator.ball.radius_m", "must be in [0.005, 0.25] m")?;
        require(within(b.mass_kg, 0.001, 5.0), "estimator.ball.mass_kg", "must be in [0.001, 5] kg")?;
        require(
            within(b.drag_coefficient, 0.0, 2.0),
            "estimator.ball.drag_coefficient",
            "must be in [0, 2]",
        )?;
        require(
            within(b.air_density_kg_m3, 0.0, 2.0),
            "estimator.ball.air_density_kg_m3",
            "must be in [0, 2] kg/m³ (1.2 at sea level)",
        )?;
        require(
            within(self.gravity_m_s2.norm(), 9.7, 9.9),
            "estimator.gravity_m_s2",
            "must be Earth's, 9.7 to 9.9 m/s² in magnitude (gravity is what makes a monocular trajectory observable)",
        )?;
        require(
            positive(self.integration_step_s) && self.integration_step_s <= 0.05,
            "estimator.integration_step_s",
            "must be in (0, 0.05] s",
        )?;
        require(
            positive(self.max_horizon_s) && self.max_horizon_s / self.integration_step_s <= 100_000.0,
            "estimator.max_horizon_s",
            "must be > 0 and at most 100000 integration steps",
        )?;
        require(
            (3..=<ObservationBuffer>::CAPACITY).contains(&self.min_observations),
            "estimator.min_observations",
            "must be in 3..=512 (6 unknowns, 2 equations each; the buffer holds 512)",
        )?;
        require(above_up_to(self.min_depth_m, 0.0, 1.0), "estimator.min_depth_m", "must be in (0, 1] m")?;
        require(
            above_up_to(self.max_speed_m_s, 0.0, 100.0),
            "estimator.max_speed_m_s",
            "must be in (0, 100] m/s",
        )?;
        require(above_up_to(self.max_range_m, 0.0, 100.0), "estimator.max_range_m", "must be in (0, 100] m")?;
        require(
            self.linear.recency_weight_ratio.is_finite() && self.linear.recency_weight_ratio >= 1.0,
            "estimator.linear.recency_weight_ratio",
            "must be finite and >= 1",
        )?;
        require(
            self.linear.max_condition.is_finite() && self.linear.max_condition > 1.0,
            "estimator.linear.max_condition",
            "must be finite and > 1",
        )?;
        require(
            self.linear.reweighting_passes <= 10,
            "estimator.linear.reweighting_passes",
            "must be at most 10",
        )?;
        let lm = &self.lm;
        require(
            (1..=1000).contains(&lm.max_iterations),
            "estimator.lm.max_iterations",
            "must be in 1..=1000",
        )?;
        for (x, field) in [
            (lm.gradient_tolerance, "estimator.lm.gradient_tolerance"),
            (lm.step_tolerance, "estimator.lm.step_tolerance"),
            (lm.cost_tolerance, "estimator.lm.cost_tolerance"),
        ] {
            require(x.is_finite() && x >= 0.0, field, "must be finite and >= 0")?;
        }
        require(
            above_up_to(lm.initial_damping, 0.0, 1e3),
            "estimator.lm.initial_damping",
            "must be in (0, 1000]",
        )?;
        require(
            !lm.drag_prior_relative_sigma.is_nan() && lm.drag_prior_relative_sigma > 0.0,
            "estimator.lm.drag_prior_relative_sigma",
            "must be > 0 (inf: no prior)",
        )?;
        require(
            above_up_to(lm.measurement_sigma, 0.0, 0.1),
            "estimator.lm.measurement_sigma",
            "must be in (0, 0.1] (normalized units: 0.1 is 40 px at f = 400 px)",
        )?;
        require(
            !(lm.estimate_drag && lm.drag_prior_relative_sigma.is_finite()) || b.drag_factor_per_m() > 0.0,
            "estimator.lm.drag_prior_relative_sigma",
            "a relative prior needs a ball with drag (set it to inf, or give the ball a drag coefficient)",
        )?;
        match lm.robust_loss {
            RobustLoss::Squared => Ok(()),
            RobustLoss::Huber { scale } => {
                require(above_up_to(scale, 0.0, 1.0), "estimator.lm.robust_loss.huber.scale", SCALE)
            }
            RobustLoss::Cauchy { scale } => {
                require(above_up_to(scale, 0.0, 1.0), "estimator.lm.robust_loss.cauchy.scale", SCALE)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_drag_factor_in_radius_form() {
        // docs/design.md §4: k_d ≈ 0.043 1/m, terminal speed sqrt(g/k_d) ≈ 15 m/s.
        let kd = BallConfig::default().drag_factor_per_m();
        assert!((kd - 0.0430).abs() < 5e-4, "{kd}");
        let terminal = libm::sqrt(STANDARD_GRAVITY_M_S2 / kd);
        assert!((terminal - 15.1).abs() < 0.2, "{terminal}");
    }

    #[test]
    fn defaults_are_valid_and_bad_fields_are_named() {
        assert_eq!(EstimatorConfig::default().validate(), Ok(()));
        let c = EstimatorConfig { integration_step_s: f64::NAN, ..Default::default() };
        assert_eq!(c.validate().unwrap_err().field, "estimator.integration_step_s");
        let mut c = EstimatorConfig::default();
        c.lm.robust_loss = RobustLoss::Cauchy { scale: -1.0 };
        assert_eq!(c.validate().unwrap_err().field, "estimator.lm.robust_loss.cauchy.scale");
        let c = EstimatorConfig { gravity_m_s2: Vector3::zeros(), ..Default::default() };
        assert_eq!(c.validate().unwrap_err().field, "estimator.gravity_m_s2");
    }
}
