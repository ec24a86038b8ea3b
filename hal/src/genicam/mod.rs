//! The camera, GenICam (GigE Vision / USB3 Vision) through Aravis (libaravis 0.8).
//!
//! [`GenicamCamera::open`] finds the camera by address or name, sets its pixel format
//! (Bayer or RGB), exposure, frame rate and a fixed-size RoI, gives its stream a pool of
//! buffers and starts a continuous acquisition. Aravis's own stream thread receives the
//! frames; [`Camera::poll`](crate::Camera::poll) takes one without waiting and lends it as
//! a [`Frame`](firmware::vision::Frame) until the next call.
//!
//! **The RoI.** Width and Height cannot change while a camera acquires, so the RoI's size
//! is fixed at start ([`CameraConfig::roi`]) and only OffsetX / OffsetY move:
//! [`Camera::request_window`](crate::Camera::request_window) centres the RoI on the
//! requested window, clamps it to the sensor and snaps it to the camera's offset
//! increments (even ones for a Bayer format, so the mosaic's phase never changes). **A
//! window larger than the RoI — the firmware's full-image search stripes — cannot be
//! served: the RoI covers its centre only**; size the RoI for the search you need. The
//! offsets are written by a control thread (a register write is a network round trip
//! that must not stall a tick), newest request only. Each frame carries the offset the
//! camera says it was captured at (the region in its GVSP / U3V leader), not the one last
//! requested, and its format names the sensor's mosaic at (0, 0), from which the frame's
//! own phase follows.
//!
//! **Time.** Frames are stamped at mid-exposure on the controller's clock (the closure
//! given to `open`) from the camera's timestamps; see [`StampMapper`] for the offset
//! estimate and its drift handling.
//!
//! **Faults.** A frame watchdog: no complete frame for
//! [`CameraConfig::watchdog_periods`] frame periods (or none within
//! [`CameraConfig::first_frame_timeout_ms`] of the start) is an error, long before
//! Aravis's heartbeat timeout would say the camera is gone (that, too, is reported). Every
//! error names the device; the first one is latched: every later call returns it, and the
//! [`Runner`](crate::Runner) turns it into the firmware's device fault, the safe stop.
//! Incomplete frames (lost packets) and frames lost for want of a free buffer are counted
//! by [`Camera::take_dropped`](crate::Camera::take_dropped), not errors.
//!
//! Not covered: binning and decimation (left as the camera has them), trigger modes
//! (free-running only), GigE packet size negotiation (the camera's default), PTP.

use std::string::String;
use std::vec::Vec;

use firmware::vision::{FrameError, PixelFormat};

mod camera;
mod format;
mod memory;
mod roi;
mod stamp;

pub use camera::GenicamCamera;
pub use roi::{OffsetGrid, place};
pub use stamp::{StampAt, StampMapper, StampModel};

/// Which camera to open.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum CameraId {
    /// A GigE Vision camera's IP address, e.g. `192.168.1.20`.
    Address(String),
    /// An Aravis device id (`<vendor>-<model>-<serial>`, or `<vendor>-<serial>`), as
    /// `arv-tool-0.8` lists them: GigE Vision or USB3 Vision.
    Name(String),
}

impl CameraId {
    /// The address or name, as Aravis takes it and errors show it.
    pub fn as_str(&self) -> &str {
        match self {
            Self::Address(s) | Self::Name(s) => s,
        }
    }
}

/// How to set the camera up.
#[derive(Clone, Debug, PartialEq)]
pub struct CameraConfig {
    /// The camera.
    pub device: CameraId,
    /// The pixel format; a Bayer pattern is the sensor's at its pixel (0, 0).
    pub pixel_format: PixelFormat,
    /// Exposure time, µs (auto exposure is switched off).
    pub exposure_us: f64,
    /// Frame rate, Hz. A camera without a frame rate control free-runs: this is then the
    /// rate the watchdog expects.
    pub frame_rate_hz: f64,
    /// The RoI's (width, height), px, fixed while acquiring; must be a size the camera
    /// accepts (its Width / Height increments).
    pub roi: (u32, u32),
    /// Buffers in the stream's pool (≥ 2: one lent to the firmware, one being filled).
    pub buffers: usize,
    /// Frame periods without a complete frame before the watchdog reports the camera
    /// (≥ 1).
    pub watchdog_periods: u32,
    /// How long the first frame may take after the start of the acquisition, ms.
    pub first_frame_timeout_ms: u32,
    /// What the camera's timestamps mean.
    pub stamp: StampModel,
}

