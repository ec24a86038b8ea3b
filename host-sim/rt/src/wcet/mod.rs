//! `eyecatch-rt wcet`: the worst-case timing test, cyclictest-style. The firmware tick is
//! timed on recorded inputs — simulated throws (by default) or a robot's own logs — each
//! tick run `repeats` times on copies of the catcher's state before it (so every run of a
//! tick does the same work), optionally under SCHED_FIFO with locked memory.
//!
//! Each source log is timed four ways ([`InputKind`]): as recorded, with every frame an
//! adversarial pattern (`pattern`), the same with a ball-like ring found in a search
//! stripe and then kept in the RoI, and with the pattern around the tracked ball. So the
//! vision task meets its worst case: a window at the most samples it classifies, or a
//! search stripe, of structure that defeats the cell pre-test and fills both masks with
//! as many runs and blobs as fit, with a ball whose holes it fills and whose colour it
//! re-reads. Log index 4 s + k is source s's k-th kind, for
//! `--only-tick`.
//!
//! Per tick it keeps the fastest run (the code's cost) and the slowest (with whatever the
//! machine added), and each task's fastest run; it reports their spreads over all ticks
//! against the budgets of docs/design.md §3, per log the slowest fastest runs, the heaviest
//! work counts against the declared bounds, and the tick with the most work, which
//! `--only-tick` runs once for callgrind.

mod error;
mod inputs;
mod pattern;

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

use firmware::catcher::{
    Catcher, CatcherConfig, Outputs, TASK_BUDGETS_NS, TICK_BUDGET_NS, TICK_NS, TaskProbe, TickWork,
    WORK_BOUNDS,
};
use firmware::vision::{
    Detection, Detector, FrameReport, MAX_ADAPT_SAMPLES, MAX_BLOBS, MAX_RUNS, Miss, Window,
};
use hal::recording::{Log, TickInput, read_log};
use serde::Serialize;

pub use error::WcetError;
pub use inputs::{InputKind, Replay};
pub use pattern::{SQUARE, pattern_frame, ring_window, square_runs};

use hal::timing::{Spread, Stopwatch, TASKS, nanos};
use host_sim::rig::{LogRequest, Recorders, run_throw_recorded};
use host_sim::world::config::WorldConfig;

/// Kinds of inputs made of each source log ([`InputKind::variants`]).
pub const VARIANTS: usize = 4;

/// What to time.
#[derive(Clone, Debug)]
pub struct WcetRequest {
    /// Ticks to time of each kind of inputs: over all the simulated throws (simulated until
    /// there are as many), or of each `--log` file (each one is evidence of its own, and
    /// none is left out).
    pub ticks: usize,
    /// Runs of each tick.
    pub repeats: u32,
    /// Campaign seed of the simulated throws.
    pub seed: u64,
    /// Time these logs' ticks instead of simulated throws.
    pub logs: Vec<PathBuf>,
    /// The world of the simulated throws (a 500 fps camera fills the observation buffer).
    pub world: WorldConfig,
}

/// One task's timing against its budget.
#[derive(Clone, Debug, Serialize)]
pub struct TaskTiming {
    /// The task: its row of docs/design.md §3's budgets.
    pub task: &'static str,
    /// Its budget, µs.
    pub budget_us: f64,
    /// Ticks timed: all of them, those it had no work in too.
    pub ticks: usize,
    /// Its fastest run in each tick (the fastest of its own times over the runs, so what
    /// the machine added to other tasks does not count against it).
    pub fastest: Spread,
}

/// The vision task's labelling work in one frame (not in [`TickWork`]): counted by a
/// second detector on the window the catcher searched (its colour adaptation may differ
/// a little on a real ball, not on the pattern).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct VisionWork {
    /// Runs labelled, ball and glove masks (each ≤ `MAX_RUNS`).
    pub runs: [usize; 2],
    /// Blobs kept, ball and glove (each ≤ `MAX_BLOBS`).
    pub blobs: [usize; 2],
    /// Blobs over capacity, both masks.
    pub dropped_blobs: u32,
    /// Pixels of the box of the ball found (from its semi-axes) over which the detector
    /// adapts the ball's colour, as many as it samples there (≤ `MAX_ADAPT_SAMPLES`).
    pub adapt_samples: usize,
}

