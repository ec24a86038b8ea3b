//! Device traits (camera, arm, hand, clock) in terms of the firmware's own input and
//! output types, and the runner that moves data between devices and the firmware tick
//! (docs/design.md §1: `firmware` ← `hal` ← `host-sim`).
//!
//! The traits follow embedded-hal: small, one job each, every method fallible, errors as
//! associated types. The simulator implements them on virtual time, the Linux host on
//! real devices; [`Runner`] serves both.
//!
//! # Errors
//!
//! Each device's error type is its own, naming the device and the problem, and implements
//! [`Error`]: its [`kind`](Error::kind) says which of the few [`ErrorKind`]s it is
//! (disconnected, timeout, transient, invalid data, other), so that generic code can tell
//! a pulled cable from a corrupted frame without knowing the device. The runner reports
//! the first failure with its kind ([`DeviceFailure`]).
//!
//! # For HAL authors
//!
//! A backend implements [`ErrorType`] and its device's trait, with an error type whose
//! kinds it chooses. Here a camera that is unplugged after three polls, an arm that keeps
//! what it is sent, no hand and a virtual clock, run by the [`Runner`]:
//!
//! ```
//! use std::cell::Cell;
//! use std::convert::Infallible;
//! use std::rc::Rc;
//!
//! use hal::firmware::catcher::{ArmCommand, ArmState, Catcher, CatcherConfig, Joints, Phase};
//! use hal::firmware::hand::{HandCommand, HandState};
//! use hal::firmware::robot::HOME;
//! use hal::firmware::vision::{Frame, Window};
//! use hal::{Arm, Camera, Clock, Device, ErrorKind, ErrorType, Hand, Runner};
//!
//! /// What can go wrong with the camera.
//! #[derive(Debug)]
//! enum CameraError {
//!     Unplugged,
//! }
//!
//! impl hal::Error for CameraError {
//!     fn kind(&self) -> ErrorKind {
//!         match self {
//!             CameraError::Unplugged => ErrorKind::Disconnected,
//!         }
//!     }
//! }
//!
//! struct StubCamera {
//!     polls_left: u32,
//! }
//!
//! impl ErrorType for StubCamera {
//!     type Error = CameraError;
//! }
//!
//! impl Camera for StubCamera {
//!     fn poll(&mut self) -> Result<Option<Frame<'_>>, CameraError> {
//!         self.polls_left = self.polls_left.checked_sub(1).ok_or(CameraError::Unplugged)?;
//!         Ok(None)
//!     }
//!     fn request_window(&mut self, _: Window) -> Result<(), CameraError> {
//!         Ok(())
//!     }
//!     fn take_dropped(&mut self) -> u32 {
//!         0
//!     }
//! }
//!
//! /// At home, stamped on the clock's time; it cannot fail.
//! struct StubArm {
//!     now_ns: Rc<Cell<u64>>,
//!     sent: Vec<ArmCommand>,
//! }
//!
//! impl ErrorType for StubArm {
//!     type Error = Infallible;
//! }
//!
//! impl Arm for StubArm {
//!     fn read(&mut self) -> Result<Option<ArmState>, Infallible> {
//!         let (q, qdot) = (Joints::from(HOME), Joints::zeros());
//!         Ok(Some(ArmState { stamp_ns: self.now_ns.get(), q, qdot }))
//!     }
//!     fn send(&mut self, command: &ArmCommand) -> Result<(), Infallible> {
//!         self.sent.push(*command);
//!         Ok(())
//!     }
//! }
//!
//! struct NoHand;
//!
//! impl ErrorType for NoHand {
//!     type Error = Infallible;
//! }
//!
//! impl Hand for NoHand {
//!     fn read(&mut self) -> Result<Option<HandState>, Infallible> {
//!         Ok(None)
//!     }
//!     fn send(&mut self, _: &HandCommand) -> Result<(), Infallible> {
//!         Ok(())
//!     }
//! }
//!
//! /// Waiting is the time passing.
//! struct VirtualClock(Rc<Cell<u64>>);
//!
//! impl ErrorType for VirtualClock {
//!     type Error = Infallible;
//! }
//!
//! impl Clock for VirtualClock {
//!     fn now_ns(&mut self) -> u64 {
//!         self.0.get()
//!     }
//!     fn wait_until(&mut self, t_ns: u64) -> Result<(), Infallible> {
//!         self.0.set(self.0.get().max(t_ns));
//!         Ok(())
//!     }
//! }
//!
//! let time = Rc::new(Cell::new(0));
//! let arm = StubArm { now_ns: time.clone(), sent: Vec::new() };
//! let catcher = Catcher::new(&CatcherConfig::default()).unwrap();
//! let mut runner = Runner::new(StubCamera { polls_left: 3 }, arm, NoHand, VirtualClock(time), catcher);
//! for _ in 0..5 {
//!     runner.step();
//! }
//! // Every tick commanded the arm; the fourth poll, in tick 3, found the camera unplugged:
//! // the failure names the device, the tick and the kind, and the firmware stopped the arm.
//! assert_eq!(runner.arm.sent.len(), 5);
//! let failure = runner.failure().unwrap();
//! assert_eq!((failure.device, failure.tick, failure.kind), (Device::Camera, 3, ErrorKind::Disconnected));
//! assert_eq!(runner.catcher().phase(), Phase::SafeStop);
//! ```
#![no_std]
#![deny(unsafe_code)]
#![deny(missing_docs)]
#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used, clippy::panic))]

