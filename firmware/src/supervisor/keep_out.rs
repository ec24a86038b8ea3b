//! Keep-out boxes: axis-aligned boxes of the world frame (x along the track, y up, z
//! toward the thrower; metres) that the hand and the elbow must not enter, such as the
//! floor, the robot's own base and the thrower's zone. The hand is a sphere about the palm
//! centre (the tool frame) of [`SupervisorConfig::hand_radius_m`]; the elbow is the origin
//! of joint 3's frame ([`ELBOW_FRAME`]). A sphere is inside a box when the distance from
//! its centre to the box is below its radius, a point when it lies in the closed box.
//!
//! [`SupervisorConfig::hand_radius_m`]: super::SupervisorConfig::hand_radius_m

use core::fmt;

use nalgebra::{Isometry3, SVector, Vector3};
use serde::de::{self, Deserializer, SeqAccess, Visitor};
use serde::ser::{SerializeSeq, Serializer};
use serde::{Deserialize, Serialize};

use crate::config::{ConfigError, require};
use crate::robot::Chain;

/// The most boxes a config holds.
pub const MAX_KEEP_OUT: usize = 8;

/// The frame whose origin is the elbow, in [`Chain::frames`] of the track + Smart-Six
/// chain: joint 3 (the arm's second pitch joint, 0 being the track), at the upper arm's
/// far end, 0.59 m from the shoulder.
pub const ELBOW_FRAME: usize = 3;

/// Corners farther from the world origin than this are a unit mistake, not a cell, m.
const MAX_COORDINATE_M: f64 = 50.0;

/// One box, world frame, m.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct KeepOutBox {
    /// The lowest corner.
    #[serde(deserialize_with = "crate::config::exact::array")]
    pub min: [f64; 3],
    /// The highest corner.
    #[serde(deserialize_with = "crate::config::exact::array")]
    pub max: [f64; 3],
}

impl KeepOutBox {
    /// Fills the unused places of a [`KeepOut`]; never checked.
    const UNUSED: Self = Self { min: [0.0; 3], max: [0.0; 3] };

    /// The distance from `p` to the box, 0 inside it. A coordinate that is not finite
    /// gives 0 (`f64::max` drops NaN): such a point counts as inside.
    pub fn distance(&self, p: &Vector3<f64>) -> f64 {
        let d = Vector3::from_fn(|i, _| (self.min[i] - p[i]).max(p[i] - self.max[i]).max(0.0));
        d.norm()
    }

    /// Whether the sphere of `radius_m` about `centre` enters the box (radius 0: the point
    /// lies in the closed box).
    pub fn touches(&self, centre: &Vector3<f64>, radius_m: f64) -> bool {
        let d = self.distance(centre);
        d < radius_m || d == 0.0
    }

    fn is_valid(&self) -> bool {
        let in_cell = |x: f64| x.is_finite() && libm::fabs(x) <= MAX_COORDINATE_M;
        (0..3).all(|i| in_cell(self.min[i]) && in_cell(self.max[i]) && self.min[i] < self.max[i])
    }
}

/// Which point of the arm entered a box.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum ArmPoint {
    /// The hand's sphere about the palm centre.
    Hand,
    /// The elbow ([`ELBOW_FRAME`]).
    Elbow,
}

/// At most [`MAX_KEEP_OUT`] boxes: a fixed array and a count, so that the config stays
/// `Copy`. Written as a sequence (`[[supervisor.keep_out]]` tables in TOML).
#[derive(Clone, Copy, Debug)]
pub struct KeepOut {
    boxes: [KeepOutBox; MAX_KEEP_OUT],
    len: usize,
}

impl KeepOut {
    /// No boxes.
    pub const NONE: Self = Self { boxes: [KeepOutBox::UNUSED; MAX_KEEP_OUT], len: 0 };

    /// The boxes of `boxes`; `None` if there are more than [`MAX_KEEP_OUT`].
    pub const fn from_slice(boxes: &[KeepOutBox]) -> Option<Self> {
        if boxes.len() > MAX_KEEP_OUT {
            return None;
        }
        let mut out = Self::NONE;
        while out.len < boxes.len() {
            out.boxes[out.len] = boxes[out.len];
            out.len += 1;
        }
        Some(out)
    }

    /// The boxes, in the order given (a fault names a box by its index here).
    pub fn boxes(&self) -> &[KeepOutBox] {
        &self.boxes[..self.len]
    }

