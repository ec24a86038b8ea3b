//! The simulated world, written apart from the firmware's models and richer than them
//! (docs/design.md §6): the ball's true flight, the thrower, the hand camera and its pictures.
//!
//! Transcendentals go through `libm`, so a seed gives the same world on every platform.

pub mod arm;
pub mod ball;
pub mod camera;
pub mod config;
pub mod contact;
pub mod hand;
pub mod hand_geometry;
pub mod judge;
pub mod noise;
pub mod render;
pub mod scenario;
pub mod sensor;
pub mod throw;
pub mod thrower;

use std::fmt;

/// A bad world parameter, initial state or command: the field (or argument) and what is
/// required of it.
#[derive(Clone, Debug, PartialEq)]
pub struct FieldError {
    /// The field or argument, e.g. `velocity_lag_s` or `goals[3]`.
    pub field: String,
    /// What is required of it.
    pub requirement: &'static str,
}

impl fmt::Display for FieldError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "`{}`: {}", self.field, self.requirement)
    }
}

impl std::error::Error for FieldError {}

/// `Ok` if `ok`, else the error naming `field`.
pub(crate) fn require(ok: bool, field: &str, requirement: &'static str) -> Result<(), FieldError> {
    if ok { Ok(()) } else { Err(FieldError { field: field.to_owned(), requirement }) }
}

/// `x` finite and in [lo, hi]: the firmware's own range check.
pub(crate) use firmware::config::within;

/// Every component of `v` finite.
pub(crate) fn finite3(v: &nalgebra::Vector3<f64>) -> bool {
    v.iter().all(|c| c.is_finite())
}
