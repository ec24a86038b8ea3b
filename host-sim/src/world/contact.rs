//! The contact phase (docs/design.md §6): the ball among the hand's bodies, simulated by
//! rapier (`rapier3d-f64`, `enhanced-determinism`), not by a contact model of our own.
//!
//! - The palm, with its housing and forearm, is one kinematic body, moved each step to
//!   the world's true camera pose.
//! - The finger links are dynamic bodies on revolute (impulse) joints, from the palm out.
//!   Each joint is an AX-12: a velocity motor toward its goal at its moving speed, whose
//!   torque is capped by the torque–speed line τ ≤ τ_stall (1 − q̇/ω₀) and by the
//!   servo's compliance slope, the gearbox's reflected inertia added to its link. A
//!   finger that meets the ball stalls there.
//! - The ball is a dynamic hollow sphere (I = ⅔ m r²) with CCD; drag, Magnus lift (from
//!   rapier's ω) and wind come from the world's ball model as a force each step.
//! - The floor is a fixed half-space.
//!
//! rapier brings its own maths types (glam): they are converted here, at the boundary, and
//! nalgebra is used everywhere else.

use ::nalgebra::{Isometry3, Point3, Quaternion, Translation3, UnitQuaternion, Vector3};
use rand::Rng;
use rapier3d_f64::glamx::{DQuat, DVec3};
use rapier3d_f64::math::Pose;
use rapier3d_f64::parry::query::PointQuery;
use rapier3d_f64::parry::shape::ConvexPolyhedron;
use rapier3d_f64::prelude::*;
use serde::{Deserialize, Serialize};

use super::ball::{BallState, Flight};
use super::hand::{FINGERS, SERVOS, STALL_TORQUE_N_M, ServoTarget};
use super::hand_geometry::{HandGeometry, HandGeometryError, Part, Shape, Surface};
use super::noise::uniform;

/// The contact parameters of the world file's `[world.contact]`; each drawn per throw
/// uniformly within its spread. Sources and assumptions beside each.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ContactConfig {
    /// Restitution of the ball on the plexiglass palm. A hollow plastic ball on a hard
    /// plate: 0.4–0.6 (drop tests of table-tennis-like balls on acrylic). The brackets,
    /// housing, forearm and floor are hard too and take the same value (assumed).
    pub restitution_palm: f64,
    /// Its spread, ±.
    pub restitution_palm_spread: f64,
    /// Restitution on the fingers' rubber pads: softer, 0.25–0.45 (assumed).
    pub restitution_pads: f64,
    /// Its spread, ±.
    pub restitution_pads_spread: f64,
    /// Coulomb friction of the ball on every hand surface: plastic on rubber and acrylic,
    /// 0.45–0.75.
    pub friction: f64,
    /// Its spread, ±.
    pub friction_spread: f64,
    /// The ball is handed from the world's flight to the contact physics this near any
    /// hand body, m.
    pub handover_m: f64,
    /// The reflected inertia of an AX-12's motor through its 254:1 gearbox, kg·m²
    /// (≈ 1.5e-8 kg·m² rotor × 254²; assumed from similar coreless motors).
    pub reflected_inertia_kg_m2: f64,
    /// The floor's height (world y), m.
    pub floor_y_m: f64,
    /// Solver iterations per step: enough for a held ball to rest.
    pub solver_iterations: usize,
}

impl Default for ContactConfig {
    fn default() -> Self {
        Self {
            restitution_palm: 0.5,
            restitution_palm_spread: 0.1,
            restitution_pads: 0.35,
            restitution_pads_spread: 0.1,
            friction: 0.6,
            friction_spread: 0.15,
            handover_m: 0.3,
            reflected_inertia_kg_m2: 1e-3,
            floor_y_m: 0.0,
            solver_iterations: 8,
        }
    }
}

/// A bad contact parameter, by name.
#[derive(Clone, Debug, PartialEq)]
pub struct ContactError(pub String);

impl std::fmt::Display for ContactError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for ContactError {}

impl From<HandGeometryError> for ContactError {
    fn from(e: HandGeometryError) -> Self {
        Self(e.to_string())
    }
}

