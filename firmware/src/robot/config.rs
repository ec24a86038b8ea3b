//! The arm's configurable data (docs/design.md §5): home pose, camera offset and joint limits,
//! read from the `[robot]` table of the config file.

use nalgebra::SVector;
use serde::{Deserialize, Serialize};

use super::{Chain, HOME, JointLimits, smart_six::smart_six_on_track_with_camera};
use crate::config::{ConfigError, require};

/// Track + Smart-Six data; the defaults are docs/design.md §5's (the accelerations are
/// assumptions, to be replaced by measured ones), the position limits a margin inside
/// the hard stops.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RobotConfig {
    /// Rest pose: track (m) and joints 1–6 (rad).
    #[serde(deserialize_with = "crate::config::exact::array")]
    pub home: [f64; 7],
    /// Camera (palm centre) distance along the flange's z, m.
    pub camera_offset_m: f64,
    /// Lower position limits.
    #[serde(deserialize_with = "crate::config::exact::array")]
    pub position_min: [f64; 7],
    /// Upper position limits.
    #[serde(deserialize_with = "crate::config::exact::array")]
    pub position_max: [f64; 7],
    /// Speed limits, per second.
    #[serde(deserialize_with = "crate::config::exact::array")]
    pub velocity_max: [f64; 7],
    /// Acceleration limits, per second².
    #[serde(deserialize_with = "crate::config::exact::array")]
    pub acceleration_max: [f64; 7],
    /// Command-to-motion response of the arm, s (reserved when braking toward a limit).
    pub response_s: f64,
}

/// Software limits sit this far inside the hard stops (m for the track, rad for the
/// joints): the arm's position loop overshoots a braking command by up to ~1°.
const SOFT_LIMIT_MARGIN: [f64; 7] = [0.01, 0.03, 0.03, 0.03, 0.03, 0.03, 0.03];

impl Default for RobotConfig {
    fn default() -> Self {
        let l = JointLimits::smart_six_on_track();
        Self {
            home: HOME,
            camera_offset_m: super::smart_six::CAMERA_OFFSET_M,
            position_min: core::array::from_fn(|i| l.position_min[i] + SOFT_LIMIT_MARGIN[i]),
            position_max: core::array::from_fn(|i| l.position_max[i] - SOFT_LIMIT_MARGIN[i]),
            velocity_max: l.velocity_max,
            acceleration_max: l.acceleration_max,
            response_s: l.response_s,
        }
    }
}

impl RobotConfig {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let finite = |a: &[f64; 7]| a.iter().all(|x| x.is_finite());
        require(
            finite(&self.position_min)
                && finite(&self.position_max)
                && (0..7).all(|i| self.position_min[i] < self.position_max[i]),
            "robot.position_min",
            "must be finite and below position_max, joint by joint",
        )?;
        require(
            self.velocity_max.iter().all(|v| v.is_finite() && *v > 0.0),
            "robot.velocity_max",
            "must be finite and > 0",
        )?;
        require(
            self.acceleration_max.iter().all(|a| a.is_finite() && *a > 0.0),
            "robot.acceleration_max",
            "must be finite and > 0",
        )?;
        require(
            (0..7).all(|i| (self.position_min[i]..=self.position_max[i]).contains(&self.home[i])),
            "robot.home",
            "must lie within the position limits",
        )?;
        require((0.0..=0.2).contains(&self.response_s), "robot.response_s", "must be in [0, 0.2] s")?;
        require((0.0..=0.5).contains(&self.camera_offset_m), "robot.camera_offset_m", "must be in [0, 0.5] m")
    }

    /// The joint limits.
    pub fn limits(&self) -> JointLimits<7> {
        JointLimits {
            position_min: self.position_min,
            position_max: self.position_max,
            velocity_max: self.velocity_max,
            acceleration_max: self.acceleration_max,
            response_s: self.response_s,
        }
    }

    /// The chain, to the camera.
    pub fn chain(&self) -> Chain<7> {
        smart_six_on_track_with_camera(self.camera_offset_m)
    }

    /// The home pose.
    pub fn home(&self) -> SVector<f64, 7> {
        SVector::from_column_slice(&self.home)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_the_built_in_arm_and_bad_fields_are_named() {
        let c = RobotConfig::default();
        assert_eq!(c.validate(), Ok(()));
        let hard = JointLimits::smart_six_on_track();
        let soft = c.limits();
        for i in 0..7 {
            assert!(
                hard.position_min[i] < soft.position_min[i] && soft.position_max[i] < hard.position_max[i]
            );
        }
        assert_eq!((soft.velocity_max, soft.acceleration_max), (hard.velocity_max, hard.acceleration_max));
        assert_eq!(c.chain(), crate::robot::smart_six_on_track());
        let mut bad = c;
        bad.home[3] = 0.5; // joint 3 allows −2.967 … 0
        assert_eq!(bad.validate().unwrap_err().field, "robot.home");
        let mut bad = c;
        bad.velocity_max[2] = 0.0;
        assert_eq!(bad.validate().unwrap_err().field, "robot.velocity_max");
    }
}
