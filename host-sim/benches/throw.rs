//! World benchmarks (`cargo bench -p host-sim --bench throw`): one whole default throw
//! (world, firmware on its ticks, judge), and the simulated camera's pictures: one full
//! 500×375 frame and one 150×150 RoI frame of a blurred ball at 1 m over the indoor
//! background, with distractors, the glove, lighting and sensor noise, and one full frame
//! of the ball 5 cm from the lens (a throw's last frames: the whole image, 16 sub-frames);
//! and the contact phase alone: 1 s of rapier steps (0.5 ms) of a ball thrown at 5 m/s into
//! the closing hand.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use firmware::catcher::CatcherConfig;
use firmware::vision::Window;
use host_sim::rig::run_throw;
use host_sim::world::config::WorldConfig;
use host_sim::world::noise::NoiseKey;
use host_sim::world::render::{
    Backdrop, Background, BallLook, DISTRACTOR_RED, DISTRACTOR_YELLOW, Distractor, GLOVE_BLUE, GloveLook,
    Scene, Shape, render_window,
};
use nalgebra::{Vector2, Vector3};

/// A ball at 1 m moving at 5 m/s across (8 blur sub-frames), the glove behind it, two
/// distractors; the default lens, light and noise.
fn scene() -> Scene {
    Scene {
        ball: Some(BallLook {
            centre_m: Vector3::new(0.05, -0.03, 1.0),
            velocity_m_s: Vector3::new(5.0, 1.0, -3.0),
            ..Default::default()
        }),
        glove: Some(GloveLook {
            centre_px: Vector2::new(290.0, 190.0),
            semi_axes_px: Vector2::new(40.0, 48.0),
            angle_rad: 0.0,
            colour: GLOVE_BLUE,
            in_front_of_ball: false,
        }),
        distractors: vec![
            Distractor {
                shape: Shape::Disc { centre_px: Vector2::new(80.0, 60.0), radius_px: 6.0 },
                colour: DISTRACTOR_RED,
            },
            Distractor {
                shape: Shape::Disc { centre_px: Vector2::new(400.0, 100.0), radius_px: 9.0 },
                colour: DISTRACTOR_YELLOW,
            },
        ],
        background: Background::Indoor { seed: 3 },
        blur_subframes: 8,
        ..Default::default()
    }
}

fn frames(c: &mut Criterion) {
    let scene = scene();
    let (w, h) = (scene.intrinsics.width_px, scene.intrinsics.height_px);
    // Built once per camera, as the simulated camera does.
    let backdrop = Backdrop::for_scene(&scene);
    let mut frame = 0;
    let mut key = || {
        frame += 1;
        NoiseKey { seed: 1, frame }
    };
    let full = Window { x: 0, y: 0, width: w, height: h };
    c.bench_function("render full frame 500x375", |b| {
        b.iter(|| black_box(render_window(black_box(&scene), &backdrop, full, key()).unwrap()))
    });
    let roi = Window { x: 195, y: 100, width: 150, height: 150 };
    c.bench_function("render RoI frame 150x150", |b| {
        b.iter(|| black_box(render_window(black_box(&scene), &backdrop, roi, key()).unwrap()))
    });
    // A throw's last frames: the ball a few cm from the lens fills the image, 16 sub-frames.
    let near = Scene {
        ball: Some(BallLook {
            centre_m: Vector3::new(0.0, 0.01, 0.048),
            velocity_m_s: Vector3::new(0.1, 1.0, -7.0),
            ..Default::default()
        }),
        blur_subframes: 16,
        ..scene.clone()
    };
    c.bench_function("render full frame 500x375, ball 5 cm from the lens", |b| {
        b.iter(|| black_box(render_window(black_box(&near), &backdrop, full, key()).unwrap()))
    });
}

fn throw(c: &mut Criterion) {
    let (world, catcher) = (WorldConfig::default(), CatcherConfig::default());
    let mut group = c.benchmark_group("throw");
    group.sample_size(10);
    group.bench_function("default throw (seed 1, index 0)", |b| {
        b.iter(|| black_box(run_throw(black_box(&world), &catcher, 1, 0).unwrap()))
    });
    // The flight alone: the same throw cut 1.0 s after the release (1.3 s simulated), just
    // before the ball comes within the handover distance of the hand (at 1.317 s).
    let mut flight = world.clone();
    flight.timing.max_after_release_s = 1.0;
    let cut = run_throw(&flight, &catcher, 1, 0).unwrap();
    assert!(cut.truth.iter().all(|t| !t.contact_phase), "the cut reaches the contact physics");
    group.bench_function("its flight: the first 1.3 s, before the contact physics", |b| {
        b.iter(|| black_box(run_throw(black_box(&flight), &catcher, 1, 0).unwrap()))
    });
    group.finish();
}

/// The contact physics alone: a ball thrown at 5 m/s onto the palm (facing up) while the
/// fingers close, stepped 0.5 ms at a time for 1 s of simulated time, as the rig steps it.
fn contact(c: &mut Criterion) {
    use host_sim::world::ball::{Ball, BallState, Flight};
    use host_sim::world::contact::{ContactConfig, ContactWorld, Materials};
    use host_sim::world::hand::{CLOSED_GOALS, OPEN_GOALS, SERVOS, ServoTarget, joint_angle_rad};
    use host_sim::world::throw::GRAVITY_M_S2;
    use nalgebra::{Isometry3, Translation3, UnitQuaternion};
    let config = ContactConfig::default();
    let materials = Materials {
        restitution_palm: config.restitution_palm,
        restitution_pads: config.restitution_pads,
        friction: config.friction,
    };
    let palm = Isometry3::from_parts(
        Translation3::new(0.0, 1.0, 0.0),
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), -core::f64::consts::FRAC_PI_2),
    );
    let ball = BallState { p: Vector3::new(0.0, 1.25, 0.0), v: Vector3::new(0.0, -5.0, 0.0) };
    let full_speed = 6.18;
    let close = CLOSED_GOALS.map(|g| ServoTarget {
        goal_rad: joint_angle_rad(f64::from(g)),
        speed_rad_s: full_speed,
        no_load_rad_s: full_speed,
    });
    let paper = Ball::paper(0.45);
    let world = || {
        ContactWorld::new(
            &config,
            &materials,
            &palm,
            &Vector3::zeros(),
            &Vector3::zeros(),
            &OPEN_GOALS.map(|g| joint_angle_rad(f64::from(g))),
            &[0.0; SERVOS],
            &ball,
            &Vector3::zeros(),
            Flight::new(GRAVITY_M_S2, paper.drag_factor_per_m(), ball),
            paper.radius_m,
            paper.mass_kg,
            0.01,
        )
        .unwrap()
    };
    let mut group = c.benchmark_group("contact");
    group.sample_size(10);
    group.bench_function("1 s of the contact phase (2000 steps of 0.5 ms)", |b| {
        b.iter(|| {
            let mut w = world();
            for _ in 0..2000 {
                black_box(w.step(0.0005, &palm, &close));
            }
            black_box(w.ball_state())
        })
    });
    group.finish();
}

criterion_group!(benches, frames, throw, contact);
criterion_main!(benches);
