//! [`GenicamCamera`]: the camera behind the hal trait.

use std::boxed::Box;
use std::string::{String, ToString};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, Sender, channel};
use std::sync::{Arc, Mutex, PoisonError};
use std::thread::JoinHandle;
use std::time::{Duration, SystemTime, UNIX_EPOCH};
use std::vec::Vec;

use aravis::prelude::*;
use firmware::vision::{Frame, PixelFormat, Window};

use super::format::{feature_names, from_pfnc};
use super::memory::Pool;
use super::roi::{OffsetGrid, place};
use super::stamp::StampMapper;
use super::{CameraConfig, GenicamError, Problem};
use crate::shared::{Reader, Status, Writer, ended, latest};
use crate::{Camera, ErrorType};

/// How long the control thread sleeps (parked) between looks at its mailbox when idle: a
/// bound only, requests and the stop unpark it at once.
const CONTROL_IDLE: Duration = Duration::from_millis(100);

/// A frame's arrival is taken as at most this long before the poll that found it: a
/// system-clock step between the two cannot move a stamp further.
const MAX_ARRIVAL_AGE_NS: u64 = 1_000_000_000;

/// A GenICam camera, acquiring: see the [module docs](super).
pub struct GenicamCamera {
    device: String,
    clock: Box<dyn FnMut() -> u64 + Send>,
    /// Always there but in `drop`, which may hand it to the control thread.
    stream: Option<aravis::Stream>,
    pool: Pool,
    buffers: usize,
    /// The buffer lent out by the last `poll`, and what it holds.
    current: Option<(aravis::Buffer, FrameMeta)>,
    format: PixelFormat,
    roi: (u32, u32),
    sensor: (u32, u32),
    grid: (OffsetGrid, OffsetGrid),
    requested: (u32, u32),
    exposure_ns: u64,
    period_ns: u64,
    watchdog_periods: u32,
    /// A frame must have arrived by then (controller clock).
    deadline_ns: u64,
    /// When the last frame arrived, or the acquisition started.
    last_arrival_ns: u64,
    stamps: StampMapper,
    last_frame_id: Option<u64>,
    /// The stream's failures (incomplete frames) and underruns (no free buffer) already
    /// reported.
    reported_losses: u64,
    fault: Option<Problem>,
    shared: Arc<Shared>,
    /// The newest offsets asked for, to the control thread.
    requests: Writer<(u32, u32)>,
    /// An abandoned camera's stream, to the control thread (before the stop), for it to
    /// drop: its finalisation writes to the camera too.
    abandoned: Sender<Option<aravis::Stream>>,
    control: Option<JoinHandle<()>>,
}

/// Where and when the lent buffer's frame was taken.
#[derive(Clone, Copy, Debug)]
struct FrameMeta {
    offset: (u32, u32),
    stride: usize,
    format: PixelFormat,
    t_mid_ns: u64,
}

/// Between the tick's thread and the control thread (and Aravis's heartbeat thread),
/// besides the mailboxes: nothing the tick could wait on (see `crate::shared`).
struct Shared {
    /// The stop flag, and the control thread's first failure.
    status: Status<Problem>,
    control_lost: AtomicBool,
}

fn feature(during: &'static str) -> impl FnOnce(aravis::glib::Error) -> Problem {
    move |e| Problem::Feature { during, message: e.message().to_string() }
}

/// Nanoseconds of the system (wall) clock, which Aravis stamps arrivals with.
fn realtime_ns() -> u64 {
    SystemTime::now().duration_since(UNIX_EPOCH).map_or(0, |d| u64::try_from(d.as_nanos()).unwrap_or(0))
}

impl GenicamCamera {
    /// Opens `config.device`, sets it up and starts acquiring. `clock` is the
    /// controller's clock (ns, monotonic): the one the runner ticks on, which frames are
    /// stamped on.
    pub fn open(
        config: &CameraConfig,
        clock: impl FnMut() -> u64 + Send + 'static,
    ) -> Result<Self, GenicamError> {
        let device = config.device.as_str().to_string();
        Self::open_inner(config, Box::new(clock)).map_err(|problem| GenicamError { device, problem })
    }

