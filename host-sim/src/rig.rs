//! The simulated rig: the world (thrower, ball, arm, hand, camera) on virtual time behind
//! the hal traits, the firmware's catcher run by hal's [`Runner`] against it, and the
//! judge of ground truth at the end. The firmware and the world meet only at the hal
//! traits (docs/design.md §1): the world never reads the firmware's state, and the firmware
//! gets only what a real rig's devices would give it (with their delays and errors).
//!
//! RNG streams are derived from (campaign seed, throw index, subsystem), so a throw's
//! world does not depend on which thread ran it or what ran before.

use std::cell::RefCell;
use std::path::Path;
use std::rc::Rc;

use firmware::catcher::{Catcher, CatcherConfig, Outputs, Phase};
use hal::Runner;

use crate::world::FieldError;
use crate::world::ball::BallState;
use crate::world::config::WorldConfig;
use crate::world::contact::ContactError;
use crate::world::judge::JudgeError;
use crate::world::sensor::SensorError;
use crate::world::thrower::ThrowDistributionError;

mod devices;
mod report;
mod world;

use devices::Pace;
pub use devices::{RealTick, Shared, SimArmDevice, SimCameraDevice, SimClock, SimDeviceError, SimHandDevice};
pub(crate) use devices::{frame_view, sim_devices};
pub(crate) use report::Tally;
pub use report::{CameraCalibration, FailedDevice, Miss, ThrowReport};
pub use world::{WORLD_STEP_NS, World, draw_throw, given_throw};

/// What can stop a simulated throw from running.
#[derive(Debug)]
pub enum RigError {
    /// The firmware's config.
    Firmware(firmware::config::ConfigError),
    /// The thrower's.
    Throw(ThrowDistributionError),
    /// The camera's.
    Camera(SensorError),
    /// The arm's.
    Arm(FieldError),
    /// The hand's.
    Hand(FieldError),
    /// The run's timing.
    Timing(FieldError),
    /// The injected faults'.
    Faults(FieldError),
    /// The judge's.
    Judge(JudgeError),
    /// The contact physics'.
    Contact(ContactError),
    /// A parameter set by name that does not exist or takes no number.
    Parameter(String),
    /// The campaign's worker threads could not start.
    Threads(rayon::ThreadPoolBuildError),
    /// The throw's log could not be written.
    Record(hal::recording::RecordError),
    /// The free-running world's thread could not start, or stopped.
    WorldThread(String),
}

impl std::fmt::Display for RigError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Firmware(e) => write!(f, "firmware config: {e}"),
            Self::Throw(e) => write!(f, "world.throw: {e}"),
            Self::Camera(e) => write!(f, "world.camera: {e}"),
            Self::Arm(e) => write!(f, "world.arm: {e}"),
            Self::Hand(e) => write!(f, "world.hand: {e}"),
            Self::Timing(e) => write!(f, "world.timing: {e}"),
            Self::Faults(e) => write!(f, "world.faults: {e}"),
            Self::Judge(e) => write!(f, "world.judge: {e}"),
            Self::Contact(e) => write!(f, "world.{e}"),
            Self::Parameter(e) => write!(f, "world: {e}"),
            Self::Threads(e) => write!(f, "campaign threads: {e}"),
            Self::Record(e) => write!(f, "{e}"),
            Self::WorldThread(e) => write!(f, "world thread: {e}"),
        }
    }
}

impl std::error::Error for RigError {}

/// Everything one tick wrote, for plots and logs.
pub type Trace = Vec<Outputs>;

/// What a run records besides its report.
#[derive(Default)]
pub struct Recorders<'a> {
    /// Every tick's outputs.
    pub trace: Option<&'a mut Trace>,
    /// Paced in real time, every tick's timing on the host's clock.
    pub real_time: Option<&'a mut Vec<RealTick>>,
    /// Record the run into an MCAP log, with the world's truth ([`crate::sim_log`]).
    pub log: Option<LogRequest<'a>>,
}

/// Where and how to record a run.
#[derive(Clone, Copy, Debug)]
pub struct LogRequest<'a> {
    /// The log.
    pub path: &'a Path,
    /// With the frames' pixels (without, it cannot be replayed).
    pub frames: bool,
}

/// Runs throw `index` of campaign `seed` on virtual time.
pub fn run_throw(
    world_config: &WorldConfig,
    firmware_config: &CatcherConfig,
    seed: u64,
    index: u64,
) -> Result<ThrowReport, RigError> {
    run_throw_recorded(world_config, firmware_config, seed, index, Recorders::default())
}

