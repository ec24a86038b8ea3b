//! The whole simulated world's configuration, as a world file's `[world.*]` tables give it
//! (docs/world.md): every part's own config, the run around a throw and the injected
//! faults.

use serde::{Deserialize, Serialize};

use super::{FieldError, require, within};

use super::arm::ArmWorldConfig;
use super::contact::ContactConfig;
use super::hand::HandWorldConfig;
use super::judge::JudgeConfig;
use super::sensor::CameraWorldConfig;
use super::throw::Scripted;
use super::thrower::ThrowDistribution;

/// The whole simulated world's configuration: `[world.*]` tables.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct WorldConfig {
    /// `[world.throw]`: the thrower's distribution.
    pub throw: ThrowDistribution,
    /// `[world.camera]`: the hand camera, its timing and its calibration error.
    pub camera: CameraWorldConfig,
    /// `[world.arm]`: the true arm's dynamics, delays and model error.
    pub arm: ArmWorldConfig,
    /// `[world.hand]`: the true hand.
    pub hand: HandWorldConfig,
    /// `[world.contact]`: the hand–ball contact physics.
    pub contact: ContactConfig,
    /// `[world.judge]`: what counts as intercepted and caught.
    pub judge: JudgeConfig,
    /// `[world.timing]`: the run around one throw.
    pub timing: TimingConfig,
    /// `[world.faults]`: devices that fail on purpose.
    pub faults: FaultConfig,
    /// The oracle analysis (top-level `oracle = true`; for analysis only): from the release
    /// on, the firmware's estimator publishes the world's true ball state with the throw's
    /// true drag in place of its own fit; the rest of the catcher is unchanged. A campaign
    /// with it gives the best this arm, hand and strategy can do.
    pub oracle: bool,
    /// Throws to run instead of drawing them (a scenario file's), by index.
    #[serde(skip)]
    pub scripted: Vec<Scripted>,
}

/// Injected device failures, for the safe-stop tests and demonstrations.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FaultConfig {
    /// The camera stops answering (unplugged) at this time, s.
    pub camera_fails_at_s: Option<f64>,
    /// The arm's controller stops answering at this time, s.
    pub arm_fails_at_s: Option<f64>,
    /// From this time on the camera no longer sees the ball (something in the way), s.
    pub ball_occluded_from_s: Option<f64>,
}

/// The latest time a fault may be set for, s: an hour, far past any throw.
const LATEST_FAULT_S: f64 = 3600.0;

impl FaultConfig {
    /// Every time set is finite and in [0, an hour].
    pub fn validate(&self) -> Result<(), FieldError> {
        for (at_s, field) in [
            (self.camera_fails_at_s, "camera_fails_at_s"),
            (self.arm_fails_at_s, "arm_fails_at_s"),
            (self.ball_occluded_from_s, "ball_occluded_from_s"),
        ] {
            require(at_s.is_none_or(|t| within(t, 0.0, LATEST_FAULT_S)), field, "must be in [0, 3600] s")?;
        }
        Ok(())
    }

    /// Whether a device set to fail at `at_s` has failed by `now_ns`.
    pub fn failed(at_s: Option<f64>, now_ns: u64) -> bool {
        at_s.is_some_and(|t| now_ns as f64 * 1e-9 >= t)
    }
}

/// The run around one throw.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TimingConfig {
    /// The thrower holds the ball in view this long before releasing it, s.
    pub hold_s: f64,
    /// The run ends this long after the firmware finishes (the ball settles in the hand
    /// before the judge's check move), s.
    pub after_done_s: f64,
    /// Or at the latest this long after the release, s.
    pub max_after_release_s: f64,
    /// Ticks between two finger-state readings (16 servos polled one by one, ≈10 ms).
    pub hand_poll_ticks: u64,
}

impl TimingConfig {
    /// Times a throw's run can have, and a hand polled at least once a second.
    pub fn validate(&self) -> Result<(), FieldError> {
        require(within(self.hold_s, 0.0, 10.0), "hold_s", "must be in [0, 10] s")?;
        require(within(self.after_done_s, 0.0, 10.0), "after_done_s", "must be in [0, 10] s")?;
        require(
            within(self.max_after_release_s, 0.1, 60.0),
            "max_after_release_s",
            "must be in [0.1, 60] s",
        )?;
        require((1..=500).contains(&self.hand_poll_ticks), "hand_poll_ticks", "must be in 1..=500 ticks")
    }
}

impl Default for TimingConfig {
    fn default() -> Self {
        Self { hold_s: 0.3, after_done_s: 0.3, max_after_release_s: 3.0, hand_poll_ticks: 5 }
    }
}
