use super::*;
use std::sync::Arc;

use firmware::vision::frame::{BayerPattern, PixelFormat};
use rand::{RngExt, SeedableRng};

use super::ball::Footprint;
use super::exposure::quantize;
use super::lens::{LensMap, lens_corner, lens_field};
use crate::world::noise::PixelNoise;

const GREY: Rgb = [40, 40, 40];

/// A ball on a uniform grey, unshaded, noise-free and still: what centroid tests need.
fn flat_scene(intrinsics: Intrinsics, centre_m: Vector3<f64>) -> Scene {
    Scene {
        intrinsics,
        ball: Some(BallLook { centre_m, specular: 0.0, ..Default::default() }),
        lighting: Lighting::flat(),
        background: Background::Uniform(GREY),
        noise: SensorNoise::NONE,
        blur_subframes: 1,
        ..Default::default()
    }
}

fn render_quiet(scene: &Scene) -> RgbImage {
    render(scene, &mut ChaCha8Rng::seed_from_u64(0)).unwrap()
}

/// Coverage α of every pixel, by least squares over the channels of
/// pixel = grey + α (ball − grey); and its total and weighted centroid, px.
fn coverage_moments(image: &RgbImage, ball: Rgb) -> (f64, Vector2<f64>, Vector2<f64>) {
    let contrast: [f64; 3] = core::array::from_fn(|c| ball[c] as f64 - GREY[c] as f64);
    let norm2: f64 = contrast.iter().map(|c| c * c).sum();
    let (mut total, mut first, mut second) = (0.0, Vector2::zeros(), Vector2::zeros());
    for y in 0..image.height() {
        for x in 0..image.width() {
            let p = image.pixel(x, y).unwrap();
            let alpha: f64 =
                (0..3).map(|c| (p[c] as f64 - GREY[c] as f64) * contrast[c]).sum::<f64>() / norm2;
            let xy = Vector2::new(x as f64, y as f64);
            total += alpha;
            first += xy * alpha;
            second += xy.component_mul(&xy) * alpha;
        }
    }
    let mean = first / total;
    (total, mean, second / total - mean.component_mul(&mean))
}

/// The silhouette of a sphere of radius r at p, in normalized coordinates: its centre
/// ρ(1 + B²) along p's direction and its semi-axes (A radial, B across), from
/// tan θ = ρ, sin α = r/|p|: A = sin α cos α / (cos²θ − sin²α), B² = sin²α / (cos²θ − sin²α).
fn silhouette(p: &Vector3<f64>, r: f64) -> (Vector2<f64>, f64, f64) {
    let s = Vector2::new(p.x / p.z, p.y / p.z);
    let rho2 = s.norm_squared();
    let cos2_theta = 1.0 / (1.0 + rho2);
    let sin2_alpha = r * r / p.norm_squared();
    let denominator = cos2_theta - sin2_alpha;
    let b2 = sin2_alpha / denominator;
    let a = (sin2_alpha * (1.0 - sin2_alpha)).sqrt() / denominator;
    (s * (1.0 + b2), a, b2.sqrt())
}

#[test]
fn an_on_axis_ball_is_centred_on_its_truth_to_a_fiftieth_of_a_pixel() {
    for (cx, cy, fy) in [(249.5, 187.0, 400.0), (250.13, 186.71, 400.0), (249.77, 187.38, 402.0)] {
        for z in [0.5, 1.0, 3.0] {
            let intrinsics = Intrinsics { cx_px: cx, cy_px: cy, fy_px: fy, ..Default::default() };
            let scene = flat_scene(intrinsics, Vector3::new(0.0, 0.0, z));
            let truth = truth(&scene).unwrap();
            assert_eq!(truth.pixel, Vector2::new(cx, cy));
            let (area, centroid, _) = coverage_moments(&render_quiet(&scene), BALL_ORANGE);
            let error = (centroid - truth.pixel).norm();
            assert!(error < 0.02, "principal point ({cx}, {cy}), z {z}: {error} px");
            let (_, a, b) = silhouette(&Vector3::new(0.0, 0.0, z), 0.035);
            let analytic = core::f64::consts::PI * a * b * 400.0 * fy;
            // The 8 × 8 ray lattice miscounts a few rays along the edge (Gauss's circle
            // problem): 0.2 % of the area of a 5 px ball, no bias in its centroid.
            assert!((area / analytic - 1.0).abs() < 5e-3, "z {z}: area {area} against {analytic}");
        }
    }
}

#[test]
fn an_off_axis_ball_is_the_ellipse_of_true_perspective() {
    let p = Vector3::new(0.09, 0.06, 0.3);
    let intrinsics = Intrinsics::default();
    let scene = flat_scene(intrinsics, p);
    let (area, centroid, _) = coverage_moments(&render_quiet(&scene), BALL_ORANGE);
    let (centre, a, b) = silhouette(&p, 0.035);
    let f = intrinsics.fx_px;
    let expected = intrinsics.distort(&centre);
    let truth = truth(&scene).unwrap().pixel;
    // The ellipse's centre is well outward of the projected centre ...
    let offset = (expected - truth).norm();
    assert!(offset > 1.5, "{offset}");
    // ... and the render puts it there.
    let error = (centroid - expected).norm();
    assert!(error < 0.02, "{error} px (ellipse centre {offset} px from the projection)");
    let analytic = core::f64::consts::PI * a * b * f * f;
    assert!((area / analytic - 1.0).abs() < 1e-3, "area {area} against {analytic}");
}

