//! `eyecatch-rt wcet` end to end, checked by counting (its timings are this machine's):
//! every tick is timed once, as a whole and per task, the work stays inside the declared
//! bounds, the heaviest tick it names is one that `--only-tick` can run alone, and the
//! budgets exceeded are read off the report. The adversarial inputs reach the vision
//! task's bounds — the most samples a window gives, every search stripe, as many runs as
//! fit (up to the labeller's capacity) and the most blobs — and never its early exit,
//! while the catcher tracks as recorded.

#[path = "../../cli/tests/common/mod.rs"]
mod common;
#[path = "../../cli/tests/mcap_records/mod.rs"]
mod mcap_records;

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use common::TempDir;

use eyecatch_rt::wcet::{
    InputKind, Replay, SQUARE, WcetRequest, pattern_frame, ring_window, run, simulated_log, square_runs,
};
use firmware::camera::Intrinsics;
use firmware::catcher::Phase;
use firmware::vision::{
    BayerPattern, Detector, FrameReport, MAX_BLOBS, MAX_FRAME_SAMPLES, MAX_RUNS, Miss, PixelFormat,
    VisionConfig, Window, roi,
};
use hal::recording::{Log, TickInput, first_difference};
use host_sim::world::config::WorldConfig;
use serde_json::Value;

fn wcet(args: &[&str]) -> Value {
    let out = Command::new(env!("CARGO_BIN_EXE_eyecatch-rt")).arg("wcet").args(args).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).unwrap()
}

/// The runs of each colour (ball, glove) the pattern lays in `window` (RGB, YUYV): pixel
/// by pixel, bands of 3-px squares 4 px apart, 3 rows a band; sampled every s-th pixel,
/// one-sample squares two samples apart, one sample row a band. Colours take turns band
/// by band, each up to the labeller's capacity.
fn most_runs(window: &Window) -> [usize; 2] {
    let step = window.sampling_step(MAX_FRAME_SAMPLES);
    let (w, h) = (window.width.div_ceil(step) as usize, window.height.div_ceil(step) as usize);
    let (bands, per_band) = if step == 1 { (h / 3, (w + 1) / 4) } else { (h, w.div_ceil(2)) };
    let runs = square_runs(step);
    [bands.div_ceil(2), bands / 2].map(|b| (b * per_band).min(MAX_RUNS / runs) * runs)
}

