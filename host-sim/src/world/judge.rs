//! The judge: was a simulated throw intercepted and caught? Decided from ground truth
//! only (docs/design.md §6), never from what the firmware believed, and from the contact
//! physics (`world::contact`), never from a speed threshold.
//!
//! The palm frame is the camera frame C: origin at the palm centre, z_c the palm normal
//! out of the hand toward the ball. Each truth sample carries what the ball touched in
//! that world step and whether it was caged. With v_rel = v_ball − v_palm just before the
//! first contact:
//!
//! - *intercepted*: the ball's first contact with the hand is on the palm's front face,
//!   with its centre over the 10 cm square and the palm facing it within 45°
//!   (∠(z_c, −v_rel));
//! - *caught*: intercepted, then *enclosed* (its centre in front of the palm and inside
//!   the convex hull of palm and fingers, its surface within 1 cm of at least three hand
//!   bodies, the palm and each finger counting one), never out of that cage again, and
//!   still enclosed at the end of the scripted check move (palm turned down, the hand
//!   shaken at ±10 m/s²), having touched nothing but the hand after its first contact.

use std::fmt;

use firmware::config::ConfigError;
use nalgebra::{Isometry3, Point3, Vector2, Vector3};
use serde::{Deserialize, Serialize};

use super::contact::{Body, Touches};

/// The judge's thresholds. Read from a `[judge]` section: every field optional, unknown
/// fields rejected.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct JudgeConfig {
    /// Side of the palm square centred on the palm centre, m.
    pub palm_side_m: f64,
    /// Largest angle between the palm normal and the ball's approach direction, °.
    pub max_facing_angle_deg: f64,
    /// A ball that never came this close to the palm centre is [`MissCause::FarAway`], else
    /// [`MissCause::WrongPlace`], m.
    pub near_miss_m: f64,
    /// A hand body this near the ball's surface encloses it, m.
    pub enclosure_margin_m: f64,
    /// Hand bodies (palm, each finger) that must enclose a held ball.
    pub min_enclosing_bodies: u8,
}

impl Default for JudgeConfig {
    fn default() -> Self {
        Self {
            palm_side_m: 0.10,
            max_facing_angle_deg: 45.0,
            near_miss_m: 0.3,
            enclosure_margin_m: 0.01,
            min_enclosing_bodies: 3,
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
        check(positive(self.near_miss_m), "judge.near_miss_m", POS)?;
        check(positive(self.enclosure_margin_m), "judge.enclosure_margin_m", POS)?;
        check(
            (1..=5).contains(&self.min_enclosing_bodies),
            "judge.min_enclosing_bodies",
            "must be in 1..=5 (the palm and four fingers)",
        )
    }
}

/// The true state of ball, palm and fingers at one world step (world frame).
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
    /// Closure of the fingers, 0 open … 1 closed (the least-closed finger's).
    pub closure: f64,
    /// What the ball touched in this step ([`Body::bit`]s).
    #[serde(default)]
    pub touches: Touches,
    /// The ball's centre in front of the palm and inside the hull of palm and fingers.
    #[serde(default)]
    pub in_cage: bool,
    /// Hand bodies within the margin of the ball's surface.
    #[serde(default)]
    pub near_bodies: u8,
    /// The contact impulses on the ball in this step, N·s.
    #[serde(default)]
    pub impulse_n_s: f64,
    /// The largest finger load, as a share of the stall torque.
    #[serde(default)]
    pub finger_load: f64,
    /// A step of the scripted check move after the catch.
    #[serde(default)]
    pub check_move: bool,
    /// The ball is in the contact physics (handed over from its flight).
    #[serde(default)]
    pub contact_phase: bool,
}

impl TruthSample {
    /// The ball touched `body` in this step.
    pub fn touched(&self, body: Body) -> bool {
        self.touches & body.bit() != 0
    }

    fn touched_hand(&self) -> bool {
        [Body::PalmFace, Body::PalmEdge, Body::Finger, Body::Arm].iter().any(|b| self.touched(*b))
    }

    fn enclosed(&self, config: &JudgeConfig) -> bool {
        self.in_cage && self.near_bodies >= config.min_enclosing_bodies
    }

    /// The ball's centre in palm coordinates, m.
    pub fn ball_in_palm(&self) -> Vector3<f64> {
        self.palm.inverse_transform_point(&Point3::from(self.ball_p)).coords
    }
}