impl VisionWork {
    fn of(report: &FrameReport) -> Self {
        let w = &report.work;
        let side = |d: &Detection| (2 * d.semi_axes_px.0.ceil() as u32 + 1).min(report.window.width);
        let adapt_samples = report.ball.as_ref().map_or(0, |d| {
            let ball_box = Window { x: 0, y: 0, width: side(d), height: side(d) };
            ball_box.samples(ball_box.sampling_step(MAX_ADAPT_SAMPLES))
        });
        Self { runs: w.runs, blobs: w.blobs, dropped_blobs: w.dropped_blobs, adapt_samples }
    }

    fn max(&self, other: &Self) -> Self {
        let pair = |a: [usize; 2], b: [usize; 2]| [a[0].max(b[0]), a[1].max(b[1])];
        Self {
            runs: pair(self.runs, other.runs),
            blobs: pair(self.blobs, other.blobs),
            dropped_blobs: self.dropped_blobs.max(other.dropped_blobs),
            adapt_samples: self.adapt_samples.max(other.adapt_samples),
        }
    }
}

/// The labeller's capacities: more runs is its early exit (the frame is clutter), more
/// blobs are dropped.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct VisionBounds {
    /// Runs per mask.
    pub runs: usize,
    /// Blobs kept per mask.
    pub blobs: usize,
}

/// The slowest of the fastest runs of one log's ticks, µs, per task and whole.
#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct Slowest {
    /// Vision.
    pub vision: f64,
    /// Observation assembly and the estimator slice.
    pub estimator: f64,
    /// The planner slice.
    pub planner: f64,
    /// The supervisor, decisions, servo laws, hand.
    pub servo: f64,
    /// The whole tick.
    pub tick: f64,
}

/// One timed log: which inputs, and what they cost.
#[derive(Clone, Debug, Serialize)]
pub struct LogTiming {
    /// Its index (`--only-tick LOG:TICK`): [`VARIANTS`] × its source + its kind's place.
    pub log_index: usize,
    /// Which inputs.
    pub inputs: InputKind,
    /// The simulated throw it is made of (its index in the campaign).
    pub throw: Option<usize>,
    /// Its `--log` file.
    pub log: Option<String>,
    /// Ticks timed.
    pub ticks: usize,
    /// The slowest fastest runs.
    pub fastest_max_us: Slowest,
    /// The largest work of any of its ticks, per task.
    pub max_work: TickWork,
    /// The vision task's largest labelling work.
    pub max_vision: VisionWork,
    /// Frames whose ball mask had more runs than the labeller takes (its early exit).
    pub labeller_errors: u32,
}

/// A source log as it was read, with every check: its chunks' and its data section's
/// checksums verified, and frame pixels in its ticks (a log that fails either is refused).
#[derive(Clone, Debug, Serialize)]
pub struct Source {
    /// Its `--log` file.
    pub log: Option<String>,
    /// The simulated throw it is (its index in the campaign).
    pub throw: Option<usize>,
    /// Ticks it holds.
    pub ticks: usize,
    /// Its ticks timed, every kind of inputs made of it.
    pub ticks_timed: usize,
    /// Frames with their pixels.
    pub frames: usize,
    /// Their pixels.
    pub pixels: u64,
    /// Its checksums: always `verified`, since a log that fails one is refused.
    pub crc: &'static str,
}

impl Source {
    /// What `log` holds; an error naming `name` if its ticks carry no frame pixels.
    fn of(log: &Log, name: &Path) -> Result<Self, WcetError> {
        let frames = log.inputs.iter().filter_map(|i| i.frame.as_ref());
        let with_pixels = frames.clone().filter(|f| !f.pixels.is_empty());
        let pixels = with_pixels.clone().map(|f| u64::from(f.width) * u64::from(f.height)).sum();
        if pixels == 0 {
            let (ticks, frames) = (log.inputs.len(), frames.count());
            return Err(WcetError::NoPixels { path: name.to_path_buf(), ticks, frames });
        }
        Ok(Self {
            log: None,
            throw: None,
            ticks: log.inputs.len(),
            ticks_timed: 0,
            frames: with_pixels.count(),
            pixels,
            crc: "verified",
        })
    }
}

/// The log at `path`, read with every check: damage (a checksum, a cut, zeroed bytes) is
/// an error naming the file and the record, not a shorter log.
fn read_checked(path: &Path) -> Result<Log, WcetError> {
    let error = |error| WcetError::Log { path: path.to_path_buf(), error };
    let mut log = read_log(path).map_err(error)?;
    log.damage.take().map_or(Ok(log), |damage| Err(error(damage)))
}

