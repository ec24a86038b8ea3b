//! The thrower: the distribution the world's throws are drawn from (docs/design.md §6), by
//! default paper-like (Sec. V) and with spin, and every one of its parameters settable by
//! name for a campaign's `--sweep NAME=a,b,c`.

use std::fmt;

use nalgebra::Vector3;
use rand::Rng;
use serde::{Deserialize, Serialize};

use super::ball::{Ball, Spin};
use super::noise::uniform;
use super::throw::{Throw, Windup};

/// Longest flight time allowed, s: beyond it the aim would need extreme, ill-conditioned lobs.
pub const MAX_FLIGHT_TIME_S: f64 = 3.0;

/// Largest spin allowed, rev/s (S = rω/v ≈ 1 at 5 m/s, where the lift model saturates).
pub const MAX_SPIN_REV_S: f64 = 20.0;

/// Strongest wind allowed, m/s.
pub const MAX_WIND_M_S: f64 = 10.0;

/// Where the thrower stands, what it aims at, and how the ball and air vary per throw.
/// Every range is sampled uniformly; every field is a sweepable parameter of the same name
/// ([`ThrowDistribution::set`]).
///
/// The default is paper-like: released 3.5–5 m in front of the robot (z) at 1.5–2.0 m
/// height, ±0.5 m sideways, 0.9–1.3 s of flight to a target in a box around the hand's home
/// position (0, 1.05, 0.887) m — x ±0.4 m (inside the ±1 m track), y 0.8–1.3 m, z 0.7–1.1 m,
/// where the Smart-Six reaches with the camera facing the thrower; c_w = 0.45 ± 15 %; spin
/// 0–3 rev/s about an axis within 60° of backspin, constant over the flight; no wind.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ThrowDistribution {
    /// Nearest release, m along z from the robot (3.5).
    pub release_distance_min_m: f64,
    /// Farthest release, m (5.0).
    pub release_distance_max_m: f64,
    /// Lowest release height y, m (1.5).
    pub release_height_min_m: f64,
    /// Highest release height, m (2.0).
    pub release_height_max_m: f64,
    /// Release x within ± this, m (0.5).
    pub release_lateral_m: f64,
    /// Shortest time from release to the target, s (0.9).
    pub flight_time_min_s: f64,
    /// Longest, s (1.3).
    pub flight_time_max_s: f64,
    /// Target box, x from, m (−0.4).
    pub target_x_min_m: f64,
    /// Target box, x to, m (0.4).
    pub target_x_max_m: f64,
    /// Target box, y from, m (0.8).
    pub target_y_min_m: f64,
    /// Target box, y to, m (1.3).
    pub target_y_max_m: f64,
    /// Target box, z from, m (0.7).
    pub target_z_min_m: f64,
    /// Target box, z to, m (1.1).
    pub target_z_max_m: f64,
    /// Nominal drag coefficient c_w (0.45).
    pub drag_coefficient: f64,
    /// c_w within ± this fraction of the nominal (0.15).
    pub drag_spread: f64,
    /// Least spin rate, rev/s (0).
    pub spin_min_rev_s: f64,
    /// Greatest spin rate, rev/s (3).
    pub spin_max_rev_s: f64,
    /// The spin axis is uniform on the spherical cap of this half-angle about the backspin
    /// axis (horizontal, square to the throw, lifting it): 0 is pure backspin, 180 any axis,
    /// up to 90 never pushes the ball down; degrees (60).
    pub spin_axis_cap_deg: f64,
    /// Spin decay rate λ, ω(t) = ω₀ e^(−λt), 1/s (0: constant spin; Nathan's spin-down
    /// estimate for this ball is 0.08, see [`Spin`]).
    pub spin_decay_per_s: f64,
    /// Least wind speed, m/s (0), horizontal, in a uniformly random direction.
    pub wind_min_m_s: f64,
    /// Greatest wind speed, m/s (0: still air).
    pub wind_max_m_s: f64,
    /// The glove's swing before release, s (0.3; see [`Windup`]).
    pub windup_s: f64,
    /// The swing's radius, shoulder to glove, m (0.7).
    pub arm_length_m: f64,
    /// The glove's time to stop after release, s (0.15).
    pub follow_through_s: f64,
}

