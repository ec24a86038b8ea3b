//! Replay: the recorded inputs through a fresh firmware. With the recorded config every
//! output must come out bit for bit ([`verify`]); with another config the outputs are
//! compared, not checked ([`what_if`]). The arm does not move differently in a replay:
//! the recorded joint states and frames are what they were, so a what-if is valid only
//! while the changed outputs would not have changed the inputs.

use std::collections::BTreeMap;
use std::fmt;
use std::string::String;
use std::vec::Vec;

use firmware::catcher::{Catcher, CatcherConfig, Outputs, Phase};
use firmware::config::ConfigError;
use firmware::vision::FrameError;

use super::reader::{Log, LogError, LogItem, LogStream};
use super::{TickInput, first_differing_fields};

/// Why a log cannot be replayed.
#[derive(Debug, PartialEq)]
pub enum ReplayError {
    /// The config makes no firmware.
    Config(ConfigError),
    /// The log was recorded without the frames' pixels.
    NoFrames,
    /// A recorded frame makes no frame (the log is corrupted).
    Frame {
        /// The tick.
        tick: u64,
        /// Why.
        error: FrameError,
    },
}

impl fmt::Display for ReplayError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Config(e) => write!(f, "config: {}: {}", e.field, e.requirement),
            Self::NoFrames => write!(f, "recorded without the frames' pixels: it cannot be replayed"),
            Self::Frame { tick, error } => write!(f, "tick {tick}: the recorded frame is invalid: {error:?}"),
        }
    }
}

impl std::error::Error for ReplayError {}

/// Runs `inputs` through a firmware built from `config`, handing each tick's inputs and
/// outputs to `each` until it returns false. Returns the ticks run. The ticks must be
/// consecutive from 0: replay stops before a gap (ticks the recorder dropped).
pub fn replay_outputs(
    config: &CatcherConfig,
    inputs: &[TickInput],
    mut each: impl FnMut(&TickInput, &Outputs) -> bool,
) -> Result<u64, ReplayError> {
    let mut catcher = Catcher::new(config).map_err(ReplayError::Config)?;
    let sensor = (config.camera.width_px, config.camera.height_px);
    let mut ran = 0;
    for (k, input) in inputs.iter().enumerate() {
        if input.tick != k as u64 {
            break;
        }
        let tick_inputs =
            input.inputs(sensor).map_err(|error| ReplayError::Frame { tick: input.tick, error })?;
        let outputs = catcher.tick(&tick_inputs);
        ran += 1;
        if !each(input, &outputs) {
            break;
        }
    }
    Ok(ran)
}

/// Whether a log with this metadata has what a replay needs: its frames.
fn replayable(metadata: &BTreeMap<String, String>) -> Result<(), ReplayError> {
    match metadata.get("frames") {
        Some(f) if f == "false" => Err(ReplayError::NoFrames),
        _ => Ok(()),
    }
}

/// The first output that differs.
#[derive(Clone, Debug, PartialEq)]
pub struct Divergence {
    /// The tick.
    pub tick: u64,
    /// The field, dotted (`telemetry.estimate`).
    pub field: &'static str,
    /// Its recorded value (Debug).
    pub recorded: String,
    /// Its replayed value (Debug).
    pub replayed: String,
}

impl Divergence {
    /// Where `replayed` first differs from `recorded` at `tick`, if it does.
    fn between(tick: u64, recorded: &Outputs, replayed: &Outputs) -> Option<Self> {
        first_differing_fields(recorded, replayed).map(|(r, p)| Self {
            tick,
            field: r.name,
            recorded: r.shown,
            replayed: p.shown,
        })
    }
}

/// Recorded ticks replayed one at a time against their recorded outputs: what [`verify`]
/// and [`verify_file`] share.
struct Verifier {
    catcher: Catcher,
    sensor: (u32, u32),
    verified: u64,
    divergence: Option<Divergence>,
}

impl Verifier {
    fn new(config: &CatcherConfig) -> Result<Self, ReplayError> {
        let catcher = Catcher::new(config).map_err(ReplayError::Config)?;
        let sensor = (config.camera.width_px, config.camera.height_px);
        Ok(Self { catcher, sensor, verified: 0, divergence: None })
    }

