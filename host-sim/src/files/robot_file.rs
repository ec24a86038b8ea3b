//! User arms for `eyecatch fk`: a serial chain from a TOML robot file or from the path
//! root → tip of a URDF, in the firmware's [`Chain`] form.
//!
//! Poses are `xyz` (m) and `rpy` (rad) as in URDF: fixed-axis roll, pitch, yaw, that is
//! R = Rz(yaw) Ry(pitch) Rx(roll). A TOML robot file:
//!
//! ```toml
//! base = { xyz = [0, 0, 0], rpy = [0, 0, 0] }   # optional, default identity
//! tool = { xyz = [0, 0, 0.1], rpy = [0, 0, 0] } # optional, default identity
//! [[joint]]
//! name = "j1"          # optional, for messages
//! type = "revolute"    # or "prismatic"
//! xyz = [0, 0, 0.3]    # origin from the parent frame (optional, default 0)
//! rpy = [0, 0, 0]      # (optional, default 0)
//! axis = [0, 0, 1]     # in the joint frame; normalised
//! ```

use std::collections::HashMap;
use std::fmt;
use std::path::Path;

use firmware::robot::{Chain, Joint, JointKind};
use nalgebra::{Isometry3, SVector, Translation3, Unit, UnitQuaternion, Vector3};
use serde::Deserialize;
use toml::Spanned;

/// The most movable joints a user chain may have (the chain's joint count is a const
/// generic, so each supported count is compiled in).
pub const MAX_JOINTS: usize = 8;

/// A serial chain whose joint count is known only at run time.
#[derive(Clone, Debug, PartialEq)]
pub struct RobotChain {
    /// World → the first joint's parent frame.
    pub base: Isometry3<f64>,
    /// The movable joints, base to tip (1 to [`MAX_JOINTS`]).
    pub joints: Vec<Joint>,
    /// Last joint frame → the tool.
    pub tool: Isometry3<f64>,
}

impl RobotChain {
    /// The chain as the firmware's `Chain<N>`, if it has `N` joints.
    pub fn chain<const N: usize>(&self) -> Option<Chain<N>> {
        let joints: [Joint; N] = self.joints.as_slice().try_into().ok()?;
        Some(Chain { base: self.base, joints, tool: self.tool })
    }

    /// The tool's world pose at `q`; `Err(expected)` if `q` does not have one value per
    /// joint.
    pub fn tool_pose(&self, q: &[f64]) -> Result<Isometry3<f64>, usize> {
        let n = self.joints.len();
        if q.len() != n {
            return Err(n);
        }
        macro_rules! dispatch {
            ($($n:literal)*) => {
                match n {
                    $($n => self.chain::<$n>().map(|c| c.tool_pose(&SVector::<f64, $n>::from_column_slice(q))),)*
                    _ => None,
                }
            };
        }
        dispatch!(1 2 3 4 5 6 7 8).ok_or(n)
    }
}

/// `xyz` + `rpy` (URDF convention) as an isometry.
pub fn pose_from_xyz_rpy(xyz: [f64; 3], rpy: [f64; 3]) -> Isometry3<f64> {
    let r = |axis: Unit<Vector3<f64>>, angle: f64| UnitQuaternion::from_axis_angle(&axis, angle);
    let rotation = r(Vector3::z_axis(), rpy[2]) * r(Vector3::y_axis(), rpy[1]) * r(Vector3::x_axis(), rpy[0]);
    Isometry3::from_parts(Translation3::new(xyz[0], xyz[1], xyz[2]), rotation)
}

/// What is wrong with a robot file.
#[derive(Debug)]
pub enum ChainFileErrorKind {
    /// The file could not be read.
    Read(std::io::Error),
    /// Not TOML, or not the robot file's keys and types (toml's message has line and column).
    Toml(toml::de::Error),
    /// Not a URDF urdf-rs can read.
    Urdf(urdf_rs::UrdfError),
    /// A value that makes no chain.
    Invalid {
        /// Line and column in the file, where known.
        at: Option<(usize, usize)>,
        /// The key or element (`joint #2 ("j2") axis`, `joint "elbow"`).
        key: String,
        /// What is wrong with it.
        problem: String,
    },
}

/// A bad robot file: `FILE: problem`.
pub type ChainFileError = crate::files::FileError<ChainFileErrorKind>;

