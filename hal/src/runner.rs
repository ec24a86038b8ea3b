//! The runner: one tick of the static schedule around the firmware's pure `tick` — wait
//! for the period, read every device, tick, write every output. A device error never
//! stops the loop. A transient one ([`ErrorKind::Transient`]) is counted into the next
//! tick's `transient_errors`, for the firmware's budget; any other becomes the input's
//! `device_fault`, the firmware brings the arm to its safe stop, and the first failure is
//! kept, naming the device and the kind of error, with each device's first error itself.

use firmware::catcher::{Catcher, Inputs, OracleBall, Outputs, TICK_NS, TaskProbe};

use crate::{Arm, Camera, Clock, EStop, Error, ErrorKind, ErrorType, Hand};

/// Which device failed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Device {
    /// The camera.
    Camera,
    /// The arm.
    Arm,
    /// The hand.
    Hand,
    /// The clock.
    Clock,
}

/// The first device failure: which device, at which tick, and what kind of error.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct DeviceFailure {
    /// The device.
    pub device: Device,
    /// The tick it failed in.
    pub tick: u64,
    /// Its error's kind (the error itself is in [`Runner::errors`]).
    pub kind: ErrorKind,
}

/// When a tick was due, when it started and when its outputs were ready, on the
/// runner's clock (ns): the lateness of the wake-up and the tick's own compute time. On
/// virtual time both are zero.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct TickTiming {
    /// The tick's scheduled start.
    pub due_ns: u64,
    /// When the devices were read (after the wait).
    pub woke_ns: u64,
    /// When the firmware's outputs were ready (before they were written).
    pub done_ns: u64,
}

impl TickTiming {
    /// How late the tick started, ns.
    pub fn lateness_ns(&self) -> u64 {
        self.woke_ns.saturating_sub(self.due_ns)
    }

    /// Reading the devices and the firmware tick, ns.
    pub fn compute_ns(&self) -> u64 {
        self.done_ns.saturating_sub(self.woke_ns)
    }
}

/// Each device's first error, as the device gave it (its message names the device and the
/// problem): nothing a device said is lost to the safe stop.
pub struct DeviceErrors<C: ErrorType, A: ErrorType, H: ErrorType, K: ErrorType> {
    /// The camera's.
    pub camera: Option<C::Error>,
    /// The arm's.
    pub arm: Option<A::Error>,
    /// The hand's.
    pub hand: Option<H::Error>,
    /// The clock's.
    pub clock: Option<K::Error>,
}

/// Where a runner hands every tick's inputs and outputs: a recorder. It must not block
/// the tick (docs/design.md §3).
pub trait TickSink {
    /// Takes one tick's inputs and the firmware's outputs for them.
    fn record(&mut self, inputs: &Inputs<'_>, outputs: &Outputs);
}

/// No log.
impl TickSink for () {
    fn record(&mut self, _: &Inputs<'_>, _: &Outputs) {}
}

/// A log, or none.
impl<T: TickSink> TickSink for Option<T> {
    fn record(&mut self, inputs: &Inputs<'_>, outputs: &Outputs) {
        if let Some(sink) = self {
            sink.record(inputs, outputs);
        }
    }
}

impl<T: TickSink + ?Sized> TickSink for &mut T {
    fn record(&mut self, inputs: &Inputs<'_>, outputs: &Outputs) {
        (**self).record(inputs, outputs);
    }
}

/// The devices, the E-stop input (none by default), the catcher and the tick counter.
pub struct Runner<C: ErrorType, A: ErrorType, H: ErrorType, K: ErrorType, S = ()> {
    /// The camera.
    pub camera: C,
    /// The arm.
    pub arm: A,
    /// The hand.
    pub hand: H,
    /// The clock.
    pub clock: K,
    /// The E-stop input.
    pub estop: S,
    catcher: Catcher,
    tick: u64,
    /// When the next tick is due.
    due_ns: u64,
    overruns: u64,
    /// Transient errors not yet handed to a tick, and all handed so far.
    transient_pending: u32,
    transient_errors: u64,
    failure: Option<DeviceFailure>,
    errors: DeviceErrors<C, A, H, K>,
    timing: TickTiming,
    /// The oracle analysis's true ball for the next tick (a simulated world only).
    oracle: Option<OracleBall>,
}

impl<C: Camera, A: Arm, H: Hand, K: Clock> Runner<C, A, H, K> {
    /// A runner without an E-stop input whose tick 0 starts now.
    pub fn new(camera: C, arm: A, hand: H, clock: K, catcher: Catcher) -> Self {
        Self::with_estop(camera, arm, hand, clock, (), catcher)
    }
}

impl<C: Camera, A: Arm, H: Hand, K: Clock, S: EStop> Runner<C, A, H, K, S> {
    /// A runner whose tick 0 starts now, reading `estop` each tick.
    pub fn with_estop(camera: C, arm: A, hand: H, mut clock: K, estop: S, catcher: Catcher) -> Self {
        let due_ns = clock.now_ns();
        Self {
            camera,
            arm,
            hand,
            clock,
            estop,
            catcher,
            tick: 0,
            due_ns,
            overruns: 0,
            transient_pending: 0,
            transient_errors: 0,
            failure: None,
            errors: DeviceErrors { camera: None, arm: None, hand: None, clock: None },
            timing: TickTiming::default(),
            oracle: None,
        }
    }

