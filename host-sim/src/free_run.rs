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
use std::sync::{Arc, Mutex, MutexGuard};

use firmware::catcher::{ArmCommand, ArmState, Catcher, CatcherConfig};
use firmware::hand::{HandCommand, HandState};
use firmware::vision::{Frame, Window};
use hal::rt::{MonotonicClock, SleepError, monotonic_ns};
use hal::{Arm, Camera, Clock, ErrorType, Hand, Runner};

use crate::rig::{
    LogRequest, RealTick, RigError, SimClock, SimDeviceError, Tally, ThrowReport, World, WorldConfig,
    frame_view, sim_devices,
};
use crate::world::judge::JudgeError;
use crate::world::sensor::SimFrame;
use firmware::catcher::TICK_NS;

/// How often the world thread wakes, ns: a quarter of the tick.
pub const WORLD_PERIOD_NS: u64 = 500_000;

/// What the world thread and the controller hand each other: newest values only.
#[derive(Default)]
struct Mailbox {
    arm_state: Option<ArmState>,
    hand_state: Option<HandState>,
    frame: Option<SimFrame>,
    dropped: u32,
    arm_command: Option<ArmCommand>,
    hand_command: Option<HandCommand>,
    window: Option<Window>,
    camera_error: Option<String>,
    arm_error: Option<String>,
    hand_error: Option<String>,
    stop: bool,
}

#[derive(Clone, Default)]
struct Mail(Arc<Mutex<Mailbox>>);

impl Mail {
    fn lock(&self) -> MutexGuard<'_, Mailbox> {
        // A poisoned lock means the world thread panicked: its join reports that.
        self.0.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
    }
}

/// The world's side: wakes every period, applies the commands, advances the world to
/// now, posts what the devices say; returns the world when told to stop.
fn world_thread(world: World, config: &WorldConfig, mail: &Mail, origin_ns: u64) -> Result<World, RigError> {
    // The devices' side is never real-time, as on the robot (`rt-sim --fifo` made the
    // spawning thread SCHED_FIFO).
    hal::rt::leave_real_time().map_err(|e| RigError::WorldThread(e.to_string()))?;
    let shared = Rc::new(RefCell::new(world));
    let (mut camera, mut arm, mut hand) = sim_devices(&shared, config, TICK_NS / WORLD_PERIOD_NS);
    let mut world_clock = SimClock::unpaced(&shared);
    let mut due = origin_ns;
    loop {
        due += WORLD_PERIOD_NS;
        // A clock that cannot sleep makes this loop spin; the world stays correct.
        let _ = MonotonicClock.wait_until(due);
        let now = monotonic_ns().saturating_sub(origin_ns);
        let (arm_command, hand_command, window, stop) = {
            let mut m = mail.lock();
            (m.arm_command.take(), m.hand_command.take(), m.window.take(), m.stop)
        };
        if stop {
            break;
        }
        let advanced = world_clock.wait_until(now);
        let sent = arm_command.map_or(Ok(()), |c| arm.send(&c));
        let held = hand_command.map_or(Ok(()), |c| hand.send(&c));
        let moved = window.map_or(Ok(()), |w| camera.request_window(w));
        let (arm_state, hand_state) = (arm.read(), hand.read());
        let frame = camera.poll_owned();
        let dropped = camera.take_dropped();
        let mut m = mail.lock();
        let keep = |slot: &mut Option<String>, e: SimDeviceError| {
            slot.get_or_insert(e.0);
        };
        if let Err(e) = advanced.and(moved) {
            keep(&mut m.camera_error, e);
        }
        match frame {
            Ok(Some(f)) => {
                m.dropped += u32::from(m.frame.replace(f).is_some());
            }
            Ok(None) => {}
            Err(e) => keep(&mut m.camera_error, e),
        }
        m.dropped += dropped;
        match sent.and(arm_state) {
            Ok(Some(s)) => m.arm_state = Some(s),
            Ok(None) => {}
            Err(e) => keep(&mut m.arm_error, e),
        }
        match held.and(hand_state) {
            Ok(Some(s)) => m.hand_state = Some(s),
            Ok(None) => {}
            Err(e) => keep(&mut m.hand_error, e),
        }
    }
    drop((camera, arm, hand, world_clock));
    Rc::try_unwrap(shared).map(RefCell::into_inner).map_err(|_| RigError::Judge(JudgeError::Empty))
}

