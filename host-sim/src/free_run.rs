//! `eyecatch rt-sim --free-running`: the simulated world on a thread of its own, advanced
//! to the host's monotonic clock every [`WORLD_PERIOD_NS`], and the catcher on the real
//! 2 ms runner behind mailboxes — as on the robot, where device threads deliver frames
//! and states when they arrive, not when a tick asks. What reaches each tick depends on
//! the machine's timing, so the run is checked the way a robot's is: record it, then
//! `eyecatch replay --verify` the log.
//!
//! The world thread is the devices' side: it applies the newest commands when it next
//! wakes, then posts the newest arm state, hand state and frame (a frame not taken before
//! the next one is counted dropped, as a camera's backend does). A full frame renders in
//! several ms here, so frames arrive late on this machine: what the firmware must live
//! with on a slow device.

use std::cell::RefCell;
use std::rc::Rc;
use std::sync::Arc;
use std::sync::atomic::{AtomicU32, Ordering};

use firmware::catcher::{ArmCommand, ArmState, Catcher, CatcherConfig};
use firmware::hand::{HandCommand, HandState};
use firmware::vision::{Frame, Window};
use hal::rt::{MonotonicClock, SleepError, monotonic_ns};
use hal::shared::{Reader, Status, Writer, latest};
use hal::{Arm, Camera, Clock, Error, ErrorKind, ErrorType, Hand, Runner};

use crate::rig::{
    FailedDevice, LogRequest, RealTick, RigError, SimClock, SimDeviceError, Tally, ThrowReport, World,
    frame_view, sim_devices,
};
use crate::world::config::WorldConfig;
use crate::world::judge::JudgeError;
use crate::world::sensor::SimFrame;
use firmware::catcher::TICK_NS;

/// How often the world thread wakes, ns: a quarter of the tick.
pub const WORLD_PERIOD_NS: u64 = 500_000;

/// What the world thread and the controller share besides the mailboxes: each device's
/// first error (the camera's also carries the world thread's stop flag), and the frames
/// the camera dropped. Lock-free on both
/// sides (`hal::shared`), as on the robot: the tick may be SCHED_FIFO, the world is not.
#[derive(Default)]
struct Shared {
    devices: [Status<SimDeviceError>; 3],
    dropped: AtomicU32,
}

/// Which device a [`Posted`] is, and its entry in [`Shared::devices`].
const CAMERA: usize = 0;
const ARM: usize = 1;
const HAND: usize = 2;

/// The world's ends of the mailboxes: newest values only.
struct WorldSide {
    frame: Writer<Option<SimFrame>>,
    arm_state: Writer<Option<ArmState>>,
    hand_state: Writer<Option<HandState>>,
    window: Reader<Option<Window>>,
    arm_command: Reader<Option<ArmCommand>>,
    hand_command: Reader<Option<HandCommand>>,
    shared: Arc<Shared>,
}

/// The newest value a reader has not seen yet.
fn newest<T: Copy + Send>(reader: &mut Reader<Option<T>>) -> Option<T> {
    reader.take().copied().flatten()
}

/// The world's side: wakes every period, applies the commands, advances the world to
/// now, posts what the devices say; returns the world when told to stop.
fn world_thread(
    world: World,
    config: &WorldConfig,
    mut mail: WorldSide,
    origin_ns: u64,
) -> Result<World, RigError> {
    // The devices' side is never real-time, as on the robot (`rt-sim --fifo` made the
    // spawning thread SCHED_FIFO).
    hal::rt::leave_real_time().map_err(|e| RigError::WorldThread(e.to_string()))?;
    let shared = Rc::new(RefCell::new(world));
    let (mut camera, mut arm, mut hand) = sim_devices(&shared, config, TICK_NS / WORLD_PERIOD_NS);
    let mut world_clock = SimClock::unpaced(&shared);
    let mut due = origin_ns;
    let status = Arc::clone(&mail.shared);
    let fail = |device: usize, e: SimDeviceError| status.devices[device].fail(e);
    while !status.devices[CAMERA].stopping() {
        due += WORLD_PERIOD_NS;
        // A clock that cannot sleep makes this loop spin; the world stays correct.
        let _ = MonotonicClock.wait_until(due);
        let now = monotonic_ns().saturating_sub(origin_ns);
        let advanced = world_clock.wait_until(now);
        let sent = newest(&mut mail.arm_command).map_or(Ok(()), |c| arm.send(&c));
        let held = newest(&mut mail.hand_command).map_or(Ok(()), |c| hand.send(&c));
        let moved = newest(&mut mail.window).map_or(Ok(()), |w| camera.request_window(w));
        if let Err(e) = advanced.and(moved) {
            fail(CAMERA, e);
        }
        match camera.poll_owned() {
            // A frame the controller never took is dropped, as a camera's backend does.
            Ok(Some(f)) => {
                let replaced = mail.frame.publish(Some(f));
                status.dropped.fetch_add(u32::from(replaced), Ordering::Relaxed);
            }
            Ok(None) => {}
            Err(e) => fail(CAMERA, e),
        }
        status.dropped.fetch_add(camera.take_dropped(), Ordering::Relaxed);
        match sent.and(arm.read()) {
            Ok(Some(s)) => {
                mail.arm_state.publish(Some(s));
            }
            Ok(None) => {}
            Err(e) => fail(ARM, e),
        }
        match held.and(hand.read()) {
            Ok(Some(s)) => {
                mail.hand_state.publish(Some(s));
            }
            Ok(None) => {}
            Err(e) => fail(HAND, e),
        }
    }
    drop((camera, arm, hand, world_clock));
    Rc::try_unwrap(shared).map(RefCell::into_inner).map_err(|_| RigError::Judge(JudgeError::Empty))
}

