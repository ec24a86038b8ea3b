//! The hand over serial: Dynamixel Protocol 1.0, 16 AX-12 servos at 1 Mbit/s.
//!
//! Each command that changed goes out as one SYNC_WRITE of goal position and moving speed
//! for all 16 servos (no reply). Protocol 1.0 on the AX-12 has no sync or bulk read, so
//! the present positions are read one servo at a time, round-robin, by a poller thread
//! that owns the port ([`DynamixelHand`]): a tick never waits on the bus, and the
//! firmware sees finger states a cycle (≈10 ms plus the USB adapter's latency) old.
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

pub use client::{Bus, BusOptions};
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
    /// The servo's status reports errors (overload, overheating, voltage, angle limit...).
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
            Problem::PollerGone => write!(f, "the poller thread stopped"),
        }
    }
}

impl std::error::Error for DynamixelError {}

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
