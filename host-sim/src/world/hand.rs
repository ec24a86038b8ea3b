//! The true hand (docs/design.md §6): four fingers of four Dynamixel AX-12 servos each, in the
//! servos' own units.
//!
//! - Position: 0..=1023 over 300° (1024 units per 300°, 512 = centre).
//! - Moving speed: 1..=1023 in units of 0.111 rpm, 0 = as fast as it goes (no speed
//!   control). The register reaches 114 rpm, but a 12 V AX-12 turns at most 59 rpm
//!   unloaded, and its torque falls linearly from the 1.5 N·m stall to 0 at that speed
//!   (e-Manual's torque–speed line); a speed above 59 rpm is 59 rpm.
//! - A command (goals and speeds of all 16) sent at t acts at t + `command_delay_s`.
//! - In free motion servo i moves toward its goal at a constant speed, v_i = f m_i
//!   v(speed_i): f ≤ 1 is drawn per throw so that a full close at [`DEFAULT_CLOSE_SPEED`]
//!   takes T, uniform in `close_time_s ± close_time_jitter_s` (load and supply voltage
//!   slow it; nothing makes it faster), and m_i, uniform in [1 − `servo_speed_spread`, 1],
//!   is each servo's own spread.
//! - Once the ball is near, the contact physics (`world::contact`) moves the joints
//!   instead: [`SimHand::servo_targets`] gives it goals and speeds, and
//!   [`SimHand::set_from_physics`] takes back the angles and loads it computed.

use rand::Rng;
use serde::{Deserialize, Serialize};

use super::noise::uniform;
use super::{FieldError, require, within};

/// Servos in the hand: four per finger, finger-major (servo 4f + j is joint j of finger f:
/// spread, proximal, middle, distal).
pub const SERVOS: usize = 16;

/// Fingers in the hand.
pub const FINGERS: usize = 4;

/// The largest goal position (and speed) a servo accepts.
pub const MAX_REGISTER: u16 = 1023;

/// Degrees per position unit: 300° over 1024 units.
pub const DEG_PER_POSITION_UNIT: f64 = 300.0 / 1024.0;

/// rpm per moving-speed unit.
pub const RPM_PER_SPEED_UNIT: f64 = 0.111;

/// The AX-12's no-load speed at 12 V, rpm (e-Manual: 0.196 s/60° = 59 rpm).
pub const NO_LOAD_RPM: f64 = 59.0;

/// The AX-12's stall torque at 12 V, N·m (e-Manual: 1.5 N·m).
pub const STALL_TORQUE_N_M: f64 = 1.5;

/// The open hand: every joint at its centre.
pub const OPEN_GOALS: [u16; SERVOS] = [512; SERVOS];

/// The closed hand, chosen on the hand's URDF: two opposing pairs of fingers (0–1 facing
/// 2–3, the servos of a pair mounted mirrored) curl into a cage over a ball resting on the
/// palm. Spread joints stay straight; proximal 68 units (20°), middle 256 (75°), distal
/// 300 (88°): the pads then reach about 6 mm inside the ball's surface, so a closed hand
/// squeezes the ball it holds (each finger stalls on it, pressing with a share of its
/// torque set by the servo's compliance slope).
pub const CLOSED_GOALS: [u16; SERVOS] = [
    512, 563, 751, 812, // finger 0
    512, 563, 751, 812, // finger 1
    512, 461, 273, 212, // finger 2
    512, 461, 273, 212, // finger 3
];

/// The speed command for a close: 528 × 0.111 rpm ≈ 58.6 rpm ≈ 1200 units/s, so the
/// 300-unit joints take 0.25 s at the fastest (f = m_i = 1).
pub const DEFAULT_CLOSE_SPEED: u16 = 528;

