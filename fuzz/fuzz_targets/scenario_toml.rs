//! Scenario files (TOML): every throw accepted is finite.
#![no_main]

use host_sim::files::scenario_file::parse_scenarios;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let Ok(throws) = parse_scenarios(text) else { return };
    for s in throws {
        let t = s.throw;
        assert!(
            t.release.p.iter().chain(t.release.v.iter()).chain(t.spin.rad_s.iter()).all(|x| x.is_finite())
        );
    }
});
