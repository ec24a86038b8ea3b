//! Bytes as an MCAP log file, read and replayed: verified against its own outputs, and
//! replayed with the default config (`eyecatch replay --verify` and `--config`).
#![no_main]

use std::path::Path;

use firmware::catcher::CatcherConfig;
use hal::recording::{read_log_bytes, verify, what_if};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(log) = read_log_bytes(Path::new("fuzz.mcap"), data.to_vec()) else { return };
    if let Ok(v) = verify(&log) {
        assert!(v.ticks_verified <= v.ticks_recorded);
    }
    let config = CatcherConfig { camera: log.config.camera, ..CatcherConfig::default() };
    let _ = what_if(&log, &config);
});
