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

use firmware::catcher::{
    ArmCommand, ArmState, Catcher, CatcherConfig, Outcome, Outputs, Phase, TICK_NS, TickWork,
};
use firmware::hand::{HandCommand, HandState};
use firmware::vision::{Frame, FrameError, Window};
use hal::{Arm, Camera, Clock, Device, Error, ErrorKind, ErrorType, Hand, Runner};
use nalgebra::{Isometry3, Translation3, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use crate::sim_log::SCENE_PERIOD_NS;
use crate::world::FieldError;
use crate::world::arm::SimArm;
use crate::world::ball::BallState;
use crate::world::config::{FaultConfig, TimingConfig, WorldConfig};
use crate::world::contact::{ContactConfig, ContactError, ContactWorld, DrawnShape, Materials, StepReport};
use crate::world::hand::SimHand;
use crate::world::judge::{JudgeError, MissCause, TruthSample, Verdict, judge};
use crate::world::sensor::{CameraVelocity, Exposure, GivenCalibration, SensorError, SimCamera, SimFrame};
use crate::world::throw::Throw;
use crate::world::thrower::ThrowDistributionError;

/// The world's time step: arm, hand and truth samples, ns.
pub const WORLD_STEP_NS: u64 = 500_000;

/// The world's RNG subsystems (stream = throw index × 8 + subsystem).
#[derive(Clone, Copy)]
enum Stream {
    Throw = 0,
    Arm = 1,
    Hand = 2,
    Camera = 3,
    Calibration = 4,
    Contact = 5,
}

/// The rng of one subsystem of one throw.
fn stream(seed: u64, throw: u64, subsystem: Stream) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(throw.wrapping_mul(8).wrapping_add(subsystem as u64));
    rng
}

/// Throw `index` of campaign `seed`, as its world draws it.
pub fn draw_throw(config: &WorldConfig, seed: u64, index: u64) -> Throw {
    config.throw.draw(&mut stream(seed, index, Stream::Throw))
}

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

/// The true state of everything, on virtual time.
pub struct World {
    throw: Throw,
    release_ns: u64,
    /// The ball for the truth samples and for the exposures: each asks for increasing
    /// times, so each walks its own flight forward (no re-integration from the release).
    ball_truth: BallCursor,
    ball_exposure: BallCursor,
    arm: SimArm,
    hand: SimHand,
    camera: SimCamera,
    /// The true camera pose (and velocity) at every world step: motion blur and the
    /// exposure's pose come from it.
    poses: Vec<(u64, Isometry3<f64>, CameraVelocity)>,
    truth: Vec<TruthSample>,
    now_ns: u64,
    error: Option<RigError>,
    occluded_from_s: Option<f64>,
    contact_config: ContactConfig,
    materials: Materials,
    judge_margin_m: f64,
    /// The contact physics, from the handover on.
    contact: Option<Box<ContactWorld>>,
    /// The ball at every world step from the handover on (the exposures read it).
    ball_after_handover: Vec<(u64, BallState)>,
    last_contact: StepReport,
    /// The contact phase's bodies every [`SCENE_PERIOD_NS`], when a log will draw them.
    scene: Option<Vec<(u64, Vec<DrawnShape>)>>,
}

