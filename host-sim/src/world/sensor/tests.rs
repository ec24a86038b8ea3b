use super::*;
use crate::world::camera::look_at;
use crate::world::noise::NoiseKey;
use crate::world::render::{
    BALL_ORANGE, BallLook, Distractor, GLOVE_BLUE, GloveLook, Scene, SensorNoise, Shape, encode, render,
    render_window,
};
use firmware::camera::Intrinsics;
use firmware::vision::Window;
use firmware::vision::frame::{BayerPattern, PixelFormat};
use nalgebra::{Isometry3, Rotation3, Translation3, UnitQuaternion};

const P: u64 = DEFAULT_FRAME_PERIOD_NS;
const GREY: Rgb = [40, 40, 40];

/// Flat light, no noise, a uniform grey, no distractors, a matte ball: what geometry
/// and timing tests need.
fn quiet() -> CameraWorldConfig {
    CameraWorldConfig {
        ball_specular: 0.0,
        lighting: LightingConfig {
            gain_amplitude: 0.0,
            gradient: [0.0, 0.0],
            ambient: 1.0,
            ..Default::default()
        },
        noise: NoiseConfig { enabled: false, ..Default::default() },
        background: BackgroundConfig::Uniform(GREY),
        distractors: DistractorConfig { count: 0, ..Default::default() },
        ..Default::default()
    }
}

fn camera(config: &CameraWorldConfig, seed: u64) -> SimCamera {
    SimCamera::new(config, GivenCalibration::none(config), ChaCha8Rng::seed_from_u64(seed)).unwrap()
}

/// Camera at the world origin with the world's axes; the ball still at `ball_c`.
fn still(ball_c: Vector3<f64>) -> impl Fn(u64) -> Exposure + Copy {
    move |_| Exposure {
        nominal_camera_to_world: Isometry3::identity(),
        camera_velocity: None,
        ball_p: ball_c,
        ball_v: Vector3::zeros(),
        glove_p: None,
    }
}

fn pose_looking_at(c: Vector3<f64>, target: Vector3<f64>) -> Isometry3<f64> {
    let r: Rotation3<f64> = look_at(&c, &target).unwrap();
    Isometry3::from_parts(Translation3::from(c), UnitQuaternion::from_rotation_matrix(&r))
}

/// Every frame up to `until_ns`, polled every `tick_ns`, with its poll time.
fn run(
    cam: &mut SimCamera,
    until_ns: u64,
    tick_ns: u64,
    world: impl Fn(u64) -> Exposure + Copy,
) -> Vec<(u64, SimFrame)> {
    let mut out = Vec::new();
    let mut t = cam.now_ns();
    while t <= until_ns {
        cam.advance_to(t, world).unwrap();
        while let Some(f) = cam.poll(t).unwrap() {
            out.push((t, f));
        }
        t += tick_ns;
    }
    out
}

/// Coverage-weighted centroid of the ball over a uniform `GREY`, sensor px, of an RGB8
/// frame: α = (p − grey)·(ball − grey) / |ball − grey|² per pixel.
fn centroid(frame: &SimFrame, ball: Rgb) -> (f64, Vector2<f64>) {
    let contrast: [f64; 3] = core::array::from_fn(|c| ball[c] as f64 - GREY[c] as f64);
    let norm2: f64 = contrast.iter().map(|c| c * c).sum();
    let (mut total, mut first) = (0.0, Vector2::zeros());
    for y in 0..frame.height {
        for x in 0..frame.width {
            let i = y as usize * frame.stride + 3 * x as usize;
            let alpha: f64 =
                (0..3).map(|c| (frame.pixels[i + c] as f64 - GREY[c] as f64) * contrast[c]).sum::<f64>()
                    / norm2;
            total += alpha;
            first += Vector2::new((x + frame.offset_x) as f64, (y + frame.offset_y) as f64) * alpha;
        }
    }
    (total, first / total)
}

#[test]
fn timestamps_are_mid_exposure_and_frames_arrive_5_to_7_ms_after_it_ends() {
    let config = quiet();
    let mut cam = camera(&config, 1);
    cam.request_roi(0, 175, 112).unwrap();
    let tick = 250_000;
    let frames = run(&mut cam, 1_000_000_000, tick, still(Vector3::new(0.0, 0.0, 1.0)));
    assert!(frames.len() >= 128, "{}", frames.len());
    let mut delays = Vec::new();
    for (k, (polled, f)) in frames.iter().enumerate() {
        let k = k as u64;
        assert_eq!(f.index, k);
        // k periods of 7 692 308 ns, plus half of the 2 ms exposure.
        assert_eq!(f.t_mid_exposure_ns, k * 7_692_308 + 1_000_000);
        let delay = f.t_available_ns - (f.t_mid_exposure_ns + 1_000_000);
        assert!((5_000_000..=7_000_000).contains(&delay), "frame {k}: {delay} ns");
        // Delivered at the first poll at or after its arrival, never before.
        assert!(*polled >= f.t_available_ns && *polled - f.t_available_ns < tick);
        delays.push(delay as f64);
    }
    let n = delays.len() as f64;
    let mean = delays.iter().sum::<f64>() / n;
    let sd = (delays.iter().map(|d| (d - mean) * (d - mean)).sum::<f64>() / (n - 1.0)).sqrt();
    // Uniform on ±1 ms: σ = 1/√3 ms.
    assert!((mean - 6e6).abs() < 0.2e6, "mean {mean}");
    assert!((sd / (1e6 / 3f64.sqrt()) - 1.0).abs() < 0.2, "σ {sd}");
    assert!(delays.iter().cloned().fold(f64::INFINITY, f64::min) < 5.2e6);
    assert!(delays.iter().cloned().fold(0.0, f64::max) > 6.8e6);
    assert_eq!(cam.dropped_frames(), 0);
}

