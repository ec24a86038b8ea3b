//! The judge: was a simulated throw intercepted and caught? Decided from ground truth
//! only (DESIGN.md §6), never from what the firmware believed.
//!
//! The palm frame is the camera frame C (DESIGN.md §2): origin at the palm centre, z_c the
//! palm normal pointing out of the hand toward the ball, x_c/y_c spanning the palm plane.
//! With q = palm⁻¹ · p_ball the ball centre in that frame and v_rel = v_ball − v_palm:
//!
//! - *contact*: the first time q_z goes from > 0 to ≤ 0 (front to behind, relative motion)
//!   with |q_x|, |q_y| ≤ side / 2 (the ball centre crosses the palm square);
//! - *facing angle*: ∠(z_c, −v_rel), the palm normal against the direction the ball comes
//!   from relative to the palm;
//! - *intercepted*: a contact with facing angle ≤ [`JudgeConfig::max_facing_angle_deg`];
//! - *caught*: intercepted, ‖v_rel‖ ≤ [`JudgeConfig::max_contact_speed_m_s`] at contact, and
//!   closure ≥ [`JudgeConfig::min_closure`] at contact + [`JudgeConfig::closure_window_s`]
//!   (else the ball rebounds).
//!
//! Between samples everything is interpolated linearly (exact for linear relative motion
//! and a non-rotating palm; with the fine sampling the world uses, the error of a turning
//! palm is far below a millimetre).

use std::fmt;

use firmware::config::ConfigError;
use nalgebra::{Isometry3, Point3, Vector2, Vector3};
use serde::{Deserialize, Serialize};

/// The judge's thresholds; defaults are DESIGN.md §6's. Read from a `[judge]` section:
/// every field optional, unknown fields rejected.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct JudgeConfig {
    /// Side of the palm square centred on the palm centre, m.
    pub palm_side_m: f64,
    /// Largest angle between the palm normal and the ball's approach direction, °.
    pub max_facing_angle_deg: f64,
    /// Largest relative speed at contact that the hand can hold, m/s.
    pub max_contact_speed_m_s: f64,
    /// Closure (0 open … 1 closed) the fingers need by the deadline.
    pub min_closure: f64,
    /// Time from contact to the deadline for the closure, s.
    pub closure_window_s: f64,
    /// A ball that never came this close to the palm centre is [`MissCause::FarAway`], else
    /// [`MissCause::WrongPlace`], m.
    pub near_miss_m: f64,
}

impl Default for JudgeConfig {
    fn default() -> Self {
        Self {
            palm_side_m: 0.10,
            max_facing_angle_deg: 45.0,
            max_contact_speed_m_s: 3.0,
            min_closure: 0.7,
            closure_window_s: 0.040,
            near_miss_m: 0.3,
        }
    }
}

impl JudgeConfig {
    /// Checks every field; the first violation is returned, named `judge.<field>`.
    pub fn validate(&self) -> Result<(), ConfigError> {
        const POS: &str = "must be finite and > 0";
        let check =
            |ok: bool, field, requirement| if ok { Ok(()) } else { Err(ConfigError { field, requirement }) };
        let positive = |x: f64| x.is_finite() && x > 0.0;
        check(positive(self.palm_side_m), "judge.palm_side_m", POS)?;
        check(
            positive(self.max_facing_angle_deg) && self.max_facing_angle_deg <= 180.0,
            "judge.max_facing_angle_deg",
            "must be in (0, 180] °",
        )?;
        check(positive(self.max_contact_speed_m_s), "judge.max_contact_speed_m_s", POS)?;
        check((0.0..=1.0).contains(&self.min_closure), "judge.min_closure", "must be in [0, 1]")?;
        check(
            self.closure_window_s.is_finite() && self.closure_window_s >= 0.0,
            "judge.closure_window_s",
            "must be finite and >= 0",
        )?;
        check(positive(self.near_miss_m), "judge.near_miss_m", POS)
    }
}

