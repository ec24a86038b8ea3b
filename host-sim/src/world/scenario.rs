//! The demo scenario: one throw watched by the hand camera during the paper's baseline
//! move (Sec. IV-A), as the estimator will see it.
//!
//! The camera starts at the hand's home position, looks at the true ball in every frame,
//! and reports the true centre's projection plus Gaussian pixel noise. RNG streams of the
//! seed: 0 the throw, 1 the image noise, so changing one never reshuffles the other.

use firmware::estimate::Observation;
use nalgebra::{UnitQuaternion, Vector2, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::ball::BallState;
use super::camera::{BaselineMove, FOCAL_PX, FRAME_RATE_HZ, look_at, project};
use super::noise::standard_normal_pair;
use super::throw::Throw;

/// Where the camera starts: the hand's home position, m (world).
pub const CAMERA_START: Vector3<f64> = Vector3::new(0.0, 1.0, 0.8);

/// Time from release to the first sighting (the detector finding the ball), s.
pub const FIRST_SIGHTING_S: f64 = 0.1;

/// How long the ball is watched from the first sighting, s.
pub const WATCH_S: f64 = 0.9;

/// Image noise per coordinate, px (1σ).
pub const NOISE_PX: f64 = 0.5;

/// A simulated throw and what the camera saw of it.
#[derive(Clone, Debug, PartialEq)]
pub struct Scenario {
    /// The seed it came from.
    pub seed: u64,
    /// The throw.
    pub throw: Throw,
    /// The camera's move, from the first sighting.
    pub camera: BaselineMove,
    /// The ball's true state at the first sighting: the estimator's t = 0.
    pub truth: BallState,
    /// The sightings, t counted from the first.
    pub observations: Vec<Observation>,
}

impl Scenario {
    /// The scenario of `seed`. A frame in which the ball is not in front of the camera
    /// gives no sighting (it cannot happen in this geometry, but the world does not assume it).
    pub fn simulate(seed: u64) -> Self {
        let mut throw_rng = ChaCha8Rng::seed_from_u64(seed);
        throw_rng.set_stream(0);
        let mut noise_rng = ChaCha8Rng::seed_from_u64(seed);
        noise_rng.set_stream(1);

        let throw = Throw::random(&mut throw_rng);
        let mut flight = throw.flight();
        let truth = flight.advance_to(FIRST_SIGHTING_S);
        let camera = BaselineMove::paper(CAMERA_START);
        let sigma = NOISE_PX / FOCAL_PX;
        let frames = libm::floor(WATCH_S * FRAME_RATE_HZ) as u32;
        let mut observations = Vec::new();
        for k in 0..frames {
            let t_s = k as f64 / FRAME_RATE_HZ;
            let ball = flight.advance_to(FIRST_SIGHTING_S + t_s).p;
            let c = camera.position_at(t_s);
            let (nx, ny) = standard_normal_pair(&mut noise_rng);
            let Some(r) = look_at(&c, &ball) else { continue };
            let Some(s) = project(&r, &c, &ball) else { continue };
            observations.push(Observation {
                t_s,
                c,
                r: UnitQuaternion::from_rotation_matrix(&r),
                s: s + Vector2::new(nx, ny) * sigma,
            });
        }
        Self { seed, throw, camera, truth, observations }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_camera_sees_the_whole_watch_from_the_first_sighting() {
        let scenario = Scenario::simulate(1);
        let obs = &scenario.observations;
        assert_eq!(obs.len(), 117);
        assert_eq!(obs[0].t_s, 0.0);
        assert!((obs[116].t_s - 116.0 / 130.0).abs() < 1e-15);
        assert_eq!(obs[0].c, CAMERA_START);
        assert!((obs[116].c - (CAMERA_START + Vector3::new(0.3, 0.0, 0.0))).norm() < 1e-15);
        // The camera looks at the ball: only noise is left in the image, a few pixels at most.
        let worst_px = obs.iter().map(|o| o.s.norm() * FOCAL_PX).fold(0.0, f64::max);
        assert!(worst_px > 0.0 && worst_px < 3.0, "{worst_px}");
        // Reprojecting the truth through the reported pose gives back the image point.
        let mut flight = scenario.throw.flight();
        for o in obs {
            let p = flight.advance_to(FIRST_SIGHTING_S + o.t_s).p;
            let p_c = o.r.inverse() * (p - o.c);
            let s = Vector2::new(p_c.x / p_c.z, p_c.y / p_c.z);
            assert!((s - o.s).norm() * FOCAL_PX < 3.0);
            assert!(p_c.z > 0.2);
        }
    }

    #[test]
    fn a_seed_gives_the_same_world_and_another_seed_another() {
        assert_eq!(Scenario::simulate(7), Scenario::simulate(7));
        assert_ne!(Scenario::simulate(7).throw, Scenario::simulate(8).throw);
    }

    #[test]
    fn the_noise_has_the_configured_size() {
        let obs = Scenario::simulate(2).observations;
        let mean_sq: f64 = obs.iter().map(|o| o.s.norm_squared()).sum::<f64>() / (2 * obs.len()) as f64;
        let rms_px = libm::sqrt(mean_sq) * FOCAL_PX;
        assert!((rms_px - NOISE_PX).abs() < 0.1, "{rms_px}");
    }
}
