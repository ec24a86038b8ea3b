//! Reading a log back: the metadata, the config and every tick, as far as the file is
//! readable. A cut or damaged log gives what precedes the damage, with the damage named
//! in [`Log::damage`] (what failed, and in which record at which byte); a log that cannot
//! be replayed at all is a [`LogError`]. Every chunk's checksum is checked before its
//! records are used, and the data section's (the metadata's bytes too) at its end.
//! The errors never name the file: the caller does, once.

use std::borrow::ToOwned;
use std::collections::BTreeMap;
use std::fmt;
use std::fs::File;
use std::io::{BufReader, Cursor, Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};
use std::string::{String, ToString};
use std::sync::Arc;
use std::vec::Vec;

use firmware::catcher::CatcherConfig;
use mcap::McapError;
use mcap::records::{Record, op};
use mcap::sans_io::{LinearReadEvent, LinearReader as SansIo, LinearReaderOptions};

use super::{
    CONFIG_SCHEMA, CONFIG_TOPIC, INPUTS_SCHEMA, INPUTS_TOPIC, LOG_FORMAT_VERSION, OLDEST_READ_FORMAT,
    OUTPUTS_SCHEMA, OUTPUTS_TOPIC, RECORDER_SCHEMA, RECORDER_TOPIC, RUST_SCHEMA, RecorderNotice, TickInput,
    TickOutput,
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

/// What is wrong with a log (the caller names the file).
#[derive(Debug)]
pub enum LogError {
    /// It cannot be read.
    Io(std::io::Error),
    /// It is not an MCAP file (no magic).
    NotMcap,
    /// Written by an incompatible version of the log format.
    Version {
        /// The format found (`?` if unreadable).
        found: String,
        /// The newest this build reads (it writes it).
        supported: u32,
    },
    /// No `eyecatch` metadata: not an eyecatch log.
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
        /// The record cut short.
        at: Place,
    },
    /// A record is damaged: a checksum, its compression or its structure.
    Corrupted {
        /// Messages read before the damage.
        messages: u64,
        /// The record where it was found.
        at: Place,
        /// What failed.
        damage: Damage,
    },
}

/// A top-level record of the file, where reading failed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Place {
    /// Its index among the file's records after the magic (0: the header).
    pub record: u64,
    /// Its first byte.
    pub offset: u64,
    /// Its opcode; `None` if the file ends within its opcode and length.
    pub opcode: Option<u8>,
}

impl fmt::Display for Place {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let kind = match self.opcode {
            None => "its header cut",
            Some(0x00) => "opcode 0x00, zeroed bytes",
            Some(0x01) => "the header",
            Some(0x02) => "the footer",
            Some(0x03) => "a schema",
            Some(0x04) => "a channel",
            Some(0x05) => "a message",
            Some(0x06) => "a chunk",
            Some(0x07) => "a message index",
            Some(0x08) => "a chunk index",
            Some(0x09) => "an attachment",
            Some(0x0a) => "an attachment index",
            Some(0x0b) => "the statistics",
            Some(0x0c) => "metadata",
            Some(0x0d) => "a metadata index",
            Some(0x0e) => "a summary offset",
            Some(0x0f) => "the data end",
            Some(_) => "an unknown opcode",
        };
        write!(f, "record {} ({kind}) at byte {}", self.record, self.offset)
    }
}

/// What failed in a damaged record.
#[derive(Debug, PartialEq, Eq)]
pub enum Damage {
    /// A chunk's records do not match its checksum.
    ChunkCrc {
        /// The checksum the chunk carries.
        saved: u32,
        /// Its records'.
        calculated: u32,
    },
    /// The bytes before the data end do not match its checksum: something outside the
    /// chunks changed (the metadata, a schema, a channel, a chunk's header).
    DataCrc {
        /// The checksum the data end carries.
        saved: u32,
        /// The file's.
        calculated: u32,
    },
    /// A record of opcode 0, which MCAP reserves and no writer writes: zeroed bytes.
    ZeroedRecord,
    /// A message on a channel the log never declared.
    NoChannel,
    /// Anything else the MCAP reader found (a chunk that does not decompress, a record
    /// too short for its fields).
    Mcap(String),
}

