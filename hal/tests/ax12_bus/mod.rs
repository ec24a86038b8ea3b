//! A simulated AX-12 bus on a pseudo-terminal, written from the Robotis Protocol 1.0
//! manual, independently of the client: its own parser, its own control table per servo.
//! A pty ignores the baud rate, so the bus imposes the byte timing (10 µs a byte at
//! 1 Mbit/s, 8N1) and the return delay itself, by sleeping. For the tests that need a
//! Dynamixel hand: hal's `tests/dynamixel.rs`, and host-sim's `tests/rt_host.rs`, which
//! includes this file by path.
//!
//! Each servo starts with the factory control table: Alarm LED and Alarm Shutdown 0x24
//! (overheating, overload), Max Torque and Torque Limit 1023. A servo can be stalled (held
//! where it is, as a finger closed on a ball): every status it sends then has the overload
//! bit, its Present Load is its Torque Limit toward its goal, and if its Alarm Shutdown has
//! overload it zeroes its Torque Limit and goes limp. A servo that moves freely reports no
//! load.

use std::os::fd::{AsRawFd, FromRawFd, OwnedFd};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use firmware::hand::SERVOS;
use hal::dynamixel::ErrorBits;

/// One byte on the wire at 1 Mbit/s: start, 8 data, stop bits.
pub const BYTE_US: u64 = 10;
/// Return delay time register default (250 × 2 µs).
pub const RETURN_DELAY_US: u64 = 500;
/// AX-12 position units per second per speed unit: 0.111 rpm over 300°/1024.
const UNITS_PER_S_PER_SPEED: f64 = 0.111 * 360.0 / 60.0 / (300.0 / 1024.0);
/// Control table addresses (Robotis AX-12 manual, "Control Table").
const MAX_TORQUE: usize = 0x0E;
pub const ALARM_LED: usize = 0x11;
pub const ALARM_SHUTDOWN: usize = 0x12;
pub const GOAL_POSITION: usize = 0x1E;
const MOVING_SPEED: usize = 0x20;
pub const TORQUE_LIMIT: usize = 0x22;
const PRESENT_POSITION: usize = 0x24;
const PRESENT_LOAD: usize = 0x28;
/// Bit 10 of the Present Load: it works clockwise, toward lower positions.
pub const LOAD_CW: u16 = 1 << 10;
/// The factory Alarm LED and Alarm Shutdown: overheating and overload.
pub const FACTORY_ALARMS: u8 = 0x24;

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Fault {
    /// Never answers.
    Silent,
    /// Answers with the checksum byte flipped.
    CorruptChecksum,
    /// Answers with this error byte.
    ErrorByte(u8),
    /// Noise, and a packet-shaped fake with a bad checksum, before a good answer.
    GarbageFirst,
    /// Answers every WRITE_DATA with this error byte, and keeps its table.
    RefusesWrites(u8),
    /// Answers every WRITE_DATA without error, and keeps its table (a locked EEPROM).
    IgnoresWrites,
    /// Answers every READ_DATA with a well-formed status one parameter short.
    Truncated,
}

pub struct Servo {
    pub table: [u8; 0x32],
    present: f64,
    fault: Option<Fault>,
    /// Held where it is, pushing at its torque limit.
    stalled: bool,
}

impl Servo {
    fn new(id: u8, position: u16) -> Self {
        let mut table = [0u8; 0x32];
        table[0x03] = id;
        table[0x05] = (RETURN_DELAY_US / 2) as u8;
        table[MAX_TORQUE..MAX_TORQUE + 2].copy_from_slice(&1023u16.to_le_bytes());
        table[ALARM_LED] = FACTORY_ALARMS;
        table[ALARM_SHUTDOWN] = FACTORY_ALARMS;
        table[GOAL_POSITION..GOAL_POSITION + 2].copy_from_slice(&position.to_le_bytes());
        // At power-on the Torque Limit is the Max Torque.
        table[TORQUE_LIMIT..TORQUE_LIMIT + 2].copy_from_slice(&1023u16.to_le_bytes());
        table[PRESENT_POSITION..PRESENT_POSITION + 2].copy_from_slice(&position.to_le_bytes());
        Self { table, present: f64::from(position), fault: None, stalled: false }
    }

    pub fn word(&self, address: usize) -> u16 {
        u16::from_le_bytes([self.table[address], self.table[address + 1]])
    }

