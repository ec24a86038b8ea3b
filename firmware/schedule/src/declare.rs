//! [`declare!`]: the schedule's declaration, in the manner of RTIC's `#[app]` without a
//! procedural macro.

/// Declares a static schedule: generates the task enum and the [`Schedule`](crate::Schedule)
/// constant, and fails compilation when [`Schedule::validate`](crate::Schedule::validate)
/// finds a broken rule or when the resources are not exactly the fields of the state
/// struct (it must be in scope by its name, its fields visible).
///
/// ```text
/// declare! {
///     /// docs
///     pub enum Task;
///     /// docs
///     pub const SCHEDULE: Schedule<WorkType> = {
///         tick_ns: …, tick_budget_ns: …,
///         tasks: { /// docs
///                  Variant = "name" { period_ticks: …, budget_ns: …, work: … }, … },
///         order: [Variant, …],
///         resources: StateStruct {
///             field: Owner,                   // the owner's alone
///             field: Owner with [Other, …],   // the owner's, shared with the others
///             field: read_only,               // written by no task
///             …
///         },
///     };
/// }
/// ```
///
/// The enum's variants are the tasks in declaration order, with `ALL`, `id()` (the index
/// into the schedule's tasks) and `name()`. The crate's example is a whole declaration.
///
/// Budgets over the tick's budget do not compile:
///
/// ```compile_fail
/// # pub struct State { image: [u8; 16], command: f64 }
/// schedule::declare! {
/// #   /// Tasks.
///     pub enum Task;
/// #   /// Schedule.
///     pub const SCHEDULE: Schedule<()> = {
///         tick_ns: 1_000_000,
///         tick_budget_ns: 500_000,
///         tasks: {
/// #           /// Sense.
///             Sense = "sense" { period_ticks: 1, budget_ns: 400_000, work: () },
/// #           /// Act.
///             Act = "act" { period_ticks: 1, budget_ns: 200_000, work: () },
///         },
///         order: [Sense, Act],
///         resources: State { image: Sense, command: Act },
///     };
/// }
/// ```
///
/// nor a task that never runs:
///
/// ```compile_fail
/// # pub struct State { image: [u8; 16], command: f64 }
/// schedule::declare! {
/// #   /// Tasks.
///     pub enum Task;
/// #   /// Schedule.
///     pub const SCHEDULE: Schedule<()> = {
///         tick_ns: 1_000_000,
///         tick_budget_ns: 500_000,
///         tasks: {
/// #           /// Sense.
///             Sense = "sense" { period_ticks: 1, budget_ns: 200_000, work: () },
/// #           /// Act.
///             Act = "act" { period_ticks: 1, budget_ns: 100_000, work: () },
///         },
///         order: [Sense],
///         resources: State { image: Sense, command: Act },
///     };
/// }
/// ```
///
/// nor a resource with two owners:
///
/// ```compile_fail
/// # pub struct State { image: [u8; 16], command: f64 }
/// schedule::declare! {
/// #   /// Tasks.
///     pub enum Task;
/// #   /// Schedule.
///     pub const SCHEDULE: Schedule<()> = {
///         tick_ns: 1_000_000,
///         tick_budget_ns: 500_000,
///         tasks: {
/// #           /// Sense.
///             Sense = "sense" { period_ticks: 1, budget_ns: 200_000, work: () },
/// #           /// Act.
///             Act = "act" { period_ticks: 1, budget_ns: 100_000, work: () },
///         },
///         order: [Sense, Act],
///         resources: State { image: Sense, command: Act, image: Act },
///     };
/// }
/// ```
///
/// nor a state field left out of the resources (rustc's error calls it an inaccessible
/// field: the pattern that checks the fields comes from this macro):
///
/// ```compile_fail
/// # pub struct State { image: [u8; 16], command: f64 }
/// schedule::declare! {
/// #   /// Tasks.
///     pub enum Task;
/// #   /// Schedule.
///     pub const SCHEDULE: Schedule<()> = {
///         tick_ns: 1_000_000,
///         tick_budget_ns: 500_000,
///         tasks: {
/// #           /// Sense.
///             Sense = "sense" { period_ticks: 1, budget_ns: 200_000, work: () },
/// #           /// Act.
///             Act = "act" { period_ticks: 1, budget_ns: 100_000, work: () },
///         },
///         order: [Sense, Act],
///         resources: State { image: Sense },
///     };
/// }
/// ```
///
/// while the same declaration, right, does:
///
/// ```
/// # pub struct State { image: [u8; 16], command: f64 }
/// schedule::declare! {
/// #   /// Tasks.
///     pub enum Task;
/// #   /// Schedule.
///     pub const SCHEDULE: Schedule<()> = {
///         tick_ns: 1_000_000,
///         tick_budget_ns: 500_000,
///         tasks: {
/// #           /// Sense.
///             Sense = "sense" { period_ticks: 1, budget_ns: 200_000, work: () },
/// #           /// Act.
///             Act = "act" { period_ticks: 1, budget_ns: 100_000, work: () },
///         },
///         order: [Sense, Act],
///         resources: State { image: Sense, command: Act },
///     };
/// }
/// # fn main() { assert_eq!(SCHEDULE.validate(), Ok(())); }
/// ```
#[macro_export]
macro_rules! declare {
    (@access $task:ident, read_only, []) => {
        $crate::Access::ReadOnly
    };
    (@access $task:ident, $owner:ident, [$($user:ident),*]) => {
        $crate::Access::Owned {
            owner: $task::$owner as $crate::TaskId,
            shared_with: &[$($task::$user as $crate::TaskId),*],
        }
    };
    (
        $(#[$task_attr:meta])*
        $task_vis:vis enum $task:ident;
        $(#[$schedule_attr:meta])*
        $schedule_vis:vis const $schedule:ident: Schedule<$work:ty> = {
            tick_ns: $tick_ns:expr,
            tick_budget_ns: $tick_budget_ns:expr,
            tasks: {
                $(
                    $(#[$variant_attr:meta])*
                    $variant:ident = $name:literal {
                        period_ticks: $period_ticks:expr,
                        budget_ns: $budget_ns:expr,
                        work: $bound:expr $(,)?
                    }
                ),+ $(,)?
            },
            order: [$($step:ident),+ $(,)?],
            resources: $state:ident {
                $($resource:ident: $owner:ident $(with [$($user:ident),+ $(,)?])?),+ $(,)?
            } $(,)?
        };
    ) => {
        $(#[$task_attr])*
        #[derive(Clone, Copy, Debug, PartialEq, Eq)]
        $task_vis enum $task {
            $($(#[$variant_attr])* $variant),+
        }

        impl $task {
            /// Every task, by id.
            pub const ALL: [Self; [$($name),+].len()] = [$(Self::$variant),+];

            /// Its index in the schedule's tasks.
            pub const fn id(self) -> $crate::TaskId {
                self as $crate::TaskId
            }

            /// Its name in reports.
            pub const fn name(self) -> &'static str {
                match self {
                    $(Self::$variant => $name),+
                }
            }
        }

        $(#[$schedule_attr])*
        $schedule_vis const $schedule: $crate::Schedule<$work> = $crate::Schedule {
            tick_ns: $tick_ns,
            tick_budget_ns: $tick_budget_ns,
            tasks: &[$($crate::TaskDecl {
                name: $name,
                period_ticks: $period_ticks,
                budget_ns: $budget_ns,
                work: $bound,
            }),+],
            order: &[$($task::$step as $crate::TaskId),+],
            resources: &[$($crate::Resource {
                name: ::core::stringify!($resource),
                access: $crate::declare!(@access $task, $owner, [$($($user),+)?]),
            }),+],
        };

        // The rules, checked while the declaring crate compiles.
        const _: () = if let ::core::result::Result::Err(e) = $schedule.validate() {
            ::core::panic!("{}", e.message())
        };

        // The resources are the state's fields, each once: a field left out, a name that
        // is no field, or one declared twice, is a compile error here.
        const _: fn(&$state) = |state| {
            let $state { $($resource: _),+ } = state;
        };
    };
}
