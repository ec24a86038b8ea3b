//! Small dense linear algebra with bounded work and an error path.
//!
//! nalgebra's own SVD loops until convergence and asserts on its input; the firmware
//! needs a declared iteration bound and a typed failure instead.

use nalgebra::{SMatrix, SVector};

/// Why a decomposition gave up.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LinalgError {
    /// The input held a NaN or an infinity.
    NonFinite,
    /// The iteration bound was reached before convergence.
    NoConvergence {
        /// Sweeps performed (the bound).
        sweeps: u32,
    },
}

/// Columns count as orthogonal when |cos| falls below this: a few ulps, since rounding
/// keeps some pairs from ever reaching one ulp (the sweeps would not end).
const ORTHOGONALITY: f64 = 16.0 * f64::EPSILON;

/// One-sided (Hestenes) Jacobi on the columns of an `R × C` matrix (`R ≥ C`): plane
/// rotations applied on the right orthogonalize the columns pairwise, A V = B with B's
/// columns orthogonal; their norms are the singular values, each to high *relative*
/// accuracy. At most `max_sweeps` sweeps of C(C−1)/2 rotations.
fn jacobi<const R: usize, const C: usize>(
    a: &SMatrix<f64, R, C>,
    max_sweeps: u32,
) -> Result<(SMatrix<f64, R, C>, SMatrix<f64, C, C>), LinalgError> {
    if a.iter().any(|x| !x.is_finite()) {
        return Err(LinalgError::NonFinite);
    }
    let (mut b, mut v) = (*a, SMatrix::<f64, C, C>::identity());
    // A column this small (64 ε ‖A‖) is zero to rounding: it counts as orthogonal to
    // everything. Otherwise the relative test below could never pass for it, and a
    // rank-deficient matrix would not converge; such singular values read as ≈ 0.
    let negligible = {
        let f = 64.0 * f64::EPSILON * a.norm();
        f * f
    };
    for _ in 0..max_sweeps {
        let mut rotated = false;
        for i in 0..C {
            for j in (i + 1)..C {
                let alpha = b.column(i).norm_squared();
                let beta = b.column(j).norm_squared();
                let gamma = b.column(i).dot(&b.column(j));
                if alpha <= negligible
                    || beta <= negligible
                    || libm::fabs(gamma) <= ORTHOGONALITY * libm::sqrt(alpha * beta)
                {
                    continue;
                }
                rotated = true;
                // Rotation that zeroes the (i, j) entry of BᵀB (Golub & Van Loan §8.6.3).
                let zeta = (beta - alpha) / (2.0 * gamma);
                let t = libm::copysign(1.0, zeta) / (libm::fabs(zeta) + libm::sqrt(1.0 + zeta * zeta));
                let c = 1.0 / libm::sqrt(1.0 + t * t);
                let s = c * t;
                rotate(&mut b, i, j, c, s);
                rotate(&mut v, i, j, c, s);
            }
        }
        if !rotated {
            return Ok((b, v));
        }
    }
    Err(LinalgError::NoConvergence { sweeps: max_sweeps })
}

/// Columns (i, j) ← (c xᵢ − s xⱼ, s xᵢ + c xⱼ).
fn rotate<const R: usize, const C: usize>(m: &mut SMatrix<f64, R, C>, i: usize, j: usize, c: f64, s: f64) {
    for k in 0..R {
        let (x, y) = (m[(k, i)], m[(k, j)]);
        m[(k, i)] = c * x - s * y;
        m[(k, j)] = s * x + c * y;
    }
}

/// Singular values of an `R × C` matrix (`R ≥ C`), largest first (one-sided Jacobi, at
/// most `max_sweeps` sweeps).
pub fn singular_values<const R: usize, const C: usize>(
    a: &SMatrix<f64, R, C>,
    max_sweeps: u32,
) -> Result<SVector<f64, C>, LinalgError> {
    let (b, _) = jacobi(a, max_sweeps)?;
    let mut sv = SVector::<f64, C>::from_fn(|j, _| b.column(j).norm());
    // Insertion sort, descending: C is a small constant.
    for i in 1..C {
        let mut k = i;
        while k > 0 && sv[k - 1] < sv[k] {
            sv.swap_rows(k - 1, k);
            k -= 1;
        }
    }
    Ok(sv)
}

/// The damped pseudo-inverse of a wide `R × C` matrix A (`R ≤ C`, a Jacobian), and its
/// smallest singular value:
/// ```text
/// A = U Σ Vᵀ,   A⁺ = V diag(σᵢ / (σᵢ² + λ²)) Uᵀ,
/// λ² = 0 if σ_min ≥ ε, else (1 − (σ_min/ε)²) λ_max²      (Maciejewski & Klein)
/// ```
/// exact away from singularities (σ_min ≥ ε); near one, the damping bounds ‖A⁺‖ by
/// 1/(2λ_max) at the cost of a task error of at most λ²/(σ² + λ²) along the weakest
/// direction. Computed from Aᵀ V = B (one-sided Jacobi): A⁺ = B diag(1/(σᵢ² + λ²)) Vᵀ.
pub fn damped_pseudo_inverse<const R: usize, const C: usize>(
    a: &SMatrix<f64, R, C>,
    epsilon: f64,
    max_damping: f64,
    max_sweeps: u32,
) -> Result<(SMatrix<f64, C, R>, f64), LinalgError> {
    let (b, v) = jacobi(&a.transpose(), max_sweeps)?;
    let sigma = SVector::<f64, R>::from_fn(|j, _| b.column(j).norm());
    let sigma_min = sigma.min();
    let lambda2 = if sigma_min >= epsilon {
        0.0
    } else {
        let r = sigma_min / epsilon;
        (1.0 - r * r) * max_damping * max_damping
    };
    let mut scaled = b;
    for j in 0..R {
        let d = sigma[j] * sigma[j] + lambda2;
        // An exactly zero singular value with no damping has no inverse: drop it.
        let w = if d > 0.0 { 1.0 / d } else { 0.0 };
        scaled.column_mut(j).scale_mut(w);
    }
    Ok((scaled * v.transpose(), sigma_min))
}

