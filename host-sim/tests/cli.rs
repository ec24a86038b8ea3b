//! End to end: the built `eyecatch` binary on the demo, on its own output, and on bad input.

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use serde_json::Value;

/// A fresh directory under the system temp dir, unique to this process and test.
struct TempDir(PathBuf);

impl TempDir {
    fn new(name: &str) -> Self {
        let dir = std::env::temp_dir().join(format!("eyecatch-cli-{}-{name}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        fs::create_dir_all(&dir).unwrap();
        Self(dir)
    }

    fn path(&self, file: &str) -> PathBuf {
        self.0.join(file)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = fs::remove_dir_all(&self.0);
    }
}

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
fn without_a_subcommand_the_demo_runs_into_out() {
    let dir = TempDir::new("default");
    let out = eyecatch(&[], &dir.0);
    assert!(out.status.success(), "{}", stderr(&out));
    for file in ["demo_obs.csv", "demo_truth.json", "demo_estimate.json"] {
        assert!(dir.path("out").join(file).is_file(), "{file}");
    }
    assert!(String::from_utf8(out.stdout).unwrap().contains("out/demo_estimate.json"));
}