    /// The error byte of its statuses: overload while stalled.
    fn error(&self) -> u8 {
        if self.stalled { ErrorBits::OVERLOAD } else { 0 }
    }

    /// Moves toward the goal at the moving speed (0: the AX-12's full speed, ≈114 rpm),
    /// unless stalled or without torque; a stall with overload in the Alarm Shutdown
    /// zeroes the Torque Limit. A stalled servo pushes toward its goal at its Torque Limit.
    fn advance(&mut self, dt_s: f64) {
        if self.stalled && self.table[ALARM_SHUTDOWN] & ErrorBits::OVERLOAD != 0 {
            self.table[TORQUE_LIMIT..TORQUE_LIMIT + 2].fill(0);
        }
        let goal = f64::from(self.word(GOAL_POSITION));
        let load = match (self.stalled, goal < self.present) {
            (false, _) => 0,
            (true, false) => self.word(TORQUE_LIMIT),
            (true, true) => self.word(TORQUE_LIMIT) | LOAD_CW,
        };
        self.table[PRESENT_LOAD..PRESENT_LOAD + 2].copy_from_slice(&load.to_le_bytes());
        if self.stalled || self.word(TORQUE_LIMIT) == 0 {
            return;
        }
        let speed = match self.word(MOVING_SPEED) & 0x3FF {
            0 => 1027.0,
            s => f64::from(s),
        };
        let step = speed * UNITS_PER_S_PER_SPEED * dt_s;
        self.present = if (goal - self.present).abs() <= step {
            goal
        } else {
            self.present + step.copysign(goal - self.present)
        };
        let p = self.present.round() as u16;
        self.table[PRESENT_POSITION..PRESENT_POSITION + 2].copy_from_slice(&p.to_le_bytes());
    }
}

#[derive(Clone, Debug, PartialEq)]
pub enum Event {
    Read { id: u8, address: u8, count: u8 },
    Write { id: u8, address: u8, data: Vec<u8> },
    SyncWrite { packet: Vec<u8> },
    Other { id: u8, instruction: u8 },
    BadInstructionChecksum,
}

/// What the bus saw, with the bytes each exchange put on the wire both ways.
pub struct Logged {
    pub event: Event,
    pub wire_bytes: u64,
    pub replied: bool,
}

pub struct BusState {
    pub servos: Vec<Servo>,
    pub log: Vec<Logged>,
}

impl BusState {
    pub fn servo(&mut self, id: u8) -> Option<&mut Servo> {
        self.servos.iter_mut().find(|s| s.table[0x03] == id)
    }
}