    /// Replays `input` and compares its outputs with `recorded`; false once it cannot go
    /// on: at a gap (ticks the recorder dropped) or after the first difference.
    fn check(&mut self, input: &TickInput, recorded: &Outputs) -> Result<bool, ReplayError> {
        if self.divergence.is_some() || input.tick != self.verified {
            return Ok(false);
        }
        let inputs =
            input.inputs(self.sensor).map_err(|error| ReplayError::Frame { tick: input.tick, error })?;
        self.divergence = Divergence::between(input.tick, recorded, &self.catcher.tick(&inputs));
        self.verified += u64::from(self.divergence.is_none());
        Ok(self.divergence.is_none())
    }
}

/// What [`verify`] found.
#[derive(Clone, Debug, PartialEq)]
pub struct Verification {
    /// Ticks whose outputs matched bit for bit.
    pub ticks_verified: u64,
    /// Ticks recorded: those in the log with inputs and outputs, and those the recorder
    /// dropped.
    pub ticks_recorded: u64,
    /// The first difference, if any.
    pub divergence: Option<Divergence>,
}

/// Replays `log` with its own config and checks every output bit for bit.
pub fn verify(log: &Log) -> Result<Verification, ReplayError> {
    replayable(&log.metadata)?;
    let mut verifier = Verifier::new(&log.config)?;
    for (input, recorded) in log.inputs.iter().zip(&log.outputs) {
        if input.tick != recorded.tick || !verifier.check(input, &recorded.outputs)? {
            break;
        }
    }
    // A tick counts as recorded with both its inputs and its outputs (a cut log may end
    // between them); ticks the recorder dropped are recorded but cannot be verified.
    let dropped = log.notices.iter().map(|n| n.dropped_ticks).max().unwrap_or(0);
    let ticks_recorded = log.inputs.len().min(log.outputs.len()) as u64 + dropped;
    Ok(Verification { ticks_verified: verifier.verified, ticks_recorded, divergence: verifier.divergence })
}

/// How a what-if replay's outputs differ from the recording's.
#[derive(Clone, Debug, PartialEq)]
pub struct WhatIf {
    /// Ticks replayed.
    pub ticks: u64,
    /// Ticks whose outputs differ in any bit.
    pub ticks_differing: u64,
    /// The first difference.
    pub first: Option<Divergence>,
    /// Ticks whose arm command differs.
    pub arm_commands_differing: u64,
    /// Phase changes (tick, phase), recorded and replayed.
    pub phases_recorded: Vec<(u64, Phase)>,
    /// See `phases_recorded`.
    pub phases_replayed: Vec<(u64, Phase)>,
    /// The last catch committed to (contact ns, point), recorded and replayed.
    pub committed_recorded: Option<(u64, [f64; 3])>,
    /// See `committed_recorded`.
    pub committed_replayed: Option<(u64, [f64; 3])>,
    /// Estimates published, recorded and replayed.
    pub estimates: (u64, u64),
}

/// Replays `log`'s inputs through a firmware with `config` and reports how its outputs
/// differ from the recorded ones.
pub fn what_if(log: &Log, config: &CatcherConfig) -> Result<WhatIf, ReplayError> {
    replayable(&log.metadata)?;
    let mut report = WhatIf {
        ticks: 0,
        ticks_differing: 0,
        first: None,
        arm_commands_differing: 0,
        phases_recorded: Vec::new(),
        phases_replayed: Vec::new(),
        committed_recorded: None,
        committed_replayed: None,
        estimates: (0, 0),
    };
    let mut recorded = log.outputs.iter();
    let phase_change = |list: &mut Vec<(u64, Phase)>, tick, phase| {
        if list.last().is_none_or(|(_, p)| *p != phase) {
            list.push((tick, phase));
        }
    };
    let committed = |o: &Outputs| o.telemetry.committed.map(|(t, p)| (t, [p.x, p.y, p.z]));
    report.ticks = replay_outputs(config, &log.inputs, |input, replayed| {
        let Some(r) = recorded.next().filter(|r| r.tick == input.tick) else { return false };
        let r = &r.outputs;
        if let Some(d) = Divergence::between(input.tick, r, replayed) {
            report.ticks_differing += 1;
            report.first.get_or_insert(d);
        }
        report.arm_commands_differing += u64::from(r.arm != replayed.arm);
        phase_change(&mut report.phases_recorded, input.tick, r.phase);
        phase_change(&mut report.phases_replayed, input.tick, replayed.phase);
        report.committed_recorded = committed(r).or(report.committed_recorded);
        report.committed_replayed = committed(replayed).or(report.committed_replayed);
        report.estimates.0 += u64::from(r.telemetry.estimate.is_some());
        report.estimates.1 += u64::from(replayed.telemetry.estimate.is_some());
        true
    })?;
    Ok(report)
}

