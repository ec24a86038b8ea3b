//! The `eyecatch` command line: arguments, dispatch, and the exit code of each outcome.

use std::io::{self, Write};
use std::path::PathBuf;
use std::process::ExitCode;

use crate::rt_sim::Pacing;
use clap::{Args, Parser, Subcommand};

use crate::error::CliError;
use crate::estimate::{EstimateJson, timed_solve};
use crate::output::write_json_line;
use host_sim::files::config_file::{ConfigFile, load_or_default, load_with_camera, to_toml};
use host_sim::files::obs_csv::read_observations;
use host_sim::files::target::{Existing, check_record_dir};

/// Seed of the throw when none is given.
pub const DEFAULT_SEED: u64 = 1;

/// Where a throw or the demo writes when no `--out` is given.
pub const DEFAULT_OUT_DIR: &str = "out";

/// eyecatch: catch a thrown ball with one camera in the robot's hand.
#[derive(Debug, Parser)]
#[command(name = "eyecatch", version)]
pub struct Cli {
    /// What to do (default: `throw`, seed 1, throw 0).
    #[command(subcommand)]
    pub command: Option<Command>,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Simulate a throw seen by the moving hand camera during the baseline, estimate it,
    /// and report (the estimator alone; the default command is `throw`).
    Demo(DemoArgs),
    /// Estimate a ball's trajectory from an observation file and print it as JSON.
    Estimate(EstimateArgs),
    /// Detect the ball in PNG frames and print one JSON line per frame.
    Detect(DetectArgs),
    /// Forward kinematics of the default arm (Smart-Six on its track), or of an arm from a
    /// TOML robot file or a URDF, as JSON.
    Fk {
        /// The Smart-Six alone: `--q` is joints 1–6 and the pose is the flange's in the
        /// arm's own base frame (otherwise `--q` is track + joints 1–6 and the pose is the
        /// camera's in the world frame).
        #[arg(long, conflicts_with_all = ["robot", "urdf"])]
        base: bool,
        /// An arm from a TOML robot file (`base`, `tool`, `[[joint]]` with `type`, `xyz`,
        /// `rpy`, `axis`); the pose is its tool's.
        #[arg(long, value_name = "FILE.toml", conflicts_with = "urdf")]
        robot: Option<PathBuf>,
        /// An arm from a URDF: the chain from its root link to `--tip`; the pose is the tip
        /// link's.
        #[arg(long, value_name = "FILE.urdf", requires = "tip")]
        urdf: Option<PathBuf>,
        /// The URDF link at the end of the chain.
        #[arg(long, value_name = "LINK", requires = "urdf")]
        tip: Option<String>,
        /// Joint values, comma-separated: radians (the track in metres).
        #[arg(long, value_name = "q0,...", value_parser = crate::fk::parse_joints, allow_hyphen_values = true)]
        q: crate::fk::JointValues,
    },
    /// Print the complete default configuration as TOML: the firmware's (`--config`
    /// files), or with `--world` the simulated world's (`--world` files).
    Config {
        /// Print the defaults (the only action so far; accepted for clarity in scripts).
        #[arg(long)]
        print_default: bool,
        /// The world's file instead of the firmware's.
        #[arg(long)]
        world: bool,
    },
    /// One simulated throw against the honest world, judged from ground truth (JSON).
    Throw(ThrowArgs),
    /// Many simulated throws: the catch rate and the misses by cause; `--sweep` reruns it
    /// over the values of one world parameter.
    Campaign(CampaignArgs),
    /// Simulated throws paced in real time (optionally under SCHED_FIFO): the tick's
    /// compute time and wake-up lateness on this machine, as JSON.
    RtSim {
        /// Seed and config files.
        #[command(flatten)]
        sim: SimArgs,
        /// Throws.
        #[arg(long, value_name = "N", default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..))]
        throws: u64,
        /// Run under SCHED_FIFO at this priority (1–99; needs root or CAP_SYS_NICE), with
        /// the memory locked.
        #[arg(long, value_name = "PRIORITY", value_parser = clap::value_parser!(i32).range(1..=99))]
        fifo: Option<i32>,
        /// Record every throw into DIR/throw_NNNN.mcap, as on the robot: a recorder that
        /// cannot keep up drops ticks (counted in the log) rather than delay the tick.
        #[arg(long, value_name = "DIR")]
        record_dir: Option<PathBuf>,
        /// The world on a thread of its own, on the host's clock: frames and states reach
        /// the ticks when they arrive, as on a robot (check a run with `--record-dir` and
        /// `replay --verify`). Without it the world advances one tick per period, and the
        /// commands equal `throw`'s bit for bit.
        #[arg(long)]
        free_running: bool,
        /// Overwrite logs already in the `--record-dir` (without, that is refused).
        #[arg(long, requires = "record_dir")]
        force: bool,
    },
    /// Fit the statistical trajectory prior (paper Sec. IV-D) to simulated throws, or to
    /// the release states of a scenario file (your own throws), and print it as the
    /// `[prior]` table of a config file.
    Prior {
        /// Recorded throws (MCAP logs) to fit it to: each one's last estimate.
        #[arg(value_name = "FILE.mcap")]
        logs: Vec<PathBuf>,
        /// Simulated throws to fit it to (without `--scenarios`).
        #[arg(long, value_name = "N", default_value_t = 1000, allow_negative_numbers = true)]
        simulated: u64,
        /// Seed and files: `--world` (its thrower) or `--scenarios` (every throw of it).
        #[command(flatten)]
        sim: SimArgs,
    },
    /// Replay a recorded run (MCAP) through the firmware: `--verify` checks every output
    /// bit for bit, `--config` replays with other parameters, `--plot` draws the throw.
    Replay {
        /// The log.
        #[arg(value_name = "FILE.mcap")]
        file: PathBuf,
        /// Check that every output is bit-identical to the recorded one (exit 3 if not,
        /// naming the first tick and field).
        #[arg(long)]
        verify: bool,
        /// Replay with this firmware config (what-if) and report how the outputs change.
        #[arg(long, value_name = "OTHER.toml")]
        config: Option<PathBuf>,
        /// Write the throw's plots (as `eyecatch throw`) here, from the log alone.
        #[arg(long, value_name = "DIR")]
        plot: Option<PathBuf>,
    },
    /// Import a ROS camera_info or OpenCV calibration file and print it as the `[camera]`
    /// table of a config file.
    Camera {
        /// The calibration file (YAML).
        #[arg(value_name = "CALIBRATION.yaml")]
        file: PathBuf,
    },
}

