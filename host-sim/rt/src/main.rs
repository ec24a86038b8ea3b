//! `eyecatch-rt`: the real-time host's command. `eyecatch-rt --config robot.toml` runs
//! the catcher on the robot the file names (see `eyecatch_rt::rt_host`); `eyecatch-rt wcet`
//! is the worst-case timing test (see `eyecatch_rt::wcet`).

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use host_sim::files::target::Existing;

/// Exit status: the run stopped the arm on a fault, or a timed task went over its budget.
const EXIT_FAILED: u8 = 1;
/// Exit status: the robot or the test could not start (a bad file, a device, the rights).
const EXIT_CANNOT_START: u8 = 2;

/// eyecatch on the real-time host.
#[derive(Debug, Parser)]
#[command(name = "eyecatch-rt", version, args_conflicts_with_subcommands = true)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    #[command(flatten)]
    run: RunArgs,
}

/// The catcher on a robot: prints a JSON report of the run at its end; exits 1 if the
/// firmware stopped the arm on a fault, 2 if the robot could not be started.
#[derive(Debug, clap::Args)]
struct RunArgs {
    /// The robot file: camera, arm, hand, real-time settings, the firmware's config file.
    #[arg(long, value_name = "robot.toml")]
    config: Option<PathBuf>,
    /// Stop after N ticks (once the arm is at rest); without it, at SIGINT or SIGTERM.
    #[arg(long, value_name = "N")]
    ticks: Option<u64>,
    /// Record every tick into this MCAP log (`eyecatch replay FILE --verify` checks it).
    #[arg(long, value_name = "FILE.mcap")]
    record: Option<PathBuf>,
    /// Record without the frames' pixels (the log cannot be replayed then).
    #[arg(long, requires = "record")]
    no_frames: bool,
    /// Overwrite the `--record` file if it exists (without, that is refused).
    #[arg(long, requires = "record")]
    force: bool,
    /// Run as an ordinary process (a laptop, a dry run): no SCHED_FIFO, no locked memory.
    #[arg(long)]
    no_rt: bool,
    /// Commissioning speed: the hand and the elbow at most 250 mm/s (ISO 10218-1's reduced
    /// speed), the joints at a quarter of their speed limits.
    #[arg(long)]
    reduced_speed: bool,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// The worst-case timing test: the firmware tick timed on recorded inputs (simulated
    /// throws, or `--log` files) and on adversarial versions of them (their frames replaced
    /// by patterns at the detector's work limits), each tick run `--repeats` times on
    /// copies of its state,
    /// under SCHED_FIFO unless `--no-rt`. Prints JSON, per task and per tick; exits 1 if
    /// a task's or the tick's slowest fastest run exceeds its budget (docs/design.md §3), under
    /// SCHED_FIFO only (the budgets over budget are named on stderr either way).
    Wcet {
        /// Ticks to time, of each kind of input (recorded, and each adversarial variant):
        /// in all over the simulated throws, or of each `--log` file.
        #[arg(long, value_name = "N", default_value_t = 5000, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..))]
        ticks: usize,
        /// Runs of each tick.
        #[arg(long, value_name = "R", default_value_t = 5, value_parser = clap::value_parser!(u32).range(1..))]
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
        /// Run only tick T of log K once, untimed (for `valgrind --tool=callgrind
        /// --toggle-collect='*measured_tick*'`), K as the report's `logs` and `heaviest`
        /// number them.
        #[arg(long, value_name = "K:T", value_parser = parse_tick)]
        only_tick: Option<(usize, u64)>,
    },
}

fn parse_tick(s: &str) -> Result<(usize, u64), String> {
    let (k, t) = s.split_once(':').ok_or("expected K:T")?;
    Ok((k.parse().map_err(|e| format!("K: {e}"))?, t.parse().map_err(|e| format!("T: {e}"))?))
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Some(Command::Wcet { ticks, repeats, seed, logs, world, no_rt, priority, only_tick }) => wcet(
            eyecatch_rt::wcet::WcetRequest { ticks, repeats, seed, logs, world: Default::default() },
            world,
            no_rt,
            priority,
            only_tick,
        ),
        None => run(cli.run),
    }
}

fn run(args: RunArgs) -> ExitCode {
    let Some(robot) = args.config else {
        let _ = writeln!(
            std::io::stderr(),
            "error: give the robot file (--config robot.toml) or a command (--help)"
        );
        return ExitCode::from(EXIT_CANNOT_START);
    };
    let request = eyecatch_rt::rt_host::RunRequest {
        robot,
        ticks: args.ticks,
        record: args.record,
        frames: !args.no_frames,
        existing: if args.force { Existing::Replace } else { Existing::RefuseUnlessForced },
        no_rt: args.no_rt,
        reduced_speed: args.reduced_speed,
    };
    // The operator's (and a test's) sign that the arm is enabled and the ticks run.
    let ready = |fifo: Option<i32>| {
        let process = fifo.map_or("an ordinary process".to_string(), |p| format!("SCHED_FIFO {p}"));
        let _ = writeln!(
            std::io::stderr(),
            "eyecatch-rt: running, {process}; SIGINT or SIGTERM stops it once the arm is at rest"
        );
    };
    match eyecatch_rt::rt_host::run(&request, ready) {
        Ok(report) => {
            let line = serde_json::to_string(&report).unwrap_or_default();
            let _ = writeln!(std::io::stdout(), "{line}");
            if report.fault.is_some() { ExitCode::from(EXIT_FAILED) } else { ExitCode::SUCCESS }
        }
        Err(e) => {
            let _ = writeln!(std::io::stderr(), "error: {e}");
            ExitCode::from(EXIT_CANNOT_START)
        }
    }
}

fn wcet(
    mut request: eyecatch_rt::wcet::WcetRequest,
    world: Option<PathBuf>,
    no_rt: bool,
    priority: i32,
    only_tick: Option<(usize, u64)>,
) -> ExitCode {
    request.world = match host_sim::campaign::load_world(world.as_deref()) {
        Ok(w) => w,
        Err(e) => {
            let _ = writeln!(std::io::stderr(), "error: {e}");
            return ExitCode::from(EXIT_CANNOT_START);
        }
    };
    let fifo = (!no_rt).then_some(priority);
    if let Some(p) = fifo
        && let Err(e) = hal::rt::enter_real_time(p, None)
    {
        let _ = writeln!(std::io::stderr(), "error: SCHED_FIFO {p}: {e}");
        return ExitCode::from(EXIT_CANNOT_START);
    }
    match eyecatch_rt::wcet::run(&request, fifo, only_tick) {
        Ok(report) => {
            let line = serde_json::to_string(&report).unwrap_or_default();
            let _ = writeln!(std::io::stdout(), "{line}");
            let over = report.exceeded();
            if !over.is_empty() {
                let _ = writeln!(std::io::stderr(), "over budget: {}", over.join(", "));
            }
            if !over.is_empty() && fifo.is_some() { ExitCode::from(EXIT_FAILED) } else { ExitCode::SUCCESS }
        }
        Err(e) => {
            let _ = writeln!(std::io::stderr(), "error: {e}");
            ExitCode::from(EXIT_CANNOT_START)
        }
    }
}
