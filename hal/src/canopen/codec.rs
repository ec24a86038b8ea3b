//! The controller's side of CiA 301 on the wire: NMT, SYNC, heartbeat, EMCY, expedited SDO
//! and the process data objects this crate maps (see [`crate::canopen`] for the mapping).
//! Decoders take any bytes from the bus and never panic; a frame that does not fit is
//! reported, not guessed at.

use super::frame::CanFrame;

/// COB-ID of the NMT service (from the master only).
pub const NMT_ID: u16 = 0x000;
/// COB-ID of SYNC.
pub const SYNC_ID: u16 = 0x080;
/// Base COB-ID of EMCY (+ node id).
pub const EMCY_BASE: u16 = 0x080;
/// Base COB-ID of TPDO1 (drive → controller, + node id); TPDO2 is `+ 0x100`, and so on.
pub const TPDO1_BASE: u16 = 0x180;
/// Base COB-ID of RPDO1 (controller → drive, + node id); RPDO2 is `+ 0x100`, and so on.
pub const RPDO1_BASE: u16 = 0x200;
/// Base COB-ID of SDO responses (server → client, + node id).
pub const SDO_TX_BASE: u16 = 0x580;
/// Base COB-ID of SDO requests (client → server, + node id).
pub const SDO_RX_BASE: u16 = 0x600;
/// Base COB-ID of heartbeat (+ node id).
pub const HEARTBEAT_BASE: u16 = 0x700;

/// NMT commands (CiA 301 §7.2.8.3.2).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum NmtCommand {
    /// Start remote node: to Operational.
    Start = 0x01,
    /// Stop remote node: to Stopped.
    Stop = 0x02,
    /// Enter Pre-operational.
    PreOperational = 0x80,
    /// Reset node (application and communication).
    ResetNode = 0x81,
    /// Reset communication.
    ResetCommunication = 0x82,
}

/// The NMT state a heartbeat reports.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum NmtState {
    /// The boot-up message: the node (re)started.
    BootUp,
    /// Stopped.
    Stopped,
    /// Operational.
    Operational,
    /// Pre-operational.
    PreOperational,
    /// A value CiA 301 does not define.
    Unknown(u8),
}

impl NmtState {
    /// From the heartbeat's state byte (bit 7, the toggle bit of node guarding, ignored).
    pub fn from_byte(b: u8) -> Self {
        match b & 0x7F {
            0x00 => Self::BootUp,
            0x04 => Self::Stopped,
            0x05 => Self::Operational,
            0x7F => Self::PreOperational,
            other => Self::Unknown(other),
        }
    }

    /// The heartbeat's state byte.
    pub fn byte(self) -> u8 {
        match self {
            Self::BootUp => 0x00,
            Self::Stopped => 0x04,
            Self::Operational => 0x05,
            Self::PreOperational => 0x7F,
            Self::Unknown(b) => b,
        }
    }
}

/// An NMT command to `node` (0: all nodes).
pub fn nmt(command: NmtCommand, node: u8) -> CanFrame {
    frame(NMT_ID, &[command as u8, node])
}

/// A SYNC without counter.
pub fn sync() -> CanFrame {
    frame(SYNC_ID, &[])
}

/// The heartbeat of `node` in `state`.
pub fn heartbeat(node: u8, state: NmtState) -> CanFrame {
    frame(HEARTBEAT_BASE + u16::from(node & 0x7F), &[state.byte()])
}

// Identifiers here are a base + a 7-bit node id (<= 0x77F) and data <= 8 bytes.
fn frame(id: u16, data: &[u8]) -> CanFrame {
    CanFrame::masked(id, data)
}

/// An emergency message (CiA 301 §7.2.7).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Emergency {
    /// The error code (CiA 301 Table 21 / CiA 402); 0x0000: error reset or no error.
    pub code: u16,
    /// The error register (object 0x1001).
    pub register: u8,
    /// The manufacturer-specific bytes.
    pub vendor: [u8; 5],
}

