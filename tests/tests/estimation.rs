//! The estimator against host-sim's world, which is written apart from it and richer:
//! each throw draws its own drag coefficient (c_w uniform in 0.45 ± 15 %), while the
//! estimator knows only the nominal value. A covariance is only useful if it is honest
//! there: the mean normalized estimation error squared (NEES) over many throws must lie
//! in its χ² interval.

use firmware::config::EstimatorConfig;
use firmware::estimate::{self, BallEstimate};
use host_sim::world::scenario::Scenario;
use nalgebra::Vector6;

const THROWS: u64 = 200;

/// NEES of an estimate of (p0, v0) against the scenario's truth.
fn nees(scenario: &Scenario, e: &BallEstimate) -> f64 {
    let t = &scenario.truth;
    let err = e.params.fixed_rows::<6>(0) - Vector6::new(t.p.x, t.p.y, t.p.z, t.v.x, t.v.y, t.v.z);
    (err.transpose() * e.covariance_p0_v0().try_inverse().expect("covariance invertible") * err)[0]
}

/// Mean NEES and mean position error (m) over `THROWS` seeded throws, from the first
/// `n` sightings of each.
fn campaign(config: &EstimatorConfig, n: usize) -> (f64, f64) {
    let (nees_sum, err_sum) = (0..THROWS)
        .map(|seed| {
            let scenario = Scenario::simulate(seed);
            let e = estimate::solve(config, &scenario.observations[..n], None).expect("solvable throw");
            (nees(&scenario, &e), (e.p0() - scenario.truth.p).norm())
        })
        .fold((0.0, 0.0), |(a, b), (x, y)| (a + x, b + y));
    (nees_sum / THROWS as f64, err_sum / THROWS as f64)
}

/// The 99 % interval of the mean of `THROWS` χ²(6) variables (Wilson–Hilferty).
fn interval() -> (f64, f64) {
    let k = 6.0 * THROWS as f64;
    let a = 2.0 / (9.0 * k);
    let q = |z: f64| k * (1.0 - a + z * a.sqrt()).powi(3) / THROWS as f64;
    (q(-2.5758), q(2.5758))
}

#[test]
fn the_default_estimator_is_consistent_when_drag_varies_from_throw_to_throw() {
    let (lo, hi) = interval();
    let config = EstimatorConfig::default();
    for n in [40, 80, 117] {
        let (m, err) = campaign(&config, n);
        println!(
            "k_d estimated, n = {n}: mean NEES {m:.2} (99 % interval [{lo:.2}, {hi:.2}]), mean |Δp0| {err:.4} m"
        );
        assert!(lo <= m && m <= hi, "n = {n}: mean NEES {m:.2} outside [{lo:.2}, {hi:.2}]");
    }
}

#[test]
fn with_drag_fixed_the_covariance_is_overconfident() {
    // The paper's estimator, k_d fixed at the nominal value: why the default estimates it.
    let mut config = EstimatorConfig::default();
    config.lm.estimate_drag = false;
    let hi = interval().1;
    let mut previous = 0.0;
    for n in [40, 80, 117] {
        let (m, err) = campaign(&config, n);
        println!("k_d fixed, n = {n}: mean NEES {m:.1}, mean |Δp0| {err:.4} m");
        // Overconfident from the first estimate on, and more so with every sighting: the
        // covariance shrinks while the unmodelled drag's bias does not.
        assert!(
            m > hi && m > previous,
            "n = {n}: mean NEES {m:.1} (99 % bound {hi:.2}, before {previous:.1})"
        );
        previous = m;
    }
    assert!(previous > 10.0 * hi, "at n = 117: mean NEES {previous:.1}");
}
