//! The firmware's detector against host-sim's renderer, which draws the ball by true
//! perspective (an ellipse off-axis), shaded, blurred over the exposure, on an indoor
//! background with a lighting gradient, sensor noise, distractors and the glove. Truth is
//! the projection of the ball's centre.

use firmware::camera::Intrinsics;
use firmware::vision::{
    Detector, FrameReport, MAX_BLOBS, MAX_RUNS, MAX_WINDOW_PIXELS, PixelFormat, Release, VisionConfig, Window,
};
use host_sim::world::render::{
    self, Background, BallLook, DISTRACTOR_PRESETS, Distractor, GLOVE_BLUE, GloveLook, Scene, Shape,
};
use nalgebra::{Vector2, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

const FOCAL_PX: f64 = 400.0;

fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

/// Renders `scene`, encodes it whole as `format`, and runs `f` on the frame.
fn with_frame<T>(
    scene: &Scene,
    format: PixelFormat,
    seed: u64,
    f: impl FnOnce(&firmware::vision::Frame<'_>) -> T,
) -> T {
    let image = render::render(scene, &mut rng(seed)).expect("valid scene");
    let encoded = render::encode(&image, format, image.window()).expect("encodable");
    f(&encoded.frame(0).expect("valid frame"))
}

fn check_bounds(r: &FrameReport) {
    assert!(r.work.pixels <= MAX_WINDOW_PIXELS);
    assert!(r.work.runs.iter().all(|&n| n <= MAX_RUNS) && r.work.blobs.iter().all(|&n| n <= MAX_BLOBS));
}

/// A ball centred at normalized (X, Y) at depth z, moving, for the accuracy sweep.
fn ball_at(x: f64, y: f64, z: f64, r: &mut ChaCha8Rng) -> BallLook {
    BallLook {
        centre_m: Vector3::new(x * z, y * z, z),
        // Up to ~1 m/s across the image: a few pixels of blur over 2 ms close up.
        velocity_m_s: Vector3::new(r.random::<f64>() - 0.5, r.random::<f64>() - 0.5, -r.random::<f64>())
            * 2.0,
        ..BallLook::default()
    }
}

fn accuracy(format: PixelFormat) -> (f64, f64, usize) {
    let intrinsics = Intrinsics::default();
    let mut detector = Detector::new(&VisionConfig::default(), &intrinsics).unwrap();
    let mut r = rng(7);
    let (mut sq, mut worst, mut n) = (0.0, 0.0f64, 0);
    // Depths from 0.3 m (radius ≈ 47 px) to 2.3 m (radius 6 px), across the image as far as
    // the whole ball stays inside it.
    for (k, z) in [0.3, 0.45, 0.7, 1.0, 1.5, 2.3].into_iter().enumerate() {
        let radius_n = 0.035 / z * 1.1;
        for i in 0..5u32 {
            for j in 0..4u32 {
                let x = (-0.6 + radius_n + (1.2 - 2.0 * radius_n) * f64::from(i) / 4.0) * 0.97;
                let y = (-0.45 + radius_n + (0.9 - 2.0 * radius_n) * f64::from(j) / 3.0) * 0.97;
                let scene = Scene {
                    ball: Some(ball_at(x, y, z, &mut r)),
                    background: Background::Indoor { seed: (k as u32 * 20 + i * 4 + j).into() },
                    ..Scene::default()
                };
                let truth = render::truth(&scene).unwrap();
                // A RoI around the ball, as the tracker would place it.
                let side = 150.max((2.6 * 0.035 / z * FOCAL_PX) as u32).min(256);
                let roi = Window {
                    x: (truth.pixel.x - f64::from(side) / 2.0).clamp(0.0, f64::from(500 - side)) as u32,
                    y: (truth.pixel.y - f64::from(side) / 2.0).clamp(0.0, f64::from(375 - side)) as u32,
                    width: side,
                    height: side,
                };
                let report = with_frame(&scene, format, 1000 + n as u64, |frame| {
                    detector.detect(frame, Some(roi)).unwrap()
                });
                check_bounds(&report);
                let d = report
                    .ball
                    .unwrap_or_else(|m| panic!("{format:?}: no ball at X {x:.2} Y {y:.2} z {z}: {m:?}"));
                let err = ((d.s - truth.normalized) * FOCAL_PX).norm();
                sq += err * err;
                worst = worst.max(err);
                n += 1;
            }
        }
    }
    ((sq / n as f64).sqrt(), worst, n)
}

#[test]
fn centre_error_is_sub_third_pixel_rgb() {
    let (rms, worst, n) = accuracy(PixelFormat::Rgb8);
    println!("RGB8: {n} frames, centre error RMS {rms:.3} px, worst {worst:.3} px");
    assert!(rms <= 0.3, "RMS {rms:.3} px");
}

#[test]
fn centre_error_is_sub_third_pixel_bayer() {
    let (rms, worst, n) = accuracy(PixelFormat::Bayer8(firmware::vision::BayerPattern::Rggb));
    println!("Bayer RGGB: {n} frames, centre error RMS {rms:.3} px, worst {worst:.3} px");
    assert!(rms <= 0.3, "RMS {rms:.3} px");
}

/// Three distractors of nearby hue somewhere in the image, away from `avoid` (px).
fn distractors(r: &mut ChaCha8Rng, avoid: Vector2<f64>, keep_out_px: f64) -> Vec<Distractor> {
    let mut out = Vec::new();
    while out.len() < 3 {
        let c = Vector2::new(20.0 + 460.0 * r.random::<f64>(), 20.0 + 335.0 * r.random::<f64>());
        let colour = DISTRACTOR_PRESETS[r.random_range(0..DISTRACTOR_PRESETS.len())];
        let (shape, extent) = if r.random::<bool>() {
            let radius_px = 5.0 + 15.0 * r.random::<f64>();
            (Shape::Disc { centre_px: c, radius_px }, radius_px)
        } else {
            let half = Vector2::new(5.0 + 20.0 * r.random::<f64>(), 5.0 + 20.0 * r.random::<f64>());
            (Shape::Rect { min_px: c - half, max_px: c + half }, half.norm())
        };
        // Beside the ball, never over it (a hidden ball is not a missed one).
        if (c - avoid).norm() >= keep_out_px + extent + 4.0 {
            out.push(Distractor { shape, colour });
        }
    }
    out
}

#[test]
fn detection_rate_with_three_distractors() {
    let mut detector = Detector::new(&VisionConfig::default(), &Intrinsics::default()).unwrap();
    let mut r = rng(11);
    let (mut found, n) = (0u32, 300u32);
    for k in 0..n {
        let z = 0.6 + 1.6 * r.random::<f64>();
        let margin = 0.035 / z * 1.3;
        let (x, y) = (
            (r.random::<f64>() - 0.5) * (1.2 - 2.0 * margin),
            (r.random::<f64>() - 0.5) * (0.9 - 2.0 * margin),
        );
        let mut scene = Scene {
            ball: Some(ball_at(x, y, z, &mut r)),
            background: Background::Indoor { seed: k.into() },
            ..Scene::default()
        };
        let truth = render::truth(&scene).unwrap();
        scene.distractors = distractors(&mut r, truth.pixel, 0.035 / z * FOCAL_PX);
        let report =
            with_frame(&scene, PixelFormat::Rgb8, k.into(), |frame| detector.detect(frame, None).unwrap());
        match report.ball {
            Ok(d) if (d.s - truth.normalized).norm() * FOCAL_PX < 2.0 => found += 1,
            other => println!("frame {k}: z {z:.2} at {:?}: {other:?}", truth.pixel),
        }
    }
    let rate = f64::from(found) / f64::from(n);
    println!("detection rate with 3 distractors: {found}/{n} = {:.1} %", 100.0 * rate);
    assert!(rate >= 0.99, "{found}/{n}");
}

#[test]
fn no_detection_without_a_ball() {
    let mut detector = Detector::new(&VisionConfig::default(), &Intrinsics::default()).unwrap();
    let mut r = rng(13);
    let mut false_alarms = 0;
    for k in 0..1000 {
        let mut scene =
            Scene { ball: None, background: Background::Indoor { seed: 5000 + k }, ..Scene::default() };
        scene.distractors = distractors(&mut r, Vector2::new(-1e3, -1e3), 0.0);
        if k % 2 == 0 {
            scene.glove = Some(GloveLook {
                centre_px: Vector2::new(80.0 + 340.0 * r.random::<f64>(), 80.0 + 215.0 * r.random::<f64>()),
                semi_axes_px: Vector2::new(30.0, 40.0),
                angle_rad: r.random::<f64>(),
                colour: GLOVE_BLUE,
                in_front_of_ball: false,
            });
        }
        scene.lighting.gain = 0.8 + 0.4 * r.random::<f64>();
        let report = with_frame(&scene, PixelFormat::Rgb8, k, |frame| detector.detect(frame, None).unwrap());
        if report.ball.is_ok() {
            false_alarms += 1;
        }
    }
    println!("ball-free frames with a detection: {false_alarms}/1000");
    assert_eq!(false_alarms, 0);
}

#[test]
fn the_roi_tracks_a_ball_crossing_the_image_at_1000_px_per_s() {
    let mut detector = Detector::new(&VisionConfig::default(), &Intrinsics::default()).unwrap();
    let z = 1.5;
    // 1000 px/s at 130 fps: 7.7 px per frame, left to right and a little down.
    let (speed_px, fps) = (1000.0, 130.0);
    let mut acquired = None;
    let frames = 55u32;
    for k in 0..frames {
        let t = f64::from(k) / fps;
        let (u, v) = (40.0 + speed_px * t * 0.95, 100.0 + speed_px * t * 0.3);
        let s = Vector2::new((u - 249.5) / FOCAL_PX, (v - 187.0) / FOCAL_PX);
        let v_m_s = Vector3::new(0.95, 0.3, 0.0) * speed_px / FOCAL_PX * z;
        let scene = Scene {
            ball: Some(BallLook {
                centre_m: Vector3::new(s.x * z, s.y * z, z),
                velocity_m_s: v_m_s,
                ..BallLook::default()
            }),
            background: Background::Indoor { seed: 77 },
            ..Scene::default()
        };
        let truth = render::truth(&scene).unwrap();
        let report = with_frame(&scene, PixelFormat::Rgb8, 500 + u64::from(k), |frame| {
            detector.process(frame).unwrap()
        });
        check_bounds(&report);
        match (acquired, report.ball) {
            (None, Ok(_)) => acquired = Some(k),
            (Some(_), Err(m)) => panic!("lost the ball at frame {k} (window {:?}): {m:?}", report.window),
            _ => {}
        }
        if let Ok(d) = report.ball {
            assert!((d.s - truth.normalized).norm() * FOCAL_PX < 1.0, "frame {k}");
            if acquired != Some(k) {
                // Tracking: a 150 px RoI, not the full-image search.
                assert_eq!(report.window.width, 150, "frame {k}");
            }
        }
    }
    let first = acquired.expect("the ball was found");
    println!("acquired at frame {first}, tracked to frame {}", frames - 1);
    // The full-image search covers the image in 6 tiles, one per frame.
    assert!(first <= 6);
}

#[test]
fn held_then_thrown_through_a_scripted_release() {
    let config = VisionConfig::default();
    let mut detector = Detector::new(&config, &Intrinsics::default()).unwrap();
    let z = 3.0;
    let glove_at = |k: u32| Vector2::new(200.0 + 2.0 * f64::from(k), 250.0 - 1.0 * f64::from(k));
    let mut released_at = None;
    for k in 0..40u32 {
        let g = glove_at(k.min(20));
        // Held for 20 frames (the ball in the glove, fingers partly over it); then thrown:
        // up and to the right at ~10 px per frame.
        let ball_px = if k < 20 {
            g + Vector2::new(6.0, -8.0)
        } else {
            g + Vector2::new(6.0, -8.0) + Vector2::new(8.0, -6.0) * f64::from(k - 19)
        };
        let s = Vector2::new((ball_px.x - 249.5) / FOCAL_PX, (ball_px.y - 187.0) / FOCAL_PX);
        let scene = Scene {
            ball: Some(BallLook { centre_m: Vector3::new(s.x * z, s.y * z, z), ..BallLook::default() }),
            glove: Some(GloveLook {
                centre_px: g,
                semi_axes_px: Vector2::new(22.0, 30.0),
                angle_rad: 0.3,
                colour: GLOVE_BLUE,
                in_front_of_ball: k < 20,
            }),
            background: Background::Indoor { seed: 3 },
            ..Scene::default()
        };
        let report = with_frame(&scene, PixelFormat::Rgb8, 900 + u64::from(k), |frame| {
            detector.process(frame).unwrap()
        });
        if k < 20 {
            assert_ne!(report.release, Release::Thrown, "frame {k}: thrown before the release");
        }
        if report.release == Release::Thrown && released_at.is_none() {
            released_at = Some(k);
        }
    }
    let at = released_at.expect("the throw was declared");
    println!("release declared at frame {at} (ball leaves the glove at frame 20)");
    assert!((20..=20 + config.thrown_debounce_frames + 3).contains(&at), "declared at frame {at}");
}
