//! The arm over CAN: seven CANopen CiA 402 drives (the track and the Smart-Six's six
//! joints) in cyclic synchronous position (CSP, 0x6060 = 8) with velocity feed-forward,
//! on a 2 ms SYNC.
//!
//! - [`frame`]: classic CAN frames and the [`FrameTransport`] the protocol layer runs on;
//!   `socketcan` (feature `socketcan`) is the Linux one, [`sim`] a simulated bus
//!   of simulated drives.
//! - [`codec`]: NMT, SYNC, heartbeat, EMCY, expedited SDO and the PDOs.
//! - [`cia402`]: the drive state machine: statusword → state, (state, wanted) → controlword.
//! - [`config`]: [`ArmConfig`] and the SDO setup of each drive.
//! - [`CanopenArm`]: [`crate::Arm`] over all of it.
//! - [`bus_load`]: the bus-load calculation, and why two buses.
//!
//! **Process data.** RPDO1 (0x200 + node): controlword 0x6040 + target position 0x607A;
//! RPDO2 (0x300 + node): velocity offset 0x60B1 (the feed-forward, counts/s). TPDO1
//! (0x180 + node): statusword 0x6041 + position actual 0x6064; TPDO2 (0x280 + node):
//! velocity actual 0x606C. All synchronous (transmission type 1). The controller produces
//! SYNC: `send` writes the RPDOs, then SYNC; the drives take the targets at the SYNC and
//! answer with TPDOs sampled at it, which the next tick's `read` collects, stamped with
//! the time the SYNC was sent. Position targets are the firmware's `q` (its velocities
//! integrated along the plan); the velocity offset is its `qdot`.
//!
//! **A dead bus cannot carry a stop**, so each drive stops itself: it consumes the
//! controller's heartbeat (0x1016, 25 ms) and watches RPDO1 with a deadline (0x1400
//! sub 5, 6 ms: three missed cycles, i.e. the SYNC cycle stopped); either one, or bus-off,
//! is an "abort connection" event, and 0x6007 = 3 makes it a quick stop. The controller
//! in turn reports a drive that missed its TPDOs for more than `silent_ticks` (3) SYNCs,
//! whose heartbeat stopped or left Operational, that sent an EMCY, that is in Fault, or
//! that left Operation enabled; the error names the node and the problem, and the runner
//! puts the arm in its safe stop (the healthy drives keep following the stop).
#![cfg_attr(
    not(test),
    deny(clippy::unwrap_used, clippy::expect_used, clippy::indexing_slicing, clippy::panic)
)]

mod arm;
pub mod bus_load;
pub mod cia402;
pub mod codec;
pub mod config;
pub mod frame;
pub mod sim;
#[cfg(feature = "socketcan")]
pub mod socketcan;

pub use arm::CanopenArm;
pub use config::{ArmConfig, DriveConfig};
pub use frame::{CanFrame, FrameTransport};

use cia402::DriveState;
use codec::{Emergency, NmtState};

/// What went wrong with the arm's bus or one of its drives.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CanopenError<E> {
    /// The configuration is not usable: the bad field.
    Config(&'static str),
    /// The transport of bus `bus` failed (its error names the interface).
    Transport {
        /// The bus index.
        bus: usize,
        /// The transport's error.
        error: E,
    },
    /// No SDO response in time.
    SdoTimeout {
        /// The drive.
        node: u8,
        /// Object index.
        index: u16,
        /// Sub-index.
        sub: u8,
    },
    /// The drive refused an SDO access.
    SdoAbort {
        /// The drive.
        node: u8,
        /// Object index.
        index: u16,
        /// Sub-index.
        sub: u8,
        /// The abort code (see [`codec::abort_text`]).
        code: u32,
    },
    /// The SDO response made no sense (wrong length, segmented, the other direction).
    SdoProtocol {
        /// The drive.
        node: u8,
        /// Object index.
        index: u16,
        /// Sub-index.
        sub: u8,
    },
    /// An object read back a value that rules the drive out (not CiA 402, not in CSP).
    Unexpected {
        /// The drive.
        node: u8,
        /// Object index.
        index: u16,
        /// Sub-index.
        sub: u8,
        /// What it read.
        value: u32,
    },
    /// The drive's TPDOs have been missing for `ticks` consecutive SYNCs.
    Silent {
        /// The drive.
        node: u8,
        /// SYNCs without its TPDOs.
        ticks: u32,
    },
    /// The drive's heartbeat has been missing for `ticks` ticks.
    HeartbeatLost {
        /// The drive.
        node: u8,
        /// Ticks since its last heartbeat.
        ticks: u32,
    },
    /// The drive's heartbeat reports it out of NMT Operational (rebooted, stopped).
    NmtState {
        /// The drive.
        node: u8,
        /// The reported state.
        state: NmtState,
    },
    /// The drive sent an emergency message.
    Emergency {
        /// The drive.
        node: u8,
        /// The message.
        emergency: Emergency,
    },
    /// The drive is in Fault (or its fault reaction).
    Fault {
        /// The drive.
        node: u8,
        /// The error code of its last EMCY, if one came.
        code: Option<u16>,
    },
    /// The drive left Operation enabled by itself (a quick stop, disabled, unknown state).
    LeftOperation {
        /// The drive.
        node: u8,
        /// The state it is in (`None`: a statusword outside the CiA 402 table).
        state: Option<DriveState>,
        /// Its statusword.
        statusword: u16,
    },
    /// A frame from the drive does not have the length its mapping prescribes.
    Malformed {
        /// The drive.
        node: u8,
        /// The frame's identifier.
        cob_id: u16,
        /// Its length.
        len: usize,
    },
    /// The bring-up ended with this drive not in Operation enabled.
    NotEnabled {
        /// The drive (0 if every drive reports enabled but no state came).
        node: u8,
        /// The state it reported last.
        state: Option<DriveState>,
    },
    /// The command for this joint does not fit its drive's counts (not finite, too big).
    Command {
        /// The drive.
        node: u8,
        /// The joint.
        joint: usize,
    },
}

