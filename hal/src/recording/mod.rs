//! Recording and deterministic replay (MCAP): every tick's inputs and outputs, lossless,
//! so a catch recorded on the robot PC replays bit for bit anywhere (docs/design.md §3: the
//! firmware is a pure function of its per-tick inputs).
//!
//! A log is an MCAP file with zstd chunks:
//! - metadata `eyecatch`: the log format version, the build's version and source hash,
//!   and the config as TOML for people; written first, so a cut log still has it;
//! - lossless channels, postcard (every f64 bit and NaN kept): [`CONFIG_TOPIC`] (the
//!   firmware config, once), [`INPUTS_TOPIC`] ([`TickInput`], every tick),
//!   [`OUTPUTS_TOPIC`] ([`TickOutput`], every tick), [`RECORDER_TOPIC`] (queue drops);
//! - derived JSON channels for Foxglove (`derived`), never read back.
//!
//! Extra channels (a simulator's ground truth) are registered by the caller.

mod derived;
mod reader;
mod replay;
mod writer;

use std::string::String;
use std::vec::Vec;

use firmware::catcher::{ArmState, CatcherConfig, Inputs, OracleBall, Outputs};
use firmware::hand::HandState;
use firmware::supervisor::SupervisorConfig;
use firmware::vision::{Frame, FrameError, PixelFormat, Window};
use serde::{Deserialize, Serialize};

pub use reader::{Damage, Log, LogError, LogItem, LogStream, Place, read_log, read_log_bytes};
pub use replay::{
    Divergence, FileVerification, ReplayError, Verification, VerifyError, WhatIf, replay_outputs, verify,
    verify_file, what_if,
};
pub use writer::{ExtraChannel, RecordError, RecordSummary, Recorder, RecorderOptions};

/// The log format this build writes. 2: the hand state has `loads`; 3: the tick's inputs
/// have `oracle` (postcard has no field names, so an older input would not decode); 4: and
/// `estop`; 5: and `transient_errors`, and the config its `[supervisor]` table; 6: and
/// `supervisor.jerk_max`; 7: and `supervisor.keep_out` and `hand_radius_m`; 8: and
/// `supervisor.cartesian_speed_max_m_s`. A reader also reads [`OLDEST_READ_FORMAT`] and
/// later, and refuses any other.
pub const LOG_FORMAT_VERSION: u32 = 8;
/// The oldest log format a reader still reads: format 3, whose inputs lack only their last
/// fields, `estop` and `transient_errors` (never set then), and whose config lacks its last
/// table, `[supervisor]` (every transient error stopped then).
pub const OLDEST_READ_FORMAT: u32 = 3;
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
    /// The pixels, row after row (as bytes: postcard's wire format is the same, and it
    /// decodes them in one copy).
    #[serde(with = "serde_bytes")]
    pub pixels: Vec<u8>,
}

/// Pixels kept around the window the detector read: a Bayer mosaic is demosaiced from
/// each pixel's neighbours.
const CROP_MARGIN_PX: u32 = 2;

impl FrameRecord {
    /// The pixels of `frame` the firmware saw, copied: `searched` (the window its
    /// detector read) and a margin of `CROP_MARGIN_PX`, on even columns and rows so the
    /// crop keeps YUYV pairs; the whole frame without a window (a frame it refused).
    pub fn of(frame: &Frame<'_>, searched: Option<Window>) -> Self {
        Self::reusing(frame, searched, Vec::new())
    }

    /// [`Self::of`], the pixels copied into `pixels`' allocation (a recycled record's): it
    /// allocates only where that is too small.
    pub fn reusing(frame: &Frame<'_>, searched: Option<Window>, mut pixels: Vec<u8>) -> Self {
        let (ox, oy) = frame.offset();
        let extent = Window { x: ox, y: oy, width: frame.width(), height: frame.height() };
        let crop = searched.and_then(|w| w.intersect(&extent)).map_or(extent, |w| {
            let x0 = (w.x.saturating_sub(CROP_MARGIN_PX) & !1).max(ox);
            let y0 = (w.y.saturating_sub(CROP_MARGIN_PX) & !1).max(oy);
            // In u64: a frame may end at u32::MAX, and rounding up must not cut its last row.
            let end = |at: u32, len: u32, limit: u32| {
                let even = (u64::from(at) + u64::from(len) + u64::from(CROP_MARGIN_PX) + 1) & !1;
                u32::try_from(even.min(u64::from(limit))).unwrap_or(limit)
            };
            let x1 = end(w.x, w.width, ox + extent.width);
            let y1 = end(w.y, w.height, oy + extent.height);
            Window { x: x0, y: y0, width: x1 - x0, height: y1 - y0 }
        });
        let format = frame.format();
        let (skip, len) = (format.row_bytes(crop.x - ox), format.row_bytes(crop.width));
        pixels.clear();
        pixels.reserve(len * crop.height as usize);
        for y in crop.y - oy..crop.y - oy + crop.height {
            pixels.extend_from_slice(frame.row(y).get(skip..skip + len).unwrap_or(&[]));
        }
        Self {
            width: crop.width,
            height: crop.height,
            offset: (crop.x, crop.y),
            pixels,
            ..Self::header(frame)
        }
    }

