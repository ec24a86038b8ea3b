use super::*;

const G: Vector3<f64> = Vector3::new(0.0, -9.81, 0.0);

fn throw() -> BallState {
    BallState { p: Vector3::new(0.1, 1.7, 4.5), v: Vector3::new(-0.1, 3.6, -3.4) }
}

/// 2 rev/s about +x: backspin for a ball flying toward −z (ω × (−z) = +y).
fn backspin() -> Spin {
    Spin { rad_s: Vector3::new(4.0 * core::f64::consts::PI, 0.0, 0.0), decay_per_s: 0.0 }
}

#[test]
fn without_drag_the_flight_is_the_closed_form_parabola() {
    let x0 = throw();
    let mut flight = Flight::new(G, 0.0, x0);
    for i in 1..=120 {
        let t = i as f64 * 0.0093;
        let x = flight.advance_to(t);
        let p = x0.p + x0.v * t + G * (0.5 * t * t);
        assert!((x.p - p).norm() < 1e-12, "t = {t}: {}", (x.p - p).norm());
        assert!((x.v - (x0.v + G * t)).norm() < 1e-12);
    }
    assert_eq!(flight.t_s(), 120.0 * 0.0093);
}

#[test]
fn steps_land_exactly_on_the_requested_times_and_never_go_back() {
    let mut flight = Flight::new(G, 0.043, throw());
    let at = flight.advance_to(0.50005);
    assert_eq!(flight.t_s(), 0.50005);
    assert_eq!(flight.advance_to(0.2), at);
    assert_eq!(flight.t_s(), 0.50005);
    // Stopping on the way changes nothing beyond rounding.
    let mut direct = Flight::new(G, 0.043, throw());
    let mut stops = Flight::new(G, 0.043, throw());
    for t in [0.1, 0.33, 0.7777] {
        stops.advance_to(t);
    }
    assert!((direct.advance_to(1.0).p - stops.advance_to(1.0).p).norm() < 1e-12);
}

#[test]
fn drag_converges_under_step_refinement_and_matters() {
    // Steps of 0.1 ms against steps of 0.01 ms (one per stop): RK4's error ∝ h⁴ is
    // far below the metre's 1e-10, what is left is rounding.
    let k = Ball::paper(0.45).drag_factor_per_m();
    let coarse = Flight::new(G, k, throw()).advance_to(1.1);
    let mut fine = Flight::new(G, k, throw());
    for i in 1..=110_000 {
        fine.advance_to(i as f64 * 1e-5);
    }
    let fine = fine.advance_to(1.1);
    assert!((coarse.p - fine.p).norm() < 1e-10, "{}", (coarse.p - fine.p).norm());
    let free = Flight::new(G, 0.0, throw()).advance_to(1.1);
    assert!((free.p - coarse.p).norm() > 0.03, "drag moves the ball {} m", (free.p - coarse.p).norm());
}

#[test]
fn a_dropped_ball_reaches_terminal_speed() {
    let k = Ball::paper(0.45).drag_factor_per_m();
    let mut flight = Flight::new(G, k, BallState { p: Vector3::zeros(), v: Vector3::zeros() });
    let v = flight.advance_to(20.0).v;
    let terminal = libm::sqrt(9.81 / k);
    assert!((v.norm() - terminal).abs() < 1e-6 && v.y < 0.0, "{} vs {terminal}", v.norm());
}

#[test]
fn paper_drag_factor() {
    // docs/design.md §4: k ≈ 0.043 1/m for c_w = 0.45 in the radius form.
    assert!((Ball::paper(0.45).drag_factor_per_m() - 0.0430).abs() < 5e-4);
}

