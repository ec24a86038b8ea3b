//! A simulated CiA 402 drive and a simulated bus of them, to test the protocol layer
//! without hardware, tick by tick on virtual time.
//!
//! Written from CiA 301 / CiA 402 apart from the controller's side: it shares only
//! [`CanFrame`] and [`FrameTransport`]. It has its own object dictionary (the objects
//! the setup touches, with their sizes and access), enforces the remapping rules of
//! CiA 301 (PDO off, count 0, entries, count, PDO on), packs and unpacks its PDOs from
//! its own mapping objects, runs its own state machine on the controlword bits, follows
//! its targets at each SYNC (reaching the target of the last SYNC by the next one),
//! produces heartbeats, consumes the controller's (0x1016), watches RPDO deadlines
//! (0x1400 sub 5) and on either loss acts as 0x6007 says. Faults can be injected: lost
//! TPDOs, silence (disconnected: neither hears nor is heard), an EMCY with Fault, an SDO
//! abort. Drives do not hear each other's frames (nothing here depends on that).

use std::collections::{BTreeMap, VecDeque};
use std::vec::Vec;

use super::frame::{CanFrame, FrameTransport};

/// The simulated drive's power state (CiA 402 names).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SimState {
    /// Not ready to switch on.
    NotReadyToSwitchOn,
    /// Switch on disabled.
    SwitchOnDisabled,
    /// Ready to switch on.
    ReadyToSwitchOn,
    /// Switched on.
    SwitchedOn,
    /// Operation enabled.
    OperationEnabled,
    /// Quick stop active.
    QuickStopActive,
    /// Fault reaction active.
    FaultReactionActive,
    /// Fault.
    Fault,
}

impl SimState {
    /// The statusword this drive sends in the state: bits 0–6 by CiA 402 Table 30 with
    /// voltage enabled (bit 4), plus remote (bit 9).
    pub fn statusword(self) -> u16 {
        let bits: u16 = match self {
            Self::NotReadyToSwitchOn => 0b000_0000,
            Self::SwitchOnDisabled => 0b101_0000,
            Self::ReadyToSwitchOn => 0b011_0001,
            Self::SwitchedOn => 0b011_0011,
            Self::OperationEnabled => 0b011_0111,
            Self::QuickStopActive => 0b001_0111,
            Self::FaultReactionActive => 0b001_1111,
            Self::Fault => 0b001_1000,
        };
        bits | 1 << 9
    }
}

/// The simulated drive's NMT state.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SimNmt {
    /// Pre-operational: SDO, no PDO.
    PreOperational,
    /// Operational.
    Operational,
    /// Stopped: NMT and heartbeat only.
    Stopped,
}

/// Why the drive took its abort-connection action (0x6007).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AbortCause {
    /// The controller's heartbeat timed out (0x1016).
    HeartbeatConsumer,
    /// An RPDO missed its deadline (0x1400 sub 5).
    RpdoDeadline,
    /// An NMT command took the drive out of Operational while enabled.
    NmtLeftOperational,
}

/// Something the drive did, for tests to check.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SimEvent {
    /// It entered this power state.
    State(SimState),
    /// It entered this NMT state.
    Nmt(SimNmt),
    /// The abort-connection event happened.
    ConnectionAbort(AbortCause),
    /// It sent an EMCY with this code.
    Emergency(u16),
}

#[derive(Clone, Copy, Debug)]
struct Entry {
    value: u32,
    size: u8,
    writable: bool,
}

/// Objects a PDO may carry, by direction, with their size in bytes.
const RX_MAPPABLE: [(u16, u8); 3] = [(0x6040, 2), (0x607A, 4), (0x60B1, 4)];
const TX_MAPPABLE: [(u16, u8); 4] = [(0x6041, 2), (0x6064, 4), (0x606C, 4), (0x6061, 1)];

/// Frames a drive holds between two collections by its bus, and events it keeps (the
/// newest): reserved at power-up, so that no SYNC or PDO allocates (docs/rt-host.md: the
/// dry run's tick runs the drives on its own thread).
const OUT_CAPACITY: usize = 64;
const LOG_KEPT: usize = 1024;