/// Arguments of `eyecatch demo`.
#[derive(Debug, Args)]
pub struct DemoArgs {
    /// Seed of the simulated throw and image noise.
    #[arg(long, value_name = "N", default_value_t = DEFAULT_SEED)]
    pub seed: u64,
    /// Directory for demo_obs.csv, demo_estimate.json and demo_truth.json.
    #[arg(long, value_name = "DIR", default_value = DEFAULT_OUT_DIR)]
    pub out: PathBuf,
    /// Estimator config file (TOML; see `eyecatch config`).
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
}

/// Options shared by `throw` and `campaign`.
#[derive(Debug, Args)]
pub struct SimArgs {
    /// Campaign seed: every throw's world derives from it.
    #[arg(long, value_name = "N", default_value_t = DEFAULT_SEED)]
    pub seed: u64,
    /// Firmware config (TOML).
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// World config (TOML): `[throw]`, `[camera]`, `[arm]`, `[hand]`, `[judge]`, `[timing]`.
    #[arg(long, value_name = "FILE")]
    pub world: Option<PathBuf>,
    /// Scenario file (TOML `[[throw]]` tables): exact throws replacing the drawn ones, by index.
    #[arg(long, value_name = "FILE")]
    pub scenarios: Option<PathBuf>,
    /// Commissioning speed: the hand and the elbow at most 250 mm/s (ISO 10218-1's reduced
    /// speed), the joints at a quarter of their speed limits.
    #[arg(long)]
    pub reduced_speed: bool,
}

/// Arguments of `eyecatch throw`.
#[derive(Debug, Args)]
pub struct ThrowArgs {
    /// Seed and config files.
    #[command(flatten)]
    pub sim: SimArgs,
    /// Which throw of the campaign.
    #[arg(long, value_name = "I", default_value_t = 0, allow_negative_numbers = true)]
    pub index: u64,
    /// Where its files go.
    #[arg(long, value_name = "DIR", default_value = DEFAULT_OUT_DIR)]
    pub out: PathBuf,
    /// Record the run into this MCAP log (replay it with `eyecatch replay`).
    #[arg(long, value_name = "FILE.mcap")]
    pub record: Option<PathBuf>,
    /// Record without the frames' pixels: every output and the Foxglove channels, a
    /// fraction of the size, but no replay.
    #[arg(long, requires = "record")]
    pub no_frames: bool,
    /// Overwrite the `--record` file if it exists (without, that is refused).
    #[arg(long, requires = "record")]
    pub force: bool,
}