/// The drag-only model as it was before spin and wind, verbatim.
fn drag_only_rk4(k: f64, x0: BallState, t_end: f64) -> BallState {
    let acceleration = |v: &Vector3<f64>| {
        let speed = libm::sqrt(v.x * v.x + v.y * v.y + v.z * v.z);
        G - v * (k * speed)
    };
    let steps = libm::ceil(t_end / MAX_STEP_S);
    let h = t_end / steps;
    let mut x = x0;
    for _ in 0..steps as u64 {
        let (p1, v1) = (x.v, acceleration(&x.v));
        let (p2, v2) = {
            let v = x.v + v1 * (0.5 * h);
            (v, acceleration(&v))
        };
        let (p3, v3) = {
            let v = x.v + v2 * (0.5 * h);
            (v, acceleration(&v))
        };
        let (p4, v4) = {
            let v = x.v + v3 * h;
            (v, acceleration(&v))
        };
        x = BallState {
            p: x.p + (p1 + p2 * 2.0 + p3 * 2.0 + p4) * (h / 6.0),
            v: x.v + (v1 + v2 * 2.0 + v3 * 2.0 + v4) * (h / 6.0),
        };
    }
    x
}

#[test]
fn without_spin_and_wind_the_flight_is_the_old_drag_only_one_bit_for_bit() {
    let ball = Ball::paper(0.41);
    let k = ball.drag_factor_per_m();
    for t_end in [0.3, 1.1, 1.2345] {
        let old = drag_only_rk4(k, throw(), t_end);
        let plain = Flight::new(G, k, throw()).advance_to(t_end);
        let still = Flight::new(G, k, throw())
            .with_wind(Vector3::zeros())
            .with_spin(&ball, Spin { rad_s: Vector3::zeros(), decay_per_s: 0.3 })
            .advance_to(t_end);
        for x in [plain, still] {
            for i in 0..3 {
                assert_eq!(x.p[i].to_bits(), old.p[i].to_bits(), "t {t_end} p[{i}]");
                assert_eq!(x.v[i].to_bits(), old.v[i].to_bits(), "t {t_end} v[{i}]");
            }
        }
    }
}

#[test]
fn magnus_lift_has_the_hand_calculated_direction_and_size() {
    // Ball flying at 5 m/s toward −z, spinning at 2 rev/s about (cos 30°, sin 30°, 0).
    // By hand: S = rω/‖u‖ = 0.035·4π/5 = 0.087965, C_L = 1/(2 + 1/S) = 0.074804,
    // ρA/(2m) = 1.293·π·0.035²/0.052 = 0.095693 1/m, ‖a_M‖ = 0.095693·0.074804·25
    // = 0.178957 m/s²; ω̂ × û = (cos 30°, sin 30°, 0) × (0, 0, −1) = (−sin 30°, cos 30°, 0).
    let ball = Ball::paper(0.45);
    let omega = 4.0 * core::f64::consts::PI;
    let (s30, c30) = (0.5, libm::sqrt(3.0) / 2.0);
    let spin = Vector3::new(c30, s30, 0.0) * omega;
    let u = Vector3::new(0.0, 0.0, -5.0);
    let a = ball.magnus_acceleration(&spin, &u);
    let expected = Vector3::new(-s30, c30, 0.0) * 0.178957;
    assert!((a - expected).norm() < 2e-6, "{a} vs {expected}");
    assert!((lift_coefficient(0.087965) - 0.074804).abs() < 1e-6);
    // In a flight the lift adds to gravity and drag, on the air-relative velocity:
    // the same u from v = (1, 0, −5) in a wind of (1, 0, 0).
    let k = ball.drag_factor_per_m();
    let flight = Flight::new(G, k, throw())
        .with_wind(Vector3::new(1.0, 0.0, 0.0))
        .with_spin(&ball, Spin { rad_s: spin, decay_per_s: 0.0 });
    let total = flight.acceleration(&Vector3::new(1.0, 0.0, -5.0), &spin);
    let drag = Vector3::new(0.0, 0.0, 5.0 * 5.0 * k);
    assert!((total - (G + drag + expected)).norm() < 2e-6, "{total}");
    // No lift without spin or without airspeed.
    assert_eq!(ball.magnus_acceleration(&Vector3::zeros(), &u), Vector3::zeros());
    assert_eq!(ball.magnus_acceleration(&spin, &Vector3::zeros()), Vector3::zeros());
}

