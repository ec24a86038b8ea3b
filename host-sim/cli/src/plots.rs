//! The plots of one throw, after the paper's Figs. 3 and 4, each as PNG and SVG:
//!
//! - `throw_3d`: the ball's true flight from its release and the palm's true path (Fig. 3),
//! - `throw_interceptions`: the predicted interception points, the hand's real path and
//!   its planned path, in the (x–y) and (z–y) planes (Fig. 4),
//! - `throw_interception_error`: each predicted point's distance from the ball's true path.
//!
//! Text uses the bundled DejaVu Sans (`assets/`, Bitstream Vera licence), so no system
//! font or C library is needed.

use std::fmt;
use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use firmware::catcher::{Outputs, Phase, TICK_S};
use image::{ExtendedColorType, ImageFormat};
use nalgebra::Vector3;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::{FontStyle, register_font};

use host_sim::rig::{ThrowReport, Trace};
use host_sim::world::judge::TruthSample;

/// Every plot's size, px.
pub const SIZE: (u32, u32) = (1000, 750);

/// DejaVu Sans, registered as the family plotters' defaults use.
const FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");
const FAMILY: &str = "sans-serif";

/// Above this jerk the ball's acceleration jumped: the release from the glove's swing, m/s³.
const RELEASE_JERK_M_S3: f64 = 5000.0;

const GREEN_PATH: RGBColor = RGBColor(0, 150, 60);
const TRACK_PATH: RGBColor = RGBColor(40, 110, 220);
const BROWN: RGBColor = RGBColor(140, 70, 20);
const GREY: RGBColor = RGBColor(150, 150, 150);
const BALL: RGBColor = RGBColor(220, 40, 40);
/// Viridis, sampled: the order of the interception points.
const RAMP: [(u8, u8, u8); 5] = [(68, 1, 84), (59, 82, 139), (33, 145, 140), (94, 201, 98), (253, 231, 37)];

/// What went wrong with one plot file.
#[derive(Debug)]
pub enum PlotErrorKind {
    /// The bundled font could not be loaded.
    Font,
    /// The directory or the file could not be written.
    Write(std::io::Error),
    /// Drawing failed.
    Draw(String),
    /// The PNG could not be encoded or written.
    Encode(image::ImageError),
}

impl fmt::Display for PlotErrorKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Font => write!(f, "the bundled font could not be loaded"),
            Self::Write(e) => write!(f, "cannot write: {e}"),
            Self::Draw(e) => write!(f, "cannot draw the plot: {e}"),
            Self::Encode(e) => write!(f, "cannot write the PNG: {e}"),
        }
    }
}

/// A plot that could not be written: `FILE: problem`.
pub type PlotError = host_sim::files::FileError<PlotErrorKind>;

/// Writes the four plots into `dir` (created if needed); returns the files, PNG then SVG
/// for each.
pub fn write_throw_plots(dir: &Path, report: &ThrowReport, trace: &Trace) -> Result<Vec<PathBuf>, PlotError> {
    std::fs::create_dir_all(dir)
        .map_err(|e| PlotError { path: dir.to_path_buf(), kind: PlotErrorKind::Write(e) })?;
    let data = ThrowData::new(report, trace);
    let mut files = Vec::new();
    for figure in [Figure::Throw3d, Figure::Interceptions, Figure::InterceptionError, Figure::Contact] {
        files.extend(write_figure(dir, figure, &data)?);
    }
    Ok(files)
}

/// Registers the bundled font once.
fn font_ready() -> bool {
    static READY: OnceLock<bool> = OnceLock::new();
    *READY.get_or_init(|| register_font(FAMILY, FontStyle::Normal, FONT).is_ok())
}

#[derive(Clone, Copy)]
enum Figure {
    Throw3d,
    Interceptions,
    InterceptionError,
    Contact,
}

impl Figure {
    fn name(self) -> &'static str {
        match self {
            Self::Throw3d => "throw_3d",
            Self::Interceptions => "throw_interceptions",
            Self::InterceptionError => "throw_interception_error",
            Self::Contact => "throw_contact",
        }
    }

    fn draw<DB: DrawingBackend>(self, root: &DrawingArea<DB, Shift>, d: &ThrowData) -> Result<(), String> {
        root.fill(&WHITE).map_err(fail)?;
        match self {
            Self::Throw3d => draw_3d(root, d)?,
            Self::Interceptions => draw_interceptions(root, d)?,
            Self::InterceptionError => draw_error(root, d)?,
            Self::Contact => draw_contact(root, d)?,
        }
        root.present().map_err(fail)
    }
}

fn fail<E: std::error::Error + Send + Sync>(e: DrawingAreaErrorKind<E>) -> String {
    e.to_string()
}

