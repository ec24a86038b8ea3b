//! No command outside the joint limits ever leaves `Catcher::tick`, whatever its inputs
//! (issue 16). A synthetic throw (nostd-check's scene: the arm exactly where it was told,
//! the ball painted as a disk) is run once and the catcher snapshotted in every phase;
//! from random snapshots, random adversarial input sequences follow: arm states that jump,
//! lie outside the limits, are NaN, stale or missing; frames with the ball moved or
//! dropped; random oracle balls; device faults and overruns. Every command that leaves is
//! checked by its own backward differences against the limits: a second implementation of
//! the gate's check; its jerk too, under a config's jerk limit. `EYECATCH_GATE_CASES` sets
//! the number of sequences (10⁴ in CI; a tenth of them under a jerk limit).

#[path = "../nostd-check/src/scene.rs"]
#[allow(dead_code)]
mod scene;

use firmware::catcher::{ArmCommand, ArmState, Catcher, CatcherConfig, Inputs, Joints, OracleBall, TICK_NS};
use firmware::hand::{HandState, SERVOS};
use firmware::supervisor::Fault;
use firmware::supervisor::gate::POSITION_TOLERANCE;
use firmware::vision::Window;
use nalgebra::Vector3;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use scene::{Disk, Throw};

const DT: f64 = TICK_NS as f64 * 1e-9;
const RELEASE_TICK: u64 = 50;
const TICKS: u64 = 1500;
const FRAME_EVERY: u64 = 4;
const SNAPSHOT_EVERY: u64 = 10;
const ADVERSARIAL_TICKS: u64 = 40;
/// Rounding of the differences themselves.
const SLACK: f64 = 1e-9;

/// The catcher at one tick of the clean throw, with what it had last sent and asked for.
#[derive(Clone)]
struct Snapshot {
    tick: u64,
    catcher: Catcher,
    sent: Option<ArmCommand>,
    roi: Option<Window>,
}

/// One tick's inputs, as the scene makes them: the arm at `q`, the ball painted in `roi`.
fn frame_of<'a>(
    pixels: &'a mut [u8; scene::FRAME_BYTES],
    config: &CatcherConfig,
    throw: &Throw,
    q: &Joints,
    roi: Option<Window>,
    k: u64,
    shift_px: Option<(f64, f64)>,
) -> Option<firmware::vision::Frame<'a>> {
    let window = roi.filter(|_| k.is_multiple_of(FRAME_EVERY))?;
    let now = k * TICK_NS;
    let pose = config.robot.chain().tool_pose(q);
    let disk = throw
        .position(now)
        .and_then(|ball| Disk::of(&config.camera, &pose, &ball, config.estimator.ball.radius_m))
        .map(|d| match shift_px {
            Some((du, dv)) => Disk { u: d.u + du, v: d.v + dv, ..d },
            None => d,
        });
    scene::frame(pixels, &config.camera, &window, disk.as_ref(), now)
}

fn clean_run(config: &CatcherConfig, throw: &Throw) -> Vec<Snapshot> {
    let mut catcher = Catcher::new(config).unwrap();
    let mut pixels = [0u8; scene::FRAME_BYTES];
    let (mut sent, mut roi) = (None::<ArmCommand>, None);
    let mut snapshots = Vec::new();
    let home = config.robot.home();
    for k in 0..TICKS {
        if k.is_multiple_of(SNAPSHOT_EVERY) {
            snapshots.push(Snapshot { tick: k, catcher: catcher.clone(), sent, roi });
        }
        let (q, qdot) = sent.map_or((home, Joints::zeros()), |c| (c.q, c.qdot));
        let inputs = Inputs {
            tick: k,
            now_ns: k * TICK_NS,
            arm: Some(ArmState { stamp_ns: k * TICK_NS, q, qdot }),
            hand: None,
            frame: frame_of(&mut pixels, config, throw, &q, roi, k, None),
            frames_dropped: 0,
            device_fault: false,
            overrun: false,
            transient_errors: 0,
            estop: false,
            oracle: None,
        };
        let out = catcher.tick(&inputs);
        sent = out.arm.or(sent);
        roi = Some(out.roi);
    }
    snapshots
}

