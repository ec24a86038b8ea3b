use super::formats::yuv_to_rgb;
use super::*;
use crate::vision::config::ColourClass;
use crate::vision::frame::BayerPattern;

/// Reference hue and lightness in floating point (Foley & van Dam), saturation d/max.
fn hls(r: u8, g: u8, b: u8) -> (Option<f64>, f64, f64) {
    let (r, g, b) = (f64::from(r) / 255.0, f64::from(g) / 255.0, f64::from(b) / 255.0);
    let (max, min) = (r.max(g).max(b), r.min(g).min(b));
    let l = (max + min) / 2.0;
    let d = max - min;
    if d == 0.0 {
        return (None, l, 0.0);
    }
    // Saturation as chroma over value (see the module docs).
    let s = d / max;
    let h = if max == r {
        60.0 * ((g - b) / d)
    } else if max == g {
        60.0 * ((b - r) / d + 2.0)
    } else {
        60.0 * ((r - g) / d + 4.0)
    };
    (Some(if h < 0.0 { h + 360.0 } else { h }), l, s)
}

fn lcg(state: &mut u64) -> u8 {
    *state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
    (*state >> 56) as u8
}

#[test]
fn integer_hue_matches_the_float_reference() {
    let mut state = 7;
    for _ in 0..20_000 {
        let (r, g, b) = (lcg(&mut state), lcg(&mut state), lcg(&mut state));
        let (h, _, _) = hls(r, g, b);
        let got = HlsPixel::new(r, g, b).hue_deg();
        match (h, got) {
            (None, None) => {}
            (Some(h), Some(got)) => {
                let diff = (h - got).abs().min(360.0 - (h - got).abs());
                assert!(diff < 1e-9, "({r},{g},{b}): {h} vs {got}");
            }
            other => panic!("({r},{g},{b}): {other:?}"),
        }
    }
}

#[test]
fn the_integer_test_agrees_with_the_float_definition() {
    // Away from the boundaries (a fixed-point rounding margin), both must agree.
    let class = ColourClass::ORANGE_BALL;
    for (centre, name) in [(22.0, "orange"), (355.0, "red across 0°"), (220.0, "blue")] {
        let test = ColourTest::new(&class, centre, 0.0);
        let mut state = 11;
        for _ in 0..50_000 {
            let (r, g, b) = (lcg(&mut state), lcg(&mut state), lcg(&mut state));
            let (h, l, s) = hls(r, g, b);
            let Some(h) = h else { continue };
            let dh = ((h - centre + 540.0) % 360.0) - 180.0;
            let inside = dh.abs() <= class.hue_half_width_deg
                && (class.saturation_min..=class.saturation_max).contains(&s)
                && (class.lightness_min..=class.lightness_max).contains(&l);
            let margin = (dh.abs() - class.hue_half_width_deg).abs() < 0.1
                || (s - class.saturation_min).abs() < 1e-3
                || (l - class.lightness_min).abs() < 2e-3
                || (l - class.lightness_max).abs() < 2e-3;
            if !margin {
                assert_eq!(
                    test.contains(&HlsPixel::new(r, g, b)),
                    inside,
                    "{name}: ({r},{g},{b}) h {h} s {s} l {l}"
                );
            }
        }
    }
}

#[test]
fn the_fused_classifier_agrees_with_each_class_test() {
    let (ball, glove) = (ColourClass::ORANGE_BALL, ColourClass::BLUE_GLOVE);
    let (tb, tg) = (ColourTest::new(&ball, 25.0, 0.0), ColourTest::new(&glove, 215.0, 0.0));
    let classifier = Classifier::new(&tb, &tg);
    let mut state = 5;
    for _ in 0..200 {
        let mut pixels = [[0u8; 3]; 130];
        for p in pixels.iter_mut() {
            *p = [lcg(&mut state), lcg(&mut state), lcg(&mut state)];
        }
        let (mut bm, mut gm) = ([0u64; 3], [0u64; 3]);
        classifier.classify(pixels.iter().copied(), 0, &mut bm, &mut gm);
        for (x, &[r, g, b]) in pixels.iter().enumerate() {
            let p = HlsPixel::new(r, g, b);
            assert_eq!(bm[x / 64] >> (x % 64) & 1 == 1, tb.contains(&p), "ball ({r},{g},{b})");
            assert_eq!(gm[x / 64] >> (x % 64) & 1 == 1, tg.contains(&p), "glove ({r},{g},{b})");
        }
    }
}

