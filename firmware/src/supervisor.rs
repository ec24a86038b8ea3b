//! The supervisor: checks before and after the tick's work, and the safe stop. A fault
//! is latched: the arm decelerates to rest within its acceleration limits and stays
//! there until the catcher is reset; the fault names what failed.

use nalgebra::SVector;
use serde::{Deserialize, Serialize};

use crate::config::{ConfigError, require, within};
use crate::robot::JointLimits;

pub mod budget;
pub mod gate;
pub mod keep_out;
pub mod ramped_stop;
pub mod reduced_speed;

pub use budget::{TransientBudget, TransientConfig};
pub use gate::{CommandGate, Quantity, Sent, Violation};
pub use keep_out::{ArmPoint, KeepOut, KeepOutBox, MAX_KEEP_OUT};
pub use ramped_stop::ramped_stop;
pub use reduced_speed::cap_speed;

/// `[supervisor]`: what the checks around the tick tolerate and hold, and where the arm
/// may not go. The config's last table, each field added last, so that an older log's
/// config decodes with the missing fields appended (hal's recording).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SupervisorConfig {
    /// The transient-error budget.
    pub transient: TransientConfig,
    /// Jerk limits of the track (m/s³) and the joints (rad/s³), held by the command gate;
    /// the safe stop then ramps its deceleration ([`ramped_stop()`]). None by default: the
    /// Smart-Six's are not published.
    #[serde(default, deserialize_with = "crate::config::exact::option_array")]
    pub jerk_max: Option<[f64; 7]>,
    /// Boxes the hand and the elbow must stay out of (`[[supervisor.keep_out]]`).
    pub keep_out: KeepOut,
    /// Radius of the hand's sphere about the palm centre, m.
    pub hand_radius_m: f64,
    /// The Cartesian speed cap of the hand and the elbow, m/s ([`cap_speed`]): set by
    /// `--reduced-speed`, none by default.
    pub cartesian_speed_max_m_s: Option<f64>,
}

/// The open hand's farthest point from the palm centre: the outer corner of a fingertip
/// (host-sim/urdf/eyecatch_hand.urdf: knuckles 6.6 cm out and 0.5 cm up, phalanges 4 +
/// 5 + 4.5 + 3.5 cm, brackets 3.2 × 4 cm, the open pose's proximal joints 10° outward) is
/// 0.209 m away.
pub const HAND_RADIUS_M: f64 = 0.21;

impl SupervisorConfig {
    /// What the firmware did before each field existed, for logs that lack them: every
    /// transient error stopped, no jerk limit, no boxes, no speed cap.
    pub const LEGACY: Self = Self {
        transient: TransientConfig::NONE,
        jerk_max: None,
        keep_out: KeepOut::NONE,
        hand_radius_m: HAND_RADIUS_M,
        cartesian_speed_max_m_s: None,
    };

    /// `limits` as the plan's braking bound must see them: under a jerk limit the ramped
    /// stop reaches full deceleration only after a/j, which the bound reserves as more
    /// response time (the slowest joint's: the bound's response time is one number).
    pub fn braking_limits(&self, limits: JointLimits<7>) -> JointLimits<7> {
        let Some(jerk) = self.jerk_max else { return limits };
        let ramp = (0..7).map(|i| limits.acceleration_max[i] / jerk[i]).fold(0.0, f64::max);
        JointLimits { response_s: limits.response_s + ramp, ..limits }
    }

    /// Checks every field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.transient.validate()?;
        // From a crawl (an acceleration limit reached in 1 s) to 10⁵ per s³, far past any
        // drive's: a value outside is a unit mistake.
        require(
            self.jerk_max.is_none_or(|j| j.iter().all(|&x| within(x, 0.1, 1e5))),
            "supervisor.jerk_max",
            "must be 7 values in [0.1, 1e5] per s³",
        )?;
        self.keep_out.validate()?;
        require(within(self.hand_radius_m, 0.0, 1.0), "supervisor.hand_radius_m", "must be in [0, 1] m")?;
        require(
            self.cartesian_speed_max_m_s.is_none_or(|v| within(v, 0.01, 10.0)),
            "supervisor.cartesian_speed_max_m_s",
            "must be in [0.01, 10] m/s",
        )
    }
}

impl Default for SupervisorConfig {
    fn default() -> Self {
        Self {
            transient: TransientConfig::default(),
            jerk_max: None,
            keep_out: KeepOut::default(),
            hand_radius_m: HAND_RADIUS_M,
            cartesian_speed_max_m_s: None,
        }
    }
}

/// Why the arm is in a safe stop.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Fault {
    /// A device reported a failure (disconnected, timed out), or more transient errors
    /// than the budget tolerates ([`TransientConfig`]).
    Device,
    /// A tick missed its deadline (what the arm was told is a period old) past the
    /// transient-error budget.
    Overrun,
    /// No arm state for longer than the arm timeout.
    ArmSilent,
    /// The arm state is not finite, or outside the joint limits by more than the margin.
    ArmStateInvalid,
    /// The arm's clock went backwards or ahead of the controller's.
    ArmStampInvalid,
    /// A computation broke down (an SVD did not converge); the arm is stopped, not guessed at.
    Numerical,
    /// The oracle analysis's true ball (simulation only) is not finite, its drag is < 0, or
    /// no model flight passes through it.
    OracleInvalid,
    /// A hand reading outside the AX-12's registers (a position > 1023, a load > 2047), or
    /// stamped in the future.
    HandStateInvalid,
    /// The command gate refused a command: the joint and the limit it broke.
    Command(Violation),
    /// The cell's E-stop input was asserted.
    EStop,
    /// A command, the rest its safe stop would reach from it, or the measured arm state
    /// put the hand or the elbow inside keep-out box `zone` (its index in
    /// `[[supervisor.keep_out]]`). Last, so that logs written before it still decode
    /// (postcard numbers the variants); append new faults after it.
    KeepOut {
        /// The box, by its index in the config.
        zone: u8,
        /// What entered it.
        point: ArmPoint,
    },
}