#[test]
fn backspin_makes_the_ball_land_higher_and_topspin_lower() {
    let ball = Ball::paper(0.45);
    let k = ball.drag_factor_per_m();
    let t = 1.1;
    let none = Flight::new(G, k, throw()).advance_to(t);
    let back = Flight::new(G, k, throw()).with_spin(&ball, backspin()).advance_to(t);
    let top = Spin { rad_s: -backspin().rad_s, ..backspin() };
    let top = Flight::new(G, k, throw()).with_spin(&ball, top).advance_to(t);
    // Lift ≈ 0.1·C_L·v² ≈ 0.1–0.2 m/s² up over 1.1 s: a few cm, well under 0.2 m.
    let rise = back.p.y - none.p.y;
    assert!(rise > 0.03 && rise < 0.2, "backspin raises the ball by {rise} m");
    let drop = none.p.y - top.p.y;
    assert!(drop > 0.03 && drop < 0.2, "topspin lowers it by {drop} m");
    // A decaying spin lifts less than a constant one, and more than none.
    let decaying = Spin { decay_per_s: 2.0, ..backspin() };
    let decaying = Flight::new(G, k, throw()).with_spin(&ball, decaying).advance_to(t);
    assert!(decaying.p.y > none.p.y + 0.005 && decaying.p.y < back.p.y - 0.005);
}

#[test]
fn spin_and_wind_converge_under_step_halving() {
    let ball = Ball::paper(0.5);
    let spin = Spin { rad_s: Vector3::new(15.0, 6.0, -3.0), decay_per_s: 0.7 };
    let flight = Flight::new(G, ball.drag_factor_per_m(), throw())
        .with_spin(&ball, spin)
        .with_wind(Vector3::new(0.6, 0.0, -0.8));
    let t_end = 1.3;
    let mut coarse = flight; // Flight is Copy: an independent flight.
    let coarse = coarse.advance_to(t_end);
    // Stops every half step force steps of MAX_STEP_S / 2.
    let mut fine = flight;
    let stops = libm::ceil(t_end / (0.5 * MAX_STEP_S)) as u64;
    for i in 1..=stops {
        fine.advance_to(t_end * i as f64 / stops as f64);
    }
    let change = (coarse.p - fine.state().p).norm();
    assert!(change < 1e-9, "halving the step moves the ball {change} m");
    assert!((coarse.v - fine.state().v).norm() < 1e-9);
}

#[test]
fn a_ball_at_rest_in_wind_is_pushed_along_the_wind_by_air_relative_drag() {
    let ball = Ball::paper(0.45);
    let k = ball.drag_factor_per_m();
    let wind = Vector3::new(0.8, 0.0, -0.6);
    let rest = BallState { p: Vector3::zeros(), v: Vector3::zeros() };
    // At rest, u = −w: drag k‖w‖w pushes along the wind, k·1² ≈ 0.043 m/s² (over one
    // step the fall adds only ~1e-6 to ‖u‖).
    let dt = MAX_STEP_S;
    let v = Flight::new(G, k, rest).with_wind(wind).advance_to(dt).v;
    let horizontal = Vector3::new(v.x, 0.0, v.z) / dt;
    assert!((horizontal - wind * k).norm() < 1e-5 * k, "{horizontal} vs {}", wind * k);
    // Long after, it falls at terminal speed and drifts with the wind.
    let v = Flight::new(G, k, rest).with_wind(wind).advance_to(40.0).v;
    assert!((Vector3::new(v.x, 0.0, v.z) - wind).norm() < 1e-6, "{v}");
    assert!((v.y + libm::sqrt(9.81 / k)).abs() < 1e-6);
}

#[test]
fn spin_decays_exponentially() {
    let spin = Spin { rad_s: Vector3::new(3.0, -4.0, 0.0), decay_per_s: 0.5 };
    assert_eq!(spin.at(0.0), spin.rad_s);
    assert!((spin.at(2.0) - spin.rad_s * 0.36787944117144233).norm() < 1e-15);
    assert_eq!(backspin().at(5.0), backspin().rad_s);
}
