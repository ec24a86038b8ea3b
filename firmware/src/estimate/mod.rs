//! Trajectory estimation (paper Sec. IV): from a moving camera's sightings of the ball,
//! its initial position p0 and velocity v0 at the first sighting (t = 0).
//!
//! - [`ballistics`]: the flight model (10) with exact sensitivities,
//! - [`observation`]: sightings and their fixed-capacity buffer,
//! - [`linear`]: the drag-free linear initialization (Sec. IV-A),
//! - [`lm`]: Levenberg–Marquardt refinement of the reprojection error (9), sliced,
//! - [`predict`]: where the ball will be, for the planner.

pub mod ballistics;
mod error;
pub mod linear;
pub mod lm;
pub mod observation;
pub mod predict;
pub mod prior;
mod robust;

pub use ballistics::{BallModel, FlightState, Params};
pub use error::{EstimateError, ObservationField};
pub use linear::{LinearSolution, linear_initialization};
pub use lm::{BallEstimate, LevenbergMarquardt, Matrix7, SliceOutcome, Termination};
pub use observation::{Observation, ObservationBuffer};
pub use predict::{Prediction, SpherePassage, Trajectory, Walk, params_through};
pub use prior::{FitError, PriorBall, ThrowPrior};

use crate::config::EstimatorConfig;

/// Linear initialization followed by a complete LM refinement over all of `observations`
/// (at most `lm.max_iterations` passes): the one-shot solve of the CLI and the tests. The
/// catcher instead drives [`LevenbergMarquardt`] one slice per tick.
pub fn solve(
    config: &EstimatorConfig,
    observations: &[Observation],
    warm_start: Option<&Params>,
) -> Result<BallEstimate, EstimateError> {
    let model = BallModel::new(config)?;
    let theta0 = match warm_start {
        Some(theta) => *theta,
        None => linear_initialization(config, observations)?.params(config),
    };
    let mut lm = LevenbergMarquardt::new();
    lm.start(theta0, observations.len());
    loop {
        if let SliceOutcome::Finished(estimate) = lm.iterate(&model, config, observations)? {
            return Ok(estimate);
        }
    }
}