    /// Gives the next tick the world's true ball (the oracle analysis of a simulated world;
    /// never on a robot). It is the tick's input, recorded with the rest.
    pub fn set_oracle(&mut self, ball: OracleBall) {
        self.oracle = Some(ball);
    }

    /// The catcher (its phase, counters).
    pub fn catcher(&self) -> &Catcher {
        &self.catcher
    }

    /// The first device failure, if any.
    pub fn failure(&self) -> Option<DeviceFailure> {
        self.failure
    }

    /// Each device's first error.
    pub fn errors(&self) -> &DeviceErrors<C, A, H, K> {
        &self.errors
    }

    /// The last tick's timing.
    pub fn timing(&self) -> TickTiming {
        self.timing
    }

    /// The next tick's index.
    pub fn tick_index(&self) -> u64 {
        self.tick
    }

    /// Ticks that started a whole period late (missed deadlines).
    pub fn overruns(&self) -> u64 {
        self.overruns
    }

    /// Transient device errors handed to the firmware so far.
    pub fn transient_errors(&self) -> u64 {
        self.transient_errors
    }

    /// Keeps `e` if it is its device's first; fails the device unless it is transient.
    fn keep<E: Error>(
        &mut self,
        device: Device,
        e: E,
        first: impl FnOnce(&mut DeviceErrors<C, A, H, K>) -> &mut Option<E>,
    ) {
        let kind = e.kind();
        if kind != ErrorKind::Transient {
            self.failure.get_or_insert(DeviceFailure { device, tick: self.tick, kind });
        }
        first(&mut self.errors).get_or_insert(e);
    }

    /// A device call's value; an error is counted for the next tick if transient, else
    /// fails the device, and is kept if it is its first.
    fn check<T, E: Error>(
        &mut self,
        device: Device,
        result: Result<T, E>,
        first: impl FnOnce(&mut DeviceErrors<C, A, H, K>) -> &mut Option<E>,
    ) -> Option<T> {
        match result {
            Ok(value) => Some(value),
            Err(e) => {
                if e.kind() == ErrorKind::Transient {
                    self.transient_pending = self.transient_pending.saturating_add(1);
                }
                self.keep(device, e, first);
                None
            }
        }
    }

    /// One tick: wait for its start, read, tick, write. Returns the firmware's outputs.
    pub fn step(&mut self) -> Outputs {
        self.step_into(&mut ())
    }

    /// [`Self::step`], handing the tick's inputs and outputs to `sink` (a log) before the
    /// outputs are written to the devices.
    pub fn step_into(&mut self, sink: &mut impl TickSink) -> Outputs {
        self.step_with(sink, &mut ())
    }

