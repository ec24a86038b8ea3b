//! End to end: the built `eyecatch` binary on the demo, on its own output, and on bad input.

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use serde_json::Value;

mod common;

use common::TempDir;

fn eyecatch(args: &[&str], cwd: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_eyecatch")).args(args).current_dir(cwd).output().unwrap()
}

fn json_file(path: &Path) -> Value {
    serde_json::from_str(&fs::read_to_string(path).unwrap()).unwrap()
}

fn vector(v: &Value) -> [f64; 3] {
    let a = v.as_array().unwrap();
    assert_eq!(a.len(), 3);
    [0, 1, 2].map(|i| a[i].as_f64().unwrap())
}

fn distance(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// Runs the demo into `dir` and returns (truth, estimate) as written.
fn demo(dir: &TempDir, seed: &str) -> (Value, Value) {
    let out_dir = dir.path("out");
    let out = eyecatch(&["demo", "--seed", seed, "--out", out_dir.to_str().unwrap()], &dir.0);
    assert!(out.status.success(), "{}", stderr(&out));
    let report = String::from_utf8(out.stdout).unwrap();
    assert!(
        report.contains("demo_obs.csv") && report.contains("estimate from the first 40 sightings"),
        "{report}"
    );
    assert!(out_dir.join("demo_obs.csv").is_file());
    (json_file(&out_dir.join("demo_truth.json")), json_file(&out_dir.join("demo_estimate.json")))
}

#[test]
fn the_demo_estimates_the_throw_within_5_cm() {
    let dir = TempDir::new("demo");
    let (truth, estimate) = demo(&dir, "3");
    let n = truth["observations"].as_u64().unwrap();
    assert!(n > 100, "{n} sightings");
    assert_eq!(estimate["observations"].as_u64(), Some(n));
    let error = distance(vector(&estimate["p0"]), vector(&truth["p0"]));
    assert!(error < 0.05, "p0 off by {error} m");
    assert!(distance(vector(&estimate["v0"]), vector(&truth["v0"])) < 0.3);
    let cov = estimate["cov"].as_array().unwrap();
    assert!(cov.len() == 6 && cov.iter().all(|row| row.as_array().unwrap().len() == 6));
}

#[test]
fn estimate_on_the_demo_file_reproduces_the_demo_estimate() {
    let dir = TempDir::new("estimate");
    let (truth, demo_estimate) = demo(&dir, "5");
    let csv = dir.path("out/demo_obs.csv");
    let out = eyecatch(&["estimate", csv.to_str().unwrap(), "--at", "0.5", "--repeat", "3"], &dir.0);
    assert!(out.status.success(), "{}", stderr(&out));
    let json: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(distance(vector(&json["p0"]), vector(&truth["p0"])) < 0.05);
    // The file round-trips bit for bit and the solve is deterministic: the same estimate.
    assert_eq!(json["p0"], demo_estimate["p0"]);
    assert_eq!(json["cov"], demo_estimate["cov"]);
    assert_eq!(json["at"]["t"].as_f64(), Some(0.5));
    assert_eq!(vector(&json["at"]["p"]).len(), 3);
    assert!(json["solve_us"].is_number());
    assert!(json["termination"].is_string() && json["iterations"].is_u64());
    assert!(json["drag_factor"].as_f64().unwrap() > 0.0 && json["drag_factor_sigma"].is_number());
}

#[test]
fn the_printed_config_is_a_config_file_and_bad_ones_are_named() {
    let dir = TempDir::new("config");
    let (truth, _) = demo(&dir, "2");
    let out = eyecatch(&["config"], &dir.0);
    assert!(out.status.success());
    let config = String::from_utf8(out.stdout).unwrap();
    let fixed = config.replace("estimate_drag = true", "estimate_drag = false");
    assert_ne!(fixed, config);
    fs::write(dir.path("fixed.toml"), fixed).unwrap();
    let csv = dir.path("out/demo_obs.csv");
    let out = eyecatch(&["estimate", csv.to_str().unwrap(), "--config", "fixed.toml"], &dir.0);
    assert!(out.status.success(), "{}", stderr(&out));
    let json: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(json.get("drag_factor").is_none());
    assert!(distance(vector(&json["p0"]), vector(&truth["p0"])) < 0.05);

    fs::write(dir.path("bad.toml"), "[estimator.lm]\nmax_iteration = 5\n").unwrap();
    let out = eyecatch(&["estimate", csv.to_str().unwrap(), "--config", "bad.toml"], &dir.0);
    assert_eq!(out.status.code(), Some(2));
    let message = stderr(&out);
    assert!(
        message.contains("bad.toml") && message.contains("line 2") && message.contains("max_iteration"),
        "{message}"
    );

    fs::write(dir.path("range.toml"), "[estimator.ball]\nmass_kg = -1.0\n").unwrap();
    let out = eyecatch(&["estimate", csv.to_str().unwrap(), "--config", "range.toml"], &dir.0);
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr(&out).contains("range.toml: config field `estimator.ball.mass_kg`"), "{}", stderr(&out));
}