/// A device error posted by the world thread, with the kind the world gave it.
#[derive(Debug)]
pub struct WorldDeviceError(pub SimDeviceError);

impl Error for WorldDeviceError {
    fn kind(&self) -> ErrorKind {
        self.0.kind()
    }
}

impl std::fmt::Display for WorldDeviceError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        self.0.fmt(f)
    }
}

/// The controller's side of one device: the newest state `S` the world posted, and the
/// mailbox for its newest command `C`.
struct Posted<S: Send, C: Send, const D: usize> {
    state: Reader<Option<S>>,
    command: Writer<Option<C>>,
    shared: Arc<Shared>,
}

impl<S: Send, C: Send, const D: usize> Posted<S, C, D> {
    /// The device's first error, if the world thread posted one.
    fn check(&self) -> Result<(), WorldDeviceError> {
        self.shared.devices[D].error().map_or(Ok(()), |e| Err(WorldDeviceError(e.clone())))
    }

    fn send(&mut self, command: C) -> Result<(), WorldDeviceError> {
        self.command.publish(Some(command));
        self.check()
    }
}

impl<S: Copy + Send, C: Send, const D: usize> Posted<S, C, D> {
    fn read(&mut self) -> Result<Option<S>, WorldDeviceError> {
        self.check()?;
        Ok(newest(&mut self.state))
    }
}

impl<S: Send, C: Send, const D: usize> ErrorType for Posted<S, C, D> {
    type Error = WorldDeviceError;
}

/// The controller's camera, arm and hand.
type PostedCamera = Posted<SimFrame, Window, CAMERA>;
type PostedArm = Posted<ArmState, ArmCommand, ARM>;
type PostedHand = Posted<HandState, HandCommand, HAND>;

impl Camera for PostedCamera {
    fn poll(&mut self) -> Result<Option<Frame<'_>>, WorldDeviceError> {
        self.check()?;
        // The frame stays in the mailbox's buffer until the next poll.
        frame_view(self.state.take().unwrap_or(&None)).map_err(WorldDeviceError)
    }

    fn request_window(&mut self, window: Window) -> Result<(), WorldDeviceError> {
        self.send(window)
    }

    fn take_dropped(&mut self) -> u32 {
        self.shared.dropped.swap(0, Ordering::Relaxed)
    }
}

impl Arm for PostedArm {
    fn read(&mut self) -> Result<Option<ArmState>, WorldDeviceError> {
        Posted::read(self)
    }

    fn send(&mut self, command: &ArmCommand) -> Result<(), WorldDeviceError> {
        Posted::send(self, *command)
    }
}

impl Hand for PostedHand {
    fn read(&mut self) -> Result<Option<HandState>, WorldDeviceError> {
        Posted::read(self)
    }

    fn send(&mut self, command: &HandCommand) -> Result<(), WorldDeviceError> {
        Posted::send(self, *command)
    }
}

