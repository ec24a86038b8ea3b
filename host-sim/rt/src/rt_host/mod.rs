//! `eyecatch-rt --config robot.toml`: the catcher on a robot. The robot file
//! ([`config`]) names the camera, the arm, the hand and the E-stop input; they are opened
//! ([`devices`]),
//! the tick's thread enters SCHED_FIFO with its memory locked (unless `--no-rt`), the arm
//! is brought up, and the [`hal::Runner`] ticks on the absolute 2 ms clock, recording
//! every tick if asked, until `--ticks` or SIGINT / SIGTERM.
//!
//! **Order.** Device threads (the hand's poller, the camera's capture, the recorder's
//! writer) start before SCHED_FIFO, so they run as ordinary threads and never compete with
//! the tick; the arm is enabled last, because its drives quick-stop by themselves once
//! their RPDO deadline (6 ms) passes without a cycle.
//!
//! **Ending.** A stop request is a decision of the loop, not an interrupted tick: the
//! catcher keeps ticking until the arm is at rest outside a catch (at most
//! [`WIND_DOWN_TICKS`]), then the cycle stops and the drives' own deadline holds them.
//!
//! **Timing.** Every tick's wake-up lateness and compute time go into fixed histograms
//! (1 µs bins, allocated before the first tick), reported with their percentiles.

pub mod config;
pub mod devices;

use std::collections::BTreeMap;
use std::fmt;
use std::path::PathBuf;
use std::sync::atomic::Ordering;

use firmware::catcher::{Catcher, Outputs, Phase, TASK_BUDGETS_NS};
use firmware::hand::SERVOS;
use hal::recording::{RecordError, Recorder, RecorderOptions};
use hal::rt::{MonotonicClock, RtError};
use hal::{Error, Runner, TickTiming};
use serde::Serialize;

use config::{CellConfig, CellFileError};
use devices::{OpenError, RobotArm, RobotCamera, RobotEStop, RobotHand};
use hal::timing::{Histogram, Spread, Stopwatch, TASKS};
use host_sim::files::config_file::{ConfigFileError, load_or_default, toml_or_note};
use host_sim::files::target::{Existing, TargetError, check_target};

/// The longest a stop request waits for the arm to come to rest: 3 s.
pub const WIND_DOWN_TICKS: u64 = 1500;

/// A joint velocity below this (rad/s, m/s) is at rest.
const AT_REST: f64 = 1e-3;

/// What to run.
#[derive(Clone, Debug)]
pub struct RunRequest {
    /// The robot file.
    pub robot: PathBuf,
    /// Stop after this many ticks (else at SIGINT / SIGTERM).
    pub ticks: Option<u64>,
    /// Record every tick into this MCAP log.
    pub record: Option<PathBuf>,
    /// With the frames' pixels (without, the log cannot be replayed).
    pub frames: bool,
    /// Whether an existing `record` file may be replaced.
    pub existing: Existing,
    /// An ordinary process (a laptop): no SCHED_FIFO, no locked memory.
    pub no_rt: bool,
    /// The firmware at commissioning speed ([`firmware::catcher::CatcherConfig::at_reduced_speed`]).
    pub reduced_speed: bool,
}

/// Why a run could not start.
#[derive(Debug)]
pub enum RunError {
    /// The robot file.
    Robot(CellFileError),
    /// The firmware's config file it names.
    Firmware(ConfigFileError),
    /// The firmware refused its config.
    Catcher(firmware::config::ConfigError),
    /// A device.
    Open(OpenError),
    /// SCHED_FIFO, mlockall or the signal handlers.
    Rt(RtError),
    /// The robot file's `[rt] cpu` is not one this process may run on.
    Cpu {
        /// The robot file.
        robot: PathBuf,
        /// Which CPUs there are.
        error: RtError,
    },
    /// The log.
    Record(RecordError),
    /// The log's file cannot be made (checked before anything starts).
    Target(TargetError),
}

impl fmt::Display for RunError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Robot(e) => write!(f, "{e}"),
            Self::Firmware(e) => write!(f, "{e}"),
            Self::Catcher(e) => write!(f, "firmware config: {e}"),
            Self::Open(e) => write!(f, "{e}"),
            Self::Rt(e) => write!(f, "{e}"),
            Self::Cpu { robot, error } => write!(f, "{}: [rt] cpu: {error}", robot.display()),
            Self::Record(e) => write!(f, "{e}"),
            Self::Target(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for RunError {}

/// Why the run ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Ending {
    /// `--ticks` were run, and the arm was at rest.
    Ticks,
    /// SIGINT or SIGTERM, and the arm was at rest.
    Signal,
    /// A stop was requested but the arm did not come to rest within the wind-down.
    WindDownExpired,
}

