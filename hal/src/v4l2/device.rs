//! The ioctl edge: a V4L2 device through the `v4l` crate — open, format, frame rate,
//! exposure, the mmap stream — as a [`FrameSource`]. The one part of the camera that
//! needs a device to run.

use core::time::Duration;
use std::io;
use std::string::{String, ToString};
use std::vec::Vec;

use firmware::vision::PixelFormat;
use v4l::buffer::Type;
use v4l::io::mmap::Stream;
use v4l::io::traits::CaptureStream;
use v4l::video::Capture;
use v4l::{Control, Device, Format, FourCC};

use super::capture::{CaptureSettings, FrameSource, RawFrame, V4l2Camera};
use super::crop::SensorLayout;
use super::timing::timeval_ns;
use super::{Problem, V4l2Config, V4l2Error};

/// `V4L2_CID_EXPOSURE_AUTO` and its `V4L2_EXPOSURE_MANUAL` value.
const CID_EXPOSURE_AUTO: u32 = 0x009a_0901;
const EXPOSURE_MANUAL: i64 = 1;
/// `V4L2_CID_EXPOSURE_ABSOLUTE`, in 100 µs units.
const CID_EXPOSURE_ABSOLUTE: u32 = 0x009a_0902;
/// `V4L2_BUF_FLAG_ERROR`.
const BUF_FLAG_ERROR: u32 = 0x0000_0040;
/// Time allowed for the first frame: UVC stream start-up takes hundreds of ms.
const FIRST_FRAME_NS: u64 = 2_000_000_000;

fn errno(e: &io::Error) -> i32 {
    e.raw_os_error().unwrap_or(0)
}

/// An I/O error as the problem it is: ENODEV and friends mean the device went away.
pub(super) fn os_problem(during: &'static str, e: &io::Error) -> Problem {
    match errno(e) {
        // ENOENT 2, ENXIO 6, ENODEV 19: no device (any more); EIO 5: USB gone mid-call.
        2 if during == "open" => Problem::NoDevice,
        6 | 19 if during == "open" => Problem::NoDevice,
        5 | 6 | 19 => Problem::Disconnected,
        errno => Problem::Os { during, errno },
    }
}

/// An open, streaming V4L2 capture device.
struct DeviceSource {
    device: String,
    // Dropped after the stream (field order): the stream's buffers belong to the fd.
    stream: Stream<'static>,
    handle: std::sync::Arc<v4l::device::Handle>,
    sensor: SensorLayout,
    started: bool,
}

impl FrameSource for DeviceSource {
    fn device(&self) -> &str {
        &self.device
    }

    fn sensor(&self) -> SensorLayout {
        self.sensor
    }

    fn next_frame(&mut self, timeout: Duration) -> Result<Option<RawFrame<'_>>, V4l2Error> {
        let fail = |problem| V4l2Error { device: self.device.clone(), problem };
        if self.started {
            // Wait here, not in `next()`: after a timeout inside it, the crate would queue
            // the same buffer twice. POLLIN means a buffer is done, so `next()` won't wait.
            let ms = i32::try_from(timeout.as_millis()).unwrap_or(i32::MAX);
            match self.handle.poll(libc_pollin(), ms) {
                Ok(0) => return Ok(None),
                Ok(_) => {}
                Err(e) => return Err(fail(os_problem("poll", &e))),
            }
        }
        let first = !self.started;
        self.started = true;
        let result = self.stream.next();
        let (data, meta) = match result {
            Ok(frame) => frame,
            Err(e) if first && e.kind() == io::ErrorKind::TimedOut => {
                return Err(fail(Problem::NoFrames { silent_ns: FIRST_FRAME_NS }));
            }
            Err(e) => return Err(fail(os_problem("VIDIOC_DQBUF", &e))),
        };
        let used = (meta.bytesused as usize).min(data.len());
        let stamp = timeval_ns(meta.timestamp.sec, meta.timestamp.usec);
        // A stamp that is no time makes the frame as useless as corrupt data.
        let error_flag = if stamp.is_none() { BUF_FLAG_ERROR } else { 0 };
        Ok(Some(RawFrame {
            data: data.get(..used).unwrap_or_default(),
            layout: self.sensor,
            origin: (0, 0),
            sequence: meta.sequence,
            stamp_ns: stamp.unwrap_or(0),
            flags: meta.flags.bits() | error_flag,
        }))
    }
}

/// `POLLIN` (1 on Linux) without a libc dependency of our own.
fn libc_pollin() -> i16 {
    1
}