/// One simulated CiA 402 drive.
#[derive(Clone, Debug)]
pub struct SimDrive {
    node: u8,
    od: BTreeMap<(u16, u8), Entry>,
    nmt: SimNmt,
    state: SimState,
    /// Counts and counts/s.
    position: f64,
    velocity: f64,
    /// The target taken at the last SYNC, to be reached by the next one.
    setpoint: Option<f64>,
    latched: [Option<([u8; 8], usize)>; 4],
    rpdo_seen_us: [Option<u64>; 4],
    rpdo_expired: [bool; 4],
    heartbeat_seen_us: Option<u64>,
    heartbeat_expired: bool,
    last_heartbeat_us: u64,
    time_us: u64,
    syncs: u32,
    last_controlword: u16,
    max_speed: f64,
    drop_tpdos: u32,
    silent: bool,
    sdo_failure: Option<(u16, u8, u32)>,
    out: Vec<CanFrame>,
    log: Vec<(u64, SimEvent)>,
}

impl SimDrive {
    /// A drive with node id `node` at position `counts`, just powered up: it sends its
    /// boot-up message and sits in Pre-operational, Switch on disabled, with vendor
    /// defaults (mode 0, TPDO1 statusword only, TPDO3 position, no heartbeats).
    pub fn new(node: u8, counts: f64) -> Self {
        let mut d = Self {
            node: node & 0x7F,
            od: BTreeMap::new(),
            nmt: SimNmt::PreOperational,
            state: SimState::NotReadyToSwitchOn,
            position: counts,
            velocity: 0.0,
            setpoint: None,
            latched: [None; 4],
            rpdo_seen_us: [None; 4],
            rpdo_expired: [false; 4],
            heartbeat_seen_us: None,
            heartbeat_expired: false,
            last_heartbeat_us: 0,
            time_us: 0,
            syncs: 0,
            last_controlword: 0,
            max_speed: 5.0e6,
            drop_tpdos: 0,
            silent: false,
            sdo_failure: None,
            out: Vec::with_capacity(OUT_CAPACITY),
            log: Vec::with_capacity(LOG_KEPT),
        };
        d.defaults();
        d.transmit(0x700 + u16::from(d.node), &[0x00]);
        d.set_state(SimState::SwitchOnDisabled);
        d
    }

    fn defaults(&mut self) {
        let n = u32::from(self.node);
        let mut put = |index: u16, sub: u8, value: u32, size: u8, writable: bool| {
            self.od.insert((index, sub), Entry { value, size, writable });
        };
        // Device type: CiA 402, servo drive.
        put(0x1000, 0, 0x0002_0192, 4, false);
        put(0x1001, 0, 0, 1, false);
        put(0x1006, 0, 0, 4, true);
        put(0x1016, 0, 1, 1, false);
        put(0x1016, 1, 0, 4, true);
        put(0x1017, 0, 0, 2, true);
        for k in 0..4u16 {
            let valid = if k == 0 { 0 } else { 0x8000_0000 };
            put(0x1400 + k, 0, 5, 1, false);
            put(0x1400 + k, 1, valid | (0x200 + 0x100 * u32::from(k) + n), 4, true);
            put(0x1400 + k, 2, 255, 1, true);
            put(0x1400 + k, 5, 0, 2, true);
            put(0x1600 + k, 0, 0, 1, true);
            // Vendor default TPDOs 1 and 3 are on.
            let tx_valid = if k == 0 || k == 2 { 0 } else { 0x8000_0000 };
            put(0x1800 + k, 0, 5, 1, false);
            put(0x1800 + k, 1, tx_valid | (0x180 + 0x100 * u32::from(k) + n), 4, true);
            put(0x1800 + k, 2, 1, 1, true);
            put(0x1A00 + k, 0, 0, 1, true);
            for s in 1..=8 {
                put(0x1600 + k, s, 0, 4, true);
                put(0x1A00 + k, s, 0, 4, true);
            }
        }
        put(0x1600, 0, 1, 1, true);
        put(0x1600, 1, 0x6040_0010, 4, true);
        put(0x1A00, 0, 1, 1, true);
        put(0x1A00, 1, 0x6041_0010, 4, true);
        put(0x1A02, 0, 1, 1, true);
        put(0x1A02, 1, 0x6064_0020, 4, true);
        put(0x6007, 0, 1, 2, true);
        put(0x603F, 0, 0, 2, false);
        put(0x6040, 0, 0, 2, true);
        put(0x6041, 0, 0, 2, false);
        put(0x6060, 0, 0, 1, true);
        put(0x6061, 0, 0, 1, false);
        put(0x6064, 0, 0, 4, false);
        put(0x606C, 0, 0, 4, false);
        put(0x607A, 0, 0, 4, true);
        put(0x6085, 0, 2_000_000, 4, true);
        put(0x60B1, 0, 0, 4, true);
        put(0x60C2, 0, 2, 1, false);
        put(0x60C2, 1, 1, 1, true);
        put(0x60C2, 2, 0xFD, 1, true);
    }

