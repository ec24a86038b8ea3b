//! The arm's bus configuration and the SDO sequence that sets each drive up for cyclic
//! synchronous position on a 2 ms SYNC.

use std::vec;
use std::vec::Vec;

use firmware::catcher::JOINTS;

use super::codec::{RPDO1_BASE, TPDO1_BASE};

/// One joint's drive.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DriveConfig {
    /// Its CANopen node id (1 to 127).
    pub node: u8,
    /// The bus it is on: an index into the transports given to the arm.
    pub bus: usize,
    /// Position counts per joint unit (per m for the track, per rad for the others);
    /// negative if the drive counts the other way. Velocities use counts/s.
    pub counts_per_unit: f64,
    /// The count at joint value zero.
    pub zero_counts: i32,
}

/// The arm over CANopen.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArmConfig {
    /// The drives of joints 0 (track) to 6.
    pub drives: [DriveConfig; JOINTS],
    /// The controller's own node id: its heartbeat is what the drives consume (0x1016).
    pub controller_node: u8,
    /// The controller's heartbeat period, in 2 ms ticks.
    pub controller_heartbeat_ticks: u32,
    /// How long a drive waits for the controller's heartbeat before it quick-stops, ms.
    pub consumer_timeout_ms: u16,
    /// Each drive's heartbeat period (0x1017), ms.
    pub drive_heartbeat_ms: u16,
    /// Ticks without a drive heartbeat after which the drive counts as lost.
    pub drive_heartbeat_lost_ticks: u32,
    /// RPDO deadline (0x1400 sub 5, event timer), ms: a drive that gets no RPDO1 this long
    /// (the controller's SYNC cycle stopped) quick-stops by itself.
    pub rpdo_deadline_ms: u16,
    /// Ticks a drive may miss its TPDOs before it is reported silent (K).
    pub silent_ticks: u32,
    /// How long to wait for each SDO response, ms (configuration only, never in a tick).
    pub sdo_timeout_ms: u32,
}

impl ArmConfig {
    /// Nodes 1 to 7 for joints 0 to 6, joints 0–3 on bus 0 and 4–6 on bus 1 (see the bus
    /// load in [`super::bus_load`]), the controller as node 127, heartbeats every 10 ms,
    /// drives quick-stop after 25 ms without the controller's heartbeat or 6 ms (three
    /// cycles) without RPDOs, a drive is silent after K = 3 ticks.
    pub fn new(counts_per_unit: [f64; JOINTS]) -> Self {
        let drives = core::array::from_fn(|j| DriveConfig {
            node: j as u8 + 1,
            bus: usize::from(j >= 4),
            counts_per_unit: counts_per_unit.get(j).copied().unwrap_or(1.0),
            zero_counts: 0,
        });
        Self {
            drives,
            controller_node: 127,
            controller_heartbeat_ticks: 5,
            consumer_timeout_ms: 25,
            drive_heartbeat_ms: 10,
            drive_heartbeat_lost_ticks: 15,
            rpdo_deadline_ms: 6,
            silent_ticks: 3,
            sdo_timeout_ms: 50,
        }
    }

    /// The number of buses the drives use (the highest index + 1).
    pub fn buses(&self) -> usize {
        self.drives.iter().map(|d| d.bus + 1).max().unwrap_or(0)
    }

    /// Checks the configuration; the error names the bad field.
    pub fn validate(&self) -> Result<(), &'static str> {
        for (j, d) in self.drives.iter().enumerate() {
            if !(1..=127).contains(&d.node) || d.node == self.controller_node {
                return Err("drives[].node: 1 to 127, and not the controller's");
            }
            if self.drives.iter().skip(j + 1).any(|o| o.node == d.node && o.bus == d.bus) {
                return Err("drives[].node: two drives with one node id on one bus");
            }
            if !d.counts_per_unit.is_finite() || d.counts_per_unit == 0.0 {
                return Err("drives[].counts_per_unit: finite and not zero");
            }
        }
        if !(1..=127).contains(&self.controller_node) {
            return Err("controller_node: 1 to 127");
        }
        let heartbeat_ms = u64::from(self.controller_heartbeat_ticks) * 2;
        if self.controller_heartbeat_ticks == 0 || heartbeat_ms >= u64::from(self.consumer_timeout_ms) {
            return Err("consumer_timeout_ms: longer than the controller's heartbeat period");
        }
        if self.drive_heartbeat_ms == 0
            || u64::from(self.drive_heartbeat_lost_ticks) * 2 <= u64::from(self.drive_heartbeat_ms)
        {
            return Err("drive_heartbeat_lost_ticks: longer than drive_heartbeat_ms");
        }
        if self.rpdo_deadline_ms <= 2 {
            return Err("rpdo_deadline_ms: more than one 2 ms cycle");
        }
        if self.silent_ticks == 0 || self.silent_ticks > 1000 {
            return Err("silent_ticks: 1 to 1000");
        }
        if self.sdo_timeout_ms == 0 || self.sdo_timeout_ms > 10_000 {
            return Err("sdo_timeout_ms: 1 to 10000");
        }
        Ok(())
    }
}

/// One SDO write of the setup.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ObjectWrite {
    /// Object index.
    pub index: u16,
    /// Sub-index.
    pub sub: u8,
    /// The value, as its bits (signed values two's complement in `size` bytes).
    pub value: u32,
    /// Its size in bytes: 1, 2 or 4.
    pub size: u8,
}