impl Default for ThrowDistribution {
    fn default() -> Self {
        Self {
            release_distance_min_m: 3.5,
            release_distance_max_m: 5.0,
            release_height_min_m: 1.5,
            release_height_max_m: 2.0,
            release_lateral_m: 0.5,
            flight_time_min_s: 0.9,
            flight_time_max_s: 1.3,
            target_x_min_m: -0.4,
            target_x_max_m: 0.4,
            target_y_min_m: 0.8,
            target_y_max_m: 1.3,
            target_z_min_m: 0.7,
            target_z_max_m: 1.1,
            drag_coefficient: 0.45,
            drag_spread: 0.15,
            spin_min_rev_s: 0.0,
            spin_max_rev_s: 3.0,
            spin_axis_cap_deg: 60.0,
            spin_decay_per_s: 0.0,
            wind_min_m_s: 0.0,
            wind_max_m_s: 0.0,
            windup_s: Windup::DEFAULT.duration_s,
            arm_length_m: Windup::DEFAULT.radius_m,
            follow_through_s: Windup::DEFAULT.follow_through_s,
        }
    }
}

/// One list of the fields makes the names, the values and the setters.
macro_rules! parameters {
    ($($field:ident),* $(,)?) => {
        /// The fields of [`ThrowDistribution`], each a parameter name of [`ThrowDistribution::set`].
        pub const FIELDS: &[&str] = &[$(stringify!($field)),*];

        impl ThrowDistribution {
            fn values(&self) -> impl Iterator<Item = (&'static str, f64)> {
                [$((stringify!($field), self.$field)),*].into_iter()
            }

            fn field_mut(&mut self, name: &str) -> Option<&mut f64> {
                match name {
                    $(stringify!($field) => Some(&mut self.$field),)*
                    _ => None,
                }
            }
        }
    };
}

parameters!(
    release_distance_min_m,
    release_distance_max_m,
    release_height_min_m,
    release_height_max_m,
    release_lateral_m,
    flight_time_min_s,
    flight_time_max_s,
    target_x_min_m,
    target_x_max_m,
    target_y_min_m,
    target_y_max_m,
    target_z_min_m,
    target_z_max_m,
    drag_coefficient,
    drag_spread,
    spin_min_rev_s,
    spin_max_rev_s,
    spin_axis_cap_deg,
    spin_decay_per_s,
    wind_min_m_s,
    wind_max_m_s,
    windup_s,
    arm_length_m,
    follow_through_s,
);

/// Names that fix a range to one value, setting both its `_min_` and `_max_` field:
/// (name, min field, max field).
pub const RANGES: &[(&str, &str, &str)] = &[
    ("release_distance_m", "release_distance_min_m", "release_distance_max_m"),
    ("release_height_m", "release_height_min_m", "release_height_max_m"),
    ("flight_time_s", "flight_time_min_s", "flight_time_max_s"),
    ("target_x_m", "target_x_min_m", "target_x_max_m"),
    ("target_y_m", "target_y_min_m", "target_y_max_m"),
    ("target_z_m", "target_z_min_m", "target_z_max_m"),
    ("spin_rev_s", "spin_min_rev_s", "spin_max_rev_s"),
    ("wind_m_s", "wind_min_m_s", "wind_max_m_s"),
];

/// What is wrong with a throw distribution or a parameter name.
#[derive(Clone, Debug, PartialEq)]
pub enum ThrowDistributionError {
    /// A field out of its valid range.
    Invalid {
        /// The field, e.g. `spin_max_rev_s`.
        field: &'static str,
        /// What is required of it.
        requirement: &'static str,
    },
    /// [`ThrowDistribution::set`] of a name that is no parameter.
    UnknownParameter {
        /// The name asked for.
        name: String,
    },
}

impl fmt::Display for ThrowDistributionError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Invalid { field, requirement } => write!(f, "throw field `{field}`: {requirement}"),
            Self::UnknownParameter { name } => {
                write!(f, "unknown throw parameter `{name}`; the parameters are ")?;
                let ranges = RANGES.iter().map(|(name, _, _)| name);
                for (i, valid) in FIELDS.iter().chain(ranges).enumerate() {
                    write!(f, "{}{valid}", if i == 0 { "" } else { ", " })?;
                }
                Ok(())
            }
        }
    }
}