    /// Its node id.
    pub fn node(&self) -> u8 {
        self.node
    }

    /// Its power state.
    pub fn state(&self) -> SimState {
        self.state
    }

    /// Its NMT state.
    pub fn nmt(&self) -> SimNmt {
        self.nmt
    }

    /// Its position, counts (the truth, not what it last sent).
    pub fn position(&self) -> f64 {
        self.position
    }

    /// Its velocity, counts/s.
    pub fn velocity(&self) -> f64 {
        self.velocity
    }

    /// The raw value of object `index:sub`, if it has one.
    pub fn object(&self, index: u16, sub: u8) -> Option<u32> {
        self.od.get(&(index, sub)).map(|e| e.value)
    }

    /// What it did, with the time (µs of its clock): the newest 1024 events.
    pub fn log(&self) -> &[(u64, SimEvent)] {
        &self.log
    }

    /// Its clock, µs since power-up.
    pub fn time_us(&self) -> u64 {
        self.time_us
    }

    /// The next `n` TPDOs it sends are lost.
    pub fn drop_next_tpdos(&mut self, n: u32) {
        self.drop_tpdos = n;
    }

    /// Disconnects it (or reconnects): it neither hears nor is heard, but runs on.
    pub fn set_silent(&mut self, silent: bool) {
        self.silent = silent;
    }

    /// Every SDO access to `index:sub` is aborted with `code`.
    pub fn fail_sdo(&mut self, index: u16, sub: u8, code: u32) {
        self.sdo_failure = Some((index, sub, code));
    }

    /// An internal fault with error code `code` (e.g. 0x2310, over-current): EMCY, fault
    /// reaction (braking), then Fault, until a fault reset.
    pub fn inject_fault(&mut self, code: u16) {
        self.fault(code);
    }

    /// Handles one frame from the bus.
    pub fn handle(&mut self, frame: &CanFrame) {
        if self.silent {
            return;
        }
        let id = frame.id();
        let data = frame.data();
        let own = u16::from(self.node);
        match id {
            0x000 => {
                if let [command, target] = *data
                    && (target == 0 || u16::from(target) == own)
                {
                    self.nmt_command(command);
                }
            }
            0x080 if data.len() <= 1 => self.on_sync(),
            0x700..=0x77F => self.on_heartbeat((id & 0x7F) as u8),
            _ if id == 0x600 + own => self.on_sdo(data),
            _ => self.on_pdo(id, data),
        }
    }

