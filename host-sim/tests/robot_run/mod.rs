//! What the tests of `eyecatch-rt --config` share: running it, reading its report, and
//! replaying its log.

use std::path::Path;
use std::process::{Command, ExitStatus, Output};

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

/// Attempts at starting a run.
pub const STARTS: usize = 3;

/// A run that could not start for a reason of the machine, not of the code, is tried
/// again (exit 2 with one of `causes`, or the simulated drives' RPDO timeout, on stderr):
/// without SCHED_FIFO a descheduled process can miss the drives' 6 ms deadline during the
/// bring-up, and they quick-stop (EMCY 8250).
pub fn start_failed_for_the_machine(status: Option<ExitStatus>, stderr: &str, causes: &[&str]) -> bool {
    status.and_then(|s| s.code()) == Some(2)
        && (causes.iter().any(|c| stderr.contains(c))
            || (stderr.contains("simulated arm:") && stderr.contains("EMCY 8250")))
}

/// Runs `run` until it starts, at most [`STARTS`] times.
pub fn started(mut run: impl FnMut() -> Output, causes: &[&str]) -> Output {
    let mut out = run();
    for _ in 1..STARTS {
        if !start_failed_for_the_machine(Some(out.status), &String::from_utf8_lossy(&out.stderr), causes) {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(300));
        out = run();
    }
    out
}

/// `eyecatch replay LOG --verify` verifies every one of its `ticks` bit for bit.
pub fn assert_replays(log: &Path, ticks: u64) {
    let replay = Command::new(env!("CARGO_BIN_EXE_eyecatch"))
        .args(["replay", log.to_str().unwrap(), "--verify"])
        .output()
        .unwrap();
    assert!(replay.status.success(), "{replay:?}");
    let said = String::from_utf8_lossy(&replay.stdout);
    assert!(said.contains(&format!("verified: {ticks} of {ticks} ticks bit for bit")), "{said}");
}
