//! The static schedule's period, its tasks, and each task's declared work bound and time
//! budget (docs/design.md §3): the tick's cost is bounded by construction, a test checks every
//! tick of a campaign against these counts, and `eyecatch-rt wcet` times the tasks
//! against the budgets through a [`TaskProbe`].

use serde::{Deserialize, Serialize};

use crate::catcher::config::MAX_REACH_STEPS_PER_TICK;
use crate::estimate::ObservationBuffer;
use crate::plan::MAX_CANDIDATES;
use crate::vision::MAX_FRAME_SAMPLES;

/// The servo tick, ns.
pub const TICK_NS: u64 = 2_000_000;
/// The servo tick, s.
pub const TICK_S: f64 = 0.002;

/// Work done by one tick, per task.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct TickWork {
    /// Vision: pixels classified (one window of one frame).
    pub pixels: usize,
    /// Estimator: linear solves (at n_l only).
    pub linear_solves: u32,
    /// Estimator: LM iterations, each one pass over the snapshot.
    pub lm_iterations: u32,
    /// Estimator: observations in that pass (or in the linear solve).
    pub lm_observations: usize,
    /// Planner: interception candidates laid out and priced.
    pub candidates: u32,
    /// Planner: reachability steps (FK, Jacobian, bounded SVD each).
    pub reach_steps: u32,
}

impl TickWork {
    /// Whether every count is within `bound`'s.
    pub fn within(&self, bound: &TickWork) -> bool {
        self.pixels <= bound.pixels
            && self.linear_solves <= bound.linear_solves
            && self.lm_iterations <= bound.lm_iterations
            && self.lm_observations <= bound.lm_observations
            && self.candidates <= bound.candidates
            && self.reach_steps <= bound.reach_steps
    }

    /// The larger of each count: the most work of two ticks, per task.
    pub fn max(&self, other: &TickWork) -> TickWork {
        TickWork {
            pixels: self.pixels.max(other.pixels),
            linear_solves: self.linear_solves.max(other.linear_solves),
            lm_iterations: self.lm_iterations.max(other.lm_iterations),
            lm_observations: self.lm_observations.max(other.lm_observations),
            candidates: self.candidates.max(other.candidates),
            reach_steps: self.reach_steps.max(other.reach_steps),
        }
    }
}

/// The declared bound of every task in one tick.
pub const WORK_BOUNDS: TickWork = TickWork {
    pixels: MAX_FRAME_SAMPLES,
    linear_solves: 1,
    lm_iterations: 1,
    lm_observations: ObservationBuffer::<512>::CAPACITY,
    candidates: MAX_CANDIDATES,
    reach_steps: MAX_REACH_STEPS_PER_TICK,
};

/// The static schedule's tasks, one per time-budget row of docs/design.md §3. A tick runs them
/// in the order `Servo` (the supervisor's pre-checks), `Vision`, `Estimator`, `Planner`,
/// `Servo`, and stops after the first when a fault is latched.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Task {
    /// Vision: at most one frame.
    Vision,
    /// Observation assembly (with the phase entry on the release) and the estimator slice.
    Estimator,
    /// The planner slice.
    Planner,
    /// Supervisor pre-checks; then the decisions, servo laws (5)–(7) with redundancy
    /// resolution, hand logic and supervisor post-checks (or the safe stop).
    Servo,
}

impl Task {
    /// Its name in reports.
    pub fn name(self) -> &'static str {
        match self {
            Task::Vision => "vision",
            Task::Estimator => "estimator",
            Task::Planner => "planner",
            Task::Servo => "servo",
        }
    }
}

/// The whole tick's compute budget, ns: 30 % of the 2 ms tick (docs/design.md §3), leaving
/// the rest to the OS and device I/O.
pub const TICK_BUDGET_NS: u64 = 600_000;

/// Each task's time budget per tick, ns, in [`Task`] order (docs/design.md §3, this machine).
pub const TASK_BUDGETS_NS: [(Task, u64); 4] =
    [(Task::Vision, 150_000), (Task::Estimator, 300_000), (Task::Planner, 100_000), (Task::Servo, 50_000)];

/// Told where each task of the static schedule begins, and when the tick ends: how a host
/// times the tasks (the firmware has no clock). It cannot change the tick's outputs.
pub trait TaskProbe {
    /// `task` begins (and the task before it, if any, ends).
    fn begin(&mut self, task: Task);
    /// The tick's last task ends.
    fn end(&mut self);
}

/// No probe: compiles to nothing.
impl TaskProbe for () {
    #[inline]
    fn begin(&mut self, _: Task) {}
    #[inline]
    fn end(&mut self) {}
}
