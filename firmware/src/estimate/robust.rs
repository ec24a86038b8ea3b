//! Robust losses on the squared reprojection error s = ‖r‖², applied by iteratively
//! reweighted least squares: each observation enters JᵀJ and Jᵀr with weight ρ'(s).

use crate::config::RobustLoss;

/// The squared image error a sighting predicted behind its camera is priced at: a 45°
/// miss, far beyond any real measurement error.
pub(crate) const BEHIND_CAMERA_ERROR_SQ: f64 = 1.0;

impl RobustLoss {
    /// (ρ(s), ρ'(s)) at s = ‖r‖² ≥ 0.
    pub(crate) fn evaluate(&self, s: f64) -> (f64, f64) {
        match *self {
            Self::Squared => (s, 1.0),
            Self::Huber { scale: k } => {
                if s <= k * k {
                    (s, 1.0)
                } else {
                    let norm = libm::sqrt(s);
                    (2.0 * k * norm - k * k, k / norm)
                }
            }
            Self::Cauchy { scale: k } => {
                let k2 = k * k;
                (k2 * libm::log1p(s / k2), 1.0 / (1.0 + s / k2))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn weights_are_the_derivative_of_the_loss() {
        for loss in [RobustLoss::Squared, RobustLoss::Huber { scale: 0.3 }, RobustLoss::Cauchy { scale: 0.3 }]
        {
            for s in [1e-4, 0.05, 0.0899, 0.0901, 0.5, 4.0] {
                let h = 1e-7 * s;
                let fd = (loss.evaluate(s + h).0 - loss.evaluate(s - h).0) / (2.0 * h);
                assert!((fd - loss.evaluate(s).1).abs() < 1e-6, "{loss:?} at {s}");
            }
        }
    }

    #[test]
    fn outliers_are_downweighted_and_inliers_are_not() {
        for loss in [RobustLoss::Huber { scale: 0.01 }, RobustLoss::Cauchy { scale: 0.01 }] {
            assert!(loss.evaluate(1e-6).1 > 0.99);
            assert!(loss.evaluate(1.0).1 < 0.011);
        }
    }
}