impl World {
    /// A world for throw `index` of campaign `seed`, the arm at rest at `q0`.
    pub fn new(
        config: &WorldConfig,
        seed: u64,
        index: u64,
        q0: &firmware::catcher::Joints,
    ) -> Result<Self, RigError> {
        config.throw.validate().map_err(RigError::Throw)?;
        // A scripted throw (a scenario file's) replaces the draw, with its own seed if given.
        let (throw, seed) = match config.scripted.get(index as usize) {
            Some(s) => (s.throw, s.seed.unwrap_or(seed)),
            None => (draw_throw(config, seed, index), seed),
        };
        let arm = SimArm::new(&config.arm, *q0, stream(seed, index, Stream::Arm)).map_err(RigError::Arm)?;
        let hand =
            SimHand::new(&config.hand, &mut stream(seed, index, Stream::Hand)).map_err(RigError::Hand)?;
        let calibration =
            GivenCalibration::draw(&config.camera, &mut stream(seed, index, Stream::Calibration))
                .map_err(RigError::Camera)?;
        let camera = SimCamera::new(&config.camera, calibration, stream(seed, index, Stream::Camera))
            .map_err(RigError::Camera)?;
        config.contact.validate().map_err(RigError::Contact)?;
        let materials = config.contact.draw(&mut stream(seed, index, Stream::Contact));
        let release_ns = (config.timing.hold_s * 1e9) as u64;
        let mut world = Self {
            throw,
            release_ns,
            ball_truth: BallCursor::new(&throw),
            ball_exposure: BallCursor::new(&throw),
            arm,
            hand,
            camera,
            poses: Vec::new(),
            truth: Vec::new(),
            now_ns: 0,
            error: None,
            occluded_from_s: config.faults.ball_occluded_from_s,
            contact_config: config.contact,
            materials,
            judge_margin_m: config.judge.enclosure_margin_m,
            contact: None,
            ball_after_handover: Vec::new(),
            last_contact: StepReport::default(),
            scene: None,
        };
        world.record();
        Ok(world)
    }

    /// The throw.
    pub fn throw(&self) -> &Throw {
        &self.throw
    }

    /// When the ball leaves the hand, ns.
    pub fn release_ns(&self) -> u64 {
        self.release_ns
    }

    /// The latest a run of this throw goes on: `max_after_release_s` after the release, ns.
    pub fn end_ns(&self, timing: &TimingConfig) -> u64 {
        self.release_ns + (timing.max_after_release_s * 1e9) as u64
    }

    /// The intrinsics the firmware is given (true ones with calibration error).
    pub fn given_intrinsics(&self) -> firmware::camera::Intrinsics {
        self.camera.calibration().given_intrinsics
    }

    /// Ground truth sampled every world step.
    pub fn truth(&self) -> &[TruthSample] {
        &self.truth
    }

    /// Keep the contact phase's bodies, to draw ([`Self::scene`]).
    pub fn record_scene(&mut self) {
        self.scene.get_or_insert_with(Vec::new);
    }

    /// The contact phase's bodies every [`SCENE_PERIOD_NS`], if asked for.
    pub fn scene(&self) -> &[(u64, Vec<DrawnShape>)] {
        self.scene.as_deref().unwrap_or_default()
    }

    fn thrower_time_s(&self, t_ns: u64) -> f64 {
        (t_ns as f64 - self.release_ns as f64) * 1e-9
    }

    fn camera_velocity(&self) -> CameraVelocity {
        let twist = self.arm.camera_velocity();
        CameraVelocity {
            linear_m_s: twist.fixed_rows::<3>(0).into_owned(),
            angular_rad_s: twist.fixed_rows::<3>(3).into_owned(),
        }
    }

    fn record(&mut self) {
        let pose = self.arm.camera_pose();
        let velocity = self.camera_velocity();
        self.poses.push((self.now_ns, pose, velocity));
        self.record_truth(pose, velocity.linear_m_s, false);
    }

    /// The truth sample of now, the palm at `palm` moving at `palm_v`.
    fn record_truth(&mut self, palm: Isometry3<f64>, palm_v: Vector3<f64>, check_move: bool) {
        let ball = match &self.contact {
            Some(c) => c.ball_state(),
            None => self.ball_truth.at(self.thrower_time_s(self.now_ns)),
        };
        if self.contact.is_some() {
            self.ball_after_handover.push((self.now_ns, ball));
        }
        let closure = self.hand.closure().iter().copied().fold(1.0, f64::min);
        let finger_load = self.hand.loads().iter().map(|l| f64::from(l & 1023) / 1023.0).fold(0.0, f64::max);
        let c = self.last_contact;
        self.truth.push(TruthSample {
            t_s: self.now_ns as f64 * 1e-9,
            ball_p: ball.p,
            ball_v: ball.v,
            palm,
            palm_v,
            closure,
            touches: c.touches,
            in_cage: c.in_cage,
            near_bodies: c.near_bodies,
            impulse_n_s: c.impulse_n_s,
            finger_load,
            check_move,
            contact_phase: self.contact.is_some(),
        });
    }

