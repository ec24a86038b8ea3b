//! A serial chain in URDF/KDL form: each joint a fixed origin transform from its parent
//! frame, then a motion about (revolute) or along (prismatic) a unit axis of that origin
//! frame; the chain's `base` places it in the world and its `tool` is fixed to the last
//! joint. DH tables and URDF files both convert into this form.

use nalgebra::{Isometry3, SMatrix, SVector, Translation3, Unit, UnitQuaternion, Vector3};

/// How a joint moves.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JointKind {
    /// Rotation by q radians about the axis.
    Revolute,
    /// Translation by q metres along the axis.
    Prismatic,
}

/// One joint.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Joint {
    /// Parent frame → joint frame at q = 0.
    pub origin: Isometry3<f64>,
    /// Axis in the joint frame.
    pub axis: Unit<Vector3<f64>>,
    /// Revolute or prismatic.
    pub kind: JointKind,
}

impl Joint {
    /// The joint's own motion at q.
    fn motion(&self, q: f64) -> Isometry3<f64> {
        match self.kind {
            JointKind::Revolute => Isometry3::from_parts(
                Translation3::identity(),
                UnitQuaternion::from_axis_angle(&self.axis, q),
            ),
            JointKind::Prismatic => Isometry3::from_parts(
                Translation3::from(self.axis.into_inner() * q),
                UnitQuaternion::identity(),
            ),
        }
    }
}

/// A serial chain of `N` joints.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Chain<const N: usize> {
    /// World → the first joint's parent frame.
    pub base: Isometry3<f64>,
    /// The joints, base to tip.
    pub joints: [Joint; N],
    /// Last joint frame → the tool (the camera, or the flange).
    pub tool: Isometry3<f64>,
}

impl<const N: usize> Chain<N> {
    /// World poses of every joint frame (after its motion) and of the tool.
    pub fn frames(&self, q: &SVector<f64, N>) -> ([Isometry3<f64>; N], Isometry3<f64>) {
        let mut t = self.base;
        let mut frames = [Isometry3::identity(); N];
        for (i, joint) in self.joints.iter().enumerate() {
            t = t * joint.origin * joint.motion(q[i]);
            frames[i] = t;
        }
        (frames, t * self.tool)
    }

    /// World pose of the tool.
    pub fn tool_pose(&self, q: &SVector<f64, N>) -> Isometry3<f64> {
        self.frames(q).1
    }

    /// The geometric Jacobian of the tool origin in the world frame: [ṗ; ω] = J q̇, with
    /// columns zᵢ × (p − oᵢ) over zᵢ for a revolute joint and zᵢ over 0 for a prismatic
    /// one (zᵢ its world axis, oᵢ a point on it).
    pub fn jacobian(&self, q: &SVector<f64, N>) -> SMatrix<f64, 6, N> {
        let (frames, tool) = self.frames(q);
        let p = tool.translation.vector;
        let mut j = SMatrix::<f64, 6, N>::zeros();
        for (i, (joint, frame)) in self.joints.iter().zip(frames.iter()).enumerate() {
            // The axis is fixed by the joint's own motion: the frame after it has it too.
            let z = frame.rotation * joint.axis.into_inner();
            let o = frame.translation.vector;
            let (v, w) = match joint.kind {
                JointKind::Revolute => (z.cross(&(p - o)), z),
                JointKind::Prismatic => (z, Vector3::zeros()),
            };
            j.fixed_view_mut::<3, 1>(0, i).copy_from(&v);
            j.fixed_view_mut::<3, 1>(3, i).copy_from(&w);
        }
        j
    }
}
