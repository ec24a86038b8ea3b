//! The V4L2 camera without a device: opening a missing node, and everything behind the
//! ioctl edge — crop, RoI placement, stamps, sequence gaps, the watchdog, the capture
//! slot — on synthetic buffers whose expected bytes and offsets are worked out by hand.
//!
//! Nothing here asserts on wall-clock time: the capture thread is synchronised through
//! the fake source's own counter, with generous limits only.
#![cfg(all(feature = "v4l2", target_os = "linux"))]

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, Sender, channel};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use firmware::vision::{PixelFormat, Window};
use hal::v4l2::{
    CaptureSettings, CropError, FrameSource, Problem, RawFrame, SensorLayout, SequenceGaps, V4l2Camera,
    V4l2Config, V4l2Error, Watchdog, crop_into, mid_exposure_ns, place_window, timeval_ns,
};
use hal::{Camera, Error as _, ErrorKind};

/// CLOCK_MONOTONIC, start of exposure: what uvcvideo sets.
const MONO_SOE: u32 = 0x2000 | 0x1_0000;
/// CLOCK_MONOTONIC, end of frame.
const MONO_EOF: u32 = 0x2000;
/// Copied from elsewhere (mem2mem): not a clock eyecatch can use.
const COPY: u32 = 0x4000;
const BUF_ERROR: u32 = 0x40;

fn win(x: u32, y: u32, width: u32, height: u32) -> Window {
    Window { x, y, width, height }
}

// ---- Opening -------------------------------------------------------------------------

#[test]
fn opening_a_missing_device_names_it() {
    let mut paths = vec!["/nonexistent/eyecatch/video9"];
    if !std::path::Path::new("/dev/video0").exists() {
        paths.push("/dev/video0");
    }
    for path in paths {
        let err = V4l2Camera::open(&V4l2Config::yuyv(path, 640, 480, 30, (64, 64))).err();
        let err = err.expect("no device there, yet it opened");
        assert_eq!(err, V4l2Error { device: path.into(), problem: Problem::NoDevice });
        assert_eq!(err.kind(), ErrorKind::Disconnected);
        let text = err.to_string();
        assert!(text.contains(path) && text.contains("no such device"), "{text}");
    }
}

#[test]
fn bad_settings_are_refused_before_the_device_is_touched() {
    let path = "/nonexistent/eyecatch/video9";
    let open = |f: &dyn Fn(&mut V4l2Config)| {
        let mut c = V4l2Config::yuyv(path, 640, 480, 30, (64, 64));
        f(&mut c);
        V4l2Camera::open(&c).err().map(|e| (e.device, e.problem))
    };
    let named = |problem| Some((path.to_string(), problem));
    assert_eq!(open(&|c| c.fourcc = *b"MJPG"), named(Problem::UnreadableFormat { fourcc: *b"MJPG" }));
    assert_eq!(open(&|c| c.buffers = 1), named(Problem::BadConfig { field: "buffers" }));
    assert_eq!(open(&|c| c.fps = 0), named(Problem::BadConfig { field: "fps" }));
    let nul = V4l2Camera::open(&V4l2Config::yuyv("/dev/vid\0eo0", 640, 480, 30, (64, 64))).err();
    assert_eq!(nul.map(|e| e.problem), Some(Problem::InvalidPath));
    // The format error lists what the device offers, by FourCC.
    let e = V4l2Error {
        device: "/dev/video3".into(),
        problem: Problem::FormatUnavailable { wanted: *b"YUYV", offered: vec![*b"MJPG", *b"H264"] },
    };
    assert_eq!(e.to_string(), "V4L2 camera /dev/video3: no YUYV format; it offers MJPG H264");
}

// ---- Crop ----------------------------------------------------------------------------

/// A frame whose byte at (row y, byte i) is `y * stride + i` (mod 256): every byte says
/// where it came from.
fn numbered(layout: &SensorLayout) -> Vec<u8> {
    (0..layout.frame_bytes()).map(|i| i as u8).collect()
}