    /// One world step to `next`: the arm, then the hand and the ball — in free motion, or in
    /// the contact physics once the ball is near the hand.
    fn step_to(&mut self, next: u64, palm_next: Option<Isometry3<f64>>) {
        let dt_s = (next - self.now_ns) as f64 * 1e-9;
        if palm_next.is_none() {
            self.arm.advance_to(next);
        }
        let palm = palm_next.unwrap_or_else(|| self.arm.camera_pose());
        match &mut self.contact {
            Some(contact) => {
                self.hand.act_until(next);
                self.last_contact = contact.step(dt_s, &palm, &self.hand.servo_targets());
                self.hand.set_from_physics(&contact.joint_angles_rad(), &contact.joint_torques_n_m());
                if let Some(scene) = &mut self.scene
                    && next.is_multiple_of(SCENE_PERIOD_NS)
                {
                    scene.push((next, contact.drawn()));
                }
            }
            None => self.hand.advance_to(next),
        }
        self.now_ns = next;
    }

    /// Hands the ball to the contact physics once it is within `handover_m` of the hand's
    /// bounding box (palm frame: ±10 cm across, from the forearm's end 35 cm behind to the
    /// open fingertips 18 cm in front).
    fn hand_over(&mut self) {
        if self.contact.is_some() || self.now_ns < self.release_ns {
            return;
        }
        let ball = self.ball_truth.at(self.thrower_time_s(self.now_ns));
        let palm = self.arm.camera_pose();
        let q = palm.inverse_transform_point(&nalgebra::Point3::from(ball.p)).coords;
        let outside = |x: f64, lo: f64, hi: f64| (lo - x).max(x - hi).max(0.0);
        let gap = Vector3::new(outside(q.x, -0.1, 0.1), outside(q.y, -0.1, 0.1), outside(q.z, -0.35, 0.18));
        if gap.norm() > self.contact_config.handover_m {
            return;
        }
        let velocity = self.camera_velocity();
        let t_s = self.thrower_time_s(self.now_ns);
        let world = ContactWorld::new(
            &self.contact_config,
            &self.materials,
            &palm,
            &velocity.linear_m_s,
            &velocity.angular_rad_s,
            &self.hand.joint_angles_rad(),
            &self.hand.joint_rates_rad_s(),
            &ball,
            &self.throw.spin.at(t_s),
            self.throw.flight(),
            self.throw.ball.radius_m,
            self.throw.ball.mass_kg,
            self.judge_margin_m,
        );
        match world {
            Ok(w) => {
                self.contact = Some(Box::new(w));
                self.ball_after_handover.push((self.now_ns, ball));
            }
            Err(e) => {
                self.error.get_or_insert(RigError::Contact(e));
            }
        }
    }