impl ContactConfig {
    /// Checks every field; the first violation is named.
    pub fn validate(&self) -> Result<(), ContactError> {
        let check = |ok: bool, field: &str, requirement: &str| {
            if ok { Ok(()) } else { Err(ContactError(format!("contact `{field}`: {requirement}"))) }
        };
        let within = |x: f64, spread: f64, lo: f64, hi: f64| {
            x.is_finite() && spread.is_finite() && spread >= 0.0 && x - spread >= lo && x + spread <= hi
        };
        check(
            within(self.restitution_palm, self.restitution_palm_spread, 0.0, 1.0),
            "restitution_palm",
            "± its spread must stay in [0, 1]",
        )?;
        check(
            within(self.restitution_pads, self.restitution_pads_spread, 0.0, 1.0),
            "restitution_pads",
            "± its spread must stay in [0, 1]",
        )?;
        check(
            within(self.friction, self.friction_spread, 0.0, 2.0),
            "friction",
            "± its spread must stay in [0, 2]",
        )?;
        check(self.handover_m.is_finite() && self.handover_m > 0.0, "handover_m", "must be > 0")?;
        check(
            self.reflected_inertia_kg_m2.is_finite() && self.reflected_inertia_kg_m2 > 0.0,
            "reflected_inertia_kg_m2",
            "must be > 0",
        )?;
        check(self.floor_y_m.is_finite(), "floor_y_m", "must be finite")?;
        check((1..=64).contains(&self.solver_iterations), "solver_iterations", "must be in 1..=64")
    }

    /// This throw's materials.
    pub fn draw(&self, rng: &mut impl Rng) -> Materials {
        let draw = |rng: &mut _, x: f64, s: f64| uniform(rng, x - s, x + s);
        Materials {
            restitution_palm: draw(rng, self.restitution_palm, self.restitution_palm_spread),
            restitution_pads: draw(rng, self.restitution_pads, self.restitution_pads_spread),
            friction: draw(rng, self.friction, self.friction_spread),
        }
    }
}

/// One throw's drawn materials.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Materials {
    /// Restitution on the plexiglass (and the other hard surfaces).
    pub restitution_palm: f64,
    /// Restitution on the finger pads.
    pub restitution_pads: f64,
    /// Friction on every surface.
    pub friction: f64,
}

/// What the ball can touch.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Body {
    /// The palm's plexiglass, on its front face.
    PalmFace,
    /// The plexiglass elsewhere (its edges).
    PalmEdge,
    /// A finger's link (pad or bracket).
    Finger,
    /// The camera/wrist housing or the forearm.
    Arm,
    /// The floor.
    Floor,
}

impl Body {
    /// Bit of this body in [`Touches`].
    pub const fn bit(self) -> u8 {
        1 << self as u8
    }
}

/// The bodies the ball touched in one step, as bits of [`Body::bit`].
pub type Touches = u8;

/// A step's outcome for the ball.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StepReport {
    /// What the ball touched.
    pub touches: Touches,
    /// The contact impulses on the ball this step, summed in magnitude, N·s.
    pub impulse_n_s: f64,
    /// The ball's centre is in front of the palm and inside the convex hull of the palm
    /// and the fingers.
    pub in_cage: bool,
    /// Hand bodies (the palm and each finger count one) within the judge's margin of the
    /// ball's surface.
    pub near_bodies: u8,
}

/// A contact point this near (or closer) is a touch, m.
const TOUCH_M: f64 = 1e-3;

/// Joint gains of the AX-12 model: the velocity command is K (goal − q), capped by the
/// moving speed (the servo's compliance slope, ≈ 32 units of slope at a 1-unit margin).
const POSITION_GAIN_PER_S: f64 = 100.0;
/// The velocity motor's damping, N·m·s/rad: stiff, so the torque cap is what binds.
const MOTOR_DAMPING: f64 = 50.0;
/// The AX-12's compliance slope: its torque ramps from 0 to full over this position error
/// (the factory slope, 32 units = 9.4°), so a finger pressed short of its goal pushes with
/// a share of the stall torque.
const COMPLIANCE_SLOPE_RAD: f64 = 32.0 * super::hand::RAD_PER_POSITION_UNIT;

