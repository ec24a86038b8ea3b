//! `eyecatch demo`, the estimator alone (`cargo run --release` runs `eyecatch throw`): a
//! simulated throw seen by the moving hand camera, estimated as the paper does after its
//! n_l = 40 sightings and after all of them, reported against the truth.

use std::io::{self, Write};
use std::path::{Path, PathBuf};

use firmware::config::EstimatorConfig;
use firmware::estimate::{BallEstimate, Observation, solve};
use nalgebra::{Matrix3, Vector3};
use serde::Serialize;

use crate::error::CliError;
use crate::estimate::{EstimateJson, array};
use crate::output::{write_file, write_json};
use host_sim::files::config_file::load_or_default;
use host_sim::files::obs_csv::write_observations;
use host_sim::world::camera::{FOCAL_PX, FRAME_RATE_HZ};
use host_sim::world::scenario::{FIRST_SIGHTING_S, NOISE_PX, Scenario};

/// Sightings of the paper's first (linear) estimate, n_l.
pub const FIRST_ESTIMATE_OBSERVATIONS: usize = 40;

/// The ground truth of a demo throw, as written to `demo_truth.json`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TruthJson {
    /// The seed.
    pub seed: u64,
    /// True position at the first sighting (the estimator's t = 0), m.
    pub p0: [f64; 3],
    /// True velocity at the first sighting, m/s.
    pub v0: [f64; 3],
    /// Release position, m.
    pub release_p: [f64; 3],
    /// Release velocity, m/s.
    pub release_v: [f64; 3],
    /// Time from release to the first sighting, s.
    pub release_to_first_sighting_s: f64,
    /// Where the throw was aimed, m.
    pub target: [f64; 3],
    /// Time from release to the target, s.
    pub flight_s: f64,
    /// This throw's drag coefficient c_w.
    pub drag_coefficient: f64,
    /// Its drag factor k, 1/m.
    pub drag_factor_per_m: f64,
    /// Number of sightings.
    pub observations: usize,
    /// Image noise, px (1σ).
    pub noise_px: f64,
}

impl TruthJson {
    /// The truth of `scenario`.
    pub fn new(scenario: &Scenario) -> Self {
        let throw = &scenario.throw;
        Self {
            seed: scenario.seed,
            p0: array(&scenario.truth.p),
            v0: array(&scenario.truth.v),
            release_p: array(&throw.release.p),
            release_v: array(&throw.release.v),
            release_to_first_sighting_s: FIRST_SIGHTING_S,
            target: array(&throw.target),
            flight_s: throw.flight_s,
            drag_coefficient: throw.ball.drag_coefficient,
            drag_factor_per_m: throw.ball.drag_factor_per_m(),
            observations: scenario.observations.len(),
            noise_px: NOISE_PX,
        }
    }
}

/// Runs the demo of simulated throw `seed` with the estimator of `config` (the defaults
/// without one), writing its files into `dir` and reporting to `out`.
pub fn run(seed: u64, dir: &Path, config: Option<&Path>, out: &mut impl Write) -> Result<(), CliError> {
    let config = load_or_default(config)?.estimator;
    let scenario = Scenario::simulate(seed);
    let observations = &scenario.observations;

    std::fs::create_dir_all(dir).map_err(|error| CliError::Write { path: dir.to_path_buf(), error })?;
    let obs_path = dir.join("demo_obs.csv");
    let truth_path = dir.join("demo_truth.json");
    let estimate_path = dir.join("demo_estimate.json");
    write_file(&obs_path, |w| write_observations(w, observations))?;
    write_file(&truth_path, |w| write_json(w, &TruthJson::new(&scenario)))?;

    let first_n = FIRST_ESTIMATE_OBSERVATIONS.min(observations.len());
    let first = estimate(&config, &observations[..first_n])?;
    let full = estimate(&config, observations)?;
    let json = EstimateJson::new(&config, &full, None)
        .map_err(|error| CliError::Estimate { input: "demo".to_string(), error })?;
    write_file(&estimate_path, |w| write_json(w, &json))?;

    let report = Report {
        scenario: &scenario,
        config: &config,
        estimates: [first, full],
        files: [obs_path, truth_path, estimate_path],
    };
    report.write(out).map_err(CliError::Stdout)
}

/// The one-shot estimate from `observations`.
fn estimate(config: &EstimatorConfig, observations: &[Observation]) -> Result<BallEstimate, CliError> {
    solve(config, observations, None).map_err(|error| CliError::Estimate {
        input: format!("demo ({} sightings)", observations.len()),
        error,
    })
}