    /// Lets `dt_us` pass: heartbeat production, the consumer and deadline timers, the
    /// braking of a quick stop or fault reaction.
    pub fn advance(&mut self, dt_us: u64) {
        self.time_us = self.time_us.saturating_add(dt_us);
        let now = self.time_us;
        let period_us = u64::from(self.value(0x1017, 0)) * 1000;
        if period_us > 0 && now.saturating_sub(self.last_heartbeat_us) >= period_us {
            self.last_heartbeat_us = now;
            let state = match self.nmt {
                SimNmt::PreOperational => 0x7F,
                SimNmt::Operational => 0x05,
                SimNmt::Stopped => 0x04,
            };
            self.transmit(0x700 + u16::from(self.node), &[state]);
        }
        let consumer = self.value(0x1016, 1);
        let timeout_us = u64::from(consumer & 0xFFFF) * 1000;
        if let Some(seen) = self.heartbeat_seen_us
            && timeout_us > 0
            && !self.heartbeat_expired
            && now.saturating_sub(seen) > timeout_us
        {
            self.heartbeat_expired = true;
            self.emergency(0x8130);
            self.abort_connection(AbortCause::HeartbeatConsumer);
        }
        for k in 0..4u16 {
            let deadline_us = u64::from(self.value(0x1400 + k, 5)) * 1000;
            let i = usize::from(k);
            let valid = self.value(0x1400 + k, 1) & 0x8000_0000 == 0;
            let seen = self.rpdo_seen_us.get(i).copied().flatten();
            let expired = self.rpdo_expired.get(i).copied().unwrap_or(true);
            if let Some(seen) = seen
                && valid
                && deadline_us > 0
                && !expired
                && now.saturating_sub(seen) > deadline_us
            {
                if let Some(e) = self.rpdo_expired.get_mut(i) {
                    *e = true;
                }
                self.emergency(0x8250);
                self.abort_connection(AbortCause::RpdoDeadline);
            }
        }
        if matches!(self.state, SimState::QuickStopActive | SimState::FaultReactionActive) {
            self.brake(dt_us as f64 * 1e-6);
        }
    }

    /// Moves the frames it sent since the last call to the end of `queue`.
    fn drain_output(&mut self, queue: &mut VecDeque<CanFrame>) {
        queue.extend(self.out.drain(..));
    }

    fn record(&mut self, event: SimEvent) {
        if self.log.len() == LOG_KEPT {
            self.log.remove(0);
        }
        self.log.push((self.time_us, event));
    }

    fn value(&self, index: u16, sub: u8) -> u32 {
        self.object(index, sub).unwrap_or(0)
    }

    fn store(&mut self, index: u16, sub: u8, value: u32) {
        if let Some(e) = self.od.get_mut(&(index, sub)) {
            e.value = value;
        }
    }

    fn transmit(&mut self, id: u16, data: &[u8]) {
        if !self.silent
            && let Some(f) = CanFrame::new(id, data)
        {
            self.out.push(f);
        }
    }

    fn set_state(&mut self, s: SimState) {
        if s != self.state {
            self.state = s;
            self.record(SimEvent::State(s));
        }
        self.store(0x6041, 0, u32::from(s.statusword()));
    }

    fn emergency(&mut self, code: u16) {
        // Error register: generic, plus current (bit 1) or communication (bit 4).
        let register = 0x01
            | if code >> 12 == 2 { 0x02 } else { 0 }
            | if code >> 8 == 0x81 || code >> 8 == 0x82 { 0x10 } else { 0 };
        let [c0, c1] = code.to_le_bytes();
        self.transmit(0x080 + u16::from(self.node), &[c0, c1, register, 0, 0, 0, 0, 0]);
        self.store(0x1001, 0, u32::from(register));
        self.record(SimEvent::Emergency(code));
    }

    fn fault(&mut self, code: u16) {
        self.emergency(code);
        self.store(0x603F, 0, u32::from(code));
        if !matches!(self.state, SimState::Fault) {
            self.set_state(SimState::FaultReactionActive);
        }
    }

    fn abort_connection(&mut self, cause: AbortCause) {
        self.record(SimEvent::ConnectionAbort(cause));
        match self.value(0x6007, 0) as u16 as i16 {
            0 => {}
            2 => {
                self.velocity = 0.0;
                self.set_state(SimState::SwitchOnDisabled);
            }
            3 => match self.state {
                SimState::OperationEnabled => self.set_state(SimState::QuickStopActive),
                SimState::ReadyToSwitchOn | SimState::SwitchedOn => {
                    self.set_state(SimState::SwitchOnDisabled)
                }
                _ => {}
            },
            _ => self.fault(0x8100),
        }
    }

