//! The runner: one tick of the static schedule around the firmware's pure `tick` — wait
//! for the period, read every device, tick, write every output. A device error never
//! stops the loop: it becomes the input's `device_fault`, the firmware brings the arm to
//! its safe stop, and the first failure is kept, naming the device.

use firmware::catcher::{Catcher, Inputs, Outputs, TICK_NS};

use crate::{Arm, Camera, Clock, Hand};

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

/// The first device failure, and at which tick.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct DeviceFailure {
    /// The device.
    pub device: Device,
    /// The tick it failed in.
    pub tick: u64,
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

/// Where a runner hands every tick's inputs and outputs: a recorder. It must not block
/// the tick (DESIGN.md §3).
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

/// The devices, the catcher and the tick counter.
pub struct Runner<C, A, H, K> {
    /// The camera.
    pub camera: C,
    /// The arm.
    pub arm: A,
    /// The hand.
    pub hand: H,
    /// The clock.
    pub clock: K,
    catcher: Catcher,
    tick: u64,
    start_ns: u64,
    failure: Option<DeviceFailure>,
    timing: TickTiming,
}

impl<C: Camera, A: Arm, H: Hand, K: Clock> Runner<C, A, H, K> {
    /// A runner whose tick 0 starts now.
    pub fn new(camera: C, arm: A, hand: H, mut clock: K, catcher: Catcher) -> Self {
        let start_ns = clock.now_ns();
        Self {
            camera,
            arm,
            hand,
            clock,
            catcher,
            tick: 0,
            start_ns,
            failure: None,
            timing: TickTiming::default(),
        }
    }

    /// The catcher (its phase, counters).
    pub fn catcher(&self) -> &Catcher {
        &self.catcher
    }

    /// The first device failure, if any.
    pub fn failure(&self) -> Option<DeviceFailure> {
        self.failure
    }

    /// The last tick's timing.
    pub fn timing(&self) -> TickTiming {
        self.timing
    }

    /// The next tick's index.
    pub fn tick_index(&self) -> u64 {
        self.tick
    }

    fn fail(&mut self, device: Device) {
        self.failure.get_or_insert(DeviceFailure { device, tick: self.tick });
    }

    /// One tick: wait for its start, read, tick, write. Returns the firmware's outputs.
    pub fn step(&mut self) -> Outputs {
        self.step_into(&mut ())
    }

    /// [`Self::step`], handing the tick's inputs and outputs to `sink` (a log) before the
    /// outputs are written to the devices.
    pub fn step_into(&mut self, sink: &mut impl TickSink) -> Outputs {
        let start = self.start_ns.saturating_add(self.tick.saturating_mul(TICK_NS));
        if self.clock.wait_until(start).is_err() {
            self.fail(Device::Clock);
        }
        let now_ns = self.clock.now_ns();
        let (arm, arm_ok) = match self.arm.read() {
            Ok(a) => (a, true),
            Err(_) => (None, false),
        };
        let (hand, hand_ok) = match self.hand.read() {
            Ok(h) => (h, true),
            Err(_) => (None, false),
        };
        if !arm_ok {
            self.fail(Device::Arm);
        }
        if !hand_ok {
            self.fail(Device::Hand);
        }
        let frames_dropped = self.camera.take_dropped();
        let tick = self.tick;
        let device_fault_before = self.failure.is_some();
        let (outputs, camera_ok) = match self.camera.poll() {
            Ok(frame) => {
                let inputs = Inputs {
                    tick,
                    now_ns,
                    arm,
                    hand,
                    frame,
                    frames_dropped,
                    device_fault: device_fault_before,
                };
                let outputs = self.catcher.tick(&inputs);
                sink.record(&inputs, &outputs);
                (outputs, true)
            }
            Err(_) => {
                let inputs =
                    Inputs { tick, now_ns, arm, hand, frame: None, frames_dropped, device_fault: true };
                let outputs = self.catcher.tick(&inputs);
                sink.record(&inputs, &outputs);
                (outputs, false)
            }
        };
        self.timing = TickTiming { due_ns: start, woke_ns: now_ns, done_ns: self.clock.now_ns() };
        if !camera_ok {
            self.fail(Device::Camera);
        }
        if let Some(c) = &outputs.arm
            && self.arm.send(c).is_err()
        {
            self.fail(Device::Arm);
        }
        if let Some(h) = &outputs.hand
            && self.hand.send(h).is_err()
        {
            self.fail(Device::Hand);
        }
        if self.camera.request_window(outputs.roi).is_err() {
            self.fail(Device::Camera);
        }
        self.tick += 1;
        outputs
    }
}