#[test]
fn a_window_request_applies_from_the_next_exposure_start() {
    // A queue long enough to hold every frame until the end.
    let config = CameraWorldConfig { queue_capacity: 64, ..quiet() };
    let mut cam = camera(&config, 2);
    let world = still(Vector3::new(0.0, 0.0, 1.0));
    let requests = |cam: &mut SimCamera, t: u64, r: Readout| {
        cam.advance_to(t, world).unwrap();
        match r {
            Readout::Full => cam.request_full_frame(t).unwrap(),
            Readout::Roi { x, y } => assert_eq!(cam.request_roi(t, x as i64, y as i64).unwrap(), (x, y)),
        }
    };
    // During exposure 3 (it runs from 3P to 3P + 2 ms): from exposure 4 on.
    requests(&mut cam, 3 * P + 500_000, Readout::Roi { x: 100, y: 50 });
    // Between exposures 5 and 6: from 6 on.
    requests(&mut cam, 5 * P + 3_000_000, Readout::Roi { x: 200, y: 60 });
    // 1 ns before exposure 8 starts: 8 has it.
    requests(&mut cam, 8 * P - 1, Readout::Full);
    // At the very start of exposure 10: too late for it, 11 has it.
    requests(&mut cam, 10 * P, Readout::Roi { x: 10, y: 20 });
    // Two requests before one start: the last wins (13).
    requests(&mut cam, 12 * P + 1, Readout::Roi { x: 1, y: 2 });
    requests(&mut cam, 12 * P + 3_000_000, Readout::Roi { x: 3, y: 4 });
    let frames = run(&mut cam, 16 * P + 10_000_000, 1_000_000, world);
    let window = |f: &SimFrame| match (f.width, f.height) {
        (500, 375) => Readout::Full,
        (150, 150) => Readout::Roi { x: f.offset_x, y: f.offset_y },
        other => panic!("{other:?}"),
    };
    let expected = |k: u64| match k {
        0..=3 => Readout::Full,
        4..=5 => Readout::Roi { x: 100, y: 50 },
        6..=7 => Readout::Roi { x: 200, y: 60 },
        8..=10 => Readout::Full,
        11..=12 => Readout::Roi { x: 10, y: 20 },
        _ => Readout::Roi { x: 3, y: 4 },
    };
    assert!(frames.len() >= 16 && cam.dropped_frames() == 0);
    for (k, (_, f)) in frames.iter().enumerate() {
        assert_eq!(f.index, k as u64);
        assert_eq!(window(f), expected(f.index), "frame {}", f.index);
        let view = f.frame().unwrap();
        assert_eq!(view.offset(), (f.offset_x, f.offset_y));
        assert_eq!(view.t_mid_exposure_ns(), f.t_mid_exposure_ns);
    }
    // A request in the camera's past is refused.
    let e = cam.request_roi(cam.now_ns() - 1, 0, 0).unwrap_err();
    assert!(matches!(e, SensorError::TimeWentBackwards { .. }), "{e}");
}

