use super::*;
use firmware::robot::home;
use rand::{RngExt, SeedableRng};

const MS: u64 = 1_000_000;
const SUB: u64 = 250_000;

fn arm(config: &ArmWorldConfig, seed: u64) -> SimArm {
    SimArm::new(config, home(), ChaCha8Rng::seed_from_u64(seed)).unwrap()
}

fn vector(x: [f64; JOINTS]) -> JointVector {
    JointVector::from_column_slice(&x)
}

#[test]
fn defaults_are_the_design_world_and_bad_fields_are_named() {
    let c = ArmWorldConfig::default();
    assert_eq!(c.validate(), Ok(()));
    assert_eq!(
        (c.velocity_lag_s, c.command_delay_s, c.command_jitter_s, c.state_age_s),
        (0.015, 0.006, 0.001, 0.003)
    );
    assert_eq!((c.link_translation_error_m, c.link_rotation_error_deg), (0.001, 0.1));
    let l = JointLimits::smart_six_on_track();
    assert_eq!((c.velocity_max, c.acceleration_max), (l.velocity_max, l.acceleration_max));
    let bad = |f: &dyn Fn(&mut ArmWorldConfig)| {
        let mut c = ArmWorldConfig::default();
        f(&mut c);
        c.validate().unwrap_err().field
    };
    assert_eq!(bad(&|c| c.velocity_lag_s = 0.0), "velocity_lag_s");
    assert_eq!(bad(&|c| c.command_delay_s = f64::NAN), "command_delay_s");
    assert_eq!(bad(&|c| c.command_jitter_s = 0.007), "command_jitter_s");
    assert_eq!(bad(&|c| c.state_age_s = -1e-3), "state_age_s");
    assert_eq!(bad(&|c| c.link_rotation_error_deg = f64::INFINITY), "link_rotation_error_deg");
    assert_eq!(bad(&|c| c.substep_s = 0.0), "substep_s");
    assert_eq!(bad(&|c| c.watchdog_s = 0.0), "watchdog_s");
    assert_eq!(bad(&|c| c.position_max[3] = -3.0), "position_min");
    assert_eq!(bad(&|c| c.acceleration_max[6] = 0.0), "acceleration_max");
    // TOML: missing fields take the defaults, unknown ones are refused.
    let partial: ArmWorldConfig = toml::from_str("velocity_lag_s = 0.02").unwrap();
    assert_eq!(partial, ArmWorldConfig { velocity_lag_s: 0.02, ..c });
    assert!(toml::from_str::<ArmWorldConfig>("lag = 0.02").is_err());
    let text = toml::to_string(&c).unwrap();
    assert_eq!(toml::from_str::<ArmWorldConfig>(&text).unwrap(), c);
}

#[test]
fn bad_poses_and_commands_are_refused_by_name() {
    let c = ArmWorldConfig::default();
    let mut q0 = home();
    q0[3] = 0.5; // joint 3 allows −2.967 … 0
    let e = SimArm::new(&c, q0, ChaCha8Rng::seed_from_u64(0)).unwrap_err();
    assert_eq!(e.field, "q0[3]");
    q0[3] = f64::NAN;
    assert_eq!(SimArm::new(&c, q0, ChaCha8Rng::seed_from_u64(0)).unwrap_err().field, "q0[3]");
    let mut a = arm(&c, 0);
    let mut v = JointVector::zeros();
    v[5] = f64::INFINITY;
    assert_eq!(a.command(0, home(), v).unwrap_err().field, "qdot_ff[5]");
    assert_eq!(a.command(0, v, JointVector::zeros()).unwrap_err().field, "q_target[5]");
    a.advance_to(100 * MS);
    assert_eq!(a.q(), home());
    assert!(a.in_safe_stop());
}

