//! Every parameter of the catcher: the method's parts and the schedule that joins them.

use serde::{Deserialize, Serialize};

use crate::camera::Intrinsics;
use crate::config::{ConfigError, EstimatorConfig, above_up_to, require, within};
use crate::control::ServoConfig;
use crate::estimate::{ObservationBuffer, ThrowPrior};
use crate::hand::HandConfig;
use crate::plan::InterceptionConfig;
use crate::robot::RobotConfig;
use crate::supervisor::SupervisorConfig;
use crate::vision::VisionConfig;

/// Most reachability steps the planner may take in one tick.
pub const MAX_REACH_STEPS_PER_TICK: u32 = 64;

/// The whole configuration; each table of the config file is one field.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CatcherConfig {
    /// `[estimator]`: the trajectory estimator.
    pub estimator: EstimatorConfig,
    /// `[vision]`: colour classes, blob filters, the dynamic RoI, the release detector.
    pub vision: VisionConfig,
    /// `[camera]`: the calibrated intrinsics and distortion.
    pub camera: Intrinsics,
    /// `[servo]`: gains and thresholds of the visual servoing laws (5)–(6).
    pub servo: ServoConfig,
    /// `[interception]`: the candidates of the catch-point choice.
    pub interception: InterceptionConfig,
    /// `[robot]`: home pose, camera offset and joint limits.
    pub robot: RobotConfig,
    /// `[hand]`: finger poses and the closing time.
    pub hand: HandConfig,
    /// `[prior]`: the statistical prior of throws (Sec. IV-D).
    pub prior: ThrowPrior,
    /// `[catch]`: the schedule and the decisions between the parts.
    pub catch: CatchConfig,
    /// `[supervisor]`: what the checks tolerate. Last: new in log format 5.
    pub supervisor: SupervisorConfig,
}

/// The schedule (docs/design.md §3) and the state machine's thresholds.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CatchConfig {
    /// Length of the initial baseline, m.
    pub baseline_length_m: f64,
    /// Its duration, s.
    pub baseline_duration_s: f64,
    /// Sightings before the first (linear) estimate: n_l.
    pub linear_after_observations: usize,
    /// A refinement run takes its snapshot every this many ticks, and publishes on the
    /// last tick of a period (logical execution time).
    pub publish_period_ticks: u32,
    /// Reachability steps of the interception search per tick.
    pub reach_steps_per_tick: u32,
    /// Added to a frame's mid-exposure stamp before the pose lookup: a known camera
    /// clock offset, ns.
    pub camera_time_offset_ns: i64,
    /// Added to an arm state's stamp: a known arm clock offset, ns.
    pub arm_time_offset_ns: i64,
    /// How far past the newest arm state a frame's pose may be extrapolated, ns.
    pub max_pose_extrapolation_ns: u64,
    /// Time from the release to the frame that declared it, s (the prior's clock).
    pub release_lead_s: f64,
    /// No ball seen for this long while tracking: track lost, s.
    pub lost_track_s: f64,
    /// The stable rule (docs/design.md §4): 3σ of the catch point under this, m …
    pub stable_three_sigma_m: f64,
    /// … and it moved less than this …, m
    pub stable_motion_m: f64,
    /// … over this window, s.
    pub stable_window_s: f64,
    /// Commit anyway when the catch is this near, s.
    pub commit_before_s: f64,
    /// Stop turning the camera toward the ball this long before contact, s.
    pub freeze_rotation_s: f64,
    /// After contact, the hand decelerates to rest over this time, s.
    pub stop_s: f64,
    /// Unreachable searches in a row before the throw is given up as out of reach.
    pub out_of_reach_searches: u32,
    /// No arm state for this long: a fault, ns.
    pub arm_timeout_ns: u64,
    /// An arm state this far outside the joint limits is invalid (m or rad).
    pub joint_limit_margin: f64,
    /// Null-space gain K_r of (7).
    pub null_space_gain: f64,
    /// Weight of each joint's distance from its limits in q̇_r's cost (the track's is
    /// high: it is the slowest axis).
    #[serde(deserialize_with = "crate::config::exact::array")]
    pub joint_weights: [f64; 7],
    /// Weight of the manipulability term of q̇_r's cost.
    pub singularity_weight: f64,
    /// Metric of the least-norm task solution, per joint (all 1: the paper's plain J⁺; a
    /// heavier track hands its share to the arm's joints).
    #[serde(deserialize_with = "crate::config::exact::array")]
    pub joint_metric: [f64; 7],
}

