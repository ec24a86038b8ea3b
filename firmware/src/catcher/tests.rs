//! Unit tests of the catcher's state machine with synthetic inputs (the end-to-end
//! catches against the simulated world are in the integration tests).

use super::*;

fn arm_at(q: Joints, stamp_ns: u64) -> ArmState {
    ArmState { stamp_ns, q, qdot: Joints::zeros() }
}

fn inputs(tick: u64, arm: Option<ArmState>) -> Inputs<'static> {
    Inputs {
        tick,
        now_ns: tick * TICK_NS,
        arm,
        hand: None,
        frame: None,
        frames_dropped: 0,
        device_fault: false,
        overrun: false,
        transient_errors: 0,
        estop: false,
        oracle: None,
    }
}

#[test]
fn an_oracle_state_that_is_not_finite_stops_the_arm() {
    let config = CatcherConfig::default();
    let mut c = Catcher::new(&config).unwrap();
    let home = config.robot.home();
    let bad = crate::catcher::OracleBall {
        t_ns: 0,
        p: nalgebra::Vector3::new(f64::NAN, 1.0, 2.0),
        v: nalgebra::Vector3::zeros(),
        drag_per_m: 0.01,
    };
    let out = c.tick(&Inputs { oracle: Some(bad), ..inputs(0, Some(arm_at(home, 0))) });
    assert_eq!((out.phase, out.fault), (Phase::SafeStop, Some(Fault::OracleInvalid)));
    let negative_drag = crate::catcher::OracleBall { p: nalgebra::Vector3::zeros(), drag_per_m: -1.0, ..bad };
    assert!(!negative_drag.is_valid());
}

#[test]
fn an_oracle_state_no_model_flight_reaches_stops_the_arm_rather_than_being_skipped() {
    let config = CatcherConfig::default();
    let mut c = Catcher::new(&config).unwrap();
    let home = config.robot.home();
    c.phase = Phase::Baseline; // as after the first sighting at t0 = 0
    // Finite and drag ≥ 0, but 1000 s after t0: beyond the flight model's horizon.
    let far = crate::catcher::OracleBall {
        t_ns: 1_000_000_000_000,
        p: nalgebra::Vector3::new(0.0, 1.5, 3.0),
        v: nalgebra::Vector3::new(0.0, 2.0, -4.0),
        drag_per_m: 0.01,
    };
    assert!(far.is_valid());
    let tick = u64::from(config.catch.publish_period_ticks) - 1; // a publication tick
    let out = c.tick(&Inputs { oracle: Some(far), ..inputs(tick, Some(arm_at(home, tick * TICK_NS))) });
    assert_eq!((out.phase, out.fault), (Phase::SafeStop, Some(Fault::OracleInvalid)));
    assert!(out.telemetry.estimate.is_none(), "nothing published");
}

#[test]
fn once_the_closed_fingers_stop_the_hand_holds_lighter_and_not_before() {
    let config = CatcherConfig::default();
    let h = config.hand;
    let mut c = Catcher::new(&config).unwrap();
    let rest = crate::plan::State { p: Vector3::zeros(), v: Vector3::zeros(), a: Vector3::zeros() };
    let follow = crate::plan::QuinticPath::new(&rest, &rest, 0.1).unwrap();
    c.phase = Phase::Catching;
    c.commit = Some(Commit { contact_ns: 0, close_ns: 0, follow, closed: true, held: false });
    let after = (h.closing_time_s * 1e9) as u64;
    let reading = |stamp_ns: u64, progress: i32| {
        let positions = core::array::from_fn(|i| {
            let (o, k) = (i32::from(h.open[i]), i32::from(h.closed[i]));
            (o + (k - o) * progress / 100) as u16
        });
        HandState { stamp_ns, positions, loads: [0; crate::hand::SERVOS] }
    };
    let tick = |c: &mut Catcher, r: HandState| {
        c.check_inputs(&Inputs {
            hand: Some(r),
            ..inputs(500, Some(arm_at(config.robot.home(), 500 * TICK_NS)))
        });
        c.hand(500 * TICK_NS)
    };
    // Still closing, and stopped too soon after the close to be trusted: no new command.
    assert_eq!(tick(&mut c, reading(after - 20_000_000, 60)), None);
    assert_eq!(tick(&mut c, reading(after - 10_000_000, 60)), None);
    assert_eq!(tick(&mut c, reading(after, 70)), None);
    assert_eq!(tick(&mut c, reading(after + 10_000_000, 80)), None, "moving");
    // Stopped on the ball: the hold, once.
    let stopped = reading(after + 20_000_000, 80);
    assert_eq!(tick(&mut c, stopped), Some(h.hold(&stopped)));
    assert_eq!(tick(&mut c, reading(after + 30_000_000, 80)), None);
    // A reading no AX-12 gives is a fault.
    let mut bad = reading(after + 40_000_000, 80);
    bad.positions[0] = 1024;
    let fault = c.check_inputs(&Inputs { hand: Some(bad), ..inputs(500, None) });
    assert_eq!(fault, Some(Fault::HandStateInvalid));
}