#[test]
fn the_velocity_step_response_is_the_first_order_lag() {
    // No position loop and no jitter: q̇ = v (1 − e^(−t/τ)), q = v (t − τ (1 − e^(−t/τ))).
    let c = ArmWorldConfig {
        position_gain_per_s: 0.0,
        command_jitter_s: 0.0,
        watchdog_s: 1.0,
        ..Default::default()
    };
    let mut a = arm(&c, 1);
    // Every joint within its acceleration limit: v/τ < a_max.
    let v = vector([0.04, 0.15, -0.15, 0.2, 0.4, -0.4, 0.5]);
    let q0 = a.q();
    a.command(0, q0, v).unwrap();
    let tau = c.velocity_lag_s;
    for k in 0..400u64 {
        let t_ns = 6 * MS + k * SUB;
        a.advance_to(t_ns);
        let t = (k * SUB) as f64 * 1e-9;
        let e = libm::exp(-t / tau);
        for i in 0..JOINTS {
            let qdot = v[i] * (1.0 - e);
            let q = q0[i] + v[i] * (t - tau * (1.0 - e));
            assert!((a.qdot()[i] - qdot).abs() < 1e-12, "q̇{i} at {t}: {} vs {qdot}", a.qdot()[i]);
            // The trapezoid rule's error, Σ dt³/12 |q⃛| ≤ t dt² v / (12 τ²).
            let bound = 1e-12 + t * 2.5e-4 * 2.5e-4 * v[i].abs() / (12.0 * tau * tau);
            assert!((a.q()[i] - q).abs() <= bound, "q{i} at {t}: {} vs {q}", a.q()[i]);
        }
    }
}

#[test]
fn the_position_loop_follows_a_ramp_without_lag_and_corrects_an_offset() {
    let c = ArmWorldConfig { command_jitter_s: 0.0, ..Default::default() };
    let mut a = arm(&c, 2);
    let q0 = a.q();
    let v = vector([0.05, 0.1, 0.0, -0.1, 0.0, 0.2, 0.0]);
    let offset = vector([0.01, 0.0, 0.02, 0.0, -0.02, 0.0, 0.03]);
    // A 2 ms stream of setpoints along q0 + offset + v t.
    for tick in 0..200u64 {
        let t = tick * 2 * MS;
        a.command(t, q0 + offset + v * (t as f64 * 1e-9), v).unwrap();
        a.advance_to(t + 2 * MS);
    }
    // The drives act on the stream ≈6 ms late.
    let t = a.now_ns() as f64 * 1e-9 - c.command_delay_s;
    let want = q0 + offset + v * t;
    assert!((a.q() - want).amax() < 1e-5, "{}", (a.q() - want).transpose());
    assert!((a.qdot() - v).amax() < 1e-4);
    assert_eq!(a.limit_hits(), 0);
}

#[test]
fn a_command_acts_within_its_delay_and_jitter_and_in_order() {
    let c = ArmWorldConfig::default();
    let (lo, hi) = (5 * MS, 7 * MS);
    let mut acts = Vec::new();
    for seed in 0..100 {
        let mut a = arm(&c, seed);
        let mut v = JointVector::zeros();
        v[1] = 0.3;
        let sent = 3 * MS + seed * 17_000;
        a.command(sent, a.q(), v).unwrap();
        acts.push(a.pending[0].act_ns - sent);
        a.advance_to(sent + lo);
        assert_eq!(a.qdot(), JointVector::zeros(), "seed {seed}: moved before t + delay − jitter");
        a.advance_to(sent + hi + SUB);
        assert!(a.qdot()[1] > 0.0, "seed {seed}: still at rest after t + delay + jitter");
    }
    // The jitter spreads over its whole range.
    assert!(acts.iter().all(|d| (lo..=hi).contains(d)));
    assert!(*acts.iter().min().unwrap() < lo + MS / 5 && *acts.iter().max().unwrap() > hi - MS / 5);
    // Commands 0.1 ms apart (closer than the jitter) still act in order.
    let mut a = arm(&c, 7);
    for k in 0..200 {
        a.command(k * 100_000, a.q(), JointVector::zeros()).unwrap();
    }
    assert!(a.pending.iter().zip(a.pending.iter().skip(1)).all(|(x, y)| x.act_ns <= y.act_ns));
}