const fn w(index: u16, sub: u8, value: u32, size: u8) -> ObjectWrite {
    ObjectWrite { index, sub, value, size }
}

/// PDO mapping entry: index, sub-index, length in bits.
const fn map(index: u16, sub: u8, bits: u8) -> u32 {
    ((index as u32) << 16) | ((sub as u32) << 8) | bits as u32
}

/// COB-ID bit 31: the PDO does not exist (is off), so it may be remapped.
const PDO_INVALID: u32 = 0x8000_0000;

/// The setup of the drive `node`, in order (CiA 301 §7.5.2.36 for remapping: PDO off,
/// mapping count 0, entries, count, PDO on). Written in Pre-operational.
pub fn drive_setup(config: &ArmConfig, node: u8) -> Vec<ObjectWrite> {
    let n = u32::from(node);
    let mut s = vec![
        // Cyclic synchronous position (CiA 402-2 §6.2.1: 8).
        w(0x6060, 0, 8, 1),
        // Interpolation time period: 2 × 10^-3 s.
        w(0x60C2, 1, 2, 1),
        w(0x60C2, 2, (-3i8) as u8 as u32, 1),
        // The SYNC period, µs (the drives' interpolation and SYNC monitoring).
        w(0x1006, 0, 2000, 4),
        // Heartbeat production, and consumption of the controller's heartbeat.
        w(0x1017, 0, u32::from(config.drive_heartbeat_ms), 2),
        w(0x1016, 1, (u32::from(config.controller_node) << 16) | u32::from(config.consumer_timeout_ms), 4),
        // Abort connection (heartbeat lost, RPDO deadline, bus-off): quick stop (3).
        w(0x6007, 0, 3, 2),
    ];
    // (PDO number, RPDO?, mapped objects)
    let pdos: [(u16, bool, &[u32]); 4] = [
        (0, true, &[map(0x6040, 0, 16), map(0x607A, 0, 32)]),
        (1, true, &[map(0x60B1, 0, 32)]),
        (0, false, &[map(0x6041, 0, 16), map(0x6064, 0, 32)]),
        (1, false, &[map(0x606C, 0, 32)]),
    ];
    for (k, rx, entries) in pdos {
        let (comm, mapping, base) =
            if rx { (0x1400 + k, 0x1600 + k, RPDO1_BASE) } else { (0x1800 + k, 0x1A00 + k, TPDO1_BASE) };
        let cob = u32::from(base + 0x100 * k) + n;
        s.push(w(comm, 1, PDO_INVALID | cob, 4));
        s.push(w(mapping, 0, 0, 1));
        for (i, e) in entries.iter().enumerate() {
            s.push(w(mapping, i as u8 + 1, *e, 4));
        }
        s.push(w(mapping, 0, entries.len() as u32, 1));
        // Transmission type 1: synchronous, every SYNC.
        s.push(w(comm, 2, 1, 1));
        if rx && k == 0 {
            s.push(w(comm, 5, u32::from(config.rpdo_deadline_ms), 2));
        }
        s.push(w(comm, 1, cob, 4));
    }
    // PDOs 3 and 4 off both ways: vendor defaults would load the bus.
    for k in 2..4u16 {
        s.push(w(0x1400 + k, 1, PDO_INVALID | (u32::from(RPDO1_BASE + 0x100 * k) + n), 4));
        s.push(w(0x1800 + k, 1, PDO_INVALID | (u32::from(TPDO1_BASE + 0x100 * k) + n), 4));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_config_is_valid_and_bad_fields_are_named() {
        let c = ArmConfig::new([1e5; JOINTS]);
        assert_eq!(c.validate(), Ok(()));
        assert_eq!(c.buses(), 2);
        let mut bad = c;
        bad.drives[3].node = 2;
        bad.drives[3].bus = 0;
        assert!(bad.validate().unwrap_err().contains("node"));
        let mut bad = c;
        bad.consumer_timeout_ms = 10;
        assert!(bad.validate().unwrap_err().starts_with("consumer_timeout_ms"));
        let mut bad = c;
        bad.drives[0].counts_per_unit = f64::NAN;
        assert!(bad.validate().unwrap_err().contains("counts_per_unit"));
    }

    #[test]
    fn setup_maps_rpdo1_with_the_pdo_off() {
        let s = drive_setup(&ArmConfig::new([1e5; JOINTS]), 5);
        let at = |o: ObjectWrite| s.iter().position(|x| *x == o).unwrap();
        let off = at(w(0x1400, 1, 0x8000_0205, 4));
        let zero = at(w(0x1600, 0, 0, 1));
        let e1 = at(w(0x1600, 1, 0x6040_0010, 4));
        let e2 = at(w(0x1600, 2, 0x607A_0020, 4));
        let count = at(w(0x1600, 0, 2, 1));
        let on = at(w(0x1400, 1, 0x205, 4));
        assert!(off < zero && zero < e1 && e1 < e2 && e2 < count && count < on);
        assert!(s.contains(&w(0x1016, 1, 0x007F_0019, 4)));
        assert!(s.contains(&w(0x60C2, 2, 0xFD, 1)));
    }
}