/// Pairs of (ball, glove) tests: nominal, windows across 0° and at sector edges, widened.
fn test_pairs() -> [(ColourTest, ColourTest); 7] {
    let (ball, glove) = (ColourClass::ORANGE_BALL, ColourClass::BLUE_GLOVE);
    let pale = ColourClass { saturation_min: 0.0, lightness_min: 0.0, lightness_max: 1.0, ..glove };
    // Two runs of sectors (not from ColourTest::new) have no lane form: the scalar path.
    let mut split = ColourTest::new(&ball, 22.0, 0.0);
    split.sector_bounds[3] = (100, 2000);
    [
        (ColourTest::new(&ball, 22.0, 0.0), ColourTest::new(&glove, 220.0, 0.0)),
        (ColourTest::new(&ball, 355.0, 0.0), ColourTest::new(&glove, 5.0, 30.0)),
        (ColourTest::new(&ball, 60.0, 0.0), ColourTest::new(&glove, 180.0, 40.0)),
        (ColourTest::new(&ball, 347.5, 12.5), ColourTest::new(&pale, 300.0, 0.0)),
        (ColourTest::new(&pale, 120.0, 60.0), ColourTest::new(&ball, 240.0, 0.0)),
        (ColourTest::new(&ball, 10.0, 170.0), ColourTest::new(&glove, 220.0, 0.0)),
        (split, ColourTest::new(&glove, 220.0, 0.0)),
    ]
}

/// What [`Classifier::classify`] must give: the scalar per-pixel tests.
fn reference(tests: [&ColourTest; 2], pixels: &[[u8; 3]], x_start: usize, masks: &mut [[u64; 4]; 2]) {
    for (x, &[r, g, b]) in (x_start..).zip(pixels) {
        let p = HlsPixel::new(r, g, b);
        for (test, mask) in tests.iter().zip(masks.iter_mut()) {
            if let Some(w) = mask.get_mut(x / 64) {
                *w |= u64::from(test.contains(&p)) << (x % 64);
            }
        }
    }
}

#[test]
fn the_chunked_classifier_agrees_with_the_pixel_tests_on_every_colour() {
    // Every (r, g, b) in release builds (a sparse grid of (r, g) in debug ones), as
    // rows of all 256 blues read in place, RGB and BGR.
    let stride = if cfg!(debug_assertions) { 15 } else { 1 };
    for (n, (tb, tg)) in test_pairs().into_iter().enumerate() {
        let classifier = Classifier::new(&tb, &tg);
        assert_eq!(classifier.lanes.is_some(), n < 6, "pair {n}");
        for r in (0..=255u8).step_by(stride) {
            for g in (0..=255u8).step_by(stride) {
                let pixels: [[u8; 3]; 256] = core::array::from_fn(|b| [r, g, b as u8]);
                let mut want = [[0u64; 4]; 2];
                reference([&tb, &tg], &pixels, 0, &mut want);
                let rgb: [u8; 768] = core::array::from_fn(|i| pixels[i / 3][i % 3]);
                let bgr: [u8; 768] = core::array::from_fn(|i| pixels[i / 3][2 - i % 3]);
                let (mut b1, mut g1, mut b2, mut g2) = ([0u64; 4], [0u64; 4], [0u64; 4], [0u64; 4]);
                classifier.classify_interleaved::<0, 2>(&rgb, 0, 1, 256, 0, &mut b1, &mut g1);
                classifier.classify_interleaved::<2, 0>(&bgr, 0, 1, 256, 0, &mut b2, &mut g2);
                assert_eq!([b1, g1], want, "RGB ({r}, {g}, *), {tb:?}");
                assert_eq!([b2, g2], want, "BGR ({r}, {g}, *)");
            }
        }
    }
}