/// The true state of ball, palm and fingers at one instant (world frame).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TruthSample {
    /// Time, s; strictly increasing along the record.
    pub t_s: f64,
    /// Ball centre, m.
    pub ball_p: Vector3<f64>,
    /// Ball velocity, m/s.
    pub ball_v: Vector3<f64>,
    /// Palm (= camera) pose: maps palm coordinates to world.
    pub palm: Isometry3<f64>,
    /// Velocity of the palm centre, m/s.
    pub palm_v: Vector3<f64>,
    /// Closure of the fingers, 0 open … 1 closed (e.g. the least-closed finger's).
    pub closure: f64,
}

/// The ball centre crossing the palm square from the front.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Contact {
    /// When, s (interpolated between samples).
    pub t_s: f64,
    /// Where, in the palm plane (x_c, y_c), m.
    pub point_in_palm: Vector2<f64>,
    /// ‖v_ball − v_palm‖, m/s.
    pub relative_speed_m_s: f64,
    /// ∠(z_c, −(v_ball − v_palm)), °: 0 is head-on.
    pub facing_angle_deg: f64,
}

/// Why a throw was not caught, as far as ground truth tells.
///
/// Only causes visible in the truth are here. The campaign adds those the firmware reports
/// (ball never seen, track lost, out of reach) by wrapping this enum, e.g.
/// `enum Miss { Judge(MissCause), NeverSeen, LostTrack, OutOfReach }`, rather than by
/// adding variants here; [`MissCause::name`] gives stable names for reports.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MissCause {
    /// The ball never came within [`JudgeConfig::near_miss_m`] of the palm centre.
    FarAway,
    /// Near the hand, but its centre never crossed the palm square from the front.
    WrongPlace,
    /// It crossed the palm square, but the palm did not face it (typically the hand was
    /// late, still turning).
    NotFacing,
    /// Intercepted, but too fast relative to the palm: it rebounds.
    TooHard,
    /// Intercepted, but the fingers were not closed enough by the deadline.
    HandTooSlow,
}

impl MissCause {
    /// Every cause, in the order of the enum.
    pub const ALL: [Self; 5] =
        [Self::FarAway, Self::WrongPlace, Self::NotFacing, Self::TooHard, Self::HandTooSlow];

    /// A stable snake_case name, as serialized.
    pub fn name(self) -> &'static str {
        match self {
            Self::FarAway => "far_away",
            Self::WrongPlace => "wrong_place",
            Self::NotFacing => "not_facing",
            Self::TooHard => "too_hard",
            Self::HandTooSlow => "hand_too_slow",
        }
    }
}

impl fmt::Display for MissCause {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The judge's decision on one throw.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Verdict {
    /// The ball crossed the palm square while the palm faced it.
    pub intercepted: bool,
    /// Intercepted, soft enough, and held by the fingers in time.
    pub caught: bool,
    /// The first crossing of the palm square from the front, facing or not.
    pub contact: Option<Contact>,
    /// Closure at contact + window; `None` without contact or if the record ends earlier.
    pub closure_at_deadline: Option<f64>,
    /// Least distance between ball centre and palm centre over the whole record, m.
    pub closest_approach_m: f64,
    /// Why it was not caught; `None` iff caught.
    pub miss: Option<MissCause>,
}

/// A record the judge cannot decide on.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum JudgeError {
    /// The thresholds are invalid.
    Config(ConfigError),
    /// No samples.
    Empty,
    /// A sample's field is unusable.
    BadSample {
        /// Index of the sample.
        index: usize,
        /// The field (`t_s`, `ball_p`, `ball_v`, `palm.translation`, `palm.rotation`,
        /// `palm_v`, `closure`).
        field: &'static str,
        /// What is wrong with it.
        problem: &'static str,
    },
    /// A sample's time is not after the previous one's.
    TimeNotIncreasing {
        /// Index of the sample.
        index: usize,
        /// Its time, s.
        t_s: f64,
        /// The previous sample's, s.
        previous_t_s: f64,
    },
    /// The ball was intercepted softly enough, but the record ends before the closure
    /// deadline, so the catch cannot be decided: record at least until `deadline_s`.
    EndsBeforeDeadline {
        /// Contact + closure window, s.
        deadline_s: f64,
        /// The last sample's time, s.
        last_t_s: f64,
    },
}

