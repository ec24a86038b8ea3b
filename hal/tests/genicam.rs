//! The GenICam camera against Aravis's fake GigE Vision camera (`arv-fake-gv-camera-0.8`,
//! Debian / Ubuntu package `aravis-tools`), on 127.0.0.1: real GVCP control and GVSP
//! streaming over the loopback interface.
#![cfg(feature = "aravis")]

mod fake_camera;

use std::convert::Infallible;
use std::time::{Duration, Instant};

use fake_camera::{ADDRESS, FakeCamera, SENSOR, WATCHDOG_PERIODS as WATCHDOG};
use hal::firmware::catcher::{ArmCommand, ArmState, Catcher, CatcherConfig, Inputs, Joints, Outputs, Phase};
use hal::firmware::hand::{HandCommand, HandState};
use hal::firmware::robot::HOME;
use hal::firmware::supervisor::Fault;
use hal::firmware::vision::{BayerPattern, PixelFormat, Window};
use hal::genicam::{CameraConfig, CameraId, GenicamCamera, GenicamError, Problem};
use hal::{Arm, Camera, Clock, Device, Error as _, ErrorKind, ErrorType, Hand, Runner, TickSink};

/// The controller's clock: ns since `origin`.
fn clock(origin: Instant) -> impl FnMut() -> u64 + Send + 'static {
    move || origin.elapsed().as_nanos() as u64
}

fn config(roi: (u32, u32)) -> CameraConfig {
    CameraConfig {
        pixel_format: PixelFormat::Bayer8(BayerPattern::Rggb),
        exposure_us: 1000.0,
        frame_rate_hz: 200.0,
        watchdog_periods: WATCHDOG,
        ..CameraConfig::new(CameraId::Address(ADDRESS.into()), roi)
    }
}

/// Opens the fake camera (it answers already: [`FakeCamera::start`] waited for it).
fn open(config: &CameraConfig, origin: Instant) -> GenicamCamera {
    GenicamCamera::open(config, clock(origin)).unwrap_or_else(|e| panic!("cannot open the fake camera: {e}"))
}

/// What a test keeps of a frame.
#[derive(Clone, Copy, Debug)]
struct Seen {
    size: (u32, u32),
    offset: (u32, u32),
    format: PixelFormat,
    t_mid_ns: u64,
    polled_ns: u64,
    id: u64,
    /// Every row has its bytes.
    rows: bool,
}

