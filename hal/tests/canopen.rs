//! The CANopen arm against simulated CiA 402 drives on two simulated buses, tick by tick
//! on virtual time (no wall clock anywhere).
#![cfg(feature = "canopen")]

use std::cell::Cell;
use std::collections::VecDeque;
use std::convert::Infallible;
use std::rc::Rc;
use std::time::Duration;

use hal::canopen::cia402::DriveState;
use hal::canopen::sim::{AbortCause, SimBus, SimDrive, SimEvent, SimNmt, SimState};
use hal::canopen::{ArmConfig, CanFrame, CanopenArm, CanopenError, FrameTransport};
use hal::firmware::catcher::{ArmCommand, ArmState, Joints};
use hal::{Arm, Clock, Error as _, ErrorKind, ErrorType};

/// Counts per m (track) and per rad.
const SCALE: [f64; 7] = [200_000.0, 100_000.0, 100_000.0, 100_000.0, 100_000.0, 100_000.0, 100_000.0];
const TICK_NS: u64 = 2_000_000;
const TICK_US: u64 = 2_000;
/// Where the drives stand at power-up, counts.
const START: [f64; 7] = [20_000.0, -1_000.0, 5_000.0, 7_000.0, -3_000.0, 0.0, 12_345.0];

type Error = CanopenError<Infallible>;

#[derive(Clone)]
struct TickClock(Rc<Cell<u64>>);

impl ErrorType for TickClock {
    type Error = Infallible;
}

impl Clock for TickClock {
    fn now_ns(&mut self) -> u64 {
        self.0.get()
    }
    fn wait_until(&mut self, t_ns: u64) -> Result<(), Infallible> {
        self.0.set(self.0.get().max(t_ns));
        Ok(())
    }
}

fn buses() -> Vec<SimBus> {
    let drive = |node: u8| SimDrive::new(node, START[usize::from(node) - 1]);
    vec![SimBus::new((1..=4).map(drive).collect()), SimBus::new((5..=7).map(drive).collect())]
}

struct Rig {
    arm: CanopenArm<SimBus, TickClock>,
    time: Rc<Cell<u64>>,
}

impl Rig {
    fn configure(buses: Vec<SimBus>) -> Result<Self, Error> {
        let time = Rc::new(Cell::new(1_000_000_000));
        let arm = CanopenArm::configure(buses, TickClock(time.clone()), ArmConfig::new(SCALE))?;
        Ok(Self { arm, time })
    }

    /// Configured, and ticked until every drive is enabled.
    fn running() -> (Self, ArmState) {
        let mut rig = Self::configure(buses()).unwrap();
        for _ in 0..10 {
            let state = rig.arm.enable_step().unwrap();
            rig.pass();
            if let Some(state) = state {
                return (rig, state);
            }
        }
        panic!("not running after 10 ticks");
    }

    /// 2 ms pass for the drives and the clock.
    fn pass(&mut self) {
        for b in 0..2 {
            self.arm.transport_mut(b).unwrap().advance(TICK_US);
        }
        self.time.set(self.time.get() + TICK_NS);
    }

    /// One runner tick: read, send (if there is a command), then the period passes.
    fn tick(&mut self, command: Option<&ArmCommand>) -> Result<Option<ArmState>, Error> {
        let state = self.arm.read();
        if let Some(c) = command {
            self.arm.send(c).unwrap();
        }
        self.pass();
        state
    }

    fn sim(&self, node: u8) -> &SimDrive {
        let bus = usize::from(node > 4);
        self.arm.transport(bus).unwrap().drive(node).unwrap()
    }

    fn sim_mut(&mut self, node: u8) -> &mut SimDrive {
        let bus = usize::from(node > 4);
        self.arm.transport_mut(bus).unwrap().drive_mut(node).unwrap()
    }
}

fn hold(state: &ArmState) -> ArmCommand {
    ArmCommand { q: state.q, qdot: Joints::zeros() }
}