impl V4l2Camera {
    /// Opens `config.device`, sets format, frame rate and manual exposure, maps
    /// `config.buffers` buffers and starts the capture thread. Errors name the device:
    /// [`Problem::NoDevice`] when there is none, [`Problem::FormatUnavailable`] (with what
    /// it offers) when the format is missing.
    pub fn open(config: &V4l2Config) -> Result<Self, V4l2Error> {
        let device = config.device.display().to_string();
        let fail = |problem| V4l2Error { device: device.clone(), problem };
        if config.device.as_os_str().as_encoded_bytes().contains(&0) {
            return Err(fail(Problem::InvalidPath));
        }
        let format = PixelFormat::from_fourcc(config.fourcc)
            .map_err(|_| fail(Problem::UnreadableFormat { fourcc: config.fourcc }))?;
        if !(2..=32).contains(&config.buffers) {
            return Err(fail(Problem::BadConfig { field: "buffers" }));
        }
        if config.fps == 0 {
            return Err(fail(Problem::BadConfig { field: "fps" }));
        }
        if config.exposure_us == 0 {
            return Err(fail(Problem::BadConfig { field: "exposure_us" }));
        }
        let dev = Device::with_path(&config.device).map_err(|e| fail(os_problem("open", &e)))?;
        let caps = dev.query_caps().map_err(|e| fail(os_problem("VIDIOC_QUERYCAP", &e)))?;
        let flags = caps.capabilities;
        if !flags.contains(v4l::capability::Flags::VIDEO_CAPTURE)
            || !flags.contains(v4l::capability::Flags::STREAMING)
        {
            return Err(fail(Problem::NotCapture));
        }
        let offered: Vec<[u8; 4]> = dev
            .enum_formats()
            .map_err(|e| fail(os_problem("VIDIOC_ENUM_FMT", &e)))?
            .iter()
            .map(|d| d.fourcc.repr)
            .collect();
        if !offered.contains(&config.fourcc) {
            return Err(fail(Problem::FormatUnavailable { wanted: config.fourcc, offered }));
        }
        let wanted = Format::new(config.width, config.height, FourCC::new(&config.fourcc));
        let got = dev.set_format(&wanted).map_err(|e| fail(os_problem("VIDIOC_S_FMT", &e)))?;
        if (got.fourcc.repr, got.width, got.height) != (config.fourcc, config.width, config.height) {
            return Err(fail(Problem::FormatRefused {
                wanted: (config.fourcc, config.width, config.height),
                got: (got.fourcc.repr, got.width, got.height),
            }));
        }
        let row = format.row_bytes(got.width);
        let stride = (got.stride as usize).max(row);
        let sensor = SensorLayout { width: got.width, height: got.height, stride, format };
        let params = dev
            .set_params(&v4l::video::capture::Parameters::with_fps(config.fps))
            .map_err(|e| fail(os_problem("VIDIOC_S_PARM", &e)))?;
        let (num, den) = (u64::from(params.interval.numerator), u64::from(params.interval.denominator));
        // The period the driver grants; the one asked for if it reports none.
        let period_ns = if num > 0 && den > 0 {
            num.saturating_mul(1_000_000_000) / den
        } else {
            1_000_000_000 / u64::from(config.fps)
        };
        let exposure_ns = set_exposure(&dev, config.exposure_us).map_err(fail)?;
        let handle = dev.handle();
        let mut stream = Stream::with_buffers(&dev, Type::VideoCapture, config.buffers)
            .map_err(|e| fail(os_problem("VIDIOC_REQBUFS", &e)))?;
        // Bounds the first call (it queues every buffer and starts the stream); later
        // calls only come once `poll` says a buffer is ready.
        stream.set_timeout(Duration::from_nanos(FIRST_FRAME_NS));
        let source = DeviceSource { device: device.clone(), stream, handle, sensor, started: false };
        let settings = CaptureSettings {
            roi: config.roi,
            exposure_ns,
            period_ns,
            watchdog_periods: config.watchdog_periods,
            first_frame_ns: FIRST_FRAME_NS,
        };
        let t0 = std::time::Instant::now();
        let clock = move || u64::try_from(t0.elapsed().as_nanos()).unwrap_or(u64::MAX);
        Self::start(source, settings, clock)
    }
}

/// Manual exposure of `us` µs; returns the exposure the device reports back, ns.
fn set_exposure(dev: &Device, us: u32) -> Result<u64, Problem> {
    let control = |name, e: &io::Error| Problem::Control { name, errno: errno(e) };
    let manual = Control { id: CID_EXPOSURE_AUTO, value: v4l::control::Value::Integer(EXPOSURE_MANUAL) };
    dev.set_control(manual).map_err(|e| control("exposure_auto", &e))?;
    let steps = i64::from(us.div_ceil(100));
    let absolute = Control { id: CID_EXPOSURE_ABSOLUTE, value: v4l::control::Value::Integer(steps) };
    dev.set_control(absolute).map_err(|e| control("exposure_time_absolute", &e))?;
    // The driver may round to its own steps: the stamp uses what it reports.
    match dev.control(CID_EXPOSURE_ABSOLUTE).map_err(|e| control("exposure_time_absolute", &e))?.value {
        v4l::control::Value::Integer(v) if v > 0 => Ok(u64::try_from(v).unwrap_or(0).saturating_mul(100_000)),
        _ => Err(Problem::Control { name: "exposure_time_absolute", errno: 0 }),
    }
}
