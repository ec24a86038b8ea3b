//! Predictions for the planner.
use super::BallEstimate;
/// placeholder
pub struct Trajectory;
impl Trajectory { #[allow(dead_code)] fn _x(_: BallEstimate) {} }
