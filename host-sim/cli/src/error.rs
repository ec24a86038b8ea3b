//! Everything a command can fail with, and the exit code each maps to.

use std::fmt;
use std::io;
use std::path::PathBuf;
use std::process::ExitCode;

use firmware::estimate::EstimateError;

use host_sim::files::calibration::CalibrationError;
use host_sim::files::config_file::ConfigFileError;
use host_sim::files::obs_csv::CsvError;
use host_sim::files::robot_file::ChainFileError;

/// A command's failure; the message names the input and the problem.
#[derive(Debug)]
pub enum CliError {
    /// A malformed observation file.
    Csv(CsvError),
    /// A malformed or invalid config file.
    Config(ConfigFileError),
    /// The estimator found no solution.
    Estimate {
        /// What was estimated (a file, or the demo's sightings).
        input: String,
        /// The firmware's reason.
        error: EstimateError,
    },
    /// The default config could not be written as TOML.
    Toml(toml::ser::Error),
    /// An output file could not be written.
    Write {
        /// The file.
        path: PathBuf,
        /// Why.
        error: io::Error,
    },
    /// An output cannot be made where it is asked for (checked before the work).
    Target(host_sim::files::target::TargetError),
    /// Standard output could not be written.
    Stdout(io::Error),
    /// A calibration file could not be imported.
    Calibration(CalibrationError),
    /// Some frames could not be searched (each has its own line, naming the problem).
    FailedFrames {
        /// How many.
        failed: usize,
        /// Frames given.
        total: usize,
    },
    /// `--q` has the wrong number of joints.
    JointCount {
        /// Given.
        given: usize,
        /// Needed.
        expected: usize,
    },
    /// A robot file (TOML or URDF) that makes no chain.
    Robot(ChainFileError),
    /// A bad world file.
    World(host_sim::campaign::WorldFileError),
    /// SCHED_FIFO or the memory lock was refused.
    RealTime(hal::rt::RtError),
    /// A `--sweep` that names no parameter, or gives it an invalid value.
    Sweep(String),
    /// A simulated throw could not run (a bad world parameter, a failed device model).
    Rig(host_sim::rig::RigError),
    /// The simulated throws for `eyecatch prior` could not run or fit.
    Prior(host_sim::campaign::PriorFitError),
    /// A bad scenario file.
    Scenarios(host_sim::files::scenario_file::ScenarioError),
    /// `--index` beyond the throws of the scenario file.
    ScenarioIndex {
        /// The file.
        path: PathBuf,
        /// The index asked for.
        index: u64,
        /// Its throws.
        throws: usize,
    },
    /// The plots could not be drawn or written.
    Plot(crate::plots::PlotError),
    /// A log that cannot be read, or is damaged (after what could be used of it).
    Log {
        /// The log.
        path: PathBuf,
        /// What is wrong.
        error: hal::recording::LogError,
    },
    /// A log that cannot be replayed.
    Replay {
        /// The log.
        path: PathBuf,
        /// Why.
        error: hal::recording::ReplayError,
    },
    /// `--verify`: the log's metadata says what its lossless channels contradict.
    Metadata {
        /// The log.
        path: PathBuf,
        /// What.
        problem: MetadataProblem,
    },
    /// `--verify`: an output differs from the recorded one.
    Diverged {
        /// The log.
        path: PathBuf,
        /// Where first.
        divergence: hal::recording::Divergence,
    },
    /// `--verify`: some recorded ticks could not be replayed (a gap of dropped ticks).
    Unverified {
        /// The log.
        path: PathBuf,
        /// Ticks verified.
        verified: u64,
        /// Ticks in the log.
        recorded: u64,
    },
    /// `--plot` on a log without the simulator's ground truth.
    NoTruth {
        /// The log.
        path: PathBuf,
    },
    /// `prior` on a log whose throw was never estimated.
    NoEstimateInLog {
        /// The log.
        path: PathBuf,
    },
}

/// What is wrong with a log's metadata, against what the log holds.
#[derive(Debug)]
pub enum MetadataProblem {
    /// No `config_toml`.
    NoConfigToml,
    /// `config_toml` is no valid config.
    ConfigToml(host_sim::files::config_file::ConfigFileErrorKind),
    /// `config_toml` is another config than the one the firmware ran with.
    ConfigDiffers {
        /// The first dotted key that differs.
        key: String,
        /// Its value in `config_toml` (`absent` if missing).
        in_text: String,
        /// Its value in the config the firmware ran with.
        in_config: String,
    },
}

