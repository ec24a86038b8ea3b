//! Campaigns: many simulated throws, their catch rate and their misses by cause — and a
//! sweep, the same campaign over the values of one world parameter, so users see what
//! the catch rate depends on. Throws run on worker threads; each throw's world comes
//! from its own RNG streams and results are ordered by index, so a campaign's numbers do
//! not depend on the thread count.

use std::collections::BTreeMap;
use std::path::Path;

use firmware::catcher::CatcherConfig;
use firmware::estimate::prior::distinct_throws;
use firmware::estimate::{FitError, ThrowPrior};
use serde::Serialize;

use crate::files::FileError;
use crate::files::config_file::ConfigFileErrorKind;
use crate::files::format::{FileFormat, read_format};
use crate::files::target::throw_log_path;
use crate::rig::{CameraCalibration, LogRequest, Recorders, RigError, ThrowReport, run_throw_recorded};
use crate::world::config::WorldConfig;
use crate::world::sensor::CameraWorldConfig;

/// Spread of a quantity over the throws that have it.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Spread {
    /// Root mean square.
    pub rms: f64,
    /// Median.
    pub p50: f64,
    /// 95th percentile.
    pub p95: f64,
}

impl Spread {
    /// The spread of `values`; none if there are none.
    pub fn of(mut values: Vec<f64>) -> Option<Self> {
        values.sort_by(f64::total_cmp);
        let quantile = |q: f64| values[((values.len() - 1) as f64 * q).round() as usize];
        (!values.is_empty()).then(|| Self {
            rms: (values.iter().map(|e| e * e).sum::<f64>() / values.len() as f64).sqrt(),
            p50: quantile(0.5),
            p95: quantile(0.95),
        })
    }
}

/// A campaign's totals (the JSON of `--json`).
#[derive(Clone, Debug, Serialize)]
pub struct Summary {
    /// Throws run.
    pub throws: u64,
    /// Intercepted (the ball crossed the palm, facing it).
    pub intercepted: u64,
    /// Caught.
    pub caught: u64,
    /// intercepted / throws.
    pub intercept_rate: f64,
    /// caught / throws.
    pub catch_rate: f64,
    /// 95 % interval of the intercept rate (Wilson score), [low, high].
    pub intercept_rate_ci95: [f64; 2],
    /// 95 % interval of the catch rate (Wilson score), [low, high].
    pub catch_rate_ci95: [f64; 2],
    /// Distance between the committed catch point and the ball's true position at the
    /// committed time, over the throws that committed.
    pub intercept_error_m: Option<Spread>,
    /// Angle between the palm normal and the ball's velocity relative to the hand at the
    /// first contact with the palm's face, °.
    pub facing_angle_deg: Option<Spread>,
    /// The largest finger load at the end, as a fraction of the stall torque, over the
    /// caught throws.
    pub hold_load: Option<Spread>,
    /// Misses by cause (`BTreeMap`: a fixed order).
    pub misses: BTreeMap<String, u64>,
    /// Every tick of every throw within the declared work bounds.
    pub within_bounds: bool,
    /// The intrinsics the firmware was given (the same for every throw of a campaign).
    pub camera_calibration: Option<CameraCalibration>,
}

impl Summary {
    /// The totals of `reports`.
    pub fn of(reports: &[ThrowReport]) -> Self {
        let mut misses = BTreeMap::new();
        for r in reports {
            if let Some(m) = &r.miss {
                *misses.entry(m.name().to_string()).or_insert(0) += 1;
            }
        }
        let intercept_error_m = Spread::of(reports.iter().filter_map(|r| r.intercept_error_m).collect());
        let verdicts = || reports.iter().filter_map(|r| r.verdict);
        let facing_angle_deg = Spread::of(
            verdicts()
                .filter_map(|v| v.contact)
                .filter(|c| c.body == crate::world::contact::Body::PalmFace)
                .map(|c| c.facing_angle_deg)
                .collect(),
        );
        let hold_load = Spread::of(verdicts().filter(|v| v.caught).map(|v| v.finger_load_at_end).collect());
        let throws = reports.len() as u64;
        let intercepted = reports.iter().filter(|r| r.intercepted).count() as u64;
        let caught = reports.iter().filter(|r| r.caught).count() as u64;
        let rate = |n: u64| if throws == 0 { 0.0 } else { n as f64 / throws as f64 };
        Self {
            throws,
            intercepted,
            caught,
            intercept_rate: rate(intercepted),
            catch_rate: rate(caught),
            intercept_rate_ci95: wilson_95(intercepted, throws),
            catch_rate_ci95: wilson_95(caught, throws),
            intercept_error_m,
            facing_angle_deg,
            hold_load,
            misses,
            // No throw is no evidence that the work stayed within its bounds.
            within_bounds: !reports.is_empty() && reports.iter().all(|r| r.within_bounds),
            camera_calibration: reports.first().map(|r| r.camera_calibration),
        }
    }