/// [`run_throw`], recording what `recorders` asks for (and paced if it asks for timing).
pub fn run_throw_recorded(
    world_config: &WorldConfig,
    firmware_config: &CatcherConfig,
    seed: u64,
    index: u64,
    recorders: Recorders<'_>,
) -> Result<ThrowReport, RigError> {
    let Recorders { mut trace, mut real_time, log } = recorders;
    let (shared, config, mut runner) = rig(world_config, firmware_config, seed, index, real_time.is_some())?;
    if log.is_some() {
        shared.borrow_mut().record_scene();
    }
    let mut recorder = log
        // Paced in real time, the recorder drops rather than waits, as on the robot.
        .map(|l| {
            crate::sim_log::create(
                l.path,
                world_config,
                &config,
                (seed, index),
                l.frames,
                real_time.is_none(),
            )
        })
        .transpose()
        .map_err(RigError::Record)?;
    let timing = &world_config.timing;
    let end_ns = shared.borrow().end_ns(timing);
    let mut tally = Tally::default();
    loop {
        if world_config.oracle
            && let Some(ball) = shared.borrow_mut().oracle_ball()
        {
            runner.set_oracle(ball);
        }
        let out = runner.step_into(&mut recorder);
        if let (Some(times), Some(pace)) = (real_time.as_deref_mut(), &runner.clock.pace) {
            let deadline = pace.origin + std::time::Duration::from_nanos(runner.timing().due_ns);
            let nanos = |d: std::time::Duration| u64::try_from(d.as_nanos()).unwrap_or(u64::MAX);
            times.push(RealTick {
                world_overran: pace.overran,
                lateness_ns: nanos(pace.woke.saturating_duration_since(deadline)),
                compute_ns: nanos(pace.woke.elapsed()),
            });
        }
        let finished = tally.add(runner.tick_index(), &out, timing);
        if let Some(t) = trace.as_deref_mut() {
            t.push(out);
        }
        if finished || shared.borrow().now_ns >= end_ns {
            break;
        }
    }
    let ticks = runner.tick_index();
    let failure = FailedDevice::of(&runner);
    drop(runner);
    let mut world = Rc::try_unwrap(shared).map_err(|_| RigError::Judge(JudgeError::Empty))?.into_inner();
    tally.check_move(&mut world);
    if let Some(recorder) = recorder {
        crate::sim_log::finish(recorder, world.truth(), world.scene()).map_err(RigError::Record)?;
    }
    tally.report(&world, world_config, index, ticks, failure)
}

type SimRunner = Runner<SimCameraDevice, SimArmDevice, SimHandDevice, SimClock>;

/// Throw `index`'s world and the firmware run against it (paced in real time if asked),
/// with the configuration the firmware was given.
fn rig(
    world_config: &WorldConfig,
    firmware_config: &CatcherConfig,
    seed: u64,
    index: u64,
    paced: bool,
) -> Result<(Shared, CatcherConfig, SimRunner), RigError> {
    let world = World::new(world_config, seed, index, &firmware_config.robot.home())?;
    // The firmware is told the calibrated (slightly wrong) intrinsics.
    let config = CatcherConfig { camera: world.given_intrinsics(), ..*firmware_config };
    let catcher = Catcher::new(&config).map_err(RigError::Firmware)?;
    let shared: Shared = Rc::new(RefCell::new(world));
    let (camera, arm, hand) = sim_devices(&shared, world_config, 1);
    let pace = paced.then(|| {
        let now = std::time::Instant::now();
        Pace { origin: now, woke: now, overran: false }
    });
    let runner = Runner::new(camera, arm, hand, SimClock { world: shared.clone(), pace }, catcher);
    Ok((shared, config, runner))
}

/// The true ball state (p, v) of throw `index` at the instant the firmware applies its
/// prior at: its first sighting of the thrown ball less `catch.release_lead_s`. Runs the
/// throw only that far; none if the firmware never declared it thrown.
pub fn state_at_firmware_release(
    world_config: &WorldConfig,
    firmware_config: &CatcherConfig,
    seed: u64,
    index: u64,
) -> Result<Option<BallState>, RigError> {
    let (shared, config, mut runner) = rig(world_config, firmware_config, seed, index, false)?;
    let end_ns = shared.borrow().end_ns(&world_config.timing);
    while shared.borrow().now_ns < end_ns {
        let out = runner.step();
        if out.phase == Phase::Baseline
            && let Some(d) = out.telemetry.detection
        {
            let c = &config.catch;
            let seen_s = d.t_mid_exposure_ns.saturating_add_signed(c.camera_time_offset_ns) as f64 * 1e-9;
            let world = shared.borrow();
            return Ok(Some(
                world.throw.ball_state(seen_s - c.release_lead_s - world.release_ns as f64 * 1e-9),
            ));
        }
    }
    Ok(None)
}