/// What a collider is, for the judge.
#[derive(Clone, Copy, PartialEq)]
enum Tag {
    Plexiglass,
    Arm,
    Finger(usize),
    Floor,
}

/// A body's collider as drawn (a log's `foxglove.SceneUpdate`): its pose (world) and shape.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DrawnShape {
    /// The hand's body it belongs to; none for the ball.
    pub body: Option<Body>,
    /// Its pose: the shape's centre and axes in the world.
    pub pose: Isometry3<f64>,
    /// Its shape, about that pose.
    pub shape: DrawnKind,
}

/// A drawn collider's shape.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum DrawnKind {
    /// A box of these half extents along the pose's axes, m.
    Cuboid(Vector3<f64>),
    /// A cylinder along the pose's z axis, m.
    Cylinder {
        /// Radius.
        radius_m: f64,
        /// Half its length.
        half_length_m: f64,
    },
    /// A sphere, m.
    Sphere(f64),
}

/// The hand and ball in rapier.
pub struct ContactWorld {
    world: PhysicsWorld,
    palm: RigidBodyHandle,
    links: [RigidBodyHandle; SERVOS],
    joints: [ImpulseJointHandle; SERVOS],
    /// Each joint's axis in its parent link's frame.
    axes: [Vector3<f64>; SERVOS],
    /// Each joint's parent link (`None`: the palm).
    parents: [Option<usize>; SERVOS],
    ball: RigidBodyHandle,
    ball_collider: ColliderHandle,
    ball_radius_m: f64,
    ball_mass_kg: f64,
    tags: Vec<(ColliderHandle, Tag)>,
    flight: Flight,
    torques_n_m: [f64; SERVOS],
    margin_m: f64,
}

fn to_vec(v: &Vector3<f64>) -> DVec3 {
    DVec3::new(v.x, v.y, v.z)
}

fn from_vec(v: DVec3) -> Vector3<f64> {
    Vector3::new(v.x, v.y, v.z)
}

fn to_pose(p: &Isometry3<f64>) -> Pose {
    let q = p.rotation.quaternion().coords;
    Pose::from_parts(to_vec(&p.translation.vector), DQuat::from_xyzw(q.x, q.y, q.z, q.w))
}

fn from_pose(p: &Pose) -> Isometry3<f64> {
    let q = p.rotation;
    Isometry3::from_parts(
        Translation3::from(from_vec(p.translation)),
        UnitQuaternion::new_normalize(Quaternion::new(q.w, q.x, q.y, q.z)),
    )
}

/// A part's collider on a body whose origin sits at `origin` in the part's link frame.
fn collider(part: &Part, origin: &Vector3<f64>) -> ColliderBuilder {
    let centre = to_vec(&(part.centre - origin));
    match part.shape {
        Shape::Cuboid(h) => ColliderBuilder::cuboid(h.x, h.y, h.z).translation(centre),
        Shape::Cylinder { radius_m, half_length_m } => {
            // rapier's cylinders stand on y, the URDF's on z.
            let turn = Pose::from_parts(DVec3::ZERO, DQuat::from_rotation_x(core::f64::consts::FRAC_PI_2));
            ColliderBuilder::cylinder(half_length_m, radius_m).position(Pose::from_translation(centre) * turn)
        }
    }
    .density(0.0)
}

