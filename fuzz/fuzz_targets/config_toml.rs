//! Firmware config files (TOML); a valid one survives a write and a read unchanged.
#![no_main]

use host_sim::files::config_file::{parse_config, to_toml};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let Ok(config) = parse_config(text) else { return };
    let written = to_toml(&config).expect("a valid config is writable");
    assert_eq!(parse_config(&written).expect("a written config reads back"), config);
});