/// The timing of every tick of a run.
#[derive(Clone, Debug, Default)]
pub struct RunTiming {
    /// Wake-up lateness: started after the tick was due.
    pub lateness: Histogram,
    /// Reading the devices and the firmware tick.
    pub compute: Histogram,
    /// Each task of the firmware's, by `Task as usize`.
    pub tasks: [Histogram; TASKS],
}

impl RunTiming {
    fn add(&mut self, t: &TickTiming, tasks: &Stopwatch) {
        self.lateness.add(t.lateness_ns());
        self.compute.add(t.compute_ns());
        for (h, ns) in self.tasks.iter_mut().zip(tasks.ns) {
            h.add(ns);
        }
    }
}

/// What a run did, as JSON.
#[derive(Clone, Debug, Serialize)]
pub struct RunReport {
    /// Ticks run.
    pub ticks: u64,
    /// Why it ended.
    pub ending: Ending,
    /// SCHED_FIFO priority, if in force.
    pub fifo_priority: Option<i32>,
    /// Ticks that started a whole period late (each one the firmware's safe stop).
    pub overruns: u64,
    /// The firmware's phase at the end.
    pub phase: String,
    /// Its fault, if it stopped the arm.
    pub fault: Option<String>,
    /// The device that failed first, at which tick, and the kind of its error.
    pub first_failure: Option<FirstFailure>,
    /// Each failed device's first error, after its kind in brackets.
    pub device_errors: Vec<String>,
    /// Per servo of a Dynamixel hand, the readings that came with the overload bit: a
    /// finger stalled on the ball, expected while it grips, so counted, not a fault. None
    /// without a Dynamixel hand.
    pub hand_overloads: Option<[u32; SERVOS]>,
    /// Wake-up lateness, µs.
    pub lateness: Spread,
    /// Compute per tick, µs.
    pub compute: Spread,
    /// Per task of the firmware, µs, with its budget (docs/design.md §3).
    pub tasks: Vec<TaskSpread>,
    /// The histograms' non-empty 1 µs bins: (µs, ticks).
    pub lateness_bins: Vec<(usize, u64)>,
    /// See `lateness_bins`.
    pub compute_bins: Vec<(usize, u64)>,
    /// The log, if recorded.
    pub log: Option<LogReport>,
}

/// Which device failed first.
#[derive(Clone, Debug, Serialize)]
pub struct FirstFailure {
    /// `camera`, `arm`, `hand` or `clock`.
    pub device: String,
    /// The tick it failed in.
    pub tick: u64,
    /// Its error's kind: `disconnected`, `timeout`, `transient`, `invalid data` or
    /// `other` ([`hal::ErrorKind`]).
    pub kind: String,
}

/// One task's time per tick.
#[derive(Clone, Debug, Serialize)]
pub struct TaskSpread {
    /// The task.
    pub task: &'static str,
    /// Its budget, µs.
    pub budget_us: f64,
    /// Its time per tick, µs.
    pub spread: Spread,
}

/// What the recorder wrote.
#[derive(Clone, Debug, Serialize)]
pub struct LogReport {
    /// The file.
    pub path: String,
    /// Ticks written.
    pub ticks: u64,
    /// Ticks the queue dropped (counted in the log as well).
    pub dropped_ticks: u64,
}

/// The arm is at rest outside a catch: a stop may end the run.
fn at_rest(out: &Outputs) -> bool {
    let idle = matches!(out.phase, Phase::WaitForThrow | Phase::Done(_) | Phase::SafeStop);
    idle && out.arm.is_none_or(|c| c.qdot.iter().all(|v| v.abs() < AT_REST))
}

