//! The trajectory estimator against independent expectations: exact recovery on
//! noise-free data, statistical efficiency against the Cramér–Rao bound, agreement with
//! the `levenberg-marquardt` crate, bounded work, and typed errors on bad input.

#[path = "support/mod.rs"]
mod support;

use firmware::config::{EstimatorConfig, RobustLoss};
use firmware::estimate::{
    self, BallEstimate, BallModel, EstimateError, LevenbergMarquardt, Observation, ObservationBuffer,
    SliceOutcome, Termination, linear_initialization,
};
use nalgebra::{Vector2, Vector3, Vector6};
use support::{FOCAL_PX, ReferenceProblem, Scene, paper_kd};

/// σ = 0.5 px at f = 400 px, in normalized units.
const SIGMA: f64 = 0.5 / FOCAL_PX;

fn p0v0(e: &BallEstimate) -> Vector6<f64> {
    e.params.fixed_rows::<6>(0).into_owned()
}

fn truth6(scene: &Scene) -> Vector6<f64> {
    scene.truth.fixed_rows::<6>(0).into_owned()
}

#[test]
fn linear_init_is_exact_on_drag_free_data() {
    let mut config = EstimatorConfig {
        ball: firmware::config::BallConfig { drag_coefficient: 0.0, ..Default::default() },
        ..Default::default()
    };
    config.lm.estimate_drag = false;
    // Thrown straight at a static camera, depth is ambiguous: the check must say so.
    let degenerate = Scene::static_camera_on_the_ball_path(40);
    assert!(matches!(
        linear_initialization(&config, &degenerate.clean),
        Err(EstimateError::IllConditioned { .. })
    ));
    for (name, scene) in [
        ("paper-like", Scene::paper_like(40, 0.0)),
        ("rays without world-x component", Scene::rays_without_x(40, 0.0)),
        ("static camera", Scene::static_camera(40, 0.0)),
    ] {
        if name.starts_with("rays") {
            assert!(scene.clean.iter().all(|o| o.ray().x.abs() < 1e-12), "scene must have x-free rays");
        }
        let lin = linear_initialization(&config, &scene.clean).unwrap();
        let err_p = (lin.p0 - scene.truth.fixed_rows::<3>(0)).norm();
        let err_v = (lin.v0 - scene.truth.fixed_rows::<3>(3)).norm();
        assert!(
            err_p <= 1e-6 && err_v <= 1e-6,
            "{name}: |Δp0| = {err_p:e} m, |Δv0| = {err_v:e} m/s, condition {:e}",
            lin.condition
        );
    }
}

#[test]
fn reweighting_removes_most_of_the_drag_bias_of_the_linear_start() {
    // The paper's drag-free linear fit is biased by decimetres over a full second of
    // flight; the drag-corrected, depth-weighted passes must remove most of that.
    let scene = Scene::paper_like(130, paper_kd());
    let obs = scene.noisy(SIGMA, 5);
    let error = |passes| {
        let mut config = EstimatorConfig::default();
        config.linear.reweighting_passes = passes;
        let lin = linear_initialization(&config, &obs).unwrap();
        (lin.p0 - scene.truth.fixed_rows::<3>(0)).norm()
    };
    let (paper, reweighted) = (error(0), error(EstimatorConfig::default().linear.reweighting_passes));
    println!("linear start |Δp0|: drag-free {paper:.4} m, reweighted {reweighted:.4} m");
    assert!(reweighted < paper / 4.0, "{reweighted} vs {paper}");
}

#[test]
fn lm_recovers_the_truth_from_noise_free_data_with_drag() {
    let config = EstimatorConfig::default();
    for (name, scene) in [
        ("paper-like n=40", Scene::paper_like(40, paper_kd())),
        ("paper-like n=130", Scene::paper_like(130, paper_kd())),
        ("rays without world-x component", Scene::rays_without_x(60, paper_kd())),
        ("static camera", Scene::static_camera(130, paper_kd())),
    ] {
        let e = estimate::solve(&config, &scene.clean, None).unwrap();
        let err = p0v0(&e) - truth6(&scene);
        assert!(
            err.amax() <= 1e-6,
            "{name}: error {err:?} after {} iterations ({:?})",
            e.iterations,
            e.termination
        );
        assert!(e.residual_rms < 1e-9, "{name}: residual {}", e.residual_rms);
    }
}