/// The ball's first contact with the hand.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Contact {
    /// When, s.
    pub t_s: f64,
    /// What it touched first.
    pub body: Body,
    /// Where the ball's centre was over the palm plane (x_c, y_c), m.
    pub point_in_palm: Vector2<f64>,
    /// ‖v_ball − v_palm‖ just before, m/s.
    pub relative_speed_m_s: f64,
    /// Its component into the palm (along −z_c), m/s.
    pub normal_speed_m_s: f64,
    /// Its component along the palm, m/s.
    pub tangential_speed_m_s: f64,
    /// ∠(z_c, −(v_ball − v_palm)), °: 0 is head-on.
    pub facing_angle_deg: f64,
    /// The fingers' closure then.
    pub closure: f64,
    /// The largest finger load then, share of stall.
    pub finger_load: f64,
}

/// Where and when the ball left the hand.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Departure {
    /// When, s.
    pub t_s: f64,
    /// Where the ball's centre was, in the palm frame, m.
    pub ball_in_palm: Vector3<f64>,
    /// During the check move.
    pub in_check_move: bool,
}

/// Why a throw was not caught, as far as ground truth tells.
///
/// Only causes visible in the truth are here; the campaign adds those the firmware reports
/// (ball never seen, track lost, out of reach) by wrapping this enum.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MissCause {
    /// The ball never came within [`JudgeConfig::near_miss_m`] of the palm centre.
    FarAway,
    /// Near the hand, but it never touched it, or first touched the plate's edge.
    WrongPlace,
    /// It hit the palm's face, but the palm did not face it (typically the hand was late,
    /// still turning).
    NotFacing,
    /// Its first contact was a finger (the hand closed too early, or was aimed off).
    Blocked,
    /// Its first contact was the camera housing or the forearm.
    StruckArm,
    /// Intercepted, but it left the hand before it was enclosed.
    BouncedOut,
    /// Enclosed, then lost: it left the cage, touched something else, or fell out during
    /// the check move.
    Slipped,
}

impl MissCause {
    /// Every cause, in the order of the enum.
    pub const ALL: [Self; 7] = [
        Self::FarAway,
        Self::WrongPlace,
        Self::NotFacing,
        Self::Blocked,
        Self::StruckArm,
        Self::BouncedOut,
        Self::Slipped,
    ];

    /// A stable snake_case name, as serialized.
    pub fn name(self) -> &'static str {
        match self {
            Self::FarAway => "far_away",
            Self::WrongPlace => "wrong_place",
            Self::NotFacing => "not_facing",
            Self::Blocked => "blocked",
            Self::StruckArm => "struck_arm",
            Self::BouncedOut => "bounced_out",
            Self::Slipped => "slipped",
        }
    }
}