#[test]
fn configuration_brings_all_drives_to_operation_enabled_in_csp() {
    let mut rig = Rig::configure(buses()).unwrap();
    for node in 1..=7u8 {
        let s = rig.sim(node);
        let n = u32::from(node);
        let o = |index, sub| s.object(index, sub).unwrap();
        assert_eq!(s.nmt(), SimNmt::Operational, "node {node}");
        assert_eq!((o(0x6060, 0), o(0x6061, 0)), (8, 8), "CSP");
        assert_eq!((o(0x60C2, 1), o(0x60C2, 2) as u8 as i8), (2, -3), "2 × 10^-3 s");
        assert_eq!(o(0x1006, 0), 2000);
        assert_eq!(o(0x1017, 0), 10);
        assert_eq!(o(0x1016, 1), 127 << 16 | 25, "controller node 127, 25 ms");
        assert_eq!(o(0x6007, 0), 3, "abort connection: quick stop");
        // RPDO1: controlword + target position, synchronous, 6 ms deadline.
        assert_eq!((o(0x1400, 1), o(0x1400, 2), o(0x1400, 5)), (0x200 + n, 1, 6));
        assert_eq!((o(0x1600, 0), o(0x1600, 1), o(0x1600, 2)), (2, 0x6040_0010, 0x607A_0020));
        assert_eq!((o(0x1401, 1), o(0x1401, 2), o(0x1601, 0), o(0x1601, 1)), (0x300 + n, 1, 1, 0x60B1_0020));
        assert_eq!((o(0x1800, 1), o(0x1800, 2)), (0x180 + n, 1));
        assert_eq!((o(0x1A00, 0), o(0x1A00, 1), o(0x1A00, 2)), (2, 0x6041_0010, 0x6064_0020));
        assert_eq!((o(0x1801, 1), o(0x1801, 2), o(0x1A01, 0), o(0x1A01, 1)), (0x280 + n, 1, 1, 0x606C_0020));
        // The vendor's TPDO3 and every other PDO are off.
        for index in [0x1402, 0x1403, 0x1802, 0x1803] {
            assert_ne!(o(index, 1) & 0x8000_0000, 0, "{index:04X} off");
        }
        assert_eq!(s.state(), SimState::SwitchOnDisabled);
    }
    // Shutdown, switch on, enable operation: three cycles after the first statusword.
    let mut ticks = 0;
    let state = loop {
        ticks += 1;
        assert!(ticks <= 6, "not enabled in 6 ticks");
        if let Some(s) = rig.tick(None).unwrap() {
            break s;
        }
    };
    assert_eq!(ticks, 5);
    assert!(rig.arm.is_running());
    for (j, node) in (1..=7u8).enumerate() {
        assert_eq!(rig.sim(node).state(), SimState::OperationEnabled);
        assert_eq!(rig.arm.drive_state(j), Some(DriveState::OperationEnabled));
        // Enabled where it stood: the hold targets were its actual position.
        assert_eq!(rig.sim(node).position(), START[j]);
        assert!((state.q[j] - START[j] / SCALE[j]).abs() < 1e-12);
        let states: Vec<_> = rig
            .sim(node)
            .log()
            .iter()
            .filter_map(|(_, e)| if let SimEvent::State(s) = e { Some(*s) } else { None })
            .collect();
        assert_eq!(
            states,
            [
                SimState::SwitchOnDisabled,
                SimState::ReadyToSwitchOn,
                SimState::SwitchedOn,
                SimState::OperationEnabled
            ]
        );
    }
}

