//! `eyecatch-rt`: the real-time host's command. So far its worst-case timing test,
//! `eyecatch-rt wcet` (see `host_sim::wcet`).

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// eyecatch on the real-time host.
#[derive(Debug, Parser)]
#[command(name = "eyecatch-rt", version)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// The worst-case timing test: the firmware tick timed on recorded inputs (simulated
    /// throws, or `--log` files), each tick run `--repeats` times on copies of its state,
    /// under SCHED_FIFO unless `--no-rt`. Prints JSON; exits 1 if the slowest fastest run
    /// of a tick exceeds the 600 µs budget (DESIGN.md §3), under SCHED_FIFO only.
    Wcet {
        /// Ticks to time.
        #[arg(long, value_name = "N", default_value_t = 5000)]
        ticks: usize,
        /// Runs of each tick.
        #[arg(long, value_name = "R", default_value_t = 5)]
        repeats: u32,
        /// Campaign seed of the simulated throws.
        #[arg(long, value_name = "S", default_value_t = 1)]
        seed: u64,
        /// Time these logs' ticks instead (a robot's recorded throws).
        #[arg(long = "log", value_name = "FILE.mcap")]
        logs: Vec<PathBuf>,
        /// World config of the simulated throws (e.g. `[camera] frame_period_ns = 2000000`:
        /// a frame every tick fills the observation buffer, the estimator's worst case).
        #[arg(long, value_name = "FILE.toml", conflicts_with = "logs")]
        world: Option<PathBuf>,
        /// Run as an ordinary process (a laptop, CI): report only.
        #[arg(long)]
        no_rt: bool,
        /// SCHED_FIFO priority.
        #[arg(long, value_name = "P", default_value_t = 80, value_parser = clap::value_parser!(i32).range(1..=99))]
        priority: i32,
        /// Run only tick T of the K-th throw once, untimed (for `valgrind --tool=callgrind
        /// --toggle-collect='*measured_tick*'`), as LOG:T with LOG the throw's index.
        #[arg(long, value_name = "K:T", value_parser = parse_tick)]
        only_tick: Option<(usize, u64)>,
    },
}

fn parse_tick(s: &str) -> Result<(usize, u64), String> {
    let (k, t) = s.split_once(':').ok_or("expected K:T")?;
    Ok((k.parse().map_err(|e| format!("K: {e}"))?, t.parse().map_err(|e| format!("T: {e}"))?))
}

fn main() -> ExitCode {
    let Command::Wcet { ticks, repeats, seed, logs, world, no_rt, priority, only_tick } =
        Cli::parse().command;
    let world = match host_sim::campaign::load_world(world.as_deref()) {
        Ok(w) => w,
        Err(e) => {
            let _ = writeln!(std::io::stderr(), "error: {e}");
            return ExitCode::from(2);
        }
    };
    let fifo = (!no_rt).then_some(priority);
    if let Some(p) = fifo
        && let Err(e) = hal::rt::enter_real_time(p, None)
    {
        let _ = writeln!(std::io::stderr(), "error: SCHED_FIFO {p}: {e}");
        return ExitCode::from(2);
    }
    let request = host_sim::wcet::WcetRequest { ticks, repeats, seed, logs, world };
    match host_sim::wcet::run(&request, fifo, only_tick) {
        Ok(report) => {
            let line = serde_json::to_string(&report).unwrap_or_default();
            let _ = writeln!(std::io::stdout(), "{line}");
            let over = report.fastest.max_us > report.budget_us;
            if over && fifo.is_some() { ExitCode::from(1) } else { ExitCode::SUCCESS }
        }
        Err(e) => {
            let _ = writeln!(std::io::stderr(), "error: {e}");
            e.exit_code()
        }
    }
}
