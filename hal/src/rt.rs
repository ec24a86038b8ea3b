//! The real-time host's process setup and clock (Linux): SCHED_FIFO at a priority, CPU
//! affinity, all memory locked, and a monotonic clock whose waits are absolute
//! (`clock_nanosleep(TIMER_ABSTIME)`), so a late wake-up never shifts the later periods;
//! and SIGINT / SIGTERM turned into a flag the loop reads, so the operator's stop is a
//! decision of the loop, never an interrupted tick (SIGUSR1, likewise, into the E-stop's).

#![allow(unsafe_code)]

use std::fmt;
use std::io;
use std::sync::atomic::{AtomicBool, Ordering};
use std::vec::Vec;

use crate::{Clock, Error, ErrorKind, ErrorType};

/// Why the process could not enter real time.
#[derive(Debug)]
pub enum RtError {
    /// The OS refused a call: the rights are missing (the message says how to grant them).
    Refused {
        /// The call that failed.
        during: &'static str,
        /// The OS error.
        error: io::Error,
    },
    /// The CPU to pin the tick to is not one this process may run on.
    NoSuchCpu {
        /// The CPU asked for.
        cpu: usize,
        /// Those it may run on.
        allowed: Vec<usize>,
    },
}

impl fmt::Display for RtError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Refused { during, error } => write!(
                f,
                "{during} failed: {error}; grant real-time rights with `ulimit -r 99 -l unlimited` (or rtprio and \
                 memlock in /etc/security/limits.conf), or `setcap cap_sys_nice,cap_ipc_lock+ep` on the \
                 binary, or run with --no-rt"
            ),
            Self::NoSuchCpu { cpu, allowed } => {
                write!(f, "CPU {cpu} does not exist here: this process may run on {} CPUs (", allowed.len())?;
                // As ranges: 0-3, 6.
                let mut rest = allowed.as_slice();
                while let Some((&first, _)) = rest.split_first() {
                    let run = rest.iter().zip(first..).take_while(|(c, n)| **c == *n).count();
                    let last = first + run - 1;
                    let separator = if rest.len() < allowed.len() { ", " } else { "" };
                    match run {
                        1 => write!(f, "{separator}{first}")?,
                        _ => write!(f, "{separator}{first}-{last}")?,
                    }
                    rest = &rest[run..];
                }
                write!(f, ")")
            }
        }
    }
}

impl std::error::Error for RtError {}

fn check(during: &'static str, result: i32) -> Result<(), RtError> {
    if result == 0 { Ok(()) } else { Err(RtError::Refused { during, error: io::Error::last_os_error() }) }
}

/// Whether this process may run on `cpu` (its affinity mask): a CPU the machine lacks is
/// named as such, not as missing rights.
pub fn check_cpu(cpu: usize) -> Result<(), RtError> {
    // SAFETY: a zeroed cpu_set_t is the empty set; sched_getaffinity writes the set we own,
    // for this process (0); CPU_ISSET reads within it for any index below CPU_SETSIZE.
    let allowed: Vec<usize> = unsafe {
        let mut set: libc::cpu_set_t = core::mem::zeroed();
        check("sched_getaffinity", libc::sched_getaffinity(0, size_of::<libc::cpu_set_t>(), &mut set))?;
        (0..libc::CPU_SETSIZE as usize).filter(|&c| libc::CPU_ISSET(c, &set)).collect()
    };
    if allowed.contains(&cpu) { Ok(()) } else { Err(RtError::NoSuchCpu { cpu, allowed }) }
}

/// Puts the calling thread under SCHED_FIFO at `priority` (1–99), pins it to `cpu` if
/// given, and locks the process's memory, present and future.
pub fn enter_real_time(priority: i32, cpu: Option<usize>) -> Result<(), RtError> {
    // The CPU first: a wrong one is not a matter of rights.
    cpu.map_or(Ok(()), check_cpu)?;
    let param = libc::sched_param { sched_priority: priority };
    // SAFETY: sched_setscheduler reads the parameter struct we pass, for this thread (0).
    check("sched_setscheduler(SCHED_FIFO)", unsafe {
        libc::sched_setscheduler(0, libc::SCHED_FIFO, &param)
    })?;
    if let Some(cpu) = cpu {
        // SAFETY: a zeroed cpu_set_t is the empty set; CPU_SET writes within it for the
        // cpu `check_cpu` found in the affinity mask (below CPU_SETSIZE); sched_setaffinity
        // reads it.
        unsafe {
            let mut set: libc::cpu_set_t = core::mem::zeroed();
            libc::CPU_SET(cpu, &mut set);
            check("sched_setaffinity", libc::sched_setaffinity(0, size_of::<libc::cpu_set_t>(), &set))?;
        }
    }
    // SAFETY: mlockall takes flags only; it pins the pages this process has and will have.
    check("mlockall", unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) })
}

/// Puts the calling thread back on the ordinary scheduler (SCHED_OTHER), e.g. a device
/// thread spawned by a SCHED_FIFO one: it inherits the policy, and would compete with the
/// tick (and, never sleeping, bring on Linux's real-time throttling for every RT thread).
pub fn leave_real_time() -> Result<(), RtError> {
    let param = libc::sched_param { sched_priority: 0 };
    // SAFETY: sched_setscheduler reads the parameter struct we pass, for this thread (0).
    check("sched_setscheduler(SCHED_OTHER)", unsafe {
        libc::sched_setscheduler(0, libc::SCHED_OTHER, &param)
    })
}

/// Set by SIGINT or SIGTERM once [`stop_on_signals`] is in force.
static STOP: AtomicBool = AtomicBool::new(false);

