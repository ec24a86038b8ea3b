//! Gaussian measurement noise from the world's seeded RNG streams.

use rand::{Rng, RngExt};

/// Two independent standard normal samples by the Box–Muller transform:
/// z₀ = √(−2 ln u₁) cos 2πu₂, z₁ = √(−2 ln u₁) sin 2πu₂.
pub fn standard_normal_pair(rng: &mut impl Rng) -> (f64, f64) {
    // u₁ in (0, 1], so the logarithm is finite.
    let u1 = 1.0 - rng.random::<f64>();
    let u2 = rng.random::<f64>();
    let radius = libm::sqrt(-2.0 * libm::log(u1));
    let angle = 2.0 * core::f64::consts::PI * u2;
    (radius * libm::cos(angle), radius * libm::sin(angle))
}

/// A sample uniform in [lo, hi).
pub fn uniform(rng: &mut impl Rng, lo: f64, hi: f64) -> f64 {
    lo + (hi - lo) * rng.random::<f64>()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn samples_have_unit_variance_and_no_correlation() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let n = 100_000;
        let (mut sum, mut sum_sq, mut cross) = (0.0, 0.0, 0.0);
        for _ in 0..n {
            let (a, b) = standard_normal_pair(&mut rng);
            sum += a + b;
            sum_sq += a * a + b * b;
            cross += a * b;
        }
        let m = 2.0 * n as f64;
        assert!((sum / m).abs() < 0.01);
        assert!((sum_sq / m - 1.0).abs() < 0.01);
        assert!((cross / n as f64).abs() < 0.01);
    }

    #[test]
    fn uniform_stays_in_range() {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        for _ in 0..1000 {
            let x = uniform(&mut rng, -0.2, 0.3);
            assert!((-0.2..0.3).contains(&x));
        }
    }
}