#[test]
fn yuyv_crop_copies_whole_pixel_pairs_of_each_row() {
    // 8×3 YUYV: 16 bytes a row, padded to a stride of 20.
    let layout = SensorLayout { width: 8, height: 3, stride: 20, format: PixelFormat::Yuyv };
    let src = numbered(&layout);
    assert_eq!(src.len(), 56);
    let mut out = Vec::new();
    crop_into(&src, &layout, win(2, 1, 4, 2), &mut out).unwrap();
    // Row 1 starts at 20; pixel 2 at byte 4: bytes 24..32. Row 2: 44..52.
    assert_eq!(out, [24, 25, 26, 27, 28, 29, 30, 31, 44, 45, 46, 47, 48, 49, 50, 51]);
    // The last row need not carry its padding.
    crop_into(&src, &layout, win(6, 2, 2, 1), &mut out).unwrap();
    assert_eq!(out, [52, 53, 54, 55]);
    // A split pixel pair (odd x or width), a window past the edge, a short buffer.
    assert_eq!(crop_into(&src, &layout, win(1, 0, 4, 1), &mut out), Err(CropError::Outside));
    assert_eq!(crop_into(&src, &layout, win(0, 0, 3, 1), &mut out), Err(CropError::Outside));
    assert_eq!(crop_into(&src, &layout, win(6, 0, 4, 1), &mut out), Err(CropError::Outside));
    assert_eq!(crop_into(&src, &layout, win(0, 2, 2, 2), &mut out), Err(CropError::Outside));
    assert_eq!(
        crop_into(&src[..50], &layout, win(4, 2, 4, 1), &mut out),
        Err(CropError::Short { len: 50, needed: 56 })
    );
}

#[test]
fn rgb_and_bayer_crops_take_odd_offsets() {
    let layout = SensorLayout::packed(5, 3, PixelFormat::Rgb8);
    let src = numbered(&layout);
    let mut out = Vec::new();
    crop_into(&src, &layout, win(3, 1, 2, 2), &mut out).unwrap();
    // Rows of 15 bytes; pixel 3 at byte 9.
    assert_eq!(out, [24, 25, 26, 27, 28, 29, 39, 40, 41, 42, 43, 44]);
    let bayer = SensorLayout::packed(4, 4, PixelFormat::Bayer8(firmware::vision::BayerPattern::Rggb));
    crop_into(&numbered(&bayer), &bayer, win(1, 1, 3, 1), &mut out).unwrap();
    assert_eq!(out, [5, 6, 7]);
}

// ---- RoI placement -------------------------------------------------------------------

#[test]
fn the_roi_is_centred_clamped_and_even_for_yuyv() {
    let sensor = (640, 480);
    let yuyv = |w, roi| place_window(w, roi, sensor, PixelFormat::Yuyv);
    // Centre (110, 105): 110 − 32 = 78, 105 − 24 = 81.
    assert_eq!(yuyv(win(100, 100, 20, 10), (64, 48)), win(78, 81, 64, 48));
    // Centre 111 → x 79, rounded down to even; RGB keeps it.
    assert_eq!(yuyv(win(101, 100, 20, 10), (64, 48)), win(78, 81, 64, 48));
    assert_eq!(place_window(win(101, 100, 20, 10), (64, 48), sensor, PixelFormat::Rgb8), win(79, 81, 64, 48));
    // Centre 110.5 (odd width 21) rounds towards the top left: x = 78.
    assert_eq!(place_window(win(100, 100, 21, 10), (64, 48), sensor, PixelFormat::Rgb8).x, 78);
    // Past the edges: shifted inside.
    assert_eq!(yuyv(win(0, 0, 0, 0), (64, 48)), win(0, 0, 64, 48));
    assert_eq!(yuyv(win(639, 479, 1, 1), (64, 48)), win(576, 432, 64, 48));
    assert_eq!(yuyv(win(600, 10, 100, 4), (64, 48)), win(576, 0, 64, 48));
    // An odd RoI width loses a column for YUYV; an RoI larger than the sensor is the sensor.
    // Centre 320 − 31 = 289, down to even: 288 (centre 319; 290 would be as near).
    assert_eq!(yuyv(win(320, 240, 0, 0), (63, 48)), win(288, 216, 62, 48));
    assert_eq!(yuyv(win(10, 10, 4, 4), (1000, 1000)), win(0, 0, 640, 480));
}