pub struct SimBus {
    state: Arc<Mutex<BusState>>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

enum Frame {
    Instruction { id: u8, instruction: u8, params: Vec<u8>, raw: Vec<u8> },
    Corrupt { id: u8 },
}

/// The manual's packet rule: FF FF ID LEN INSTR P.. CHK, LEN = params + 2,
/// CHK = !(ID + LEN + INSTR + P..). Drops garbage before a header.
fn take_frame(buf: &mut Vec<u8>) -> Option<Frame> {
    loop {
        let start = buf.windows(2).position(|w| w == [0xFF, 0xFF])?;
        buf.drain(..start);
        if buf.len() < 4 {
            return None;
        }
        if buf[2] == 0xFF {
            buf.remove(0);
            continue;
        }
        let len = buf[3] as usize;
        if len < 2 {
            buf.drain(..2);
            continue;
        }
        if buf.len() < 4 + len {
            return None;
        }
        let raw: Vec<u8> = buf.drain(..4 + len).collect();
        let sum: u32 = raw[2..3 + len].iter().map(|&b| u32::from(b)).sum();
        let id = raw[2];
        if (!sum & 0xFF) as u8 != raw[3 + len] {
            return Some(Frame::Corrupt { id });
        }
        return Some(Frame::Instruction { id, instruction: raw[4], params: raw[5..3 + len].to_vec(), raw });
    }
}

fn status_packet(id: u8, error: u8, params: &[u8]) -> Vec<u8> {
    let mut p = vec![0xFF, 0xFF, id, params.len() as u8 + 2, error];
    p.extend_from_slice(params);
    let sum: u32 = p[2..].iter().map(|&b| u32::from(b)).sum();
    p.push(!sum as u8);
    p
}

/// A status packet with its last parameter cut off (its length and checksum made good).
fn truncated(mut packet: Vec<u8>) -> Vec<u8> {
    if packet.len() > 6 {
        packet.remove(packet.len() - 2);
        packet[3] -= 1;
        let sum: u32 = packet[2..packet.len() - 1].iter().map(|&b| u32::from(b)).sum();
        *packet.last_mut().unwrap() = !sum as u8;
    }
    packet
}

/// A status packet with its error byte replaced.
fn with_error(mut packet: Vec<u8>, bits: u8) -> Vec<u8> {
    packet[4] = bits;
    let sum: u32 = packet[2..packet.len() - 1].iter().map(|&b| u32::from(b)).sum();
    *packet.last_mut().unwrap() = !sum as u8;
    packet
}

impl BusState {
    /// Executes one frame; returns the answer to put on the wire, if any.
    fn execute(&mut self, frame: Frame) -> Option<Vec<u8>> {
        let (id, instruction, params, raw) = match frame {
            Frame::Corrupt { id } => {
                self.log.push(Logged { event: Event::BadInstructionChecksum, wire_bytes: 0, replied: false });
                // The AX-12 answers a bad instruction checksum with error bit 4.
                return self.servo(id).map(|_| status_packet(id, ErrorBits::CHECKSUM, &[]));
            }
            Frame::Instruction { id, instruction, params, raw } => (id, instruction, params, raw),
        };
        let (event, reply) = match (instruction, id) {
            (0x83, 0xFE) if params.len() >= 2 => {
                let (address, n) = (params[0] as usize, params[1] as usize);
                for chunk in params[2..].chunks(n + 1).filter(|c| c.len() == n + 1) {
                    if let Some(servo) = self.servo(chunk[0]) {
                        servo.table[address..address + n].copy_from_slice(&chunk[1..]);
                    }
                }
                (Event::SyncWrite { packet: raw.clone() }, None)
            }
            (0x02, _) if params.len() == 2 => {
                let (address, count) = (params[0], params[1]);
                let event = Event::Read { id, address, count };
                let reply = self.servo(id).map(|servo| {
                    let data = &servo.table[address as usize..address as usize + count as usize];
                    status_packet(id, servo.error(), data)
                });
                (event, reply)
            }
            (0x03, _) if !params.is_empty() => {
                let (address, data) = (params[0], params[1..].to_vec());
                let reply = self.servo(id).map(|servo| {
                    let at = address as usize..address as usize + data.len();
                    match (servo.fault, servo.table.get_mut(at)) {
                        (Some(Fault::RefusesWrites(_) | Fault::IgnoresWrites), _) => {}
                        (_, Some(cells)) => cells.copy_from_slice(&data),
                        (_, None) => return status_packet(id, servo.error() | ErrorBits::RANGE, &[]),
                    }
                    status_packet(id, servo.error(), &[])
                });
                (Event::Write { id, address, data }, reply)
            }
            (0x01, _) => (
                Event::Other { id, instruction },
                self.servo(id).map(|servo| status_packet(id, servo.error(), &[])),
            ),
            _ => (Event::Other { id, instruction }, None),
        };
        let fault = self.servo(id).and_then(|s| s.fault);
        let reply = match (reply, fault) {
            (_, Some(Fault::Silent)) | (None, _) => None,
            (Some(r), Some(Fault::RefusesWrites(bits))) if instruction == 0x03 => Some(with_error(r, bits)),
            (r, Some(Fault::RefusesWrites(_) | Fault::IgnoresWrites)) => r,
            (Some(mut r), Some(Fault::CorruptChecksum)) => {
                *r.last_mut().unwrap() ^= 0x5A;
                Some(r)
            }
            (Some(r), Some(Fault::ErrorByte(bits))) => Some(with_error(r, bits)),
            (Some(r), Some(Fault::Truncated)) if instruction == 0x02 => Some(truncated(r)),
            (r, Some(Fault::Truncated)) => r,
            (Some(r), Some(Fault::GarbageFirst)) => {
                let mut g = vec![0x00, 0xFF, 0x13, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0x03, 0x02, 0x00, 0x00];
                g.extend_from_slice(&r);
                Some(g)
            }
            (r, None) => r,
        };
        let wire_bytes = (raw.len() + reply.as_ref().map_or(0, Vec::len)) as u64;
        self.log.push(Logged { event, wire_bytes, replied: reply.is_some() });
        reply
    }
}

fn wait_readable(fd: &OwnedFd, timeout_ms: i32) -> bool {
    let mut pfd = libc::pollfd { fd: fd.as_raw_fd(), events: libc::POLLIN, revents: 0 };
    // SAFETY: one valid pollfd.
    unsafe { libc::poll(&mut pfd, 1, timeout_ms) > 0 && pfd.revents & libc::POLLIN != 0 }
}

impl SimBus {
    /// Servos 1..=16 at distinct resting positions, on the master side of `master`.
    fn start(master: OwnedFd) -> Self {
        let servos = (1..=SERVOS as u8).map(|id| Servo::new(id, 300 + 20 * u16::from(id))).collect();
        let state = Arc::new(Mutex::new(BusState { servos, log: Vec::new() }));
        let stop = Arc::new(AtomicBool::new(false));
        let (st, sp) = (Arc::clone(&state), Arc::clone(&stop));
        let thread = std::thread::spawn(move || {
            let mut buf = Vec::new();
            let mut last = Instant::now();
            while !sp.load(Ordering::Relaxed) {
                if !wait_readable(&master, 5) {
                    // Nothing, or the client side is closed (EIO until it reopens).
                    std::thread::sleep(Duration::from_millis(1));
                    continue;
                }
                let mut chunk = [0u8; 512];
                // SAFETY: valid fd and buffer.
                let n = unsafe { libc::read(master.as_raw_fd(), chunk.as_mut_ptr().cast(), chunk.len()) };
                if n <= 0 {
                    std::thread::sleep(Duration::from_millis(1));
                    continue;
                }
                buf.extend_from_slice(&chunk[..n as usize]);
                while let Some(frame) = take_frame(&mut buf) {
                    let request_len = match &frame {
                        Frame::Instruction { raw, .. } => raw.len() as u64,
                        Frame::Corrupt { .. } => 0,
                    };
                    let reply = {
                        let mut s = st.lock().unwrap();
                        let now = Instant::now();
                        let dt = (now - last).as_secs_f64();
                        last = now;
                        s.servos.iter_mut().for_each(|servo| servo.advance(dt));
                        s.execute(frame)
                    };
                    // The request's own time on the wire, then the servo's return delay and
                    // its answer's.
                    let mut us = request_len * BYTE_US;
                    if let Some(r) = &reply {
                        us += RETURN_DELAY_US + r.len() as u64 * BYTE_US;
                    }
                    std::thread::sleep(Duration::from_micros(us));
                    if let Some(r) = reply {
                        // SAFETY: valid fd and buffer.
                        let _ = unsafe { libc::write(master.as_raw_fd(), r.as_ptr().cast(), r.len()) };
                    }
                }
            }
            // Dropping `master` hangs up the line: the device vanishes.
        });
        Self { state, stop, thread: Some(thread) }
    }

