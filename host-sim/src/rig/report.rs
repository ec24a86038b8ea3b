//! What one simulated throw came to: the judge's verdict and the firmware's own account,
//! tallied tick by tick from its outputs.

use firmware::catcher::{Outcome, Outputs, Phase, TICK_NS, TickWork};
use hal::{Arm, Camera, Clock, Device, Hand, Runner};
use nalgebra::Vector3;
use serde::Serialize;

use crate::world::config::{TimingConfig, WorldConfig};
use crate::world::judge::{MissCause, TruthSample, Verdict, judge};

use super::RigError;
use super::world::World;

/// Why a throw was not caught: the judge's cause, or what the firmware reported first.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Miss {
    /// The firmware never declared a throw.
    NeverSeen,
    /// It lost the ball before committing.
    LostTrack,
    /// It found no reachable interception point.
    OutOfReach,
    /// Its estimator gave nothing to act on.
    NoEstimate,
    /// It stopped the arm on a fault.
    Fault,
    /// The run ended before the firmware finished.
    Late,
    /// The catch was executed and the judge says why it failed.
    Judge(MissCause),
}

impl Miss {
    /// A short name for tables.
    pub fn name(&self) -> &'static str {
        match self {
            Self::NeverSeen => "never_seen",
            Self::LostTrack => "lost_track",
            Self::OutOfReach => "out_of_reach",
            Self::NoEstimate => "no_estimate",
            Self::Fault => "fault",
            Self::Late => "late",
            Self::Judge(c) => c.name(),
        }
    }
}

/// Where the intrinsics the firmware was given came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum CameraCalibration {
    /// The world's draw: its true camera with the `[camera.calibration]` error.
    Drawn,
    /// The firmware config's own `[camera]`.
    Config,
}

impl CameraCalibration {
    /// Of a world.
    pub fn of(world_config: &WorldConfig) -> Self {
        if world_config.camera.firmware_camera.is_some() { Self::Config } else { Self::Drawn }
    }
}

/// One simulated throw, end to end.
#[derive(Clone, Debug, Serialize)]
pub struct ThrowReport {
    /// Its index in the campaign.
    pub index: u64,
    /// The judge's verdict (ground truth).
    pub verdict: Option<Verdict>,
    /// Caught?
    pub caught: bool,
    /// Intercepted?
    pub intercepted: bool,
    /// Why not.
    pub miss: Option<Miss>,
    /// How the firmware says it ended.
    #[serde(skip)]
    pub outcome: Option<Outcome>,
    /// Ticks run.
    pub ticks: u64,
    /// Estimates published.
    pub estimates: u32,
    /// The largest work of any tick, per task.
    #[serde(skip)]
    pub max_work: TickWork,
    /// Every tick within the declared bounds.
    pub within_bounds: bool,
    /// The intrinsics the firmware was given.
    pub camera_calibration: CameraCalibration,
    /// Ground truth, every world step (for plots; not serialized).
    #[serde(skip)]
    pub truth: Vec<TruthSample>,
    /// The firmware's phase changes: (tick, phase).
    pub phases: Vec<(u64, String)>,
    /// Distance from the final interception point to the ball's true flight as it would
    /// have gone on without the hand (its closest approach), m.
    pub final_interception_error_m: Option<f64>,
    /// Times the true arm hit a joint's position limit (its hard stop), per joint.
    pub joint_limit_hits: [u32; 7],
    /// The intercept error: distance between the catch point committed to and the
    /// ball's true free flight at the committed contact time, m (`None`: never committed).
    pub intercept_error_m: Option<f64>,
    /// The first device that failed, if one did (left out of the JSON when none did).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub device_failure: Option<FailedDevice>,
}

/// The runner's first device failure and that device's first error.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct FailedDevice {
    /// `camera`, `arm`, `hand` or `clock`.
    pub device: String,
    /// The tick it failed in.
    pub tick: u64,
    /// Its error's kind: `disconnected`, `timeout`, `transient`, `invalid data` or
    /// `other` ([`hal::ErrorKind`]).
    pub kind: String,
    /// The error.
    pub error: String,
}

impl FailedDevice {
    /// `runner`'s first failure, if any.
    pub(crate) fn of<C, A, H, K>(runner: &Runner<C, A, H, K>) -> Option<Self>
    where
        C: Camera<Error: std::fmt::Display>,
        A: Arm<Error: std::fmt::Display>,
        H: Hand<Error: std::fmt::Display>,
        K: Clock<Error: std::fmt::Display>,
    {
        let failure = runner.failure()?;
        let errors = runner.errors();
        let error = match failure.device {
            Device::Camera => errors.camera.as_ref().map(ToString::to_string),
            Device::Arm => errors.arm.as_ref().map(ToString::to_string),
            Device::Hand => errors.hand.as_ref().map(ToString::to_string),
            Device::Clock => errors.clock.as_ref().map(ToString::to_string),
        };
        Some(Self {
            device: format!("{:?}", failure.device).to_lowercase(),
            tick: failure.tick,
            kind: failure.kind.to_string(),
            error: error.unwrap_or_default(),
        })
    }
}

