//! The recorder: the tick hands it a copy of its inputs and outputs, a bounded queue
//! carries them to a writer thread, and that thread encodes and writes the MCAP file.
//! The tick never waits: when the queue is full the tick is dropped, counted, and the
//! count written into the log with the next tick that fits ([`RecorderNotice`]). Nor does
//! it allocate: the records travel in boxes made when the recorder is created, which the
//! writer hands back for the next ticks; a frame's pixels go into the allocation the box's
//! last frame left (growing only for a larger crop than that box has held).

use std::collections::BTreeMap;
use std::fmt;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::string::{String, ToString};
use std::sync::mpsc::{Receiver, SyncSender, TrySendError, sync_channel};
use std::thread::JoinHandle;
use std::vec::Vec;

use firmware::catcher::{CatcherConfig, Inputs, Outputs};
use mcap::records::{MessageHeader, Metadata};
use mcap::{Compression, WriteOptions, Writer};

use super::derived::Derived;
use super::{
    BuildInfo, CONFIG_SCHEMA, CONFIG_TOPIC, INPUTS_SCHEMA, INPUTS_TOPIC, LOG_FORMAT_VERSION, OUTPUTS_SCHEMA,
    OUTPUTS_TOPIC, POSTCARD, RECORDER_SCHEMA, RECORDER_TOPIC, RUST_SCHEMA, RecorderNotice, TickInput,
    TickOutput,
};
use crate::TickSink;

/// How the recorder runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RecorderOptions {
    /// Ticks the queue holds before it drops (one tick: a frame's copy and the outputs).
    pub queue_ticks: usize,
    /// Uncompressed bytes per chunk: what a killed process loses at most.
    pub chunk_bytes: u64,
    /// Also write the frames as images for Foxglove (`/camera/image`, JSON with base64
    /// pixels): the log about doubles, so it is off by default.
    pub images: bool,
    /// Record the frames' pixels. Without them the log has every output and the
    /// Foxglove channels, a fraction of the size, but cannot be replayed.
    pub frames: bool,
    /// Wait for the writer when the queue is full instead of dropping: for virtual time
    /// (the simulator), where no deadline is missed by waiting. Never on a robot.
    pub wait_when_full: bool,
}

impl Default for RecorderOptions {
    fn default() -> Self {
        // 250 ticks: half a second of slack for a stalled disk.
        Self { queue_ticks: 250, chunk_bytes: 1 << 20, images: false, frames: true, wait_when_full: false }
    }
}

/// A channel the caller writes itself (e.g. a simulator's ground truth).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ExtraChannel {
    /// Topic.
    pub topic: String,
    /// Schema name.
    pub schema_name: String,
    /// Schema encoding (`jsonschema`, or [`RUST_SCHEMA`]).
    pub schema_encoding: String,
    /// Schema text.
    pub schema: Vec<u8>,
    /// Message encoding (`json`, [`POSTCARD`]).
    pub message_encoding: String,
}

/// The log could not be written.
#[derive(Debug)]
pub enum RecordError {
    /// Creating or writing the file.
    Io {
        /// The log.
        path: PathBuf,
        /// Why.
        error: std::io::Error,
    },
    /// The MCAP writer refused (a bug, or the disk).
    Mcap {
        /// The log.
        path: PathBuf,
        /// Why.
        error: String,
    },
    /// The writer thread died.
    WriterGone {
        /// The log.
        path: PathBuf,
    },
}

impl fmt::Display for RecordError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Io { path, error } => write!(f, "{}: cannot write the log: {error}", path.display()),
            Self::Mcap { path, error } => write!(f, "{}: MCAP writer: {error}", path.display()),
            Self::WriterGone { path } => write!(f, "{}: the log's writer thread stopped", path.display()),
        }
    }
}

impl std::error::Error for RecordError {}

/// What a finished recording wrote.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RecordSummary {
    /// Ticks written.
    pub ticks: u64,
    /// Ticks the queue dropped.
    pub dropped_ticks: u64,
}

/// One tick's record, boxed once and recycled.
type Record = std::boxed::Box<Option<(TickInput, TickOutput)>>;

enum Message {
    Tick(Record),
    Notice(RecorderNotice, u64),
    Extra { channel: usize, log_time: u64, data: Vec<u8> },
}

/// Records a run into an MCAP file; see the module docs.
pub struct Recorder {
    path: PathBuf,
    queue: Option<SyncSender<Message>>,
    /// Boxes the writer has written, and the one of a dropped tick.
    recycled: Receiver<Record>,
    spare: Option<Record>,
    writer: Option<JoinHandle<Result<u64, RecordError>>>,
    dropped: u64,
    notice_due: bool,
    extra_channels: usize,
    last_time_ns: u64,
    wait_when_full: bool,
    frames: bool,
}

/// Channel ids of one log.
struct Channels {
    inputs: u16,
    outputs: u16,
    recorder: u16,
    extras: Vec<u16>,
}

