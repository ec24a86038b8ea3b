//! [`V4l2Camera`]: the hal's [`Camera`] on any [`FrameSource`], through a capture thread.
//!
//! The thread does the blocking dequeue and crops the requested window out of each buffer
//! straight into a lock-free triple buffer (`crate::shared`); `poll` lends out the newest.
//! Its three crop buffers (the thread's, the one in between, the one `poll` lent out) are
//! allocated at the start, RoI-sized, so nothing is allocated per frame, and neither side
//! ever waits for the other. Window requests go the other way through another one; the
//! counters are atomics, the thread's error is set once.

use core::time::Duration;
use std::string::{String, ToString};
use std::sync::Arc;
use std::sync::atomic::{AtomicU32, AtomicU64, Ordering};
use std::thread::JoinHandle;
use std::vec::Vec;

use firmware::vision::{Frame, Window};

use super::crop::{SensorLayout, crop_into, place_window};
use super::timing::{SequenceGaps, Watchdog, mid_exposure_ns};
use super::{Problem, V4l2Error};
use crate::shared::{Reader, Status, Writer, ended, latest};
use crate::{Camera, ErrorType};

/// `V4L2_BUF_FLAG_ERROR`: the buffer came back, but its data is corrupt.
const BUF_FLAG_ERROR: u32 = 0x0000_0040;
/// How long the capture thread waits for a buffer before it looks at its stop flag.
const WAIT: Duration = Duration::from_millis(50);

/// One dequeued buffer.
#[derive(Clone, Copy, Debug)]
pub struct RawFrame<'a> {
    /// The bytes the driver filled (`bytesused` of them).
    pub data: &'a [u8],
    /// How those bytes hold the pixels.
    pub layout: SensorLayout,
    /// Sensor pixel of the buffer's (0, 0): (0, 0) for full frames, the crop rectangle's
    /// corner under the selection API.
    pub origin: (u32, u32),
    /// The driver's frame counter.
    pub sequence: u32,
    /// The buffer's timestamp, ns.
    pub stamp_ns: u64,
    /// The buffer's `V4L2_BUF_FLAG_*` bits (clock, stamp source, error).
    pub flags: u32,
}

/// Where frames come from: a V4L2 stream, or a test double.
pub trait FrameSource {
    /// The device's name for errors (its path).
    fn device(&self) -> &str;
    /// The whole sensor: size and format of a full frame.
    fn sensor(&self) -> SensorLayout;
    /// Waits at most `timeout` for the next buffer; `Ok(None)` if none came. Errors name
    /// the device; a disconnected one is [`Problem::Disconnected`].
    fn next_frame(&mut self, timeout: Duration) -> Result<Option<RawFrame<'_>>, V4l2Error>;
    /// Buffers a crop move may still be behind (they were queued before it), or `None`
    /// if the source has no driver crop and frames are always full.
    fn crop_latency(&self) -> Option<u32> {
        None
    }
    /// Moves the driver's crop rectangle to `window` (only called if [`Self::crop_latency`]
    /// is `Some`).
    fn move_crop(&mut self, _window: Window) -> Result<(), V4l2Error> {
        Ok(())
    }
}

/// The capture's timing and RoI.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct CaptureSettings {
    /// RoI (width, height) handed to the firmware, px; clamped to the sensor.
    pub roi: (u32, u32),
    /// Exposure time, ns: moves buffer stamps to mid-exposure.
    pub exposure_ns: u64,
    /// Frame period, ns.
    pub period_ns: u64,
    /// Periods without a frame before `poll` fails (≥ 1).
    pub watchdog_periods: u32,
    /// Time allowed for the first frame, ns (stream start-up).
    pub first_frame_ns: u64,
}

/// A cropped frame and where and when it was taken.
#[derive(Clone)]
struct Captured {
    bytes: Vec<u8>,
    window: Window,
    t_mid_ns: u64,
}

/// What the capture thread and the camera share besides the mailboxes.
struct Shared {
    /// The stop flag, and why the capture thread stopped.
    status: Status<V4l2Error>,
    /// Frames that came from the device alive (good or withheld): the watchdog's count.
    arrived: AtomicU64,
    /// Lost since `take_dropped`: sequence gaps, corrupt buffers, frames replaced before
    /// `poll` took them.
    dropped: AtomicU32,
}

