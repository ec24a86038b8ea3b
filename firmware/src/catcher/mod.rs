//! The catcher: the whole catch on a static 2 ms schedule behind one entry point,
//! [`Catcher::tick`] (docs/design.md §3).
//!
//! ```text
//!  WaitForThrow ──thrown──► Baseline ──n_l sightings──► Tracking ──stable or near──► Committed
//!       ▲                      │                          │                          │ contact
//!       │                      └──────── lost / unreachable / failed ───────────────┐ ▼
//!  ReturnHome ◄──────────────────────── Done(outcome) ◄───────────────────────── Catching
//!  (any phase) ──fault──► SafeStop (latched until reset)
//! ```
//!
//! Per tick, in the order [`SCHEDULE`] declares: inputs and supervisor pre-checks → vision
//! (at most one frame) → observation assembly → estimator slice → planner slice → phase
//! decisions → servo laws (5)–(7) → hand → supervisor post-checks → outputs. Each task's
//! work is counted in [`TickWork`] against [`WORK_BOUNDS`], and [`Catcher::tick_probed`]
//! tells a [`TaskProbe`] where each [`Task`] begins, for a host to time them. The LM runs one
//! iteration per tick on a frozen prefix of the observation buffer; a run starts on a
//! period boundary and its result is published on the last tick of a period, so outputs
//! never depend on how fast the CPU was.

mod config;
mod history;
mod io;
mod schedule;

pub use self::schedule::{
    SCHEDULE, TASK_BUDGETS_NS, TICK_BUDGET_NS, TICK_NS, TICK_S, Task, TaskProbe, TickWork, WORK_BOUNDS,
};
pub use config::{
    CatchConfig, CatcherConfig, MAX_REACH_STEPS_PER_TICK, REDUCED_JOINT_SPEED, REDUCED_SPEED_M_S,
};
pub use history::{HISTORY, KinematicHistory, StampedPose};
pub use io::{ArmCommand, ArmState, Inputs, JOINTS, Joints, OracleBall, Outputs, Telemetry};

use heapless::Deque;
use nalgebra::{Isometry3, Vector2, Vector3, Vector6};
use serde::{Deserialize, Serialize};

use crate::config::ConfigError;
use crate::control::{BallInCamera, PositionFeedback, rotational_velocity, translational_velocity};
use crate::estimate::{
    BallEstimate, BallModel, LevenbergMarquardt, Matrix7, Observation, ObservationBuffer, SliceOutcome,
    Termination, Trajectory, linear_initialization, params_through,
};
use crate::hand::{AX12_MAX, HandCommand, HandConfig, HandState, load_fraction};
use crate::plan::{InterceptionSearch, Quintic, QuinticPath, SearchStatus, State, baseline, catch_path};
use crate::robot::{Chain, JointLimits, NullSpaceCost, joint_velocities_within};
use crate::supervisor::{
    CommandGate, Fault, TransientBudget, cap_speed, ramped_stop, safe_stop, safe_stop_rest,
};
use crate::vision::{Detection, Detector, Release};

/// The state machine's phases.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Phase {
    /// At home, hand open, watching for the release.
    WaitForThrow,
    /// The baseline move, collecting the first n_l sightings.
    Baseline,
    /// Estimating, refining and replanning toward the interception point.
    Tracking,
    /// The catch path is fixed; the hand closes early.
    Committed,
    /// After contact: following the ball's path to rest.
    Catching,
    /// The throw is over.
    Done(Outcome),
    /// Back to the home pose.
    ReturnHome,
    /// A fault: braking to rest, latched.
    SafeStop,
}

/// How a throw ended, as far as the firmware can tell (whether the ball stayed in the
/// hand is for a judge of ground truth).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Outcome {
    /// The catch motion was carried out.
    CatchExecuted,
    /// The ball was lost from view before the commit.
    LostTrack,
    /// No reachable interception point along the estimated flight.
    OutOfReach,
    /// The estimator failed (ill-conditioned, diverged): no trajectory to act on.
    NoEstimate,
}

/// The translation being followed: a path started at a tick.
#[derive(Clone, Copy, Debug, PartialEq)]
struct ActivePath {
    path: QuinticPath,
    start_ns: u64,
}

impl ActivePath {
    fn state(&self, now_ns: u64) -> State<Vector3<f64>> {
        let t = (now_ns.saturating_sub(self.start_ns)) as f64 * 1e-9;
        self.path.at(t.min(self.path.duration_s()))
    }

    fn ended(&self, now_ns: u64) -> bool {
        (now_ns.saturating_sub(self.start_ns)) as f64 * 1e-9 >= self.path.duration_s()
    }
}

/// A joint-space rest-to-rest quintic (the return home).
#[derive(Clone, Copy, Debug, PartialEq)]
struct JointMove {
    from: Joints,
    to: Joints,
    duration_s: f64,
    start_ns: u64,
}

impl JointMove {
    fn elapsed_s(&self, now_ns: u64) -> f64 {
        (now_ns.saturating_sub(self.start_ns)) as f64 * 1e-9
    }

    /// The joint velocities now; zero once over (or if a quintic cannot be formed).
    fn velocity(&self, now_ns: u64) -> Joints {
        let t = self.elapsed_s(now_ns).min(self.duration_s);
        let at_rest = |x| State { p: x, v: 0.0, a: 0.0 };
        Joints::from_fn(|i, _| {
            Quintic::new(at_rest(self.from[i]), at_rest(self.to[i]), self.duration_s)
                .map_or(0.0, |q| q.at(t).v)
        })
    }
}

