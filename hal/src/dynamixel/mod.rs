//! The hand over serial: Dynamixel Protocol 1.0, 16 AX-12 servos at 1 Mbit/s.
//!
//! Each command that changed goes out as one SYNC_WRITE of goal position and moving speed
//! for all 16 servos (no reply). Protocol 1.0 on the AX-12 has no sync or bulk read, so
//! the present positions and loads are read one servo at a time (one READ each),
//! round-robin, by a poller thread that owns the port ([`DynamixelHand`]): a tick never
//! waits on the bus, and the firmware sees finger states a cycle (≈11 ms plus the USB
//! adapter's latency) old.
//!
//! # Servo errors: the grip policy
//!
//! A hand that closes on a ball stalls its fingers on it: an AX-12 pushing against the
//! ball at its torque limit sets the overload bit (bit 5) of every status it sends, and
//! with the factory Alarm Shutdown (0x12 = 0x24, overheating and overload) it would also
//! switch its own torque off and drop the ball. So a grip must not look like a fault:
//!
//! - *Start-up.* Before the poller runs, [`DynamixelHand::start`] sets every servo up for
//!   gripping ([`Bus::configure_grip`], values from [`GripConfig`] in [`BusOptions`]):
//!   Alarm Shutdown without overload (by default overheating only, 0x04), Alarm LED on
//!   every error (0x7F), and the Torque Limit (0x22; by default 1023, full torque). Every
//!   write's status is checked, and the EEPROM values are read back: a servo that refuses
//!   fails the open, naming the device, the servo and the problem.
//! - *Overload is a condition, not a fault.* A status with the overload bit (and no
//!   other) still carries its data: [`Bus::read_present`] returns the reading with the
//!   flag ([`Reading::overload`]), and the hand counts such readings per finger
//!   ([`DynamixelHand::overloads`]). Expected while the hand is closed on a ball. A finger
//!   that stays stalled holds at its torque limit, which is still not an error; it heats,
//!   and overheating is one.
//! - *Every other bit is a fault* ([`Problem::ServoError`], naming the servo and every bit
//!   set, overload included): overheating, input voltage, angle limit, range and
//!   instruction on the first answer, checksum once the retries are spent, and the
//!   undefined bit 7.
//!   It ends the poller: the hand read fails and the runner's safe stop takes over.
//!
//! A small codec ([`protocol`]) instead of `rustypot`: that crate depends on `serialport`
//! (libudev on Linux), `clap`, `env_logger` and `signal-hook`, and owns its port I/O;
//! here the port is a two-method trait ([`Port`]) so the client runs over a pty in tests.

use std::string::String;

pub mod protocol;

mod client;
mod hand;
#[cfg(target_os = "linux")]
mod serial;

pub use client::{Bus, BusOptions, GripConfig, Reading};
pub use hand::{DynamixelHand, default_ids};
pub use protocol::ErrorBits;
#[cfg(target_os = "linux")]
pub use serial::SerialPort;

/// What went wrong, on which device (the serial port's path).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct DynamixelError {
    /// The serial port, e.g. `/dev/ttyUSB0`.
    pub device: String,
    /// The problem.
    pub problem: Problem,
}

/// A problem with the port or with one servo.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Problem {
    /// The path cannot name a device (it contains a NUL byte).
    InvalidPath,
    /// A system call on the port failed.
    Os {
        /// Which call.
        during: &'static str,
        /// Its errno.
        errno: i32,
    },
    /// The device is gone (unplugged, or the other end of the line hung up).
    Disconnected,
    /// The port did not take the bytes in time.
    WriteTimeout,
    /// No whole status packet from the servo before the deadline, after every retry.
    Timeout {
        /// The servo.
        servo: u8,
    },
    /// The servo's answers had bad checksums, after every retry.
    BadChecksum {
        /// The servo.
        servo: u8,
    },
    /// The servo's status reports a fault (overheating, voltage, angle limit...; overload
    /// alone is not one, but is among the bits when it comes with one).
    ServoError {
        /// The servo.
        servo: u8,
        /// Its error byte.
        bits: ErrorBits,
    },
    /// The servo's answer has the wrong number of parameters.
    Malformed {
        /// The servo.
        servo: u8,
        /// How many it had.
        params: usize,
    },
    /// A packet would carry more parameters than Protocol 1.0 allows.
    PacketTooLong {
        /// How many.
        params: usize,
    },
    /// A command value above the AX-12's 1023.
    CommandOutOfRange {
        /// The servo it was for.
        servo: u8,
        /// The value.
        value: u16,
    },
    /// The grip configuration cannot be written ([`GripConfig`]); nothing was sent.
    InvalidGrip {
        /// What is wrong with it.
        reason: &'static str,
    },
    /// The servo answered a write without error but read back its old value (is its
    /// EEPROM locked?).
    NotKept {
        /// The servo.
        servo: u8,
        /// The control table address written.
        address: u8,
    },
    /// The poller thread stopped without saying why (it could not be started, or panicked).
    PollerGone,
}