impl Shared {
    /// Adds `n` to the frames lost.
    fn count_dropped(&self, n: u32) {
        if n > 0 {
            // Never fails: the closure always has a value.
            let _ = self
                .dropped
                .fetch_update(Ordering::Relaxed, Ordering::Relaxed, |d| Some(d.saturating_add(n)));
        }
    }
}

/// A V4L2 camera (or any [`FrameSource`]) behind the hal's [`Camera`].
pub struct V4l2Camera {
    shared: Arc<Shared>,
    /// The newest cropped frame (from the capture thread); the one `poll` lent out last
    /// stays in it until the next `poll`.
    frames: Reader<Captured>,
    /// Where the next crops go (to the capture thread).
    windows: Writer<Window>,
    /// The window last requested, placed on the sensor.
    window: Window,
    thread: Option<JoinHandle<()>>,
    device: String,
    sensor: SensorLayout,
    roi: (u32, u32),
    clock: std::boxed::Box<dyn FnMut() -> u64 + Send>,
    watchdog: Watchdog,
}

impl V4l2Camera {
    /// Starts capturing from `source`: the RoI starts centred on the sensor. `clock` (ns,
    /// any monotonic clock) times the watchdog.
    pub fn start<S, C>(source: S, settings: CaptureSettings, mut clock: C) -> Result<Self, V4l2Error>
    where
        S: FrameSource + Send + 'static,
        C: FnMut() -> u64 + Send + 'static,
    {
        let device = source.device().to_string();
        let fail = |problem| V4l2Error { device: device.clone(), problem };
        let sensor = source.sensor();
        if settings.roi.0 == 0 || settings.roi.1 == 0 {
            return Err(fail(Problem::BadConfig { field: "roi" }));
        }
        if settings.period_ns == 0 {
            return Err(fail(Problem::BadConfig { field: "fps" }));
        }
        if settings.watchdog_periods == 0 {
            return Err(fail(Problem::BadConfig { field: "watchdog_periods" }));
        }
        let centre = Window { x: sensor.width / 2, y: sensor.height / 2, width: 0, height: 0 };
        let window = place_window(centre, settings.roi, (sensor.width, sensor.height), sensor.format);
        let shared = Arc::new(Shared {
            status: Status::new(),
            arrived: AtomicU64::new(0),
            dropped: AtomicU32::new(0),
        });
        // Every crop is of the RoI's size: buffers of that size never grow.
        let bytes = std::vec![0; sensor.format.row_bytes(window.width) * window.height as usize];
        let (frame_in, frames) = latest(Captured { bytes, window, t_mid_ns: 0 });
        let (windows, window_out) = latest(window);
        let thread_shared = Arc::clone(&shared);
        let exposure_ns = settings.exposure_ns;
        let thread = std::thread::Builder::new()
            .name("v4l2-capture".into())
            .spawn(move || capture(source, exposure_ns, window, &thread_shared, frame_in, window_out))
            .map_err(|_| fail(Problem::CaptureGone))?;
        let timeout = settings.period_ns.saturating_mul(u64::from(settings.watchdog_periods));
        let watchdog = Watchdog::new(clock(), timeout, settings.first_frame_ns.max(timeout));
        Ok(Self {
            shared,
            frames,
            windows,
            window,
            thread: Some(thread),
            device,
            sensor,
            roi: settings.roi,
            clock: std::boxed::Box::new(clock),
            watchdog,
        })
    }

    /// The video node's path.
    pub fn device(&self) -> &str {
        &self.device
    }

    /// The full sensor frame the device delivers.
    pub fn sensor(&self) -> SensorLayout {
        self.sensor
    }

    /// Where the next frames will be cropped.
    pub fn window(&self) -> Window {
        self.window
    }

    fn error(&self, problem: Problem) -> V4l2Error {
        V4l2Error { device: self.device.clone(), problem }
    }
}