/// What `wcet` measured.
#[derive(Clone, Debug, Serialize)]
pub struct WcetReport {
    /// Ticks timed, all logs.
    pub ticks: usize,
    /// Runs per tick.
    pub repeats: u32,
    /// SCHED_FIFO priority, if in force.
    pub fifo_priority: Option<i32>,
    /// The fastest run of each tick, over all ticks.
    pub fastest: Spread,
    /// The slowest run of each tick, over all ticks.
    pub slowest: Spread,
    /// Per task, in docs/design.md §3's order.
    pub tasks: Vec<TaskTiming>,
    /// The whole-tick budget (docs/design.md §3), µs, and the worst fastest run's share of the
    /// 2 ms tick.
    pub budget_us: f64,
    /// Worst fastest run / 2 ms.
    pub tick_fraction: f64,
    /// The largest work of any tick, per task, and the declared bounds.
    pub max_work: TickWork,
    /// See `max_work`.
    pub work_bounds: TickWork,
    /// The vision task's largest labelling work of any frame, and the labeller's bounds.
    pub max_vision: VisionWork,
    /// See `max_vision`.
    pub vision_bounds: VisionBounds,
    /// Each source log, as read and checked, by source.
    pub sources: Vec<Source>,
    /// Each log timed, by log index.
    pub logs: Vec<LogTiming>,
    /// The tick with the most work: the one to count with callgrind
    /// (`--only-tick LOG:TICK`).
    pub heaviest: Heaviest,
}

impl WcetReport {
    /// The budgets of docs/design.md §3 that a tick's fastest run exceeded: each task's by
    /// name, then `"tick"` for the whole tick's.
    pub fn exceeded(&self) -> Vec<&'static str> {
        let tasks = self.tasks.iter().filter(|t| t.fastest.max_us > t.budget_us).map(|t| t.task);
        tasks.chain((self.fastest.max_us > self.budget_us).then_some("tick")).collect()
    }
}

/// Where the tick with the most work is.
#[derive(Clone, Debug, Serialize)]
pub struct Heaviest {
    /// Which log, from 0 (see [`LogTiming::log_index`]).
    pub log_index: usize,
    /// Its inputs.
    pub inputs: InputKind,
    /// Its file, for `--log` runs.
    pub log: Option<String>,
    /// The tick.
    pub tick: u64,
}

/// A simulated throw of campaign `seed`, recorded with its frames and read back.
pub fn simulated_log(world: &WorldConfig, seed: u64, index: usize) -> Result<Log, WcetError> {
    // One file per call: tests record in parallel in one process.
    static CALLS: AtomicU64 = AtomicU64::new(0);
    let call = CALLS.fetch_add(1, Ordering::Relaxed);
    let path = std::env::temp_dir().join(format!("eyecatch-wcet-{}-{call}.mcap", std::process::id()));
    let recorders = Recorders { log: Some(LogRequest { path: &path, frames: true }), ..Default::default() };
    let log = run_throw_recorded(world, &CatcherConfig::default(), seed, index as u64, recorders)
        .map_err(WcetError::Rig)
        .and_then(|_| read_checked(&path));
    let _ = std::fs::remove_file(&path);
    log
}

/// The source logs, by index, each with what it holds: `request.logs`, or simulated
/// throws until there are `request.ticks` ticks; with `only`, just that one.
fn sources(request: &WcetRequest, only: Option<usize>) -> Result<Vec<(usize, Log, Source)>, WcetError> {
    let wanted = |i: usize| only.is_none_or(|o| o == i);
    if !request.logs.is_empty() {
        let open = |(i, p): (usize, &PathBuf)| {
            let log = read_checked(p)?;
            let source = Source { log: Some(p.display().to_string()), ..Source::of(&log, p)? };
            Ok((i, log, source))
        };
        return request.logs.iter().enumerate().filter(|(i, _)| wanted(*i)).map(open).collect();
    }
    let simulated = |i: usize| -> Result<(usize, Log, Source), WcetError> {
        let log = simulated_log(&request.world, request.seed, i)?;
        let source = Source { throw: Some(i), ..Source::of(&log, Path::new(&format!("throw {i}")))? };
        Ok((i, log, source))
    };
    if let Some(i) = only {
        return Ok(vec![simulated(i)?]);
    }
    let (mut logs, mut ticks) = (Vec::new(), 0);
    while ticks < request.ticks {
        let source = simulated(logs.len())?;
        ticks += source.1.inputs.len();
        logs.push(source);
    }
    Ok(logs)
}

/// One run of one tick: kept out of line so callgrind can count it alone
/// (`--toggle-collect=*measured_tick*`, with the `()` probe).
#[inline(never)]
pub fn measured_tick(
    catcher: &mut Catcher,
    input: &TickInput,
    sensor: (u32, u32),
    probe: &mut impl TaskProbe,
) -> Option<Outputs> {
    input.inputs(sensor).ok().map(|inputs| catcher.tick_probed(&inputs, probe))
}

