//! The statistical prior of throws (paper Sec. IV-D): before the first estimate, the
//! servo law (6) still needs the ball's depth and velocity. The prior is the mean and
//! covariance of the ball's state x = (p, v) at release (world frame), fitted from a set
//! of throws; combined with the one thing the camera does know — the ray the ball lies
//! on — it gives the most probable ball on that ray.
//!
//! Propagation is drag-free, x(t) = Φ(t) x(0) + (½ g t², g t) with Φ = [I tI; 0 I]: a
//! rough stand-in for a few hundred ms, whose error the covariance of a fitted prior
//! already holds (the throws it was fitted from had drag).

use nalgebra::{Cholesky, Matrix3, Matrix6, Vector3, Vector6};
use serde::{Deserialize, Serialize};

use crate::config::{ConfigError, require};

/// Throws needed for a fit: more than the 6 state dimensions, so the covariance is full rank.
pub const MIN_FIT_THROWS: usize = 8;

/// Distinct states a positive definite covariance needs at the least: the deviations
/// from their mean must span all 6 dimensions of (p, v), and n states give at most n − 1.
pub const MIN_DISTINCT_THROWS: usize = 7;

/// What [`ThrowPrior::validate`] says of a singular covariance.
const POSITIVE_DEFINITE: &str = "must be positive definite";

/// Why a prior cannot be fitted to a set of throws.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FitError {
    /// Fewer than [`MIN_FIT_THROWS`].
    TooFewThrows {
        /// Throws given.
        throws: usize,
    },
    /// The covariance is not positive definite: the throws vary in fewer than the 6
    /// dimensions of (p, v).
    Degenerate {
        /// Throws given.
        throws: usize,
        /// How many of them differ from every other (bit for bit).
        distinct: usize,
    },
    /// The moments are not finite.
    Invalid(ConfigError),
}

impl core::fmt::Display for FitError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::TooFewThrows { throws } => {
                write!(f, "prior: needs at least {MIN_FIT_THROWS} throws to fit, {throws} given")
            }
            Self::Degenerate { throws, distinct } if *distinct < MIN_DISTINCT_THROWS => write!(
                f,
                "prior: {throws} throws but {distinct} distinct: the covariance of (p, v) must be \
                 positive definite, which needs at least {MIN_DISTINCT_THROWS} distinct throws"
            ),
            Self::Degenerate { throws, distinct } => write!(
                f,
                "prior: the {throws} throws ({distinct} distinct) vary in fewer than the 6 dimensions \
                 of (p, v) (say, all from one point or at one speed), so their covariance is not \
                 positive definite"
            ),
            Self::Invalid(e) => write!(f, "{e}"),
        }
    }
}

/// How many of `releases` differ from every earlier one, bit for bit (n² comparisons:
/// for diagnosing a failed fit, not for a tick).
pub fn distinct_throws(releases: &[(Vector3<f64>, Vector3<f64>)]) -> usize {
    releases
        .iter()
        .enumerate()
        .filter(|(i, r)| releases.get(..*i).is_some_and(|before| !before.contains(r)))
        .count()
}

/// The nearest a ball is put to the camera by the prior, m (the ray's foot may lie behind it).
pub const MIN_PRIOR_DEPTH_M: f64 = 0.3;

/// The prior: mean and covariance of (p, v) at release, world frame, m and m/s.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ThrowPrior {
    /// Mean (p, v) at release.
    #[serde(deserialize_with = "crate::config::exact::array")]
    pub mean: [f64; 6],
    /// Covariance of (p, v) at release, row by row.
    #[serde(deserialize_with = "crate::config::exact::matrix")]
    pub covariance: [[f64; 6]; 6],
}

impl Default for ThrowPrior {
    /// Fitted by `eyecatch prior` (1000 throws of the simulator's default, "paper-like"
    /// world) at the firmware's own origin: the true ball state at the first sighting less
    /// `catch.release_lead_s`. Refit it for a real thrower (docs/cli.md, `eyecatch prior`).
    fn default() -> Self {
        DEFAULT_PRIOR
    }
}

/// The ball the prior expects on a ray.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PriorBall {
    /// Position on the ray, m (world).
    pub position: Vector3<f64>,
    /// Velocity, the prior's mean conditioned on that position, m/s (world).
    pub velocity: Vector3<f64>,
}

