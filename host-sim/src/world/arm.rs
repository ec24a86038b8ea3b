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
    pub position_min: [f64; JOINTS],
    /// Upper position limits (hard stops).
    pub position_max: [f64; JOINTS],
    /// Speed limits, per second.
    pub velocity_max: [f64; JOINTS],
    /// Acceleration limits, per second².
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
mod tests {
    use super::*;
    use firmware::robot::home;
    use rand::{RngExt, SeedableRng};

    const MS: u64 = 1_000_000;
    const SUB: u64 = 250_000;

    fn arm(config: &ArmWorldConfig, seed: u64) -> SimArm {
        SimArm::new(config, home(), ChaCha8Rng::seed_from_u64(seed)).unwrap()
    }

    fn vector(x: [f64; JOINTS]) -> JointVector {
        JointVector::from_column_slice(&x)
    }

    #[test]
    fn defaults_are_the_design_world_and_bad_fields_are_named() {
        let c = ArmWorldConfig::default();
        assert_eq!(c.validate(), Ok(()));
        assert_eq!(
            (c.velocity_lag_s, c.command_delay_s, c.command_jitter_s, c.state_age_s),
            (0.015, 0.006, 0.001, 0.003)
        );
        assert_eq!((c.link_translation_error_m, c.link_rotation_error_deg), (0.001, 0.1));
        let l = JointLimits::smart_six_on_track();
        assert_eq!((c.velocity_max, c.acceleration_max), (l.velocity_max, l.acceleration_max));
        let bad = |f: &dyn Fn(&mut ArmWorldConfig)| {
            let mut c = ArmWorldConfig::default();
            f(&mut c);
            c.validate().unwrap_err().field
        };
        assert_eq!(bad(&|c| c.velocity_lag_s = 0.0), "velocity_lag_s");
        assert_eq!(bad(&|c| c.command_delay_s = f64::NAN), "command_delay_s");
        assert_eq!(bad(&|c| c.command_jitter_s = 0.007), "command_jitter_s");
        assert_eq!(bad(&|c| c.state_age_s = -1e-3), "state_age_s");
        assert_eq!(bad(&|c| c.link_rotation_error_deg = f64::INFINITY), "link_rotation_error_deg");
        assert_eq!(bad(&|c| c.substep_s = 0.0), "substep_s");
        assert_eq!(bad(&|c| c.watchdog_s = 0.0), "watchdog_s");
        assert_eq!(bad(&|c| c.position_max[3] = -3.0), "position_min");
        assert_eq!(bad(&|c| c.acceleration_max[6] = 0.0), "acceleration_max");
        // TOML: missing fields take the defaults, unknown ones are refused.
        let partial: ArmWorldConfig = toml::from_str("velocity_lag_s = 0.02").unwrap();
        assert_eq!(partial, ArmWorldConfig { velocity_lag_s: 0.02, ..c });
        assert!(toml::from_str::<ArmWorldConfig>("lag = 0.02").is_err());
        let text = toml::to_string(&c).unwrap();
        assert_eq!(toml::from_str::<ArmWorldConfig>(&text).unwrap(), c);
    }

    #[test]
    fn bad_poses_and_commands_are_refused_by_name() {
        let c = ArmWorldConfig::default();
        let mut q0 = home();
        q0[3] = 0.5; // joint 3 allows −2.967 … 0
        let e = SimArm::new(&c, q0, ChaCha8Rng::seed_from_u64(0)).unwrap_err();
        assert_eq!(e.field, "q0[3]");
        q0[3] = f64::NAN;
        assert_eq!(SimArm::new(&c, q0, ChaCha8Rng::seed_from_u64(0)).unwrap_err().field, "q0[3]");
        let mut a = arm(&c, 0);
        let mut v = JointVector::zeros();
        v[5] = f64::INFINITY;
        assert_eq!(a.command(0, home(), v).unwrap_err().field, "qdot_ff[5]");
        assert_eq!(a.command(0, v, JointVector::zeros()).unwrap_err().field, "q_target[5]");
        a.advance_to(100 * MS);
        assert_eq!(a.q(), home());
        assert!(a.in_safe_stop());
    }