#[test]
fn commands_become_the_hand_computed_rpdo_bytes_then_sync() {
    let (mut rig, state) = Rig::running();
    let mut c = hold(&state);
    c.q[0] = 0.5; // 100 000 counts
    c.qdot[0] = -0.25; // -50 000 counts/s
    c.q[4] = -1.5; // -150 000 counts
    c.qdot[4] = 0.3; // 30 000 counts/s
    rig.arm.read().unwrap();
    for b in 0..2 {
        rig.arm.transport_mut(b).unwrap().clear_sent();
    }
    rig.arm.send(&c).unwrap();
    let sent = |b: usize| -> Vec<CanFrame> { rig.arm.transport(b).unwrap().sent().copied().collect() };
    let bus0 = sent(0);
    let f = |id, d: &[u8]| CanFrame::new(id, d).unwrap();
    assert_eq!(bus0[0], f(0x201, &[0x0F, 0x00, 0xA0, 0x86, 0x01, 0x00]));
    assert_eq!(bus0[1], f(0x301, &[0xB0, 0x3C, 0xFF, 0xFF]));
    // Node 2 holds its start, -1000 counts, with no feed-forward.
    assert_eq!(bus0[2], f(0x202, &[0x0F, 0x00, 0x18, 0xFC, 0xFF, 0xFF]));
    assert_eq!(bus0[3], f(0x302, &[0, 0, 0, 0]));
    assert_eq!(bus0[8], f(0x080, &[]));
    let bus1 = sent(1);
    assert_eq!(bus1[0], f(0x205, &[0x0F, 0x00, 0x10, 0xB6, 0xFD, 0xFF]));
    assert_eq!(bus1[1], f(0x305, &[0x30, 0x75, 0x00, 0x00]));
    assert_eq!(bus1[6], f(0x080, &[]));
    // Nothing else but, every fifth cycle, the controller's heartbeat after the SYNC.
    assert!(bus0.len() == 9 || bus0[9] == f(0x77F, &[0x05]));
    // The drive took the target and the feed-forward at that SYNC.
    assert_eq!(rig.sim(1).object(0x607A, 0), Some(100_000));
    assert_eq!(rig.sim(1).object(0x60B1, 0), Some((-50_000i32) as u32));
}

#[test]
fn positions_track_the_commanded_path_one_cycle_behind() {
    let (mut rig, state) = Rig::running();
    let mut commands: Vec<ArmCommand> = Vec::new();
    let mut states: Vec<(u64, ArmState)> = Vec::new();
    let mut latest = state;
    for k in 0..60 {
        let t = k as f64 * 0.002;
        let mut c = hold(&state);
        for j in 0..7 {
            let v = 0.2 + 0.05 * j as f64;
            c.q[j] = state.q[j] + v * t;
            c.qdot[j] = v;
        }
        let sent_at = rig.time.get();
        if let Some(s) = rig.tick(Some(&c)).unwrap() {
            latest = s;
        }
        states.push((sent_at, latest));
        commands.push(c);
    }
    // Tick k reads what the drives sampled at tick k-1's SYNC: the target of tick k-2.
    for k in 3..60 {
        let (_, s) = states[k];
        assert_eq!(s.stamp_ns, states[k - 1].0, "stamped with the SYNC it answers");
        for (j, scale) in SCALE.iter().enumerate() {
            let count = 1.0 / scale;
            assert!((s.q[j] - commands[k - 2].q[j]).abs() <= count, "tick {k} joint {j}");
            assert!(
                (s.qdot[j] - commands[k - 2].qdot[j]).abs() <= count / 0.002 * 1.01,
                "tick {k} joint {j}"
            );
        }
    }
    assert!(rig.sim(7).velocity() > 0.0);
}

#[test]
fn a_lost_tpdo_is_tolerated_once() {
    let (mut rig, state) = Rig::running();
    let c = hold(&state);
    rig.tick(Some(&c)).unwrap();
    rig.sim_mut(3).drop_next_tpdos(1);
    rig.tick(Some(&c)).unwrap();
    assert_eq!(rig.tick(Some(&c)), Ok(None), "the cycle with the lost TPDO gives no state");
    for _ in 0..20 {
        assert!(rig.tick(Some(&c)).unwrap().is_some());
    }
    assert_eq!(rig.sim(3).state(), SimState::OperationEnabled);
}