impl ThrowPrior {
    /// Mean and covariance of a set of release states, unbiased (n − 1); at least
    /// [`MIN_FIT_THROWS`] throws whose covariance is positive definite.
    pub fn fit(releases: &[(Vector3<f64>, Vector3<f64>)]) -> Result<Self, FitError> {
        let throws = releases.len();
        if throws < MIN_FIT_THROWS {
            return Err(FitError::TooFewThrows { throws });
        }
        let stack = |(p, v): &(Vector3<f64>, Vector3<f64>)| Vector6::new(p.x, p.y, p.z, v.x, v.y, v.z);
        let n = releases.len() as f64;
        // Bound: one pass per throw, twice.
        let mean = releases.iter().map(stack).fold(Vector6::zeros(), |a, x| a + x) / n;
        let scatter = releases.iter().map(stack).fold(Matrix6::zeros(), |a, x| {
            let d = x - mean;
            a + d * d.transpose()
        });
        let prior = Self::from_moments(&mean, &(scatter / (n - 1.0)));
        match prior.validate() {
            Ok(()) => Ok(prior),
            Err(ConfigError { requirement: POSITIVE_DEFINITE, .. }) => {
                Err(FitError::Degenerate { throws, distinct: distinct_throws(releases) })
            }
            Err(e) => Err(FitError::Invalid(e)),
        }
    }

    /// The prior of a mean and covariance (not checked: see [`Self::validate`]).
    pub fn from_moments(mean: &Vector6<f64>, covariance: &Matrix6<f64>) -> Self {
        let mut c = [[0.0; 6]; 6];
        for (i, row) in c.iter_mut().enumerate() {
            for (j, x) in row.iter_mut().enumerate() {
                *x = covariance[(i, j)];
            }
        }
        Self { mean: (*mean).into(), covariance: c }
    }

    /// Checks that the mean is a release a cell can have (within 100 m, slower than
    /// 100 m/s) and the covariance symmetric positive definite, with σ under 100 m and m/s.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let [px, py, pz, vx, vy, vz] = self.mean;
        require(
            libm::sqrt(px * px + py * py + pz * pz) <= 100.0
                && libm::sqrt(vx * vx + vy * vy + vz * vz) <= 100.0,
            "prior.mean",
            "must be a release within 100 m at under 100 m/s",
        )?;
        let c = self.covariance_matrix();
        require(
            c.iter().all(|x| x.is_finite()) && (c - c.transpose()).amax() <= 1e-12 * c.amax(),
            "prior.covariance",
            "must be finite and symmetric",
        )?;
        require(
            (0..6).all(|i| c[(i, i)] <= 1e4),
            "prior.covariance",
            "must have σ at most 100 m or m/s on its diagonal",
        )?;
        require(Cholesky::new(c).is_some(), "prior.covariance", POSITIVE_DEFINITE)
    }

    /// The covariance as a matrix.
    pub fn covariance_matrix(&self) -> Matrix6<f64> {
        Matrix6::from_fn(|i, j| self.covariance[i][j])
    }

    /// Mean and covariance of (p, v) at `t_s` after release, drag-free under `gravity`.
    pub fn at(&self, t_s: f64, gravity: &Vector3<f64>) -> (Vector6<f64>, Matrix6<f64>) {
        let mut phi = Matrix6::identity();
        phi.fixed_view_mut::<3, 3>(0, 3).copy_from(&(Matrix3::identity() * t_s));
        let g = gravity;
        let drift = Vector6::new(
            0.5 * g.x * t_s * t_s,
            0.5 * g.y * t_s * t_s,
            0.5 * g.z * t_s * t_s,
            g.x * t_s,
            g.y * t_s,
            g.z * t_s,
        );
        (phi * Vector6::from(self.mean) + drift, phi * self.covariance_matrix() * phi.transpose())
    }

    /// The most probable ball on the ray c + λ d (λ ≥ [`MIN_PRIOR_DEPTH_M`] along the unit
    /// d) at `t_s` after release: λ minimizes the Mahalanobis distance to the prior's
    /// position, λ = dᵀΣ⁻¹(p̄ − c) / dᵀΣ⁻¹d, and the velocity is the Gaussian conditional
    /// mean v̄ + Σ_vp Σ_pp⁻¹ (p − p̄). `None` if the propagated covariance is singular.
    pub fn on_ray(
        &self,
        t_s: f64,
        gravity: &Vector3<f64>,
        c: &Vector3<f64>,
        d: &Vector3<f64>,
    ) -> Option<PriorBall> {
        let (mean, cov) = self.at(t_s, gravity);
        let p_bar: Vector3<f64> = mean.fixed_rows::<3>(0).into_owned();
        let v_bar: Vector3<f64> = mean.fixed_rows::<3>(3).into_owned();
        let s_pp: Matrix3<f64> = cov.fixed_view::<3, 3>(0, 0).into_owned();
        let s_vp: Matrix3<f64> = cov.fixed_view::<3, 3>(3, 0).into_owned();
        let info = Cholesky::new(s_pp)?.inverse();
        let d = d.try_normalize(0.0)?;
        let lambda = (d.dot(&(info * (p_bar - c))) / d.dot(&(info * d))).max(MIN_PRIOR_DEPTH_M);
        let position = c + d * lambda;
        let velocity = v_bar + s_vp * (info * (position - p_bar));
        (position.iter().chain(velocity.iter()).all(|x| x.is_finite()))
            .then_some(PriorBall { position, velocity })
    }
}

