//! `eyecatch-rt --config robot.toml` with a GenICam camera: Aravis's fake GigE Vision
//! camera (`arv-fake-gv-camera-0.8`, Debian / Ubuntu package `aravis-tools`) on
//! 127.0.0.1, simulated CiA 402 drives, no hand. A run records the fake camera's frames
//! into a log that replays bit for bit; a camera killed mid-run is the firmware's safe
//! stop, and the report names it.
#![cfg(feature = "genicam")]

mod common;

use std::fs::File;
use std::io::Read;
use std::path::Path;
use std::process::{Child, Command, ExitStatus, Output, Stdio};
use std::time::{Duration, Instant};

use common::TempDir;
use firmware::catcher::Phase;
use firmware::vision::{BayerPattern, PixelFormat};

const FAKE: &str = "arv-fake-gv-camera-0.8";
const ADDRESS: &str = "127.0.0.1";
/// The fake camera's sensor.
const SENSOR: (u32, u32) = (2048, 2048);
/// The frame rate asked of it (the robot file's default), Hz.
const FRAME_RATE_HZ: u64 = 200;
/// The RoI (the robot file's default), px.
const ROI: u32 = 150;
/// The camera's watchdog, frame periods: on a loaded machine (a parallel build) the fake
/// camera may be starved for tens of ms, which is not what these tests are about.
const WATCHDOG: u32 = 20;

/// A fake camera of its own for one test (as in hal's `tests/genicam.rs`). It can only
/// listen on an interface's address (127.0.0.1 here) and serves one controller: tests
/// (and other processes running them, hal's included) take turns through a file lock.
struct FakeCamera {
    child: Child,
    _turn: File,
}