/// The committed catch: contact time and the path after it.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Commit {
    contact_ns: u64,
    close_ns: u64,
    follow: QuinticPath,
    closed: bool,
    /// The hold was sent: the fingers stopped on the ball and now give way.
    held: bool,
}

/// Published interception points, for the stable rule's motion test.
const CATCH_HISTORY: usize = 32;

/// Everything the catcher keeps between ticks; fixed size.
#[derive(Clone, Debug)]
pub struct Catcher {
    config: CatcherConfig,
    chain: Chain<JOINTS>,
    limits: JointLimits<JOINTS>,
    cost: NullSpaceCost<JOINTS>,
    model: BallModel,
    detector: Detector,
    history: KinematicHistory,
    observations: ObservationBuffer,
    lm: LevenbergMarquardt,
    lm_running: bool,
    pending: Option<BallEstimate>,
    estimate: Option<BallEstimate>,
    search: Option<InterceptionSearch<JOINTS>>,
    /// An estimate was published since the running search started.
    search_due: bool,
    unreachable_searches: u32,
    catches: Deque<(u64, Vector3<f64>), CATCH_HISTORY>,
    phase: Phase,
    fault: Option<Fault>,
    arm: Option<ArmState>,
    /// The last command that left for the arm (through the gate).
    command: Option<ArmCommand>,
    gate: CommandGate<JOINTS>,
    transients: TransientBudget,
    path: Option<ActivePath>,
    joint_move: Option<JointMove>,
    commit: Option<Commit>,
    catch_q: Option<Joints>,
    t0_ns: u64,
    /// The first tick's clock: the arm's first state is awaited from then.
    first_tick_ns: Option<u64>,
    release_ns: u64,
    last_detection: Option<Detection>,
    previous_detection: Option<Detection>,
    hand_sent: Option<HandCommand>,
    /// The last two hand readings of different stamps, newest last.
    hand_readings: [Option<HandState>; 2],
    /// The last commanded camera twist (camera frame), for its acceleration bound.
    twist: Vector6<f64>,
    frame_errors: u32,
    observation_errors: u32,
}

impl Catcher {
    /// A catcher at rest, waiting for the first arm state.
    pub fn new(config: &CatcherConfig) -> Result<Self, ConfigError> {
        config.validate()?;
        let model = BallModel::new(&config.estimator)
            .map_err(|_| ConfigError { field: "estimator", requirement: "must give a valid flight model" })?;
        let c = &config.catch;
        Ok(Self {
            config: *config,
            chain: config.robot.chain(),
            limits: config.supervisor.braking_limits(config.robot.limits()),
            cost: NullSpaceCost {
                gain: c.null_space_gain,
                joint_weights: c.joint_weights,
                singularity_weight: c.singularity_weight,
                metric: c.joint_metric,
            },
            model,
            detector: Detector::new(&config.vision, &config.camera)?,
            history: KinematicHistory::new(),
            observations: ObservationBuffer::new(),
            lm: LevenbergMarquardt::new(),
            lm_running: false,
            pending: None,
            estimate: None,
            search: None,
            search_due: false,
            unreachable_searches: 0,
            catches: Deque::new(),
            phase: Phase::WaitForThrow,
            fault: None,
            arm: None,
            command: None,
            gate: CommandGate::with_jerk_limit(config.supervisor.jerk_max),
            transients: TransientBudget::new(&config.supervisor.transient, TICK_S),
            path: None,
            joint_move: None,
            commit: None,
            catch_q: None,
            t0_ns: 0,
            first_tick_ns: None,
            release_ns: 0,
            last_detection: None,
            previous_detection: None,
            hand_sent: None,
            hand_readings: [None; 2],
            twist: Vector6::zeros(),
            frame_errors: 0,
            observation_errors: 0,
        })
    }

    /// The current phase.
    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// Frames that failed vision's checks, and sightings the buffer refused, so far.
    pub fn rejected(&self) -> (u32, u32) {
        (self.frame_errors, self.observation_errors)
    }

    /// Command values the gate clamped onto a limit so far (within its tolerance).
    pub fn gate_clamped(&self) -> u32 {
        self.gate.clamped()
    }

    /// Transient errors (late ticks, transient device errors) counted so far, tolerated
    /// or not.
    pub fn transient_errors(&self) -> u32 {
        self.transients.counted()
    }

    /// Clears a latched fault: the arm waits at rest for the next throw (it is not moved
    /// home automatically after a fault; the operator decides).
    pub fn reset(&mut self) {
        self.fault = None;
        self.forget_throw();
        self.phase = Phase::WaitForThrow;
    }