impl fmt::Display for Damage {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::ChunkCrc { saved, calculated } => {
                write!(f, "chunk CRC failed (expected {saved:08X}, got {calculated:08X})")
            }
            Self::DataCrc { saved, calculated } => write!(
                f,
                "data section CRC failed (expected {saved:08X}, got {calculated:08X}): a record outside the chunks changed (the metadata, a schema, a channel)"
            ),
            Self::ZeroedRecord => write!(f, "zeroed bytes where a record should be"),
            Self::NoChannel => write!(f, "a message of no channel"),
            Self::Mcap(e) => write!(f, "{e}"),
        }
    }
}

impl fmt::Display for LogError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Io(error) => write!(f, "{error}"),
            Self::NotMcap => write!(f, "not an MCAP file"),
            Self::Version { found, supported } => write!(
                f,
                "log format {found}, but this build reads formats {OLDEST_READ_FORMAT} to {supported} only: replay it with the eyecatch that wrote it"
            ),
            Self::NoMetadata => write!(f, "no `eyecatch` metadata: not an eyecatch log"),
            Self::MissingChannel { topic } => write!(f, "no channel {topic}"),
            Self::Schema { topic, found, expected } => {
                write!(f, "channel {topic}: schema {found}, expected {expected}")
            }
            Self::Decode { topic, sequence, error } => {
                write!(f, "channel {topic}, message {sequence}: does not decode: {error}")
            }
            Self::Truncated { messages, at } => {
                write!(f, "cut short after {messages} messages: the file ends in {at}")
            }
            Self::Corrupted { messages, at, damage } => {
                write!(f, "damaged after {messages} messages, in {at}: {damage}")
            }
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

/// One item of a log, in file order.
#[derive(Debug)]
pub enum LogItem {
    /// The `eyecatch` metadata (before anything else).
    Metadata(BTreeMap<String, String>),
    /// The firmware config.
    Config(std::boxed::Box<CatcherConfig>),
    /// A tick's inputs (boxed: with the hand's loads, close to 300 bytes).
    Input(std::boxed::Box<TickInput>),
    /// A tick's outputs (boxed: they are a kilobyte).
    Output(std::boxed::Box<TickOutput>),
    /// A recorder's notice of dropped ticks.
    Notice(RecorderNotice),
    /// A message of another channel.
    Extra {
        /// Its topic.
        topic: String,
        /// Its log time, ns.
        log_time: u64,
        /// Its bytes.
        data: Vec<u8>,
    },
}

/// A log as it streams from its file: [`LogItem`]s in order, each chunk's checksum checked
/// before any of its records is given out. A cut or damaged log ends with the damage
/// ([`LogError::is_damage`]); any other error ends it too.
pub struct LogStream {
    path: PathBuf,
    /// The log's bytes: the file, or a copy held in memory.
    source: Source,
    file: std::boxed::Box<dyn Read + Send>,
    /// Bytes of the file given to the reader: where a failure is found.
    read: u64,
    reader: SansIo,
    /// Schema id → (name, encoding); channel id → (topic, schema id, message encoding).
    schemas: BTreeMap<u16, (String, String)>,
    channels: BTreeMap<u16, (String, u16, String)>,
    /// The `eyecatch` metadata's log format, once read.
    format: Option<u32>,
    messages: u64,
    finished: bool,
    extras: bool,
}

/// The largest record (a decompressed chunk) the reader accepts, unless the file is larger:
/// a damaged length field never allocates more. A chunk of small ticks (no frames)
/// compresses far below its decompressed size, so the file's length alone is no bound.
const RECORD_LIMIT: u64 = 64 << 20;

/// The most bytes asked of the file at once: the MCAP reader's requests follow the
/// file's own length fields (a zstd frame may claim 4 GB), so they are met in pieces.
const READ_LIMIT: usize = 1 << 20;