#[test]
fn through_a_distorting_lens_the_ball_sits_where_the_lens_puts_it() {
    let lens = Intrinsics { k1: -0.28, k2: 0.09, p1: 1e-3, p2: -5e-4, k3: -0.01, ..Default::default() };
    // Far, toward the distorted corner; and near, off-axis, where perspective moves the
    // image outward and barrel distortion's shrinking area scale pulls it back in.
    for (p, min_shift_px) in [(Vector3::new(0.7, 0.5, 2.0), 0.0), (Vector3::new(-0.12, 0.1, 0.4), 0.05)] {
        let scene = flat_scene(lens, p);
        let (area, centroid, _) = coverage_moments(&render_quiet(&scene), BALL_ORANGE);
        // The expected image, integrated in normalized coordinates instead of pixels:
        // the analytic silhouette s = c + A u ê_r + B v ê_t (u² + v² ≤ 1) mapped
        // through the lens, each point weighted by the lens's area scale det ∂(u,v)/∂s.
        let (c, a, b) = silhouette(&p, 0.035);
        let (e_r, e_t) = (c.normalize(), Vector2::new(-c.y, c.x).normalize());
        let h = 1e-6;
        let (mut weight, mut sum) = (0.0, Vector2::zeros());
        let n = 300;
        for i in 0..n {
            for j in 0..n {
                let (u, v) =
                    ((i as f64 + 0.5) / n as f64 * 2.0 - 1.0, (j as f64 + 0.5) / n as f64 * 2.0 - 1.0);
                if u * u + v * v > 1.0 {
                    continue;
                }
                let s = c + e_r * (a * u) + e_t * (b * v);
                let du = (lens.distort(&(s + Vector2::x() * h)) - lens.distort(&(s - Vector2::x() * h)))
                    / (2.0 * h);
                let dv = (lens.distort(&(s + Vector2::y() * h)) - lens.distort(&(s - Vector2::y() * h)))
                    / (2.0 * h);
                let det = du.x * dv.y - du.y * dv.x;
                weight += det;
                sum += lens.distort(&s) * det;
            }
        }
        let expected = sum / weight;
        // ds = A B du dv, and each grid cell is (2/n)².
        let expected_area = weight * a * b * 4.0 / (n * n) as f64;
        let error = (centroid - expected).norm();
        assert!(error < 0.02, "{p}: {error} px");
        assert!((area / expected_area - 1.0).abs() < 5e-3, "{p}: area {area} against {expected_area}");
        // Perspective and the lens's area scale move the image off the projected centre.
        let shift = (expected - truth(&scene).unwrap().pixel).norm();
        assert!(shift >= min_shift_px, "{shift} px");
    }
}

#[test]
fn bilinear_corners_match_the_exact_inverse_lens_to_a_thousandth_of_a_pixel() {
    let lens = Intrinsics { k1: -0.28, k2: 0.09, p1: 1e-3, p2: -5e-4, k3: -0.01, ..Default::default() };
    let mut worst: f64 = 0.0;
    for (x, y) in [(0.0, 0.0), (499.0, 374.0), (499.0, 0.0), (250.0, 187.0), (120.0, 300.0)] {
        let corner = |dx: f64, dy: f64| lens.undistort(&Vector2::new(x - 0.5 + dx, y - 0.5 + dy)).unwrap();
        let f = Footprint([corner(0.0, 0.0), corner(1.0, 0.0), corner(0.0, 1.0), corner(1.0, 1.0)]);
        for (a, b) in [(0.5, 0.5), (0.25, 0.75), (0.1, 0.3), (0.9, 0.9)] {
            let exact = corner(a, b);
            let pixels = (f.ray(a, b).xy() - exact).norm() * lens.fx_px;
            worst = worst.max(pixels);
        }
    }
    assert!(worst < 1e-3, "{worst} px");
}

#[test]
fn the_shortcuts_change_nothing_against_supersampling_every_pixel() {
    // A small sensor so that the brute-force reference stays cheap in debug builds.
    let intrinsics = Intrinsics {
        width_px: 100,
        height_px: 75,
        fx_px: 80.0,
        fy_px: 81.0,
        cx_px: 50.3,
        cy_px: 37.1,
        k1: -0.3,
        k2: 0.1,
        p1: 1e-3,
        p2: -1e-3,
        k3: -0.01,
    };
    let (w, h) = (intrinsics.width_px, intrinsics.height_px);
    let corner =
        |x: u32, y: u32| intrinsics.undistort(&Vector2::new(x as f64 - 0.5, y as f64 - 0.5)).unwrap();
    let corners: Vec<Vec<Vector2<f64>>> = (0..=h).map(|y| (0..=w).map(|x| corner(x, y)).collect()).collect();
    for (centre, velocity) in [
        (Vector3::new(0.12, -0.05, 0.35), Vector3::new(-6.0, 4.0, -3.0)),
        (Vector3::new(0.0, 0.0, 2.0), Vector3::zeros()),
        (Vector3::new(0.6, 0.4, 0.8), Vector3::new(0.0, 0.0, 10.0)),
    ] {
        let ball = BallLook {
            centre_m: centre,
            velocity_m_s: velocity,
            albedo: [255; 3],
            specular: 0.0,
            ..Default::default()
        };
        let painter = BallPainter::new(&ball, &Lighting::flat(), 0.002, 8);
        let mut canvas = Canvas::new(w, h);
        painter.paint(&mut canvas, &intrinsics, None);
        // The lens map's corners are the same numbers: the same picture, bit for bit.
        let mut mapped = Canvas::new(w, h);
        painter.paint(&mut mapped, &intrinsics, Some(&LensMap::new(intrinsics)));
        assert_eq!(mapped.rgb, canvas.rgb);
        let mut covered = 0.0;
        for y in 0..h as usize {
            for x in 0..w as usize {
                let f =
                    Footprint([corners[y][x], corners[y][x + 1], corners[y + 1][x], corners[y + 1][x + 1]]);
                let reference: f64 =
                    painter.spheres.iter().map(|s| painter.supersampled(s, &f).1).sum::<f64>() / 8.0;
                let rendered = canvas.at(x as u32, y as u32)[0] / 255.0;
                assert!((rendered - reference).abs() < 1e-12, "({x}, {y}): {rendered} against {reference}");
                covered += reference;
            }
        }
        assert!(covered > 3.0, "the ball must be in view: {covered} px");
    }
}