#[test]
fn a_malformed_file_exits_2_naming_line_and_column() {
    let dir = TempDir::new("malformed");
    let csv = "t,cx,cy,cz,qw,qx,qy,qz,X,Y\r\n0,0,1,0.8,1,0,0,0,0,0\r\n0.01,0,1,0.8,abc,0,0,0,0,0\r\n";
    fs::write(dir.path("bad.csv"), csv).unwrap();
    let out = eyecatch(&["estimate", "bad.csv"], &dir.0);
    assert_eq!(out.status.code(), Some(2));
    assert!(out.stdout.is_empty());
    let message = stderr(&out);
    assert!(message.contains(r#"bad.csv:3: column 5 (qw): expected a number, found "abc""#), "{message}");
    assert!(!message.contains("panicked"));
}

#[test]
fn an_estimation_failure_exits_1() {
    let dir = TempDir::new("failure");
    fs::write(dir.path("short.csv"), "t,cx,cy,cz,qw,qx,qy,qz,X,Y\n0,0,1,0.8,1,0,0,0,0,0\n").unwrap();
    let out = eyecatch(&["estimate", "short.csv"], &dir.0);
    assert_eq!(out.status.code(), Some(1));
    assert!(stderr(&out).contains("short.csv: estimation failed"), "{}", stderr(&out));
}

#[test]
fn without_a_subcommand_a_simulated_catch_runs_into_out() {
    let dir = TempDir::new("default");
    let out = eyecatch(&[], &dir.0);
    assert!(out.status.success(), "{}", stderr(&out));
    for file in ["throw.json", "throw_ticks.csv", "throw_truth.csv"] {
        assert!(dir.path("out").join(file).is_file(), "{file}");
    }
    // Fig. 3, Fig. 4 and the error plot, as PNG and SVG.
    for plot in ["throw_3d", "throw_interceptions", "throw_interception_error"] {
        let png = fs::read(dir.path("out").join(format!("{plot}.png"))).unwrap();
        assert!(png.starts_with(b"\x89PNG"), "{plot}.png");
        let svg = fs::read_to_string(dir.path("out").join(format!("{plot}.svg"))).unwrap();
        assert!(svg.starts_with("<svg"), "{plot}.svg");
    }
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("verdict (ground truth)") && text.contains("out/throw.json"), "{text}");
    // The report is the judge's: it names the verdict and every phase change.
    let report: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(dir.path("out").join("throw.json")).unwrap()).unwrap();
    assert!(report["verdict"]["closest_approach_m"].is_number());
    assert_eq!(report["phases"][0][1], "WaitForThrow");
}

#[test]
fn the_estimator_demo_runs_into_out() {
    let dir = TempDir::new("demo-default-out");
    let out = eyecatch(&["demo"], &dir.0);
    assert!(out.status.success(), "{}", stderr(&out));
    for file in ["demo_obs.csv", "demo_truth.json", "demo_estimate.json"] {
        assert!(dir.path("out").join(file).is_file(), "{file}");
    }
    assert!(String::from_utf8(out.stdout).unwrap().contains("out/demo_estimate.json"));
}