fn write_figure(dir: &Path, figure: Figure, d: &ThrowData) -> Result<[PathBuf; 2], PlotError> {
    let png = dir.join(format!("{}.png", figure.name()));
    let svg = dir.join(format!("{}.svg", figure.name()));
    let error = |path: &Path, kind| PlotError { path: path.to_path_buf(), kind };
    if !font_ready() {
        return Err(error(&png, PlotErrorKind::Font));
    }
    let (w, h) = SIZE;
    let mut pixels = vec![255u8; w as usize * h as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut pixels, SIZE).into_drawing_area();
        figure.draw(&root, d).map_err(|e| error(&png, PlotErrorKind::Draw(e)))?;
    }
    image::save_buffer_with_format(&png, &pixels, w, h, ExtendedColorType::Rgb8, ImageFormat::Png)
        .map_err(|e| error(&png, PlotErrorKind::Encode(e)))?;
    let mut text = String::new();
    {
        let root = SVGBackend::with_string(&mut text, SIZE).into_drawing_area();
        figure.draw(&root, d).map_err(|e| error(&svg, PlotErrorKind::Draw(e)))?;
    }
    std::fs::write(&svg, text).map_err(|e| error(&svg, PlotErrorKind::Write(e)))?;
    Ok([png, svg])
}

/// Where the throw was when the hand was somewhere: the colour of its path.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Stage {
    /// Waiting for the release.
    Before,
    Baseline,
    Tracking,
    /// Committed and catching.
    Catch,
    /// Done, returning home, or stopped.
    After,
}

impl Stage {
    fn of(phase: Phase) -> Self {
        match phase {
            Phase::WaitForThrow => Self::Before,
            Phase::Baseline => Self::Baseline,
            Phase::Tracking => Self::Tracking,
            Phase::Committed | Phase::Catching => Self::Catch,
            Phase::Done(_) | Phase::ReturnHome | Phase::SafeStop => Self::After,
        }
    }

    /// From a phase's name in [`ThrowReport::phases`].
    fn named(name: &str) -> Self {
        match name {
            "WaitForThrow" => Self::Before,
            "Baseline" => Self::Baseline,
            "Tracking" => Self::Tracking,
            "Committed" | "Catching" => Self::Catch,
            _ => Self::After,
        }
    }

    fn style(self) -> (ShapeStyle, &'static str) {
        match self {
            Self::Before => (GREY.stroke_width(2), "hand: waiting"),
            Self::Baseline => (GREEN_PATH.stroke_width(3), "hand: baseline"),
            Self::Tracking => (TRACK_PATH.stroke_width(2), "hand: tracking"),
            Self::Catch => (BLACK.stroke_width(3), "hand: catch path"),
            Self::After => (GREY.mix(0.6).stroke_width(1), "hand: after"),
        }
    }
}

/// The stages by start time, s.
struct Stages(Vec<(f64, Stage)>);

impl Stages {
    fn new(report: &ThrowReport, trace: &Trace) -> Self {
        let mut stages: Vec<(f64, Stage)> = Vec::new();
        let mut push = |t: f64, s: Stage| {
            if stages.last().is_none_or(|(_, last)| *last != s) {
                stages.push((t, s));
            }
        };
        if trace.is_empty() {
            for (tick, name) in &report.phases {
                push(*tick as f64 * TICK_S, Stage::named(name));
            }
        } else {
            for (k, o) in trace.iter().enumerate() {
                push(k as f64 * TICK_S, Stage::of(o.phase));
            }
        }
        Self(stages)
    }

    fn at(&self, t: f64) -> Stage {
        let k = self.0.partition_point(|(start, _)| *start <= t);
        k.checked_sub(1).and_then(|i| self.0.get(i)).map_or(Stage::Before, |(_, s)| *s)
    }

    /// When the catch path began, s.
    fn commit_s(&self) -> Option<f64> {
        self.0.iter().find(|(_, s)| *s == Stage::Catch).map(|(t, _)| *t)
    }
}

/// One predicted interception point.
#[derive(Clone, Copy)]
struct Interception {
    /// The tick's time, s.
    t_s: f64,
    p: Vector3<f64>,
    /// Closest approach of the ball's true path, m.
    error_m: Option<f64>,
}

/// Everything the plots show, from the report and the trace.
struct ThrowData {
    title: String,
    /// The ball's true centre from release to contact (or the floor, or the record's end).
    flight: Vec<Vector3<f64>>,
    /// The palm's true path, in runs of one stage each (joined end to start).
    hand: Vec<(Stage, Vec<Vector3<f64>>)>,
    /// The planned position, in runs of ticks that had a plan.
    planned: Vec<Vec<Vector3<f64>>>,
    interceptions: Vec<Interception>,
    /// The committed (or else the last) interception point.
    chosen: Option<Vector3<f64>>,
    /// The hand's position at each new interception (the start of a replanned path).
    replans: Vec<Vector3<f64>>,
    /// Contact: when, the ball and the palm there.
    contact: Option<(f64, Vector3<f64>, Vector3<f64>)>,
    commit_s: Option<f64>,
    /// The contact phase, sample by sample.
    in_hand: Vec<InHand>,
}

