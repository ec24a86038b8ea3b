//! The devices a robot file names, opened: each kind behind one hal trait, so the runner
//! is one type whatever the robot. Kinds this binary was built without are refused at
//! open, naming the cargo feature that adds them.

use std::convert::Infallible;
use std::fmt;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use firmware::catcher::{ArmCommand, ArmState};
use firmware::hand::{HandCommand, HandState, SERVOS};
use firmware::vision::{Frame, Window};
use hal::canopen::sim::{SimBus, SimDrive};
use hal::canopen::socketcan::{SocketCanError, SocketCanTransport};
use hal::canopen::{CanFrame, CanopenArm, CanopenError, DriveConfig, FrameTransport};
use hal::dynamixel::{BusOptions, DynamixelError, GripConfig};
use hal::rt::{MonotonicClock, RtError, monotonic_ns};
use hal::{Arm, Camera, EStop, Error, ErrorKind, ErrorType, Hand};

use super::config::{ArmConfig, CameraConfig, DEFAULT_BUSES, EStopConfig, HandConfig};

/// A device could not be opened: which, and why.
#[derive(Debug)]
pub enum OpenError {
    /// The robot file asks for a kind this binary was built without.
    NotBuilt {
        /// `camera`, `arm` or `hand`.
        device: &'static str,
        /// The kind.
        kind: &'static str,
        /// The `host-sim` cargo feature that adds it.
        feature: &'static str,
    },
    /// The camera.
    Camera(CameraError),
    /// The CAN arm.
    Arm(CanopenError<SocketCanError>),
    /// The simulated arm.
    SimulatedArm(CanopenError<Infallible>),
    /// The CAN interface could not be opened.
    Can(SocketCanError),
    /// The hand.
    Hand(DynamixelError),
    /// The E-stop's signal handler.
    EStop(RtError),
    /// The camera does not match the firmware's config.
    Mismatch {
        /// What differs.
        what: &'static str,
        /// The device's value.
        device: (u32, u32),
        /// The firmware config's.
        firmware: (u32, u32),
    },
}

impl fmt::Display for OpenError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NotBuilt { device, kind, feature } => write!(
                f,
                "{device}: kind \"{kind}\" needs eyecatch-rt built with `cargo build --release --features \
                 {feature}` (see the README for its system packages)"
            ),
            Self::Camera(e) => write!(f, "{e}"),
            Self::Arm(e) => write!(f, "arm: {e}"),
            Self::SimulatedArm(e) => write!(f, "simulated arm: {e}"),
            Self::Can(e) => write!(f, "arm: {e}"),
            Self::Hand(e) => write!(f, "{e}"),
            Self::EStop(e) => write!(f, "estop: {e}"),
            Self::Mismatch { what, device, firmware } => write!(
                f,
                "camera: its {what} is {}×{} but the firmware's config says {}×{} (camera.width_px, \
                 camera.height_px)",
                device.0, device.1, firmware.0, firmware.1
            ),
        }
    }
}

impl std::error::Error for OpenError {}

/// The hand camera of a robot file.
pub enum RobotCamera {
    /// GenICam through Aravis.
    #[cfg(feature = "genicam")]
    Genicam(Box<hal::genicam::GenicamCamera>),
    /// UVC through V4L2.
    #[cfg(feature = "v4l2")]
    V4l2(Box<hal::v4l2::V4l2Camera>),
    /// None.
    Absent,
}

/// A camera's error; its message names the device.
#[derive(Debug)]
pub enum CameraError {
    /// GenICam.
    #[cfg(feature = "genicam")]
    Genicam(hal::genicam::GenicamError),
    /// V4L2.
    #[cfg(feature = "v4l2")]
    V4l2(hal::v4l2::V4l2Error),
}

impl fmt::Display for CameraError {
    fn fmt(&self, #[allow(unused)] f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            #[cfg(feature = "genicam")]
            Self::Genicam(ref e) => write!(f, "{e}"),
            #[cfg(feature = "v4l2")]
            Self::V4l2(ref e) => write!(f, "{e}"),
        }
    }
}

impl Error for CameraError {
    fn kind(&self) -> ErrorKind {
        match *self {
            #[cfg(feature = "genicam")]
            Self::Genicam(ref e) => e.kind(),
            #[cfg(feature = "v4l2")]
            Self::V4l2(ref e) => e.kind(),
        }
    }
}