impl ContactWorld {
    /// The hand at `palm` moving at `palm_v` and turning at `palm_w` (world), with joint angles and rates from the servos, the ball in state
    /// `ball` spinning at `spin_rad_s`, its air forces from `flight`; materials as drawn.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        config: &ContactConfig,
        materials: &Materials,
        palm: &Isometry3<f64>,
        palm_v: &Vector3<f64>,
        palm_w: &Vector3<f64>,
        angles_rad: &[f64; SERVOS],
        rates_rad_s: &[f64; SERVOS],
        ball: &BallState,
        spin_rad_s: &Vector3<f64>,
        flight: Flight,
        ball_radius_m: f64,
        ball_mass_kg: f64,
        margin_m: f64,
    ) -> Result<Self, ContactError> {
        config.validate()?;
        let hand = HandGeometry::shipped()?;
        let mut world = PhysicsWorld::new();
        world.gravity = to_vec(&super::throw::GRAVITY_M_S2);
        world.integration_parameters.num_solver_iterations = config.solver_iterations;
        // No contact recycling: its frozen anchors let a ball sliding past a corner feel a
        // contact centimetres before it touches (rapier 0.36.1: a ball held 1.2 cm above
        // four finger pads, and a drop test bouncing to 2.4 × e² h).
        world.integration_parameters.contact_recycling = false;
        // Contacts stiffer than rapier's default (30 Hz, ζ = 10, tuned for large stacks): a
        // 26 g ball squeezed by four 1.5 N·m fingers sank 1.6 cm into the plate with it.
        // 100 Hz, critically damped, keeps ω·dt = 0.3 at the 0.5 ms step; stiffer contacts
        // made a squeezed ball squirt out.
        world.integration_parameters.contact_softness = SpringCoefficients::new(100.0, 1.0);
        world.integration_parameters.static_contact_softness = SpringCoefficients::new(100.0, 1.0);
        // The hand's bodies touch only the ball (the fingers are mounted on the palm, their
        // joint limits keep them apart); the ball touches everything.
        let (hand_group, ball_group, floor_group) = (Group::GROUP_1, Group::GROUP_2, Group::GROUP_3);
        let touches_ball =
            InteractionGroups::new(hand_group | floor_group, ball_group, InteractionTestMode::And);
        let hard = |b: ColliderBuilder, e: f64| {
            b.collision_groups(touches_ball)
                .restitution(e)
                .friction(materials.friction)
                .restitution_combine_rule(CoefficientCombineRule::Max)
                .friction_combine_rule(CoefficientCombineRule::Max)
        };
        let mut tags = Vec::new();
        let palm_pose = to_pose(palm);
        let palm_body = world.insert_body(RigidBodyBuilder::kinematic_position_based().pose(palm_pose));
        for part in &hand.palm {
            let h = world.insert_collider(
                hard(collider(part, &Vector3::zeros()), materials.restitution_palm),
                Some(palm_body),
            );
            tags.push((h, if part.surface == Surface::Plexiglass { Tag::Plexiglass } else { Tag::Arm }));
        }
        let mut links = Vec::with_capacity(SERVOS);
        let mut joints = Vec::with_capacity(SERVOS);
        // The links' frames and velocities from the servos' angles and rates (the URDF's
        // joint frames carry no rotation: a link's frame is its parent's, translated to the
        // joint and turned about its axis).
        let mut frames: Vec<(Isometry3<f64>, Vector3<f64>, Vector3<f64>)> = Vec::with_capacity(SERVOS);
        for (i, link) in hand.links.iter().enumerate() {
            let (parent, v_parent, w_parent) = link.parent.map_or((*palm, *palm_v, *palm_w), |p| frames[p]);
            let turn = UnitQuaternion::from_axis_angle(&link.axis, angles_rad[i]);
            let frame = parent * Isometry3::from_parts(Translation3::from(link.joint_origin), turn);
            let joint_point = frame.translation.vector;
            let w = w_parent + parent.rotation * link.axis.into_inner() * rates_rad_s[i];
            let v = v_parent + w_parent.cross(&(joint_point - parent.translation.vector));
            frames.push((frame, v, w));
        }
        // Each link's body has its origin at the link's centre of mass, so that its pose,
        // velocity and mass properties need no offsets.
        for (i, link) in hand.links.iter().enumerate() {
            let com = link.centre_of_mass;
            let parent_com = link.parent.map_or(Vector3::zeros(), |p| hand.links[p].centre_of_mass);
            let (frame, v, w) = frames[i];
            let centre = frame * Point3::from(com);
            let v_centre = v + w.cross(&(centre.coords - frame.translation.vector));
            // The gearbox's reflected inertia, added about the joint axis.
            let axis = link.axis.into_inner();
            let inertia = link.inertia_kg_m2 + axis.component_mul(&axis) * config.reflected_inertia_kg_m2;
            let mass = MassProperties::new(DVec3::ZERO, link.mass_kg, to_vec(&inertia));
            let body = world.insert_body(
                RigidBodyBuilder::dynamic()
                    .pose(to_pose(&Isometry3::from_parts(Translation3::from(centre.coords), frame.rotation)))
                    .linvel(to_vec(&v_centre))
                    .angvel(to_vec(&w))
                    .additional_mass_properties(mass)
                    .can_sleep(false),
            );
            for part in &link.parts {
                let e = if part.surface == Surface::Pad {
                    materials.restitution_pads
                } else {
                    materials.restitution_palm
                };
                let h = world.insert_collider(hard(collider(part, &com), e), Some(body));
                tags.push((h, Tag::Finger(i / 4)));
            }
            let parent = link.parent.map_or(palm_body, |p| links[p]);
            let joint = RevoluteJointBuilder::new(to_vec(&link.axis))
                .local_anchor1(to_vec(&(link.joint_origin - parent_com)))
                .local_anchor2(to_vec(&-com))
                .limits(link.limits_rad)
                .motor_model(MotorModel::ForceBased)
                .build();
            let h = world.impulse_joints.insert(parent, body, joint, true);
            links.push(body);
            joints.push(h);
        }
        let floor = world.insert_body(RigidBodyBuilder::fixed());
        let floor_collider = ColliderBuilder::halfspace(rapier3d_f64::na::Unit::new_unchecked(Vector::Y))
            .translation(DVec3::new(0.0, config.floor_y_m, 0.0));
        let h = world.insert_collider(hard(floor_collider, materials.restitution_palm), Some(floor));
        tags.push((h, Tag::Floor));
        // The ball: a thin shell, I = ⅔ m r²; it takes the partner's restitution and friction.
        let inertia = 2.0 / 3.0 * ball_mass_kg * ball_radius_m * ball_radius_m;
        let ball_body = world.insert_body(
            RigidBodyBuilder::dynamic()
                .translation(to_vec(&ball.p))
                .linvel(to_vec(&ball.v))
                .angvel(to_vec(spin_rad_s))
                .additional_mass_properties(MassProperties::new(
                    DVec3::ZERO,
                    ball_mass_kg,
                    DVec3::splat(inertia),
                ))
                .ccd_enabled(true)
                .can_sleep(false),
        );
        let ball_collider = world.insert_collider(
            ColliderBuilder::ball(ball_radius_m)
                .density(0.0)
                .restitution(0.0)
                .friction(0.0)
                .restitution_combine_rule(CoefficientCombineRule::Max)
                .friction_combine_rule(CoefficientCombineRule::Max)
                .collision_groups(InteractionGroups::new(
                    ball_group,
                    hand_group | floor_group,
                    InteractionTestMode::And,
                )),
            Some(ball_body),
        );
        let links: [RigidBodyHandle; SERVOS] = core::array::from_fn(|i| links[i]);
        let joints: [ImpulseJointHandle; SERVOS] = core::array::from_fn(|i| joints[i]);
        Ok(Self {
            world,
            palm: palm_body,
            links,
            joints,
            axes: core::array::from_fn(|i| hand.links[i].axis.into_inner()),
            parents: core::array::from_fn(|i| hand.links[i].parent),
            ball: ball_body,
            ball_collider,
            ball_radius_m,
            ball_mass_kg,
            tags,
            flight,
            torques_n_m: [0.0; SERVOS],
            margin_m,
        })
    }

    /// One step of `dt_s`: the palm moves to `palm_next`, each joint's motor pursues its
    /// servo's target, the ball feels the air.
    pub fn step(
        &mut self,
        dt_s: f64,
        palm_next: &Isometry3<f64>,
        targets: &[ServoTarget; SERVOS],
    ) -> StepReport {
        let next = to_pose(palm_next);
        let w = &mut self.world;
        w.integration_parameters.dt = dt_s;
        if let Some(b) = w.bodies.get_mut(self.palm) {
            b.set_next_kinematic_position(next);
        }
        let mut commands = [(0.0, 0.0); SERVOS];
        let states = self.joint_states();
        let w = &mut self.world;
        for (i, h) in self.joints.iter().enumerate() {
            let Some(joint) = w.impulse_joints.get_mut(*h, true) else { continue };
            let (q, rate) = states[i];
            let t = &targets[i];
            let velocity = (POSITION_GAIN_PER_S * (t.goal_rad - q)).clamp(-t.speed_rad_s, t.speed_rad_s);
            // The torque–speed line: no torque left at the servo's own no-load speed.
            // Driven backwards the motor gives its stall torque; the servo caps it there.
            let forward = if velocity >= 0.0 { rate } else { -rate };
            let line = (1.0 - forward.max(0.0) / t.no_load_rad_s).clamp(0.0, 1.0);
            let compliance = (libm::fabs(t.goal_rad - q) / COMPLIANCE_SLOPE_RAD).min(1.0);
            let cap = STALL_TORQUE_N_M * line.min(compliance);
            commands[i] = (velocity, cap);
            joint.data.set_motor_velocity(JointAxis::AngX, velocity, MOTOR_DAMPING);
            joint.data.set_motor_max_force(JointAxis::AngX, cap);
        }
        if let Some(ball) = w.bodies.get_mut(self.ball) {
            let v = from_vec(ball.linvel());
            let spin = from_vec(ball.angvel());
            let force = self.flight.air_acceleration(&v, &spin) * self.ball_mass_kg;
            ball.reset_forces(false);
            ball.add_force(to_vec(&force), true);
        }
        w.step();
        // The load each motor carried: its damping law at the new rate, within its cap.
        let states = self.joint_states();
        for i in 0..SERVOS {
            let (velocity, cap) = commands[i];
            self.torques_n_m[i] = (MOTOR_DAMPING * (velocity - states[i].1)).clamp(-cap, cap);
        }
        self.report()
    }

    fn report(&self) -> StepReport {
        let w = &self.world;
        let ball = self.ball_state().p;
        let palm = self.palm_pose();
        let in_palm = palm.inverse_transform_point(&Point3::from(ball)).coords;
        let mut report = StepReport::default();
        for pair in w.narrow_phase.contact_pairs_with(self.ball_collider) {
            // A touch: the solver pushed (a speculative contact that stops the ball before it
            // would pass into the body is a touch too), or a point within a millimetre.
            // rapier also keeps speculative points centimetres apart that push nothing.
            // The housing and forearm only when they push: the plate shields the housing's
            // face, and a ball the fingers press into the plate (soft contacts: a few mm) comes
            // within a millimetre of it through the plate.
            let pushed = pair.total_impulse_magnitude() > 0.0;
            let near = pair.manifolds().iter().any(|m| m.points.iter().any(|p| p.dist <= TOUCH_M));
            let other = if pair.collider1 == self.ball_collider { pair.collider2 } else { pair.collider1 };
            let Some(tag) = self.tag(other) else { continue };
            if !(pushed || near && tag != Tag::Arm) {
                continue;
            }
            let body = match tag {
                // On the front face: the ball's centre over the plate, in front of it.
                Tag::Plexiglass
                    if in_palm.z > 0.005 && in_palm.x.abs() <= 0.05 && in_palm.y.abs() <= 0.05 =>
                {
                    Body::PalmFace
                }
                Tag::Plexiglass => Body::PalmEdge,
                Tag::Arm => Body::Arm,
                Tag::Finger(_) => Body::Finger,
                Tag::Floor => Body::Floor,
            };
            report.touches |= body.bit();
            report.impulse_n_s += pair.total_impulse_magnitude();
        }
        // The cage: hand bodies near the ball's surface, and the ball inside their hull.
        let mut near = [false; FINGERS + 1];
        let mut corners = Vec::with_capacity(8 * (SERVOS + 1));
        let point = to_vec(&ball);
        for (h, tag) in &self.tags {
            let Some(c) = w.colliders.get(*h) else { continue };
            let slot = match tag {
                Tag::Plexiglass => 0,
                Tag::Finger(f) => f + 1,
                Tag::Arm | Tag::Floor => continue,
            };
            if c.shape().distance_to_point(c.position(), point, true) - self.ball_radius_m <= self.margin_m {
                near[slot] = true;
            }
            if let Some(cuboid) = c.shape().as_cuboid() {
                let e = cuboid.half_extents;
                for k in 0..8 {
                    let sign = |bit: usize| if k & bit == 0 { -1.0 } else { 1.0 };
                    corners.push(*c.position() * DVec3::new(sign(1) * e.x, sign(2) * e.y, sign(4) * e.z));
                }
            }
        }
        report.near_bodies = near.iter().filter(|n| **n).count() as u8;
        report.in_cage = in_palm.z > 0.005
            && ConvexPolyhedron::from_convex_hull(&corners)
                .is_some_and(|hull| hull.contains_point(&Pose::IDENTITY, point));
        report
    }

    fn tag(&self, collider: ColliderHandle) -> Option<Tag> {
        self.tags.iter().find(|(h, _)| *h == collider).map(|(_, t)| *t)
    }

    /// Every collider of the hand and the ball as it is now, to draw (the floor is left
    /// out: it is the world's).
    pub fn drawn(&self) -> Vec<DrawnShape> {
        let w = &self.world;
        // rapier's cylinders stand on y; drawn ones on z.
        let z_to_y = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), -core::f64::consts::FRAC_PI_2);
        let hand = self.tags.iter().filter_map(|(h, tag)| match tag {
            Tag::Plexiglass => Some((*h, Some(Body::PalmFace))),
            Tag::Arm => Some((*h, Some(Body::Arm))),
            Tag::Finger(_) => Some((*h, Some(Body::Finger))),
            Tag::Floor => None,
        });
        let mut shapes = Vec::with_capacity(self.tags.len());
        for (h, body) in hand.chain([(self.ball_collider, None)]) {
            let Some(c) = w.colliders.get(h) else { continue };
            let pose = from_pose(c.position());
            let drawn = if let Some(b) = c.shape().as_cuboid() {
                DrawnShape { body, pose, shape: DrawnKind::Cuboid(from_vec(b.half_extents)) }
            } else if let Some(b) = c.shape().as_cylinder() {
                let shape = DrawnKind::Cylinder { radius_m: b.radius, half_length_m: b.half_height };
                DrawnShape { body, pose: pose * z_to_y, shape }
            } else if let Some(b) = c.shape().as_ball() {
                DrawnShape { body, pose, shape: DrawnKind::Sphere(b.radius) }
            } else {
                continue;
            };
            shapes.push(drawn);
        }
        shapes
    }

    /// The ball now.
    pub fn ball_state(&self) -> BallState {
        let b = &self.world.bodies[self.ball];
        BallState { p: from_vec(b.translation()), v: from_vec(b.linvel()) }
    }

    /// The palm's pose now.
    fn palm_pose(&self) -> Isometry3<f64> {
        from_pose(self.world.bodies[self.palm].position())
    }

    /// The joint angles now, rad.
    pub fn joint_angles_rad(&self) -> [f64; SERVOS] {
        self.joint_states().map(|(q, _)| q)
    }

    /// Each joint's angle and rate, from its two bodies: the child's turn relative to the
    /// parent about the joint's axis.
    fn joint_states(&self) -> [(f64, f64); SERVOS] {
        core::array::from_fn(|i| {
            let parent = self.parents[i].map_or(self.palm, |p| self.links[p]);
            let (a, b) = (&self.world.bodies[parent], &self.world.bodies[self.links[i]]);
            let relative = a.position().rotation.inverse() * b.position().rotation;
            let axis = self.axes[i];
            let along = relative.x * axis.x + relative.y * axis.y + relative.z * axis.z;
            let angle = 2.0 * libm::atan2(along, relative.w);
            let rate = from_vec(a.position().rotation.inverse() * (b.angvel() - a.angvel())).dot(&axis);
            (angle, rate)
        })
    }

    /// The joint torques of the last step, N·m (+ toward higher angles).
    pub fn joint_torques_n_m(&self) -> [f64; SERVOS] {
        self.torques_n_m
    }
}

#[cfg(test)]
mod tests;