    fn open_inner(config: &CameraConfig, mut clock: Box<dyn FnMut() -> u64 + Send>) -> Result<Self, Problem> {
        validate(config)?;
        // Aravis's device list and interfaces are process-wide and not thread-safe: one
        // open at a time. Nothing guarded can be left half-done: a poisoned lock is fine.
        static OPENING: Mutex<()> = Mutex::new(());
        let _opening = OPENING.lock().unwrap_or_else(PoisonError::into_inner);
        let camera = aravis::Camera::new(Some(config.device.as_str()))
            .map_err(|e| Problem::Open { message: e.message().to_string() })?;
        // Whatever a previous session left running.
        camera.stop_acquisition().map_err(feature("stop the acquisition"))?;

        let available: Vec<String> = camera
            .dup_available_pixel_formats_as_strings()
            .map_err(feature("read PixelFormat"))?
            .into_iter()
            .map(|s| s.to_string())
            .collect();
        let wanted = config.pixel_format;
        let Some(name) = feature_names(wanted).iter().find(|n| available.iter().any(|a| a == *n)) else {
            return Err(Problem::PixelFormatUnavailable { wanted, available });
        };
        camera.set_pixel_format_from_string(name).map_err(feature("write PixelFormat"))?;

        if camera.is_exposure_auto_available().unwrap_or(false) {
            camera.set_exposure_time_auto(aravis::Auto::Off).map_err(feature("write ExposureAuto"))?;
        }
        camera.set_exposure_time(config.exposure_us).map_err(feature("write ExposureTime"))?;
        let exposure_us = camera.exposure_time().map_err(feature("read ExposureTime"))?;
        let frame_rate_hz = if camera.is_frame_rate_available().unwrap_or(false) {
            camera.set_frame_rate(config.frame_rate_hz).map_err(feature("write AcquisitionFrameRate"))?;
            camera.frame_rate().map_err(feature("read AcquisitionFrameRate"))?
        } else {
            config.frame_rate_hz
        };
        if !(frame_rate_hz.is_finite()
            && frame_rate_hz > 0.0
            && exposure_us.is_finite()
            && exposure_us >= 0.0)
        {
            return Err(Problem::Feature {
                during: "read AcquisitionFrameRate and ExposureTime",
                message: std::format!("{frame_rate_hz} Hz, {exposure_us} µs"),
            });
        }

        let (sw, sh) = camera.sensor_size().map_err(feature("read SensorWidth and SensorHeight"))?;
        let sensor = (u32::try_from(sw).unwrap_or(0), u32::try_from(sh).unwrap_or(0));
        let roi = config.roi;
        if roi.0 > sensor.0 || roi.1 > sensor.1 {
            return Err(Problem::RoiTooLarge { roi, sensor });
        }
        let (w, h) = (i32::try_from(roi.0).unwrap_or(i32::MAX), i32::try_from(roi.1).unwrap_or(i32::MAX));
        camera.set_region(0, 0, w, h).map_err(feature("write the region"))?;
        let (_, _, gw, gh) = camera.region().map_err(feature("read the region"))?;
        if (gw, gh) != (w, h) {
            let got = (u32::try_from(gw).unwrap_or(0), u32::try_from(gh).unwrap_or(0));
            return Err(Problem::RoiSizeRejected { roi, got });
        }
        let bayer = matches!(wanted, PixelFormat::Bayer8(_));
        let axis = |bounds: Result<(i32, i32), _>, inc: Result<i32, _>, side, len, name| {
            let bounds = bounds.map_err(feature(name))?;
            let inc = inc.map_err(feature(name))?;
            OffsetGrid::new((bounds.0.into(), bounds.1.into()), inc.into(), side, len, bayer)
                .ok_or(Problem::RoiTooLarge { roi: config.roi, sensor })
        };
        let grid = (
            axis(camera.x_offset_bounds(), camera.x_offset_increment(), sensor.0, roi.0, "read OffsetX")?,
            axis(camera.y_offset_bounds(), camera.y_offset_increment(), sensor.1, roi.1, "read OffsetY")?,
        );
        // Start in the middle of the sensor.
        let centre = Window { x: sensor.0 / 2, y: sensor.1 / 2, width: 0, height: 0 };
        let requested = place(centre, roi, grid);
        write_offsets(&camera, requested)?;

        camera
            .set_acquisition_mode(aravis::AcquisitionMode::Continuous)
            .map_err(feature("write AcquisitionMode"))?;
        let payload = camera.payload().map_err(feature("read PayloadSize"))?;
        let stream =
            camera.create_stream().map_err(|e| Problem::Stream { message: e.message().to_string() })?;
        let (pool, buffers) = Pool::allocate(config.buffers, payload as usize);
        for b in buffers {
            stream.push_buffer(b);
        }

        let shared = Arc::new(Shared { status: Status::new(), control_lost: AtomicBool::new(false) });
        if let Some(dev) = camera.device() {
            let shared = Arc::clone(&shared);
            // Emitted by Aravis's heartbeat thread.
            dev.connect_control_lost(move |_| shared.control_lost.store(true, Ordering::Release));
        }
        camera.start_acquisition().map_err(feature("start the acquisition"))?;
        let start_ns = clock();
        // The offsets just written: not a request.
        let (requests, request_out) = latest(requested);
        let (abandoned, leftovers) = channel();
        let control = {
            let shared = Arc::clone(&shared);
            std::thread::Builder::new()
                .name("genicam-control".into())
                .spawn(move || control_loop(camera, &shared, request_out, &leftovers))
                .map_err(|_| Problem::ControlThread)?
        };
        let period_ns = (1e9 / frame_rate_hz) as u64;
        let exposure_ns = (exposure_us * 1e3) as u64;
        Ok(Self {
            device: config.device.as_str().to_string(),
            clock,
            stream: Some(stream),
            pool,
            buffers: config.buffers,
            current: None,
            format: wanted,
            roi,
            sensor,
            grid,
            requested,
            exposure_ns,
            period_ns,
            watchdog_periods: config.watchdog_periods,
            deadline_ns: start_ns.saturating_add(u64::from(config.first_frame_timeout_ms) * 1_000_000),
            last_arrival_ns: start_ns,
            stamps: StampMapper::new(config.stamp),
            last_frame_id: None,
            reported_losses: 0,
            fault: None,
            shared,
            requests,
            abandoned,
            control: Some(control),
        })
    }

