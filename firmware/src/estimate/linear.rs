//! Linear initialization (paper Sec. IV-A, in the corrected form of docs/design.md §4).
//!
//! Drag-free, p(t) = p0 + v0 t + ½ g t². Observation k is a ray from c_k along
//! d_k = R_k s̃_k; "p(t_k) lies on the ray" is, for two unit vectors u₁, u₂ orthogonal to
//! d_k (its orthonormal complement),
//! ```text
//! uᵢᵀ p0 + t_k uᵢᵀ v0 = uᵢᵀ (c_k − ½ g t_k²),   i = 1, 2
//! ```
//! linear in (p0, v0) and never degenerate, unlike the paper's plane pair (8). The rows,
//! weighted toward the latest samples, are folded one by one into the triangular factor R
//! of a QR decomposition by Givens rotations: memory is independent of n, and solving
//! through R keeps the accuracy that normal equations would square away — which matters
//! for a static camera, observable only through gravity.

use nalgebra::{Matrix6, RowVector6, Vector3, Vector6};

use super::ballistics::Sweep;
use super::robust::BEHIND_CAMERA_ERROR_SQ;
use super::{BallModel, EstimateError, Params, observation::check_sequence};
use crate::camera::project;
use crate::config::EstimatorConfig;
use crate::estimate::Observation;
use crate::linalg::condition_number;

/// Sweeps allowed to the 6×6 Jacobi SVD of the conditioning check (it needs ~6–10).
const CONDITION_SVD_SWEEPS: u32 = 40;

/// The drag-free least-squares trajectory.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinearSolution {
    /// Position at t = 0, m.
    pub p0: Vector3<f64>,
    /// Velocity at t = 0, m/s.
    pub v0: Vector3<f64>,
    /// Condition number of the column-scaled weighted system.
    pub condition: f64,
}

impl LinearSolution {
    /// As LM parameters, with the configured drag factor.
    pub fn params(&self, config: &EstimatorConfig) -> Params {
        let mut theta = Params::zeros();
        theta.fixed_rows_mut::<3>(0).copy_from(&self.p0);
        theta.fixed_rows_mut::<3>(3).copy_from(&self.v0);
        theta[6] = config.ball.drag_factor_per_m();
        theta
    }
}

/// The weighted least-squares solution over `observations` (at least
/// `min_observations`, time-ordered, finite), or why there is none.
///
/// The first pass is the paper's: drag-free, rows weighted by recency alone. Each of the
/// `reweighting_passes` after it re-solves with three corrections taken from the previous
/// solution: the drag displacement Δ(t) = p_drag(t) − (p0 + v0 t + ½ g t²) moved to the
/// right-hand side (drag bends a 1 s throw by decimetres, which biases the drag-free fit);
/// every row divided by the sighting's depth, so its residual is an image-plane error
/// rather than metres along a far ray; and the robust loss's weight of that error (a
/// sighting the previous solution puts behind the camera gets weight 0), so that one
/// wrong blob cannot throw the refinement's start point off. The same pass yields the
/// previous solution's robust reprojection cost; passes stop as soon as one does not
/// lower it, and the cheapest solution is returned — never worse than the paper's.
pub fn linear_initialization(
    config: &EstimatorConfig,
    observations: &[Observation],
) -> Result<LinearSolution, EstimateError> {
    let model = BallModel::new(config)?;
    let n = observations.len();
    if n < config.min_observations {
        return Err(EstimateError::TooFewObservations { have: n, need: config.min_observations });
    }
    check_sequence(observations)?;

    let ratio = config.linear.recency_weight_ratio;
    // n ≥ min_observations ≥ 3, so n − 1 > 0.
    let recency = |k: usize| 1.0 + (ratio - 1.0) * k as f64 / (n - 1) as f64;
    let mut solution = solve_weighted(config, observations, |k, _| Ok((recency(k), Vector3::zeros())))?;
    let mut best = (f64::INFINITY, solution);
    // The last pass only prices the solution before it.
    for pass in 0..=config.linear.reweighting_passes {
        let previous = solution;
        let mut flight = Sweep::new(&model, &previous.params(config));
        let mut cost = 0.0;
        let next = solve_weighted(config, observations, |k, o| {
            let p = flight.state_at(o.t_s)?.p;
            let p_c = o.r.inverse_transform_vector(&(p - o.c));
            let (rho, w) = match project(&p_c, config.min_depth_m) {
                Some(proj) => {
                    let (rho, w) = config.lm.robust_loss.evaluate((proj.s - o.s).norm_squared());
                    (rho, w / (p_c.z * p_c.z))
                }
                None => (config.lm.robust_loss.evaluate(BEHIND_CAMERA_ERROR_SQ).0, 0.0),
            };
            cost += rho;
            Ok((recency(k) * w, p - previous.parabola(config, o.t_s)))
        });
        if !(cost < best.0) {
            break;
        }
        best = (cost, previous);
        match next {
            Ok(s) if pass < config.linear.reweighting_passes => solution = s,
            _ => break,
        }
    }
    Ok(best.1)
}

impl LinearSolution {
    /// The drag-free position p0 + v0 t + ½ g t².
    fn parabola(&self, config: &EstimatorConfig, t_s: f64) -> Vector3<f64> {
        self.p0 + self.v0 * t_s + config.gravity_m_s2 * (0.5 * t_s * t_s)
    }
}