#[test]
fn the_row_painter_paints_what_the_pixel_painter_paints() {
    let strong = Intrinsics { k1: -0.28, k2: 0.09, p1: 1e-3, p2: -5e-4, k3: -0.01, ..Default::default() };
    // No inverse near the corners: rows with pixels that see no ball.
    let broken = Intrinsics { width_px: 100, height_px: 75, fx_px: 60.0, fy_px: 60.0, k1: 0.9, ..strong };
    let shaded = Lighting { gain: 1.1, ..Default::default() };
    let cases = [
        (strong, Vector3::new(0.1, -0.05, 0.6), Vector3::new(3.0, 1.0, -5.0), 6, shaded),
        (Intrinsics::default(), Vector3::new(-0.02, 0.03, 0.12), Vector3::new(0.0, -2.0, -6.0), 16, shaded),
        (Intrinsics::default(), Vector3::new(0.0, 0.01, 0.045), Vector3::new(0.3, 1.0, -7.0), 16, shaded),
        (Intrinsics::default(), Vector3::new(0.3, 0.2, 3.0), Vector3::new(1.0, 2.0, -8.0), 3, shaded),
        (strong, Vector3::new(0.5, 0.35, 0.7), Vector3::new(-4.0, 0.0, 0.0), 8, Lighting::flat()),
        (broken, Vector3::new(-0.3, -0.22, 0.3), Vector3::new(1.0, 0.0, 0.0), 4, shaded),
        (broken, Vector3::new(-0.05, -0.04, 0.05), Vector3::zeros(), 1, shaded),
    ];
    for (i, (intrinsics, centre, velocity, subframes, lighting)) in cases.into_iter().enumerate() {
        for (specular, shininess) in [(0.15, 40), (0.0, 1), (0.4, 7)] {
            let ball = BallLook {
                centre_m: centre,
                velocity_m_s: velocity,
                specular,
                shininess,
                ..Default::default()
            };
            let painter = BallPainter::new(&ball, &lighting, 0.002, subframes);
            let (w, h) = (intrinsics.width_px, intrinsics.height_px);
            let mut background = Canvas::new(w, h);
            background.paint_indoor(9);
            let (mut rows, mut pixels) = (background.clone(), background.clone());
            let map = LensMap::new(intrinsics);
            if i >= 5 {
                let area = painter.area(&background, &intrinsics, Some(&map)).unwrap();
                assert!(area.corners.iter().any(Option::is_none), "case {i}: corners without inverse");
            }
            rows_and_pixels(&painter, &mut rows, &mut pixels, &intrinsics, Some(&map));
            assert_close(&rows.rgb, &pixels.rgb, &format!("case {i}, specular {specular}"));
            assert!(rows.rgb != background.rgb, "case {i}: the ball must be in view");
            let window = PixelBox { x0: w / 3, y0: h / 4, x1: w / 2, y1: h / 2 };
            let (mut rows, mut pixels) = (background.crop(window), background.crop(window));
            rows_and_pixels(&painter, &mut rows, &mut pixels, &intrinsics, None);
            assert_close(&rows.rgb, &pixels.rgb, &format!("case {i}, specular {specular}, in a patch"));
        }
    }
}

/// Equal to 1e-9 DN, sample by sample.
fn assert_close(a: &[f64], b: &[f64], what: &str) {
    assert_eq!(a.len(), b.len());
    let worst = a.iter().zip(b).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
    assert!(worst <= 1e-9, "{what}: differs by {worst} DN");
}

fn rows_and_pixels(
    painter: &BallPainter,
    rows: &mut Canvas,
    pixels: &mut Canvas,
    intrinsics: &Intrinsics,
    lens: Option<&LensMap>,
) {
    painter.paint(rows, intrinsics, lens);
    painter.paint_per_pixel(pixels, intrinsics, lens);
}

#[test]
fn motion_blur_smears_the_ball_around_its_mid_exposure_position() {
    let still = flat_scene(Intrinsics::default(), Vector3::new(0.0, 0.0, 1.0));
    let mut moving = still.clone();
    moving.blur_subframes = 8;
    if let Some(b) = &mut moving.ball {
        // 1 cm during the 2 ms exposure: 4 px at 1 m.
        b.velocity_m_s = Vector3::new(5.0, 0.0, 0.0);
    }
    let (area0, c0, var0) = coverage_moments(&render_quiet(&still), BALL_ORANGE);
    let (area1, c1, var1) = coverage_moments(&render_quiet(&moving), BALL_ORANGE);
    let truth = truth(&moving).unwrap().pixel;
    assert!((c1 - truth).norm() < 0.02, "{}", (c1 - truth).norm());
    assert!((c0 - truth).norm() < 0.02);
    assert!((area1 / area0 - 1.0).abs() < 2e-3, "{area0} {area1}");
    // Eight positions 0.5 px apart add (L/N)² (N² − 1)/12 to the variance along x.
    let added = 0.5 * 0.5 * 63.0 / 12.0;
    // (The ray lattice's miscount along the edge moves second moments by ~0.1 px².)
    assert!(((var1.x - var0.x) / added - 1.0).abs() < 0.05, "{} against {added}", var1.x - var0.x);
    assert!((var1.y - var0.y).abs() < 0.02, "{}", var1.y - var0.y);
}

