//! Vision benchmarks (`cargo bench -p firmware --bench vision`): one detector call on the
//! paper's 150×150 RoI and a whole 500×375 frame (in stripes), RGB8 and Bayer.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use firmware::camera::Intrinsics;
use firmware::vision::{BayerPattern, Detector, Frame, PixelFormat, VisionConfig, Window};

const W: u32 = 500;
const H: u32 = 375;

/// An indoor-ish frame: textured grey background, an orange ball of radius 12 px at
/// (300, 160), a red and a yellow distractor, ±3 DN noise.
fn scene_rgb() -> Vec<u8> {
    let mut state = 12345u64;
    let mut noise = || {
        state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (((state >> 59) as i32) - 16) >> 2
    };
    let mut img = vec![0u8; (W * H * 3) as usize];
    for y in 0..H {
        for x in 0..W {
            let d = |cx: f64, cy: f64| ((x as f64 - cx).powi(2) + (y as f64 - cy).powi(2)).sqrt();
            let base: [i32; 3] = if d(300.0, 160.0) < 12.0 {
                [235, 110, 20]
            } else if d(120.0, 250.0) < 15.0 {
                [200, 30, 30]
            } else if d(420.0, 60.0) < 10.0 {
                [230, 200, 40]
            } else {
                let t = 120 + ((x / 25 + y / 40) % 3) as i32 * 15;
                [t, t - 5, t - 12]
            };
            for c in 0..3 {
                img[((y * W + x) * 3) as usize + c] = (base[c] + noise()).clamp(0, 255) as u8;
            }
        }
    }
    img
}

/// The scene through an RGGB mosaic: red at (even, even), blue at (odd, odd).
fn to_rggb(rgb: &[u8]) -> Vec<u8> {
    (0..H)
        .flat_map(|y| {
            (0..W).map(move |x| {
                let i = ((y * W + x) * 3) as usize;
                match (x % 2, y % 2) {
                    (0, 0) => rgb[i],
                    (1, 1) => rgb[i + 2],
                    _ => rgb[i + 1],
                }
            })
        })
        .collect()
}

fn vision(c: &mut Criterion) {
    let intrinsics = Intrinsics::default();
    let config = VisionConfig::default();
    eprintln!("size_of::<Detector>() = {} B", size_of::<Detector>());
    let rgb = scene_rgb();
    let bayer = to_rggb(&rgb);
    let roi = Window { x: 225, y: 85, width: 150, height: 150 };
    for (name, data, format, stride) in [
        ("rgb8", &rgb, PixelFormat::Rgb8, (3 * W) as usize),
        ("bayer8", &bayer, PixelFormat::Bayer8(BayerPattern::Rggb), W as usize),
    ] {
        let frame = Frame::new(data, W, H, stride, format, (0, 0), (W, H), 0).unwrap();
        let mut detector = Detector::new(&config, &intrinsics).unwrap();
        let report = detector.detect(&frame, Some(roi)).unwrap();
        assert!(report.ball.is_ok(), "{name}: the benchmark scene must contain a detectable ball");
        c.bench_function(&format!("vision/roi_150x150/{name}"), |b| {
            b.iter(|| black_box(detector.detect(black_box(&frame), Some(roi)).unwrap()))
        });
        c.bench_function(&format!("vision/full_500x375/{name}"), |b| {
            b.iter(|| black_box(detector.detect(black_box(&frame), None).unwrap()))
        });
        // The tracker's windows beyond the paper's RoI, sampled every other pixel and row.
        for (window, label) in [
            (Window { x: 0, y: 140, width: 500, height: 96 }, "stripe_500x96"),
            (Window { x: 172, y: 32, width: 256, height: 256 }, "roi_256x256"),
        ] {
            let sampled = detector.search_as_tracked(&frame, window).unwrap();
            assert!(sampled.ball.is_ok() && sampled.step == 2, "{name} {label}: {sampled:?}");
            c.bench_function(&format!("vision/{label}_sampled/{name}"), |b| {
                b.iter(|| black_box(detector.search_as_tracked(black_box(&frame), window).unwrap()))
            });
        }
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(30).measurement_time(std::time::Duration::from_secs(2));
    targets = vision
}
criterion_main!(benches);