    /// One tick of the static schedule.
    ///
    /// The arm at rest at home, reporting every tick, and no ball in view:
    ///
    /// ```
    /// use firmware::catcher::{ArmState, Catcher, CatcherConfig, Inputs, Joints, Phase, TICK_NS};
    ///
    /// let config = CatcherConfig::default();
    /// let mut catcher = Catcher::new(&config)?;
    /// let home = config.robot.home();
    /// for tick in 0..50 {
    ///     let now_ns = tick * TICK_NS;
    ///     let out = catcher.tick(&Inputs {
    ///         tick,
    ///         now_ns,
    ///         arm: Some(ArmState { stamp_ns: now_ns, q: home, qdot: Joints::zeros() }),
    ///         hand: None,
    ///         frame: None,
    ///         frames_dropped: 0,
    ///         device_fault: false,
    ///         overrun: false,
    ///         transient_errors: 0,
    ///         estop: false,
    ///         oracle: None,
    ///     });
    ///     // It waits for a throw, holds the home pose and latches no fault …
    ///     assert_eq!((out.phase, out.fault), (Phase::WaitForThrow, None));
    ///     let command = out.arm.expect("a command once the arm has reported");
    ///     assert_eq!((command.q, command.qdot), (home, Joints::zeros()));
    ///     // … and opens the hand once, on the first tick.
    ///     assert_eq!(out.hand, (tick == 0).then(|| config.hand.open()));
    /// }
    /// # Ok::<(), firmware::config::ConfigError>(())
    /// ```
    pub fn tick(&mut self, inputs: &Inputs<'_>) -> Outputs {
        self.tick_probed(inputs, &mut ())
    }

    /// [`Catcher::tick`], telling `probe` where each task begins and when the tick ends.
    pub fn tick_probed(&mut self, inputs: &Inputs<'_>, probe: &mut impl TaskProbe) -> Outputs {
        let out = self.run_tasks(inputs, probe);
        // Here, once, whichever way the tasks returned.
        probe.end();
        out
    }

    fn run_tasks(&mut self, inputs: &Inputs<'_>, probe: &mut impl TaskProbe) -> Outputs {
        let now = inputs.now_ns;
        let mut work = TickWork::default();
        let mut telemetry = Telemetry {
            searched: None,
            detection: None,
            observation: None,
            estimate: None,
            interception: None,
            committed: None,
            twist: Vector6::zeros(),
            planned_position: Vector3::zeros(),
            observations: 0,
        };

        // 1. Inputs and supervisor pre-checks.
        probe.begin(Task::Servo);
        if let Some(f) = self.check_inputs(inputs) {
            self.fault.get_or_insert(f);
        }
        if self.fault.is_some() {
            return self.stopped(work, telemetry);
        }

        // 2. Vision: at most one frame.
        probe.begin(Task::Vision);
        let mut release = Release::Unknown;
        if let Some(frame) = &inputs.frame {
            match self.detector.process(frame) {
                Ok(report) => {
                    work.pixels = report.work.pixels;
                    telemetry.searched = Some(report.window);
                    release = report.release;
                    if let Ok(d) = report.ball {
                        telemetry.detection = Some(d);
                    }
                }
                Err(_) => self.frame_errors = self.frame_errors.saturating_add(1),
            }
        }

        // 3. Phase entry on the release; observation assembly.
        probe.begin(Task::Estimator);
        if let Some(d) = telemetry.detection {
            if self.phase == Phase::WaitForThrow && release == Release::Thrown {
                self.start_throw(&d, now);
            }
            if matches!(self.phase, Phase::Baseline | Phase::Tracking) {
                telemetry.observation = self.observe(&d);
            }
            self.previous_detection = self.last_detection.replace(d);
        }

        // 4. Estimator slice; 5. planner slice (the estimator leaves the phase alone).
        let estimating = matches!(self.phase, Phase::Baseline | Phase::Tracking);
        if estimating {
            match inputs.oracle {
                Some(o) => self.oracle_slice(inputs.tick, &o, &mut telemetry),
                None => self.estimator_slice(inputs.tick, &mut work, &mut telemetry),
            }
        }
        probe.begin(Task::Planner);
        if estimating {
            self.planner_slice(now, &mut work, &mut telemetry);
        }

        if self.fault.is_some() {
            return self.stopped(work, telemetry);
        }

        // 6. Decisions.
        probe.begin(Task::Servo);
        self.decide(now);

        // 7. Servo laws and redundancy; 8. hand; 9. post-checks. Before the arm's first
        // state there is nothing to hold, so no command (a long wait is `ArmSilent`).
        if self.arm.is_none() {
            let roi = self.detector.next_window();
            return Outputs { arm: None, hand: None, roi, phase: self.phase, fault: None, work, telemetry };
        }
        let command = match self.servo(now, &mut telemetry).and_then(|c| self.gated(&c, true)) {
            Ok(c) => c,
            Err(f) => {
                self.fault = Some(f);
                return self.stopped(work, telemetry);
            }
        };
        self.command = Some(command);
        let hand = self.hand(now);
        telemetry.planned_position = self.path.map_or(Vector3::zeros(), |p| p.state(now).p);
        telemetry.observations = self.observations.len();
        Outputs {
            arm: Some(command),
            hand,
            roi: self.detector.next_window(),
            phase: self.phase,
            fault: None,
            work,
            telemetry,
        }
    }