/// One weighted least-squares solve, with its conditioning check. `terms(k, o)` gives
/// observation k's row weight and the known displacement Δ added to the parabola.
fn solve_weighted(
    config: &EstimatorConfig,
    observations: &[Observation],
    mut terms: impl FnMut(usize, &Observation) -> Result<(f64, Vector3<f64>), EstimateError>,
) -> Result<LinearSolution, EstimateError> {
    let mut r = Matrix6::zeros();
    let mut qtb = Vector6::zeros();
    let g = config.gravity_m_s2;
    for (k, o) in observations.iter().enumerate() {
        let (w, displacement) = terms(k, o)?;
        let sqrt_w = libm::sqrt(w);
        let t = o.t_s;
        let target = o.c - g * (0.5 * t * t) - displacement;
        for u in orthonormal_complement(&o.ray().normalize()) {
            let mut row = RowVector6::zeros();
            row.fixed_columns_mut::<3>(0).copy_from(&u.transpose());
            row.fixed_columns_mut::<3>(3).copy_from(&(u.transpose() * t));
            givens_fold(&mut r, &mut qtb, row * sqrt_w, u.dot(&target) * sqrt_w);
        }
    }

    // Condition of R with unit columns (the scaling that a change of units would undo).
    let limit = config.linear.max_condition;
    let mut scaled = r;
    for j in 0..6 {
        let norm = r.column(j).norm();
        if !(norm > 0.0) {
            return Err(EstimateError::IllConditioned { condition: f64::INFINITY, limit });
        }
        scaled.column_mut(j).unscale_mut(norm);
    }
    let condition = condition_number(&scaled, CONDITION_SVD_SWEEPS)?;
    if !(condition <= limit) {
        return Err(EstimateError::IllConditioned { condition, limit });
    }

    // Back substitution R θ = Qᵀb; the diagonal is non-zero since R is well conditioned.
    let mut theta = Vector6::zeros();
    for i in (0..6).rev() {
        let tail: f64 = ((i + 1)..6).map(|j| r[(i, j)] * theta[j]).sum();
        theta[i] = (qtb[i] - tail) / r[(i, i)];
    }
    Ok(LinearSolution {
        p0: theta.fixed_rows::<3>(0).into_owned(),
        v0: theta.fixed_rows::<3>(3).into_owned(),
        condition,
    })
}

/// Two unit vectors completing unit `d` to an orthonormal basis.
fn orthonormal_complement(d: &Vector3<f64>) -> [Vector3<f64>; 2] {
    // Cross with the axis least aligned with d: never near-parallel.
    let a = d.abs();
    let axis = if a.x <= a.y && a.x <= a.z {
        Vector3::x()
    } else if a.y <= a.z {
        Vector3::y()
    } else {
        Vector3::z()
    };
    let u1 = d.cross(&axis).normalize();
    [u1, d.cross(&u1)]
}

/// Folds the row (a, b) into the triangular factor (R, Qᵀb) by Givens rotations.
fn givens_fold(r: &mut Matrix6<f64>, qtb: &mut Vector6<f64>, mut a: RowVector6<f64>, mut b: f64) {
    for i in 0..6 {
        if a[i] == 0.0 {
            continue;
        }
        // Entries are bounded far from overflow (unit rows, bounded weights and times):
        // plain √(x² + y²), several times cheaper than `hypot`.
        let rho = libm::sqrt(r[(i, i)] * r[(i, i)] + a[i] * a[i]);
        let (c, s) = (r[(i, i)] / rho, a[i] / rho);
        for j in i..6 {
            let (x, y) = (r[(i, j)], a[j]);
            r[(i, j)] = c * x + s * y;
            a[j] = c * y - s * x;
        }
        let (x, y) = (qtb[i], b);
        qtb[i] = c * x + s * y;
        b = c * y - s * x;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Matrix6x1;

    #[test]
    fn givens_factor_reproduces_the_normal_equations() {
        let rows = [
            [1.0, 2.0, 0.0, -1.0, 0.5, 3.0, 1.0],
            [0.0, 1.0, 4.0, 2.0, -2.0, 1.0, -1.0],
            [3.0, -1.0, 1.0, 0.0, 1.0, 2.0, 0.5],
            [1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 2.0],
            [-2.0, 0.0, 1.0, 3.0, 0.0, -1.0, 0.0],
            [0.5, 0.5, -1.0, 1.0, 2.0, 0.0, 1.5],
            [1.0, -3.0, 2.0, 0.0, 1.0, 1.0, -0.5],
        ];
        let (mut r, mut qtb) = (Matrix6::zeros(), Vector6::zeros());
        let (mut ata, mut atb) = (Matrix6::zeros(), Matrix6x1::zeros());
        for row in rows {
            let a = RowVector6::from_row_slice(&row[..6]);
            givens_fold(&mut r, &mut qtb, a, row[6]);
            ata += a.transpose() * a;
            atb += a.transpose() * row[6];
        }
        assert!((r.transpose() * r - ata).norm() < 1e-12 * ata.norm());
        assert!((r.transpose() * qtb - atb).norm() < 1e-12 * atb.norm());
        assert!(r.lower_triangle().iter().enumerate().all(|(k, x)| k % 7 == 0 || *x == 0.0));
    }

    #[test]
    fn complement_is_orthonormal_for_every_axis() {
        for d in [
            Vector3::x(),
            Vector3::y(),
            Vector3::z(),
            Vector3::new(0.0, 0.6, 0.8),
            Vector3::new(1.0, -2.0, 0.5).normalize(),
        ] {
            let [u1, u2] = orthonormal_complement(&d);
            for (a, b) in [(u1, d), (u2, d), (u1, u2)] {
                assert!(a.dot(&b).abs() < 1e-15);
            }
            assert!((u1.norm() - 1.0).abs() < 1e-15 && (u2.norm() - 1.0).abs() < 1e-15);
        }
    }
}
