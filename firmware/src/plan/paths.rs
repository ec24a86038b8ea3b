//! The two fixed pieces of the hand's motion (paper Sec. IV-A and IV-C): the initial
//! baseline, which gives the camera the parallax for the first estimate, and the
//! catching path, which closes the hand early and brings it to rest along the ball's path.

use nalgebra::{Unit, Vector3};

use super::{PlanError, QuinticPath, State};

/// The baseline: a rest-to-rest quintic (the minimum-jerk line) of `length_m` in
/// `duration_s` from `start`, horizontal and perpendicular to the line of sight `sight`
/// (world; gravity along −y), so the ball's rays sweep the widest angle. A vertical line
/// of sight falls back to world x (the track).
pub fn baseline(
    start: &Vector3<f64>,
    sight: &Vector3<f64>,
    length_m: f64,
    duration_s: f64,
) -> Result<QuinticPath, PlanError> {
    let across = sight.cross(&Vector3::y());
    let direction = Unit::try_new(across, 1e-9).map_or(Vector3::x(), |d| d.into_inner());
    let at_rest = |p| State { p, v: Vector3::zeros(), a: Vector3::zeros() };
    QuinticPath::new(&at_rest(*start), &at_rest(start + direction * length_m), duration_s)
}

/// What to do at the catch.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CatchPath {
    /// When to command the fingers closed: the contact time less the hand's closing time.
    pub close_at_s: f64,
    /// From contact on: along the hand's arrival velocity to rest.
    pub follow: QuinticPath,
}

/// The catching path for contact at `contact_s` at `position` with hand velocity
/// `velocity`: the fingers are commanded `closing_s` early; after contact the hand keeps
/// moving along the ball's path and decelerates to rest in `stop_s`, covering v·T/2 (the
/// distance of a uniform deceleration, so the velocity never reverses).
pub fn catch_path(
    contact_s: f64,
    position: &Vector3<f64>,
    velocity: &Vector3<f64>,
    closing_s: f64,
    stop_s: f64,
) -> Result<CatchPath, PlanError> {
    let contact = State { p: *position, v: *velocity, a: Vector3::zeros() };
    let rest = State { p: position + velocity * (0.5 * stop_s), v: Vector3::zeros(), a: Vector3::zeros() };
    Ok(CatchPath { close_at_s: contact_s - closing_s, follow: QuinticPath::new(&contact, &rest, stop_s)? })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_baseline_is_a_rest_to_rest_line_across_the_line_of_sight() {
        let start = Vector3::new(0.0, 1.05, 0.89);
        let sight = Vector3::new(0.1, 0.6, 3.5);
        let path = baseline(&start, &sight, 0.30, 0.35).unwrap();
        let end = path.at(0.35);
        assert!(((end.p - start).norm() - 0.30).abs() < 1e-12);
        assert!((end.p - start).dot(&sight).abs() < 1e-12 && (end.p - start).y.abs() < 1e-12);
        for t in [0.0, 0.35] {
            let s = path.at(t);
            assert!(s.v.norm() < 1e-12 && s.a.norm() < 1e-9);
        }
        // Straight: every point on the line.
        let d = (end.p - start).normalize();
        for k in 0..=10 {
            let p = path.at(0.035 * f64::from(k)).p - start;
            assert!((p - d * p.dot(&d)).norm() < 1e-12);
        }
        // Looking straight up: along the track.
        let up = baseline(&start, &Vector3::y(), 0.3, 0.35).unwrap();
        assert!((up.at(0.35).p - start - Vector3::x() * 0.3).norm() < 1e-12);
    }

    #[test]
    fn the_catch_closes_early_follows_the_ball_and_stops() {
        let (p, v) = (Vector3::new(0.1, 1.0, 0.9), Vector3::new(-0.3, -0.8, -1.1));
        let c = catch_path(1.2, &p, &v, 0.25, 0.3).unwrap();
        assert!((c.close_at_s - 0.95).abs() < 1e-12);
        let start = c.follow.at(0.0);
        assert!((start.p - p).norm() < 1e-12 && (start.v - v).norm() < 1e-12 && start.a.norm() < 1e-12);
        let end = c.follow.at(0.3);
        assert!(end.v.norm() < 1e-9 && end.a.norm() < 1e-9);
        // Along the ball's path and never backwards.
        for k in 0..=30 {
            let s = c.follow.at(0.01 * f64::from(k));
            assert!(s.v.dot(&v) >= -1e-12, "reverses at {k}");
            assert!(((s.p - p).cross(&v)).norm() < 1e-12);
        }
    }
}