#[test]
fn before_the_first_arm_state_it_commands_nothing_until_the_arm_timeout() {
    let config = CatcherConfig::default();
    let mut c = Catcher::new(&config).unwrap();
    // A real clock starts far from zero.
    let start = 3_600_000_000_000;
    let at = |k: u64| Inputs { now_ns: start + k * TICK_NS, ..inputs(k, None) };
    let grace = config.catch.arm_timeout_ns / TICK_NS;
    for k in 0..=grace {
        let out = c.tick(&at(k));
        assert_eq!((out.arm, out.fault, out.phase), (None, None, Phase::WaitForThrow), "tick {k}");
    }
    assert_eq!(c.tick(&at(grace + 1)).fault, Some(Fault::ArmSilent));
    // With a state in time, it holds it.
    let mut c = Catcher::new(&config).unwrap();
    assert_eq!(c.tick(&at(0)).arm, None);
    let home = config.robot.home();
    let out = c.tick(&Inputs { arm: Some(arm_at(home, start + TICK_NS)), ..at(1) });
    assert_eq!((out.fault, out.arm.map(|a| a.q)), (None, Some(home)));
}

#[test]
fn at_rest_it_holds_still_and_waits() {
    let config = CatcherConfig::default();
    let mut c = Catcher::new(&config).unwrap();
    let home = config.robot.home();
    for k in 0..100 {
        let out = c.tick(&inputs(k, Some(arm_at(home, k * TICK_NS))));
        assert_eq!(out.phase, Phase::WaitForThrow);
        let cmd = out.arm.unwrap();
        assert_eq!(cmd.q, home);
        assert_eq!(cmd.qdot, Joints::zeros());
        assert!(out.work.within(&WORK_BOUNDS));
        // The hand is opened once, then left alone.
        assert_eq!(out.hand.is_some(), k == 0);
    }
}

#[test]
fn a_silent_or_invalid_arm_latches_a_safe_stop_that_brakes() {
    let config = CatcherConfig::default();
    let home = config.robot.home();
    // Silent: states stop after tick 10; the fault comes once the timeout has passed.
    let mut c = Catcher::new(&config).unwrap();
    let mut faulted_at = None;
    for k in 0..40 {
        let arm = (k <= 10).then(|| arm_at(home, k * TICK_NS));
        let out = c.tick(&inputs(k, arm));
        if out.fault.is_some() && faulted_at.is_none() {
            faulted_at = Some(k);
            assert_eq!(out.fault, Some(Fault::ArmSilent));
        }
    }
    let at = faulted_at.expect("a fault");
    assert!((20..=22).contains(&at), "fault at tick {at}");
    // Invalid: a NaN joint; latched even when good states return.
    let mut c = Catcher::new(&config).unwrap();
    c.tick(&inputs(0, Some(arm_at(home, 0))));
    let mut bad = home;
    bad[3] = f64::NAN;
    assert_eq!(c.tick(&inputs(1, Some(arm_at(bad, TICK_NS)))).fault, Some(Fault::ArmStateInvalid));
    let out = c.tick(&inputs(2, Some(arm_at(home, 2 * TICK_NS))));
    assert_eq!((out.phase, out.fault), (Phase::SafeStop, Some(Fault::ArmStateInvalid)));
    assert!(out.arm.unwrap().q.iter().all(|x| x.is_finite()));
    c.reset();
    assert_eq!(c.tick(&inputs(3, Some(arm_at(home, 3 * TICK_NS)))).phase, Phase::WaitForThrow);
    // A device fault.
    let mut c = Catcher::new(&config).unwrap();
    let out = c.tick(&Inputs { device_fault: true, ..inputs(0, Some(arm_at(home, 0))) });
    assert_eq!(out.fault, Some(Fault::Device));
}

