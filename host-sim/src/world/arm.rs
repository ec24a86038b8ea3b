//! The true arm (docs/design.md §6): the track + Smart-Six as the world moves it, apart from
//! and richer than the firmware's model.
//!
//! - Kinematics: the firmware's nominal chain with every joint origin perturbed once per
//!   arm, by a translation of `link_translation_error_m` and a rotation of
//!   `link_rotation_error_deg` about random directions, so that the firmware's model is
//!   slightly off.
//! - Commands (q_target, q̇_ff) sent at t act at t + delay + u, u uniform in
//!   [−jitter, jitter), never before the previous one.
//! - Each joint's drive: the position reference is the command extrapolated along its
//!   feed-forward, q_ref(t) = q_target + q̇_ff (t − t_act), as drives interpolate between
//!   setpoints; q̇_ref = q̇_ff + k_pos (q_ref − q); the velocity follows q̇_ref as a
//!   first-order lag τ q̈ = q̇_ref − q̇, clipped to the acceleration and velocity limits;
//!   the position limits are hard stops (velocity zeroed there, counted as a hit).
//! - A drive with no command for longer than its watchdog brakes to rest at its
//!   acceleration limit (its own safe stop) and holds until a command acts again.
//! - The reported joint state is the truth `state_age_s` old, stamped with its time.
//!
//! Time is integer nanoseconds; integration runs in substeps on a fixed grid of absolute
//! time, split exactly at every actuation and watchdog expiry.

use std::collections::VecDeque;

use firmware::robot::{Chain, JointLimits, smart_six_on_track};
use nalgebra::{Isometry3, SVector, Translation3, Unit, UnitQuaternion, Vector3, Vector6};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::noise::{standard_normal_pair, uniform};
use super::{FieldError, require, within};

/// Joints of the arm: the track (prismatic, m) then joints 1–6 (revolute, rad).
pub const JOINTS: usize = 7;

/// A joint-space vector: track (m) then joints 1–6 (rad), or their rates.
pub type JointVector = SVector<f64, JOINTS>;

/// The true arm's parameters; defaults are docs/design.md §6's world and §5's limits.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ArmWorldConfig {
    /// τ of each joint's velocity loop (first-order lag), s.
    pub velocity_lag_s: f64,
    /// Mean time from sending a command to its acting, s.
    pub command_delay_s: f64,
    /// Half-width of the uniform jitter on that delay, s (at most the delay).
    pub command_jitter_s: f64,
    /// Age of the reported joint state, s.
    pub state_age_s: f64,
    /// Size of each joint origin's translation error, m.
    pub link_translation_error_m: f64,
    /// Size of each joint origin's rotation error, degrees.
    pub link_rotation_error_deg: f64,
    /// k_pos of the drives' position loop, 1/s: with the lag, τ s² + s + k_pos = 0,
    /// damping ratio 1/(2√(k_pos τ)) ≈ 0.9 at the default.
    pub position_gain_per_s: f64,
    /// Integration substep, s.
    pub substep_s: f64,
    /// A drive without a command for this long brakes to rest, s.
    pub watchdog_s: f64,
    /// Lower position limits (hard stops).
    #[serde(deserialize_with = "firmware::config::exact::array")]
    pub position_min: [f64; JOINTS],
    /// Upper position limits (hard stops).
    #[serde(deserialize_with = "firmware::config::exact::array")]
    pub position_max: [f64; JOINTS],
    /// Speed limits, per second.
    #[serde(deserialize_with = "firmware::config::exact::array")]
    pub velocity_max: [f64; JOINTS],
    /// Acceleration limits, per second².
    #[serde(deserialize_with = "firmware::config::exact::array")]
    pub acceleration_max: [f64; JOINTS],
}

impl Default for ArmWorldConfig {
    fn default() -> Self {
        let l = JointLimits::smart_six_on_track();
        Self {
            velocity_lag_s: 0.015,
            command_delay_s: 0.006,
            command_jitter_s: 0.001,
            state_age_s: 0.003,
            link_translation_error_m: 0.001,
            link_rotation_error_deg: 0.1,
            position_gain_per_s: 20.0,
            substep_s: 0.000_25,
            watchdog_s: 0.050,
            position_min: l.position_min,
            position_max: l.position_max,
            velocity_max: l.velocity_max,
            acceleration_max: l.acceleration_max,
        }
    }
}