#[test]
fn the_chunked_classifier_agrees_with_the_pixel_tests_on_any_span() {
    // Random and grey pixels; spans of odd and even lengths, 0 to 200 px, from x_start
    // on and off word and chunk boundaries, some running past the mask row; every
    // pixel, and every second and third (sampled windows: lanes, and pixel by pixel).
    let mut state = 17;
    for (tb, tg) in test_pairs() {
        let classifier = Classifier::new(&tb, &tg);
        for round in 0..40 {
            let pixels: [[u8; 3]; 200] = core::array::from_fn(|i| {
                let grey = lcg(&mut state);
                match (round + i) % 7 {
                    0 => [grey; 3],
                    // Near a class's saturated colours.
                    1 => [235u8.wrapping_add(grey >> 4), 110 + (grey & 7), 20],
                    2 => [40, 70 + (grey >> 3), 190u8.wrapping_sub(grey >> 5)],
                    _ => [lcg(&mut state), lcg(&mut state), grey],
                }
            });
            let row: [u8; 600] = core::array::from_fn(|i| pixels[i / 3][i % 3]);
            for (x0, count, x_start) in [
                (0, 0, 0),
                (round, 1, 3),
                (1, 15, 60),
                (2, 16, 0),
                (3, 17, 47),
                (round, 2 * round, 64 + round),
                (40 - round, 2 * round + 1, 7 * round),
                (0, 200, 0),
                (5, 100, 63),
                (7, 110, 150),
                (9, 48, 200),
            ] {
                let mut want = [[0u64; 4]; 2];
                reference([&tb, &tg], &pixels[x0..x0 + count], x_start, &mut want);
                let (mut b, mut g) = ([0u64; 4], [0u64; 4]);
                classifier.classify_interleaved::<0, 2>(&row, x0, 1, count, x_start, &mut b, &mut g);
                assert_eq!([b, g], want, "{x0} + {count} at {x_start}");
                // Every step-th pixel, as far as the row goes.
                for step in [2, 3] {
                    let sampled: heapless::Vec<[u8; 3], 200> =
                        pixels[x0..].iter().step_by(step).take(count).copied().collect();
                    let mut want = [[0u64; 4]; 2];
                    reference([&tb, &tg], &sampled, x_start, &mut want);
                    let (mut b, mut g) = ([0u64; 4], [0u64; 4]);
                    classifier.classify_interleaved::<0, 2>(&row, x0, step, count, x_start, &mut b, &mut g);
                    assert_eq!([b, g], want, "{x0} + {count} at {x_start}, step {step}");
                }
            }
        }
    }
}