/// Wilson–Hilferty quantile of χ²(k).
fn chi2_quantile(k: f64, z: f64) -> f64 {
    let a = 2.0 / (9.0 * k);
    k * (1.0 - a + z * a.sqrt()).powi(3)
}

/// The estimator with the drag factor known, as the truth's.
fn known_drag() -> EstimatorConfig {
    let mut config = EstimatorConfig::default();
    config.lm.estimate_drag = false;
    config
}

/// RMS error per component within 1.25 √CRB, and the mean NEES inside its 99 % interval
/// (`nees_lower_bound`) or only below its upper end.
fn efficiency_at(n: usize, config: EstimatorConfig, nees_lower_bound: bool) {
    const RUNS: u64 = 200;
    let scene = Scene::paper_like(n, paper_kd());
    let kd_prior_sigma = config.lm.drag_prior_relative_sigma * paper_kd();
    let crb = scene.cramer_rao_bound(SIGMA, config.lm.estimate_drag.then_some(kd_prior_sigma));
    let truth = truth6(&scene);
    let mut sq = Vector6::zeros();
    let mut nees = 0.0;
    for seed in 0..RUNS {
        let obs = scene.noisy(SIGMA, 1000 * n as u64 + seed);
        let e = estimate::solve(&config, &obs, None).unwrap();
        let err = p0v0(&e) - truth;
        sq += err.component_mul(&err);
        nees += (err.transpose() * e.covariance_p0_v0().try_inverse().unwrap() * err)[0];
    }
    let rms = (sq / RUNS as f64).map(f64::sqrt);
    for i in 0..6 {
        let bound = 1.25 * crb[(i, i)].sqrt();
        assert!(rms[i] <= bound, "n = {n}, component {i}: RMS {:.3e} > 1.25 √CRB = {bound:.3e}", rms[i]);
    }
    let mean_nees = nees / RUNS as f64;
    let k = 6.0 * RUNS as f64;
    let (lo, hi) = (chi2_quantile(k, -2.5758) / RUNS as f64, chi2_quantile(k, 2.5758) / RUNS as f64);
    assert!(
        (!nees_lower_bound || lo <= mean_nees) && mean_nees <= hi,
        "n = {n}: mean NEES {mean_nees:.3} outside [{lo:.3}, {hi:.3}]"
    );
}

#[test]
fn efficient_at_the_end_of_the_baseline() {
    efficiency_at(40, known_drag(), true);
}

#[test]
fn efficient_over_a_full_second() {
    efficiency_at(130, known_drag(), true);
}

/// With k_d estimated under its prior, the bound is the 7-parameter one with the prior's
/// information added, marginalized to (p0, v0). Here the true k_d is the prior's mean, so
/// the covariance (which allows for any k_d the prior admits) may only be conservative;
/// its consistency over drag drawn as the world draws it is `tests/estimation.rs`'s.
#[test]
fn efficient_with_drag_estimated_under_its_prior() {
    efficiency_at(40, EstimatorConfig::default(), false);
    efficiency_at(130, EstimatorConfig::default(), false);
}

#[test]
fn same_minimum_as_the_levenberg_marquardt_crate() {
    // The reference problem is the paper's six parameters.
    let config = known_drag();
    let model = BallModel::new(&config).unwrap();
    // The paper's camera sees 140 sightings at most; 256 come from a faster one.
    let scenes = [(40, 1), (40, 2), (130, 3), (130, 4), (256, 5)].map(|(n, seed)| {
        (n, seed, if n <= 140 { Scene::paper_like(n, paper_kd()) } else { Scene::paper_like_dense(n) })
    });
    for (n, seed, scene) in scenes {
        let obs = scene.noisy(SIGMA, seed);
        assert_eq!(obs.len(), n);
        let ours = estimate::solve(&config, &obs, None).unwrap();
        let start = linear_initialization(&config, &obs).unwrap().params(&config);
        let problem = ReferenceProblem { model, config, observations: &obs, theta: start };
        let (solved, report) = levenberg_marquardt::LevenbergMarquardt::new().minimize(problem);
        assert!(report.termination.was_successful(), "crate: {:?}", report.termination);
        let diff = p0v0(&ours) - solved.theta.fixed_rows::<6>(0);
        assert!(diff.amax() <= 1e-6, "n = {n}: ours vs crate differ by {diff:?}");
    }
}

