//! `eyecatch-rt --config robot.toml` end to end: a dry run on simulated CiA 402 drives
//! records a log that replays bit for bit, a signal ends the run once the arm is at rest,
//! a Dynamixel hand on a simulated AX-12 bus reports its stalled fingers' overloads and,
//! when a servo goes silent, the failure with its kind, and every device that cannot be
//! opened is named.

// The rest of it (servo faults, wire costs) is for hal's tests.
#[allow(dead_code)]
#[path = "../../../hal/tests/ax12_bus/mod.rs"]
mod ax12_bus;
#[path = "../../cli/tests/common/mod.rs"]
mod common;
mod robot_run;

use std::process::Output;

use ax12_bus::{Event, Fault};
use common::TempDir;
use firmware::hand::SERVOS;
use firmware::robot::HOME;
use robot_run::{Running, SIMULATED_ARM, assert_outcome, assert_replays, device_errors, eyecatch_rt, report};

/// An absent camera and hand, and the simulated drives.
fn dry_run() -> String {
    format!("[camera]\nkind = \"absent\"\n{SIMULATED_ARM}[hand]\nkind = \"absent\"\n")
}

fn rt(args: &[&str]) -> Output {
    eyecatch_rt().args(args).output().unwrap()
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

#[test]
fn a_dry_run_on_simulated_drives_records_a_log_that_replays_bit_for_bit() {
    let dir = TempDir::new("dry-run");
    let robot = dir.path("robot.toml");
    std::fs::write(&robot, dry_run()).unwrap();
    let log = dir.path("run.mcap");
    let out = rt(&["--config", robot.to_str().unwrap(), "--ticks", "300", "--record", log.to_str().unwrap()]);
    let r = report(&out);
    assert_outcome(&out, &r);
    let ticks = r["ticks"].as_u64().unwrap();
    // Idle and at rest: the run ends at the tick asked for.
    assert_eq!((ticks, r["ending"].as_str()), (300, Some("ticks")), "{r}");
    for histogram in ["lateness_bins", "compute_bins"] {
        let counted: u64 = r[histogram].as_array().unwrap().iter().map(|b| b[1].as_u64().unwrap()).sum();
        assert_eq!(counted, ticks, "{histogram}");
    }
    let tasks: Vec<_> = r["tasks"].as_array().unwrap().iter().map(|t| t["task"].as_str().unwrap()).collect();
    assert_eq!(tasks, ["vision", "estimator", "planner", "servo"]);
    let logged = r["log"]["ticks"].as_u64().unwrap() + r["log"]["dropped_ticks"].as_u64().unwrap();
    assert_eq!(logged, ticks);
    // No hand, no overload counts.
    assert_eq!(r.get("hand_overloads"), Some(&serde_json::Value::Null), "{r}");

    // The drives answered from where they stood: the firmware's home, in counts of the
    // simulated encoders.
    let recorded = hal::recording::read_log(&log).unwrap();
    assert_eq!(recorded.metadata.get("source").map(String::as_str), Some("robot"));
    let states: Vec<_> = recorded.inputs.iter().filter_map(|i| i.arm).collect();
    for (q, home) in states[0].q.iter().zip(HOME) {
        assert!((q - home).abs() < 1e-4, "{q} vs home {home}");
    }
    // Every cycle answered, late or not: each tick reads the states of the SYNC the one
    // before sent.
    assert!(states.len() as u64 >= ticks - 1, "{} arm states in {ticks} ticks", states.len());
    assert_replays(&log, ticks);
}

#[test]
fn sigterm_ends_the_run_once_the_arm_is_at_rest() {
    let dir = TempDir::new("signal");
    let robot = dir.path("robot.toml");
    std::fs::write(&robot, dry_run()).unwrap();
    let mut command = eyecatch_rt();
    command.args(["--config", robot.to_str().unwrap()]);
    let run = Running::start(command);
    run.signal(libc::SIGTERM);
    let out = run.finish();
    let r = report(&out);
    assert_outcome(&out, &r);
    assert_eq!(r["ending"].as_str(), Some("signal"), "{r}");
    assert!(r["ticks"].as_u64().unwrap() > 0);
}

/// The E-stop input in a dry run, each source: a file created, and SIGUSR1. Every tick that
/// woke after it was asserted read it, and the first that read it is the safe stop, named
/// `EStop` (unless a late tick had latched `Overrun` first, which the report says).
#[test]
fn an_estop_file_or_sigusr1_starts_the_safe_stop_on_the_first_tick_after_it() {
    for kind in ["file", "signal"] {
        let dir = TempDir::new(&format!("estop-{kind}"));
        let (robot, flag, log) = (dir.path("robot.toml"), dir.path("estop"), dir.path("run.mcap"));
        let estop = match kind {
            "file" => "[estop]\nkind = \"file\"\npath = \"estop\"\n",
            _ => "[estop]\nkind = \"signal\"\n",
        };
        std::fs::write(&robot, dry_run() + estop).unwrap();
        let mut command = eyecatch_rt();
        // 5 s: the stop is asserted at once, long before the last tick.
        command.args([
            "--config",
            robot.to_str().unwrap(),
            "--ticks",
            "2500",
            "--record",
            log.to_str().unwrap(),
        ]);
        let run = Running::start(command);
        // Some ticks without it first (how many does not matter).
        std::thread::sleep(std::time::Duration::from_millis(100));
        let before = hal::rt::monotonic_ns();
        match kind {
            "file" => std::fs::write(&flag, "").unwrap(),
            _ => run.signal(libc::SIGUSR1),
        }
        let after = hal::rt::monotonic_ns();
        let out = run.finish();
        let r = report(&out);
        assert!(device_errors(&r).is_empty() && r["first_failure"].is_null(), "{kind}: {r}");
        assert_eq!(out.status.code(), Some(1), "{kind}: {r}");
        let recorded = hal::recording::read_log(&log).unwrap();
        let first = recorded.inputs.iter().position(|i| i.estop).expect("no tick read the E-stop");
        assert!(recorded.inputs[first].now_ns >= before, "{kind}: read before it was asserted");
        for input in recorded.inputs.iter().filter(|i| i.now_ns > after) {
            assert!(input.estop, "{kind}: tick {} woke after the stop but did not read it", input.tick);
        }
        let (stopped, tick) = (&recorded.outputs[first].outputs, recorded.inputs[first].tick);
        assert_eq!(recorded.outputs[first].tick, tick);
        // Overruns past the budget may have stopped it first.
        let tolerated = firmware::catcher::CatcherConfig::default().supervisor.transient.tolerated;
        let overran = r["overruns"].as_u64() > Some(u64::from(tolerated));
        let latched = if overran && r["fault"] == "Overrun" { Some("Overrun") } else { Some("EStop") };
        assert_eq!(stopped.phase, firmware::catcher::Phase::SafeStop, "{kind}: tick {tick}");
        assert_eq!(stopped.fault.map(|f| format!("{f:?}")).as_deref(), latched, "{kind}: tick {tick}");
        assert_eq!(r["fault"].as_str(), latched, "{kind}: {r}");
        assert_replays(&log, recorded.inputs.len() as u64);
    }
}

#[test]
fn a_dynamixel_hand_with_fingers_stalled_on_a_ball_runs_and_reports_their_overloads() {
    let (sim, port, _slave) = ax12_bus::line();
    // Servos 3 and 12 held where they are: every status they send has the overload bit.
    let stalled = [3, 12];
    for id in stalled {
        sim.stall(id, true);
    }
    let dir = TempDir::new("dynamixel");
    let robot = dir.path("robot.toml");
    // Generous limits: a loaded machine slows the simulated bus, which is not the test.
    let hand = format!(
        "[hand]\nkind = \"dynamixel\"\nport = \"{port}\"\nreply_timeout_ms = 1000\nmax_state_age_ms = 10000\n"
    );
    std::fs::write(&robot, dry_run().replace("[hand]\nkind = \"absent\"\n", &hand)).unwrap();
    // 1 s: each servo is polled every ≈12 ms.
    let out = rt(&["--config", robot.to_str().unwrap(), "--ticks", "500"]);
    let r = report(&out);
    // The stall is no hand failure.
    assert_outcome(&out, &r);
    assert_eq!((r["ticks"].as_u64(), r["ending"].as_str()), (Some(500), Some("ticks")), "{r}");
    // Every servo was polled; only the stalled ones counted overloads.
    sim.with(|s| {
        for id in 1..=SERVOS as u8 {
            let read = Event::Read { id, address: 0x24, count: 6 };
            assert!(s.log.iter().any(|l| l.event == read), "servo {id} never polled");
        }
    });
    let counts: Vec<u64> =
        r["hand_overloads"].as_array().unwrap().iter().map(|n| n.as_u64().unwrap()).collect();
    assert_eq!(counts.len(), SERVOS, "{r}");
    for (joint, n) in counts.iter().enumerate() {
        let id = joint as u8 + 1;
        assert_eq!(*n > 0, stalled.contains(&id), "servo {id}: {counts:?}");
    }
}

#[test]
fn a_servo_that_goes_silent_mid_run_is_reported_as_the_hands_timeout() {
    let (sim, port, _slave) = ax12_bus::line();
    let dir = TempDir::new("silent-servo");
    let robot = dir.path("robot.toml");
    let hand = format!(
        "[hand]\nkind = \"dynamixel\"\nport = \"{port}\"\nreply_timeout_ms = 200\nretries = 1\nmax_state_age_ms = 10000\n"
    );
    std::fs::write(&robot, dry_run().replace("[hand]\nkind = \"absent\"\n", &hand)).unwrap();
    let mut command = eyecatch_rt();
    // 3 s: the poller gives up on the servo within 0.5 s of the silence.
    command.args(["--config", robot.to_str().unwrap(), "--ticks", "1500"]);
    let run = Running::start(command);
    sim.fault(7, Some(Fault::Silent));
    let out = run.finish();
    let r = report(&out);
    // The hand failed, the firmware stopped the arm: exit 1.
    assert_eq!(out.status.code(), Some(1), "{r}");
    assert_eq!(r["first_failure"]["device"].as_str(), Some("hand"), "{r}");
    assert_eq!(r["first_failure"]["kind"].as_str(), Some("timeout"), "{r}");
    let errors = robot_run::device_errors(&r);
    assert_eq!(errors.len(), 1, "{r}");
    // Servo 7, or on a loaded machine one before it that missed its deadline: a timeout.
    let named = format!("[timeout] Dynamixel hand on {port}: servo ");
    assert!(errors[0].starts_with(&named) && errors[0].ends_with("did not answer"), "{r}");
}

#[test]
fn devices_that_cannot_be_opened_are_named() {
    let dir = TempDir::new("missing");
    let robot = dir.path("robot.toml");
    let run = |text: &str| {
        std::fs::write(&robot, text).unwrap();
        let out = rt(&["--config", robot.to_str().unwrap(), "--ticks", "10"]);
        assert_eq!(out.status.code(), Some(2), "{out:?}");
        stderr(&out)
    };
    let hand = dry_run()
        .replace("[hand]\nkind = \"absent\"", "[hand]\nkind = \"dynamixel\"\nport = \"/dev/ttyNOPE9\"");
    assert!(run(&hand).contains("Dynamixel hand on /dev/ttyNOPE9"), "{}", run(&hand));
    let arm = dry_run().replace(
        SIMULATED_ARM,
        "[arm]\nkind = \"canopen\"\ninterfaces = [\"ecnope0\", \"ecnope1\"]\ncounts_per_unit = [1e6, 1e5, 1e5, 1e5, 1e5, 1e5, 1e5]\n",
    );
    assert!(run(&arm).contains("CAN interface ecnope0: open failed"), "{}", run(&arm));
    let genicam = dry_run()
        .replace("[camera]\nkind = \"absent\"", "[camera]\nkind = \"genicam\"\naddress = \"127.0.0.9\"");
    let said = run(&genicam);
    if cfg!(feature = "genicam") {
        assert!(said.contains("127.0.0.9"), "{said}");
    } else {
        assert!(said.contains("--features genicam"), "{said}");
    }
    let v4l2 = dry_run().replace(
        "[camera]\nkind = \"absent\"",
        "[camera]\nkind = \"v4l2\"\ndevice = \"/dev/videoNOPE\"\nwidth = 1280\nheight = 1024\nfps = 60",
    );
    let said = run(&v4l2);
    if cfg!(feature = "v4l2") {
        assert!(said.contains("/dev/videoNOPE"), "{said}");
    } else {
        assert!(said.contains("--features v4l2"), "{said}");
    }
    let typo = dry_run().replace("[hand]", "[hand]\nprot = 3");
    let said = run(&typo);
    assert!(said.contains("robot.toml") && said.contains("unknown field `prot`"), "{said}");
    // A firmware config it names, missing: the file is named.
    let said = run(&format!("firmware = \"nope.toml\"\n{}", dry_run()));
    assert!(said.contains("nope.toml"), "{said}");
}

/// `--record` over an existing file is refused before the robot is started, naming the
/// file, unless `--force` (issue 16, defect B).
#[test]
fn a_record_over_an_existing_file_is_refused_unless_forced() {
    let dir = TempDir::new("force");
    let robot = dir.path("robot.toml");
    std::fs::write(&robot, dry_run()).unwrap();
    let log = dir.path("run.mcap");
    std::fs::write(&log, "yesterday's run").unwrap();
    let args = ["--config", robot.to_str().unwrap(), "--ticks", "20", "--record", log.to_str().unwrap()];
    let out = rt(&args);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    let said = format!("cannot write {}: it exists; give --force to overwrite it", log.display());
    assert!(stderr(&out).contains(&said), "{}", stderr(&out));
    assert!(!stderr(&out).contains("eyecatch-rt: running") && out.stdout.is_empty(), "{}", stderr(&out));
    assert_eq!(std::fs::read(&log).unwrap(), b"yesterday's run");
    let out = rt(&[&args[..], &["--force"]].concat());
    let r = report(&out);
    assert_outcome(&out, &r);
    assert_replays(&log, r["ticks"].as_u64().unwrap());
}

/// A CPU the machine does not have is named, with the CPUs this process may run on, before
/// anything is opened; it used to be blamed on real-time rights (issue 16, defect C).
#[test]
fn a_cpu_that_does_not_exist_is_named_with_the_cpus_there_are() {
    let dir = TempDir::new("cpu");
    let robot = dir.path("robot.toml");
    std::fs::write(&robot, format!("[rt]\ncpu = 9999\n{}", dry_run())).unwrap();
    // Without --no-rt: the CPU is used only under SCHED_FIFO.
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_eyecatch-rt"))
        .args(["--config", robot.to_str().unwrap(), "--ticks", "10"])
        .output()
        .unwrap();
    // SAFETY: sched_getaffinity writes the set we own, for this process (0).
    let cpus = unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        assert_eq!(libc::sched_getaffinity(0, size_of::<libc::cpu_set_t>(), &mut set), 0);
        libc::CPU_COUNT(&set)
    };
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    let said = format!(
        "{}: [rt] cpu: CPU 9999 does not exist here: this process may run on {cpus} CPUs (",
        robot.display()
    );
    assert!(stderr(&out).contains(&said), "{}", stderr(&out));
    assert!(!stderr(&out).contains("ulimit"), "{}", stderr(&out));
}
