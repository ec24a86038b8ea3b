//! Recording and deterministic replay (MCAP): every tick's inputs and outputs, lossless,
//! so a catch recorded on the robot PC replays bit for bit anywhere (DESIGN.md §3: the
//! firmware is a pure function of its per-tick inputs).
//!
//! A log is an MCAP file with zstd chunks:
//! - metadata `eyecatch`: the log format version, the build's version and source hash,
//!   and the config as TOML for people; written first, so a cut log still has it;
//! - lossless channels, postcard (every f64 bit and NaN kept): [`CONFIG_TOPIC`] (the
//!   firmware config, once), [`INPUTS_TOPIC`] ([`TickInput`], every tick),
//!   [`OUTPUTS_TOPIC`] ([`TickOutput`], every tick), [`RECORDER_TOPIC`] (queue drops);
//! - derived JSON channels for Foxglove ([`derived`]), never read back.
//!
//! Extra channels (a simulator's ground truth) are registered by the caller.

mod derived;
mod reader;
mod replay;
mod writer;

use std::string::String;
use std::vec::Vec;

use firmware::catcher::{ArmState, Inputs, Outputs};
use firmware::hand::HandState;
use firmware::vision::{Frame, FrameError, PixelFormat};
use serde::{Deserialize, Serialize};

pub use reader::{Log, LogError, read_log};
pub use replay::{Divergence, ReplayError, Verification, WhatIf, replay_outputs, verify, what_if};
pub use writer::{ExtraChannel, RecordError, RecordSummary, Recorder, RecorderOptions};

/// The log format; a reader refuses any other.
pub const LOG_FORMAT_VERSION: u32 = 1;
/// The firmware config, postcard, once at the start.
pub const CONFIG_TOPIC: &str = "/eyecatch/config";
/// Every tick's [`TickInput`], postcard.
pub const INPUTS_TOPIC: &str = "/eyecatch/tick/inputs";
/// Every tick's [`TickOutput`], postcard.
pub const OUTPUTS_TOPIC: &str = "/eyecatch/tick/outputs";
/// The recorder's own notices ([`RecorderNotice`], postcard): ticks its queue dropped.
pub const RECORDER_TOPIC: &str = "/eyecatch/recorder";
/// Message encoding of the lossless channels.
pub const POSTCARD: &str = "postcard";
/// Schema encoding of the lossless channels: the Rust type, by name, at this format.
pub const RUST_SCHEMA: &str = "eyecatch-rust";

/// Schema names of the lossless channels.
pub const CONFIG_SCHEMA: &str = "eyecatch.CatcherConfig";
/// See [`CONFIG_SCHEMA`].
pub const INPUTS_SCHEMA: &str = "eyecatch.TickInput";
/// See [`CONFIG_SCHEMA`].
pub const OUTPUTS_SCHEMA: &str = "eyecatch.TickOutput";
/// See [`CONFIG_SCHEMA`].
pub const RECORDER_SCHEMA: &str = "eyecatch.RecorderNotice";

/// One frame as the firmware saw it: its rows packed (stride = row bytes).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct FrameRecord {
    /// Byte format.
    pub format: PixelFormat,
    /// Width, px.
    pub width: u32,
    /// Height, px.
    pub height: u32,
    /// Sensor offset of its top-left pixel (x, y).
    pub offset: (u32, u32),
    /// Middle of the exposure, ns.
    pub t_mid_exposure_ns: u64,
    /// The pixels, row after row.
    pub pixels: Vec<u8>,
}

impl FrameRecord {
    /// The pixels of `frame`, copied.
    pub fn of(frame: &Frame<'_>) -> Self {
        let mut pixels =
            Vec::with_capacity(frame.format().row_bytes(frame.width()) * frame.height() as usize);
        for y in 0..frame.height() {
            pixels.extend_from_slice(frame.row(y));
        }
        Self {
            format: frame.format(),
            width: frame.width(),
            height: frame.height(),
            offset: frame.offset(),
            t_mid_exposure_ns: frame.t_mid_exposure_ns(),
            pixels,
        }
    }

