//! The true hand's bodies, read from the URDF shipped with the world
//! (`host-sim/urdf/eyecatch_hand.urdf`, docs/design.md §6): the palm with its housing and
//! forearm, and four fingers of four AX-12 joints each. The URDF is the single source of
//! the hand's geometry; the contact physics (`world::contact`) builds its bodies from
//! what this module reads, and users' tools can import the same file.
//!
//! Only what the hand needs is read: boxes and cylinders, revolute joints with `rpy = 0`
//! origins, links' masses. Anything else in the file is an error that names it.

use std::fmt;
use std::sync::OnceLock;

use nalgebra::{Unit, Vector3};

use super::hand::{FINGERS, SERVOS};

/// The hand's URDF, as shipped.
pub const HAND_URDF: &str = include_str!("../../urdf/eyecatch_hand.urdf");

/// The joints of a finger in servo order (servo 4f + j is joint j of finger f).
pub const JOINT_NAMES: [&str; 4] = ["spread", "proximal", "middle", "distal"];

/// The links those joints carry.
pub const LINK_NAMES: [&str; 4] = ["knuckle", "proximal", "middle", "distal"];

/// What a collider is, for its material and for the judge.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Surface {
    /// The palm's plexiglass plate in front of the camera.
    Plexiglass,
    /// The camera and wrist housing behind the palm.
    Housing,
    /// The forearm behind the housing.
    Forearm,
    /// A finger link's rubber pad, on the side facing the palm's centre.
    Pad,
    /// A finger link's bracket (the servo's hard plastic and aluminium).
    Bracket,
}

impl Surface {
    fn from_name(name: &str) -> Option<Self> {
        Some(match name {
            "plexiglass" => Self::Plexiglass,
            "housing" => Self::Housing,
            "forearm" => Self::Forearm,
            "pad" => Self::Pad,
            "bracket" => Self::Bracket,
            _ => return None,
        })
    }
}

/// A collider's shape, in its link's frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Shape {
    /// A box of these half-extents, m.
    Cuboid(Vector3<f64>),
    /// A cylinder along its z axis, radius and half-length, m.
    Cylinder {
        /// Radius, m.
        radius_m: f64,
        /// Half its length, m.
        half_length_m: f64,
    },
}

/// One collider of a link.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Part {
    /// What it is.
    pub surface: Surface,
    /// Its shape.
    pub shape: Shape,
    /// Its centre in the link's frame, m.
    pub centre: Vector3<f64>,
}

/// A finger link and the joint that carries it.
#[derive(Clone, Debug, PartialEq)]
pub struct FingerLink {
    /// The servo (and link) it hangs from, `None` for the palm.
    pub parent: Option<usize>,
    /// The joint's origin in the parent's frame, m (its frame is the parent's, translated).
    pub joint_origin: Vector3<f64>,
    /// The joint axis, in both frames.
    pub axis: Unit<Vector3<f64>>,
    /// The AX-12's stall torque at 12 V (the URDF's `effort`), N·m.
    pub stall_torque_n_m: f64,
    /// Its no-load speed at 12 V (the URDF's `velocity`), rad/s.
    pub no_load_speed_rad_s: f64,
    /// Lower and upper joint limits, rad.
    pub limits_rad: [f64; 2],
    /// Its mass, kg.
    pub mass_kg: f64,
    /// The centre of mass in the link's frame, m.
    pub centre_of_mass: Vector3<f64>,
    /// Principal moments of inertia about the link's axes through the centre of mass, kg·m².
    pub inertia_kg_m2: Vector3<f64>,
    /// Its colliders.
    pub parts: Vec<Part>,
}

/// The whole hand, palm frame = camera frame C.
#[derive(Clone, Debug, PartialEq)]
pub struct HandGeometry {
    /// The palm link's colliders: plexiglass, housing, forearm.
    pub palm: Vec<Part>,
    /// The finger links by servo (4f + j).
    pub links: Vec<FingerLink>,
}

/// The URDF could not be read as the hand.
#[derive(Clone, Debug, PartialEq)]
pub struct HandGeometryError(pub String);

impl fmt::Display for HandGeometryError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "hand URDF: {}", self.0)
    }
}

impl std::error::Error for HandGeometryError {}

fn bad<T>(what: impl Into<String>) -> Result<T, HandGeometryError> {
    Err(HandGeometryError(what.into()))
}

