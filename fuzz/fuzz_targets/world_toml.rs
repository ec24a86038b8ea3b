//! World files (TOML): parsed, written and read back unchanged, then checked and built
//! into a world as a throw would.
#![no_main]

use host_sim::campaign::parse_world;
use host_sim::rig::World;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let Ok(world) = parse_world(text) else { return };
    let written = toml::to_string(&world).expect("a parsed world is writable");
    assert_eq!(parse_world(&written).expect("a written world reads back"), world);
    let q0 = firmware::robot::home();
    let _ = World::new(&world, 1, 0, &q0);
});