impl Emergency {
    /// The error code in words: CiA 301's communication codes by name, the others by
    /// their class (the high byte).
    pub fn class(&self) -> &'static str {
        match self.code {
            0x8110 => return "CAN overrun (objects lost)",
            0x8120 => return "CAN error passive",
            0x8130 => return "life guard or heartbeat error",
            0x8140 => return "recovered from bus off",
            0x8150 => return "CAN-ID collision",
            0x8210 => return "PDO not processed: length error",
            0x8220 => return "PDO length exceeded",
            0x8240 => return "unexpected SYNC data length",
            0x8250 => return "RPDO timeout",
            _ => {}
        }
        match self.code >> 8 {
            0x00 => "error reset or no error",
            0x10 => "generic error",
            0x20..=0x23 => "current",
            0x30..=0x33 => "voltage",
            0x40..=0x42 => "temperature",
            0x50 => "device hardware",
            0x60..=0x63 => "device software",
            0x70..=0x73 => "additional modules (sensor, brake)",
            0x80 => "monitoring",
            0x81 => "communication",
            0x82 => "protocol error",
            0x84 => "velocity / speed",
            0x86 => "position / following error",
            0x87 => "sync controller",
            0x90 => "external error",
            0xF0 => "additional functions",
            0xFF => "device specific",
            _ => "unlisted",
        }
    }
}

/// What a frame from the bus is, seen from the controller.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Incoming<'a> {
    /// A SYNC (another master on the bus, or our own echo).
    Sync,
    /// EMCY from `node`: `None` if it is not the 8 bytes CiA 301 prescribes.
    Emergency(u8, Option<Emergency>),
    /// TPDO `n` (1 to 4) from `node`, its data.
    Tpdo(u8, u8, &'a [u8]),
    /// An SDO response from `node`, its data.
    SdoResponse(u8, &'a [u8]),
    /// A heartbeat from `node`: `None` if it is not one byte.
    Heartbeat(u8, Option<NmtState>),
    /// Anything else (requests of other masters, RPDOs, NMT, other protocols).
    Other,
}

/// Classifies a frame by its function code (bits 10–7) and node id (bits 6–0).
pub fn classify(frame: &CanFrame) -> Incoming<'_> {
    let id = frame.id();
    let node = (id & 0x7F) as u8;
    let data = frame.data();
    match (id >> 7, node) {
        (0x1, 0) => Incoming::Sync,
        (0x1, n) => Incoming::Emergency(n, decode_emergency(data)),
        (f @ (0x3 | 0x5 | 0x7 | 0x9), n) if n != 0 => Incoming::Tpdo(((f - 1) / 2) as u8, n, data),
        (0xB, n) if n != 0 => Incoming::SdoResponse(n, data),
        (0xE, n) if n != 0 => Incoming::Heartbeat(
            n,
            match data {
                [b] => Some(NmtState::from_byte(*b)),
                _ => None,
            },
        ),
        _ => Incoming::Other,
    }
}

fn decode_emergency(data: &[u8]) -> Option<Emergency> {
    match data {
        [c0, c1, register, v0, v1, v2, v3, v4] => Some(Emergency {
            code: u16::from_le_bytes([*c0, *c1]),
            register: *register,
            vendor: [*v0, *v1, *v2, *v3, *v4],
        }),
        _ => None,
    }
}

