//! Reading a log back: the metadata, the config and every tick, as far as the file is
//! readable. A cut or damaged log gives what precedes the damage, with the damage named
//! in [`Log::damage`]; a log that cannot be replayed at all is a [`LogError`].

use std::borrow::ToOwned;
use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};
use std::string::{String, ToString};
use std::vec::Vec;

use firmware::catcher::CatcherConfig;
use mcap::McapError;
use mcap::read::{LinearReader, MessageStream, Options};
use mcap::records::Record;

use super::{
    CONFIG_SCHEMA, CONFIG_TOPIC, INPUTS_SCHEMA, INPUTS_TOPIC, LOG_FORMAT_VERSION, OUTPUTS_SCHEMA,
    OUTPUTS_TOPIC, RECORDER_SCHEMA, RECORDER_TOPIC, RUST_SCHEMA, RecorderNotice, TickInput, TickOutput,
};

/// A log, read.
#[derive(Debug)]
pub struct Log {
    /// The `eyecatch` metadata (format, version, source hash, config text, ...).
    pub metadata: BTreeMap<String, String>,
    /// The firmware config it ran with.
    pub config: CatcherConfig,
    /// Every tick's inputs, in order.
    pub inputs: Vec<TickInput>,
    /// Every tick's outputs, in order.
    pub outputs: Vec<TickOutput>,
    /// The recorder's notices of dropped ticks.
    pub notices: Vec<RecorderNotice>,
    /// Messages of other channels: topic → (log time, bytes).
    pub extras: BTreeMap<String, Vec<(u64, Vec<u8>)>>,
    /// Messages per topic, every channel.
    pub counts: BTreeMap<String, u64>,
    /// Where reading stopped early: the log is cut or damaged after what is here.
    pub damage: Option<LogError>,
}

/// What is wrong with a log.
#[derive(Debug)]
pub enum LogError {
    /// It cannot be read.
    Io {
        /// The log.
        path: PathBuf,
        /// Why.
        error: std::io::Error,
    },
    /// It is not an MCAP file (no magic).
    NotMcap {
        /// The log.
        path: PathBuf,
    },
    /// Written by an incompatible version of the log format.
    Version {
        /// The format found (`?` if unreadable).
        found: String,
        /// The one this build reads.
        supported: u32,
    },
    /// No `eyecatch` metadata: not an eyecatch log, or cut before it.
    NoMetadata,
    /// A lossless channel is missing.
    MissingChannel {
        /// Its topic.
        topic: &'static str,
    },
    /// A lossless channel has the wrong schema or encoding.
    Schema {
        /// The topic.
        topic: String,
        /// What it has.
        found: String,
        /// What it must have.
        expected: String,
    },
    /// A message does not decode as its channel's type.
    Decode {
        /// The topic.
        topic: String,
        /// The message's sequence number (the tick, for tick channels).
        sequence: u32,
        /// Why.
        error: String,
    },
    /// The file ends in the middle of a record (a killed recorder).
    Truncated {
        /// Messages read before the cut.
        messages: u64,
    },
    /// A chunk's checksum or compression is wrong.
    Corrupted {
        /// Messages read before the damage.
        messages: u64,
        /// What the MCAP reader said.
        detail: String,
    },
}

impl fmt::Display for LogError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Io { path, error } => write!(f, "{}: {error}", path.display()),
            Self::NotMcap { path } => write!(f, "{}: not an MCAP file", path.display()),
            Self::Version { found, supported } => write!(
                f,
                "log format {found}, but this build reads format {supported} only: replay it with the eyecatch that wrote it"
            ),
            Self::NoMetadata => write!(f, "no `eyecatch` metadata: not an eyecatch log"),
            Self::MissingChannel { topic } => write!(f, "no channel {topic}"),
            Self::Schema { topic, found, expected } => {
                write!(f, "channel {topic}: schema {found}, expected {expected}")
            }
            Self::Decode { topic, sequence, error } => {
                write!(f, "channel {topic}, message {sequence}: does not decode: {error}")
            }
            Self::Truncated { messages } => write!(f, "cut short after {messages} messages"),
            Self::Corrupted { messages, detail } => write!(f, "damaged after {messages} messages: {detail}"),
        }
    }
}

impl std::error::Error for LogError {}