#[test]
fn a_shaded_ball_is_orange_and_brightest_toward_the_light() {
    let mut scene = Scene { noise: SensorNoise::NONE, ..Default::default() };
    scene.lighting.gradient = Vector2::zeros();
    let image = render_quiet(&scene);
    let t = truth(&scene).unwrap().pixel;
    let (x, y) = (t.x.round() as u32, t.y.round() as u32);
    // The light is above: the top of the ball is brighter than its bottom.
    let top = image.pixel(x, y - 10).unwrap();
    let bottom = image.pixel(x, y + 10).unwrap();
    assert!(top[0] > bottom[0] + 40, "{top:?} {bottom:?}");
    for p in [top, bottom, image.pixel(x, y).unwrap()] {
        assert!(p[0] > p[1] && p[1] > p[2], "{p:?} is not orange");
    }
}

/// HLS saturation of a colour.
fn saturation(p: Rgb) -> f64 {
    let max = *p.iter().max().unwrap() as f64 / 255.0;
    let min = *p.iter().min().unwrap() as f64 / 255.0;
    let denominator = 1.0 - (max + min - 1.0).abs();
    if denominator <= 0.0 { 0.0 } else { (max - min) / denominator }
}

#[test]
fn the_indoor_background_is_unsaturated_and_depends_only_on_its_seed() {
    let scene = |seed| Scene {
        ball: None,
        background: Background::Indoor { seed },
        noise: SensorNoise::NONE,
        ..Default::default()
    };
    for seed in 0..4 {
        let image = render_quiet(&scene(seed));
        let worst = image.data().chunks_exact(3).map(|p| saturation([p[0], p[1], p[2]])).fold(0.0, f64::max);
        assert!(worst < 0.3, "seed {seed}: saturation {worst}");
        // Walls, floor and edges: not a flat image.
        let levels: std::collections::BTreeSet<u8> = image.data().iter().copied().collect();
        assert!(levels.len() > 60, "seed {seed}: {} levels", levels.len());
    }
    assert_eq!(render_quiet(&scene(3)), render_quiet(&scene(3)));
    assert_ne!(render_quiet(&scene(3)), render_quiet(&scene(4)));
}

#[test]
fn sensor_noise_has_the_requested_statistics() {
    let base = Scene {
        ball: None,
        lighting: Lighting::flat(),
        background: Background::Uniform([100, 100, 100]),
        ..Default::default()
    };
    for (noise, variance) in [
        (SensorNoise { read_sigma_dn: 3.0, electrons_per_dn: f64::INFINITY }, 9.0),
        (SensorNoise { read_sigma_dn: 3.0, electrons_per_dn: 10.0 }, 9.0 + 100.0 / 10.0),
    ] {
        let image = render(&Scene { noise, ..base.clone() }, &mut ChaCha8Rng::seed_from_u64(5)).unwrap();
        let values: Vec<f64> = image.data().iter().map(|&v| v as f64).collect();
        let n = values.len() as f64;
        let mean = values.iter().sum::<f64>() / n;
        let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0);
        // Rounding to integers adds 1/12 DN².
        let expected = (variance + 1.0 / 12.0_f64).sqrt();
        assert!((mean - 100.0).abs() < 0.05, "{mean}");
        assert!((var.sqrt() / expected - 1.0).abs() < 0.01, "σ {} against {expected}", var.sqrt());
    }
}

#[test]
fn a_seed_gives_the_same_frame_and_a_noiseless_render_draws_nothing() {
    let scene = Scene::default();
    let a = render(&scene, &mut ChaCha8Rng::seed_from_u64(9)).unwrap();
    let b = render(&scene, &mut ChaCha8Rng::seed_from_u64(9)).unwrap();
    let c = render(&scene, &mut ChaCha8Rng::seed_from_u64(10)).unwrap();
    assert_eq!(a, b);
    assert_ne!(a, c);
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    render(&Scene { noise: SensorNoise::NONE, ..scene }, &mut rng).unwrap();
    assert_eq!(rng.random::<u64>(), ChaCha8Rng::seed_from_u64(9).random::<u64>());
}

#[test]
fn lighting_scales_everything_and_varies_across_the_image() {
    let scene = |gain: f64, gradient: Vector2<f64>| Scene {
        ball: None,
        lighting: Lighting { gain, gradient, ..Lighting::flat() },
        background: Background::Uniform([100, 150, 200]),
        noise: SensorNoise::NONE,
        ..Default::default()
    };
    assert_eq!(render_quiet(&scene(1.2, Vector2::zeros())).pixel(7, 9), Some([120, 180, 240]));
    assert_eq!(render_quiet(&scene(0.8, Vector2::zeros())).pixel(7, 9), Some([80, 120, 160]));
    // 20 % across the width: the left edge at 0.9, the right edge at 1.1 − 0.2/500.
    let image = render_quiet(&scene(1.0, Vector2::new(0.2, 0.0)));
    assert_eq!(image.pixel(0, 100), Some([90, 135, 180]));
    assert_eq!(image.pixel(499, 100), Some([110, 165, 220]));
}