    #[test]
    fn the_velocity_step_response_is_the_first_order_lag() {
        // No position loop and no jitter: q̇ = v (1 − e^(−t/τ)), q = v (t − τ (1 − e^(−t/τ))).
        let c = ArmWorldConfig {
            position_gain_per_s: 0.0,
            command_jitter_s: 0.0,
            watchdog_s: 1.0,
            ..Default::default()
        };
        let mut a = arm(&c, 1);
        // Every joint within its acceleration limit: v/τ < a_max.
        let v = vector([0.04, 0.15, -0.15, 0.2, 0.4, -0.4, 0.5]);
        let q0 = a.q();
        a.command(0, q0, v).unwrap();
        let tau = c.velocity_lag_s;
        for k in 0..400u64 {
            let t_ns = 6 * MS + k * SUB;
            a.advance_to(t_ns);
            let t = (k * SUB) as f64 * 1e-9;
            let e = libm::exp(-t / tau);
            for i in 0..JOINTS {
                let qdot = v[i] * (1.0 - e);
                let q = q0[i] + v[i] * (t - tau * (1.0 - e));
                assert!((a.qdot()[i] - qdot).abs() < 1e-12, "q̇{i} at {t}: {} vs {qdot}", a.qdot()[i]);
                // The trapezoid rule's error, Σ dt³/12 |q⃛| ≤ t dt² v / (12 τ²).
                let bound = 1e-12 + t * 2.5e-4 * 2.5e-4 * v[i].abs() / (12.0 * tau * tau);
                assert!((a.q()[i] - q).abs() <= bound, "q{i} at {t}: {} vs {q}", a.q()[i]);
            }
        }
    }

    #[test]
    fn the_position_loop_follows_a_ramp_without_lag_and_corrects_an_offset() {
        let c = ArmWorldConfig { command_jitter_s: 0.0, ..Default::default() };
        let mut a = arm(&c, 2);
        let q0 = a.q();
        let v = vector([0.05, 0.1, 0.0, -0.1, 0.0, 0.2, 0.0]);
        let offset = vector([0.01, 0.0, 0.02, 0.0, -0.02, 0.0, 0.03]);
        // A 2 ms stream of setpoints along q0 + offset + v t.
        for tick in 0..200u64 {
            let t = tick * 2 * MS;
            a.command(t, q0 + offset + v * (t as f64 * 1e-9), v).unwrap();
            a.advance_to(t + 2 * MS);
        }
        // The drives act on the stream ≈6 ms late.
        let t = a.now_ns() as f64 * 1e-9 - c.command_delay_s;
        let want = q0 + offset + v * t;
        assert!((a.q() - want).amax() < 1e-5, "{}", (a.q() - want).transpose());
        assert!((a.qdot() - v).amax() < 1e-4);
        assert_eq!(a.limit_hits(), 0);
    }

    #[test]
    fn a_command_acts_within_its_delay_and_jitter_and_in_order() {
        let c = ArmWorldConfig::default();
        let (lo, hi) = (5 * MS, 7 * MS);
        let mut acts = Vec::new();
        for seed in 0..100 {
            let mut a = arm(&c, seed);
            let mut v = JointVector::zeros();
            v[1] = 0.3;
            let sent = 3 * MS + seed * 17_000;
            a.command(sent, a.q(), v).unwrap();
            acts.push(a.pending[0].act_ns - sent);
            a.advance_to(sent + lo);
            assert_eq!(a.qdot(), JointVector::zeros(), "seed {seed}: moved before t + delay − jitter");
            a.advance_to(sent + hi + SUB);
            assert!(a.qdot()[1] > 0.0, "seed {seed}: still at rest after t + delay + jitter");
        }
        // The jitter spreads over its whole range.
        assert!(acts.iter().all(|d| (lo..=hi).contains(d)));
        assert!(*acts.iter().min().unwrap() < lo + MS / 5 && *acts.iter().max().unwrap() > hi - MS / 5);
        // Commands 0.1 ms apart (closer than the jitter) still act in order.
        let mut a = arm(&c, 7);
        for k in 0..200 {
            a.command(k * 100_000, a.q(), JointVector::zeros()).unwrap();
        }
        assert!(a.pending.iter().zip(a.pending.iter().skip(1)).all(|(x, y)| x.act_ns <= y.act_ns));
    }

