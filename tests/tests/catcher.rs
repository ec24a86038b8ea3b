//! The catcher end to end against the honest simulated world, through the hal runner:
//! every tick of a campaign within the declared work bounds, results independent of the
//! thread count, and the default prior what the simulator's thrower gives.

use firmware::catcher::{CatcherConfig, WORK_BOUNDS};
use host_sim::campaign::{fit_simulated_prior, run_campaign};
use host_sim::rig::Miss;
use host_sim::world::config::WorldConfig;

const THROWS: u64 = 6;

#[test]
fn a_campaign_stays_within_the_work_bounds_and_ignores_the_thread_count() {
    let (world, firmware) = (WorldConfig::default(), CatcherConfig::default());
    let one = run_campaign(&world, &firmware, 7, THROWS, 1).expect("runs");
    let two = run_campaign(&world, &firmware, 7, THROWS, 2).expect("runs");
    assert_eq!(one.len() as u64, THROWS);
    for (a, b) in one.iter().zip(&two) {
        // The same world and the same firmware decisions, tick for tick.
        assert_eq!(
            (a.caught, a.intercepted, &a.miss, a.ticks, a.estimates),
            (b.caught, b.intercepted, &b.miss, b.ticks, b.estimates)
        );
        assert_eq!(a.phases, b.phases);
        assert_eq!(
            a.final_interception_error_m.map(f64::to_bits),
            b.final_interception_error_m.map(f64::to_bits)
        );
        assert!(a.within_bounds, "throw {}: {:?} beyond {:?}", a.index, a.max_work, WORK_BOUNDS);
        // Every throw is seen and estimated: the rendered ball, the release detector and
        // the estimator work in this world.
        assert_ne!(a.miss, Some(Miss::NeverSeen), "throw {}", a.index);
        assert!(a.estimates > 0, "throw {}: no estimate", a.index);
    }
    // Every throw got an interception point (this seed's throws are all reachable). How
    // near the ball's true path they lie is printed here; the rates are asserted on a
    // larger campaign.
    let mut errors: Vec<f64> = one.iter().filter_map(|r| r.final_interception_error_m).collect();
    assert_eq!(errors.len() as u64, THROWS, "every throw got an interception point");
    errors.sort_by(f64::total_cmp);
    println!("interception point off the true path, m: {errors:.3?}");
}

#[test]
fn a_seeded_campaign_intercepts_its_throws_within_the_joint_limits() {
    // 60 paper-like throws with the default noise, judged by the contact physics: the
    // ball's first contact must be the palm's face, and it must be held through the check
    // move. Issue 14's targets are ≥ 98 % intercepted and ≥ 90 % caught; today this
    // campaign intercepts and catches 50 (83 %: the other 10 meet a fingertip first,
    // `blocked`; docs/catcher.md, "The catch strategy"). The assertions guard what is reached,
    // with a margin of three throws, and that an intercepted ball is not lost.
    let reports = run_campaign(&WorldConfig::default(), &CatcherConfig::default(), 11, 60, 2).expect("runs");
    let summary = host_sim::campaign::Summary::of(&reports);
    println!("{}", summary.line());
    assert!(summary.intercepted >= 47, "{}", summary.line());
    assert!(summary.caught + 3 >= summary.intercepted, "{}", summary.line());
    for r in &reports {
        // Seen, tracked, estimated and executed: no firmware-side miss in this world.
        assert!(matches!(r.miss, None | Some(Miss::Judge(_))), "throw {}: {:?}", r.index, r.miss);
        // On the simulated true joint state: no hard stop was ever touched.
        assert_eq!(r.joint_limit_hits, [0; 7], "throw {}", r.index);
        assert!(r.within_bounds, "throw {}", r.index);
    }
    // The chosen point lies on the ball's true path to within a few cm (the along-path
    // timing error is larger: the intercept error in the summary).
    let mut near: Vec<f64> = reports.iter().filter_map(|r| r.final_interception_error_m).collect();
    near.sort_by(f64::total_cmp);
    assert!(near[near.len() / 2] < 0.02, "median {:.3} m", near[near.len() / 2]);
}

