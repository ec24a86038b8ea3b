//! Estimator benchmarks (`cargo bench -p firmware`): linear initialization, one LM
//! iteration and a full warm-started refinement at n = 40…512, and the
//! `levenberg-marquardt` crate on the same problems in the same run.

#[path = "../tests/support/mod.rs"]
mod support;

use std::hint::black_box;

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use firmware::config::EstimatorConfig;
use firmware::estimate::{
    self, BallModel, LevenbergMarquardt, ObservationBuffer, Params, SliceOutcome, linear_initialization,
};
use support::{FOCAL_PX, ReferenceProblem, Scene};

const SIGMA: f64 = 0.5 / FOCAL_PX;
const SIZES: [usize; 4] = [40, 128, 256, 512];

/// A warm start: the solution on all but the last 5 % of the sightings.
fn warm_start(config: &EstimatorConfig, obs: &[firmware::estimate::Observation]) -> Params {
    let head = obs.len() - obs.len() / 20;
    estimate::solve(config, &obs[..head], None).expect("solvable").params
}

fn estimator(c: &mut Criterion) {
    // The crate solves the paper's six-parameter problem: k_d fixed for both.
    let mut config = EstimatorConfig::default();
    config.lm.estimate_drag = false;
    let model = BallModel::new(&config).unwrap();
    eprintln!(
        "size_of: ObservationBuffer<512> = {} B, LevenbergMarquardt = {} B, BallModel = {} B",
        size_of::<ObservationBuffer<512>>(),
        size_of::<LevenbergMarquardt>(),
        size_of::<BallModel>()
    );

    let obs40 = Scene::paper_like(40, support::paper_kd()).noisy(SIGMA, 1);
    c.bench_function("linear_init/n=40", |b| {
        b.iter(|| linear_initialization(black_box(&config), black_box(&obs40)).unwrap())
    });

    let mut iteration = c.benchmark_group("lm_iteration");
    for n in SIZES {
        let obs = Scene::paper_like_dense(n).noisy(SIGMA, n as u64);
        let mut lm = LevenbergMarquardt::new();
        lm.start(warm_start(&config, &obs), n);
        lm.iterate(&model, &config, &obs).unwrap(); // the evaluation at the start point
        iteration.bench_with_input(BenchmarkId::new("ours", n), &obs, |b, obs| {
            b.iter(|| {
                let mut slice = lm.clone();
                black_box(slice.iterate(&model, &config, black_box(obs)).unwrap())
            })
        });
    }
    iteration.finish();

    let mut refine = c.benchmark_group("lm_refine_warm");
    for n in SIZES {
        let obs = Scene::paper_like_dense(n).noisy(SIGMA, n as u64);
        let start = warm_start(&config, &obs);
        let ours = estimate::solve(&config, &obs, Some(&start)).unwrap();
        let problem = ReferenceProblem { model, config, observations: &obs, theta: start };
        let (_, report) = levenberg_marquardt::LevenbergMarquardt::new().minimize(problem);
        eprintln!(
            "n = {n}: ours {} passes ({:?}), crate {} evaluations ({:?})",
            ours.iterations, ours.termination, report.number_of_evaluations, report.termination
        );
        refine.bench_with_input(BenchmarkId::new("ours", n), &obs, |b, obs| {
            b.iter(|| {
                let mut lm = LevenbergMarquardt::new();
                lm.start(start, obs.len());
                loop {
                    if let SliceOutcome::Finished(e) = lm.iterate(&model, &config, black_box(obs)).unwrap() {
                        break black_box(e);
                    }
                }
            })
        });
        refine.bench_with_input(BenchmarkId::new("levenberg-marquardt crate", n), &obs, |b, obs| {
            b.iter(|| {
                let problem = ReferenceProblem { model, config, observations: black_box(obs), theta: start };
                black_box(levenberg_marquardt::LevenbergMarquardt::new().minimize(problem))
            })
        });
    }
    refine.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(30).measurement_time(std::time::Duration::from_secs(2));
    targets = estimator
}
criterion_main!(benches);
