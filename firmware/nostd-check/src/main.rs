//! A freestanding binary that links the firmware's estimator. It builds only if
//! `firmware` and everything it pulls in are `no_std` without `alloc`: a crate that
//! links `std` brings a second `panic_impl` lang item, and one that uses `alloc` needs a
//! global allocator, which this binary does not have. See README.md.
//!
//! Run, it exits with status 0 (see `_start`).
#![no_std]
#![no_main]

#[cfg(not(all(target_arch = "x86_64", target_os = "linux")))]
compile_error!("nostd-check runs on x86_64 Linux only: its entry point and system calls are written for it");

mod sys;

use core::hint::black_box;
use core::panic::PanicInfo;

use firmware::camera::Intrinsics;
use firmware::config::EstimatorConfig;
use firmware::estimate::{self, Observation};
use firmware::vision::{Detector, Frame, PixelFormat, VisionConfig};
use nalgebra::{UnitQuaternion, Vector2, Vector3};

/// Sightings in the buffer below.
const N: usize = 8;

/// A drag-free throw towards a camera at the origin looking along +z (world y up),
/// sampled at 130 fps; `black_box` keeps the inputs opaque so nothing is const-folded.
fn observations() -> [Observation; N] {
    let p0 = black_box(Vector3::new(0.3, 1.0, 6.0));
    let v0 = black_box(Vector3::new(-0.1, 2.0, -5.0));
    let g = Vector3::new(0.0, -9.81, 0.0);
    core::array::from_fn(|i| {
        let t_s = i as f64 / 130.0;
        let p = p0 + v0 * t_s + g * (0.5 * t_s * t_s);
        Observation {
            t_s,
            c: Vector3::zeros(),
            r: UnitQuaternion::identity(),
            s: Vector2::new(p.x / p.z, p.y / p.z),
        }
    })
}

/// The process entry point, in place of the C runtime's (linked with `-nostartfiles`).
///
/// The kernel enters here with rsp 16-byte aligned and no return address on the stack,
/// but a compiled function expects rsp ≡ 8 (mod 16), as after a `call`; entered directly,
/// its aligned SSE stores (`movaps`) to the stack fault. So this is naked: it clears rbp
/// (the outermost frame), aligns rsp again for good measure and `call`s [`entry`], which
/// then starts like any function.
#[unsafe(naked)]
#[unsafe(no_mangle)]
pub extern "C" fn _start() -> ! {
    core::arch::naked_asm!("xor ebp, ebp", "and rsp, -16", "call {entry}", "ud2", entry = sym entry)
}

extern "C" fn entry() -> ! {
    let config = black_box(EstimatorConfig::default());
    let obs = observations();
    let result = estimate::solve(&config, black_box(&obs), None);
    // Use every part of the result so the solve cannot be optimized away.
    let _ = black_box(result);
    // The vision pipeline too, on a grey frame held in a static (the detector's scratch
    // memory is fixed-size; no heap anywhere).
    static PIXELS: [u8; 64 * 48 * 3] = [128; 64 * 48 * 3];
    let intrinsics = Intrinsics { width_px: 64, height_px: 48, ..Intrinsics::default() };
    if let (Ok(mut detector), Ok(frame)) = (
        Detector::new(&VisionConfig::default(), &intrinsics),
        Frame::new(black_box(&PIXELS), 64, 48, 64 * 3, PixelFormat::Rgb8, (0, 0), (64, 48), 0),
    ) {
        let _ = black_box(detector.process(&frame));
    }
    sys::exit(0)
}

#[panic_handler]
fn panic(info: &PanicInfo<'_>) -> ! {
    sys::say!(sys::STDERR, "nostd-check: {info}");
    sys::exit(101)
}

/// The host's precompiled `core` refers to this symbol even with `panic = "abort"`;
/// nothing calls it.
#[unsafe(no_mangle)]
extern "C" fn rust_eh_personality() {}