#[cfg(feature = "std")]
extern crate std;

#[cfg(feature = "canopen")]
pub mod canopen;
#[cfg(feature = "dynamixel")]
pub mod dynamixel;
#[cfg(feature = "aravis")]
pub mod genicam;
#[cfg(feature = "recording")]
pub mod recording;
#[cfg(feature = "rt")]
pub mod rt;
mod runner;
#[cfg(any(feature = "rt", feature = "v4l2", feature = "aravis"))]
pub mod shared;
#[cfg(feature = "rt")]
pub mod timing;
#[cfg(feature = "v4l2")]
pub mod v4l2;

pub use firmware;
pub use runner::{Device, DeviceErrors, DeviceFailure, Runner, TickSink, TickTiming};

use firmware::catcher::{ArmCommand, ArmState};
use firmware::hand::{HandCommand, HandState};
use firmware::vision::{Frame, Window};

/// A device's error: whatever the backend says, plus the [`ErrorKind`] generic code can
/// act on (embedded-hal's `Error` pattern).
pub trait Error: core::fmt::Debug {
    /// The error as one of the generic kinds: a backend's errors, defined freely, mapped
    /// to the few a caller can react to without knowing the device.
    fn kind(&self) -> ErrorKind;
}

impl Error for core::convert::Infallible {
    fn kind(&self) -> ErrorKind {
        match *self {}
    }
}

/// What kind of failure a device error is: the common set every backend maps its own
/// errors to, so that the runner (and, later, a recovery policy) can tell them apart.
///
/// Shown as short lowercase words:
///
/// ```
/// use hal::ErrorKind;
/// let words = [ErrorKind::Disconnected, ErrorKind::Timeout, ErrorKind::InvalidData].map(|k| k.to_string());
/// assert_eq!(words, ["disconnected", "timeout", "invalid data"]);
/// ```
#[derive(Debug, Copy, Clone, Eq, PartialEq, Ord, PartialOrd, Hash)]
pub enum ErrorKind {
    /// The device is gone or its link is down (unplugged, hung up, bus off): nothing will
    /// come from it until it is reconnected or reopened.
    Disconnected,
    /// No answer within the deadline (a servo that does not reply, a camera whose frames
    /// stopped, a drive whose process data stopped).
    Timeout,
    /// A one-off fault expected to clear on retry: a CRC or checksum error, a dropped
    /// frame, an interrupted call.
    Transient,
    /// The device answered, but what it sent is malformed or out of range (wrong length,
    /// unknown format, impossible value).
    InvalidData,
    /// Anything else: a fault the device reports about itself, a refused configuration,
    /// a bug on this side. The error itself says more.
    Other,
}