impl Default for CatchConfig {
    fn default() -> Self {
        Self {
            baseline_length_m: 0.30,
            baseline_duration_s: 0.35,
            linear_after_observations: 40,
            publish_period_ticks: 4,
            reach_steps_per_tick: 24,
            camera_time_offset_ns: 0,
            arm_time_offset_ns: 0,
            max_pose_extrapolation_ns: 10_000_000,
            release_lead_s: 0.03,
            lost_track_s: 0.15,
            stable_three_sigma_m: 0.05,
            stable_motion_m: 0.01,
            stable_window_s: 0.05,
            commit_before_s: 0.30,
            freeze_rotation_s: 0.06,
            stop_s: 0.30,
            out_of_reach_searches: 4,
            arm_timeout_ns: 20_000_000,
            joint_limit_margin: 0.05,
            null_space_gain: 1.0,
            joint_weights: [10.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0],
            singularity_weight: 1e-3,
            joint_metric: [25.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0],
        }
    }
}

impl CatchConfig {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        // Each range is what a real arm catching a thrown ball can use, not only finite.
        let s = |x: f64, hi: f64| above_up_to(x, 0.0, hi);
        require(s(self.baseline_length_m, 1.0), "catch.baseline_length_m", "must be in (0, 1] m")?;
        require(s(self.baseline_duration_s, 2.0), "catch.baseline_duration_s", "must be in (0, 2] s")?;
        require(
            (6..=<ObservationBuffer>::CAPACITY).contains(&self.linear_after_observations),
            "catch.linear_after_observations",
            "must be in 6..=512",
        )?;
        require(
            (1..=100).contains(&self.publish_period_ticks),
            "catch.publish_period_ticks",
            "must be in 1..=100",
        )?;
        require(
            (1..=MAX_REACH_STEPS_PER_TICK).contains(&self.reach_steps_per_tick),
            "catch.reach_steps_per_tick",
            "must be in 1..=64",
        )?;
        for (x, field) in [
            (self.camera_time_offset_ns, "catch.camera_time_offset_ns"),
            (self.arm_time_offset_ns, "catch.arm_time_offset_ns"),
        ] {
            require(x.unsigned_abs() <= 1_000_000_000, field, "must be within ±1 s")?;
        }
        require(
            self.max_pose_extrapolation_ns <= 100_000_000,
            "catch.max_pose_extrapolation_ns",
            "must be at most 100 ms",
        )?;
        require(within(self.release_lead_s, 0.0, 1.0), "catch.release_lead_s", "must be in [0, 1] s")?;
        require(s(self.lost_track_s, 2.0), "catch.lost_track_s", "must be in (0, 2] s")?;
        require(s(self.stable_three_sigma_m, 1.0), "catch.stable_three_sigma_m", "must be in (0, 1] m")?;
        require(s(self.stable_motion_m, 1.0), "catch.stable_motion_m", "must be in (0, 1] m")?;
        require(s(self.stable_window_s, 2.0), "catch.stable_window_s", "must be in (0, 2] s")?;
        require(s(self.commit_before_s, 2.0), "catch.commit_before_s", "must be in (0, 2] s")?;
        require(within(self.freeze_rotation_s, 0.0, 2.0), "catch.freeze_rotation_s", "must be in [0, 2] s")?;
        require(s(self.stop_s, 5.0), "catch.stop_s", "must be in (0, 5] s")?;
        require(
            (1..=1000).contains(&self.out_of_reach_searches),
            "catch.out_of_reach_searches",
            "must be in 1..=1000",
        )?;
        require(
            (2_000_000..=1_000_000_000).contains(&self.arm_timeout_ns),
            "catch.arm_timeout_ns",
            "must be from one tick (2 ms) to 1 s",
        )?;
        require(
            within(self.joint_limit_margin, 0.0, 0.5),
            "catch.joint_limit_margin",
            "must be in [0, 0.5] m or rad",
        )?;
        require(within(self.null_space_gain, 0.0, 100.0), "catch.null_space_gain", "must be in [0, 100]")?;
        require(
            self.joint_weights.iter().all(|&w| within(w, 0.0, 1e3)),
            "catch.joint_weights",
            "must be in [0, 1000]",
        )?;
        require(
            within(self.singularity_weight, 0.0, 1e3),
            "catch.singularity_weight",
            "must be in [0, 1000]",
        )?;
        require(
            self.joint_metric.iter().all(|&m| above_up_to(m, 0.0, 1e3)),
            "catch.joint_metric",
            "must be in (0, 1000]",
        )
    }
}