impl fmt::Display for MetadataProblem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NoConfigToml => write!(f, "config_toml: missing"),
            Self::ConfigToml(e) => write!(f, "config_toml: {e}"),
            Self::ConfigDiffers { key, in_text, in_config } => write!(
                f,
                "config_toml is not the config the log's firmware ran with ({}): {key} is {in_text} in it, {in_config} in the config",
                hal::recording::CONFIG_TOPIC
            ),
        }
    }
}

impl CliError {
    /// 2 for bad input files (as for bad arguments), 1 for everything else.
    pub fn exit_code(&self) -> ExitCode {
        match self {
            Self::Csv(_)
            | Self::Config(_)
            | Self::Calibration(_)
            | Self::FailedFrames { .. }
            | Self::JointCount { .. }
            | Self::Robot(_)
            | Self::World(_)
            | Self::Sweep(_)
            | Self::Scenarios(_)
            | Self::ScenarioIndex { .. }
            | Self::Log { .. }
            | Self::Replay { .. }
            | Self::Metadata { .. }
            | Self::NoTruth { .. }
            | Self::NoEstimateInLog { .. }
            | Self::Rig(_)
            | Self::Prior(_) => ExitCode::from(2),
            // A replay that does not reproduce the recording.
            Self::Diverged { .. } | Self::Unverified { .. } => ExitCode::from(3),
            Self::Estimate { .. }
            | Self::Toml(_)
            | Self::Write { .. }
            | Self::Target(_)
            | Self::Stdout(_)
            | Self::Plot(_)
            | Self::RealTime(_) => ExitCode::from(1),
        }
    }
}

impl fmt::Display for CliError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Csv(e) => write!(f, "{e}"),
            Self::Config(e) => write!(f, "{e}"),
            Self::Estimate { input, error } => write!(f, "{input}: estimation failed: {error}"),
            Self::Toml(e) => write!(f, "cannot write the config as TOML: {e}"),
            Self::Write { path, error } => write!(f, "cannot write {}: {error}", path.display()),
            Self::Target(e) => write!(f, "{e}"),
            Self::Stdout(e) => write!(f, "cannot write to standard output: {e}"),
            Self::Calibration(e) => write!(f, "{e}"),
            Self::FailedFrames { failed, total } => {
                write!(f, "{failed} of {total} frames failed (see their lines)")
            }
            Self::JointCount { given, expected } => {
                write!(f, "--q has {given} joint values; {expected} are needed")
            }
            Self::Robot(e) => write!(f, "{e}"),
            Self::World(e) => write!(f, "{e}"),
            Self::Rig(e) => write!(f, "{e}"),
            Self::Prior(e) => write!(f, "{e}"),
            Self::Sweep(e) => write!(f, "--sweep {e}"),
            Self::Scenarios(e) => write!(f, "{e}"),
            Self::ScenarioIndex { path, index, throws } => {
                write!(f, "--index {index}: {} has {throws} throw(s), numbered from 0", path.display())
            }
            Self::Plot(e) => write!(f, "{e}"),
            Self::Log { path, error } => write!(f, "{}: {error}", path.display()),
            Self::Replay { path, error } => write!(f, "{}: {error}", path.display()),
            Self::Metadata { path, problem } => write!(f, "{}: metadata {problem}", path.display()),
            Self::Diverged { path, divergence: d } => write!(
                f,
                "{}: replay diverged at tick {} (t = {:.3} s) in `{}`: recorded {}, replayed {}",
                path.display(),
                d.tick,
                d.tick as f64 * firmware::catcher::TICK_S,
                d.field,
                d.recorded,
                d.replayed
            ),
            Self::Unverified { path, verified, recorded } => write!(
                f,
                "{}: only {verified} of {recorded} recorded ticks could be verified: the recorder dropped ticks",
                path.display()
            ),
            Self::NoTruth { path } => write!(
                f,
                "{}: no ground truth (/sim/truth and the world config): plots need a simulated throw's log",
                path.display()
            ),
            Self::NoEstimateInLog { path } => {
                write!(f, "{}: no trajectory estimate was published in this log", path.display())
            }
            Self::RealTime(e) => write!(f, "--fifo: {e}"),
        }
    }
}

impl std::error::Error for CliError {}

impl From<CsvError> for CliError {
    fn from(e: CsvError) -> Self {
        Self::Csv(e)
    }
}

impl From<ConfigFileError> for CliError {
    fn from(e: ConfigFileError) -> Self {
        Self::Config(e)
    }
}

impl From<ChainFileError> for CliError {
    fn from(e: ChainFileError) -> Self {
        Self::Robot(e)
    }
}
