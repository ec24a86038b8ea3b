//! The Dynamixel hand over a pseudo-terminal, against a simulated AX-12 bus
//! ([`ax12_bus`]).
//!
//! Nothing here asserts on wall-clock time: costs are counted from the bus's own log, and
//! waits have only generous limits so a loaded machine cannot make them fail.
#![cfg(all(feature = "dynamixel", target_os = "linux"))]

mod ax12_bus;

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use ax12_bus::{
    ALARM_LED, ALARM_SHUTDOWN, BYTE_US, Event, FACTORY_ALARMS, Fault, GOAL_POSITION, LOAD_CW, Logged,
    RETURN_DELAY_US, TORQUE_LIMIT, line,
};
use firmware::hand::{HandCommand, SERVOS};
use hal::dynamixel::{
    Bus, BusOptions, DynamixelError, DynamixelHand, ErrorBits, GripConfig, Problem, Reading, SerialPort,
    default_ids,
};
use hal::{Error, ErrorKind, Hand};

// ---- Helpers ------------------------------------------------------------------------

fn options(reply_timeout_ms: u64, retries: u8) -> BusOptions {
    BusOptions { reply_timeout: Duration::from_millis(reply_timeout_ms), retries, ..BusOptions::default() }
}

fn bus(path: &str, reply_timeout_ms: u64, retries: u8) -> Bus<SerialPort> {
    Bus::new(SerialPort::open(path).unwrap(), options(reply_timeout_ms, retries))
}

fn start_hand(path: &str, options: BusOptions) -> Result<DynamixelHand, DynamixelError> {
    DynamixelHand::start(SerialPort::open(path).unwrap(), options, default_ids(), || 0)
}

