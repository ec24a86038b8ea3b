//! `eyecatch replay FILE.mcap`: a recorded run through the firmware again — bit for bit
//! with `--verify`, with other parameters with `--config`, as plots with `--plot` — and
//! the prior fitted from recorded throws (`eyecatch prior FILE.mcap...`).

use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};

use firmware::catcher::{CatcherConfig, Phase, TICK_S};
use firmware::estimate::ThrowPrior;
use hal::recording::{LOG_FORMAT_VERSION, Log, LogError, VerifyError, read_log, verify, what_if};
use nalgebra::Vector3;
use serde::Serialize;

use crate::error::{CliError, MetadataProblem};
use crate::output::write_json_line;
use host_sim::files::config_file::{load_config, parse_config};
use host_sim::rig::{Miss, ThrowReport};
use host_sim::world::judge::judge;

/// What `eyecatch replay` does with the log.
#[derive(Debug, Default)]
pub struct ReplayRequest<'a> {
    /// Check every output bit for bit.
    pub verify: bool,
    /// Replay with this firmware config instead (what-if).
    pub config: Option<&'a Path>,
    /// Write the throw's plots here.
    pub plot: Option<&'a Path>,
}

/// Reads `path`, or says why not (naming the file).
pub fn open(path: &Path) -> Result<Log, CliError> {
    read_log(path).map_err(|error| CliError::Log { path: path.to_path_buf(), error })
}

/// Runs `eyecatch replay`.
pub fn run(path: &Path, request: &ReplayRequest<'_>, out: &mut impl Write) -> Result<(), CliError> {
    if request.verify && request.config.is_none() && request.plot.is_none() {
        return verify_streaming(path, out);
    }
    let log = open(path)?;
    let stdout = CliError::Stdout;
    let dropped = log.notices.iter().map(|n| n.dropped_ticks).max().unwrap_or(0);
    describe(out, path, &log.metadata, log.inputs.len() as u64, log.damage.as_ref(), dropped)?;
    if request.verify {
        check_metadata(out, path, &log.metadata, &log.config)?;
        let v = verify(&log).map_err(|error| CliError::Replay { path: path.to_path_buf(), error })?;
        report(out, path, v)?;
    }
    if let Some(config_path) = request.config {
        // The camera stays the one that took the frames.
        let config = CatcherConfig {
            camera: log.config.camera,
            ..load_config(config_path).map_err(CliError::Config)?
        };
        let w =
            what_if(&log, &config).map_err(|error| CliError::Replay { path: path.to_path_buf(), error })?;
        writeln!(
            out,
            "  what-if with {}: {} of {} ticks differ, {} arm commands; the recorded joint states and frames are replayed as they were, so only the ticks before the first changed arm command are what the robot would have seen",
            config_path.display(),
            w.ticks_differing,
            w.ticks,
            w.arm_commands_differing
        )
        .map_err(stdout)?;
        write_json_line(out, &WhatIfJson::from(&w)).map_err(stdout)?;
    }
    if let Some(dir) = request.plot {
        let files = plot(path, &log, dir)?;
        let names: Vec<String> = files.iter().map(|f| f.display().to_string()).collect();
        writeln!(out, "  plots: {}", names.join(", ")).map_err(stdout)?;
    }
    if let Some(error) = log.damage {
        return Err(CliError::Log { path: path.to_path_buf(), error });
    }
    Ok(())
}

/// `--verify` alone: the log replayed as it is read ([`hal::recording::verify_file`]).
fn verify_streaming(path: &Path, out: &mut impl Write) -> Result<(), CliError> {
    let f = hal::recording::verify_file(path).map_err(|e| match e {
        VerifyError::Log(error) => CliError::Log { path: path.to_path_buf(), error },
        VerifyError::Replay(error) => CliError::Replay { path: path.to_path_buf(), error },
    })?;
    let ticks = f.verification.ticks_recorded - f.dropped_ticks;
    describe(out, path, &f.metadata, ticks, f.damage.as_ref(), f.dropped_ticks)?;
    check_metadata(out, path, &f.metadata, &f.config)?;
    report(out, path, f.verification)?;
    match f.damage {
        Some(error) => Err(CliError::Log { path: path.to_path_buf(), error }),
        None => Ok(()),
    }
}

