//! Camera calibration files (ROS / OpenCV YAML): accepted intrinsics are valid and
//! writable as the `[camera]` table.
#![no_main]

use host_sim::files::calibration::{camera_toml, parse_calibration};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let Ok(intrinsics) = parse_calibration(text) else { return };
    assert!(intrinsics.validate().is_ok());
    camera_toml(&intrinsics).expect("valid intrinsics are writable");
});