#[test]
fn offsets_are_clamped_into_the_image_and_aligned_for_bayer() {
    let config = quiet();
    let mut cam = camera(&config, 3);
    assert_eq!(cam.request_roi(0, -50, 1000).unwrap(), (0, 225));
    assert_eq!(cam.request_roi(0, 400, 100).unwrap(), (350, 100));
    assert_eq!(cam.request_roi(0, i64::MAX, i64::MIN).unwrap(), (350, 0));
    assert_eq!(cam.request_roi(0, 101, 77).unwrap(), (101, 77));

    let bayer = CameraWorldConfig { pixel_format: PixelFormat::Bayer8(BayerPattern::Grbg), ..quiet() };
    let mut cam = camera(&bayer, 3);
    assert_eq!(cam.request_roi(0, 101, 77).unwrap(), (100, 76));
    assert_eq!(cam.request_roi(0, 1000, 1000).unwrap(), (350, 224));
    let odd = CameraWorldConfig { roi_width_px: 151, roi_height_px: 151, ..bayer.clone() };
    assert_eq!(camera(&odd, 3).request_roi(0, 1000, 1000).unwrap(), (348, 224));
    let yuyv = CameraWorldConfig { pixel_format: PixelFormat::Yuyv, ..quiet() };
    assert_eq!(camera(&yuyv, 3).request_roi(0, 101, 77).unwrap(), (100, 77));

    // A still scene: the window's bytes are the full frame's at the same sensor pixels,
    // so the mosaic phase is the sensor's.
    let mut cam = camera(&bayer, 3);
    let world = still(Vector3::new(0.05, 0.02, 0.6));
    cam.advance_to(P, world).unwrap();
    let (x, y) = cam.request_roi(P, 213, 99).unwrap();
    let frames = run(&mut cam, 4 * P, 1_000_000, world);
    let full = &frames[0].1;
    let window = &frames.iter().find(|(_, f)| f.width == 150).unwrap().1;
    assert_eq!((window.offset_x, window.offset_y), (x, y));
    assert_eq!((x, y), (212, 98));
    assert!(window.frame().is_ok());
    let mut ball_bytes = 0;
    for j in 0..150 {
        for i in 0..150 {
            let a = window.pixels[j * window.stride + i];
            let b = full.pixels[(j + y as usize) * full.stride + i + x as usize];
            assert_eq!(a, b, "({i}, {j})");
            ball_bytes += usize::from(a != GREY[0]);
        }
    }
    assert!(ball_bytes > 500, "{ball_bytes}");
}

#[test]
fn the_ball_is_drawn_where_the_true_lens_projects_it() {
    // Blurred and still, near and far, on-axis and off-axis, full frame and window.
    let config = CameraWorldConfig { blur_subframes: 16, ..quiet() };
    for (p, v) in [
        (Vector3::new(0.0, 0.0, 1.0), Vector3::zeros()),
        (Vector3::new(0.3, -0.2, 1.2), Vector3::new(-4.0, 2.0, -6.0)),
        (Vector3::new(-0.25, 0.15, 0.8), Vector3::new(3.0, 3.0, -8.0)),
        (Vector3::new(0.9, 0.6, 3.0), Vector3::new(0.0, -5.0, -5.0)),
    ] {
        let world = move |_| Exposure { ball_v: v, ..still(p)(0) };
        let mut cam = camera(&config, 4);
        cam.advance_to(config.exposure_ns, world).unwrap();
        let mut frames = vec![cam.in_flight.back().unwrap().clone()];
        let truth_px = frames[0].truth.ball.unwrap().pixel;
        // The true lens: s = (x/z, y/z) through k1 = −0.05.
        let s = Vector2::new(p.x / p.z, p.y / p.z);
        let r2 = s.norm_squared();
        let expected =
            Vector2::new(400.0 * s.x * (1.0 - 0.05 * r2) + 249.5, 400.0 * s.y * (1.0 - 0.05 * r2) + 187.0);
        assert!((truth_px - expected).norm() < 1e-9, "{truth_px} {expected}");
        cam.request_roi(cam.now_ns(), truth_px.x as i64 - 75, truth_px.y as i64 - 75).unwrap();
        cam.advance_to(P + config.exposure_ns, world).unwrap();
        frames.push(cam.in_flight.back().unwrap().clone());
        assert_eq!(frames[1].width, 150);
        for f in &frames {
            let (area, c) = centroid(f, BALL_ORANGE);
            let error = (c - truth_px).norm();
            assert!(error < 1.0, "{p}: {error} px from the truth ({} px)", f.width);
            assert!(area > 5.0, "{area}");
        }
    }
}

#[test]
fn in_the_default_world_the_ball_segments_near_its_truth() {
    let config = CameraWorldConfig::default();
    let c = Vector3::new(0.0, 1.0, 0.8);
    let ball = Vector3::new(0.1, 1.3, 1.8);
    let pose = pose_looking_at(c, Vector3::new(0.0, 1.4, 2.0));
    let world = move |_| Exposure {
        nominal_camera_to_world: pose,
        camera_velocity: None,
        ball_p: ball,
        ball_v: Vector3::new(0.0, 1.0, -6.0),
        glove_p: None,
    };
    for seed in 0..5 {
        let cal = GivenCalibration::draw(&config, &mut ChaCha8Rng::seed_from_u64(seed)).unwrap();
        let mut cam = SimCamera::new(&config, cal, ChaCha8Rng::seed_from_u64(seed)).unwrap();
        cam.advance_to(config.exposure_ns, world).unwrap();
        let f = cam.in_flight.back().unwrap().clone();
        let truth_px = f.truth.ball.unwrap().pixel;
        // Orange: red well above green, green above blue.
        // Within 30 px of it (the ball's radius is ≈ 13 px; distractors lie elsewhere).
        let (mut n, mut sum) = (0.0, Vector2::zeros());
        let (x0, y0) = (truth_px.x as u32 - 30, truth_px.y as u32 - 30);
        for y in y0..=y0 + 60 {
            for x in x0..=x0 + 60 {
                let i = y as usize * f.stride + 3 * x as usize;
                let [r, g, b] = [0, 1, 2].map(|k| f.pixels[i + k] as f64);
                if r > 1.4 * g && g > b && r > 50.0 {
                    n += 1.0;
                    sum += Vector2::new(x as f64, y as f64);
                }
            }
        }
        let error = (sum / n - truth_px).norm();
        assert!(n > 100.0 && error < 1.0, "seed {seed}: {n} px, {error} px from the truth");
    }
}