/// A device error posted by the world thread.
#[derive(Debug)]
pub struct WorldDeviceError(pub String);

/// The controller's side of one device: the mailbox.
struct Posted<const D: u8> {
    mail: Mail,
    current: Option<SimFrame>,
}

/// Which device a [`Posted`] is.
const CAMERA: u8 = 0;
const ARM: u8 = 1;
const HAND: u8 = 2;

impl<const D: u8> Posted<D> {
    fn new(mail: &Mail) -> Self {
        Self { mail: mail.clone(), current: None }
    }

    /// The device's first error, if the world thread posted one.
    fn check(m: &Mailbox) -> Result<(), WorldDeviceError> {
        let error = match D {
            CAMERA => &m.camera_error,
            ARM => &m.arm_error,
            _ => &m.hand_error,
        };
        error.as_ref().map_or(Ok(()), |e| Err(WorldDeviceError(e.clone())))
    }
}

impl<const D: u8> ErrorType for Posted<D> {
    type Error = WorldDeviceError;
}

impl Camera for Posted<CAMERA> {
    fn poll(&mut self) -> Result<Option<Frame<'_>>, WorldDeviceError> {
        let mut m = self.mail.lock();
        Self::check(&m)?;
        self.current = m.frame.take();
        drop(m);
        frame_view(&self.current).map_err(|e| WorldDeviceError(e.0))
    }

    fn request_window(&mut self, window: Window) -> Result<(), WorldDeviceError> {
        let mut m = self.mail.lock();
        m.window = Some(window);
        Self::check(&m)
    }

    fn take_dropped(&mut self) -> u32 {
        std::mem::take(&mut self.mail.lock().dropped)
    }
}

impl Arm for Posted<ARM> {
    fn read(&mut self) -> Result<Option<ArmState>, WorldDeviceError> {
        let mut m = self.mail.lock();
        Self::check(&m)?;
        Ok(m.arm_state.take())
    }

    fn send(&mut self, command: &ArmCommand) -> Result<(), WorldDeviceError> {
        let mut m = self.mail.lock();
        m.arm_command = Some(*command);
        Self::check(&m)
    }
}

impl Hand for Posted<HAND> {
    fn read(&mut self) -> Result<Option<HandState>, WorldDeviceError> {
        let mut m = self.mail.lock();
        Self::check(&m)?;
        Ok(m.hand_state.take())
    }

    fn send(&mut self, command: &HandCommand) -> Result<(), WorldDeviceError> {
        let mut m = self.mail.lock();
        m.hand_command = Some(*command);
        Self::check(&m)
    }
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
    let world = World::new(world_config, seed, index, &q0)?;
    let config = CatcherConfig { camera: world.given_intrinsics(), ..*firmware_config };
    let catcher = Catcher::new(&config).map_err(RigError::Firmware)?;
    // On the robot's terms: a recorder that cannot keep up drops ticks.
    let mut recorder = log
        .map(|l| crate::sim_log::create(l.path, world_config, &config, (seed, index), l.frames, false))
        .transpose()
        .map_err(RigError::Record)?;
    let end_ns = world.release_ns() + (world_config.timing.max_after_release_s * 1e9) as u64;
    let mail = Mail::default();
    let origin_ns = monotonic_ns();
    let thread_mail = mail.clone();
    let thread_config = world_config.clone();
    let world = std::thread::Builder::new()
        .name("eyecatch-world".into())
        .spawn(move || world_thread(world, &thread_config, &thread_mail, origin_ns))
        .map_err(|e| RigError::WorldThread(e.to_string()))?;
    let (camera, arm, hand) =
        (Posted::<CAMERA>::new(&mail), Posted::<ARM>::new(&mail), Posted::<HAND>::new(&mail));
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
    drop(runner);
    mail.lock().stop = true;
    let world = world.join().map_err(|_| RigError::WorldThread("the world thread panicked".into()))??;
    if let Some(recorder) = recorder {
        crate::sim_log::finish(recorder, world.truth()).map_err(RigError::Record)?;
    }
    tally.report(&world, world_config, index, ticks_run)
}