/// Late ticks and transient device errors are counted against `[supervisor.transient]`:
/// within it the arm holds its course, the next one past it is the safe stop, named by
/// the error that broke the budget.
#[test]
fn transient_errors_within_the_budget_pass_and_the_next_one_stops() {
    let home = CatcherConfig::default().robot.home();
    let at = |tick| inputs(tick, Some(arm_at(home, tick * TICK_NS)));
    for (late, fault) in [(true, Fault::Overrun), (false, Fault::Device)] {
        let transient = |tick| Inputs { overrun: late, transient_errors: u32::from(!late), ..at(tick) };
        let mut config = CatcherConfig::default();
        config.supervisor.transient = crate::supervisor::TransientConfig { tolerated: 2, recovery_s: 0.1 };
        let mut c = Catcher::new(&config).unwrap();
        assert_eq!(c.tick(&at(0)).fault, None);
        // Two in a row pass; after 50 quiet ticks (0.1 s) one is forgotten, and one more passes.
        assert!((1..=2).all(|t| c.tick(&transient(t)).fault.is_none()));
        assert!((3..53).all(|t| c.tick(&at(t)).fault.is_none()));
        assert_eq!(c.tick(&transient(53)).fault, None);
        let out = c.tick(&transient(54));
        assert_eq!((out.phase, out.fault, c.transient_errors()), (Phase::SafeStop, Some(fault), 4));
        // None tolerated (logs before format 5): the first stops.
        config.supervisor.transient = crate::supervisor::TransientConfig::NONE;
        let mut c = Catcher::new(&config).unwrap();
        assert_eq!(c.tick(&at(0)).fault, None);
        assert_eq!(c.tick(&transient(1)).fault, Some(fault));
    }
}

#[test]
fn the_estop_input_starts_the_safe_stop_on_its_tick_and_the_fault_stays_latched() {
    let config = CatcherConfig::default();
    let mut c = Catcher::new(&config).unwrap();
    let home = config.robot.home();
    let limits = config.robot.limits();
    // Ticks before the arm's first state (within the arm timeout): no fault, no command.
    let k = 3;
    assert!(config.catch.arm_timeout_ns > k * TICK_NS);
    for t in 0..k {
        assert_eq!(c.tick(&inputs(t, None)).fault, None, "tick {t}");
    }
    // Tick k: the arm reports moving (joints 1 and 2), and the E-stop is asserted: the safe
    // stop, named, on this very tick.
    let v0 = Joints::from_fn(|i, _| [0.0, 0.8, -0.5, 0.0, 0.0, 0.0, 0.0][i]);
    let moving = ArmState { stamp_ns: k * TICK_NS, q: home, qdot: v0 };
    let out = c.tick(&Inputs { estop: true, ..inputs(k, Some(moving)) });
    assert_eq!((out.phase, out.fault), (Phase::SafeStop, Some(Fault::EStop)));
    // The commands brake along v0 within the acceleration limits to rest, and the stop stays
    // latched with the E-stop released; the arm follows its commands.
    let mut last = out.arm.expect("a braking command on the E-stop's tick");
    assert!(last.qdot.norm() < v0.norm() && (last.qdot.normalize().dot(&v0.normalize()) - 1.0).abs() < 1e-9);
    let mut previous = v0;
    for t in k + 1..k + 1000 {
        for i in 0..JOINTS {
            assert!((last.qdot[i] - previous[i]).abs() <= limits.acceleration_max[i] * TICK_S * (1.0 + 1e-9));
            assert!(last.qdot[i].abs() <= previous[i].abs());
        }
        if last.qdot == Joints::zeros() {
            break;
        }
        previous = last.qdot;
        let arm = ArmState { stamp_ns: t * TICK_NS, q: last.q, qdot: last.qdot };
        let out = c.tick(&inputs(t, Some(arm)));
        assert_eq!((out.phase, out.fault), (Phase::SafeStop, Some(Fault::EStop)), "tick {t}");
        last = out.arm.expect("a braking command");
    }
    assert_eq!(last.qdot, Joints::zeros(), "at rest");
}

