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

/// Singular values of an `R × C` matrix (`R ≥ C`), largest first, by one-sided
/// (Hestenes) Jacobi: plane rotations orthogonalize the columns pairwise; the column
/// norms are then the singular values, each to high *relative* accuracy, which is what a
/// condition-number test needs. At most `max_sweeps` sweeps of C(C−1)/2 rotations.
pub fn singular_values<const R: usize, const C: usize>(
    a: &SMatrix<f64, R, C>,
    max_sweeps: u32,
) -> Result<SVector<f64, C>, LinalgError> {
    if a.iter().any(|x| !x.is_finite()) {
        return Err(LinalgError::NonFinite);
    }
    let mut a = *a;
    let mut converged = false;
    for _ in 0..max_sweeps {
        let mut rotated = false;
        for i in 0..C {
            for j in (i + 1)..C {
                let alpha = a.column(i).norm_squared();
                let beta = a.column(j).norm_squared();
                let gamma = a.column(i).dot(&a.column(j));
                if gamma == 0.0 || libm::fabs(gamma) <= f64::EPSILON * libm::sqrt(alpha * beta) {
                    continue;
                }
                rotated = true;
                // Rotation that zeroes the (i, j) entry of AᵀA (Golub & Van Loan §8.6.3).
                let zeta = (beta - alpha) / (2.0 * gamma);
                let t = libm::copysign(1.0, zeta) / (libm::fabs(zeta) + libm::sqrt(1.0 + zeta * zeta));
                let c = 1.0 / libm::sqrt(1.0 + t * t);
                let s = c * t;
                for k in 0..R {
                    let (x, y) = (a[(k, i)], a[(k, j)]);
                    a[(k, i)] = c * x - s * y;
                    a[(k, j)] = s * x + c * y;
                }
            }
        }
        if !rotated {
            converged = true;
            break;
        }
    }
    if !converged {
        return Err(LinalgError::NoConvergence { sweeps: max_sweeps });
    }
    let mut sv = SVector::<f64, C>::from_fn(|j, _| a.column(j).norm());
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
    fn singular_matrix_has_infinite_condition() {
        let a = Matrix3::new(1.0, 2.0, 3.0, 2.0, 4.0, 6.0, 0.0, 0.0, 0.0);
        assert!(condition_number(&a, 30).unwrap() > 1e15);
    }
}
