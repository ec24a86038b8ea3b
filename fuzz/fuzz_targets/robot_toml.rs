//! Robot chain files (TOML, `eyecatch fk --robot`): parsed, then the tool pose at zero.
#![no_main]

use host_sim::files::robot_file::parse_robot_toml;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let Ok(chain) = parse_robot_toml(text) else { return };
    let q = vec![0.0; chain.joints.len()];
    assert!(chain.tool_pose(&q).is_ok());
});
