//! CAN frames from the bus: classification, EMCY, TPDOs, heartbeats and SDO replies.
#![no_main]

use hal::canopen::CanFrame;
use hal::canopen::cia402::DriveState;
use hal::canopen::codec::{self, Incoming, SdoReply};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    // id (2 bytes), the index:sub an SDO request asked for (3 bytes), the frame's data.
    let Some((head, payload)) = data.split_first_chunk::<5>() else { return };
    let id = u16::from_le_bytes([head[0], head[1]]);
    let (index, sub) = (u16::from_le_bytes([head[2], head[3]]), head[4]);
    let Some(frame) = CanFrame::new(id, payload) else {
        assert!(id > CanFrame::MAX_ID || payload.len() > 8);
        return;
    };
    assert_eq!((frame.id(), frame.data()), (id, payload));
    let _ = format!("{frame:?}");
    match codec::classify(&frame) {
        Incoming::Emergency(_, Some(e)) => {
            let _ = e.class();
        }
        Incoming::Tpdo(n, _, data) => {
            assert!((1..=4).contains(&n));
            if let Some((statusword, position)) = codec::tpdo1(data) {
                let _ = DriveState::from_statusword(statusword);
                // RPDO1 has TPDO1's layout: the encoder and decoder agree.
                assert_eq!(
                    codec::tpdo1(codec::rpdo1(1, statusword, position).data()),
                    Some((statusword, position))
                );
            }
            if let Some(v) = codec::tpdo2(data) {
                assert_eq!(codec::tpdo2(codec::rpdo2(1, v).data()), Some(v));
            }
        }
        Incoming::SdoResponse(_, data) => match codec::sdo_reply(data, index, sub) {
            Ok(Some(SdoReply::Abort(code))) => {
                let _ = codec::abort_text(code);
            }
            Ok(Some(SdoReply::Uploaded(value, Some(size)))) => {
                assert!((1..=4).contains(&size));
                assert!(size == 4 || value >> (8 * u32::from(size)) == 0);
            }
            _ => {}
        },
        _ => {}
    }
});