#[test]
fn a_sweep_of_an_unknown_parameter_is_a_named_error() {
    let dir = TempDir::new("sweep");
    let out = eyecatch(&["campaign", "--throws", "1", "--sweep", "firmware.servo.nope=1,2"], &dir.0);
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr(&out).contains("servo.nope"), "{}", stderr(&out));
    let out = eyecatch(&["campaign", "--throws", "1", "--sweep", "no_such_thing=1"], &dir.0);
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr(&out).contains("no_such_thing"), "{}", stderr(&out));
}

#[test]
fn a_scenario_file_replays_its_throws_and_the_campaign_writes_its_json() {
    let dir = TempDir::new("scenarios");
    // Two throws that fall short, 2.5 m in front of the robot; the second has its own seed.
    fs::write(
        dir.path("throws.toml"),
        "[[throw]]\nrelease_position = [0.0, 1.7, 4.5]\nrelease_velocity = [0.0, 2.85, -2.11]\n\
         [[throw]]\nrelease_position = [0.0, 1.7, 4.5]\nrelease_velocity = [0.0, 2.85, -2.11]\nseed = 9\n",
    )
    .unwrap();
    let out = eyecatch(&["throw", "--scenarios", "throws.toml", "--index", "1"], &dir.0);
    assert!(out.status.success(), "{}", stderr(&out));
    let report = json_file(&dir.path("out").join("throw.json"));
    assert_eq!(report["miss"], "out_of_reach", "{report}");
    // Past the file's end: a named error, not a drawn throw.
    let out = eyecatch(&["throw", "--scenarios", "throws.toml", "--index", "2"], &dir.0);
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr(&out).contains("throws.toml has 2 throw(s)"), "{}", stderr(&out));
    // A campaign over the file runs its two throws.
    let out = eyecatch(&["campaign", "--scenarios", "throws.toml", "--json", "c.json"], &dir.0);
    assert!(out.status.success(), "{}", stderr(&out));
    let summary = json_file(&dir.path("c.json"));
    assert_eq!((summary["throws"].as_u64(), summary["intercepted"].as_u64()), (Some(2), Some(0)));
    assert_eq!(summary["misses"]["out_of_reach"], 2, "{summary}");
    for key in ["intercept_rate", "catch_rate"] {
        assert!(summary[key].is_number(), "{key}");
    }
    // A bad field is named with its file.
    fs::write(
        dir.path("bad.toml"),
        "[[throw]]\nrelease_position = [0, 1.7]\nrelease_velocity = [0, 3, -2]\n",
    )
    .unwrap();
    let out = eyecatch(&["campaign", "--scenarios", "bad.toml"], &dir.0);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        stderr(&out).contains("bad.toml") && stderr(&out).contains("release_position"),
        "{}",
        stderr(&out)
    );
}