    /// Checks every box.
    pub fn validate(&self) -> Result<(), ConfigError> {
        require(
            self.boxes().iter().all(KeepOutBox::is_valid),
            "supervisor.keep_out",
            "each box's min and max must be finite, within ±50 m, and min < max on every axis",
        )
    }

    /// The first box the hand (a sphere of `hand_radius_m` about the tool origin) or the
    /// elbow enters with the chain at `frames` ([`Chain::frames`]), and which.
    pub fn entered<const N: usize>(
        &self,
        frames: &([Isometry3<f64>; N], Isometry3<f64>),
        hand_radius_m: f64,
    ) -> Option<(u8, ArmPoint)> {
        let hand = frames.1.translation.vector;
        let elbow = frames.0.get(ELBOW_FRAME).map(|f| f.translation.vector);
        self.boxes().iter().zip(0u8..).find_map(|(b, zone)| {
            if b.touches(&hand, hand_radius_m) {
                Some((zone, ArmPoint::Hand))
            } else {
                elbow.filter(|e| b.touches(e, 0.0)).map(|_| (zone, ArmPoint::Elbow))
            }
        })
    }

    /// [`KeepOut::entered`] at the joints `q`; no forward kinematics without boxes.
    pub fn entered_at<const N: usize>(
        &self,
        chain: &Chain<N>,
        q: &SVector<f64, N>,
        hand_radius_m: f64,
    ) -> Option<(u8, ArmPoint)> {
        if self.len == 0 {
            return None;
        }
        self.entered(&chain.frames(q), hand_radius_m)
    }
}

impl Default for KeepOut {
    /// The simulated cell's fixed obstacles (docs/configuration.md): the floor (world
    /// y = 0) up to 5 cm above it, and the robot's base, 0.60 m square about joint 1's axis
    /// up to 0.30 m (the shoulder is at 0.45 m), over the track's whole travel (±1 m along
    /// x). The lowest default catches follow through 10 cm from it with the hand's sphere.
    fn default() -> Self {
        const FLOOR: KeepOutBox = KeepOutBox { min: [-10.0, -1.0, -10.0], max: [10.0, 0.05, 10.0] };
        const BASE: KeepOutBox = KeepOutBox { min: [-1.3, -1.0, -0.3], max: [1.3, 0.30, 0.3] };
        let mut boxes = [KeepOutBox::UNUSED; MAX_KEEP_OUT];
        (boxes[0], boxes[1]) = (FLOOR, BASE);
        Self { boxes, len: 2 }
    }
}

impl PartialEq for KeepOut {
    /// The boxes in use (the unused places are never read).
    fn eq(&self, other: &Self) -> bool {
        self.boxes() == other.boxes()
    }
}

impl Serialize for KeepOut {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let mut seq = serializer.serialize_seq(Some(self.len))?;
        for b in self.boxes() {
            seq.serialize_element(b)?;
        }
        seq.end()
    }
}

impl<'de> Deserialize<'de> for KeepOut {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        deserializer.deserialize_seq(KeepOutVisitor)
    }
}

struct KeepOutVisitor;