    #[test]
    fn acceleration_velocity_and_position_limits_hold_over_random_commands() {
        let c = ArmWorldConfig::default();
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let mut a = arm(&c, 3);
        let dt = SUB as f64 * 1e-9;
        let mut t = 0;
        let mut braked = false;
        let (mut q_target, mut ff) = (a.q(), JointVector::zeros());
        for tick in 0..3000u64 {
            // Now and then (≈ every 60 ms) a new goal, partly beyond the stops, and a new
            // feed-forward up to twice the speed limits.
            if rng.random::<f64>() < 1.0 / 30.0 {
                q_target = JointVector::from_fn(|i, _| {
                    let (lo, hi) = (c.position_min[i], c.position_max[i]);
                    uniform(&mut rng, lo - 0.2 * (hi - lo), hi + 0.2 * (hi - lo))
                });
                ff = JointVector::from_fn(|i, _| {
                    if rng.random::<f64>() < 0.5 {
                        0.0
                    } else {
                        uniform(&mut rng, -2.0, 2.0) * c.velocity_max[i]
                    }
                });
            }
            // Now and then a silence longer than the watchdog.
            if tick % 500 != 499 {
                a.command(t, q_target, ff).unwrap();
            }
            let next = t + 2 * MS + if tick % 500 == 499 { 80 * MS } else { 0 };
            while t < next {
                let (v0, hits0) = (a.qdot(), a.limit_hits_by_joint());
                t += SUB;
                a.advance_to(t);
                braked |= a.in_safe_stop() && a.qdot() != JointVector::zeros();
                for i in 0..JOINTS {
                    let dv = (a.qdot()[i] - v0[i]).abs();
                    // A hard stop zeroes the velocity at once; everywhere else the limits hold.
                    if a.limit_hits_by_joint()[i] == hits0[i] && !(a.at_stop[i] && a.qdot()[i] == 0.0) {
                        assert!(
                            dv <= c.acceleration_max[i] * dt * (1.0 + 1e-12),
                            "joint {i} at {t}: Δq̇ {dv}"
                        );
                    }
                    assert!(a.qdot()[i].abs() <= c.velocity_max[i], "joint {i} at {t}");
                    assert!((c.position_min[i]..=c.position_max[i]).contains(&a.q()[i]));
                }
            }
        }
        assert!(a.limit_hits() > 0, "the sequence should reach the stops");
        assert!(braked, "the sequence should trip the watchdog while moving");
    }

    #[test]
    fn without_commands_the_drives_brake_at_their_acceleration_limit() {
        let c = ArmWorldConfig { command_jitter_s: 0.0, ..Default::default() };
        let mut a = arm(&c, 4);
        let mut v = JointVector::zeros();
        v[1] = 0.1;
        let q0 = a.q();
        for tick in 0..100u64 {
            let t = tick * 2 * MS;
            a.command(t, q0 + v * (t as f64 * 1e-9), v).unwrap();
            a.advance_to(t + 2 * MS);
        }
        // The last command (sent at 198 ms) acts at 204 ms; the watchdog trips at 254 ms.
        a.advance_to(254 * MS - SUB);
        assert!(!a.in_safe_stop());
        a.advance_to(254 * MS);
        assert!(a.in_safe_stop());
        let v0 = a.qdot()[1];
        assert!((v0 - 0.1).abs() < 1e-3, "{v0}");
        a.advance_to(259 * MS);
        assert!(a.in_safe_stop());
        assert!((a.qdot()[1] - (v0 - 12.0 * 0.005)).abs() < 1e-9, "{}", a.qdot()[1]);
        // At rest after v0 / a_max ≈ 8.3 ms, and it stays there.
        a.advance_to(254 * MS + 8 * MS);
        assert!(a.qdot()[1] > 0.0);
        a.advance_to(254 * MS + 9 * MS);
        assert_eq!(a.qdot()[1], 0.0);
        let q = a.q();
        a.advance_to(400 * MS);
        assert_eq!(a.q(), q);
    }

    #[test]
    fn a_hard_stop_zeroes_the_velocity_and_counts_one_hit() {
        let c = ArmWorldConfig::default();
        let mut a = arm(&c, 5);
        // Joint 3's upper stop is 0 rad; drive past it.
        let mut target = a.q();
        target[3] = 1.0;
        for tick in 0..600u64 {
            a.command(tick * 2 * MS, target, JointVector::zeros()).unwrap();
            a.advance_to((tick + 1) * 2 * MS);
        }
        assert_eq!(a.q()[3], 0.0);
        assert_eq!(a.qdot()[3], 0.0);
        assert_eq!(a.limit_hits_by_joint(), [0, 0, 0, 1, 0, 0, 0]);
    }

