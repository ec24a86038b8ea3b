//! Frames from outside are checked where they enter: every malformed view is a typed
//! error, and every accepted one is searched within the declared work bounds — for any
//! size, stride, offset, format and content (property tests).

use firmware::camera::Intrinsics;
use firmware::vision::{
    BayerPattern, Detector, Frame, FrameError, MAX_BLOBS, MAX_RUNS, MAX_WINDOW_PIXELS, PixelFormat,
    VisionConfig,
};
use proptest::prelude::*;

const SENSOR: (u32, u32) = (500, 375);

fn format() -> impl Strategy<Value = PixelFormat> {
    prop_oneof![
        Just(PixelFormat::Rgb8),
        Just(PixelFormat::Bgr8),
        Just(PixelFormat::Yuyv),
        Just(PixelFormat::Bayer8(BayerPattern::Rggb)),
        Just(PixelFormat::Bayer8(BayerPattern::Bggr)),
        Just(PixelFormat::Bayer8(BayerPattern::Grbg)),
        Just(PixelFormat::Bayer8(BayerPattern::Gbrg)),
    ]
}

/// A view's parameters, biased toward the edges of validity.
fn view() -> impl Strategy<Value = (u32, u32, usize, PixelFormat, (u32, u32), i64, u8)> {
    let side = |max: u32| prop_oneof![1u32..200, 0u32..max];
    let offset = prop_oneof![(0u32..8, 0u32..8), (0u32..510, 0u32..380)];
    (side(520), side(390), 0usize..64, format(), offset, -3i64..4, any::<u8>())
}

/// Views accepted, over all cases (the property must exercise both outcomes).
static ACCEPTED: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);

proptest! {
    // A fixed seed: CI runs the same cases every time (change it to explore others).
    #![proptest_config(ProptestConfig {
        cases: 300,
        rng_seed: proptest::test_runner::RngSeed::Fixed(0x5eed),
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    #[test]
    fn any_view_is_an_error_or_is_searched_within_bounds(
        (w, h, pad, format, offset, slack, fill) in view(),
        seed in any::<u64>(),
    ) {
        let row = format.row_bytes(w);
        let stride = row + pad;
        let needed = if h == 0 { 0 } else { stride * (h as usize - 1) + row };
        let len = (needed as i64 + slack).max(0) as usize;
        // Pseudo-random content around `fill`: any bytes at all.
        let mut state = seed | 1;
        let data: Vec<u8> = (0..len)
            .map(|_| {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                if state % 3 == 0 { fill } else { (state >> 24) as u8 }
            })
            .collect();
        match Frame::new(&data, w, h, stride, format, offset, SENSOR, 0) {
            Err(e) => {
                // The error is the right one.
                let expect = if w == 0 || h == 0 {
                    matches!(e, FrameError::BadSize { .. })
                } else if format == PixelFormat::Yuyv && (w % 2 == 1 || offset.0 % 2 == 1) {
                    matches!(e, FrameError::OddYuyv { .. })
                } else if len < needed {
                    matches!(e, FrameError::BufferTooShort { .. })
                } else {
                    matches!(e, FrameError::OutsideSensor { .. })
                };
                prop_assert!(expect, "{e:?} for {w}×{h} {format:?} at {offset:?}, {len} of {needed} bytes");
            }
            Ok(frame) => {
                ACCEPTED.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                let mut d = Detector::new(&VisionConfig::default(), &Intrinsics::default()).unwrap();
                for _ in 0..3 {
                    if let Ok(r) = d.process(&frame) {
                        prop_assert!(r.work.pixels <= MAX_WINDOW_PIXELS);
                        prop_assert!(r.work.runs.iter().all(|&n| n <= MAX_RUNS));
                        prop_assert!(r.work.blobs.iter().all(|&n| n <= MAX_BLOBS));
                        if let Ok(ball) = r.ball {
                            prop_assert!(ball.s.iter().all(|x| x.is_finite()));
                        }
                    }
                }
                if let Ok(r) = d.detect(&frame, None) {
                    prop_assert!(r.work.runs.iter().all(|&n| n <= MAX_RUNS));
                }
            }
        }
    }
}

#[test]
fn the_property_sees_accepted_views() {
    any_view_is_an_error_or_is_searched_within_bounds();
    let accepted = ACCEPTED.load(std::sync::atomic::Ordering::Relaxed);
    assert!(accepted >= 50, "only {accepted} views accepted");
}

#[test]
fn a_bad_stride_and_an_unknown_fourcc_are_named() {
    let data = [0u8; 64];
    assert_eq!(
        Frame::new(&data, 10, 2, 20, PixelFormat::Rgb8, (0, 0), SENSOR, 0),
        Err(FrameError::BadStride { stride: 20, row_bytes: 30 })
    );
    assert_eq!(PixelFormat::from_fourcc(*b"H264"), Err(FrameError::UnknownFormat { fourcc: *b"H264" }));
}