#[test]
fn every_tick_is_timed_once_within_the_work_bounds_and_the_heaviest_runs_alone() {
    let r = wcet(&["--ticks", "1200", "--repeats", "2", "--no-rt"]);
    // 1200 ticks of each kind of inputs.
    assert_eq!(r["ticks"], 4 * 1200);
    // Every task of the static schedule, in docs/design.md §3's order, timed in every tick
    // (those it had no work in too), against its budget.
    let tasks = r["tasks"].as_array().unwrap();
    let names: Vec<_> = tasks.iter().map(|t| t["task"].as_str().unwrap()).collect();
    assert_eq!(names, ["vision", "estimator", "planner", "servo"]);
    for t in tasks {
        assert_eq!(t["ticks"], 4 * 1200, "{t}");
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
    // Each log says which inputs it is: each throw as simulated, then its adversarial
    // variants, at log index 4 × throw + k; 1200 ticks of each kind.
    let logs = r["logs"].as_array().unwrap();
    let kinds = ["simulated", "adversarial-frames", "adversarial-ball", "adversarial-background"];
    let mut ticks = [0; 4];
    for (i, log) in logs.iter().enumerate() {
        assert_eq!((log["log_index"].as_u64(), log["throw"].as_u64()), (Some(i as u64), Some(i as u64 / 4)));
        assert_eq!(log["inputs"], kinds[i % 4], "{log}");
        assert_eq!(log["labeller_errors"], 0, "{log}");
        ticks[i % 4] += log["ticks"].as_u64().unwrap();
    }
    assert_eq!(ticks, [1200; 4]);
    // The labeller at its bounds, never over: the most runs in the RoI widened to 256 px.
    let (vision, bounds) = (&r["max_vision"], &r["vision_bounds"]);
    assert_eq!((bounds["runs"].as_u64(), bounds["blobs"].as_u64()), (Some(MAX_RUNS as u64), Some(32)));
    let widest = most_runs(&Window { x: 0, y: 0, width: 256, height: 256 });
    assert_eq!(widest, [MAX_RUNS; 2]);
    assert_eq!(vision["runs"], serde_json::json!(widest));
    assert_eq!(vision["blobs"], serde_json::json!([MAX_BLOBS, MAX_BLOBS]));
    // Fastest ≤ slowest, tick by tick, so also their maxima.
    assert!(r["fastest"]["max_us"].as_f64().unwrap() <= r["slowest"]["max_us"].as_f64().unwrap());
    // The most work: a widened RoI all pattern at the labeller's bounds, the estimator
    // and the planner at work on the ball tracked as recorded.
    let h = &r["heaviest"];
    assert_eq!(h["inputs"], "adversarial-background", "{h}");
    assert_eq!(h["inputs"], logs[h["log_index"].as_u64().unwrap() as usize]["inputs"]);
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

/// Each tick of `log` as `kind` gives it, with the catcher's outputs, what a second
/// detector counts on the window it searched (vision's runs and blobs are not outputs),
/// and the squares of each colour drawn in its frame.
fn replay(
    log: &Log,
    kind: InputKind,
    mut each: impl FnMut(&TickInput, &firmware::catcher::Outputs, Option<FrameReport>, [usize; 2]),
) {
    let mut replay = Replay::new(log, kind).unwrap();
    let mut detector = Detector::new(&log.config.vision, &log.config.camera).unwrap();
    let sensor = replay.sensor();
    while let Some(input) = replay.next_input() {
        let out = replay.tick(&input).unwrap();
        let frame = input.inputs(sensor).unwrap().frame;
        let report =
            frame.zip(out.telemetry.searched).map(|(f, w)| detector.search_as_tracked(&f, w).unwrap());
        each(&input, &out, report, replay.squares());
    }
}

/// Every square of a frame all pattern labelled as one blob of its runs (`SQUARE`, the
/// fewest the opening keeps, or one sample), none a ball: `MAX_BLOBS` kept in both masks,
/// the rest dropped.
fn labelled(report: &FrameReport, squares: [usize; 2]) -> bool {
    let w = &report.work;
    w.runs == squares.map(|n| square_runs(report.step) * n)
        && w.blobs == [MAX_BLOBS; 2]
        && w.dropped_blobs as usize == squares[0] + squares[1] - 2 * MAX_BLOBS
        && report.ball == Err(Miss::NoBallLikeBlob)
}

/// [`labelled`], with the most runs the pattern lays in the window, up to `MAX_RUNS` (not
/// the labeller's early exit), unless Bayer's squares, drawn larger, fit fewer.
fn at_the_bounds(report: &FrameReport, squares: [usize; 2], format: PixelFormat) -> bool {
    labelled(report, squares)
        && (matches!(format, PixelFormat::Bayer8(_)) || report.work.runs == most_runs(&report.window))
}

/// The simulated camera's formats: RGB (the default), YUYV, a Bayer mosaic.
const WORLDS: [PixelFormat; 3] =
    [PixelFormat::Rgb8, PixelFormat::Yuyv, PixelFormat::Bayer8(BayerPattern::Grbg)];

/// Throw 0 of campaign 1, its camera sending `format`.
fn throw(format: PixelFormat) -> Log {
    let mut world = WorldConfig::default();
    world.camera.pixel_format = format;
    simulated_log(&world, 1, 0).unwrap()
}

#[test]
fn adversarial_frames_drive_every_search_stripe_to_the_labellers_bounds() {
    for format in WORLDS {
        let log = throw(format);
        let sensor = (log.config.camera.width_px, log.config.camera.height_px);
        let stripes: Vec<Window> = roi::stripes(&log.config.vision, sensor).collect();
        let mut searched = Vec::new();
        replay(&log, InputKind::AdversarialFrames, |input, out, report, squares| {
            // Never a ball, so never a throw.
            assert_eq!(out.phase, Phase::WaitForThrow, "{format:?} tick {}", input.tick);
            let Some(report) = report else { return };
            let window = out.telemetry.searched.unwrap();
            assert!(stripes.contains(&window), "{format:?} tick {}: {window:?}", input.tick);
            // A 500×96 stripe: every other pixel of every other row.
            assert_eq!((report.step, out.work.pixels), (2, window.samples(2)));
            assert!(at_the_bounds(&report, squares, format), "{format:?} tick {}: {report:?}", input.tick);
            searched.push(window);
        });
        // Every stripe of the full-image search, many times over.
        assert!(stripes.iter().all(|s| searched.iter().filter(|w| *w == s).count() > 10), "{searched:?}");
    }
}

#[test]
fn adversarial_background_keeps_the_tracking_as_recorded_with_full_windows_at_the_bounds() {
    for format in WORLDS {
        let log = throw(format);
        let recorded = log.outputs.iter().map(|o| (o.tick, o.outputs)).collect::<HashMap<_, _>>();
        let frames = log.inputs.iter().map(|i| (i.tick, i.frame.as_ref())).collect::<HashMap<_, _>>();
        let (mut tracked, mut full) = (0, 0);
        replay(&log, InputKind::AdversarialBackground, |input, out, report, squares| {
            let at = format!("{format:?} tick {}", input.tick);
            // From the catch on, the ball lies in the hand a few cm from the lens, where a
            // pattern beside it changes what the detector keeps (a known gap: near balls,
            // issue 21); the property is the flight's.
            let phase = recorded[&input.tick].phase;
            if !matches!(phase, Phase::Catching | Phase::Done(_) | Phase::ReturnHome) {
                // The catcher does exactly what it did on the recorded frames.
                assert_eq!(first_difference(out, &recorded[&input.tick]), None, "{at}");
            }
            let Some(report) = report.filter(|_| input.frame.as_ref() != frames[&input.tick]) else { return };
            // A pattern frame: never the labeller's early exit (which would leave no
            // runs), every square labelled beside what is kept as recorded.
            let runs = squares.map(|n| square_runs(report.step) * n);
            assert!(report.ball != Err(Miss::Clutter), "{at}: {report:?}");
            assert!(report.work.runs[0] >= runs[0] && report.work.runs[1] >= runs[1], "{at}: {report:?}");
            tracked += usize::from(out.telemetry.detection.is_some());
            // The RoI widened after misses (sampled): all pattern.
            if report.step > 1 && out.telemetry.detection.is_none() {
                assert!(at_the_bounds(&report, squares, format), "{at}: {report:?}");
                full += 1;
            }
        });
        assert!(tracked > 50 && full > 0, "{format:?}: {tracked} detections, {full} full windows");
    }
}

#[test]
fn the_pattern_is_exactly_its_squares_in_every_pixel_format() {
    let (config, sensor) = (VisionConfig::default(), (500, 375));
    let formats = [
        PixelFormat::Rgb8,
        PixelFormat::Bgr8,
        PixelFormat::Yuyv,
        PixelFormat::Bayer8(BayerPattern::Rggb),
        PixelFormat::Bayer8(BayerPattern::Bggr),
        PixelFormat::Bayer8(BayerPattern::Grbg),
        PixelFormat::Bayer8(BayerPattern::Gbrg),
    ];
    // Sampled (the widened RoIs, a stripe) and pixel by pixel (the paper's RoI); those
    // around the ring's stripe hold the ring.
    let stripe = ring_window(&config, sensor);
    let (cx, cy) = (stripe.x + stripe.width / 2, stripe.y + stripe.height / 2);
    let around = |side: u32| Window { x: cx - side / 2, y: cy - side / 2, width: side, height: side };
    // The ring, inscribed in the stripe, and the margin it keeps from a window's edges.
    let centre = (
        f64::from(stripe.x) + f64::from(stripe.width - 1) / 2.0,
        f64::from(stripe.y) + f64::from(stripe.height - 1) / 2.0,
    );
    let reach = f64::from(stripe.height) / 2.0 - 1.0;
    let holds = |w: &Window| {
        let within = |c: f64, start: u32, n: u32| {
            c - reach >= f64::from(start) && c + reach <= f64::from(start + n - 1)
        };
        within(centre.0, w.x, w.width) && within(centre.1, w.y, w.height)
    };
    let windows = [
        Window { x: 0, y: 0, width: 256, height: 256 },
        Window { x: 3, y: 101, width: 225, height: 225 },
        Window { x: 0, y: 279, width: 500, height: 96 },
        Window { x: 171, y: 33, width: 150, height: 150 },
        stripe,
        around(150),
        around(225),
        around(256),
    ];
    for format in formats {
        for window in windows {
            let (record, squares) = pattern_frame(&config, format, sensor, window, false, 0);
            let frame = record.frame(sensor).unwrap();
            let mut detector = Detector::new(&config, &Intrinsics::default()).unwrap();
            let report = detector.search_as_tracked(&frame, window).unwrap();
            let w = &report.work;
            let at = format!("{format:?} {window:?}: {report:?}");
            let step = if window.pixels() > 150 * 150 { 2 } else { 1 };
            assert_eq!((report.window, report.step, w.pixels), (window, step, window.samples(step)), "{at}");
            assert!(w.runs.iter().all(|&n| n <= MAX_RUNS) && report.glove.is_none(), "{at}");
            assert!(at_the_bounds(&report, squares, format), "{at}");
            // With the ring, where the window holds it: the ball, centred, beside the squares
            // (fewer of the ball's colour, the ring's runs taking their place).
            let (record, ring_squares) = pattern_frame(&config, format, sensor, window, true, 0);
            let with_ring = detector.search_as_tracked(&record.frame(sensor).unwrap(), window).unwrap();
            if !holds(&window) {
                assert_eq!((with_ring, ring_squares), (report, squares), "{at}");
                continue;
            }
            let (report, squares) = (with_ring, ring_squares);
            let (w, at) = (&report.work, format!("{format:?} {window:?} ring: {report:?}"));
            let ball = report.ball.unwrap();
            // Within half a pixel, or half a step where it samples.
            let near = |got: f64, want: f64| (got - want).abs() < 0.5 * f64::from(step).max(1.0) + 1e-9;
            assert!(near(ball.u_px, centre.0) && near(ball.v_px, centre.1), "{at}");
            // A disc of the ring's outer radius, holes filled.
            assert!(ball.semi_axes_px.1 > 0.8 * reach, "{at}");
            let runs = square_runs(step);
            assert!(w.runs[0] > runs * squares[0] && w.runs[0] <= MAX_RUNS, "{at}");
            assert_eq!((w.runs[1], w.blobs), (runs * squares[1], [MAX_BLOBS; 2]), "{at}");
        }
    }
}

#[test]
fn adversarial_ball_is_found_in_a_stripe_then_kept_in_the_roi_at_the_labellers_bounds() {
    for format in WORLDS {
        let log = throw(format);
        let sensor = (log.config.camera.width_px, log.config.camera.height_px);
        let stripes: Vec<Window> = roi::stripes(&log.config.vision, sensor).collect();
        let ring = ring_window(&log.config.vision, sensor);
        let roi = log.config.vision.roi_px;
        let (mut searched, mut kept) = (Vec::new(), 0);
        replay(&log, InputKind::AdversarialBall, |input, out, report, squares| {
            let at = format!("{format:?} tick {}", input.tick);
            // Seen, never moving, so never thrown.
            assert_eq!(out.phase, Phase::WaitForThrow, "{at}");
            let Some(report) = report else { return };
            let window = out.telemetry.searched.unwrap();
            searched.push(window);
            assert_eq!(out.work.pixels, window.samples(report.step), "{at}");
            // Never the labeller's early exit; the glove's squares all labelled.
            assert!(report.ball != Err(Miss::Clutter), "{at}: {report:?}");
            assert_eq!(report.work.runs[1], square_runs(report.step) * squares[1], "{at}: {report:?}");
            if (window.width, window.height) == (roi, roi) {
                // The paper's RoI, pixel by pixel: the ring, its runs (two a row of it but
                // at its top and bottom, so more than the stripe's rows) beside the squares'.
                let ball = out.telemetry.detection.unwrap_or_else(|| panic!("{at}: {report:?}"));
                assert_eq!((report.step, out.work.pixels), (1, MAX_FRAME_SAMPLES), "{at}");
                assert!(ball.semi_axes_px.1 > 0.4 * f64::from(ring.height), "{at}: {ball:?}");
                let ring_runs = ring.height as usize;
                assert!(report.work.runs[0] > SQUARE as usize * squares[0] + ring_runs, "{at}: {report:?}");
                assert_eq!(report.work.blobs, [MAX_BLOBS; 2], "{at}");
                kept += 1;
            }
        });
        // The stripes down to the ring's, then the RoI on it, every frame.
        let to_ring = stripes.iter().position(|s| *s == ring).unwrap() + 1;
        assert_eq!(searched[..to_ring], stripes[..to_ring], "{format:?}");
        assert!(kept > 100 && kept == searched.len() - to_ring, "{format:?}: {kept} of {}", searched.len());
    }
}

/// A timing gate that timed nothing must not pass: `--ticks 0` and `--repeats 0` are
/// refused (`--repeats 0` silently ran once), and `--only-tick` of a tick the log does not
/// have is an error (it printed `"ticks":0` and exited 0).
#[test]
fn empty_evidence_is_refused_not_passed() {
    let refused = |args: &[&str], said: &str| {
        let out = Command::new(env!("CARGO_BIN_EXE_eyecatch-rt")).arg("wcet").args(args).output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(stderr.contains(said), "{args:?}: {stderr}");
        assert!(out.stdout.is_empty(), "{args:?} reported: {}", String::from_utf8_lossy(&out.stdout));
    };
    refused(&["--no-rt", "--ticks", "0"], "--ticks");
    refused(&["--no-rt", "--repeats", "0"], "--repeats");
    refused(&["--no-rt", "--only-tick", "0:99999"], "--only-tick 0:99999: log 0 has no tick 99999");
}

/// `eyecatch-rt wcet` with `args`, as it ran.
fn wcet_run(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_eyecatch-rt")).arg("wcet").args(args).output().unwrap()
}

/// Throw `index` of campaign 1 recorded into `dir/name`, with or without its frames' pixels.
fn recorded(dir: &TempDir, name: &str, index: u64, frames: bool) -> PathBuf {
    let path = dir.path(name);
    let log = Some(host_sim::rig::LogRequest { path: &path, frames });
    let recorders = host_sim::rig::Recorders { log, ..Default::default() };
    let config = firmware::catcher::CatcherConfig::default();
    host_sim::rig::run_throw_recorded(&WorldConfig::default(), &config, 1, index, recorders).unwrap();
    path
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Partial evidence fails the gate: a log with a damaged chunk, cut short or with a chunk
/// zeroed is read with every check and refused, naming the file and the record; a log
/// without its frames' pixels (4 ticks, 0 pixels passed) times no vision work and is
/// refused by name. Nothing is reported (issue 16, defect A).
#[test]
fn a_damaged_cut_zeroed_or_pixel_less_log_is_refused_by_name() {
    let dir = TempDir::new("partial");
    let clean = std::fs::read(recorded(&dir, "throw.mcap", 0, true)).unwrap();
    let light = recorded(&dir, "light.mcap", 0, false);
    let (k, &(chunk, _, len)) =
        mcap_records::records(&clean).iter().enumerate().filter(|(_, r)| r.1 == 0x06).nth(2).unwrap();
    let mut crc = clean.clone();
    crc[chunk + len / 2..chunk + len / 2 + 64].iter_mut().for_each(|b| *b ^= 0x5a);
    let mut zeroed = clean.clone();
    zeroed[chunk..chunk + len].fill(0);
    let cases: [(&str, &[u8], String); 3] = [
        ("crc.mcap", &crc, format!("in record {k} (a chunk) at byte {chunk}: ")),
        (
            "cut.mcap",
            &clean[..chunk + len / 2],
            format!("the file ends in record {k} (a chunk) at byte {chunk}"),
        ),
        ("zeroed.mcap", &zeroed, format!("in record {k} (opcode 0x00, zeroed bytes) at byte {chunk}")),
    ];
    let refused = |path: &Path, said: &str| {
        let out = wcet_run(&["--no-rt", "--ticks", "50", "--repeats", "1", "--log", s(path)]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{path:?}: {err}");
        assert!(err.contains(said), "{path:?}: {err}");
        assert!(out.stdout.is_empty(), "{path:?} reported: {}", String::from_utf8_lossy(&out.stdout));
    };
    for (name, bytes, said) in cases {
        let path = dir.path(name);
        std::fs::write(&path, bytes).unwrap();
        refused(&path, &format!("{}: ", s(&path)));
        refused(&path, &said);
    }
    let said = format!("{}: its 0 frame pixels", s(&light));
    refused(&light, &said);
}

/// With two logs, each is timed up to `--ticks` of each kind (the second got none: the
/// budget was shared), and the report says per log what was read and checked.
#[test]
fn each_log_is_timed_and_its_evidence_reported() {
    let dir = TempDir::new("two-logs");
    let logs = [recorded(&dir, "a.mcap", 0, true), recorded(&dir, "b.mcap", 1, true)];
    let out =
        wcet_run(&["--no-rt", "--ticks", "60", "--repeats", "1", "--log", s(&logs[0]), "--log", s(&logs[1])]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let r: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(r["ticks"], 2 * 4 * 60, "{r}");
    for log in r["logs"].as_array().unwrap() {
        assert_eq!(log["ticks"], 60, "{log}");
    }
    let sources = r["sources"].as_array().unwrap();
    assert_eq!(sources.len(), 2, "{r}");
    for (source, path) in sources.iter().zip(&logs) {
        let read = hal::recording::read_log(path).unwrap();
        let frames =
            read.inputs.iter().filter(|i| i.frame.as_ref().is_some_and(|f| !f.pixels.is_empty())).count();
        let pixels: u64 =
            read.inputs.iter().filter_map(|i| i.frame.as_ref()).map(|f| u64::from(f.width * f.height)).sum();
        assert_eq!(source["log"], s(path), "{source}");
        assert_eq!(source["ticks"], read.inputs.len(), "{source}");
        assert_eq!(source["ticks_timed"], 4 * 60, "{source}");
        assert_eq!(
            (source["frames"].as_u64(), source["pixels"].as_u64()),
            (Some(frames as u64), Some(pixels)),
            "{source}"
        );
        assert!(frames > 100 && pixels > 0, "{source}");
        assert_eq!(source["crc"], "verified", "{source}");
    }
}
