//! `eyecatch throw` (and the default `cargo run --release`): one simulated catch, end to
//! end — the thrower, the honest world, the firmware on its 2 ms schedule through the hal
//! runner, the judge — with a summary for people and files for plots:
//!
//! - `throw.json`: the report, with the judge's verdict,
//! - `throw_ticks.csv`: every tick's phase, planned camera position, joint command,
//!   camera twist, detection and interception point,
//! - `throw_truth.csv`: the world's truth every 0.5 ms: ball, palm, finger closure,
//! - `throw_3d`, `throw_interceptions`, `throw_interception_error` (PNG and SVG): the
//!   paper's Fig. 3 and Fig. 4, and the interception point's error against time to catch.

use std::io::{self, Write};
use std::path::{Path, PathBuf};

use firmware::catcher::{CatcherConfig, TICK_S};

use crate::error::CliError;
use crate::output::{check_file_target, make_dir, write_file, write_json};
use host_sim::files::target::Existing;
use host_sim::rig::{CameraCalibration, LogRequest, Recorders, ThrowReport, Trace, run_throw_recorded};
use host_sim::world::config::WorldConfig;

/// Which throw, and whether to record it.
#[derive(Clone, Copy, Debug)]
pub struct ThrowRun<'a> {
    /// The campaign seed.
    pub seed: u64,
    /// The throw's index in it.
    pub index: u64,
    /// Record it into this MCAP log.
    pub record: Option<&'a Path>,
    /// Without the frames' pixels.
    pub without_frames: bool,
    /// Whether an existing `record` file may be replaced.
    pub existing: Existing,
}

/// Runs a throw, writes its files into `out_dir` and its summary to `out`.
pub fn run(
    world: &WorldConfig,
    firmware: &CatcherConfig,
    run: &ThrowRun<'_>,
    out_dir: &Path,
    out: &mut impl Write,
) -> Result<ThrowReport, CliError> {
    let &ThrowRun { seed, index, record, without_frames, existing } = run;
    make_dir(out_dir)?;
    if let Some(path) = record {
        check_file_target(path, existing)?;
    }
    let mut trace = Trace::new();
    let log = record.map(|path| LogRequest { path, frames: !without_frames });
    let recorders = Recorders { trace: Some(&mut trace), log, ..Default::default() };
    let report = run_throw_recorded(world, firmware, seed, index, recorders).map_err(CliError::Rig)?;
    let mut files =
        vec![out_dir.join("throw.json"), out_dir.join("throw_ticks.csv"), out_dir.join("throw_truth.csv")];
    write_file(&files[0], |w| write_json(w, &report))?;
    write_file(&files[1], |w| write_ticks(w, &trace))?;
    write_file(&files[2], |w| write_truth(w, &report))?;
    files.extend(crate::plots::write_throw_plots(out_dir, &report, &trace).map_err(CliError::Plot)?);
    files.extend(record.map(Path::to_path_buf));
    summary(out, seed, &report, &files).map_err(CliError::Stdout)?;
    Ok(report)
}