impl RobotCamera {
    /// Opens the camera and checks its sensor against the firmware's (`sensor`).
    pub fn open(config: &CameraConfig, sensor: (u32, u32)) -> Result<Self, OpenError> {
        let camera = match config {
            CameraConfig::Absent {} => Self::Absent,
            #[cfg(feature = "genicam")]
            CameraConfig::Genicam(c) => hal::genicam::GenicamCamera::open(&genicam_config(c), monotonic_ns)
                .map(|c| Self::Genicam(Box::new(c)))
                .map_err(|e| OpenError::Camera(CameraError::Genicam(e)))?,
            #[cfg(feature = "v4l2")]
            CameraConfig::V4l2(c) => hal::v4l2::V4l2Camera::open(&v4l2_config(c))
                .map(|c| Self::V4l2(Box::new(c)))
                .map_err(|e| OpenError::Camera(CameraError::V4l2(e)))?,
            #[cfg(not(feature = "genicam"))]
            CameraConfig::Genicam(_) => {
                return Err(OpenError::NotBuilt { device: "camera", kind: "genicam", feature: "genicam" });
            }
            #[cfg(not(feature = "v4l2"))]
            CameraConfig::V4l2(_) => {
                return Err(OpenError::NotBuilt { device: "camera", kind: "v4l2", feature: "v4l2" });
            }
        };
        match camera.sensor() {
            Some(device) if device != sensor => {
                Err(OpenError::Mismatch { what: "sensor", device, firmware: sensor })
            }
            _ => Ok(camera),
        }
    }

    /// The sensor's size, px (none without a camera).
    fn sensor(&self) -> Option<(u32, u32)> {
        match self {
            #[cfg(feature = "genicam")]
            Self::Genicam(c) => Some(c.sensor()),
            #[cfg(feature = "v4l2")]
            Self::V4l2(c) => {
                let s = c.sensor();
                Some((s.width, s.height))
            }
            Self::Absent => None,
        }
    }
}

#[cfg(feature = "genicam")]
fn genicam_config(c: &super::config::GenicamCamera) -> hal::genicam::CameraConfig {
    use hal::genicam::{CameraId, StampAt, StampModel};
    let device = match (&c.address, &c.name) {
        (Some(a), _) => CameraId::Address(a.clone()),
        (None, n) => CameraId::Name(n.clone().unwrap_or_default()),
    };
    let at = match c.stamp_at {
        super::config::StampAt::ExposureStart => StampAt::ExposureStart,
        super::config::StampAt::ExposureEnd => StampAt::ExposureEnd,
    };
    hal::genicam::CameraConfig {
        pixel_format: c.pixel_format,
        exposure_us: c.exposure_us,
        frame_rate_hz: c.frame_rate_hz,
        buffers: c.buffers,
        watchdog_periods: c.watchdog_periods,
        first_frame_timeout_ms: c.first_frame_timeout_ms,
        stamp: StampModel { at, ..StampModel::default() },
        ..hal::genicam::CameraConfig::new(device, (c.roi[0], c.roi[1]))
    }
}

#[cfg(feature = "v4l2")]
fn v4l2_config(c: &super::config::V4l2Camera) -> hal::v4l2::V4l2Config {
    let mut fourcc = [0u8; 4];
    fourcc.copy_from_slice(&c.fourcc.as_bytes()[..4]);
    hal::v4l2::V4l2Config {
        device: c.device.clone(),
        width: c.width,
        height: c.height,
        fourcc,
        fps: c.fps,
        roi: (c.roi[0], c.roi[1]),
        buffers: c.buffers,
        watchdog_periods: c.watchdog_periods,
        exposure_us: c.exposure_us,
    }
}

impl ErrorType for RobotCamera {
    type Error = CameraError;
}