/// Seconds → nanoseconds, for validated (finite, non-negative, bounded) durations.
fn to_ns(s: f64) -> u64 {
    libm::round(s * 1e9) as u64
}

impl ArmWorldConfig {
    /// Checks every field; the first violation is returned.
    pub fn validate(&self) -> Result<(), FieldError> {
        require(within(self.velocity_lag_s, 1e-5, 1.0), "velocity_lag_s", "must be in [1e-5, 1] s")?;
        require(within(self.command_delay_s, 0.0, 1.0), "command_delay_s", "must be in [0, 1] s")?;
        require(
            within(self.command_jitter_s, 0.0, self.command_delay_s),
            "command_jitter_s",
            "must be in [0, command_delay_s]",
        )?;
        require(within(self.state_age_s, 0.0, 1.0), "state_age_s", "must be in [0, 1] s")?;
        require(
            within(self.link_translation_error_m, 0.0, 0.05),
            "link_translation_error_m",
            "must be in [0, 0.05] m",
        )?;
        require(
            within(self.link_rotation_error_deg, 0.0, 5.0),
            "link_rotation_error_deg",
            "must be in [0, 5]°",
        )?;
        require(
            within(self.position_gain_per_s, 0.0, 1e4),
            "position_gain_per_s",
            "must be in [0, 1e4] 1/s",
        )?;
        require(within(self.substep_s, 1e-6, 1e-3), "substep_s", "must be in [1e-6, 1e-3] s")?;
        require(within(self.watchdog_s, 1e-3, 10.0), "watchdog_s", "must be in [1e-3, 10] s")?;
        require(
            (0..JOINTS).all(|i| {
                let (lo, hi) = (self.position_min[i], self.position_max[i]);
                lo.is_finite() && hi.is_finite() && lo < hi
            }),
            "position_min",
            "must be finite and below position_max, joint by joint",
        )?;
        require(
            self.velocity_max.iter().all(|v| v.is_finite() && *v > 0.0),
            "velocity_max",
            "must be finite and > 0",
        )?;
        require(
            self.acceleration_max.iter().all(|a| a.is_finite() && *a > 0.0),
            "acceleration_max",
            "must be finite and > 0",
        )
    }
}

/// The arm's joint state as its controller reports it: the truth at `stamp_ns`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReportedArmState {
    /// When this state was true, ns.
    pub stamp_ns: u64,
    /// Joint positions.
    pub q: JointVector,
    /// Joint velocities.
    pub qdot: JointVector,
}

/// A command on its way to, or at, the drives.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Command {
    act_ns: u64,
    q_target: JointVector,
    qdot_ff: JointVector,
}

/// The simulated arm: explicit state advanced by [`SimArm::advance_to`].
#[derive(Clone, Debug)]
pub struct SimArm {
    config: ArmWorldConfig,
    chain: Chain<JOINTS>,
    rng: ChaCha8Rng,
    delay_ns: u64,
    substep_ns: u64,
    age_ns: u64,
    watchdog_ns: u64,
    t_ns: u64,
    q: JointVector,
    qdot: JointVector,
    pending: VecDeque<Command>,
    active: Option<Command>,
    last_act_ns: u64,
    at_stop: [bool; JOINTS],
    hits: [u32; JOINTS],
    /// Past truth (stamp, q, q̇), oldest first, reaching back at least `age_ns`.
    history: VecDeque<(u64, JointVector, JointVector)>,
}

/// A direction uniform on the unit sphere (normalized Gaussian triple).
fn random_direction(rng: &mut impl Rng) -> Unit<Vector3<f64>> {
    let (x, y) = standard_normal_pair(rng);
    let (z, _) = standard_normal_pair(rng);
    Unit::try_new(Vector3::new(x, y, z), 1e-12).unwrap_or(Vector3::x_axis())
}