/// One step of the contact phase, for the contact plot.
#[derive(Clone, Copy)]
struct InHand {
    t_s: f64,
    /// The ball's centre in the palm frame, cm: over the palm (z) and off its centre.
    height_cm: f64,
    off_centre_cm: f64,
    closure: f64,
    finger_load: f64,
    touches: host_sim::world::contact::Touches,
    check_move: bool,
}

fn finite(p: &Vector3<f64>) -> bool {
    p.iter().all(|c| c.is_finite())
}

impl ThrowData {
    fn new(report: &ThrowReport, trace: &Trace) -> Self {
        let truth = report.truth.as_slice();
        let stages = Stages::new(report, trace);
        let release = release_index(truth);
        let after_release = truth.get(release..).unwrap_or_default();
        let contact = report
            .verdict
            .as_ref()
            .and_then(|v| v.contact)
            .and_then(|c| sample_at(truth, c.t_s).map(|(ball, palm)| (c.t_s, ball, palm)))
            .filter(|(t, ball, palm)| t.is_finite() && finite(ball) && finite(palm));
        let flight = flight(after_release, contact.map(|(t, b, _)| (t, b)));
        let palm: Vec<(f64, Vector3<f64>)> = truth
            .iter()
            .map(|s| (s.t_s, s.palm.translation.vector))
            .filter(|(t, p)| t.is_finite() && finite(p))
            .collect();
        let interceptions: Vec<Interception> = trace
            .iter()
            .enumerate()
            .filter_map(|(k, o)| o.telemetry.interception.map(|(_, p)| (k as f64 * TICK_S, p)))
            .filter(|(_, p)| finite(p))
            .map(|(t_s, p)| Interception { t_s, p, error_m: closest_approach(after_release, &p) })
            .collect();
        let commit_s = stages.commit_s();
        let committed = trace.iter().rev().find_map(|o| o.telemetry.committed).map(|(_, p)| p);
        let before_commit = interceptions.iter().rev().find(|i| commit_s.is_none_or(|c| i.t_s <= c));
        let chosen =
            committed.filter(finite).or(before_commit.map(|i| i.p)).or(interceptions.last().map(|i| i.p));
        let replans =
            interceptions.iter().filter_map(|i| sample_at(truth, i.t_s).map(|(_, palm)| palm)).collect();
        let verdict = match (&report.verdict, report.caught, report.intercepted) {
            (None, ..) => "not judged",
            (_, true, _) => "caught",
            (_, false, true) => "intercepted, not caught",
            _ => "missed",
        };
        let in_hand = truth
            .iter()
            .filter(|s| s.contact_phase)
            .map(|s| {
                let q = s.ball_in_palm() * 100.0;
                InHand {
                    t_s: s.t_s,
                    height_cm: q.z,
                    off_centre_cm: q.xy().norm(),
                    closure: s.closure,
                    finger_load: s.finger_load,
                    touches: s.touches,
                    check_move: s.check_move,
                }
            })
            .filter(|h| {
                [h.t_s, h.height_cm, h.off_centre_cm, h.closure, h.finger_load].iter().all(|v| v.is_finite())
            })
            .collect();
        Self {
            title: format!("throw {}: {verdict}", report.index),
            flight,
            hand: by_stage(&palm, &stages),
            planned: planned_runs(trace),
            interceptions,
            chosen,
            replans,
            contact,
            commit_s,
            in_hand,
        }
    }

    /// The x axis of the error plot: time to contact, or the tick's time without one.
    fn error_x(&self, i: &Interception) -> f64 {
        self.contact.map_or(i.t_s, |(t, _, _)| i.t_s - t)
    }
}

/// The index of the release: the last jump of the ball's acceleration before the contact
/// physics takes the ball (the glove's swing ends there; the flight's acceleration is
/// smooth, the contacts' is not). 0 when there is none.
fn release_index(truth: &[TruthSample]) -> usize {
    let before_contact = truth.iter().position(|s| s.contact_phase).unwrap_or(truth.len());
    let acc: Vec<Option<(f64, Vector3<f64>)>> = truth[..before_contact]
        .windows(2)
        .map(|w| {
            let dt = w[1].t_s - w[0].t_s;
            (dt > 0.0 && dt.is_finite())
                .then(|| (0.5 * (w[0].t_s + w[1].t_s), (w[1].ball_v - w[0].ball_v) / dt))
        })
        .collect();
    let mut jumps = acc.windows(2).enumerate().filter_map(|(i, w)| match (w[0], w[1]) {
        (Some((t0, a0)), Some((t1, a1))) if t1 > t0 => {
            ((a1 - a0).norm() / (t1 - t0) > RELEASE_JERK_M_S3).then_some(i + 1)
        }
        _ => None,
    });
    jumps.next_back().unwrap_or(0)
}