/// The 2-norm condition number σ_max / σ_min (infinite for a singular matrix).
pub fn condition_number<const R: usize, const C: usize>(
    a: &SMatrix<f64, R, C>,
    max_sweeps: u32,
) -> Result<f64, LinalgError> {
    let sv = singular_values(a, max_sweeps)?;
    let (max, min) = (sv[0], sv[C - 1]);
    Ok(if min > 0.0 { max / min } else { f64::INFINITY })
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix3, Matrix4x3, Rotation3, Vector3};

    #[test]
    fn recovers_known_singular_values() {
        // A = U diag(5, 2, 1e-7) Vᵀ with random-ish orthogonal U, V.
        let u = Rotation3::from_euler_angles(0.3, -1.1, 0.7).into_inner();
        let v = Rotation3::from_euler_angles(-0.4, 0.2, 2.1).into_inner();
        let a = u * Matrix3::from_diagonal(&Vector3::new(2.0, 1e-7, 5.0)) * v.transpose();
        let sv = singular_values(&a, 30).unwrap();
        for (got, want) in sv.iter().zip([5.0, 2.0, 1e-7]) {
            assert!((got - want).abs() <= 1e-12 * want.max(1e-3), "{got} vs {want}");
        }
    }

    #[test]
    fn tall_matrix_matches_eigenvalues_of_gram() {
        let a = Matrix4x3::new(1.0, 2.0, 0.0, 0.5, -1.0, 3.0, 2.0, 0.0, 1.0, -1.0, 1.0, 1.0);
        let sv = singular_values(&a, 30).unwrap();
        let eig = (a.transpose() * a).symmetric_eigenvalues();
        let mut e: [f64; 3] = [eig[0].sqrt(), eig[1].sqrt(), eig[2].sqrt()];
        e.sort_by(|x, y| y.partial_cmp(x).unwrap());
        for i in 0..3 {
            assert!((sv[i] - e[i]).abs() < 1e-12, "{i}");
        }
    }

    #[test]
    fn rejects_non_finite_and_reports_iteration_bound() {
        let mut a = Matrix3::<f64>::identity();
        a[(1, 2)] = f64::NAN;
        assert_eq!(singular_values(&a, 30), Err(LinalgError::NonFinite));
        let b = Matrix3::new(1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 10.0);
        assert_eq!(singular_values(&b, 0), Err(LinalgError::NoConvergence { sweeps: 0 }));
    }

    #[test]
    fn pseudo_inverse_identities_hold_away_from_singularity() {
        use nalgebra::SMatrix;
        let a = SMatrix::<f64, 3, 5>::from_row_slice(&[
            1.0, 2.0, 0.0, -1.0, 0.5, 0.0, 1.0, 3.0, 2.0, -2.0, 2.0, -1.0, 1.0, 0.0, 1.0,
        ]);
        let (p, sigma_min) = damped_pseudo_inverse(&a, 1e-3, 0.05, 40).unwrap();
        assert!(sigma_min > 1e-3);
        // Moore–Penrose: A A⁺ A = A, A⁺ A A⁺ = A⁺, A A⁺ and A⁺ A symmetric; full row
        // rank: A A⁺ = I.
        assert!((a * p * a - a).norm() < 1e-12);
        assert!((p * a * p - p).norm() < 1e-12);
        assert!((a * p - Matrix3::identity()).norm() < 1e-12);
        let pa = p * a;
        assert!((pa - pa.transpose()).norm() < 1e-12);
    }

    #[test]
    fn damping_bounds_the_inverse_at_a_singularity() {
        use nalgebra::SMatrix;
        // Rank 2: the third row is the sum of the first two.
        let a = SMatrix::<f64, 3, 4>::from_row_slice(&[
            1.0, 0.0, 2.0, 1.0, 0.0, 1.0, -1.0, 3.0, 1.0, 1.0, 1.0, 4.0,
        ]);
        let (p, sigma_min) = damped_pseudo_inverse(&a, 1e-2, 0.05, 40).unwrap();
        assert!(sigma_min < 1e-12);
        assert!(p.iter().all(|x| x.is_finite()));
        // ‖A⁺‖ ≤ max over σ of σ/(σ² + λ²) ≤ 1/(2λ).
        let norm = singular_values(&p, 40).unwrap()[0];
        assert!(norm <= 1.0 / (2.0 * 0.05) + 1e-9, "{norm}");
        // Along the row space it still inverts: A A⁺ A ≈ A within the damping.
        assert!((a * p * a - a).norm() < 1e-2);
    }

    #[test]
    fn singular_matrix_has_infinite_condition() {
        let a = Matrix3::new(1.0, 2.0, 3.0, 2.0, 4.0, 6.0, 0.0, 0.0, 0.0);
        assert!(condition_number(&a, 30).unwrap() > 1e15);
    }
}