#[test]
fn the_prior_is_refitted_from_a_users_own_throws() {
    let dir = TempDir::new("prior");
    // Ten release states, each simulated to the firmware's origin (its first sighting less
    // the release lead, about 0.1 s later).
    let mut text = String::new();
    let mut state = 12345u64;
    let mut uniform = |lo: f64, hi: f64| {
        state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        lo + (hi - lo) * ((state >> 11) as f64 / (1u64 << 53) as f64)
    };
    for _ in 0..10 {
        let (x, y, z) = (uniform(-0.3, 0.3), uniform(1.5, 2.0), uniform(3.5, 5.0));
        let (vx, vy, vz) = (uniform(-0.3, 0.3), uniform(3.5, 5.0), uniform(-4.5, -3.0));
        text += &format!(
            "[[throw]]\nrelease_position = [{x}, {y}, {z}]\nrelease_velocity = [{vx}, {vy}, {vz}]\n"
        );
    }
    fs::write(dir.path("mine.toml"), text).unwrap();
    let out = eyecatch(&["prior", "--scenarios", "mine.toml"], &dir.0);
    assert!(out.status.success(), "{}", stderr(&out));
    let table: toml::Table = toml::from_str(&String::from_utf8(out.stdout).unwrap()).unwrap();
    let prior = &table["prior"];
    let mean: Vec<f64> = prior["mean"].as_array().unwrap().iter().map(|x| x.as_float().unwrap()).collect();
    // The mean is the throws' mean flight state at one common time after the release,
    // within the spread of their sighting frames (a few ms): find that time from the mean
    // vertical speed, then check all six components against it.
    let throws = host_sim::files::scenario_file::load_scenarios(&dir.path("mine.toml")).unwrap();
    let mean_at = |t_s: f64| {
        let mut m = [0.0; 6];
        for s in &throws {
            let b = s.throw.ball_state(t_s);
            for i in 0..3 {
                m[i] += b.p[i] / throws.len() as f64;
                m[i + 3] += b.v[i] / throws.len() as f64;
            }
        }
        m
    };
    let t_s = (0..400)
        .map(|ms| ms as f64 * 1e-3)
        .min_by(|a, b| (mean_at(*a)[4] - mean[4]).abs().total_cmp(&(mean_at(*b)[4] - mean[4]).abs()));
    let t_s = t_s.unwrap();
    assert!((0.05..0.25).contains(&t_s), "origin {t_s} s after the release");
    for (i, (fit, flight)) in mean.iter().zip(mean_at(t_s)).enumerate() {
        let tolerance = if i < 3 { 0.02 } else { 0.1 };
        assert!((fit - flight).abs() < tolerance, "mean {i}: {fit} vs {flight} at {t_s} s");
    }
    // Too few throws: a named error.
    fs::write(
        dir.path("few.toml"),
        "[[throw]]\nrelease_position = [0, 1.7, 4]\nrelease_velocity = [0, 4, -3]\n",
    )
    .unwrap();
    let out = eyecatch(&["prior", "--scenarios", "few.toml"], &dir.0);
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr(&out).contains("at least 8 throws"), "{}", stderr(&out));
}

#[test]
fn the_printed_world_config_is_a_world_file() {
    let dir = TempDir::new("world");
    let out = eyecatch(&["config", "--print-default", "--world"], &dir.0);
    assert!(out.status.success(), "{}", stderr(&out));
    let text = String::from_utf8(out.stdout).unwrap();
    for table in ["[throw]", "[camera]", "[arm]", "[hand]", "[judge]", "[timing]"] {
        assert!(text.contains(table), "{table} missing");
    }
    assert!(text.contains("[contact]"), "[contact] missing");
    // Read back as it is, then with one change the judge refuses: the file is what is read.
    fs::write(dir.path("w.toml"), &text).unwrap();
    let out = eyecatch(&["throw", "--world", "w.toml"], &dir.0);
    assert!(out.status.success(), "{}", stderr(&out));
    let changed = text.replace("min_enclosing_bodies = 3", "min_enclosing_bodies = 6");
    assert_ne!(changed, text);
    fs::write(dir.path("w.toml"), changed).unwrap();
    let out = eyecatch(&["throw", "--world", "w.toml"], &dir.0);
    assert!(!out.status.success());
    assert!(stderr(&out).contains("judge.min_enclosing_bodies"), "{}", stderr(&out));
}

/// A rendered frame with the ball at a known place, written as PNG.
fn ball_png(dir: &TempDir, name: &str, centre_m: [f64; 3]) -> (PathBuf, [f64; 2]) {
    use host_sim::world::render::{self, BallLook, Scene};
    use nalgebra::Vector3;
    use rand::SeedableRng;
    let scene = Scene {
        ball: Some(BallLook { centre_m: Vector3::from(centre_m), ..BallLook::default() }),
        ..Scene::default()
    };
    let image = render::render(&scene, &mut rand_chacha::ChaCha8Rng::seed_from_u64(1)).unwrap();
    let path = dir.path(name);
    host_sim::files::image_io::write_png(&path, &image).unwrap();
    let truth = render::truth(&scene).unwrap();
    (path, [truth.normalized.x, truth.normalized.y])
}