    /// One line for people.
    pub fn line(&self) -> String {
        let misses: Vec<String> = self.misses.iter().map(|(k, v)| format!("{k} {v}")).collect();
        let mut error = self.intercept_error_m.map_or(String::new(), |e| {
            format!("; intercept error rms {:.1} cm, p95 {:.1} cm", e.rms * 100.0, e.p95 * 100.0)
        });
        if let Some(a) = self.facing_angle_deg {
            error += &format!("; palm facing p50 {:.0}°, p95 {:.0}°", a.p50, a.p95);
        }
        if let Some(l) = self.hold_load {
            error += &format!("; hold load p50 {:.0} %, p95 {:.0} % of stall", 100.0 * l.p50, 100.0 * l.p95);
        }
        let rate = |n: u64, r: f64, [lo, hi]: [f64; 2]| {
            format!("{n} ({:.1} %, 95 % CI {:.1}–{:.1} %)", 100.0 * r, 100.0 * lo, 100.0 * hi)
        };
        format!(
            "{} throws: intercepted {}, caught {}{error}; misses: {}",
            self.throws,
            rate(self.intercepted, self.intercept_rate, self.intercept_rate_ci95),
            rate(self.caught, self.catch_rate, self.catch_rate_ci95),
            if misses.is_empty() { "none".to_string() } else { misses.join(", ") }
        )
    }
}