    /// The quick-stop ramp (0x6085, counts/s²) for `dt` s; at rest the state moves on.
    fn brake(&mut self, dt: f64) {
        let decel = f64::from(self.value(0x6085, 0)).max(1.0);
        let v0 = self.velocity;
        let dv = decel * dt;
        let v1 = if v0.abs() <= dv { 0.0 } else { v0 - dv * v0.signum() };
        self.position += 0.5 * (v0 + v1) * dt;
        self.velocity = v1;
        if v1 == 0.0 {
            self.setpoint = None;
            match self.state {
                SimState::QuickStopActive => self.set_state(SimState::SwitchOnDisabled),
                SimState::FaultReactionActive => self.set_state(SimState::Fault),
                _ => {}
            }
        }
    }

    fn nmt_command(&mut self, command: u8) {
        let next = match command {
            0x01 => SimNmt::Operational,
            0x02 => SimNmt::Stopped,
            0x80 => SimNmt::PreOperational,
            0x81 | 0x82 => {
                // Reset: defaults back, boot-up again (the position is physics, it stays).
                self.od.clear();
                self.defaults();
                self.heartbeat_seen_us = None;
                self.rpdo_seen_us = [None; 4];
                self.nmt = SimNmt::PreOperational;
                self.record(SimEvent::Nmt(SimNmt::PreOperational));
                self.set_state(SimState::SwitchOnDisabled);
                self.transmit(0x700 + u16::from(self.node), &[0x00]);
                return;
            }
            _ => return,
        };
        if next != SimNmt::Operational && self.state == SimState::OperationEnabled {
            self.abort_connection(AbortCause::NmtLeftOperational);
        }
        if next != self.nmt {
            self.nmt = next;
            self.record(SimEvent::Nmt(next));
        }
    }

    fn on_heartbeat(&mut self, from: u8) {
        let watched = ((self.value(0x1016, 1) >> 16) & 0x7F) as u8;
        if watched != 0 && from == watched {
            self.heartbeat_seen_us = Some(self.time_us);
            self.heartbeat_expired = false;
        }
    }

    fn on_sdo(&mut self, data: &[u8]) {
        let [command, i0, i1, sub, v0, v1, v2, v3] = *data else { return };
        if self.nmt == SimNmt::Stopped {
            return;
        }
        let index = u16::from_le_bytes([i0, i1]);
        let value = u32::from_le_bytes([v0, v1, v2, v3]);
        let result = match (command >> 5, self.sdo_failure) {
            (4, _) => return,
            (_, Some((fi, fs, code))) if fi == index && fs == sub => Err(code),
            // Download, expedited only (segmented: command specifier not supported).
            (1, _) if command & 0x02 != 0 => {
                let size = if command & 0x01 != 0 { 4 - ((command >> 2) & 0x03) } else { 4 };
                let mask = if size >= 4 { u32::MAX } else { (1u32 << (8 * u32::from(size))) - 1 };
                self.sdo_write(index, sub, value & mask, size).map(|()| [0x60, i0, i1, sub, 0, 0, 0, 0])
            }
            (2, _) => self.sdo_read(index, sub).map(|(v, size)| {
                let [b0, b1, b2, b3] = v.to_le_bytes();
                [0x43 | ((4 - size.clamp(1, 4)) << 2), i0, i1, sub, b0, b1, b2, b3]
            }),
            _ => Err(0x0504_0001),
        };
        let reply = match result {
            Ok(r) => r,
            Err(code) => {
                let [c0, c1, c2, c3] = code.to_le_bytes();
                [0x80, i0, i1, sub, c0, c1, c2, c3]
            }
        };
        self.transmit(0x580 + u16::from(self.node), &reply);
    }

    fn sdo_read(&self, index: u16, sub: u8) -> Result<(u32, u8), u32> {
        match self.od.get(&(index, sub)) {
            Some(e) => Ok((e.value, e.size)),
            None if self.od.contains_key(&(index, 0)) => Err(0x0609_0011),
            None => Err(0x0602_0000),
        }
    }