/// See [`ThrowPrior::default`].
const DEFAULT_PRIOR: ThrowPrior = ThrowPrior {
    mean: [-4.191312e-3, 2.252652, 3.837242, 1.489535e-2, 3.565743, -3.293558],
    covariance: [
        [6.581837e-2, -2.517047e-4, -2.848959e-3, -6.432181e-2, -7.801854e-3, -5.637690e-4],
        [-2.517047e-4, 1.914512e-2, 9.703819e-3, 3.430666e-3, 1.254830e-2, 5.774503e-3],
        [-2.848959e-3, 9.703819e-3, 1.328785e-1, 4.353259e-3, 4.437675e-2, -1.283939e-1],
        [-6.432181e-2, 3.430666e-3, 4.353259e-3, 1.276828e-1, 9.617766e-3, 2.940560e-3],
        [-7.801854e-3, 1.254830e-2, 4.437675e-2, 9.617766e-3, 6.423693e-1, 2.554614e-1],
        [-5.637690e-4, 5.774503e-3, -1.283939e-1, 2.940560e-3, 2.554614e-1, 3.024163e-1],
    ],
};

#[cfg(test)]
mod tests {
    use super::*;

    const G: Vector3<f64> = Vector3::new(0.0, -9.81, 0.0);

    fn isotropic(p: Vector3<f64>, v: Vector3<f64>, sigma_p: f64, sigma_v: f64) -> ThrowPrior {
        let mut cov = Matrix6::zeros();
        for i in 0..3 {
            cov[(i, i)] = sigma_p * sigma_p;
            cov[(i + 3, i + 3)] = sigma_v * sigma_v;
        }
        ThrowPrior::from_moments(&Vector6::new(p.x, p.y, p.z, v.x, v.y, v.z), &cov)
    }

    #[test]
    fn the_default_prior_is_valid() {
        ThrowPrior::default().validate().unwrap();
    }

