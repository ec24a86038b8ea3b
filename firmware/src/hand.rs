//! The 4-finger hand of 16 Dynamixel AX-12 servos (paper Sec. V): slow, so it is commanded
//! closed early, by its known closing time before the predicted contact (Sec. IV-C).
//!
//! Servo units are the AX-12's own: goal and present position 0..=1023 over 300°,
//! moving speed 1..=1023 (≈0.111 rpm each; 0 would mean "as fast as possible", which the
//! firmware never sends), present load as the register encodes it ([`load_fraction`]).

use serde::{Deserialize, Serialize};

use crate::config::{ConfigError, require};

/// Servos in the hand: 4 fingers of 4.
pub const SERVOS: usize = 16;

/// The AX-12's largest position (300°) and moving speed: its registers are 10 bits.
pub const AX12_MAX: u16 = 1023;

/// Goals and speeds for every servo, sent in one sync-write.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct HandCommand {
    /// Goal positions, AX-12 units.
    pub goals: [u16; SERVOS],
    /// Moving speeds, AX-12 units (1..=1023).
    pub speeds: [u16; SERVOS],
}

/// The fingers as last read (a round-robin poll: possibly tens of ms old).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct HandState {
    /// When the oldest of these readings was taken, ns.
    pub stamp_ns: u64,
    /// Present positions, AX-12 units.
    pub positions: [u16; SERVOS],
    /// Present loads, the AX-12's Present Load register (0x28–0x29) as read: bits 0–9
    /// the magnitude, ≈0.1 % of the maximum torque each (0..=1023), bit 10 the direction
    /// (1: clockwise, toward lower positions); [`load_fraction`] reads one.
    pub loads: [u16; SERVOS],
}

/// Bit 10 of a Present Load: the load works clockwise (toward lower positions).
const LOAD_CLOCKWISE: u16 = 1 << 10;
/// Bits 0–9 of a Present Load: its magnitude.
const LOAD_MAGNITUDE: u16 = LOAD_CLOCKWISE - 1;

/// A Present Load with a bit above bit 10 set: not a value an AX-12 reports (0..=2047).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BadLoad {
    /// The register's value.
    pub raw: u16,
}

/// A Present Load register as a signed fraction of the maximum torque, −1 … 1: positive
/// counter-clockwise (toward higher positions). 1023 is the maximum, as for the Torque
/// Limit. A value above 2047 is an error, never clamped: its bits mean nothing.
pub fn load_fraction(raw: u16) -> Result<f64, BadLoad> {
    if raw > LOAD_CLOCKWISE | LOAD_MAGNITUDE {
        return Err(BadLoad { raw });
    }
    let magnitude = f64::from(raw & LOAD_MAGNITUDE) / f64::from(LOAD_MAGNITUDE);
    // 0 − m, not −m: a clockwise 0 (1024) is +0 like a counter-clockwise one.
    Ok(if raw & LOAD_CLOCKWISE != 0 { 0.0 - magnitude } else { magnitude })
}

/// The hand's poses and timing.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct HandConfig {
    /// Goals of the open hand.
    #[serde(deserialize_with = "crate::config::exact::array")]
    pub open: [u16; SERVOS],
    /// Goals of the closed hand.
    #[serde(deserialize_with = "crate::config::exact::array")]
    pub closed: [u16; SERVOS],
    /// Moving speed of a close, AX-12 units.
    pub close_speed: u16,
    /// Moving speed of an open (slower: nothing to catch).
    pub open_speed: u16,
    /// Time from the close command to closed, s: how early the close is sent.
    pub closing_time_s: f64,
    /// The hold, once the closed fingers stop: each flexion's goal this many units past
    /// where it stopped, toward its closed goal ([`Self::hold`]).
    pub hold_margin: u16,
}

/// The AX-12's factory compliance slope, units: its torque ramps from 0 to the stall
/// torque over this much position error (e-Manual, CW/CCW Compliance Slope 32).
pub const COMPLIANCE_SLOPE_UNITS: u16 = 32;

/// Fingers whose readings moved at most this much between two polls have stopped, units.
pub const SETTLED_UNITS: u16 = 2;

