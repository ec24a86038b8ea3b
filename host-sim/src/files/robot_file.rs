//! User arms for `eyecatch fk`: a serial chain from a TOML robot file or from the path
//! root → tip of a URDF, in the firmware's [`Chain`] form.
//!
//! Poses are `xyz` (m) and `rpy` (rad) as in URDF: fixed-axis roll, pitch, yaw, that is
//! R = Rz(yaw) Ry(pitch) Rx(roll). A TOML robot file:
//!
//! ```toml
//! format = 1                                    # optional (docs/configuration.md#format-versions)
//! base = { xyz = [0, 0, 0], rpy = [0, 0, 0] }   # optional, default identity
//! tool = { xyz = [0, 0, 0.1], rpy = [0, 0, 0] } # optional, default identity
//! [[joint]]
//! name = "j1"          # optional, for messages
//! type = "revolute"    # or "prismatic"
//! xyz = [0, 0, 0.3]    # origin from the parent frame (optional, default 0)
//! rpy = [0, 0, 0]      # (optional, default 0)
//! axis = [0, 0, 1]     # in the joint frame; normalised
//! ```

use std::collections::{HashMap, HashSet};
use std::fmt;
use std::path::Path;

use firmware::config::exact::Exact;
use firmware::robot::{Chain, Joint, JointKind};
use nalgebra::{Isometry3, SVector, Translation3, Unit, UnitQuaternion, Vector3};
use serde::Deserialize;
use toml::Spanned;

use crate::files::format::{FileFormat, FormatError, read_format};
use crate::files::{ReadError, SizeLimit, read_text_bounded};

/// The largest robot file (TOML or URDF) read: a URDF of a whole robot with its visuals
/// is some hundreds of KiB.
pub const MAX_FILE: SizeLimit = SizeLimit { kind: "a robot file", bytes: 8 << 20 };

