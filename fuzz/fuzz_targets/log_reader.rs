//! Bytes as an MCAP log file, read as `eyecatch replay` reads it (in memory).
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(log) = hal::recording::read_log_bytes(Path::new("fuzz.mcap"), data.to_vec()) {
        let _ = log.damage.map(|d| d.to_string());
    }
});
