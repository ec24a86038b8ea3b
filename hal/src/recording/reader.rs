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
use mcap::records::Record;
use mcap::sans_io::{LinearReadEvent, LinearReader as SansIo, LinearReaderOptions};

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
    let mut metadata = None;
    let mut config = None;
    let (mut inputs, mut outputs, mut notices) = (Vec::new(), Vec::new(), Vec::new());
    let mut extras: BTreeMap<String, Vec<(u64, Vec<u8>)>> = BTreeMap::new();
    let mut counts: BTreeMap<String, u64> = BTreeMap::new();
    // Schema id → (name, encoding); channel id → (topic, schema id, message encoding).
    let mut schemas: BTreeMap<u16, (String, String)> = BTreeMap::new();
    let mut channels: BTreeMap<u16, (String, u16, String)> = BTreeMap::new();
    let mut damage = None;
    let mut read = 0u64;
    for record in Records::new(&bytes) {
        let (header, data) = match record {
            Err(e) => {
                damage = Some(classify(e, read));
                break;
            }
            Ok(Record::Metadata(m)) if m.name == "eyecatch" => {
                let found = m.metadata.get("log_format").cloned().unwrap_or_else(|| "?".into());
                if found != LOG_FORMAT_VERSION.to_string() {
                    return Err(LogError::Version { found, supported: LOG_FORMAT_VERSION });
                }
                metadata = Some(m.metadata);
                continue;
            }
            Ok(Record::Schema { header, .. }) => {
                schemas.insert(header.id, (header.name, header.encoding));
                continue;
            }
            Ok(Record::Channel(c)) => {
                channels.insert(c.id, (c.topic, c.schema_id, c.message_encoding));
                continue;
            }
            Ok(Record::Message { header, data }) => (header, data),
            Ok(_) => continue,
        };
        if metadata.is_none() {
            return Err(LogError::NoMetadata);
        }
        let Some((topic, schema_id, encoding)) = channels.get(&header.channel_id) else {
            damage = Some(LogError::Corrupted { messages: read, detail: "a message of no channel".into() });
            break;
        };
        read += 1;
        let topic = topic.as_str();
        *counts.entry(topic.to_owned()).or_default() += 1;
        let Some(&(_, schema)) = LOSSLESS.iter().find(|(t, _)| *t == topic) else {
            extras.entry(topic.to_owned()).or_default().push((header.log_time, data.into_owned()));
            continue;
        };
        let found = schemas
            .get(schema_id)
            .map_or_else(|| "none".to_string(), |(name, e)| std::format!("{name} ({e}, {encoding})"));
        let expected = std::format!("{schema} ({RUST_SCHEMA}, {})", super::POSTCARD);
        if found != expected {
            return Err(LogError::Schema { topic: topic.to_owned(), found, expected });
        }
        let decode = |error: postcard::Error| LogError::Decode {
            topic: topic.to_owned(),
            sequence: header.sequence,
            error: error.to_string(),
        };
        match topic {
            CONFIG_TOPIC => config = Some(postcard::from_bytes::<CatcherConfig>(&data).map_err(decode)?),
            INPUTS_TOPIC => inputs.push(postcard::from_bytes::<TickInput>(&data).map_err(decode)?),
            OUTPUTS_TOPIC => outputs.push(postcard::from_bytes::<TickOutput>(&data).map_err(decode)?),
            _ => notices.push(postcard::from_bytes::<RecorderNotice>(&data).map_err(decode)?),
        }
    }
    let metadata = metadata.ok_or(LogError::NoMetadata)?;
    let config = config.ok_or(LogError::MissingChannel { topic: CONFIG_TOPIC })?;
    Ok(Log { metadata, config, inputs, outputs, notices, extras, counts, damage })
}

/// The file's records in order, chunks unpacked, each chunk's checksum checked before any
/// of its records is given out: a damaged chunk yields an error, never its records.
struct Records<'a> {
    buf: &'a [u8],
    reader: SansIo,
}

impl<'a> Records<'a> {
    fn new(buf: &'a [u8]) -> Self {
        let options = LinearReaderOptions::default()
            .with_skip_end_magic(true)
            .with_validate_chunk_crcs(true)
            .with_prevalidate_chunk_crcs(true)
            .with_record_length_limit(buf.len());
        Self { buf, reader: SansIo::new_with_options(options) }
    }
}

impl Iterator for Records<'_> {
    type Item = Result<Record<'static>, McapError>;

    fn next(&mut self) -> Option<Self::Item> {
        // Every read request consumes the file: bounded by its length.
        while let Some(event) = self.reader.next_event() {
            match event {
                Ok(LinearReadEvent::ReadRequest(need)) => {
                    let (now, rest) = self.buf.split_at(need.min(self.buf.len()));
                    self.reader.insert(now.len()).copy_from_slice(now);
                    self.reader.notify_read(now.len());
                    self.buf = rest;
                }
                Ok(LinearReadEvent::Record { data, opcode }) => {
                    return Some(mcap::parse_record(opcode, data).map(Record::into_owned));
                }
                Err(e) => return Some(Err(e)),
            }
        }
        None
    }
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
