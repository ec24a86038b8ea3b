use super::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

/// Angle between two vectors, degrees.
fn angle_deg(a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
    libm::acos((a.dot(b) / (a.norm() * b.norm())).clamp(-1.0, 1.0)).to_degrees()
}

fn assert_inside(d: &ThrowDistribution, throw: &Throw) {
    let (p, t) = (throw.release.p, throw.target);
    assert!(p.x.abs() <= d.release_lateral_m, "{p}");
    assert!((d.release_height_min_m..=d.release_height_max_m).contains(&p.y), "{p}");
    assert!((d.release_distance_min_m..=d.release_distance_max_m).contains(&p.z), "{p}");
    assert!((d.target_x_min_m..=d.target_x_max_m).contains(&t.x), "{t}");
    assert!((d.target_y_min_m..=d.target_y_max_m).contains(&t.y), "{t}");
    assert!((d.target_z_min_m..=d.target_z_max_m).contains(&t.z), "{t}");
    assert!((d.flight_time_min_s..=d.flight_time_max_s).contains(&throw.flight_s));
    let (c_w, spread) = (throw.ball.drag_coefficient, d.drag_coefficient * d.drag_spread);
    assert!((d.drag_coefficient - spread..=d.drag_coefficient + spread).contains(&c_w), "{c_w}");
    let rev_s = throw.spin.rad_s.norm() / (2.0 * core::f64::consts::PI);
    assert!((d.spin_min_rev_s - 1e-12..=d.spin_max_rev_s + 1e-12).contains(&rev_s), "{rev_s}");
    assert_eq!(throw.spin.decay_per_s, d.spin_decay_per_s);
    if rev_s > 1e-3 {
        // Backspin for this throw, worked out by hand: d × ŷ = (−d_z, 0, d_x) for the
        // path d = target − release, horizontal and square to it (+x for d along −z).
        let path = t - p;
        let backspin = Vector3::new(-path.z, 0.0, path.x);
        assert!(angle_deg(&throw.spin.rad_s, &backspin) <= d.spin_axis_cap_deg + 1e-9);
    }
    let w = throw.wind_m_s;
    assert!(w.y == 0.0 && (d.wind_min_m_s - 1e-12..=d.wind_max_m_s + 1e-12).contains(&w.norm()), "{w}");
    assert_eq!(
        throw.windup,
        Windup { duration_s: d.windup_s, radius_m: d.arm_length_m, follow_through_s: d.follow_through_s }
    );
}

#[test]
fn the_default_is_paper_like_and_valid() {
    let d = ThrowDistribution::default();
    assert_eq!(d.validate(), Ok(()));
    assert_eq!((d.release_distance_min_m, d.release_distance_max_m), (3.5, 5.0));
    assert_eq!((d.release_height_min_m, d.release_height_max_m), (1.5, 2.0));
    assert_eq!((d.flight_time_min_s, d.flight_time_max_s), (0.9, 1.3));
    assert_eq!((d.drag_coefficient, d.drag_spread), (0.45, 0.15));
    assert_eq!((d.spin_min_rev_s, d.spin_max_rev_s, d.wind_max_m_s), (0.0, 3.0, 0.0));
    assert_eq!((d.spin_axis_cap_deg, d.spin_decay_per_s), (60.0, 0.0));
    // The target box holds the hand's home position.
    let home = Vector3::new(0.0, 1.05, 0.887);
    assert!(d.target_x_min_m < home.x && home.x < d.target_x_max_m);
    assert!(d.target_y_min_m < home.y && home.y < d.target_y_max_m);
    assert!(d.target_z_min_m < home.z && home.z < d.target_z_max_m);
}

#[test]
fn draws_hit_their_target_on_time_with_every_parameter_in_its_range() {
    let windy = ThrowDistribution {
        wind_min_m_s: 0.5,
        wind_max_m_s: 1.0,
        spin_decay_per_s: 0.1,
        ..Default::default()
    };
    for (d, seed) in [(ThrowDistribution::default(), 11), (windy, 12)] {
        let mut rng = rng(seed);
        for _ in 0..25 {
            let throw = d.draw(&mut rng);
            assert_inside(&d, &throw);
            let arrival = throw.flight().advance_to(throw.flight_s);
            let miss = (arrival.p - throw.target).norm();
            assert!(miss < 1e-6, "missed by {miss} m: {throw:?}");
            // Toward the robot and upward, a few m/s.
            let v = throw.release.v;
            assert!(v.z < -2.0 && v.y > 0.0 && v.norm() < 10.0, "{v}");
        }
    }
}

