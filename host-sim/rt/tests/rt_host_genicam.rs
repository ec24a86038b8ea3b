//! `eyecatch-rt --config robot.toml` with a GenICam camera: Aravis's fake GigE Vision
//! camera (`arv-fake-gv-camera-0.8`, Debian / Ubuntu package `aravis-tools`) on
//! 127.0.0.1, simulated CiA 402 drives, no hand. A run records the fake camera's frames
//! into a log that replays bit for bit; a camera killed mid-run is the firmware's safe
//! stop, and the report names it.
#![cfg(feature = "genicam")]

#[path = "../../cli/tests/common/mod.rs"]
mod common;
#[path = "../../../hal/tests/fake_camera/mod.rs"]
mod fake_camera;
mod robot_run;

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use common::TempDir;
use fake_camera::{ADDRESS, FakeCamera, SENSOR, WATCHDOG_PERIODS as WATCHDOG};
use firmware::catcher::Phase;
use firmware::vision::{BayerPattern, PixelFormat};
use robot_run::{Running, SIMULATED_ARM, assert_outcome, assert_replays, device_errors, eyecatch_rt, report};

/// The frame rate asked of it (the robot file's default), Hz.
const FRAME_RATE_HZ: u64 = 200;
/// The RoI (the robot file's default), px.
const ROI: u32 = 150;
/// The camera's watchdog, frame periods, where losing the camera is not the test: 0.5 s.
const WATCHDOG_LONG: u32 = 100;

/// A robot file on the fake camera (and the firmware config it names) in `dir`.
fn robot_file(dir: &TempDir, watchdog_periods: u32) -> PathBuf {
    // The firmware's camera is the fake camera's sensor, principal point at its centre;
    // every other field takes the firmware's defaults (its RoI is the camera's, 150 px).
    let firmware = format!(
        "[camera]\nwidth_px = {w}\nheight_px = {h}\ncx_px = {cx}\ncy_px = {cy}\n",
        w = SENSOR.0,
        h = SENSOR.1,
        cx = f64::from(SENSOR.0 - 1) / 2.0,
        cy = f64::from(SENSOR.1 - 1) / 2.0,
    );
    std::fs::write(dir.path("catcher.toml"), firmware).unwrap();
    let robot = dir.path("robot.toml");
    std::fs::write(
        &robot,
        format!(
            "firmware = \"catcher.toml\"\n\
             [camera]\nkind = \"genicam\"\naddress = \"{ADDRESS}\"\nroi = [{ROI}, {ROI}]\n\
             frame_rate_hz = {FRAME_RATE_HZ}.0\nwatchdog_periods = {watchdog_periods}\n\
             {SIMULATED_ARM}[hand]\nkind = \"absent\"\n"
        ),
    )
    .unwrap();
    robot
}

/// An error of the fake camera's: it names its address.
fn is_camera_error(e: &str) -> bool {
    e.contains(&format!("GenICam camera {ADDRESS}"))
}

/// Starts `eyecatch-rt` on `robot` recording into `log`, until a signal.
fn start_run(robot: &Path, log: &Path) -> Running {
    let mut command = eyecatch_rt();
    command.args(["--config", robot.to_str().unwrap(), "--record"]).arg(log);
    Running::start(command)
}