impl fmt::Display for ChainFileErrorKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Read(e) => write!(f, "cannot read: {e}"),
            // toml's message spans lines and ends with a newline of its own.
            Self::Toml(e) => write!(f, "{}", e.to_string().trim_end()),
            Self::Urdf(e) => write!(f, "not a readable URDF: {e}"),
            Self::Invalid { at: Some((line, column)), key, problem } => {
                write!(f, "line {line}, column {column}: {key}: {problem}")
            }
            Self::Invalid { at: None, key, problem } => write!(f, "{key}: {problem}"),
        }
    }
}

fn invalid(
    at: Option<(usize, usize)>,
    key: impl Into<String>,
    problem: impl Into<String>,
) -> ChainFileErrorKind {
    ChainFileErrorKind::Invalid { at, key: key.into(), problem: problem.into() }
}

/// 1-based line and column of byte `offset` in `text`.
fn line_column(text: &str, offset: usize) -> (usize, usize) {
    let before = text.get(..offset).unwrap_or(text);
    let line = before.matches('\n').count() + 1;
    let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, column)
}

/// The joint count must be one the CLI can run.
fn check_count(n: usize) -> Result<(), ChainFileErrorKind> {
    if (1..=MAX_JOINTS).contains(&n) {
        Ok(())
    } else {
        Err(invalid(None, "joints", format!("{n} movable joints; 1 to {MAX_JOINTS} are supported")))
    }
}

/// A unit axis, or why not.
fn unit_axis(axis: [f64; 3]) -> Result<Unit<Vector3<f64>>, String> {
    if !axis.iter().all(|x| x.is_finite()) {
        return Err(format!("not finite: {axis:?}"));
    }
    Unit::try_new(Vector3::from(axis), 1e-12).ok_or_else(|| format!("the axis {axis:?} is zero"))
}

// ---- TOML ----

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct PoseToml {
    xyz: Option<Spanned<[f64; 3]>>,
    rpy: Option<Spanned<[f64; 3]>>,
}