#[test]
fn the_cell_pre_test_drops_no_pixel_of_either_class() {
    // A noisy grey scene with saturated discs of the ball's and the glove's colours
    // and of another hue, in each pre-tested format, at even and odd window offsets.
    let (w, h) = (96usize, 64usize);
    let mut state = 9;
    let discs = [
        (20.0, 20.0, 9.0, [235u8, 110, 20]),
        (60.0, 30.0, 12.0, [40, 70, 190]),
        (80.0, 50.0, 6.0, [200, 30, 30]),
    ];
    let scene: heapless::Vec<[u8; 3], 6144> = (0..w * h)
        .map(|i| {
            let (x, y) = ((i % w) as f64, (i / w) as f64);
            let base = discs
                .iter()
                .find(|(cx, cy, r, _)| (x - cx).powi(2) + (y - cy).powi(2) <= r * r)
                .map_or([128, 124, 118], |d| d.3);
            base.map(|c| (i16::from(c) + i16::from(lcg(&mut state) >> 6) - 2).clamp(0, 255) as u8)
        })
        .collect();
    let formats = [
        PixelFormat::Rgb8,
        PixelFormat::Bgr8,
        PixelFormat::Bayer8(BayerPattern::Rggb),
        PixelFormat::Bayer8(BayerPattern::Bggr),
        PixelFormat::Bayer8(BayerPattern::Grbg),
        PixelFormat::Bayer8(BayerPattern::Gbrg),
    ];
    let (tb, tg) = (
        ColourTest::new(&ColourClass::ORANGE_BALL, 22.0, 0.0),
        ColourTest::new(&ColourClass::BLUE_GLOVE, 220.0, 0.0),
    );
    let classifier = Classifier::new(&tb, &tg);
    for format in formats {
        let data: heapless::Vec<u8, 18432> = scene
            .iter()
            .enumerate()
            .flat_map(|(i, &[r, g, b])| {
                let (x, y) = ((i % w) as u32, (i / w) as u32);
                let bytes: heapless::Vec<u8, 3> = match format {
                    PixelFormat::Rgb8 => [r, g, b].into_iter().collect(),
                    PixelFormat::Bgr8 => [b, g, r].into_iter().collect(),
                    PixelFormat::Bayer8(p) => core::iter::once(match p.channel(x, y) {
                        Channel::Red => r,
                        Channel::Green => g,
                        Channel::Blue => b,
                    })
                    .collect(),
                    PixelFormat::Yuyv => unreachable!(),
                };
                bytes
            })
            .collect();
        let stride = format.row_bytes(w as u32);
        let frame = Frame::new(&data, w as u32, h as u32, stride, format, (0, 0), (96, 64), 0).unwrap();
        for (x0, y0, ww, hh) in [(0u32, 0u32, 96usize, 64usize), (1, 3, 75, 51)] {
            let (mut cells, mut scratch) = (Mask::<CELL_WORDS>::new(), Mask::<CELL_WORDS>::new());
            let local = Window { x: x0, y: y0, width: ww as u32, height: hh as u32 };
            assert!(classifier.candidate_cells(&frame, &local, &mut cells, &mut scratch));
            let (mut kept, mut total) = (0, 0);
            for y in 0..hh {
                let mut row = [[0u8; 3]; 96];
                let mut run = |cells: Option<&[u64]>| {
                    let (mut b, mut g) = ([0u64; 2], [0u64; 2]);
                    classifier.classify_row(
                        &frame,
                        y0 + y as u32,
                        x0,
                        1,
                        &mut row[..ww],
                        cells,
                        &mut b,
                        &mut g,
                    );
                    (b, g)
                };
                let full = run(None);
                let pre = run(Some(cells.row(y / 2)));
                assert_eq!(full, pre, "{format:?} window at ({x0}, {y0}), row {y}");
                // Sampling every step-th pixel reads the same pixels' classes.
                let bit = |m: &[u64; 2], x: usize| (m[x / 64] >> (x % 64)) & 1;
                for step in [2usize, 3] {
                    let n = ww.div_ceil(step);
                    let (mut b, mut g) = ([0u64; 2], [0u64; 2]);
                    let y = y0 + y as u32;
                    classifier.classify_row(&frame, y, x0, step, &mut row[..n], None, &mut b, &mut g);
                    for i in 0..n {
                        let (got, want) =
                            ((bit(&b, i), bit(&g, i)), (bit(&full.0, step * i), bit(&full.1, step * i)));
                        assert_eq!(got, want, "{format:?} step {step}, row {y}, sample {i}");
                    }
                }
                kept += cells.row(y / 2).iter().map(|w| w.count_ones()).sum::<u32>();
                total += ww.div_ceil(2) as u32;
            }
            // And it does skip the background.
            assert!(kept * 2 < total, "{format:?}: {kept} of {total} cells classified");
        }
    }
}

#[test]
fn yuv_conversion_matches_bt601() {
    // Limited-range white, black and a saturated orange.
    assert_eq!(yuv_to_rgb(235, 128, 128), [255, 255, 255]);
    assert_eq!(yuv_to_rgb(16, 128, 128), [0, 0, 0]);
    let [r, g, b] = yuv_to_rgb(120, 70, 190);
    let (fr, fg, fb): (f64, f64, f64) = (
        1.164 * (120.0 - 16.0) + 1.596 * 62.0,
        1.164 * 104.0 - 0.391 * -58.0 - 0.813 * 62.0,
        1.164 * 104.0 + 2.018 * -58.0,
    );
    for (got, want) in [(r, fr), (g, fg), (b, fb)] {
        assert!((f64::from(got) - want.clamp(0.0, 255.0)).abs() <= 1.5, "{got} vs {want}");
    }
}