    #[test]
    fn the_reported_state_is_the_truth_of_three_ms_before() {
        let c = ArmWorldConfig::default();
        let mut rng = ChaCha8Rng::seed_from_u64(12);
        let mut a = arm(&c, 6);
        let mut truth = vec![(0u64, a.q(), a.qdot())];
        for tick in 1..300u64 {
            let t = tick * 2 * MS;
            let ff = JointVector::from_fn(|i, _| uniform(&mut rng, -0.3, 0.3) * c.velocity_max[i]);
            a.command(t - 2 * MS, a.reported_state().q, ff).unwrap();
            // Truth at 1 ms and 2 ms marks: the report at t names t − 3 ms.
            a.advance_to(t - MS);
            truth.push((t - MS, a.q(), a.qdot()));
            a.advance_to(t);
            truth.push((t, a.q(), a.qdot()));
            let r = a.reported_state();
            assert_eq!(r.stamp_ns, t.saturating_sub(3 * MS));
            let &(_, q, qdot) = truth.iter().find(|s| s.0 == r.stamp_ns).unwrap();
            assert_eq!((r.q, r.qdot), (q, qdot), "at {t}");
            if tick > 10 {
                assert_ne!(r.q, a.q());
            }
        }
        // The ring stays small.
        assert!(a.history.len() <= 3 * MS as usize / SUB as usize + 5, "{}", a.history.len());
    }

    #[test]
    fn the_true_chain_is_off_the_nominal_by_about_the_configured_size() {
        let nominal = smart_six_on_track();
        let c = ArmWorldConfig::default();
        let mut worst: f64 = 0.0;
        for seed in 0..20 {
            let a = arm(&c, seed);
            for (t, n) in a.true_chain().joints.iter().zip(nominal.joints.iter()) {
                let d = n.origin.inverse() * t.origin;
                assert!((d.translation.vector.norm() - 0.001).abs() < 1e-12);
                assert!((d.rotation.angle() - 0.1f64.to_radians()).abs() < 1e-9);
            }
            let (pt, pn) = (a.camera_pose(), nominal.tool_pose(&home()));
            let dp = (pt.translation.vector - pn.translation.vector).norm();
            let dr = (pt.rotation * pn.rotation.inverse()).angle();
            // 7 links of 1 mm and of 0.1° over lever arms of ≈1 m: millimetres, not cm.
            assert!((0.5e-3..15e-3).contains(&dp), "seed {seed}: {dp} m");
            assert!(dr > 1e-4 && dr < 7.0 * 0.1f64.to_radians(), "seed {seed}: {dr} rad");
            worst = worst.max(dp);
        }
        assert!(worst > 2e-3, "{worst}");
        // No error configured: the nominal chain itself.
        let exact = ArmWorldConfig { link_translation_error_m: 0.0, link_rotation_error_deg: 0.0, ..c };
        assert_eq!(arm(&exact, 0).camera_pose(), nominal.tool_pose(&home()));
    }

    #[test]
    fn the_camera_velocity_is_the_derivative_of_its_pose() {
        let c = ArmWorldConfig::default();
        let mut a = arm(&c, 8);
        let v = vector([0.1, 0.2, -0.1, 0.15, 0.3, -0.2, 0.4]);
        a.command(0, a.q(), v).unwrap();
        a.advance_to(100 * MS);
        let (p0, twist) = (a.camera_pose(), a.camera_velocity());
        a.advance_to(100 * MS + 1000);
        let dp = (a.camera_pose().translation.vector - p0.translation.vector) / 1e-6;
        assert!((dp - twist.fixed_rows::<3>(0)).norm() < 1e-4, "{dp} vs {twist}");
    }

    #[test]
    fn a_seed_gives_the_same_motion() {
        let run = |seed| {
            let mut a = arm(&ArmWorldConfig::default(), seed);
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            for tick in 0..100u64 {
                let ff = JointVector::from_fn(|_, _| uniform(&mut rng, -0.5, 0.5));
                a.command(tick * 2 * MS, a.q(), ff).unwrap();
                a.advance_to((tick + 1) * 2 * MS);
            }
            (a.q(), a.camera_pose())
        };
        assert_eq!(run(9), run(9));
        assert_ne!(run(9).0, run(10).0);
    }
}