/// Polls `f` until it gives something; the limit only stops a broken test from hanging.
fn eventually<T>(what: &str, mut f: impl FnMut() -> Option<T>) -> T {
    let deadline = Instant::now() + Duration::from_secs(20);
    while Instant::now() < deadline {
        if let Some(t) = f() {
            return t;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    panic!("{what} did not happen");
}

fn command(goal: impl Fn(usize) -> u16, speed: impl Fn(usize) -> u16) -> HandCommand {
    HandCommand { goals: std::array::from_fn(&goal), speeds: std::array::from_fn(&speed) }
}

/// The start-up configuration's exchanges: the log up to the first present-state read or
/// sync-write.
fn start_up(log: &[Logged]) -> &[Logged] {
    let polled = log
        .iter()
        .position(|l| matches!(l.event, Event::Read { address: 0x24, .. } | Event::SyncWrite { .. }));
    &log[..polled.unwrap_or(log.len())]
}

/// What each servo should see at start-up when its alarms `differ` from the `grip`.
fn expected_start_up(grip: &GripConfig, differ: bool) -> Vec<Event> {
    let alarms = vec![grip.alarm_led.0, grip.alarm_shutdown.0];
    let torque = grip.torque_limit.to_le_bytes().to_vec();
    let read = |id| Event::Read { id, address: ALARM_LED as u8, count: 2 };
    (1..=SERVOS as u8)
        .flat_map(|id| {
            let mut events = vec![read(id)];
            if differ {
                events
                    .extend([Event::Write { id, address: ALARM_LED as u8, data: alarms.clone() }, read(id)]);
            }
            events.push(Event::Write { id, address: TORQUE_LIMIT as u8, data: torque.clone() });
            events
        })
        .collect()
}

fn reads(log: &[Logged]) -> Vec<u8> {
    log.iter()
        .filter_map(|l| match l.event {
            Event::Read { id, .. } => Some(id),
            _ => None,
        })
        .collect()
}

// ---- Tests --------------------------------------------------------------------------

#[test]
fn opening_a_missing_or_non_tty_device_names_it() {
    let missing = "/dev/eyecatch-no-such-tty";
    let e = SerialPort::open(missing).unwrap_err();
    assert_eq!(
        e,
        DynamixelError {
            device: missing.into(),
            problem: Problem::Os { during: "open", errno: libc::ENOENT }
        }
    );
    assert!(e.to_string().contains(missing), "{e}");
    let e = DynamixelHand::open(missing, BusOptions::default()).err().unwrap();
    assert_eq!(e.device, missing);
    let e = SerialPort::open("/dev/null").unwrap_err();
    assert_eq!(
        (e.device.as_str(), e.problem),
        ("/dev/null", Problem::Os { during: "tcgetattr (not a terminal?)", errno: libc::ENOTTY })
    );
    assert_eq!(SerialPort::open("a\0b").unwrap_err().problem, Problem::InvalidPath);
}

#[test]
fn every_fault_on_the_line_has_the_kind_a_caller_can_act_on() {
    let (sim, path, _slave) = line();
    let mut bus = bus(&path, 100, 1);
    let kind = |bus: &mut Bus<SerialPort>, id| bus.read_present(id).map_err(|e| e.kind());
    // No answer: a timeout. A corrupted answer, or an instruction the servo saw
    // corrupted: transient.
    sim.fault(5, Some(Fault::Silent));
    assert_eq!(kind(&mut bus, 5), Err(ErrorKind::Timeout));
    sim.fault(6, Some(Fault::CorruptChecksum));
    assert_eq!(kind(&mut bus, 6), Err(ErrorKind::Transient));
    sim.fault(7, Some(Fault::ErrorByte(ErrorBits::CHECKSUM | ErrorBits::OVERLOAD)));
    assert_eq!(kind(&mut bus, 7), Err(ErrorKind::Transient));
    // An answer of the wrong size: invalid data.
    sim.fault(8, Some(Fault::Truncated));
    let e = bus.read_present(8).unwrap_err();
    assert_eq!((e.problem, e.kind()), (Problem::Malformed { servo: 8, params: 5 }, ErrorKind::InvalidData));
    // A fault the servo reports about itself, with a checksum error or not: other.
    for bits in [ErrorBits::OVERHEATING, ErrorBits::OVERHEATING | ErrorBits::CHECKSUM, ErrorBits::RANGE] {
        sim.fault(9, Some(Fault::ErrorByte(bits)));
        assert_eq!(kind(&mut bus, 9), Err(ErrorKind::Other), "{bits:#04x}");
    }
    // A command the servos cannot take is this side's mistake: other.
    let e = bus.sync_write_hand(&default_ids(), &command(|_| 1024, |_| 0)).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::Other);
    // The healthy servos still answer.
    assert!(bus.read_present(1).is_ok());
}

#[test]
fn a_port_that_is_not_there_is_a_disconnect_and_one_that_is_no_tty_is_not() {
    let missing = SerialPort::open("/dev/eyecatch-no-such-tty").unwrap_err();
    assert_eq!(missing.kind(), ErrorKind::Disconnected);
    assert_eq!(SerialPort::open("/dev/null").unwrap_err().kind(), ErrorKind::Other);
    assert_eq!(SerialPort::open("a\0b").unwrap_err().kind(), ErrorKind::Other);
}

#[test]
fn one_sync_write_packet_reaches_every_servo() {
    let (sim, path, _slave) = line();
    let mut bus = bus(&path, 200, 0);
    let cmd = command(|i| 100 + 50 * i as u16, |i| 200 + i as u16);
    bus.sync_write_hand(&default_ids(), &cmd).unwrap();
    // The manual's layout: FF FF FE LEN 83 1E 04, then ID GOAL_L GOAL_H SPEED_L SPEED_H
    // per servo, LEN = 16 × 5 + 2 params + 2 = 0x54, and the checksum.
    let mut expected = vec![0xFF, 0xFF, 0xFE, 0x54, 0x83, 0x1E, 0x04];
    for i in 0..SERVOS {
        let (g, s) = (100 + 50 * i as u16, 200 + i as u16);
        expected.extend_from_slice(&[i as u8 + 1, (g & 0xFF) as u8, (g >> 8) as u8, s as u8, (s >> 8) as u8]);
    }
    let sum: u32 = expected[2..].iter().map(|&b| u32::from(b)).sum();
    expected.push(!(sum as u8));
    assert_eq!(expected.len(), 88);
    let packet = eventually("the sync-write", || {
        sim.with(|s| {
            s.log.iter().find_map(|l| match &l.event {
                Event::SyncWrite { packet } => Some(packet.clone()),
                _ => None,
            })
        })
    });
    assert_eq!(packet, expected);
    sim.with(|s| {
        for (i, servo) in s.servos.iter().enumerate() {
            assert_eq!(
                (servo.word(0x1E), servo.word(0x20)),
                (cmd.goals[i], cmd.speeds[i]),
                "servo {}",
                i + 1
            );
        }
        assert_eq!(s.log.len(), 1, "one packet, nothing else");
    });
    // Out-of-range values are refused before anything is written.
    let e =
        bus.sync_write_hand(&default_ids(), &command(|i| if i == 4 { 1024 } else { 0 }, |_| 1)).unwrap_err();
    assert_eq!(e.problem, Problem::CommandOutOfRange { servo: 5, value: 1024 });
}

#[test]
fn positions_and_loads_read_back_in_one_read_per_servo() {
    let (sim, path, _slave) = line();
    let mut bus = bus(&path, 1000, 2);
    // Every servo stalled at its own torque limit (above 255: both bytes count), odd ids
    // pushing toward a goal below them (clockwise: bit 10), even ids above; the alarm
    // shutdown without overload keeps their torque on.
    let limit = |id: u8| 100 + 57 * u16::from(id);
    for id in 1..=SERVOS as u8 {
        sim.stall(id, true);
    }
    sim.with(|s| {
        for id in 1..=SERVOS as u8 {
            let servo = s.servo(id).unwrap();
            servo.table[ALARM_SHUTDOWN] = ErrorBits::OVERHEATING;
            servo.table[TORQUE_LIMIT..TORQUE_LIMIT + 2].copy_from_slice(&limit(id).to_le_bytes());
            let goal: u16 = if id % 2 == 1 { 10 } else { 1000 };
            servo.table[GOAL_POSITION..GOAL_POSITION + 2].copy_from_slice(&goal.to_le_bytes());
        }
    });
    for id in 1..=SERVOS as u8 {
        let load = limit(id) | if id % 2 == 1 { LOAD_CW } else { 0 };
        let expected = Reading { position: 300 + 20 * u16::from(id), load, overload: true };
        assert_eq!(bus.read_present(id), Ok(expected), "servo {id}");
        // Clockwise, toward the lower goal, is a negative load to the firmware.
        assert_eq!(firmware::hand::load_fraction(load).unwrap() < 0.0, id % 2 == 1, "servo {id}");
    }
    sim.with(|s| {
        assert_eq!(reads(&s.log), (1..=SERVOS as u8).collect::<Vec<_>>());
        // Position, speed and load: 0x24..=0x29.
        assert!(s.log.iter().all(|l| matches!(l.event, Event::Read { address: 0x24, count: 6, .. })));
    });
    // Freed, a servo reports no load.
    sim.stall(4, false);
    assert_eq!(bus.read_present(4).map(|r| (r.load, r.overload)), Ok((0, false)));
}

#[test]
fn each_fault_gives_its_typed_error_naming_the_servo() {
    let (sim, path, _slave) = line();
    let mut bus = bus(&path, 250, 1);
    let err = |problem| DynamixelError { device: path.clone(), problem };

    sim.fault(5, Some(Fault::Silent));
    assert_eq!(bus.read_present(5), Err(err(Problem::Timeout { servo: 5 })));
    sim.fault(6, Some(Fault::CorruptChecksum));
    assert_eq!(bus.read_present(6), Err(err(Problem::BadChecksum { servo: 6 })));
    let bits = ErrorBits(ErrorBits::OVERLOAD | ErrorBits::OVERHEATING);
    sim.fault(7, Some(Fault::ErrorByte(bits.0)));
    let e = bus.read_present(7).unwrap_err();
    assert_eq!(e, err(Problem::ServoError { servo: 7, bits }));
    assert!(e.to_string().contains("servo 7 reports overheating overload"), "{e}");
    sim.fault(8, Some(Fault::ErrorByte(ErrorBits::INPUT_VOLTAGE | ErrorBits::ANGLE_LIMIT)));
    let e = bus.read_present(8).unwrap_err();
    assert!(e.to_string().contains("input voltage angle limit"), "{e}");
    // Garbage before an answer is skipped, and the answer still read.
    sim.fault(9, Some(Fault::GarbageFirst));
    let reading = |position| Ok(Reading { position, load: 0, overload: false });
    assert_eq!(bus.read_present(9), reading(300 + 20 * 9));
    // After the faults, the bus is clean: late answers are not taken for new ones.
    assert_eq!(bus.read_present(1), reading(320));

    sim.with(|s| {
        let ids = reads(&s.log);
        let count = |id| ids.iter().filter(|&&i| i == id).count();
        // Timeouts and bad checksums are retried once; error bits are final.
        assert_eq!((count(5), count(6), count(7), count(8), count(9), count(1)), (2, 2, 1, 1, 1, 1));
    });
}

#[test]
fn hand_writes_changes_and_reads_round_robin_at_bounded_cost() {
    let (sim, path, _slave) = line();
    // A counting clock: the k-th reading is stamped k, so each state's stamp says which
    // readings it holds.
    let ticks = Arc::new(AtomicU64::new(0));
    let clock = {
        let ticks = Arc::clone(&ticks);
        move || ticks.fetch_add(1, Ordering::Relaxed)
    };
    let mut hand =
        DynamixelHand::start(SerialPort::open(&path).unwrap(), options(1000, 2), default_ids(), clock)
            .unwrap();
    let cmd = command(|i| 200 + 30 * i as u16, |_| 1023);
    let mut stamps = Vec::new();
    // Like the runner: the same command every tick.
    let last = eventually("the fingers at their goals", || {
        hand.send(&cmd).unwrap();
        let state = hand.read().unwrap()?;
        // All 16 readings it holds were started before now: none is older than the stamp.
        assert!(state.stamp_ns + SERVOS as u64 <= ticks.load(Ordering::Relaxed));
        stamps.push(state.stamp_ns);
        (state.positions == cmd.goals).then_some(state)
    });
    let cmd2 = command(|i| 600 - 10 * i as u16, |_| 1023);
    let last2 = eventually("the fingers at the new goals", || {
        hand.send(&cmd2).unwrap();
        let state = hand.read().unwrap()?;
        // All 16 readings it holds were started before now: none is older than the stamp.
        assert!(state.stamp_ns + SERVOS as u64 <= ticks.load(Ordering::Relaxed));
        stamps.push(state.stamp_ns);
        (state.positions == cmd2.goals).then_some(state)
    });
    drop(hand);

    // Stamps: strictly newer each time.
    assert!(stamps.windows(2).all(|w| w[0] < w[1]), "{stamps:?}");
    assert!(last.stamp_ns < last2.stamp_ns);
    let taken = ticks.load(Ordering::Relaxed);

    sim.with(|s| {
        for (i, servo) in s.servos.iter().enumerate() {
            assert_eq!(servo.word(0x1E), cmd2.goals[i]);
            assert_eq!(servo.word(0x24), cmd2.goals[i]);
        }
        // The start-up configuration, then only present-state reads and sync-writes.
        let configured = start_up(&s.log).len();
        let events: Vec<Event> = s.log[..configured].iter().map(|l| l.event.clone()).collect();
        assert_eq!(events, expected_start_up(&GripConfig::default(), true));
        let log = &s.log[configured..];
        assert!(
            log.iter()
                .all(|l| matches!(l.event, Event::Read { address: 0x24, .. } | Event::SyncWrite { .. })),
            "nothing else once polling"
        );
        // One sync-write per change, not per send.
        let syncs = log.iter().filter(|l| matches!(l.event, Event::SyncWrite { .. })).count();
        assert_eq!(syncs, 2);
        // Strict round-robin: no retries, no extra reads.
        let ids = reads(log);
        assert_eq!(ids.len() as u64, taken);
        assert!(ids.len() > 2 * SERVOS);
        assert!(ids.iter().enumerate().all(|(k, &id)| usize::from(id) == k % SERVOS + 1), "{ids:?}");
        // Cost of every full cycle, from the bus's own byte count: 16 × (8-byte request +
        // 12-byte answer) plus 16 return delays, plus at most one 88-byte sync-write.
        let bound_us = SERVOS as u64 * ((8 + 12) * BYTE_US + RETURN_DELAY_US) + 88 * BYTE_US;
        let cost = |l: &Logged| l.wire_bytes * BYTE_US + if l.replied { RETURN_DELAY_US } else { 0 };
        let read_at: Vec<usize> = log
            .iter()
            .enumerate()
            .filter(|(_, l)| matches!(l.event, Event::Read { .. }))
            .map(|(k, _)| k)
            .collect();
        for w in read_at.windows(SERVOS) {
            let cycle_us: u64 = log[w[0]..=w[SERVOS - 1]].iter().map(cost).sum();
            assert!(cycle_us <= bound_us, "cycle of {cycle_us} µs over {bound_us} µs");
        }
    });
}

#[test]
fn overheating_fails_the_hand_naming_the_device_the_servo_and_the_bit() {
    let (sim, path, _slave) = line();
    let mut hand = start_hand(&path, options(1000, 1)).unwrap();
    eventually("a first state", || hand.read().unwrap());
    // A finger stalled long heats: first overload alone, then overheating with it.
    sim.stall(3, true);
    eventually("an overload", || {
        hand.read().unwrap();
        (hand.overloads()[2] > 0).then_some(())
    });
    sim.fault(3, Some(Fault::ErrorByte(ErrorBits::OVERHEATING | ErrorBits::OVERLOAD)));
    let e = eventually("the overheating", || hand.read().err());
    let bits = ErrorBits(ErrorBits::OVERHEATING | ErrorBits::OVERLOAD);
    assert_eq!(e, DynamixelError { device: path.clone(), problem: Problem::ServoError { servo: 3, bits } });
    let text = e.to_string();
    assert!(text.contains(&path) && text.contains("servo 3 reports overheating overload error"), "{text}");
    assert_eq!(hand.send(&command(|_| 512, |_| 100)).unwrap_err(), e);

    // Input voltage alone, on a fresh hand: the same.
    drop(hand);
    sim.stall(3, false);
    sim.fault(3, None);
    let mut hand = start_hand(&path, options(1000, 1)).unwrap();
    eventually("a first state", || hand.read().unwrap());
    sim.fault(14, Some(Fault::ErrorByte(ErrorBits::INPUT_VOLTAGE)));
    let e = eventually("the voltage error", || hand.read().err());
    let bits = ErrorBits(ErrorBits::INPUT_VOLTAGE);
    assert_eq!(e, DynamixelError { device: path.clone(), problem: Problem::ServoError { servo: 14, bits } });
    assert!(e.to_string().contains("servo 14 reports input voltage error"), "{e}");
}

#[test]
fn a_vanished_device_fails_read_and_send_naming_its_path() {
    let (mut sim, path, slave) = line();
    let mut hand = DynamixelHand::open(&path, BusOptions::default()).unwrap();
    drop(slave);
    eventually("a first state", || hand.read().unwrap());
    sim.vanish();
    let e = eventually("the hang-up", || hand.read().err());
    assert_eq!(e, DynamixelError { device: path.clone(), problem: Problem::Disconnected });
    assert_eq!(e.kind(), ErrorKind::Disconnected);
    assert!(e.to_string().contains(&path), "{e}");
    assert_eq!(hand.send(&command(|_| 512, |_| 100)), Err(e));
}

#[test]
fn start_up_sets_every_servo_up_for_gripping() {
    let (sim, path, _slave) = line();
    let grip = GripConfig {
        alarm_shutdown: ErrorBits(ErrorBits::OVERHEATING | ErrorBits::INPUT_VOLTAGE),
        alarm_led: ErrorBits(ErrorBits::ALL),
        torque_limit: 700,
    };
    let options = BusOptions { grip, ..options(1000, 1) };
    let mut hand = start_hand(&path, options).unwrap();
    eventually("a first state", || hand.read().unwrap());
    drop(hand);
    // Every servo, before the first position read: its alarms read, written (they differ
    // from the factory's) and read back, and its torque limit written.
    sim.with(|s| {
        let events: Vec<Event> = start_up(&s.log).iter().map(|l| l.event.clone()).collect();
        assert_eq!(events, expected_start_up(&grip, true));
        for (i, servo) in s.servos.iter().enumerate() {
            let registers = (servo.table[ALARM_LED], servo.table[ALARM_SHUTDOWN], servo.word(TORQUE_LIMIT));
            assert_eq!(registers, (0x7F, 0x05, 700), "servo {}", i + 1);
        }
        s.log.clear();
        // An alarm shutdown left servo 9 without torque.
        s.servo(9).unwrap().table[TORQUE_LIMIT..TORQUE_LIMIT + 2].fill(0);
    });
    // Opened again: the EEPROM already holds the alarms and is not written again; the torque
    // limit is, and gives servo 9 its torque back.
    let mut hand = start_hand(&path, options).unwrap();
    eventually("a first state", || hand.read().unwrap());
    drop(hand);
    sim.with(|s| {
        let events: Vec<Event> = start_up(&s.log).iter().map(|l| l.event.clone()).collect();
        assert_eq!(events, expected_start_up(&grip, false));
        assert_eq!(s.servo(9).unwrap().word(TORQUE_LIMIT), 700);
    });
    // The defaults: shutdown on overheating only, the LED on every error, full torque.
    let default = GripConfig::default();
    assert_eq!(
        (default.alarm_shutdown, default.alarm_led, default.torque_limit),
        (ErrorBits(ErrorBits::OVERHEATING), ErrorBits(0x7F), 1023)
    );
}

#[test]
fn a_stalled_finger_keeps_the_hand_running_and_counts_overloads() {
    let (sim, path, _slave) = line();
    let mut hand = start_hand(&path, options(1000, 1)).unwrap();
    eventually("a first state", || hand.read().unwrap());
    // The hand closes on a ball that stops servo 5 (joint 4) where it is.
    sim.stall(5, true);
    let held = 300 + 20 * 5;
    let cmd = command(|i| 200 + 30 * i as u16, |_| 1023);
    let mut goals = cmd.goals;
    goals[4] = held;
    // Like the runner: the same command every tick; counts the states, which never fail.
    let states = std::cell::Cell::new(0);
    let loads = std::cell::Cell::new([0; SERVOS]);
    let track = |hand: &mut DynamixelHand| -> Option<[u16; SERVOS]> {
        hand.send(&cmd).unwrap();
        let state = hand.read().unwrap()?;
        states.set(states.get() + 1);
        loads.set(state.loads);
        Some(state.positions)
    };
    eventually("the other fingers at their goals", || {
        (track(&mut hand)? == goals && hand.overloads()[4] > 0).then_some(())
    });
    // The stalled finger pushes clockwise (its goal 320 is below it) at its torque limit,
    // 1023; the others, at their goals, push nothing.
    let mut pushing = [0; SERVOS];
    pushing[4] = 1023 | LOAD_CW;
    assert_eq!(loads.get(), pushing);
    let first = hand.overloads();
    assert!(first[4] > 0, "{first:?}");
    assert!(first.iter().enumerate().all(|(j, &n)| j == 4 || n == 0), "{first:?}");
    // It holds: states keep coming, the count keeps rising.
    eventually("more overloads", || {
        assert_eq!(track(&mut hand)?, goals);
        (hand.overloads()[4] > first[4] + 3).then_some(())
    });
    assert!(states.get() > 3);
    // Its torque stayed on (no alarm shutdown): once the ball is gone, it closes too.
    sim.with(|s| {
        let servo = s.servo(5).unwrap();
        assert_eq!((servo.table[ALARM_SHUTDOWN], servo.word(TORQUE_LIMIT)), (0x04, 1023));
    });
    sim.stall(5, false);
    eventually("the finger at its goal", || (track(&mut hand)? == cmd.goals).then_some(()));
    assert_eq!(loads.get(), [0; SERVOS]);
    // No more overloads after it moved: the count has stopped.
    let after = hand.overloads();
    let seen = states.get();
    eventually("another full cycle", || {
        (track(&mut hand).is_some() && states.get() > seen + SERVOS).then_some(())
    });
    assert_eq!(hand.overloads(), after);
}

#[test]
fn a_servo_refusing_its_grip_configuration_fails_the_open() {
    let (sim, path, _slave) = line();
    // Refused before anything is sent.
    for grip in [
        GripConfig { alarm_shutdown: ErrorBits(FACTORY_ALARMS), ..GripConfig::default() },
        GripConfig { alarm_led: ErrorBits(0x80), ..GripConfig::default() },
        GripConfig { torque_limit: 0, ..GripConfig::default() },
        GripConfig { torque_limit: 1024, ..GripConfig::default() },
    ] {
        let e = start_hand(&path, BusOptions { grip, ..options(1000, 1) }).err().unwrap();
        assert_eq!(e.device, path);
        assert!(matches!(e.problem, Problem::InvalidGrip { .. }), "{e}");
        assert!(e.to_string().contains("invalid grip configuration"), "{e}");
    }
    sim.with(|s| assert!(s.log.is_empty()));

    // A servo whose status has an error bit for the write.
    sim.fault(11, Some(Fault::RefusesWrites(ErrorBits::RANGE)));
    let e = start_hand(&path, options(1000, 1)).err().unwrap();
    let bits = ErrorBits(ErrorBits::RANGE);
    assert_eq!(e, DynamixelError { device: path.clone(), problem: Problem::ServoError { servo: 11, bits } });
    assert!(e.to_string().contains("servo 11 reports range error"), "{e}");
    // A servo that answers without error but keeps its old alarms.
    sim.fault(11, None);
    sim.fault(12, Some(Fault::IgnoresWrites));
    let e = start_hand(&path, options(1000, 1)).err().unwrap();
    let problem = Problem::NotKept { servo: 12, address: ALARM_LED as u8 };
    assert_eq!(e, DynamixelError { device: path.clone(), problem });
    assert!(e.to_string().contains("servo 12 did not keep the value written at address 0x11"), "{e}");
    sim.with(|s| {
        // It stopped at the faulty servo, and never polled.
        assert!(s.log.iter().all(|l| match l.event {
            Event::Read { id, address, .. } | Event::Write { id, address, .. } => id <= 12 && address != 0x24,
            _ => false,
        }));
        assert_eq!(s.servo(13).unwrap().table[ALARM_SHUTDOWN], FACTORY_ALARMS);
    });
}

#[test]
fn only_overload_is_a_condition_every_other_bit_is_fatal() {
    let (sim, path, _slave) = line();
    let mut bus = bus(&path, 250, 1);
    for k in 0..8 {
        let (id, bit) = (k + 1, 1u8 << k);
        sim.fault(id, Some(Fault::ErrorByte(bit)));
        let result = bus.read_present(id);
        if bit == ErrorBits::OVERLOAD {
            assert_eq!(result, Ok(Reading { position: 300 + 20 * u16::from(id), load: 0, overload: true }));
        } else {
            let problem = Problem::ServoError { servo: id, bits: ErrorBits(bit) };
            assert_eq!(result, Err(DynamixelError { device: path.clone(), problem }), "bit {k}");
        }
    }
    // With overload, a checksum error is still retried, and still fatal in the end.
    let bits = ErrorBits(ErrorBits::CHECKSUM | ErrorBits::OVERLOAD);
    sim.fault(9, Some(Fault::ErrorByte(bits.0)));
    let problem = Problem::ServoError { servo: 9, bits };
    assert_eq!(bus.read_present(9), Err(DynamixelError { device: path.clone(), problem }));
    sim.with(|s| {
        let ids = reads(&s.log);
        let count = |id| ids.iter().filter(|&&i| i == id).count();
        // The checksum bit (servo 5) retried once; every other bit final.
        assert_eq!((1..=9).map(count).collect::<Vec<_>>(), [1, 1, 1, 1, 2, 1, 1, 1, 2]);
    });
}

#[test]
fn factory_alarm_shutdown_drops_a_stalled_finger_the_grip_configuration_does_not() {
    let (sim, path, _slave) = line();
    let mut bus = bus(&path, 250, 1);
    let torque = |id| sim.with(|s| s.servo(id).unwrap().word(TORQUE_LIMIT));
    // As shipped: a stall switches the torque off; the limp servo pushes nothing.
    sim.stall(2, true);
    assert_eq!(bus.read_present(2), Ok(Reading { position: 340, load: 0, overload: true }));
    assert_eq!(torque(2), 0);
    // Set up for gripping, even while stalled (overload in the write's status is no error):
    // its torque comes back and stays, and it pushes with all of it.
    bus.configure_grip(2).unwrap();
    bus.configure_grip(3).unwrap();
    sim.stall(3, true);
    for _ in 0..3 {
        assert_eq!(bus.read_present(2), Ok(Reading { position: 340, load: 1023, overload: true }));
        assert_eq!(bus.read_present(3), Ok(Reading { position: 360, load: 1023, overload: true }));
    }
    assert_eq!((torque(2), torque(3)), (1023, 1023));
}