/// The true chain: each joint origin O_i becomes O_i · δ_i, δ_i a translation of
/// `translation_m` and a rotation of `rotation_rad`, each about a random direction.
fn perturbed_chain(
    nominal: &Chain<JOINTS>,
    translation_m: f64,
    rotation_rad: f64,
    rng: &mut impl Rng,
) -> Chain<JOINTS> {
    let mut chain = *nominal;
    for joint in chain.joints.iter_mut() {
        let shift = random_direction(rng).into_inner() * translation_m;
        let turn = UnitQuaternion::from_axis_angle(&random_direction(rng), rotation_rad);
        joint.origin *= Isometry3::from_parts(Translation3::from(shift), turn);
    }
    chain
}

impl SimArm {
    /// An arm at rest at `q0` at time 0, its true chain drawn from `rng` (which then
    /// draws the command jitter).
    pub fn new(config: &ArmWorldConfig, q0: JointVector, mut rng: ChaCha8Rng) -> Result<Self, FieldError> {
        config.validate()?;
        for i in 0..JOINTS {
            require(
                within(q0[i], config.position_min[i], config.position_max[i]),
                &format!("q0[{i}]"),
                "must be finite and within the position limits",
            )?;
        }
        let chain = perturbed_chain(
            &smart_six_on_track(),
            config.link_translation_error_m,
            config.link_rotation_error_deg.to_radians(),
            &mut rng,
        );
        let qdot = JointVector::zeros();
        let mut history = VecDeque::new();
        history.push_back((0, q0, qdot));
        Ok(Self {
            config: *config,
            chain,
            rng,
            delay_ns: to_ns(config.command_delay_s),
            substep_ns: to_ns(config.substep_s).max(1),
            age_ns: to_ns(config.state_age_s),
            watchdog_ns: to_ns(config.watchdog_s),
            t_ns: 0,
            q: q0,
            qdot,
            pending: VecDeque::new(),
            active: None,
            last_act_ns: 0,
            at_stop: [false; JOINTS],
            hits: [0; JOINTS],
            history,
        })
    }

    /// Sends a command at `sent_ns`; it acts at sent + delay + u, u uniform in
    /// [−jitter, jitter), and never before the previous command (the link keeps order).
    /// A non-finite command is refused (the drives never see it).
    pub fn command(
        &mut self,
        sent_ns: u64,
        q_target: JointVector,
        qdot_ff: JointVector,
    ) -> Result<(), FieldError> {
        for i in 0..JOINTS {
            require(q_target[i].is_finite(), &format!("q_target[{i}]"), "must be finite")?;
            require(qdot_ff[i].is_finite(), &format!("qdot_ff[{i}]"), "must be finite")?;
        }
        let j = self.config.command_jitter_s;
        let jitter_ns = libm::round(uniform(&mut self.rng, -j, j) * 1e9) as i128;
        let act = (sent_ns as i128 + self.delay_ns as i128 + jitter_ns).clamp(0, u64::MAX as i128) as u64;
        let act_ns = act.max(self.last_act_ns);
        self.last_act_ns = act_ns;
        self.pending.push_back(Command { act_ns, q_target, qdot_ff });
        Ok(())
    }

    /// Advances the truth to `t_ns` (no-op for a time already passed).
    pub fn advance_to(&mut self, t_ns: u64) {
        while self.t_ns < t_ns {
            while let Some(c) = self.pending.front().copied().filter(|c| c.act_ns <= self.t_ns) {
                self.pending.pop_front();
                self.active = Some(c);
            }
            let grid = (self.t_ns / self.substep_ns).saturating_add(1).saturating_mul(self.substep_ns);
            let mut end = t_ns.min(grid);
            if let Some(c) = self.pending.front() {
                end = end.min(c.act_ns);
            }
            if let Some(c) = self.active {
                let expiry = c.act_ns.saturating_add(self.watchdog_ns);
                if expiry > self.t_ns {
                    end = end.min(expiry);
                }
            }
            self.step(end - self.t_ns);
            self.t_ns = end;
            self.history.push_back((self.t_ns, self.q, self.qdot));
        }
        let oldest_needed = self.t_ns.saturating_sub(self.age_ns);
        while self.history.len() >= 2 && self.history[1].0 <= oldest_needed {
            self.history.pop_front();
        }
    }

