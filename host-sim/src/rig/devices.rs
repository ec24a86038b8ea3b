//! The world's faces behind the hal traits: a camera, an arm, a hand and a clock on
//! virtual time, each a handle on the one shared [`World`], each failing like a real one.

use std::cell::RefCell;
use std::rc::Rc;

use firmware::catcher::{ArmCommand, ArmState};
use firmware::hand::{HandCommand, HandState};
use firmware::vision::{Frame, FrameError, Window};
use hal::{Arm, Camera, Clock, Error, ErrorKind, ErrorType, Hand};
use serde::Serialize;

use crate::world::config::{FaultConfig, WorldConfig};
use crate::world::sensor::SimFrame;

use super::world::World;

/// A device handle on the shared world.
pub type Shared = Rc<RefCell<World>>;

/// A simulated device's error: which and why, and the kind a real device's would have.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SimDeviceError {
    /// What kind of failure it stands for.
    pub kind: ErrorKind,
    /// The device and the problem.
    pub message: String,
}

impl SimDeviceError {
    fn new(kind: ErrorKind, message: impl Into<String>) -> Self {
        Self { kind, message: message.into() }
    }

    /// The world's own errors (a time it cannot simulate, a non-finite state) and
    /// commands it refuses: nothing a device would retry or reconnect for.
    fn other(message: impl Into<String>) -> Self {
        Self::new(ErrorKind::Other, message)
    }

    /// An injected failure: the device stops answering.
    fn no_answer(device: &str) -> Self {
        Self::new(ErrorKind::Timeout, format!("{device}: no answer (injected failure)"))
    }
}

impl Error for SimDeviceError {
    fn kind(&self) -> ErrorKind {
        self.kind
    }
}

impl std::fmt::Display for SimDeviceError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.message)
    }
}

/// The camera, as the hal sees it.
pub struct SimCameraDevice {
    world: Shared,
    fails_at_s: Option<f64>,
    current: Option<SimFrame>,
    dropped_seen: u64,
    roi: (u32, u32),
}

impl ErrorType for SimCameraDevice {
    type Error = SimDeviceError;
}

impl SimCameraDevice {
    /// The frame not yet taken, if any, as the camera delivered it.
    pub(crate) fn poll_owned(&mut self) -> Result<Option<SimFrame>, SimDeviceError> {
        let mut w = self.world.borrow_mut();
        let now = w.now_ns;
        if FaultConfig::failed(self.fails_at_s, now) {
            return Err(SimDeviceError::no_answer("camera"));
        }
        w.camera.poll(now).map_err(|e| SimDeviceError::other(format!("camera: {e}")))
    }
}

/// A simulated frame as the firmware reads it.
pub(crate) fn frame_view(frame: &Option<SimFrame>) -> Result<Option<Frame<'_>>, SimDeviceError> {
    match frame {
        Some(f) => {
            // A frame the firmware's checks refuse: malformed, as a real camera's would be.
            f.frame().map(Some).map_err(|e: FrameError| {
                SimDeviceError::new(ErrorKind::InvalidData, format!("camera frame: {e:?}"))
            })
        }
        None => Ok(None),
    }
}

impl Camera for SimCameraDevice {
    fn poll(&mut self) -> Result<Option<Frame<'_>>, SimDeviceError> {
        self.current = self.poll_owned()?;
        frame_view(&self.current)
    }

    fn request_window(&mut self, window: Window) -> Result<(), SimDeviceError> {
        let mut w = self.world.borrow_mut();
        let now = w.now_ns;
        // The sensor reads out a fixed-size RoI or the full image: a window that fits the
        // RoI is centred in one, anything larger (a search stripe) takes the full image.
        let (rw, rh) = self.roi;
        let result = if window.width <= rw && window.height <= rh {
            let x = i64::from(window.x) - i64::from((rw - window.width) / 2);
            let y = i64::from(window.y) - i64::from((rh - window.height) / 2);
            w.camera.request_roi(now, x, y).map(|_| ())
        } else {
            w.camera.request_full_frame(now)
        };
        result.map_err(|e| SimDeviceError::other(format!("camera: {e}")))
    }

    fn take_dropped(&mut self) -> u32 {
        let total = self.world.borrow().camera.dropped_frames();
        let new = total - self.dropped_seen;
        self.dropped_seen = total;
        new as u32
    }
}

/// The arm, as the hal sees it.
pub struct SimArmDevice {
    world: Shared,
    fails_at_s: Option<f64>,
    last_stamp: Option<u64>,
}

impl ErrorType for SimArmDevice {
    type Error = SimDeviceError;
}

impl Arm for SimArmDevice {
    fn read(&mut self) -> Result<Option<ArmState>, SimDeviceError> {
        let w = self.world.borrow();
        if FaultConfig::failed(self.fails_at_s, w.now_ns) {
            return Err(SimDeviceError::no_answer("arm"));
        }
        let s = w.arm.reported_state();
        drop(w);
        if self.last_stamp == Some(s.stamp_ns) {
            return Ok(None);
        }
        self.last_stamp = Some(s.stamp_ns);
        Ok(Some(ArmState { stamp_ns: s.stamp_ns, q: s.q, qdot: s.qdot }))
    }