#[test]
fn a_silent_drive_is_named_within_k_ticks_and_stops_itself() {
    let (mut rig, state) = Rig::running();
    let c = hold(&state);
    rig.tick(Some(&c)).unwrap();
    rig.sim_mut(6).set_silent(true);
    let k = rig.arm.config().silent_ticks;
    let mut ticks = 0;
    let error = loop {
        ticks += 1;
        assert!(ticks <= k + 2, "not detected");
        match rig.tick(Some(&c)) {
            Ok(_) => {}
            Err(e) => break e,
        }
    };
    // The first read still gets the answers to the SYNC before the silence; K missed
    // cycles are tolerated (lost frames), the (K+1)-th is the error.
    assert_eq!(ticks, k + 2);
    assert_eq!(error, CanopenError::Silent { node: 6, ticks: k + 1 });
    assert_eq!(error.kind(), ErrorKind::Timeout);
    let text = error.to_string();
    assert!(text.contains("node 6") && text.contains("silent"), "{text}");
    // It heard nothing either: its RPDO deadline made it quick-stop by itself.
    for _ in 0..5 {
        let _ = rig.tick(Some(&c));
    }
    assert!(rig.sim(6).log().iter().any(|(_, e)| *e == SimEvent::ConnectionAbort(AbortCause::RpdoDeadline)));
    assert_ne!(rig.sim(6).state(), SimState::OperationEnabled);
    // The others keep following (the safe stop needs them).
    assert_eq!(rig.sim(5).state(), SimState::OperationEnabled);
    assert_eq!(rig.sim(7).state(), SimState::OperationEnabled);
}

#[test]
fn an_emcy_and_the_fault_are_reported_with_node_and_code_until_recovered() {
    let (mut rig, state) = Rig::running();
    let c = hold(&state);
    rig.tick(Some(&c)).unwrap();
    rig.sim_mut(2).inject_fault(0x2310);
    let e = rig.tick(Some(&c)).unwrap_err();
    match e {
        CanopenError::Emergency { node: 2, emergency } => {
            assert_eq!(emergency.code, 0x2310);
            assert_eq!(emergency.register & 0x03, 0x03, "generic + current");
        }
        other => panic!("{other:?}"),
    }
    // A fault the drive reports about itself: neither a timeout nor a disconnect.
    assert_eq!(e.kind(), ErrorKind::Other);
    assert!(e.to_string().contains("node 2") && e.to_string().contains("2310"));
    let e = rig.tick(Some(&c)).unwrap_err();
    assert_eq!((e, e.kind()), (CanopenError::Fault { node: 2, code: Some(0x2310) }, ErrorKind::Other));
    assert_eq!(rig.sim(2).state(), SimState::Fault);
    assert_eq!(rig.sim(2).object(0x603F, 0), Some(0x2310));
    // Left alone, it stays in Fault: no reset behind the operator's back.
    for _ in 0..5 {
        assert!(rig.tick(Some(&c)).is_err());
    }
    assert_eq!(rig.sim(2).state(), SimState::Fault);
    rig.arm.recover();
    let mut ok = 0;
    for _ in 0..12 {
        if let Ok(Some(_)) = rig.tick(Some(&c)) {
            ok += 1;
        }
    }
    assert!(ok >= 5, "{ok}");
    assert_eq!(rig.sim(2).state(), SimState::OperationEnabled);
    assert!((rig.sim(2).position() - START[1]).abs() < 1.0);
}

#[test]
fn an_sdo_abort_names_node_object_and_code() {
    let mut b = buses();
    b[0].drive_mut(4).unwrap().fail_sdo(0x6060, 0, 0x0609_0030);
    let Err(e) = Rig::configure(b) else { panic!("configured") };
    assert_eq!(e, CanopenError::SdoAbort { node: 4, index: 0x6060, sub: 0, code: 0x0609_0030 });
    assert_eq!(e.kind(), ErrorKind::Other);
    let text = e.to_string();
    assert!(text.contains("node 4") && text.contains("6060") && text.contains("invalid value"), "{text}");
    // A drive that does not answer at all.
    let mut b = buses();
    b[1].drive_mut(7).unwrap().set_silent(true);
    let Err(e) = Rig::configure(b) else { panic!("configured") };
    assert_eq!(e, CanopenError::SdoTimeout { node: 7, index: 0x1000, sub: 0 });
    assert_eq!(e.kind(), ErrorKind::Timeout);
}