impl Default for HandConfig {
    /// Each finger a spread joint and three flexions (servo 4f + j: finger f, joint j);
    /// fingers 0–1 face fingers 2–3, so their flexions turn the other way. Closed curls the
    /// flexions by 15°, 70° and 88° from straight (51, 239, 300 units) into a cage over a
    /// ball on the palm, spreads straight. Speed 528 (≈58.6 rpm, ≈1200 units/s) closes in
    /// 0.25 s at best (docs/design.md §5).
    ///
    /// The catch strategy, each part chosen by campaigns in the contact physics (the
    /// numbers: docs/catcher.md, "The catch strategy"):
    /// - Open is pre-shaped as a funnel, the proximal flexions splayed 10° outward (34
    ///   units): a ball off centre meets the palm, not a fingertip. The distal's travel,
    ///   not this, sets the closing time.
    /// - The close is sent 50 ms before the predicted contact, so the cage closes over the
    ///   ball as it comes back off the plate; earlier blocks it, later lets it bounce out.
    /// - One speed for every servo: paced to arrive together, the cage closes too late.
    /// - The hold gives way: once the fingers stop on the ball, each presses 6 units past
    ///   where it stopped, 6/32 of the stall torque, under the fifth of it the e-Manual
    ///   advises for continuous use.
    fn default() -> Self {
        Self {
            open: [512, 478, 512, 512, 512, 478, 512, 512, 512, 546, 512, 512, 512, 546, 512, 512],
            closed: [512, 563, 751, 812, 512, 563, 751, 812, 512, 461, 273, 212, 512, 461, 273, 212],
            close_speed: 528,
            open_speed: 200,
            closing_time_s: 0.05,
            hold_margin: 6,
        }
    }
}