/// Waits until `log` holds `n` frames: the fake camera's pace, not a guessed time (a
/// loaded machine slows it, and its frame loop stalls for 100 ms more often). The minute's
/// limit only stops a broken test.
fn wait_for_frames(run: &mut Running, log: &Path, n: usize) {
    let frames =
        || hal::recording::read_log(log).map_or(0, |l| l.inputs.iter().filter(|i| i.frame.is_some()).count());
    let t = Instant::now();
    while frames() < n {
        assert!(!run.ended(), "eyecatch-rt ended with the camera there");
        assert!(t.elapsed() < Duration::from_secs(60), "no {n} frames logged in a minute");
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn a_run_on_the_fake_camera_records_its_frames_into_a_log_that_replays_bit_for_bit() {
    let _fake = FakeCamera::start();
    let dir = TempDir::new("frames");
    let robot = robot_file(&dir, WATCHDOG_LONG);
    let log = dir.path("run.mcap");
    let mut run = start_run(&robot, &log);
    // 160 frames at 200 Hz: 0.8 s on an idle machine.
    const FRAMES: usize = 160;
    wait_for_frames(&mut run, &log, FRAMES);
    run.signal(libc::SIGTERM);
    let out = run.finish();
    let r = report(&out);
    // The camera never failed, nor anything else.
    assert_outcome(&out, &r);
    let ticks = r["ticks"].as_u64().unwrap();
    assert_eq!(r["ending"].as_str(), Some("signal"), "{r}");
    let logged = r["log"]["ticks"].as_u64().unwrap() + r["log"]["dropped_ticks"].as_u64().unwrap();
    assert_eq!(logged, ticks, "{r}");

    let recorded = hal::recording::read_log(&log).unwrap();
    assert!(recorded.damage.is_none(), "{:?}", recorded.damage);
    assert_eq!((recorded.config.camera.width_px, recorded.config.camera.height_px), SENSOR);
    let frames: Vec<_> = recorded.inputs.iter().filter_map(|i| i.frame.as_ref()).collect();
    let gap_ms =
        |p: &[&hal::recording::FrameRecord]| (p[1].t_mid_exposure_ns - p[0].t_mid_exposure_ns) / 1_000_000;
    let longest_gap_ms = frames.windows(2).map(gap_ms).max().unwrap_or(0);
    eprintln!(
        "{} frames in {ticks} ticks ({} at {FRAME_RATE_HZ} Hz), {} overruns, longest gap between frames {longest_gap_ms} ms",
        frames.len(),
        ticks * 2 * FRAME_RATE_HZ / 1000,
        r["overruns"]
    );
    assert!(frames.len() >= FRAMES, "{} frames in {ticks} ticks", frames.len());
    for f in &frames {
        // The part of a 150 px RoI the detector read, Bayer as asked, on the sensor.
        assert_eq!(f.format, PixelFormat::Bayer8(BayerPattern::Rggb));
        assert!(f.width > 0 && f.width <= ROI && f.height > 0 && f.height <= ROI, "{}×{}", f.width, f.height);
        assert!(f.offset.0 + f.width <= SENSOR.0 && f.offset.1 + f.height <= SENSOR.1, "{:?}", f.offset);
        assert_eq!(f.pixels.len(), (f.width * f.height) as usize);
    }
    for p in frames.windows(2) {
        assert!(p[1].t_mid_exposure_ns > p[0].t_mid_exposure_ns, "stamps not increasing");
    }

    assert_replays(&log, ticks);
}

#[test]
fn a_camera_killed_mid_run_is_a_safe_stop_and_the_report_names_it() {
    let mut fake = FakeCamera::start();
    let dir = TempDir::new("killed");
    let robot = robot_file(&dir, WATCHDOG);
    let log = dir.path("run.mcap");
    let mut run = start_run(&robot, &log);
    // The ticks run on the fake camera's frames...
    wait_for_frames(&mut run, &log, 40);
    fake.kill();
    // ...and keep running without it (the watchdog: 40 periods, 0.2 s), until a signal.
    std::thread::sleep(Duration::from_millis(500));
    assert!(!run.ended(), "eyecatch-rt ended when the camera went");
    // At rest already (a safe stop from the idle arm): the run ends at once.
    run.signal(libc::SIGTERM);
    let out = run.finish();

    assert_eq!(out.status.code(), Some(1), "{out:?}");
    let r = report(&out);
    assert_eq!((r["ending"].as_str(), r["phase"].as_str()), (Some("signal"), Some("SafeStop")), "{r}");
    // The camera's error, named, and nothing else failed.
    assert_eq!(r["first_failure"]["device"].as_str(), Some("camera"), "{r}");
    // Its watchdog's timeout, before Aravis's heartbeat would call it gone.
    assert_eq!(r["first_failure"]["kind"].as_str(), Some("timeout"), "{r}");
    let errors = device_errors(&r);
    assert_eq!(errors.len(), 1, "{r}");
    assert!(is_camera_error(errors[0]) && errors[0].starts_with("[timeout] "), "{r}");
    assert!(errors[0].contains(&format!("no frame for {WATCHDOG} frame periods")), "{r}");
    // The camera's loss stopped the arm, or a tick a whole period late before it did (the
    // fault latches the first cause).
    let overruns = r["overruns"].as_u64().unwrap();
    let faults: &[&str] = if overruns == 0 { &["Device"] } else { &["Device", "Overrun"] };
    assert!(r["fault"].as_str().is_some_and(|f| faults.contains(&f)), "{r}");

    // The log: frames until the kill, then the failure, latched, and ticks on in the safe
    // stop until the signal.
    let recorded = hal::recording::read_log(&log).unwrap();
    assert!(recorded.damage.is_none(), "{:?}", recorded.damage);
    let frames = recorded.inputs.iter().filter(|i| i.frame.is_some()).count();
    let last_frame = recorded.inputs.iter().rposition(|i| i.frame.is_some()).expect("no frame in the log");
    let failed = recorded.inputs.iter().position(|i| i.device_fault).expect("no device fault in the log");
    let ticks_after = recorded.inputs.len() - 1 - last_frame;
    eprintln!(
        "{frames} frames, the last at tick {}, then {ticks_after} ticks; the first device fault at tick {}; \
         {overruns} overruns",
        recorded.inputs[last_frame].tick, recorded.inputs[failed].tick
    );
    assert!(recorded.inputs[failed..].iter().all(|i| i.device_fault));
    assert!(ticks_after > 10, "only {ticks_after} ticks after the last frame");
    // The camera's loss was the first failure: no frame after it.
    assert!(failed > last_frame, "a frame at tick {}, after the failure", recorded.inputs[last_frame].tick);
    let first = recorded.outputs.iter().position(|o| o.tick == recorded.inputs[failed].tick).unwrap();
    for o in &recorded.outputs[first..] {
        assert_eq!(o.outputs.phase, Phase::SafeStop, "tick {}", o.tick);
    }
}