#[test]
fn acceleration_velocity_and_position_limits_hold_over_random_commands() {
    let c = ArmWorldConfig::default();
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut a = arm(&c, 3);
    let dt = SUB as f64 * 1e-9;
    let mut t = 0;
    let mut braked = false;
    let (mut q_target, mut ff) = (a.q(), JointVector::zeros());
    for tick in 0..3000u64 {
        // Now and then (≈ every 60 ms) a new goal, partly beyond the stops, and a new
        // feed-forward up to twice the speed limits.
        if rng.random::<f64>() < 1.0 / 30.0 {
            q_target = JointVector::from_fn(|i, _| {
                let (lo, hi) = (c.position_min[i], c.position_max[i]);
                uniform(&mut rng, lo - 0.2 * (hi - lo), hi + 0.2 * (hi - lo))
            });
            ff = JointVector::from_fn(|i, _| {
                if rng.random::<f64>() < 0.5 { 0.0 } else { uniform(&mut rng, -2.0, 2.0) * c.velocity_max[i] }
            });
        }
        // Now and then a silence longer than the watchdog.
        if tick % 500 != 499 {
            a.command(t, q_target, ff).unwrap();
        }
        let next = t + 2 * MS + if tick % 500 == 499 { 80 * MS } else { 0 };
        while t < next {
            let (v0, hits0) = (a.qdot(), a.limit_hits_by_joint());
            t += SUB;
            a.advance_to(t);
            braked |= a.in_safe_stop() && a.qdot() != JointVector::zeros();
            for i in 0..JOINTS {
                let dv = (a.qdot()[i] - v0[i]).abs();
                // A hard stop zeroes the velocity at once; everywhere else the limits hold.
                if a.limit_hits_by_joint()[i] == hits0[i] && !(a.at_stop[i] && a.qdot()[i] == 0.0) {
                    assert!(dv <= c.acceleration_max[i] * dt * (1.0 + 1e-12), "joint {i} at {t}: Δq̇ {dv}");
                }
                assert!(a.qdot()[i].abs() <= c.velocity_max[i], "joint {i} at {t}");
                assert!((c.position_min[i]..=c.position_max[i]).contains(&a.q()[i]));
            }
        }
    }
    assert!(a.limit_hits() > 0, "the sequence should reach the stops");
    assert!(braked, "the sequence should trip the watchdog while moving");
}

#[test]
fn without_commands_the_drives_brake_at_their_acceleration_limit() {
    let c = ArmWorldConfig { command_jitter_s: 0.0, ..Default::default() };
    let mut a = arm(&c, 4);
    let mut v = JointVector::zeros();
    v[1] = 0.1;
    let q0 = a.q();
    for tick in 0..100u64 {
        let t = tick * 2 * MS;
        a.command(t, q0 + v * (t as f64 * 1e-9), v).unwrap();
        a.advance_to(t + 2 * MS);
    }
    // The last command (sent at 198 ms) acts at 204 ms; the watchdog trips at 254 ms.
    a.advance_to(254 * MS - SUB);
    assert!(!a.in_safe_stop());
    a.advance_to(254 * MS);
    assert!(a.in_safe_stop());
    let v0 = a.qdot()[1];
    assert!((v0 - 0.1).abs() < 1e-3, "{v0}");
    a.advance_to(259 * MS);
    assert!(a.in_safe_stop());
    assert!((a.qdot()[1] - (v0 - 12.0 * 0.005)).abs() < 1e-9, "{}", a.qdot()[1]);
    // At rest after v0 / a_max ≈ 8.3 ms, and it stays there.
    a.advance_to(254 * MS + 8 * MS);
    assert!(a.qdot()[1] > 0.0);
    a.advance_to(254 * MS + 9 * MS);
    assert_eq!(a.qdot()[1], 0.0);
    let q = a.q();
    a.advance_to(400 * MS);
    assert_eq!(a.q(), q);
}

#[test]
fn a_hard_stop_zeroes_the_velocity_and_counts_one_hit() {
    let c = ArmWorldConfig::default();
    let mut a = arm(&c, 5);
    // Joint 3's upper stop is 0 rad; drive past it.
    let mut target = a.q();
    target[3] = 1.0;
    for tick in 0..600u64 {
        a.command(tick * 2 * MS, target, JointVector::zeros()).unwrap();
        a.advance_to((tick + 1) * 2 * MS);
    }
    assert_eq!(a.q()[3], 0.0);
    assert_eq!(a.qdot()[3], 0.0);
    assert_eq!(a.limit_hits_by_joint(), [0, 0, 0, 1, 0, 0, 0]);
}