/// The expected schema of each lossless topic.
const LOSSLESS: [(&str, &str); 4] = [
    (CONFIG_TOPIC, CONFIG_SCHEMA),
    (INPUTS_TOPIC, INPUTS_SCHEMA),
    (OUTPUTS_TOPIC, OUTPUTS_SCHEMA),
    (RECORDER_TOPIC, RECORDER_SCHEMA),
];

/// Reads the log at `path`.
pub fn read_log(path: &Path) -> Result<Log, LogError> {
    let bytes = std::fs::read(path).map_err(|error| LogError::Io { path: path.to_path_buf(), error })?;
    if !bytes.starts_with(mcap::MAGIC) {
        return Err(LogError::NotMcap { path: path.to_path_buf() });
    }
    let metadata = read_metadata(&bytes)?;
    let found = metadata.get("log_format").cloned().unwrap_or_else(|| "?".into());
    if found != LOG_FORMAT_VERSION.to_string() {
        return Err(LogError::Version { found, supported: LOG_FORMAT_VERSION });
    }
    let mut config = None;
    let (mut inputs, mut outputs, mut notices) = (Vec::new(), Vec::new(), Vec::new());
    let mut extras: BTreeMap<String, Vec<(u64, Vec<u8>)>> = BTreeMap::new();
    let mut counts: BTreeMap<String, u64> = BTreeMap::new();
    let mut damage = None;
    let stream = MessageStream::new_with_options(&bytes, Options::IgnoreEndMagic.into())
        .map_err(|e| LogError::Corrupted { messages: 0, detail: e.to_string() })?;
    for (read, message) in (0u64..).zip(stream) {
        let message = match message {
            Ok(m) => m,
            Err(e) => {
                damage = Some(classify(e, read));
                break;
            }
        };
        let topic = message.channel.topic.as_str();
        *counts.entry(topic.to_owned()).or_default() += 1;
        let Some(&(_, schema)) = LOSSLESS.iter().find(|(t, _)| *t == topic) else {
            extras.entry(topic.to_owned()).or_default().push((message.log_time, message.data.into_owned()));
            continue;
        };
        let found = message.channel.schema.as_ref().map_or_else(
            || "none".to_string(),
            |s| std::format!("{} ({}, {})", s.name, s.encoding, message.channel.message_encoding),
        );
        let expected = std::format!("{schema} ({RUST_SCHEMA}, {})", super::POSTCARD);
        if found != expected {
            return Err(LogError::Schema { topic: topic.to_owned(), found, expected });
        }
        let decode = |error: postcard::Error| LogError::Decode {
            topic: topic.to_owned(),
            sequence: message.sequence,
            error: error.to_string(),
        };
        match topic {
            CONFIG_TOPIC => {
                config = Some(postcard::from_bytes::<CatcherConfig>(&message.data).map_err(decode)?)
            }
            INPUTS_TOPIC => inputs.push(postcard::from_bytes::<TickInput>(&message.data).map_err(decode)?),
            OUTPUTS_TOPIC => outputs.push(postcard::from_bytes::<TickOutput>(&message.data).map_err(decode)?),
            _ => notices.push(postcard::from_bytes::<RecorderNotice>(&message.data).map_err(decode)?),
        }
    }
    let config = config.ok_or(LogError::MissingChannel { topic: CONFIG_TOPIC })?;
    Ok(Log { metadata, config, inputs, outputs, notices, extras, counts, damage })
}

/// The `eyecatch` metadata record (written before any chunk).
fn read_metadata(bytes: &[u8]) -> Result<BTreeMap<String, String>, LogError> {
    let records = LinearReader::new_with_options(bytes, Options::IgnoreEndMagic.into())
        .map_err(|e| LogError::Corrupted { messages: 0, detail: e.to_string() })?;
    for record in records {
        match record {
            Ok(Record::Metadata(m)) if m.name == "eyecatch" => return Ok(m.metadata),
            Ok(Record::Chunk { .. } | Record::Message { .. }) | Err(_) => break,
            Ok(_) => {}
        }
    }
    Err(LogError::NoMetadata)
}

fn classify(error: McapError, messages: u64) -> LogError {
    match error {
        McapError::UnexpectedEof | McapError::UnexpectedEoc => LogError::Truncated { messages },
        McapError::Io(e) if e.kind() == std::io::ErrorKind::UnexpectedEof => LogError::Truncated { messages },
        McapError::BadChunkLength { .. } | McapError::RecordTooShort { .. } => {
            LogError::Truncated { messages }
        }
        other => LogError::Corrupted { messages, detail: other.to_string() },
    }
}
