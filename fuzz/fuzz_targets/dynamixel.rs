//! Bytes from the Dynamixel bus, parsed as status packets the way the client reads them.
#![no_main]

use hal::dynamixel::protocol::{self, MAX_STATUS_LEN, Parsed};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let mut buf = data;
    loop {
        let (used, parsed) = protocol::parse_status(buf);
        assert!(used <= buf.len());
        match parsed {
            // parse_status's contract: little is left over, and progress otherwise.
            Parsed::Incomplete => {
                assert!(buf.len() - used < MAX_STATUS_LEN);
                break;
            }
            Parsed::Status(status) => {
                // The packet consumed is the one parsed, its checksum good.
                let packet = &buf[used - 6 - status.params().len()..used];
                assert_eq!(&packet[..3], &[0xFF, 0xFF, status.id]);
                assert_eq!(packet[4], status.error.0);
                assert_eq!(&packet[5..packet.len() - 1], status.params());
                assert_eq!(protocol::checksum(&packet[2..packet.len() - 1]), packet[packet.len() - 1]);
                let _ = format!("{:?}", status.error);
            }
            Parsed::BadChecksum { .. } => assert!(used > 0),
        }
        buf = &buf[used..];
    }
});
