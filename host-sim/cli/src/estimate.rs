//! `eyecatch estimate`: the one-shot trajectory estimate of an observation file, as JSON.

use std::hint::black_box;
use std::time::Instant;

use firmware::config::EstimatorConfig;
use firmware::estimate::{BallEstimate, BallModel, EstimateError, Observation, solve};
use nalgebra::Vector3;
use serde::Serialize;

/// The estimate as printed by `eyecatch estimate` and written by the demo.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct EstimateJson {
    /// Position at t = 0 (the first observation), m.
    pub p0: [f64; 3],
    /// Velocity at t = 0, m/s.
    pub v0: [f64; 3],
    /// Covariance of (p0, v0), row by row.
    pub cov: [[f64; 6]; 6],
    /// RMS reprojection residual, normalized image units.
    pub residual_rms: f64,
    /// LM data passes used.
    pub iterations: u32,
    /// Why the refinement stopped.
    pub termination: String,
    /// Observations used.
    pub observations: usize,
    /// Estimated drag factor k_d, 1/m (only when it is estimated).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub drag_factor: Option<f64>,
    /// Its standard deviation, 1/m.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub drag_factor_sigma: Option<f64>,
    /// The state at a requested time.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub at: Option<StateJson>,
    /// Mean time per solve over `--repeat` runs, µs.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub solve_us: Option<f64>,
}

/// The estimated ball at time t.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct StateJson {
    /// Time since the first observation, s.
    pub t: f64,
    /// Position, m.
    pub p: [f64; 3],
    /// Velocity, m/s.
    pub v: [f64; 3],
}

/// A vector as a JSON array.
pub(crate) fn array(v: &Vector3<f64>) -> [f64; 3] {
    [v.x, v.y, v.z]
}

impl EstimateJson {
    /// The JSON of `estimate`, with the state at `at_s` if asked for.
    pub fn new(
        config: &EstimatorConfig,
        estimate: &BallEstimate,
        at_s: Option<f64>,
    ) -> Result<Self, EstimateError> {
        let at = match at_s {
            Some(t) => {
                let x = BallModel::new(config)?.state_at(&estimate.params, t)?;
                Some(StateJson { t, p: array(&x.p), v: array(&x.v) })
            }
            None => None,
        };
        let cov = estimate.covariance_p0_v0();
        let drag = config.lm.estimate_drag;
        Ok(Self {
            p0: array(&estimate.p0()),
            v0: array(&estimate.v0()),
            cov: core::array::from_fn(|i| core::array::from_fn(|j| cov[(i, j)])),
            residual_rms: estimate.residual_rms,
            iterations: estimate.iterations,
            termination: format!("{:?}", estimate.termination),
            observations: estimate.observations,
            drag_factor: drag.then_some(estimate.params[6]),
            drag_factor_sigma: drag.then(|| libm::sqrt(estimate.covariance[(6, 6)])),
            at,
            solve_us: None,
        })
    }
}

/// Runs the whole solve (linear initialization and LM) `repeat` times (at least once);
/// returns the estimate and the mean wall time per solve, µs.
pub fn timed_solve(
    config: &EstimatorConfig,
    observations: &[Observation],
    repeat: u32,
) -> Result<(BallEstimate, f64), EstimateError> {
    let runs = repeat.max(1);
    let start = Instant::now();
    let mut estimate = solve(config, observations, None)?;
    for _ in 1..runs {
        // black_box: the repeated solves must not be folded into one.
        estimate = black_box(solve(black_box(config), black_box(observations), None))?;
    }
    let mean_us = start.elapsed().as_secs_f64() * 1e6 / f64::from(runs);
    Ok((estimate, mean_us))
}

#[cfg(test)]
mod tests {
    use super::*;
    use host_sim::world::scenario::Scenario;

    #[test]
    fn the_json_has_the_documented_fields_and_optional_ones_only_when_asked() {
        let mut config = EstimatorConfig::default();
        config.lm.estimate_drag = false;
        let observations = Scenario::simulate(4).observations;
        let (estimate, _) = timed_solve(&config, &observations, 2).unwrap();
        let json = serde_json::to_value(EstimateJson::new(&config, &estimate, None).unwrap()).unwrap();
        let mut keys: Vec<&str> = json.as_object().unwrap().keys().map(String::as_str).collect();
        keys.sort_unstable();
        assert_eq!(keys, ["cov", "iterations", "observations", "p0", "residual_rms", "termination", "v0"]);
        assert_eq!(json["cov"].as_array().unwrap().len(), 6);
        assert_eq!(json["observations"], observations.len());

        let with_at = EstimateJson::new(&config, &estimate, Some(0.25)).unwrap();
        let at = with_at.at.unwrap();
        let want = BallModel::new(&config).unwrap().state_at(&estimate.params, 0.25).unwrap();
        assert_eq!((at.t, at.p, at.v), (0.25, array(&want.p), array(&want.v)));
        assert!(matches!(
            EstimateJson::new(&config, &estimate, Some(-1.0)),
            Err(EstimateError::TimeOutOfRange { .. })
        ));
    }

    #[test]
    fn the_drag_factor_is_reported_when_it_is_estimated() {
        let config = EstimatorConfig::default();
        assert!(config.lm.estimate_drag);
        let observations = Scenario::simulate(4).observations;
        let (estimate, _) = timed_solve(&config, &observations, 1).unwrap();
        let json = EstimateJson::new(&config, &estimate, None).unwrap();
        let (kd, sigma) = (json.drag_factor.unwrap(), json.drag_factor_sigma.unwrap());
        assert!(kd > 0.0 && kd < 0.1 && sigma > 0.0, "{kd} ± {sigma}");
    }

    #[test]
    fn repeated_solves_give_the_same_estimate() {
        let config = EstimatorConfig::default();
        let observations = Scenario::simulate(5).observations;
        let once = timed_solve(&config, &observations, 1).unwrap().0;
        assert_eq!(timed_solve(&config, &observations, 3).unwrap().0, once);
    }
}
