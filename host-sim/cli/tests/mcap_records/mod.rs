//! A fixture of the tests that damage a log: its records, found by their lengths.

/// An MCAP file's top-level records after the magic: (first byte, opcode, length of the
/// whole record), for tests that damage one.
pub fn records(bytes: &[u8]) -> Vec<(usize, u8, usize)> {
    let mut at = 8;
    let mut all = Vec::new();
    while at + 9 <= bytes.len() {
        let len = 9 + u64::from_le_bytes(bytes[at + 1..at + 9].try_into().unwrap()) as usize;
        all.push((at, bytes[at], len));
        at += len;
    }
    all
}