impl Camera for RobotCamera {
    fn poll(&mut self) -> Result<Option<Frame<'_>>, CameraError> {
        match self {
            #[cfg(feature = "genicam")]
            Self::Genicam(c) => c.poll().map_err(CameraError::Genicam),
            #[cfg(feature = "v4l2")]
            Self::V4l2(c) => c.poll().map_err(CameraError::V4l2),
            Self::Absent => Ok(None),
        }
    }

    fn request_window(&mut self, #[allow(unused)] window: Window) -> Result<(), CameraError> {
        match self {
            #[cfg(feature = "genicam")]
            Self::Genicam(c) => c.request_window(window).map_err(CameraError::Genicam),
            #[cfg(feature = "v4l2")]
            Self::V4l2(c) => c.request_window(window).map_err(CameraError::V4l2),
            Self::Absent => Ok(()),
        }
    }

    fn take_dropped(&mut self) -> u32 {
        match self {
            #[cfg(feature = "genicam")]
            Self::Genicam(c) => c.take_dropped(),
            #[cfg(feature = "v4l2")]
            Self::V4l2(c) => c.take_dropped(),
            Self::Absent => 0,
        }
    }
}

/// A simulated bus of simulated drives whose time is the real clock's: every call first
/// lets the time since the last one pass for the drives.
pub struct PacedSimBus {
    bus: SimBus,
    last_ns: u64,
}

impl PacedSimBus {
    fn catch_up(&mut self) {
        let now = monotonic_ns();
        let us = now.saturating_sub(self.last_ns) / 1000;
        if us > 0 {
            self.bus.advance(us);
            self.last_ns += us * 1000;
        }
    }
}

impl FrameTransport for PacedSimBus {
    type Error = Infallible;

    fn send(&mut self, frame: &CanFrame) -> Result<(), Infallible> {
        self.catch_up();
        self.bus.send(frame)
    }

    fn receive(&mut self, timeout: Duration) -> Result<Option<CanFrame>, Infallible> {
        self.catch_up();
        self.bus.receive(timeout)
    }
}

/// Simulated drives enable in a few ticks; a second is ample.
const SIMULATED_ENABLE_TICKS: u32 = 500;

/// The arm of a robot file, configured and enabled.
pub enum RobotArm {
    /// CiA 402 drives over SocketCAN.
    Canopen(Box<CanopenArm<SocketCanTransport, MonotonicClock>>),
    /// Simulated drives.
    Simulated(Box<CanopenArm<PacedSimBus, MonotonicClock>>),
}

/// The arm's error (it names the bus or the node).
#[derive(Debug)]
pub enum ArmError {
    /// CAN.
    Canopen(CanopenError<SocketCanError>),
    /// Simulated.
    Simulated(CanopenError<Infallible>),
}

impl fmt::Display for ArmError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Canopen(e) => write!(f, "arm: {e}"),
            Self::Simulated(e) => write!(f, "simulated arm: {e}"),
        }
    }
}

impl Error for ArmError {
    fn kind(&self) -> ErrorKind {
        match self {
            Self::Canopen(e) => e.kind(),
            Self::Simulated(e) => e.kind(),
        }
    }
}

impl RobotArm {
    /// Configures every drive and brings it to Operation enabled; `home` is where the
    /// simulated drives stand. Blocks (SDOs, the bring-up): before the ticks start.
    pub fn open(config: &ArmConfig, home: &[f64; 7]) -> Result<Self, OpenError> {
        match config {
            ArmConfig::Canopen(c) => {
                let buses = c
                    .interfaces
                    .iter()
                    .map(|i| SocketCanTransport::open(i))
                    .collect::<Result<Vec<_>, _>>()
                    .map_err(OpenError::Can)?;
                let mut arm = hal::canopen::ArmConfig::new(c.counts_per_unit);
                let (nodes, bus) =
                    (c.nodes.unwrap_or([1, 2, 3, 4, 5, 6, 7]), c.buses.unwrap_or(DEFAULT_BUSES));
                for (j, d) in arm.drives.iter_mut().enumerate() {
                    *d = DriveConfig { node: nodes[j], bus: bus[j], zero_counts: c.zero_counts[j], ..*d };
                }
                let mut arm = CanopenArm::configure(buses, MonotonicClock, arm).map_err(OpenError::Arm)?;
                arm.enable(c.enable_ticks).map_err(OpenError::Arm)?;
                Ok(Self::Canopen(Box::new(arm)))
            }
            ArmConfig::Simulated(c) => {
                let mut config = c.drives();
                let drives = config
                    .drives
                    .iter()
                    .zip(home)
                    .map(|(d, q)| SimDrive::new(d.node, q * d.counts_per_unit))
                    .collect();
                // One in-process bus carries them all: no bus load to respect.
                for d in &mut config.drives {
                    d.bus = 0;
                }
                let bus = PacedSimBus { bus: SimBus::new(drives), last_ns: monotonic_ns() };
                let mut arm = CanopenArm::configure(vec![bus], MonotonicClock, config)
                    .map_err(OpenError::SimulatedArm)?;
                arm.enable(SIMULATED_ENABLE_TICKS).map_err(OpenError::SimulatedArm)?;
                Ok(Self::Simulated(Box::new(arm)))
            }
        }
    }
}