    /// The judge's check move, once the run is over and the ball is in the contact
    /// physics: the palm turns to face the floor in 0.3 s, then the hand is shaken along
    /// the world's vertical at ±10 m/s² for 0.3 s (+, −, + in 75, 150, 75 ms: it ends at
    /// rest where it began). The fingers keep their last goals.
    pub fn check_move(&mut self) {
        if self.contact.is_none() {
            return;
        }
        const TURN_S: f64 = 0.3;
        const SHAKE_S: f64 = 0.3;
        let start = self.arm.camera_pose();
        let down = -Vector3::y();
        let normal = start.rotation * Vector3::z();
        let turn = nalgebra::UnitQuaternion::rotation_between(&normal, &down).unwrap_or_else(|| {
            nalgebra::UnitQuaternion::from_axis_angle(&Vector3::x_axis(), core::f64::consts::PI)
        });
        let t0 = self.now_ns;
        let steps = ((TURN_S + SHAKE_S) * 1e9) as u64 / WORLD_STEP_NS;
        let (mut offset, mut speed) = (0.0, 0.0);
        let mut previous = start;
        for k in 1..=steps {
            let t = (k * WORLD_STEP_NS) as f64 * 1e-9;
            let dt = WORLD_STEP_NS as f64 * 1e-9;
            // Smoothstep turn, then the bang-bang shake.
            let u = (t / TURN_S).min(1.0);
            let rotation =
                nalgebra::UnitQuaternion::identity().slerp(&turn, u * u * (3.0 - 2.0 * u)) * start.rotation;
            if t > TURN_S {
                let ts = t - TURN_S;
                let a = if ts <= 0.075 || ts > 0.225 { 10.0 } else { -10.0 };
                speed += a * dt;
                offset += speed * dt;
            }
            let pose = Isometry3::from_parts(
                Translation3::from(start.translation.vector + Vector3::y() * offset),
                rotation,
            );
            let next = t0 + k * WORLD_STEP_NS;
            self.step_to(next, Some(pose));
            let palm_v = (pose.translation.vector - previous.translation.vector) / dt;
            previous = pose;
            self.record_truth(pose, palm_v, true);
        }
    }

    /// The true ball now, for the oracle analysis: in its flight after the release (after
    /// the handover the contact physics has it, and the firmware no longer estimates).
    pub fn oracle_ball(&mut self) -> Option<firmware::catcher::OracleBall> {
        if self.now_ns < self.release_ns || self.contact.is_some() {
            return None;
        }
        let ball = self.ball_truth.at(self.thrower_time_s(self.now_ns));
        Some(firmware::catcher::OracleBall {
            t_ns: self.now_ns,
            p: ball.p,
            v: ball.v,
            drag_per_m: self.throw.ball.drag_factor_per_m(),
        })
    }

    /// Runs everything to `t_ns` in world steps.
    pub fn advance_to(&mut self, t_ns: u64) {
        while self.now_ns < t_ns {
            let next = (self.now_ns + WORLD_STEP_NS).min(t_ns);
            self.step_to(next, None);
            self.record();
            self.hand_over();
        }
        let occluded_from_ns = self.occluded_from_s.map(|t| (t * 1e9) as u64);
        let mut world = WorldView {
            ball: &mut self.ball_exposure,
            after_handover: &self.ball_after_handover,
            release_ns: self.release_ns,
            poses: &self.poses,
            occluded_from_ns,
        };
        if let Err(e) = self.camera.advance_to(t_ns, |mid| world.exposure(mid)) {
            self.error.get_or_insert(RigError::Camera(e));
        }
    }
}

/// The part of the world an exposure reads (borrowed apart from the camera).
struct WorldView<'a> {
    ball: &'a mut BallCursor,
    /// The ball in the contact physics, world step by world step.
    after_handover: &'a [(u64, BallState)],
    occluded_from_ns: Option<u64>,
    release_ns: u64,
    poses: &'a [(u64, Isometry3<f64>, CameraVelocity)],
}

impl WorldView<'_> {
    fn exposure(&mut self, mid_ns: u64) -> Exposure {
        let probe = pose_at(self.poses, mid_ns);
        let t = (mid_ns as f64 - self.release_ns as f64) * 1e-9;
        let ball = match self.after_handover.first() {
            Some((t0, _)) if mid_ns >= *t0 => ball_at(self.after_handover, mid_ns),
            _ => self.ball.at(t),
        };
        // Occluded: the camera is shown the ball behind itself, where nothing is drawn.
        let hidden = self.occluded_from_ns.is_some_and(|t0| mid_ns >= t0);
        let behind = probe.0.translation.vector - probe.0.rotation * Vector3::z();
        Exposure {
            nominal_camera_to_world: probe.0,
            camera_velocity: Some(probe.1),
            ball_p: if hidden { behind } else { ball.p },
            ball_v: ball.v,
            glove_p: Some(self.ball.throw.glove_position(t)),
        }
    }
}

/// A throw's ball at increasing times: in the glove before the release, then along one
/// flight walked forward.
struct BallCursor {
    throw: Throw,
    flight: crate::world::ball::Flight,
}