/// Ball and palm positions at `t`, interpolated between samples.
fn sample_at(truth: &[TruthSample], t: f64) -> Option<(Vector3<f64>, Vector3<f64>)> {
    if !t.is_finite() {
        return None;
    }
    let k = truth.partition_point(|s| s.t_s < t);
    let (a, b) = match (k.checked_sub(1).and_then(|i| truth.get(i)), truth.get(k)) {
        (Some(a), Some(b)) => (a, b),
        (Some(a), None) => (a, a),
        (None, Some(b)) => (b, b),
        (None, None) => return None,
    };
    let dt = b.t_s - a.t_s;
    let w = if dt > 0.0 { ((t - a.t_s) / dt).clamp(0.0, 1.0) } else { 1.0 };
    let palm = a.palm.translation.vector.lerp(&b.palm.translation.vector, w);
    Some((a.ball_p.lerp(&b.ball_p, w), palm))
}

/// The ball's path from release: to contact, else to the floor (y = 0), else to the end.
fn flight(after_release: &[TruthSample], contact: Option<(f64, Vector3<f64>)>) -> Vec<Vector3<f64>> {
    let mut path = Vec::new();
    for s in after_release {
        if contact.is_some_and(|(t, _)| s.t_s >= t) {
            break;
        }
        if finite(&s.ball_p) {
            path.push(s.ball_p);
        }
        if s.ball_p.y < 0.0 {
            break;
        }
    }
    path.extend(contact.map(|(_, p)| p));
    path
}

/// Least distance from `p` to the ball's true path, m.
fn closest_approach(after_release: &[TruthSample], p: &Vector3<f64>) -> Option<f64> {
    after_release.iter().map(|s| (s.ball_p - p).norm()).filter(|d| d.is_finite()).reduce(f64::min)
}

/// Splits a timed path into runs of one stage, each starting where the last ended.
fn by_stage(path: &[(f64, Vector3<f64>)], stages: &Stages) -> Vec<(Stage, Vec<Vector3<f64>>)> {
    let mut runs: Vec<(Stage, Vec<Vector3<f64>>)> = Vec::new();
    for (t, p) in path {
        let stage = stages.at(*t);
        if let Some((s, points)) = runs.last_mut()
            && *s == stage
        {
            points.push(*p);
            continue;
        }
        let joint = runs.last().and_then(|(_, points)| points.last().copied());
        runs.push((stage, joint.into_iter().chain([*p]).collect()));
    }
    runs
}

/// The planned positions, split where a tick had no plan (all zeros) or a bad one.
fn planned_runs(trace: &[Outputs]) -> Vec<Vec<Vector3<f64>>> {
    let mut runs: Vec<Vec<Vector3<f64>>> = Vec::new();
    let mut open = false;
    for o in trace {
        let p = o.telemetry.planned_position;
        let valid = finite(&p) && p != Vector3::zeros();
        match (valid, open, runs.last_mut()) {
            (true, true, Some(run)) => run.push(p),
            (true, _, _) => runs.push(vec![p]),
            (false, ..) => {}
        }
        open = valid;
    }
    runs
}

/// Drops points closer than `step` to the last one kept (segments shorter than a few
/// pixels draw as hairs), keeping the last point.
fn thin<const N: usize>(points: impl IntoIterator<Item = [f64; N]>, step: f64) -> Vec<[f64; N]> {
    let far = |a: &[f64; N], b: &[f64; N]| {
        a.iter().zip(b).map(|(u, v)| (u - v) * (u - v)).sum::<f64>() >= step * step
    };
    let mut kept: Vec<[f64; N]> = Vec::new();
    let mut pending = None;
    for p in points {
        if kept.last().is_none_or(|q| far(q, &p)) {
            kept.push(p);
            pending = None;
        } else {
            pending = Some(p);
        }
    }
    kept.extend(pending);
    kept
}

fn xyz(points: &[Vector3<f64>], step: f64) -> Vec<(f64, f64, f64)> {
    thin(points.iter().map(|p| [p.x, p.y, p.z]), step).into_iter().map(|[x, y, z]| (x, y, z)).collect()
}