impl Recorder {
    /// Creates `path` and writes the header, the metadata and `config` (with
    /// `config_toml`, its text for people, and `metadata`, anything else worth keeping:
    /// a seed, a world); then starts the writer thread.
    pub fn create(
        path: &Path,
        config: &CatcherConfig,
        config_toml: &str,
        metadata: &BTreeMap<String, String>,
        extras: &[ExtraChannel],
        options: RecorderOptions,
    ) -> Result<Self, RecordError> {
        let io = |error| RecordError::Io { path: path.to_path_buf(), error };
        let mcap =
            |error: mcap::McapError| RecordError::Mcap { path: path.to_path_buf(), error: error.to_string() };
        let file = File::create(path).map_err(io)?;
        let build = BuildInfo::this();
        let mut writer = WriteOptions::new()
            .compression(Some(Compression::Zstd))
            // One thread: zstd's workers would compete with the real-time tick.
            .compression_threads(0)
            .chunk_size(Some(options.chunk_bytes))
            .profile("eyecatch")
            .library(std::format!("eyecatch {}", build.version))
            .create(BufWriter::new(file))
            .map_err(mcap)?;
        let mut meta = metadata.clone();
        meta.insert("log_format".into(), LOG_FORMAT_VERSION.to_string());
        meta.insert("eyecatch_version".into(), build.version);
        meta.insert("source_hash".into(), build.source_hash);
        meta.insert("config_toml".into(), config_toml.into());
        meta.insert("frames".into(), options.frames.to_string());
        writer.write_metadata(&Metadata { name: "eyecatch".into(), metadata: meta }).map_err(mcap)?;
        let mut lossless = |topic: &str, schema: &str| -> Result<u16, RecordError> {
            let text = std::format!("{schema}, postcard, log format {LOG_FORMAT_VERSION}");
            let id = writer.add_schema(schema, RUST_SCHEMA, text.as_bytes()).map_err(mcap)?;
            writer.add_channel(id, topic, POSTCARD, &BTreeMap::new()).map_err(mcap)
        };
        let config_channel = lossless(CONFIG_TOPIC, CONFIG_SCHEMA)?;
        let channels = Channels {
            inputs: lossless(INPUTS_TOPIC, INPUTS_SCHEMA)?,
            outputs: lossless(OUTPUTS_TOPIC, OUTPUTS_SCHEMA)?,
            recorder: lossless(RECORDER_TOPIC, RECORDER_SCHEMA)?,
            extras: extras
                .iter()
                .map(|e| {
                    let id =
                        writer.add_schema(&e.schema_name, &e.schema_encoding, &e.schema).map_err(mcap)?;
                    writer.add_channel(id, &e.topic, &e.message_encoding, &BTreeMap::new()).map_err(mcap)
                })
                .collect::<Result<_, _>>()?,
        };
        let header = MessageHeader { channel_id: config_channel, sequence: 0, log_time: 0, publish_time: 0 };
        let bytes = postcard::to_stdvec(config).map_err(|e| RecordError::Mcap {
            path: path.to_path_buf(),
            error: std::format!("config: {e}"),
        })?;
        writer.write_to_known_channel(&header, &bytes).map_err(mcap)?;
        let derived = Derived::add(&mut writer, options.images).map_err(mcap)?;
        let (queue, received) = sync_channel(options.queue_ticks.max(1));
        // Every box there can be: one per queue place, one being filled, one being written.
        let boxes = options.queue_ticks.max(1) + 2;
        let (recycle, recycled) = sync_channel(boxes);
        for _ in 0..boxes {
            let _ = recycle.try_send(Record::new(None));
        }
        let thread_path = path.to_path_buf();
        let handle = std::thread::Builder::new()
            .name("eyecatch-log".into())
            .spawn(move || write_all(&thread_path, writer, &channels, derived, received, &recycle))
            .map_err(io)?;
        Ok(Self {
            path: path.to_path_buf(),
            queue: Some(queue),
            recycled,
            spare: None,
            writer: Some(handle),
            dropped: 0,
            notice_due: false,
            extra_channels: extras.len(),
            last_time_ns: 0,
            wait_when_full: options.wait_when_full,
            frames: options.frames,
        })
    }

    /// Queues `message`; if it could not be, gives it back.
    fn send(&mut self, message: Message) -> Result<(), Message> {
        match (self.queue.as_ref(), self.wait_when_full) {
            (Some(q), true) => q.send(message).map_err(|e| e.0),
            (Some(q), false) => q.try_send(message).map_err(|e| match e {
                TrySendError::Full(m) | TrySendError::Disconnected(m) => m,
            }),
            (None, _) => Err(message),
        }
    }

    /// Queues a message of extra channel `channel`, waiting for room: for after the run
    /// (a simulator's truth). False if there is no such channel or the writer is gone.
    pub fn extra_waiting(&mut self, channel: usize, log_time: u64, data: Vec<u8>) -> bool {
        channel < self.extra_channels
            && self.queue.as_ref().is_some_and(|q| q.send(Message::Extra { channel, log_time, data }).is_ok())
    }