/// What wrote the log, its ticks, and what is wrong with it.
fn describe(
    out: &mut impl Write,
    path: &Path,
    metadata: &BTreeMap<String, String>,
    ticks: u64,
    damage: Option<&LogError>,
    dropped: u64,
) -> Result<(), CliError> {
    let name = |key: &str| metadata.get(key).map_or("?", String::as_str).to_string();
    let mut lines = vec![format!(
        "{}: {ticks} ticks ({:.3} s), written by eyecatch {} (source {}), log format {}",
        path.display(),
        ticks as f64 * TICK_S,
        name("eyecatch_version"),
        name("source_hash"),
        name("log_format")
    )];
    lines.extend(damage.map(|d| format!("  the log is damaged: {d}; what precedes it is used")));
    if dropped > 0 {
        lines.push(format!("  the recorder dropped {dropped} ticks: replay stops at the first gap"));
    }
    lines.iter().try_for_each(|l| writeln!(out, "{l}")).map_err(CliError::Stdout)
}

/// What `--verify` can check of the metadata. `config_toml` must be the config the
/// firmware was rebuilt from (the log's `/eyecatch/config`), every value; `source_hash`
/// can only be compared with this build's (nothing in the log confirms it), and the
/// verdict is said.
fn check_metadata(
    out: &mut impl Write,
    path: &Path,
    metadata: &BTreeMap<String, String>,
    config: &CatcherConfig,
) -> Result<(), CliError> {
    let bad = |problem| CliError::Metadata { path: path.to_path_buf(), problem };
    let text = metadata.get("config_toml").ok_or_else(|| bad(MetadataProblem::NoConfigToml))?;
    let format = metadata.get("log_format").and_then(|f| f.parse().ok()).unwrap_or(LOG_FORMAT_VERSION);
    let written = parse_config(text).map_err(|e| bad(MetadataProblem::ConfigToml(e)))?;
    let written = hal::recording::config_of_format(written, format);
    let (written, replayed) = (leaves(&written), leaves(config));
    if let Some(key) = written.keys().chain(replayed.keys()).find(|k| written.get(*k) != replayed.get(*k)) {
        let value = |m: &BTreeMap<String, String>| m.get(key).cloned().unwrap_or_else(|| "absent".into());
        let (in_text, in_config) = (value(&written), value(&replayed));
        return Err(bad(MetadataProblem::ConfigDiffers { key: key.clone(), in_text, in_config }));
    }
    let ours = hal::recording::SOURCE_HASH;
    let source = match metadata.get("source_hash") {
        Some(h) if h == ours => format!("source_hash {h}: this build's"),
        Some(h) => format!(
            "source_hash {h}: not this build's ({ours}): the outputs were checked against this build's firmware"
        ),
        None => format!(
            "source_hash: none recorded: the outputs were checked against this build's firmware ({ours})"
        ),
    };
    writeln!(out, "  config_toml: the config it was replayed with\n  {source}").map_err(CliError::Stdout)
}

/// Every value of `config` as TOML writes it, by dotted key: text, so a value compares in
/// every digit TOML keeps.
fn leaves(config: &CatcherConfig) -> BTreeMap<String, String> {
    fn walk(value: &toml::Value, key: String, out: &mut BTreeMap<String, String>) {
        match value {
            toml::Value::Table(t) => {
                for (k, v) in t {
                    walk(v, if key.is_empty() { k.clone() } else { format!("{key}.{k}") }, out);
                }
            }
            other => {
                out.insert(key, other.to_string());
            }
        }
    }
    let mut out = BTreeMap::new();
    // Our configs always make TOML (the recorder wrote them so); none compares as empty.
    if let Ok(value) = toml::Value::try_from(config) {
        walk(&value, String::new(), &mut out);
    }
    out
}

/// `--verify`'s verdict: an error on a difference or on ticks it could not verify.
fn report(out: &mut impl Write, path: &Path, v: hal::recording::Verification) -> Result<(), CliError> {
    if let Some(d) = v.divergence {
        return Err(CliError::Diverged { path: path.to_path_buf(), divergence: d });
    }
    writeln!(out, "  verified: {} of {} ticks bit for bit", v.ticks_verified, v.ticks_recorded)
        .map_err(CliError::Stdout)?;
    if v.ticks_verified < v.ticks_recorded {
        return Err(CliError::Unverified {
            path: path.to_path_buf(),
            verified: v.ticks_verified,
            recorded: v.ticks_recorded,
        });
    }
    Ok(())
}