/// An expedited SDO download (write) of `size` bytes (1, 2 or 4; anything else is sent as
/// 4) of `value` to `index:sub` of `node`.
pub fn sdo_download(node: u8, index: u16, sub: u8, value: u32, size: u8) -> CanFrame {
    let size = if matches!(size, 1..=3) { size } else { 4 };
    // ccs = 1, n = unused bytes, e = 1 (expedited), s = 1 (size indicated).
    let command = 0x20 | ((4 - size) << 2) | 0x03;
    let [i0, i1] = index.to_le_bytes();
    let [v0, v1, v2, v3] = value.to_le_bytes();
    let mut data = [command, i0, i1, sub, v0, v1, v2, v3];
    // Unused bytes are sent as zero (CiA 301: "undefined", zero is the common choice).
    for b in data.iter_mut().skip(4 + usize::from(size)) {
        *b = 0;
    }
    frame(SDO_RX_BASE + u16::from(node & 0x7F), &data)
}

/// An SDO upload (read) request for `index:sub` of `node`.
pub fn sdo_upload(node: u8, index: u16, sub: u8) -> CanFrame {
    let [i0, i1] = index.to_le_bytes();
    frame(SDO_RX_BASE + u16::from(node & 0x7F), &[0x40, i0, i1, sub, 0, 0, 0, 0])
}

/// A server's answer to an expedited SDO request.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SdoReply {
    /// The download (write) was done.
    Downloaded,
    /// The upload (read) gave this value and, when the server said so, its size in bytes.
    Uploaded(u32, Option<u8>),
    /// The server aborted the transfer with this code.
    Abort(u32),
}

/// Why an SDO response could not be used.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SdoReplyError {
    /// Not 8 bytes.
    Length(usize),
    /// A command specifier this client does not speak (segmented or block transfers).
    Unsupported(u8),
}

/// Decodes an SDO response to a request for `index:sub`. `Ok(None)`: it is about another
/// object (a stale answer) and should be skipped.
pub fn sdo_reply(data: &[u8], index: u16, sub: u8) -> Result<Option<SdoReply>, SdoReplyError> {
    let [command, i0, i1, s, v0, v1, v2, v3] = *data else {
        return Err(SdoReplyError::Length(data.len()));
    };
    if u16::from_le_bytes([i0, i1]) != index || s != sub {
        return Ok(None);
    }
    let value = u32::from_le_bytes([v0, v1, v2, v3]);
    match command >> 5 {
        3 => Ok(Some(SdoReply::Downloaded)),
        // scs = 2 with e = 1: expedited upload; s = 1 gives the size in n.
        2 if command & 0x02 != 0 => {
            let size = (command & 0x01 != 0).then(|| 4 - ((command >> 2) & 0x03));
            let mask = match size {
                Some(n) if n < 4 => (1u32 << (8 * u32::from(n))) - 1,
                _ => u32::MAX,
            };
            Ok(Some(SdoReply::Uploaded(value & mask, size)))
        }
        4 => Ok(Some(SdoReply::Abort(value))),
        _ => Err(SdoReplyError::Unsupported(command)),
    }
}

/// The meaning of an SDO abort code (CiA 301 Table 22).
pub fn abort_text(code: u32) -> &'static str {
    match code {
        0x0503_0000 => "toggle bit not alternated",
        0x0504_0000 => "SDO protocol timed out",
        0x0504_0001 => "client/server command specifier not valid or unknown",
        0x0504_0005 => "out of memory",
        0x0601_0000 => "unsupported access to an object",
        0x0601_0001 => "attempt to read a write only object",
        0x0601_0002 => "attempt to write a read only object",
        0x0602_0000 => "object does not exist in the object dictionary",
        0x0604_0041 => "object cannot be mapped to the PDO",
        0x0604_0042 => "the number and length of the objects to be mapped would exceed PDO length",
        0x0604_0043 => "general parameter incompatibility",
        0x0604_0047 => "general internal incompatibility in the device",
        0x0606_0000 => "access failed due to a hardware error",
        0x0607_0010 => "data type does not match, length of service parameter does not match",
        0x0607_0012 => "data type does not match, length of service parameter too high",
        0x0607_0013 => "data type does not match, length of service parameter too low",
        0x0609_0011 => "sub-index does not exist",
        0x0609_0030 => "invalid value for parameter (download only)",
        0x0609_0031 => "value of parameter written too high",
        0x0609_0032 => "value of parameter written too low",
        0x0800_0000 => "general error",
        0x0800_0020 => "data cannot be transferred or stored to the application",
        0x0800_0021 => "data cannot be transferred because of local control",
        0x0800_0022 => "data cannot be transferred because of the present device state",
        0x0800_0023 => "object dictionary dynamic generation fails or no object dictionary",
        _ => "unlisted abort code",
    }
}

