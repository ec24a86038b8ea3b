//! `eyecatch-rt wcet` end to end, checked by counting (its timings are this machine's):
//! every tick is timed and classed once, the work stays inside the declared bounds, and
//! the heaviest tick it names is one that `--only-tick` can run alone.

use std::process::Command;

use serde_json::Value;

fn wcet(args: &[&str]) -> Value {
    let out = Command::new(env!("CARGO_BIN_EXE_eyecatch-rt")).arg("wcet").args(args).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).unwrap()
}

#[test]
fn every_tick_is_timed_once_within_the_work_bounds_and_the_heaviest_runs_alone() {
    let r = wcet(&["--ticks", "1200", "--repeats", "2", "--no-rt"]);
    assert_eq!(r["ticks"], 1200);
    let classes = r["classes"].as_array().unwrap();
    assert_eq!(classes.iter().map(|c| c["ticks"].as_u64().unwrap()).sum::<u64>(), 1200);
    // Every class of the static schedule occurs in a throw.
    for class in ["planner", "estimator", "vision", "servo"] {
        assert!(classes.iter().any(|c| c["class"] == class), "{class} missing: {classes:?}");
    }
    for task in ["pixels", "lm_observations", "candidates", "reach_steps"] {
        let (most, bound) = (r["max_work"][task].as_u64().unwrap(), r["work_bounds"][task].as_u64().unwrap());
        assert!(most > 0 && most <= bound, "{task}: {most} of {bound}");
    }
    // Fastest ≤ slowest, tick by tick, so also their maxima.
    assert!(r["fastest"]["max_us"].as_f64().unwrap() <= r["slowest"]["max_us"].as_f64().unwrap());
    let h = &r["heaviest"];
    let at = format!("{}:{}", h["log_index"], h["tick"]);
    let alone = wcet(&["--only-tick", &at, "--no-rt"]);
    assert_eq!(alone["ticks"], 0);
}
