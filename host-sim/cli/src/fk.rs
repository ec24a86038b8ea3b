//! `eyecatch fk`: forward kinematics of the default arm, or of a user's arm from a TOML
//! robot file or a URDF ([`host_sim::files::robot_file`]), as JSON.

use std::io::Write;
use std::path::PathBuf;

use firmware::robot::{smart_six_arm, smart_six_on_track};
use nalgebra::{Isometry3, SVector};
use serde::Serialize;

use crate::error::CliError;
use crate::output::write_json_line;

/// A pose: position, rotation matrix (rows), unit quaternion (w, x, y, z).
#[derive(Debug, PartialEq, Serialize)]
pub struct PoseJson {
    /// m.
    pub position: [f64; 3],
    /// Rows of the rotation matrix.
    pub rotation: [[f64; 3]; 3],
    /// w, x, y, z.
    pub quaternion: [f64; 4],
}

impl From<&Isometry3<f64>> for PoseJson {
    fn from(pose: &Isometry3<f64>) -> Self {
        let r = pose.rotation.to_rotation_matrix();
        let q = pose.rotation.coords;
        Self {
            position: pose.translation.vector.into(),
            rotation: [0, 1, 2].map(|i| [0, 1, 2].map(|j| r[(i, j)])),
            quaternion: [q.w, q.x, q.y, q.z],
        }
    }
}

/// Which arm `eyecatch fk` moves.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Arm {
    /// The Smart-Six: alone (`--base`) or on its track with the camera.
    Default {
        /// The arm alone, to the flange.
        base: bool,
    },
    /// `--robot FILE.toml`.
    Robot(PathBuf),
    /// `--urdf FILE.urdf --tip LINK`.
    Urdf {
        /// The URDF.
        path: PathBuf,
        /// The chain's last link.
        tip: String,
    },
}

/// Prints the pose of `arm`'s tool at `q`.
pub fn run(arm: &Arm, q: &[f64], out: &mut impl Write) -> Result<(), CliError> {
    let chain = match arm {
        Arm::Default { base } => return run_default(*base, q, out),
        Arm::Robot(path) => host_sim::files::robot_file::load_robot_toml(path)?,
        Arm::Urdf { path, tip } => host_sim::files::robot_file::load_urdf(path, tip)?,
    };
    let pose = chain.tool_pose(q).map_err(|expected| CliError::JointCount { given: q.len(), expected })?;
    write_json_line(out, &PoseJson::from(&pose)).map_err(CliError::Stdout)
}

/// `--base --q q1..q6`: the flange in the arm's base frame; `--q q0..q6`: the camera in
/// the world frame.
pub fn run_default(base: bool, q: &[f64], out: &mut impl Write) -> Result<(), CliError> {
    let pose = match (base, q.len()) {
        (true, 6) => smart_six_arm().tool_pose(&SVector::<f64, 6>::from_column_slice(q)),
        (false, 7) => smart_six_on_track().tool_pose(&SVector::<f64, 7>::from_column_slice(q)),
        (true, n) => return Err(CliError::JointCount { given: n, expected: 6 }),
        (false, n) => return Err(CliError::JointCount { given: n, expected: 7 }),
    };
    write_json_line(out, &PoseJson::from(&pose)).map_err(CliError::Stdout)
}

/// Joint values from the command line.
#[derive(Clone, Debug, PartialEq)]
pub struct JointValues(pub Vec<f64>);

/// Parses `q1,q2,...` (radians; the track in metres).
pub fn parse_joints(text: &str) -> Result<JointValues, String> {
    text.split(',')
        .map(|s| {
            let x: f64 = s.trim().parse().map_err(|_| format!("not a number: {s:?}"))?;
            if x.is_finite() { Ok(x) } else { Err(format!("not finite: {s:?}")) }
        })
        .collect::<Result<_, _>>()
        .map(JointValues)
}
