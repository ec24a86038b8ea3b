//! What the tests of `eyecatch-rt --config` share: how it runs here, its outcome, its
//! report, and replaying its log.
//!
//! **Timing.** These tests run the robot runner on the host's clock, so nothing they
//! assert may depend on how loaded the machine is:
//! - where this machine grants SCHED_FIFO (CI runs as root), `eyecatch-rt` runs under it,
//!   as on a robot, and other processes cannot delay its ticks; elsewhere, or with
//!   `EYECATCH_TEST_NO_RT` set, it runs with `--no-rt`;
//! - the simulated drives keep the deadlines [`SIMULATED_ARM`] states, long enough that
//!   no scheduling delay lapses them, so a late tick is the firmware's overrun stop alone;
//! - each run's outcome is checked against what its report's overrun count implies
//!   ([`assert_outcome`]), and a test waits for `eyecatch-rt` to say it is running
//!   ([`Running`]), never for a guessed time. Nothing is retried.

use std::io::{BufRead, BufReader, Read};
use std::path::Path;
use std::process::{Child, Command, Output, Stdio};
use std::sync::OnceLock;
use std::sync::mpsc::{RecvTimeoutError, channel};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// The simulated drives of every test's robot file: 30 s without an RPDO or the
/// controller's heartbeat before they quick-stop (a real drive's are 6 and 25 ms).
pub const SIMULATED_ARM: &str =
    "[arm]\nkind = \"simulated\"\nrpdo_deadline_ms = 30000\nconsumer_timeout_ms = 30000\n";

/// Whether `eyecatch-rt` may run under SCHED_FIFO with its memory locked here.
pub fn real_time() -> bool {
    static PERMITTED: OnceLock<bool> = OnceLock::new();
    *PERMITTED.get_or_init(|| {
        if std::env::var_os("EYECATCH_TEST_NO_RT").is_some() {
            return false;
        }
        // SCHED_FIFO for a thread of ours, which then ends.
        let fifo = std::thread::spawn(|| {
            let param = libc::sched_param { sched_priority: 1 };
            // SAFETY: sets this thread's policy from a parameter struct we own.
            unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) == 0 }
        })
        .join()
        .unwrap_or(false);
        let mut limit = libc::rlimit { rlim_cur: 0, rlim_max: 0 };
        // SAFETY: getrlimit writes the struct we own; geteuid has no arguments.
        let lock = unsafe {
            libc::getrlimit(libc::RLIMIT_MEMLOCK, &mut limit) == 0
                && (limit.rlim_cur == libc::RLIM_INFINITY || libc::geteuid() == 0)
        };
        fifo && lock
    })
}

/// `eyecatch-rt`, under SCHED_FIFO where [`real_time`] permits it.
pub fn eyecatch_rt() -> Command {
    let mut command = Command::new(env!("CARGO_BIN_EXE_eyecatch-rt"));
    if !real_time() {
        command.arg("--no-rt");
    }
    command
}

/// The report line a run printed.
pub fn report(out: &Output) -> serde_json::Value {
    let text = String::from_utf8_lossy(&out.stdout);
    serde_json::from_str(&text)
        .unwrap_or_else(|e| panic!("{e}: stdout {text}, stderr {}", String::from_utf8_lossy(&out.stderr)))
}

/// Its `device_errors`.
pub fn device_errors(r: &serde_json::Value) -> Vec<&str> {
    r["device_errors"].as_array().unwrap().iter().map(|e| e.as_str().unwrap()).collect()
}

/// A run where no device could fail: with no more ticks a whole period late than the
/// transient-error budget tolerates in a burst, nothing stopped the arm (exit 0); with more,
/// either nothing did (they were spread out) or the firmware's overrun stop did, and only
/// it (exit 1).
pub fn assert_outcome(out: &Output, r: &serde_json::Value) {
    assert_eq!(r["fifo_priority"].is_number(), real_time(), "{r}");
    assert!(device_errors(r).is_empty() && r["first_failure"].is_null(), "{r}");
    let tolerated = firmware::catcher::CatcherConfig::default().supervisor.transient.tolerated;
    let outcome = (out.status.code(), r["fault"].as_str());
    if r["overruns"].as_u64().unwrap() <= u64::from(tolerated) {
        assert_eq!(outcome, (Some(0), None), "{r}");
    } else {
        assert!([(Some(0), None), (Some(1), Some("Overrun"))].contains(&outcome), "{r}");
    }
}

/// An `eyecatch-rt` that has said it is running: its arm enabled, its ticks due.
pub struct Running {
    child: Child,
    stdout: JoinHandle<Vec<u8>>,
    stderr: JoinHandle<String>,
}

impl Running {
    /// Starts `command` and waits for its word that it runs; panics with what it said if it
    /// ended first, or had not said it in a minute (then it is killed: a broken start must
    /// fail its test, not hang it).
    pub fn start(mut command: Command) -> Self {
        let mut child = command.stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap();
        let mut out = child.stdout.take().unwrap();
        let stdout = std::thread::spawn(move || {
            let mut bytes = Vec::new();
            let _ = out.read_to_end(&mut bytes);
            bytes
        });
        let mut lines = BufReader::new(child.stderr.take().unwrap());
        let (said_running, running) = channel();
        let stderr = std::thread::spawn(move || {
            let mut text = String::new();
            while lines.read_line(&mut text).is_ok_and(|n| n > 0) {
                if text.lines().last().is_some_and(|l| l.starts_with("eyecatch-rt: running")) {
                    let _ = said_running.send(());
                }
            }
            text
        });
        let mut run = Self { child, stdout, stderr };
        match running.recv_timeout(Duration::from_secs(60)) {
            Ok(()) => run,
            Err(RecvTimeoutError::Disconnected) => {
                panic!("eyecatch-rt ended before it ran: {:?}", run.finish())
            }
            Err(RecvTimeoutError::Timeout) => {
                let _ = run.child.kill();
                panic!("eyecatch-rt did not run within a minute: {:?}", run.finish());
            }
        }
    }

    /// Whether it has ended.
    pub fn ended(&mut self) -> bool {
        self.child.try_wait().unwrap().is_some()
    }

    /// Sends it `signal`.
    pub fn signal(&self, signal: libc::c_int) {
        let pid = i32::try_from(self.child.id()).unwrap();
        // SAFETY: a signal to our own child.
        assert_eq!(unsafe { libc::kill(pid, signal) }, 0);
    }

    /// Waits for its end (a limit of a minute only stops a hung test: then it is killed
    /// and the test fails), and what it printed.
    pub fn finish(mut self) -> Output {
        let t = Instant::now();
        let mut hung = false;
        while !self.ended() {
            if t.elapsed() > Duration::from_secs(60) {
                let _ = self.child.kill();
                hung = true;
                break;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        let status = self.child.wait().unwrap();
        let (stdout, stderr) = (self.stdout.join().unwrap(), self.stderr.join().unwrap().into_bytes());
        let out = Output { status, stdout, stderr };
        assert!(!hung, "eyecatch-rt did not end within a minute: {out:?}");
        out
    }
}

/// The log verifies bit for bit, every one of its `ticks`, as `eyecatch replay LOG --verify`
/// verifies it (that binary lives in another package; its own tests run it on logs).
pub fn assert_replays(log: &Path, ticks: u64) {
    let f = hal::recording::verify_file(log).unwrap();
    let v = f.verification;
    assert!(f.damage.is_none(), "{:?}", f.damage);
    assert!(v.divergence.is_none(), "{:?}", v.divergence);
    assert_eq!((v.ticks_verified, v.ticks_recorded), (ticks, ticks));
}