/// Colour `i` of `n` on the ramp.
fn ramp(i: usize, n: usize) -> RGBColor {
    let f = if n > 1 { i as f64 / (n - 1) as f64 } else { 1.0 };
    let x = f.clamp(0.0, 1.0) * (RAMP.len() - 1) as f64;
    let k = (x.floor() as usize).min(RAMP.len() - 2);
    let w = x - k as f64;
    let (a, b) = (RAMP[k], RAMP[k + 1]);
    let mix = |p: u8, q: u8| (f64::from(p) * (1.0 - w) + f64::from(q) * w).round().clamp(0.0, 255.0) as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// The extent of some points along one axis.
#[derive(Clone, Copy)]
struct Extent {
    lo: f64,
    hi: f64,
}

impl Extent {
    const EMPTY: Self = Self { lo: f64::INFINITY, hi: f64::NEG_INFINITY };

    fn add(&mut self, v: f64) {
        if v.is_finite() {
            self.lo = self.lo.min(v);
            self.hi = self.hi.max(v);
        }
    }

    fn of(values: impl IntoIterator<Item = f64>) -> Self {
        let mut e = Self::EMPTY;
        values.into_iter().for_each(|v| e.add(v));
        e
    }

    /// Centre and half-width, with a margin; (0, 1) when empty.
    fn centred(self, margin: f64, least_half: f64) -> (f64, f64) {
        if self.lo <= self.hi {
            (0.5 * (self.lo + self.hi), (0.5 * (self.hi - self.lo) * (1.0 + margin)).max(least_half))
        } else {
            (0.0, 1.0)
        }
    }

    fn range(self, margin: f64, least_half: f64) -> Range<f64> {
        let (c, h) = self.centred(margin, least_half);
        c - h..c + h
    }
}

/// The points of all the things on a plot, per world axis.
fn extents<'a>(points: impl IntoIterator<Item = &'a Vector3<f64>>) -> [Extent; 3] {
    let mut e = [Extent::EMPTY; 3];
    for p in points {
        for (axis, v) in e.iter_mut().zip(p.iter()) {
            axis.add(*v);
        }
    }
    e
}

fn text_style(size: i32) -> TextStyle<'static> {
    (FAMILY, size).into_font().color(&BLACK)
}

fn legend_line(style: ShapeStyle) -> impl Fn((i32, i32)) -> PathElement<(i32, i32)> {
    move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style)
}

fn view(k: &str, d: f64) -> f64 {
    std::env::var(k).ok().and_then(|v| v.parse().ok()).unwrap_or(d)
}

fn draw_3d<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, d: &ThrowData) -> Result<(), String> {
    let all = d.flight.iter().chain(d.hand.iter().flat_map(|(_, run)| run.iter()));
    let [ex, ey, ez] = extents(all);
    // One scale on the three axes: each axis as long on the screen as it is in the world.
    let [rx, ry, rz] = [ex, ey, ez].map(|e| e.range(0.1, 0.1));
    let spans = [&rx, &ry, &rz].map(|r| r.end - r.start);
    let longest = spans.iter().copied().fold(1e-9, f64::max);
    let [px, py, pz] = spans.map(|s| ((s / longest * 700.0) as i32).max(40));
    // About 3 px.
    let step = longest / 250.0;
    let mut chart = ChartBuilder::on(root)
        .caption(
            format!("{} — ball and hand (m; x along the track, y up, z toward the thrower)", d.title),
            text_style(20),
        )
        .margin(20)
        .build_cartesian_3d(rx.clone(), ry.clone(), rz.clone())
        .map_err(fail)?;
    chart.set_3d_pixel_range((px, py, pz));
    chart.with_projection(|mut p| {
        p.yaw = view("YAW", 0.9);
        p.pitch = view("PITCH", 0.3);
        p.scale = view("SCALE", 0.85);
        p.into_matrix()
    });
    chart
        .configure_axes()
        .label_style(text_style(13))
        .light_grid_style(BLACK.mix(0.08))
        .max_light_lines(4)
        .x_labels(3)
        .y_labels(6)
        .z_labels(10)
        .draw()
        .map_err(fail)?;
    // The world axes, drawn from the box's near corner.
    let o = (rx.start, ry.start, rz.start);
    let arm = 0.12 * longest;
    let tips = [("x", (o.0 + arm, o.1, o.2)), ("y", (o.0, o.1 + arm, o.2)), ("z", (o.0, o.1, o.2 + arm))];
    for (name, tip) in tips {
        chart.draw_series(LineSeries::new([o, tip], BLACK.stroke_width(2))).map_err(fail)?;
        chart.draw_series([Text::new(name, tip, text_style(18))]).map_err(fail)?;
    }
    let ball = BALL.stroke_width(2);
    chart
        .draw_series(LineSeries::new(xyz(&d.flight, step), ball))
        .map_err(fail)?
        .label("ball (truth, from release)")
        .legend(legend_line(ball));
    if let Some(p) = d.flight.first() {
        chart.draw_series([Circle::new((p.x, p.y, p.z), 4, BALL.filled())]).map_err(fail)?;
    }
    let mut labelled = Vec::new();
    for (stage, run) in &d.hand {
        let (style, label) = stage.style();
        let series = chart.draw_series(LineSeries::new(xyz(run, step), style)).map_err(fail)?;
        if !labelled.contains(stage) {
            labelled.push(*stage);
            series.label(label).legend(legend_line(style));
        }
    }
    if let Some((t, ball, palm)) = d.contact {
        chart
            .draw_series([Circle::new((ball.x, ball.y, ball.z), 7, BLACK.filled())])
            .map_err(fail)?
            .label(format!("contact, t = {t:.3} s"))
            .legend(|(x, y)| Circle::new((x + 10, y), 5, BLACK.filled()));
        chart.draw_series([Circle::new((palm.x, palm.y, palm.z), 9, BLACK.stroke_width(2))]).map_err(fail)?;
    }
    chart
        .configure_series_labels()
        .label_font(text_style(15))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperLeft)
        .draw()
        .map_err(fail)
}

