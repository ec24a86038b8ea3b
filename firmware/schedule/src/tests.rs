use super::*;

/// A toy controller's state.
#[expect(dead_code, reason = "only its fields' names matter")]
struct State {
    gains: [f64; 2],
    image: [u8; 16],
    estimate: f64,
    command: f64,
}

declare! {
    /// The toy's tasks.
    enum Task;
    /// The toy's schedule.
    const SCHEDULE: Schedule<u32> = {
        tick_ns: 1_000_000,
        tick_budget_ns: 500_000,
        tasks: {
            /// Checks inputs, then acts.
            Act = "act" { period_ticks: 1, budget_ns: 100_000, work: 0 },
            /// Reads the image.
            Sense = "sense" { period_ticks: 2, budget_ns: 200_000, work: 16 },
        },
        order: [Act, Sense, Act],
        resources: State {
            gains: read_only,
            image: Sense,
            estimate: Sense with [Act],
            command: Act,
        },
    };
}

#[test]
fn the_declaration_is_the_schedule() {
    assert_eq!(Task::ALL, [Task::Act, Task::Sense]);
    assert_eq!(Task::ALL.map(Task::id), [0, 1]);
    assert_eq!(Task::ALL.map(Task::name), ["act", "sense"]);
    assert_eq!(SCHEDULE.order, [0, 1, 0]);
    assert_eq!(
        SCHEDULE.tasks[Task::Sense.id()],
        TaskDecl { name: "sense", period_ticks: 2, budget_ns: 200_000, work: 16 }
    );
    assert_eq!(
        SCHEDULE.resources,
        [
            Resource { name: "gains", access: Access::ReadOnly },
            Resource { name: "image", access: Access::Owned { owner: 1, shared_with: &[] } },
            Resource { name: "estimate", access: Access::Owned { owner: 1, shared_with: &[0] } },
            Resource { name: "command", access: Access::Owned { owner: 0, shared_with: &[] } },
        ]
    );
    assert_eq!(SCHEDULE.validate(), Ok(()));
}

const TASKS: [TaskDecl<()>; 2] = [
    TaskDecl { name: "a", period_ticks: 1, budget_ns: 100, work: () },
    TaskDecl { name: "b", period_ticks: 1, budget_ns: 100, work: () },
];

/// A valid schedule, to break one rule at a time.
const VALID: Schedule<()> = Schedule {
    tick_ns: 1_000,
    tick_budget_ns: 300,
    tasks: &TASKS,
    order: &[0, 1],
    resources: &[
        Resource { name: "x", access: Access::Owned { owner: 0, shared_with: &[1] } },
        Resource { name: "y", access: Access::ReadOnly },
    ],
};

/// [`TASKS`] with task `i` declared as `decl`.
const fn with_task(i: usize, decl: TaskDecl<()>) -> [TaskDecl<()>; 2] {
    let mut tasks = TASKS;
    tasks[i] = decl;
    tasks
}

/// Resource `x`, with `access`.
const fn x(access: Access) -> Resource {
    Resource { name: "x", access }
}

const fn owned(owner: TaskId, shared_with: &'static [TaskId]) -> Access {
    Access::Owned { owner, shared_with }
}

#[test]
fn each_broken_rule_is_found() {
    use ScheduleError::*;
    assert_eq!(VALID.validate(), Ok(()));
    let check = |s: Schedule<()>| s.validate().err();
    assert_eq!(check(Schedule { tick_ns: 0, tick_budget_ns: 0, ..VALID }), Some(ZeroTick));
    assert_eq!(check(Schedule { tick_budget_ns: 1_001, ..VALID }), Some(TickBudgetOverTick));
    assert_eq!(check(Schedule { tasks: &[], order: &[], ..VALID }), Some(NoTasks));
    let tasks = |t: &'static [TaskDecl<()>]| check(Schedule { tasks: t, ..VALID });
    const TWICE: [TaskDecl<()>; 2] = with_task(1, TaskDecl { name: "a", ..TASKS[1] });
    assert_eq!(tasks(&TWICE), Some(DuplicateTask(1)));
    const NEVER: [TaskDecl<()>; 2] = with_task(1, TaskDecl { period_ticks: 0, ..TASKS[1] });
    assert_eq!(tasks(&NEVER), Some(ZeroPeriod(1)));
    const FREE: [TaskDecl<()>; 2] = with_task(0, TaskDecl { budget_ns: 0, ..TASKS[0] });
    assert_eq!(tasks(&FREE), Some(ZeroBudget(0)));
    assert_eq!(check(Schedule { tick_budget_ns: 199, ..VALID }), Some(BudgetsOverTick));
    const HUGE: [TaskDecl<()>; 2] = with_task(1, TaskDecl { budget_ns: u64::MAX, ..TASKS[1] });
    assert_eq!(tasks(&HUGE), Some(BudgetsOverTick), "a sum that would overflow");
    assert_eq!(check(Schedule { order: &[0], ..VALID }), Some(NotInOrder(1)));
    assert_eq!(check(Schedule { order: &[0, 1, 2], ..VALID }), Some(UnknownTask(2)));
    assert_eq!(check(Schedule { order: &[0, 1, 1], ..VALID }), Some(RepeatedStep(2)));
    assert_eq!(check(Schedule { order: &[1, 0, 1], ..VALID }), None, "split around another");
    let resources = |r: &'static [Resource]| check(Schedule { resources: r, ..VALID });
    const TWO_OWNERS: &[Resource] = &[x(owned(0, &[])), x(owned(1, &[]))];
    assert_eq!(resources(TWO_OWNERS), Some(DuplicateResource(1)));
    const UNKNOWN_OWNER: &[Resource] = &[x(owned(2, &[]))];
    assert_eq!(resources(UNKNOWN_OWNER), Some(UnknownTask(2)));
    const UNKNOWN_USER: &[Resource] = &[x(owned(0, &[3]))];
    assert_eq!(resources(UNKNOWN_USER), Some(UnknownTask(3)));
    const WITH_ITS_OWNER: &[Resource] = &[x(owned(0, &[0]))];
    assert_eq!(resources(WITH_ITS_OWNER), Some(SharedTwice(0)));
    const WITH_ONE_TWICE: &[Resource] = &[x(owned(0, &[1, 1]))];
    assert_eq!(resources(WITH_ONE_TWICE), Some(SharedTwice(0)));
}
