//! Test and benchmark support for the estimator: an independent truth model, paper-like
//! scenes, seeded noise, the Cramér–Rao bound and the `levenberg-marquardt` crate as a
//! reference solver. Shared by `tests/*.rs` and `benches/*.rs` through `#[path]`.
#![allow(dead_code)]

use firmware::config::EstimatorConfig;
use firmware::estimate::ballistics::Sweep;
use firmware::estimate::{BallModel, Observation, Params};
use nalgebra::{
    DMatrix, DVector, Dyn, Matrix3, Matrix6, Owned, Rotation3, U6, UnitQuaternion, Vector2, Vector3, Vector6,
};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Focal length of the paper's camera, px (docs/design.md §5).
pub const FOCAL_PX: f64 = 400.0;
/// Camera frame rate, Hz.
pub const FPS: f64 = 130.0;

/// The ball's true position: drag flight integrated independently of the firmware (its
/// own RK4 on the 6-vector state at a 20× finer step, no sensitivities).
pub fn truth_position(
    p0: &Vector3<f64>,
    v0: &Vector3<f64>,
    kd: f64,
    g: &Vector3<f64>,
    t: f64,
) -> Vector3<f64> {
    const H: f64 = 0.0005;
    let accel = |v: &Vector3<f64>| g - v * (kd * v.norm());
    let (mut p, mut v) = (*p0, *v0);
    let steps = (t / H).floor() as usize;
    let step = |dt: f64, p: &mut Vector3<f64>, v: &mut Vector3<f64>| {
        let (k1p, k1v) = (*v, accel(v));
        let (k2p, k2v) = (*v + k1v * (dt / 2.0), accel(&(*v + k1v * (dt / 2.0))));
        let (k3p, k3v) = (*v + k2v * (dt / 2.0), accel(&(*v + k2v * (dt / 2.0))));
        let (k4p, k4v) = (*v + k3v * dt, accel(&(*v + k3v * dt)));
        *p += (k1p + 2.0 * k2p + 2.0 * k3p + k4p) * (dt / 6.0);
        *v += (k1v + 2.0 * k2v + 2.0 * k3v + k4v) * (dt / 6.0);
    };
    for _ in 0..steps {
        step(H, &mut p, &mut v);
    }
    step(t - steps as f64 * H, &mut p, &mut v);
    p
}

/// Camera-to-world rotation looking from `c` at `target`, image-down as close to world
/// −y as possible (docs/design.md §2).
pub fn look_at(c: &Vector3<f64>, target: &Vector3<f64>) -> UnitQuaternion<f64> {
    let z = (target - c).normalize();
    let down = -Vector3::y();
    let y = (down - z * down.dot(&z)).normalize();
    let x = y.cross(&z);
    UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z])))
}

/// A scene: the true parameters and the camera's path, observations without noise.
#[derive(Clone, Debug)]
pub struct Scene {
    pub truth: Params,
    pub gravity: Vector3<f64>,
    pub clean: Vec<Observation>,
}

/// A camera path: centre at time t.
pub type CameraPath = fn(f64) -> Vector3<f64>;

impl Scene {
    /// `n` sightings at `FPS` of the flight `truth` from a camera on `path` that looks at
    /// `aim(t)` (the ball itself if `None`).
    pub fn new(truth: Params, n: usize, path: CameraPath, aim: Option<Vector3<f64>>) -> Self {
        Self::sampled(truth, n, FPS, path, aim)
    }

    /// As [`Scene::new`], at `fps` sightings per second.
    pub fn sampled(truth: Params, n: usize, fps: f64, path: CameraPath, aim: Option<Vector3<f64>>) -> Self {
        let gravity = EstimatorConfig::default().gravity_m_s2;
        let (p0, v0) = (truth.fixed_rows::<3>(0).into_owned(), truth.fixed_rows::<3>(3).into_owned());
        let clean = (0..n)
            .map(|k| {
                let t_s = k as f64 / fps;
                let p = truth_position(&p0, &v0, truth[6], &gravity, t_s);
                let c = path(t_s);
                let r = look_at(&c, &aim.unwrap_or(p));
                let pc = r.inverse_transform_vector(&(p - c));
                Observation { t_s, c, r, s: Vector2::new(pc.x / pc.z, pc.y / pc.z) }
            })
            .collect();
        Self { truth, gravity, clean }
    }