/// Throws the default prior is fitted to (`eyecatch prior`'s default).
const PRIOR_THROWS: u64 = 1000;

#[test]
fn the_default_prior_is_the_simulated_throwers() {
    let (fitted, seen) =
        fit_simulated_prior(&WorldConfig::default(), &CatcherConfig::default(), 1, PRIOR_THROWS)
            .expect("fits");
    assert_eq!(seen, PRIOR_THROWS as usize, "every throw seen");
    // The origin is the firmware's: the whole throw's first sighting, less the lead.
    let (world, firmware) = (WorldConfig::default(), CatcherConfig::default());
    for index in 0..3 {
        let mut trace = Vec::new();
        let recorders = host_sim::rig::Recorders { trace: Some(&mut trace), ..Default::default() };
        let report = host_sim::rig::run_throw_recorded(&world, &firmware, 1, index, recorders).expect("runs");
        let first = trace.iter().find(|o| o.phase == firmware::catcher::Phase::Baseline).expect("seen");
        let d = first.telemetry.detection.expect("a sighting");
        let c = &firmware.catch;
        let origin_s =
            d.t_mid_exposure_ns as f64 * 1e-9 + c.camera_time_offset_ns as f64 * 1e-9 - c.release_lead_s;
        let truth =
            report.truth.iter().min_by(|a, b| (a.t_s - origin_s).abs().total_cmp(&(b.t_s - origin_s).abs()));
        let state = host_sim::rig::state_at_firmware_release(&world, &firmware, 1, index).unwrap().unwrap();
        // Truth is sampled every 0.5 ms: within a quarter step at ≤ 8 m/s.
        assert!((truth.unwrap().ball_p - state.p).norm() < 2e-3, "throw {index}");
    }
    let default = firmware::estimate::ThrowPrior::default();
    for i in 0..6 {
        assert!((fitted.mean[i] - default.mean[i]).abs() <= 1e-4 * fitted.mean[i].abs().max(1e-2));
        for j in 0..6 {
            let (f, d) = (fitted.covariance[i][j], default.covariance[i][j]);
            assert!((f - d).abs() <= 1e-4 * f.abs().max(1e-3), "({i}, {j}): {f} vs {d}");
        }
    }
}

#[test]
fn a_camera_unplugged_mid_throw_brings_the_arm_to_a_safe_stop() {
    let mut world = WorldConfig::default();
    let fail_s = 0.8; // 0.5 s after the release, while tracking
    world.faults.camera_fails_at_s = Some(fail_s);
    world.timing.after_done_s = 0.6; // watch the arm come to rest
    let report = host_sim::rig::run_throw(&world, &CatcherConfig::default(), 1, 0).expect("runs");
    assert_eq!(report.miss, Some(Miss::Fault));
    // The runner names the camera, and its error is the one an unplugged camera gives.
    let failure = report.device_failure.as_ref().expect("no device failure");
    assert_eq!((failure.device.as_str(), failure.kind.as_str()), ("camera", "timeout"));
    let stop = report.phases.iter().find(|(_, p)| p == "SafeStop").expect("a safe stop");
    let stop_s = stop.0 as f64 * firmware::catcher::TICK_S;
    assert!((fail_s..fail_s + 0.01).contains(&stop_s), "stopped at {stop_s} s");
    assert_eq!(report.phases.last().map(|(_, p)| p.as_str()), Some("SafeStop"), "latched");
    // The palm brakes. Commands already sent act for another 6 ± 1 ms and the velocity
    // loops lag by 15 ms, so the arm still speeds up for a few tens of ms; after 0.1 s it
    // is never faster than its peak in those first 0.1 s, and it ends at rest.
    let speeds = |from: f64, to: f64| {
        report.truth.iter().filter(move |s| s.t_s >= from && s.t_s < to).map(|s| s.palm_v.norm())
    };
    let peak = speeds(fail_s, fail_s + 0.1).fold(0.0, f64::max);
    assert!(speeds(fail_s + 0.1, f64::INFINITY).all(|v| v <= peak), "sped up after the fault");
    let after: Vec<f64> = speeds(fail_s + 0.1, f64::INFINITY).collect();
    assert!(*after.last().unwrap() < 1e-3, "still moving: {} m/s", after.last().unwrap());
}