    /// `command` through the gate and, if `keep_out`, the keep-out check: what may leave
    /// for the arm. At reduced speed it is shortened to the Cartesian cap first; under a
    /// jerk limit, which the servo laws and the plan do not know, rate-limited (as
    /// libfranka does). The check refuses a command that puts the hand or the elbow inside
    /// a box, at its joints or where its safe stop would come to rest. The safe stop's own
    /// commands are not checked: once inside or heading in, braking along the path is the
    /// best there is. A refused command leaves the gate as it was.
    fn gated(&mut self, command: &ArmCommand, keep_out: bool) -> Result<ArmCommand, Fault> {
        let start = self.arm.map_or((command.q, command.qdot), |a| (a.q, a.qdot));
        let start = (&start.0, &start.1);
        let s = &self.config.supervisor;
        let (q, qdot) = match s.cartesian_speed_max_m_s {
            Some(cap) => {
                let last = self.gate.last_sent().map_or(*start.0, |sent| sent.q);
                cap_speed(&self.chain, &last, &command.q, &command.qdot, cap, s.hand_radius_m, TICK_S)
            }
            None => (command.q, command.qdot),
        };
        let (q, qdot) = match s.jerk_max {
            Some(_) => self.gate.limit_rate(&self.limits, start, &q, &qdot, TICK_S),
            None => (q, qdot),
        };
        let mut gate = self.gate;
        let (q, qdot) = gate.pass(&self.limits, start, &q, &qdot, TICK_S).map_err(Fault::Command)?;
        if keep_out {
            let rest = safe_stop_rest(&self.limits, &q, &qdot);
            if let Some((zone, point)) =
                [q, rest].iter().find_map(|q| s.keep_out.entered_at(&self.chain, q, s.hand_radius_m))
            {
                return Err(Fault::KeepOut { zone, point });
            }
        }
        self.gate = gate;
        Ok(ArmCommand { q, qdot })
    }

    /// Validates the arm state and records it; the fault, if any.
    fn check_inputs(&mut self, inputs: &Inputs<'_>) -> Option<Fault> {
        if inputs.device_fault {
            return Some(Fault::Device);
        }
        // The budget sees every tick, so that it recovers on the quiet ones.
        let late = u32::from(inputs.overrun);
        if !self.transients.tick(late.saturating_add(inputs.transient_errors)) {
            return Some(if inputs.overrun { Fault::Overrun } else { Fault::Device });
        }
        if inputs.oracle.is_some_and(|o| !o.is_valid()) {
            return Some(Fault::OracleInvalid);
        }
        if let Some(h) = inputs.hand {
            let valid = h.positions.iter().all(|&p| p <= AX12_MAX)
                && h.loads.iter().all(|&l| load_fraction(l).is_ok());
            if !valid || h.stamp_ns > inputs.now_ns.saturating_add(TICK_NS) {
                return Some(Fault::HandStateInvalid);
            }
            if self.hand_readings[1].is_none_or(|last| last.stamp_ns < h.stamp_ns) {
                self.hand_readings = [self.hand_readings[1], Some(h)];
            }
        }
        // The measured arm inside a box (checked until the stop latches).
        let mut entered = None;
        if let Some(a) = inputs.arm {
            let Some(stamp) = a.stamp_ns.checked_add_signed(self.config.catch.arm_time_offset_ns) else {
                return Some(Fault::ArmStampInvalid);
            };
            if stamp > inputs.now_ns.saturating_add(TICK_NS) {
                return Some(Fault::ArmStampInvalid);
            }
            let m = self.config.catch.joint_limit_margin;
            let finite = a.q.iter().chain(a.qdot.iter()).all(|x| x.is_finite());
            let inside = (0..JOINTS).all(|i| {
                a.q[i] >= self.limits.position_min[i] - m && a.q[i] <= self.limits.position_max[i] + m
            });
            if !finite || !inside {
                return Some(Fault::ArmStateInvalid);
            }
            if self.arm.is_some_and(|old| old.stamp_ns > stamp) {
                return Some(Fault::ArmStampInvalid);
            }
            self.arm = Some(ArmState { stamp_ns: stamp, ..a });
            let frames = self.chain.frames(&a.q);
            self.history.push(stamp, &frames.1);
            if self.fault.is_none() {
                let s = &self.config.supervisor;
                entered = s.keep_out.entered(&frames, s.hand_radius_m);
            }
        }
        // After the arm state is recorded: the stop brakes from this tick's state.
        if inputs.estop {
            return Some(Fault::EStop);
        }
        if let Some((zone, point)) = entered {
            return Some(Fault::KeepOut { zone, point });
        }
        match self.arm {
            Some(a) if inputs.now_ns.saturating_sub(a.stamp_ns) > self.config.catch.arm_timeout_ns => {
                Some(Fault::ArmSilent)
            }
            None => {
                let since = inputs.now_ns.saturating_sub(*self.first_tick_ns.get_or_insert(inputs.now_ns));
                (since > self.config.catch.arm_timeout_ns).then_some(Fault::ArmSilent)
            }
            _ => None,
        }
    }

    /// The safe stop's outputs.
    fn stopped(&mut self, work: TickWork, telemetry: Telemetry) -> Outputs {
        self.phase = Phase::SafeStop;
        let stop = match self.config.supervisor.jerk_max {
            // Under a jerk limit: from what was sent, its acceleration included.
            Some(jerk) => {
                let sent = self.gate.last_sent().map(|s| (s.q, s.v, s.a));
                sent.or(self.arm.map(|a| (a.q, a.qdot, Joints::zeros())))
                    .map(|(q, v, a)| ramped_stop(&self.limits, &jerk, &q, &v, &a, TICK_S))
            }
            None => self
                .command
                .or(self.arm.map(|a| ArmCommand { q: a.q, qdot: a.qdot }))
                .map(|c| safe_stop(&self.limits, &c.q, &c.qdot, TICK_S)),
        }
        .map(|(q, qdot)| ArmCommand { q, qdot });
        // The safe stop passes the gate too. Should even it be refused, nothing is sent,
        // and the drives' own command timeout stops them (docs/safety.md).
        let command = stop.and_then(|c| self.gated(&c, false).ok());
        self.command = command.or(self.command);
        Outputs {
            arm: command,
            hand: None,
            roi: self.detector.next_window(),
            phase: self.phase,
            fault: self.fault,
            work,
            telemetry,
        }
    }