    fn sdo_write(&mut self, index: u16, sub: u8, value: u32, size: u8) -> Result<(), u32> {
        let entry = match self.od.get(&(index, sub)) {
            Some(e) => *e,
            None if self.od.contains_key(&(index, 0)) => return Err(0x0609_0011),
            None => return Err(0x0602_0000),
        };
        if !entry.writable {
            return Err(0x0601_0002);
        }
        if entry.size != size {
            return Err(0x0607_0010);
        }
        match index {
            0x1400..=0x1403 | 0x1800..=0x1803 if sub == 1 => {
                let current = entry.value;
                let both_valid = current & 0x8000_0000 == 0 && value & 0x8000_0000 == 0;
                if both_valid && current & 0x7FF != value & 0x7FF {
                    return Err(0x0609_0030);
                }
            }
            0x1400..=0x1403 | 0x1800..=0x1803 if sub == 2 && !(value <= 240 || value >= 254) => {
                return Err(0x0609_0030);
            }
            0x1600..=0x1603 | 0x1A00..=0x1A03 => self.check_mapping(index, sub, value)?,
            // CSP is the only mode this drive has.
            0x6060 if value != 8 => return Err(0x0609_0030),
            0x60C2 if sub == 2 && !(-6..=0).contains(&(value as u8 as i8)) => return Err(0x0609_0030),
            0x6007 if !(-1..=3).contains(&(value as u16 as i16)) => return Err(0x0609_0030),
            _ => {}
        }
        self.store(index, sub, value);
        if index == 0x6060 {
            self.store(0x6061, 0, value);
        }
        Ok(())
    }

    /// CiA 301 §7.5.2.36: a mapping changes only with its PDO off and its count at 0;
    /// entries must be mappable in that direction; the count may not exceed 64 bits.
    fn check_mapping(&self, index: u16, sub: u8, value: u32) -> Result<(), u32> {
        let rx = index < 0x1A00;
        let comm = if rx { index - 0x1600 + 0x1400 } else { index - 0x1A00 + 0x1800 };
        if self.value(comm, 1) & 0x8000_0000 == 0 {
            return Err(0x0800_0022);
        }
        let table: &[(u16, u8)] = if rx { &RX_MAPPABLE } else { &TX_MAPPABLE };
        let mappable = |e: u32| {
            let (i, s, bits) = ((e >> 16) as u16, (e >> 8) as u8, e as u8);
            s == 0 && table.iter().any(|(ti, size)| *ti == i && u32::from(*size) * 8 == u32::from(bits))
        };
        if sub == 0 {
            if value > 8 {
                return Err(0x0604_0042);
            }
            let mut bits = 0;
            for s in 1..=value as u8 {
                let e = self.value(index, s);
                if !mappable(e) {
                    return Err(0x0604_0041);
                }
                bits += e & 0xFF;
            }
            if bits > 64 {
                return Err(0x0604_0042);
            }
        } else {
            if self.value(index, 0) != 0 {
                return Err(0x0604_0043);
            }
            if !mappable(value) {
                return Err(0x0604_0041);
            }
        }
        Ok(())
    }

    /// The mapped objects of a mapping record: (index, sub, bytes), at most 8.
    fn mapping(&self, index: u16) -> impl Iterator<Item = (u16, u8, usize)> + use<> {
        let count = self.value(index, 0).min(8) as usize;
        let mut entries = [(0u16, 0u8, 0usize); 8];
        for (s, m) in (1u8..).zip(entries.iter_mut().take(count)) {
            let e = self.value(index, s);
            *m = ((e >> 16) as u16, (e >> 8) as u8, usize::from(e as u8 / 8));
        }
        entries.into_iter().take(count)
    }

    fn on_pdo(&mut self, id: u16, data: &[u8]) {
        if self.nmt != SimNmt::Operational {
            return;
        }
        for k in 0..4u16 {
            let cob = self.value(0x1400 + k, 1);
            if cob & 0x8000_0000 != 0 || (cob & 0x7FF) as u16 != id {
                continue;
            }
            let needed: usize = self.mapping(0x1600 + k).map(|m| m.2).sum();
            if data.len() < needed {
                // PDO not processed due to length error.
                self.emergency(0x8210);
                return;
            }
            let i = usize::from(k);
            if let Some(s) = self.rpdo_seen_us.get_mut(i) {
                *s = Some(self.time_us);
            }
            if let Some(e) = self.rpdo_expired.get_mut(i) {
                *e = false;
            }
            let mut bytes = [0u8; 8];
            for (b, d) in bytes.iter_mut().zip(data) {
                *b = *d;
            }
            if self.value(0x1400 + k, 2) <= 240 {
                // Synchronous: takes effect at the next SYNC.
                if let Some(l) = self.latched.get_mut(i) {
                    *l = Some((bytes, data.len()));
                }
            } else {
                self.unpack(0x1600 + k, &bytes);
            }
            return;
        }
    }