#[test]
fn a_stopped_controller_makes_every_drive_quick_stop_by_itself() {
    let (mut rig, state) = Rig::running();
    let mut c = hold(&state);
    for k in 0..30 {
        for j in 0..7 {
            c.qdot[j] = 0.5;
            c.q[j] = state.q[j] + 0.5 * 0.002 * k as f64;
        }
        rig.tick(Some(&c)).unwrap();
    }
    let moving: Vec<f64> = (1..=7).map(|n| rig.sim(n).velocity()).collect();
    assert!(moving.iter().all(|v| *v > 1e4), "{moving:?}");
    let stopped_at = rig.sim(1).time_us();
    // The controller is gone: no read, no send, only time.
    for _ in 0..40 {
        rig.pass();
    }
    for node in 1..=7u8 {
        let s = rig.sim(node);
        let abort = s.log().iter().find(|(_, e)| matches!(e, SimEvent::ConnectionAbort(_))).unwrap();
        assert_eq!(abort.1, SimEvent::ConnectionAbort(AbortCause::RpdoDeadline), "node {node}");
        // 6 ms deadline after the last RPDO (sent just before `stopped_at`), checked every 2 ms.
        assert!(
            abort.0 > stopped_at + 4_000 && abort.0 <= stopped_at + 8_000,
            "node {node}: {}",
            abort.0 - stopped_at
        );
        let after: Vec<SimState> = s
            .log()
            .iter()
            .filter(|(t, _)| *t >= abort.0)
            .filter_map(|(_, e)| if let SimEvent::State(x) = e { Some(*x) } else { None })
            .collect();
        assert_eq!(after, [SimState::QuickStopActive, SimState::SwitchOnDisabled], "node {node}");
        assert_eq!(s.velocity(), 0.0);
        // And the heartbeat consumer saw the controller go too (25 ms).
        assert!(s.log().iter().any(|(_, e)| *e == SimEvent::ConnectionAbort(AbortCause::HeartbeatConsumer)));
    }
}

#[test]
fn a_lost_controller_heartbeat_alone_makes_a_drive_quick_stop() {
    let (mut rig, state) = Rig::running();
    let c = hold(&state);
    for _ in 0..10 {
        rig.tick(Some(&c)).unwrap();
    }
    // From here the cycle on bus 0 goes on by hand (RPDOs + SYNC), without heartbeats.
    let takeover = rig.sim(1).time_us();
    let bus = rig.arm.transport_mut(0).unwrap();
    for _ in 0..20 {
        for node in 1..=4u16 {
            let target = (START[usize::from(node) - 1] as i32).to_le_bytes();
            let f1 = CanFrame::new(0x200 + node, &[0x0F, 0x00, target[0], target[1], target[2], target[3]])
                .unwrap();
            bus.send(&f1).unwrap();
            bus.send(&CanFrame::new(0x300 + node, &[0; 4]).unwrap()).unwrap();
        }
        bus.send(&CanFrame::new(0x080, &[]).unwrap()).unwrap();
        bus.advance(TICK_US);
    }
    for node in 1..=4u8 {
        let d = bus.drive(node).unwrap();
        let aborts: Vec<_> =
            d.log().iter().filter(|(_, e)| matches!(e, SimEvent::ConnectionAbort(_))).collect();
        assert_eq!(aborts.len(), 1, "node {node}: {aborts:?}");
        let (t, e) = *aborts[0];
        assert_eq!(e, SimEvent::ConnectionAbort(AbortCause::HeartbeatConsumer));
        // The last heartbeat came at most 10 ms before the takeover; the timeout is 25 ms.
        assert!(t > takeover + 15_000 && t <= takeover + 27_000, "node {node}: {}", t - takeover);
        assert!(d.log().iter().any(|(_, e)| *e == SimEvent::State(SimState::QuickStopActive)));
        assert!(d.log().iter().any(|(_, e)| *e == SimEvent::Emergency(0x8130)));
    }
}