/// What the checks saw, over all sequences.
#[derive(Default, Debug)]
struct Seen {
    commands: u64,
    accelerations_checked: u64,
    jerks_checked: u64,
    /// Sequences in which the gate refused a command, by the first violation.
    refused: std::collections::BTreeMap<String, u64>,
    clamped: u64,
    fastest_joint_speed: f64,
    moving_snapshots: u64,
}

fn adversarial_arm(
    rng: &mut ChaCha8Rng,
    config: &CatcherConfig,
    q: Joints,
    qdot: Joints,
    now: u64,
) -> Option<ArmState> {
    let limits = config.robot.limits();
    let mut state = ArmState { stamp_ns: now, q, qdot };
    match rng.random_range(0..100) {
        0..70 => {}
        70..80 => {
            let sigma = rng.random_range(0.001..0.5);
            state.q += Joints::from_fn(|_, _| sigma * (rng.random::<f64>() - 0.5));
        }
        80..85 => {
            state.q = Joints::from_fn(|i, _| {
                let (lo, hi) = (limits.position_min[i] - 0.1, limits.position_max[i] + 0.1);
                rng.random_range(lo..hi)
            })
        }
        85..88 => state.q[rng.random_range(0..7)] = f64::NAN,
        88..90 => state.stamp_ns = now.saturating_sub(rng.random_range(0..100_000_000)),
        90..91 => state.stamp_ns = now + rng.random_range(3_000_000..1_000_000_000),
        91..96 => return None,
        _ => state.qdot = Joints::from_fn(|_, _| rng.random_range(-50.0..50.0)),
    }
    Some(state)
}

fn random_oracle(rng: &mut ChaCha8Rng, now: u64) -> OracleBall {
    let u = |rng: &mut ChaCha8Rng, lo: f64, hi: f64| rng.random_range(lo..hi);
    OracleBall {
        t_ns: now,
        p: Vector3::new(u(rng, -2.0, 2.0), u(rng, 0.0, 3.0), u(rng, -1.0, 6.0)),
        v: Vector3::new(u(rng, -5.0, 5.0), u(rng, -5.0, 8.0), u(rng, -12.0, 2.0)),
        drag_per_m: u(rng, 0.0, 0.1),
    }
}

/// Every command that left this tick, against the one and two before it.
fn check(config: &CatcherConfig, c: &ArmCommand, history: &[ArmCommand], seen: &mut Seen, at: &str) {
    let l = config.robot.limits();
    seen.commands += 1;
    for i in 0..7 {
        assert!(c.q[i].is_finite() && c.qdot[i].is_finite(), "{at}: not finite: {c:?}");
        assert!(
            c.q[i] >= l.position_min[i] - POSITION_TOLERANCE - SLACK
                && c.q[i] <= l.position_max[i] + POSITION_TOLERANCE + SLACK,
            "{at}: joint {i} at {} outside [{}, {}]",
            c.q[i],
            l.position_min[i],
            l.position_max[i]
        );
        assert!(c.qdot[i].abs() <= l.velocity_max[i] + SLACK, "{at}: joint {i} feed-forward {}", c.qdot[i]);
        if let [.., p1] = history {
            let v = (c.q[i] - p1.q[i]) / DT;
            assert!(v.abs() <= l.velocity_max[i] * (1.0 + SLACK) + SLACK, "{at}: joint {i} at {v} /s");
            seen.fastest_joint_speed = seen.fastest_joint_speed.max(v.abs() / l.velocity_max[i]);
            if let [.., p2, _] = history {
                let a = (v - (p1.q[i] - p2.q[i]) / DT) / DT;
                let bound = l.acceleration_max[i] * (1.0 + SLACK) + 1e-6 / DT;
                assert!(a.abs() <= bound, "{at}: joint {i} at {a} /s²");
                seen.accelerations_checked += 1;
                if let (Some(jerk), [.., p3, _, _]) = (config.supervisor.jerk_max, history) {
                    let a_before = ((p1.q[i] - p2.q[i]) / DT - (p2.q[i] - p3.q[i]) / DT) / DT;
                    let j = (a - a_before) / DT;
                    assert!(
                        j.abs() <= jerk[i] * (1.0 + SLACK) + 1e-6 / (DT * DT),
                        "{at}: joint {i} at {j} /s³"
                    );
                    seen.jerks_checked += 1;
                }
            }
        }
    }
}

/// The number of sequences to run: `EYECATCH_GATE_CASES`, or 10⁴.
fn cases() -> u64 {
    std::env::var("EYECATCH_GATE_CASES").ok().and_then(|s| s.parse().ok()).unwrap_or(10_000)
}

