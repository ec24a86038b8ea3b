//! The camera, UVC through V4L2: the `v4l` crate's mmap stream, a capture thread, and a
//! software crop to the firmware's dynamic region of interest.
//!
//! * **Format.** The firmware reads YUYV (and RGB3, BGR3, 8-bit Bayer) directly, so the
//!   only conversion is cropping rows; MJPG and other compressed formats are refused at
//!   [`V4l2Camera::open`], naming the formats the device offers.
//! * **Region of interest.** UVC drivers (uvcvideo) have no selection API: the camera
//!   streams full frames and the capture thread copies the fixed RoI size centred on the
//!   requested window, clamped to the sensor, x even for YUYV ([`place_window`],
//!   [`crop_into`]). A driver crop (VIDIOC_S_SELECTION, V4L2_SEL_TGT_CROP) has its hooks
//!   in [`FrameSource`] (buffer origin, crop moves, frames withheld while a move may be
//!   in flight) but no ioctl behind them yet: [`V4l2Camera::open`] always crops in
//!   software, which gives exact offsets on every driver.
//! * **Timing.** V4L2 stamps buffers on CLOCK_MONOTONIC — the Linux host's tick clock —
//!   at the start of exposure (uvcvideo) or at the end of the frame, per the buffer flags;
//!   [`mid_exposure_ns`] moves the stamp to mid-exposure with the exposure time set at
//!   open. Buffers stamped on any other clock are refused.
//! * **Never blocking.** The capture thread does the blocking dequeue and hands the newest
//!   cropped frame over through a mutex-guarded slot held only for a buffer swap; `poll`
//!   returns `Ok(None)` when nothing new came.
//! * **Faults.** A disconnected device, a capture thread that stopped, or no frame for
//!   `watchdog_periods` frame periods make `poll` return an error naming the device: the
//!   runner turns it into the device fault that brings the arm to its safe stop.
//!
//! Everything but the ioctl edge (`device.rs`) runs on any
//! [`FrameSource`], so it is tested with synthetic buffers.

use std::path::PathBuf;
use std::string::String;
use std::vec::Vec;

use firmware::vision::FrameError;

mod capture;
mod crop;
#[cfg(target_os = "linux")]
mod device;
mod timing;

pub use capture::{CaptureSettings, FrameSource, RawFrame, V4l2Camera};
pub use crop::{CropError, SensorLayout, crop_into, place_window};
pub use timing::{SequenceGaps, Watchdog, mid_exposure_ns, timeval_ns};

/// What went wrong, on which device (the video node's path).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct V4l2Error {
    /// The video node, e.g. `/dev/video0`.
    pub device: String,
    /// The problem.
    pub problem: Problem,
}

/// A problem with the device, its format, or its stream.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Problem {
    /// No such device node (nothing plugged in, or a wrong path).
    NoDevice,
    /// The path cannot name a device (it contains a NUL byte).
    InvalidPath,
    /// A call on the device failed.
    Os {
        /// Which call.
        during: &'static str,
        /// Its errno (0 when the error carried none).
        errno: i32,
    },
    /// The device is not a streaming video capture device.
    NotCapture,
    /// The device does not offer the pixel format asked for.
    FormatUnavailable {
        /// The FourCC asked for.
        wanted: [u8; 4],
        /// The FourCCs the device offers.
        offered: Vec<[u8; 4]>,
    },
    /// The driver changed the format asked for into another one.
    FormatRefused {
        /// FourCC, width and height asked for.
        wanted: ([u8; 4], u32, u32),
        /// What the driver set instead.
        got: ([u8; 4], u32, u32),
    },
    /// A FourCC eyecatch does not read (compressed formats).
    UnreadableFormat {
        /// The code.
        fourcc: [u8; 4],
    },
    /// A setting is out of range; names the field.
    BadConfig {
        /// The field of [`V4l2Config`] or [`CaptureSettings`].
        field: &'static str,
    },
    /// A control could not be set or read back.
    Control {
        /// The control's name.
        name: &'static str,
        /// Its errno (0 when the error carried none).
        errno: i32,
    },
    /// Buffers are not stamped on CLOCK_MONOTONIC, so their times cannot be used.
    ClockNotMonotonic {
        /// The buffer's flags.
        flags: u32,
    },
    /// The device went away (unplugged, USB reset).
    Disconnected,
    /// No frame for this long (the watchdog).
    NoFrames {
        /// ns since the last frame (or since the stream started).
        silent_ns: u64,
    },
    /// The capture thread stopped without saying why (it could not start, or panicked).
    CaptureGone,
    /// A cropped frame the firmware refused: a bug here, not on the device.
    Frame(FrameError),
}