    /// The release: the trajectory's t = 0 is this first sighting; the baseline starts.
    fn start_throw(&mut self, d: &Detection, now: u64) {
        let Some(pose) = self.pose_at(d.t_mid_exposure_ns) else { return };
        self.forget_throw();
        self.t0_ns = self.frame_time(d.t_mid_exposure_ns);
        let lead_ns = (self.config.catch.release_lead_s * 1e9) as u64;
        self.release_ns = self.t0_ns.saturating_sub(lead_ns);
        let start = self.planned_state(now);
        let sight = pose.r * Vector3::new(d.s.x, d.s.y, 1.0);
        let c = &self.config.catch;
        if let Ok(path) = baseline(&start.p, &sight, c.baseline_length_m, c.baseline_duration_s) {
            self.path = Some(ActivePath { path, start_ns: now });
            self.joint_move = None;
            self.phase = Phase::Baseline;
        }
    }

    fn forget_throw(&mut self) {
        self.observations.clear();
        self.lm = LevenbergMarquardt::new();
        self.lm_running = false;
        self.pending = None;
        self.estimate = None;
        self.search = None;
        self.search_due = false;
        self.unreachable_searches = 0;
        self.catches.clear();
        self.commit = None;
        self.catch_q = None;
        self.last_detection = None;
        self.previous_detection = None;
    }

    /// A frame's stamp on the arm's clock.
    fn frame_time(&self, t_mid_ns: u64) -> u64 {
        t_mid_ns.saturating_add_signed(self.config.catch.camera_time_offset_ns)
    }

    fn pose_at(&self, t_mid_ns: u64) -> Option<StampedPose> {
        self.history.at(self.frame_time(t_mid_ns), self.config.catch.max_pose_extrapolation_ns)
    }

    /// Observation assembly: the sighting with the camera pose at its exposure; the
    /// observation stored, if it was.
    fn observe(&mut self, d: &Detection) -> Option<Observation> {
        let t = self.frame_time(d.t_mid_exposure_ns);
        let stored = match (self.pose_at(d.t_mid_exposure_ns), t >= self.t0_ns) {
            (Some(pose), true) => {
                let o = Observation { t_s: (t - self.t0_ns) as f64 * 1e-9, c: pose.c, r: pose.r, s: d.s };
                self.observations.push(o).is_ok().then_some(o)
            }
            _ => None,
        };
        if stored.is_none() {
            self.observation_errors = self.observation_errors.saturating_add(1);
        }
        stored
    }

    /// One LM iteration on the frozen snapshot; runs start on period boundaries and
    /// publish on a period's last tick.
    fn estimator_slice(&mut self, tick: u64, work: &mut TickWork, telemetry: &mut Telemetry) {
        let period = u64::from(self.config.catch.publish_period_ticks);
        let n = self.observations.len();
        if !self.lm_running && tick.is_multiple_of(period) && n >= self.config.catch.linear_after_observations
        {
            let theta0 = match self.estimate {
                Some(e) => Some(e.params),
                None => {
                    work.linear_solves = 1;
                    work.lm_observations = n;
                    linear_initialization(&self.config.estimator, self.observations.as_slice())
                        .ok()
                        .map(|l| l.params(&self.config.estimator))
                }
            };
            if let Some(theta) = theta0 {
                self.lm.start(theta, n);
                self.lm_running = true;
            }
        }
        if self.lm_running {
            work.lm_iterations = 1;
            work.lm_observations = work.lm_observations.max(n);
            match self.lm.iterate(&self.model, &self.config.estimator, self.observations.as_slice()) {
                Ok(SliceOutcome::Running) => {}
                Ok(SliceOutcome::Finished(e)) => {
                    self.pending = Some(e);
                    self.lm_running = false;
                }
                Err(_) => self.lm_running = false,
            }
        }
        if tick % period == period - 1
            && let Some(e) = self.pending.take()
        {
            self.publish(e, telemetry);
        }
    }

    /// Publishes `e`: the estimate the planner and the servo use from now on.
    fn publish(&mut self, e: BallEstimate, telemetry: &mut Telemetry) {
        self.estimate = Some(e);
        telemetry.estimate = Some(e);
        // A running search finishes first; the newest estimate is searched next.
        self.search_due = true;
    }

    /// The oracle analysis in place of the estimator: on the estimator's own publication
    /// ticks, the world's true state, carried back to the throw's time origin with the
    /// firmware's flight model and the true drag, with a negligible covariance.
    fn oracle_slice(&mut self, tick: u64, o: &OracleBall, telemetry: &mut Telemetry) {
        let period = u64::from(self.config.catch.publish_period_ticks);
        if tick % period != period - 1 {
            return;
        }
        let t_s = self.trajectory_time(o.t_ns);
        // No model flight through it (beyond the integrator's horizon): stop, not skip.
        let Ok(params) = params_through(&self.model, t_s, &o.p, &o.v, o.drag_per_m) else {
            self.fault = Some(Fault::OracleInvalid);
            return;
        };
        let e = BallEstimate {
            params,
            covariance: Matrix7::identity() * 1e-12,
            residual_rms: 0.0,
            sigma: 0.0,
            iterations: 0,
            termination: Termination::Oracle,
            observations: self.observations.len(),
        };
        self.publish(e, telemetry);
    }

