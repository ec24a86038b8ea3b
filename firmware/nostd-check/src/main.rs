//! A freestanding binary that links and runs the whole firmware: `Catcher::tick` over
//! 3 s of synthetic inputs (one throw, caught and returned home), checking its outputs and
//! measuring its memory. It builds only if `firmware` and everything it pulls in are
//! `no_std` without `alloc`: a crate that links `std` brings a second `panic_impl` lang
//! item, and one that uses `alloc` needs a global allocator, which this binary does not
//! have. Exit status 0: every check passed. See README.md.
#![no_std]
#![no_main]

#[cfg(not(all(target_arch = "x86_64", target_os = "linux")))]
compile_error!(
    "nostd-check runs on x86_64 Linux only: its entry point, system calls and stack painting are written for it"
);

mod memory;
mod scene;
mod sys;

use core::hint::black_box;
use core::panic::PanicInfo;

use firmware::catcher::{
    ArmCommand, ArmState, Catcher, CatcherConfig, Inputs, Joints, Outcome, Outputs, Phase, TICK_NS,
    WORK_BOUNDS,
};
use firmware::estimate::{self, ObservationBuffer};
use firmware::hand::{HandState, SERVOS};
use firmware::vision::{Detector, Window};

use memory::{Painted, Stack};
use scene::{Disk, Throw};
use sys::{STDERR, STDOUT, exit, say};

/// Ticks run: 3 s, for the wait, the release, the flight, the catch and the way home.
const TICKS: u64 = 1500;
/// The release, 0.1 s in.
const RELEASE_TICK: u64 = 50;
/// A frame every 4 ticks (125 fps), a hand reading every 5 (the AX-12 bus's pace).
const FRAME_EVERY: u64 = 4;
const HAND_EVERY: u64 = 5;

/// Painted at entry, for the setup and run()'s own frame (the catcher, the frame buffer).
const ENTRY_PAINT: usize = 2 << 20;
/// Painted below run()'s frame before every tick.
const TICK_PAINT: usize = 512 << 10;

/// The last estimate must put the ball this close to where it is, m.
const ESTIMATE_TOLERANCE_M: f64 = 0.01;
/// A detection this close to the painted disk's centre is where the ball is, px.
const DETECTION_TOLERANCE_PX: f64 = 1.0;

/// The process entry point, in place of the C runtime's (linked with `-nostartfiles`).
///
/// The kernel enters here with rsp 16-byte aligned and no return address on the stack,
/// but a compiled function expects rsp ≡ 8 (mod 16), as after a `call`; entered directly,
/// its aligned SSE stores (`movaps`) to the stack fault. So this is naked: it clears rbp
/// (the outermost frame), aligns rsp again for good measure and `call`s [`entry`], which
/// then starts like any function. The initial rsp is passed on for the stack figures.
#[unsafe(naked)]
#[unsafe(no_mangle)]
pub extern "C" fn _start() -> ! {
    core::arch::naked_asm!(
        "mov rdi, rsp",
        "xor ebp, ebp",
        "and rsp, -16",
        "call {entry}",
        "ud2",
        entry = sym entry,
    )
}

extern "C" fn entry(initial_sp: usize) -> ! {
    let limit = sys::stack_limit().map_or(0, |l| usize::try_from(l).unwrap_or(usize::MAX));
    let stack = Stack { initial_sp, limit };
    let Ok(painted) = stack.paint(ENTRY_PAINT) else {
        say!(STDERR, "nostd-check: the stack limit ({limit} B) is too small to measure the stack");
        exit(2)
    };
    exit(run(&stack, painted))
}

/// One tick, out of line: its stack use is measured from its caller's stack pointer.
#[inline(never)]
fn measured_tick(catcher: &mut Catcher, inputs: &Inputs<'_>) -> Outputs {
    catcher.tick(black_box(inputs))
}

/// What the run saw and what went wrong, for the report.
#[derive(Default)]
struct Tally {
    failures: u32,
    frames: u32,
    /// Frames with the ball whole in the window, and those it was found in.
    findable: u32,
    found_findable: u32,
    detections: u32,
    estimates: u32,
    last_estimate_error_m: Option<f64>,
    /// The first sightings the catcher stored, for the batch solve after the run.
    observations: ObservationBuffer<128>,
    t0_ns: Option<u64>,
    /// The phases in the order entered, with the tick.
    phases: [Option<(Phase, u64)>; 16],
    /// The deepest tick: bytes below its caller's stack pointer, the tick and its phase.
    tick_stack: Option<(usize, u64, Phase)>,
}