    /// The camera's address or name, as configured.
    pub fn device(&self) -> &str {
        &self.device
    }

    /// The RoI's (width, height), px.
    pub fn roi(&self) -> (u32, u32) {
        self.roi
    }

    /// The sensor's (width, height), px.
    pub fn sensor(&self) -> (u32, u32) {
        self.sensor
    }

    /// The offsets the RoI may take, x and y.
    pub fn grid(&self) -> (OffsetGrid, OffsetGrid) {
        self.grid
    }

    /// The offsets last requested (snapped), px: frames show them once the camera has
    /// taken them.
    pub fn requested_offset(&self) -> (u32, u32) {
        self.requested
    }

    /// The frame period the camera runs at, ns.
    pub fn frame_period_ns(&self) -> u64 {
        self.period_ns
    }

    /// The exposure the camera runs with, ns.
    pub fn exposure_ns(&self) -> u64 {
        self.exposure_ns
    }

    /// The camera's id (GVSP block id) of the frame the last `poll` returned.
    pub fn last_frame_id(&self) -> Option<u64> {
        self.last_frame_id
    }

    /// A buffer back into the stream's pool.
    fn push(&self, buffer: aravis::Buffer) {
        if let Some(s) = &self.stream {
            s.push_buffer(buffer);
        }
    }

    fn error(&self, problem: Problem) -> GenicamError {
        GenicamError { device: self.device.clone(), problem }
    }

    /// Latches `problem` and returns it as an error.
    fn fail(&mut self, problem: Problem) -> GenicamError {
        self.fault.get_or_insert(problem.clone());
        self.error(problem)
    }