#[test]
fn the_glove_hides_the_ball_only_when_it_is_in_front() {
    let mut scene = flat_scene(Intrinsics::default(), Vector3::new(0.0, 0.0, 1.0));
    let centre = truth(&scene).unwrap().pixel;
    let glove = GloveLook {
        centre_px: centre + Vector2::new(0.0, 12.0),
        semi_axes_px: Vector2::new(30.0, 18.0),
        angle_rad: 0.3,
        colour: GLOVE_BLUE,
        in_front_of_ball: false,
    };
    scene.glove = Some(glove);
    let (x, y) = (centre.x as u32, centre.y as u32 + 6);
    assert_eq!(render_quiet(&scene).pixel(x, y), Some(BALL_ORANGE));
    // The glove's rim, outside the ball, is blue and darker than its middle.
    let behind = render_quiet(&scene);
    let rim = behind.pixel(x, y + 23).unwrap();
    assert!(rim[2] > rim[0] && rim[2] < GLOVE_BLUE[2], "{rim:?}");
    scene.glove = Some(GloveLook { in_front_of_ball: true, ..glove });
    let front = render_quiet(&scene).pixel(x, y).unwrap();
    assert!(front[2] > 150 && front[0] < 60, "{front:?}");
}

#[test]
fn distractors_are_drawn_with_their_coverage() {
    let scene = Scene {
        ball: None,
        distractors: vec![
            Distractor {
                shape: Shape::Rect { min_px: Vector2::new(9.5, 9.5), max_px: Vector2::new(20.0, 20.5) },
                colour: DISTRACTOR_RED,
            },
            Distractor {
                shape: Shape::Disc { centre_px: Vector2::new(100.0, 50.0), radius_px: 8.0 },
                colour: DISTRACTOR_YELLOW,
            },
        ],
        lighting: Lighting::flat(),
        background: Background::Uniform(GREY),
        noise: SensorNoise::NONE,
        ..Default::default()
    };
    let image = render_quiet(&scene);
    assert_eq!(image.pixel(15, 15), Some(DISTRACTOR_RED));
    // Column 20 is half covered: (200 + 40)/2, (30 + 40)/2.
    assert_eq!(image.pixel(20, 15), Some([120, 35, 35]));
    assert_eq!(image.pixel(21, 15), Some(GREY));
    assert_eq!(image.pixel(100, 50), Some(DISTRACTOR_YELLOW));
    assert_eq!(image.pixel(108, 50), Some([135, 120, 40]));
    assert_eq!(image.pixel(110, 50), Some(GREY));
}

#[test]
fn bayer_crops_at_odd_offsets_keep_the_sensor_phase() {
    let image = render(&Scene::default(), &mut ChaCha8Rng::seed_from_u64(1)).unwrap();
    // Where red sits in the 2 × 2 cell each pattern is named by.
    let red_at = |p: BayerPattern| match p {
        BayerPattern::Rggb => (0, 0),
        BayerPattern::Grbg => (1, 0),
        BayerPattern::Gbrg => (0, 1),
        BayerPattern::Bggr => (1, 1),
    };
    for pattern in [BayerPattern::Rggb, BayerPattern::Bggr, BayerPattern::Grbg, BayerPattern::Gbrg] {
        for (ox, oy) in [(0, 0), (1, 0), (0, 1), (1, 1), (241, 170)] {
            let roi = Window { x: ox, y: oy, width: 9, height: 7 };
            let encoded = encode(&image, PixelFormat::Bayer8(pattern), roi).unwrap();
            let frame = encoded.frame(123).unwrap();
            assert_eq!((frame.width(), frame.height(), frame.offset()), (9, 7, (ox, oy)));
            // The frame's own phase, by the firmware's convention.
            let (rx, ry) = red_at(pattern.shifted(ox, oy));
            for y in 0..roi.height {
                for x in 0..roi.width {
                    let rgb = image.pixel(ox + x, oy + y).unwrap();
                    let channel = match (x % 2 == rx, y % 2 == ry) {
                        (true, true) => 0,
                        (false, false) => 2,
                        _ => 1,
                    };
                    let byte = encoded.data[(y * encoded.stride as u32 + x) as usize];
                    assert_eq!(byte, rgb[channel], "{pattern:?} at offset ({ox}, {oy}), ({x}, {y})");
                }
            }
        }
    }
}

#[test]
fn rgb_and_bgr_crops_copy_the_pixels() {
    let image = render(&Scene::default(), &mut ChaCha8Rng::seed_from_u64(2)).unwrap();
    let roi = Window { x: 201, y: 133, width: 150, height: 150 };
    let rgb = encode(&image, PixelFormat::Rgb8, roi).unwrap();
    let bgr = encode(&image, PixelFormat::Bgr8, roi).unwrap();
    assert_eq!((rgb.stride, rgb.data.len(), rgb.sensor), (450, 450 * 150, (500, 375)));
    for (x, y) in [(0, 0), (149, 0), (77, 149)] {
        let p = image.pixel(roi.x + x, roi.y + y).unwrap();
        let i = (y * 450 + 3 * x) as usize;
        assert_eq!(rgb.data[i..i + 3], p);
        assert_eq!(bgr.data[i..i + 3], [p[2], p[1], p[0]]);
    }
    assert!(rgb.frame(0).is_ok() && bgr.frame(0).is_ok());
    let full = encode(&image, PixelFormat::Rgb8, image.window()).unwrap();
    assert_eq!(full.data, image.data());
}