/// Under a jerk limit the E-stop's stop ramps: the backward differences of what leaves stay
/// within the jerk, acceleration and speed limits every tick, to rest.
#[test]
fn under_a_jerk_limit_the_estops_stop_ramps_its_deceleration_to_rest() {
    let mut config = CatcherConfig::default();
    let jerk = [20.0, 150.0, 150.0, 200.0, 400.0, 400.0, 600.0];
    config.supervisor.jerk_max = Some(jerk);
    let mut c = Catcher::new(&config).unwrap();
    let (home, limits) = (config.robot.home(), config.robot.limits());
    let v0 = Joints::from_fn(|i, _| [0.3, 0.8, -0.5, 0.0, 1.0, 0.0, 0.0][i]);
    let out = c.tick(&Inputs { estop: true, ..inputs(0, Some(ArmState { stamp_ns: 0, q: home, qdot: v0 })) });
    assert_eq!(out.fault, Some(Fault::EStop));
    // From the measured state: q one tick back, at v0, no acceleration.
    let (mut q, mut v, mut a) = (home, v0, Joints::zeros());
    let mut last = out.arm.expect("a braking command");
    let mut ticks = 0;
    loop {
        let v1 = (last.q - q) / TICK_S;
        let a1 = (v1 - v) / TICK_S;
        for i in 0..JOINTS {
            let j = (a1[i] - a[i]) / TICK_S;
            assert!(j.abs() <= jerk[i] * 1.05, "tick {ticks}: joint {i} jerk {j}");
            assert!(a1[i].abs() <= limits.acceleration_max[i] * 1.05, "tick {ticks}: joint {i}");
            assert!(v1[i].abs() <= limits.velocity_max[i], "tick {ticks}: joint {i}");
        }
        (q, v, a) = (last.q, v1, a1);
        if last.qdot == Joints::zeros() && v.norm() < 1e-9 {
            break;
        }
        ticks += 1;
        assert!(ticks < 2000, "no rest");
        let t = ticks as u64;
        let out = c.tick(&inputs(t, Some(ArmState { stamp_ns: t * TICK_NS, q: last.q, qdot: last.qdot })));
        last = out.arm.expect("a braking command");
    }
    // Slower than without the limit (joint 2 from 0.8 rad/s at 12 rad/s² takes 34 ticks).
    assert!(ticks > 40, "{ticks}");
}

/// A tick's probe events: a task begun, or `None` for the end.
#[derive(Default)]
struct Events(heapless::Vec<Option<Task>, 8>);

impl TaskProbe for Events {
    fn begin(&mut self, task: Task) {
        self.0.push(Some(task)).unwrap();
    }
    fn end(&mut self) {
        self.0.push(None).unwrap();
    }
}

#[test]
fn a_probe_sees_the_declared_order_and_one_end_per_tick_on_every_path_without_changing_it() {
    // The declared order, then the end; with a latched fault, its first task only.
    let order = SCHEDULE.order.iter().map(|&t| Some(Task::ALL[t]));
    let schedule: heapless::Vec<Option<Task>, 8> = order.clone().chain([None]).collect();
    let stopped: heapless::Vec<Option<Task>, 8> = order.take(1).chain([None]).collect();
    let config = CatcherConfig::default();
    let home = config.robot.home();
    let mut bad = home;
    bad[3] = f64::NAN;
    // No arm state yet, then states, then an invalid one (a safe stop), then states again.
    let arm = |k: u64| match k {
        0..5 => None,
        5..20 => Some(arm_at(home, k * TICK_NS)),
        20 => Some(arm_at(bad, k * TICK_NS)),
        _ => Some(arm_at(home, k * TICK_NS)),
    };
    let (mut probed, mut plain) = (Catcher::new(&config).unwrap(), Catcher::new(&config).unwrap());
    for k in 0..30 {
        let i = inputs(k, arm(k));
        let mut events = Events::default();
        let out = probed.tick_probed(&i, &mut events);
        assert_eq!(out, plain.tick(&i), "tick {k}");
        let expected = if k >= 20 { &stopped } else { &schedule };
        assert_eq!(&events.0, expected, "tick {k}");
        assert_eq!((out.arm.is_some(), out.phase == Phase::SafeStop), (k >= 5, k >= 20), "tick {k}");
    }
}

#[test]
fn the_budget_and_work_tables_are_the_declarations() {
    use Task::*;
    assert_eq!(
        TASK_BUDGETS_NS,
        [(Vision, 150_000), (Estimator, 300_000), (Planner, 100_000), (Servo, 50_000)]
    );
    let bound = WORK_BOUNDS;
    let tasks = SCHEDULE.tasks.iter().map(|t| t.work);
    assert_eq!(tasks.fold(TickWork::NONE, |a, b| a.max(&b)), bound, "each count is one task's");
    assert_eq!(
        bound,
        TickWork {
            pixels: crate::vision::MAX_FRAME_SAMPLES,
            linear_solves: 1,
            lm_iterations: 1,
            lm_observations: ObservationBuffer::<512>::CAPACITY,
            candidates: crate::plan::MAX_CANDIDATES,
            reach_steps: MAX_REACH_STEPS_PER_TICK,
        }
    );
}

/// A box 2 cm a side about `p`.
fn box_about(p: &Vector3<f64>) -> crate::supervisor::KeepOutBox {
    crate::supervisor::KeepOutBox {
        min: [p.x - 0.01, p.y - 0.01, p.z - 0.01],
        max: [p.x + 0.01, p.y + 0.01, p.z + 0.01],
    }
}