impl FakeCamera {
    fn start() -> Self {
        let path = std::env::temp_dir().join("eyecatch-arv-fake-gv-camera.lock");
        let turn = File::create(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        turn.lock().unwrap_or_else(|e| panic!("lock {}: {e}", path.display()));
        let child = match Command::new(FAKE)
            .args(["-i", ADDRESS])
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
        {
            Ok(c) => c,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => panic!(
                "{FAKE} not found: install the package aravis-tools (apt-get install aravis-tools); \
                 these tests need Aravis's fake GigE Vision camera"
            ),
            Err(e) => panic!("cannot start {FAKE}: {e}"),
        };
        let mut fake = Self { child, _turn: turn };
        // It binds its sockets at once; give it a moment, and make sure it did not quit.
        std::thread::sleep(Duration::from_millis(300));
        if let Ok(Some(status)) = fake.child.try_wait() {
            panic!("{FAKE} -i {ADDRESS} exited at once ({status})");
        }
        fake
    }

    fn kill(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Drop for FakeCamera {
    fn drop(&mut self) {
        self.kill();
    }
}

/// A robot file on the fake camera (and the firmware config it names) in `dir`.
fn robot_file(dir: &TempDir) -> std::path::PathBuf {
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
             frame_rate_hz = {FRAME_RATE_HZ}.0\nwatchdog_periods = {WATCHDOG}\n\
             [arm]\nkind = \"simulated\"\n\
             [hand]\nkind = \"absent\"\n"
        ),
    )
    .unwrap();
    robot
}

fn report(out: &Output) -> serde_json::Value {
    let text = String::from_utf8_lossy(&out.stdout);
    serde_json::from_str(&text)
        .unwrap_or_else(|e| panic!("{e}: stdout {text}, stderr {}", String::from_utf8_lossy(&out.stderr)))
}

/// The fake camera may take a moment to answer after its start: a run that could not
/// open it (exit 2, the camera's open error) is tried again, as hal's tests retry opening.
fn not_opened(status: Option<ExitStatus>, stderr: &str) -> bool {
    status.and_then(|s| s.code()) == Some(2)
        && stderr.contains(&format!("GenICam camera {ADDRESS}: cannot open"))
}

fn device_errors(r: &serde_json::Value) -> Vec<&str> {
    r["device_errors"].as_array().unwrap().iter().map(|e| e.as_str().unwrap()).collect()
}

#[test]
fn a_run_on_the_fake_camera_records_its_frames_into_a_log_that_replays_bit_for_bit() {
    let _fake = FakeCamera::start();
    let dir = TempDir::new("frames");
    let robot = robot_file(&dir);
    let log = dir.path("run.mcap");
    let run = || {
        Command::new(env!("CARGO_BIN_EXE_eyecatch-rt"))
            .args(["--config", robot.to_str().unwrap(), "--no-rt", "--ticks", "400", "--record"])
            .arg(&log)
            .output()
            .unwrap()
    };
    let mut out = run();
    for _ in 0..2 {
        if !not_opened(Some(out.status), &String::from_utf8_lossy(&out.stderr)) {
            break;
        }
        std::thread::sleep(Duration::from_millis(300));
        out = run();
    }
    // On a loaded machine without SCHED_FIFO a late tick is the firmware's safe stop (exit
    // 1): still a complete run. The camera never failed.
    assert!(matches!(out.status.code(), Some(0 | 1)), "{out:?}");
    let r = report(&out);
    assert!(device_errors(&r).is_empty(), "{r}");
    if out.status.code() == Some(1) {
        assert_ne!(r["fault"].as_str(), Some("Device"), "{r}");
    }
    let ticks = r["ticks"].as_u64().unwrap();
    assert_eq!((ticks, r["ending"].as_str()), (400, Some("ticks")), "{r}");
    let logged = r["log"]["ticks"].as_u64().unwrap() + r["log"]["dropped_ticks"].as_u64().unwrap();
    assert_eq!(logged, ticks, "{r}");

    let recorded = hal::recording::read_log(&log).unwrap();
    assert!(recorded.damage.is_none(), "{:?}", recorded.damage);
    assert_eq!((recorded.config.camera.width_px, recorded.config.camera.height_px), SENSOR);
    assert!(recorded.inputs.iter().all(|i| !i.device_fault));
    let frames: Vec<_> = recorded.inputs.iter().filter_map(|i| i.frame.as_ref()).collect();
    // 400 ticks of 2 ms: 0.8 s, 160 frames at 200 Hz (from the first tick: the camera was
    // opened before the arm was brought up). At least half of them, for a loaded machine.
    let nominal = 400 * 2 * FRAME_RATE_HZ / 1000;
    eprintln!("{} frames in {ticks} ticks ({nominal} at {FRAME_RATE_HZ} Hz); report {r}", frames.len());
    assert!(frames.len() as u64 >= nominal / 2, "{} frames in {ticks} ticks", frames.len());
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

    let replay = Command::new(env!("CARGO_BIN_EXE_eyecatch"))
        .args(["replay", log.to_str().unwrap(), "--verify"])
        .output()
        .unwrap();
    assert!(replay.status.success(), "{replay:?}");
    let said = String::from_utf8_lossy(&replay.stdout);
    assert!(said.contains(&format!("verified: {ticks} of {ticks} ticks bit for bit")), "{said}");
}

/// Waits for `child` to exit, at most `limit`.
fn wait(child: &mut Child, limit: Duration) -> Option<ExitStatus> {
    let t = Instant::now();
    while t.elapsed() < limit {
        if let Some(status) = child.try_wait().unwrap() {
            return Some(status);
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    None
}

/// Starts `eyecatch-rt` on `robot` recording into `log` (until a signal), and waits
/// until it has opened the camera: the log is created after the camera is open. `None`
/// if it could not open the camera (see [`not_opened`]).
fn start_run(robot: &Path, log: &Path) -> Option<Child> {
    let _ = std::fs::remove_file(log);
    let mut child = Command::new(env!("CARGO_BIN_EXE_eyecatch-rt"))
        .args(["--config", robot.to_str().unwrap(), "--no-rt", "--record"])
        .arg(log)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let t = Instant::now();
    while !log.exists() {
        if let Some(status) = child.try_wait().unwrap() {
            let mut stderr = String::new();
            child.stderr.take().unwrap().read_to_string(&mut stderr).unwrap();
            if not_opened(Some(status), &stderr) {
                return None;
            }
            panic!("eyecatch-rt exited before it opened the camera ({status}): {stderr}");
        }
        assert!(t.elapsed() < Duration::from_secs(20), "eyecatch-rt did not open the camera in 20 s");
        std::thread::sleep(Duration::from_millis(5));
    }
    Some(child)
}

#[test]
fn a_camera_killed_mid_run_is_a_safe_stop_and_the_report_names_it() {
    let mut fake = FakeCamera::start();
    let dir = TempDir::new("killed");
    let robot = robot_file(&dir);
    let log = dir.path("run.mcap");
    let mut child = None;
    for _ in 0..3 {
        child = start_run(&robot, &log);
        if child.is_some() {
            break;
        }
        std::thread::sleep(Duration::from_millis(300));
    }
    let mut child = child.unwrap_or_else(|| panic!("eyecatch-rt could not open the fake camera, 3 tries"));
    // The ticks run on the fake camera's frames...
    std::thread::sleep(Duration::from_millis(500));
    assert!(child.try_wait().unwrap().is_none(), "eyecatch-rt ended with the camera there");
    fake.kill();
    // ...and keep running without it (the watchdog: 20 periods, 0.1 s), until a signal.
    std::thread::sleep(Duration::from_millis(500));
    assert!(child.try_wait().unwrap().is_none(), "eyecatch-rt ended when the camera went");
    let pid = i32::try_from(child.id()).unwrap();
    // SAFETY: a signal to our own child.
    assert_eq!(unsafe { libc::kill(pid, libc::SIGTERM) }, 0);
    // At rest already (a safe stop from the idle arm): the run ends at once; the bound
    // is the wind-down's 3 s with room for a slow machine.
    let status = wait(&mut child, Duration::from_secs(30));
    if status.is_none() {
        let _ = child.kill();
    }
    let out = child.wait_with_output().unwrap();
    assert!(status.is_some(), "eyecatch-rt did not end within 30 s of SIGTERM: {out:?}");

    assert_eq!(out.status.code(), Some(1), "{out:?}");
    let r = report(&out);
    assert_eq!((r["ending"].as_str(), r["phase"].as_str()), (Some("signal"), Some("SafeStop")), "{r}");
    // An overrun on a loaded machine may have stopped the arm first (the fault latches the
    // first cause); otherwise the camera's loss did.
    if r["overruns"].as_u64() == Some(0) {
        assert_eq!(r["fault"].as_str(), Some("Device"), "{r}");
    } else {
        assert!(r["fault"].is_string(), "{r}");
    }
    // The camera's error, named, and no other device's.
    let errors = device_errors(&r);
    assert_eq!(errors.len(), 1, "{r}");
    assert!(
        errors[0].contains(&format!("GenICam camera {ADDRESS}"))
            && errors[0].contains(&format!("no frame for {WATCHDOG} frame periods")),
        "{r}"
    );

    // The log: frames until the camera failed, none after, and ticks on until the signal.
    let recorded = hal::recording::read_log(&log).unwrap();
    assert!(recorded.damage.is_none(), "{:?}", recorded.damage);
    let failed = recorded.inputs.iter().position(|i| i.device_fault).expect("no device fault in the log");
    let (before, after) = recorded.inputs.split_at(failed);
    let frames = before.iter().filter(|i| i.frame.is_some()).count();
    eprintln!("{frames} frames in the {failed} ticks before the camera failed, then {} ticks", after.len());
    assert!(frames > 0, "no frame before the camera failed");
    assert!(after.iter().all(|i| i.device_fault && i.frame.is_none()));
    assert!(after.len() > 10, "only {} ticks after the camera failed", after.len());
    let first_failed = recorded.outputs.iter().position(|o| o.tick == recorded.inputs[failed].tick).unwrap();
    for o in &recorded.outputs[first_failed..] {
        assert_eq!(o.outputs.phase, Phase::SafeStop, "tick {}", o.tick);
    }
}