impl Tally {
    fn fail(&mut self, tick: u64, what: impl core::fmt::Display) {
        // The first few are enough to see what broke.
        if self.failures < 10 {
            say!(STDERR, "nostd-check: FAILED at tick {tick}: {what}");
        }
        self.failures += 1;
    }

    fn enter(&mut self, phase: Phase, tick: u64) {
        let last = self.phases.iter().rev().flatten().next().map(|(p, _)| *p);
        if last != Some(phase)
            && let Some(slot) = self.phases.iter_mut().find(|s| s.is_none())
        {
            *slot = Some((phase, tick));
        }
    }

    fn reached(&self, phase: Phase) -> bool {
        self.phases.iter().flatten().any(|(p, _)| *p == phase)
    }
}

fn finite(c: &ArmCommand) -> bool {
    c.q.iter().chain(c.qdot.iter()).all(|x| x.is_finite())
}

/// The run, after the entry painted the stack; its exit status.
#[inline(never)]
fn run(stack: &Stack, at_entry: Painted) -> u8 {
    let config = CatcherConfig::default();
    let Ok(mut catcher) = Catcher::new(&config) else {
        say!(STDERR, "nostd-check: the default configuration was refused");
        return 1;
    };
    let Some(throw) = Throw::paper(&config.estimator, RELEASE_TICK * TICK_NS) else {
        say!(STDERR, "nostd-check: the throw could not be aimed");
        return 1;
    };
    let chain = config.robot.chain();
    let home = config.robot.home();
    // The camera's buffer: one window of at most 256 × 256 pixels, on this frame's stack.
    let mut pixels = [0u8; scene::FRAME_BYTES];
    let setup_depth = match at_entry.deepest() {
        Ok(deepest) => deepest.map_or(0, |d| stack.initial_sp - d),
        Err(_) => {
            say!(STDERR, "nostd-check: the setup used all {ENTRY_PAINT} B painted at entry");
            return 1;
        }
    };
    let sp = memory::stack_pointer();

    let mut tally = Tally::default();
    let mut command: Option<ArmCommand> = None;
    let mut fingers: [u16; SERVOS] = config.hand.open;
    let mut roi = None;
    let mut ticks = 0;
    for k in 0..TICKS {
        let now = k * TICK_NS;
        // The arm is where it was told to be; it reports at the tick's start.
        let (q, qdot) = command.map_or((home, Joints::zeros()), |c| (c.q, c.qdot));
        let arm = ArmState { stamp_ns: now, q, qdot };
        let hand = (k % HAND_EVERY == 0).then_some(HandState {
            stamp_ns: now,
            positions: fingers,
            loads: [0; SERVOS],
        });
        // The camera exposes the window asked for last tick, from where the arm is now.
        let pose = chain.tool_pose(&q);
        let disk = throw
            .position(now)
            .and_then(|ball| Disk::of(&config.camera, &pose, &ball, config.estimator.ball.radius_m));
        let window = roi.filter(|_| k % FRAME_EVERY == 0);
        let frame = match window {
            Some(w) => match scene::frame(&mut pixels, &config.camera, &w, disk.as_ref(), now) {
                Some(f) => Some(f),
                None => {
                    tally.fail(k, "the requested window does not fit the frame buffer or the sensor");
                    None
                }
            },
            None => None,
        };
        let inputs = Inputs {
            tick: k,
            now_ns: now,
            arm: Some(arm),
            hand,
            frame,
            frames_dropped: 0,
            device_fault: false,
            overrun: false,
            transient_errors: 0,
            estop: false,
            oracle: None,
        };

        let Ok(painted) = stack.paint(TICK_PAINT) else {
            say!(STDERR, "nostd-check: the stack limit ({} B) is too small to measure a tick", stack.limit);
            return 2;
        };
        let out = measured_tick(&mut catcher, &inputs);
        match painted.deepest() {
            Ok(Some(deepest)) => {
                let depth = sp - deepest;
                if tally.tick_stack.is_none_or(|(d, _, _)| depth > d) {
                    tally.tick_stack = Some((depth, k, out.phase));
                }
            }
            Ok(None) => {}
            Err(_) => tally.fail(k, "the tick used all of the stack painted for it"),
        }
        ticks += 1;

        // The checks.
        if let Some(f) = out.fault {
            tally.fail(k, format_args!("the catcher latched a fault ({f:?})"));
        }
        match out.arm {
            Some(c) if finite(&c) => command = Some(c),
            Some(_) => tally.fail(k, "an arm command is not finite"),
            None => tally.fail(k, "no arm command although the arm reported"),
        }
        if !out.work.within(&WORK_BOUNDS) {
            tally.fail(k, "the tick's work exceeds its declared bounds");
        }
        if let Some(h) = out.hand {
            fingers = h.goals;
        }
        if let Some(w) = window {
            tally.frames += 1;
            let findable = disk.filter(|d| d.findable_in(&w, config.vision.min_area_px));
            tally.findable += u32::from(findable.is_some());
            if let Some(d) = out.telemetry.detection {
                tally.detections += 1;
                tally.found_findable += u32::from(findable.is_some());
                let near = disk.is_some_and(|b| {
                    let (du, dv) = (d.u_px - b.u, d.v_px - b.v);
                    du * du + dv * dv <= DETECTION_TOLERANCE_PX * DETECTION_TOLERANCE_PX
                });
                if !near {
                    tally.fail(
                        k,
                        "a detection off the painted ball by more than the tolerance, or with none painted",
                    );
                }
            }
        }
        if out.phase == Phase::Baseline && tally.t0_ns.is_none() {
            // The throw's time origin is the sighting that declared the release.
            tally.t0_ns = out.telemetry.detection.map(|d| d.t_mid_exposure_ns);
        }
        if let Some(o) = out.telemetry.observation {
            let _ = tally.observations.push(o); // the first 128 are enough
        }
        if let (Some(e), Some(t0)) = (out.telemetry.estimate, tally.t0_ns) {
            tally.estimates += 1;
            tally.last_estimate_error_m = throw.error_m(&e, t0, now);
        }
        tally.enter(out.phase, k);
        roi = Some(out.roi);
    }

    if ticks != TICKS {
        tally.fail(ticks, "not every tick ran");
    }
    if !tally.reached(Phase::Done(Outcome::CatchExecuted)) {
        tally.fail(ticks, "the throw did not end in an executed catch");
    }
    if catcher.phase() != Phase::WaitForThrow {
        tally.fail(ticks, "the arm is not back, waiting for the next throw");
    }
    if tally.found_findable * 10 < tally.findable * 9 {
        tally.fail(ticks, "the detector missed more than 1 in 10 frames with the ball whole in view");
    }
    if !tally.last_estimate_error_m.is_some_and(|e| e <= ESTIMATE_TOLERANCE_M) {
        tally.fail(ticks, "no estimate, or the last one is more than 1 cm off the true ball");
    }
    let one_shots = one_shots(&config, &throw, &tally, &mut pixels);
    if !one_shots.solve_error_m.is_some_and(|e| e <= ESTIMATE_TOLERANCE_M) {
        tally.fail(ticks, "the batch solve failed, or is more than 1 cm off the true ball");
    }
    if !one_shots.detect_ok {
        tally.fail(ticks, "the one-shot detection missed the ball or misplaced it");
    }
    report(&tally, &one_shots, ticks, setup_depth, stack.initial_sp - sp);
    u8::from(tally.failures > 0)
}