impl HandConfig {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let in_range = |a: &[u16; SERVOS]| a.iter().all(|&x| x <= AX12_MAX);
        require(in_range(&self.open), "hand.open", "goals must be in 0..=1023")?;
        require(in_range(&self.closed), "hand.closed", "goals must be in 0..=1023")?;
        require(
            (0..SERVOS).any(|i| self.open[i] != self.closed[i]),
            "hand.closed",
            "must differ from the open goals somewhere",
        )?;
        require((1..=AX12_MAX).contains(&self.close_speed), "hand.close_speed", "must be in 1..=1023")?;
        require((1..=AX12_MAX).contains(&self.open_speed), "hand.open_speed", "must be in 1..=1023")?;
        require(
            self.closing_time_s.is_finite() && self.closing_time_s > 0.0 && self.closing_time_s < 2.0,
            "hand.closing_time_s",
            "must be in (0, 2) s",
        )?;
        require(
            (1..=COMPLIANCE_SLOPE_UNITS).contains(&self.hold_margin),
            "hand.hold_margin",
            "must be in 1..=32 units (32: the stall torque)",
        )
    }

    /// The command that closes the hand.
    pub fn close(&self) -> HandCommand {
        HandCommand { goals: self.closed, speeds: [self.close_speed; SERVOS] }
    }

    /// The command that opens it.
    pub fn open(&self) -> HandCommand {
        HandCommand { goals: self.open, speeds: [self.open_speed; SERVOS] }
    }

    /// The hold after a close (give way after contact): each flexion's goal
    /// `hold_margin` units past its position in `stopped`, toward (and not beyond) its
    /// closed goal, so it presses with `hold_margin` / 32 of the stall torque by the
    /// servo's compliance slope; joints that do not move in a close keep their goals.
    pub fn hold(&self, stopped: &HandState) -> HandCommand {
        let goals = core::array::from_fn(|i| {
            let (open, closed, at) = (self.open[i], self.closed[i], stopped.positions[i]);
            if closed > open {
                at.saturating_add(self.hold_margin).clamp(open, closed)
            } else if closed < open {
                at.saturating_sub(self.hold_margin).clamp(closed, open)
            } else {
                closed
            }
        });
        HandCommand { goals, speeds: [self.close_speed; SERVOS] }
    }

    /// Whether the fingers stopped between two readings: no servo moved more than
    /// [`SETTLED_UNITS`].
    pub fn settled(before: &HandState, after: &HandState) -> bool {
        before.positions.iter().zip(&after.positions).all(|(a, b)| a.abs_diff(*b) <= SETTLED_UNITS)
    }

    /// How closed the hand is, 0 (open) … 1 (closed): the least-closed servo's progress
    /// from its open to its closed goal (a finger is only as closed as its laziest joint).
    pub fn closure(&self, state: &HandState) -> f64 {
        let mut least: f64 = 1.0;
        for i in 0..SERVOS {
            let span = f64::from(self.closed[i]) - f64::from(self.open[i]);
            if span != 0.0 {
                let progress = (f64::from(state.positions[i]) - f64::from(self.open[i])) / span;
                least = least.min(progress.clamp(0.0, 1.0));
            }
        }
        least
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn closure_is_the_least_closed_servo() {
        let c = HandConfig::default();
        c.validate().unwrap();
        let open = HandState { stamp_ns: 0, positions: c.open, loads: [0; SERVOS] };
        let closed = HandState { stamp_ns: 0, positions: c.closed, loads: [0; SERVOS] };
        assert_eq!(c.closure(&open), 0.0);
        assert_eq!(c.closure(&closed), 1.0);
        let mut half = closed;
        half.positions[5] = (c.open[5] + c.closed[5]) / 2;
        assert!((c.closure(&half) - 0.5).abs() < 0.01);
        assert_eq!(c.close().goals, c.closed);
        let bad = HandConfig { close_speed: 0, ..c };
        assert_eq!(bad.validate().unwrap_err().field, "hand.close_speed");
    }

    #[test]
    fn the_hold_presses_a_margin_past_where_each_finger_stopped() {
        let c = HandConfig::default();
        // Stopped on a ball two thirds of the way closed; servo 3 (a distal) got home.
        let mut stopped = HandState { stamp_ns: 0, positions: [0; SERVOS], loads: [0; SERVOS] };
        for i in 0..SERVOS {
            let (o, k) = (i32::from(c.open[i]), i32::from(c.closed[i]));
            stopped.positions[i] = (o + 2 * (k - o) / 3) as u16;
        }
        stopped.positions[3] = c.closed[3] - 2;
        let hold = c.hold(&stopped);
        for i in 0..SERVOS {
            let (at, goal) = (i32::from(stopped.positions[i]), i32::from(hold.goals[i]));
            let expected = match c.closed[i].cmp(&c.open[i]) {
                core::cmp::Ordering::Greater => (at + 6).min(i32::from(c.closed[i])),
                core::cmp::Ordering::Less => at - 6,
                core::cmp::Ordering::Equal => i32::from(c.closed[i]),
            };
            assert_eq!(goal, expected, "servo {i}");
        }
        assert_eq!(hold.goals[3], c.closed[3], "not beyond the closed goal");
        assert_eq!(hold.speeds, [c.close_speed; SERVOS]);
        // Pressing 6 of the compliance slope's 32 units: under a fifth of the stall torque.
        assert!(f64::from(c.hold_margin) / f64::from(COMPLIANCE_SLOPE_UNITS) < 0.2);
        let mut moving = stopped;
        moving.positions[9] -= SETTLED_UNITS + 1;
        assert!(HandConfig::settled(&stopped, &stopped) && !HandConfig::settled(&stopped, &moving));
        let bad = HandConfig { hold_margin: 0, ..c };
        assert_eq!(bad.validate().unwrap_err().field, "hand.hold_margin");
    }

    // The e-Manual's Present Load: 0..=1023 counter-clockwise, 1024..=2047 clockwise
    // ("1024 is equal to 0"), 512 about 50 % of the maximum torque counter-clockwise.
    #[test]
    fn present_load_reads_as_the_e_manual_encodes_it() {
        assert_eq!(load_fraction(0), Ok(0.0));
        assert_eq!(load_fraction(1024).map(f64::to_bits), Ok(0.0f64.to_bits()));
        assert_eq!(load_fraction(1023), Ok(1.0));
        assert_eq!(load_fraction(2047), Ok(-1.0));
        let ccw = load_fraction(512).unwrap();
        assert!((ccw - 0.5).abs() < 1e-3, "{ccw}");
        assert_eq!(load_fraction(1024 + 512), Ok(-ccw));
        assert_eq!(load_fraction(100), Ok(100.0 / 1023.0));
        for raw in [2048, 2048 + 512, 4096, u16::MAX] {
            assert_eq!(load_fraction(raw), Err(BadLoad { raw }));
        }
    }
}
