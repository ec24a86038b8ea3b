//! The true state of everything on virtual time: the thrower's ball, the arm, the hand, the
//! camera and, from the handover on, the contact physics, stepped by the devices' calls.

use nalgebra::{Isometry3, Translation3, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::sim_log::SCENE_PERIOD_NS;
use crate::world::arm::SimArm;
use crate::world::ball::BallState;
use crate::world::config::{TimingConfig, WorldConfig};
use crate::world::contact::{ContactConfig, ContactWorld, DrawnShape, Materials, StepReport};
use crate::world::hand::SimHand;
use crate::world::judge::TruthSample;
use crate::world::sensor::{CameraVelocity, Exposure, GivenCalibration, SimCamera};
use crate::world::throw::Throw;

use super::RigError;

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

/// Throw `index` of campaign `seed` as the world runs it, with its world's seed: a
/// scripted throw (a scenario file's) replaces the draw, with its own seed if given.
pub fn given_throw(config: &WorldConfig, seed: u64, index: u64) -> (Throw, u64) {
    match config.scripted.get(index as usize) {
        Some(s) => (s.throw, s.seed.unwrap_or(seed)),
        None => (draw_throw(config, seed, index), seed),
    }
}

/// The true state of everything, on virtual time.
pub struct World {
    pub(super) throw: Throw,
    pub(super) release_ns: u64,
    /// The ball for the truth samples and for the exposures: each asks for increasing
    /// times, so each walks its own flight forward (no re-integration from the release).
    ball_truth: BallCursor,
    ball_exposure: BallCursor,
    pub(super) arm: SimArm,
    pub(super) hand: SimHand,
    pub(super) camera: SimCamera,
    /// The true camera pose (and velocity) at every world step: motion blur and the
    /// exposure's pose come from it.
    poses: Vec<(u64, Isometry3<f64>, CameraVelocity)>,
    truth: Vec<TruthSample>,
    pub(super) now_ns: u64,
    pub(super) error: Option<RigError>,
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
        config.timing.validate().map_err(RigError::Timing)?;
        config.faults.validate().map_err(RigError::Faults)?;
        let (throw, seed) = given_throw(config, seed, index);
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