impl HandGeometry {
    /// The shipped hand, read once.
    pub fn shipped() -> Result<&'static Self, HandGeometryError> {
        static HAND: OnceLock<Result<HandGeometry, HandGeometryError>> = OnceLock::new();
        HAND.get_or_init(|| Self::from_urdf(HAND_URDF)).as_ref().map_err(Clone::clone)
    }

    /// Reads a hand from URDF text: a link `palm`, and per finger f the joints
    /// `finger{f}_{spread,proximal,middle,distal}`, each carrying the link of its name.
    pub fn from_urdf(text: &str) -> Result<Self, HandGeometryError> {
        let robot = urdf_rs::read_from_string(text).map_err(|e| HandGeometryError(e.to_string()))?;
        let link = |name: &str| robot.links.iter().find(|l| l.name == name);
        let Some(palm) = link("palm") else { return bad("no link `palm`") };
        let palm = parts(palm)?;
        let mut links = Vec::with_capacity(SERVOS);
        for f in 0..FINGERS {
            for (j, joint_name) in JOINT_NAMES.iter().enumerate() {
                let name = format!("finger{f}_{joint_name}");
                let Some(joint) = robot.joints.iter().find(|k| k.name == name) else {
                    return bad(format!("no joint `{name}`"));
                };
                // Spread joints hang from the palm, flexions from the joint before.
                let (parent, parent_name) = match j {
                    0 => (None, "palm".to_owned()),
                    _ => (Some(4 * f + j - 1), format!("finger{f}_{}", LINK_NAMES[j - 1])),
                };
                if joint.parent.link != parent_name {
                    return bad(format!(
                        "joint `{name}`: parent `{}`, not `{parent_name}`",
                        joint.parent.link
                    ));
                }
                if !matches!(joint.joint_type, urdf_rs::JointType::Revolute) {
                    return bad(format!("joint `{name}`: not revolute"));
                }
                if joint.origin.rpy.0 != [0.0; 3] {
                    return bad(format!("joint `{name}`: origin rpy must be 0 0 0"));
                }
                let [x, y, z] = joint.axis.xyz.0;
                let axis = Vector3::new(x, y, z);
                let Some(axis) = Unit::try_new(axis, 1e-9) else {
                    return bad(format!("joint `{name}`: zero axis"));
                };
                let l = &joint.limit;
                let child_name = format!("finger{f}_{}", LINK_NAMES[j]);
                if joint.child.link != child_name {
                    return bad(format!("joint `{name}`: child `{}`, not `{child_name}`", joint.child.link));
                }
                let Some(child) = link(&child_name) else { return bad(format!("no link `{child_name}`")) };
                let i = &child.inertial;
                if i.origin.rpy.0 != [0.0; 3]
                    || i.inertia.ixy != 0.0
                    || i.inertia.ixz != 0.0
                    || i.inertia.iyz != 0.0
                {
                    return bad(format!("link `{}`: inertia must be on the link's axes", child.name));
                }
                let [ox, oy, oz] = joint.origin.xyz.0;
                let [cx, cy, cz] = i.origin.xyz.0;
                let finger_link = FingerLink {
                    parent,
                    joint_origin: Vector3::new(ox, oy, oz),
                    axis,
                    stall_torque_n_m: l.effort,
                    no_load_speed_rad_s: l.velocity,
                    limits_rad: [l.lower, l.upper],
                    mass_kg: i.mass.value,
                    centre_of_mass: Vector3::new(cx, cy, cz),
                    inertia_kg_m2: Vector3::new(i.inertia.ixx, i.inertia.iyy, i.inertia.izz),
                    parts: parts(child)?,
                };
                let positive = |x: f64| x.is_finite() && x > 0.0;
                if !(positive(l.effort)
                    && positive(l.velocity)
                    && positive(i.mass.value)
                    && l.lower < l.upper)
                {
                    return bad(format!(
                        "joint `{name}`: effort, velocity, mass must be > 0 and lower < upper"
                    ));
                }
                links.push(finger_link);
            }
        }
        Ok(Self { palm, links })
    }
}