    fn send(&mut self, command: &ArmCommand) -> Result<(), SimDeviceError> {
        let mut w = self.world.borrow_mut();
        let now = w.now_ns;
        if FaultConfig::failed(self.fails_at_s, now) {
            // A dead controller takes nothing; the drives' own watchdog stops the arm.
            return Err(SimDeviceError::no_answer("arm"));
        }
        w.arm.command(now, command.q, command.qdot).map_err(|e| SimDeviceError::other(format!("arm: {e}")))
    }
}

/// The hand, as the hal sees it: positions and loads polled every few ticks.
pub struct SimHandDevice {
    world: Shared,
    poll_ticks: u64,
    reads: u64,
}

impl ErrorType for SimHandDevice {
    type Error = SimDeviceError;
}

impl Hand for SimHandDevice {
    fn read(&mut self) -> Result<Option<HandState>, SimDeviceError> {
        self.reads += 1;
        if !self.reads.is_multiple_of(self.poll_ticks) {
            return Ok(None);
        }
        let w = self.world.borrow();
        Ok(Some(HandState {
            stamp_ns: w.now_ns,
            positions: w.hand.present_positions(),
            loads: w.hand.loads(),
        }))
    }

    fn send(&mut self, command: &HandCommand) -> Result<(), SimDeviceError> {
        let mut w = self.world.borrow_mut();
        let now = w.now_ns;
        w.hand
            .command(now, command.goals, command.speeds)
            .map_err(|e| SimDeviceError::other(format!("hand: {e}")))
    }
}

/// The world's camera, arm and hand, as the hal sees them; the hand answers every
/// `hand_poll_ticks × reads_per_tick`-th read (the world's reads per controller tick).
pub(crate) fn sim_devices(
    world: &Shared,
    config: &WorldConfig,
    reads_per_tick: u64,
) -> (SimCameraDevice, SimArmDevice, SimHandDevice) {
    let roi = (config.camera.roi_width_px, config.camera.roi_height_px);
    let camera = SimCameraDevice {
        world: world.clone(),
        fails_at_s: config.faults.camera_fails_at_s,
        current: None,
        dropped_seen: 0,
        roi,
    };
    let arm =
        SimArmDevice { world: world.clone(), fails_at_s: config.faults.arm_fails_at_s, last_stamp: None };
    let poll_ticks = config.timing.hand_poll_ticks.max(1) * reads_per_tick.max(1);
    let hand = SimHandDevice { world: world.clone(), poll_ticks, reads: 0 };
    (camera, arm, hand)
}

/// Virtual time: waiting advances the world — and, paced (`eyecatch rt-sim`), then
/// sleeps until the same time has passed on the host's monotonic clock.
pub struct SimClock {
    pub(super) world: Shared,
    pub(super) pace: Option<Pace>,
}

impl SimClock {
    /// Virtual time only: each wait advances the world to it.
    pub(crate) fn unpaced(world: &Shared) -> Self {
        Self { world: world.clone(), pace: None }
    }
}

/// Real time for a paced run.
pub(super) struct Pace {
    /// Real time of virtual time 0; moved later whenever simulating the world made a
    /// tick miss its start, so that one slow frame does not make every later tick late.
    pub(super) origin: std::time::Instant,
    /// When the last wait returned, and whether the world's simulation overran it.
    pub(super) woke: std::time::Instant,
    pub(super) overran: bool,
}

/// One paced tick on the host's clock.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct RealTick {
    /// How late the tick started after its deadline, ns: the wake-up latency.
    pub lateness_ns: u64,
    /// Simulating the world up to this tick took longer than the time it simulates (a
    /// full frame renders in several ms): the tick started late and was not slept for;
    /// its lateness is not a wake-up latency.
    pub world_overran: bool,
    /// Reading the devices, the firmware tick, writing the outputs, ns.
    pub compute_ns: u64,
}

impl ErrorType for SimClock {
    type Error = SimDeviceError;
}

impl Clock for SimClock {
    fn now_ns(&mut self) -> u64 {
        self.world.borrow().now_ns
    }

    fn wait_until(&mut self, t_ns: u64) -> Result<(), SimDeviceError> {
        let mut w = self.world.borrow_mut();
        w.advance_to(t_ns);
        if let Some(pace) = &mut self.pace {
            let deadline = pace.origin + std::time::Duration::from_nanos(t_ns);
            let now = std::time::Instant::now();
            pace.overran = now > deadline;
            if pace.overran {
                pace.origin += now - deadline;
            } else {
                // Sleep to within 100 µs, then spin: sleeps overshoot by tens of µs.
                let early = std::time::Duration::from_micros(100);
                if let Some(rest) = deadline.checked_duration_since(now + early) {
                    std::thread::sleep(rest);
                }
                while std::time::Instant::now() < deadline {
                    std::hint::spin_loop();
                }
            }
            pace.woke = std::time::Instant::now();
        }
        match w.error.take() {
            Some(e) => Err(SimDeviceError::other(e.to_string())),
            None => Ok(()),
        }
    }
}