/// Opens the robot's devices and runs the catcher on them; `ready` is told, with the
/// SCHED_FIFO priority in force, once the arm is enabled and the first tick is due.
pub fn run(request: &RunRequest, ready: impl FnOnce(Option<i32>)) -> Result<RunReport, RunError> {
    if let Some(path) = &request.record {
        check_target(path, request.existing).map_err(RunError::Target)?;
    }
    let robot = CellConfig::load(&request.robot).map_err(RunError::Robot)?;
    if let (Some(cpu), false) = (robot.rt.cpu, request.no_rt) {
        hal::rt::check_cpu(cpu).map_err(|error| RunError::Cpu { robot: request.robot.clone(), error })?;
    }
    let firmware = load_or_default(robot.firmware.as_deref()).map_err(RunError::Firmware)?;
    let firmware = if request.reduced_speed { firmware.at_reduced_speed() } else { firmware };
    let catcher = Catcher::new(&firmware).map_err(RunError::Catcher)?;
    let sensor = (firmware.camera.width_px, firmware.camera.height_px);
    let camera = RobotCamera::open(&robot.camera, sensor).map_err(RunError::Open)?;
    let hand = RobotHand::open(&robot.hand).map_err(RunError::Open)?;
    let estop = RobotEStop::open(&robot.estop).map_err(RunError::Open)?;
    let mut recorder = match &request.record {
        Some(path) => {
            let metadata = BTreeMap::from([
                ("source".to_string(), "robot".to_string()),
                ("robot_toml".to_string(), toml_or_note(&robot)),
            ]);
            let options = RecorderOptions { frames: request.frames, ..RecorderOptions::default() };
            let config_toml = toml_or_note(&firmware);
            Some(
                Recorder::create(path, &firmware, &config_toml, &metadata, &[], options)
                    .map_err(RunError::Record)?,
            )
        }
        None => None,
    };
    let stop = hal::rt::stop_on_signals().map_err(RunError::Rt)?;
    let fifo = (!request.no_rt).then_some(robot.rt.priority);
    if let Some(p) = fifo {
        hal::rt::enter_real_time(p, robot.rt.cpu).map_err(RunError::Rt)?;
    }
    let home: [f64; 7] = firmware.robot.home().into();
    let arm = RobotArm::open(&robot.arm, &home).map_err(RunError::Open)?;
    ready(fifo);
    let mut runner = Runner::with_estop(camera, arm, hand, MonotonicClock, estop, catcher);
    let mut timing = RunTiming::default();
    let mut stop_requested: Option<(u64, Ending)> = None;
    let (ending, last) = loop {
        let mut watch = Stopwatch::start();
        let out = runner.step_with(&mut recorder, &mut watch);
        timing.add(&runner.timing(), &watch);
        let tick = runner.tick_index();
        if stop_requested.is_none() {
            if request.ticks.is_some_and(|n| tick >= n) {
                stop_requested = Some((tick, Ending::Ticks));
            } else if stop.load(Ordering::Relaxed) {
                stop_requested = Some((tick, Ending::Signal));
            }
        }
        if let Some((since, why)) = stop_requested {
            if at_rest(&out) {
                break (why, out);
            }
            if tick - since >= WIND_DOWN_TICKS {
                break (Ending::WindDownExpired, out);
            }
        }
    };
    let errors = runner.errors();
    let device_errors = [
        errors.camera.as_ref().map(|e| format!("[{}] {e}", e.kind())),
        errors.arm.as_ref().map(|e| format!("[{}] {e}", e.kind())),
        errors.hand.as_ref().map(|e| format!("[{}] {e}", e.kind())),
        errors.clock.as_ref().map(|e| format!("[{}] clock: {:?}", e.kind(), e.0)),
    ]
    .into_iter()
    .flatten()
    .collect();
    let (ticks, overruns) = (runner.tick_index(), runner.overruns());
    let first_failure = runner.failure().map(|f| FirstFailure {
        device: format!("{:?}", f.device).to_lowercase(),
        tick: f.tick,
        kind: f.kind.to_string(),
    });
    let hand_overloads = runner.hand.overloads();
    drop(runner);
    let log = match (recorder, &request.record) {
        (Some(r), Some(path)) => {
            let summary = r.finish().map_err(RunError::Record)?;
            Some(LogReport {
                path: path.display().to_string(),
                ticks: summary.ticks,
                dropped_ticks: summary.dropped_ticks,
            })
        }
        _ => None,
    };
    Ok(RunReport {
        ticks,
        ending,
        fifo_priority: fifo,
        overruns,
        phase: format!("{:?}", last.phase),
        fault: last.fault.map(|f| format!("{f:?}")),
        first_failure,
        device_errors,
        hand_overloads,
        lateness: timing.lateness.spread(),
        compute: timing.compute.spread(),
        tasks: TASK_BUDGETS_NS
            .iter()
            .zip(&timing.tasks)
            .map(|((task, budget), h)| TaskSpread {
                task: task.name(),
                budget_us: *budget as f64 * 1e-3,
                spread: h.spread(),
            })
            .collect(),
        lateness_bins: timing.lateness.bins(),
        compute_bins: timing.compute.bins(),
        log,
    })
}