/// The Wilson score interval of `k` successes in `n` trials at 95 % (z = 1.96): unlike
/// the normal approximation it stays inside [0, 1] and is honest near 0 % and 100 %.
pub fn wilson_95(k: u64, n: u64) -> [f64; 2] {
    if n == 0 {
        return [0.0, 1.0];
    }
    let (z, n, p) = (1.959_964, n as f64, k as f64 / n as f64);
    let centre = (p + z * z / (2.0 * n)) / (1.0 + z * z / n);
    let half = z / (1.0 + z * z / n) * (p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt();
    [(centre - half).max(0.0), (centre + half).min(1.0)]
}

/// Runs throws `0..throws` of campaign `seed` on `threads` workers (rayon), with a
/// progress bar on a terminal's stderr; results in index order, whatever the threads.
pub fn run_campaign(
    world: &WorldConfig,
    firmware: &CatcherConfig,
    seed: u64,
    throws: u64,
    threads: usize,
) -> Result<Vec<ThrowReport>, RigError> {
    run_campaign_recorded(world, firmware, seed, throws, threads, None)
}

/// [`run_campaign`], each throw recorded into `dir/throw_NNNN.mcap` if `record` is
/// `(dir, with frames)`.
pub fn run_campaign_recorded(
    world: &WorldConfig,
    firmware: &CatcherConfig,
    seed: u64,
    throws: u64,
    threads: usize,
    record: Option<(&std::path::Path, bool)>,
) -> Result<Vec<ThrowReport>, RigError> {
    use rayon::prelude::*;
    if let Some((dir, _)) = record {
        std::fs::create_dir_all(dir).map_err(|error| {
            RigError::Record(hal::recording::RecordError::Io { path: dir.to_path_buf(), error })
        })?;
    }
    let progress = indicatif::ProgressBar::new(throws);
    let pool =
        rayon::ThreadPoolBuilder::new().num_threads(threads.max(1)).build().map_err(RigError::Threads)?;
    let reports = pool.install(|| {
        (0..throws)
            .into_par_iter()
            .map(|index| {
                let path = record.map(|(d, frames)| (throw_log_path(d, index), frames));
                let log = path.as_ref().map(|(path, frames)| LogRequest { path, frames: *frames });
                let recorders = Recorders { log, ..Default::default() };
                let report = run_throw_recorded(world, firmware, seed, index, recorders);
                progress.inc(1);
                report
            })
            .collect()
    });
    progress.finish_and_clear();
    reports
}

/// The statistical prior (paper Sec. IV-D) of throws `0..throws` of `world` (campaign
/// `seed`'s streams; a scenario file's throws first): each throw's true ball state at the
/// firmware's own origin, its first sighting less `catch.release_lead_s`, found by running
/// the throw that far. What the firmware's default `[prior]` is, and how to refit it for
/// another thrower. Returns the prior and how many throws it was fitted to (a throw the
/// firmware never declares thrown has no such state).
pub fn fit_simulated_prior(
    world: &WorldConfig,
    firmware: &CatcherConfig,
    seed: u64,
    throws: u64,
) -> Result<(ThrowPrior, usize), PriorFitError> {
    use rayon::prelude::*;
    let states: Vec<_> = (0..throws)
        .into_par_iter()
        .map(|index| crate::rig::state_at_firmware_release(world, firmware, seed, index))
        .collect::<Result<_, _>>()
        .map_err(PriorFitError::Rig)?;
    let seen: Vec<_> = (0..throws).zip(states).filter_map(|(i, s)| Some((i, s?))).collect();
    let states: Vec<_> = seen.iter().map(|(_, s)| (s.p, s.v)).collect();
    let prior = ThrowPrior::fit(&states).map_err(|e| match e {
        // The states differ a little by the frame each throw was first seen in; what the
        // user controls, and is told about, is how many of the throws given differ.
        FitError::Degenerate { throws, .. } => {
            let given: Vec<_> = seen
                .iter()
                .map(|(i, _)| crate::rig::given_throw(world, seed, *i).0.release)
                .map(|r| (r.p, r.v))
                .collect();
            PriorFitError::Fit(FitError::Degenerate { throws, distinct: distinct_throws(&given) })
        }
        e => PriorFitError::Fit(e),
    })?;
    Ok((prior, seen.len()))
}

/// Why [`fit_simulated_prior`] failed.
#[derive(Debug)]
pub enum PriorFitError {
    /// A throw's world could not run.
    Rig(RigError),
    /// Too few throws were seen, or too few distinct ones.
    Fit(FitError),
}

impl std::fmt::Display for PriorFitError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Rig(e) => write!(f, "simulating the throws for the prior: {e}"),
            Self::Fit(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for PriorFitError {}

/// `NAME=a,b,c` of `--sweep`.
#[derive(Clone, Debug, PartialEq)]
pub struct Sweep {
    /// The parameter.
    pub name: String,
    /// Its values.
    pub values: Vec<f64>,
}

/// A `--sweep` argument that is not `NAME=a,b,c`.
#[derive(Clone, Debug, PartialEq)]
pub enum SweepParseError {
    /// No `=`, no name, or no values.
    Form(String),
    /// A value that is not a number.
    Value {
        /// The value as given.
        value: String,
        /// Why it does not parse.
        error: std::num::ParseFloatError,
    },
}

impl std::fmt::Display for SweepParseError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Form(text) => write!(f, "`{text}`: expected NAME=a,b,c"),
            Self::Value { value, error } => write!(f, "`{value}` in --sweep: {error}"),
        }
    }
}

impl std::error::Error for SweepParseError {}

/// Parses `NAME=a,b,c`.
pub fn parse_sweep(text: &str) -> Result<Sweep, SweepParseError> {
    let form = || SweepParseError::Form(text.to_string());
    let (name, values) = text.split_once('=').ok_or_else(form)?;
    let values = values
        .split(',')
        .map(|v| {
            let value = v.trim();
            value.parse::<f64>().map_err(|error| SweepParseError::Value { value: value.to_string(), error })
        })
        .collect::<Result<Vec<_>, _>>()?;
    if name.is_empty() || values.is_empty() {
        return Err(form());
    }
    Ok(Sweep { name: name.to_string(), values })
}

/// The largest world file read (the complete default is about 4 KiB).
pub const MAX_WORLD_FILE: crate::files::SizeLimit =
    crate::files::SizeLimit { kind: "a world file", bytes: 1 << 20 };

/// The world file's format.
pub const WORLD_FORMAT: FileFormat = FileFormat { kind: "world", current: 1 };

/// A bad world file: `FILE: problem`.
pub type WorldFileError = FileError<ConfigFileErrorKind>;