#[derive(Debug, Deserialize)]
#[serde(rename_all = "lowercase")]
enum KindToml {
    Revolute,
    Prismatic,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct JointToml {
    name: Option<String>,
    #[serde(rename = "type")]
    kind: KindToml,
    xyz: Option<Spanned<[f64; 3]>>,
    rpy: Option<Spanned<[f64; 3]>>,
    axis: Spanned<[f64; 3]>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RobotToml {
    base: Option<PoseToml>,
    tool: Option<PoseToml>,
    #[serde(default)]
    joint: Vec<Spanned<JointToml>>,
}

/// A finite `[x, y, z]` (zeros if absent), or an error at its place in `text`.
fn finite(text: &str, value: Option<&Spanned<[f64; 3]>>, key: &str) -> Result<[f64; 3], ChainFileErrorKind> {
    match value {
        None => Ok([0.0; 3]),
        Some(v) if v.get_ref().iter().all(|x| x.is_finite()) => Ok(*v.get_ref()),
        Some(v) => Err(invalid(
            Some(line_column(text, v.span().start)),
            key,
            format!("not finite: {:?}", v.get_ref()),
        )),
    }
}

fn pose_toml(text: &str, pose: Option<&PoseToml>, key: &str) -> Result<Isometry3<f64>, ChainFileErrorKind> {
    let Some(pose) = pose else { return Ok(Isometry3::identity()) };
    let xyz = finite(text, pose.xyz.as_ref(), &format!("{key}.xyz"))?;
    let rpy = finite(text, pose.rpy.as_ref(), &format!("{key}.rpy"))?;
    Ok(pose_from_xyz_rpy(xyz, rpy))
}

/// Parses robot-file TOML text.
pub fn parse_robot_toml(text: &str) -> Result<RobotChain, ChainFileErrorKind> {
    let file: RobotToml = toml::from_str(text).map_err(ChainFileErrorKind::Toml)?;
    let base = pose_toml(text, file.base.as_ref(), "base")?;
    let tool = pose_toml(text, file.tool.as_ref(), "tool")?;
    let mut joints = Vec::with_capacity(file.joint.len());
    for (i, spanned) in file.joint.iter().enumerate() {
        let joint = spanned.get_ref();
        let key = match &joint.name {
            Some(name) => format!("joint #{} ({name:?})", i + 1),
            None => format!("joint #{}", i + 1),
        };
        let xyz = finite(text, joint.xyz.as_ref(), &format!("{key} xyz"))?;
        let rpy = finite(text, joint.rpy.as_ref(), &format!("{key} rpy"))?;
        let axis = unit_axis(*joint.axis.get_ref()).map_err(|problem| {
            invalid(Some(line_column(text, joint.axis.span().start)), format!("{key} axis"), problem)
        })?;
        let kind = match joint.kind {
            KindToml::Revolute => JointKind::Revolute,
            KindToml::Prismatic => JointKind::Prismatic,
        };
        joints.push(Joint { origin: pose_from_xyz_rpy(xyz, rpy), axis, kind });
    }
    check_count(joints.len())?;
    Ok(RobotChain { base, joints, tool })
}

/// Reads a TOML robot file.
pub fn load_robot_toml(path: &Path) -> Result<RobotChain, ChainFileError> {
    let error = |kind| ChainFileError { path: path.to_path_buf(), kind };
    let text = std::fs::read_to_string(path).map_err(|e| error(ChainFileErrorKind::Read(e)))?;
    parse_robot_toml(&text).map_err(error)
}

// ---- URDF ----

fn urdf_pose(joint: &urdf_rs::Joint) -> Result<Isometry3<f64>, ChainFileErrorKind> {
    let (xyz, rpy) = (joint.origin.xyz.0, joint.origin.rpy.0);
    if xyz.iter().chain(rpy.iter()).all(|x| x.is_finite()) {
        Ok(pose_from_xyz_rpy(xyz, rpy))
    } else {
        Err(invalid(None, format!("joint {:?} origin", joint.name), "not finite"))
    }
}

/// The serial chain of a parsed URDF from its root link to `tip`: fixed joints are folded
/// into the next movable joint's origin (or into the tool after the last one).
pub fn chain_from_urdf(robot: &urdf_rs::Robot, tip: &str) -> Result<RobotChain, ChainFileErrorKind> {
    if !robot.links.iter().any(|l| l.name == tip) {
        return Err(invalid(None, format!("link {tip:?}"), "no such link"));
    }
    let mut parent_joint: HashMap<&str, &urdf_rs::Joint> = HashMap::new();
    for joint in &robot.joints {
        if let Some(other) = parent_joint.insert(joint.child.link.as_str(), joint) {
            return Err(invalid(
                None,
                format!("link {:?}", joint.child.link),
                format!("the child of two joints ({:?} and {:?}): not a tree", other.name, joint.name),
            ));
        }
    }
    // The root: the first link that is no joint's child.
    let root = robot
        .links
        .iter()
        .find(|l| !parent_joint.contains_key(l.name.as_str()))
        .map(|l| l.name.as_str())
        .ok_or_else(|| invalid(None, "links", "every link is a joint's child: no root"))?;
    // Walk tip → root.
    let mut path = Vec::new();
    let mut link = tip;
    while let Some(joint) = parent_joint.get(link) {
        if path.len() > robot.joints.len() {
            return Err(invalid(None, format!("link {tip:?}"), "its joints form a cycle"));
        }
        path.push(*joint);
        link = joint.parent.link.as_str();
    }
    if link != root {
        return Err(invalid(
            None,
            format!("link {tip:?}"),
            format!("not connected to the root link {root:?} (its chain ends at {link:?})"),
        ));
    }
    path.reverse();
    let mut pending = Isometry3::identity();
    let mut joints = Vec::new();
    for joint in path {
        let origin = pending * urdf_pose(joint)?;
        let kind = match joint.joint_type {
            urdf_rs::JointType::Fixed => {
                pending = origin;
                continue;
            }
            urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous => JointKind::Revolute,
            urdf_rs::JointType::Prismatic => JointKind::Prismatic,
            ref other => {
                return Err(invalid(
                    None,
                    format!("joint {:?}", joint.name),
                    format!("type {other:?} is not supported (only revolute, continuous, prismatic, fixed)"),
                ));
            }
        };
        let axis = unit_axis(joint.axis.xyz.0)
            .map_err(|problem| invalid(None, format!("joint {:?} axis", joint.name), problem))?;
        joints.push(Joint { origin, axis, kind });
        pending = Isometry3::identity();
    }
    check_count(joints.len())?;
    Ok(RobotChain { base: Isometry3::identity(), joints, tool: pending })
}

/// Parses URDF text and extracts the chain root → `tip`.
pub fn parse_urdf(text: &str, tip: &str) -> Result<RobotChain, ChainFileErrorKind> {
    let robot = urdf_rs::read_from_string(text).map_err(ChainFileErrorKind::Urdf)?;
    chain_from_urdf(&robot, tip)
}

/// Reads a URDF file and extracts the chain root → `tip`.
pub fn load_urdf(path: &Path, tip: &str) -> Result<RobotChain, ChainFileError> {
    let error = |kind| ChainFileError { path: path.to_path_buf(), kind };
    let text = std::fs::read_to_string(path).map_err(|e| error(ChainFileErrorKind::Read(e)))?;
    parse_urdf(&text, tip).map_err(error)
}

#[cfg(test)]
mod tests {
    use core::f64::consts::FRAC_PI_2;

    use super::*;

    const L1: f64 = 0.7;
    const L2: f64 = 0.45;
    const CONFIGS: [[f64; 2]; 3] = [[0.0, 0.0], [0.3, -1.1], [-2.5, 2.0]];

    fn planar_tip(q: [f64; 2]) -> [f64; 3] {
        [L1 * q[0].cos() + L2 * (q[0] + q[1]).cos(), L1 * q[0].sin() + L2 * (q[0] + q[1]).sin(), 0.0]
    }

    fn assert_tip(chain: &RobotChain) {
        for q in CONFIGS {
            let p = chain.tool_pose(&q).unwrap().translation.vector;
            let want = planar_tip(q);
            assert!((p - Vector3::from(want)).norm() <= 1e-12, "{q:?}: {p} vs {want:?}");
        }
    }

    fn planar_toml() -> String {
        format!(
            "tool = {{ xyz = [{L2}, 0, 0] }}\n\
             [[joint]]\nname = \"shoulder\"\ntype = \"revolute\"\naxis = [0, 0, 1]\n\
             [[joint]]\nname = \"elbow\"\ntype = \"revolute\"\nxyz = [{L1}, 0, 0]\nrpy = [0, 0, 0]\naxis = [0, 0, 2]\n"
        )
    }

    fn link(name: &str) -> String {
        format!("<link name=\"{name}\"/>")
    }

    fn joint(name: &str, kind: &str, parent: &str, child: &str, xyz: &str, rpy: &str, axis: &str) -> String {
        format!(
            "<joint name=\"{name}\" type=\"{kind}\"><origin xyz=\"{xyz}\" rpy=\"{rpy}\"/>\
             <parent link=\"{parent}\"/><child link=\"{child}\"/><axis xyz=\"{axis}\"/>\
             <limit lower=\"-3\" upper=\"3\" effort=\"1\" velocity=\"1\"/></joint>"
        )
    }

    fn robot(parts: &[String]) -> String {
        format!("<?xml version=\"1.0\"?><robot name=\"arm\">{}</robot>", parts.concat())
    }

    /// The planar arm, its elbow turned by rpy so that its axis (0, 1, 0) is the parent's z.
    fn planar_urdf() -> String {
        robot(&[
            link("base"),
            link("upper"),
            link("fore"),
            link("hand"),
            joint("shoulder", "revolute", "base", "upper", "0 0 0", "0 0 0", "0 0 1"),
            joint(
                "elbow",
                "continuous",
                "upper",
                "fore",
                &format!("{L1} 0 0"),
                &format!("{FRAC_PI_2} 0 0"),
                "0 1 0",
            ),
            joint("palm", "fixed", "fore", "hand", &format!("{L2} 0 0"), "0 0 0", "1 0 0"),
        ])
    }

    fn problem(e: ChainFileErrorKind) -> String {
        e.to_string()
    }

    #[test]
    fn rpy_is_fixed_axis_roll_pitch_yaw() {
        // Rz(π/2) Ry(π/2): x → −z, z → y.
        let r = pose_from_xyz_rpy([1.0, 2.0, 3.0], [0.0, FRAC_PI_2, FRAC_PI_2]);
        assert!((r.rotation * Vector3::x() - Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-15);
        assert!((r.rotation * Vector3::z() - Vector3::y()).norm() < 1e-15);
        assert_eq!(r.translation.vector, Vector3::new(1.0, 2.0, 3.0));
        // Equal to nalgebra's roll-pitch-yaw.
        let (a, b, c) = (0.3, -0.7, 1.9);
        let q = pose_from_xyz_rpy([0.0; 3], [a, b, c]).rotation;
        assert!(q.angle_to(&UnitQuaternion::from_euler_angles(a, b, c)) < 1e-14);
    }

    #[test]
    fn a_planar_arm_in_toml_and_in_urdf_has_the_closed_form_tip() {
        let toml = parse_robot_toml(&planar_toml()).unwrap();
        assert_eq!(toml.joints.len(), 2);
        assert_tip(&toml);
        let urdf = parse_urdf(&planar_urdf(), "hand").unwrap();
        assert_eq!(urdf.joints.len(), 2);
        assert_tip(&urdf);
        // The wrong number of joint values: the count needed.
        assert_eq!(urdf.tool_pose(&[0.0; 3]), Err(2));
        assert_eq!(toml.tool_pose(&[0.0]), Err(2));
    }

    #[test]
    fn fixed_joints_fold_into_the_next_joint_and_the_tool() {
        let text = robot(&[
            link("world"),
            link("mount"),
            link("upper"),
            link("mid"),
            link("fore"),
            link("flange"),
            link("camera"),
            joint("pedestal", "fixed", "world", "mount", "0 0 0.5", "0 0 0.3", "1 0 0"),
            joint("j1", "revolute", "mount", "upper", "0.1 0 0", "0.1 0.2 0", "0 0 1"),
            joint("spacer", "fixed", "upper", "mid", "0.6 0 0", "0.2 0 0", "1 0 0"),
            joint("j2", "prismatic", "mid", "fore", "0 0 0.05", "0 0.4 0", "0 1 0"),
            joint("wrist", "fixed", "fore", "flange", "0.3 0 0", "0 0 0", "1 0 0"),
            joint("lens", "fixed", "flange", "camera", "0 0 0.1", "0 -1.5 0", "1 0 0"),
        ]);
        let folded = parse_urdf(&text, "camera").unwrap();
        let p = |xyz, rpy| pose_from_xyz_rpy(xyz, rpy);
        let want = Chain {
            base: Isometry3::identity(),
            joints: [
                Joint {
                    origin: p([0.0, 0.0, 0.5], [0.0, 0.0, 0.3]) * p([0.1, 0.0, 0.0], [0.1, 0.2, 0.0]),
                    axis: Vector3::z_axis(),
                    kind: JointKind::Revolute,
                },
                Joint {
                    origin: p([0.6, 0.0, 0.0], [0.2, 0.0, 0.0]) * p([0.0, 0.0, 0.05], [0.0, 0.4, 0.0]),
                    axis: Vector3::y_axis(),
                    kind: JointKind::Prismatic,
                },
            ],
            tool: p([0.3, 0.0, 0.0], [0.0; 3]) * p([0.0, 0.0, 0.1], [0.0, -1.5, 0.0]),
        };
        for q in CONFIGS {
            let got = folded.tool_pose(&q).unwrap();
            let expected = want.tool_pose(&SVector::from(q));
            assert!((got.translation.vector - expected.translation.vector).norm() < 1e-12);
            assert!(got.rotation.angle_to(&expected.rotation) < 1e-12);
        }
        // A chain ending at an intermediate link has only what lies before it.
        let short = parse_urdf(&text, "mid").unwrap();
        assert_eq!(short.joints.len(), 1);
        assert_eq!(short.tool, p([0.6, 0.0, 0.0], [0.2, 0.0, 0.0]));
    }

    #[test]
    fn toml_errors_name_the_key_and_place() {
        // A zero axis: line and column of the axis.
        let text = planar_toml().replace("axis = [0, 0, 2]", "axis = [0, 0, 0]");
        let e = problem(parse_robot_toml(&text).unwrap_err());
        assert!(
            e.contains("line 11") && e.contains("joint #2 (\"elbow\") axis") && e.contains("zero"),
            "{e}"
        );
        // Non-finite numbers.
        let text = planar_toml().replace("xyz = [0.7, 0, 0]", "xyz = [nan, 0, 0]");
        let e = problem(parse_robot_toml(&text).unwrap_err());
        assert!(
            e.contains("line 9, column 7")
                && e.contains("joint #2 (\"elbow\") xyz")
                && e.contains("not finite"),
            "{e}"
        );
        let text = planar_toml().replace("tool = { xyz = [0.45", "tool = { rpy = [inf");
        let e = problem(parse_robot_toml(&text).unwrap_err());
        assert!(e.contains("tool.rpy") && e.contains("not finite"), "{e}");
        // An unknown type and an unknown key: toml's message, with the line.
        let text = planar_toml().replace("\"prismatic\"", "x").replacen("\"revolute\"", "\"spherical\"", 1);
        let e = problem(parse_robot_toml(&text).unwrap_err());
        assert!(e.contains("line 4") && e.contains("spherical") && e.contains("revolute"), "{e}");
        let text = planar_toml().replace("axis = [0, 0, 1]", "axis = [0, 0, 1]\nlimit = 3");
        let e = problem(parse_robot_toml(&text).unwrap_err());
        assert!(e.contains("limit") && e.contains("line"), "{e}");
        // A missing axis; no joints; too many.
        let e = problem(parse_robot_toml(&planar_toml().replace("axis = [0, 0, 1]", "")).unwrap_err());
        assert!(e.contains("axis"), "{e}");
        let e = problem(parse_robot_toml("tool = { xyz = [1, 0, 0] }").unwrap_err());
        assert!(e.contains("0 movable joints"), "{e}");
        let nine = "[[joint]]\ntype = \"prismatic\"\naxis = [1, 0, 0]\n".repeat(9);
        let e = problem(parse_robot_toml(&nine).unwrap_err());
        assert!(e.contains("9 movable joints; 1 to 8"), "{e}");
        let eight =
            parse_robot_toml(&"[[joint]]\ntype = \"prismatic\"\naxis = [1, 0, 0]\n".repeat(8)).unwrap();
        let p = eight.tool_pose(&[1.0; 8]).unwrap();
        assert!((p.translation.vector - Vector3::new(8.0, 0.0, 0.0)).norm() < 1e-15);
    }

    #[test]
    fn urdf_errors_name_the_joint_or_link() {
        let e = problem(parse_urdf(&planar_urdf(), "gripper").unwrap_err());
        assert!(e.contains("\"gripper\"") && e.contains("no such link"), "{e}");
        let floating = planar_urdf().replace("type=\"continuous\"", "type=\"floating\"");
        let e = problem(parse_urdf(&floating, "hand").unwrap_err());
        assert!(e.contains("joint \"elbow\"") && e.contains("Floating"), "{e}");
        let planar = planar_urdf().replace("type=\"continuous\"", "type=\"planar\"");
        assert!(problem(parse_urdf(&planar, "hand").unwrap_err()).contains("joint \"elbow\""));
        // A link on another tree than the root's.
        let mut parts = vec![planar_urdf().replace("</robot>", "")];
        parts.push(link("table") + &link("lamp"));
        parts.push(joint("arm", "revolute", "table", "lamp", "0 0 0", "0 0 0", "0 0 1") + "</robot>");
        let e = problem(parse_urdf(&parts.concat(), "lamp").unwrap_err());
        assert!(e.contains("not connected to the root link \"base\""), "{e}");
        // A zero axis; the root itself (no joints); not XML.
        let zero = planar_urdf().replace("axis xyz=\"0 1 0\"", "axis xyz=\"0 0 0\"");
        let e = problem(parse_urdf(&zero, "hand").unwrap_err());
        assert!(e.contains("joint \"elbow\" axis") && e.contains("zero"), "{e}");
        assert!(problem(parse_urdf(&planar_urdf(), "base").unwrap_err()).contains("0 movable joints"));
        assert!(matches!(parse_urdf("<robot", "hand"), Err(ChainFileErrorKind::Urdf(_))));
    }

    /// xyz + rpy of a pose, at full precision, as TOML.
    fn toml_pose(pose: &Isometry3<f64>) -> String {
        let t = pose.translation.vector;
        let (r, p, y) = pose.rotation.euler_angles();
        format!("xyz = [{:?}, {:?}, {:?}]\nrpy = [{r:?}, {p:?}, {y:?}]\n", t.x, t.y, t.z)
    }

    #[test]
    fn the_smart_six_written_as_toml_moves_as_the_firmware_chain() {
        let arm = firmware::robot::smart_six_arm();
        let mut text = format!("[tool]\n{}", toml_pose(&arm.tool));
        for (i, joint) in arm.joints.iter().enumerate() {
            let a = joint.axis;
            text += &format!(
                "[[joint]]\nname = \"j{}\"\ntype = \"revolute\"\n{}",
                i + 1,
                toml_pose(&joint.origin)
            );
            text += &format!("axis = [{:?}, {:?}, {:?}]\n", a.x, a.y, a.z);
        }
        let chain = parse_robot_toml(&text).unwrap();
        for q in [[0.0; 6], [0.0, -0.1485, -2.0406, 0.0, -0.8449, 0.0], [0.5, -1.0, 1.5, -2.0, 2.5, -3.0]] {
            let got = chain.tool_pose(&q).unwrap();
            let want = arm.tool_pose(&SVector::from(q));
            assert!((got.translation.vector - want.translation.vector).norm() <= 1e-12, "{q:?}");
            assert!(got.rotation.angle_to(&want.rotation) <= 1e-12, "{q:?}");
        }
    }
}