#[test]
fn warm_start_reaches_the_cold_minimum() {
    let config = EstimatorConfig::default();
    let scene = Scene::paper_like(130, paper_kd());
    let obs = scene.noisy(SIGMA, 77);
    let early = estimate::solve(&config, &obs[..125], None).unwrap();
    let cold = estimate::solve(&config, &obs, None).unwrap();
    let warm = estimate::solve(&config, &obs, Some(&early.params)).unwrap();
    // The same minimum, to the standard of the crate comparison.
    let diff = (p0v0(&cold) - p0v0(&warm)).amax();
    assert!(diff <= 1e-6, "{diff:e}");
    assert!(warm.iterations <= cold.iterations, "warm {} vs cold {}", warm.iterations, cold.iterations);
    // Started at its own minimum, a run only confirms it: one evaluation, one flat step.
    let again = estimate::solve(&config, &obs, Some(&cold.params)).unwrap();
    assert!(again.iterations <= 2, "{} passes at the minimum", again.iterations);
    assert_eq!(again.params, cold.params);
}

#[test]
fn robust_loss_ignores_one_wrong_blob() {
    let scene = Scene::paper_like(60, paper_kd());
    let mut obs = scene.noisy(SIGMA, 5);
    obs[45].s += Vector2::new(60.0, -40.0) / FOCAL_PX; // a distractor 72 px away
    let crb = scene.cramer_rao_bound(SIGMA, None);
    let error = |loss| {
        let mut config = EstimatorConfig::default();
        config.lm.robust_loss = loss;
        // Plain least squares may be dragged so far that the solve fails outright.
        estimate::solve(&config, &obs, None).map_or(f64::INFINITY, |e| {
            (p0v0(&e) - truth6(&scene)).component_div(&crb.diagonal().map(f64::sqrt)).amax()
        })
    };
    let plain = error(RobustLoss::Squared);
    for loss in [RobustLoss::Huber { scale: 2.0 / FOCAL_PX }, RobustLoss::Cauchy { scale: 2.0 / FOCAL_PX }] {
        let robust = error(loss);
        assert!(robust < 4.0, "{loss:?}: {robust:.1} σ_CRB off");
        assert!(robust < plain / 3.0, "{loss:?}: {robust:.1} vs plain {plain:.1} σ_CRB");
        println!("{loss:?}: {robust:.2} σ_CRB, plain: {plain:.2}");
    }
}

#[test]
fn drag_is_estimated_as_a_seventh_parameter() {
    let kd_true = 2.5 * paper_kd();
    let scene = Scene::paper_like(130, kd_true);
    // A ball whose drag is unknown: no prior.
    let mut config = EstimatorConfig::default();
    config.lm.drag_prior_relative_sigma = f64::INFINITY;
    let e = estimate::solve(&config, &scene.clean, None).unwrap();
    assert!((e.params[6] - kd_true).abs() < 1e-6 * kd_true, "k_d {} vs {kd_true}", e.params[6]);
    assert!((p0v0(&e) - truth6(&scene)).amax() < 1e-6);
    assert!(e.covariance[(6, 6)] >= 0.0);
    // With k_d fixed at the wrong value the fit is visibly worse: the 7th parameter matters.
    let fixed = estimate::solve(&known_drag(), &scene.clean, None).unwrap();
    assert!(fixed.residual_rms > 1e3 * e.residual_rms.max(1e-12));
}

#[test]
fn work_is_bounded_by_the_configuration() {
    let scene = Scene::paper_like(130, paper_kd());
    let obs = scene.noisy(SIGMA, 9);
    let mut config = EstimatorConfig::default();
    config.lm.max_iterations = 3;
    let model = BallModel::new(&config).unwrap();
    let start = linear_initialization(&config, &obs).unwrap().params(&config);
    // Slices on a frozen snapshot of 80, while the buffer keeps growing.
    let mut buffer = ObservationBuffer::<512>::new();
    let mut lm = LevenbergMarquardt::new();
    let mut slices = 0;
    let mut fed = 0;
    for o in &obs[..80] {
        buffer.push(*o).unwrap();
        fed += 1;
    }
    lm.start(start, buffer.len());
    let estimate = loop {
        buffer.push(obs[fed]).unwrap();
        fed += 1;
        slices += 1;
        assert!(slices <= 3, "more slices than max_iterations");
        if let SliceOutcome::Finished(e) = lm.iterate(&model, &config, buffer.as_slice()).unwrap() {
            break e;
        }
    };
    assert_eq!(estimate.iterations, slices);
    assert!(estimate.iterations <= config.lm.max_iterations);
    assert_eq!(estimate.termination, Termination::MaxIterations);
    assert_eq!(estimate.observations, 80, "the snapshot, not the grown buffer");
}