impl LogStream {
    /// Opens the log at `path`.
    pub fn open(path: &Path) -> Result<Self, LogError> {
        let file = File::open(path).map_err(LogError::Io)?;
        let len = file.metadata().map_err(LogError::Io)?.len();
        let file = BufReader::with_capacity(1 << 20, file);
        Ok(Self::new(path, Source::File, std::boxed::Box::new(file), len))
    }

    /// A log held in memory; `name` stands for its path in errors.
    pub fn from_bytes(name: &Path, bytes: Vec<u8>) -> Self {
        let (len, bytes) = (bytes.len() as u64, Arc::<[u8]>::from(bytes));
        Self::new(name, Source::Bytes(bytes.clone()), std::boxed::Box::new(Cursor::new(bytes)), len)
    }

    fn new(path: &Path, source: Source, file: std::boxed::Box<dyn Read + Send>, len: u64) -> Self {
        let options = LinearReaderOptions::default()
            .with_skip_end_magic(true)
            .with_validate_chunk_crcs(true)
            .with_prevalidate_chunk_crcs(true)
            .with_validate_data_section_crc(true)
            .with_record_length_limit(usize::try_from(len.max(RECORD_LIMIT)).unwrap_or(usize::MAX));
        Self {
            path: path.to_path_buf(),
            source,
            file,
            read: 0,
            reader: SansIo::new_with_options(options),
            schemas: BTreeMap::new(),
            channels: BTreeMap::new(),
            format: None,
            messages: 0,
            finished: false,
            extras: true,
        }
    }

    /// Without the other channels' messages (a replay needs only the lossless ones).
    pub fn without_extras(self) -> Self {
        Self { extras: false, ..self }
    }