/// The capture thread: dequeue, stamp, crop, publish, until stopped or an error (kept
/// for `poll`; the camera is then unusable until reopened).
fn capture<S: FrameSource>(
    mut source: S,
    exposure_ns: u64,
    mut window: Window,
    shared: &Shared,
    mut frames: Writer<Captured>,
    mut windows: Reader<Window>,
) {
    let device = source.device().to_string();
    let fail = |e: V4l2Error| shared.status.fail(e);
    let mut gaps = SequenceGaps::default();
    let mut driver_crop: Option<Window> = None;
    let mut withhold = 0u32;
    while !shared.status.stopping() {
        if let Some(&newest) = windows.take() {
            window = newest;
        }
        if let Some(latency) = source.crop_latency()
            && driver_crop != Some(window)
        {
            if let Err(e) = source.move_crop(window) {
                return fail(e);
            }
            driver_crop = Some(window);
            // Buffers queued before the move may hold the old rectangle.
            withhold = latency;
        }
        let raw = match source.next_frame(WAIT) {
            Ok(Some(raw)) => raw,
            Ok(None) => continue,
            Err(e) => return fail(e),
        };
        let lost = gaps.next(raw.sequence);
        let t_mid_ns = match mid_exposure_ns(raw.stamp_ns, raw.flags, exposure_ns) {
            Ok(t) => t,
            Err(problem) => return fail(V4l2Error { device, problem }),
        };
        if let Some(&newest) = windows.take() {
            window = newest;
        }
        let corrupt = raw.flags & BUF_FLAG_ERROR != 0;
        let withheld = withhold > 0;
        withhold = withhold.saturating_sub(1);
        // Cropped in place into the buffer to publish (what it held before is not needed).
        let frame = frames.buffer_mut();
        // The window in the buffer's own coordinates; a buffer not covering it is lost.
        let cropped = !corrupt
            && !withheld
            && window.x.checked_sub(raw.origin.0).zip(window.y.checked_sub(raw.origin.1)).is_some_and(
                |(x, y)| {
                    crop_into(raw.data, &raw.layout, Window { x, y, ..window }, &mut frame.bytes).is_ok()
                },
            );
        // Counted before the frame is published, so `poll` finding it sees them.
        shared.arrived.fetch_add(u64::from(!corrupt), Ordering::Relaxed);
        shared.count_dropped(lost.saturating_add(u32::from(!cropped && !withheld)));
        if cropped {
            (frame.window, frame.t_mid_ns) = (window, t_mid_ns);
            // Replaced before `poll` took it: lost to the firmware.
            if frames.publish_in_place() {
                shared.count_dropped(1);
            }
        }
    }
}

impl ErrorType for V4l2Camera {
    type Error = V4l2Error;
}

impl Camera for V4l2Camera {
    /// The newest frame cropped since the last call, if any; the capture thread's error
    /// (naming the device) once it has stopped, or the watchdog's when frames stop coming.
    fn poll(&mut self) -> Result<Option<Frame<'_>>, V4l2Error> {
        let gone = ended(self.thread.as_ref());
        if let Some(e) = self.shared.status.error() {
            return Err(e.clone());
        }
        if gone {
            return Err(self.error(Problem::CaptureGone));
        }
        // The frame lent out last is given back by this; `arrived` read after it counts
        // the new frame.
        let fresh = self.frames.take();
        let arrived = self.shared.arrived.load(Ordering::Relaxed);
        let now = (self.clock)();
        if let Err(silent_ns) = self.watchdog.check(arrived, now) {
            let problem = Problem::NoFrames { silent_ns };
            return Err(V4l2Error { device: self.device.clone(), problem });
        }
        let Some(c) = fresh else {
            return Ok(None);
        };
        let w = c.window;
        let format = self.sensor.format;
        let sensor = (self.sensor.width, self.sensor.height);
        Frame::new(
            &c.bytes,
            w.width,
            w.height,
            format.row_bytes(w.width),
            format,
            (w.x, w.y),
            sensor,
            c.t_mid_ns,
        )
        .map(Some)
        .map_err(|e| V4l2Error { device: self.device.clone(), problem: Problem::Frame(e) })
    }

    /// Places the fixed-size RoI centred on `window`, clamped to the sensor (x and width
    /// even for YUYV); the capture thread crops the next buffers there.
    fn request_window(&mut self, window: Window) -> Result<(), V4l2Error> {
        let placed =
            place_window(window, self.roi, (self.sensor.width, self.sensor.height), self.sensor.format);
        if let Some(e) = self.shared.status.error() {
            return Err(e.clone());
        }
        if placed != self.window {
            self.window = placed;
            self.windows.publish(placed);
        }
        Ok(())
    }

    fn take_dropped(&mut self) -> u32 {
        self.shared.dropped.swap(0, Ordering::Relaxed)
    }
}

impl Drop for V4l2Camera {
    /// Stops the capture thread; it notices within one buffer wait (50 ms; up to 2 s
    /// while a V4L2 stream is still starting).
    fn drop(&mut self) {
        self.shared.status.stop();
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}