/// Per tick timed, ns: its fastest and slowest runs, and each task's fastest (by
/// `Task as usize`).
#[derive(Default)]
struct Timings {
    fastest: Vec<u64>,
    slowest: Vec<u64>,
    tasks: [Vec<u64>; TASKS],
}

/// Everything measured so far, over all logs.
#[derive(Default)]
struct Tally {
    timings: Timings,
    max_work: TickWork,
    max_vision: VisionWork,
    logs: Vec<LogTiming>,
    /// (log index, tick, weight).
    heaviest: Option<(usize, u64, f64)>,
}

/// How much work a tick did, as one number: the work counts weighted by the per-unit
/// costs of the benchmarks (ns), to find the heaviest tick without a clock.
fn weight(w: &TickWork, v: &VisionWork) -> f64 {
    w.pixels as f64 * 10.0
        + (v.runs[0] + v.runs[1]) as f64 * RUN_NS
        + v.adapt_samples as f64 * ADAPT_NS
        + (w.lm_iterations as f64 + w.linear_solves as f64) * w.lm_observations as f64 * 100.0
        + w.candidates as f64 * 500.0
        + w.reach_steps as f64 * 1500.0
}

/// A run labelled, with its share of both masks' opening, ns: set from the timed cost of
/// the pattern's runs over their background (docs/benchmarks.md, the vision task). The
/// weights only rank ticks; callgrind counts the one picked.
const RUN_NS: f64 = 30.0;

/// A sample of the found ball's box, which the detector reads again to adapt its colour,
/// ns: about 70 instructions (callgrind).
const ADAPT_NS: f64 = 10.0;

/// Times every tick of the logs, each kind of inputs up to `request.ticks`; with
/// `only_tick = Some((log, tick))`, runs just that tick once (after replaying up to it)
/// and times nothing.
pub fn run(
    request: &WcetRequest,
    fifo: Option<i32>,
    only_tick: Option<(usize, u64)>,
) -> Result<WcetReport, WcetError> {
    let kinds = InputKind::variants(!request.logs.is_empty());
    let mut sources = sources(request, only_tick.map(|(k, _)| k / VARIANTS))?;
    if let Some((k, tick)) = only_tick {
        let (_, log, _) =
            sources.first().ok_or(WcetError::NoSuchLog { log: k, logs: VARIANTS * request.logs.len() })?;
        run_alone(log, kinds[k % VARIANTS], tick)
            .and_then(|found| if found { Ok(()) } else { Err(WcetError::NoSuchTick { log: k, tick }) })?;
        let sources = sources.into_iter().map(|(_, _, s)| s).collect();
        return Ok(report(request, fifo, Tally::default(), sources));
    }
    let mut tally = Tally::default();
    let mut timed = [0; VARIANTS];
    for (source, log, evidence) in &mut sources {
        for (v, &kind) in kinds.iter().enumerate() {
            let k = VARIANTS * *source + v;
            // The simulated throws fill one budget; each --log file has its own.
            let budget = if request.logs.is_empty() { request.ticks - timed[v] } else { request.ticks };
            let summary = time_log(log, kind, request, budget, k, &mut tally)?;
            timed[v] += summary.ticks;
            evidence.ticks_timed += summary.ticks;
            tally.logs.push(LogTiming { throw: evidence.throw, log: evidence.log.clone(), ..summary });
        }
    }
    if timed.iter().all(|&t| t == 0) {
        return Err(WcetError::NothingTimed);
    }
    Ok(report(request, fifo, tally, sources.into_iter().map(|(_, _, s)| s).collect()))
}

/// Replays `log` as `kind` gives it up to `tick`, uncounted, and runs that tick once;
/// false if the log has no such tick.
fn run_alone(log: &Log, kind: InputKind, tick: u64) -> Result<bool, WcetError> {
    let mut replay = Replay::new(log, kind)?;
    while let Some(input) = replay.next_input() {
        if input.tick == tick {
            let mut catcher = replay.catcher().clone();
            std::hint::black_box(measured_tick(&mut catcher, &input, replay.sensor(), &mut ()));
            return Ok(true);
        }
        replay.tick(&input);
    }
    Ok(false)
}

