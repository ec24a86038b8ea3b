//! `eyecatch-rt wcet` end to end, checked by counting (its timings are this machine's):
//! every tick is timed once, as a whole and per task, the work stays inside the declared
//! bounds, the heaviest tick it names is one that `--only-tick` can run alone, and the
//! budgets exceeded are read off the report.

use std::process::Command;

use host_sim::rig::WorldConfig;
use host_sim::wcet::{WcetRequest, run};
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
    // Every task of the static schedule, in DESIGN.md §3's order, timed in every tick
    // (those it had no work in too), against its budget.
    let tasks = r["tasks"].as_array().unwrap();
    let names: Vec<_> = tasks.iter().map(|t| t["task"].as_str().unwrap()).collect();
    assert_eq!(names, ["vision", "estimator", "planner", "servo"]);
    for t in tasks {
        assert_eq!(t["ticks"], 1200, "{t}");
        assert!(t["budget_us"].as_f64().unwrap() > 0.0, "{t}");
        let spread =
            ["min_us", "p50_us", "p99_us", "p999_us", "max_us"].map(|q| t["fastest"][q].as_f64().unwrap());
        assert!(spread.is_sorted(), "{t}");
    }
    // Every task does work in a throw.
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

#[test]
fn exceeded_names_each_task_over_its_budget_then_the_tick() {
    let request =
        WcetRequest { ticks: 100, repeats: 1, seed: 1, logs: Vec::new(), world: WorldConfig::default() };
    let mut report = run(&request, None, None).unwrap();
    // No time is negative, and none is infinite.
    let mut budgets = |us: f64| {
        report.tasks.iter_mut().for_each(|t| t.budget_us = us);
        report.budget_us = us;
        report.exceeded()
    };
    assert_eq!(budgets(-1.0), ["vision", "estimator", "planner", "servo", "tick"]);
    assert!(budgets(f64::INFINITY).is_empty());
}