impl BallCursor {
    fn new(throw: &Throw) -> Self {
        Self { throw: *throw, flight: throw.flight() }
    }

    fn at(&mut self, t_s: f64) -> crate::world::ball::BallState {
        if t_s < 0.0 {
            return self.throw.ball_state(t_s);
        }
        if t_s < self.flight.t_s() {
            self.flight = self.throw.flight();
        }
        self.flight.advance_to(t_s)
    }
}

/// The ball at `t_ns` from the contact physics' steps, interpolated linearly.
fn ball_at(steps: &[(u64, BallState)], t_ns: u64) -> BallState {
    let k = steps.partition_point(|(t, _)| *t <= t_ns);
    match (k.checked_sub(1).and_then(|i| steps.get(i)), steps.get(k)) {
        (Some(a), Some(b)) => {
            let w = (t_ns - a.0) as f64 / (b.0 - a.0) as f64;
            BallState { p: a.1.p.lerp(&b.1.p, w), v: a.1.v.lerp(&b.1.v, w) }
        }
        (Some(a), None) => a.1,
        (None, Some(b)) => b.1,
        (None, None) => BallState { p: Vector3::zeros(), v: Vector3::zeros() },
    }
}

/// The nominal camera pose and velocity at `t_ns`, interpolated between world steps.
fn pose_at(poses: &[(u64, Isometry3<f64>, CameraVelocity)], t_ns: u64) -> (Isometry3<f64>, CameraVelocity) {
    let k = poses.partition_point(|(t, _, _)| *t <= t_ns);
    let still = CameraVelocity { linear_m_s: Vector3::zeros(), angular_rad_s: Vector3::zeros() };
    match (k.checked_sub(1).and_then(|i| poses.get(i)), poses.get(k)) {
        (Some(a), Some(b)) => {
            let w = (t_ns - a.0) as f64 / (b.0 - a.0) as f64;
            let translation = a.1.translation.vector.lerp(&b.1.translation.vector, w);
            let rotation = a.1.rotation.try_slerp(&b.1.rotation, w, 1e-12).unwrap_or(b.1.rotation);
            (Isometry3::from_parts(Translation3::from(translation), rotation), a.2)
        }
        (Some(a), None) => (a.1, a.2),
        (None, Some(b)) => (b.1, b.2),
        (None, None) => (Isometry3::identity(), still),
    }
}

/// A device handle on the shared world.
pub type Shared = Rc<RefCell<World>>;

/// A simulated device's error: which and why, and the kind a real device's would have.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SimDeviceError {
    /// What kind of failure it stands for.
    pub kind: ErrorKind,
    /// The device and the problem.
    pub message: String,
}

impl SimDeviceError {
    fn new(kind: ErrorKind, message: impl Into<String>) -> Self {
        Self { kind, message: message.into() }
    }

    /// The world's own errors (a time it cannot simulate, a non-finite state) and
    /// commands it refuses: nothing a device would retry or reconnect for.
    fn other(message: impl Into<String>) -> Self {
        Self::new(ErrorKind::Other, message)
    }

    /// An injected failure: the device stops answering.
    fn no_answer(device: &str) -> Self {
        Self::new(ErrorKind::Timeout, format!("{device}: no answer (injected failure)"))
    }
}

impl Error for SimDeviceError {
    fn kind(&self) -> ErrorKind {
        self.kind
    }
}

impl std::fmt::Display for SimDeviceError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.message)
    }
}

/// The camera, as the hal sees it.
pub struct SimCameraDevice {
    world: Shared,
    fails_at_s: Option<f64>,
    current: Option<SimFrame>,
    dropped_seen: u64,
    roi: (u32, u32),
}

impl ErrorType for SimCameraDevice {
    type Error = SimDeviceError;
}