#[test]
fn a_rebooted_drive_is_named_by_its_boot_up() {
    let (mut rig, state) = Rig::running();
    let c = hold(&state);
    rig.tick(Some(&c)).unwrap();
    rig.sim_mut(3).handle(&CanFrame::new(0x000, &[0x81, 3]).unwrap());
    rig.pass();
    let e = rig.tick(Some(&c)).unwrap_err();
    assert_eq!(e, CanopenError::NmtState { node: 3, state: hal::canopen::codec::NmtState::BootUp });
    // Its setup is gone with the reboot: a reconnect's bring-up is what it needs.
    assert_eq!(e.kind(), ErrorKind::Disconnected);
}

#[test]
fn a_command_that_does_not_fit_is_refused_and_nothing_is_sent() {
    let (mut rig, state) = Rig::running();
    let mut c = hold(&state);
    rig.arm.read().unwrap();
    rig.arm.transport_mut(1).unwrap().clear_sent();
    c.q[5] = f64::NAN;
    assert_eq!(rig.arm.send(&c), Err(CanopenError::Command { node: 6, joint: 5 }));
    assert_eq!(rig.arm.send(&c).map_err(|e| e.kind()), Err(ErrorKind::Other));
    c.q[5] = 0.0;
    c.qdot[5] = 1e6; // 1e11 counts/s
    assert_eq!(rig.arm.send(&c), Err(CanopenError::Command { node: 6, joint: 5 }));
    assert_eq!(rig.arm.transport(1).unwrap().sent().count(), 0);
}

#[test]
fn the_simulated_statuswords_decode_to_their_states() {
    // Two independent codings of CiA 402 Table 30 must agree.
    let pairs = [
        (SimState::NotReadyToSwitchOn, DriveState::NotReadyToSwitchOn),
        (SimState::SwitchOnDisabled, DriveState::SwitchOnDisabled),
        (SimState::ReadyToSwitchOn, DriveState::ReadyToSwitchOn),
        (SimState::SwitchedOn, DriveState::SwitchedOn),
        (SimState::OperationEnabled, DriveState::OperationEnabled),
        (SimState::QuickStopActive, DriveState::QuickStopActive),
        (SimState::FaultReactionActive, DriveState::FaultReactionActive),
        (SimState::Fault, DriveState::Fault),
    ];
    for (sim, client) in pairs {
        assert_eq!(DriveState::from_statusword(sim.statusword()), Some(client), "{sim:?}");
    }
}

mod with_the_runner {
    use super::*;
    use hal::firmware::catcher::{Catcher, CatcherConfig, Phase};
    use hal::firmware::hand::{HandCommand, HandState};
    use hal::firmware::robot::HOME;
    use hal::firmware::supervisor::Fault;
    use hal::firmware::vision::{Frame, Window};
    use hal::{Camera, Device, Hand, Runner};

    struct Quiet;

    impl ErrorType for Quiet {
        type Error = Infallible;
    }