/// The TOML robot file's format (a URDF is not ours to version).
pub const FORMAT: FileFormat = FileFormat { kind: "robot", current: 1 };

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
    /// The file could not be read, or is larger than [`MAX_FILE`].
    Read(ReadError),
    /// A TOML robot file's `format` this build does not read.
    Format(FormatError),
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
            Self::Read(e) => write!(f, "{e}"),
            Self::Format(e) => write!(f, "{e}"),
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
    xyz: Option<Spanned<Exact<f64, 3>>>,
    rpy: Option<Spanned<Exact<f64, 3>>>,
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
    xyz: Option<Spanned<Exact<f64, 3>>>,
    rpy: Option<Spanned<Exact<f64, 3>>>,
    axis: Spanned<Exact<f64, 3>>,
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
fn finite(
    text: &str,
    value: Option<&Spanned<Exact<f64, 3>>>,
    key: &str,
) -> Result<[f64; 3], ChainFileErrorKind> {
    match value {
        None => Ok([0.0; 3]),
        Some(v) if v.get_ref().0.iter().all(|x| x.is_finite()) => Ok(v.get_ref().0),
        Some(v) => Err(invalid(
            Some(line_column(text, v.span().start)),
            key,
            format!("not finite: {:?}", v.get_ref().0),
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
    let text = &*read_format(text, FORMAT).map_err(ChainFileErrorKind::Format)?;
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
        let axis = unit_axis(joint.axis.get_ref().0).map_err(|problem| {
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
    let text = read_text_bounded(path, MAX_FILE).map_err(|e| error(ChainFileErrorKind::Read(e)))?;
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

/// Every link and joint named once, and every joint's links in the file: otherwise the
/// tree below would be wrong, or its error would name the wrong thing.
fn check_names(robot: &urdf_rs::Robot) -> Result<(), ChainFileErrorKind> {
    let mut links = HashSet::new();
    if let Some(l) = robot.links.iter().find(|l| !links.insert(l.name.as_str())) {
        return Err(invalid(None, format!("link {:?}", l.name), "named twice"));
    }
    let mut joints = HashSet::new();
    if let Some(j) = robot.joints.iter().find(|j| !joints.insert(j.name.as_str())) {
        return Err(invalid(None, format!("joint {:?}", j.name), "named twice"));
    }
    for joint in &robot.joints {
        for (role, link) in [("parent", &joint.parent.link), ("child", &joint.child.link)] {
            if !links.contains(link.as_str()) {
                return Err(invalid(
                    None,
                    format!("joint {:?}", joint.name),
                    format!("its {role} link {link:?} is not in the file"),
                ));
            }
        }
    }
    Ok(())
}

/// The serial chain of a parsed URDF from its root link to `tip`: fixed joints are folded
/// into the next movable joint's origin (or into the tool after the last one).
pub fn chain_from_urdf(robot: &urdf_rs::Robot, tip: &str) -> Result<RobotChain, ChainFileErrorKind> {
    check_names(robot)?;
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
        .ok_or_else(|| {
            invalid(None, "links", "every link is a joint's child (the joints form a cycle): no root")
        })?;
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

/// How deep a URDF's elements may nest: a real one nests about five (robot, link, visual,
/// geometry, mesh). The XML reader recurses per level, so a hostile file is refused first.
const MAX_URDF_DEPTH: usize = 32;

/// Refuses elements nested deeper than [`MAX_URDF_DEPTH`], naming where: one pass over the
/// text, skipping comments, CDATA, declarations and quoted attribute values.
fn check_nesting(text: &str) -> Result<(), ChainFileErrorKind> {
    let bytes = text.as_bytes();
    let skip_past =
        |from: usize, end: &str| text.get(from..).and_then(|t| t.find(end)).map(|i| from + i + end.len());
    let (mut i, mut depth) = (0, 0usize);
    while let Some(open) = text.get(i..).and_then(|t| t.find('<')).map(|k| i + k) {
        let rest = text.get(open..).unwrap_or_default();
        let end = if rest.starts_with("<!--") {
            skip_past(open, "-->")
        } else if rest.starts_with("<![CDATA[") {
            skip_past(open, "]]>")
        } else if rest.starts_with("<?") || rest.starts_with("<!") {
            skip_past(open, ">")
        } else if rest.starts_with("</") {
            depth = depth.saturating_sub(1);
            skip_past(open, ">")
        } else {
            // An element's start tag: its `>` is the first outside a quoted value.
            let mut quote = None;
            let close = (open + 1..bytes.len()).find(|&k| match (quote, bytes[k]) {
                (None, b'"' | b'\'') => {
                    quote = Some(bytes[k]);
                    false
                }
                (Some(q), c) if c == q => {
                    quote = None;
                    false
                }
                (None, b'>') => true,
                _ => false,
            });
            if close.is_some_and(|k| bytes[k - 1] != b'/') {
                depth += 1;
                if depth > MAX_URDF_DEPTH {
                    let before = text.get(..open).unwrap_or_default();
                    let line = before.matches('\n').count() + 1;
                    let column = before.rfind('\n').map_or(open, |n| open - n - 1) + 1;
                    return Err(invalid(Some((line, column)), "element", "nested more than 32 deep"));
                }
            }
            close.map(|k| k + 1)
        };
        // An unterminated construct is left for the XML reader to name.
        match end {
            Some(e) => i = e,
            None => break,
        }
    }
    Ok(())
}

/// Parses URDF text and extracts the chain root → `tip`.
pub fn parse_urdf(text: &str, tip: &str) -> Result<RobotChain, ChainFileErrorKind> {
    check_nesting(text)?;
    let robot = urdf_rs::read_from_string(text).map_err(ChainFileErrorKind::Urdf)?;
    chain_from_urdf(&robot, tip)
}

/// Reads a URDF file and extracts the chain root → `tip`.
pub fn load_urdf(path: &Path, tip: &str) -> Result<RobotChain, ChainFileError> {
    let error = |kind| ChainFileError { path: path.to_path_buf(), kind };
    let text = read_text_bounded(path, MAX_FILE).map_err(|e| error(ChainFileErrorKind::Read(e)))?;
    parse_urdf(&text, tip).map_err(error)
}

#[cfg(test)]
mod tests;
