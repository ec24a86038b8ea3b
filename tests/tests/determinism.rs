//! The firmware's outputs are a pure function of its inputs: the same bits on every run,
//! on any thread, and — since every transcendental goes through libm and Rust neither
//! fuses nor reorders IEEE operations — on every platform, which the golden digest pins.

use firmware::config::EstimatorConfig;
use firmware::estimate::{self, BallEstimate};
use host_sim::world::scenario::Scenario;

/// The 64-bit FNV-1a hash: small, fixed, and the same on every platform.
struct Fnv1a(u64);

impl Fnv1a {
    fn new() -> Self {
        Self(0xcbf2_9ce4_8422_2325)
    }

    fn eat(&mut self, bytes: &[u8]) {
        for &byte in bytes {
            self.0 = (self.0 ^ u64::from(byte)).wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
}

/// FNV-1a over the bits of everything an estimate reports.
fn digest(estimates: &[BallEstimate]) -> u64 {
    let mut h = Fnv1a::new();
    let mut eat = |x: u64| h.eat(&x.to_le_bytes());
    for e in estimates {
        e.params
            .iter()
            .chain(e.covariance.iter())
            .chain([&e.residual_rms, &e.sigma])
            .for_each(|x| eat(x.to_bits()));
        eat(u64::from(e.iterations));
        eat(e.observations as u64);
    }
    h.0
}

fn estimates(seeds: std::ops::Range<u64>) -> Vec<BallEstimate> {
    let config = EstimatorConfig::default();
    seeds
        .flat_map(|seed| {
            let obs = Scenario::simulate(seed).observations;
            [40, obs.len()].map(|n| estimate::solve(&config, &obs[..n], None).expect("solvable"))
        })
        .collect()
}

#[test]
fn the_same_inputs_give_the_same_bits_on_any_thread() {
    let here = digest(&estimates(0..20));
    let threads: Vec<_> = (0..4).map(|_| std::thread::spawn(|| digest(&estimates(0..20)))).collect();
    for t in threads {
        assert_eq!(t.join().expect("thread"), here);
    }
}

/// Pinned output of a fixed campaign. A deliberate numerical change to the estimator or
/// to host-sim's world moves it: update the constant in the same commit and say why.
#[test]
fn golden_digest() {
    assert_eq!(digest(&estimates(0..5)), GOLDEN, "{:#018x}", digest(&estimates(0..5)));
}

const GOLDEN: u64 = 0xfd15_57e9_1e21_7e44;

/// FNV-1a over every bit of every tick's outputs of one simulated catch (their postcard
/// encoding, as a log records them): commands, RoI, phase, fault, work and telemetry; then
/// over the contact phase's truth (the ball's state, what it touched, the cage, the check
/// move), so that the contact physics is pinned too.
fn catch_digest(seed: u64) -> u64 {
    use host_sim::rig::{Recorders, run_throw_recorded};
    use host_sim::world::config::WorldConfig;
    let mut trace = Vec::new();
    let recorders = Recorders { trace: Some(&mut trace), ..Default::default() };
    let report = run_throw_recorded(
        &WorldConfig::default(),
        &firmware::catcher::CatcherConfig::default(),
        seed,
        0,
        recorders,
    )
    .expect("runs");
    let mut h = Fnv1a::new();
    let mut fold = |bytes: &[u8]| h.eat(bytes);
    for o in &trace {
        fold(&postcard::to_stdvec(o).expect("encodes"));
    }
    let contact: Vec<_> = report.truth.iter().filter(|s| s.contact_phase).collect();
    assert!(contact.len() > 100, "the catch reaches the contact phase");
    for s in contact {
        for x in s.ball_p.iter().chain(s.ball_v.iter()).chain([s.impulse_n_s, s.finger_load].iter()) {
            fold(&x.to_bits().to_le_bytes());
        }
        fold(&[s.touches, s.near_bodies, u8::from(s.in_cage), u8::from(s.check_move)]);
    }
    h.0
}

/// A whole catch — world, vision, estimator, planner, servo — gives the same bits on any
/// thread, and the bits pinned here.
#[test]
fn a_simulated_catch_gives_the_same_bits_on_any_thread_and_the_golden_ones() {
    let here = catch_digest(3);
    let there = std::thread::spawn(|| catch_digest(3)).join().expect("thread");
    assert_eq!(here, there);
    assert_eq!(here, CATCH_GOLDEN, "{here:#018x}");
}

/// Pinned like [`GOLDEN`]: a deliberate change to the firmware or the world moves it.
/// Re-pinned for the default prior refitted at the firmware's origin (the first sighting
/// less the release lead), and the hold that gives way once the fingers stop.
const CATCH_GOLDEN: u64 = 0xdcf7_8840_a44e_3e71;