/// `(x, y, z)` with fixed precision.
fn vector(v: &Vector3<f64>) -> String {
    format!("({:+.3}, {:+.3}, {:+.3})", v.x, v.y, v.z)
}

/// 3 √tr Σ: the 3σ radius, directly comparable to an error norm (E‖e‖² = tr Σ).
fn three_sigma(cov: &Matrix3<f64>) -> f64 {
    3.0 * libm::sqrt(cov.trace())
}

/// The demo's human-readable report.
struct Report<'a> {
    scenario: &'a Scenario,
    /// The estimator's parameters (its c_w, against the world's).
    config: &'a EstimatorConfig,
    /// At n_l sightings, and at all of them.
    estimates: [BallEstimate; 2],
    /// Observations, truth, estimate.
    files: [PathBuf; 3],
}

impl Report<'_> {
    fn write(&self, out: &mut impl Write) -> io::Result<()> {
        self.describe_scenario(out)?;
        for estimate in &self.estimates {
            self.describe_estimate(out, estimate)?;
        }
        let [obs, truth, estimate] = &self.files;
        writeln!(out, "wrote {}", obs.display())?;
        writeln!(out, "      {}", truth.display())?;
        writeln!(out, "      {} (the estimate from all sightings)", estimate.display())
    }

    fn describe_scenario(&self, out: &mut impl Write) -> io::Result<()> {
        let scenario = self.scenario;
        let throw = &scenario.throw;
        let n = scenario.observations.len();
        let span_s = scenario.observations.last().map_or(0.0, |o| o.t_s);
        writeln!(out, "eyecatch demo, seed {}", scenario.seed)?;
        writeln!(
            out,
            "  throw: released at {} m toward {} m, {:.3} s flight, c_w = {:.3} ({})",
            vector(&throw.release.p),
            vector(&throw.target),
            throw.flight_s,
            throw.ball.drag_coefficient,
            if self.config.lm.estimate_drag {
                format!(
                    "the estimator's prior: {} ± {:.1} % (1σ)",
                    self.config.ball.drag_coefficient,
                    100.0 * self.config.lm.drag_prior_relative_sigma
                )
            } else {
                format!("the estimator assumes {}", self.config.ball.drag_coefficient)
            }
        )?;
        let camera = &scenario.camera;
        writeln!(
            out,
            "  camera: from {} m, moved by {} m in {} s, then still; {n} sightings at {FRAME_RATE_HZ} fps over {span_s:.3} s, noise {NOISE_PX} px",
            vector(&camera.start),
            vector(&camera.displacement),
            camera.duration_s
        )?;
        writeln!(
            out,
            "  truth at the first sighting ({FIRST_SIGHTING_S} s after release): p0 = {} m, v0 = {} m/s",
            vector(&scenario.truth.p),
            vector(&scenario.truth.v)
        )?;
        writeln!(out)
    }

    fn describe_estimate(&self, out: &mut impl Write, estimate: &BallEstimate) -> io::Result<()> {
        let scenario = self.scenario;
        let cov = estimate.covariance_p0_v0();
        let (p0, v0) = (estimate.p0(), estimate.v0());
        let n = estimate.observations;
        if n == scenario.observations.len() {
            writeln!(out, "  estimate from all {n} sightings:")?;
        } else {
            writeln!(out, "  estimate from the first {n} sightings:")?;
        }
        writeln!(
            out,
            "    p0 = {} m    error {:.4} m    (3σ {:.4} m)",
            vector(&p0),
            (p0 - scenario.truth.p).norm(),
            three_sigma(&cov.fixed_view::<3, 3>(0, 0).into_owned())
        )?;
        writeln!(
            out,
            "    v0 = {} m/s  error {:.4} m/s  (3σ {:.4} m/s)",
            vector(&v0),
            (v0 - scenario.truth.v).norm(),
            three_sigma(&cov.fixed_view::<3, 3>(3, 3).into_owned())
        )?;
        if self.config.lm.estimate_drag {
            writeln!(
                out,
                "    k_d = {:.4} ± {:.4} 1/m (true {:.4})",
                estimate.params[6],
                libm::sqrt(estimate.covariance[(6, 6)]),
                scenario.throw.ball.drag_factor_per_m()
            )?;
        }
        writeln!(
            out,
            "    residual RMS {:.3} px, {} iterations, {:?}",
            estimate.residual_rms * FOCAL_PX,
            estimate.iterations,
            estimate.termination
        )?;
        writeln!(out)
    }
}
