use core::f64::consts::FRAC_PI_2;

use super::*;
use crate::world::ball::Ball;
use crate::world::hand::{CLOSED_GOALS, OPEN_GOALS, joint_angle_rad};
use crate::world::throw::GRAVITY_M_S2;

const DT: f64 = 0.0005;
const R: f64 = 0.035;

/// Exact materials: no spread.
fn materials() -> Materials {
    let c = ContactConfig::default();
    Materials {
        restitution_palm: c.restitution_palm,
        restitution_pads: c.restitution_pads,
        friction: c.friction,
    }
}

/// The palm facing up (z_c = world y) with its centre at (0, 1, 0).
fn palm_up() -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(0.0, 1.0, 0.0),
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), -FRAC_PI_2),
    )
}

fn targets(goals: &[u16; SERVOS]) -> [ServoTarget; SERVOS] {
    let full = 6.18;
    goals.map(|g| ServoTarget {
        goal_rad: joint_angle_rad(f64::from(g)),
        speed_rad_s: full,
        no_load_rad_s: full,
    })
}

/// A world with the hand at `palm`, its joints at `goals`, the ball at `p_in_palm`
/// (palm frame) and at rest relative to the world; no air.
fn world(palm: &Isometry3<f64>, goals: &[u16; SERVOS], p_in_palm: Vector3<f64>) -> ContactWorld {
    thrown(palm, goals, p_in_palm, Vector3::zeros())
}

/// [`world`] with the ball moving at `v_in_palm` (palm frame).
fn thrown(
    palm: &Isometry3<f64>,
    goals: &[u16; SERVOS],
    p_in_palm: Vector3<f64>,
    v_in_palm: Vector3<f64>,
) -> ContactWorld {
    let ball = BallState { p: (palm * Point3::from(p_in_palm)).coords, v: palm.rotation * v_in_palm };
    let angles = goals.map(|g| joint_angle_rad(f64::from(g)));
    let flight = Flight::new(GRAVITY_M_S2, 0.0, ball);
    let paper = Ball::paper(0.45);
    ContactWorld::new(
        &ContactConfig::default(),
        &materials(),
        palm,
        &Vector3::zeros(),
        &Vector3::zeros(),
        &angles,
        &[0.0; SERVOS],
        &ball,
        &Vector3::zeros(),
        flight,
        paper.radius_m,
        paper.mass_kg,
        0.01,
    )
    .unwrap()
}

#[test]
fn a_ball_dropped_20_cm_onto_the_open_palm_bounces_to_e_squared_h() {
    let palm = palm_up();
    let h = 0.20;
    let mut w = world(&palm, &OPEN_GOALS, Vector3::new(0.0, 0.0, 0.005 + R + h));
    let rest_y = 1.0 + 0.005 + R;
    let (mut bounced, mut peak) = (false, f64::MIN);
    for _ in 0..1600 {
        w.step(DT, &palm, &targets(&OPEN_GOALS));
        let b = w.ball_state();
        bounced |= b.v.y > 0.0;
        if bounced {
            peak = peak.max(b.p.y - rest_y);
        }
        if bounced && b.v.y < 0.0 {
            break;
        }
    }
    let e = materials().restitution_palm;
    let expected = e * e * h;
    assert!((peak - expected).abs() <= 0.05 * expected, "bounced to {peak:.4} m, e² h = {expected:.4} m");
}

#[test]
fn a_finger_closing_on_a_ball_stalls_with_the_ball_held_and_the_load_at_the_limit() {
    let palm = palm_up();
    let start = Vector3::new(0.0, 0.0, 0.005 + R);
    let mut w = world(&palm, &OPEN_GOALS, start);
    // Every flexion told to curl 100 units (29°) past the closed goal, into the ball: far
    // past the compliance slope.
    let deep: [u16; SERVOS] = core::array::from_fn(|i| match (i % 4, i < 8) {
        (0, _) => CLOSED_GOALS[i],
        (_, true) => CLOSED_GOALS[i] + 100,
        (_, false) => CLOSED_GOALS[i] - 100,
    });
    // Not ejected: from the moment it is caged it stays caged, and near where it lay.
    let mut caged = false;
    for k in 0..1200 {
        let report = w.step(DT, &palm, &targets(&deep));
        assert!(!caged || report.in_cage, "ejected at step {k}: {report:?}");
        caged |= report.in_cage;
    }
    let report = w.step(DT, &palm, &targets(&deep));
    let ball = palm.inverse_transform_point(&Point3::from(w.ball_state().p)).coords;
    assert!((ball - start).norm() < 0.02, "the ball moved to {ball:?}");
    assert!(report.in_cage && report.near_bodies >= 3, "{report:?}");
    // Stalled on the ball far short of their goals, a finger's joints push at the stall
    // torque, and read it back as a full Present Load.
    let angles = w.joint_angles_rad();
    let torques = w.joint_torques_n_m();
    for f in 0..FINGERS {
        let stalled: Vec<usize> = (4 * f + 1..4 * f + 4)
            .filter(|&i| (angles[i] - joint_angle_rad(f64::from(deep[i]))).abs() > COMPLIANCE_SLOPE_RAD)
            .collect();
        assert!(!stalled.is_empty(), "finger {f} reached its goals: no stall");
        for i in stalled {
            let load = crate::world::hand::present_load(torques[i]);
            // Within 5 % of the limit: a joint still creeping along the ball loses a
            // little to the torque–speed line.
            assert!(load & 1023 >= 972, "servo {i}: load {load}, torque {}", torques[i]);
            // Toward higher positions on fingers 0–1, lower (bit 10, clockwise) on 2–3.
            assert_eq!(load & 1024 != 0, f >= 2, "servo {i}: load {load}");
        }
    }
}