// ---- Stamps, gaps, watchdog ----------------------------------------------------------

#[test]
fn stamps_move_to_mid_exposure_on_the_monotonic_clock_only() {
    assert_eq!(timeval_ns(1, 500_000), Some(1_500_000_000));
    assert_eq!(timeval_ns(3, 7), Some(3_000_007_000));
    assert_eq!(timeval_ns(-1, 0), None);
    assert_eq!(timeval_ns(1, 1_000_000), None);
    // 1 ms exposure: half of it after a start-of-exposure stamp, before an end-of-frame one.
    assert_eq!(mid_exposure_ns(2_000_000_000, MONO_SOE, 1_000_000), Ok(2_000_500_000));
    assert_eq!(mid_exposure_ns(2_000_000_000, MONO_EOF, 1_000_000), Ok(1_999_500_000));
    assert_eq!(
        mid_exposure_ns(2_000_000_000, COPY, 1_000_000),
        Err(Problem::ClockNotMonotonic { flags: COPY })
    );
    assert_eq!(mid_exposure_ns(2_000_000_000, 0, 1_000_000), Err(Problem::ClockNotMonotonic { flags: 0 }));
}

#[test]
fn sequence_gaps_count_lost_frames_across_the_wrap() {
    let mut g = SequenceGaps::default();
    let gaps: Vec<u32> = [5, 6, 9, u32::MAX - 1, u32::MAX, 1, 0, 3].iter().map(|&s| g.next(s)).collect();
    // 6 → 9 loses 7 and 8; 9 → MAX−1 is a step back by 11 (a restart), not 2³² − 11 lost;
    // MAX → 1 wraps past 0 (1 lost); 1 → 0 goes back; 0 → 3 loses 1 and 2.
    assert_eq!(gaps, [0, 0, 2, 0, 0, 1, 0, 2]);
}

#[test]
fn the_watchdog_allows_a_slow_start_then_the_period_bound() {
    let mut w = Watchdog::new(1000, 10, 100);
    assert_eq!(w.check(0, 1100), Ok(()));
    assert_eq!(w.check(0, 1101), Err(101));
    assert_eq!(w.check(1, 1200), Ok(()));
    assert_eq!(w.check(1, 1210), Ok(()));
    assert_eq!(w.check(1, 1211), Err(11));
    assert_eq!(w.check(2, 1300), Ok(()));
}

// ---- The camera on a fake source -----------------------------------------------------

enum Event {
    Frame { data: Vec<u8>, sequence: u32, stamp_ns: u64, flags: u32 },
    Fail(Problem),
}

/// Frames from a channel; `served` counts calls after a returned frame, i.e. frames the
/// capture thread has finished with.
struct Fake {
    events: Receiver<Event>,
    sensor: SensorLayout,
    held: Vec<u8>,
    returned: bool,
    served: Arc<AtomicU64>,
}

impl FrameSource for Fake {
    fn device(&self) -> &str {
        "/dev/fake7"
    }
    fn sensor(&self) -> SensorLayout {
        self.sensor
    }
    fn next_frame(&mut self, timeout: Duration) -> Result<Option<RawFrame<'_>>, V4l2Error> {
        if std::mem::take(&mut self.returned) {
            self.served.fetch_add(1, Ordering::SeqCst);
        }
        match self.events.recv_timeout(timeout) {
            Ok(Event::Frame { data, sequence, stamp_ns, flags }) => {
                self.held = data;
                self.returned = true;
                Ok(Some(RawFrame {
                    data: &self.held,
                    layout: self.sensor,
                    origin: (0, 0),
                    sequence,
                    stamp_ns,
                    flags,
                }))
            }
            Ok(Event::Fail(problem)) => Err(V4l2Error { device: "/dev/fake7".into(), problem }),
            Err(_) => Ok(None),
        }
    }
}