impl<'de> Visitor<'de> for KeepOutVisitor {
    type Value = KeepOut;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "a sequence of at most {MAX_KEEP_OUT} keep-out boxes")
    }

    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<KeepOut, A::Error> {
        let mut out = KeepOut::NONE;
        // Reads at most one past the capacity: the loop is bounded whatever the input.
        while let Some(b) = seq.next_element::<KeepOutBox>()? {
            if out.len == MAX_KEEP_OUT {
                return Err(de::Error::custom(format_args!(
                    "supervisor.keep_out: more than {MAX_KEEP_OUT} boxes (the most a config holds)"
                )));
            }
            out.boxes[out.len] = b;
            out.len += 1;
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const UNIT: KeepOutBox = KeepOutBox { min: [0.0, 0.0, 0.0], max: [1.0, 2.0, 3.0] };

    #[test]
    fn the_distance_to_a_box_is_zero_inside_and_euclidean_to_its_faces_edges_and_corners() {
        let d = |x: f64, y: f64, z: f64| UNIT.distance(&Vector3::new(x, y, z));
        // Inside and on the surface.
        assert_eq!((d(0.5, 1.0, 1.5), d(0.0, 2.0, 3.0), d(1.0, 0.3, 0.0)), (0.0, 0.0, 0.0));
        // Off a face: that axis alone (0.5 beyond x = 1; 0.25 below y = 0; 4 beyond z = 3).
        assert_eq!((d(1.5, 1.0, 1.5), d(0.5, -0.25, 1.5), d(0.5, 1.0, 7.0)), (0.5, 0.25, 4.0));
        // Off an edge (x = 1, y = 2): the 3-4-5 triangle in the xy plane.
        assert!((d(1.3, 2.4, 1.0) - 0.5).abs() < 1e-15);
        // Off a corner (0, 0, 0): √(1 + 4 + 4) = 3.
        assert!((d(-1.0, -2.0, -2.0) - 3.0).abs() < 1e-15);
        // Off the opposite corner (1, 2, 3): √(4 + 9 + 36) = 7.
        assert!((d(3.0, 5.0, 9.0) - 7.0).abs() < 1e-15);
    }

    #[test]
    fn a_sphere_enters_when_nearer_than_its_radius_and_a_point_when_in_the_closed_box() {
        let corner = Vector3::new(-1.0, -2.0, -2.0); // 3 from the box
        assert!(UNIT.touches(&corner, 3.0 + 1e-9) && !UNIT.touches(&corner, 3.0));
        assert!(UNIT.touches(&Vector3::new(1.0, 1.0, 1.0), 0.0), "a point on a face is in");
        assert!(!UNIT.touches(&Vector3::new(1.0 + 1e-12, 1.0, 1.0), 0.0));
        assert!(UNIT.touches(&Vector3::new(f64::NAN, 1.0, 1.0), 0.0), "not finite: inside");
    }

    #[test]
    fn the_elbow_is_joint_3s_origin_at_the_far_end_of_the_upper_arm() {
        // Arm straight up, at the track's middle: joint 1's axis is world y; the shoulder
        // (joint 2) 0.45 m up and 0.15 m toward the thrower; the 0.59 m upper arm upright.
        let chain = crate::robot::smart_six_on_track();
        let (frames, _) = chain.frames(&SVector::zeros());
        let elbow = frames[ELBOW_FRAME].translation.vector;
        assert!((elbow - Vector3::new(0.0, 0.45 + 0.59, 0.15)).norm() < 1e-12, "{elbow}");
        // A box around it alone is entered by the elbow, one further up by the hand.
        let around = |p: Vector3<f64>| KeepOutBox {
            min: [p.x - 0.01, p.y - 0.01, p.z - 0.01],
            max: [p.x + 0.01, p.y + 0.01, p.z + 0.01],
        };
        let hand = chain.tool_pose(&SVector::zeros()).translation.vector;
        let zones = KeepOut::from_slice(&[around(hand), around(elbow)]).unwrap();
        let at_zero = chain.frames(&SVector::zeros());
        assert_eq!(zones.entered(&at_zero, 0.15), Some((0, ArmPoint::Hand)));
        let elbow_only = KeepOut::from_slice(&[around(elbow)]).unwrap();
        assert_eq!(elbow_only.entered(&at_zero, 0.15), Some((0, ArmPoint::Elbow)));
        assert_eq!(KeepOut::NONE.entered_at(&chain, &SVector::zeros(), 0.15), None);
    }

    #[test]
    fn boxes_must_be_finite_ordered_and_near_the_cell() {
        let list = |b: KeepOutBox| KeepOut::from_slice(&[UNIT, b]).unwrap().validate();
        assert_eq!(list(UNIT), Ok(()));
        let bad = [
            KeepOutBox { min: [0.0, 2.0, 0.0], ..UNIT },
            KeepOutBox { max: [1.0, 2.0, f64::NAN], ..UNIT },
            KeepOutBox { max: [50.5, 2.0, 3.0], ..UNIT },
            KeepOutBox { min: [f64::NEG_INFINITY, 0.0, 0.0], ..UNIT },
        ];
        for b in bad {
            assert_eq!(list(b).map_err(|e| e.field), Err("supervisor.keep_out"), "{b:?}");
        }
        assert!(KeepOut::from_slice(&[UNIT; MAX_KEEP_OUT]).is_some());
        assert!(KeepOut::from_slice(&[UNIT; MAX_KEEP_OUT + 1]).is_none());
    }
}