impl std::error::Error for ThrowDistributionError {}

/// The random part of a throw, before aiming.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Draw {
    release_p: Vector3<f64>,
    target: Vector3<f64>,
    flight_s: f64,
    drag_coefficient: f64,
    spin_rad_s: Vector3<f64>,
    wind_m_s: Vector3<f64>,
}

impl ThrowDistribution {
    /// Sets parameter `name` to `value`: a field of [`FIELDS`], or a range of [`RANGES`]
    /// (both its ends). Values are not checked here, so that the ends of a range can be
    /// moved one at a time: [`validate`](Self::validate) after the last one.
    pub fn set(&mut self, name: &str, value: f64) -> Result<(), ThrowDistributionError> {
        if let Some(&(_, min, max)) = RANGES.iter().find(|(range, _, _)| *range == name) {
            for end in [min, max] {
                *self
                    .field_mut(end)
                    .ok_or(ThrowDistributionError::UnknownParameter { name: end.into() })? = value;
            }
            return Ok(());
        }
        let field =
            self.field_mut(name).ok_or(ThrowDistributionError::UnknownParameter { name: name.into() })?;
        *field = value;
        Ok(())
    }

    /// Checks every field; the first bad one is returned.
    pub fn validate(&self) -> Result<(), ThrowDistributionError> {
        let invalid = |field, requirement| Err(ThrowDistributionError::Invalid { field, requirement });
        if let Some((field, _)) = self.values().find(|(_, value)| !value.is_finite()) {
            return invalid(field, "must be finite");
        }
        let ordered = [
            ("release_distance_max_m", self.release_distance_min_m, self.release_distance_max_m),
            ("release_height_max_m", self.release_height_min_m, self.release_height_max_m),
            ("flight_time_max_s", self.flight_time_min_s, self.flight_time_max_s),
            ("target_x_max_m", self.target_x_min_m, self.target_x_max_m),
            ("target_y_max_m", self.target_y_min_m, self.target_y_max_m),
            ("target_z_max_m", self.target_z_min_m, self.target_z_max_m),
            ("spin_max_rev_s", self.spin_min_rev_s, self.spin_max_rev_s),
            ("wind_max_m_s", self.wind_min_m_s, self.wind_max_m_s),
        ];
        if let Some(&(field, _, _)) = ordered.iter().find(|(_, min, max)| max < min) {
            return invalid(field, "must not be below the range's _min_ field");
        }
        if self.release_distance_min_m <= self.target_z_max_m {
            return invalid(
                "release_distance_min_m",
                "must exceed target_z_max_m: the ball flies toward the robot",
            );
        }
        if self.release_height_min_m < 0.0 {
            return invalid("release_height_min_m", "must be at least 0 m (the floor)");
        }
        if self.release_lateral_m < 0.0 {
            return invalid("release_lateral_m", "must be at least 0");
        }
        if self.flight_time_min_s <= 0.0 {
            return invalid("flight_time_min_s", "must be positive");
        }
        if self.flight_time_max_s > MAX_FLIGHT_TIME_S {
            return invalid("flight_time_max_s", "must be at most 3 s");
        }
        if !(0.0..=1.0).contains(&self.drag_coefficient) {
            return invalid("drag_coefficient", "must be in [0, 1]");
        }
        if !(0.0..=1.0).contains(&self.drag_spread) {
            return invalid("drag_spread", "must be in [0, 1]");
        }
        if self.spin_min_rev_s < 0.0 {
            return invalid("spin_min_rev_s", "must be at least 0");
        }
        if self.spin_max_rev_s > MAX_SPIN_REV_S {
            return invalid("spin_max_rev_s", "must be at most 20 rev/s");
        }
        if !(0.0..=180.0).contains(&self.spin_axis_cap_deg) {
            return invalid("spin_axis_cap_deg", "must be in [0, 180] degrees");
        }
        if self.spin_decay_per_s < 0.0 {
            return invalid("spin_decay_per_s", "must be at least 0");
        }
        if self.wind_min_m_s < 0.0 {
            return invalid("wind_min_m_s", "must be at least 0");
        }
        if self.wind_max_m_s > MAX_WIND_M_S {
            return invalid("wind_max_m_s", "must be at most 10 m/s");
        }
        let positive = [
            ("windup_s", self.windup_s),
            ("arm_length_m", self.arm_length_m),
            ("follow_through_s", self.follow_through_s),
        ];
        if let Some(&(field, _)) = positive.iter().find(|(_, value)| *value <= 0.0) {
            return invalid(field, "must be positive");
        }
        Ok(())
    }