#[test]
fn the_mount_error_moves_the_true_camera_and_the_given_intrinsics_are_not_the_true_ones() {
    let config = quiet();
    let angle = 0.2f64.to_radians();
    let error = GivenCalibration {
        given_intrinsics: config.intrinsics,
        hand_camera_error: Isometry3::from_parts(
            Translation3::new(0.0, 0.0, 0.0),
            UnitQuaternion::from_scaled_axis(Vector3::y() * angle),
        ),
    };
    let mut cam = SimCamera::new(&config, error, ChaCha8Rng::seed_from_u64(5)).unwrap();
    cam.advance_to(config.exposure_ns, still(Vector3::new(0.0, 0.0, 1.0))).unwrap();
    let f = cam.in_flight.back().unwrap();
    assert_eq!(f.truth.camera_to_world, error.hand_camera_error);
    // The camera turned by +0.2° about its y axis: a ball straight ahead of the nominal
    // camera appears f tan(0.2°) ≈ 1.4 px to the left.
    let px = f.truth.ball.unwrap().pixel;
    assert!((px.x - (249.5 - 400.0 * angle.tan())).abs() < 1e-3, "{px}");
}

#[test]
fn given_intrinsics_and_offsets_stay_in_their_bounds_with_the_expected_spread() {
    let config = CameraWorldConfig::default();
    let t = config.intrinsics;
    let mut rng = ChaCha8Rng::seed_from_u64(6);
    let n = 500;
    let draws: Vec<GivenCalibration> =
        (0..n).map(|_| GivenCalibration::draw(&config, &mut rng).unwrap()).collect();
    let (mut fx, mut fy, mut cx, mut cy, mut k1, mut t2, mut a2) =
        (vec![], vec![], vec![], vec![], vec![], vec![], vec![]);
    let mut t_mean = Vector3::zeros();
    for d in &draws {
        let g = d.given_intrinsics;
        fx.push(g.fx_px / t.fx_px - 1.0);
        fy.push(g.fy_px / t.fy_px - 1.0);
        cx.push(g.cx_px - t.cx_px);
        cy.push(g.cy_px - t.cy_px);
        k1.push(g.k1 / t.k1 - 1.0);
        assert_eq!((g.width_px, g.height_px, g.k2, g.p1, g.p2, g.k3), (500, 375, 0.0, 0.0, 0.0, 0.0));
        let e = d.hand_camera_error;
        let tr = e.translation.vector;
        t_mean += tr;
        t2.push(tr.norm_squared() / (0.002f64 * 0.002));
        a2.push((e.rotation.angle() / 0.2f64.to_radians()).powi(2));
    }
    // Uniform on ±b: inside the bound, mean 0, σ = b/√3 (σ of the sample σ ≈ 2 %).
    for (values, b, what) in
        [(&fx, 0.005, "fx"), (&fy, 0.005, "fy"), (&cx, 2.0, "cx"), (&cy, 2.0, "cy"), (&k1, 0.1, "k1")]
    {
        assert!(values.iter().all(|v| v.abs() <= b), "{what} out of ±{b}");
        let mean = values.iter().sum::<f64>() / n as f64;
        let sd = (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt();
        assert!(mean.abs() < 4.0 * b / 3f64.sqrt() / (n as f64).sqrt(), "{what} mean {mean}");
        assert!((sd / (b / 3f64.sqrt()) - 1.0).abs() < 0.1, "{what} σ {sd}");
    }
    // Uniform in a ball of radius R: |x| ≤ R, E|x|²/R² = 3/5 (σ of the mean ≈ 0.012).
    for (values, what) in [(&t2, "offset"), (&a2, "angle")] {
        assert!(values.iter().all(|v| *v <= 1.0 + 1e-9), "{what} out of its bound");
        let mean = values.iter().sum::<f64>() / n as f64;
        assert!((mean - 0.6).abs() < 0.05, "{what}: E|x|²/R² = {mean}");
    }
    // Isotropic: each component has σ = R/√5, so the mean is within 4σ/√n of 0.
    assert!((t_mean / n as f64).amax() < 4.0 * 0.002 / 5f64.sqrt() / (n as f64).sqrt());
    // Draws differ, and a draw changes what the firmware gets.
    assert_ne!(draws[0], draws[1]);
    assert_ne!(draws[0].given_intrinsics, t);
}

#[test]
fn the_light_drifts_within_20_percent_and_smoothly() {
    let config = LightingConfig::default();
    // |ġ| ≤ 2π A f_max.
    let rate_bound = 2.0 * core::f64::consts::PI * 0.2 * 1.5;
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut swings = Vec::new();
    for _ in 0..200 {
        let drift = LightingDrift::draw(&config, &mut rng);
        assert!(drift.max_rate_per_s() <= rate_bound + 1e-12);
        let dt = 1e-3;
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        let mut previous = drift.gain(0.0);
        for i in 1..=2000 {
            let g = drift.gain(i as f64 * dt);
            assert!((g - 1.0).abs() <= 0.2 + 1e-12, "{g}");
            assert!((g - previous).abs() / dt <= rate_bound + 1e-9, "{}", (g - previous) / dt);
            previous = g;
            if i <= 1200 {
                lo = lo.min(g);
                hi = hi.max(g);
            }
        }
        swings.push(hi - lo);
    }
    // It does change along a 1.2 s flight, by a fair part of its range.
    swings.sort_by(f64::total_cmp);
    assert!(swings[20] > 0.05 && swings[100] > 0.12, "{:?}", &swings[..5]);

    // And the frames show it: a grey of 100 DN reads 100 g.
    let grey = CameraWorldConfig {
        lighting: LightingConfig { gain_amplitude: 0.2, ..quiet().lighting },
        background: BackgroundConfig::Uniform([100; 3]),
        ..quiet()
    };
    let mut cam = camera(&grey, 8);
    cam.request_roi(0, 0, 0).unwrap();
    let frames = run(&mut cam, 1_000_000_000, 1_000_000, still(Vector3::new(0.0, 0.0, 1.0)));
    let gains: Vec<f64> = frames.iter().map(|(_, f)| f.truth.lighting_gain).collect();
    for (_, f) in &frames {
        let expected = 100.0 * cam.lighting_drift().gain(f.t_mid_exposure_ns as f64 * 1e-9);
        assert_eq!(f.truth.lighting_gain * 100.0, expected);
        assert!((f.pixels[0] as f64 - expected).abs() <= 0.5, "{} {expected}", f.pixels[0]);
    }
    let spread = gains.iter().cloned().fold(0.0, f64::max) - gains.iter().cloned().fold(2.0, f64::min);
    assert!(spread > 0.02, "{spread}");
}

#[test]
fn a_full_queue_drops_its_oldest_frame_and_counts_it() {
    let config = CameraWorldConfig { queue_capacity: 2, ..quiet() };
    let mut cam = camera(&config, 9);
    cam.request_roi(0, 0, 0).unwrap();
    let world = still(Vector3::new(0.0, 0.0, 1.0));
    let now = 100_000_000;
    cam.advance_to(now, world).unwrap();
    let arrived = (0..cam.frames_captured()).filter(|&k| k * P + 2_000_000 + 7_000_000 <= now).count() as u64;
    let in_flight = cam.in_flight.len() as u64;
    let delivered = cam.frames_captured() - in_flight;
    assert!(delivered >= arrived && delivered >= 10, "{delivered} {arrived}");
    assert_eq!(cam.dropped_frames(), delivered - 2);
    assert_eq!(cam.queued(), 2);
    let a = cam.poll(now).unwrap().unwrap();
    let b = cam.poll(now).unwrap().unwrap();
    assert_eq!((a.index, b.index), (delivered - 2, delivered - 1));
    assert!(cam.poll(now).unwrap().is_none());
    // Polling keeps up: nothing more is dropped.
    let before = cam.dropped_frames();
    run(&mut cam, 300_000_000, 2_000_000, world);
    assert_eq!(cam.dropped_frames(), before);

    // Misuse is an error, not a panic or a silent answer.
    assert!(matches!(cam.poll(cam.now_ns() + 1), Err(SensorError::PollTime { .. })));
    assert!(matches!(cam.advance_to(0, world), Err(SensorError::TimeWentBackwards { .. })));
}

#[test]
fn the_blur_is_the_motion_relative_to_the_camera() {
    let config = quiet();
    let p = Vector3::new(0.05, 0.0, 0.7);
    let v = Vector3::new(5.0, -3.0, -4.0);
    let frame_of = |world: &dyn Fn(u64) -> Exposure| {
        let mut cam = camera(&config, 10);
        cam.advance_to(config.exposure_ns, world).unwrap();
        cam.in_flight.back().unwrap().pixels.clone()
    };
    let at_rest = frame_of(&still(p));
    let moving = frame_of(&|t| Exposure { ball_v: v, ..still(p)(t) });
    let riding_along = frame_of(&|t| Exposure {
        ball_v: v,
        camera_velocity: Some(CameraVelocity { linear_m_s: v, angular_rad_s: Vector3::zeros() }),
        ..still(p)(t)
    });
    let turning = frame_of(&|t| Exposure {
        camera_velocity: Some(CameraVelocity {
            linear_m_s: Vector3::zeros(),
            angular_rad_s: Vector3::new(0.0, 3.0, 0.0),
        }),
        ..still(p)(t)
    });
    assert_ne!(moving, at_rest);
    assert_eq!(riding_along, at_rest);
    assert_ne!(turning, at_rest);
}

#[test]
fn the_glove_and_distractors_are_drawn_from_the_world() {
    let config = CameraWorldConfig {
        distractors: DistractorConfig {
            count: 3,
            region_min_m: [-0.3, -0.2, 3.0],
            region_max_m: [0.3, 0.2, 3.5],
            ..Default::default()
        },
        ..quiet()
    };
    let glove = Vector3::new(-0.2, 0.05, 1.0);
    let world = move |t| Exposure { glove_p: Some(glove), ..still(Vector3::new(0.0, 0.0, 1.5))(t) };
    let mut cam = camera(&config, 11);
    cam.advance_to(config.exposure_ns, world).unwrap();
    let f = cam.in_flight.back().unwrap();
    let g = f.truth.glove_px.unwrap();
    assert!(
        (g - Vector2::new(249.5 - 80.0 * (1.0 - 0.05 * 0.04), 187.0 + 20.0 * (1.0 - 0.05 * 0.0425))).norm()
            < 0.1
    );
    let i = g.y.round() as usize * f.stride + 3 * g.x.round() as usize;
    let px = &f.pixels[i..i + 3];
    assert!(px[2] > 100 && px[0] < 60, "{px:?}");
    // Three world discs ahead: something of their colours besides the ball and glove.
    let coloured = f.pixels.chunks_exact(3).filter(|p| p[0] > 120 && p[2] < 60).count();
    assert!(coloured > 100, "{coloured}");
}

#[test]
fn a_seed_gives_the_same_frames_and_bad_worlds_are_named() {
    let config = CameraWorldConfig::default();
    let world = |t: u64| {
        let s = t as f64 * 1e-9;
        Exposure {
            nominal_camera_to_world: pose_looking_at(
                Vector3::new(0.0, 1.0, 0.8),
                Vector3::new(0.0, 1.5, 4.0),
            ),
            camera_velocity: None,
            ball_p: Vector3::new(0.0, 1.7 + s, 4.5 - 4.0 * s),
            ball_v: Vector3::new(0.0, 1.0, -4.0),
            glove_p: Some(Vector3::new(0.05, 1.65, 4.55)),
        }
    };
    let frames = |seed: u64| {
        let mut cam = camera(&config, seed);
        cam.advance_to(0, world).unwrap();
        cam.request_roi(0, 180, 40).unwrap();
        run(&mut cam, 60_000_000, 2_000_000, world)
    };
    let a = frames(12);
    assert!(a.len() >= 5);
    assert_eq!(a, frames(12));
    assert_ne!(a, frames(13));

    let mut cam = camera(&config, 12);
    let e = cam.advance_to(P, |t| Exposure { ball_p: Vector3::new(f64::NAN, 0.0, 1.0), ..world(t) });
    assert_eq!(e.unwrap_err().to_string(), "world camera exposure 0: field `ball_p` must be finite");
    // The ball touching the lens is drawn as no ball, not refused.
    let mut cam = camera(&quiet(), 12);
    cam.advance_to(P, still(Vector3::new(0.0, 0.0, 0.03))).unwrap();
    assert!(cam.in_flight.back().unwrap().truth.ball.is_none());
}

#[test]
fn the_config_round_trips_and_bad_fields_are_named() {
    let config = CameraWorldConfig::default();
    assert_eq!(config.validate(), Ok(()));
    assert_eq!(config.frame_period_ns, 7_692_308);
    let text = toml::to_string(&config).unwrap();
    assert_eq!(toml::from_str::<CameraWorldConfig>(&text).unwrap(), config);
    let parsed: CameraWorldConfig = toml::from_str(
        "exposure_ns = 1000000\npixel_format = { bayer8 = \"rggb\" }\n[noise]\nenabled = false",
    )
    .unwrap();
    assert_eq!(parsed.pixel_format, PixelFormat::Bayer8(BayerPattern::Rggb));
    assert!(!parsed.noise.enabled && parsed.exposure_ns == 1_000_000 && parsed.roi_width_px == 150);
    assert!(toml::from_str::<CameraWorldConfig>("exposure = 1").is_err());
    assert!(toml::from_str::<CameraWorldConfig>("[lighting]\ngain = 1").is_err());

    let field = |c: CameraWorldConfig| match c.validate() {
        Err(SensorError::Config(e)) => e.field,
        other => panic!("{other:?}"),
    };
    let d = CameraWorldConfig::default;
    assert_eq!(field(CameraWorldConfig { exposure_ns: 8_000_000, ..d() }), "world.camera.exposure_ns");
    assert_eq!(field(CameraWorldConfig { frame_period_ns: 0, ..d() }), "world.camera.frame_period_ns");
    assert_eq!(
        field(CameraWorldConfig { delay_jitter_ns: 7_000_000, ..d() }),
        "world.camera.delay_jitter_ns"
    );
    assert_eq!(field(CameraWorldConfig { roi_width_px: 501, ..d() }), "world.camera.roi_width_px");
    // The image's size is bounded before anything is allocated for it.
    // A lens of the same field of view on each sensor size.
    let sized = |width_px: u32, height_px: u32| {
        let (w, h) = (f64::from(width_px), f64::from(height_px));
        let lens =
            Intrinsics { fx_px: 0.8 * w, fy_px: 0.8 * w, cx_px: w / 2.0, cy_px: h / 2.0, ..d().intrinsics };
        CameraWorldConfig { intrinsics: Intrinsics { width_px, height_px, ..lens }, ..d() }
    };
    assert_eq!(field(sized(8192, 8192)), "world.camera.intrinsics.width_px");
    assert_eq!(field(sized(1000, 4097)), "world.camera.intrinsics.height_px");
    assert_eq!(field(sized(4096, 4096)), "world.camera.intrinsics");
    assert_eq!(sized(2592, 1944).validate(), Ok(()));
    assert_eq!(field(CameraWorldConfig { queue_capacity: 0, ..d() }), "world.camera.queue_capacity");
    let nan_light = LightingConfig { gain_amplitude: f64::NAN, ..Default::default() };
    assert_eq!(
        field(CameraWorldConfig { lighting: nan_light, ..d() }),
        "world.camera.lighting.gain_amplitude"
    );
    let yuyv_odd = CameraWorldConfig { pixel_format: PixelFormat::Yuyv, roi_width_px: 151, ..d() };
    assert_eq!(field(yuyv_odd), "world.camera.roi_width_px");
    let bad_lens = CameraWorldConfig { intrinsics: Intrinsics { fx_px: -1.0, ..Default::default() }, ..d() };
    assert_eq!(
        bad_lens.validate().unwrap_err().to_string(),
        "world camera true intrinsics: config field `camera.fx_px`: must be in [0.04, 100] × width_px (a 170° to 0.6° field of view)"
    );
    assert!(SimCamera::new(&bad_lens, GivenCalibration::none(&d()), ChaCha8Rng::seed_from_u64(0)).is_err());
    assert!(GivenCalibration::draw(&bad_lens, &mut ChaCha8Rng::seed_from_u64(0)).is_err());
}

/// The renderer's window path against its full path: the same pixels.
#[test]
fn a_rendered_window_is_the_crop_of_the_full_render() {
    let scene = Scene {
        intrinsics: Intrinsics { k1: -0.05, ..Default::default() },
        ball: Some(BallLook {
            centre_m: Vector3::new(0.1, -0.05, 0.6),
            velocity_m_s: Vector3::new(3.0, 1.0, -5.0),
            ..Default::default()
        }),
        glove: Some(GloveLook {
            centre_px: Vector2::new(300.0, 170.0),
            semi_axes_px: Vector2::new(30.0, 20.0),
            angle_rad: 0.2,
            colour: GLOVE_BLUE,
            in_front_of_ball: true,
        }),
        distractors: vec![
            Distractor {
                shape: Shape::Disc { centre_px: Vector2::new(250.0, 150.0), radius_px: 12.0 },
                colour: DISTRACTOR_PRESETS[1],
            },
            Distractor {
                shape: Shape::Rect { min_px: Vector2::new(230.5, 120.0), max_px: Vector2::new(260.0, 131.5) },
                colour: DISTRACTOR_PRESETS[0],
            },
        ],
        background: Background::Indoor { seed: 7 },
        noise: SensorNoise::NONE,
        ..Default::default()
    };
    let backdrop = Backdrop::for_scene(&scene);
    let full = render(&scene, &mut ChaCha8Rng::seed_from_u64(0)).unwrap();
    let noisy = Scene { noise: SensorNoise::default(), ..scene.clone() };
    let key = NoiseKey { seed: 4, frame: 9 };
    let full_roi = Window { x: 0, y: 0, width: 500, height: 375 };
    let noisy_full = render_window(&noisy, &backdrop, full_roi, key).unwrap();
    for roi in [
        full_roi,
        Window { x: 213, y: 101, width: 150, height: 150 },
        Window { x: 350, y: 225, width: 150, height: 150 },
        Window { x: 1, y: 2, width: 3, height: 4 },
    ] {
        let window = render_window(&scene, &backdrop, roi, key).unwrap();
        let crop = encode(&full, PixelFormat::Rgb8, roi).unwrap();
        assert_eq!(window.data(), &crop.data[..], "{roi:?}");
        // With noise too: a pixel's noise is the frame's at that sensor pixel.
        let window = render_window(&noisy, &backdrop, roi, key).unwrap();
        let crop = encode(&noisy_full, PixelFormat::Rgb8, roi).unwrap();
        assert_eq!(window.data(), &crop.data[..], "{roi:?}");
    }
    // Noise is drawn: the same frame with another index differs, and render() is frame 0
    // of a camera whose seed it draws.
    let other = render_window(&noisy, &backdrop, full_roi, NoiseKey { frame: 10, ..key }).unwrap();
    assert_ne!(other, noisy_full);
    let seed = ChaCha8Rng::seed_from_u64(4).random();
    assert_eq!(
        render_window(&noisy, &backdrop, full_roi, NoiseKey { seed, frame: 0 }).unwrap(),
        render(&noisy, &mut ChaCha8Rng::seed_from_u64(4)).unwrap()
    );
    let outside = Window { x: 400, y: 0, width: 150, height: 150 };
    assert!(matches!(render_window(&scene, &backdrop, outside, key), Err(RenderError::Roi { .. })));
    let small = Backdrop::new(
        scene.background,
        Intrinsics { width_px: 100, height_px: 75, ..scene.intrinsics },
        scene.lighting.gradient,
    );
    assert!(render_window(&scene, &small, full_roi, key).is_err());
}

/// An RoI readout renders and transfers only its window: counted in pixels (the time
/// per frame is in `cargo bench -p host-sim --bench throw`).
#[test]
fn an_roi_frame_holds_only_its_window() {
    let config = CameraWorldConfig::default();
    let c = Vector3::new(0.0, 1.0, 0.8);
    let ball = Vector3::new(0.05, 1.3, 1.8);
    let pose = pose_looking_at(c, ball);
    let world = move |_| Exposure {
        nominal_camera_to_world: pose,
        camera_velocity: None,
        ball_p: ball,
        ball_v: Vector3::new(0.0, 2.0, -8.0),
        glove_p: None,
    };
    let mut cam = camera(&config, 14);
    let frames = |cam: &mut SimCamera, n: u64| {
        let start = cam.now_ns();
        cam.advance_to(start + n * P, world).unwrap();
        let mut got = Vec::new();
        while let Some(f) = cam.poll(cam.now_ns()).unwrap() {
            got.push(f);
        }
        got
    };
    let full = frames(&mut cam, 3);
    assert!(!full.is_empty());
    for f in &full {
        assert_eq!((f.width, f.height), (config.intrinsics.width_px, config.intrinsics.height_px));
    }
    let now = cam.now_ns();
    cam.request_roi(now, 175, 100).unwrap();
    // The frames already exposed or in transfer come out full.
    let _in_flight = frames(&mut cam, 3);
    let roi = frames(&mut cam, 3);
    assert!(!roi.is_empty());
    for f in &roi {
        assert_eq!((f.width, f.height, f.offset_x), (config.roi_width_px, config.roi_height_px, 175));
        assert_eq!(f.pixels.len(), f.stride * f.height as usize, "no more bytes than its rows");
    }
    let bytes = |fs: &[SimFrame]| fs[0].pixels.len();
    assert!(bytes(&roi) * 8 < bytes(&full), "{} vs {}", bytes(&roi), bytes(&full));
}

/// A config's own `[camera]` is what the firmware is given, in place of the drawn
/// intrinsics (issue 16, defect 4); the mount error is the same draw either way, and a
/// calibration of another sensor size is refused by name.
#[test]
fn a_calibration_the_config_gives_replaces_the_drawn_intrinsics_only() {
    let drawn_config = CameraWorldConfig::default();
    let mut told = drawn_config.intrinsics;
    told.fx_px += 7.0;
    told.cx_px -= 3.0;
    let config = CameraWorldConfig { firmware_camera: Some(told), ..drawn_config.clone() };
    let drawn = GivenCalibration::draw(&drawn_config, &mut ChaCha8Rng::seed_from_u64(4)).unwrap();
    let given = GivenCalibration::draw(&config, &mut ChaCha8Rng::seed_from_u64(4)).unwrap();
    assert_ne!(drawn.given_intrinsics, drawn_config.intrinsics);
    assert_eq!(given.given_intrinsics, told);
    assert_eq!(given.hand_camera_error, drawn.hand_camera_error);
    told.width_px = 640;
    told.cx_px = 320.0;
    let other_sensor = CameraWorldConfig { firmware_camera: Some(told), ..drawn_config };
    let e = GivenCalibration::draw(&other_sensor, &mut ChaCha8Rng::seed_from_u64(4)).unwrap_err().to_string();
    assert!(e.contains("camera.width_px, camera.height_px of --config"), "{e}");
}