#[test]
fn aiming_converges_at_the_corners_of_the_valid_ranges() {
    let base = ThrowDistribution::default();
    let corners = [
        // Heaviest drag, longest and farthest, strongest spin and wind.
        ThrowDistribution {
            drag_coefficient: 1.0,
            drag_spread: 1.0,
            flight_time_min_s: MAX_FLIGHT_TIME_S,
            flight_time_max_s: MAX_FLIGHT_TIME_S,
            release_distance_min_m: 8.0,
            release_distance_max_m: 8.0,
            spin_min_rev_s: MAX_SPIN_REV_S,
            spin_max_rev_s: MAX_SPIN_REV_S,
            spin_axis_cap_deg: 180.0,
            wind_min_m_s: MAX_WIND_M_S,
            wind_max_m_s: MAX_WIND_M_S,
            ..base
        },
        // Short and fast, heavy spin and wind.
        ThrowDistribution {
            flight_time_min_s: 0.3,
            flight_time_max_s: 0.3,
            spin_min_rev_s: MAX_SPIN_REV_S,
            spin_max_rev_s: MAX_SPIN_REV_S,
            wind_max_m_s: MAX_WIND_M_S,
            ..base
        },
        // No drag and no spin at all.
        ThrowDistribution { drag_coefficient: 0.0, spin_max_rev_s: 0.0, ..base },
    ];
    for (i, d) in corners.iter().enumerate() {
        assert_eq!(d.validate(), Ok(()), "corner {i}");
        let mut rng = rng(20 + i as u64);
        for _ in 0..6 {
            let throw = d.draw(&mut rng);
            assert_inside(d, &throw);
            let miss = (throw.flight().advance_to(throw.flight_s).p - throw.target).norm();
            assert!(miss < 1e-6, "corner {i} missed by {miss} m");
        }
    }
}

#[test]
fn the_spin_axis_is_uniform_on_its_cap_about_backspin() {
    // Uniform on a cap of half-angle ψ: cos ψ uniform in [cos ψ_max, 1], mean (1 + cos ψ_max)/2.
    let mut rng = rng(3);
    for cap_deg in [0.0, 60.0, 180.0] {
        let d = ThrowDistribution { spin_min_rev_s: 1.0, spin_axis_cap_deg: cap_deg, ..Default::default() };
        let n = 20_000;
        let (mut sum, mut lift_down, mut up) = (0.0, 0, 0.0);
        for _ in 0..n {
            let draw = d.sample(&mut rng);
            let path = draw.target - draw.release_p;
            let backspin = Vector3::new(-path.z, 0.0, path.x).normalize();
            let axis = draw.spin_rad_s.normalize();
            sum += axis.dot(&backspin);
            up += axis.y;
            // The lift at release (u ≈ the path's direction) points down?
            lift_down += usize::from(axis.cross(&path).y < -1e-12);
        }
        let expected = 0.5 * (1.0 + libm::cos(f64::to_radians(cap_deg)));
        assert!((sum / n as f64 - expected).abs() < 0.01, "cap {cap_deg}: {}", sum / n as f64);
        assert!((up / n as f64).abs() < 0.02, "no preference up or down: {}", up / n as f64);
        if cap_deg <= 90.0 {
            assert_eq!(lift_down, 0, "cap {cap_deg}");
        } else {
            assert!(lift_down > n / 10);
        }
    }
}

#[test]
fn a_sweep_of_one_parameter_leaves_the_other_draws_unchanged() {
    let a = ThrowDistribution::default();
    let b = ThrowDistribution { wind_max_m_s: 1.0, spin_max_rev_s: 2.0, drag_spread: 0.3, ..a };
    let (mut ra, mut rb) = (rng(9), rng(9));
    for _ in 0..50 {
        let (x, y) = (a.sample(&mut ra), b.sample(&mut rb));
        assert_eq!((x.release_p, x.target, x.flight_s), (y.release_p, y.target, y.flight_s));
        assert!((x.spin_rad_s.normalize() - y.spin_rad_s.normalize()).norm() < 1e-12);
        assert_eq!(x.wind_m_s, Vector3::zeros());
    }
    // The same seed gives the same throw.
    assert_eq!(a.draw(&mut rng(4)), a.draw(&mut rng(4)));
}

