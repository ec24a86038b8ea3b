//! eyecatch integration tests: end-to-end, determinism and estimation against the simulated world, in `tests/`.
