//! The robot cell file of `eyecatch-rt --config` (TOML).
#![no_main]

use eyecatch_rt::rt_host::config::CellConfig;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let _ = CellConfig::parse(text);
});