impl CameraConfig {
    /// Defaults for `device` with a `roi` RoI: Bayer RGGB, 1 ms exposure, 200 Hz, 8
    /// buffers, a watchdog of 5 periods, 1 s for the first frame, stamps at the start of
    /// the exposure.
    pub fn new(device: CameraId, roi: (u32, u32)) -> Self {
        Self {
            device,
            pixel_format: PixelFormat::Bayer8(firmware::vision::BayerPattern::Rggb),
            exposure_us: 1000.0,
            frame_rate_hz: 200.0,
            roi,
            buffers: 8,
            watchdog_periods: 5,
            first_frame_timeout_ms: 1000,
            stamp: StampModel::default(),
        }
    }
}

/// What went wrong, on which camera.
#[derive(Clone, Debug, PartialEq)]
pub struct GenicamError {
    /// The camera's address or name, as configured.
    pub device: String,
    /// The problem.
    pub problem: Problem,
}

/// A problem with the camera, its configuration or its frames.
#[derive(Clone, Debug, PartialEq)]
pub enum Problem {
    /// A configuration value out of range.
    BadConfig {
        /// The field.
        field: &'static str,
        /// What it must be.
        must: &'static str,
    },
    /// Aravis could not find or connect to the camera.
    Open {
        /// Aravis's message.
        message: String,
    },
    /// Reading or writing a GenICam feature failed.
    Feature {
        /// What was done, e.g. `write OffsetX`.
        during: &'static str,
        /// Aravis's message.
        message: String,
    },
    /// The camera offers none of the names of the pixel format asked for.
    PixelFormatUnavailable {
        /// The format asked for.
        wanted: PixelFormat,
        /// The camera's formats.
        available: Vec<String>,
    },
    /// The RoI is larger than the sensor.
    RoiTooLarge {
        /// The RoI, px.
        roi: (u32, u32),
        /// The sensor, px.
        sensor: (u32, u32),
    },
    /// The camera set another RoI size than the one asked for (not on its size grid).
    RoiSizeRejected {
        /// Asked for, px.
        roi: (u32, u32),
        /// What the camera has, px.
        got: (u32, u32),
    },
    /// The stream could not be created.
    Stream {
        /// Aravis's message.
        message: String,
    },
    /// The control thread could not be started, or stopped.
    ControlThread,
    /// Aravis lost the camera's control channel (its heartbeat went unanswered).
    ControlLost,
    /// No complete frame for the watchdog's number of frame periods: the camera is
    /// disconnected or stalled.
    NoFrames {
        /// The watchdog's periods.
        periods: u32,
        /// Since the last frame (or the start), ms.
        silent_ms: u64,
    },
    /// A frame of another size than the RoI.
    UnexpectedSize {
        /// The frame's, px.
        got: (u32, u32),
        /// The RoI's, px.
        roi: (u32, u32),
    },
    /// A frame in a format eyecatch does not read (its PFNC code).
    UnknownPixelFormat {
        /// The code.
        pfnc: u32,
    },
    /// A frame in another format than configured.
    WrongPixelFormat {
        /// The frame's (the sensor's mosaic, for Bayer).
        got: PixelFormat,
        /// The configured one.
        wanted: PixelFormat,
    },
    /// A buffer that is not an image (chunk data, multipart, GenDC).
    NotAnImage,
    /// A buffer the stream returned that the pool did not make.
    ForeignBuffer,
    /// A frame the firmware's checks refuse (its region does not fit its buffer or the
    /// sensor).
    BadFrame(FrameError),
}