    /// The frame again, on a `sensor` (width, height) image; an error if the record does
    /// not make one (a corrupted log).
    pub fn frame(&self, sensor: (u32, u32)) -> Result<Frame<'_>, FrameError> {
        let stride = self.format.row_bytes(self.width);
        Frame::new(
            &self.pixels,
            self.width,
            self.height,
            stride,
            self.format,
            self.offset,
            sensor,
            self.t_mid_exposure_ns,
        )
    }
}

/// Everything one tick read ([`Inputs`], owned).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TickInput {
    /// The tick's index.
    pub tick: u64,
    /// The clock at its start, ns.
    pub now_ns: u64,
    /// The newest arm state.
    pub arm: Option<ArmState>,
    /// The newest finger positions.
    pub hand: Option<HandState>,
    /// The frame it processed.
    pub frame: Option<FrameRecord>,
    /// Frames the camera dropped since the last tick.
    pub frames_dropped: u32,
    /// A device failed.
    pub device_fault: bool,
}

impl TickInput {
    /// `inputs`, owned.
    pub fn of(inputs: &Inputs<'_>) -> Self {
        Self {
            tick: inputs.tick,
            now_ns: inputs.now_ns,
            arm: inputs.arm,
            hand: inputs.hand,
            frame: inputs.frame.as_ref().map(FrameRecord::of),
            frames_dropped: inputs.frames_dropped,
            device_fault: inputs.device_fault,
        }
    }

    /// The firmware's inputs again (frames on a `sensor` image).
    pub fn inputs(&self, sensor: (u32, u32)) -> Result<Inputs<'_>, FrameError> {
        Ok(Inputs {
            tick: self.tick,
            now_ns: self.now_ns,
            arm: self.arm,
            hand: self.hand,
            frame: self.frame.as_ref().map(|f| f.frame(sensor)).transpose()?,
            frames_dropped: self.frames_dropped,
            device_fault: self.device_fault,
        })
    }
}

/// Everything one tick wrote, with the tick it belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TickOutput {
    /// The tick's index.
    pub tick: u64,
    /// The firmware's outputs.
    pub outputs: Outputs,
}

/// What the recorder says about itself in the log.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct RecorderNotice {
    /// Ticks its queue dropped so far (their inputs and outputs are not in the log).
    pub dropped_ticks: u64,
    /// The first tick recorded after the drops.
    pub resumed_at_tick: u64,
}

/// The build that wrote a log.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct BuildInfo {
    /// The crate version.
    pub version: String,
    /// A hash of the firmware's sources (see the `build.rs`).
    pub source_hash: String,
}

impl BuildInfo {
    /// This build.
    pub fn this() -> Self {
        Self { version: String::from(env!("CARGO_PKG_VERSION")), source_hash: String::from(SOURCE_HASH) }
    }
}

/// FNV-1a over the firmware's and hal's sources, from the build script.
pub const SOURCE_HASH: &str = env!("EYECATCH_SOURCE_HASH");

/// The output fields, by name, each as its postcard bytes: where two outputs differ.
fn fields(o: &Outputs) -> [(&'static str, Vec<u8>); 13] {
    fn bytes<T: Serialize>(v: &T) -> Vec<u8> {
        postcard::to_stdvec(v).unwrap_or_default()
    }
    let t = &o.telemetry;
    [
        ("arm", bytes(&o.arm)),
        ("hand", bytes(&o.hand)),
        ("roi", bytes(&o.roi)),
        ("phase", bytes(&o.phase)),
        ("fault", bytes(&o.fault)),
        ("work", bytes(&o.work)),
        ("telemetry.detection", bytes(&t.detection)),
        ("telemetry.estimate", bytes(&t.estimate)),
        ("telemetry.interception", bytes(&t.interception)),
        ("telemetry.committed", bytes(&t.committed)),
        ("telemetry.twist", bytes(&t.twist)),
        ("telemetry.planned_position", bytes(&t.planned_position)),
        ("telemetry.observations", bytes(&t.observations)),
    ]
}

/// The first field in which `a` and `b` differ in any bit, by name.
pub fn first_difference(a: &Outputs, b: &Outputs) -> Option<&'static str> {
    fields(a).into_iter().zip(fields(b)).find(|((_, x), (_, y))| x != y).map(|((name, _), _)| name)
}
