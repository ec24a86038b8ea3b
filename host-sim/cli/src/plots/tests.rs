use firmware::catcher::{CatcherConfig, Phase};
use nalgebra::{Isometry3, Translation3, UnitQuaternion};

use super::*;
use host_sim::rig::{Recorders, WorldConfig, run_throw_recorded};
use host_sim::world::judge::{Contact, Verdict};

/// A real throw (seed 1, throw 0), run once: the data of one test and the template
/// of the others' structs.
fn real() -> &'static (ThrowReport, Trace) {
    static RUN: OnceLock<(ThrowReport, Trace)> = OnceLock::new();
    RUN.get_or_init(|| {
        let mut trace = Trace::new();
        let recorders = Recorders { trace: Some(&mut trace), ..Default::default() };
        let report =
            run_throw_recorded(&WorldConfig::default(), &CatcherConfig::default(), 1, 0, recorders).unwrap();
        (report, trace)
    })
}

fn outputs(phase: Phase) -> Outputs {
    let mut o = real().1[0];
    o.phase = phase;
    o.telemetry.interception = None;
    o.telemetry.committed = None;
    o.telemetry.planned_position = Vector3::zeros();
    o
}

fn report(truth: Vec<TruthSample>, contact_s: Option<f64>) -> ThrowReport {
    let mut report = real().0.clone();
    report.index = 7;
    report.truth = truth;
    report.phases = vec![(0, "WaitForThrow".to_string()), (10, "Baseline".to_string())];
    let contact = contact_s.map(|t_s| Contact {
        t_s,
        body: host_sim::world::contact::Body::PalmFace,
        point_in_palm: nalgebra::Vector2::zeros(),
        relative_speed_m_s: 1.0,
        normal_speed_m_s: 1.0,
        tangential_speed_m_s: 0.0,
        facing_angle_deg: 0.0,
        closure: 0.0,
        finger_load: 0.0,
    });
    report.verdict = report.verdict.map(|v| Verdict { contact, ..v });
    report
}

/// A ball held still until 0.1 s, then flying toward a hand that moves to meet it.
fn synthetic(steps: usize) -> (Vec<TruthSample>, Trace) {
    let release_s = 0.1;
    let (p0, v0) = (Vector3::new(0.1, 1.7, 4.5), Vector3::new(-0.1, 2.5, -4.0));
    let g = Vector3::new(0.0, -9.81, 0.0);
    let truth = (0..steps)
        .map(|k| {
            let t_s = k as f64 * 5e-4;
            let tau = (t_s - release_s).max(0.0);
            let (ball_p, ball_v) = if t_s < release_s {
                (p0, Vector3::zeros())
            } else {
                (p0 + v0 * tau + g * (0.5 * tau * tau), v0 + g * tau)
            };
            let palm = Vector3::new(0.0, 1.0 + 0.1 * t_s, 0.8 + 0.2 * t_s);
            TruthSample {
                t_s,
                ball_p,
                ball_v,
                palm: Isometry3::from_parts(Translation3::from(palm), UnitQuaternion::identity()),
                palm_v: Vector3::new(0.0, 0.1, 0.2),
                closure: 0.0,
                touches: 0,
                in_cage: false,
                near_bodies: 0,
                impulse_n_s: 0.0,
                finger_load: 0.0,
                check_move: false,
                contact_phase: false,
            }
        })
        .collect::<Vec<_>>();
    let trace = (0..steps / 4)
        .map(|k| {
            let phase = match k {
                0..50 => Phase::WaitForThrow,
                50..200 => Phase::Baseline,
                200..400 => Phase::Tracking,
                400..500 => Phase::Committed,
                _ => Phase::ReturnHome,
            };
            let mut o = outputs(phase);
            let t = k as f64 * TICK_S;
            if k >= 50 {
                o.telemetry.planned_position = Vector3::new(0.0, 1.0 + 0.1 * t, 0.8 + 0.2 * t);
            }
            if (200..400).contains(&k) && k % 20 == 0 {
                let wobble = 0.2 / (1.0 + (k - 200) as f64 / 20.0);
                o.telemetry.interception = Some((t, Vector3::new(wobble, 1.1, 0.9 + wobble)));
            }
            o
        })
        .collect();
    (truth, trace)
}

fn check_files(files: &[PathBuf]) {
    assert_eq!(files.len(), 8);
    for f in files {
        let bytes = std::fs::read(f).unwrap();
        assert!(bytes.len() > 1000, "{} is {} bytes", f.display(), bytes.len());
        match f.extension().and_then(|e| e.to_str()) {
            Some("png") => assert!(bytes.starts_with(b"\x89PNG\r\n\x1a\n"), "{}", f.display()),
            Some("svg") => assert!(bytes.starts_with(b"<svg"), "{}", f.display()),
            _ => panic!("unexpected {}", f.display()),
        }
    }
}