    /// The command the drives follow now, unless none has acted within the watchdog.
    fn live_command(&self) -> Option<Command> {
        self.active.filter(|c| self.t_ns.saturating_sub(c.act_ns) < self.watchdog_ns)
    }

    /// One substep of `dt_ns` under a fixed command. The lag's exact discretisation for a
    /// reference held over the step: q̇⁺ = q̇ + (q̇_ref − q̇)(1 − e^(−dt/τ)), the change
    /// clipped to ±a_max dt, the result to ±v_max; positions by the trapezoid rule.
    fn step(&mut self, dt_ns: u64) {
        let dt_s = dt_ns as f64 * 1e-9;
        let follow = 1.0 - libm::exp(-dt_s / self.config.velocity_lag_s);
        let command = self.live_command();
        let c = &self.config;
        for i in 0..JOINTS {
            let v = self.qdot[i];
            let dv_max = c.acceleration_max[i] * dt_s;
            let mut next = match command {
                Some(cmd) => {
                    let since_s = (self.t_ns - cmd.act_ns) as f64 * 1e-9;
                    let q_ref = cmd.q_target[i] + cmd.qdot_ff[i] * since_s;
                    let v_ref = cmd.qdot_ff[i] + c.position_gain_per_s * (q_ref - self.q[i]);
                    let dv = ((v_ref - v) * follow).clamp(-dv_max, dv_max);
                    (v + dv).clamp(-c.velocity_max[i], c.velocity_max[i])
                }
                // The drive's own safe stop: brake at the acceleration limit.
                None => v - v.clamp(-dv_max, dv_max),
            };
            let mut q = self.q[i] + 0.5 * (v + next) * dt_s;
            let (lo, hi) = (c.position_min[i], c.position_max[i]);
            let clamped = q < lo || q > hi;
            if clamped {
                q = q.clamp(lo, hi);
                next = 0.0;
                if !self.at_stop[i] {
                    self.hits[i] += 1;
                }
            }
            // At the stop from a contact until the joint leaves it.
            self.at_stop[i] = clamped || (self.at_stop[i] && (q == lo || q == hi));
            self.q[i] = q;
            self.qdot[i] = next;
        }
    }

    /// The joint state as reported: the newest truth at least `state_age_s` old, stamped
    /// with its time (exactly now − age when now and the age lie on the substep grid).
    pub fn reported_state(&self) -> ReportedArmState {
        let cutoff = self.t_ns.saturating_sub(self.age_ns);
        let (stamp_ns, q, qdot) = self
            .history
            .iter()
            .rev()
            .find(|s| s.0 <= cutoff)
            .or(self.history.front())
            .copied()
            .unwrap_or((self.t_ns, self.q, self.qdot));
        ReportedArmState { stamp_ns, q, qdot }
    }

    /// The current time of the truth, ns.
    pub fn now_ns(&self) -> u64 {
        self.t_ns
    }

    /// True joint positions now.
    pub fn q(&self) -> JointVector {
        self.q
    }

    /// True joint velocities now.
    pub fn qdot(&self) -> JointVector {
        self.qdot
    }

    /// The true chain (world → camera), perturbed from the firmware's nominal one.
    pub fn true_chain(&self) -> &Chain<JOINTS> {
        &self.chain
    }

    /// The true camera pose in the world (the chain's tool frame is the camera frame).
    pub fn camera_pose(&self) -> Isometry3<f64> {
        self.chain.tool_pose(&self.q)
    }

    /// The true camera twist in the world, [ṗ; ω] = J_true(q) q̇.
    pub fn camera_velocity(&self) -> Vector6<f64> {
        self.chain.jacobian(&self.q) * self.qdot
    }

    /// Whether the drives are in their own safe stop (no command, or none within the
    /// watchdog).
    pub fn in_safe_stop(&self) -> bool {
        self.live_command().is_none()
    }

    /// Hard-stop contacts so far, all joints.
    pub fn limit_hits(&self) -> u32 {
        self.hits.iter().sum()
    }

    /// Hard-stop contacts so far, joint by joint.
    pub fn limit_hits_by_joint(&self) -> [u32; JOINTS] {
        self.hits
    }
}

#[cfg(test)]
mod tests;
