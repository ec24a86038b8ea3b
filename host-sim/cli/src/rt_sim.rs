//! `eyecatch rt-sim`: the catcher against the simulated world, paced in real time on the
//! host's monotonic clock — the dry run before a real robot. Optionally the process runs
//! under SCHED_FIFO with its memory locked, as the real-time host will. It reports each
//! tick's compute time (device reads, firmware tick, writes) and its wake-up lateness.
//!
//! [`Pacing::TickLocked`]: the world is simulated on the same thread between ticks, one
//! tick per period, so the commands equal the virtual-time simulator's. A full camera
//! frame takes several ms to render here; a tick the simulation made late is counted
//! apart, and the wake-up latency is measured on the ticks that were slept for.
//! [`Pacing::FreeRunning`]: the world on its own thread ([`host_sim::free_run`]). Timing on
//! a shared, noisy machine is indicative only; the numbers that count come from the
//! target PC.

use serde::Serialize;

use hal::timing::Spread;

use firmware::catcher::{CatcherConfig, TICK_BUDGET_NS, TICK_NS};
use host_sim::rig::{LogRequest, RealTick, Recorders, RigError, ThrowReport, run_throw_recorded};
use host_sim::world::config::WorldConfig;

/// What a real-time run measured.
#[derive(Clone, Debug, Serialize)]
pub struct RtReport {
    /// Ticks run.
    pub ticks: usize,
    /// Whether SCHED_FIFO was in force.
    pub fifo_priority: Option<i32>,
    /// Compute time per tick.
    pub compute: Spread,
    /// Wake-up lateness, over the ticks that were slept for.
    pub wake_up_latency: Spread,
    /// Ticks the world's simulation made late (not counted in the latency).
    pub world_overruns: usize,
    /// Ticks whose compute exceeded [`TICK_BUDGET_NS`].
    pub over_budget: usize,
    /// Slept-for ticks that woke more than a whole tick late.
    pub missed_deadlines: usize,
    /// The throws, judged.
    pub throws: Vec<ThrowReport>,
}

/// How the world keeps time with the catcher.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Pacing {
    /// The world advances exactly one tick per period, on the catcher's thread: the
    /// commands are the virtual-time simulator's, bit for bit.
    TickLocked,
    /// The world runs on its own thread to the host's clock ([`host_sim::free_run`]).
    FreeRunning,
}

/// Runs throws `0..throws` of campaign `seed`, paced in real time.
pub fn run(
    world: &WorldConfig,
    firmware: &CatcherConfig,
    (seed, throws): (u64, u64),
    pacing: Pacing,
    fifo_priority: Option<i32>,
    record_dir: Option<&std::path::Path>,
) -> Result<RtReport, RigError> {
    let mut ticks: Vec<RealTick> = Vec::new();
    let mut reports = Vec::new();
    if let Some(dir) = record_dir {
        std::fs::create_dir_all(dir).map_err(|error| {
            RigError::Record(hal::recording::RecordError::Io { path: dir.to_path_buf(), error })
        })?;
    }
    for index in 0..throws {
        let path = record_dir.map(|d| host_sim::files::target::throw_log_path(d, index));
        let log = path.as_deref().map(|path| LogRequest { path, frames: true });
        reports.push(match pacing {
            Pacing::TickLocked => {
                let recorders = Recorders { real_time: Some(&mut ticks), log, ..Default::default() };
                run_throw_recorded(world, firmware, seed, index, recorders)?
            }
            Pacing::FreeRunning => {
                host_sim::free_run::run_throw(world, firmware, (seed, index), log, &mut ticks)?
            }
        });
    }
    let slept: Vec<&RealTick> = ticks.iter().filter(|t| !t.world_overran).collect();
    Ok(RtReport {
        ticks: ticks.len(),
        fifo_priority,
        compute: Spread::of(ticks.iter().map(|t| t.compute_ns).collect()),
        wake_up_latency: Spread::of(slept.iter().map(|t| t.lateness_ns).collect()),
        world_overruns: ticks.len() - slept.len(),
        over_budget: ticks.iter().filter(|t| t.compute_ns > TICK_BUDGET_NS).count(),
        missed_deadlines: slept.iter().filter(|t| t.lateness_ns > TICK_NS).count(),
        throws: reports,
    })
}
