//! End to end: the `eyecatch` binary on inputs too large, endless or wrong (issue 16).
//!
//! Runs that could exhaust memory are made under a 1 GiB address-space limit, so a
//! regression fails here instead of taking the machine with it.

use std::fs;
use std::path::Path;
use std::process::{Command, Output};

use serde_json::Value;

mod common;

use common::TempDir;

fn eyecatch(args: &[&str], cwd: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_eyecatch")).args(args).current_dir(cwd).output().unwrap()
}

/// `eyecatch ARGS` with at most 1 GiB of address space.
fn eyecatch_in_1_gib(args: &[&str], cwd: &Path) -> Output {
    Command::new("sh")
        .arg("-c")
        .arg("ulimit -v 1048576 && exec \"$0\" \"$@\"")
        .arg(env!("CARGO_BIN_EXE_eyecatch"))
        .args(args)
        .current_dir(cwd)
        .output()
        .unwrap()
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

fn json_lines(out: &Output) -> Vec<Value> {
    String::from_utf8_lossy(&out.stdout).lines().map(|l| serde_json::from_str(l).unwrap()).collect()
}

#[test]
fn estimate_and_detect_refuse_an_endless_file_naming_the_limit() {
    let dir = TempDir::new("endless");
    let out = eyecatch_in_1_gib(&["estimate", "/dev/zero"], &dir.0);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(
        stderr(&out).contains("/dev/zero: too large: more than 16 MiB, the most an observation file may be"),
        "{}",
        stderr(&out)
    );
    let out = eyecatch_in_1_gib(&["detect", "/dev/zero"], &dir.0);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    let lines = json_lines(&out);
    assert_eq!(lines.len(), 1);
    let error = lines[0]["error"].as_str().unwrap_or_default();
    assert_eq!(error, "/dev/zero: too large: more than 64 MiB, the most a PNG file may be", "{}", lines[0]);
}

#[test]
fn a_config_file_just_over_its_limit_is_refused() {
    let dir = TempDir::new("config-limit");
    // Valid TOML (one comment line) of 1 MiB + 1 byte.
    let text = format!("#{}\n", "x".repeat((1 << 20) - 1));
    assert_eq!(text.len(), (1 << 20) + 1);
    fs::write(dir.path("big.toml"), &text).unwrap();
    fs::write(dir.path("obs.csv"), "t,cx,cy,cz,qw,qx,qy,qz,X,Y\n").unwrap();
    let out = eyecatch(&["estimate", "obs.csv", "--config", "big.toml"], &dir.0);
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr(&out).contains("big.toml: too large: more than 1 MiB, the most a config file may be"));
    // At the limit it is read (and then the empty observation file is the problem).
    fs::write(dir.path("big.toml"), &text[1..]).unwrap();
    let out = eyecatch(&["estimate", "obs.csv", "--config", "big.toml"], &dir.0);
    assert!(!stderr(&out).contains("too large"), "{}", stderr(&out));
}

fn scenario_throws(n: usize) -> String {
    "[[throw]]\nrelease_position = [0.1, 1.7, 4.4]\nrelease_velocity = [-0.1, 4.3, -3.5]\n".repeat(n)
}

#[test]
fn a_scenario_file_of_too_many_throws_is_refused_before_it_is_parsed() {
    let dir = TempDir::new("scenario-limit");
    fs::write(dir.path("many.toml"), scenario_throws(10_001)).unwrap();
    let out = eyecatch_in_1_gib(&["throw", "--scenarios", "many.toml", "--index", "3"], &dir.0);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(
        stderr(&out).contains("many.toml: more than 10000 throws, the most a scenario file may hold"),
        "{}",
        stderr(&out)
    );
    // A million throws: refused by size, not parsed into 3.5 GB.
    let million = scenario_throws(1_000_000);
    fs::write(dir.path("million.toml"), million).unwrap();
    let out = eyecatch_in_1_gib(&["campaign", "--scenarios", "million.toml", "--throws", "1"], &dir.0);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(stderr(&out).contains("million.toml: too large: more than 2 MiB"), "{}", stderr(&out));
}

