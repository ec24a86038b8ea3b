//! The robot file of `eyecatch-rt --config robot.toml`: which camera, arm and hand the
//! real-time host opens, and how its process runs. Every table is checked as it is read:
//! unknown keys are errors (a typo never silently falls back to a default), and a device
//! kind this binary was built without is named with the cargo feature that adds it. A
//! top-level `format` is the file's version ([`FORMAT`]).

use std::fmt;
use std::path::{Path, PathBuf};

use firmware::hand::SERVOS;
use firmware::vision::{BayerPattern, PixelFormat};
use serde::{Deserialize, Serialize};

use host_sim::files::FileError;
use host_sim::files::format::{FileFormat, FormatError, read_format};

/// The robot file's format; messages say "robot cell file", apart from `eyecatch fk`'s
/// robot files (arms as chains).
pub const FORMAT: FileFormat = FileFormat { kind: "robot cell", current: 1 };

/// A whole robot file: the cell of camera, arm and hand the host opens.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CellConfig {
    /// The firmware's config file (as `eyecatch --config` reads it), relative to the
    /// robot file; the firmware's defaults without one.
    #[serde(default)]
    pub firmware: Option<PathBuf>,
    /// The process: SCHED_FIFO priority and CPU.
    #[serde(default)]
    pub rt: RtConfig,
    /// The hand camera.
    pub camera: CameraConfig,
    /// The arm.
    pub arm: ArmConfig,
    /// The hand.
    pub hand: HandConfig,
    /// The E-stop input; none without the table.
    #[serde(default)]
    pub estop: EStopConfig,
}

/// The E-stop input: asserted, it starts the firmware's safe stop on the tick that reads
/// it. It only asks the software; the cell's hardwired stop is what stops the arm safely
/// (docs/safety.md).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum EStopConfig {
    /// SIGUSR1 asserts it.
    Signal {},
    /// Asserted while this file exists (relative to the robot file); checked every tick.
    File {
        /// The file.
        path: PathBuf,
    },
    /// None.
    Absent {},
}

impl Default for EStopConfig {
    fn default() -> Self {
        Self::Absent {}
    }
}

/// How the tick's thread runs (unless `--no-rt`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RtConfig {
    /// SCHED_FIFO priority, 1 to 99.
    pub priority: i32,
    /// The CPU the tick runs on (isolate it: `isolcpus=`), or any.
    pub cpu: Option<usize>,
}

impl Default for RtConfig {
    fn default() -> Self {
        Self { priority: 80, cpu: None }
    }
}

/// The camera.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum CameraConfig {
    /// A GigE Vision / USB3 Vision camera through Aravis (feature `genicam`).
    Genicam(GenicamCamera),
    /// A UVC camera through V4L2 (feature `v4l2`).
    V4l2(V4l2Camera),
    /// None: the arm and hand brought up and held without vision (a dry run).
    Absent {},
}

/// A GenICam camera (`hal::genicam::CameraConfig`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GenicamCamera {
    /// A GigE Vision camera's IP address; or give `name`.
    #[serde(default)]
    pub address: Option<String>,
    /// An Aravis device id (`arv-tool-0.8` lists them).
    #[serde(default)]
    pub name: Option<String>,
    /// `"rgb8"`, `"bgr8"` or `{ bayer8 = "rggb" }` (the sensor's mosaic at (0, 0)).
    #[serde(default = "bayer_rggb")]
    pub pixel_format: PixelFormat,
    /// Exposure, µs.
    #[serde(default = "exposure_us")]
    pub exposure_us: f64,
    /// Frame rate, Hz.
    #[serde(default = "frame_rate_hz")]
    pub frame_rate_hz: f64,
    /// The RoI's fixed size, px.
    #[serde(default = "roi", deserialize_with = "firmware::config::exact::array")]
    pub roi: [u32; 2],
    /// Stream buffers.
    #[serde(default = "buffers")]
    pub buffers: usize,
    /// Frame periods without a frame before the camera counts as lost.
    #[serde(default = "watchdog_periods")]
    pub watchdog_periods: u32,
    /// How long the first frame may take, ms.
    #[serde(default = "first_frame_timeout_ms")]
    pub first_frame_timeout_ms: u32,
    /// Whether the camera stamps the start or the end of an exposure.
    #[serde(default)]
    pub stamp_at: StampAt,
}