impl core::fmt::Display for DynamixelError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "Dynamixel hand on {}: ", self.device)?;
        match self.problem {
            Problem::InvalidPath => write!(f, "the path contains a NUL byte"),
            Problem::Os { during, errno } => {
                write!(f, "{during} failed: {}", std::io::Error::from_raw_os_error(errno))
            }
            Problem::Disconnected => write!(f, "device disconnected"),
            Problem::WriteTimeout => write!(f, "the port did not take the bytes in time"),
            Problem::Timeout { servo } => write!(f, "servo {servo} did not answer"),
            Problem::BadChecksum { servo } => write!(f, "servo {servo} answered with bad checksums"),
            Problem::ServoError { servo, bits } => {
                write!(f, "servo {servo} reports")?;
                for name in bits.names() {
                    write!(f, " {name}")?;
                }
                write!(f, " error ({:#04x})", bits.0)
            }
            Problem::Malformed { servo, params } => {
                write!(f, "servo {servo} answered with {params} parameters")
            }
            Problem::PacketTooLong { params } => write!(f, "a packet of {params} parameters is too long"),
            Problem::CommandOutOfRange { servo, value } => {
                write!(f, "command {value} for servo {servo} is above 1023")
            }
            Problem::InvalidGrip { reason } => write!(f, "invalid grip configuration: {reason}"),
            Problem::NotKept { servo, address } => write!(
                f,
                "servo {servo} did not keep the value written at address {address:#04x} (EEPROM locked?)"
            ),
            Problem::PollerGone => write!(f, "the poller thread stopped"),
        }
    }
}

impl std::error::Error for DynamixelError {}

impl crate::Error for DynamixelError {
    fn kind(&self) -> crate::ErrorKind {
        use crate::ErrorKind as K;
        match self.problem {
            // The errno as the OS sees it (the port already makes EIO, ENXIO and ENODEV a
            // disconnect).
            Problem::Os { errno, .. } => K::from(&std::io::Error::from_raw_os_error(errno)),
            Problem::Disconnected => K::Disconnected,
            Problem::WriteTimeout | Problem::Timeout { .. } => K::Timeout,
            // Corrupted on the line: the next exchange may well get through.
            Problem::BadChecksum { .. } => K::Transient,
            // The servo saw our instruction corrupted, and nothing else went wrong.
            Problem::ServoError { bits, .. } if bits.0 & !ErrorBits::OVERLOAD == ErrorBits::CHECKSUM => {
                K::Transient
            }
            Problem::Malformed { .. } => K::InvalidData,
            // A fault the servo reports about itself (overheating, voltage...), a servo
            // that does not keep its settings, or a mistake on this side.
            Problem::ServoError { .. }
            | Problem::NotKept { .. }
            | Problem::InvalidPath
            | Problem::PacketTooLong { .. }
            | Problem::CommandOutOfRange { .. }
            | Problem::InvalidGrip { .. }
            | Problem::PollerGone => K::Other,
        }
    }
}

/// A byte line to the servos: a serial port, or a test double.
pub trait Port {
    /// The device's name for errors (its path).
    fn device(&self) -> &str;
    /// Sends every byte.
    fn write_all(&mut self, bytes: &[u8]) -> Result<(), DynamixelError>;
    /// Reads what has arrived into `buf`, waiting at most `timeout` for the first byte;
    /// `Ok(0)` when nothing came.
    fn read(&mut self, buf: &mut [u8], timeout: core::time::Duration) -> Result<usize, DynamixelError>;
    /// Drops whatever has arrived and not been read (a late answer to an old request).
    fn discard_input(&mut self) -> Result<(), DynamixelError>;
}