/// Times up to `budget` ticks of `log` as `kind` gives them (log index `k`) into `tally`;
/// their summary.
fn time_log(
    log: &Log,
    kind: InputKind,
    request: &WcetRequest,
    budget: usize,
    k: usize,
    tally: &mut Tally,
) -> Result<LogTiming, WcetError> {
    let mut replay = Replay::new(log, kind)?;
    let mut shadow = Detector::new(&log.config.vision, &log.config.camera).map_err(WcetError::Firmware)?;
    let sensor = replay.sensor();
    let mut summary = LogTiming {
        log_index: k,
        inputs: kind,
        throw: None,
        log: None,
        ticks: 0,
        fastest_max_us: Slowest::default(),
        max_work: TickWork::default(),
        max_vision: VisionWork::default(),
        labeller_errors: 0,
    };
    while summary.ticks < budget
        && let Some(input) = replay.next_input()
    {
        let (mut low, mut high, mut tasks) = (u64::MAX, 0u64, [u64::MAX; TASKS]);
        for _ in 0..request.repeats {
            let mut copy = replay.catcher().clone();
            let mut watch = Stopwatch::start();
            let start = Instant::now();
            let out = measured_tick(&mut copy, &input, sensor, &mut watch);
            let ns = nanos(start.elapsed());
            std::hint::black_box(out);
            (low, high) = (low.min(ns), high.max(ns));
            for (fastest, ns) in tasks.iter_mut().zip(watch.ns) {
                *fastest = (*fastest).min(ns);
            }
        }
        let Some(out) = replay.tick(&input) else { break };
        let frame = input.inputs(sensor).ok().and_then(|i| i.frame);
        let vision = match (frame, out.telemetry.searched) {
            (Some(frame), Some(w)) => shadow.search_as_tracked(&frame, w).ok(),
            _ => None,
        };
        summary.labeller_errors += u32::from(vision.is_some_and(|r| r.ball == Err(Miss::Clutter)));
        let vision = vision.map(|r| VisionWork::of(&r)).unwrap_or_default();
        let w = out.work;
        summary.ticks += 1;
        summary.max_work = summary.max_work.max(&w);
        summary.max_vision = summary.max_vision.max(&vision);
        let us = |ns: u64| ns as f64 * 1e-3;
        let m = &mut summary.fastest_max_us;
        for (slot, ns) in [&mut m.vision, &mut m.estimator, &mut m.planner, &mut m.servo, &mut m.tick]
            .into_iter()
            .zip(tasks.iter().chain([&low]))
        {
            *slot = slot.max(us(*ns));
        }
        if tally.heaviest.is_none_or(|h| weight(&w, &vision) > h.2) {
            tally.heaviest = Some((k, input.tick, weight(&w, &vision)));
        }
        let t = &mut tally.timings;
        t.fastest.push(low);
        t.slowest.push(high);
        for (all, ns) in t.tasks.iter_mut().zip(tasks) {
            all.push(ns);
        }
    }
    tally.max_work = tally.max_work.max(&summary.max_work);
    tally.max_vision = tally.max_vision.max(&summary.max_vision);
    Ok(summary)
}

/// The report of what `tally` holds.
fn report(request: &WcetRequest, fifo: Option<i32>, tally: Tally, sources: Vec<Source>) -> WcetReport {
    let Tally { timings: Timings { fastest, slowest, tasks }, max_work, max_vision, logs, heaviest } = tally;
    // Both in `Task` order.
    let tasks = TASK_BUDGETS_NS
        .iter()
        .zip(tasks)
        .map(|(&(task, budget_ns), ns)| TaskTiming {
            task: task.name(),
            budget_us: budget_ns as f64 * 1e-3,
            ticks: ns.len(),
            fastest: Spread::of(ns),
        })
        .collect();
    let fastest = Spread::of(fastest);
    let (log_index, tick) = heaviest.map_or((0, 0), |h| (h.0, h.1));
    let kinds = InputKind::variants(!request.logs.is_empty());
    WcetReport {
        ticks: slowest.len(),
        repeats: request.repeats,
        fifo_priority: fifo,
        slowest: Spread::of(slowest),
        tasks,
        budget_us: TICK_BUDGET_NS as f64 * 1e-3,
        tick_fraction: fastest.max_us * 1e3 / TICK_NS as f64,
        fastest,
        max_work,
        work_bounds: WORK_BOUNDS,
        max_vision,
        vision_bounds: VisionBounds { runs: MAX_RUNS, blobs: MAX_BLOBS },
        sources,
        logs,
        heaviest: Heaviest {
            log_index,
            inputs: kinds[log_index % VARIANTS],
            log: request.logs.get(log_index / VARIANTS).map(|p| p.display().to_string()),
            tick,
        },
    }
}
