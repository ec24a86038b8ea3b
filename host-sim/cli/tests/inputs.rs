//! End to end: the `eyecatch` binary on inputs too large, endless or wrong (issue 16).
//!
//! Runs that could exhaust memory are made under a 1 GiB address-space limit, so a
//! regression fails here instead of taking the machine with it.

use std::fs;
use std::path::Path;
use std::process::{Command, Output};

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

#[test]
fn estimate_refuses_an_endless_file_naming_the_limit() {
    let dir = TempDir::new("endless");
    let out = eyecatch_in_1_gib(&["estimate", "/dev/zero"], &dir.0);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(
        stderr(&out).contains("/dev/zero: too large: more than 16 MiB, the most an observation file may be"),
        "{}",
        stderr(&out)
    );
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