/// BT.601 limited range back to RGB, by inverting the forward matrix.
fn rgb_of(y: u8, cb: u8, cr: u8) -> [f64; 3] {
    let m = nalgebra::Matrix3::new(
        65.481, 128.553, 24.966, //
        -37.797, -74.203, 112.0, //
        112.0, -93.786, -18.214,
    ) / 255.0;
    let rgb = m.try_inverse().unwrap() * Vector3::new(y as f64 - 16.0, cb as f64 - 128.0, cr as f64 - 128.0);
    [rgb.x, rgb.y, rgb.z]
}

#[test]
fn yuyv_is_bt601_limited_range_with_shared_chroma() {
    let pair = |a: Rgb, b: Rgb| {
        let image = RgbImage::from_raw(2, 1, [a, b].concat()).unwrap();
        encode(&image, PixelFormat::Yuyv, image.window()).unwrap().data
    };
    assert_eq!(pair([255; 3], [0; 3]), [235, 128, 16, 128]);
    assert_eq!(pair([255, 0, 0], [255, 0, 0]), [81, 90, 81, 240]);
    // Chroma is the pair's average: red and blue share (Cb, Cr) = ((90 + 240)/2, (240 + 110)/2).
    assert_eq!(pair([255, 0, 0], [0, 0, 255]), [81, 165, 41, 175]);

    // A noise-free scene round-trips within rounding wherever a pair is one colour.
    let scene = Scene { noise: SensorNoise::NONE, ..Default::default() };
    let image = render_quiet(&scene);
    let roi = Window { x: 100, y: 80, width: 300, height: 200 };
    let yuyv = encode(&image, PixelFormat::Yuyv, roi).unwrap();
    assert_eq!(yuyv.stride, 600);
    assert!(yuyv.frame(0).is_ok());
    let mut worst: f64 = 0.0;
    for y in 0..roi.height {
        for x in (0..roi.width).step_by(2) {
            let a = image.pixel(roi.x + x, roi.y + y).unwrap();
            let b = image.pixel(roi.x + x + 1, roi.y + y).unwrap();
            if a != b {
                continue;
            }
            let i = (y as usize) * yuyv.stride + 2 * x as usize;
            let q = &yuyv.data[i..i + 4];
            for (yy, p) in [(q[0], a), (q[2], b)] {
                let back = rgb_of(yy, q[1], q[3]);
                for c in 0..3 {
                    worst = worst.max((back[c] - p[c] as f64).abs());
                }
            }
        }
    }
    assert!(worst <= 2.0, "{worst} DN");
}

#[test]
fn bad_scenes_and_regions_are_named() {
    let mut scene = Scene::default();
    if let Some(b) = &mut scene.ball {
        b.radius_m = 0.0;
    }
    let e = render_quiet_err(&scene);
    assert_eq!(e.to_string(), "scene field `ball.radius_m`: must be finite and > 0");
    let inside = flat_scene(Intrinsics::default(), Vector3::new(0.0, 0.0, 0.03));
    assert!(matches!(render_quiet_err(&inside), RenderError::Scene(e) if e.field == "ball.centre_m"));
    let scene = Scene {
        distractors: vec![
            Distractor {
                shape: Shape::Disc { centre_px: Vector2::zeros(), radius_px: 1.0 },
                colour: WOOD_BROWN,
            },
            Distractor {
                shape: Shape::Disc { centre_px: Vector2::zeros(), radius_px: -1.0 },
                colour: SKIN_DARK,
            },
        ],
        ..Default::default()
    };
    assert!(render_quiet_err(&scene).to_string().starts_with("scene field `distractors[1].shape`"));
    let scene = Scene { intrinsics: Intrinsics { fx_px: 0.0, ..Default::default() }, ..Default::default() };
    assert_eq!(
        render_quiet_err(&scene).to_string(),
        "scene intrinsics: config field `camera.fx_px`: must be in [0.04, 100] × width_px (a 170° to 0.6° field of view)"
    );
    let scene = Scene { blur_subframes: 0, ..Default::default() };
    assert!(render_quiet_err(&scene).to_string().contains("blur_subframes"));

    let image = RgbImage::from_raw(4, 2, vec![0; 24]).unwrap();
    let e = encode(&image, PixelFormat::Rgb8, Window { x: 3, y: 0, width: 2, height: 2 }).unwrap_err();
    assert_eq!(e.to_string(), "region of interest 2×2 at (3, 0) is empty or not inside the 4×2 image");
    assert!(encode(&image, PixelFormat::Rgb8, Window { x: 0, y: 0, width: 0, height: 1 }).is_err());
    assert!(encode(&image, PixelFormat::Rgb8, Window { x: u32::MAX, y: 0, width: 2, height: 1 }).is_err());
    let e = encode(&image, PixelFormat::Yuyv, Window { x: 1, y: 0, width: 2, height: 2 }).unwrap_err();
    assert!(matches!(e, RenderError::OddYuyv { .. }), "{e}");
    assert!(RgbImage::from_raw(4, 2, vec![0; 23]).is_none());
    assert!(RgbImage::from_raw(0, 2, vec![]).is_none());
}

fn render_quiet_err(scene: &Scene) -> RenderError {
    render(scene, &mut ChaCha8Rng::seed_from_u64(0)).unwrap_err()
}