    /// A fault latched, or one the control thread or Aravis reported since.
    fn check(&mut self) -> Result<(), GenicamError> {
        if let Some(p) = &self.fault {
            return Err(self.error(p.clone()));
        }
        // First: once it says the thread is gone, its error is visible.
        let thread_gone = ended(self.control.as_ref());
        let problem = if let Some(p) = self.shared.status.error() {
            p.clone()
        } else if self.shared.control_lost.load(Ordering::Acquire) {
            Problem::ControlLost
        } else if thread_gone {
            Problem::ControlThread
        } else {
            return Ok(());
        };
        Err(self.fail(problem))
    }

    /// The next complete frame's metadata, leaving its buffer in `self.current`.
    fn next(&mut self) -> Result<Option<FrameMeta>, Problem> {
        let now = (self.clock)();
        let wall = realtime_ns();
        // Bounded: at most the pool's buffers are waiting.
        for _ in 0..self.buffers {
            let Some(buffer) = self.stream.as_ref().and_then(|s| s.try_pop_buffer()) else { break };
            if buffer.status() != aravis::BufferStatus::Success {
                // Lost packets or a timeout: the stream counts it (`take_dropped`).
                self.push(buffer);
                continue;
            }
            let meta = self.inspect(&buffer, now, wall);
            match meta {
                Ok(meta) => {
                    self.current = Some((buffer, meta));
                    return Ok(Some(meta));
                }
                Err(p) => {
                    self.push(buffer);
                    return Err(p);
                }
            }
        }
        if now > self.deadline_ns {
            let silent_ms = now.saturating_sub(self.last_arrival_ns) / 1_000_000;
            return Err(Problem::NoFrames { periods: self.watchdog_periods, silent_ms });
        }
        Ok(None)
    }

    fn inspect(&mut self, buffer: &aravis::Buffer, now: u64, wall: u64) -> Result<FrameMeta, Problem> {
        if buffer.payload_type() != aravis::BufferPayloadType::Image {
            return Err(Problem::NotAnImage);
        }
        let (x, y, w, h) = buffer.image_region();
        let u = |v: i32| u32::try_from(v).unwrap_or(u32::MAX);
        let (offset, size) = ((u(x), u(y)), (u(w), u(h)));
        if size != self.roi {
            return Err(Problem::UnexpectedSize { got: size, roi: self.roi });
        }
        let pfnc = buffer.image_pixel_format().raw();
        let format = from_pfnc(pfnc, offset).ok_or(Problem::UnknownPixelFormat { pfnc })?;
        if format != self.format {
            return Err(Problem::WrongPixelFormat { got: format, wanted: self.format });
        }
        let data = self.pool.bytes(buffer).ok_or(Problem::ForeignBuffer)?;
        // GVSP and U3V images are packed: no row padding.
        let stride = format.row_bytes(size.0);
        Frame::new(data, size.0, size.1, stride, format, offset, self.sensor, 0)
            .map_err(Problem::BadFrame)?;

        // The arrival on the controller's clock: Aravis stamps it on the system clock.
        let system = buffer.system_timestamp();
        let age = if system == 0 { 0 } else { wall.saturating_sub(system).min(MAX_ARRIVAL_AGE_NS) };
        let arrival = now.saturating_sub(age);
        let t_mid_ns = self.stamps.mid_exposure(buffer.timestamp(), arrival, self.exposure_ns);
        self.last_arrival_ns = arrival;
        let watchdog = self.period_ns.saturating_mul(u64::from(self.watchdog_periods));
        self.deadline_ns = arrival.saturating_add(watchdog);
        self.last_frame_id = Some(buffer.frame_id());
        Ok(FrameMeta { offset, stride, format, t_mid_ns })
    }
}

fn validate(config: &CameraConfig) -> Result<(), Problem> {
    let bad = |field, must| Err(Problem::BadConfig { field, must });
    if !(config.exposure_us.is_finite() && config.exposure_us > 0.0) {
        return bad("exposure_us", "positive");
    }
    if !(config.frame_rate_hz.is_finite() && config.frame_rate_hz > 0.0) {
        return bad("frame_rate_hz", "positive");
    }
    if config.roi.0 == 0 || config.roi.1 == 0 {
        return bad("roi", "at least 1×1");
    }
    if config.buffers < 2 || config.buffers > 256 {
        return bad("buffers", "2 to 256");
    }
    if config.watchdog_periods == 0 {
        return bad("watchdog_periods", "at least 1");
    }
    Ok(())
}