    /// A throw drawn from `rng` and aimed ([`Throw::aimed_with`]) so that the ball, with its
    /// spin and in its wind, reaches the drawn target at the drawn flight time. Draws from
    /// an invalid distribution are meaningless (but never panic): [`validate`](Self::validate) first.
    ///
    /// Every throw takes the same 13 numbers from `rng` in the same order, whatever the
    /// values, so a sweep of one parameter leaves the others' draws unchanged.
    pub fn draw(&self, rng: &mut impl Rng) -> Throw {
        let d = self.sample(rng);
        let spin = Spin { rad_s: d.spin_rad_s, decay_per_s: self.spin_decay_per_s };
        let ball = Ball::paper(d.drag_coefficient);
        let throw = Throw::aimed_with(ball, spin, d.wind_m_s, d.release_p, d.target, d.flight_s);
        let windup = Windup {
            duration_s: self.windup_s,
            radius_m: self.arm_length_m,
            follow_through_s: self.follow_through_s,
        };
        Throw { windup, ..throw }
    }

    /// The random part of [`draw`](Self::draw).
    ///
    /// The spin axis is uniform on the cap of half-angle ψ_max about the backspin axis b: cos ψ
    /// uniform in [cos ψ_max, 1] (equal areas of a sphere have equal heights) and a uniform
    /// azimuth. b = û × ŷ for the throw's horizontal direction û (release → target), since
    /// then ω × u ∝ ŷ lifts the ball: +x for a throw toward −z.
    fn sample(&self, rng: &mut impl Rng) -> Draw {
        let lateral = self.release_lateral_m;
        let release_p = Vector3::new(
            uniform(rng, -lateral, lateral),
            uniform(rng, self.release_height_min_m, self.release_height_max_m),
            uniform(rng, self.release_distance_min_m, self.release_distance_max_m),
        );
        let target = Vector3::new(
            uniform(rng, self.target_x_min_m, self.target_x_max_m),
            uniform(rng, self.target_y_min_m, self.target_y_max_m),
            uniform(rng, self.target_z_min_m, self.target_z_max_m),
        );
        let flight_s = uniform(rng, self.flight_time_min_s, self.flight_time_max_s);
        let drag_coefficient =
            self.drag_coefficient * uniform(rng, 1.0 - self.drag_spread, 1.0 + self.drag_spread);

        let spin_rev_s = uniform(rng, self.spin_min_rev_s, self.spin_max_rev_s);
        let cap_rad = self.spin_axis_cap_deg.to_radians();
        let cos_tilt = uniform(rng, libm::cos(cap_rad), 1.0);
        let azimuth = uniform(rng, 0.0, 2.0 * core::f64::consts::PI);
        let toward = target - release_p;
        let toward = Vector3::new(toward.x, 0.0, toward.z).normalize();
        let backspin = toward.cross(&Vector3::y());
        let side = backspin.cross(&Vector3::y());
        let sin_tilt = libm::sqrt((1.0 - cos_tilt * cos_tilt).max(0.0));
        let axis =
            backspin * cos_tilt + (Vector3::y() * libm::cos(azimuth) + side * libm::sin(azimuth)) * sin_tilt;
        let spin_rad_s = axis * (2.0 * core::f64::consts::PI * spin_rev_s);

        let wind_speed = uniform(rng, self.wind_min_m_s, self.wind_max_m_s);
        let heading = uniform(rng, 0.0, 2.0 * core::f64::consts::PI);
        let wind_m_s = Vector3::new(libm::cos(heading), 0.0, libm::sin(heading)) * wind_speed;
        Draw { release_p, target, flight_s, drag_coefficient, spin_rad_s, wind_m_s }
    }
}

#[cfg(test)]
mod tests;
