//! The default arm: a Comau Smart-Six, from its modified DH table as published by the DQ
//! Robotics project (docs/design.md §5), on a linear track along world x.
//!
//! Link i = Rx(αᵢ) Tx(aᵢ) Rz(θᵢ + qᵢ) Tz(dᵢ); since Rz and Tz commute, that is the joint
//! origin Rx(αᵢ) Tx(aᵢ) Rz(θᵢ) Tz(dᵢ) followed by the motion Rz(qᵢ). Flange = DH frame 6 ·
//! Rx(π) · Rz(π); the camera (and palm centre) is 0.10 m along the flange's z, turned
//! −90° about it, so that at home the image's down is the floor.

use core::f64::consts::{FRAC_PI_2, PI};

use nalgebra::{Isometry3, Matrix3, Rotation3, SVector, Translation3, UnitQuaternion, Vector3};

use super::{Chain, Joint, JointKind};

/// θ offsets, rad.
const THETA: [f64; 6] = [0.0, -FRAC_PI_2, FRAC_PI_2, 0.0, 0.0, 0.0];
/// d, m.
const D: [f64; 6] = [-0.45, 0.0, 0.0, -0.64707, 0.0, -0.095];
/// a, m.
const A: [f64; 6] = [0.0, 0.150, 0.590, 0.13, 0.0, 0.0];
/// α, rad.
const ALPHA: [f64; 6] = [PI, FRAC_PI_2, PI, -FRAC_PI_2, -FRAC_PI_2, FRAC_PI_2];

/// Camera offset along the flange's z (the palm centre), m.
pub(super) const CAMERA_OFFSET_M: f64 = 0.10;

/// The home pose (track, joints 1–6): flange at (0.80, 0, 1.00) m in the arm's base,
/// approach 30° above horizontal toward the thrower, well conditioned.
pub const HOME: [f64; 7] = [0.0, 0.0, -0.1485, -2.0406, 0.0, -0.8449, 0.0];

fn rx(angle: f64) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::identity(),
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), angle),
    )
}

fn rz(angle: f64) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::identity(),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), angle),
    )
}

fn translation(x: f64, y: f64, z: f64) -> Isometry3<f64> {
    Isometry3::translation(x, y, z)
}

/// The six arm joints in DH order.
fn arm_joints() -> [Joint; 6] {
    core::array::from_fn(|i| Joint {
        origin: rx(ALPHA[i]) * translation(A[i], 0.0, 0.0) * rz(THETA[i]) * translation(0.0, 0.0, D[i]),
        axis: Vector3::z_axis(),
        kind: JointKind::Revolute,
    })
}

/// DH frame 6 → flange.
fn flange() -> Isometry3<f64> {
    rx(PI) * rz(PI)
}

/// The Smart-Six alone, in its own base frame B, to the flange.
pub fn smart_six_arm() -> Chain<6> {
    Chain { base: Isometry3::identity(), joints: arm_joints(), tool: flange() }
}

/// Track (joint 0, along world x) + Smart-Six, world frame (docs/design.md §2: x along the
/// track, y up, z toward the thrower), to the camera. The arm's base B sits on the
/// carriage with x_B = z_W, y_B = x_W, z_B = y_W.
pub fn smart_six_on_track() -> Chain<7> {
    smart_six_on_track_with_camera(CAMERA_OFFSET_M)
}

/// As [`smart_six_on_track`], with the camera `camera_offset_m` along the flange's z.
pub(super) fn smart_six_on_track_with_camera(camera_offset_m: f64) -> Chain<7> {
    let mount =
        Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[Vector3::z(), Vector3::x(), Vector3::y()]));
    let mount = Isometry3::from_parts(Translation3::identity(), UnitQuaternion::from_rotation_matrix(&mount));
    let arm = arm_joints();
    let mut joints =
        [Joint { origin: Isometry3::identity(), axis: Vector3::x_axis(), kind: JointKind::Prismatic }; 7];
    for (i, joint) in arm.iter().enumerate() {
        joints[i + 1] = *joint;
    }
    // The fixed mount folds into the first arm joint's origin (as URDF fixed joints do).
    joints[1].origin = mount * joints[1].origin;
    let camera = flange() * translation(0.0, 0.0, camera_offset_m) * rz(-FRAC_PI_2);
    Chain { base: Isometry3::identity(), joints, tool: camera }
}