impl Default for ThrowArgs {
    fn default() -> Self {
        Self {
            sim: SimArgs {
                seed: DEFAULT_SEED,
                config: None,
                world: None,
                scenarios: None,
                reduced_speed: false,
            },
            index: 0,
            out: PathBuf::from(DEFAULT_OUT_DIR),
            record: None,
            no_frames: false,
            force: false,
        }
    }
}

/// Arguments of `eyecatch campaign`.
#[derive(Debug, Args)]
pub struct CampaignArgs {
    /// Seed and config files.
    #[command(flatten)]
    pub sim: SimArgs,
    /// Throws [default: 50, or all of `--scenarios`].
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..))]
    pub throws: Option<u64>,
    /// Worker threads, 1–256 (results do not depend on it).
    #[arg(long, value_name = "N", default_value_t = 2,
          value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..=256))]
    pub threads: usize,
    /// Write the summary as JSON here (with a sweep: one summary per value, as an array).
    #[arg(long, value_name = "OUT.json")]
    pub json: Option<PathBuf>,
    /// Rerun the campaign for each value of one world parameter: NAME=a,b,c.
    #[arg(long, value_name = "NAME=a,b,c", value_parser = host_sim::campaign::parse_sweep)]
    pub sweep: Option<host_sim::campaign::Sweep>,
    /// Record every throw into DIR/throw_NNNN.mcap.
    #[arg(long, value_name = "DIR", conflicts_with = "sweep")]
    pub record_dir: Option<PathBuf>,
    /// Record without the frames' pixels (see `throw --no-frames`).
    #[arg(long, requires = "record_dir")]
    pub no_frames: bool,
    /// Overwrite logs already in the `--record-dir` (without, that is refused).
    #[arg(long, requires = "record_dir")]
    pub force: bool,
}

/// Arguments of `eyecatch estimate`.
#[derive(Debug, Args)]
pub struct EstimateArgs {
    /// Observation file: CSV with header `t,cx,cy,cz,qw,qx,qy,qz,X,Y`.
    #[arg(value_name = "OBS.csv")]
    pub observations: PathBuf,
    /// Also print the estimated position and velocity at this time (s since the first observation).
    #[arg(long, value_name = "T", allow_negative_numbers = true)]
    pub at: Option<f64>,
    /// Estimator config file (TOML; see `eyecatch config`).
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Run the whole solve N times and report the mean time per solve (`solve_us`).
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..), allow_negative_numbers = true)]
    pub repeat: Option<u32>,
}

/// Arguments of `eyecatch detect`.
#[derive(Debug, Args)]
pub struct DetectArgs {
    /// Config file with `[vision]` and `[camera]` (TOML; see `eyecatch config`).
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Camera calibration: a ROS camera_info YAML or an OpenCV calibration file.
    #[arg(long, value_name = "FILE")]
    pub camera: Option<PathBuf>,
    /// Search only this window of each image, x,y,w,h in pixels.
    #[arg(long, value_name = "x,y,w,h", value_parser = crate::detect::parse_roi, allow_hyphen_values = true)]
    pub roi: Option<firmware::vision::Window>,
    /// The frames (PNG).
    #[arg(value_name = "FRAME.png", required = true)]
    pub frames: Vec<PathBuf>,
}