fn write_offsets(camera: &aravis::Camera, (x, y): (u32, u32)) -> Result<(), Problem> {
    camera.set_integer("OffsetX", x.into()).map_err(feature("write OffsetX"))?;
    camera.set_integer("OffsetY", y.into()).map_err(feature("write OffsetY"))
}

/// The control thread: owns the camera's control channel from the start of the
/// acquisition (Aravis's feature access is not shared between threads), writes the newest
/// offsets asked for, stops the acquisition when told to: cleanly, or, if the camera was
/// abandoned (its stream then comes in `leftovers` before the stop), without a word to it.
fn control_loop(
    camera: aravis::Camera,
    shared: &Shared,
    mut requests: Reader<(u32, u32)>,
    leftovers: &Receiver<Option<aravis::Stream>>,
) {
    loop {
        if shared.status.stopping() {
            match leftovers.try_recv() {
                Ok(stream) => drop(stream),
                Err(_) => {
                    // Best effort: the camera may have gone meanwhile.
                    let _ = camera.stop_acquisition();
                }
            }
            return;
        }
        if let Some(&request) = requests.take() {
            if let Err(problem) = write_offsets(&camera, request) {
                shared.status.fail(problem);
            }
        } else {
            // Unparked by a request or the stop; a wake-up for nothing just looks again.
            std::thread::park_timeout(CONTROL_IDLE);
        }
    }
}

impl Drop for GenicamCamera {
    fn drop(&mut self) {
        // A camera that failed may not answer at all: every register access would wait
        // out Aravis's retries (seconds), the stream's and the device's finalisation too.
        // The control thread is then left to finish alone, with the stream.
        let abandon = self.fault.is_some();
        if let Some((b, _)) = self.current.take() {
            self.push(b);
        }
        if abandon {
            // Before the stop, which makes it visible to the control thread. A thread that
            // is gone has dropped its end: the stream is then finalised here.
            let _ = self.abandoned.send(self.stream.take());
        }
        self.shared.status.stop();
        if let Some(c) = self.control.take() {
            c.thread().unpark();
            if !abandon {
                // A panicked control thread has nothing left to clean up.
                let _ = c.join();
            }
        }
    }
}

impl ErrorType for GenicamCamera {
    type Error = GenicamError;
}

impl Camera for GenicamCamera {
    fn poll(&mut self) -> Result<Option<Frame<'_>>, GenicamError> {
        self.check()?;
        // The frame lent last time is done with: back to the stream.
        if let Some((b, _)) = self.current.take() {
            self.push(b);
        }
        if let Err(p) = self.next() {
            return Err(self.fail(p));
        }
        let Some((buffer, meta)) = &self.current else { return Ok(None) };
        // Checked in `inspect`: both succeed.
        let Some(data) = self.pool.bytes(buffer) else { return Ok(None) };
        let (w, h) = self.roi;
        Ok(Frame::new(data, w, h, meta.stride, meta.format, meta.offset, self.sensor, meta.t_mid_ns).ok())
    }

    fn request_window(&mut self, window: Window) -> Result<(), GenicamError> {
        self.check()?;
        let target = place(window, self.roi, self.grid);
        if target != self.requested {
            self.requested = target;
            self.requests.publish(target);
            if let Some(c) = &self.control {
                c.thread().unpark();
            }
        }
        Ok(())
    }

    fn take_dropped(&mut self) -> u32 {
        let (_, failures, underruns) = self.stream.as_ref().map_or((0, 0, 0), |s| s.statistics());
        let losses = failures.saturating_add(underruns);
        let new = losses.saturating_sub(self.reported_losses);
        self.reported_losses = losses;
        u32::try_from(new).unwrap_or(u32::MAX)
    }
}