/// What a GenICam camera's timestamp marks.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StampAt {
    /// The start of the exposure (most GigE Vision cameras).
    #[default]
    ExposureStart,
    /// The end of the exposure.
    ExposureEnd,
}

/// A V4L2 camera (`hal::v4l2::V4l2Config`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct V4l2Camera {
    /// The video node.
    pub device: PathBuf,
    /// Sensor frame size, px: the firmware's `camera.width_px` / `height_px`.
    pub width: u32,
    /// See `width`.
    pub height: u32,
    /// The FourCC, e.g. `"YUYV"`.
    #[serde(default = "yuyv")]
    pub fourcc: String,
    /// Frames per second.
    pub fps: u32,
    /// The RoI's size, px.
    #[serde(default = "roi", deserialize_with = "firmware::config::exact::array")]
    pub roi: [u32; 2],
    /// Driver buffers.
    #[serde(default = "v4l2_buffers")]
    pub buffers: u32,
    /// Frame periods without a frame before the camera counts as lost.
    #[serde(default = "watchdog_periods")]
    pub watchdog_periods: u32,
    /// Manual exposure, µs.
    #[serde(default = "exposure_us_int")]
    pub exposure_us: u32,
}

/// The arm.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum ArmConfig {
    /// CiA 402 drives over SocketCAN.
    Canopen(CanopenArm),
    /// Simulated CiA 402 drives (`hal::canopen::sim`) on an in-process bus, paced by the
    /// real clock: the whole CANopen stack without an arm (a dry run).
    Simulated(SimulatedArm),
}

/// The arm's drives over CAN (`hal::canopen::ArmConfig`); omitted keys take its defaults.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CanopenArm {
    /// The CAN interfaces, bus 0 first (`ip link set can0 up type can bitrate 1000000`).
    pub interfaces: Vec<String>,
    /// Position counts per joint unit (per m for the track, per rad for the others).
    #[serde(deserialize_with = "firmware::config::exact::array")]
    pub counts_per_unit: [f64; 7],
    /// The count at joint value zero.
    #[serde(default, deserialize_with = "firmware::config::exact::array")]
    pub zero_counts: [i32; 7],
    /// Node ids of joints 0 to 6 (default 1 to 7).
    #[serde(default, deserialize_with = "firmware::config::exact::option_array")]
    pub nodes: Option<[u8; 7]>,
    /// Bus index of each joint (default joints 0–3 on bus 0, 4–6 on bus 1).
    #[serde(default, deserialize_with = "firmware::config::exact::option_array")]
    pub buses: Option<[usize; 7]>,
    /// The bring-up's limit, ticks: every drive enabled by then or an error naming it.
    #[serde(default = "enable_ticks")]
    pub enable_ticks: u32,
}

/// The simulated drives. Their deadlines are a real drive's by default; a dry run on a
/// machine that cannot promise the tick's timing (`--no-rt`, a loaded laptop) may state
/// longer ones, so that a late tick is the firmware's overrun alone and the drives hold on.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimulatedArm {
    /// Counts per joint unit of the simulated encoders.
    #[serde(default = "sim_counts", deserialize_with = "firmware::config::exact::array")]
    pub counts_per_unit: [f64; 7],
    /// How long a drive waits for an RPDO before it quick-stops (0x1400 sub 5), ms.
    #[serde(default = "rpdo_deadline_ms")]
    pub rpdo_deadline_ms: u16,
    /// How long a drive waits for the controller's heartbeat before it quick-stops
    /// (0x1016), ms.
    #[serde(default = "consumer_timeout_ms")]
    pub consumer_timeout_ms: u16,
}

impl SimulatedArm {
    /// The drives' bus configuration.
    pub fn drives(&self) -> hal::canopen::ArmConfig {
        hal::canopen::ArmConfig {
            rpdo_deadline_ms: self.rpdo_deadline_ms,
            consumer_timeout_ms: self.consumer_timeout_ms,
            ..hal::canopen::ArmConfig::new(self.counts_per_unit)
        }
    }
}

/// The hand.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum HandConfig {
    /// 16 AX-12 servos, Dynamixel Protocol 1.0 at 1 Mbit/s on a serial port.
    Dynamixel(DynamixelHand),
    /// None: the arm without a hand.
    Absent {},
}

