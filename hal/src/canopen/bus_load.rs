//! The bus load of the 2 ms cycle, and why the arm needs two CAN buses.
//!
//! A CAN 2.0A data frame with n data bytes is 44 + 8n bits from SOF to EOF (SOF 1,
//! identifier 11, RTR 1, IDE 1, r0 1, DLC 4, data 8n, CRC 15, CRC delimiter 1, ACK 2,
//! EOF 7), followed by 3 bits of interframe space. Bit stuffing covers the 34 + 8n bits
//! from SOF to the end of the CRC and adds at most ⌊(34 + 8n − 1)/4⌋ bits (worst case:
//! one stuff bit per 4 after the first 5). One cycle is a SYNC (0 bytes) plus each axis's
//! frames. At 1 Mbit/s and 2 ms, a bus carries 2000 bits per cycle:
//!
//! | layout (7 axes on one bus)                                          | load   | worst-case stuffing |
//! |---------------------------------------------------------------------|--------|---------------------|
//! | one value per frame (cw, target, v-offset / sw, position, velocity) | 157 %  | 188 %               |
//! | packed, positions only (cw + target / sw + position: 6 + 6 bytes)   | 69 %   | 83 %                |
//! | packed, this crate's mapping (6 + 4 / 6 + 4 bytes)                  | 124 %  | 150 %               |
//! | densest with velocities (target + v-offset / position + velocity)   | 80 %   | 97 %                |
//!
//! So one value per frame overloads the bus, and even the packed layout that drops the
//! velocity feed-forward loads it to ≈ 70 % (83 % worst case) before heartbeats, EMCY and
//! any error frame; with the velocities the firmware's command carries it is 80–124 %.
//!
//! **The solution here: two classic CAN buses at 1 Mbit/s** (two SocketCAN interfaces,
//! one SYNC each, sent in the same tick): the track and joints 1–3 on bus 0, joints 4–6
//! on bus 1, with this crate's mapping (statusword every cycle: a fault is seen within
//! one tick). Bus 0 carries 72.0 % (86.8 % worst-case stuffing), bus 1 54.5 % (65.8 %);
//! heartbeats every 10 ms add 2.75 % (3.25 %) to bus 0. Even in the worst case every
//! cycle's frames fit in the cycle with room for one error frame and retransmission.
//! CAN FD would carry the load on one bus, but needs CANopen FD (CiA 1301) drives and an
//! FD interface, which CiA 402 servo drives rarely have; two classic buses work with any
//! CiA 402 drive and any SocketCAN adapter with two channels. If a bus ever needs more
//! margin, the densest mapping (controlword and statusword moved to event-driven PDOs)
//! brings bus 0 to 46.8 % (56.8 %).

/// Interframe space, bits.
pub const INTERFRAME_BITS: u32 = 3;

/// Bits of a CAN 2.0A data frame with `n` data bytes (at most 8), SOF to EOF, unstuffed.
pub fn frame_bits(n: u8) -> u32 {
    44 + 8 * u32::from(n.min(8))
}

/// The most stuff bits such a frame can get.
pub fn worst_stuff_bits(n: u8) -> u32 {
    (34 + 8 * u32::from(n.min(8)) - 1) / 4
}

/// Which stuffing to count.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stuffing {
    /// No stuff bits (the typical case is in between).
    None,
    /// The worst case.
    WorstCase,
}

/// Bus time of one frame with `n` data bytes, bits, interframe space included.
pub fn frame_time_bits(n: u8, stuffing: Stuffing) -> u32 {
    let stuff = match stuffing {
        Stuffing::None => 0,
        Stuffing::WorstCase => worst_stuff_bits(n),
    };
    frame_bits(n) + stuff + INTERFRAME_BITS
}