/// The speed a moving-speed register asks for, position units per second:
/// min(speed × 0.111 rpm, 59 rpm) × 360°/60 s ÷ (300°/1024); 0 means as fast as it goes.
pub fn speed_units_per_s(speed: u16) -> f64 {
    let rpm = if speed == 0 {
        NO_LOAD_RPM
    } else {
        (f64::from(speed.min(MAX_REGISTER)) * RPM_PER_SPEED_UNIT).min(NO_LOAD_RPM)
    };
    rpm * 6.0 / DEG_PER_POSITION_UNIT
}

/// Radians per position unit.
pub const RAD_PER_POSITION_UNIT: f64 = DEG_PER_POSITION_UNIT * core::f64::consts::PI / 180.0;

/// A servo's joint angle for a position, rad: 0 at the centre (512), the URDF's angle.
pub fn joint_angle_rad(position_units: f64) -> f64 {
    (position_units - 512.0) * RAD_PER_POSITION_UNIT
}

/// What a servo asks of its joint, for the contact physics.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ServoTarget {
    /// The goal, rad (URDF joint angle).
    pub goal_rad: f64,
    /// The moving speed it holds to, rad/s.
    pub speed_rad_s: f64,
    /// Its own no-load speed this throw, rad/s: where its torque reaches 0.
    pub no_load_rad_s: f64,
}

/// The true hand's parameters; defaults from docs/design.md §6.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct HandWorldConfig {
    /// Time from sending a command to its acting, s.
    pub command_delay_s: f64,
    /// Mean time of a full close at [`DEFAULT_CLOSE_SPEED`], s.
    pub close_time_s: f64,
    /// Half-width of its uniform spread from throw to throw, s.
    pub close_time_jitter_s: f64,
    /// Each servo's own relative speed shortfall: m_i uniform in [1 − this, 1].
    pub servo_speed_spread: f64,
}

impl Default for HandWorldConfig {
    fn default() -> Self {
        Self {
            command_delay_s: 0.010,
            close_time_s: 0.30,
            close_time_jitter_s: 0.05,
            servo_speed_spread: 0.03,
        }
    }
}

/// Travel of servo i from open to closed, units.
fn travel(i: usize) -> f64 {
    libm::fabs(f64::from(CLOSED_GOALS[i]) - f64::from(OPEN_GOALS[i]))
}

/// The longest open-to-closed travel, units.
fn max_travel() -> f64 {
    (0..SERVOS).map(travel).fold(0.0, f64::max)
}

impl HandWorldConfig {
    /// Checks every field; the first violation is returned.
    pub fn validate(&self) -> Result<(), FieldError> {
        require(within(self.command_delay_s, 0.0, 1.0), "command_delay_s", "must be in [0, 1] s")?;
        require(within(self.servo_speed_spread, 0.0, 0.5), "servo_speed_spread", "must be in [0, 0.5]")?;
        require(within(self.close_time_s, 0.0, 10.0), "close_time_s", "must be in [0, 10] s")?;
        require(
            within(self.close_time_jitter_s, 0.0, self.close_time_s),
            "close_time_jitter_s",
            "must be in [0, close_time_s]",
        )?;
        // The fastest draw has f = 1: the longest travel at the close speed, 0.25 s.
        let fastest_s = max_travel() / speed_units_per_s(DEFAULT_CLOSE_SPEED);
        require(
            self.close_time_s - self.close_time_jitter_s >= fastest_s - 1e-12,
            "close_time_s",
            "minus close_time_jitter_s is faster than the AX-12's 59 rpm allows (0.25 s)",
        )
    }
}

/// A command on its way to the servos.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Command {
    act_ns: u64,
    goals: [u16; SERVOS],
    speeds: [u16; SERVOS],
}

/// The simulated hand: explicit state advanced by [`SimHand::advance_to`].
#[derive(Clone, Debug)]
pub struct SimHand {
    delay_ns: u64,
    close_time_s: f64,
    /// f m_i: servo i's speed per commanded speed.
    gain: [f64; SERVOS],
    t_ns: u64,
    /// Present positions, units (continuous).
    position: [f64; SERVOS],
    goals: [u16; SERVOS],
    speeds: [u16; SERVOS],
    /// Present Load registers, as last set by the contact physics (0 in free motion).
    loads: [u16; SERVOS],
    pending: std::collections::VecDeque<Command>,
}

