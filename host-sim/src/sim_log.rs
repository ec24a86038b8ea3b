//! Logs of simulated throws: hal's recorder with the world beside the firmware — the
//! seed, the throw's index and the world config in the metadata, and the world's ground
//! truth on [`TRUTH_TOPIC`] (for plots; replay never reads it).

use std::collections::BTreeMap;
use std::path::Path;

use firmware::catcher::CatcherConfig;
use hal::recording::{
    ExtraChannel, Log, POSTCARD, RUST_SCHEMA, RecordError, RecordSummary, Recorder, RecorderOptions,
};

use crate::config_file::toml_or_note;
use crate::rig::WorldConfig;
use crate::world::judge::TruthSample;

/// The world's truth every world step, postcard [`TruthSample`].
pub const TRUTH_TOPIC: &str = "/sim/truth";

/// Starts the log of throw `index` of campaign `seed`; `config` is the firmware's as the
/// throw runs it (with the intrinsics the world gave it); `frames`: with their pixels;
/// `wait_when_full`: on virtual time, where waiting for the writer misses no deadline.
pub fn create(
    path: &Path,
    world: &WorldConfig,
    config: &CatcherConfig,
    (seed, index): (u64, u64),
    frames: bool,
    wait_when_full: bool,
) -> Result<Recorder, RecordError> {
    let metadata = BTreeMap::from([
        ("source".to_string(), "simulator".to_string()),
        ("seed".to_string(), seed.to_string()),
        ("index".to_string(), index.to_string()),
        ("world_toml".to_string(), toml_or_note(world)),
    ]);
    let truth = ExtraChannel {
        topic: TRUTH_TOPIC.into(),
        schema_name: "eyecatch.sim.TruthSample".into(),
        schema_encoding: RUST_SCHEMA.into(),
        schema: b"eyecatch.sim.TruthSample, postcard".to_vec(),
        message_encoding: POSTCARD.into(),
    };
    let options = RecorderOptions { wait_when_full, frames, ..RecorderOptions::default() };
    Recorder::create(path, config, &toml_or_note(config), &metadata, &[truth], options)
}

/// Writes the truth and closes the log.
pub fn finish(mut recorder: Recorder, truth: &[TruthSample]) -> Result<RecordSummary, RecordError> {
    for s in truth {
        let bytes = postcard::to_stdvec(s).unwrap_or_default();
        recorder.extra_waiting(0, (s.t_s * 1e9) as u64, bytes);
    }
    recorder.finish()
}

/// The truth of a simulated throw's log, if it has one.
pub fn truth(log: &Log) -> Option<Result<Vec<TruthSample>, postcard::Error>> {
    let messages = log.extras.get(TRUTH_TOPIC)?;
    Some(messages.iter().map(|(_, bytes)| postcard::from_bytes(bytes)).collect())
}

/// The world config of a simulated throw's log, if it has one.
pub fn world(log: &Log) -> Option<Result<WorldConfig, toml::de::Error>> {
    log.metadata.get("world_toml").map(|text| toml::from_str(text))
}
