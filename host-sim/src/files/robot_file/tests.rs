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
    assert!(e.contains("line 11") && e.contains("joint #2 (\"elbow\") axis") && e.contains("zero"), "{e}");
    // Non-finite numbers.
    let text = planar_toml().replace("xyz = [0.7, 0, 0]", "xyz = [nan, 0, 0]");
    let e = problem(parse_robot_toml(&text).unwrap_err());
    assert!(
        e.contains("line 9, column 7") && e.contains("joint #2 (\"elbow\") xyz") && e.contains("not finite"),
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
    let eight = parse_robot_toml(&"[[joint]]\ntype = \"prismatic\"\naxis = [1, 0, 0]\n".repeat(8)).unwrap();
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

#[test]
fn urdf_links_that_are_missing_or_named_twice_are_named() {
    // A joint whose parent link does not exist: the joint and the link are named.
    let ghost = planar_urdf().replace("parent link=\"base\"", "parent link=\"ghost\"");
    let e = problem(parse_urdf(&ghost, "hand").unwrap_err());
    assert_eq!(e, "joint \"shoulder\": its parent link \"ghost\" is not in the file");
    // Without its root link every link is some joint's child: that said "no root".
    let rootless = planar_urdf().replace(&link("base"), "");
    let e = problem(parse_urdf(&rootless, "hand").unwrap_err());
    assert_eq!(e, "joint \"shoulder\": its parent link \"base\" is not in the file");
    let no_child = planar_urdf().replace("child link=\"hand\"", "child link=\"palm\"");
    let e = problem(parse_urdf(&no_child, "fore").unwrap_err());
    assert_eq!(e, "joint \"palm\": its child link \"palm\" is not in the file");
    // The same name twice, for links and for joints.
    let twice = planar_urdf().replace(&link("hand"), &(link("hand") + &link("upper")));
    let e = problem(parse_urdf(&twice, "hand").unwrap_err());
    assert_eq!(e, "link \"upper\": named twice");
    let mut parts = vec![planar_urdf().replace("</robot>", ""), link("tip")];
    parts.push(joint("elbow", "fixed", "hand", "tip", "0 0 0", "0 0 0", "1 0 0") + "</robot>");
    let e = problem(parse_urdf(&parts.concat(), "tip").unwrap_err());
    assert_eq!(e, "joint \"elbow\": named twice");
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
        text +=
            &format!("[[joint]]\nname = \"j{}\"\ntype = \"revolute\"\n{}", i + 1, toml_pose(&joint.origin));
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

/// A URDF nested 20 000 elements deep overflowed the XML reader's stack (the process
/// aborted): nesting is bounded before the reader sees it, and the error says where.
#[test]
fn deep_nesting_is_an_error_naming_where_not_a_crash() {
    // `<robot>` is level 1, so the 32nd `<x>` of line 2 is the 33rd level.
    let nested = |n: usize| {
        format!(
            "<?xml version=\"1.0\"?><robot name=\"arm\">\n{}{}</robot>",
            "<x>".repeat(n),
            "</x>".repeat(n)
        )
    };
    let expected = "line 2, column 94: element: nested more than 32 deep";
    assert_eq!(problem(parse_urdf(&nested(20_000), "hand").unwrap_err()), expected);
    assert_eq!(problem(parse_urdf(&nested(32), "hand").unwrap_err()), expected);
    // Comments, quoted `>` and self-closed elements do not count as levels.
    let tricky = format!(
        "<robot name=\"a>b\"><!-- <x><x> -->{}{}</robot>",
        "<x/>".repeat(100),
        "<x><y a='>'/></x>".repeat(100)
    );
    assert!(!problem(parse_urdf(&tricky, "hand").unwrap_err()).contains("nested"));
    // A real one still reads.
    assert_tip(&parse_urdf(&planar_urdf(), "hand").unwrap());
}
