//! Buffer stamps to mid-exposure times, sequence gaps, and the no-frame watchdog: pure
//! arithmetic on numbers the device hands over.

use super::Problem;

/// `V4L2_BUF_FLAG_TIMESTAMP_MASK`: which clock stamped the buffer.
const TIMESTAMP_MASK: u32 = 0x0000_e000;
/// `V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC`: CLOCK_MONOTONIC.
const TIMESTAMP_MONOTONIC: u32 = 0x0000_2000;
/// `V4L2_BUF_FLAG_TSTAMP_SRC_MASK`: which moment of the frame the stamp is.
const TSTAMP_SRC_MASK: u32 = 0x0007_0000;
/// `V4L2_BUF_FLAG_TSTAMP_SRC_SOE`: start of exposure (else end of frame, `..._EOF` = 0).
const TSTAMP_SRC_SOE: u32 = 0x0001_0000;

/// A `struct timeval` (s, µs) as ns, or `None` if it is negative or out of range.
pub fn timeval_ns(sec: i64, usec: i64) -> Option<u64> {
    if !(0..1_000_000).contains(&usec) {
        return None;
    }
    let sec = u64::try_from(sec).ok()?;
    sec.checked_mul(1_000_000_000)?.checked_add(u64::try_from(usec).ok()? * 1000)
}

/// The middle of the exposure of a buffer stamped `stamp_ns` with buffer `flags`, for an
/// exposure of `exposure_ns`, on CLOCK_MONOTONIC.
///
/// A start-of-exposure stamp (`TSTAMP_SRC_SOE`, what uvcvideo sets) moves forward by half
/// the exposure; an end-of-frame stamp (`TSTAMP_SRC_EOF`) is taken as the end of the
/// exposure and moves back by half of it — a rolling shutter's readout time is not known
/// to V4L2 and is not subtracted. Stamps on any other clock (`TIMESTAMP_COPY`,
/// `TIMESTAMP_UNKNOWN`) are refused: guessing an offset would put every observation of
/// the ball at the wrong time.
pub fn mid_exposure_ns(stamp_ns: u64, flags: u32, exposure_ns: u64) -> Result<u64, Problem> {
    if flags & TIMESTAMP_MASK != TIMESTAMP_MONOTONIC {
        return Err(Problem::ClockNotMonotonic { flags });
    }
    let half = exposure_ns / 2;
    Ok(if flags & TSTAMP_SRC_MASK == TSTAMP_SRC_SOE {
        stamp_ns.saturating_add(half)
    } else {
        stamp_ns.saturating_sub(half)
    })
}

/// Frames lost between buffers, from their V4L2 sequence numbers.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SequenceGaps {
    last: Option<u32>,
}

impl SequenceGaps {
    /// Frames skipped before the frame numbered `sequence`. Counting wraps at 2³²; a
    /// sequence that goes back (a restarted stream) counts nothing and starts afresh.
    pub fn next(&mut self, sequence: u32) -> u32 {
        let gap = match self.last {
            Some(last) => sequence.wrapping_sub(last).wrapping_sub(1),
            None => 0,
        };
        self.last = Some(sequence);
        // A "gap" of more than half the range is a step back, not 2 billion lost frames.
        if gap > u32::MAX / 2 { 0 } else { gap }
    }
}

/// No new frame for too long: the camera stalled or stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Watchdog {
    timeout_ns: u64,
    first_timeout_ns: u64,
    since_ns: u64,
    seen: u64,
}

impl Watchdog {
    /// A watchdog started at `now_ns`, allowing `timeout_ns` between frames and
    /// `first_timeout_ns` for the first (stream start-up is slower on UVC).
    pub fn new(now_ns: u64, timeout_ns: u64, first_timeout_ns: u64) -> Self {
        Self { timeout_ns, first_timeout_ns, since_ns: now_ns, seen: 0 }
    }

    /// Frames have arrived `arrived` times in all, seen at `now_ns`: `Err(silent_ns)` if
    /// the count has not moved for longer than the allowed time.
    pub fn check(&mut self, arrived: u64, now_ns: u64) -> Result<(), u64> {
        if arrived != self.seen {
            self.seen = arrived;
            self.since_ns = now_ns;
            return Ok(());
        }
        let silent = now_ns.saturating_sub(self.since_ns);
        let allowed = if arrived == 0 { self.first_timeout_ns } else { self.timeout_ns };
        if silent > allowed { Err(silent) } else { Ok(()) }
    }
}