struct Rig {
    camera: V4l2Camera,
    events: Sender<Event>,
    served: Arc<AtomicU64>,
    now: Arc<AtomicU64>,
    sent: Mutex<u64>,
}

/// A 16×8 YUYV sensor, an RoI of 4×2, 1 ms exposure, 10 ms period, 3 periods' watchdog.
fn rig() -> Rig {
    let sensor = SensorLayout::packed(16, 8, PixelFormat::Yuyv);
    let (tx, rx) = channel();
    let served = Arc::new(AtomicU64::new(0));
    let now = Arc::new(AtomicU64::new(0));
    let fake = Fake { events: rx, sensor, held: Vec::new(), returned: false, served: Arc::clone(&served) };
    let settings = CaptureSettings {
        roi: (4, 2),
        exposure_ns: 1_000_000,
        period_ns: 10_000_000,
        watchdog_periods: 3,
        first_frame_ns: 1_000_000_000,
    };
    let clock_now = Arc::clone(&now);
    let camera = V4l2Camera::start(fake, settings, move || clock_now.load(Ordering::SeqCst)).unwrap();
    Rig { camera, events: tx, served, now, sent: Mutex::new(0) }
}

impl Rig {
    /// Sends frames and waits until the capture thread is done with all of them.
    fn feed(&self, frames: &[(u8, u32, u32)]) {
        let mut sent = self.sent.lock().unwrap();
        for &(fill, sequence, flags) in frames {
            let data = (0..256u32).map(|i| fill.wrapping_add(i as u8)).collect();
            let stamp_ns = 1_000_000_000 + u64::from(sequence) * 10_000_000;
            self.events.send(Event::Frame { data, sequence, stamp_ns, flags }).unwrap();
            *sent += 1;
        }
        // One more call than frames means the last one was published.
        let deadline = Instant::now() + Duration::from_secs(10);
        while self.served.load(Ordering::SeqCst) < *sent {
            assert!(Instant::now() < deadline, "the capture thread did not take the frames");
            std::thread::sleep(Duration::from_millis(1));
        }
    }

    fn poll_until_err(&mut self) -> V4l2Error {
        let deadline = Instant::now() + Duration::from_secs(10);
        loop {
            if let Err(e) = self.camera.poll() {
                return e;
            }
            assert!(Instant::now() < deadline, "no error came");
            std::thread::sleep(Duration::from_millis(1));
        }
    }
}

#[test]
fn frames_are_the_requested_crop_at_mid_exposure() {
    let mut r = rig();
    assert_eq!(r.camera.poll().unwrap(), None);
    // Starts centred: centre (8, 4) → (6, 3).
    assert_eq!(r.camera.window(), win(6, 3, 4, 2));
    r.feed(&[(0, 10, MONO_SOE)]);
    {
        let f = r.camera.poll().unwrap().expect("a frame");
        assert_eq!((f.width(), f.height(), f.offset(), f.format()), (4, 2, (6, 3), PixelFormat::Yuyv));
        // Rows of 32 bytes: row 3 from byte 96 + 12, row 4 from 128 + 12.
        assert_eq!(f.row(0), [108, 109, 110, 111, 112, 113, 114, 115]);
        assert_eq!(f.row(1), [140, 141, 142, 143, 144, 145, 146, 147]);
        // Stamp 1.1 s at start of exposure, + 0.5 ms.
        assert_eq!(f.t_mid_exposure_ns(), 1_100_500_000);
    }
    // Nothing new: None, not the same frame again.
    assert_eq!(r.camera.poll().unwrap(), None);
    // Centre (15, 1) → x 13, clamped to 12; y −0 → 0.
    r.camera.request_window(win(14, 0, 2, 2)).unwrap();
    assert_eq!(r.camera.window(), win(12, 0, 4, 2));
    r.feed(&[(1, 11, MONO_EOF)]);
    let f = r.camera.poll().unwrap().expect("a frame");
    assert_eq!(f.offset(), (12, 0));
    assert_eq!(f.row(0), [25, 26, 27, 28, 29, 30, 31, 32]);
    assert_eq!(f.row(1), [57, 58, 59, 60, 61, 62, 63, 64]);
    assert_eq!(f.t_mid_exposure_ns(), 1_109_500_000);
    assert_eq!(r.camera.take_dropped(), 0);
}