    impl Camera for Quiet {
        fn poll(&mut self) -> Result<Option<Frame<'_>>, Infallible> {
            Ok(None)
        }
        fn request_window(&mut self, _: Window) -> Result<(), Infallible> {
            Ok(())
        }
        fn take_dropped(&mut self) -> u32 {
            0
        }
    }

    impl Hand for Quiet {
        fn read(&mut self) -> Result<Option<HandState>, Infallible> {
            Ok(None)
        }
        fn send(&mut self, _: &HandCommand) -> Result<(), Infallible> {
            Ok(())
        }
    }

    #[test]
    fn a_disconnected_drive_puts_the_arm_in_the_safe_stop() {
        let drive = |node: u8| {
            let j = usize::from(node) - 1;
            SimDrive::new(node, HOME[j] * SCALE[j])
        };
        let buses =
            vec![SimBus::new((1..=4).map(drive).collect()), SimBus::new((5..=7).map(drive).collect())];
        let time = Rc::new(Cell::new(1_000_000_000));
        let mut arm = CanopenArm::configure(buses, TickClock(time.clone()), ArmConfig::new(SCALE)).unwrap();
        // The bring-up before the runner: the firmware wants a state from its first tick.
        let mut ticks = 0;
        while arm.enable_step().unwrap().is_none() {
            for b in 0..2 {
                arm.transport_mut(b).unwrap().advance(TICK_US);
            }
            time.set(time.get() + TICK_NS);
            ticks += 1;
            assert!(ticks < 10);
        }
        for b in 0..2 {
            arm.transport_mut(b).unwrap().advance(TICK_US);
        }
        time.set(time.get() + TICK_NS);
        let catcher = Catcher::new(&CatcherConfig::default()).unwrap();
        let mut runner = Runner::new(Quiet, arm, Quiet, TickClock(time.clone()), catcher);
        let step = |runner: &mut Runner<Quiet, CanopenArm<SimBus, TickClock>, Quiet, TickClock>| {
            let out = runner.step();
            for b in 0..2 {
                runner.arm.transport_mut(b).unwrap().advance(TICK_US);
            }
            out
        };
        for i in 0..30 {
            let out = step(&mut runner);
            assert_eq!(out.fault, None, "step {i}: {:?} {:?}", out.phase, runner.arm.drive_state(0));
        }
        assert!(runner.arm.is_running());
        assert_eq!(runner.failure(), None);
        runner.arm.transport_mut(1).unwrap().drive_mut(5).unwrap().set_silent(true);
        let k = runner.arm.config().silent_ticks as usize;
        let mut outs = Vec::new();
        for _ in 0..k + 2 {
            outs.push(step(&mut runner));
        }
        let last = outs.last().unwrap();
        assert_eq!((last.phase, last.fault), (Phase::SafeStop, Some(Fault::Device)));
        assert_eq!(runner.failure().map(|f| (f.device, f.kind)), Some((Device::Arm, ErrorKind::Timeout)));
        assert_eq!(runner.errors().arm, Some(CanopenError::Silent { node: 5, ticks: k as u32 + 1 }));
        // The healthy drives are still enabled, following the stop.
        assert_eq!(runner.arm.drive_state(0), Some(DriveState::OperationEnabled));
    }
}

#[test]
fn the_paced_bring_up_enables_every_drive_or_names_the_one_that_is_not() {
    // Short of ticks: the first drive is named with the state it reported.
    let mut rig = Rig::configure(buses()).unwrap();
    let t0 = rig.time.get();
    match rig.arm.enable(2) {
        Err(e @ CanopenError::NotEnabled { node: 1, state: Some(s) }) => {
            assert_ne!(s, DriveState::OperationEnabled);
            // It answered, and is not enabled: neither a timeout nor a disconnect.
            assert_eq!(e.kind(), ErrorKind::Other);
        }
        other => panic!("{other:?}"),
    }
    assert_eq!(rig.time.get(), t0 + 2 * TICK_NS, "paced on the clock, one wait per tick");
    // Enough ticks: the first state, every drive enabled where it stood.
    let mut rig = Rig::configure(buses()).unwrap();
    let state = rig.arm.enable(10).unwrap();
    for (j, node) in (1..=7u8).enumerate() {
        assert_eq!(rig.sim(node).state(), SimState::OperationEnabled);
        assert!((state.q[j] - START[j] / SCALE[j]).abs() < 1e-12);
    }
}

