//! No allocation on the tick's path: a counting global allocator counts every allocation
//! made while a tick runs (`Runner::step_with` with its stopwatch, as `eyecatch-rt` calls
//! it), on the devices of the dry run (the simulated CiA 402 drives on their in-process
//! bus, no camera, no hand) with a file E-stop input and the recorder of `--record`, after
//! they are opened. (The recorder's writer thread allocates; it is not the tick's.)
//!
//! On the real clock: the drives' heartbeats and deadlines are real time, so 10⁵ ticks take
//! 200 s (asleep most of it; ticks without their sleep lose the drives' heartbeats).

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicU64, Ordering};

use eyecatch_rt::rt_host::config::CellConfig;
use eyecatch_rt::rt_host::devices::{RobotArm, RobotCamera, RobotEStop, RobotHand};
use firmware::catcher::{Catcher, CatcherConfig, Phase};
use hal::recording::{Recorder, RecorderOptions};
use hal::rt::MonotonicClock;
use hal::timing::Stopwatch;
use hal::{EStop, Runner};

/// Counts allocations (and reallocations) on threads whose flag is set.
struct Counting;

thread_local! {
    static COUNTING: Cell<bool> = const { Cell::new(false) };
}

static ALLOCATIONS: AtomicU64 = AtomicU64::new(0);

fn count() {
    if COUNTING.try_with(Cell::get).unwrap_or(false) {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
    }
}

// SAFETY: every call is the system allocator's, with its arguments; counting has no effect
// on it.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc(layout) }
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc_zeroed(layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        unsafe { System.realloc(ptr, layout, new_size) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

/// Allocations on this thread during `ticks` ticks of the dry run's runner, its E-stop file
/// created before tick `estop_at`; and the phase at the end.
fn allocations(ticks: u64, estop_at: u64) -> (u64, Phase) {
    let dir = std::env::temp_dir().join(format!("eyecatch-no-alloc-{}-{ticks}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let flag = dir.join("estop");
    let _ = std::fs::remove_file(&flag);
    let robot = CellConfig::parse(&format!(
        "[camera]\nkind = \"absent\"\n[arm]\nkind = \"simulated\"\nrpdo_deadline_ms = 30000\n\
         consumer_timeout_ms = 30000\n[hand]\nkind = \"absent\"\n[estop]\nkind = \"file\"\npath = \"{}\"\n",
        flag.display()
    ))
    .unwrap();
    let firmware = CatcherConfig::default();
    let sensor = (firmware.camera.width_px, firmware.camera.height_px);
    let camera = RobotCamera::open(&robot.camera, sensor).unwrap();
    let hand = RobotHand::open(&robot.hand).unwrap();
    let mut estop = RobotEStop::open(&robot.estop).unwrap();
    assert!(!estop.asserted());
    let home: [f64; 7] = firmware.robot.home().into();
    let arm = RobotArm::open(&robot.arm, &home).unwrap();
    let catcher = Catcher::new(&firmware).unwrap();
    let mut runner = Runner::with_estop(camera, arm, hand, MonotonicClock, estop, catcher);
    let log = dir.join("run.mcap");
    let mut recorder =
        Recorder::create(&log, &firmware, "", &Default::default(), &[], RecorderOptions::default()).unwrap();
    let before = ALLOCATIONS.load(Ordering::Relaxed);
    let mut phase = Phase::WaitForThrow;
    for tick in 0..ticks {
        if tick == estop_at {
            std::fs::write(&flag, "").unwrap();
        }
        let mut watch = Stopwatch::start();
        COUNTING.set(true);
        let out = runner.step_with(&mut recorder, &mut watch);
        COUNTING.set(false);
        assert!(runner.failure().is_none(), "tick {tick}: {:?}", runner.failure());
        // (A late tick on a loaded machine latches `Overrun` first; the ticks go on.)
        assert!(out.fault.is_some() || tick < estop_at, "tick {tick}: the E-stop not read");
        phase = out.phase;
    }
    let summary = recorder.finish().unwrap();
    // Every tick written or, past a full queue, counted as dropped (that path reuses its box).
    assert_eq!(summary.ticks + summary.dropped_ticks, ticks);
    let _ = std::fs::remove_dir_all(&dir);
    (ALLOCATIONS.load(Ordering::Relaxed) - before, phase)
}

#[test]
fn no_tick_of_the_dry_runs_runner_allocates_in_100_000_ticks() {
    // Half of them idle, half in the E-stop's safe stop.
    let (n, phase) = allocations(100_000, 50_000);
    eprintln!("allocations in 100 000 ticks: {n}");
    assert_eq!((n, phase), (0, Phase::SafeStop));
}