#[test]
fn the_truth_is_the_centre_at_mid_exposure_through_the_true_lens() {
    let intrinsics = Intrinsics { k1: -0.2, ..Default::default() };
    let mut scene = flat_scene(intrinsics, Vector3::new(0.3, -0.2, 1.5));
    let t = truth(&scene).unwrap();
    assert!((t.normalized - Vector2::new(0.2, -0.2 / 1.5)).norm() < 1e-15);
    assert_eq!(t.pixel, intrinsics.distort(&t.normalized));
    scene.ball = Some(BallLook { centre_m: Vector3::new(0.0, 0.0, -1.0), ..Default::default() });
    assert!(truth(&scene).is_none());
    // Behind the camera it is not drawn either.
    assert!(render_quiet(&scene).data().chunks_exact(3).all(|p| p == GREY));
    scene.ball = None;
    assert!(truth(&scene).is_none());
}

#[test]
fn the_lens_map_is_the_direct_inverse_at_every_corner() {
    let strong = Intrinsics { k1: -0.28, k2: 0.09, p1: 1e-3, p2: -5e-4, k3: -0.01, ..Default::default() };
    // Strong enough that the model has no inverse near the corners.
    let broken = Intrinsics { width_px: 100, height_px: 75, fx_px: 60.0, fy_px: 60.0, k1: 0.9, ..strong };
    for lens in [strong, broken, Intrinsics { width_px: 100, height_px: 75, k1: -0.05, ..strong }] {
        let map = LensMap::new(lens);
        assert_eq!(map.field, lens_field(&lens));
        let (w, h) = (lens.width_px, lens.height_px);
        let mut all = Vec::new();
        map.corners((0, w), (0, h), &mut all);
        let direct: Vec<_> = (0..=h).flat_map(|y| (0..=w).map(move |x| lens_corner(&lens, x, y))).collect();
        assert_eq!(all, direct);
        // Any sub-box, and corners outside the map are None.
        let mut part = Vec::new();
        map.corners((31, 70), (5, 9), &mut part);
        let expected: Vec<_> =
            (5..=9).flat_map(|y| (31..=70).map(move |x| lens_corner(&lens, x, y))).collect();
        assert_eq!(part, expected);
        part.clear();
        map.corners((w - 1, w + 40), (h, h + 1), &mut part);
        assert_eq!(part.len(), 2 * 42);
        assert!(part[2..42].iter().chain(&part[42..]).all(Option::is_none));
    }
    let broken_map = LensMap::new(broken);
    let mut all = Vec::new();
    broken_map.corners((0, 100), (0, 75), &mut all);
    assert!(all.iter().any(Option::is_none) && all.iter().any(Option::is_some));
}

#[test]
fn cameras_of_one_lens_share_its_map_and_other_lenses_get_their_own() {
    let lens = Intrinsics { k1: -0.11, width_px: 40, height_px: 30, ..Default::default() };
    let a = Backdrop::new(Background::Indoor { seed: 1 }, lens, Vector2::zeros());
    let b = Backdrop::new(Background::Uniform(GREY), lens, Vector2::new(0.1, 0.0));
    assert!(Arc::ptr_eq(&a.lens, &b.lens));
    let other = Backdrop::new(Background::Uniform(GREY), Intrinsics { k1: -0.12, ..lens }, Vector2::zeros());
    assert!(!Arc::ptr_eq(&a.lens, &other.lens));
    assert_eq!(other.lens.intrinsics.k1, -0.12);
    // A corner filled through one camera is the direct inverse for the other.
    let mut through_a = Vec::new();
    a.lens.corners((3, 9), (2, 4), &mut through_a);
    let mut through_b = Vec::new();
    b.lens.corners((3, 9), (2, 4), &mut through_b);
    let direct: Vec<_> = (2..=4).flat_map(|y| (3..=9).map(move |x| lens_corner(&lens, x, y))).collect();
    assert_eq!(through_a, direct);
    assert_eq!(through_b, direct);
}

#[test]
fn quantize_rounds_to_nearest_ties_to_even_exactly() {
    let reference = |s: f32| (s as f64).clamp(0.0, 255.0).round_ties_even() as u8;
    // Every f32 from 2⁻² to 256, and the ties and edges by name.
    let (lo, hi) = (0.25f32.to_bits(), 256.0f32.to_bits());
    for bits in lo..=hi {
        let s = f32::from_bits(bits);
        assert_eq!(quantize(s), reference(s), "{s}");
    }
    for s in
        [-1e9, -1.0, -0.0, 0.0, 1e-30, 0.2, 0.5, 1.5, 2.5, 254.5, 255.0, 255.5, 256.5, 1e9, f32::INFINITY]
    {
        assert_eq!(quantize(s), reference(s), "{s}");
    }
    assert_eq!([0.5, 1.5, 2.5, 254.5].map(quantize), [0, 2, 2, 254]);
    assert_eq!(quantize(f32::NAN), 0);
}

/// The straightforward renderer the fast one replaced: the whole sensor painted in f64
/// (background, distractors, glove, ball with its corners undistorted on the spot),
/// then every sample lit, given the same noise sample, clamped and rounded in f64.
fn reference_render(scene: &Scene, key: NoiseKey) -> RgbImage {
    let (w, h) = (scene.intrinsics.width_px, scene.intrinsics.height_px);
    let mut canvas = Canvas::new(w, h);
    match scene.background {
        Background::Indoor { seed } => canvas.paint_indoor(seed),
        Background::Uniform(c) => canvas.fill(c),
    }
    for d in &scene.distractors {
        canvas.paint_distractor(d);
    }
    if let Some(g) = scene.glove.filter(|g| !g.in_front_of_ball) {
        canvas.paint_glove(&g);
    }
    if let Some(b) = &scene.ball {
        BallPainter::new(b, &scene.lighting, scene.exposure_s, scene.blur_subframes).paint(
            &mut canvas,
            &scene.intrinsics,
            None,
        );
    }
    if let Some(g) = scene.glove.filter(|g| g.in_front_of_ball) {
        canvas.paint_glove(&g);
    }
    let (l, n) = (&scene.lighting, &scene.noise);
    let noise = PixelNoise::new(key);
    let mut data = Vec::new();
    for y in 0..h {
        for x in 0..w {
            let light = l.gain * (1.0 + l.column_terms(x, 1, w)[0] + l.row_term(y, h)).max(0.0);
            for c in 0..3 {
                let mut s = canvas.get(x, y)[c] * light;
                if !n.is_none() {
                    let var = n.read_sigma_dn * n.read_sigma_dn + s / n.electrons_per_dn;
                    s += var.sqrt() * noise.sample(y, 3 * x as usize + c);
                }
                data.push(s.clamp(0.0, 255.0).round_ties_even() as u8);
            }
        }
    }
    RgbImage { width: w, height: h, data }
}

