//! The static schedule of a controller that runs one tick at a time, declared in RTIC's
//! manner and checked when the declaring crate compiles.
//!
//! [`declare!`] states, once and statically:
//!
//! - the **tasks**, each with its **period** (in ticks), its time **budget** per tick and
//!   its **work bound**: what it may count in one tick, in the declaring crate's own type;
//! - their **order** in a tick. Tasks run to completion, one after another, on one priority
//!   level: none preempts another, so no resource needs a lock. A task may appear more than
//!   once when its work is split around the others' (a supervisor's pre-checks first, say);
//! - the **resources**: every field of the controller's state, each owned by the one task
//!   that does its work on it and shared with the others named beside it, or read-only.
//!
//! It generates the task enum (its variants' ids index [`Schedule::tasks`]) and the
//! [`Schedule`] constant, and fails compilation when the declaration breaks a rule of
//! [`Schedule::validate`] (budgets over the tick's, a task that never runs, a resource
//! declared twice, …) or when the resources are not exactly the state's fields. Periods are
//! counted in ticks, so one that is not a whole number of ticks cannot be written.
//!
//! The crate has no clock and no executor. Time is the tick count the caller passes in,
//! and the controller calls its tasks itself, in the declared order; its tests check the
//! calls against [`Schedule::order`]. Long work is sliced across ticks and its result is
//! published on fixed ticks (**logical execution time**), so outputs depend on the tick
//! count, never on how long a task took: that is what makes a replay bit-exact.
//!
//! ```
//! /// A toy controller's state.
//! pub struct State {
//!     gains: [f64; 2],
//!     image: [u8; 16],
//!     estimate: f64,
//!     command: f64,
//! }
//!
//! schedule::declare! {
//!     /// The toy's tasks.
//!     pub enum Task;
//!     /// The toy's schedule.
//!     pub const SCHEDULE: Schedule<u32> = {
//!         tick_ns: 1_000_000,
//!         tick_budget_ns: 500_000,
//!         tasks: {
//!             /// Reads the image.
//!             Sense = "sense" { period_ticks: 1, budget_ns: 200_000, work: 16 },
//!             /// Moves the arm.
//!             Act = "act" { period_ticks: 1, budget_ns: 100_000, work: 0 },
//!         },
//!         order: [Sense, Act],
//!         resources: State {
//!             gains: read_only,
//!             image: Sense,
//!             estimate: Sense with [Act],
//!             command: Act,
//!         },
//!     };
//! }
//!
//! assert_eq!(SCHEDULE.order, [Task::Sense.id(), Task::Act.id()]);
//! assert_eq!(SCHEDULE.tasks[Task::Sense.id()].work, 16);
//! assert_eq!(Task::ALL.map(Task::name), ["sense", "act"]);
//! ```
#![no_std]
#![deny(unsafe_code)]
#![deny(missing_docs)]
#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used, clippy::panic))]

mod declare;

/// A task's id: its index in [`Schedule::tasks`].
pub type TaskId = usize;

/// One task of the schedule.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TaskDecl<W> {
    /// Its name in reports.
    pub name: &'static str,
    /// It runs on the ticks that are multiples of this.
    pub period_ticks: u32,
    /// Its compute time budget per tick, ns.
    pub budget_ns: u64,
    /// The most work it may do in one tick.
    pub work: W,
}

/// Who may touch a resource during a tick.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Access {
    /// `owner` does its work on it; the tasks in `shared_with` also read it or reset it.
    Owned {
        /// The task whose work it is.
        owner: TaskId,
        /// The other tasks that touch it; empty for a task's own (RTIC's local) resource.
        shared_with: &'static [TaskId],
    },
    /// Read by any task, written by none (set before the first tick).
    ReadOnly,
}

/// One resource: a field of the controller's state.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Resource {
    /// The field's name.
    pub name: &'static str,
    /// Who may touch it.
    pub access: Access,
}

/// The whole static schedule. [`declare!`] builds one and checks it with
/// [`Schedule::validate`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Schedule<W: 'static> {
    /// The tick, ns.
    pub tick_ns: u64,
    /// The compute budget of a whole tick, ns: what the tasks' budgets must fit in.
    pub tick_budget_ns: u64,
    /// The tasks, by [`TaskId`].
    pub tasks: &'static [TaskDecl<W>],
    /// The order the tasks run in within a tick.
    pub order: &'static [TaskId],
    /// The resources and who may touch them.
    pub resources: &'static [Resource],
}

/// A broken rule of a [`Schedule`]: the first one [`Schedule::validate`] finds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ScheduleError {
    /// The tick is zero ns long.
    ZeroTick,
    /// The tick's compute budget is longer than the tick.
    TickBudgetOverTick,
    /// No task is declared.
    NoTasks,
    /// This task's name is an earlier task's.
    DuplicateTask(TaskId),
    /// This task's period is zero ticks.
    ZeroPeriod(TaskId),
    /// This task's budget is zero: any run would overrun it.
    ZeroBudget(TaskId),
    /// On a tick where every task runs (tick 0), their budgets add up to more than the
    /// tick's.
    BudgetsOverTick,
    /// The order or a resource names this task, which is not declared.
    UnknownTask(TaskId),
    /// This task is declared but not in the order: it would never run.
    NotInOrder(TaskId),
    /// The order runs a task twice in a row, at this position: that is one step, not two.
    RepeatedStep(usize),
    /// This resource's name is an earlier resource's: it would have two owners.
    DuplicateResource(usize),
    /// This resource is shared with its own owner, or with a task twice.
    SharedTwice(usize),
}