    /// The next record, chunks unpacked; `None` at the end of the file.
    fn record(&mut self) -> Option<Result<Record<'static>, LogError>> {
        // Every read request consumes the file: bounded by its length.
        while let Some(event) = self.reader.next_event() {
            match event {
                Ok(LinearReadEvent::ReadRequest(need)) => {
                    match self.file.read(self.reader.insert(need.min(READ_LIMIT))) {
                        Ok(n) => {
                            self.reader.notify_read(n);
                            self.read += n as u64;
                        }
                        Err(e) => return Some(Err(LogError::Io(e))),
                    }
                }
                Ok(LinearReadEvent::Record { opcode: 0, .. }) => {
                    return Some(Err(self.corrupted(Damage::ZeroedRecord)));
                }
                // Only the records a log is read for are parsed: mcap's parser panics on a
                // short attachment.
                Ok(LinearReadEvent::Record { opcode, .. })
                    if !matches!(opcode, op::METADATA | op::SCHEMA | op::CHANNEL | op::MESSAGE) => {}
                Ok(LinearReadEvent::Record { data, opcode }) => {
                    let record = mcap::parse_record(opcode, data).map(Record::into_owned);
                    return Some(record.map_err(|e| self.failed(e)));
                }
                Err(e) => return Some(Err(self.failed(e))),
            }
        }
        None
    }

    /// What an error of the MCAP reader means for the log.
    fn failed(&self, error: McapError) -> LogError {
        match error {
            McapError::BadMagic if self.format.is_none() => LogError::NotMcap,
            McapError::UnexpectedEof | McapError::UnexpectedEoc | McapError::BadChunkLength { .. } => {
                LogError::Truncated { messages: self.messages, at: self.locate() }
            }
            McapError::Io(e) if e.kind() == std::io::ErrorKind::UnexpectedEof => {
                LogError::Truncated { messages: self.messages, at: self.locate() }
            }
            McapError::Io(e) => LogError::Io(e),
            McapError::BadChunkCrc { saved, calculated } => {
                self.corrupted(Damage::ChunkCrc { saved, calculated })
            }
            McapError::BadDataCrc { saved, calculated } => {
                self.corrupted(Damage::DataCrc { saved, calculated })
            }
            other => self.corrupted(Damage::Mcap(other.to_string())),
        }
    }

    /// Where the reading failed (see [`locate`]).
    fn locate(&self) -> Place {
        match &self.source {
            Source::File => match File::open(&self.path) {
                Ok(file) => locate(BufReader::new(file), self.read),
                Err(_) => Place { record: 0, offset: 0, opcode: None },
            },
            Source::Bytes(bytes) => locate(Cursor::new(bytes.clone()), self.read),
        }
    }

    fn corrupted(&self, damage: Damage) -> LogError {
        LogError::Corrupted { messages: self.messages, at: self.locate(), damage }
    }

    /// What a record gives: an item, nothing (a schema, a channel), or an error.
    fn item(&mut self, record: Record<'static>) -> Result<Option<LogItem>, LogError> {
        let (header, data) = match record {
            Record::Metadata(m) if m.name == "eyecatch" => {
                let found = m.metadata.get("log_format").cloned().unwrap_or_else(|| "?".into());
                match found.parse() {
                    Ok(format) if (OLDEST_READ_FORMAT..=LOG_FORMAT_VERSION).contains(&format) => {
                        self.format = Some(format);
                    }
                    _ => return Err(LogError::Version { found, supported: LOG_FORMAT_VERSION }),
                }
                return Ok(Some(LogItem::Metadata(m.metadata)));
            }
            Record::Schema { header, .. } => {
                self.schemas.insert(header.id, (header.name, header.encoding));
                return Ok(None);
            }
            Record::Channel(c) => {
                self.channels.insert(c.id, (c.topic, c.schema_id, c.message_encoding));
                return Ok(None);
            }
            Record::Message { header, data } => (header, data),
            _ => return Ok(None),
        };
        if self.format.is_none() {
            return Err(LogError::NoMetadata);
        }
        let Some((topic, schema_id, encoding)) = self.channels.get(&header.channel_id) else {
            return Err(self.corrupted(Damage::NoChannel));
        };
        self.messages += 1;
        let Some(&(_, schema)) = LOSSLESS.iter().find(|(t, _)| t == topic) else {
            if !self.extras {
                return Ok(None);
            }
            let (topic, log_time, data) = (topic.clone(), header.log_time, data.into_owned());
            return Ok(Some(LogItem::Extra { topic, log_time, data }));
        };
        let found = self
            .schemas
            .get(schema_id)
            .map_or_else(|| "none".to_string(), |(name, e)| std::format!("{name} ({e}, {encoding})"));
        let expected = std::format!("{schema} ({RUST_SCHEMA}, {})", super::POSTCARD);
        if found != expected {
            return Err(LogError::Schema { topic: topic.clone(), found, expected });
        }
        let decode = |error: postcard::Error| LogError::Decode {
            topic: topic.clone(),
            sequence: header.sequence,
            error: error.to_string(),
        };
        Ok(Some(match topic.as_str() {
            CONFIG_TOPIC => LogItem::Config(std::boxed::Box::new(
                super::decode_config(&data, self.format.unwrap_or(LOG_FORMAT_VERSION)).map_err(decode)?,
            )),
            INPUTS_TOPIC => LogItem::Input(std::boxed::Box::new(
                TickInput::decode(&data, self.format.unwrap_or(LOG_FORMAT_VERSION)).map_err(decode)?,
            )),
            OUTPUTS_TOPIC => {
                LogItem::Output(std::boxed::Box::new(postcard::from_bytes(&data).map_err(decode)?))
            }
            _ => LogItem::Notice(postcard::from_bytes(&data).map_err(decode)?),
        }))
    }
}

impl Iterator for LogStream {
    type Item = Result<LogItem, LogError>;

    fn next(&mut self) -> Option<Self::Item> {
        // Schemas and channels yield no item: at most one per record of the file.
        while !self.finished {
            let result = match self.record() {
                None if self.format.is_some() => None,
                None => Some(Err(LogError::NoMetadata)),
                Some(Err(e)) => Some(Err(e)),
                Some(Ok(record)) => match self.item(record) {
                    Ok(None) => continue,
                    Ok(Some(item)) => return Some(Ok(item)),
                    Err(e) => Some(Err(e)),
                },
            };
            self.finished = true;
            return result;
        }
        None
    }
}