    fn unpack(&mut self, mapping: u16, bytes: &[u8; 8]) {
        let mut at = 0usize;
        for (index, sub, n) in self.mapping(mapping) {
            let mut v = [0u8; 4];
            for (dst, src) in v.iter_mut().zip(bytes.iter().skip(at).take(n)) {
                *dst = *src;
            }
            self.store(index, sub, u32::from_le_bytes(v));
            at += n;
        }
    }

    /// The PDO's bytes and their count (remapping keeps a PDO within 64 bits).
    fn pack(&self, mapping: u16) -> ([u8; 8], usize) {
        let mut out = [0u8; 8];
        let mut at = 0usize;
        for (index, sub, n) in self.mapping(mapping) {
            for (dst, src) in out.iter_mut().skip(at).zip(self.value(index, sub).to_le_bytes().iter().take(n))
            {
                *dst = *src;
                at += 1;
            }
        }
        (out, at)
    }

    fn interpolation_period_s(&self) -> f64 {
        let value = f64::from(self.value(0x60C2, 1) as u8);
        let exponent = i32::from(self.value(0x60C2, 2) as u8 as i8);
        value * 10f64.powi(exponent)
    }

    fn on_sync(&mut self) {
        if self.nmt != SimNmt::Operational {
            return;
        }
        for k in 0..4u16 {
            if let Some((bytes, _)) = self.latched.get_mut(usize::from(k)).and_then(Option::take) {
                self.unpack(0x1600 + k, &bytes);
            }
        }
        // The interval that ends now: the drive was following if it was enabled.
        let t = self.interpolation_period_s().max(1e-4);
        if self.state == SimState::OperationEnabled
            && let Some(target) = self.setpoint
        {
            let step = (target - self.position).clamp(-self.max_speed * t, self.max_speed * t);
            self.position += step;
            self.velocity = step / t;
        } else if !matches!(self.state, SimState::QuickStopActive | SimState::FaultReactionActive) {
            self.velocity = 0.0;
        }
        let controlword = self.value(0x6040, 0) as u16;
        self.power_state_machine(controlword);
        self.setpoint =
            (self.state == SimState::OperationEnabled).then(|| f64::from(self.value(0x607A, 0) as i32));
        self.store(0x6064, 0, (self.position.round() as i32) as u32);
        self.store(0x606C, 0, (self.velocity.round() as i32) as u32);
        self.syncs = self.syncs.wrapping_add(1);
        for k in 0..4u16 {
            let cob = self.value(0x1800 + k, 1);
            let every = self.value(0x1800 + k, 2);
            if cob & 0x8000_0000 != 0 || every == 0 || every > 240 || !self.syncs.is_multiple_of(every) {
                continue;
            }
            let (data, len) = self.pack(0x1A00 + k);
            if self.drop_tpdos > 0 {
                self.drop_tpdos -= 1;
                continue;
            }
            self.transmit((cob & 0x7FF) as u16, data.get(..len).unwrap_or(&data));
        }
    }