impl fmt::Display for JudgeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Config(e) => write!(f, "{e}"),
            Self::Empty => write!(f, "judge: no truth samples"),
            Self::BadSample { index, field, problem } => {
                write!(f, "judge: truth sample {index}: `{field}` {problem}")
            }
            Self::TimeNotIncreasing { index, t_s, previous_t_s } => write!(
                f,
                "judge: truth sample {index}: `t_s` = {t_s} s is not after the previous {previous_t_s} s"
            ),
            Self::EndsBeforeDeadline { deadline_s, last_t_s } => {
                write!(f, "judge: the truth ends at {last_t_s} s, before the closure deadline {deadline_s} s")
            }
        }
    }
}

impl std::error::Error for JudgeError {}

impl From<ConfigError> for JudgeError {
    fn from(e: ConfigError) -> Self {
        Self::Config(e)
    }
}

/// Decides one throw from its ground truth `samples` (see the module doc for the rules).
///
/// The first crossing of the palm square from the front is the contact, facing or not (a
/// ball that hits the palm at a slant is deflected, not caught later). Without one, the
/// miss is [`MissCause::WrongPlace`] or [`MissCause::FarAway`] by the closest approach.
pub fn judge(config: &JudgeConfig, samples: &[TruthSample]) -> Result<Verdict, JudgeError> {
    config.validate()?;
    check_samples(samples)?;
    let half_side_m = 0.5 * config.palm_side_m;
    let in_palm: Vec<Vector3<f64>> =
        samples.iter().map(|s| s.palm.inverse_transform_point(&Point3::from(s.ball_p)).coords).collect();

    let mut closest_approach_m = in_palm[0].norm();
    let mut contact = None;
    for (i, pair) in in_palm.windows(2).enumerate() {
        let (q0, q1) = (pair[0], pair[1]);
        closest_approach_m = closest_approach_m.min(segment_distance_to_origin(&q0, &q1));
        if contact.is_some() || !(q0.z > 0.0 && q1.z <= 0.0) {
            continue;
        }
        // Linear interpolation of the signed distance: q_z(λ) = 0 at λ = q0_z / (q0_z − q1_z) ∈ (0, 1].
        let lambda = q0.z / (q0.z - q1.z);
        let point = q0.xy().lerp(&q1.xy(), lambda);
        if point.x.abs() <= half_side_m && point.y.abs() <= half_side_m {
            contact = Some(contact_at(&samples[i], &samples[i + 1], lambda, point));
        }
    }

    let Some(contact) = contact else {
        let cause =
            if closest_approach_m <= config.near_miss_m { MissCause::WrongPlace } else { MissCause::FarAway };
        return Ok(Verdict {
            intercepted: false,
            caught: false,
            contact: None,
            closure_at_deadline: None,
            closest_approach_m,
            miss: Some(cause),
        });
    };

    let deadline_s = contact.t_s + config.closure_window_s;
    let closure_at_deadline = closure_at(samples, deadline_s);
    let intercepted = contact.facing_angle_deg <= config.max_facing_angle_deg;
    let miss = if !intercepted {
        Some(MissCause::NotFacing)
    } else if contact.relative_speed_m_s > config.max_contact_speed_m_s {
        Some(MissCause::TooHard)
    } else {
        match closure_at_deadline {
            None => {
                let last_t_s = samples[samples.len() - 1].t_s;
                return Err(JudgeError::EndsBeforeDeadline { deadline_s, last_t_s });
            }
            Some(c) if c >= config.min_closure => None,
            Some(_) => Some(MissCause::HandTooSlow),
        }
    };
    Ok(Verdict {
        intercepted,
        caught: miss.is_none(),
        contact: Some(contact),
        closure_at_deadline,
        closest_approach_m,
        miss,
    })
}