/// `--reduced-speed`: the Cartesian cap of the hand and the elbow, m/s (ISO 10218-1's
/// reduced speed) …
pub const REDUCED_SPEED_M_S: f64 = 0.25;
/// … and the share of each joint's speed limit kept.
pub const REDUCED_JOINT_SPEED: f64 = 0.25;

impl CatcherConfig {
    /// This config at commissioning speed: the hand and the elbow capped at
    /// [`REDUCED_SPEED_M_S`], the joints at [`REDUCED_JOINT_SPEED`] of their speed limits.
    pub fn at_reduced_speed(mut self) -> Self {
        self.supervisor.cartesian_speed_max_m_s = Some(REDUCED_SPEED_M_S);
        self.robot.velocity_max = self.robot.velocity_max.map(|v| v * REDUCED_JOINT_SPEED);
        self
    }

    /// Checks every table; the first bad field is returned.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.estimator.validate()?;
        self.vision.validate()?;
        self.camera.validate()?;
        self.servo.validate()?;
        self.interception.validate()?;
        self.robot.validate()?;
        self.hand.validate()?;
        self.prior.validate()?;
        self.catch.validate()?;
        self.supervisor.validate()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::supervisor::{KeepOut, KeepOutBox};

    /// Values that are finite but no real cell can have (issue 16, defect 6), each refused
    /// with its field named.
    #[test]
    fn implausible_values_are_refused_by_name() {
        type Breaker = fn(&mut CatcherConfig);
        let cases: [(Breaker, &str); 17] = [
            (|c| c.camera.fx_px = 1e-300, "camera.fx_px"),
            (|c| c.camera.fx_px = 1e300, "camera.fx_px"),
            (|c| c.camera.fy_px = 4.0 * c.camera.fx_px, "camera.fy_px"),
            (|c| c.camera.cx_px = -1e300, "camera.cx_px"),
            (|c| c.camera.cy_px = 376.0, "camera.cy_px"),
            (|c| c.camera.k1 = 1e300, "camera.k1"),
            (|c| c.camera.k1 = -1e300, "camera.k1"),
            // Within the coarse bound, but it folds the image: not invertible at the corners.
            (|c| c.camera.k1 = -20.0, "camera.k1"),
            (|c| c.estimator.min_observations = usize::MAX, "estimator.min_observations"),
            (|c| c.estimator.gravity_m_s2.y = -1.62, "estimator.gravity_m_s2"),
            (|c| c.prior.mean[2] = -1e300, "prior.mean"),
            (|c| c.prior.covariance[0][0] = 1e300, "prior.covariance"),
            (|c| c.catch.baseline_length_m = 1e300, "catch.baseline_length_m"),
            (|c| c.catch.arm_timeout_ns = u64::MAX, "catch.arm_timeout_ns"),
            (|c| c.supervisor.hand_radius_m = f64::NAN, "supervisor.hand_radius_m"),
            (|c| c.supervisor.hand_radius_m = 2.0, "supervisor.hand_radius_m"),
            // An inverted box (min above max in y): nothing could be inside it.
            (
                |c| {
                    let floor = KeepOutBox { min: [-1.0, 0.05, -1.0], max: [1.0, 0.0, 1.0] };
                    c.supervisor.keep_out = KeepOut::from_slice(&[floor]).unwrap();
                },
                "supervisor.keep_out",
            ),
        ];
        assert_eq!(CatcherConfig::default().validate(), Ok(()));
        for (breaker, field) in cases {
            let mut c = CatcherConfig::default();
            breaker(&mut c);
            assert_eq!(c.validate().map_err(|e| e.field), Err(field));
        }
    }
}