/// Runs `cli`, printing results to `stdout`.
pub fn run(cli: Cli, stdout: &mut impl Write) -> Result<(), CliError> {
    match cli.command {
        None => throw(&ThrowArgs::default(), stdout),
        Some(Command::Demo(args)) => crate::demo::run(args.seed, &args.out, args.config.as_deref(), stdout),
        Some(Command::Estimate(args)) => estimate(&args, stdout),
        Some(Command::Detect(args)) => crate::detect::run(
            &crate::detect::DetectRequest {
                config: args.config.as_deref(),
                camera: args.camera.as_deref(),
                roi: args.roi,
                frames: &args.frames,
            },
            stdout,
        ),
        Some(Command::Camera { file }) => {
            let intrinsics =
                host_sim::files::calibration::load_calibration(&file).map_err(CliError::Calibration)?;
            let text = host_sim::files::calibration::camera_toml(&intrinsics).map_err(CliError::Toml)?;
            stdout.write_all(text.as_bytes()).map_err(CliError::Stdout)
        }
        Some(Command::Fk { base, robot, urdf, tip, q }) => {
            let arm = match (robot, urdf, tip) {
                (Some(path), _, _) => crate::fk::Arm::Robot(path),
                (None, Some(path), Some(tip)) => crate::fk::Arm::Urdf { path, tip },
                _ => crate::fk::Arm::Default { base },
            };
            crate::fk::run(&arm, &q.0, stdout)
        }
        Some(Command::Throw(args)) => throw(&args, stdout),
        Some(Command::Campaign(args)) => campaign(&args, stdout),
        Some(Command::RtSim { sim, throws, fifo, record_dir, free_running, force }) => {
            if let Some(dir) = &record_dir {
                check_record_dir(dir, throws, existing(force)).map_err(CliError::Target)?;
            }
            let (world, firmware) = sim_configs(&sim)?;
            if let Some(priority) = fifo {
                hal::rt::enter_real_time(priority, None).map_err(CliError::RealTime)?;
            }
            let pacing = if free_running { Pacing::FreeRunning } else { Pacing::TickLocked };
            let report = crate::rt_sim::run(
                &world,
                &firmware,
                (sim.seed, throws),
                pacing,
                fifo,
                record_dir.as_deref(),
            )
            .map_err(CliError::Rig)?;
            write_json_line(stdout, &report).map_err(CliError::Stdout)
        }
        Some(Command::Replay { file, verify, config, plot }) => crate::replay::run(
            &file,
            &crate::replay::ReplayRequest { verify, config: config.as_deref(), plot: plot.as_deref() },
            stdout,
        ),
        Some(Command::Prior { logs, simulated, sim }) => {
            if !logs.is_empty() {
                return print_prior(crate::replay::fit_prior(&logs)?, stdout);
            }
            let (world, firmware) = sim_configs(&sim)?;
            let throws = if sim.scenarios.is_some() { world.scripted.len() as u64 } else { simulated };
            let (prior, seen) = host_sim::campaign::fit_simulated_prior(&world, &firmware, sim.seed, throws)
                .map_err(CliError::Prior)?;
            if seen < throws as usize {
                writeln!(
                    stdout,
                    "# {} of the {throws} throws were never seen; fitted to the rest",
                    throws as usize - seen
                )
                .map_err(CliError::Stdout)?;
            }
            print_prior(prior, stdout)
        }
        Some(Command::Config { print_default: _, world }) => {
            let text = if world {
                host_sim::campaign::world_to_toml(&Default::default()).map_err(CliError::Toml)?
            } else {
                to_toml(&ConfigFile::default()).map_err(CliError::Toml)?
            };
            stdout.write_all(text.as_bytes()).map_err(CliError::Stdout)
        }
    }
}

/// Prints `prior` as the `[prior]` table of a config file.
fn print_prior(prior: firmware::estimate::ThrowPrior, stdout: &mut impl Write) -> Result<(), CliError> {
    #[derive(serde::Serialize)]
    struct Table {
        prior: firmware::estimate::ThrowPrior,
    }
    let text = toml::to_string(&Table { prior }).map_err(CliError::Toml)?;
    stdout.write_all(text.as_bytes()).map_err(CliError::Stdout)
}

/// Runs `cli` as the process: errors go to stderr and become the exit code.
pub fn main(cli: Cli) -> ExitCode {
    match run(cli, &mut io::stdout().lock()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            // Nothing is left to tell if stderr itself is gone.
            let _ = writeln!(io::stderr(), "error: {e}");
            e.exit_code()
        }
    }
}

/// `eyecatch estimate`.
fn throw(args: &ThrowArgs, stdout: &mut impl Write) -> Result<(), CliError> {
    let (world, firmware) = sim_configs(&args.sim)?;
    if let Some(path) = &args.sim.scenarios
        && args.index >= world.scripted.len() as u64
    {
        let throws = world.scripted.len();
        return Err(CliError::ScenarioIndex { path: path.clone(), index: args.index, throws });
    }
    let run = crate::throw_run::ThrowRun {
        seed: args.sim.seed,
        index: args.index,
        record: args.record.as_deref(),
        without_frames: args.no_frames,
        existing: existing(args.force),
    };
    crate::throw_run::run(&world, &firmware, &run, &args.out, stdout).map(|_| ())
}

