//! Observation files (CSV): accepted observations survive a write and a read bit for bit.
#![no_main]

use host_sim::files::obs_csv::{parse_observations, write_observations};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(observations) = parse_observations(data) else { return };
    let mut written = Vec::new();
    write_observations(&mut written, &observations).expect("writes to memory");
    let again = parse_observations(&written).expect("written observations read back");
    let bits = |o: &[firmware::estimate::Observation]| -> Vec<u64> {
        o.iter()
            .flat_map(|o| {
                let q = o.r.quaternion();
                [o.t_s, o.c.x, o.c.y, o.c.z, q.w, q.i, q.j, q.k, o.s.x, o.s.y]
            })
            .map(f64::to_bits)
            .collect()
    };
    assert_eq!(bits(&again), bits(&observations));
});
