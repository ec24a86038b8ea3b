//! Device traits (camera, arm, hand, clock) in terms of the firmware's own input and
//! output types, and the runner that moves data between devices and the firmware tick
//! (docs/design.md §1: `firmware` ← `hal` ← `host-sim`).
//!
//! The traits follow embedded-hal: small, one job each, every method fallible, errors as
//! associated types. The simulator implements them on virtual time, the Linux host on
//! real devices; [`Runner`] serves both.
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

/// A device's error type.
pub trait ErrorType {
    /// What can go wrong; its `Debug` names the device and the problem.
    type Error: core::fmt::Debug;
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