    /// The paper-like throw: released 4.5 m from the robot at 1.7 m, ~1.1 s to the catch
    /// region near (0, 1, 0.8); the camera runs a 0.30 m baseline along x in 0.35 s, then
    /// tracks toward the catch point, always looking at the ball.
    pub fn paper_like(n: usize, kd: f64) -> Self {
        Self::new(paper_like_truth(kd), n, baseline_then_tracking, None)
    }

    /// The paper-like throw with `n` sightings spread over its first 1.2 s (a faster
    /// camera), for measuring how cost grows with n.
    pub fn paper_like_dense(n: usize) -> Self {
        Self::sampled(paper_like_truth(paper_kd()), n, n as f64 / 1.2, baseline_then_tracking, None)
    }

    /// The same throw seen from a camera that never moves, off the ball's path.
    pub fn static_camera(n: usize, kd: f64) -> Self {
        Self::new(paper_like_truth(kd), n, |_| Vector3::new(0.6, 1.3, 0.5), None)
    }

    /// A static camera at the drag-free aim point: the ball comes straight at it, and its
    /// depth is ambiguous (x(t) = (t − T)(v0 + ½ g (t + T)) has a fixed direction line).
    pub fn static_camera_on_the_ball_path(n: usize) -> Self {
        Self::new(paper_like_truth(0.0), n, |_| Vector3::new(0.0, 1.0, 0.8), None)
    }

    /// A throw in the world y-z plane seen by a camera moving in that plane: no ray has a
    /// world-x component, where the paper's plane pair (8) degenerates.
    pub fn rays_without_x(n: usize, kd: f64) -> Self {
        let mut truth = paper_like_truth(kd);
        truth[0] = 0.0;
        truth[3] = 0.0;
        Self::new(truth, n, |t| Vector3::new(0.0, 1.0, 0.8 + 0.3 * t), None)
    }

    /// Noisy sightings: Gaussian σ (normalized units) on X and Y, from `seed`.
    pub fn noisy(&self, sigma: f64, seed: u64) -> Vec<Observation> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        self.clean
            .iter()
            .map(|o| Observation {
                s: o.s + Vector2::new(gaussian(&mut rng), gaussian(&mut rng)) * sigma,
                ..*o
            })
            .collect()
    }

    /// The reprojection of the truth model for parameters θ = (p0, v0, k_d).
    fn reproject(&self, theta: &Params) -> DVector<f64> {
        let p0 = theta.fixed_rows::<3>(0).into_owned();
        let v0 = theta.fixed_rows::<3>(3).into_owned();
        let mut out = DVector::zeros(2 * self.clean.len());
        for (k, o) in self.clean.iter().enumerate() {
            let p = truth_position(&p0, &v0, theta[6], &self.gravity, o.t_s);
            let pc = o.r.inverse_transform_vector(&(p - o.c));
            out[2 * k] = pc.x / pc.z;
            out[2 * k + 1] = pc.y / pc.z;
        }
        out
    }

    /// The Cramér–Rao bound on (p0, v0) for image noise σ: the inverse Fisher information
    /// JᵀJ/σ², J the central finite-difference Jacobian of the truth model's reprojection
    /// at the truth. With `kd_prior_sigma`, k_d is a 7th unknown with that Gaussian prior
    /// (its information 1/σ_kd² added) and the bound is the (p0, v0) block of the inverse.
    pub fn cramer_rao_bound(&self, sigma: f64, kd_prior_sigma: Option<f64>) -> Matrix6<f64> {
        let unknowns = if kd_prior_sigma.is_some() { 7 } else { 6 };
        let mut jac = DMatrix::zeros(2 * self.clean.len(), unknowns);
        for j in 0..unknowns {
            let h = 1e-6 * (1.0 + self.truth[j].abs());
            let (mut a, mut b) = (self.truth, self.truth);
            a[j] += h;
            b[j] -= h;
            jac.set_column(j, &((self.reproject(&a) - self.reproject(&b)) / (2.0 * h)));
        }
        let mut fim = jac.transpose() * &jac / (sigma * sigma);
        if let Some(s) = kd_prior_sigma {
            fim[(6, 6)] += 1.0 / (s * s);
        }
        let crb = fim.try_inverse().expect("FIM invertible");
        crb.fixed_view::<6, 6>(0, 0).into_owned()
    }
}