/// Plot area of one Fig. 4 panel, px (approximate: for equal scales).
const PANEL_PLOT_PX: (f64, f64) = (360.0, 560.0);

fn draw_interceptions<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    d: &ThrowData,
) -> Result<(), String> {
    let (main, bar) = root.split_horizontally(SIZE.0.saturating_sub(90));
    let main = main
        .titled(&format!("{} — predicted interception points and hand paths", d.title), text_style(22))
        .map_err(fail)?;
    let points = d
        .hand
        .iter()
        .filter(|(s, _)| *s != Stage::After)
        .flat_map(|(_, run)| run.iter())
        .chain(d.planned.iter().flatten())
        .chain(d.interceptions.iter().map(|i| &i.p))
        .chain(d.chosen.iter())
        .chain(d.contact.iter().map(|(_, _, palm)| palm));
    let [ex, ey, ez] = extents(points);
    // One scale in both panels, so that they can be compared.
    let half = |e: Extent| e.centred(0.15, 0.05);
    let ((cx, hx), (cy, hy), (cz, hz)) = (half(ex), half(ey), half(ez));
    let (w, h) = PANEL_PLOT_PX;
    let m_per_px = (hx.max(hz) * 2.0 / w).max(hy * 2.0 / h);
    let (hx, hz, hy) = (0.5 * w * m_per_px, 0.5 * w * m_per_px, 0.5 * h * m_per_px);
    let ry = cy - hy..cy + hy;
    let panels = main.split_evenly((1, 2));
    let specs =
        [(cx - hx..cx + hx, 0usize, "x (m)", "(x–y) plane"), (cz - hz..cz + hz, 2, "z (m)", "(z–y) plane")];
    for ((rh, axis, desc, caption), panel) in specs.into_iter().zip(panels.iter()) {
        draw_panel(panel, d, (rh, ry.clone()), 3.0 * m_per_px, axis, (desc, caption))?;
    }
    draw_ramp_bar(&bar, d.interceptions.len())
}

fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    d: &ThrowData,
    (rh, rv): (Range<f64>, Range<f64>),
    step: f64,
    axis: usize,
    (desc, caption): (&str, &str),
) -> Result<(), String> {
    let mut chart = ChartBuilder::on(area)
        .caption(caption, text_style(18))
        .margin(10)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d(rh, rv)
        .map_err(fail)?;
    chart
        .configure_mesh()
        .x_desc(desc)
        .y_desc("y (m)")
        .label_style(text_style(13))
        .axis_desc_style(text_style(15))
        .light_line_style(BLACK.mix(0.05))
        .draw()
        .map_err(fail)?;
    let xy = |p: &Vector3<f64>| (p[axis], p.y);
    let path = |run: &[Vector3<f64>]| -> Vec<(f64, f64)> {
        thin(run.iter().map(|p| [p[axis], p.y]), step).into_iter().map(|[h, v]| (h, v)).collect()
    };
    let mut labelled = Vec::new();
    for (stage, run) in &d.hand {
        let (style, label) = stage.style();
        let series = chart.draw_series(LineSeries::new(path(run), style)).map_err(fail)?;
        if !labelled.contains(stage) {
            labelled.push(*stage);
            series.label(label).legend(legend_line(style));
        }
    }
    let planned = RGBColor(230, 120, 0).stroke_width(2);
    for (k, run) in d.planned.iter().enumerate() {
        let series = chart.draw_series(DashedLineSeries::new(path(run), 8, 5, planned)).map_err(fail)?;
        if k == 0 {
            series.label("planned position").legend(legend_line(planned));
        }
    }
    chart
        .draw_series(d.replans.iter().map(|p| Circle::new(xy(p), 4, TRACK_PATH.stroke_width(1))))
        .map_err(fail)?;
    let n = d.interceptions.len();
    chart
        .draw_series(
            d.interceptions
                .iter()
                .enumerate()
                .map(|(k, i)| Cross::new(xy(&i.p), 5, ramp(k, n).stroke_width(2))),
        )
        .map_err(fail)?;
    if let Some(p) = d.chosen {
        chart
            .draw_series([Cross::new(xy(&p), 12, BROWN.stroke_width(4))])
            .map_err(fail)?
            .label("committed point")
            .legend(|(x, y)| Cross::new((x + 10, y), 6, BROWN.stroke_width(3)));
    }
    if let Some((_, _, palm)) = d.contact {
        chart
            .draw_series([Circle::new(xy(&palm), 8, BLACK.filled())])
            .map_err(fail)?
            .label("hand at contact")
            .legend(|(x, y)| Circle::new((x + 10, y), 5, BLACK.filled()));
    }
    if n == 0 {
        let (x, y) = (chart.x_range(), chart.y_range());
        let at = (x.start + 0.05 * (x.end - x.start), y.start + 0.05 * (y.end - y.start));
        chart.draw_series([Text::new("no interception point", at, text_style(15))]).map_err(fail)?;
    }
    chart
        .configure_series_labels()
        .label_font(text_style(13))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperLeft)
        .draw()
        .map_err(fail)
}