impl SimCameraDevice {
    /// The frame not yet taken, if any, as the camera delivered it.
    pub(crate) fn poll_owned(&mut self) -> Result<Option<SimFrame>, SimDeviceError> {
        let mut w = self.world.borrow_mut();
        let now = w.now_ns;
        if FaultConfig::failed(self.fails_at_s, now) {
            return Err(SimDeviceError::no_answer("camera"));
        }
        w.camera.poll(now).map_err(|e| SimDeviceError::other(format!("camera: {e}")))
    }
}

/// A simulated frame as the firmware reads it.
pub(crate) fn frame_view(frame: &Option<SimFrame>) -> Result<Option<Frame<'_>>, SimDeviceError> {
    match frame {
        Some(f) => {
            // A frame the firmware's checks refuse: malformed, as a real camera's would be.
            f.frame().map(Some).map_err(|e: FrameError| {
                SimDeviceError::new(ErrorKind::InvalidData, format!("camera frame: {e:?}"))
            })
        }
        None => Ok(None),
    }
}

impl Camera for SimCameraDevice {
    fn poll(&mut self) -> Result<Option<Frame<'_>>, SimDeviceError> {
        self.current = self.poll_owned()?;
        frame_view(&self.current)
    }

    fn request_window(&mut self, window: Window) -> Result<(), SimDeviceError> {
        let mut w = self.world.borrow_mut();
        let now = w.now_ns;
        // The sensor reads out a fixed-size RoI or the full image: a window that fits the
        // RoI is centred in one, anything larger (a search stripe) takes the full image.
        let (rw, rh) = self.roi;
        let result = if window.width <= rw && window.height <= rh {
            let x = i64::from(window.x) - i64::from((rw - window.width) / 2);
            let y = i64::from(window.y) - i64::from((rh - window.height) / 2);
            w.camera.request_roi(now, x, y).map(|_| ())
        } else {
            w.camera.request_full_frame(now)
        };
        result.map_err(|e| SimDeviceError::other(format!("camera: {e}")))
    }

    fn take_dropped(&mut self) -> u32 {
        let total = self.world.borrow().camera.dropped_frames();
        let new = total - self.dropped_seen;
        self.dropped_seen = total;
        new as u32
    }
}

/// The arm, as the hal sees it.
pub struct SimArmDevice {
    world: Shared,
    fails_at_s: Option<f64>,
    last_stamp: Option<u64>,
}

impl ErrorType for SimArmDevice {
    type Error = SimDeviceError;
}

impl Arm for SimArmDevice {
    fn read(&mut self) -> Result<Option<ArmState>, SimDeviceError> {
        let w = self.world.borrow();
        if FaultConfig::failed(self.fails_at_s, w.now_ns) {
            return Err(SimDeviceError::no_answer("arm"));
        }
        let s = w.arm.reported_state();
        drop(w);
        if self.last_stamp == Some(s.stamp_ns) {
            return Ok(None);
        }
        self.last_stamp = Some(s.stamp_ns);
        Ok(Some(ArmState { stamp_ns: s.stamp_ns, q: s.q, qdot: s.qdot }))
    }

    fn send(&mut self, command: &ArmCommand) -> Result<(), SimDeviceError> {
        let mut w = self.world.borrow_mut();
        let now = w.now_ns;
        if FaultConfig::failed(self.fails_at_s, now) {
            // A dead controller takes nothing; the drives' own watchdog stops the arm.
            return Err(SimDeviceError::no_answer("arm"));
        }
        w.arm.command(now, command.q, command.qdot).map_err(|e| SimDeviceError::other(format!("arm: {e}")))
    }
}

/// The hand, as the hal sees it: positions and loads polled every few ticks.
pub struct SimHandDevice {
    world: Shared,
    poll_ticks: u64,
    reads: u64,
}

impl ErrorType for SimHandDevice {
    type Error = SimDeviceError;
}

impl Hand for SimHandDevice {
    fn read(&mut self) -> Result<Option<HandState>, SimDeviceError> {
        self.reads += 1;
        if !self.reads.is_multiple_of(self.poll_ticks) {
            return Ok(None);
        }
        let w = self.world.borrow();
        Ok(Some(HandState {
            stamp_ns: w.now_ns,
            positions: w.hand.present_positions(),
            loads: w.hand.loads(),
        }))
    }

