//! The damped pseudo-inverse against the Moore–Penrose identities, for random Jacobians
//! (property tests): exact where the matrix is well conditioned, bounded where it is not.

use firmware::linalg::{damped_pseudo_inverse, singular_values};
use nalgebra::{SMatrix, Vector6};
use proptest::prelude::*;

fn jacobian() -> impl Strategy<Value = SMatrix<f64, 6, 7>> {
    proptest::collection::vec(-2.0f64..2.0, 42).prop_map(|v| SMatrix::<f64, 6, 7>::from_column_slice(&v))
}

proptest! {
    // A fixed seed: CI runs the same cases every time (change it to explore others).
    #![proptest_config(ProptestConfig {
        cases: 400,
        rng_seed: proptest::test_runner::RngSeed::Fixed(0x5eed),
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    #[test]
    fn moore_penrose_identities_hold_when_well_conditioned(j in jacobian()) {
        let (p, sigma_min) = damped_pseudo_inverse(&j, 0.05, 0.1, 60).unwrap();
        prop_assume!(sigma_min >= 0.05);
        let scale = j.norm().max(1.0);
        prop_assert!((j * p * j - j).norm() <= 1e-10 * scale);
        prop_assert!((p * j * p - p).norm() <= 1e-10 * p.norm().max(1.0));
        prop_assert!((j * p - SMatrix::<f64, 6, 6>::identity()).norm() <= 1e-10);
        let pj = p * j;
        prop_assert!((pj - pj.transpose()).norm() <= 1e-10);
    }

    #[test]
    fn a_rank_deficient_jacobian_gets_a_bounded_inverse(j in jacobian(), w in proptest::collection::vec(-1.0f64..1.0, 6)) {
        // Make the last row a combination of the others: rank ≤ 5.
        let mut j = j;
        let combo = (0..5).fold(nalgebra::RowSVector::<f64, 7>::zeros(), |acc, r| acc + j.row(r) * w[r]);
        j.set_row(5, &combo);
        let (p, sigma_min) = damped_pseudo_inverse(&j, 0.05, 0.1, 60).unwrap();
        prop_assert!(sigma_min < 1e-9);
        let norm = singular_values(&p, 60).unwrap()[0];
        prop_assert!(norm <= 1.0 / (2.0 * 0.1) + 1e-9, "‖J⁺‖ = {}", norm);
        prop_assert!((p * Vector6::repeat(1.0)).iter().all(|x| x.is_finite()));
    }
}