/// The colour bar of the interception points' order.
fn draw_ramp_bar<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, n: usize) -> Result<(), String> {
    let (steps, step_px, bottom, x0) = (64, 8, 650, 20);
    let top = bottom - steps * step_px;
    for k in 0..steps {
        // First at the bottom.
        let y = bottom - (k + 1) * step_px;
        let c = ramp(k as usize, steps as usize);
        area.draw(&Rectangle::new([(x0, y), (x0 + 25, y + step_px)], c.filled())).map_err(fail)?;
    }
    let label = |s: String, y: i32| Text::new(s, (x0 - 5, y), text_style(13));
    area.draw(&label("order".to_string(), top - 40)).map_err(fail)?;
    area.draw(&label(format!("last ({n})"), top - 20)).map_err(fail)?;
    area.draw(&label("first".to_string(), bottom + 8)).map_err(fail)
}

fn draw_error<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, d: &ThrowData) -> Result<(), String> {
    // Error in mm, on a log axis.
    let points: Vec<(f64, f64, usize)> = d
        .interceptions
        .iter()
        .enumerate()
        .filter_map(|(k, i)| i.error_m.map(|e| (d.error_x(i), (e * 1e3).max(0.01), k)))
        .filter(|(x, e, _)| x.is_finite() && e.is_finite())
        .collect();
    let mut ex = Extent::of(points.iter().map(|p| p.0));
    if d.contact.is_some() {
        ex.add(0.0);
    }
    d.commit_s
        .and_then(|t| d.contact.map_or(Some(t), |(c, _, _)| Some(t - c)))
        .into_iter()
        .for_each(|x| ex.add(x));
    let ee = Extent::of(points.iter().map(|p| p.1));
    let (lo, hi) = if ee.lo <= ee.hi { (ee.lo * 0.5, ee.hi * 2.0) } else { (0.1, 1000.0) };
    let (lo, hi) = (lo.clamp(1e-3, 1.0), hi.max(100.0));
    let rx = ex.range(0.05, 0.05);
    let x_desc = if d.contact.is_some() {
        "tick time − contact time (s): the point's lead on the contact"
    } else {
        "tick time (s) (no contact)"
    };
    let mut chart = ChartBuilder::on(root)
        .caption(
            format!("{} — predicted point's distance from the ball's true path", d.title),
            text_style(22),
        )
        .margin(20)
        .x_label_area_size(50)
        .y_label_area_size(70)
        .build_cartesian_2d(rx.clone(), (lo..hi).log_scale())
        .map_err(fail)?;
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc("closest approach of the ball (mm)")
        .label_style(text_style(14))
        .axis_desc_style(text_style(16))
        .light_line_style(BLACK.mix(0.05))
        .draw()
        .map_err(fail)?;
    for (mm, label) in [(10.0, "1 cm (the target at commit)"), (50.0, "5 cm (half the palm)")] {
        let style = GREY.stroke_width(1);
        chart
            .draw_series(DashedLineSeries::new([(rx.start, mm), (rx.end, mm)], 6, 4, style))
            .map_err(fail)?;
        chart.draw_series([Text::new(label, (rx.start, mm), text_style(13))]).map_err(fail)?;
    }
    if let Some(x) = d.commit_s.map(|t| d.contact.map_or(t, |(c, _, _)| t - c)) {
        let style = BLACK.stroke_width(1);
        chart.draw_series(DashedLineSeries::new([(x, lo), (x, hi)], 6, 4, style)).map_err(fail)?;
        chart.draw_series([Text::new("commit", (x, hi), text_style(13))]).map_err(fail)?;
    }
    let line = TRACK_PATH.mix(0.5).stroke_width(1);
    chart.draw_series(LineSeries::new(points.iter().map(|p| (p.0, p.1)), line)).map_err(fail)?;
    let n = d.interceptions.len();
    chart
        .draw_series(points.iter().map(|&(x, e, k)| Cross::new((x, e), 5, ramp(k, n).stroke_width(2))))
        .map_err(fail)?;
    if points.is_empty() {
        let at = (rx.start + 0.05 * (rx.end - rx.start), lo * 2.0);
        chart.draw_series([Text::new("no interception point", at, text_style(16))]).map_err(fail)?;
    }
    Ok(())
}