impl core::fmt::Display for V4l2Error {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        let code = |c: &[u8; 4]| String::from_utf8_lossy(c).into_owned();
        write!(f, "V4L2 camera {}: ", self.device)?;
        match &self.problem {
            Problem::NoDevice => write!(f, "no such device (is the camera plugged in?)"),
            Problem::InvalidPath => write!(f, "the path contains a NUL byte"),
            Problem::Os { during, errno } => {
                write!(f, "{during} failed: {}", std::io::Error::from_raw_os_error(*errno))
            }
            Problem::NotCapture => write!(f, "not a streaming video capture device"),
            Problem::FormatUnavailable { wanted, offered } => {
                write!(f, "no {} format; it offers", code(wanted))?;
                if offered.is_empty() {
                    write!(f, " none")?;
                }
                for o in offered {
                    write!(f, " {}", code(o))?;
                }
                Ok(())
            }
            Problem::FormatRefused { wanted: (wc, ww, wh), got: (gc, gw, gh) } => {
                write!(f, "asked for {} {ww}×{wh}, the driver set {} {gw}×{gh}", code(wc), code(gc))
            }
            Problem::UnreadableFormat { fourcc } => {
                write!(f, "{} is not a format eyecatch reads (YUYV, RGB3, BGR3, Bayer8)", code(fourcc))
            }
            Problem::BadConfig { field } => write!(f, "setting `{field}` is out of range"),
            Problem::Control { name, errno } => {
                write!(f, "control {name}: {}", std::io::Error::from_raw_os_error(*errno))
            }
            Problem::ClockNotMonotonic { flags } => {
                write!(f, "buffers are not stamped on CLOCK_MONOTONIC (flags {flags:#x})")
            }
            Problem::Disconnected => write!(f, "device disconnected"),
            Problem::NoFrames { silent_ns } => write!(f, "no frame for {} ms", silent_ns / 1_000_000),
            Problem::CaptureGone => write!(f, "the capture thread stopped"),
            Problem::Frame(e) => write!(f, "a cropped frame was refused: {e:?}"),
        }
    }
}

impl std::error::Error for V4l2Error {}

impl crate::Error for V4l2Error {
    fn kind(&self) -> crate::ErrorKind {
        use crate::ErrorKind as K;
        match &self.problem {
            // Nothing plugged in at that path, or it went away.
            Problem::NoDevice | Problem::Disconnected => K::Disconnected,
            // The errno as the OS sees it (EIO, ENXIO and ENODEV are already a disconnect).
            Problem::Os { errno, .. } | Problem::Control { errno, .. } => {
                K::from(&std::io::Error::from_raw_os_error(*errno))
            }
            // The watchdog: no frame within its periods.
            Problem::NoFrames { .. } => K::Timeout,
            // Buffers whose stamps cannot be used.
            Problem::ClockNotMonotonic { .. } => K::InvalidData,
            // A device that does not offer what was asked, a bad setting, or a fault on
            // this side (the crop the firmware refused is ours, not the device's).
            Problem::InvalidPath
            | Problem::NotCapture
            | Problem::FormatUnavailable { .. }
            | Problem::FormatRefused { .. }
            | Problem::UnreadableFormat { .. }
            | Problem::BadConfig { .. }
            | Problem::CaptureGone
            | Problem::Frame(_) => K::Other,
        }
    }
}

/// How to open a V4L2 camera.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct V4l2Config {
    /// The video node, e.g. `/dev/video0`.
    pub device: PathBuf,
    /// Sensor frame width, px.
    pub width: u32,
    /// Sensor frame height, px.
    pub height: u32,
    /// Pixel format, e.g. `*b"YUYV"`.
    pub fourcc: [u8; 4],
    /// Frames per second asked for; the watchdog uses the rate the driver grants.
    pub fps: u32,
    /// The region of interest handed to the firmware (width, height), px; clamped to the
    /// sensor, the width made even for YUYV.
    pub roi: (u32, u32),
    /// Driver buffers (2..=32).
    pub buffers: u32,
    /// Frame periods without a frame before `poll` fails (≥ 1).
    pub watchdog_periods: u32,
    /// Manual exposure, µs (UVC: 100 µs steps); the mid-exposure stamp needs it fixed.
    pub exposure_us: u32,
}

impl V4l2Config {
    /// YUYV at `width`×`height`, `fps`, an RoI of `roi`, 4 buffers, a watchdog of 5
    /// periods, 1 ms exposure.
    pub fn yuyv(device: impl Into<PathBuf>, width: u32, height: u32, fps: u32, roi: (u32, u32)) -> Self {
        Self {
            device: device.into(),
            width,
            height,
            fourcc: *b"YUYV",
            fps,
            roi,
            buffers: 4,
            watchdog_periods: 5,
            exposure_us: 1000,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Error, ErrorKind};

    #[test]
    fn each_problem_has_the_kind_a_caller_can_act_on() {
        let kind = |problem| V4l2Error { device: "/dev/video0".into(), problem }.kind();
        let os = |errno| Problem::Os { during: "VIDIOC_DQBUF", errno };
        assert_eq!(kind(Problem::NoDevice), ErrorKind::Disconnected);
        assert_eq!(kind(Problem::Disconnected), ErrorKind::Disconnected);
        // ENODEV from a call the ioctl edge did not map itself; ETIMEDOUT; EINTR; EINVAL.
        assert_eq!(kind(os(19)), ErrorKind::Disconnected);
        assert_eq!(kind(os(110)), ErrorKind::Timeout);
        assert_eq!(kind(os(4)), ErrorKind::Transient);
        assert_eq!(kind(os(22)), ErrorKind::Other);
        assert_eq!(kind(Problem::Control { name: "exposure", errno: 34 }), ErrorKind::Other);
        assert_eq!(kind(Problem::NoFrames { silent_ns: 1 }), ErrorKind::Timeout);
        assert_eq!(kind(Problem::ClockNotMonotonic { flags: 0 }), ErrorKind::InvalidData);
        assert_eq!(kind(Problem::UnreadableFormat { fourcc: *b"MJPG" }), ErrorKind::Other);
        assert_eq!(kind(Problem::CaptureGone), ErrorKind::Other);
        assert_eq!(kind(Problem::Frame(FrameError::BadSize { width: 0, height: 0 })), ErrorKind::Other);
    }
}