/// The Present Load register for a joint torque (N·m, + toward higher positions).
pub fn present_load(torque_n_m: f64) -> u16 {
    let magnitude = libm::round(libm::fabs(torque_n_m) / STALL_TORQUE_N_M * 1023.0).min(1023.0) as u16;
    if torque_n_m < 0.0 && magnitude > 0 { magnitude | 1024 } else { magnitude }
}

impl SimHand {
    /// An open hand at rest at time 0; its speed factors drawn from `rng`.
    pub fn new(config: &HandWorldConfig, rng: &mut impl Rng) -> Result<Self, FieldError> {
        config.validate()?;
        let (t, j) = (config.close_time_s, config.close_time_jitter_s);
        let close_time_s = uniform(rng, t - j, t + j);
        let s = config.servo_speed_spread;
        let spread: [f64; SERVOS] = core::array::from_fn(|_| uniform(rng, 1.0 - s, 1.0));
        // f = max_i (travel_i / (m_i v(default))) / T: the slowest servo ends the close at T.
        let v = speed_units_per_s(DEFAULT_CLOSE_SPEED);
        let slowest_s = (0..SERVOS).map(|i| travel(i) / (spread[i] * v)).fold(0.0, f64::max);
        let factor = slowest_s / close_time_s;
        Ok(Self {
            delay_ns: libm::round(config.command_delay_s * 1e9) as u64,
            close_time_s,
            gain: core::array::from_fn(|i| factor * spread[i]),
            t_ns: 0,
            position: OPEN_GOALS.map(f64::from),
            goals: OPEN_GOALS,
            speeds: [DEFAULT_CLOSE_SPEED; SERVOS],
            loads: [0; SERVOS],
            pending: std::collections::VecDeque::new(),
        })
    }

    /// Sends goals and speeds for all servos at `sent_ns`; they act at sent + delay.
    /// Values above 1023 are refused (the servos would flag a range error).
    pub fn command(
        &mut self,
        sent_ns: u64,
        goals: [u16; SERVOS],
        speeds: [u16; SERVOS],
    ) -> Result<(), FieldError> {
        for i in 0..SERVOS {
            require(goals[i] <= MAX_REGISTER, &format!("goals[{i}]"), "must be in 0..=1023")?;
            require(speeds[i] <= MAX_REGISTER, &format!("speeds[{i}]"), "must be in 0..=1023")?;
        }
        let act_ns = sent_ns.saturating_add(self.delay_ns).max(self.pending.back().map_or(0, |c| c.act_ns));
        self.pending.push_back(Command { act_ns, goals, speeds });
        Ok(())
    }

    /// Makes the commands due by now act.
    fn act(&mut self) {
        while let Some(c) = self.pending.front().copied().filter(|c| c.act_ns <= self.t_ns) {
            self.pending.pop_front();
            self.goals = c.goals;
            self.speeds = c.speeds;
        }
    }

    /// Servo i's free-motion speed, units/s: v_i = f m_i v(speed_i).
    fn speed(&self, i: usize) -> f64 {
        self.gain[i] * speed_units_per_s(self.speeds[i])
    }

    /// Advances the servos to `t_ns` in free motion (no-op for a time already passed):
    /// each moves toward its goal by min(v_i dt, distance) between actuations.
    pub fn advance_to(&mut self, t_ns: u64) {
        while self.t_ns < t_ns {
            self.act();
            let end = self.pending.front().map_or(t_ns, |c| c.act_ns.min(t_ns));
            let dt_s = (end - self.t_ns) as f64 * 1e-9;
            for i in 0..SERVOS {
                let v = self.speed(i);
                let goal = f64::from(self.goals[i]);
                let error = goal - self.position[i];
                self.position[i] = if v * dt_s >= libm::fabs(error) {
                    goal
                } else {
                    self.position[i] + libm::copysign(v * dt_s, error)
                };
            }
            self.t_ns = end;
        }
    }