#[test]
fn no_command_outside_the_limits_ever_leaves_the_catcher() {
    let cases = cases();
    let seen = adversarial_sequences(&CatcherConfig::default(), cases);
    assert!(seen.moving_snapshots > cases / 4 && seen.fastest_joint_speed > 0.1, "{seen:?}");
}

/// Under a jerk limit (the servo laws and the plan rate-limited to it), the
/// jerk of what leaves is held too, the safe stop's ramp included.
#[test]
fn no_command_past_a_jerk_limit_ever_leaves_the_catcher() {
    let mut config = CatcherConfig::default();
    config.supervisor.jerk_max = Some([30.0, 200.0, 200.0, 250.0, 500.0, 500.0, 800.0]);
    let cases = cases() / 10;
    let seen = adversarial_sequences(&config, cases);
    assert!(seen.jerks_checked > seen.commands / 2, "{seen:?}");
    assert!(seen.moving_snapshots > cases / 4, "{seen:?}");
}

/// `cases` random adversarial sequences from snapshots of the clean throw under `config`,
/// every command checked; what was seen.
fn adversarial_sequences(config: &CatcherConfig, cases: u64) -> Seen {
    let throw = Throw::paper(&config.estimator, RELEASE_TICK * TICK_NS).unwrap();
    let snapshots = clean_run(config, &throw);
    let mut seen = Seen::default();
    let mut pixels = [0u8; scene::FRAME_BYTES];
    let home = config.robot.home();
    for case in 0..cases {
        let mut rng = ChaCha8Rng::seed_from_u64(case);
        let Snapshot { tick, mut catcher, sent, mut roi } =
            snapshots[rng.random_range(0..snapshots.len())].clone();
        seen.moving_snapshots += u64::from(sent.is_some_and(|c| c.qdot.amax() > 0.05));
        let clamped_before = catcher.gate_clamped();
        let mut history: Vec<ArmCommand> = sent.into_iter().collect();
        let mut last = sent;
        let snapshot_phase = catcher.phase();
        let mut refused = false;
        for k in tick..tick + ADVERSARIAL_TICKS {
            let now = k * TICK_NS;
            let (q, qdot) = last.map_or((home, Joints::zeros()), |c| (c.q, c.qdot));
            let shift =
                rng.random_bool(0.2).then(|| (rng.random_range(-40.0..40.0), rng.random_range(-40.0..40.0)));
            let frame = if rng.random_bool(0.1) {
                None
            } else {
                frame_of(&mut pixels, config, &throw, &q, roi, k, shift)
            };
            let hand = rng.random_bool(0.2).then(|| HandState {
                stamp_ns: now,
                positions: core::array::from_fn(|_| rng.random_range(0..1100)),
                loads: [0; SERVOS],
            });
            let inputs = Inputs {
                tick: k,
                now_ns: now,
                arm: adversarial_arm(&mut rng, config, q, qdot, now),
                hand,
                frame,
                frames_dropped: rng.random_range(0..2),
                device_fault: rng.random_bool(0.002),
                overrun: rng.random_bool(0.002),
                transient_errors: u32::from(rng.random_bool(0.01)),
                estop: rng.random_bool(0.002),
                oracle: rng.random_bool(0.02).then(|| random_oracle(&mut rng, now)),
            };
            let out = catcher.tick(&inputs);
            if let Some(Fault::Command(v)) = out.fault
                && !refused
            {
                refused = true;
                *seen.refused.entry(format!("{v:?} in {:?}", snapshot_phase)).or_default() += 1;
            }
            match out.arm {
                Some(c) => {
                    check(config, &c, &history, &mut seen, &format!("case {case}, tick {k}"));
                    history.push(c);
                    last = Some(c);
                }
                None => history.clear(),
            }
            roi = Some(out.roi);
        }
        seen.clamped += u64::from(catcher.gate_clamped() - clamped_before);
    }
    eprintln!("{cases} sequences of {ADVERSARIAL_TICKS} ticks: {seen:?}");
    // The property must have been exercised: commands checked in motion, differences too.
    assert!(seen.commands > cases * ADVERSARIAL_TICKS / 2, "{seen:?}");
    assert!(seen.accelerations_checked > seen.commands, "{seen:?}");
    seen
}