/// The mailboxes between the world thread and the controller's three devices.
fn mailboxes() -> (WorldSide, PostedCamera, PostedArm, PostedHand) {
    let shared = Arc::new(Shared::default());
    let (frame, frames) = latest(None);
    let (arm_state, arm_states) = latest(None);
    let (hand_state, hand_states) = latest(None);
    let (windows, window) = latest(None);
    let (arm_commands, arm_command) = latest(None);
    let (hand_commands, hand_command) = latest(None);
    let camera = Posted { state: frames, command: windows, shared: Arc::clone(&shared) };
    let arm = Posted { state: arm_states, command: arm_commands, shared: Arc::clone(&shared) };
    let hand = Posted { state: hand_states, command: hand_commands, shared: Arc::clone(&shared) };
    let world = WorldSide { frame, arm_state, hand_state, window, arm_command, hand_command, shared };
    (world, camera, arm, hand)
}

/// The host's monotonic clock, counted from the world's time 0.
struct WorldTime {
    origin_ns: u64,
}

impl ErrorType for WorldTime {
    type Error = SleepError;
}

impl Clock for WorldTime {
    fn now_ns(&mut self) -> u64 {
        monotonic_ns().saturating_sub(self.origin_ns)
    }

    fn wait_until(&mut self, t_ns: u64) -> Result<(), SleepError> {
        MonotonicClock.wait_until(self.origin_ns.saturating_add(t_ns))
    }
}

/// Runs throw `index` of campaign `seed` free-running; every tick's timing goes to
/// `ticks`, and the run to `log` if given.
pub fn run_throw(
    world_config: &WorldConfig,
    firmware_config: &CatcherConfig,
    (seed, index): (u64, u64),
    log: Option<LogRequest<'_>>,
    ticks: &mut Vec<RealTick>,
) -> Result<ThrowReport, RigError> {
    let q0 = firmware_config.robot.home();
    let mut world = World::new(world_config, seed, index, &q0)?;
    if log.is_some() {
        world.record_scene();
    }
    let config = CatcherConfig { camera: world.given_intrinsics(), ..*firmware_config };
    let catcher = Catcher::new(&config).map_err(RigError::Firmware)?;
    // On the robot's terms: a recorder that cannot keep up drops ticks.
    let mut recorder = log
        .map(|l| crate::sim_log::create(l.path, world_config, &config, (seed, index), l.frames, false))
        .transpose()
        .map_err(RigError::Record)?;
    let end_ns = world.end_ns(&world_config.timing);
    let (world_side, camera, arm, hand) = mailboxes();
    let shared = Arc::clone(&world_side.shared);
    let origin_ns = monotonic_ns();
    let thread_config = world_config.clone();
    let world = std::thread::Builder::new()
        .name("eyecatch-world".into())
        .spawn(move || world_thread(world, &thread_config, world_side, origin_ns))
        .map_err(|e| RigError::WorldThread(e.to_string()))?;
    let mut runner = Runner::new(camera, arm, hand, WorldTime { origin_ns }, catcher);
    let mut tally = Tally::default();
    loop {
        let out = runner.step_into(&mut recorder);
        let t = runner.timing();
        ticks.push(RealTick {
            lateness_ns: t.lateness_ns(),
            world_overran: false,
            compute_ns: t.compute_ns(),
        });
        if tally.add(runner.tick_index(), &out, &world_config.timing) || t.due_ns >= end_ns {
            break;
        }
    }
    let ticks_run = runner.tick_index();
    let failure = FailedDevice::of(&runner);
    drop(runner);
    shared.devices[CAMERA].stop();
    let mut world = world.join().map_err(|_| RigError::WorldThread("the world thread panicked".into()))??;
    tally.check_move(&mut world);
    if let Some(recorder) = recorder {
        crate::sim_log::finish(recorder, world.truth(), world.scene()).map_err(RigError::Record)?;
    }
    tally.report(&world, world_config, index, ticks_run, failure)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_camera_that_stops_answering_reaches_the_runner_as_a_timeout_through_the_mailboxes() {
        let mut world = WorldConfig::default();
        // Early, and the run goes on 0.3 s after the safe stop (the default): time enough
        // for the world thread's error to reach the runner even if an overrun on a loaded
        // machine stopped the arm first.
        world.faults.camera_fails_at_s = Some(0.02);
        let report = run_throw(&world, &CatcherConfig::default(), (1, 0), None, &mut Vec::new()).unwrap();
        let failure = report.device_failure.expect("no device failure");
        // The tick it reached the runner at depends on this machine's timing (a late tick
        // skips periods); which device, what kind and what error do not.
        assert_eq!((failure.device.as_str(), failure.kind.as_str()), ("camera", "timeout"));
        assert_eq!(failure.error, "camera: no answer (injected failure)");
    }
}