#[test]
fn the_arm_stays_still_while_the_ball_is_held_and_within_its_joint_limits() {
    let world = WorldConfig::default();
    let report = host_sim::rig::run_throw(&world, &CatcherConfig::default(), 1, 1).expect("runs");
    let release_s = world.timing.hold_s;
    let held = report.truth.iter().filter(|s| s.t_s < release_s);
    assert!(held.map(|s| s.palm_v.norm()).fold(0.0, f64::max) < 1e-9, "moved before the release");
    // On the simulated true joint state: no hard stop was ever hit.
    assert_eq!(report.joint_limit_hits, [0; 7]);
}

#[test]
fn a_throw_out_of_reach_is_declined_safely() {
    use host_sim::files::scenario_file::ScenarioThrow;
    // Thrown short, to land 2.5 m in front of the robot: in view all along, out of reach.
    let throw = ScenarioThrow {
        release_position: [0.0, 1.7, 4.5],
        release_velocity: [0.0, 2.85, -2.11],
        spin: None,
        seed: None,
    };
    let scripted = vec![host_sim::world::throw::Scripted { throw: throw.to_throw(), seed: None }];
    let mut world = WorldConfig { scripted, ..WorldConfig::default() };
    world.timing.after_done_s = 0.3;
    let report = host_sim::rig::run_throw(&world, &CatcherConfig::default(), 1, 0).expect("runs");
    assert!(!report.intercepted);
    assert_eq!(report.miss, Some(Miss::OutOfReach), "{:?}", report.phases);
    assert!(report.phases.iter().any(|(_, p)| p == "ReturnHome"), "{:?}", report.phases);
    assert_eq!(report.joint_limit_hits, [0; 7]);
}

#[test]
fn a_ball_lost_from_view_mid_flight_ends_the_throw_and_the_arm_goes_home() {
    let mut world = WorldConfig::default();
    world.faults.ball_occluded_from_s = Some(world.timing.hold_s + 0.45);
    world.timing.after_done_s = 0.3;
    let report = host_sim::rig::run_throw(&world, &CatcherConfig::default(), 1, 0).expect("runs");
    assert_eq!(report.miss, Some(Miss::LostTrack), "{:?}", report.phases);
    let phases: Vec<&str> = report.phases.iter().map(|(_, p)| p.as_str()).collect();
    assert!(phases.contains(&"Done(LostTrack)") && phases.contains(&"ReturnHome"), "{phases:?}");
    assert_eq!(report.joint_limit_hits, [0; 7]);
}

#[test]
fn the_oracle_publishes_the_true_flight_and_only_when_asked() {
    use firmware::estimate::Termination;
    use host_sim::rig::{Recorders, Trace, run_throw_recorded};
    let terminations = |world: &WorldConfig| {
        let mut trace = Trace::new();
        let recorders = Recorders { trace: Some(&mut trace), ..Default::default() };
        let report = run_throw_recorded(world, &CatcherConfig::default(), 1, 0, recorders).expect("runs");
        let published: Vec<Termination> =
            trace.iter().filter_map(|o| o.telemetry.estimate.map(|e| e.termination)).collect();
        (report, published)
    };
    // Without spin, the world's flight is the firmware's model (gravity and quadratic drag,
    // integrated finer): every point chosen from the oracle lies on the true path.
    let mut world = WorldConfig { oracle: true, ..WorldConfig::default() };
    world.throw.spin_max_rev_s = 0.0;
    let (report, published) = terminations(&world);
    assert!(!published.is_empty() && published.iter().all(|t| *t == Termination::Oracle), "{published:?}");
    let error = report.final_interception_error_m.expect("an interception point");
    assert!(error < 2e-3, "the oracle's point is {error} m off the true path");
    // The default world never sees it.
    let (_, published) = terminations(&WorldConfig::default());
    assert!(!published.is_empty() && published.iter().all(|t| *t != Termination::Oracle));
}