#[test]
fn the_fast_renderer_draws_what_the_reference_draws() {
    let strong = Intrinsics { k1: -0.28, k2: 0.09, p1: 1e-3, p2: -5e-4, k3: -0.01, ..Default::default() };
    let base = Scene {
        intrinsics: strong,
        ball: Some(BallLook {
            centre_m: Vector3::new(0.1, -0.05, 0.6),
            velocity_m_s: Vector3::new(3.0, 1.0, -5.0),
            ..Default::default()
        }),
        glove: Some(GloveLook {
            centre_px: Vector2::new(340.0, 185.0),
            semi_axes_px: Vector2::new(30.0, 20.0),
            angle_rad: 0.2,
            colour: GLOVE_BLUE,
            in_front_of_ball: true,
        }),
        distractors: vec![
            Distractor {
                shape: Shape::Disc { centre_px: Vector2::new(60.0, 300.0), radius_px: 7.0 },
                colour: DISTRACTOR_YELLOW,
            },
            Distractor {
                shape: Shape::Rect { min_px: Vector2::new(300.5, 120.0), max_px: Vector2::new(330.0, 131.5) },
                colour: DISTRACTOR_RED,
            },
        ],
        lighting: Lighting { gain: 1.13, ..Default::default() },
        background: Background::Indoor { seed: 5 },
        blur_subframes: 6,
        ..Default::default()
    };
    let quiet = Scene { noise: SensorNoise::NONE, ..base.clone() };
    let near = Scene {
        ball: Some(BallLook {
            centre_m: Vector3::new(-0.02, 0.03, 0.12),
            velocity_m_s: Vector3::new(0.0, -2.0, -6.0),
            ..Default::default()
        }),
        intrinsics: Intrinsics { k1: -0.05, ..Default::default() },
        blur_subframes: 16,
        ..base.clone()
    };
    let key = NoiseKey { seed: 77, frame: 3 };
    for scene in [&base, &quiet, &near] {
        let reference = reference_render(scene, key);
        let backdrop = Backdrop::for_scene(scene);
        let full = Window { x: 0, y: 0, width: 500, height: 375 };
        let image = render_window(scene, &backdrop, full, key).unwrap();
        // f32 against f64 arithmetic: a sample may round the other way at a tie.
        let (mut differ, mut worst) = (0usize, 0u8);
        for (a, b) in image.data().iter().zip(reference.data()) {
            if a != b {
                differ += 1;
                worst = worst.max(a.abs_diff(*b));
            }
        }
        assert!(worst <= 1 && differ * 10_000 < image.data().len(), "{differ} samples, by up to {worst}");
        // The ball is drawn, and a window is the crop of the full frame, noise and all.
        if let Some(t) = truth(scene) {
            let (x, y) = (t.pixel.x.round() as u32, t.pixel.y.round() as u32);
            let p = image.pixel(x.min(499), y.min(374)).unwrap();
            assert!(p[0] > p[2] + 60, "{p:?}");
        }
        for roi in
            [Window { x: 213, y: 101, width: 150, height: 150 }, Window { x: 1, y: 2, width: 3, height: 4 }]
        {
            let window = render_window(scene, &backdrop, roi, key).unwrap();
            assert_eq!(window.data(), &encode(&image, PixelFormat::Rgb8, roi).unwrap().data[..], "{roi:?}");
        }
    }
    // The backdrop must be the scene's.
    let other = Backdrop::for_scene(&Scene { background: Background::Indoor { seed: 6 }, ..base.clone() });
    let full = Window { x: 0, y: 0, width: 500, height: 375 };
    assert!(render_window(&base, &other, full, key).unwrap_err().to_string().contains("backdrop"));
    let tilted =
        Scene { lighting: Lighting { gradient: Vector2::new(0.1, 0.0), ..base.lighting }, ..base.clone() };
    assert!(render_window(&tilted, &Backdrop::for_scene(&base), full, key).is_err());
}

#[test]
fn patches_merge_only_overlapping_boxes() {
    let b = |x0, y0, x1, y1| PixelBox { x0, y0, x1, y1 };
    let boxes =
        vec![b(0, 0, 10, 10), b(20, 20, 30, 30), b(10, 10, 15, 15), b(40, 0, 41, 1), b(14, 15, 20, 20)];
    let mut merged = merge_boxes(boxes);
    merged.sort_by_key(|b| (b.x0, b.y0, b.x1, b.y1));
    assert_eq!(merged, vec![b(0, 0, 30, 30), b(40, 0, 41, 1)]);
    assert_eq!(merge_boxes(vec![b(0, 0, 1, 1), b(2, 0, 3, 1)]).len(), 2);
}