/// The Dynamixel hand.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DynamixelHand {
    /// The serial port, e.g. `/dev/ttyUSB0`.
    pub port: String,
    /// Servo ids of finger joints 0 to 15 (default 1 to 16).
    #[serde(default, deserialize_with = "firmware::config::exact::option_array")]
    pub ids: Option<[u8; SERVOS]>,
    /// How long a servo may take to answer, ms (the USB adapter's latency timer included).
    #[serde(default = "reply_timeout_ms")]
    pub reply_timeout_ms: u64,
    /// Further attempts after a timeout or a bad checksum.
    #[serde(default = "retries")]
    pub retries: u8,
    /// The oldest the newest finger state may be, ms, before the hand counts as failed:
    /// a 16-read cycle takes ≈10 ms plus 16 times the USB adapter's latency timer (set it
    /// to 1 ms: `/sys/bus/usb-serial/devices/ttyUSB0/latency_timer`).
    #[serde(default = "max_state_age_ms")]
    pub max_state_age_ms: u64,
    /// Each servo's Torque Limit (0x22), 1 to 1023 (≈0.1 % of the stall torque each):
    /// lower is gentler on the ball and the gears, at the cost of grip and closing speed.
    #[serde(default = "torque_limit")]
    pub torque_limit: u16,
}

fn bayer_rggb() -> PixelFormat {
    PixelFormat::Bayer8(BayerPattern::Rggb)
}
fn exposure_us() -> f64 {
    1000.0
}
fn exposure_us_int() -> u32 {
    1000
}
fn frame_rate_hz() -> f64 {
    200.0
}
fn roi() -> [u32; 2] {
    [150, 150]
}
fn buffers() -> usize {
    8
}
fn v4l2_buffers() -> u32 {
    4
}
fn watchdog_periods() -> u32 {
    5
}
fn first_frame_timeout_ms() -> u32 {
    1000
}
fn yuyv() -> String {
    "YUYV".into()
}
fn enable_ticks() -> u32 {
    1000
}
fn sim_counts() -> [f64; 7] {
    [1e6, 1e5, 1e5, 1e5, 1e5, 1e5, 1e5]
}
fn rpdo_deadline_ms() -> u16 {
    hal::canopen::ArmConfig::new(sim_counts()).rpdo_deadline_ms
}
fn consumer_timeout_ms() -> u16 {
    hal::canopen::ArmConfig::new(sim_counts()).consumer_timeout_ms
}
fn reply_timeout_ms() -> u64 {
    20
}
fn retries() -> u8 {
    2
}
fn max_state_age_ms() -> u64 {
    300
}
fn torque_limit() -> u16 {
    1023
}

/// What is wrong with a robot file.
#[derive(Debug)]
pub enum CellFileErrorKind {
    /// It could not be read.
    Read(std::io::Error),
    /// A `format` this build does not read.
    Format(FormatError),
    /// Not TOML, or not these tables and keys (the message has line and column).
    Parse(toml::de::Error),
    /// A value out of range: the key and the rule.
    Invalid {
        /// The key, e.g. `camera.address`.
        key: &'static str,
        /// What it must be.
        rule: &'static str,
    },
}

impl fmt::Display for CellFileErrorKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Read(e) => write!(f, "cannot read: {e}"),
            Self::Format(e) => write!(f, "{e}"),
            Self::Parse(e) => write!(f, "{}", e.to_string().trim_end()),
            Self::Invalid { key, rule } => write!(f, "{key}: {rule}"),
        }
    }
}

/// A bad robot file: `FILE: problem`.
pub type CellFileError = FileError<CellFileErrorKind>;

impl CellConfig {
    /// Parses and checks robot-file text.
    pub fn parse(text: &str) -> Result<Self, CellFileErrorKind> {
        let text = read_format(text, FORMAT).map_err(CellFileErrorKind::Format)?;
        let config: Self = toml::from_str(&text).map_err(CellFileErrorKind::Parse)?;
        config.validate()?;
        Ok(config)
    }

    /// Reads the robot file at `path`; its `firmware` path becomes relative to the
    /// working directory.
    pub fn load(path: &Path) -> Result<Self, CellFileError> {
        let error = |kind| CellFileError { path: path.to_path_buf(), kind };
        let text = std::fs::read_to_string(path).map_err(|e| error(CellFileErrorKind::Read(e)))?;
        let mut config = Self::parse(&text).map_err(error)?;
        let dir = path.parent().unwrap_or(Path::new(""));
        config.firmware = config.firmware.map(|f| dir.join(f));
        if let EStopConfig::File { path } = &mut config.estop {
            *path = dir.join(&*path);
        }
        Ok(config)
    }

