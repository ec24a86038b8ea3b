//! The transient-error budget: a late tick or a device error that the next exchange
//! may well not repeat (a Dynamixel checksum error) is counted and tolerated, as
//! libfranka tolerates a bounded number of lost packets before its
//! `communication_constraints_violation`. A bucket holds [`TransientConfig::tolerated`]
//! errors; each error fills one place, and one place empties after every
//! [`TransientConfig::recovery_s`] of ticks. An error that finds the bucket full is the
//! safe stop, named by that error's own fault. Counted in ticks: deterministic, no clock.

use serde::{Deserialize, Serialize};

use crate::config::{ConfigError, require, within};

/// `[supervisor.transient]`: how many transient errors are tolerated.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TransientConfig {
    /// Transient errors tolerated in a burst; 0 stops on the first (the behaviour of
    /// logs before format 5).
    pub tolerated: u32,
    /// One tolerated error is forgotten after each such time, s.
    pub recovery_s: f64,
}

impl TransientConfig {
    /// Every transient error stops the arm: what the firmware did before the budget.
    pub const NONE: Self = Self { tolerated: 0, recovery_s: 1.0 };

    /// Checks both fields.
    pub fn validate(&self) -> Result<(), ConfigError> {
        require(self.tolerated <= 100, "supervisor.transient.tolerated", "must be in 0..=100")?;
        require(
            within(self.recovery_s, 0.01, 60.0),
            "supervisor.transient.recovery_s",
            "must be in [0.01, 60] s",
        )
    }
}

impl Default for TransientConfig {
    /// Three in a burst, one forgotten a second: a lost reply or a late tick now and then
    /// passes; a link that keeps failing stops within a second or two.
    fn default() -> Self {
        Self { tolerated: 3, recovery_s: 1.0 }
    }
}

/// The bucket's state.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TransientBudget {
    tolerated: u32,
    recovery_ticks: u32,
    held: u32,
    ticks_since_recovery: u32,
    counted: u32,
}

impl TransientBudget {
    /// An empty bucket for `config`, ticking every `tick_s`.
    pub fn new(config: &TransientConfig, tick_s: f64) -> Self {
        // `validate` bounds recovery_s to [0.01, 60] s: 5 to 30 000 ticks at 2 ms.
        let recovery_ticks = libm::round(config.recovery_s / tick_s).clamp(1.0, f64::from(u32::MAX)) as u32;
        Self { tolerated: config.tolerated, recovery_ticks, held: 0, ticks_since_recovery: 0, counted: 0 }
    }

    /// One tick with `errors` transient errors: true while they fit the budget.
    pub fn tick(&mut self, errors: u32) -> bool {
        self.ticks_since_recovery = self.ticks_since_recovery.saturating_add(1);
        if self.ticks_since_recovery >= self.recovery_ticks {
            self.ticks_since_recovery = 0;
            self.held = self.held.saturating_sub(1);
        }
        self.counted = self.counted.saturating_add(errors);
        self.held = self.held.saturating_add(errors);
        self.held <= self.tolerated
    }

    /// Transient errors counted so far, tolerated or not.
    pub fn counted(&self) -> u32 {
        self.counted
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A second implementation, from the definition: the errors so far, less one for each
    /// recovery time passed (at the 1-based ticks that are its multiples) while any was
    /// held; the tick where that first exceeds the budget.
    fn reference(config: &TransientConfig, errors: &[u32]) -> Option<usize> {
        let recovery = (config.recovery_s / 0.002).round() as usize;
        let mut held: i64 = 0;
        for (t, &e) in errors.iter().enumerate() {
            // Recoveries happen at ticks recovery, 2·recovery, … (1-based).
            if (t + 1) % recovery == 0 {
                held = (held - 1).max(0);
            }
            held += i64::from(e);
            if held > i64::from(config.tolerated) {
                return Some(t);
            }
        }
        None
    }

    #[test]
    fn a_burst_up_to_the_budget_passes_and_one_more_stops() {
        let config = TransientConfig { tolerated: 3, recovery_s: 1.0 };
        let mut b = TransientBudget::new(&config, 0.002);
        assert!((0..3).all(|_| b.tick(1)));
        assert!(!b.tick(1), "the fourth in a row");
        assert_eq!(b.counted(), 4);
    }

    #[test]
    fn errors_spread_wider_than_the_recovery_never_stop() {
        let config = TransientConfig { tolerated: 1, recovery_s: 0.1 };
        let mut b = TransientBudget::new(&config, 0.002);
        // One every 50 ticks (the recovery time): forever within the budget.
        assert!((0..100_000u32).all(|t| b.tick(u32::from(t.is_multiple_of(50)))));
        // None tolerated: the first stops.
        let mut none = TransientBudget::new(&TransientConfig::NONE, 0.002);
        assert!(none.tick(0) && !none.tick(1));
    }

    #[test]
    fn the_budget_agrees_with_its_definition_on_pseudo_random_error_streams() {
        let mut seed = 0x9e37_79b9_7f4a_7c15_u64;
        for case in 0..200 {
            let config =
                TransientConfig { tolerated: case % 5, recovery_s: 0.002 * f64::from(1 + case % 40) };
            let errors: [u32; 400] = core::array::from_fn(|_| {
                seed ^= seed << 13;
                seed ^= seed >> 7;
                seed ^= seed << 17;
                u32::from(seed.is_multiple_of(16)) + u32::from(seed.is_multiple_of(97))
            });
            let mut b = TransientBudget::new(&config, 0.002);
            let stop = errors.iter().position(|&e| !b.tick(e));
            assert_eq!(stop, reference(&config, &errors), "case {case}");
        }
    }

    #[test]
    fn implausible_budgets_are_refused_by_name() {
        assert_eq!(TransientConfig::default().validate(), Ok(()));
        let bad = [
            TransientConfig { tolerated: 1000, ..TransientConfig::default() },
            TransientConfig { recovery_s: 0.0, ..TransientConfig::default() },
            TransientConfig { recovery_s: f64::NAN, ..TransientConfig::default() },
        ];
        for c in bad {
            assert!(c.validate().is_err_and(|e| e.field.starts_with("supervisor.transient.")), "{c:?}");
        }
    }
}
