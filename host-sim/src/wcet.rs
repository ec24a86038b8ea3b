//! `eyecatch-rt wcet`: the worst-case timing test, cyclictest-style. The firmware tick is
//! timed on recorded inputs — simulated throws (by default) or a robot's own logs — each
//! tick run `repeats` times on copies of the catcher's state before it (so every run of a
//! tick does the same work), optionally under SCHED_FIFO with locked memory.
//!
//! Per tick it keeps the fastest run (the code's cost) and the slowest (with whatever the
//! machine added), and each task's fastest run; it reports their spreads over all ticks
//! against the budgets of DESIGN.md §3, the heaviest work counts against the declared
//! bounds, and the tick with the most work, which `--only-tick` runs once for callgrind.

use std::path::{Path, PathBuf};
use std::time::Instant;

use firmware::catcher::{
    Catcher, Outputs, TASK_BUDGETS_NS, TICK_BUDGET_NS, TICK_NS, TaskProbe, TickWork, WORK_BOUNDS,
};
use hal::recording::{Log, TickInput, read_log};
use serde::Serialize;

use crate::error::CliError;
use crate::rig::{LogRequest, Recorders, WorldConfig, run_throw_recorded};
use crate::timing::{Spread, Stopwatch, TASKS, nanos};

/// What to time.
#[derive(Clone, Debug)]
pub struct WcetRequest {
    /// Ticks to time (throws are simulated until there are as many).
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
    /// The task: its row of DESIGN.md §3's budgets.
    pub task: &'static str,
    /// Its budget, µs.
    pub budget_us: f64,
    /// Ticks timed: all of them, those it had no work in too.
    pub ticks: usize,
    /// Its fastest run in each tick (the fastest of its own times over the runs, so what
    /// the machine added to other tasks does not count against it).
    pub fastest: Spread,
}

/// What `wcet` measured.
#[derive(Clone, Debug, Serialize)]
pub struct WcetReport {
    /// Ticks timed.
    pub ticks: usize,
    /// Runs per tick.
    pub repeats: u32,
    /// SCHED_FIFO priority, if in force.
    pub fifo_priority: Option<i32>,
    /// The fastest run of each tick, over all ticks.
    pub fastest: Spread,
    /// The slowest run of each tick, over all ticks.
    pub slowest: Spread,
    /// Per task, in DESIGN.md §3's order.
    pub tasks: Vec<TaskTiming>,
    /// The whole-tick budget (DESIGN.md §3), µs, and the worst fastest run's share of the
    /// 2 ms tick.
    pub budget_us: f64,
    /// Worst fastest run / 2 ms.
    pub tick_fraction: f64,
    /// The largest work of any tick, per task, and the declared bounds.
    pub max_work: TickWork,
    /// See `max_work`.
    pub work_bounds: TickWork,
    /// The tick with the most work: the one to count with callgrind
    /// (`--only-tick LOG:TICK`).
    pub heaviest: Heaviest,
}

impl WcetReport {
    /// The budgets of DESIGN.md §3 that a tick's fastest run exceeded: each task's by
    /// name, then `"tick"` for the whole tick's.
    pub fn exceeded(&self) -> Vec<&'static str> {
        let tasks = self.tasks.iter().filter(|t| t.fastest.max_us > t.budget_us).map(|t| t.task);
        tasks.chain((self.fastest.max_us > self.budget_us).then_some("tick")).collect()
    }
}

/// Where the tick with the most work is.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Heaviest {
    /// Which log (or simulated throw), from 0.
    pub log_index: usize,
    /// Its file, for `--log` runs.
    pub log: Option<String>,
    /// The tick.
    pub tick: u64,
}