fn summary(out: &mut impl Write, seed: u64, r: &ThrowReport, files: &[PathBuf]) -> io::Result<()> {
    writeln!(
        out,
        "eyecatch: throw {} of campaign seed {seed}, simulated world, firmware on its 2 ms ticks",
        r.index
    )?;
    let phases: Vec<String> =
        r.phases.iter().map(|(tick, p)| format!("{p} at {:.3} s", *tick as f64 * TICK_S)).collect();
    writeln!(out, "  phases: {}", phases.join(", "))?;
    writeln!(
        out,
        "  estimates published: {}; every tick within its work bounds: {}",
        r.estimates, r.within_bounds
    )?;
    writeln!(
        out,
        "  camera calibration given to the firmware: {}",
        match r.camera_calibration {
            CameraCalibration::Config => "the config's [camera]",
            CameraCalibration::Drawn =>
                "the world's draw (its true camera with [camera.calibration]'s error)",
        }
    )?;
    if let Some(e) = r.final_interception_error_m {
        writeln!(out, "  final interception point: {:.1} cm from the ball's true path", e * 100.0)?;
    }
    match r.verdict.as_ref().and_then(|v| v.contact) {
        Some(c) => writeln!(
            out,
            "  contact at {:.3} s, {:.1} cm from the palm centre, {:.2} m/s relative, palm {:.0}° off the ball's approach",
            c.t_s,
            c.point_in_palm.norm() * 100.0,
            c.relative_speed_m_s,
            c.facing_angle_deg
        )?,
        None => writeln!(
            out,
            "  no contact: closest approach {:.1} cm",
            r.verdict.as_ref().map_or(f64::NAN, |v| v.closest_approach_m * 100.0)
        )?,
    }
    let verdict = if r.caught {
        "CAUGHT".to_string()
    } else if r.intercepted {
        format!("intercepted, not caught ({})", r.miss.map_or("?", |m| m.name()))
    } else {
        format!("missed ({})", r.miss.map_or("?", |m| m.name()))
    };
    writeln!(out, "  verdict (ground truth): {verdict}")?;
    let names: Vec<String> = files.iter().map(|f| f.display().to_string()).collect();
    writeln!(out, "  files: {}", names.join(", "))
}

fn write_ticks(w: &mut impl Write, trace: &Trace) -> io::Result<()> {
    writeln!(
        w,
        "tick,t_s,phase,planned_x,planned_y,planned_z,q0,q1,q2,q3,q4,q5,q6,v_x,v_y,v_z,w_x,w_y,w_z,\
         detection_u_px,detection_v_px,estimate,interception_t_s,interception_x,interception_y,interception_z"
    )?;
    for (k, o) in trace.iter().enumerate() {
        let p = o.telemetry.planned_position;
        write!(w, "{k},{:.3},{:?},{},{},{}", k as f64 * TICK_S, o.phase, p.x, p.y, p.z)?;
        match o.arm {
            Some(a) => a.q.iter().try_for_each(|q| write!(w, ",{q}"))?,
            None => write!(w, ",,,,,,,")?,
        }
        o.telemetry.twist.iter().try_for_each(|x| write!(w, ",{x}"))?;
        match o.telemetry.detection {
            Some(d) => write!(w, ",{},{}", d.u_px, d.v_px)?,
            None => write!(w, ",,")?,
        }
        write!(w, ",{}", u8::from(o.telemetry.estimate.is_some()))?;
        match o.telemetry.interception {
            Some((t, p)) => writeln!(w, ",{t},{},{},{}", p.x, p.y, p.z)?,
            None => writeln!(w, ",,,,")?,
        }
    }
    Ok(())
}

fn write_truth(w: &mut impl Write, report: &ThrowReport) -> io::Result<()> {
    writeln!(
        w,
        "t_s,ball_x,ball_y,ball_z,palm_x,palm_y,palm_z,normal_x,normal_y,normal_z,closure,\
         ball_in_palm_x,ball_in_palm_y,ball_in_palm_z,touches,in_cage,near_bodies,impulse_n_s,\
         finger_load,contact_phase,check_move"
    )?;
    for s in &report.truth {
        let (b, p) = (s.ball_p, s.palm.translation.vector);
        let n = s.palm.rotation * nalgebra::Vector3::z();
        let q = s.ball_in_palm();
        writeln!(
            w,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            s.t_s,
            b.x,
            b.y,
            b.z,
            p.x,
            p.y,
            p.z,
            n.x,
            n.y,
            n.z,
            s.closure,
            q.x,
            q.y,
            q.z,
            s.touches,
            u8::from(s.in_cage),
            s.near_bodies,
            s.impulse_n_s,
            s.finger_load,
            u8::from(s.contact_phase),
            u8::from(s.check_move)
        )?;
    }
    Ok(())
}