/// The what-if report as JSON.
#[derive(Serialize)]
struct WhatIfJson {
    ticks: u64,
    ticks_differing: u64,
    arm_commands_differing: u64,
    first_difference: Option<(u64, &'static str)>,
    phases_recorded: Vec<(u64, String)>,
    phases_replayed: Vec<(u64, String)>,
    committed_recorded: Option<(u64, [f64; 3])>,
    committed_replayed: Option<(u64, [f64; 3])>,
    estimates_recorded: u64,
    estimates_replayed: u64,
}

impl From<&hal::recording::WhatIf> for WhatIfJson {
    fn from(w: &hal::recording::WhatIf) -> Self {
        let phases = |p: &[(u64, Phase)]| p.iter().map(|(t, p)| (*t, format!("{p:?}"))).collect();
        Self {
            ticks: w.ticks,
            ticks_differing: w.ticks_differing,
            arm_commands_differing: w.arm_commands_differing,
            first_difference: w.first.as_ref().map(|d| (d.tick, d.field)),
            phases_recorded: phases(&w.phases_recorded),
            phases_replayed: phases(&w.phases_replayed),
            committed_recorded: w.committed_recorded,
            committed_replayed: w.committed_replayed,
            estimates_recorded: w.estimates.0,
            estimates_replayed: w.estimates.1,
        }
    }
}

/// The plots of `eyecatch throw` from a simulated throw's log: its outputs, its truth, its
/// world's judge.
fn plot(path: &Path, log: &Log, dir: &Path) -> Result<Vec<PathBuf>, CliError> {
    let bad = |problem: String| CliError::Log {
        path: path.to_path_buf(),
        error: LogError::Decode { topic: host_sim::sim_log::TRUTH_TOPIC.into(), sequence: 0, error: problem },
    };
    let truth = host_sim::sim_log::truth(log)
        .ok_or_else(|| CliError::NoTruth { path: path.to_path_buf() })?
        .map_err(|e| bad(e.to_string()))?;
    let world = host_sim::sim_log::world(log)
        .ok_or_else(|| CliError::NoTruth { path: path.to_path_buf() })?
        .map_err(|e| bad(format!("world_toml: {e}")))?;
    let verdict = judge(&world.judge, &truth).map_err(|e| bad(e.to_string()))?;
    let trace: Vec<_> = log.outputs.iter().map(|o| o.outputs).collect();
    let mut phases: Vec<(u64, String)> = Vec::new();
    for o in &log.outputs {
        let phase = format!("{:?}", o.outputs.phase);
        if phases.last().is_none_or(|(_, p)| *p != phase) {
            phases.push((o.tick, phase));
        }
    }
    let report = ThrowReport {
        index: log.metadata.get("index").and_then(|i| i.parse().ok()).unwrap_or(0),
        verdict: Some(verdict),
        caught: verdict.caught,
        intercepted: verdict.intercepted,
        miss: verdict.miss.map(Miss::Judge),
        outcome: None,
        ticks: log.outputs.len() as u64,
        estimates: trace.iter().filter(|o| o.telemetry.estimate.is_some()).count() as u32,
        max_work: Default::default(),
        within_bounds: trace.iter().all(|o| o.work.within(&firmware::catcher::WORK_BOUNDS)),
        camera_calibration: host_sim::rig::CameraCalibration::of(&world),
        truth,
        phases,
        final_interception_error_m: None,
        joint_limit_hits: [0; 7],
        intercept_error_m: None,
        device_failure: None,
    };
    std::fs::create_dir_all(dir).map_err(|error| CliError::Write { path: dir.to_path_buf(), error })?;
    crate::plots::write_throw_plots(dir, &report, &trace).map_err(CliError::Plot)
}

/// The prior fitted from the throws of `logs`: each throw's last published estimate,
/// taken back from the first sighting to the release (the prior's drag-free model, over
/// the configured release lead).
pub fn fit_prior(logs: &[PathBuf]) -> Result<ThrowPrior, CliError> {
    let mut releases = Vec::new();
    for path in logs {
        let log = open(path)?;
        let Some(estimate) = log.outputs.iter().rev().find_map(|o| o.outputs.telemetry.estimate) else {
            return Err(CliError::NoEstimateInLog { path: path.clone() });
        };
        let lead = log.config.catch.release_lead_s;
        let g: Vector3<f64> = log.config.estimator.gravity_m_s2;
        let (p0, v0) = (estimate.p0(), estimate.v0());
        releases.push((p0 - v0 * lead + 0.5 * g * lead * lead, v0 - g * lead));
    }
    ThrowPrior::fit(&releases).map_err(|e| CliError::Prior(host_sim::campaign::PriorFitError::Fit(e)))
}
