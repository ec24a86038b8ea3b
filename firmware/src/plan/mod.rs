//! Motion planning (paper Sec. III–IV-C): the hand's path to the interception point.

mod interception;
mod quintic;

pub use interception::{Interception, InterceptionConfig, MAX_CANDIDATES, select_interception};
pub use quintic::{PlanError, Quintic, QuinticPath, State};