    /// Starts the interception search on a newly published estimate.
    /// Candidates are laid out from the planned state now; the reachability solves start
    /// from the last catch's joints (warm) or the arm's.
    fn publish_search(&mut self, now: u64, work: &mut TickWork) {
        let (Some(e), Some(arm)) = (self.estimate, self.arm) else { return };
        let trajectory = Trajectory::from_estimate(self.model, &e);
        let seed = self.catch_q.unwrap_or(arm.q);
        let planned = self.planned_state(now);
        self.search = InterceptionSearch::new(
            &self.config.interception,
            &trajectory,
            self.trajectory_time(now),
            &planned,
            &seed,
        )
        .ok();
        work.candidates = self.config.interception.candidates;
    }

    /// Whether the baseline move is over (or was never started) at `now`.
    fn baseline_over(&self, now: u64) -> bool {
        self.phase != Phase::Baseline || self.path.is_none_or(|p| p.ended(now))
    }

    fn trajectory_time(&self, ns: u64) -> f64 {
        if ns >= self.t0_ns { (ns - self.t0_ns) as f64 * 1e-9 } else { -((self.t0_ns - ns) as f64 * 1e-9) }
    }

    fn planner_slice(&mut self, now: u64, work: &mut TickWork, telemetry: &mut Telemetry) {
        if self.search.is_none() && self.search_due {
            self.search_due = false;
            self.publish_search(now, work);
        }
        let Some(search) = &mut self.search else { return };
        let steps = self.config.catch.reach_steps_per_tick;
        work.reach_steps = steps;
        match search.step(&self.chain, &self.limits, steps) {
            SearchStatus::Searching => {}
            SearchStatus::Unreachable => {
                // Only a window the ball flies through and past counts against the throw, and
                // only after the baseline move: its first estimates are still settling.
                if !search.ball_approaching_beyond() && self.baseline_over(now) {
                    self.unreachable_searches += 1;
                }
                self.search = None;
            }
            SearchStatus::Found(c) => {
                self.search = None;
                self.unreachable_searches = 0;
                let start = self.planned_state(now);
                let end = State { p: c.position, v: c.hand_velocity, a: Vector3::zeros() };
                let remaining = c.t_s - self.trajectory_time(now);
                if let Ok(path) = QuinticPath::new(&start, &end, remaining) {
                    // The baseline runs to its end before the first replan takes over.
                    let baseline_over = self.baseline_over(now);
                    if baseline_over {
                        self.path = Some(ActivePath { path, start_ns: now });
                        self.phase = Phase::Tracking;
                    }
                    self.catch_q = Some(c.q);
                    telemetry.interception = Some((c.t_s, c.position));
                    if self.catches.is_full() {
                        self.catches.pop_front();
                    }
                    let _ = self.catches.push_back((now, c.position));
                    if baseline_over && self.stable(&c.position, c.t_s, now) {
                        self.commit(c.t_s, &c.position, &c.hand_velocity);
                        telemetry.committed = self.commit.map(|k| (k.contact_ns, c.position));
                    }
                }
            }
        }
    }

    /// docs/design.md §4's stable rule: 3σ of the catch point under half the palm and still
    /// over the window — or the catch is near.
    fn stable(&self, p: &Vector3<f64>, t_s: f64, now: u64) -> bool {
        let c = &self.config.catch;
        if t_s - self.trajectory_time(now) <= c.commit_before_s {
            return true;
        }
        let Some(e) = self.estimate else { return false };
        let Ok(prediction) = Trajectory::from_estimate(self.model, &e).at(t_s) else { return false };
        // 3σ along the worst axis ≤ 3 √trace: a bound without an eigen-solve.
        let sigma_ok = 3.0 * libm::sqrt(prediction.position_covariance.trace()) < c.stable_three_sigma_m;
        let window_ns = (c.stable_window_s * 1e9) as u64;
        let still = self
            .catches
            .iter()
            .filter(|(t, _)| now.saturating_sub(*t) <= window_ns)
            .all(|(_, q)| (q - p).norm() < c.stable_motion_m);
        let long_enough = self.catches.front().is_some_and(|(t, _)| now.saturating_sub(*t) >= window_ns);
        sigma_ok && still && long_enough
    }

    fn commit(&mut self, t_s: f64, p: &Vector3<f64>, v: &Vector3<f64>) {
        let closing = self.config.hand.closing_time_s;
        let Ok(catch) = catch_path(t_s, p, v, closing, self.config.catch.stop_s) else { return };
        let to_ns = |t: f64| self.t0_ns.saturating_add((t.max(0.0) * 1e9) as u64);
        self.commit = Some(Commit {
            contact_ns: to_ns(t_s),
            close_ns: to_ns(catch.close_at_s),
            follow: catch.follow,
            closed: false,
            held: false,
        });
        self.phase = Phase::Committed;
        self.lm_running = false;
        self.search = None;
        self.search_due = false;
    }