fn out_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("eyecatch-plots-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

#[test]
fn plots_a_real_throw() {
    let (report, trace) = real();
    let dir = out_dir("real");
    let files = write_throw_plots(&dir, report, trace).unwrap();
    check_files(&files);
    let data = ThrowData::new(report, trace);
    assert!(!data.interceptions.is_empty() && data.chosen.is_some());
    // The flight starts at the release, not in the thrower's swing.
    let release = data.flight.first().copied().unwrap();
    let thrown = host_sim::rig::draw_throw(&WorldConfig::default(), 1, 0).release.p;
    assert!((release - thrown).norm() < 0.05, "{release} vs {thrown}");
    // The ball met the palm, and the contact plot marks it.
    assert!(!data.in_hand.is_empty());
    let svg = std::fs::read_to_string(dir.join("throw_contact.svg")).unwrap();
    assert!(svg.contains("touch: palm") && svg.contains("check move"));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn plots_a_synthetic_throw() {
    let (truth, trace) = synthetic(4000);
    let report = report(truth, Some(1.0));
    let dir = out_dir("full");
    let files = write_throw_plots(&dir, &report, &trace).unwrap();
    check_files(&files);
    let names: Vec<_> = files.iter().filter_map(|f| f.file_name()?.to_str()).collect();
    assert!(names.contains(&"throw_3d.png") && names.contains(&"throw_interceptions.svg"));
    assert!(names.contains(&"throw_interception_error.png"));
    let svg = std::fs::read_to_string(dir.join("throw_3d.svg")).unwrap();
    assert!(svg.contains("contact"));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn plots_data_finds_release_and_committed_point() {
    let (truth, trace) = synthetic(4000);
    assert_eq!(release_index(&truth), 200);
    let data = ThrowData::new(&report(truth, None), &trace);
    assert_eq!(data.interceptions.len(), 10);
    // No committed telemetry: the last point before the catch phase (tick 400).
    assert_eq!(data.chosen, data.interceptions.last().map(|i| i.p));
    assert_eq!(data.commit_s, Some(400.0 * TICK_S));
    assert_eq!(data.planned.len(), 1);
    let stages: Vec<_> = data.hand.iter().map(|(s, _)| *s).collect();
    assert_eq!(stages, [Stage::Before, Stage::Baseline, Stage::Tracking, Stage::Catch, Stage::After]);
    // The flight without contact stops at the floor.
    assert!(data.flight.last().is_some_and(|p| p.y < 0.0));
    assert!(data.interceptions.iter().all(|i| i.error_m.is_some_and(|e| e < 1.0)));
}

#[test]
fn plots_degenerate_data() {
    // Nothing at all.
    let dir = out_dir("empty");
    check_files(&write_throw_plots(&dir, &report(Vec::new(), None), &Trace::new()).unwrap());
    // A still world: no interceptions, no contact, no plan.
    let (truth, _) = synthetic(8);
    let trace: Trace = (0..2).map(|_| outputs(Phase::WaitForThrow)).collect();
    check_files(&write_throw_plots(&dir, &report(truth.clone(), None), &trace).unwrap());
    // A contact after the record ends, non-finite samples, interceptions and plans.
    let mut bad = truth;
    bad[3].ball_p = Vector3::new(f64::NAN, 1.0, f64::INFINITY);
    let mut trace = trace;
    trace[1].telemetry.interception = Some((f64::NAN, Vector3::new(f64::NAN, 0.0, 0.0)));
    trace[1].telemetry.planned_position = Vector3::new(f64::INFINITY, 0.0, 0.0);
    check_files(&write_throw_plots(&dir, &report(bad, Some(99.0)), &trace).unwrap());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn plots_name_the_file_they_cannot_write() {
    let dir = out_dir("blocked");
    std::fs::write(&dir, b"a file, not a directory").unwrap();
    let e = write_throw_plots(&dir, &report(Vec::new(), None), &Trace::new()).unwrap_err();
    assert!(e.to_string().starts_with(&dir.display().to_string()), "{e}");
    std::fs::remove_file(&dir).unwrap();
}

#[test]
fn plots_ramp_is_total() {
    assert_eq!(ramp(0, 0), ramp(5, 1));
    assert_eq!(ramp(0, 10), RGBColor(68, 1, 84));
    assert_eq!(ramp(9, 10), RGBColor(253, 231, 37));
    let _ = ramp(usize::MAX, 2);
}