impl LogError {
    /// Whether this is damage to a log that was readable up to it (cut, corrupted), rather
    /// than a log that cannot be used at all.
    pub fn is_damage(&self) -> bool {
        matches!(self, Self::Truncated { .. } | Self::Corrupted { .. })
    }
}

/// Reads the log at `path`: what precedes any damage, with the damage in [`Log::damage`].
pub fn read_log(path: &Path) -> Result<Log, LogError> {
    collect(LogStream::open(path)?)
}

/// [`read_log`] of a log held in memory; `name` stands for its path in errors.
pub fn read_log_bytes(name: &Path, bytes: Vec<u8>) -> Result<Log, LogError> {
    collect(LogStream::from_bytes(name, bytes))
}

fn collect(stream: LogStream) -> Result<Log, LogError> {
    let mut metadata = None;
    let mut config = None;
    let (mut inputs, mut outputs, mut notices) = (Vec::new(), Vec::new(), Vec::new());
    let mut extras: BTreeMap<String, Vec<(u64, Vec<u8>)>> = BTreeMap::new();
    let mut counts: BTreeMap<String, u64> = BTreeMap::new();
    let mut damage = None;
    let mut count = |topic: &str| *counts.entry(topic.to_owned()).or_default() += 1;
    for item in stream {
        match item {
            Ok(LogItem::Metadata(m)) => metadata = Some(m),
            Ok(LogItem::Config(c)) => {
                count(CONFIG_TOPIC);
                config = Some(*c);
            }
            Ok(LogItem::Input(i)) => {
                count(INPUTS_TOPIC);
                inputs.push(*i);
            }
            Ok(LogItem::Output(o)) => {
                count(OUTPUTS_TOPIC);
                outputs.push(*o);
            }
            Ok(LogItem::Notice(n)) => {
                count(RECORDER_TOPIC);
                notices.push(n);
            }
            Ok(LogItem::Extra { topic, log_time, data }) => {
                count(&topic);
                extras.entry(topic).or_default().push((log_time, data));
            }
            Err(e) if e.is_damage() => damage = Some(e),
            Err(e) => return Err(e),
        }
    }
    // Damage before them is what to report, not their absence.
    let Some(metadata) = metadata else { return Err(damage.unwrap_or(LogError::NoMetadata)) };
    let Some(config) = config else {
        return Err(damage.unwrap_or(LogError::MissingChannel { topic: CONFIG_TOPIC }));
    };
    Ok(Log { metadata, config, inputs, outputs, notices, extras, counts, damage })
}

/// Where a log's bytes come from, to find a failure's place in them again.
enum Source {
    /// The file at the stream's path.
    File,
    /// Held in memory.
    Bytes(Arc<[u8]>),
}

/// The record of the log `file` that holds byte `read - 1` (the last one read when
/// reading failed), found by walking the records' opcodes and lengths from the start.
fn locate(mut file: impl Read + Seek, read: u64) -> Place {
    const MAGIC: u64 = 8;
    let mut place = Place { record: 0, offset: MAGIC, opcode: None };
    if file.seek(SeekFrom::Start(MAGIC)).is_err() {
        return place;
    }
    let mut head = [0u8; 9];
    while file.read_exact(&mut head).is_ok() {
        let len =
            u64::from_le_bytes([head[1], head[2], head[3], head[4], head[5], head[6], head[7], head[8]]);
        let end = place.offset.saturating_add(9).saturating_add(len);
        let skip = i64::try_from(len).ok().filter(|_| end < read);
        if skip.is_none_or(|s| file.seek_relative(s).is_err()) {
            return Place { opcode: Some(head[0]), ..place };
        }
        place = Place { record: place.record + 1, offset: end, opcode: None };
    }
    place
}