    /// CiA 402 Table 28 on the controlword bits (7, 3, 2, 1, 0).
    fn power_state_machine(&mut self, cw: u16) {
        use SimState as S;
        let rising_reset = cw & 0x80 != 0 && self.last_controlword & 0x80 == 0;
        self.last_controlword = cw;
        let disable_voltage = cw & 0x82 == 0x00;
        let quick_stop = cw & 0x86 == 0x02;
        let shutdown = cw & 0x87 == 0x06;
        let switch_on = cw & 0x8F == 0x07;
        let enable = cw & 0x8F == 0x0F;
        let next = match self.state {
            S::Fault if rising_reset => {
                self.store(0x603F, 0, 0);
                self.store(0x1001, 0, 0);
                self.transmit(0x080 + u16::from(self.node), &[0; 8]);
                S::SwitchOnDisabled
            }
            S::Fault | S::FaultReactionActive | S::NotReadyToSwitchOn => self.state,
            S::SwitchOnDisabled if shutdown => S::ReadyToSwitchOn,
            S::ReadyToSwitchOn | S::SwitchedOn if disable_voltage || quick_stop => S::SwitchOnDisabled,
            S::ReadyToSwitchOn if switch_on => S::SwitchedOn,
            S::ReadyToSwitchOn if enable => S::OperationEnabled,
            S::SwitchedOn if shutdown => S::ReadyToSwitchOn,
            S::SwitchedOn if enable => S::OperationEnabled,
            S::OperationEnabled if disable_voltage => S::SwitchOnDisabled,
            S::OperationEnabled if quick_stop => S::QuickStopActive,
            S::OperationEnabled if shutdown => S::ReadyToSwitchOn,
            S::OperationEnabled if switch_on => S::SwitchedOn,
            S::QuickStopActive if disable_voltage => S::SwitchOnDisabled,
            other => other,
        };
        if next == S::SwitchOnDisabled {
            if self.state == S::OperationEnabled {
                self.velocity = 0.0;
            }
            self.setpoint = None;
        }
        self.set_state(next);
    }
}

/// A simulated CAN bus of simulated drives, as the controller's [`FrameTransport`]:
/// what the controller sends reaches every drive at once, what the drives send waits in
/// a queue for the controller. Time passes only in [`SimBus::advance`].
#[derive(Clone, Debug)]
pub struct SimBus {
    drives: Vec<SimDrive>,
    inbox: VecDeque<CanFrame>,
    sent: VecDeque<CanFrame>,
}

/// Frames of the controller the bus keeps for inspection (the newest).
const SENT_KEPT: usize = 4096;

impl SimBus {
    /// A bus with these drives (their boot-up messages already queued).
    pub fn new(drives: Vec<SimDrive>) -> Self {
        let inbox = VecDeque::with_capacity(OUT_CAPACITY * drives.len().max(1));
        let mut bus = Self { drives, inbox, sent: VecDeque::with_capacity(SENT_KEPT) };
        bus.collect();
        bus
    }

    fn collect(&mut self) {
        for d in &mut self.drives {
            d.drain_output(&mut self.inbox);
        }
    }

    /// The drive with node id `node`.
    pub fn drive(&self, node: u8) -> Option<&SimDrive> {
        self.drives.iter().find(|d| d.node() == node)
    }

    /// The drive with node id `node`, to inject faults.
    pub fn drive_mut(&mut self, node: u8) -> Option<&mut SimDrive> {
        self.drives.iter_mut().find(|d| d.node() == node)
    }

    /// All drives.
    pub fn drives(&self) -> &[SimDrive] {
        &self.drives
    }

    /// Lets `dt_us` pass for every drive.
    pub fn advance(&mut self, dt_us: u64) {
        for d in &mut self.drives {
            d.advance(dt_us);
        }
        self.collect();
    }

    /// The controller's frames, oldest first (the newest 4096).
    pub fn sent(&self) -> impl Iterator<Item = &CanFrame> {
        self.sent.iter()
    }

    /// Forgets the controller's frames seen so far.
    pub fn clear_sent(&mut self) {
        self.sent.clear();
    }
}

impl FrameTransport for SimBus {
    type Error = core::convert::Infallible;

    fn send(&mut self, frame: &CanFrame) -> Result<(), Self::Error> {
        if self.sent.len() >= SENT_KEPT {
            self.sent.pop_front();
        }
        self.sent.push_back(*frame);
        for d in &mut self.drives {
            d.handle(frame);
        }
        self.collect();
        Ok(())
    }

    fn receive(&mut self, _timeout: core::time::Duration) -> Result<Option<CanFrame>, Self::Error> {
        // Nothing arrives while the caller waits: time passes only in `advance`. What a
        // drive sent when a test poked it directly is on the bus by now.
        self.collect();
        Ok(self.inbox.pop_front())
    }
}