#[test]
fn a_drive_whose_heartbeat_stops_is_named() {
    let (mut rig, state) = Rig::running();
    let c = hold(&state);
    for _ in 0..5 {
        rig.tick(Some(&c)).unwrap();
    }
    // Someone turns node 2's heartbeat off (0x1017 = 0); its TPDOs go on.
    let off = hal::canopen::codec::sdo_download(2, 0x1017, 0, 0, 2);
    rig.arm.transport_mut(0).unwrap().send(&off).unwrap();
    let lost = rig.arm.config().drive_heartbeat_lost_ticks;
    let mut ticks = 0;
    let error = loop {
        ticks += 1;
        assert!(ticks <= lost + 1, "not detected");
        if let Err(e) = rig.tick(Some(&c)) {
            break e;
        }
    };
    assert!(
        matches!(error, CanopenError::HeartbeatLost { node: 2, ticks } if ticks == lost + 1),
        "{error:?}"
    );
    assert_eq!(error.kind(), ErrorKind::Disconnected);
    // Its last heartbeat came up to 10 ms (5 ticks) before the write.
    assert!(ticks > lost - 5, "{ticks}");
}

/// A simulated bus whose cable can be pulled, and on which a test can put frames of its
/// own before the drives'.
struct Wire {
    bus: SimBus,
    unplugged: bool,
    injected: VecDeque<CanFrame>,
}

/// The pulled cable.
#[derive(Debug, PartialEq)]
struct Unplugged;

impl hal::Error for Unplugged {
    fn kind(&self) -> ErrorKind {
        ErrorKind::Disconnected
    }
}

impl FrameTransport for Wire {
    type Error = Unplugged;

    fn send(&mut self, frame: &CanFrame) -> Result<(), Unplugged> {
        if self.unplugged {
            return Err(Unplugged);
        }
        self.bus.send(frame).map_err(|e| match e {})
    }

    fn receive(&mut self, timeout: Duration) -> Result<Option<CanFrame>, Unplugged> {
        if self.unplugged {
            return Err(Unplugged);
        }
        match self.injected.pop_front() {
            Some(frame) => Ok(Some(frame)),
            None => self.bus.receive(timeout).map_err(|e| match e {}),
        }
    }
}

#[test]
fn a_garbled_frame_is_invalid_data_and_a_pulled_cable_a_disconnect_through_the_arm() {
    let wires = buses().into_iter().map(|bus| Wire { bus, unplugged: false, injected: VecDeque::new() });
    let time = Rc::new(Cell::new(1_000_000_000));
    let mut arm =
        CanopenArm::configure(wires.collect(), TickClock(time.clone()), ArmConfig::new(SCALE)).unwrap();
    let tick = |arm: &mut CanopenArm<Wire, TickClock>| {
        let state = arm.enable_step();
        for b in 0..2 {
            arm.transport_mut(b).unwrap().bus.advance(TICK_US);
        }
        time.set(time.get() + TICK_NS);
        state
    };
    let mut enabled = None;
    for _ in 0..10 {
        enabled = enabled.or(tick(&mut arm).unwrap());
    }
    assert!(enabled.is_some() && arm.is_running());
    // Node 2's TPDO1 (statusword + position, 6 bytes) arrives with 3.
    let short = CanFrame::new(0x182, &[0x37, 0x06, 0x00]).unwrap();
    arm.transport_mut(0).unwrap().injected.push_back(short);
    let e = tick(&mut arm).unwrap_err();
    assert_eq!(e, CanopenError::Malformed { node: 2, cob_id: 0x182, len: 3 });
    assert_eq!(e.kind(), ErrorKind::InvalidData);
    // Bus 1's cable is pulled: the transport's own kind comes through the arm's error.
    arm.transport_mut(1).unwrap().unplugged = true;
    let e = tick(&mut arm).unwrap_err();
    assert_eq!(e, CanopenError::Transport { bus: 1, error: Unplugged });
    assert_eq!(e.kind(), ErrorKind::Disconnected);
}