impl fmt::Display for MissCause {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The judge's decision on one throw, with its contact timeline.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Verdict {
    /// The ball's first contact was the palm's face, facing it.
    pub intercepted: bool,
    /// Intercepted, enclosed, and still enclosed after the check move.
    pub caught: bool,
    /// The first contact with the hand, whatever it touched.
    pub contact: Option<Contact>,
    /// When it was first enclosed, s.
    pub enclosed_at_s: Option<f64>,
    /// When and where it left the hand, if it did after its first contact.
    pub departure: Option<Departure>,
    /// The contact impulses on the ball over the whole record, N·s.
    pub total_impulse_n_s: f64,
    /// The fingers' closure and largest load at the end.
    pub closure_at_end: f64,
    /// The largest finger load at the end, share of stall.
    pub finger_load_at_end: f64,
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
    /// The ball is still enclosed at the end, but the record has no check move, so the
    /// catch cannot be decided (a record from before contact physics, or cut short).
    NoCheckMove {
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
            Self::NoCheckMove { last_t_s } => write!(
                f,
                "judge: the ball is held at the record's end ({last_t_s} s) but no check move follows, so the catch cannot be decided"
            ),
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
pub fn judge(config: &JudgeConfig, samples: &[TruthSample]) -> Result<Verdict, JudgeError> {
    config.validate()?;
    check_samples(samples)?;
    let in_palm: Vec<Vector3<f64>> = samples.iter().map(TruthSample::ball_in_palm).collect();
    let closest_approach_m = in_palm
        .windows(2)
        .map(|w| segment_distance_to_origin(&w[0], &w[1]))
        .fold(in_palm[0].norm(), f64::min);
    let last = samples[samples.len() - 1];
    let mut verdict = Verdict {
        intercepted: false,
        caught: false,
        contact: None,
        enclosed_at_s: None,
        departure: None,
        total_impulse_n_s: samples.iter().map(|s| s.impulse_n_s).sum(),
        closure_at_end: last.closure,
        finger_load_at_end: last.finger_load,
        closest_approach_m,
        miss: None,
    };
    let Some(first) = samples.iter().position(TruthSample::touched_hand) else {
        let near = closest_approach_m <= config.near_miss_m;
        verdict.miss = Some(if near { MissCause::WrongPlace } else { MissCause::FarAway });
        return Ok(verdict);
    };
    let contact = contact_at(samples, first);
    verdict.contact = Some(contact);
    let half_side_m = 0.5 * config.palm_side_m;
    let over_square =
        contact.point_in_palm.x.abs() <= half_side_m && contact.point_in_palm.y.abs() <= half_side_m;
    let cause = match contact.body {
        Body::Finger => Some(MissCause::Blocked),
        Body::Arm => Some(MissCause::StruckArm),
        Body::PalmEdge | Body::Floor => Some(MissCause::WrongPlace),
        Body::PalmFace if !over_square => Some(MissCause::WrongPlace),
        Body::PalmFace if contact.facing_angle_deg > config.max_facing_angle_deg => {
            Some(MissCause::NotFacing)
        }
        Body::PalmFace => None,
    };
    if cause.is_some() {
        verdict.miss = cause;
        return Ok(verdict);
    }
    verdict.intercepted = true;
    let after = &samples[first..];
    let enclosed = after.iter().position(|s| s.enclosed(config));
    verdict.enclosed_at_s = enclosed.map(|k| after[k].t_s);
    // Left the hand: out of the cage (once caged) or away from every hand body.
    let from = enclosed.unwrap_or(0);
    let left = after[from..]
        .iter()
        .position(|s| if enclosed.is_some() { !s.in_cage } else { !s.in_cage && s.near_bodies == 0 })
        .map(|k| after[from + k]);
    verdict.departure =
        left.map(|s| Departure { t_s: s.t_s, ball_in_palm: s.ball_in_palm(), in_check_move: s.check_move });
    let touched_else = after.iter().any(|s| s.touched(Body::Floor) || s.touched(Body::Arm));
    verdict.miss = match enclosed {
        None => Some(MissCause::BouncedOut),
        Some(_) if left.is_some() || touched_else || !last.enclosed(config) => Some(MissCause::Slipped),
        Some(_) if !samples.iter().any(|s| s.check_move) => {
            return Err(JudgeError::NoCheckMove { last_t_s: last.t_s });
        }
        Some(_) => None,
    };
    verdict.caught = verdict.miss.is_none();
    Ok(verdict)
}

/// The first contact at sample `k`: what it touched (the palm's face first, if it touched
/// several at once), and the relative motion of the step before.
fn contact_at(samples: &[TruthSample], k: usize) -> Contact {
    let s = &samples[k];
    let before = &samples[k.saturating_sub(1)];
    let body = [Body::PalmFace, Body::Finger, Body::Arm, Body::PalmEdge]
        .into_iter()
        .find(|b| s.touched(*b))
        .unwrap_or(Body::PalmEdge);
    let v_rel = before.ball_v - before.palm_v;
    let normal = before.palm.rotation * Vector3::z();
    let approach = -v_rel;
    let angle_rad = libm::atan2(normal.cross(&approach).norm(), normal.dot(&approach));
    let normal_speed = approach.dot(&normal);
    Contact {
        t_s: s.t_s,
        body,
        point_in_palm: s.ball_in_palm().xy(),
        relative_speed_m_s: v_rel.norm(),
        normal_speed_m_s: normal_speed,
        tangential_speed_m_s: (approach - normal * normal_speed).norm(),
        facing_angle_deg: angle_rad.to_degrees(),
        closure: s.closure,
        finger_load: s.finger_load,
    }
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

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};

    const DT: f64 = 0.0005;

    /// A still palm at the origin facing +z tilted by `tilt_deg` about x, and a ball from
    /// 0.5 m in front flying along −z at 3 m/s. The ball touches what `touch(t)` says; from
    /// `caged_s` on it is enclosed (caged, near three bodies) until `lost_s`; samples from
    /// `check_s` on belong to the check move.
    fn record(
        tilt_deg: f64,
        touch: impl Fn(f64) -> Touches,
        caged_s: f64,
        lost_s: f64,
        check_s: f64,
    ) -> Vec<TruthSample> {
        let palm = Isometry3::from_parts(
            Translation3::identity(),
            UnitQuaternion::from_axis_angle(&Vector3::x_axis(), tilt_deg.to_radians()),
        );
        (0..=1200)
            .map(|k| {
                let t_s = k as f64 * DT;
                let z = (0.5 - 3.0 * t_s).max(0.04);
                let caged = t_s >= caged_s && t_s < lost_s;
                TruthSample {
                    t_s,
                    ball_p: Vector3::new(0.0, 0.0, z),
                    ball_v: Vector3::new(0.0, 0.0, if z > 0.04 { -3.0 } else { 0.0 }),
                    palm,
                    palm_v: Vector3::zeros(),
                    closure: if caged { 1.0 } else { 0.0 },
                    touches: touch(t_s),
                    in_cage: caged,
                    near_bodies: if caged { 4 } else { 0 },
                    impulse_n_s: if touch(t_s) != 0 { 0.01 } else { 0.0 },
                    finger_load: if caged { 0.5 } else { 0.0 },
                    check_move: t_s >= check_s,
                    contact_phase: t_s >= 0.05,
                }
            })
            .collect()
    }

    /// The ball reaches the palm (centre 4 cm in front) at 0.1533 s.
    const CONTACT_S: f64 = 0.46 / 3.0;

    fn on(body: Body, from_s: f64, to_s: f64) -> impl Fn(f64) -> Touches {
        move |t| if t >= from_s && t < to_s { body.bit() } else { 0 }
    }

    fn run(samples: &[TruthSample]) -> Verdict {
        judge(&JudgeConfig::default(), samples).unwrap()
    }

    #[test]
    fn a_ball_on_the_palm_face_caged_through_the_check_move_is_caught() {
        let v = run(&record(0.0, on(Body::PalmFace, CONTACT_S, 1.0), 0.3, 9.0, 0.45));
        assert!(v.intercepted && v.caught, "{v:?}");
        let c = v.contact.unwrap();
        assert_eq!(c.body, Body::PalmFace);
        assert!((c.t_s - CONTACT_S).abs() <= DT);
        assert!((c.normal_speed_m_s - 3.0).abs() < 1e-12 && c.tangential_speed_m_s.abs() < 1e-12);
        assert_eq!((c.facing_angle_deg, v.miss, v.departure), (0.0, None, None));
        assert!((v.enclosed_at_s.unwrap() - 0.3).abs() <= DT);
        assert_eq!((v.closure_at_end, v.finger_load_at_end), (1.0, 0.5));
    }

    #[test]
    fn the_first_body_touched_names_the_miss() {
        let first = |body| run(&record(0.0, on(body, CONTACT_S, 1.0), 0.3, 9.0, 0.45)).miss;
        assert_eq!(first(Body::Finger), Some(MissCause::Blocked));
        assert_eq!(first(Body::Arm), Some(MissCause::StruckArm));
        assert_eq!(first(Body::PalmEdge), Some(MissCause::WrongPlace));
        // A finger and the face in the same step: the face came first within it.
        let both = |t| if t >= CONTACT_S { Body::PalmFace.bit() | Body::Finger.bit() } else { 0 };
        assert!(run(&record(0.0, both, 0.3, 9.0, 0.45)).caught);
    }

    #[test]
    fn a_palm_turned_60_degrees_away_does_not_face_the_ball() {
        let v = run(&record(60.0, on(Body::PalmFace, CONTACT_S, 1.0), 0.3, 9.0, 0.45));
        assert_eq!(v.miss, Some(MissCause::NotFacing));
        assert!((v.contact.unwrap().facing_angle_deg - 60.0).abs() < 1e-9);
        assert!(run(&record(40.0, on(Body::PalmFace, CONTACT_S, 1.0), 0.3, 9.0, 0.45)).caught);
    }

    #[test]
    fn an_intercepted_ball_never_enclosed_bounced_out_and_one_lost_after_slipped() {
        let v = run(&record(0.0, on(Body::PalmFace, CONTACT_S, 0.16), 9.0, 9.0, 0.45));
        assert_eq!((v.intercepted, v.miss), (true, Some(MissCause::BouncedOut)));
        assert!(v.departure.is_some() && v.enclosed_at_s.is_none());
        // Enclosed at 0.3 s, out of the cage at 0.5 s, in the check move.
        let v = run(&record(0.0, on(Body::PalmFace, CONTACT_S, 1.0), 0.3, 0.5, 0.45));
        assert_eq!(v.miss, Some(MissCause::Slipped));
        let d = v.departure.unwrap();
        assert!((d.t_s - 0.5).abs() <= DT && d.in_check_move);
        // Caged to the end, but it touched the floor on the way.
        let floor = |t| on(Body::PalmFace, CONTACT_S, 1.0)(t) | on(Body::Floor, 0.4, 0.41)(t);
        assert_eq!(run(&record(0.0, floor, 0.3, 9.0, 0.45)).miss, Some(MissCause::Slipped));
    }

    #[test]
    fn a_ball_that_never_touches_is_near_or_far() {
        let mut samples = record(0.0, |_| 0, 9.0, 9.0, 9.0);
        assert_eq!(run(&samples).miss, Some(MissCause::WrongPlace));
        for s in &mut samples {
            s.ball_p.x += 1.0;
        }
        let v = run(&samples);
        assert_eq!((v.miss, v.intercepted, v.contact), (Some(MissCause::FarAway), false, None));
    }

    #[test]
    fn a_held_ball_without_a_check_move_cannot_be_judged() {
        let samples = record(0.0, on(Body::PalmFace, CONTACT_S, 1.0), 0.3, 9.0, 9.0);
        assert!(matches!(judge(&JudgeConfig::default(), &samples), Err(JudgeError::NoCheckMove { .. })));
    }

    #[test]
    fn malformed_records_are_errors_naming_the_sample_and_field() {
        let config = JudgeConfig::default();
        let good = record(0.0, on(Body::PalmFace, CONTACT_S, 1.0), 0.3, 9.0, 0.45);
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
        bad_field(8, &|s| s.palm_v.x = f64::NAN, "palm_v");
        bad_field(9, &|s| s.closure = 1.5, "closure");
        let mut samples = good.clone();
        samples[20].t_s = samples[19].t_s;
        assert!(matches!(judge(&config, &samples), Err(JudgeError::TimeNotIncreasing { index: 20, .. })));
    }

    #[test]
    fn bad_thresholds_are_errors_naming_the_field() {
        type Edit = fn(&mut JudgeConfig);
        let cases: [(Edit, &str); 5] = [
            (|c| c.palm_side_m = 0.0, "judge.palm_side_m"),
            (|c| c.max_facing_angle_deg = 190.0, "judge.max_facing_angle_deg"),
            (|c| c.near_miss_m = f64::INFINITY, "judge.near_miss_m"),
            (|c| c.enclosure_margin_m = f64::NAN, "judge.enclosure_margin_m"),
            (|c| c.min_enclosing_bodies = 6, "judge.min_enclosing_bodies"),
        ];
        let samples = record(0.0, |_| 0, 9.0, 9.0, 9.0);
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
        let c: JudgeConfig = toml::from_str("enclosure_margin_m = 0.02").unwrap();
        assert_eq!(c, JudgeConfig { enclosure_margin_m: 0.02, ..JudgeConfig::default() });
        assert!(toml::from_str::<JudgeConfig>("max_contact_speed_m_s = 3.0").is_err());
        let text = toml::to_string(&JudgeConfig::default()).unwrap();
        assert_eq!(toml::from_str::<JudgeConfig>(&text).unwrap(), JudgeConfig::default());
    }

    #[test]
    fn miss_causes_have_stable_names() {
        let names: Vec<&str> = MissCause::ALL.iter().map(|c| c.name()).collect();
        assert_eq!(
            names,
            ["far_away", "wrong_place", "not_facing", "blocked", "struck_arm", "bounced_out", "slipped"]
        );
        for c in MissCause::ALL {
            assert_eq!(serde_json::to_string(&c).unwrap(), format!("\"{c}\""));
        }
    }

    #[test]
    fn the_verdict_is_deterministic() {
        let samples = record(30.0, on(Body::PalmFace, CONTACT_S, 1.0), 0.3, 0.5, 0.45);
        assert_eq!(run(&samples), run(&samples));
    }
}