fn with_boxes(boxes: &[crate::supervisor::KeepOutBox]) -> CatcherConfig {
    let mut config = CatcherConfig::default();
    config.supervisor.keep_out = crate::supervisor::KeepOut::from_slice(boxes).unwrap();
    config
}

/// The measured arm inside a box stops it on the first tick, naming the box and the point,
/// and again after a reset while it is still there.
#[test]
fn an_arm_state_with_the_hand_or_the_elbow_in_a_box_is_the_safe_stop() {
    use crate::supervisor::ArmPoint;
    let home = CatcherConfig::default().robot.home();
    let (frames, tool) = crate::robot::smart_six_on_track().frames(&home);
    let (hand, elbow) =
        (tool.translation.vector, frames[crate::supervisor::keep_out::ELBOW_FRAME].translation.vector);
    let far = box_about(&Vector3::new(5.0, 5.0, 5.0));
    for (boxes, fault) in [
        ([box_about(&hand), far], Fault::KeepOut { zone: 0, point: ArmPoint::Hand }),
        ([far, box_about(&elbow)], Fault::KeepOut { zone: 1, point: ArmPoint::Elbow }),
    ] {
        let mut c = Catcher::new(&with_boxes(&boxes)).unwrap();
        let out = c.tick(&inputs(0, Some(arm_at(home, 0))));
        assert_eq!((out.phase, out.fault), (Phase::SafeStop, Some(fault)));
        assert_eq!(out.arm.map(|a| (a.q, a.qdot)), Some((home, Joints::zeros())), "held at rest");
        c.reset();
        assert_eq!(c.tick(&inputs(1, Some(arm_at(home, TICK_NS)))).fault, Some(fault));
    }
    // Neither box: the default cell's boxes leave home alone.
    let mut c = Catcher::new(&with_boxes(&[far])).unwrap();
    assert_eq!(c.tick(&inputs(0, Some(arm_at(home, 0)))).fault, None);
    let mut c = Catcher::new(&CatcherConfig::default()).unwrap();
    assert_eq!(c.tick(&inputs(0, Some(arm_at(home, 0)))).fault, None);
}

/// A command whose joints are clear but whose safe stop would end inside a box is refused:
/// the track running at 0.9 m/s stops 0.9² / (2 · 3) = 0.135 m further along x.
#[test]
fn a_command_whose_stop_would_end_in_a_box_is_refused_and_the_stop_still_brakes() {
    let home = CatcherConfig::default().robot.home();
    let chain = crate::robot::smart_six_on_track();
    let hand = chain.tool_pose(&home).translation.vector;
    let v = Joints::from_fn(|i, _| if i == 0 { 0.9 } else { 0.0 });
    let ahead = box_about(&(hand + Vector3::new(0.135, 0.0, 0.0)));
    let run = |config: &CatcherConfig| {
        let mut c = Catcher::new(config).unwrap();
        // Sent last tick: home at 0.9 m/s on the track; the arm reports it so.
        let limits = config.robot.limits();
        c.gate.pass(&limits, (&(home - v * TICK_S), &v), &home, &v, TICK_S).unwrap();
        c.command = Some(ArmCommand { q: home, qdot: v });
        c.tick(&inputs(1, Some(ArmState { stamp_ns: TICK_NS, q: home, qdot: v })))
    };
    let mut config = with_boxes(&[ahead]);
    config.supervisor.hand_radius_m = 0.05;
    // The hand now is 0.125 m from the box's near face.
    assert!((ahead.distance(&hand) - 0.125).abs() < 1e-9);
    let out = run(&config);
    let keep_out = Fault::KeepOut { zone: 0, point: crate::supervisor::ArmPoint::Hand };
    assert_eq!((out.phase, out.fault), (Phase::SafeStop, Some(keep_out)));
    // The safe stop's first command leaves: braking along +x, not checked against the box.
    let stop = out.arm.expect("the safe stop brakes");
    assert!(stop.qdot[0] > 0.0 && stop.qdot[0] < 0.9, "{stop:?}");
    // The same tick without the box, or with it behind the hand: the braking hold passes.
    assert_eq!(run(&CatcherConfig::default()).fault, None);
    config.supervisor.keep_out =
        crate::supervisor::KeepOut::from_slice(&[box_about(&(hand - Vector3::new(0.135, 0.0, 0.0)))])
            .unwrap();
    assert_eq!(run(&config).fault, None);
}