/// What a run's outputs said, tick by tick, for its report.
#[derive(Default)]
pub(crate) struct Tally {
    outcome: Option<Outcome>,
    done_tick: Option<u64>,
    estimates: u32,
    /// A tick's work went over the declared bounds.
    outside_bounds: bool,
    max_work: TickWork,
    last_interception: Option<(f64, Vector3<f64>)>,
    committed: Option<(u64, Vector3<f64>)>,
    faulted: bool,
    thrown: bool,
    phases: Vec<(u64, String)>,
}

impl Tally {
    /// Takes tick `tick`'s outputs; true once the run is over (the firmware finished or
    /// stopped `after_done_s` ago).
    pub(crate) fn add(&mut self, tick: u64, out: &Outputs, timing: &TimingConfig) -> bool {
        self.outside_bounds |= !out.work.within(&firmware::catcher::WORK_BOUNDS);
        self.max_work = self.max_work.max(&out.work);
        self.estimates += u32::from(out.telemetry.estimate.is_some());
        if let Some(i) = out.telemetry.interception {
            self.last_interception = Some(i);
        }
        if let Some(c) = out.telemetry.committed {
            self.committed = Some(c);
        }
        let phase = format!("{:?}", out.phase);
        if self.phases.last().is_none_or(|(_, p): &(u64, String)| *p != phase) {
            self.phases.push((tick, phase));
        }
        self.thrown |= !matches!(out.phase, Phase::WaitForThrow | Phase::SafeStop);
        match out.phase {
            Phase::Done(o) => self.outcome = Some(o),
            Phase::SafeStop => self.faulted = true,
            _ => {}
        }
        if (self.outcome.is_some() || self.faulted) && self.done_tick.is_none() {
            self.done_tick = Some(tick);
        }
        let after_done_ticks = (timing.after_done_s * 1e9) as u64 / TICK_NS;
        self.done_tick.is_some_and(|d| tick >= d + after_done_ticks)
    }

    /// Runs the judge's check move on `world` if the firmware executed a catch.
    pub(crate) fn check_move(&self, world: &mut World) {
        if self.outcome == Some(Outcome::CatchExecuted) {
            world.check_move();
        }
    }

    /// The throw's report: the judge's verdict on the world's truth, why not caught, and
    /// the device that failed first, if one did.
    pub(crate) fn report(
        self,
        world: &World,
        world_config: &WorldConfig,
        index: u64,
        ticks: u64,
        device_failure: Option<FailedDevice>,
    ) -> Result<ThrowReport, RigError> {
        let verdict = judge(&world_config.judge, world.truth()).map_err(RigError::Judge)?;
        let miss = if verdict.caught {
            None
        } else if verdict.intercepted {
            verdict.miss.map(Miss::Judge)
        } else {
            Some(match (self.thrown, self.outcome, self.faulted) {
                (_, _, true) => Miss::Fault,
                (false, _, _) => Miss::NeverSeen,
                (_, Some(Outcome::LostTrack), _) => Miss::LostTrack,
                (_, Some(Outcome::OutOfReach), _) => Miss::OutOfReach,
                (_, Some(Outcome::NoEstimate), _) => Miss::NoEstimate,
                (_, Some(Outcome::CatchExecuted), _) => verdict.miss.map_or(Miss::Late, Miss::Judge),
                (_, None, _) => Miss::Late,
            })
        };
        let final_interception_error_m = self.last_interception.and_then(|(_, p)| {
            // The closest approach to the chosen point of the ball's true flight as it
            // would have gone on without the hand (the hand stops it short of the point).
            let mut flight = world.throw.flight();
            let release_s = world.release_ns as f64 * 1e-9;
            world
                .truth()
                .iter()
                .filter(|s| s.t_s >= release_s)
                .map(|s| (flight.advance_to(s.t_s - release_s).p - p).norm())
                .reduce(f64::min)
        });
        // Against the free flight too: by the committed time the hand may have stopped it.
        let intercept_error_m = self.committed.map(|(t_ns, p)| {
            let release_s = world.release_ns as f64 * 1e-9;
            let t_s = (t_ns as f64 * 1e-9 - release_s).max(0.0);
            (world.throw.flight().advance_to(t_s).p - p).norm()
        });
        Ok(ThrowReport {
            index,
            verdict: Some(verdict),
            caught: verdict.caught,
            intercepted: verdict.intercepted,
            miss,
            outcome: self.outcome,
            ticks,
            estimates: self.estimates,
            max_work: self.max_work,
            within_bounds: !self.outside_bounds,
            camera_calibration: CameraCalibration::of(world_config),
            truth: world.truth().to_vec(),
            phases: self.phases,
            final_interception_error_m,
            intercept_error_m,
            joint_limit_hits: world.arm.limit_hits_by_joint(),
            device_failure,
        })
    }
}