/// The safe stop: from the last commanded velocity to rest, the whole vector scaled down
/// each tick (direction kept, so the arm brakes along the path it was on instead of
/// swinging off it) at the pace of the joint nearest its acceleration limit; the position
/// target integrates it — never a jump, never NaN.
pub fn safe_stop<const N: usize>(
    limits: &JointLimits<N>,
    q_target: &SVector<f64, N>,
    qdot: &SVector<f64, N>,
    dt_s: f64,
) -> (SVector<f64, N>, SVector<f64, N>) {
    let v = SVector::<f64, N>::from_fn(|i, _| if qdot[i].is_finite() { qdot[i] } else { 0.0 });
    // The fraction kept: the joint that needs the longest to stop sets it.
    let mut keep: f64 = 0.0;
    for i in 0..N {
        if v[i] != 0.0 {
            keep = keep.max(1.0 - limits.acceleration_max[i] * dt_s / libm::fabs(v[i]));
        }
    }
    let v = v * keep.max(0.0);
    let q = SVector::<f64, N>::from_fn(|i, _| {
        if q_target[i].is_finite() { q_target[i] + v[i] * dt_s } else { q_target[i] }
    });
    (q, v)
}

/// Where [`safe_stop`] from the command (`q`, `qdot`) comes to rest, in closed form: all
/// joints stop together after T = max |q̇ᵢ| / aᵢ, each decelerating uniformly, so each
/// travels q̇ᵢ T / 2 (the ticks' own rest falls short of it by at most half a tick's
/// travel: a conservative bound).
/// Non-finite velocities count as 0, as in the stop.
pub fn safe_stop_rest<const N: usize>(
    limits: &JointLimits<N>,
    q: &SVector<f64, N>,
    qdot: &SVector<f64, N>,
) -> SVector<f64, N> {
    let v = SVector::<f64, N>::from_fn(|i, _| if qdot[i].is_finite() { qdot[i] } else { 0.0 });
    let mut t_stop: f64 = 0.0;
    for i in 0..N {
        t_stop = t_stop.max(libm::fabs(v[i]) / limits.acceleration_max[i]);
    }
    q + v * (0.5 * t_stop)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The closed form against the stop itself, run tick by tick to rest.
    #[test]
    fn the_safe_stop_comes_to_rest_where_its_closed_form_says() {
        let limits = JointLimits::smart_six_on_track();
        let dt = 0.002;
        for v0 in [
            [0.9, -2.0, 1.5, 0.0, 5.0, -4.0, 1.0],
            [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -9.0],
            [-0.3, 0.1, 0.0, 0.0, 0.0, 0.0, 0.0],
        ] {
            let (q0, v0) = (SVector::<f64, 7>::from_element(0.5), SVector::<f64, 7>::from_column_slice(&v0));
            let (mut q, mut v) = (q0, v0);
            for _ in 0..10_000 {
                (q, v) = safe_stop(&limits, &q, &v, dt);
            }
            assert_eq!(v, SVector::<f64, 7>::zeros());
            let rest = safe_stop_rest(&limits, &q0, &v0);
            for i in 0..7 {
                // Half a tick's travel beyond the ticks' rest, never short of it.
                let beyond = (rest[i] - q[i]) * v0[i].signum();
                assert!(
                    (0.0..=v0[i].abs() * dt / 2.0 + 1e-12).contains(&beyond) || v0[i] == 0.0,
                    "{i}: {beyond}"
                );
                assert!(v0[i] != 0.0 || rest[i] == q0[i]);
            }
        }
        let nan = SVector::<f64, 7>::from_element(f64::NAN);
        assert_eq!(safe_stop_rest(&limits, &SVector::zeros(), &nan), SVector::<f64, 7>::zeros());
    }

    #[test]
    fn the_safe_stop_brakes_along_its_direction_within_the_limits_to_rest() {
        let limits = JointLimits::smart_six_on_track();
        let v0 = SVector::<f64, 7>::from_column_slice(&[0.9, -2.0, 1.5, 0.0, 5.0, -4.0, 1.0]);
        let (mut q, mut v) = (SVector::<f64, 7>::zeros(), v0);
        // The joints all stop together after T = max |v0_i| / a_i (here joint 1's).
        let t_stop = (0..7).map(|i| v0[i].abs() / limits.acceleration_max[i]).fold(0.0, f64::max);
        let mut ticks = 0;
        let rest = SVector::<f64, 7>::zeros();
        while v != rest {
            let (q1, v1) = safe_stop(&limits, &q, &v, 0.002);
            for i in 0..7 {
                assert!((v1[i] - v[i]).abs() <= limits.acceleration_max[i] * 0.002 + 1e-12);
                assert!(v1[i].abs() <= v[i].abs() && q1[i].is_finite());
            }
            // Direction kept.
            assert!((v1.normalize().dot(&v0.normalize()) - 1.0).abs() < 1e-9 || v1 == rest);
            (q, v) = (q1, v1);
            ticks += 1;
            assert!(ticks <= 1000);
        }
        assert!((f64::from(ticks) * 0.002 - t_stop).abs() <= 0.002 + 1e-9, "{ticks} ticks vs {t_stop} s");
        // Non-finite input: no NaN out.
        let (q, v) = safe_stop(&limits, &q, &SVector::from_element(f64::NAN), 0.002);
        assert!(q.iter().chain(v.iter()).all(|x| x.is_finite()));
    }
}