/// Per axis and cycle, the data lengths of its frames.
pub mod layout {
    /// Controlword, target position, velocity offset; statusword, position, velocity: one
    /// value per frame.
    pub const ONE_VALUE_PER_FRAME: &[u8] = &[2, 4, 4, 2, 4, 4];
    /// Controlword + target position; statusword + position actual (no velocities).
    pub const PACKED_POSITIONS_ONLY: &[u8] = &[6, 6];
    /// This crate's mapping: RPDO1 controlword + target, RPDO2 velocity offset, TPDO1
    /// statusword + position, TPDO2 velocity.
    pub const THIS_MAPPING: &[u8] = &[6, 4, 6, 4];
    /// Target + velocity offset; position + velocity (control/status words event-driven).
    pub const DENSEST_WITH_VELOCITIES: &[u8] = &[8, 8];
}

/// Bits of one cycle on one bus: SYNC plus `axes` × the axis's frames.
pub fn cycle_bits(axes: u32, per_axis: &[u8], stuffing: Stuffing) -> u32 {
    let axis: u32 = per_axis.iter().map(|n| frame_time_bits(*n, stuffing)).sum();
    frame_time_bits(0, stuffing) + axes * axis
}

/// The fraction of the bus a cycle of `period_us` takes at `bit_rate` bit/s.
pub fn load(axes: u32, per_axis: &[u8], stuffing: Stuffing, bit_rate: u32, period_us: u32) -> f64 {
    f64::from(cycle_bits(axes, per_axis, stuffing)) / (f64::from(bit_rate) * f64::from(period_us) * 1e-6)
}

/// The fraction of the bus `nodes` one-byte heartbeats every `period_ms` take.
pub fn heartbeat_load(nodes: u32, period_ms: u32, stuffing: Stuffing, bit_rate: u32) -> f64 {
    f64::from(nodes * frame_time_bits(1, stuffing)) / (f64::from(bit_rate) * f64::from(period_ms) * 1e-3)
}

#[cfg(test)]
mod tests {
    use super::*;

    const MBIT: u32 = 1_000_000;

    #[test]
    fn frame_lengths_match_the_field_sum_and_davis_worst_case() {
        // Field by field: SOF, id, RTR, IDE, r0, DLC, data, CRC, CRC delimiter, ACK, EOF.
        for n in 0..=8u8 {
            let fields = 1 + 11 + 1 + 1 + 1 + 4 + 8 * u32::from(n) + 15 + 1 + 2 + 7;
            assert_eq!(frame_bits(n), fields);
            // Davis, Burns, Bril, Lukkien (2007), eq. (2) for 11-bit ids: (55 + 10 s) bits
            // including stuffing and the interframe space.
            assert_eq!(frame_time_bits(n, Stuffing::WorstCase), 55 + 10 * u32::from(n));
        }
    }

    #[test]
    fn seven_axes_overload_one_bus_and_two_buses_carry_them() {
        use layout::*;
        let l = |axes, per: &[u8], s| load(axes, per, s, MBIT, 2000);
        // One value per frame: more than the bus has.
        assert!(l(7, ONE_VALUE_PER_FRAME, Stuffing::None) > 1.0);
        // Packed: ≈ 70 %, more with worst-case stuffing.
        let packed = l(7, PACKED_POSITIONS_ONLY, Stuffing::None);
        assert!((0.65..0.75).contains(&packed), "{packed}");
        assert!(l(7, PACKED_POSITIONS_ONLY, Stuffing::WorstCase) > packed + 0.1);
        // With the velocities on one bus: too much, or too little margin.
        assert!(l(7, THIS_MAPPING, Stuffing::None) > 1.0);
        assert!(l(7, DENSEST_WITH_VELOCITIES, Stuffing::WorstCase) > 0.95);
        // Two buses (4 + 3 axes) with this mapping, heartbeats of the drives and the
        // controller every 10 ms: under 100 % even in the worst case.
        for (axes, expected) in [(4, 0.72), (3, 0.5455)] {
            assert!((l(axes, THIS_MAPPING, Stuffing::None) - expected).abs() < 1e-3);
            let worst = l(axes, THIS_MAPPING, Stuffing::WorstCase)
                + heartbeat_load(axes + 1, 10, Stuffing::WorstCase, MBIT);
            assert!(worst < 0.91, "{axes} axes: {worst}");
        }
        assert_eq!(cycle_bits(4, THIS_MAPPING, Stuffing::None), 1439);
    }
}