/// RPDO1 of this crate's mapping: controlword (0x6040, u16) and target position (0x607A,
/// i32), little endian.
pub fn rpdo1(node: u8, controlword: u16, target_position: i32) -> CanFrame {
    let [c0, c1] = controlword.to_le_bytes();
    let [p0, p1, p2, p3] = target_position.to_le_bytes();
    frame(RPDO1_BASE + u16::from(node & 0x7F), &[c0, c1, p0, p1, p2, p3])
}

/// RPDO2: velocity offset (0x60B1, i32), the velocity feed-forward.
pub fn rpdo2(node: u8, velocity_offset: i32) -> CanFrame {
    frame(RPDO1_BASE + 0x100 + u16::from(node & 0x7F), &velocity_offset.to_le_bytes())
}

/// TPDO1: statusword (0x6041) and position actual value (0x6064); `None` unless 6 bytes.
pub fn tpdo1(data: &[u8]) -> Option<(u16, i32)> {
    match *data {
        [s0, s1, p0, p1, p2, p3] => {
            Some((u16::from_le_bytes([s0, s1]), i32::from_le_bytes([p0, p1, p2, p3])))
        }
        _ => None,
    }
}

/// TPDO2: velocity actual value (0x606C); `None` unless 4 bytes.
pub fn tpdo2(data: &[u8]) -> Option<i32> {
    match *data {
        [v0, v1, v2, v3] => Some(i32::from_le_bytes([v0, v1, v2, v3])),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sdo_download_bytes_follow_cia301() {
        // 0x6060 = 8 as INTEGER8: 0x2F (1 byte), index little endian, sub, data.
        assert_eq!(sdo_download(3, 0x6060, 0, 8, 1).data(), &[0x2F, 0x60, 0x60, 0x00, 0x08, 0, 0, 0]);
        assert_eq!(sdo_download(3, 0x6060, 0, 8, 1).id(), 0x603);
        // 0x1017 = 10 ms as UNSIGNED16: 0x2B.
        assert_eq!(sdo_download(1, 0x1017, 0, 10, 2).data(), &[0x2B, 0x17, 0x10, 0x00, 0x0A, 0, 0, 0]);
        // 0x1400:01 = 0x201 as UNSIGNED32: 0x23.
        assert_eq!(sdo_download(1, 0x1400, 1, 0x201, 4).data(), &[0x23, 0x00, 0x14, 0x01, 0x01, 0x02, 0, 0]);
        assert_eq!(sdo_upload(7, 0x1000, 0).data(), &[0x40, 0x00, 0x10, 0x00, 0, 0, 0, 0]);
    }

    #[test]
    fn sdo_replies_decode_and_foreign_ones_are_skipped() {
        let ok = [0x60, 0x60, 0x60, 0x00, 0, 0, 0, 0];
        assert_eq!(sdo_reply(&ok, 0x6060, 0), Ok(Some(SdoReply::Downloaded)));
        assert_eq!(sdo_reply(&ok, 0x6061, 0), Ok(None));
        let up = [0x4F, 0x61, 0x60, 0x00, 0x08, 0xAA, 0xBB, 0xCC];
        assert_eq!(sdo_reply(&up, 0x6061, 0), Ok(Some(SdoReply::Uploaded(8, Some(1)))));
        let abort = [0x80, 0x60, 0x60, 0x00, 0x30, 0x00, 0x09, 0x06];
        assert_eq!(sdo_reply(&abort, 0x6060, 0), Ok(Some(SdoReply::Abort(0x0609_0030))));
        assert_eq!(abort_text(0x0609_0030), "invalid value for parameter (download only)");
        assert_eq!(sdo_reply(&[0x60, 0x60], 0x6060, 0), Err(SdoReplyError::Length(2)));
        assert_eq!(
            sdo_reply(&[0x00, 0x60, 0x60, 0, 0, 0, 0, 0], 0x6060, 0),
            Err(SdoReplyError::Unsupported(0))
        );
    }

    #[test]
    fn emergency_codes_are_named_by_cia_301_then_by_class() {
        let e = |code| Emergency { code, register: 0, vendor: [0; 5] }.class();
        assert_eq!(
            (e(0x8250), e(0x8130), e(0x8201), e(0x2310)),
            ("RPDO timeout", "life guard or heartbeat error", "protocol error", "current")
        );
    }

    #[test]
    fn classify_by_function_code() {
        let f = |id: u16, d: &[u8]| CanFrame::new(id, d).unwrap();
        assert_eq!(classify(&f(0x080, &[])), Incoming::Sync);
        let e = f(0x085, &[0x10, 0x23, 0x01, 0, 0, 0, 0, 0]);
        assert_eq!(
            classify(&e),
            Incoming::Emergency(5, Some(Emergency { code: 0x2310, register: 1, vendor: [0; 5] }))
        );
        assert_eq!(classify(&f(0x085, &[1])), Incoming::Emergency(5, None));
        assert_eq!(classify(&f(0x182, &[1, 2])), Incoming::Tpdo(1, 2, &[1, 2]));
        assert_eq!(classify(&f(0x282, &[])), Incoming::Tpdo(2, 2, &[]));
        assert_eq!(classify(&f(0x482, &[])), Incoming::Tpdo(4, 2, &[]));
        assert_eq!(classify(&f(0x202, &[])), Incoming::Other);
        assert_eq!(classify(&f(0x701, &[0x05])), Incoming::Heartbeat(1, Some(NmtState::Operational)));
        assert_eq!(classify(&f(0x701, &[0x85])), Incoming::Heartbeat(1, Some(NmtState::Operational)));
        assert_eq!(classify(&f(0x701, &[])), Incoming::Heartbeat(1, None));
    }

    #[test]
    fn arbitrary_frames_never_panic() {
        // Every id and a spread of lengths and contents through every decoder.
        let mut x: u32 = 0x1234_5678;
        for id in 0..=CanFrame::MAX_ID {
            for len in 0..=8usize {
                x ^= x << 13;
                x ^= x >> 17;
                x ^= x << 5;
                let bytes = [x as u8, (x >> 8) as u8, (x >> 16) as u8, (x >> 24) as u8, 0x4F, 0x80, 0x60, 1];
                let frame = CanFrame::new(id, &bytes[..len]).unwrap();
                let _ = classify(&frame);
                let _ = sdo_reply(frame.data(), 0x6060, 0);
                let _ = tpdo1(frame.data());
                let _ = tpdo2(frame.data());
            }
        }
    }

    #[test]
    fn pdo_bytes_little_endian() {
        assert_eq!(rpdo1(1, 0x000F, 50_000).data(), &[0x0F, 0x00, 0x50, 0xC3, 0x00, 0x00]);
        assert_eq!(rpdo2(1, -25_000).data(), &[0x58, 0x9E, 0xFF, 0xFF]);
        assert_eq!(rpdo2(1, -25_000).id(), 0x301);
        assert_eq!(tpdo1(&[0x37, 0x12, 0x50, 0xC3, 0, 0]), Some((0x1237, 50_000)));
        assert_eq!(tpdo2(&[0x58, 0x9E, 0xFF, 0xFF]), Some(-25_000));
        assert_eq!(tpdo1(&[0; 8]), None);
    }
}
