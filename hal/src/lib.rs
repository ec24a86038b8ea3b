//! Device traits (camera, arm, hand, clock) in terms of the firmware's own input and
//! output types, and the runner that moves data between devices and the firmware tick.
//!
//! The traits and the runner arrive with the catcher's static schedule; for now this
//! crate only fixes the dependency direction `firmware ← hal ← host-sim`.
#![no_std]
#![deny(unsafe_code)]
#![deny(missing_docs)]

pub use firmware;