/// What [`verify_file`] read and found.
#[derive(Debug)]
pub struct FileVerification {
    /// The log's `eyecatch` metadata.
    pub metadata: std::collections::BTreeMap<String, String>,
    /// The config the firmware was rebuilt from (the log's [`super::CONFIG_TOPIC`]).
    pub config: CatcherConfig,
    /// The verification.
    pub verification: Verification,
    /// Ticks the recorder dropped.
    pub dropped_ticks: u64,
    /// Where the file is cut or damaged, if it is.
    pub damage: Option<LogError>,
}

/// Why [`verify_file`] could not verify.
#[derive(Debug)]
pub enum VerifyError {
    /// The log cannot be read.
    Log(LogError),
    /// It cannot be replayed.
    Replay(ReplayError),
}

/// [`verify`] on the log at `path` as it is read: a reader thread decodes ahead through a
/// bounded queue, so reading the file and replaying it overlap, and only a queue's worth
/// of ticks is held in memory.
pub fn verify_file(path: &std::path::Path) -> Result<FileVerification, VerifyError> {
    let stream = LogStream::open(path).map_err(VerifyError::Log)?.without_extras();
    let (items, received) = std::sync::mpsc::sync_channel(256);
    let reader = std::thread::spawn(move || {
        for item in stream {
            if items.send(item).is_err() {
                break;
            }
        }
    });
    let mut metadata = None;
    let mut verifier: Option<(Verifier, CatcherConfig)> = None;
    let (mut pending, mut pairs, mut dropped, mut damage) = (None::<TickInput>, 0u64, 0u64, None);
    for item in received.iter() {
        match item {
            Ok(LogItem::Metadata(m)) => {
                replayable(&m).map_err(VerifyError::Replay)?;
                metadata = Some(m);
            }
            Ok(LogItem::Config(c)) => {
                verifier = Some((Verifier::new(&c).map_err(VerifyError::Replay)?, *c));
            }
            Ok(LogItem::Input(i)) => pending = Some(*i),
            Ok(LogItem::Output(o)) => {
                let Some(input) = pending.take().filter(|i| i.tick == o.tick) else { continue };
                pairs += 1;
                let Some((v, _)) = verifier.as_mut() else { continue };
                v.check(&input, &o.outputs).map_err(VerifyError::Replay)?;
                if v.divergence.is_some() {
                    break;
                }
            }
            Ok(LogItem::Notice(n)) => dropped = dropped.max(n.dropped_ticks),
            Ok(LogItem::Extra { .. }) => {}
            Err(e) if e.is_damage() => damage = Some(e),
            Err(e) => return Err(VerifyError::Log(e)),
        }
    }
    drop(received);
    let _ = reader.join();
    // Damage before them is what to report, not their absence.
    let Some(metadata) = metadata else {
        return Err(VerifyError::Log(damage.unwrap_or(LogError::NoMetadata)));
    };
    let Some((Verifier { verified, divergence, .. }, config)) = verifier else {
        return Err(VerifyError::Log(
            damage.unwrap_or(LogError::MissingChannel { topic: super::CONFIG_TOPIC }),
        ));
    };
    let verification = Verification { ticks_verified: verified, ticks_recorded: pairs + dropped, divergence };
    Ok(FileVerification { metadata, config, verification, dropped_ticks: dropped, damage })
}