    /// Queues a message of extra channel `channel` (its index in `create`'s list); false
    /// if there is no such channel, or if the queue was full (the message is lost, and
    /// said so in the log).
    pub fn extra(&mut self, channel: usize, log_time: u64, data: Vec<u8>) -> bool {
        if channel >= self.extra_channels {
            return false;
        }
        let sent = self.send(Message::Extra { channel, log_time, data }).is_ok();
        if !sent {
            self.dropped += 1;
            self.notice_due = true;
        }
        sent
    }

    /// Ticks dropped so far.
    pub fn dropped_ticks(&self) -> u64 {
        self.dropped
    }

    /// Drains the queue, writes the summary and closes the file.
    pub fn finish(mut self) -> Result<RecordSummary, RecordError> {
        if let Some(queue) = self.queue.take() {
            if self.notice_due {
                let notice = RecorderNotice { dropped_ticks: self.dropped, resumed_at_tick: u64::MAX };
                // Blocking here is fine: the run is over.
                let _ = queue.send(Message::Notice(notice, self.last_time_ns));
            }
            drop(queue);
        }
        let gone = || RecordError::WriterGone { path: self.path.clone() };
        let ticks = self.writer.take().ok_or_else(gone)?.join().map_err(|_| gone())??;
        Ok(RecordSummary { ticks, dropped_ticks: self.dropped })
    }
}

impl TickSink for Recorder {
    fn record(&mut self, inputs: &Inputs<'_>, outputs: &Outputs) {
        if self.notice_due {
            let notice = RecorderNotice { dropped_ticks: self.dropped, resumed_at_tick: inputs.tick };
            if self.send(Message::Notice(notice, inputs.now_ns)).is_err() {
                self.dropped += 1;
                return;
            }
            self.notice_due = false;
        }
        self.last_time_ns = inputs.now_ns;
        // A box from the pool (a new one only if the writer never handed one back).
        let mut record = self.spare.take().or_else(|| self.recycled.try_recv().ok()).unwrap_or_default();
        let pixels = record.take().and_then(|(input, _)| input.frame).map(|f| f.pixels).unwrap_or_default();
        let searched = self.frames.then_some(outputs.telemetry.searched);
        *record = Some((
            TickInput::of(inputs, searched, pixels),
            TickOutput { tick: inputs.tick, outputs: *outputs },
        ));
        if let Err(message) = self.send(Message::Tick(record)) {
            if let Message::Tick(record) = message {
                self.spare = Some(record);
            }
            self.dropped += 1;
            self.notice_due = true;
        }
    }
}

impl Drop for Recorder {
    fn drop(&mut self) {
        // Close the queue so the writer finishes the file even without `finish`.
        self.queue.take();
        if let Some(handle) = self.writer.take() {
            let _ = handle.join();
        }
    }
}

/// The writer thread: every queued message into the file, then the summary.
fn write_all(
    path: &Path,
    mut writer: Writer<BufWriter<File>>,
    channels: &Channels,
    mut derived: Derived,
    received: Receiver<Message>,
    recycle: &SyncSender<Record>,
) -> Result<u64, RecordError> {
    let mcap =
        |error: mcap::McapError| RecordError::Mcap { path: path.to_path_buf(), error: error.to_string() };
    let encode = |what: &str, e: postcard::Error| RecordError::Mcap {
        path: path.to_path_buf(),
        error: std::format!("{what}: {e}"),
    };
    let mut ticks = 0u64;
    let mut notice_sequence = 0u32;
    for message in received {
        match message {
            Message::Tick(record) => {
                // The tick always fills the box it sends.
                if let Some((input, output)) = record.as_ref() {
                    let (time, sequence) = (input.now_ns, input.tick as u32);
                    let header = |channel_id| MessageHeader {
                        channel_id,
                        sequence,
                        log_time: time,
                        publish_time: time,
                    };
                    let bytes = postcard::to_stdvec(input).map_err(|e| encode("inputs", e))?;
                    writer.write_to_known_channel(&header(channels.inputs), &bytes).map_err(mcap)?;
                    let bytes = postcard::to_stdvec(output).map_err(|e| encode("outputs", e))?;
                    writer.write_to_known_channel(&header(channels.outputs), &bytes).map_err(mcap)?;
                    derived.write(&mut writer, input, &output.outputs).map_err(mcap)?;
                    ticks += 1;
                }
                // Back to the tick for reuse (the pool holds every box, so it has room).
                let _ = recycle.try_send(record);
            }
            Message::Notice(notice, time) => {
                let header = MessageHeader {
                    channel_id: channels.recorder,
                    sequence: notice_sequence,
                    log_time: time,
                    publish_time: time,
                };
                notice_sequence += 1;
                let bytes = postcard::to_stdvec(&notice).map_err(|e| encode("notice", e))?;
                writer.write_to_known_channel(&header, &bytes).map_err(mcap)?;
            }
            Message::Extra { channel, log_time, data } => {
                // `extra` checked the index.
                let Some(&channel_id) = channels.extras.get(channel) else { continue };
                let header = MessageHeader { channel_id, sequence: 0, log_time, publish_time: log_time };
                writer.write_to_known_channel(&header, &data).map_err(mcap)?;
            }
        }
    }
    writer.finish().map_err(mcap)?;
    Ok(ticks)
}