#[test]
fn every_field_is_a_parameter_by_name() {
    // The serialized keys are exactly the fields' names.
    let json = serde_json::to_value(ThrowDistribution::default()).unwrap();
    let keys: Vec<&str> = json.as_object().unwrap().keys().map(String::as_str).collect();
    let mut names = FIELDS.to_vec();
    let mut sorted = keys.clone();
    names.sort_unstable();
    sorted.sort_unstable();
    assert_eq!(sorted, names);
    for (i, name) in FIELDS.iter().enumerate() {
        let mut d = ThrowDistribution::default();
        let value = 1000.0 + i as f64;
        d.set(name, value).unwrap();
        let json = serde_json::to_value(d).unwrap();
        assert_eq!(json[*name].as_f64(), Some(value), "{name}");
        // Nothing else moved.
        let default = serde_json::to_value(ThrowDistribution::default()).unwrap();
        assert_eq!(FIELDS.iter().filter(|n| json[**n] != default[**n]).count(), 1, "{name}");
    }
    let mut d = ThrowDistribution::default();
    d.set("spin_rev_s", 2.5).unwrap();
    d.set("wind_m_s", 0.8).unwrap();
    assert_eq!((d.spin_min_rev_s, d.spin_max_rev_s, d.wind_min_m_s, d.wind_max_m_s), (2.5, 2.5, 0.8, 0.8));
    assert_eq!(d.validate(), Ok(()));
    for (range, min, max) in RANGES {
        assert!(FIELDS.contains(min) && FIELDS.contains(max), "{range}");
    }
}

#[test]
fn an_unknown_name_is_an_error_that_lists_the_names() {
    let mut d = ThrowDistribution::default();
    let e = d.set("spin_max_rpm", 100.0).unwrap_err();
    assert_eq!(e, ThrowDistributionError::UnknownParameter { name: "spin_max_rpm".into() });
    let message = e.to_string();
    assert!(message.contains("`spin_max_rpm`"), "{message}");
    for name in FIELDS.iter().chain(RANGES.iter().map(|(name, _, _)| name)) {
        assert!(message.contains(name), "{message} lacks {name}");
    }
    assert_eq!(d, ThrowDistribution::default());
}

#[test]
fn bad_values_are_errors_naming_the_field() {
    let cases: [(&str, f64, &str); 20] = [
        ("spin_max_rev_s", f64::NAN, "spin_max_rev_s"),
        ("windup_s", f64::INFINITY, "windup_s"),
        ("release_distance_max_m", 3.0, "release_distance_max_m"),
        ("flight_time_max_s", 0.5, "flight_time_max_s"),
        ("target_y_max_m", 0.5, "target_y_max_m"),
        ("wind_max_m_s", -1.0, "wind_max_m_s"),
        ("release_distance_m", 1.0, "release_distance_min_m"),
        ("release_height_m", -0.1, "release_height_min_m"),
        ("release_lateral_m", -0.1, "release_lateral_m"),
        ("flight_time_s", 0.0, "flight_time_min_s"),
        ("flight_time_s", 3.5, "flight_time_max_s"),
        ("drag_coefficient", -0.1, "drag_coefficient"),
        ("drag_spread", 1.5, "drag_spread"),
        ("spin_rev_s", -1.0, "spin_min_rev_s"),
        ("spin_rev_s", 25.0, "spin_max_rev_s"),
        ("spin_axis_cap_deg", 190.0, "spin_axis_cap_deg"),
        ("spin_decay_per_s", -0.5, "spin_decay_per_s"),
        ("wind_m_s", -1.0, "wind_min_m_s"),
        ("wind_m_s", 12.0, "wind_max_m_s"),
        ("arm_length_m", 0.0, "arm_length_m"),
    ];
    for (name, value, field) in cases {
        let mut d = ThrowDistribution::default();
        d.set(name, value).unwrap();
        match d.validate() {
            Err(ThrowDistributionError::Invalid { field: f, .. }) => {
                assert_eq!(f, field, "{name} = {value}")
            }
            other => panic!("{name} = {value}: {other:?}"),
        }
        assert!(d.validate().unwrap_err().to_string().contains(field));
        // Drawing from it still does not panic.
        let _ = d.draw(&mut rng(1));
    }
}

#[test]
fn files_name_only_known_fields_and_default_the_rest() {
    let d: ThrowDistribution = toml::from_str("spin_max_rev_s = 1.5\nwind_max_m_s = 0.5\n").unwrap();
    assert_eq!(d, ThrowDistribution { spin_max_rev_s: 1.5, wind_max_m_s: 0.5, ..Default::default() });
    assert!(toml::from_str::<ThrowDistribution>("spin_max_rpm = 1.5\n").is_err());
    let text = toml::to_string(&ThrowDistribution::default()).unwrap();
    assert_eq!(toml::from_str::<ThrowDistribution>(&text).unwrap(), ThrowDistribution::default());
}