/// The world (with the scenario file's throws, if any) and the firmware config.
fn sim_configs(args: &SimArgs) -> Result<(host_sim::world::config::WorldConfig, ConfigFile), CliError> {
    let mut world = host_sim::campaign::load_world(args.world.as_deref()).map_err(CliError::World)?;
    if let Some(path) = &args.scenarios {
        world.scripted = host_sim::files::scenario_file::load_scenarios(path).map_err(CliError::Scenarios)?;
    }
    let (firmware, camera) = load_with_camera(args.config.as_deref())?;
    if camera.is_some() {
        world.camera.firmware_camera = camera;
    }
    Ok((world, if args.reduced_speed { firmware.at_reduced_speed() } else { firmware }))
}

fn campaign(args: &CampaignArgs, stdout: &mut impl Write) -> Result<(), CliError> {
    let (world, firmware) = sim_configs(&args.sim)?;
    if let Some(path) = &args.json {
        crate::output::check_file_target(path, Existing::Replace)?;
    }
    let scripted = world.scripted.len() as u64;
    let throws = args.throws.unwrap_or(if args.sim.scenarios.is_some() { scripted } else { 50 });
    // `firmware.…` sweeps the catcher's config, anything else the world's.
    let runs: Vec<(Option<f64>, host_sim::world::config::WorldConfig, ConfigFile)> = match &args.sweep {
        None => vec![(None, world, firmware)],
        Some(s) => s
            .values
            .iter()
            .map(|&v| match s.name.strip_prefix("firmware.") {
                Some(path) => host_sim::files::config_file::set_path(&firmware, path, v)
                    .and_then(|f| f.validate().map(|()| f).map_err(|e| e.to_string()))
                    .map(|f| (Some(v), world.clone(), f)),
                None => {
                    let mut w = world.clone();
                    host_sim::campaign::set_parameter(&mut w, &s.name, v)
                        .map(|()| (Some(v), w, firmware))
                        .map_err(|e| e.to_string())
                }
            })
            .collect::<Result<_, String>>()
            .map_err(CliError::Sweep)?,
    };
    if let Some(dir) = &args.record_dir {
        check_record_dir(dir, throws, existing(args.force)).map_err(CliError::Target)?;
    }
    let mut summaries = Vec::new();
    for (value, w, f) in runs {
        let reports = host_sim::campaign::run_campaign_recorded(
            &w,
            &f,
            args.sim.seed,
            throws,
            args.threads,
            args.record_dir.as_deref().map(|d| (d, !args.no_frames)),
        )
        .map_err(CliError::Rig)?;
        let summary = host_sim::campaign::Summary::of(&reports);
        summaries.push(summary.clone());
        let mut label = match (&args.sweep, value) {
            (Some(s), Some(v)) => format!("{} = {v}: ", s.name),
            _ => String::new(),
        };
        if w.oracle {
            label.insert_str(0, "oracle (the estimator publishes the true ball; analysis only): ");
        }
        writeln!(stdout, "{label}{}", summary.line()).map_err(CliError::Stdout)?;
    }
    if let Some(path) = &args.json {
        match (&args.sweep, summaries.as_slice()) {
            (None, [one]) => crate::output::write_file(path, |w| crate::output::write_json(w, one))?,
            _ => crate::output::write_file(path, |w| crate::output::write_json(w, &summaries))?,
        }
    }
    Ok(())
}

fn estimate(args: &EstimateArgs, stdout: &mut impl Write) -> Result<(), CliError> {
    let config = load_or_default(args.config.as_deref())?.estimator;
    let observations = read_observations(&args.observations)?;
    let failed = |error| CliError::Estimate { input: args.observations.display().to_string(), error };
    let (estimate, solve_us) =
        timed_solve(&config, &observations, args.repeat.unwrap_or(1)).map_err(failed)?;
    let mut json = EstimateJson::new(&config, &estimate, args.at).map_err(failed)?;
    json.solve_us = args.repeat.map(|_| solve_us);
    write_json_line(stdout, &json).map_err(CliError::Stdout)
}

/// `--force`: whether an existing recording may be overwritten.
fn existing(force: bool) -> Existing {
    if force { Existing::Replace } else { Existing::RefuseUnlessForced }
}