impl Error for ErrorKind {
    #[inline]
    fn kind(&self) -> ErrorKind {
        *self
    }
}

impl core::error::Error for ErrorKind {}

impl core::fmt::Display for ErrorKind {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            Self::Disconnected => "disconnected",
            Self::Timeout => "timeout",
            Self::Transient => "transient",
            Self::InvalidData => "invalid data",
            Self::Other => "other",
        })
    }
}

#[cfg(feature = "std")]
impl From<std::io::ErrorKind> for ErrorKind {
    /// An OS error's kind as a device's: a timed-out or would-block call is a timeout, a
    /// link that is not there (any more) is a disconnect, an interrupted call is
    /// transient, invalid data stays so.
    fn from(kind: std::io::ErrorKind) -> Self {
        use std::io::ErrorKind as Io;
        match kind {
            Io::TimedOut | Io::WouldBlock => Self::Timeout,
            Io::NotFound
            | Io::NotConnected
            | Io::BrokenPipe
            | Io::ConnectionReset
            | Io::ConnectionAborted
            | Io::ConnectionRefused
            | Io::UnexpectedEof
            | Io::NetworkDown
            | Io::NetworkUnreachable
            | Io::HostUnreachable => Self::Disconnected,
            Io::Interrupted => Self::Transient,
            Io::InvalidData => Self::InvalidData,
            _ => Self::Other,
        }
    }
}

#[cfg(feature = "std")]
impl From<&std::io::Error> for ErrorKind {
    /// As its [`std::io::ErrorKind`], but on Linux ENXIO and ENODEV (a device node whose
    /// device is gone), which std leaves uncategorised, are a disconnect.
    fn from(error: &std::io::Error) -> Self {
        // ENXIO 6, ENODEV 19 (Linux's numbers; no libc here).
        #[cfg(target_os = "linux")]
        if matches!(error.raw_os_error(), Some(6 | 19)) {
            return Self::Disconnected;
        }
        Self::from(error.kind())
    }
}

/// A device's error type.
pub trait ErrorType {
    /// What can go wrong; its `Debug` names the device and the problem, its
    /// [`Error::kind`] what kind of failure it is.
    type Error: Error;
}

impl<T: ErrorType + ?Sized> ErrorType for &T {
    type Error = T::Error;
}

impl<T: ErrorType + ?Sized> ErrorType for &mut T {
    type Error = T::Error;
}

/// The hand camera.
pub trait Camera: ErrorType {
    /// A frame not yet taken, if any: a view of the camera's buffer, valid until the next
    /// call, stamped with its mid-exposure time. The simulator hands frames over in order;
    /// a real camera's backend hands over the newest and counts those it skipped in
    /// [`Self::take_dropped`], so a slow tick never builds up latency.
    fn poll(&mut self) -> Result<Option<Frame<'_>>, Self::Error>;
    /// The window the next exposures should capture (the dynamic RoI).
    fn request_window(&mut self, window: Window) -> Result<(), Self::Error>;
    /// Frames lost (queue overflow, transfer errors) since the last call.
    fn take_dropped(&mut self) -> u32;
}

/// The arm's joint controller.
pub trait Arm: ErrorType {
    /// The newest joint state, if a new one arrived since the last call.
    fn read(&mut self) -> Result<Option<ArmState>, Self::Error>;
    /// This tick's command.
    fn send(&mut self, command: &ArmCommand) -> Result<(), Self::Error>;
}

/// The hand's servos.
pub trait Hand: ErrorType {
    /// The newest finger positions and loads, if new ones arrived since the last call.
    fn read(&mut self) -> Result<Option<HandState>, Self::Error>;
    /// New goals and speeds for every servo.
    fn send(&mut self, command: &HandCommand) -> Result<(), Self::Error>;
}