    fn validate(&self) -> Result<(), CellFileErrorKind> {
        let invalid = |key, rule| Err(CellFileErrorKind::Invalid { key, rule });
        if !(1..=99).contains(&self.rt.priority) {
            return invalid("rt.priority", "1 to 99");
        }
        if let CameraConfig::Genicam(c) = &self.camera
            && c.address.is_some() == c.name.is_some()
        {
            return invalid("camera.address", "give the camera's address or its name, not both");
        }
        if let CameraConfig::V4l2(c) = &self.camera
            && (c.fourcc.len() != 4 || !c.fourcc.is_ascii())
        {
            return invalid("camera.fourcc", "four ASCII characters, e.g. \"YUYV\"");
        }
        if let ArmConfig::Canopen(a) = &self.arm {
            let buses = a.buses.unwrap_or(DEFAULT_BUSES);
            if buses.iter().any(|&b| b >= a.interfaces.len()) {
                return invalid("arm.interfaces", "one interface for every bus index in arm.buses");
            }
            if a.enable_ticks == 0 {
                return invalid("arm.enable_ticks", "at least 1");
            }
        }
        // The deadlines' rules are the drives' own (`arm.rpdo_deadline_ms: …`).
        if let ArmConfig::Simulated(a) = &self.arm
            && let Err(rule) = a.drives().validate()
        {
            return invalid("arm", rule);
        }
        if let HandConfig::Dynamixel(h) = &self.hand {
            if !(1..=1000).contains(&h.reply_timeout_ms) {
                return invalid("hand.reply_timeout_ms", "1 to 1000");
            }
            if !(10..=10_000).contains(&h.max_state_age_ms) {
                return invalid("hand.max_state_age_ms", "10 to 10000");
            }
        }
        Ok(())
    }
}

/// Joints 0–3 on bus 0, 4–6 on bus 1 (`hal::canopen::ArmConfig::new`).
pub const DEFAULT_BUSES: [usize; 7] = [0, 0, 0, 0, 1, 1, 1];

#[cfg(test)]
mod tests {
    use super::*;

    const DRY_RUN: &str =
        "[camera]\nkind = \"absent\"\n[arm]\nkind = \"simulated\"\n[hand]\nkind = \"absent\"\n";

    #[test]
    fn a_dry_run_file_takes_the_defaults() {
        let c = CellConfig::parse(DRY_RUN).unwrap();
        assert_eq!((c.rt, c.firmware), (RtConfig::default(), None));
        // The simulated drives keep a real drive's deadlines: 6 ms without an RPDO, 25 ms
        // without the controller's heartbeat.
        let drives =
            SimulatedArm { counts_per_unit: sim_counts(), rpdo_deadline_ms: 6, consumer_timeout_ms: 25 };
        assert_eq!(c.arm, ArmConfig::Simulated(drives));
    }

    #[test]
    fn a_full_robot_file_reads_every_device() {
        let text = r#"
            firmware = "catcher.toml"
            [rt]
            priority = 90
            cpu = 3
            [camera]
            kind = "genicam"
            address = "192.168.1.20"
            pixel_format = { bayer8 = "bggr" }
            roi = [160, 160]
            [arm]
            kind = "canopen"
            interfaces = ["can0", "can1"]
            counts_per_unit = [1e6, 1e5, 1e5, 1e5, 1e5, 1e5, 1e5]
            [hand]
            kind = "dynamixel"
            port = "/dev/ttyUSB0"
        "#;
        let c = CellConfig::parse(text).unwrap();
        let CameraConfig::Genicam(cam) = &c.camera else { panic!("{:?}", c.camera) };
        assert_eq!((cam.pixel_format, cam.roi), (PixelFormat::Bayer8(BayerPattern::Bggr), [160, 160]));
        assert_eq!(c.rt, RtConfig { priority: 90, cpu: Some(3) });
        let HandConfig::Dynamixel(h) = &c.hand else { panic!("{:?}", c.hand) };
        assert_eq!((h.port.as_str(), h.reply_timeout_ms, h.retries), ("/dev/ttyUSB0", 20, 2));
    }