extern "C" fn request_stop(_: libc::c_int) {
    // Async-signal-safe: one atomic store.
    STOP.store(true, Ordering::SeqCst);
}

/// Set by SIGUSR1 once [`estop_on_sigusr1`] is in force.
static ESTOP: AtomicBool = AtomicBool::new(false);

extern "C" fn assert_estop(_: libc::c_int) {
    // Async-signal-safe: one atomic store.
    ESTOP.store(true, Ordering::SeqCst);
}

/// Installs `handler` for `signals`.
fn handle(signals: &[libc::c_int], handler: extern "C" fn(libc::c_int)) -> Result<(), RtError> {
    for &signal in signals {
        // SAFETY: the handlers only store to an atomic; the action is fully initialised.
        let mut action: libc::sigaction = unsafe { core::mem::zeroed() };
        action.sa_sigaction = handler as libc::sighandler_t;
        check("sigaction", unsafe { libc::sigaction(signal, &action, core::ptr::null_mut()) })?;
    }
    Ok(())
}

/// From now on SIGINT and SIGTERM set the returned flag instead of ending the process.
pub fn stop_on_signals() -> Result<&'static AtomicBool, RtError> {
    handle(&[libc::SIGINT, libc::SIGTERM], request_stop)?;
    Ok(&STOP)
}

/// From now on SIGUSR1 sets the returned flag (an E-stop input; it stays set, and the
/// firmware latches the stop anyway) instead of ending the process.
pub fn estop_on_sigusr1() -> Result<&'static AtomicBool, RtError> {
    handle(&[libc::SIGUSR1], assert_estop)?;
    Ok(&ESTOP)
}

/// CLOCK_MONOTONIC, ns: the controller's clock, which device stamps are mapped to.
pub fn monotonic_ns() -> u64 {
    let mut t = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: clock_gettime writes the timespec we own; CLOCK_MONOTONIC always exists.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut t) };
    let (secs, nanos) = (u64::try_from(t.tv_sec).unwrap_or(0), u64::try_from(t.tv_nsec).unwrap_or(0));
    secs.saturating_mul(1_000_000_000).saturating_add(nanos)
}

/// The host's monotonic clock; [`Clock::wait_until`] sleeps to an absolute time.
#[derive(Clone, Copy, Debug, Default)]
pub struct MonotonicClock;

/// A sleep the OS refused.
#[derive(Debug)]
pub struct SleepError(pub io::Error);

impl fmt::Display for SleepError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "clock: the sleep failed: {}", self.0)
    }
}

impl std::error::Error for SleepError {}

impl Error for SleepError {
    /// The OS error's kind: signals that kept interrupting the sleep past its retries
    /// are transient, anything else (EINVAL, ENOTSUP) other.
    fn kind(&self) -> ErrorKind {
        ErrorKind::from(&self.0)
    }
}

impl ErrorType for MonotonicClock {
    type Error = SleepError;
}

impl Clock for MonotonicClock {
    fn now_ns(&mut self) -> u64 {
        monotonic_ns()
    }

    fn wait_until(&mut self, t_ns: u64) -> Result<(), SleepError> {
        let t = libc::timespec {
            tv_sec: (t_ns / 1_000_000_000) as libc::time_t,
            tv_nsec: (t_ns % 1_000_000_000) as libc::c_long,
        };
        // A signal interrupts the sleep: sleep again to the same absolute time (a
        // handful of signals at most; each retry is to the same deadline).
        for _ in 0..16 {
            // SAFETY: clock_nanosleep reads `t`; the remainder is unused with TIMER_ABSTIME.
            let r = unsafe {
                libc::clock_nanosleep(libc::CLOCK_MONOTONIC, libc::TIMER_ABSTIME, &t, core::ptr::null_mut())
            };
            match r {
                0 => return Ok(()),
                libc::EINTR => continue,
                e => return Err(SleepError(io::Error::from_raw_os_error(e))),
            }
        }
        Err(SleepError(io::Error::from(io::ErrorKind::Interrupted)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn absolute_waits_never_return_early_and_the_past_returns_at_once() {
        let mut clock = MonotonicClock;
        let start = clock.now_ns();
        for k in 1..=20u64 {
            let due = start + k * 500_000;
            clock.wait_until(due).unwrap();
            assert!(clock.now_ns() >= due, "woke before {due}");
        }
        // A deadline already past: no sleep, and still no error.
        let now = clock.now_ns();
        clock.wait_until(now - 1_000_000).unwrap();
    }

    #[test]
    fn a_missing_cpu_is_named_with_the_allowed_ones_as_ranges() {
        let e = RtError::NoSuchCpu { cpu: 12, allowed: std::vec![0, 1, 2, 3, 6, 8, 9] };
        assert_eq!(
            std::string::ToString::to_string(&e),
            "CPU 12 does not exist here: this process may run on 7 CPUs (0-3, 6, 8-9)"
        );
        let mine = check_cpu(usize::MAX).unwrap_err();
        assert!(matches!(&mine, RtError::NoSuchCpu { allowed, .. } if !allowed.is_empty()), "{mine}");
    }

    // clock_nanosleep cannot be made to fail on demand: its errors as the sleep builds them.
    #[test]
    fn sleep_errors_have_the_kind_of_their_os_error() {
        let interrupted = SleepError(io::Error::from(io::ErrorKind::Interrupted));
        assert_eq!(interrupted.kind(), ErrorKind::Transient);
        let invalid = SleepError(io::Error::from_raw_os_error(libc::EINVAL));
        assert_eq!(invalid.kind(), ErrorKind::Other);
    }
}