/// What the entry points beside the catcher gave.
struct OneShots {
    /// `estimate::solve`'s error at the last stored sighting, m.
    solve_error_m: Option<f64>,
    /// `Detector::detect` found the ball where it was painted.
    detect_ok: bool,
}

/// The firmware's entry points the host tools call beside the catcher: the batch solve
/// on the sightings the catcher stored, and the one-shot detection of a painted ball.
/// Out of line: its own detector is no part of run()'s frame.
#[inline(never)]
fn one_shots(
    config: &CatcherConfig,
    throw: &Throw,
    t: &Tally,
    pixels: &mut [u8; scene::FRAME_BYTES],
) -> OneShots {
    let observations = t.observations.as_slice();
    let solve_error_m = match (estimate::solve(&config.estimator, black_box(observations), None), t.t0_ns) {
        (Ok(e), Some(t0)) => {
            observations.last().and_then(|o| throw.error_m(&e, t0, t0 + (o.t_s * 1e9) as u64))
        }
        _ => None,
    };
    let window = Window { x: 100, y: 80, width: 256, height: 192 };
    let ball = Disk { u: 211.3, v: 170.6, r: 9.0 };
    let detect_ok = match (
        Detector::new(&config.vision, &config.camera),
        scene::frame(pixels, &config.camera, &window, Some(&ball), 0),
    ) {
        (Ok(mut detector), Some(frame)) => detector.detect(&frame, None).is_ok_and(|r| {
            r.ball.is_ok_and(|d| {
                let (du, dv) = (d.u_px - ball.u, d.v_px - ball.v);
                du * du + dv * dv <= DETECTION_TOLERANCE_PX * DETECTION_TOLERANCE_PX
            })
        }),
        _ => false,
    };
    OneShots { solve_error_m, detect_ok }
}