impl ErrorType for RobotArm {
    type Error = ArmError;
}

impl Arm for RobotArm {
    fn read(&mut self) -> Result<Option<ArmState>, ArmError> {
        match self {
            Self::Canopen(a) => a.read().map_err(ArmError::Canopen),
            Self::Simulated(a) => a.read().map_err(ArmError::Simulated),
        }
    }

    fn send(&mut self, command: &ArmCommand) -> Result<(), ArmError> {
        match self {
            Self::Canopen(a) => a.send(command).map_err(ArmError::Canopen),
            Self::Simulated(a) => a.send(command).map_err(ArmError::Simulated),
        }
    }
}

/// The hand of a robot file. Its newest state must stay younger than the configured
/// age: a poller that stalls without an error (a hung adapter) is a failure too, and
/// the firmware's safe stop follows (staleness is checked, not assumed).
pub enum RobotHand {
    /// 16 AX-12 servos.
    Dynamixel {
        /// The hand.
        hand: Box<hal::dynamixel::DynamixelHand>,
        /// How old its newest state is.
        freshness: Freshness,
    },
    /// None.
    Absent,
}

/// How old a device's newest state may be.
#[derive(Clone, Copy, Debug)]
pub struct Freshness {
    max_age_ns: u64,
    newest_ns: u64,
}

impl Freshness {
    /// States may be `max_age_ns` old; the first is due that long after `now_ns`.
    pub fn new(max_age_ns: u64, now_ns: u64) -> Self {
        Self { max_age_ns, newest_ns: now_ns }
    }

    /// Takes a read's state stamp (if any) at `now_ns`: the newest state's age, ns, as
    /// the error if it is too old.
    pub fn check(&mut self, stamp_ns: Option<u64>, now_ns: u64) -> Result<(), u64> {
        self.newest_ns = self.newest_ns.max(stamp_ns.unwrap_or(0));
        let age_ns = now_ns.saturating_sub(self.newest_ns);
        if age_ns > self.max_age_ns { Err(age_ns) } else { Ok(()) }
    }
}

/// The hand's error: the bus's, or a state too old.
#[derive(Debug)]
pub enum HandError {
    /// The Dynamixel bus (it names the port and the servo).
    Dynamixel(DynamixelError),
    /// No new state for this long.
    Stale {
        /// The serial port.
        device: String,
        /// The newest state's age, ms.
        age_ms: u64,
    },
}

impl fmt::Display for HandError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Dynamixel(e) => write!(f, "{e}"),
            Self::Stale { device, age_ms } => {
                write!(
                    f,
                    "Dynamixel hand on {device}: its newest state is {age_ms} ms old (the poller stalled)"
                )
            }
        }
    }
}

impl Error for HandError {
    fn kind(&self) -> ErrorKind {
        match self {
            Self::Dynamixel(e) => e.kind(),
            // No new state within its age limit: the poller's answers stopped coming.
            Self::Stale { .. } => ErrorKind::Timeout,
        }
    }
}

impl RobotHand {
    /// Opens the port and starts the poller.
    pub fn open(config: &HandConfig) -> Result<Self, OpenError> {
        match config {
            HandConfig::Absent {} => Ok(Self::Absent),
            HandConfig::Dynamixel(h) => {
                let port = hal::dynamixel::SerialPort::open(&h.port).map_err(OpenError::Hand)?;
                let options = BusOptions {
                    reply_timeout: Duration::from_millis(h.reply_timeout_ms),
                    retries: h.retries,
                    grip: GripConfig { torque_limit: h.torque_limit, ..GripConfig::default() },
                };
                let ids = h.ids.unwrap_or_else(hal::dynamixel::default_ids);
                let hand = hal::dynamixel::DynamixelHand::start(port, options, ids, monotonic_ns)
                    .map_err(OpenError::Hand)?;
                let freshness = Freshness::new(h.max_state_age_ms.saturating_mul(1_000_000), monotonic_ns());
                Ok(Self::Dynamixel { hand: Box::new(hand), freshness })
            }
        }
    }