#[test]
fn the_reported_state_is_the_truth_of_three_ms_before() {
    let c = ArmWorldConfig::default();
    let mut rng = ChaCha8Rng::seed_from_u64(12);
    let mut a = arm(&c, 6);
    let mut truth = vec![(0u64, a.q(), a.qdot())];
    for tick in 1..300u64 {
        let t = tick * 2 * MS;
        let ff = JointVector::from_fn(|i, _| uniform(&mut rng, -0.3, 0.3) * c.velocity_max[i]);
        a.command(t - 2 * MS, a.reported_state().q, ff).unwrap();
        // Truth at 1 ms and 2 ms marks: the report at t names t − 3 ms.
        a.advance_to(t - MS);
        truth.push((t - MS, a.q(), a.qdot()));
        a.advance_to(t);
        truth.push((t, a.q(), a.qdot()));
        let r = a.reported_state();
        assert_eq!(r.stamp_ns, t.saturating_sub(3 * MS));
        let &(_, q, qdot) = truth.iter().find(|s| s.0 == r.stamp_ns).unwrap();
        assert_eq!((r.q, r.qdot), (q, qdot), "at {t}");
        if tick > 10 {
            assert_ne!(r.q, a.q());
        }
    }
    // The ring stays small.
    assert!(a.history.len() <= 3 * MS as usize / SUB as usize + 5, "{}", a.history.len());
}

#[test]
fn the_true_chain_is_off_the_nominal_by_about_the_configured_size() {
    let nominal = smart_six_on_track();
    let c = ArmWorldConfig::default();
    let mut worst: f64 = 0.0;
    for seed in 0..20 {
        let a = arm(&c, seed);
        for (t, n) in a.true_chain().joints.iter().zip(nominal.joints.iter()) {
            let d = n.origin.inverse() * t.origin;
            assert!((d.translation.vector.norm() - 0.001).abs() < 1e-12);
            assert!((d.rotation.angle() - 0.1f64.to_radians()).abs() < 1e-9);
        }
        let (pt, pn) = (a.camera_pose(), nominal.tool_pose(&home()));
        let dp = (pt.translation.vector - pn.translation.vector).norm();
        let dr = (pt.rotation * pn.rotation.inverse()).angle();
        // 7 links of 1 mm and of 0.1° over lever arms of ≈1 m: millimetres, not cm.
        assert!((0.5e-3..15e-3).contains(&dp), "seed {seed}: {dp} m");
        assert!(dr > 1e-4 && dr < 7.0 * 0.1f64.to_radians(), "seed {seed}: {dr} rad");
        worst = worst.max(dp);
    }
    assert!(worst > 2e-3, "{worst}");
    // No error configured: the nominal chain itself.
    let exact = ArmWorldConfig { link_translation_error_m: 0.0, link_rotation_error_deg: 0.0, ..c };
    assert_eq!(arm(&exact, 0).camera_pose(), nominal.tool_pose(&home()));
}

#[test]
fn the_camera_velocity_is_the_derivative_of_its_pose() {
    let c = ArmWorldConfig::default();
    let mut a = arm(&c, 8);
    let v = vector([0.1, 0.2, -0.1, 0.15, 0.3, -0.2, 0.4]);
    a.command(0, a.q(), v).unwrap();
    a.advance_to(100 * MS);
    let (p0, twist) = (a.camera_pose(), a.camera_velocity());
    a.advance_to(100 * MS + 1000);
    let dp = (a.camera_pose().translation.vector - p0.translation.vector) / 1e-6;
    assert!((dp - twist.fixed_rows::<3>(0)).norm() < 1e-4, "{dp} vs {twist}");
}

#[test]
fn a_seed_gives_the_same_motion() {
    let run = |seed| {
        let mut a = arm(&ArmWorldConfig::default(), seed);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        for tick in 0..100u64 {
            let ff = JointVector::from_fn(|_, _| uniform(&mut rng, -0.5, 0.5));
            a.command(tick * 2 * MS, a.q(), ff).unwrap();
            a.advance_to((tick + 1) * 2 * MS);
        }
        (a.q(), a.camera_pose())
    };
    assert_eq!(run(9), run(9));
    assert_ne!(run(9).0, run(10).0);
}