    /// Advances only the commands to `t_ns`, for the contact physics to move the joints.
    pub fn act_until(&mut self, t_ns: u64) {
        self.t_ns = self.t_ns.max(t_ns);
        self.act();
    }

    /// Each servo's goal and speeds, as joint angle and rates, for the contact physics.
    pub fn servo_targets(&self) -> [ServoTarget; SERVOS] {
        core::array::from_fn(|i| ServoTarget {
            goal_rad: joint_angle_rad(f64::from(self.goals[i])),
            speed_rad_s: self.speed(i) * RAD_PER_POSITION_UNIT,
            no_load_rad_s: self.gain[i] * speed_units_per_s(0) * RAD_PER_POSITION_UNIT,
        })
    }

    /// The joint angles (rad) and torques (N·m, + toward higher positions) the contact
    /// physics computed: present positions and Present Load from now on.
    pub fn set_from_physics(&mut self, angles_rad: &[f64; SERVOS], torques_n_m: &[f64; SERVOS]) {
        for i in 0..SERVOS {
            self.position[i] = 512.0 + angles_rad[i] / RAD_PER_POSITION_UNIT;
            self.loads[i] = present_load(torques_n_m[i]);
        }
    }

    /// The joint angles now, rad.
    pub fn joint_angles_rad(&self) -> [f64; SERVOS] {
        self.position.map(joint_angle_rad)
    }

    /// The joints' rates of free motion now, rad/s (0 at the goal).
    pub fn joint_rates_rad_s(&self) -> [f64; SERVOS] {
        core::array::from_fn(|i| {
            let error = f64::from(self.goals[i]) - self.position[i];
            if error == 0.0 { 0.0 } else { libm::copysign(self.speed(i) * RAD_PER_POSITION_UNIT, error) }
        })
    }

    /// Present Load registers: bits 0–9 the share of the stall torque in 1/1023, bit 10 set
    /// for a clockwise (toward lower positions) load. 0 in free motion.
    pub fn loads(&self) -> [u16; SERVOS] {
        self.loads
    }

    /// Per finger, 0 open … 1 closed: the mean over its moving servos (those whose closed
    /// goal differs from the open one) of the progress from open to closed, each clamped
    /// to [0, 1]. Ground truth for the reports.
    pub fn closure(&self) -> [f64; FINGERS] {
        core::array::from_fn(|f| {
            let moving = (4 * f..4 * f + 4).filter(|&i| CLOSED_GOALS[i] != OPEN_GOALS[i]);
            let progress = |i: usize| {
                let (open, closed) = (f64::from(OPEN_GOALS[i]), f64::from(CLOSED_GOALS[i]));
                ((self.position[i] - open) / (closed - open)).clamp(0.0, 1.0)
            };
            let (sum, count) = moving.fold((0.0, 0.0), |(s, n), i| (s + progress(i), n + 1.0));
            sum / count
        })
    }

    /// Present positions as the servos report them (rounded to whole units).
    pub fn present_positions(&self) -> [u16; SERVOS] {
        self.position.map(|p| libm::round(p).clamp(0.0, f64::from(MAX_REGISTER)) as u16)
    }

    /// The time a full close from open takes at [`DEFAULT_CLOSE_SPEED`] this throw, s.
    pub fn full_close_time_s(&self) -> f64 {
        self.close_time_s
    }