#[test]
fn detect_reports_each_frame_as_a_json_line() {
    let dir = TempDir::new("detect");
    let (ball, truth) = ball_png(&dir, "ball.png", [0.2, -0.1, 1.2]);
    let (empty, _) = {
        use host_sim::world::render::{self, Scene};
        use rand::SeedableRng;
        let image = render::render(
            &Scene { ball: None, ..Scene::default() },
            &mut rand_chacha::ChaCha8Rng::seed_from_u64(2),
        )
        .unwrap();
        let path = dir.path("empty.png");
        host_sim::files::image_io::write_png(&path, &image).unwrap();
        (path, ())
    };
    let out = eyecatch(&["detect", ball.to_str().unwrap(), empty.to_str().unwrap()], &dir.0);
    assert!(out.status.success(), "{}", stderr(&out));
    let lines: Vec<Value> =
        String::from_utf8(out.stdout).unwrap().lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(lines.len(), 2);
    assert_eq!(lines[0]["found"], true);
    let (x, y) = (lines[0]["X"].as_f64().unwrap(), lines[0]["Y"].as_f64().unwrap());
    assert!(((x - truth[0]).powi(2) + (y - truth[1]).powi(2)).sqrt() * 400.0 < 0.5, "{x} {y} vs {truth:?}");
    assert!(
        lines[0]["u"].is_number() && lines[0]["v"].is_number() && lines[0]["area"].as_u64().unwrap() > 100
    );
    assert_eq!(lines[1]["found"], false);
    assert!(lines[1]["reason"].is_string());

    // A RoI that misses the ball: not found; one around it: found.
    let u = lines[0]["u"].as_f64().unwrap() as i64;
    let out = eyecatch(&["detect", "--roi", "0,0,60,60", ball.to_str().unwrap()], &dir.0);
    let line: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(line["found"], false);
    let roi = format!("{},{},150,150", (u - 75).max(0), 60);
    let out = eyecatch(&["detect", "--roi", &roi, ball.to_str().unwrap()], &dir.0);
    let line: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(line["found"], true, "{line}");

    // A file that is not a PNG gets its own line and a non-zero exit, after the others.
    fs::write(dir.path("junk.png"), b"not an image").unwrap();
    let out = eyecatch(&["detect", "junk.png", ball.to_str().unwrap()], &dir.0);
    assert_eq!(out.status.code(), Some(2));
    let lines: Vec<Value> =
        String::from_utf8(out.stdout).unwrap().lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(
        (lines[0]["found"].clone(), lines[1]["found"].clone()),
        (Value::Bool(false), Value::Bool(true))
    );
    assert!(lines[0]["reason"].as_str().unwrap().contains("unreadable"));
}

#[test]
fn a_ros_calibration_becomes_the_camera_table_and_drives_detection() {
    let dir = TempDir::new("camera");
    let yaml = "image_width: 500\nimage_height: 375\ncamera_name: hand\ncamera_matrix:\n  rows: 3\n  cols: 3\n  data: [400.0, 0.0, 249.5, 0.0, 400.0, 187.0, 0.0, 0.0, 1.0]\ndistortion_model: plumb_bob\ndistortion_coefficients:\n  rows: 1\n  cols: 5\n  data: [0.0, 0.0, 0.0, 0.0, 0.0]\n";
    fs::write(dir.path("hand.yaml"), yaml).unwrap();
    let out = eyecatch(&["camera", "hand.yaml"], &dir.0);
    assert!(out.status.success(), "{}", stderr(&out));
    let table = String::from_utf8(out.stdout).unwrap();
    assert!(table.contains("[camera]") && table.contains("fx_px = 400.0"), "{table}");
    // The printed table is a config file.
    fs::write(dir.path("camera.toml"), &table).unwrap();
    let (ball, _) = ball_png(&dir, "ball.png", [-0.1, 0.05, 1.0]);
    for args in [["--camera", "hand.yaml"], ["--config", "camera.toml"]] {
        let out = eyecatch(&["detect", args[0], args[1], ball.to_str().unwrap()], &dir.0);
        assert!(out.status.success(), "{}", stderr(&out));
        let line: Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!(line["found"], true);
    }
    // A calibration for another image size is refused, naming both sizes, on the frame's line.
    fs::write(dir.path("vga.yaml"), yaml.replace("500", "640").replace("375", "480")).unwrap();
    let out = eyecatch(&["detect", "--camera", "vga.yaml", ball.to_str().unwrap()], &dir.0);
    assert_eq!(out.status.code(), Some(2));
    let line: Value = serde_json::from_slice(&out.stdout).unwrap();
    let error = line["error"].as_str().unwrap();
    assert!(error.contains("500×375") && error.contains("640×480"), "{error}");
    assert!(stderr(&out).contains("1 of 1 frames failed"), "{}", stderr(&out));
}