#[test]
fn a_ball_in_the_closed_hand_stays_there_turned_palm_down_and_shaken_at_10_m_s2() {
    let start = Vector3::new(0.0, 0.0, 0.005 + R);
    let mut palm = palm_up();
    let mut w = world(&palm, &OPEN_GOALS, start);
    for _ in 0..1200 {
        w.step(DT, &palm, &targets(&CLOSED_GOALS));
    }
    // Turn palm-down in 0.5 s, then shake ±10 m/s² (0.1 s each way) along world x and y
    // for 2 s.
    let turn = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), core::f64::consts::PI / 1000.0);
    let mut v = Vector3::zeros();
    for k in 0..5000 {
        if k < 1000 {
            palm = Isometry3::from_parts(palm.translation, turn * palm.rotation);
        } else {
            let t = (k - 1000) as f64 * DT;
            let sign = if (t / 0.1) as u64 % 4 < 1 || (t / 0.1) as u64 % 4 == 3 { 1.0 } else { -1.0 };
            let axis = if ((t / 0.4) as u64).is_multiple_of(2) { Vector3::x() } else { Vector3::y() };
            v += axis * (10.0 * sign * DT);
            palm.translation.vector += v * DT;
        }
        let report = w.step(DT, &palm, &targets(&CLOSED_GOALS));
        assert!(report.in_cage, "the ball left the cage at step {k}: {report:?}");
    }
    let ball = palm.inverse_transform_point(&Point3::from(w.ball_state().p)).coords;
    assert!(ball.z > 0.005 && ball.norm() < 0.1, "ball at {ball:?} in the palm frame");
}

/// A ball thrown at 6 m/s straight at the palm's centre from 25 cm, the fingers held at
/// `goals` for 0.4 s, as the judge reads it (the hand at rest: no check move is due
/// unless it is enclosed).
fn judged_throw_at(goals: &[u16; SERVOS]) -> crate::world::judge::Verdict {
    use crate::world::judge::{JudgeConfig, TruthSample, judge};
    let palm = palm_up();
    let mut w = thrown(&palm, goals, Vector3::new(0.0, 0.0, 0.25), Vector3::new(0.0, 0.0, -6.0));
    let targets = targets(goals);
    let samples: Vec<TruthSample> = (0..800)
        .map(|k| {
            let r = w.step(DT, &palm, &targets);
            let ball = w.ball_state();
            TruthSample {
                t_s: (k + 1) as f64 * DT,
                ball_p: ball.p,
                ball_v: ball.v,
                palm,
                palm_v: Vector3::zeros(),
                closure: 0.0,
                touches: r.touches,
                in_cage: r.in_cage,
                near_bodies: r.near_bodies,
                impulse_n_s: r.impulse_n_s,
                finger_load: 0.0,
                check_move: false,
                contact_phase: true,
            }
        })
        .collect();
    judge(&JudgeConfig::default(), &samples).unwrap()
}

#[test]
fn a_6_m_s_throw_into_a_hand_closed_too_early_is_blocked() {
    let v = judged_throw_at(&CLOSED_GOALS);
    assert_eq!(v.miss, Some(crate::world::judge::MissCause::Blocked), "{v:?}");
    assert_eq!(v.contact.map(|c| c.body), Some(Body::Finger));
}

#[test]
fn a_throw_into_a_hand_that_never_closes_bounces_out() {
    let v = judged_throw_at(&OPEN_GOALS);
    assert!(v.intercepted, "{v:?}");
    let contact = v.contact.expect("a contact");
    // Met square on, at 6 m/s plus what gravity adds over the fall to the plate.
    let fall = 0.25 - 0.005 - R;
    let expected = (36.0 + 2.0 * GRAVITY_M_S2.norm() * fall).sqrt();
    assert!((contact.normal_speed_m_s - expected).abs() < 0.01 * expected, "{contact:?}");
    assert!(contact.tangential_speed_m_s < 1e-6, "{contact:?}");
    assert_eq!(v.miss, Some(crate::world::judge::MissCause::BouncedOut), "{v:?}");
}