    /// `frame` without its pixels (a log without frames).
    pub fn header(frame: &Frame<'_>) -> Self {
        Self {
            format: frame.format(),
            width: frame.width(),
            height: frame.height(),
            offset: frame.offset(),
            t_mid_exposure_ns: frame.t_mid_exposure_ns(),
            pixels: Vec::new(),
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
    /// The newest finger positions and loads.
    pub hand: Option<HandState>,
    /// The frame it processed.
    pub frame: Option<FrameRecord>,
    /// Frames the camera dropped since the last tick.
    pub frames_dropped: u32,
    /// A device failed.
    pub device_fault: bool,
    /// The tick missed its deadline.
    pub overrun: bool,
    /// The oracle analysis's true ball, in a simulated world with `oracle = true` (`None`
    /// in a robot's log; new in log format 3).
    pub oracle: Option<OracleBall>,
    /// The E-stop input was asserted (new in log format 4). Among the last fields, so that
    /// an older input decodes with zero bytes appended ([`TickInput::decode`]).
    pub estop: bool,
    /// Transient device errors handed to this tick (new in log format 5).
    pub transient_errors: u32,
}

/// A recorded config of log format `format` (postcard). An older config lacks the last
/// fields, those of `[supervisor]` added since (postcard writes a struct as its fields in
/// order); what is appended is what the firmware did before each
/// ([`SupervisorConfig::LEGACY`]), so an old log replays as it ran.
pub fn decode_config(bytes: &[u8], format: u32) -> Result<CatcherConfig, postcard::Error> {
    let legacy = SupervisorConfig::LEGACY;
    let mut padded = bytes.to_vec();
    if format < 5 {
        padded.extend(postcard::to_stdvec(&legacy.transient)?);
    }
    if format < 6 {
        padded.extend(postcard::to_stdvec(&legacy.jerk_max)?);
    }
    if format < 7 {
        padded.extend(postcard::to_stdvec(&(legacy.keep_out, legacy.hand_radius_m))?);
    }
    if format < 8 {
        padded.extend(postcard::to_stdvec(&legacy.cartesian_speed_max_m_s)?);
    }
    postcard::from_bytes(&padded)
}

/// A config read from the text of a log of format `format` (its `config_toml`), with what
/// [`decode_config`] gives the fields that format had not: the text leaves them out, and
/// their defaults today are not what the firmware did then.
pub fn config_of_format(mut config: CatcherConfig, format: u32) -> CatcherConfig {
    let legacy = SupervisorConfig::LEGACY;
    if format < 5 {
        config.supervisor.transient = legacy.transient;
    }
    if format < 6 {
        config.supervisor.jerk_max = legacy.jerk_max;
    }
    if format < 7 {
        (config.supervisor.keep_out, config.supervisor.hand_radius_m) =
            (legacy.keep_out, legacy.hand_radius_m);
    }
    if format < 8 {
        config.supervisor.cartesian_speed_max_m_s = legacy.cartesian_speed_max_m_s;
    }
    config
}

impl TickInput {
    /// `inputs`, owned, with the part of the frame the firmware's detector read
    /// (`searched`, from its outputs; `None`: the frame without its pixels), copied into
    /// `pixels`' allocation (a recycled record's, [`FrameRecord::reusing`]).
    pub fn of(inputs: &Inputs<'_>, searched: Option<Option<Window>>, pixels: Vec<u8>) -> Self {
        Self {
            tick: inputs.tick,
            now_ns: inputs.now_ns,
            arm: inputs.arm,
            hand: inputs.hand,
            frame: inputs.frame.as_ref().map(|f| match searched {
                Some(window) => FrameRecord::reusing(f, window, pixels),
                None => FrameRecord::header(f),
            }),
            frames_dropped: inputs.frames_dropped,
            device_fault: inputs.device_fault,
            overrun: inputs.overrun,
            oracle: inputs.oracle,
            estop: inputs.estop,
            transient_errors: inputs.transient_errors,
        }
    }

    /// A recorded input of log format `format` (postcard). An older input is this one
    /// without its last fields: postcard writes a struct as its fields' bytes in order, and
    /// `false` and `0` are one zero byte each, so the bytes appended are a format-3 input's
    /// `estop` and `transient_errors`, and a format-4 one's `transient_errors`.
    pub fn decode(bytes: &[u8], format: u32) -> Result<Self, postcard::Error> {
        let missing = match format {
            ..=3 => 2,
            4 => 1,
            _ => 0,
        };
        if missing == 0 {
            return postcard::from_bytes(bytes);
        }
        let mut padded = Vec::with_capacity(bytes.len() + missing);
        padded.extend_from_slice(bytes);
        padded.resize(bytes.len() + missing, 0);
        postcard::from_bytes(&padded)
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
            overrun: self.overrun,
            transient_errors: self.transient_errors,
            estop: self.estop,
            oracle: self.oracle,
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

/// Each output field's postcard bytes, in order: together, the outputs' (a test checks
/// that no field is missing from [`first_difference`]'s list).
pub fn output_fields(o: &Outputs) -> [Vec<u8>; 15] {
    fields(o).map(|f| f.bytes)
}

/// One output field: its dotted name, its postcard bytes (where two outputs differ), and
/// its value for people.
pub(crate) struct Field {
    pub(crate) name: &'static str,
    pub(crate) bytes: Vec<u8>,
    pub(crate) shown: String,
}

/// Every output field, in the order postcard encodes them.
pub(crate) fn fields(o: &Outputs) -> [Field; 15] {
    fn bytes<T: Serialize>(v: &T) -> Vec<u8> {
        postcard::to_stdvec(v).unwrap_or_default()
    }
    fn field<T: Serialize + core::fmt::Debug>(name: &'static str, v: &T) -> Field {
        Field { name, bytes: bytes(v), shown: std::format!("{v:?}") }
    }
    let t = &o.telemetry;
    [
        field("arm", &o.arm),
        field("hand", &o.hand),
        field("roi", &o.roi),
        field("phase", &o.phase),
        field("fault", &o.fault),
        field("work", &o.work),
        field("telemetry.searched", &t.searched),
        field("telemetry.detection", &t.detection),
        field("telemetry.observation", &t.observation),
        // Shown by its parameters: the covariance would bury them.
        Field {
            name: "telemetry.estimate",
            bytes: bytes(&t.estimate),
            shown: std::format!("{:?}", t.estimate.map(|e| e.params)),
        },
        field("telemetry.interception", &t.interception),
        field("telemetry.committed", &t.committed),
        Field {
            name: "telemetry.twist",
            bytes: bytes(&t.twist),
            shown: std::format!("{:?}", t.twist.as_slice()),
        },
        Field {
            name: "telemetry.planned_position",
            bytes: bytes(&t.planned_position),
            shown: std::format!("{:?}", t.planned_position.as_slice()),
        },
        field("telemetry.observations", &t.observations),
    ]
}

/// The first field in which `a` and `b` differ in any bit, by name.
pub fn first_difference(a: &Outputs, b: &Outputs) -> Option<&'static str> {
    first_differing_fields(a, b).map(|(x, _)| x.name)
}

/// The first field of `a` and of `b` that differ in any bit.
pub(crate) fn first_differing_fields(a: &Outputs, b: &Outputs) -> Option<(Field, Field)> {
    // Whole first: the fields only to name a difference.
    let mut buffers = ([0u8; 2048], [0u8; 2048]);
    if let (Ok(x), Ok(y)) = (postcard::to_slice(a, &mut buffers.0), postcard::to_slice(b, &mut buffers.1))
        && x == y
    {
        return None;
    }
    fields(a).into_iter().zip(fields(b)).find(|(x, y)| x.bytes != y.bytes)
}