    /// [`Self::step_into`], telling `probe` where each of the firmware's tasks begins (to
    /// time them).
    pub fn step_with(&mut self, sink: &mut impl TickSink, probe: &mut impl TaskProbe) -> Outputs {
        let start = self.due_ns;
        let waited = self.clock.wait_until(start);
        self.check(Device::Clock, waited, |e| &mut e.clock);
        let now_ns = self.clock.now_ns();
        // A whole period late: the deadline is missed; the firmware stops the arm, and the
        // next tick is the next period boundary, not a burst of late ones.
        let late_periods = now_ns.saturating_sub(start) / TICK_NS;
        let overrun = late_periods > 0;
        self.overruns += u64::from(overrun);
        self.due_ns = start.saturating_add((late_periods + 1).saturating_mul(TICK_NS));
        // Read first after the wait: a stop asserted before this tick stops it.
        let estop = self.estop.asserted();
        let arm = self.arm.read();
        let arm = self.check(Device::Arm, arm, |e| &mut e.arm).flatten();
        let hand = self.hand.read();
        let hand = self.check(Device::Hand, hand, |e| &mut e.hand).flatten();
        let frames_dropped = self.camera.take_dropped();
        let tick = self.tick;
        let device_fault_before = self.failure.is_some();
        let (outputs, camera_error) = {
            let (frame, camera_error) = match self.camera.poll() {
                Ok(frame) => (frame, None),
                Err(e) => (None, Some(e)),
            };
            let camera_transient = camera_error.as_ref().map(Error::kind) == Some(ErrorKind::Transient);
            let device_fault = device_fault_before || (camera_error.is_some() && !camera_transient);
            let transient_errors =
                core::mem::take(&mut self.transient_pending).saturating_add(u32::from(camera_transient));
            self.transient_errors = self.transient_errors.saturating_add(u64::from(transient_errors));
            let oracle = self.oracle.take();
            let inputs = Inputs {
                tick,
                now_ns,
                arm,
                hand,
                frame,
                frames_dropped,
                device_fault,
                overrun,
                transient_errors,
                estop,
                oracle,
            };
            let outputs = self.catcher.tick_probed(&inputs, probe);
            sink.record(&inputs, &outputs);
            (outputs, camera_error)
        };
        self.timing = TickTiming { due_ns: start, woke_ns: now_ns, done_ns: self.clock.now_ns() };
        if let Some(e) = camera_error {
            // Counted above, into this tick.
            self.keep(Device::Camera, e, |e| &mut e.camera);
        }
        if let Some(c) = &outputs.arm {
            let sent = self.arm.send(c);
            self.check(Device::Arm, sent, |e| &mut e.arm);
        }
        if let Some(h) = &outputs.hand {
            let sent = self.hand.send(h);
            self.check(Device::Hand, sent, |e| &mut e.hand);
        }
        let requested = self.camera.request_window(outputs.roi);
        self.check(Device::Camera, requested, |e| &mut e.camera);
        self.tick += 1;
        outputs
    }
}

#[cfg(test)]
mod tests {
    use core::cell::Cell;

    use firmware::catcher::{ArmCommand, ArmState, CatcherConfig, Phase};
    use firmware::hand::{HandCommand, HandState};
    use firmware::robot::HOME;
    use firmware::supervisor::Fault;
    use firmware::vision::{Frame, Window};

    use super::*;
    use crate::ErrorType;

    /// A test device's error: the kind it was told to fail with.
    #[derive(Debug, PartialEq)]
    struct Failed(ErrorKind);

    impl Error for Failed {
        fn kind(&self) -> ErrorKind {
            self.0
        }
    }

    /// Devices with nothing to say but the arm at home, and a clock that oversleeps by
    /// `late_ns` at tick `late_at`.
    struct Quiet<'a> {
        now: &'a Cell<u64>,
        waits: &'a Cell<u32>,
        late_at: u32,
        late_ns: u64,
    }

    impl ErrorType for Quiet<'_> {
        type Error = Failed;
    }