/// The contact phase against time: where the ball is in the hand (top), the fingers'
/// closure and load (bottom), each step's contacts marked by the body touched, and the
/// judge's check move shaded.
fn draw_contact<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, d: &ThrowData) -> Result<(), String> {
    use host_sim::world::contact::Body;
    let title = format!("{} — the contact phase", d.title);
    let root = root.titled(&title, text_style(22)).map_err(fail)?;
    let (top, bottom) = root.split_vertically(SIZE.1 as i32 * 11 / 20);
    let h = &d.in_hand;
    let rx = Extent::of(h.iter().map(|s| s.t_s)).range(0.02, 0.05);
    let height = Extent::of(h.iter().flat_map(|s| [s.height_cm, s.off_centre_cm]).chain([0.0]));
    let ry = height.range(0.1, 1.0);
    let check_move = Extent::of(h.iter().filter(|s| s.check_move).map(|s| s.t_s));
    let mut upper = ChartBuilder::on(&top)
        .margin(15)
        .x_label_area_size(30)
        .y_label_area_size(70)
        .build_cartesian_2d(rx.clone(), ry.clone())
        .map_err(fail)?;
    draw_mesh(&mut upper, "", "ball centre in the palm frame (cm)")?;
    if check_move.lo <= check_move.hi {
        let shade = GREY.mix(0.2).filled();
        let band = Rectangle::new([(check_move.lo, ry.start), (check_move.hi, ry.end)], shade);
        upper
            .draw_series([band])
            .map_err(fail)?
            .label("check move")
            .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 20, y + 5)], GREY.mix(0.2).filled()));
    }
    let series = [
        (BALL, "over the palm face's centre plane", h.iter().map(|s| (s.t_s, s.height_cm)).collect()),
        (TRACK_PATH, "off the palm's centre", h.iter().map(|s| (s.t_s, s.off_centre_cm)).collect()),
    ];
    draw_lines(&mut upper, series)?;
    let marks = [
        (Body::PalmFace, GREEN_PATH, "touch: palm"),
        (Body::Finger, BROWN, "touch: finger"),
        (Body::Arm, BLACK, "touch: housing or forearm"),
        (Body::PalmEdge, GREY, "touch: palm edge"),
        (Body::Floor, RGBColor(120, 0, 160), "touch: floor"),
    ];
    for (k, (body, colour, label)) in marks.into_iter().enumerate() {
        // One row of ticks per body along the top of the chart.
        let y = ry.end - (k as f64 + 1.0) * 0.04 * (ry.end - ry.start);
        let touched: Vec<(f64, f64)> =
            h.iter().filter(|s| s.touches & body.bit() != 0).map(|s| (s.t_s, y)).collect();
        if touched.is_empty() {
            continue;
        }
        let style = colour.filled();
        upper
            .draw_series(touched.into_iter().map(move |p| Circle::new(p, 2, style)))
            .map_err(fail)?
            .label(label)
            .legend(move |(x, y)| Circle::new((x + 10, y), 3, style));
    }
    draw_legend(&mut upper, SeriesLabelPosition::MiddleRight)?;
    let x0 = rx.start;
    let mut lower = ChartBuilder::on(&bottom)
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .build_cartesian_2d(rx, 0.0..1.05)
        .map_err(fail)?;
    draw_mesh(&mut lower, "time (s)", "share of closed / of stall")?;
    let series = [
        (BLACK, "closure (least-closed finger)", h.iter().map(|s| (s.t_s, s.closure)).collect()),
        (BROWN, "largest finger load", h.iter().map(|s| (s.t_s, s.finger_load)).collect()),
    ];
    draw_lines(&mut lower, series)?;
    draw_legend(&mut lower, SeriesLabelPosition::LowerRight)?;
    if h.is_empty() {
        let at = (x0, 0.5);
        lower.draw_series([Text::new("no contact phase", at, text_style(16))]).map_err(fail)?;
    }
    Ok(())
}

/// A chart of values against time.
type TimeChart<'a, DB> = ChartContext<
    'a,
    DB,
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
>;

/// The grid and the axes' descriptions.
fn draw_mesh<'a, DB: DrawingBackend + 'a>(
    chart: &mut TimeChart<'a, DB>,
    x: &str,
    y: &str,
) -> Result<(), String> {
    chart
        .configure_mesh()
        .x_desc(x)
        .y_desc(y)
        .label_style(text_style(14))
        .axis_desc_style(text_style(16))
        .light_line_style(BLACK.mix(0.05))
        .draw()
        .map_err(fail)
}

/// A line's colour, label and (t, value) points.
type Line = (RGBColor, &'static str, Vec<(f64, f64)>);

/// Labelled lines, 2 px wide.
fn draw_lines<'a, DB: DrawingBackend + 'a, const N: usize>(
    chart: &mut TimeChart<'a, DB>,
    series: [Line; N],
) -> Result<(), String> {
    for (colour, label, points) in series {
        let style = colour.stroke_width(2);
        chart
            .draw_series(LineSeries::new(points, style))
            .map_err(fail)?
            .label(label)
            .legend(legend_line(style));
    }
    Ok(())
}

fn draw_legend<'a, DB: DrawingBackend + 'a>(
    chart: &mut TimeChart<'a, DB>,
    at: SeriesLabelPosition,
) -> Result<(), String> {
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.3))
        .label_font(text_style(13))
        .position(at)
        .draw()
        .map_err(fail)
}

#[cfg(test)]
mod tests;