/// Polls every millisecond until `n` frames came (at most `max_polls` polls).
fn grab(camera: &mut GenicamCamera, origin: Instant, n: usize, max_polls: u32) -> Vec<Seen> {
    let mut seen = Vec::new();
    for _ in 0..max_polls {
        let polled_ns = origin.elapsed().as_nanos() as u64;
        let frame = camera.poll().unwrap_or_else(|e| panic!("{e}"));
        if let Some(f) = frame {
            // Every row is there (the view checked its buffer).
            let rows = (0..f.height()).all(|y| f.row(y).len() == f.width() as usize);
            let (size, offset, format, t_mid_ns) =
                ((f.width(), f.height()), f.offset(), f.format(), f.t_mid_exposure_ns());
            let id = camera.last_frame_id().expect("a frame has an id");
            seen.push(Seen { size, offset, format, t_mid_ns, polled_ns, id, rows });
            if seen.len() == n {
                return seen;
            }
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    panic!("only {} frames of {n} in {max_polls} polls", seen.len());
}

#[test]
fn frames_of_a_moving_roi_carry_their_offsets_and_increasing_stamps() {
    let _fake = FakeCamera::start();
    let origin = Instant::now();
    let mut camera = open(&config((150, 150)), origin);
    // The fake camera's own report.
    assert_eq!((camera.roi(), camera.sensor()), ((150, 150), SENSOR));
    assert_eq!(camera.frame_period_ns(), 5_000_000, "200 Hz");
    // Increment 1, doubled for the Bayer mosaic; the RoI stays on the sensor.
    let (gx, gy) = camera.grid();
    assert_eq!((gx.inc, gx.max, gy.inc, gy.max), (2, 1898, 2, 1898));
    // Starts centred: 1024 - 75 = 949, snapped to even.
    let start = (950, 950);
    assert_eq!(camera.requested_offset(), start);

    let t0 = Instant::now();
    let mut frames = grab(&mut camera, origin, 30, 5_000);
    assert!(frames.iter().all(|s| s.offset == start), "{:?}", frames.last());

    // Moves: a small window at odd coordinates (centre (1020.5, 320.5) → 945.5, 245.5,
    // snapped to even), a full-width search stripe (only its centre is served), a window
    // past the bottom-right corner (clamped).
    let moves = [
        (Window { x: 1000, y: 300, width: 41, height: 41 }, (946, 246)),
        (Window { x: 0, y: 0, width: 2048, height: 200 }, (950, 26)),
        (Window { x: 2040, y: 2040, width: 8, height: 8 }, (1898, 1898)),
    ];
    for (window, want) in moves {
        let before = frames.last().unwrap().offset;
        camera.request_window(window).unwrap();
        assert_eq!(camera.requested_offset(), want, "{window:?}");
        let next = grab(&mut camera, origin, 30, 5_000);
        // X is written before Y: a frame may show the new x with the old y, nothing else.
        let allowed = [before, (want.0, before.1), want];
        for s in &next {
            assert!(
                allowed.contains(&s.offset),
                "{window:?}: a frame at {:?}, allowed {allowed:?}",
                s.offset
            );
        }
        let first = next.iter().position(|s| s.offset == want);
        let first =
            first.unwrap_or_else(|| panic!("{window:?}: never captured at {want:?}: {:?}", next.last()));
        // Taken within a few frames (two register writes), and kept.
        assert!(first <= 10, "{window:?}: {first} frames before the move showed");
        assert!(next[first..].iter().all(|s| s.offset == want), "{window:?}");
        frames.extend(next);
    }
    let elapsed = t0.elapsed();

    assert_eq!(frames.len(), 120);
    for s in &frames {
        assert_eq!(s.size, (150, 150));
        // The fake camera keeps its mosaic label at every (even) offset: always RGGB.
        assert_eq!(s.format, PixelFormat::Bayer8(BayerPattern::Rggb));
        assert!(s.rows, "frame {}: rows missing", s.id);
        // Exposed before it was polled, and not long before (loopback: a few ms).
        assert!(s.t_mid_ns < s.polled_ns, "frame {}: mid-exposure after the poll", s.id);
        assert!(
            s.polled_ns - s.t_mid_ns < 100_000_000,
            "frame {}: {} ns old",
            s.id,
            s.polled_ns - s.t_mid_ns
        );
    }
    // GVSP block ids are 16 bits (the fake starts near 65000): they wrap to 1.
    let step = |a: u64, b: u64| if b > a { b - a } else { b + 65535 - a };
    let mut one_period = Vec::new();
    for p in frames.windows(2) {
        assert!(p[1].t_mid_ns > p[0].t_mid_ns, "stamps not increasing: {:?} then {:?}", p[0], p[1]);
        assert!(step(p[0].id, p[1].id) < 100, "frame ids {} then {}", p[0].id, p[1].id);
        if step(p[0].id, p[1].id) == 1 {
            one_period.push(p[1].t_mid_ns - p[0].t_mid_ns);
        }
    }
    // Consecutive frames' stamps are a frame period apart (the camera's clock, mapped).
    one_period.sort();
    let period = one_period[one_period.len() / 2];
    assert!(one_period.len() > 90, "{} consecutive pairs", one_period.len());
    assert!(period.abs_diff(5_000_000) < 500_000, "median frame period from the stamps: {period} ns");
    let dropped = camera.take_dropped();
    eprintln!("120 frames in {elapsed:?}, {dropped} dropped, median period {period} ns");
    assert!(elapsed < Duration::from_secs(10), "{elapsed:?}");
}

/// Arm, hand and clock for a runner on real time: the arm holds still at home.
struct Rest {
    origin: Instant,
}

impl Rest {
    fn now(&self) -> u64 {
        self.origin.elapsed().as_nanos() as u64
    }
}

impl ErrorType for Rest {
    type Error = Infallible;
}

impl Arm for Rest {
    fn read(&mut self) -> Result<Option<ArmState>, Infallible> {
        Ok(Some(ArmState { stamp_ns: self.now(), q: Joints::from(HOME), qdot: Default::default() }))
    }
    fn send(&mut self, _: &ArmCommand) -> Result<(), Infallible> {
        Ok(())
    }
}

impl Hand for Rest {
    fn read(&mut self) -> Result<Option<HandState>, Infallible> {
        Ok(None)
    }
    fn send(&mut self, _: &HandCommand) -> Result<(), Infallible> {
        Ok(())
    }
}

impl Clock for Rest {
    fn now_ns(&mut self) -> u64 {
        self.now()
    }
    fn wait_until(&mut self, t_ns: u64) -> Result<(), Infallible> {
        std::thread::sleep(Duration::from_nanos(t_ns.saturating_sub(self.now())));
        Ok(())
    }
}

/// Counts the ticks that had a frame.
#[derive(Default)]
struct Frames(u32);

impl TickSink for Frames {
    fn record(&mut self, inputs: &Inputs<'_>, _: &Outputs) {
        self.0 += u32::from(inputs.frame.is_some());
    }
}

#[test]
fn a_killed_camera_is_an_error_naming_it_within_bounded_ticks_and_the_firmware_stops() {
    let mut fake = FakeCamera::start();
    let origin = Instant::now();
    let camera = open(&config((150, 150)), origin);
    let catcher = Catcher::new(&CatcherConfig::default()).unwrap();
    let rest = || Rest { origin };
    let mut runner = Runner::new(camera, rest(), rest(), rest(), catcher);
    // Ticks until 40 frames came: 200 ticks (0.4 s at 200 Hz) on an idle machine, more
    // where a loaded one slows the fake camera. The limit, 10 s, only stops a broken test.
    let mut frames = Frames::default();
    let mut ticks = 0;
    while frames.0 < 40 && ticks < 5_000 && runner.failure().is_none() {
        runner.step_into(&mut frames);
        ticks += 1;
    }
    if let Some(f) = runner.failure() {
        panic!("{f:?} before the kill: {:?}", runner.camera.poll().err());
    }
    assert_eq!(frames.0, 40, "{} frames in {ticks} ticks", frames.0);
    // A tick a whole period late (a loaded machine) stops the arm too; otherwise it runs.
    if runner.overruns() == 0 {
        assert_ne!(runner.catcher().phase(), Phase::SafeStop, "stopped before the camera went");
    }

    fake.kill();
    // The watchdog: 40 periods of 5 ms, 100 ticks of 2 ms; the bound leaves 100 ms more for
    // a slow machine.
    let bound = WATCHDOG * 5 / 2 + 50;
    let mut ticks = 0;
    let out = loop {
        let out = runner.step();
        ticks += 1;
        if runner.failure().is_some() || ticks == 4 * bound {
            break out;
        }
    };
    let failure = runner.failure().expect("no failure in 4 bounds' ticks after the kill");
    // The watchdog's timeout, before Aravis's heartbeat would say it is gone.
    assert_eq!((failure.device, failure.kind), (Device::Camera, ErrorKind::Timeout));
    assert!(ticks <= bound, "the camera failed {ticks} ticks after the kill");
    assert_eq!(out.phase, Phase::SafeStop);
    // An overrun on a loaded machine may have come first; otherwise the device fault.
    if runner.overruns() == 0 {
        assert_eq!(out.fault, Some(Fault::Device));
    }
    // The error, latched: names the camera and the problem.
    let e: GenicamError = runner.camera.poll().unwrap_err();
    assert_eq!(e.device, ADDRESS);
    assert!(matches!(e.problem, Problem::NoFrames { periods: WATCHDOG, .. }), "{e}");
    let text = e.to_string();
    assert!(
        text.contains("GenICam camera 127.0.0.1")
            && text.contains(&format!("no frame for {WATCHDOG} frame periods")),
        "{text}"
    );
    assert_eq!(runner.camera.request_window(Window { x: 0, y: 0, width: 1, height: 1 }), Err(e));
    // Dropping a camera that is gone does not wait for it (Aravis's retries take seconds).
    let t = Instant::now();
    drop(runner);
    assert!(t.elapsed() < Duration::from_millis(500), "dropping took {:?}", t.elapsed());
}

#[test]
fn a_camera_that_is_not_there_is_named() {
    // Nothing listens on 127.0.0.3 (the fake camera binds 127.0.0.1 only).
    let absent = CameraConfig { device: CameraId::Address("127.0.0.3".into()), ..config((150, 150)) };
    let e = GenicamCamera::open(&absent, clock(Instant::now())).err().expect("opened a camera at 127.0.0.3");
    assert_eq!(e.device, "127.0.0.3");
    assert!(matches!(e.problem, Problem::Open { .. }), "{e}");
    assert_eq!(e.kind(), ErrorKind::Disconnected);
    assert!(e.to_string().starts_with("GenICam camera 127.0.0.3: cannot open"), "{e}");
    // A bad configuration is refused before any camera is looked for.
    let e = GenicamCamera::open(&CameraConfig { buffers: 1, ..config((150, 150)) }, clock(Instant::now()))
        .err()
        .expect("one buffer accepted");
    assert_eq!(e.problem, Problem::BadConfig { field: "buffers", must: "2 to 256" });
    assert_eq!(e.kind(), ErrorKind::Other);
}

#[test]
fn the_camera_refuses_a_roi_larger_than_its_sensor_and_a_format_it_lacks() {
    let _fake = FakeCamera::start();
    let origin = Instant::now();
    let e = GenicamCamera::open(&config((4000, 150)), clock(origin)).err().expect("a 4000 px RoI");
    assert_eq!(e.problem, Problem::RoiTooLarge { roi: (4000, 150), sensor: SENSOR }, "{e}");
    // The fake camera has Bayer, Mono and RGB8, no YUV 4:2:2.
    let yuyv = CameraConfig { pixel_format: PixelFormat::Yuyv, ..config((150, 150)) };
    let e = GenicamCamera::open(&yuyv, clock(origin)).err().expect("YUYV from the fake camera");
    match &e.problem {
        Problem::PixelFormatUnavailable { wanted: PixelFormat::Yuyv, available } => {
            assert!(
                available.iter().any(|a| a == "BayerRG8") && available.iter().any(|a| a == "RGB8"),
                "{e}"
            );
        }
        _ => panic!("{e}"),
    }
    // RGB8 works: 3 bytes a pixel, any offset.
    let rgb = CameraConfig { pixel_format: PixelFormat::Rgb8, ..config((150, 100)) };
    let mut camera = open(&rgb, origin);
    assert_eq!(camera.grid().0.inc, 1, "no Bayer phase to keep");
    camera.request_window(Window { x: 201, y: 0, width: 1, height: 1 }).unwrap();
    assert_eq!(camera.requested_offset(), (126, 0));
    let frames = grab(&mut camera, origin, 20, 5_000);
    assert!(frames.iter().all(|s| s.size == (150, 100) && s.format == PixelFormat::Rgb8));
    assert_eq!(frames.last().unwrap().offset, (126, 0));
}