    impl Camera for Quiet<'_> {
        fn poll(&mut self) -> Result<Option<Frame<'_>>, Failed> {
            Ok(None)
        }
        fn request_window(&mut self, _: Window) -> Result<(), Failed> {
            Ok(())
        }
        fn take_dropped(&mut self) -> u32 {
            0
        }
    }

    impl Arm for Quiet<'_> {
        fn read(&mut self) -> Result<Option<ArmState>, Failed> {
            let q = firmware::catcher::Joints::from(HOME);
            Ok(Some(ArmState { stamp_ns: self.now.get(), q, qdot: Default::default() }))
        }
        fn send(&mut self, _: &ArmCommand) -> Result<(), Failed> {
            Ok(())
        }
    }

    impl Hand for Quiet<'_> {
        fn read(&mut self) -> Result<Option<HandState>, Failed> {
            Ok(None)
        }
        fn send(&mut self, _: &HandCommand) -> Result<(), Failed> {
            Ok(())
        }
    }

    impl Clock for Quiet<'_> {
        fn now_ns(&mut self) -> u64 {
            self.now.get()
        }
        fn wait_until(&mut self, t_ns: u64) -> Result<(), Failed> {
            let late = if self.waits.get() == self.late_at { self.late_ns } else { 0 };
            self.waits.set(self.waits.get() + 1);
            self.now.set(self.now.get().max(t_ns) + late);
            Ok(())
        }
    }

    /// The default config but no transient error tolerated.
    fn intolerant() -> CatcherConfig {
        let mut config = CatcherConfig::default();
        config.supervisor.transient = firmware::supervisor::TransientConfig::NONE;
        config
    }

    #[test]
    fn a_tick_a_period_late_stops_the_arm_and_the_next_one_is_on_the_next_boundary() {
        let (now, waits) = (Cell::new(1_000), Cell::new(0));
        let device = || Quiet { now: &now, waits: &waits, late_at: 3, late_ns: 5_000_000 };
        let catcher = Catcher::new(&intolerant()).unwrap();
        let mut runner = Runner::new(device(), device(), device(), device(), catcher);
        for _ in 0..3 {
            assert_eq!(runner.step().fault, None);
        }
        // Tick 3 wakes 5 ms late: two whole periods missed.
        let out = runner.step();
        assert_eq!((out.phase, out.fault, runner.overruns()), (Phase::SafeStop, Some(Fault::Overrun), 1));
        assert_eq!(runner.timing().lateness_ns(), 5_000_000);
        // The next tick is due at tick 3's start + 3 periods, and starts on time.
        runner.step();
        assert_eq!(runner.timing().due_ns, 1_000 + 6 * TICK_NS);
        assert_eq!((runner.timing().lateness_ns(), runner.overruns(), runner.tick_index()), (0, 1, 5));
    }

    /// An E-stop input a test asserts.
    struct Button<'a>(&'a Cell<bool>);

    impl EStop for Button<'_> {
        fn asserted(&mut self) -> bool {
            self.0.get()
        }
    }

    #[test]
    fn an_estop_asserted_before_a_tick_stops_the_arm_in_that_tick_and_stays_latched() {
        let (now, waits, pressed) = (Cell::new(0), Cell::new(0), Cell::new(false));
        let device = || Quiet { now: &now, waits: &waits, late_at: u32::MAX, late_ns: 0 };
        let catcher = Catcher::new(&CatcherConfig::default()).unwrap();
        let mut runner =
            Runner::with_estop(device(), device(), device(), device(), Button(&pressed), catcher);
        for _ in 0..3 {
            assert_eq!(runner.step().fault, None);
        }
        pressed.set(true);
        let out = runner.step();
        assert_eq!((out.phase, out.fault, runner.tick_index()), (Phase::SafeStop, Some(Fault::EStop), 4));
        pressed.set(false);
        assert_eq!(runner.step().fault, Some(Fault::EStop));
        assert_eq!(runner.failure(), None, "no device failed");
    }

    /// A camera and a hand that fail with `kind` from their `from`-th call on (polls and
    /// reads counted).
    struct Failing {
        calls: u32,
        from: u32,
        kind: ErrorKind,
    }

    impl Failing {
        fn call(&mut self) -> Result<(), Failed> {
            self.calls += 1;
            if self.calls > self.from { Err(Failed(self.kind)) } else { Ok(()) }
        }
    }

    impl ErrorType for Failing {
        type Error = Failed;
    }

    impl Camera for Failing {
        fn poll(&mut self) -> Result<Option<Frame<'_>>, Failed> {
            self.call().map(|()| None)
        }
        fn request_window(&mut self, _: Window) -> Result<(), Failed> {
            Ok(())
        }
        fn take_dropped(&mut self) -> u32 {
            0
        }
    }

    impl Hand for Failing {
        fn read(&mut self) -> Result<Option<HandState>, Failed> {
            self.call().map(|()| None)
        }
        fn send(&mut self, _: &HandCommand) -> Result<(), Failed> {
            Ok(())
        }
    }

    #[test]
    fn the_first_failure_is_reported_with_its_device_tick_and_kind() {
        let (now, waits) = (Cell::new(0), Cell::new(0));
        let device = || Quiet { now: &now, waits: &waits, late_at: u32::MAX, late_ns: 0 };
        let mut camera = Failing { calls: 0, from: 2, kind: ErrorKind::Timeout };
        let mut hand = Failing { calls: 0, from: 4, kind: ErrorKind::Disconnected };
        let catcher = Catcher::new(&CatcherConfig::default()).unwrap();
        // Borrowed devices: the `&mut` impls forward every call to them.
        let mut runner = Runner::new(&mut camera, device(), &mut hand, device(), catcher);
        for _ in 0..2 {
            assert_eq!(runner.step().fault, None);
        }
        assert_eq!(runner.failure(), None);
        // Tick 2: the camera times out; the firmware stops the arm on the device fault.
        let out = runner.step();
        assert_eq!((out.phase, out.fault), (Phase::SafeStop, Some(Fault::Device)));
        let camera_failed = DeviceFailure { device: Device::Camera, tick: 2, kind: ErrorKind::Timeout };
        assert_eq!(runner.failure(), Some(camera_failed));
        // Tick 4: the hand is unplugged too. The first failure stays the camera's; each
        // device keeps its own first error, whose kind is its own.
        runner.step();
        runner.step();
        assert_eq!(runner.failure(), Some(camera_failed));
        let errors = runner.errors();
        assert_eq!(errors.camera.as_ref().map(Error::kind), Some(ErrorKind::Timeout));
        assert_eq!(errors.hand.as_ref().map(Error::kind), Some(ErrorKind::Disconnected));
        assert!(errors.arm.is_none() && errors.clock.is_none());
        drop(runner);
        assert_eq!((camera.calls, hand.calls), (5, 5));
    }

    /// A transient error fails no device: each is handed to the tick it happened before
    /// (the camera's poll, in its own tick), and the firmware's budget decides.
    #[test]
    fn transient_errors_are_counted_for_the_budget_and_fail_no_device() {
        let (now, waits) = (Cell::new(0), Cell::new(0));
        let device = || Quiet { now: &now, waits: &waits, late_at: u32::MAX, late_ns: 0 };
        for (config, stops_at) in [(CatcherConfig::default(), 4), (intolerant(), 1)] {
            let mut camera = Failing { calls: 0, from: 1, kind: ErrorKind::Transient };
            let catcher = Catcher::new(&config).unwrap();
            let mut runner = Runner::new(&mut camera, device(), device(), device(), catcher);
            let faults: [Option<Fault>; 6] = core::array::from_fn(|_| runner.step().fault);
            let stop = faults.iter().position(Option::is_some);
            assert_eq!((stop, faults[5]), (Some(stops_at), Some(Fault::Device)), "{faults:?}");
            assert_eq!((runner.failure(), runner.transient_errors()), (None, 5));
            assert_eq!(runner.errors().camera.as_ref().map(Error::kind), Some(ErrorKind::Transient));
        }
    }
}