    #[test]
    fn typos_and_bad_values_are_named() {
        let message = |text: &str| CellConfig::parse(text).unwrap_err().to_string();
        assert!(message(&DRY_RUN.replace("[hand]", "[hand]\nprot = 1")).contains("unknown field `prot`"));
        assert!(message(&DRY_RUN.replace("absent\"\n[arm]", "webcam\"\n[arm]")).contains("unknown variant"));
        let two_names = DRY_RUN
            .replace("kind = \"absent\"\n[arm]", "kind = \"genicam\"\naddress = \"a\"\nname = \"b\"\n[arm]");
        assert!(message(&two_names).starts_with("camera.address:"));
        let one_bus = DRY_RUN.replace(
            "kind = \"simulated\"",
            "kind = \"canopen\"\ninterfaces = [\"can0\"]\ncounts_per_unit = [1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0]",
        );
        assert!(message(&one_bus).starts_with("arm.interfaces:"));
        assert!(message(&format!("{DRY_RUN}[rt]\npriority = 0\n")).starts_with("rt.priority:"));
        let one_cycle = DRY_RUN.replace("\"simulated\"", "\"simulated\"\nrpdo_deadline_ms = 2");
        assert_eq!(message(&one_cycle), "arm: rpdo_deadline_ms: more than one 2 ms cycle");
        let under_heartbeat = DRY_RUN.replace("\"simulated\"", "\"simulated\"\nconsumer_timeout_ms = 10");
        assert!(message(&under_heartbeat).starts_with("arm: consumer_timeout_ms:"));
    }

    #[test]
    fn format_1_or_none_is_read_and_any_other_is_named_with_the_file() {
        let read = |text: &str| CellConfig::parse(text).map_err(|e| e.to_string());
        let with = |value: &str| read(&format!("format = {value}\n{DRY_RUN}"));
        assert_eq!(with("1").unwrap(), read(DRY_RUN).unwrap());
        let newer = "robot cell file format 2 is newer than this eyecatch reads (newest: 1)";
        assert_eq!(with("2"), Err(newer.to_string()));
        for value in ["0", "-1", "\"1\"", "1.5"] {
            let problem =
                format!("key `format`: `{value}` is not a robot cell file format (a whole number, 1 to 1)");
            assert_eq!(with(value), Err(problem));
        }
        // A later line's error is at its place in the file (the last line); inside a table,
        // `format` is an unknown key.
        let e = read(&format!("format = 1\n{DRY_RUN}[rt]\nbogus = 1\n")).unwrap_err();
        assert!(e.contains("line 9, column 1") && e.contains("unknown field `bogus`"), "{e}");
        let e = read(&format!("format = 1\n{DRY_RUN}[oops\n")).unwrap_err();
        assert!(e.contains("line 8, column 6"), "{e}");
        let e = read(&DRY_RUN.replace("[arm]", "[rt]\nformat = 1\n[arm]")).unwrap_err();
        assert!(e.contains("line 4") && e.contains("unknown field `format`"), "{e}");
        let path = std::env::temp_dir().join(format!("eyecatch-cell-format-{}.toml", std::process::id()));
        std::fs::write(&path, format!("format = 2\n{DRY_RUN}")).unwrap();
        let e = CellConfig::load(&path).unwrap_err();
        std::fs::remove_file(&path).unwrap();
        assert!(matches!(e.kind, CellFileErrorKind::Format(_)), "{e}");
        assert!(
            e.to_string().starts_with(&format!("{}: robot cell file format 2 is newer", path.display())),
            "{e}"
        );
    }

    #[test]
    fn fixed_length_arrays_refuse_extra_elements() {
        // serde's own arrays took the first 7 and dropped the rest (issue 16, defect 3).
        let arm = |values: &str| {
            let text = DRY_RUN.replace(
                "kind = \"simulated\"",
                &format!(
                    "kind = \"canopen\"\ninterfaces = [\"can0\", \"can1\"]\ncounts_per_unit = [{values}]"
                ),
            );
            CellConfig::parse(&text).map(|_| ()).map_err(|e| e.to_string())
        };
        assert_eq!(arm("1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0"), Ok(()));
        let e = arm("1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 99.0, \"junk\"").unwrap_err();
        assert!(e.contains("invalid length 9, expected an array of length 7"), "{e}");
        let genicam = DRY_RUN.replace(
            "kind = \"absent\"\n[arm]",
            "kind = \"genicam\"\naddress = \"a\"\nroi = [160, 160, 160]\n[arm]",
        );
        let e = CellConfig::parse(&genicam).unwrap_err().to_string();
        assert!(e.contains("invalid length 3, expected an array of length 2"), "{e}");
    }
}