/// The paper's ball's drag factor, 1/m.
pub fn paper_kd() -> f64 {
    firmware::config::BallConfig::default().drag_factor_per_m()
}

/// The paper-like throw's parameters with drag factor `kd`.
pub fn paper_like_truth(kd: f64) -> Params {
    // Released at (0.25, 1.7, 4.5), toward (0, 1, 0.8) in ~1.1 s (drag-free aim; drag
    // makes it fall a little short, as a real throw would).
    let t = 1.1;
    let p0 = Vector3::new(0.25, 1.7, 4.5);
    let target = Vector3::new(0.0, 1.0, 0.8);
    let v0 = (target - p0 - Vector3::new(0.0, -9.81, 0.0) * (0.5 * t * t)) / t;
    Params::from_column_slice(&[p0.x, p0.y, p0.z, v0.x, v0.y, v0.z, kd])
}

/// 0.30 m along x in 0.35 s (smooth quintic profile), then 0.2 m toward the thrower and
/// down over the next 0.65 s.
fn baseline_then_tracking(t: f64) -> Vector3<f64> {
    let smooth = |u: f64| {
        let u = u.clamp(0.0, 1.0);
        u * u * u * (10.0 - 15.0 * u + 6.0 * u * u)
    };
    Vector3::new(0.0, 1.0, 0.8)
        + Vector3::new(0.30, 0.0, 0.0) * smooth(t / 0.35)
        + Vector3::new(0.0, -0.1, 0.17) * smooth((t - 0.35) / 0.65)
}

/// A standard normal sample (Box–Muller).
pub fn gaussian(rng: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = 1.0 - rng.random::<f64>();
    let u2: f64 = rng.random::<f64>();
    (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
}

/// The reprojection problem (9) over (p0, v0) for the `levenberg-marquardt` crate, with
/// residuals and Jacobian from the firmware's model.
pub struct ReferenceProblem<'a> {
    pub model: BallModel,
    pub config: EstimatorConfig,
    pub observations: &'a [Observation],
    pub theta: Params,
}

impl ReferenceProblem<'_> {
    fn evaluate(&self) -> Option<(DVector<f64>, DMatrix<f64>)> {
        let n = self.observations.len();
        let (mut r, mut j) = (DVector::zeros(2 * n), DMatrix::zeros(2 * n, 6));
        let mut sweep = Sweep::new(&self.model, &self.theta);
        for (k, o) in self.observations.iter().enumerate() {
            let x = sweep.state_at(o.t_s).ok()?;
            let rt = o.r.to_rotation_matrix().into_inner().transpose();
            let pr = firmware::camera::project(&(rt * (x.p - o.c)), self.config.min_depth_m)?;
            let jk = pr.ds_dp * rt * x.position_jacobian();
            r.fixed_rows_mut::<2>(2 * k).copy_from(&(pr.s - o.s));
            j.fixed_view_mut::<2, 6>(2 * k, 0).copy_from(&jk.fixed_columns::<6>(0));
        }
        Some((r, j))
    }
}

impl levenberg_marquardt::LeastSquaresProblem<f64, Dyn, U6> for ReferenceProblem<'_> {
    type ResidualStorage = Owned<f64, Dyn>;
    type JacobianStorage = Owned<f64, Dyn, U6>;
    type ParameterStorage = Owned<f64, U6>;

    fn set_params(&mut self, x: &Vector6<f64>) {
        self.theta.fixed_rows_mut::<6>(0).copy_from(x);
    }

    fn params(&self) -> Vector6<f64> {
        self.theta.fixed_rows::<6>(0).into_owned()
    }

    fn residuals(&self) -> Option<DVector<f64>> {
        self.evaluate().map(|(r, _)| r)
    }

    fn jacobian(&self) -> Option<nalgebra::OMatrix<f64, Dyn, U6>> {
        self.evaluate().map(|(_, j)| nalgebra::OMatrix::<f64, Dyn, U6>::from_column_slice(j.as_slice()))
    }
}