/// The monotonic clock the ticks run on.
pub trait Clock: ErrorType {
    /// Now, ns.
    fn now_ns(&mut self) -> u64;
    /// Returns at `t_ns` (or at once if it is past): sleeps on a real clock, advances the
    /// world on a simulated one.
    fn wait_until(&mut self, t_ns: u64) -> Result<(), Self::Error>;
}

/// The cell's E-stop input (a signal, a file; later a GPIO line or a CAN message): while
/// it is asserted the firmware's safe stop starts on the tick that reads it. No safety
/// function: the hardwired stop is the cell's (docs/safety.md).
pub trait EStop {
    /// Whether the stop is asserted now. Read once a tick, after the wait, so it must be
    /// cheap and never block; a source that cannot tell says asserted.
    fn asserted(&mut self) -> bool;
}

/// No E-stop input.
impl EStop for () {
    fn asserted(&mut self) -> bool {
        false
    }
}

impl<T: Camera + ?Sized> Camera for &mut T {
    #[inline]
    fn poll(&mut self) -> Result<Option<Frame<'_>>, Self::Error> {
        T::poll(self)
    }

    #[inline]
    fn request_window(&mut self, window: Window) -> Result<(), Self::Error> {
        T::request_window(self, window)
    }

    #[inline]
    fn take_dropped(&mut self) -> u32 {
        T::take_dropped(self)
    }
}

impl<T: Arm + ?Sized> Arm for &mut T {
    #[inline]
    fn read(&mut self) -> Result<Option<ArmState>, Self::Error> {
        T::read(self)
    }

    #[inline]
    fn send(&mut self, command: &ArmCommand) -> Result<(), Self::Error> {
        T::send(self, command)
    }
}

impl<T: Hand + ?Sized> Hand for &mut T {
    #[inline]
    fn read(&mut self) -> Result<Option<HandState>, Self::Error> {
        T::read(self)
    }

    #[inline]
    fn send(&mut self, command: &HandCommand) -> Result<(), Self::Error> {
        T::send(self, command)
    }
}

impl<T: Clock + ?Sized> Clock for &mut T {
    #[inline]
    fn now_ns(&mut self) -> u64 {
        T::now_ns(self)
    }

    #[inline]
    fn wait_until(&mut self, t_ns: u64) -> Result<(), Self::Error> {
        T::wait_until(self, t_ns)
    }
}

#[cfg(all(test, feature = "std"))]
mod tests {
    use super::ErrorKind;
    use std::io;

    #[test]
    fn os_errors_have_the_kind_of_what_they_mean_for_a_device() {
        let cases = [
            (io::ErrorKind::TimedOut, ErrorKind::Timeout),
            (io::ErrorKind::WouldBlock, ErrorKind::Timeout),
            (io::ErrorKind::NotConnected, ErrorKind::Disconnected),
            (io::ErrorKind::BrokenPipe, ErrorKind::Disconnected),
            (io::ErrorKind::ConnectionReset, ErrorKind::Disconnected),
            (io::ErrorKind::NotFound, ErrorKind::Disconnected),
            (io::ErrorKind::NetworkDown, ErrorKind::Disconnected),
            (io::ErrorKind::Interrupted, ErrorKind::Transient),
            (io::ErrorKind::InvalidData, ErrorKind::InvalidData),
            (io::ErrorKind::PermissionDenied, ErrorKind::Other),
            (io::ErrorKind::InvalidInput, ErrorKind::Other),
        ];
        for (io, kind) in cases {
            assert_eq!(ErrorKind::from(io), kind, "{io:?}");
            assert_eq!(ErrorKind::from(&io::Error::from(io)), kind, "{io:?}");
        }
        // ENODEV, ENXIO: std has no kind for them; a device node without its device.
        #[cfg(target_os = "linux")]
        for errno in [6, 19] {
            assert_eq!(ErrorKind::from(&io::Error::from_raw_os_error(errno)), ErrorKind::Disconnected);
        }
        // EIO stays other: the backends that know it means an unplugged device say so.
        assert_eq!(ErrorKind::from(&io::Error::from_raw_os_error(5)), ErrorKind::Other);
    }
}
