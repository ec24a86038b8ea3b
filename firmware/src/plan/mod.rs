//! Motion planning (paper Sec. III–IV-C): the hand's path to the interception point.

mod quintic;

pub use quintic::{PlanError, Quintic, QuinticPath, State};