    fn send(&mut self, command: &HandCommand) -> Result<(), SimDeviceError> {
        let mut w = self.world.borrow_mut();
        let now = w.now_ns;
        w.hand
            .command(now, command.goals, command.speeds)
            .map_err(|e| SimDeviceError::other(format!("hand: {e}")))
    }
}

/// The world's camera, arm and hand, as the hal sees them; the hand answers every
/// `hand_poll_ticks × reads_per_tick`-th read (the world's reads per controller tick).
pub(crate) fn sim_devices(
    world: &Shared,
    config: &WorldConfig,
    reads_per_tick: u64,
) -> (SimCameraDevice, SimArmDevice, SimHandDevice) {
    let roi = (config.camera.roi_width_px, config.camera.roi_height_px);
    let camera = SimCameraDevice {
        world: world.clone(),
        fails_at_s: config.faults.camera_fails_at_s,
        current: None,
        dropped_seen: 0,
        roi,
    };
    let arm =
        SimArmDevice { world: world.clone(), fails_at_s: config.faults.arm_fails_at_s, last_stamp: None };
    let poll_ticks = config.timing.hand_poll_ticks.max(1) * reads_per_tick.max(1);
    let hand = SimHandDevice { world: world.clone(), poll_ticks, reads: 0 };
    (camera, arm, hand)
}

/// Virtual time: waiting advances the world — and, paced (`eyecatch rt-sim`), then
/// sleeps until the same time has passed on the host's monotonic clock.
pub struct SimClock {
    world: Shared,
    pace: Option<Pace>,
}

impl SimClock {
    /// Virtual time only: each wait advances the world to it.
    pub(crate) fn unpaced(world: &Shared) -> Self {
        Self { world: world.clone(), pace: None }
    }
}

/// Real time for a paced run.
struct Pace {
    /// Real time of virtual time 0; moved later whenever simulating the world made a
    /// tick miss its start, so that one slow frame does not make every later tick late.
    origin: std::time::Instant,
    /// When the last wait returned, and whether the world's simulation overran it.
    woke: std::time::Instant,
    overran: bool,
}

/// One paced tick on the host's clock.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct RealTick {
    /// How late the tick started after its deadline, ns: the wake-up latency.
    pub lateness_ns: u64,
    /// Simulating the world up to this tick took longer than the time it simulates (a
    /// full frame renders in several ms): the tick started late and was not slept for;
    /// its lateness is not a wake-up latency.
    pub world_overran: bool,
    /// Reading the devices, the firmware tick, writing the outputs, ns.
    pub compute_ns: u64,
}

impl ErrorType for SimClock {
    type Error = SimDeviceError;
}

impl Clock for SimClock {
    fn now_ns(&mut self) -> u64 {
        self.world.borrow().now_ns
    }

    fn wait_until(&mut self, t_ns: u64) -> Result<(), SimDeviceError> {
        let mut w = self.world.borrow_mut();
        w.advance_to(t_ns);
        if let Some(pace) = &mut self.pace {
            let deadline = pace.origin + std::time::Duration::from_nanos(t_ns);
            let now = std::time::Instant::now();
            pace.overran = now > deadline;
            if pace.overran {
                pace.origin += now - deadline;
            } else {
                // Sleep to within 100 µs, then spin: sleeps overshoot by tens of µs.
                let early = std::time::Duration::from_micros(100);
                if let Some(rest) = deadline.checked_duration_since(now + early) {
                    std::thread::sleep(rest);
                }
                while std::time::Instant::now() < deadline {
                    std::hint::spin_loop();
                }
            }
            pace.woke = std::time::Instant::now();
        }
        match w.error.take() {
            Some(e) => Err(SimDeviceError::other(e.to_string())),
            None => Ok(()),
        }
    }
}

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
            truth: world.truth().to_vec(),
            phases: self.phases,
            final_interception_error_m,
            intercept_error_m,
            joint_limit_hits: world.arm.limit_hits_by_joint(),
            device_failure,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