#[cfg(test)]
mod tests {
    use firmware::catcher::ArmCommand;
    use firmware::hand::HandCommand;
    use hal::{Arm, Camera, Error, ErrorKind, Hand};

    use super::*;

    /// The world's `[timing]` and `[faults]` are checked like its other tables: a value no
    /// run can have is refused before the throw, naming its field.
    #[test]
    fn timing_and_faults_out_of_range_are_refused_naming_the_field() {
        let refused = |edit: &dyn Fn(&mut WorldConfig)| {
            let mut world = WorldConfig::default();
            edit(&mut world);
            run_throw(&world, &CatcherConfig::default(), 1, 0).err().map(|e| e.to_string())
        };
        let said = |s: &str| Some(s.to_string());
        assert_eq!(
            refused(&|w| w.timing.hand_poll_ticks = 0),
            said("world.timing: `hand_poll_ticks`: must be in 1..=500 ticks")
        );
        assert_eq!(
            refused(&|w| w.timing.hold_s = f64::NAN),
            said("world.timing: `hold_s`: must be in [0, 10] s")
        );
        assert_eq!(
            refused(&|w| w.timing.after_done_s = -0.1),
            said("world.timing: `after_done_s`: must be in [0, 10] s")
        );
        assert_eq!(
            refused(&|w| w.timing.max_after_release_s = 1e300),
            said("world.timing: `max_after_release_s`: must be in [0.1, 60] s")
        );
        assert_eq!(
            refused(&|w| w.faults.camera_fails_at_s = Some(-1.0)),
            said("world.faults: `camera_fails_at_s`: must be in [0, 3600] s")
        );
        assert_eq!(
            refused(&|w| w.faults.ball_occluded_from_s = Some(f64::INFINITY)),
            said("world.faults: `ball_occluded_from_s`: must be in [0, 3600] s")
        );
        // The bounds themselves are values a run can have.
        assert_eq!(refused(&|w| w.timing.hand_poll_ticks = 500), None);
        assert_eq!(refused(&|w| w.faults.arm_fails_at_s = Some(0.0)), None);
    }

    #[test]
    fn an_arm_that_stops_answering_is_reported_as_a_timeout_at_its_tick() {
        let mut world = WorldConfig::default();
        world.faults.arm_fails_at_s = Some(0.1);
        let report = run_throw(&world, &CatcherConfig::default(), 1, 0).unwrap();
        assert_eq!(report.miss, Some(Miss::Fault));
        let failure = report.device_failure.clone().expect("no device failure");
        // 0.1 s is tick 50: the first read there finds the arm silent.
        assert_eq!((failure.device.as_str(), failure.tick, failure.kind.as_str()), ("arm", 50, "timeout"));
        assert_eq!(failure.error, "arm: no answer (injected failure)");
        let json = serde_json::to_value(&report).unwrap();
        assert_eq!(json["device_failure"]["kind"], "timeout");
        // A run without one leaves it out of the JSON.
        let json = serde_json::to_value(ThrowReport { device_failure: None, ..report }).unwrap();
        assert!(json.get("device_failure").is_none(), "{json}");
    }

    #[test]
    fn each_simulated_error_has_the_kind_of_the_fault_it_stands_for() {
        let mut config = WorldConfig::default();
        config.faults.camera_fails_at_s = Some(0.0);
        let q0 = firmware::catcher::Joints::from(firmware::robot::HOME);
        let world: Shared = Rc::new(RefCell::new(World::new(&config, 1, 0, &q0).unwrap()));
        let (mut camera, mut arm, mut hand) = sim_devices(&world, &config, 1);
        // An unplugged camera no longer answers.
        assert_eq!(camera.poll().err().map(|e| e.kind()), Some(ErrorKind::Timeout));
        // Commands the world refuses, as the drives and the servos would: this side's.
        let mut q = q0;
        q[2] = f64::NAN;
        let nan = ArmCommand { q, qdot: firmware::catcher::Joints::zeros() };
        assert_eq!(arm.send(&nan).map_err(|e| e.kind()), Err(ErrorKind::Other));
        let over = HandCommand { goals: [1024; firmware::hand::SERVOS], speeds: [0; firmware::hand::SERVOS] };
        assert_eq!(hand.send(&over).map_err(|e| e.kind()), Err(ErrorKind::Other));
    }
}