#[test]
fn bad_input_gets_typed_errors() {
    let config = EstimatorConfig::default();
    let scene = Scene::paper_like(40, paper_kd());
    let obs = scene.clean.clone();
    assert_eq!(
        estimate::solve(&config, &obs[..5], None),
        Err(EstimateError::TooFewObservations { have: 5, need: 6 })
    );
    let mut nan = obs.clone();
    nan[7].c.y = f64::NAN;
    assert!(matches!(
        estimate::solve(&config, &nan, None),
        Err(EstimateError::NonFiniteObservation { index: 7, .. })
    ));
    let mut backwards = obs.clone();
    backwards[9].t_s = 0.0;
    assert!(matches!(
        estimate::solve(&config, &backwards, None),
        Err(EstimateError::OutOfOrder { index: 9, .. })
    ));
    // Every sighting at one instant from one place: depth along the ray is unobservable.
    let same: Vec<Observation> = (0..20).map(|_| obs[0]).collect();
    assert!(matches!(estimate::solve(&config, &same, None), Err(EstimateError::IllConditioned { .. })));
    // A warm start behind the camera.
    let mut behind = scene.truth;
    behind[2] = -5.0;
    behind[5] = 0.0;
    assert!(matches!(estimate::solve(&config, &obs, Some(&behind)), Err(EstimateError::BehindCamera { .. })));
    // An implausible warm start.
    let mut wild = scene.truth;
    wild[3] = 1e6;
    assert!(matches!(estimate::solve(&config, &obs, Some(&wild)), Err(EstimateError::Diverged { .. })));
    // A bad configuration is named before any work.
    let mut bad = EstimatorConfig::default();
    bad.lm.max_iterations = 0;
    assert!(
        matches!(estimate::solve(&bad, &obs, None), Err(EstimateError::Config(e)) if e.field == "estimator.lm.max_iterations")
    );
}

#[test]
fn garbage_never_panics() {
    // Deterministic pseudo-random garbage, including extreme and degenerate values.
    let config = EstimatorConfig::default();
    let specials = [0.0, -0.0, 1e-300, 1e300, -1e300, f64::MAX, f64::MIN_POSITIVE, 1.0, -1.0, 0.5];
    let mut state = 0x2545_f491_4f6c_dd1d_u64;
    let mut next = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        state
    };
    for _ in 0..300 {
        let n = (next() % 30) as usize;
        let mut t = 0.0;
        let obs: Vec<Observation> = (0..n)
            .map(|_| {
                let mut pick = || {
                    let r = next();
                    if r % 3 == 0 {
                        specials[(r >> 8) as usize % specials.len()]
                    } else {
                        ((r >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 10.0
                    }
                };
                t += pick().abs().min(1.0);
                let q = nalgebra::UnitQuaternion::from_euler_angles(pick(), pick(), pick());
                Observation {
                    t_s: t,
                    c: Vector3::new(pick(), pick(), pick()),
                    r: q,
                    s: Vector2::new(pick(), pick()),
                }
            })
            .collect();
        // Any outcome but a panic is acceptable; an Ok must be finite.
        if let Ok(e) = estimate::solve(&config, &obs, None) {
            assert!(e.params.iter().all(|x| x.is_finite()));
        }
    }
}

#[test]
fn estimator_state_fits_its_memory_budget() {
    // DESIGN/issue target: ≤ 64 KiB at capacity 512 (buffer + solver + model).
    let bytes =
        size_of::<ObservationBuffer<512>>() + size_of::<LevenbergMarquardt>() + size_of::<BallModel>();
    assert!(bytes <= 64 * 1024, "{bytes} B");
}