    /// The current time of the truth, ns.
    pub fn now_ns(&self) -> u64 {
        self.t_ns
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    const MS: u64 = 1_000_000;

    fn hand(seed: u64) -> SimHand {
        SimHand::new(&HandWorldConfig::default(), &mut ChaCha8Rng::seed_from_u64(seed)).unwrap()
    }

    /// The first 0.1 ms mark at which every finger is fully closed, s after the command acts.
    fn time_to_close(h: &mut SimHand, speed: u16, act_ns: u64) -> f64 {
        h.command(act_ns - h.delay_ns, CLOSED_GOALS, [speed; SERVOS]).unwrap();
        let mut t = act_ns;
        while h.closure().iter().any(|c| *c < 1.0) && t < act_ns + 2000 * MS {
            t += 100_000;
            h.advance_to(t);
        }
        (t - act_ns) as f64 * 1e-9
    }

    #[test]
    fn defaults_are_the_design_world_and_bad_fields_are_named() {
        let c = HandWorldConfig::default();
        assert_eq!(c.validate(), Ok(()));
        assert_eq!((c.command_delay_s, c.close_time_s, c.close_time_jitter_s), (0.010, 0.30, 0.05));
        let bad = |f: &dyn Fn(&mut HandWorldConfig)| {
            let mut c = HandWorldConfig::default();
            f(&mut c);
            c.validate().unwrap_err().field
        };
        assert_eq!(bad(&|c| c.command_delay_s = -0.01), "command_delay_s");
        assert_eq!(bad(&|c| c.servo_speed_spread = f64::NAN), "servo_speed_spread");
        assert_eq!(bad(&|c| c.close_time_jitter_s = 0.31), "close_time_jitter_s");
        // Faster than the AX-12's 59 rpm allows (300 units at ≈1200 units/s).
        assert_eq!(bad(&|c| c.close_time_s = 0.29), "close_time_s");
        assert_eq!(bad(&|c| c.close_time_jitter_s = 0.051), "close_time_s");
        assert!(toml::from_str::<HandWorldConfig>("close_time = 0.2").is_err());
        let partial: HandWorldConfig = toml::from_str("close_time_s = 0.3").unwrap();
        assert_eq!(partial, HandWorldConfig { close_time_s: 0.3, ..c });
        let e =
            SimHand::new(&HandWorldConfig { close_time_s: f64::NAN, ..c }, &mut ChaCha8Rng::seed_from_u64(0));
        assert_eq!(e.unwrap_err().field, "close_time_s");
    }

    #[test]
    fn the_dynamixel_units_and_the_hand_are_as_documented() {
        // 59 rpm no-load = 354 °/s = 1208 units/s (1024 units per 300°): the register's
        // 114 rpm is out of a 12 V AX-12's reach.
        assert!((speed_units_per_s(0) - 59.0 * 360.0 / 60.0 * 1024.0 / 300.0).abs() < 1e-9);
        assert_eq!(speed_units_per_s(0), speed_units_per_s(1023));
        assert_eq!(speed_units_per_s(0), speed_units_per_s(532));
        // Below 59 rpm the register holds: 300 × 0.111 rpm.
        assert!((speed_units_per_s(300) - 300.0 * 0.111 * 6.0 * 1024.0 / 300.0).abs() < 1e-9);
        // The default close speed: ≈300 units in 0.25 s.
        assert!((300.0 / speed_units_per_s(DEFAULT_CLOSE_SPEED) - 0.25).abs() < 1e-3);
        // Present Load: 1023 per stall torque, bit 10 for a clockwise (negative) torque.
        assert_eq!(present_load(STALL_TORQUE_N_M), 1023);
        assert_eq!(present_load(-0.5 * STALL_TORQUE_N_M), 1024 + 512);
        assert_eq!(present_load(-3.0), 1024 + 1023);
        assert_eq!(present_load(0.0), 0);
        assert_eq!(max_travel(), 300.0);
        // The spread joints stay straight; every flexion moves.
        for i in 0..SERVOS {
            assert!(CLOSED_GOALS[i] <= MAX_REGISTER && (CLOSED_GOALS[i] != OPEN_GOALS[i]) == (i % 4 != 0));
        }
        let h = hand(0);
        assert_eq!(h.closure(), [0.0; FINGERS]);
        assert_eq!(h.present_positions(), OPEN_GOALS);
    }

    #[test]
    fn a_full_close_takes_0_25_to_0_35_s_over_200_draws() {
        let (mut shortest, mut longest) = (f64::MAX, 0.0f64);
        for seed in 0..200 {
            let mut h = hand(seed);
            let drawn = h.full_close_time_s();
            let measured = time_to_close(&mut h, DEFAULT_CLOSE_SPEED, 20 * MS);
            assert!((0.25..=0.35).contains(&drawn), "seed {seed}: {drawn}");
            assert!((measured - drawn).abs() <= 1.0e-4 + 1e-9, "seed {seed}: {measured} vs {drawn}");
            assert_eq!(h.present_positions(), CLOSED_GOALS);
            shortest = shortest.min(drawn);
            longest = longest.max(drawn);
        }
        // Uniform over the whole ±0.05 s.
        assert!(shortest < 0.26 && longest > 0.34, "{shortest} … {longest}");
    }

    #[test]
    fn servos_move_at_speed_times_their_factor_for_distance_over_speed() {
        let mut h = hand(3);
        let speed = 300;
        h.command(0, CLOSED_GOALS, [speed; SERVOS]).unwrap();
        // v = speed × 0.111 rpm × 6 °/s per rpm ÷ (300/1024 °/unit), times the servo's factor.
        let v_units_per_s = f64::from(speed) * 0.111 * 6.0 * 1024.0 / 300.0;
        for t_ms in [10u64, 30, 60, 100] {
            h.advance_to(t_ms * MS);
            let moving_s = (t_ms - 10) as f64 * 1e-3;
            for i in 0..SERVOS {
                let (open, closed) = (f64::from(OPEN_GOALS[i]), f64::from(CLOSED_GOALS[i]));
                let distance = (h.gain[i] * v_units_per_s * moving_s).min((closed - open).abs());
                let want = open + (closed - open).signum() * distance;
                assert!(
                    (h.position[i] - want).abs() < 1e-9,
                    "servo {i} at {t_ms} ms: {} vs {want}",
                    h.position[i]
                );
            }
        }
        // Half the default speed: twice the drawn close time.
        let mut h = hand(4);
        let measured = time_to_close(&mut h, DEFAULT_CLOSE_SPEED / 2, 20 * MS);
        assert!((measured - 2.0 * h.full_close_time_s()).abs() <= 1.0e-4 + 1e-9, "{measured}");
        // Speed 0 (no control): the load's share of the no-load maximum, never beyond it.
        let mut h = hand(5);
        let measured = time_to_close(&mut h, 0, 20 * MS);
        let fastest = 300.0 / speed_units_per_s(0);
        assert!(measured >= fastest - 1e-9 && measured < h.full_close_time_s(), "{measured}");
    }

    #[test]
    fn a_command_acts_after_its_delay_and_the_hand_reopens() {
        let mut h = hand(6);
        h.command(5 * MS, CLOSED_GOALS, [DEFAULT_CLOSE_SPEED; SERVOS]).unwrap();
        h.advance_to(15 * MS);
        assert_eq!(h.closure(), [0.0; FINGERS], "moved before sent + 10 ms");
        h.advance_to(16 * MS);
        assert!(h.closure().iter().all(|c| *c > 0.0 && *c < 0.1), "{:?}", h.closure());
        h.advance_to(500 * MS);
        assert_eq!(h.closure(), [1.0; FINGERS]);
        h.command(500 * MS, OPEN_GOALS, [0; SERVOS]).unwrap();
        h.advance_to(1000 * MS);
        assert_eq!(h.closure(), [0.0; FINGERS]);
        assert_eq!(h.present_positions(), OPEN_GOALS);
    }

    #[test]
    fn bad_commands_are_refused_by_name() {
        let mut h = hand(7);
        let mut goals = CLOSED_GOALS;
        goals[9] = 1024;
        assert_eq!(h.command(0, goals, [0; SERVOS]).unwrap_err().field, "goals[9]");
        let mut speeds = [0; SERVOS];
        speeds[15] = u16::MAX;
        assert_eq!(h.command(0, CLOSED_GOALS, speeds).unwrap_err().field, "speeds[15]");
        h.advance_to(100 * MS);
        assert_eq!(h.present_positions(), OPEN_GOALS);
    }
}