/// A link's colliders, each named by its [`Surface`].
fn parts(link: &urdf_rs::Link) -> Result<Vec<Part>, HandGeometryError> {
    link.collision
        .iter()
        .map(|c| {
            let name = c.name.as_deref().unwrap_or("");
            let Some(surface) = Surface::from_name(name) else {
                return bad(format!(
                    "link `{}`: collision `{name}` is none of plexiglass, housing, forearm, pad, bracket",
                    link.name
                ));
            };
            if c.origin.rpy.0 != [0.0; 3] {
                return bad(format!("link `{}`: collision `{name}`: origin rpy must be 0 0 0", link.name));
            }
            let shape = match &c.geometry {
                urdf_rs::Geometry::Box { size } => {
                    Shape::Cuboid(Vector3::new(size[0], size[1], size[2]) * 0.5)
                }
                urdf_rs::Geometry::Cylinder { radius, length } => {
                    Shape::Cylinder { radius_m: *radius, half_length_m: 0.5 * length }
                }
                other => {
                    return bad(format!(
                        "link `{}`: collision `{name}`: {other:?} is not a box or cylinder",
                        link.name
                    ));
                }
            };
            let [x, y, z] = c.origin.xyz.0;
            Ok(Part { surface, shape, centre: Vector3::new(x, y, z) })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shipped_hand_is_the_documented_one() {
        let hand = HandGeometry::shipped().unwrap();
        // The palm: a 10 × 10 cm plate 5 mm thick in front of the camera, housing and
        // forearm behind it.
        let plate = hand.palm.iter().find(|p| p.surface == Surface::Plexiglass).unwrap();
        assert_eq!(plate.shape, Shape::Cuboid(Vector3::new(0.05, 0.05, 0.0025)));
        assert_eq!(plate.centre, Vector3::new(0.0, 0.0, 0.0025));
        assert!(hand.palm.iter().any(|p| p.surface == Surface::Housing && p.centre.z < 0.0));
        assert!(hand.palm.iter().any(|p| p.surface == Surface::Forearm && p.centre.z < -0.1));
        assert_eq!(hand.links.len(), SERVOS);
        for f in 0..FINGERS {
            let spread = &hand.links[4 * f];
            // Two fingers on each x edge, 2.5 cm either side of its midpoint; 0–1 face 2–3.
            let (sx, sy) = [(1.0, 1.0), (1.0, -1.0), (-1.0, -1.0), (-1.0, 1.0)][f];
            assert_eq!(spread.parent, None);
            assert!((spread.joint_origin - Vector3::new(0.066 * sx, 0.025 * sy, 0.005)).norm() < 1e-12);
            assert_eq!(spread.axis.into_inner(), Vector3::x());
            // Phalanges 5.0, 4.5, 3.5 cm: each flexion joint sits at the end of the link before.
            for (j, length) in [(1, 0.04), (2, 0.05), (3, 0.045)] {
                let link = &hand.links[4 * f + j];
                assert_eq!(link.parent, Some(4 * f + j - 1));
                assert_eq!(link.joint_origin, Vector3::new(0.0, 0.0, length));
                assert_eq!(link.axis.into_inner(), -Vector3::y());
                assert_eq!((link.stall_torque_n_m, link.no_load_speed_rad_s), (1.5, 6.18));
                // Every phalanx has a 3 mm pad on the side facing the palm's centre.
                let pad = link.parts.iter().find(|p| p.surface == Surface::Pad).unwrap();
                assert!(pad.centre.x * sx < 0.0);
                assert_eq!(pad.shape, Shape::Cuboid(Vector3::new(0.0015, 0.02, pad.centre.z)));
            }
            let distal = hand.links[4 * f + 3].parts[0].shape;
            assert_eq!(distal, Shape::Cuboid(Vector3::new(0.016, 0.02, 0.0175)));
        }
    }

    #[test]
    fn a_hand_the_world_cannot_use_is_refused_by_name() {
        let e = HandGeometry::from_urdf(
            &HAND_URDF.replace("finger2_middle\" type=\"revolute", "finger2_middle\" type=\"prismatic"),
        )
        .unwrap_err();
        assert!(e.0.contains("finger2_middle"), "{e}");
        let e = HandGeometry::from_urdf(&HAND_URDF.replace("name=\"pad\"", "name=\"glove\"")).unwrap_err();
        assert!(e.0.contains("glove"), "{e}");
        let e = HandGeometry::from_urdf(&HAND_URDF.replace("finger3_distal\"", "finger3_tip\"")).unwrap_err();
        assert!(e.0.contains("finger3_distal"), "{e}");
        assert!(HandGeometry::from_urdf("<robot").is_err());
    }
}
