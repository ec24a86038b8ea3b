//! URDF files (`eyecatch fk --urdf FILE --tip LINK`): the first line is the tip link, the
//! rest the URDF.
#![no_main]

use host_sim::files::robot_file::parse_urdf;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let (tip, urdf) = text.split_once('\n').unwrap_or((text, ""));
    let Ok(chain) = parse_urdf(urdf, tip) else { return };
    let q = vec![0.0; chain.joints.len()];
    assert!(chain.tool_pose(&q).is_ok());
});