/// The logs to time: `request.logs`, or simulated throws recorded into `scratch` until
/// there are `request.ticks` ticks, or `throws` throws if given.
fn logs(request: &WcetRequest, scratch: &Path, throws: Option<usize>) -> Result<Vec<Log>, CliError> {
    let open = |p: &Path| read_log(p).map_err(|error| CliError::Log { path: p.to_path_buf(), error });
    if !request.logs.is_empty() {
        return request.logs.iter().map(|p| open(p)).collect();
    }
    std::fs::create_dir_all(scratch)
        .map_err(|error| CliError::Write { path: scratch.to_path_buf(), error })?;
    let (world, firmware) = (&request.world, firmware::catcher::CatcherConfig::default());
    let (mut logs, mut ticks) = (Vec::new(), 0);
    for index in 0.. {
        if throws.map_or(ticks >= request.ticks, |n| logs.len() >= n) {
            break;
        }
        let path = scratch.join(format!("throw_{index:04}.mcap"));
        let recorders =
            Recorders { log: Some(LogRequest { path: &path, frames: true }), ..Default::default() };
        run_throw_recorded(world, &firmware, request.seed, index, recorders).map_err(CliError::Rig)?;
        let log = open(&path)?;
        ticks += log.inputs.len();
        logs.push(log);
        let _ = std::fs::remove_file(&path);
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

/// How much work a tick did, as one number: the work counts weighted by the per-unit
/// costs of the benchmarks (ns), to find the heaviest tick without a clock.
fn weight(w: &TickWork) -> f64 {
    w.pixels as f64 * 10.0
        + (w.lm_iterations as f64 + w.linear_solves as f64) * w.lm_observations as f64 * 100.0
        + w.candidates as f64 * 500.0
        + w.reach_steps as f64 * 1500.0
}

/// Times every tick of the logs; with `only_tick = Some((log, tick))`, runs just that
/// tick once (after replaying up to it) and times nothing.
pub fn run(
    request: &WcetRequest,
    fifo: Option<i32>,
    only_tick: Option<(usize, u64)>,
) -> Result<WcetReport, CliError> {
    let scratch = std::env::temp_dir().join(format!("eyecatch-wcet-{}", std::process::id()));
    let logs = logs(request, &scratch, only_tick.map(|(k, _)| k + 1));
    let _ = std::fs::remove_dir_all(&scratch);
    let logs = logs?;
    let mut timings = Timings::default();
    let mut max_work = TickWork::default();
    let mut heaviest = (0usize, 0u64, -1.0f64);
    for (k, log) in logs.iter().enumerate() {
        let sensor = (log.config.camera.width_px, log.config.camera.height_px);
        let mut catcher = Catcher::new(&log.config).map_err(CliError::Vision)?;
        for input in &log.inputs {
            if timings.fastest.len() >= request.ticks && only_tick.is_none() {
                break;
            }
            if let Some((l, t)) = only_tick {
                if (l, t) == (k, input.tick) {
                    std::hint::black_box(measured_tick(&mut catcher, input, sensor, &mut ()));
                    return Ok(report(request, fifo, Timings::default(), TickWork::default(), (0, 0)));
                }
                // Up to it, uncounted.
                if let Ok(inputs) = input.inputs(sensor) {
                    catcher.tick(&inputs);
                }
                continue;
            }
            let (mut low, mut high, mut tasks) = (u64::MAX, 0u64, [u64::MAX; TASKS]);
            for _ in 0..request.repeats.max(1) {
                let mut copy = catcher.clone();
                let mut watch = Stopwatch::start();
                let start = Instant::now();
                let out = measured_tick(&mut copy, input, sensor, &mut watch);
                let ns = nanos(start.elapsed());
                std::hint::black_box(out);
                (low, high) = (low.min(ns), high.max(ns));
                for (fastest, ns) in tasks.iter_mut().zip(watch.ns) {
                    *fastest = (*fastest).min(ns);
                }
            }
            let Ok(inputs) = input.inputs(sensor) else { break };
            let w = catcher.tick(&inputs).work;
            max_work = max_work.max(&w);
            if weight(&w) > heaviest.2 {
                heaviest = (k, input.tick, weight(&w));
            }
            timings.fastest.push(low);
            timings.slowest.push(high);
            for (all, ns) in timings.tasks.iter_mut().zip(tasks) {
                all.push(ns);
            }
        }
    }
    Ok(report(request, fifo, timings, max_work, (heaviest.0, heaviest.1)))
}

/// The report of `timings`, with the most work of any tick and where the heaviest tick
/// is (log, tick).
fn report(
    request: &WcetRequest,
    fifo: Option<i32>,
    timings: Timings,
    max_work: TickWork,
    heaviest: (usize, u64),
) -> WcetReport {
    let Timings { fastest, slowest, tasks } = timings;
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
    WcetReport {
        ticks: slowest.len(),
        repeats: request.repeats.max(1),
        fifo_priority: fifo,
        slowest: Spread::of(slowest),
        tasks,
        budget_us: TICK_BUDGET_NS as f64 * 1e-3,
        tick_fraction: fastest.max_us * 1e3 / TICK_NS as f64,
        fastest,
        max_work,
        work_bounds: WORK_BOUNDS,
        heaviest: Heaviest {
            log_index: heaviest.0,
            log: request.logs.get(heaviest.0).map(|p| p.display().to_string()),
            tick: heaviest.1,
        },
    }
}