#[test]
fn fk_prints_the_published_home_flange_pose_and_the_camera_in_the_world() {
    let dir = TempDir::new("fk");
    let out = eyecatch(&["fk", "--base", "--q", "0,-0.1485,-2.0406,0,-0.8449,0"], &dir.0);
    assert!(out.status.success(), "{}", stderr(&out));
    let pose: Value = serde_json::from_slice(&out.stdout).unwrap();
    // docs/design.md §5: the home flange at (0.80, 0, 1.00) m in the arm's base.
    assert!(distance(vector(&pose["position"]), [0.80, 0.0, 1.00]) < 2e-3, "{pose}");
    let q = pose["quaternion"].as_array().unwrap();
    let norm: f64 = q.iter().map(|x| x.as_f64().unwrap().powi(2)).sum();
    assert!((norm - 1.0).abs() < 1e-12 && pose["rotation"].as_array().unwrap().len() == 3);
    // The camera in the world: the optical axis (third column) 30° above horizontal, +z.
    let out = eyecatch(&["fk", "--q", "0,0,-0.1485,-2.0406,0,-0.8449,0"], &dir.0);
    let pose: Value = serde_json::from_slice(&out.stdout).unwrap();
    let r = |i: usize, j: usize| pose["rotation"][i][j].as_f64().unwrap();
    assert!((r(1, 2) - 0.5).abs() < 0.01 && r(2, 2) > 0.85, "{pose}");
    // Wrong joint count and bad numbers: exit 2 with a message.
    let out = eyecatch(&["fk", "--q", "1,2"], &dir.0);
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr(&out).contains("7 are needed"));
    let out = eyecatch(&["fk", "--q", "1,x"], &dir.0);
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn fk_moves_a_users_arm_from_a_toml_robot_file_or_a_urdf() {
    let dir = TempDir::new("fk-robot");
    let (l1, l2) = (0.7, 0.45);
    let toml = format!(
        "tool = {{ xyz = [{l2}, 0, 0] }}\n[[joint]]\nname = \"shoulder\"\ntype = \"revolute\"\naxis = [0, 0, 1]\n\
         [[joint]]\nname = \"elbow\"\ntype = \"revolute\"\nxyz = [{l1}, 0, 0]\naxis = [0, 0, 1]\n"
    );
    fs::write(dir.path("planar.toml"), &toml).unwrap();
    let joint = |name: &str, kind: &str, parent: &str, child: &str, xyz: &str| {
        format!(
            "<joint name=\"{name}\" type=\"{kind}\"><origin xyz=\"{xyz}\" rpy=\"0 0 0\"/><parent link=\"{parent}\"/>\
             <child link=\"{child}\"/><axis xyz=\"0 0 1\"/></joint>"
        )
    };
    let urdf = format!(
        "<robot name=\"planar\"><link name=\"base\"/><link name=\"upper\"/><link name=\"spacer\"/>\
         <link name=\"fore\"/><link name=\"hand\"/>{}{}{}{}</robot>",
        joint("shoulder", "continuous", "base", "upper", "0 0 0"),
        joint("spacer", "fixed", "upper", "spacer", &format!("{} 0 0", l1 / 2.0)),
        joint("elbow", "revolute", "spacer", "fore", &format!("{} 0 0", l1 / 2.0)),
        joint("palm", "fixed", "fore", "hand", &format!("{l2} 0 0")),
    );
    fs::write(dir.path("planar.urdf"), &urdf).unwrap();
    for (q1, q2) in [(0.0_f64, 0.0_f64), (0.4, -1.3), (-2.2, 2.9)] {
        let want = [l1 * q1.cos() + l2 * (q1 + q2).cos(), l1 * q1.sin() + l2 * (q1 + q2).sin(), 0.0];
        let q = format!("{q1},{q2}");
        for args in [["--robot", "planar.toml", "", ""], ["--urdf", "planar.urdf", "--tip", "hand"]] {
            let args: Vec<&str> = ["fk"].into_iter().chain(args).filter(|a| !a.is_empty()).collect();
            let out = eyecatch(&[&args[..], &["--q", &q]].concat(), &dir.0);
            assert!(out.status.success(), "{args:?}: {}", stderr(&out));
            let pose: Value = serde_json::from_slice(&out.stdout).unwrap();
            assert!(distance(vector(&pose["position"]), want) <= 1e-12, "{args:?} {q}: {pose}");
            let r = |i: usize, j: usize| pose["rotation"][i][j].as_f64().unwrap();
            assert!((r(0, 0) - (q1 + q2).cos()).abs() < 1e-12 && (r(2, 2) - 1.0).abs() < 1e-12, "{pose}");
        }
    }
    // Errors: exit 2 and a message naming the file and the problem.
    let fails = |args: &[&str], needle: &str| {
        let out = eyecatch(args, &dir.0);
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        assert!(stderr(&out).contains(needle), "{args:?}: {}", stderr(&out));
    };
    fails(&["fk", "--robot", "planar.toml", "--q", "1,2,3"], "2 are needed");
    fails(&["fk", "--urdf", "planar.urdf", "--tip", "fore", "--q", "1"], "2 are needed");
    fails(&["fk", "--base", "--robot", "planar.toml", "--q", "1,2"], "cannot be used with");
    fails(&["fk", "--urdf", "planar.urdf", "--q", "1,2"], "--tip");
    fails(&["fk", "--urdf", "planar.urdf", "--tip", "claw", "--q", "1,2"], "planar.urdf: link \"claw\"");
    fs::write(dir.path("zero.toml"), toml.replacen("axis = [0, 0, 1]", "axis = [0, 0, 0]", 1)).unwrap();
    fails(
        &["fk", "--robot", "zero.toml", "--q", "1,2"],
        "zero.toml: line 5, column 8: joint #1 (\"shoulder\") axis",
    );
    fs::write(dir.path("typo.toml"), toml.replace("\"revolute\"", "\"revolving\"")).unwrap();
    fails(&["fk", "--robot", "typo.toml", "--q", "1,2"], "typo.toml: TOML parse error at line 4");
    fs::write(dir.path("float.urdf"), urdf.replace("\"continuous\"", "\"floating\"")).unwrap();
    fails(&["fk", "--urdf", "float.urdf", "--tip", "hand", "--q", "1,2"], "joint \"shoulder\"");
    fails(&["fk", "--robot", "missing.toml", "--q", "1"], "missing.toml: cannot read");
}