impl ScheduleError {
    /// What is wrong, for the compile error.
    pub const fn message(self) -> &'static str {
        match self {
            Self::ZeroTick => "the tick is zero ns long",
            Self::TickBudgetOverTick => "the tick's compute budget is longer than the tick",
            Self::NoTasks => "no task is declared",
            Self::DuplicateTask(_) => "two tasks have the same name",
            Self::ZeroPeriod(_) => "a task's period is zero ticks",
            Self::ZeroBudget(_) => "a task's budget is zero",
            Self::BudgetsOverTick => "the tasks' budgets add up to more than the tick's budget",
            Self::UnknownTask(_) => "the order or a resource names a task that is not declared",
            Self::NotInOrder(_) => "a task is not in the order: it would never run",
            Self::RepeatedStep(_) => "the order runs a task twice in a row",
            Self::DuplicateResource(_) => "a resource is declared twice",
            Self::SharedTwice(_) => "a resource is shared with its owner, or with a task twice",
        }
    }
}

impl<W> Schedule<W> {
    /// Checks every rule of [`ScheduleError`]; `const`, so that [`declare!`] can check the
    /// declaration while it compiles.
    pub const fn validate(&self) -> Result<(), ScheduleError> {
        if self.tick_ns == 0 {
            return Err(ScheduleError::ZeroTick);
        }
        if self.tick_budget_ns > self.tick_ns {
            return Err(ScheduleError::TickBudgetOverTick);
        }
        if self.tasks.is_empty() {
            return Err(ScheduleError::NoTasks);
        }
        let mut total_ns: u64 = 0;
        let mut task = 0;
        while task < self.tasks.len() {
            let decl = &self.tasks[task];
            let mut earlier = 0;
            while earlier < task {
                if str_eq(self.tasks[earlier].name, decl.name) {
                    return Err(ScheduleError::DuplicateTask(task));
                }
                earlier += 1;
            }
            if decl.period_ticks == 0 {
                return Err(ScheduleError::ZeroPeriod(task));
            }
            if decl.budget_ns == 0 {
                return Err(ScheduleError::ZeroBudget(task));
            }
            total_ns = total_ns.saturating_add(decl.budget_ns);
            if !contains(self.order, task) {
                return Err(ScheduleError::NotInOrder(task));
            }
            task += 1;
        }
        // Every period divides tick 0, so on that tick every task runs.
        if total_ns > self.tick_budget_ns {
            return Err(ScheduleError::BudgetsOverTick);
        }
        let mut step = 0;
        while step < self.order.len() {
            let task = self.order[step];
            if task >= self.tasks.len() {
                return Err(ScheduleError::UnknownTask(task));
            }
            if step > 0 && self.order[step - 1] == task {
                return Err(ScheduleError::RepeatedStep(step));
            }
            step += 1;
        }
        self.validate_resources()
    }

    const fn validate_resources(&self) -> Result<(), ScheduleError> {
        let mut resource = 0;
        while resource < self.resources.len() {
            let r = &self.resources[resource];
            let mut earlier = 0;
            while earlier < resource {
                if str_eq(self.resources[earlier].name, r.name) {
                    return Err(ScheduleError::DuplicateResource(resource));
                }
                earlier += 1;
            }
            if let Access::Owned { owner, shared_with } = r.access {
                if owner >= self.tasks.len() {
                    return Err(ScheduleError::UnknownTask(owner));
                }
                let mut i = 0;
                while i < shared_with.len() {
                    let task = shared_with[i];
                    if task >= self.tasks.len() {
                        return Err(ScheduleError::UnknownTask(task));
                    }
                    let (before, _) = shared_with.split_at(i);
                    if task == owner || contains(before, task) {
                        return Err(ScheduleError::SharedTwice(resource));
                    }
                    i += 1;
                }
            }
            resource += 1;
        }
        Ok(())
    }
}

/// `a == b`, in a `const fn`.
const fn str_eq(a: &str, b: &str) -> bool {
    let (a, b) = (a.as_bytes(), b.as_bytes());
    if a.len() != b.len() {
        return false;
    }
    let mut i = 0;
    while i < a.len() {
        if a[i] != b[i] {
            return false;
        }
        i += 1;
    }
    true
}

/// Whether `tasks` holds `task`, in a `const fn`.
const fn contains(tasks: &[TaskId], task: TaskId) -> bool {
    let mut i = 0;
    while i < tasks.len() {
        if tasks[i] == task {
            return true;
        }
        i += 1;
    }
    false
}

#[cfg(test)]
mod tests;
