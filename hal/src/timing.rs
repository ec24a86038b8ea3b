//! Timing on the host's clock: percentiles of durations, fixed histograms for the
//! real-time loop, and the stopwatch that times the firmware's tasks through its
//! [`TaskProbe`] (the firmware itself has no clock).

use std::time::{Duration, Instant};
use std::vec;
use std::vec::Vec;

use firmware::catcher::{TASK_BUDGETS_NS, Task, TaskProbe};
use serde::Serialize;

/// The tasks of the static schedule.
pub const TASKS: usize = TASK_BUDGETS_NS.len();

/// Percentiles of a set of durations, µs.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Spread {
    /// Smallest.
    pub min_us: f64,
    /// Median.
    pub p50_us: f64,
    /// 99th percentile.
    pub p99_us: f64,
    /// 99.9th percentile.
    pub p999_us: f64,
    /// Largest.
    pub max_us: f64,
}

impl Spread {
    /// The spread of `ns` (ns); all zero if empty.
    pub fn of(mut ns: Vec<u64>) -> Self {
        ns.sort_unstable();
        let at = |q: f64| {
            let i = ((ns.len() as f64 - 1.0) * q).round() as usize;
            ns.get(i).map_or(0.0, |&x| x as f64 * 1e-3)
        };
        Self { min_us: at(0.0), p50_us: at(0.5), p99_us: at(0.99), p999_us: at(0.999), max_us: at(1.0) }
    }
}

/// Durations in 1 µs bins up to 4 ms, and one bin above; allocated once.
#[derive(Clone, Debug)]
pub struct Histogram {
    counts: Vec<u64>,
    max_ns: u64,
}

/// Bins of 1 µs below the overflow bin.
const BINS: usize = 4000;

impl Default for Histogram {
    fn default() -> Self {
        Self { counts: vec![0; BINS + 1], max_ns: 0 }
    }
}

impl Histogram {
    /// Counts one duration, ns.
    pub fn add(&mut self, ns: u64) {
        let bin = usize::try_from(ns / 1000).unwrap_or(BINS).min(BINS);
        if let Some(c) = self.counts.get_mut(bin) {
            *c += 1;
        }
        self.max_ns = self.max_ns.max(ns);
    }

    /// The percentiles, each a bin's upper edge (µs); the max exact.
    pub fn spread(&self) -> Spread {
        let n: u64 = self.counts.iter().sum();
        let at = |q: f64| {
            let rank = ((n.saturating_sub(1)) as f64 * q).round() as u64;
            let mut seen = 0;
            for (bin, &c) in self.counts.iter().enumerate() {
                seen += c;
                if seen > rank {
                    return ((bin + 1) as f64).min(self.max_ns as f64 * 1e-3);
                }
            }
            0.0
        };
        let min = self.counts.iter().position(|&c| c > 0).map_or(0.0, |b| b as f64);
        Spread {
            min_us: min,
            p50_us: at(0.5),
            p99_us: at(0.99),
            p999_us: at(0.999),
            max_us: self.max_ns as f64 * 1e-3,
        }
    }

    /// The non-empty bins: (µs, count), the last one everything from 4 ms on.
    pub fn bins(&self) -> Vec<(usize, u64)> {
        self.counts.iter().enumerate().filter(|(_, c)| **c > 0).map(|(b, c)| (b, *c)).collect()
    }
}

/// Reads the clock where each task begins and where the tick ends: one run's ns per task
/// (the servo task's two parts, the supervisor's pre-checks and the rest, add up).
pub struct Stopwatch {
    at: Instant,
    task: Option<Task>,
    /// This run's ns per task, by `Task as usize`.
    pub ns: [u64; TASKS],
}

impl Stopwatch {
    /// Started now, no task yet.
    pub fn start() -> Self {
        Self { at: Instant::now(), task: None, ns: [0; TASKS] }
    }

    fn lap(&mut self, next: Option<Task>) {
        let now = Instant::now();
        if let Some(t) = self.task {
            self.ns[t as usize] = self.ns[t as usize].saturating_add(nanos(now - self.at));
        }
        (self.at, self.task) = (now, next);
    }
}

impl TaskProbe for Stopwatch {
    fn begin(&mut self, task: Task) {
        self.lap(Some(task));
    }

    fn end(&mut self) {
        self.lap(None);
    }
}

/// A duration, ns (saturating).
pub fn nanos(d: Duration) -> u64 {
    u64::try_from(d.as_nanos()).unwrap_or(u64::MAX)
}
