use crate::linalg::LinalgError;

/// Which value of an [`Observation`](super::Observation) was bad.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ObservationField {
    /// The time t.
    Time,
    /// The camera centre c.
    CameraPosition,
    /// The camera rotation R.
    CameraRotation,
    /// The image point s = (X, Y).
    ImagePoint,
}

/// Everything that can go wrong between sightings and an estimate. Each names the input.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum EstimateError {
    /// A NaN or infinite value in observation `index`.
    NonFiniteObservation {
        /// Position in the buffer (or in the offered sequence).
        index: usize,
        /// The offending value.
        field: ObservationField,
    },
    /// Observation `index` is earlier than the one before it, or before t = 0.
    OutOfOrder {
        /// Position in the sequence.
        index: usize,
        /// Its time, s.
        t_s: f64,
        /// The previous observation's time, s.
        previous_s: f64,
    },
    /// The buffer is full; the observation was not stored (policy: keep the earliest,
    /// reject and count the rest, so a frozen snapshot's indices never move).
    BufferFull {
        /// The buffer's capacity.
        capacity: usize,
    },
    /// Not enough observations to solve.
    TooFewObservations {
        /// Observations offered.
        have: usize,
        /// The configured minimum.
        need: usize,
    },
    /// The linear system is too ill-conditioned to trust (e.g. all rays nearly parallel
    /// and no time spread).
    IllConditioned {
        /// Its 2-norm condition number.
        condition: f64,
        /// The configured limit.
        limit: f64,
    },
    /// A decomposition did not converge within its bound.
    Linalg(LinalgError),
    /// The current solution puts the ball behind the camera of observation `index`.
    BehindCamera {
        /// The observation.
        index: usize,
    },
    /// The model was asked for a time outside [0, max_horizon].
    TimeOutOfRange {
        /// The time asked for, s.
        t_s: f64,
    },
    /// The iterate left the physically plausible region or became non-finite.
    Diverged {
        /// The iteration it happened at.
        iteration: u32,
    },
    /// The configuration is invalid.
    Config(crate::config::ConfigError),
}

impl From<LinalgError> for EstimateError {
    fn from(e: LinalgError) -> Self {
        Self::Linalg(e)
    }
}

impl From<crate::config::ConfigError> for EstimateError {
    fn from(e: crate::config::ConfigError) -> Self {
        Self::Config(e)
    }
}

impl core::fmt::Display for EstimateError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::NonFiniteObservation { index, field } => {
                write!(f, "observation {index}: {field:?} is not finite")
            }
            Self::OutOfOrder { index, t_s, previous_s } => {
                write!(f, "observation {index}: t = {t_s} s is before the previous t = {previous_s} s")
            }
            Self::BufferFull { capacity } => write!(f, "observation buffer full ({capacity})"),
            Self::TooFewObservations { have, need } => {
                write!(f, "{have} observations, at least {need} needed")
            }
            Self::IllConditioned { condition, limit } => {
                write!(f, "linear system ill-conditioned: condition {condition:.3e} > limit {limit:.3e}")
            }
            Self::Linalg(LinalgError::NonFinite) => write!(f, "non-finite value in a decomposition"),
            Self::Linalg(LinalgError::NoConvergence { sweeps }) => {
                write!(f, "decomposition did not converge in {sweeps} sweeps")
            }
            Self::BehindCamera { index } => {
                write!(f, "solution puts the ball behind the camera of observation {index}")
            }
            Self::TimeOutOfRange { t_s } => write!(f, "time {t_s} s outside the model's horizon"),
            Self::Diverged { iteration } => write!(f, "refinement diverged at iteration {iteration}"),
            Self::Config(e) => write!(f, "{e}"),
        }
    }
}