fn report(t: &Tally, one_shots: &OneShots, ticks: u64, setup_depth: usize, run_frame: usize) {
    say!(
        STDOUT,
        "nostd-check: Catcher::tick ran {ticks} ticks ({} ms) of synthetic inputs",
        ticks * TICK_NS / 1_000_000
    );
    for (phase, tick) in t.phases.iter().flatten() {
        say!(STDOUT, "  phase {phase:?} from tick {tick}");
    }
    say!(
        STDOUT,
        "  vision: {} frames; the ball whole in {}, found in {} of those; {} detections, all within {} px of the ball",
        t.frames,
        t.findable,
        t.found_findable,
        t.detections,
        DETECTION_TOLERANCE_PX
    );
    say!(
        STDOUT,
        "  estimates: {} published, the last {:.2} mm off the true ball",
        t.estimates,
        t.last_estimate_error_m.unwrap_or(f64::NAN) * 1e3
    );
    say!(
        STDOUT,
        "  beside the catcher: estimate::solve on the first {} sightings {:.2} mm off; Detector::detect {}",
        t.observations.len(),
        one_shots.solve_error_m.unwrap_or(f64::NAN) * 1e3,
        if one_shots.detect_ok { "found the ball" } else { "MISSED the ball" }
    );
    let catcher = core::mem::size_of::<Catcher>();
    say!(STDOUT, "memory:");
    say!(
        STDOUT,
        "  size_of::<Catcher>() = {catcher} B ({:.1} KiB), on run()'s stack",
        catcher as f64 / 1024.0
    );
    say!(
        STDOUT,
        "    of which Detector {} B, ObservationBuffer {} B",
        core::mem::size_of::<firmware::vision::Detector>(),
        core::mem::size_of::<firmware::estimate::ObservationBuffer>()
    );
    match memory::static_memory() {
        Some(bytes) => say!(STDOUT, "  static memory: .data + .bss {bytes} B (goal: <= 128 KiB)"),
        None => say!(STDOUT, "  static memory: the program headers could not be read"),
    }
    if let Some((depth, tick, phase)) = t.tick_stack {
        say!(STDOUT, "  stack, Catcher::tick: {depth} B below its caller at most (tick {tick}, {phase:?})");
        say!(
            STDOUT,
            "  stack, whole program: {} B below the initial stack pointer at most (run()'s frame {run_frame} B, \
             setup {setup_depth} B)",
            setup_depth.max(run_frame + depth),
        );
    }
    if t.failures == 0 {
        say!(STDOUT, "checks: all passed");
    } else {
        say!(STDOUT, "checks: {} FAILED", t.failures);
    }
}

#[panic_handler]
fn panic(info: &PanicInfo<'_>) -> ! {
    say!(STDERR, "nostd-check: {info}");
    exit(101)
}

/// The host's precompiled `core` refers to this symbol even with `panic = "abort"`;
/// nothing calls it.
#[unsafe(no_mangle)]
extern "C" fn rust_eh_personality() {}