    #[test]
    fn a_fit_recovers_the_moments_of_its_throws() {
        // Throws on a lattice whose mean and covariance are known in closed form: ±a on
        // each axis in turn (2·6 throws), mean m, covariance a² · 2/(n − 1) on the diagonal.
        let m = Vector6::new(0.1, 1.7, 4.4, 0.2, 4.0, -3.0);
        let a = 0.3;
        let mut throws = [(Vector3::zeros(), Vector3::zeros()); 12];
        for (k, t) in throws.iter_mut().enumerate() {
            let mut x = m;
            x[k / 2] += if k % 2 == 0 { a } else { -a };
            *t = (x.fixed_rows::<3>(0).into_owned(), x.fixed_rows::<3>(3).into_owned());
        }
        let prior = ThrowPrior::fit(&throws).unwrap();
        assert!((Vector6::from(prior.mean) - m).amax() < 1e-12);
        let expected = Matrix6::identity() * (2.0 * a * a / 11.0);
        assert!((prior.covariance_matrix() - expected).amax() < 1e-12);
        // Too few throws, or too few distinct ones: named errors, with the counts.
        assert_eq!(ThrowPrior::fit(&throws[..7]), Err(FitError::TooFewThrows { throws: 7 }));
        let alike = ThrowPrior::fit(&[throws[0]; 10]).unwrap_err();
        assert_eq!(alike, FitError::Degenerate { throws: 10, distinct: 1 });
        let mut message = heapless::String::<256>::new();
        core::fmt::write(&mut message, format_args!("{alike}")).unwrap();
        assert!(message.starts_with("prior: 10 throws but 1 distinct:"), "{message}");
        assert!(message.ends_with("needs at least 7 distinct throws"), "{message}");
        // Six distinct throws, each given twice: still too few distinct ones.
        let twice: [_; 12] = core::array::from_fn(|k| throws[k % 6]);
        assert_eq!(ThrowPrior::fit(&twice), Err(FitError::Degenerate { throws: 12, distinct: 6 }));
        // Enough distinct throws, all at one velocity: degenerate in v.
        let one_speed: [_; 12] = core::array::from_fn(|k| (throws[k].0, throws[0].1));
        let e = ThrowPrior::fit(&one_speed).unwrap_err();
        assert!(matches!(e, FitError::Degenerate { distinct, .. } if distinct >= 7), "{e:?}");
        let nan = [(Vector3::new(f64::NAN, 0.0, 0.0), Vector3::zeros()); 9];
        assert!(matches!(ThrowPrior::fit(&nan), Err(FitError::Invalid(_))));
    }

    #[test]
    fn propagation_is_the_drag_free_flight() {
        let prior = isotropic(Vector3::new(0.0, 1.7, 4.5), Vector3::new(0.5, 4.0, -3.5), 0.1, 0.2);
        let t = 0.4;
        let (mean, cov) = prior.at(t, &G);
        let p = Vector3::new(0.0, 1.7, 4.5) + Vector3::new(0.5, 4.0, -3.5) * t + G * (0.5 * t * t);
        assert!((mean.fixed_rows::<3>(0) - p).amax() < 1e-12);
        // var p(t) = σp² + t² σv², cov(p, v) = t σv².
        assert!((cov[(0, 0)] - (0.01 + t * t * 0.04)).abs() < 1e-15);
        assert!((cov[(0, 3)] - t * 0.04).abs() < 1e-15);
    }

    #[test]
    fn on_a_ray_the_prior_gives_the_most_probable_point() {
        let (p, v) = (Vector3::new(0.2, 1.9, 3.0), Vector3::new(0.3, 1.0, -4.0));
        let c = Vector3::new(0.0, 1.0, 0.9);
        let t = 0.25;
        let (mean, _) = isotropic(p, v, 0.1, 0.2).at(t, &G);
        let p_t: Vector3<f64> = mean.fixed_rows::<3>(0).into_owned();
        // A ray through the prior's mean: the mean itself.
        let prior = isotropic(p, v, 0.1, 0.2);
        let hit = prior.on_ray(t, &G, &c, &((p_t - c) * 3.0)).unwrap();
        assert!((hit.position - p_t).norm() < 1e-12);
        // An isotropic prior: the orthogonal foot of the mean on the ray (second
        // derivation), with the velocity moved by cov(v, p)/var(p) times the offset.
        let d = Vector3::new(0.1, 0.35, 1.0).normalize();
        let hit = prior.on_ray(t, &G, &c, &d).unwrap();
        let foot = c + d * d.dot(&(p_t - c));
        assert!((hit.position - foot).norm() < 1e-12);
        let gain = t * 0.04 / (0.01 + t * t * 0.04);
        let v_t: Vector3<f64> = mean.fixed_rows::<3>(3).into_owned();
        assert!((hit.velocity - (v_t + (foot - p_t) * gain)).norm() < 1e-12);
        // A ray pointing away from the prior: the ball is put at the least depth.
        let away = prior.on_ray(t, &G, &c, &(-d)).unwrap();
        assert!(((away.position - c).norm() - MIN_PRIOR_DEPTH_M).abs() < 1e-12);
        assert!(prior.on_ray(t, &G, &c, &Vector3::zeros()).is_none());
    }
}