impl core::fmt::Display for GenicamError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "GenICam camera {}: ", self.device)?;
        match &self.problem {
            Problem::BadConfig { field, must } => write!(f, "config {field} must be {must}"),
            Problem::Open { message } => write!(f, "cannot open: {message}"),
            Problem::Feature { during, message } => write!(f, "{during} failed: {message}"),
            Problem::PixelFormatUnavailable { wanted, available } => {
                write!(f, "pixel format {wanted:?} unavailable (the camera has {})", available.join(", "))
            }
            Problem::RoiTooLarge { roi, sensor } => {
                write!(f, "RoI {}×{} larger than the sensor {}×{}", roi.0, roi.1, sensor.0, sensor.1)
            }
            Problem::RoiSizeRejected { roi, got } => {
                write!(f, "RoI {}×{} not accepted (the camera set {}×{})", roi.0, roi.1, got.0, got.1)
            }
            Problem::Stream { message } => write!(f, "cannot create the stream: {message}"),
            Problem::ControlThread => write!(f, "the control thread stopped"),
            Problem::ControlLost => write!(f, "control channel lost (disconnected)"),
            Problem::NoFrames { periods, silent_ms } => {
                write!(f, "no frame for {periods} frame periods ({silent_ms} ms): disconnected or stalled")
            }
            Problem::UnexpectedSize { got, roi } => {
                write!(f, "a {}×{} frame from a {}×{} RoI", got.0, got.1, roi.0, roi.1)
            }
            Problem::UnknownPixelFormat { pfnc } => write!(f, "a frame in pixel format {pfnc:#010x}"),
            Problem::WrongPixelFormat { got, wanted } => {
                write!(f, "a frame in {got:?}, configured {wanted:?}")
            }
            Problem::NotAnImage => write!(f, "a buffer that is not an image"),
            Problem::ForeignBuffer => write!(f, "a buffer not from the pool"),
            Problem::BadFrame(e) => write!(f, "a frame refused: {e:?}"),
        }
    }
}

impl std::error::Error for GenicamError {}

impl crate::Error for GenicamError {
    fn kind(&self) -> crate::ErrorKind {
        use crate::ErrorKind as K;
        match &self.problem {
            // Not found or not reachable, or its control channel's heartbeat lost.
            Problem::Open { .. } | Problem::ControlLost => K::Disconnected,
            // The watchdog: no complete frame within its periods.
            Problem::NoFrames { .. } => K::Timeout,
            // A frame that is not what the camera was set up to send.
            Problem::UnexpectedSize { .. }
            | Problem::UnknownPixelFormat { .. }
            | Problem::WrongPixelFormat { .. }
            | Problem::NotAnImage
            | Problem::BadFrame(_) => K::InvalidData,
            // Aravis's feature and stream errors come as messages only; the rest is the
            // configuration, what the camera does not offer, or this side.
            Problem::BadConfig { .. }
            | Problem::Feature { .. }
            | Problem::PixelFormatUnavailable { .. }
            | Problem::RoiTooLarge { .. }
            | Problem::RoiSizeRejected { .. }
            | Problem::Stream { .. }
            | Problem::ControlThread
            | Problem::ForeignBuffer => K::Other,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Error, ErrorKind};

    #[test]
    fn each_problem_has_the_kind_a_caller_can_act_on() {
        let kind = |problem| GenicamError { device: "127.0.0.1".into(), problem }.kind();
        assert_eq!(kind(Problem::Open { message: "not found".into() }), ErrorKind::Disconnected);
        assert_eq!(kind(Problem::ControlLost), ErrorKind::Disconnected);
        assert_eq!(kind(Problem::NoFrames { periods: 5, silent_ms: 25 }), ErrorKind::Timeout);
        assert_eq!(kind(Problem::UnexpectedSize { got: (64, 64), roi: (150, 150) }), ErrorKind::InvalidData);
        assert_eq!(kind(Problem::UnknownPixelFormat { pfnc: 0x0101_0001 }), ErrorKind::InvalidData);
        assert_eq!(kind(Problem::NotAnImage), ErrorKind::InvalidData);
        let frame = firmware::vision::FrameError::BadSize { width: 0, height: 0 };
        assert_eq!(kind(Problem::BadFrame(frame)), ErrorKind::InvalidData);
        assert_eq!(kind(Problem::BadConfig { field: "buffers", must: "2 to 256" }), ErrorKind::Other);
        let feature = Problem::Feature { during: "write OffsetX", message: "timeout".into() };
        assert_eq!(kind(feature), ErrorKind::Other);
        assert_eq!(kind(Problem::ControlThread), ErrorKind::Other);
    }
}