#[test]
fn the_newest_frame_wins_and_losses_are_counted() {
    let mut r = rig();
    // 1, 2, then 5 (3 and 4 lost in the driver), a corrupt 6, and 7: of the four good
    // frames only the newest reaches `poll`, three were replaced before it.
    r.feed(&[
        (0, 1, MONO_SOE),
        (0, 2, MONO_SOE),
        (0, 5, MONO_SOE),
        (0, 6, MONO_SOE | BUF_ERROR),
        (9, 7, MONO_SOE),
    ]);
    let f = r.camera.poll().unwrap().expect("a frame");
    assert_eq!(f.t_mid_exposure_ns(), 1_070_500_000);
    assert_eq!(f.row(0)[0], 9 + 108);
    assert_eq!(r.camera.take_dropped(), 2 + 1 + 3);
    assert_eq!(r.camera.take_dropped(), 0);
    assert_eq!(r.camera.poll().unwrap(), None);
}

#[test]
fn a_disconnect_is_an_error_naming_the_device() {
    let mut r = rig();
    r.feed(&[(0, 1, MONO_SOE)]);
    r.events.send(Event::Fail(Problem::Disconnected)).unwrap();
    let e = r.poll_until_err();
    assert_eq!(e, V4l2Error { device: "/dev/fake7".into(), problem: Problem::Disconnected });
    assert_eq!(e.kind(), ErrorKind::Disconnected);
    assert_eq!(e.to_string(), "V4L2 camera /dev/fake7: device disconnected");
    // It stays failed, and the RoI request says so too.
    assert!(r.camera.poll().is_err());
    assert_eq!(
        r.camera.request_window(win(0, 0, 2, 2)).err().map(|e| e.problem),
        Some(Problem::Disconnected)
    );
}

#[test]
fn stamps_on_another_clock_stop_the_camera() {
    let mut r = rig();
    r.events.send(Event::Frame { data: vec![0; 256], sequence: 0, stamp_ns: 5, flags: COPY }).unwrap();
    let e = r.poll_until_err();
    assert_eq!(e.kind(), ErrorKind::InvalidData);
    assert_eq!(e.problem, Problem::ClockNotMonotonic { flags: COPY });
}

#[test]
fn the_watchdog_fails_the_camera_when_frames_stop() {
    let mut r = rig();
    // The first frame may take up to 1 s.
    r.now.store(1_000_000_000, Ordering::SeqCst);
    assert_eq!(r.camera.poll().unwrap(), None);
    r.now.store(1_000_000_001, Ordering::SeqCst);
    assert_eq!(
        r.camera.poll().err().map(|e| e.problem),
        Some(Problem::NoFrames { silent_ns: 1_000_000_001 })
    );
    // A frame resets it; then 3 periods (30 ms) are allowed.
    r.feed(&[(0, 1, MONO_SOE)]);
    assert!(r.camera.poll().unwrap().is_some());
    r.now.store(1_030_000_001, Ordering::SeqCst);
    assert_eq!(r.camera.poll().unwrap(), None);
    r.now.store(1_030_000_002, Ordering::SeqCst);
    let e = r.camera.poll().expect_err("the watchdog");
    assert_eq!(e.kind(), ErrorKind::Timeout);
    assert_eq!((e.device.as_str(), e.problem), ("/dev/fake7", Problem::NoFrames { silent_ns: 30_000_001 }));
}