#[test]
fn a_camera_too_large_for_the_world_is_refused_naming_the_field() {
    let dir = TempDir::new("camera-limit");
    for (size, field) in [
        ("width_px = 8192\nheight_px = 8192", "world.camera.intrinsics.width_px"),
        ("width_px = 4096\nheight_px = 4096", "world.camera.intrinsics"),
    ] {
        fs::write(dir.path("w.toml"), format!("[camera.intrinsics]\n{size}\n")).unwrap();
        let out = eyecatch_in_1_gib(&["throw", "--world", "w.toml", "--out", "out"], &dir.0);
        assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
        assert!(stderr(&out).contains(&format!("`{field}`: ")), "{}", stderr(&out));
        assert!(stderr(&out).contains("5038848 px (2592 × 1944)"), "{}", stderr(&out));
    }
}

/// A black RGB PNG of `w` × `h`.
fn black_png(path: &Path, w: u32, h: u32) {
    let image = host_sim::world::render::RgbImage::from_raw(w, h, vec![0; (3 * w * h) as usize]).unwrap();
    host_sim::files::image_io::write_png(path, &image).unwrap();
}

/// A rendered frame of the default camera with the ball in view.
fn ball_png(path: &Path) {
    use host_sim::world::render::{self, BallLook, Scene};
    use nalgebra::Vector3;
    use rand::SeedableRng;
    let scene = Scene {
        ball: Some(BallLook { centre_m: Vector3::new(0.1, 0.0, 1.2), ..BallLook::default() }),
        ..Scene::default()
    };
    let image = render::render(&scene, &mut rand_chacha::ChaCha8Rng::seed_from_u64(1)).unwrap();
    host_sim::files::image_io::write_png(path, &image).unwrap();
}

#[test]
fn detect_reports_a_bad_frame_on_its_line_and_goes_on() {
    let dir = TempDir::new("detect-batch");
    ball_png(&dir.path("ball.png"));
    // Wider than any frame the firmware takes (a small file).
    black_png(&dir.path("wide.png"), 8193, 1);
    let out = eyecatch(&["detect", "wide.png", "ball.png"], &dir.0);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    let lines = json_lines(&out);
    assert_eq!(lines.len(), 2, "{lines:?}");
    assert_eq!((&lines[0]["file"], &lines[0]["found"]), (&Value::from("wide.png"), &Value::from(false)));
    let error = lines[0]["error"].as_str().unwrap();
    assert!(error.starts_with("wide.png: the image is 8193×1 px: at most"), "{error}");
    assert_eq!(lines[1]["found"], true, "{}", lines[1]);
    assert!(stderr(&out).contains("1 of 2 frames failed"), "{}", stderr(&out));

    // A frame of another size than the calibration's: its own line, the next still searched.
    let yaml = "image_width: 500\nimage_height: 375\ncamera_matrix:\n  rows: 3\n  cols: 3\n  data: [400.0, 0.0, 249.5, 0.0, 400.0, 187.0, 0.0, 0.0, 1.0]\ndistortion_coefficients:\n  rows: 1\n  cols: 5\n  data: [0.0, 0.0, 0.0, 0.0, 0.0]\n";
    fs::write(dir.path("hand.yaml"), yaml).unwrap();
    black_png(&dir.path("vga.png"), 640, 480);
    let out = eyecatch(&["detect", "--camera", "hand.yaml", "vga.png", "ball.png"], &dir.0);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    let lines = json_lines(&out);
    assert_eq!(lines.len(), 2, "{lines:?}");
    assert_eq!(lines[0]["reason"], "wrong_size");
    assert_eq!(
        lines[0]["error"],
        "vga.png: the image is 640×480 px but the camera is calibrated for 500×375"
    );
    assert_eq!(lines[1]["found"], true, "{}", lines[1]);
}

#[test]
fn negative_numbers_are_invalid_values_not_unknown_arguments() {
    let dir = TempDir::new("negative");
    for args in [
        &["detect", "--roi", "-3", "x.png"][..],
        &["throw", "--index", "-3"],
        &["estimate", "x.csv", "--repeat", "-3"],
        &["prior", "--simulated", "-3"],
    ] {
        let out = eyecatch(args, &dir.0);
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        let e = stderr(&out);
        assert!(e.contains("invalid value '-3'") && !e.contains("unexpected argument"), "{args:?}: {e}");
    }
}

#[test]
fn a_prior_of_identical_throws_says_too_few_are_distinct() {
    let dir = TempDir::new("prior-identical");
    fs::write(dir.path("same.toml"), scenario_throws(10)).unwrap();
    let out = eyecatch(&["prior", "--scenarios", "same.toml"], &dir.0);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    let e = stderr(&out);
    assert!(e.contains("10 throws but 1 distinct") && e.contains("at least 7 distinct"), "{e}");
}
