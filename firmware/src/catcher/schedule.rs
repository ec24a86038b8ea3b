//! The static schedule (docs/design.md §3), declared with the `schedule` crate: the 2 ms
//! tick, its tasks in their order, each one's time budget and work bound, and which task
//! owns each field of [`Catcher`]. The declaration is checked when the firmware compiles; the
//! tick's cost is bounded by construction, a test checks every tick of a campaign against
//! the work bounds, and `eyecatch-rt wcet` times the tasks against the budgets through a
//! [`TaskProbe`].

use serde::{Deserialize, Serialize};

use super::Catcher;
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
    /// No work: the servo task's bound (its work is fixed, nothing to count).
    pub const NONE: TickWork = TickWork {
        pixels: 0,
        linear_solves: 0,
        lm_iterations: 0,
        lm_observations: 0,
        candidates: 0,
        reach_steps: 0,
    };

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

    /// The sum of each count: the work of two tasks together.
    const fn plus(&self, other: &TickWork) -> TickWork {
        TickWork {
            pixels: self.pixels + other.pixels,
            linear_solves: self.linear_solves + other.linear_solves,
            lm_iterations: self.lm_iterations + other.lm_iterations,
            lm_observations: self.lm_observations + other.lm_observations,
            candidates: self.candidates + other.candidates,
            reach_steps: self.reach_steps + other.reach_steps,
        }
    }
}

/// The whole tick's compute budget, ns: 30 % of the 2 ms tick (docs/design.md §3), leaving
/// the rest to the OS and device I/O.
pub const TICK_BUDGET_NS: u64 = 600_000;

schedule::declare! {
    /// The static schedule's tasks, one per time-budget row of docs/design.md §3. A tick runs
    /// them in [`SCHEDULE`]'s order, `Servo` (the supervisor's pre-checks), `Vision`,
    /// `Estimator`, `Planner`, `Servo`, and stops after the first when a fault is latched.
    pub enum Task;

    /// The static schedule: every task every tick, in one fixed order, within its budget
    /// (this machine's, docs/design.md §3) and its work bound; and who touches each field of
    /// [`Catcher`] (resetting the throw's state, `forget_throw`, counts as touching it).
    pub const SCHEDULE: Schedule<TickWork> = {
        tick_ns: TICK_NS,
        tick_budget_ns: TICK_BUDGET_NS,
        tasks: {
            /// Vision: at most one frame.
            Vision = "vision" {
                period_ticks: 1,
                budget_ns: 150_000,
                work: TickWork { pixels: MAX_FRAME_SAMPLES, ..TickWork::NONE },
            },
            /// Observation assembly (with the phase entry on the release) and the estimator slice.
            Estimator = "estimator" {
                period_ticks: 1,
                budget_ns: 300_000,
                work: TickWork {
                    linear_solves: 1,
                    lm_iterations: 1,
                    lm_observations: ObservationBuffer::<512>::CAPACITY,
                    ..TickWork::NONE
                },
            },
            /// The planner slice.
            Planner = "planner" {
                period_ticks: 1,
                budget_ns: 100_000,
                work: TickWork {
                    candidates: MAX_CANDIDATES,
                    reach_steps: MAX_REACH_STEPS_PER_TICK,
                    ..TickWork::NONE
                },
            },
            /// Supervisor pre-checks; then the decisions, servo laws (5)–(7) with redundancy
            /// resolution, hand logic and supervisor post-checks (or the safe stop).
            Servo = "servo" { period_ticks: 1, budget_ns: 50_000, work: TickWork::NONE },
        },
        order: [Servo, Vision, Estimator, Planner, Servo],
        resources: Catcher {
            config: read_only,
            chain: read_only,
            limits: read_only,
            cost: read_only,
            model: read_only,
            detector: Vision with [Servo],
            frame_errors: Vision,
            observations: Estimator with [Servo],
            observation_errors: Estimator,
            lm: Estimator with [Servo],
            lm_running: Estimator with [Planner, Servo],
            pending: Estimator with [Servo],
            estimate: Estimator with [Planner, Servo],
            t0_ns: Estimator with [Planner, Servo],
            release_ns: Estimator with [Servo],
            last_detection: Estimator with [Servo],
            previous_detection: Estimator with [Servo],
            search: Planner with [Estimator, Servo],
            search_due: Planner with [Estimator, Servo],
            unreachable_searches: Planner with [Estimator, Servo],
            catches: Planner with [Estimator, Servo],
            catch_q: Planner with [Estimator, Servo],
            commit: Planner with [Estimator, Servo],
            phase: Servo with [Estimator, Planner],
            fault: Servo with [Estimator],
            history: Servo with [Estimator],
            arm: Servo with [Estimator, Planner],
            command: Servo with [Estimator, Planner],
            gate: Servo,
            transients: Servo,
            path: Servo with [Estimator, Planner],
            joint_move: Servo with [Estimator],
            first_tick_ns: Servo,
            hand_sent: Servo,
            hand_readings: Servo,
            twist: Servo,
        },
    };
}

/// The declared bound of every task in one tick: the sum of the tasks' (each count is one
/// task's work).
pub const WORK_BOUNDS: TickWork = {
    let mut bound = TickWork::NONE;
    let mut task = 0;
    while task < SCHEDULE.tasks.len() {
        bound = bound.plus(&SCHEDULE.tasks[task].work);
        task += 1;
    }
    bound
};

/// Each task's time budget per tick, ns, in [`Task`] order (from [`SCHEDULE`]).
pub const TASK_BUDGETS_NS: [(Task, u64); Task::ALL.len()] = {
    let mut budgets = [(Task::Vision, 0); Task::ALL.len()];
    let mut task = 0;
    while task < budgets.len() {
        budgets[task] = (Task::ALL[task], SCHEDULE.tasks[task].budget_ns);
        task += 1;
    }
    budgets
};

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