/// Rejects an empty record, non-finite fields, a non-unit rotation, a closure outside
/// [0, 1] and times that do not increase.
fn check_samples(samples: &[TruthSample]) -> Result<(), JudgeError> {
    const NON_FINITE: &str = "is not finite";
    if samples.is_empty() {
        return Err(JudgeError::Empty);
    }
    let finite = |v: &Vector3<f64>| v.iter().all(|x| x.is_finite());
    for (index, s) in samples.iter().enumerate() {
        let bad = |field, problem| Err(JudgeError::BadSample { index, field, problem });
        let q = s.palm.rotation.coords;
        if !s.t_s.is_finite() {
            return bad("t_s", NON_FINITE);
        } else if !finite(&s.ball_p) {
            return bad("ball_p", NON_FINITE);
        } else if !finite(&s.ball_v) {
            return bad("ball_v", NON_FINITE);
        } else if !finite(&s.palm.translation.vector) {
            return bad("palm.translation", NON_FINITE);
        } else if !q.iter().all(|x| x.is_finite()) {
            return bad("palm.rotation", NON_FINITE);
        } else if (q.norm() - 1.0).abs() > 1e-9 {
            return bad("palm.rotation", "is not a unit quaternion");
        } else if !finite(&s.palm_v) {
            return bad("palm_v", NON_FINITE);
        } else if !(0.0..=1.0).contains(&s.closure) {
            return bad("closure", "is not in [0, 1]");
        }
        if index > 0 {
            let previous_t_s = samples[index - 1].t_s;
            if s.t_s <= previous_t_s {
                return Err(JudgeError::TimeNotIncreasing { index, t_s: s.t_s, previous_t_s });
            }
        }
    }
    Ok(())
}

/// Least ‖q0 + λ (q1 − q0)‖ over λ ∈ [0, 1]: λ* = −q0·Δ / ‖Δ‖², clamped.
fn segment_distance_to_origin(q0: &Vector3<f64>, q1: &Vector3<f64>) -> f64 {
    let delta = q1 - q0;
    let delta_sq = delta.norm_squared();
    let lambda = if delta_sq > 0.0 { (-q0.dot(&delta) / delta_sq).clamp(0.0, 1.0) } else { 0.0 };
    (q0 + delta * lambda).norm()
}

/// The contact at fraction `lambda` from `a` to `b`: relative velocity and palm normal
/// interpolated linearly; the angle by atan2(‖n × d‖, n·d), accurate at every angle.
fn contact_at(a: &TruthSample, b: &TruthSample, lambda: f64, point_in_palm: Vector2<f64>) -> Contact {
    let t_s = a.t_s + lambda * (b.t_s - a.t_s);
    let v_rel = (a.ball_v - a.palm_v).lerp(&(b.ball_v - b.palm_v), lambda);
    let normal = (a.palm.rotation * Vector3::z()).lerp(&(b.palm.rotation * Vector3::z()), lambda);
    let approach = -v_rel;
    let angle_rad = libm::atan2(normal.cross(&approach).norm(), normal.dot(&approach));
    Contact { t_s, point_in_palm, relative_speed_m_s: v_rel.norm(), facing_angle_deg: angle_rad.to_degrees() }
}