impl<E: core::fmt::Debug> core::fmt::Display for CanopenError<E> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::Config(field) => write!(f, "CANopen arm configuration: {field}"),
            Self::Transport { bus, error } => write!(f, "CAN bus {bus}: {error:?}"),
            Self::SdoTimeout { node, index, sub } => {
                write!(f, "CANopen node {node}: no SDO response for {index:04X}:{sub:02X}")
            }
            Self::SdoAbort { node, index, sub, code } => write!(
                f,
                "CANopen node {node}: SDO {index:04X}:{sub:02X} aborted, {code:08X} ({})",
                codec::abort_text(*code)
            ),
            Self::SdoProtocol { node, index, sub } => {
                write!(f, "CANopen node {node}: unusable SDO response for {index:04X}:{sub:02X}")
            }
            Self::Unexpected { node, index, sub, value } => {
                write!(
                    f,
                    "CANopen node {node}: {index:04X}:{sub:02X} reads {value:#X}, not a CiA 402 drive in CSP"
                )
            }
            Self::Silent { node, ticks } => {
                write!(f, "CANopen node {node}: silent, no TPDO for {ticks} SYNCs")
            }
            Self::HeartbeatLost { node, ticks } => {
                write!(f, "CANopen node {node}: heartbeat lost, none for {ticks} ticks")
            }
            Self::NmtState { node, state } => {
                write!(f, "CANopen node {node}: NMT state {state:?}, not Operational")
            }
            Self::Emergency { node, emergency: e } => write!(
                f,
                "CANopen node {node}: EMCY {:04X} ({}), error register {:02X}",
                e.code,
                e.class(),
                e.register
            ),
            Self::Fault { node, code: Some(c) } => {
                write!(f, "CANopen node {node}: drive in Fault, EMCY {c:04X}")
            }
            Self::Fault { node, code: None } => write!(f, "CANopen node {node}: drive in Fault"),
            Self::LeftOperation { node, state, statusword } => {
                write!(
                    f,
                    "CANopen node {node}: left Operation enabled, now {state:?} (statusword {statusword:04X})"
                )
            }
            Self::Malformed { node, cob_id, len } => {
                write!(f, "CANopen node {node}: frame {cob_id:03X} with {len} bytes does not fit its mapping")
            }
            Self::NotEnabled { node, state } => {
                write!(f, "CANopen node {node}: not in Operation enabled after the bring-up, {state:?}")
            }
            Self::Command { node, joint } => {
                write!(f, "CANopen node {node}: joint {joint} command does not fit the drive's counts")
            }
        }
    }
}

impl<E: core::fmt::Debug> std::error::Error for CanopenError<E> {}

impl<E: crate::Error> crate::Error for CanopenError<E> {
    fn kind(&self) -> crate::ErrorKind {
        use crate::ErrorKind as K;
        match self {
            Self::Transport { error, .. } => error.kind(),
            Self::SdoTimeout { .. } => K::Timeout,
            // No process data for `silent_ticks` SYNCs: the drive no longer answers in time.
            Self::Silent { .. } => K::Timeout,
            // The heartbeat is how CANopen tells a node is there: without it, it is gone.
            Self::HeartbeatLost { .. } => K::Disconnected,
            // Rebooted or stopped: its setup is lost, it needs the bring-up again, as
            // after a reconnect.
            Self::NmtState { .. } => K::Disconnected,
            // Never heard from in the bring-up: it did not answer in time.
            Self::NotEnabled { state: None, .. } => K::Timeout,
            Self::SdoProtocol { .. } | Self::Unexpected { .. } | Self::Malformed { .. } => K::InvalidData,
            // Faults the drive reports (EMCY, Fault, a refused SDO, a stop of its own), a
            // drive that answered but did not enable, and this side's configuration and
            // commands.
            Self::SdoAbort { .. }
            | Self::Emergency { .. }
            | Self::Fault { .. }
            | Self::LeftOperation { .. }
            | Self::NotEnabled { state: Some(_), .. }
            | Self::Config(_)
            | Self::Command { .. } => K::Other,
        }
    }
}