    /// Per servo, the readings that came with the overload bit
    /// ([`hal::dynamixel::DynamixelHand::overloads`]): a finger stalled on the ball,
    /// expected while it grips. None without a Dynamixel hand.
    pub fn overloads(&self) -> Option<[u32; SERVOS]> {
        match self {
            Self::Dynamixel { hand, .. } => Some(hand.overloads()),
            Self::Absent => None,
        }
    }
}

impl ErrorType for RobotHand {
    type Error = HandError;
}

impl Hand for RobotHand {
    fn read(&mut self) -> Result<Option<HandState>, HandError> {
        match self {
            Self::Dynamixel { hand, freshness } => {
                let state = hand.read().map_err(HandError::Dynamixel)?;
                freshness.check(state.map(|s| s.stamp_ns), monotonic_ns()).map_err(|age_ns| {
                    HandError::Stale { device: hand.device().to_string(), age_ms: age_ns / 1_000_000 }
                })?;
                Ok(state)
            }
            Self::Absent => Ok(None),
        }
    }

    fn send(&mut self, command: &HandCommand) -> Result<(), HandError> {
        match self {
            Self::Dynamixel { hand, .. } => hand.send(command).map_err(HandError::Dynamixel),
            Self::Absent => Ok(()),
        }
    }
}

/// The E-stop input of a robot file.
pub enum RobotEStop {
    /// SIGUSR1's flag.
    Signal(&'static AtomicBool),
    /// Asserted while the file exists.
    File(PathBuf),
    /// None.
    Absent,
}

impl RobotEStop {
    /// Installs the signal handler, if the input is a signal.
    pub fn open(config: &EStopConfig) -> Result<Self, OpenError> {
        Ok(match config {
            EStopConfig::Signal {} => Self::Signal(hal::rt::estop_on_sigusr1().map_err(OpenError::EStop)?),
            EStopConfig::File { path } => Self::File(path.clone()),
            EStopConfig::Absent {} => Self::Absent,
        })
    }
}

impl EStop for RobotEStop {
    fn asserted(&mut self) -> bool {
        match self {
            Self::Signal(flag) => flag.load(Ordering::Relaxed),
            // One stat(2) on the tick's thread (std builds a short path's C string on the
            // stack: no allocation, tests/no_alloc.rs); a file that cannot be checked
            // (no permission, an I/O error) asserts the stop.
            Self::File(path) => std::fs::exists(path).unwrap_or(true),
            Self::Absent => false,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_state_older_than_its_age_limit_is_a_failure_and_a_new_one_clears_it() {
        let ms = 1_000_000;
        let mut f = Freshness::new(300 * ms, 1000 * ms);
        // Before the first state: the open's time counts.
        assert_eq!(f.check(None, 1300 * ms), Ok(()));
        assert_eq!(f.check(None, 1301 * ms), Err(301 * ms));
        // A state stamped at 1290 ms makes the hand fresh again, until 1590 ms.
        assert_eq!(f.check(Some(1290 * ms), 1301 * ms), Ok(()));
        assert_eq!(f.check(None, 1590 * ms), Ok(()));
        assert_eq!(f.check(None, 1591 * ms), Err(301 * ms));
        // An older stamp arriving late does not make the hand younger.
        assert_eq!(f.check(Some(1000 * ms), 1591 * ms), Err(301 * ms));
    }

    // The robot's device errors keep their backend's kind; a stale hand is a timeout.
    #[test]
    fn the_robot_devices_errors_have_their_backends_kinds() {
        let stale = HandError::Stale { device: "/dev/ttyUSB0".into(), age_ms: 301 };
        assert_eq!(stale.kind(), ErrorKind::Timeout);
        let gone =
            DynamixelError { device: "/dev/ttyUSB0".into(), problem: hal::dynamixel::Problem::Disconnected };
        assert_eq!(HandError::Dynamixel(gone).kind(), ErrorKind::Disconnected);
        let silent = ArmError::Simulated(CanopenError::Silent { node: 3, ticks: 4 });
        assert_eq!(silent.kind(), ErrorKind::Timeout);
        let malformed = ArmError::Canopen(CanopenError::Malformed { node: 2, cob_id: 0x182, len: 3 });
        assert_eq!(malformed.kind(), ErrorKind::InvalidData);
    }
}