/// The world of `--world FILE` (TOML, every field optional), or the default world.
pub fn load_world(path: Option<&Path>) -> Result<WorldConfig, WorldFileError> {
    let Some(path) = path else { return Ok(WorldConfig::default()) };
    let error = |kind| FileError { path: path.to_path_buf(), kind };
    let text = crate::files::read_text_bounded(path, MAX_WORLD_FILE)
        .map_err(|e| error(ConfigFileErrorKind::Read(e)))?;
    parse_world(&text).map_err(error)
}

/// Parses world-file text (checked later, before a throw).
pub fn parse_world(text: &str) -> Result<WorldConfig, ConfigFileErrorKind> {
    let text = read_format(text, WORLD_FORMAT).map_err(ConfigFileErrorKind::Format)?;
    toml::from_str(&text).map_err(ConfigFileErrorKind::Parse)
}

/// `world` as a complete world file of the current format.
pub fn world_to_toml(world: &WorldConfig) -> Result<String, toml::ser::Error> {
    Ok(WORLD_FORMAT.header() + &toml::to_string(world)?)
}

/// The world parameters [`set_parameter`] takes by a short name besides the thrower's.
pub const PARAMETER_NAMES: [&str; 6] = [
    "camera.delay_ms",
    "camera.noise_scale",
    "arm.lag_ms",
    "arm.command_delay_ms",
    "hand.close_time_s",
    "calibration.scale",
];

/// Sets one world parameter, for `--sweep NAME=a,b,c`: one of [`PARAMETER_NAMES`], any
/// field by its dotted path, or a thrower's (see
/// [`ThrowDistribution::set`](crate::world::thrower::ThrowDistribution::set)).
pub fn set_parameter(world: &mut WorldConfig, name: &str, value: f64) -> Result<(), RigError> {
    match name {
        "camera.delay_ms" => world.camera.delay_ns = (value * 1e6) as u64,
        "camera.noise_scale" => {
            let d = CameraWorldConfig::default().noise;
            // σ² = σ_read² + S/g: both terms scale by value².
            world.camera.noise.read_sigma_dn = d.read_sigma_dn * value;
            world.camera.noise.electrons_per_dn = d.electrons_per_dn / (value * value).max(1e-18);
        }
        "arm.lag_ms" => world.arm.velocity_lag_s = value * 1e-3,
        "arm.command_delay_ms" => world.arm.command_delay_s = value * 1e-3,
        "hand.close_time_s" => world.hand.close_time_s = value,
        "calibration.scale" => {
            let d = CameraWorldConfig::default().calibration;
            let c = &mut world.camera.calibration;
            c.focal_relative = d.focal_relative * value;
            c.principal_point_px = d.principal_point_px * value;
            c.k1_relative = d.k1_relative * value;
            c.offset_m = d.offset_m * value;
            c.offset_angle_rad = d.offset_angle_rad * value;
        }
        // Any other field by its dotted path (`arm.velocity_lag_s`, …).
        _ if name.contains('.') => {
            *world = crate::files::config_file::set_path(world, name, value).map_err(RigError::Parameter)?;
        }
        _ => return world.throw.set(name, value).map_err(RigError::Throw),
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_wilson_interval_matches_newcombes_published_examples() {
        // Newcombe (1998), Statistics in Medicine 17:857, Table I, method 3 (Wilson score).
        for (k, n, lo, hi) in [
            (81, 263, 0.2553, 0.3662),
            (15, 148, 0.0624, 0.1605),
            (0, 20, 0.0, 0.1611),
            (1, 29, 0.0061, 0.1718),
        ] {
            let [l, h] = wilson_95(k, n);
            assert!((l - lo).abs() < 6e-5 && (h - hi).abs() < 6e-5, "{k}/{n}: [{l:.4}, {h:.4}]");
        }
        assert_eq!(wilson_95(0, 0), [0.0, 1.0]);
    }

    #[test]
    fn a_sweep_is_name_equals_numbers_and_anything_else_is_named() {
        let sweep = parse_sweep("hand.close_time_s=0.25, 0.3").unwrap();
        assert_eq!((sweep.name.as_str(), sweep.values), ("hand.close_time_s", vec![0.25, 0.3]));
        for bad in ["hand.close_time_s", "=1,2"] {
            assert_eq!(parse_sweep(bad), Err(SweepParseError::Form(bad.to_string())));
        }
        let Err(SweepParseError::Value { value, .. }) = parse_sweep("a=1,x") else { panic!("a bad value") };
        assert_eq!(value, "x");
    }
}
