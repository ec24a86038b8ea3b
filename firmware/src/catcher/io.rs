//! The firmware's side of the narrow interface (docs/design.md §1): what one tick reads and
//! what it writes. The hal traits are written in terms of these types.

use nalgebra::{SVector, Vector3};
use serde::{Deserialize, Serialize};

use super::Phase;
use crate::estimate::{BallEstimate, Observation};
use crate::hand::{HandCommand, HandState};
use crate::supervisor::Fault;
use crate::vision::{Detection, Frame, Window};

/// Joints of the arm: the track and the Smart-Six's six.
pub const JOINTS: usize = 7;

/// Joint values of the arm.
pub type Joints = SVector<f64, JOINTS>;

/// The arm's joint state as its controller reported it.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ArmState {
    /// When the state was sampled (the drive's time, mapped to the controller clock), ns.
    pub stamp_ns: u64,
    /// Joint positions, m and rad.
    pub q: Joints,
    /// Joint velocities.
    pub qdot: Joints,
}

/// This tick's joint command: cyclic synchronous position with velocity feed-forward.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ArmCommand {
    /// Position targets: the commanded velocities integrated along the plan.
    pub q: Joints,
    /// Velocity feed-forward.
    pub qdot: Joints,
}

/// The world's true ball, for the oracle analysis only (a simulated world's `oracle =
/// true`; never on a robot): given it, the estimator publishes the truth in place of its
/// own fit, so a campaign shows what the rest of the catcher does with a perfect estimate.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct OracleBall {
    /// When the state holds, ns (the tick's clock).
    pub t_ns: u64,
    /// Position, m.
    pub p: Vector3<f64>,
    /// Velocity, m/s.
    pub v: Vector3<f64>,
    /// The throw's true drag factor k_d (‖a_drag‖ = k_d ‖v‖²), 1/m.
    pub drag_per_m: f64,
}

impl OracleBall {
    /// Every value finite, the drag ≥ 0.
    pub fn is_valid(&self) -> bool {
        self.p.iter().chain(self.v.iter()).all(|x| x.is_finite())
            && self.drag_per_m.is_finite()
            && self.drag_per_m >= 0.0
    }
}

/// Everything one tick reads. A device with nothing new gives `None`.
#[derive(Clone, Copy, Debug)]
pub struct Inputs<'a> {
    /// The tick's index (2 ms each), from 0.
    pub tick: u64,
    /// The monotonic clock at the tick's start, ns.
    pub now_ns: u64,
    /// The newest arm state.
    pub arm: Option<ArmState>,
    /// The newest finger positions and loads (recorded; no task reads them yet).
    pub hand: Option<HandState>,
    /// At most one frame (see hal's `Camera::poll` for which).
    pub frame: Option<Frame<'a>>,
    /// Frames the camera dropped since the last tick.
    pub frames_dropped: u32,
    /// Set by a device that failed (disconnected, timed out): the arm goes to a safe stop.
    pub device_fault: bool,
    /// Set by the runner when this tick started a whole period late (a missed deadline):
    /// counted against the transient-error budget, past it the safe stop; the runner does
    /// not catch up.
    pub overrun: bool,
    /// Transient device errors since the last tick (a corrupted reply that the next
    /// exchange may not repeat): counted against the budget, past it the safe stop.
    pub transient_errors: u32,
    /// The cell's E-stop input is asserted (hal's `EStop`): the arm goes to a safe stop on
    /// this tick. It only asks the software; the hardwired stop is the cell's (docs/safety.md).
    pub estop: bool,
    /// The oracle analysis's true ball ([`OracleBall`]); `None` on a robot.
    pub oracle: Option<OracleBall>,
}

/// What the tick measured and decided, for the log and the plots.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Telemetry {
    /// The window of this tick's frame the detector read (sensor pixels): all a log
    /// needs of the frame.
    pub searched: Option<Window>,
    /// This tick's ball detection, if a frame found it.
    pub detection: Option<Detection>,
    /// The observation it made: the detection with the camera pose at its exposure.
    pub observation: Option<Observation>,
    /// An estimate published this tick.
    pub estimate: Option<BallEstimate>,
    /// The interception point chosen this tick: time (trajectory s) and place (world, m).
    pub interception: Option<(f64, Vector3<f64>)>,
    /// The catch committed to this tick: contact time (ns, the controller's clock) and
    /// place (world, m).
    pub committed: Option<(u64, Vector3<f64>)>,
    /// The camera twist [ṗ_c; ω_c] the servo laws asked for (camera frame).
    pub twist: nalgebra::Vector6<f64>,
    /// The planned camera position now, m (world).
    pub planned_position: Vector3<f64>,
    /// Observations in the buffer.
    pub observations: usize,
}

/// Everything one tick writes.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Outputs {
    /// The arm's command; `None` only before the first arm state (nothing to hold yet).
    pub arm: Option<ArmCommand>,
    /// A new hand command, when it changes.
    pub hand: Option<HandCommand>,
    /// The window the camera should capture next.
    pub roi: Window,
    /// The state machine's phase after this tick.
    pub phase: Phase,
    /// The latched fault, if the arm is in a safe stop.
    pub fault: Option<Fault>,
    /// What the tick did, against the declared bounds.
    pub work: super::TickWork,
    /// Measurements and decisions.
    pub telemetry: Telemetry,
}