    /// Phase changes that depend on time and on what is missing.
    fn decide(&mut self, now: u64) {
        let c = &self.config.catch;
        match self.phase {
            Phase::Baseline | Phase::Tracking => {
                let last_seen =
                    self.last_detection.map_or(self.t0_ns, |d| self.frame_time(d.t_mid_exposure_ns));
                if now.saturating_sub(last_seen) as f64 * 1e-9 > c.lost_track_s {
                    self.finish(Outcome::LostTrack);
                } else if self.unreachable_searches >= c.out_of_reach_searches {
                    self.finish(Outcome::OutOfReach);
                } else if self.phase == Phase::Baseline
                    && self.path.is_some_and(|p| p.ended(now))
                    && self.estimate.is_none()
                    && !self.lm_running
                    && self.observations.len() >= c.linear_after_observations
                    && now.saturating_sub(self.t0_ns) as f64 * 1e-9 > 2.0 * c.baseline_duration_s
                {
                    self.finish(Outcome::NoEstimate);
                }
            }
            Phase::Committed => {
                if let Some(k) = self.commit.filter(|k| now >= k.contact_ns) {
                    self.path = Some(ActivePath { path: k.follow, start_ns: k.contact_ns });
                    self.phase = Phase::Catching;
                }
            }
            Phase::Catching => {
                if self.path.is_none_or(|p| p.ended(now)) {
                    self.finish(Outcome::CatchExecuted);
                }
            }
            Phase::Done(_) => self.go_home(now),
            Phase::ReturnHome => {
                if self.joint_move.is_none_or(|m| m.elapsed_s(now) >= m.duration_s) {
                    self.joint_move = None;
                    self.path = None;
                    self.forget_throw();
                    self.detector.reset();
                    self.phase = Phase::WaitForThrow;
                }
            }
            Phase::WaitForThrow | Phase::SafeStop => {}
        }
    }

    fn finish(&mut self, outcome: Outcome) {
        self.phase = Phase::Done(outcome);
        self.lm_running = false;
        self.search = None;
        self.search_due = false;
    }

    /// A rest-to-rest joint move home whose duration keeps every joint within its speed
    /// and acceleration limits (a quintic's peaks: 1.875 Δ/T and 5.774 Δ/T²), ≥ 1 s.
    fn go_home(&mut self, now: u64) {
        let from = self.command.map_or(self.config.robot.home(), |c| c.q);
        let home = self.config.robot.home();
        let mut duration: f64 = 1.0;
        for i in 0..JOINTS {
            let d = (home[i] - from[i]).abs();
            duration = duration
                .max(1.875 * d / self.limits.velocity_max[i])
                .max(libm::sqrt(5.774 * d / self.limits.acceleration_max[i]));
        }
        self.joint_move = Some(JointMove { from, to: home, duration_s: duration, start_ns: now });
        self.path = None;
        self.phase = Phase::ReturnHome;
    }

    /// The planned camera state now: on the active path, or at the measured pose at rest.
    fn planned_state(&self, now: u64) -> State<Vector3<f64>> {
        match self.path {
            Some(p) => p.state(now),
            None => {
                let q = self.command.map_or(self.arm.map_or(self.config.robot.home(), |a| a.q), |c| c.q);
                State {
                    p: self.chain.tool_pose(&q).translation.vector,
                    v: Vector3::zeros(),
                    a: Vector3::zeros(),
                }
            }
        }
    }

    /// The servo laws (5)–(7): the camera twist, the joint velocities, their saturation
    /// and the position target that integrates them.
    fn servo(&mut self, now: u64, telemetry: &mut Telemetry) -> Result<ArmCommand, Fault> {
        let Some(arm) = self.arm else { return Err(Fault::ArmSilent) };
        let previous = self.command.unwrap_or(ArmCommand { q: arm.q, qdot: Joints::zeros() });
        // The measured state brought forward to now by its own velocity (it is a few ms old).
        let age_s = (now.saturating_sub(arm.stamp_ns)) as f64 * 1e-9;
        let q_now = match self.config.servo.position_feedback {
            PositionFeedback::Commanded => previous.q,
            PositionFeedback::Measured => arm.q + arm.qdot * age_s,
        };
        let desired = match self.phase {
            Phase::WaitForThrow | Phase::Done(_) | Phase::SafeStop => {
                self.twist = Vector6::zeros();
                Joints::zeros()
            }
            Phase::ReturnHome => {
                self.twist = Vector6::zeros();
                self.joint_move.map_or(Joints::zeros(), |m| m.velocity(now))
            }
            Phase::Baseline | Phase::Tracking | Phase::Committed | Phase::Catching => {
                let twist = self.camera_twist(now, &q_now);
                self.twist = twist;
                telemetry.twist = twist;
                joint_velocities_within(
                    &self.chain,
                    &self.limits,
                    &q_now,
                    &twist,
                    &self.cost,
                    &previous.qdot,
                    TICK_S,
                )
                .map_err(|_| Fault::Numerical)?
            }
        };
        let qdot = self.limits.saturate(&previous.q, &previous.qdot, &desired, TICK_S);
        Ok(ArmCommand { q: previous.q + qdot * TICK_S, qdot })
    }