/// The closure at `t_s`, interpolated linearly; `None` outside the record.
fn closure_at(samples: &[TruthSample], t_s: f64) -> Option<f64> {
    // The first sample at or after t_s; times increase strictly, so the search is exact.
    let j = samples.partition_point(|s| s.t_s < t_s);
    let b = samples.get(j)?;
    if b.t_s == t_s {
        return Some(b.closure);
    }
    let a = samples.get(j.checked_sub(1)?)?;
    let lambda = (t_s - a.t_s) / (b.t_s - a.t_s);
    Some(a.closure + lambda * (b.closure - a.closure))
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};

    /// Samples every `dt_s` from 0 to `end_s` of a palm moving from `palm0` at constant
    /// velocity `palm_v` without turning, a ball at constant velocity `ball_v` from
    /// `ball0`, and the closure `closure(t)`.
    fn linear_record(
        palm0: Isometry3<f64>,
        palm_v: Vector3<f64>,
        ball0: Vector3<f64>,
        ball_v: Vector3<f64>,
        closure: impl Fn(f64) -> f64,
        dt_s: f64,
        end_s: f64,
    ) -> Vec<TruthSample> {
        let n = libm::floor(end_s / dt_s + 1e-9) as usize;
        (0..=n)
            .map(|k| {
                let t_s = k as f64 * dt_s;
                let mut palm = palm0;
                palm.translation.vector += palm_v * t_s;
                TruthSample { t_s, ball_p: ball0 + ball_v * t_s, ball_v, palm, palm_v, closure: closure(t_s) }
            })
            .collect()
    }

    /// A still palm at the world origin facing +z (z_c = z_W), and a ball starting `z0_m`
    /// in front of it at lateral offset (`x_m`, `y_m`) flying along −z at `speed_m_s`.
    fn head_on(
        x_m: f64,
        y_m: f64,
        z0_m: f64,
        speed_m_s: f64,
        closure: impl Fn(f64) -> f64,
    ) -> Vec<TruthSample> {
        linear_record(
            Isometry3::identity(),
            Vector3::zeros(),
            Vector3::new(x_m, y_m, z0_m),
            Vector3::new(0.0, 0.0, -speed_m_s),
            closure,
            0.0005,
            0.6,
        )
    }

    fn run(samples: &[TruthSample]) -> Verdict {
        judge(&JudgeConfig::default(), samples).unwrap()
    }

    #[test]
    fn a_soft_head_on_ball_into_a_closed_hand_is_caught_at_the_known_time_and_point() {
        // 0.5 m at 2 m/s: contact at 0.25 s, at the palm centre, head-on.
        let v = run(&head_on(0.0, 0.0, 0.5, 2.0, |_| 1.0));
        let c = v.contact.unwrap();
        assert!((c.t_s - 0.25).abs() < 1e-9, "{}", c.t_s);
        assert!(c.point_in_palm.norm() < 1e-12);
        assert!((c.relative_speed_m_s - 2.0).abs() < 1e-12);
        assert!(c.facing_angle_deg.abs() < 1e-9);
        assert!(v.intercepted && v.caught && v.miss.is_none());
        assert_eq!(v.closure_at_deadline, Some(1.0));
        assert!(v.closest_approach_m < 1e-12);
    }

    #[test]
    fn a_contact_off_centre_but_inside_the_square_is_caught_at_that_point() {
        let v = run(&head_on(0.04, -0.03, 0.5, 2.0, |_| 1.0));
        let c = v.contact.unwrap();
        assert!((c.point_in_palm - Vector2::new(0.04, -0.03)).norm() < 1e-12);
        assert!(v.caught);
        assert!((v.closest_approach_m - 0.05).abs() < 1e-12);
    }

    /// Fingers starting at `start_s` and closing uniformly over 0.25 s.
    fn closing_from(start_s: f64) -> impl Fn(f64) -> f64 {
        move |t| ((t - start_s) / 0.25).clamp(0.0, 1.0)
    }

    #[test]
    fn closure_arriving_late_lets_the_ball_rebound() {
        // Contact at 0.25 s; the fingers are closed only 50 ms after contact.
        let v = run(&head_on(0.0, 0.0, 0.5, 2.0, |t| if t >= 0.30 { 1.0 } else { 0.0 }));
        assert!(v.intercepted && !v.caught);
        assert_eq!(v.miss, Some(MissCause::HandTooSlow));
        assert_eq!(v.closure_at_deadline, Some(0.0));
        // Closed 30 ms after contact: in time.
        let v = run(&head_on(0.0, 0.0, 0.5, 2.0, |t| if t >= 0.28 { 1.0 } else { 0.0 }));
        assert!(v.caught);
    }

    #[test]
    fn the_closure_is_read_at_contact_plus_the_window() {
        // Deadline 0.29 s. Closing from 0.2 s: 0.36 there; from 0.1 s: 0.76.
        let v = run(&head_on(0.0, 0.0, 0.5, 2.0, closing_from(0.2)));
        assert!((v.closure_at_deadline.unwrap() - 0.36).abs() < 1e-9);
        assert_eq!(v.miss, Some(MissCause::HandTooSlow));
        let v = run(&head_on(0.0, 0.0, 0.5, 2.0, closing_from(0.1)));
        assert!((v.closure_at_deadline.unwrap() - 0.76).abs() < 1e-9);
        assert!(v.caught);
    }

    #[test]
    fn a_fast_ball_is_too_hard() {
        let v = run(&head_on(0.0, 0.0, 0.5, 4.0, |_| 1.0));
        let c = v.contact.unwrap();
        assert!((c.t_s - 0.125).abs() < 1e-9);
        assert!((c.relative_speed_m_s - 4.0).abs() < 1e-12);
        assert!(v.intercepted && !v.caught);
        assert_eq!(v.miss, Some(MissCause::TooHard));
    }

    #[test]
    fn a_ball_beside_the_square_is_in_the_wrong_place() {
        let v = run(&head_on(0.06, 0.0, 0.5, 2.0, |_| 1.0));
        assert!(!v.intercepted && !v.caught && v.contact.is_none());
        assert_eq!(v.miss, Some(MissCause::WrongPlace));
        assert!((v.closest_approach_m - 0.06).abs() < 1e-12);
        // Diagonally just outside a corner, though each coordinate alone would be inside.
        assert_eq!(run(&head_on(0.051, 0.0, 0.5, 2.0, |_| 1.0)).miss, Some(MissCause::WrongPlace));
        assert!(run(&head_on(0.049, -0.049, 0.5, 2.0, |_| 1.0)).caught);
    }

    #[test]
    fn a_ball_far_from_the_hand_is_far_away() {
        let v = run(&head_on(0.5, 0.0, 0.5, 2.0, |_| 1.0));
        assert_eq!(v.miss, Some(MissCause::FarAway));
        assert!((v.closest_approach_m - 0.5).abs() < 1e-12);
    }

    #[test]
    fn a_ball_stopping_short_of_the_palm_is_a_near_miss() {
        // Stops 0.1 m in front: never crosses the plane.
        let v = run(&head_on(0.0, 0.0, 0.5, 2.0, |_| 1.0)[..=400]);
        assert!(v.contact.is_none());
        assert_eq!(v.miss, Some(MissCause::WrongPlace));
        assert!((v.closest_approach_m - 0.1).abs() < 1e-12);
    }

    #[test]
    fn a_ball_coming_from_behind_the_hand_is_no_interception() {
        let v = run(&head_on(0.0, 0.0, -0.5, -2.0, |_| 1.0));
        assert!(v.contact.is_none() && !v.intercepted);
        assert_eq!(v.miss, Some(MissCause::WrongPlace));
    }

    /// The still palm at the origin turned by `deg` about x_c; the ball flies along −z_W
    /// into the palm centre at 2 m/s.
    fn tilted(deg: f64) -> Vec<TruthSample> {
        let palm = Isometry3::from_parts(
            Translation3::identity(),
            UnitQuaternion::from_axis_angle(&Vector3::x_axis(), deg.to_radians()),
        );
        linear_record(
            palm,
            Vector3::zeros(),
            Vector3::new(0.0, 0.0, 0.5),
            Vector3::new(0.0, 0.0, -2.0),
            |_| 1.0,
            0.0005,
            0.6,
        )
    }

    #[test]
    fn a_palm_tilted_by_60_degrees_does_not_face_the_ball() {
        let v = run(&tilted(60.0));
        let c = v.contact.unwrap();
        assert!((c.facing_angle_deg - 60.0).abs() < 1e-9, "{}", c.facing_angle_deg);
        assert!((c.t_s - 0.25).abs() < 1e-9);
        assert!(!v.intercepted && !v.caught);
        assert_eq!(v.miss, Some(MissCause::NotFacing));
        // Tilted 40°: within the 45° limit.
        let v = run(&tilted(40.0));
        assert!((v.contact.unwrap().facing_angle_deg - 40.0).abs() < 1e-9);
        assert!(v.caught);
    }

    #[test]
    fn the_relative_speed_decides_for_a_moving_palm() {
        // Ball at 4 m/s, palm retreating along −z_c at 2 m/s: relative 2 m/s, gap 0.5 m → 0.25 s.
        let samples = linear_record(
            Isometry3::identity(),
            Vector3::new(0.0, 0.0, -2.0),
            Vector3::new(0.0, 0.0, 0.5),
            Vector3::new(0.0, 0.0, -4.0),
            |_| 1.0,
            0.0005,
            0.6,
        );
        let v = run(&samples);
        let c = v.contact.unwrap();
        assert!((c.relative_speed_m_s - 2.0).abs() < 1e-12);
        assert!((c.t_s - 0.25).abs() < 1e-9);
        assert!(v.caught);
        // A palm moving toward the ball at 2 m/s makes a 2 m/s ball hit at 4 m/s.
        let samples = linear_record(
            Isometry3::identity(),
            Vector3::new(0.0, 0.0, 2.0),
            Vector3::new(0.0, 0.0, 0.5),
            Vector3::new(0.0, 0.0, -2.0),
            |_| 1.0,
            0.0005,
            0.6,
        );
        let v = run(&samples);
        assert!((v.contact.unwrap().t_s - 0.125).abs() < 1e-9);
        assert_eq!(v.miss, Some(MissCause::TooHard));
    }

    #[test]
    fn a_crossing_between_coarse_samples_is_interpolated_exactly_for_linear_motion() {
        // A palm at a general pose, moving without turning; the ball approaches obliquely.
        let rotation = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), 2.4)
            * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), -0.3);
        let palm0 = Isometry3::from_parts(Translation3::new(0.3, 1.1, 0.7), rotation);
        let palm_v = Vector3::new(0.4, -0.2, 0.1);
        // In the palm frame: q(t) = q0 + w t.
        let q0 = Vector3::new(-0.05, 0.07, 0.4137);
        let w = Vector3::new(0.3, -0.2, -1.9);
        let ball0 = palm0 * Point3::from(q0);
        let ball_v = rotation * w + palm_v;
        let t_cross = -q0.z / w.z;
        let point = q0.xy() + w.xy() * t_cross;
        let angle_deg = libm::acos(-w.z / w.norm()).to_degrees();
        // 7 ms samples: the crossing falls between two of them.
        let samples = linear_record(palm0, palm_v, ball0.coords, ball_v, |_| 1.0, 0.007, 0.5);
        assert!(samples.iter().all(|s| (s.t_s - t_cross).abs() > 1e-4));
        let c = run(&samples).contact.unwrap();
        assert!((c.t_s - t_cross).abs() < 1e-9, "{} vs {t_cross}", c.t_s);
        assert!((c.point_in_palm - point).norm() < 1e-9, "{} vs {point}", c.point_in_palm);
        assert!((c.relative_speed_m_s - w.norm()).abs() < 1e-9);
        assert!((c.facing_angle_deg - angle_deg).abs() < 1e-6);
    }

    #[test]
    fn only_the_first_crossing_of_the_square_counts() {
        // Through the palm once (caught), back out behind→front, through again: still the first.
        let mut samples = head_on(0.0, 0.0, 0.5, 2.0, |_| 1.0);
        let second = head_on(0.0, 0.0, 0.5, 2.0, |_| 1.0);
        let offset = samples[samples.len() - 1].t_s + 0.0005;
        samples.extend(second.into_iter().map(|mut s| {
            s.t_s += offset;
            s
        }));
        let v = run(&samples);
        assert!((v.contact.unwrap().t_s - 0.25).abs() < 1e-9);
        assert!(v.caught);
    }

    #[test]
    fn the_record_must_cover_the_closure_deadline_when_it_matters() {
        // Contact at 0.25 s, deadline 0.29 s, record ends at 0.28 s.
        let samples = &head_on(0.0, 0.0, 0.5, 2.0, |_| 1.0)[..=560];
        let e = judge(&JudgeConfig::default(), samples).unwrap_err();
        match e {
            JudgeError::EndsBeforeDeadline { deadline_s, last_t_s } => {
                assert!((deadline_s - 0.29).abs() < 1e-9 && (last_t_s - 0.28).abs() < 1e-12);
            }
            other => panic!("{other:?}"),
        }
        // A too-hard ball is decided without the closure.
        let v = run(&head_on(0.0, 0.0, 0.5, 4.0, |_| 1.0)[..=260]);
        assert_eq!((v.miss, v.closure_at_deadline), (Some(MissCause::TooHard), None));
    }

    #[test]
    fn malformed_records_are_errors_naming_the_sample_and_field() {
        let config = JudgeConfig::default();
        let good = head_on(0.0, 0.0, 0.5, 2.0, |_| 1.0);
        assert_eq!(judge(&config, &[]), Err(JudgeError::Empty));
        let bad_field = |index: usize, edit: &dyn Fn(&mut TruthSample), field: &str| {
            let mut samples = good.clone();
            edit(&mut samples[index]);
            match judge(&config, &samples) {
                Err(JudgeError::BadSample { index: i, field: f, .. }) => assert_eq!((i, f), (index, field)),
                other => panic!("{field}: {other:?}"),
            }
        };
        bad_field(0, &|s| s.t_s = f64::NAN, "t_s");
        bad_field(3, &|s| s.ball_p.y = f64::NAN, "ball_p");
        bad_field(4, &|s| s.ball_v.z = f64::INFINITY, "ball_v");
        bad_field(5, &|s| s.palm.translation.vector.x = f64::NEG_INFINITY, "palm.translation");
        bad_field(
            6,
            &|s| s.palm.rotation = UnitQuaternion::new_unchecked(s.palm.rotation.into_inner() * 2.0),
            "palm.rotation",
        );
        bad_field(
            7,
            &|s| s.palm.rotation = UnitQuaternion::new_unchecked(s.palm.rotation.into_inner() * f64::NAN),
            "palm.rotation",
        );
        bad_field(8, &|s| s.palm_v.x = f64::NAN, "palm_v");
        bad_field(9, &|s| s.closure = 1.5, "closure");
        bad_field(10, &|s| s.closure = f64::NAN, "closure");
        let mut samples = good.clone();
        samples[20].t_s = samples[19].t_s;
        assert_eq!(
            judge(&config, &samples),
            Err(JudgeError::TimeNotIncreasing {
                index: 20,
                t_s: samples[19].t_s,
                previous_t_s: samples[19].t_s
            })
        );
        samples[20].t_s = 0.0;
        assert!(matches!(judge(&config, &samples), Err(JudgeError::TimeNotIncreasing { index: 20, .. })));
        // A single sample is a valid (if short) record: 0.5 m from the palm.
        let v = run(&good[..1]);
        assert_eq!((v.miss, v.closest_approach_m), (Some(MissCause::FarAway), 0.5));
    }

    #[test]
    fn bad_thresholds_are_errors_naming_the_field() {
        type Edit = fn(&mut JudgeConfig);
        let cases: [(Edit, &str); 7] = [
            (|c| c.palm_side_m = 0.0, "judge.palm_side_m"),
            (|c| c.max_facing_angle_deg = 190.0, "judge.max_facing_angle_deg"),
            (|c| c.max_contact_speed_m_s = f64::NAN, "judge.max_contact_speed_m_s"),
            (|c| c.min_closure = 1.2, "judge.min_closure"),
            (|c| c.closure_window_s = -0.01, "judge.closure_window_s"),
            (|c| c.near_miss_m = f64::INFINITY, "judge.near_miss_m"),
            (|c| c.min_closure = f64::NAN, "judge.min_closure"),
        ];
        let samples = head_on(0.0, 0.0, 0.5, 2.0, |_| 1.0);
        for (edit, field) in cases {
            let mut config = JudgeConfig::default();
            edit(&mut config);
            assert_eq!(config.validate().unwrap_err().field, field);
            assert!(matches!(judge(&config, &samples), Err(JudgeError::Config(e)) if e.field == field));
        }
        assert_eq!(JudgeConfig::default().validate(), Ok(()));
    }

    #[test]
    fn the_config_reads_from_toml_with_defaults_and_rejects_unknown_fields() {
        let c: JudgeConfig = toml::from_str("max_contact_speed_m_s = 2.5").unwrap();
        assert_eq!(c, JudgeConfig { max_contact_speed_m_s: 2.5, ..JudgeConfig::default() });
        assert!(toml::from_str::<JudgeConfig>("palm_side = 0.1").is_err());
        let text = toml::to_string(&JudgeConfig::default()).unwrap();
        assert_eq!(toml::from_str::<JudgeConfig>(&text).unwrap(), JudgeConfig::default());
        let d = JudgeConfig::default();
        assert_eq!(
            (
                d.palm_side_m,
                d.max_facing_angle_deg,
                d.max_contact_speed_m_s,
                d.min_closure,
                d.closure_window_s
            ),
            (0.10, 45.0, 3.0, 0.7, 0.040)
        );
    }

    #[test]
    fn miss_causes_have_stable_names() {
        let names: Vec<&str> = MissCause::ALL.iter().map(|c| c.name()).collect();
        assert_eq!(names, ["far_away", "wrong_place", "not_facing", "too_hard", "hand_too_slow"]);
        for c in MissCause::ALL {
            assert_eq!(serde_json::to_string(&c).unwrap(), format!("\"{c}\""));
        }
    }

    #[test]
    fn the_verdict_is_deterministic() {
        let samples = tilted(30.0);
        assert_eq!(run(&samples), run(&samples));
    }
}