    pub fn with<T>(&self, f: impl FnOnce(&mut BusState) -> T) -> T {
        f(&mut self.state.lock().unwrap())
    }

    pub fn fault(&self, id: u8, fault: Option<Fault>) {
        self.with(|s| s.servo(id).unwrap().fault = fault);
    }

    pub fn stall(&self, id: u8, stalled: bool) {
        self.with(|s| s.servo(id).unwrap().stalled = stalled);
    }

    /// Closes the bus side of the line.
    pub fn vanish(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            t.join().unwrap();
        }
    }
}

impl Drop for SimBus {
    fn drop(&mut self) {
        self.vanish();
    }
}

/// A pty pair: the simulated bus on the master, the client's path to the slave.
pub fn line() -> (SimBus, String, OwnedFd) {
    let (mut master, mut slave) = (-1, -1);
    // SAFETY: out-pointers to two ints; no name buffer, default termios and size.
    let rc = unsafe {
        libc::openpty(&mut master, &mut slave, std::ptr::null_mut(), std::ptr::null(), std::ptr::null())
    };
    assert_eq!(rc, 0, "openpty: {}", std::io::Error::last_os_error());
    // SAFETY: fresh fds owned from here on.
    let (master, slave) = unsafe { (OwnedFd::from_raw_fd(master), OwnedFd::from_raw_fd(slave)) };
    let path = std::fs::read_link(format!("/proc/self/fd/{}", slave.as_raw_fd())).unwrap();
    // The slave stays open until the test ends, so the line has no hang-up of its own.
    (SimBus::start(master), path.to_str().unwrap().to_string(), slave)
}