    /// Laws (5) and (6) in the camera frame: [ṗ_c; ω_c].
    fn camera_twist(&self, now: u64, q_now: &Joints) -> Vector6<f64> {
        let pose = self.chain.tool_pose(q_now);
        let r_c = pose.rotation.to_rotation_matrix();
        let planned = self.planned_state(now);
        let e_p = planned.p - pose.translation.vector;
        let servo = &self.config.servo;
        let previous_v: Vector3<f64> = self.twist.fixed_rows::<3>(0).into_owned();
        let previous_w: Vector3<f64> = self.twist.fixed_rows::<3>(3).into_owned();
        let pc_dot = servo.bound_linear(
            &translational_velocity(&r_c, &planned.v, &e_p, servo.k_p),
            &previous_v,
            TICK_S,
        );
        let omega = match self.ball_in_camera(now, &pose) {
            Some((s, ball)) if !self.rotation_frozen(now) => {
                rotational_velocity(servo, self.config.camera.fx_px, &s, &ball, &pc_dot)
                    .unwrap_or_else(|_| Vector3::zeros())
            }
            _ => Vector3::zeros(),
        };
        let omega = servo.bound_angular(&omega, &previous_w, TICK_S);
        Vector6::new(pc_dot.x, pc_dot.y, pc_dot.z, omega.x, omega.y, omega.z)
    }

    fn rotation_frozen(&self, now: u64) -> bool {
        match (self.phase, self.commit) {
            (Phase::Catching, _) => true,
            (Phase::Committed, Some(k)) => {
                now.saturating_add((self.config.catch.freeze_rotation_s * 1e9) as u64) >= k.contact_ns
            }
            _ => false,
        }
    }

    /// The feature s predicted to now and the ball in the camera frame: from the estimate
    /// once there is one, else the last sighting (first-order) with the prior's depth.
    fn ball_in_camera(&self, now: u64, pose: &Isometry3<f64>) -> Option<(Vector2<f64>, BallInCamera)> {
        let to_camera = |p: &Vector3<f64>| pose.rotation.inverse() * (p - pose.translation.vector);
        if let Some(e) = self.estimate {
            let x = Trajectory::from_estimate(self.model, &e).at(self.trajectory_time(now)).ok()?;
            let position = to_camera(&x.p);
            if !(position.z > self.config.estimator.min_depth_m) {
                return None;
            }
            let s = Vector2::new(position.x / position.z, position.y / position.z);
            return Some((s, BallInCamera { position, velocity: pose.rotation.inverse() * x.v }));
        }
        let d = self.last_detection?;
        let seen_ns = self.frame_time(d.t_mid_exposure_ns);
        let age_s = now.saturating_sub(seen_ns) as f64 * 1e-9;
        let rate = self.previous_detection.and_then(|p| {
            let dt = seen_ns.saturating_sub(self.frame_time(p.t_mid_exposure_ns)) as f64 * 1e-9;
            (dt > 0.0).then(|| (d.s - p.s) / dt)
        });
        // The sighting's ray in the world, from the pose at its exposure.
        let seen = self.pose_at(d.t_mid_exposure_ns)?;
        let ray = seen.r * Vector3::new(d.s.x, d.s.y, 1.0);
        let t_release = now.saturating_sub(self.release_ns) as f64 * 1e-9;
        let ball = self.config.prior.on_ray(t_release, &self.config.estimator.gravity_m_s2, &seen.c, &ray)?;
        let position = to_camera(&ball.position);
        if !(position.z > self.config.estimator.min_depth_m) {
            return None;
        }
        let s = d.s + rate.unwrap_or_else(Vector2::zeros) * age_s;
        Some((s, BallInCamera { position, velocity: pose.rotation.inverse() * ball.velocity }))
    }

    /// The hand: open while waiting, closed at the committed time, then, once the fingers
    /// stop on the ball, holding it lighter; as it was on the way home (a caught ball is
    /// carried home, and let go there when the next wait begins). A command only when it
    /// changes.
    fn hand(&mut self, now: u64) -> Option<HandCommand> {
        let catching = matches!(self.phase, Phase::Committed | Phase::Catching | Phase::Done(_));
        let holding = catching || self.phase == Phase::ReturnHome;
        let wanted = match self.commit {
            Some(k) if holding && k.closed && !k.held => {
                // Two readings taken `closing_time_s` after the close (the fingers were
                // moving by then), no servo moving between them.
                let after = k.close_ns.saturating_add((self.config.hand.closing_time_s * 1e9) as u64);
                match self.hand_readings {
                    [Some(a), Some(b)] if a.stamp_ns >= after && HandConfig::settled(&a, &b) => {
                        if let Some(c) = self.commit.as_mut() {
                            c.held = true;
                        }
                        self.config.hand.hold(&b)
                    }
                    _ => return None,
                }
            }
            // Held, or on the way home: as it was.
            Some(k) if holding && k.held => return None,
            _ if self.phase == Phase::ReturnHome => return None,
            Some(k) if catching && now >= k.close_ns => {
                if let Some(c) = self.commit.as_mut() {
                    c.closed = true;
                }
                self.config.hand.close()
            }
            _ if matches!(self.phase, Phase::Catching | Phase::Done(_)) => self.config.hand.close(),
            _ => self.config.hand.open(),
        };
        if self.hand_sent == Some(wanted) {
            return None;
        }
        self.hand_sent = Some(wanted);
        Some(wanted)
    }
}

#[cfg(test)]
mod tests;