/// The home pose as a joint vector.
pub fn home() -> SVector<f64, 7> {
    SVector::from_column_slice(&HOME)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix4, SMatrix};

    /// Independent reference: the DH product written out as 4×4 matrices.
    fn dh_reference(q: &[f64; 6]) -> Matrix4<f64> {
        let mut t = Matrix4::<f64>::identity();
        for i in 0..6 {
            let (ca, sa) = (ALPHA[i].cos(), ALPHA[i].sin());
            let th = THETA[i] + q[i];
            let (ct, st) = (th.cos(), th.sin());
            // Rx(α) Tx(a) Rz(θ) Tz(d), multiplied out (Craig's modified DH).
            #[rustfmt::skip]
            let link = Matrix4::new(
                ct, -st, 0.0, A[i],
                st * ca, ct * ca, -sa, -sa * D[i],
                st * sa, ct * sa, ca, ca * D[i],
                0.0, 0.0, 0.0, 1.0,
            );
            t *= link;
        }
        // Flange: Rx(π) Rz(π) = diag(−1, 1, −1).
        t * Matrix4::from_diagonal(&nalgebra::Vector4::new(-1.0, 1.0, -1.0, 1.0))
    }

    #[test]
    fn flange_poses_match_the_published_ones_and_an_independent_dh_product() {
        let arm = smart_six_arm();
        let at = |q: [f64; 6]| arm.tool_pose(&SVector::from_column_slice(&q));
        // docs/design.md §5: straight up at q = 0; home.
        assert!((at([0.0; 6]).translation.vector - Vector3::new(0.02, 0.0, 1.782)).norm() < 1e-3);
        let home6 = [HOME[1], HOME[2], HOME[3], HOME[4], HOME[5], HOME[6]];
        assert!(
            (at(home6).translation.vector - Vector3::new(0.80, 0.0, 1.00)).norm() < 2e-3,
            "{}",
            at(home6).translation.vector
        );
        for q in [
            [0.0; 6],
            home6,
            [0.3, -0.5, -1.2, 0.7, -0.4, 1.1],
            [-1.0, 0.4, -2.5, -2.0, 1.5, -3.0],
            [2.5, 1.2, -0.3, 3.0, -2.0, 0.5],
        ] {
            let got = at(q).to_homogeneous();
            let want = dh_reference(&q);
            assert!((got - want).norm() < 1e-12, "q = {q:?}");
        }
    }

    #[test]
    fn home_looks_toward_the_thrower_with_image_down_to_the_floor() {
        let cam = smart_six_on_track().tool_pose(&home());
        let r = cam.rotation.to_rotation_matrix();
        let (x_img, y_img, z_opt) = (
            r.matrix().column(0).into_owned(),
            r.matrix().column(1).into_owned(),
            r.matrix().column(2).into_owned(),
        );
        // Optical axis 30° above horizontal toward +z_W (the thrower).
        assert!((z_opt.y - 0.5).abs() < 0.02 && z_opt.z > 0.85, "{z_opt}");
        // Image down toward the floor, image right toward world −x.
        assert!(y_img.y < -0.8 && x_img.x < -0.99, "x {x_img} y {y_img}");
    }

    #[test]
    fn the_jacobian_is_the_derivative_of_forward_kinematics() {
        let chain = smart_six_on_track();
        let q = home() + SVector::<f64, 7>::from_column_slice(&[0.2, 0.3, -0.2, 0.1, 0.5, -0.3, 0.7]);
        let j = chain.jacobian(&q);
        let h = 1e-6;
        for k in 0..7 {
            let (mut a, mut b) = (q, q);
            a[k] += h;
            b[k] -= h;
            let (ta, tb) = (chain.tool_pose(&a), chain.tool_pose(&b));
            let dp = (ta.translation.vector - tb.translation.vector) / (2.0 * h);
            // ω from the rotation difference: R_a R_bᵀ ≈ exp([2h ω]×).
            let dr = (ta.rotation * tb.rotation.inverse()).scaled_axis() / (2.0 * h);
            let mut fd = SMatrix::<f64, 6, 1>::zeros();
            fd.fixed_rows_mut::<3>(0).copy_from(&dp);
            fd.fixed_rows_mut::<3>(3).copy_from(&dr);
            assert!(
                (fd - j.column(k)).amax() < 1e-7,
                "column {k}: {} vs {}",
                fd.transpose(),
                j.column(k).transpose()
            );
        }
    }

    #[test]
    fn null_space_motion_leaves_the_camera_still() {
        let chain = smart_six_on_track();
        let q = home();
        let j = chain.jacobian(&q);
        let (pinv, sigma_min) = crate::linalg::damped_pseudo_inverse(&j, 1e-3, 0.05, 60).unwrap();
        assert!(sigma_min > 0.1, "home is well conditioned: σ_min {sigma_min}");
        let n = SMatrix::<f64, 7, 7>::identity() - pinv * j;
        let qdot = n * SVector::<f64, 7>::from_column_slice(&[1.0, -0.5, 0.3, 0.2, -0.7, 0.4, 0.9]);
        assert!(qdot.norm() > 1e-3, "there is a null space (7 joints, 6 dof)");
        assert!((j * qdot).amax() <= 1e-9, "{}", (j * qdot).transpose());
    }

    #[test]
    fn near_a_singularity_null_space_motion_stays_within_the_damping_tolerance() {
        use crate::robot::{DAMPING_THRESHOLD, MAX_DAMPING};
        let chain = smart_six_on_track();
        // Close to straight up (q = 0 is singular).
        let q = SVector::<f64, 7>::from_column_slice(&[0.0, 0.0, 0.02, -0.01, 0.0, 0.03, 0.0]);
        let j = chain.jacobian(&q);
        let (pinv, sigma_min) =
            crate::linalg::damped_pseudo_inverse(&j, DAMPING_THRESHOLD, MAX_DAMPING, 60).unwrap();
        assert!(sigma_min < DAMPING_THRESHOLD, "damped here: σ_min {sigma_min}");
        // J N = U diag(σ λ²/(σ² + λ²)) Vᵀ: the camera moves by at most λ/2 ≤ λ_max/2 per
        // unit of null-space joint velocity.
        let n = SMatrix::<f64, 7, 7>::identity() - pinv * j;
        for x in [
            [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            [0.3, -0.5, 0.2, 0.9, -0.1, 0.4, 0.6],
            [0.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0],
        ] {
            let x = SVector::<f64, 7>::from_column_slice(&x);
            assert!((j * n * x).norm() <= 0.5 * MAX_DAMPING * x.norm() + 1e-12);
        }
    }
}