/// An output that cannot be written fails before the work, not after it: a campaign into a
/// missing directory, a throw whose `--out` is a file or whose `--record` has no directory.
/// Nothing ran, so nothing was printed.
#[test]
fn outputs_that_cannot_be_written_fail_before_the_work() {
    let dir = TempDir::new("outputs");
    fs::write(dir.path("a_file"), "").unwrap();
    let cases: [(&[&str], &str); 3] = [
        (
            &["campaign", "--throws", "100", "--json", "missing/x.json"],
            "cannot write missing/x.json: its directory does not exist",
        ),
        (&["throw", "--out", "a_file"], "cannot write a_file: File exists"),
        (
            &["throw", "--out", "out", "--record", "missing/t.mcap"],
            "cannot write missing/t.mcap: its directory does not exist",
        ),
    ];
    for (args, said) in cases {
        let out = eyecatch(args, &dir.0);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {}", stderr(&out));
        assert!(stderr(&out).contains(said), "{args:?}: {}", stderr(&out));
        assert!(out.stdout.is_empty(), "{args:?} ran: {}", String::from_utf8_lossy(&out.stdout));
    }
}

#[test]
fn counts_that_would_run_nothing_are_refused_before_any_work() {
    // `--throws 0` reported "within_bounds": true over no evidence; `--threads 0` ran no
    // worker (issue 16, defect 6).
    let dir = TempDir::new("zero-counts");
    for args in [
        &["campaign", "--throws", "0"][..],
        &["campaign", "--throws", "2", "--threads", "0"],
        &["campaign", "--throws", "2", "--threads", "100000"],
        &["rt-sim", "--throws", "0"],
    ] {
        let out = eyecatch(args, &dir.0);
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        assert!(stderr(&out).contains("invalid value"), "{args:?}: {}", stderr(&out));
    }
}