/// The plain per-pixel bilinear demosaic, mirrored edges: the fast path's reference.
fn reference_demosaic(
    pattern: BayerPattern,
    mosaic: &[u8],
    w: usize,
    h: usize,
    x: usize,
    y: usize,
) -> [u8; 3] {
    let mirror = |i: isize, n: usize| -> usize {
        if i < 0 {
            (-i) as usize
        } else if i as usize >= n {
            2 * (n - 1) - i as usize
        } else {
            i as usize
        }
    };
    let at =
        |dx: isize, dy: isize| u16::from(mosaic[mirror(y as isize + dy, h) * w + mirror(x as isize + dx, w)]);
    let mean = |pts: &[(isize, isize)]| {
        let n = pts.len() as u16;
        (pts.iter().map(|&(dx, dy)| at(dx, dy)).sum::<u16>() + n / 2) / n
    };
    let cross = mean(&[(0, -1), (0, 1), (-1, 0), (1, 0)]);
    let diagonal = mean(&[(-1, -1), (1, -1), (-1, 1), (1, 1)]);
    let (horizontal, vertical) = (mean(&[(-1, 0), (1, 0)]), mean(&[(0, -1), (0, 1)]));
    let here = at(0, 0);
    let [r, g, b] = match pattern.channel(x as u32, y as u32) {
        Channel::Red => [here, cross, diagonal],
        Channel::Blue => [diagonal, cross, here],
        Channel::Green if pattern.channel(x as u32 + 1, y as u32) == Channel::Red => {
            [horizontal, here, vertical]
        }
        Channel::Green => [vertical, here, horizontal],
    };
    [r as u8, g as u8, b as u8]
}

#[test]
fn the_fast_demosaic_matches_the_reference_everywhere() {
    let (w, h) = (37usize, 9usize);
    let mut state = 21;
    let mosaic: heapless::Vec<u8, 333> = (0..w * h).map(|_| lcg(&mut state)).collect();
    for pattern in [BayerPattern::Rggb, BayerPattern::Bggr, BayerPattern::Grbg, BayerPattern::Gbrg] {
        let frame =
            Frame::new(&mosaic, w as u32, h as u32, w, PixelFormat::Bayer8(pattern), (0, 0), (37, 9), 0)
                .unwrap();
        for y in 0..h {
            let spans = [(0, w, 1), (0, 1, 1), (5, 20, 1), (36, 1, 1), (1, 36, 1), (0, 19, 2), (1, 12, 3)];
            for (x0, n, step) in spans {
                let mut out = [[0u8; 3]; 37];
                row_rgb(&frame, y as u32, x0 as u32, step, &mut out[..n]);
                for i in 0..n {
                    let x = x0 + step * i;
                    let want = reference_demosaic(pattern, &mosaic, w, h, x, y);
                    assert_eq!(out[i], want, "{pattern:?} ({x}, {y})");
                }
            }
        }
    }
}

#[test]
fn demosaic_of_a_flat_colour_is_that_colour() {
    // A uniform RGB scene sampled through each mosaic comes back uniform.
    for pattern in [BayerPattern::Rggb, BayerPattern::Bggr, BayerPattern::Grbg, BayerPattern::Gbrg] {
        let (w, h) = (8u32, 6u32);
        let colour = [200u8, 100, 30];
        let data: heapless::Vec<u8, 48> = (0..h)
            .flat_map(|y| {
                (0..w).map(move |x| match pattern.channel(x, y) {
                    Channel::Red => colour[0],
                    Channel::Green => colour[1],
                    Channel::Blue => colour[2],
                })
            })
            .collect();
        let frame =
            Frame::new(&data, w, h, w as usize, PixelFormat::Bayer8(pattern), (0, 0), (8, 6), 0).unwrap();
        let mut out = [[0u8; 3]; 8];
        for y in 0..h {
            row_rgb(&frame, y, 0, 1, &mut out);
            assert!(out.iter().all(|px| *px == colour), "{pattern:?} row {y}: {out:?}");
        }
    }
}