#[test]
fn a_configs_camera_is_what_the_simulated_firmware_is_given_and_the_report_says_so() {
    let dir = TempDir::new("given-camera");
    let calibration = dir.path("calibrated.toml");
    fs::write(&calibration, "[camera]\nfx_px = 404.0\nfy_px = 403.0\n").unwrap();
    let plain = dir.path("plain.toml");
    fs::write(&plain, "[catch]\nstop_s = 0.3\n").unwrap();
    for (config, said, json) in
        [(&calibration, "the config's [camera]", "config"), (&plain, "the world's draw", "drawn")]
    {
        let out_dir = dir.path(json);
        let out = eyecatch(
            &[
                "throw",
                "--seed",
                "2",
                "--config",
                config.to_str().unwrap(),
                "--out",
                out_dir.to_str().unwrap(),
            ],
            &dir.0,
        );
        assert!(out.status.success(), "{}", stderr(&out));
        let report = String::from_utf8(out.stdout).unwrap();
        assert!(report.contains(&format!("camera calibration given to the firmware: {said}")), "{report}");
        assert_eq!(json_file(&out_dir.join("throw.json"))["camera_calibration"], json);
    }
}

/// `--record` over an existing file is refused before the work, naming it (a log of
/// yesterday's throw is not overwritten by a typo), unless `--force` (issue 16, defect B).
#[test]
fn a_record_over_an_existing_file_is_refused_unless_forced() {
    let dir = TempDir::new("force");
    fs::write(dir.path("kept.mcap"), "yesterday's catch").unwrap();
    let out = eyecatch(&["throw", "--out", "out", "--record", "kept.mcap"], &dir.0);
    assert_eq!(out.status.code(), Some(1), "{}", stderr(&out));
    let said = "cannot write kept.mcap: it exists; give --force to overwrite it";
    assert!(stderr(&out).contains(said), "{}", stderr(&out));
    assert!(out.stdout.is_empty(), "it ran: {}", String::from_utf8_lossy(&out.stdout));
    assert_eq!(fs::read(dir.path("kept.mcap")).unwrap(), b"yesterday's catch");
    let out = eyecatch(&["throw", "--out", "out", "--record", "kept.mcap", "--force"], &dir.0);
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(fs::read(dir.path("kept.mcap")).unwrap().starts_with(b"\x89MCAP"));
}

/// A `--record-dir` that already holds a throw's log is refused before any throw runs,
/// unless `--force` (issue 16, defect 8: campaign and rt-sim overwrote them silently).
#[test]
fn a_record_dir_holding_logs_is_refused_unless_forced() {
    let dir = TempDir::new("record-dir-force");
    fs::create_dir_all(dir.path("logs")).unwrap();
    fs::write(dir.path("logs/throw_0001.mcap"), "yesterday's throw").unwrap();
    for command in ["campaign", "rt-sim"] {
        let out = eyecatch(&[command, "--throws", "2", "--record-dir", "logs"], &dir.0);
        assert_eq!(out.status.code(), Some(1), "{command}: {}", stderr(&out));
        assert!(
            stderr(&out).contains("cannot write logs/throw_0001.mcap: it exists; give --force"),
            "{}",
            stderr(&out)
        );
        assert!(!dir.path("logs/throw_0000.mcap").exists(), "{command} ran a throw");
    }
    assert_eq!(fs::read(dir.path("logs/throw_0001.mcap")).unwrap(), b"yesterday's throw");
    let out = eyecatch(&["campaign", "--throws", "2", "--record-dir", "logs", "--force"], &dir.0);
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(fs::read(dir.path("logs/throw_0001.mcap")).unwrap().starts_with(b"\x89MCAP"));
}
