//! One sighting of the ball and the fixed-capacity buffer of sightings.

use nalgebra::{UnitQuaternion, Vector2, Vector3};
use serde::{Deserialize, Serialize};

use super::{EstimateError, ObservationField};

/// The ball seen at time t from a camera at c with rotation R: s = (X, Y) normalized.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Observation {
    /// Time since the first observation (the trajectory's t = 0), s.
    pub t_s: f64,
    /// Camera centre in the world, m.
    pub c: Vector3<f64>,
    /// Camera-to-world rotation R_c (a quaternion keeps the buffer within its budget).
    pub r: UnitQuaternion<f64>,
    /// Normalized image coordinates of the ball's centre.
    pub s: Vector2<f64>,
}

impl Observation {
    /// The ray direction in the world, d = R s̃ with s̃ = (X, Y, 1) (not normalized).
    pub fn ray(&self) -> Vector3<f64> {
        self.r * Vector3::new(self.s.x, self.s.y, 1.0)
    }

    /// The first non-finite field, if any.
    pub fn non_finite_field(&self) -> Option<ObservationField> {
        let finite = |xs: &[f64]| xs.iter().all(|x| x.is_finite());
        if !self.t_s.is_finite() {
            Some(ObservationField::Time)
        } else if !finite(self.c.as_slice()) {
            Some(ObservationField::CameraPosition)
        } else if !finite(self.r.coords.as_slice()) {
            Some(ObservationField::CameraRotation)
        } else if !finite(self.s.as_slice()) {
            Some(ObservationField::ImagePoint)
        } else {
            None
        }
    }
}

/// Checks that `o`, offered at `index` after a sighting at `previous_s`, is finite and
/// not earlier (t ≥ 0 for the first, with `previous_s` = 0).
fn check_next(index: usize, o: &Observation, previous_s: f64) -> Result<(), EstimateError> {
    if let Some(field) = o.non_finite_field() {
        return Err(EstimateError::NonFiniteObservation { index, field });
    }
    if o.t_s < previous_s {
        return Err(EstimateError::OutOfOrder { index, t_s: o.t_s, previous_s });
    }
    Ok(())
}

/// Checks `observations` as [`ObservationBuffer::push`] would: finite, t ≥ 0, in time order.
pub fn check_sequence(observations: &[Observation]) -> Result<(), EstimateError> {
    let mut previous_s = 0.0;
    for (index, o) in observations.iter().enumerate() {
        check_next(index, o, previous_s)?;
        previous_s = o.t_s;
    }
    Ok(())
}

/// Sightings in time order, at most `N`. Overflow policy: the earliest `N` are kept and
/// later ones are rejected with [`EstimateError::BufferFull`] and counted, so indices of a
/// frozen snapshot (a prefix) stay valid. At 130 fps, 512 sightings are ~4 s of flight.
#[derive(Clone, Debug, Default)]
pub struct ObservationBuffer<const N: usize = 512> {
    observations: heapless::Vec<Observation, N>,
    rejected: u32,
}

impl<const N: usize> ObservationBuffer<N> {
    /// Observations it holds at most.
    pub const CAPACITY: usize = N;

    /// An empty buffer.
    pub const fn new() -> Self {
        Self { observations: heapless::Vec::new(), rejected: 0 }
    }

    /// Appends a sighting after checking it; a rejected one is counted, never stored.
    pub fn push(&mut self, o: Observation) -> Result<(), EstimateError> {
        let index = self.observations.len();
        let previous_s = self.observations.last().map_or(0.0, |p| p.t_s);
        let stored = check_next(index, &o, previous_s)
            .and_then(|()| self.observations.push(o).map_err(|_| EstimateError::BufferFull { capacity: N }));
        if stored.is_err() {
            self.rejected = self.rejected.saturating_add(1);
        }
        stored
    }

    /// The stored sightings, oldest first.
    pub fn as_slice(&self) -> &[Observation] {
        &self.observations
    }

    /// Number stored.
    pub fn len(&self) -> usize {
        self.observations.len()
    }

    /// Nothing stored.
    pub fn is_empty(&self) -> bool {
        self.observations.is_empty()
    }

    /// Sightings offered but not stored (bad, out of order, or over capacity).
    pub fn rejected(&self) -> u32 {
        self.rejected
    }

    /// Empties the buffer for the next throw.
    pub fn clear(&mut self) {
        self.observations.clear();
        self.rejected = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn obs(t_s: f64) -> Observation {
        Observation { t_s, c: Vector3::zeros(), r: UnitQuaternion::identity(), s: Vector2::new(0.1, -0.2) }
    }

    #[test]
    fn overflow_keeps_the_earliest_and_counts_the_rest() {
        let mut b = ObservationBuffer::<4>::new();
        for i in 0..4 {
            b.push(obs(i as f64)).unwrap();
        }
        assert_eq!(b.push(obs(9.0)), Err(EstimateError::BufferFull { capacity: 4 }));
        assert_eq!(b.push(obs(10.0)), Err(EstimateError::BufferFull { capacity: 4 }));
        assert_eq!(b.len(), 4);
        assert_eq!(b.rejected(), 2);
        assert_eq!(b.as_slice()[3].t_s, 3.0);
    }

    #[test]
    fn bad_sightings_are_named_and_not_stored() {
        let mut b = ObservationBuffer::<8>::new();
        b.push(obs(0.5)).unwrap();
        let mut o = obs(0.6);
        o.s.y = f64::NAN;
        assert_eq!(
            b.push(o),
            Err(EstimateError::NonFiniteObservation { index: 1, field: ObservationField::ImagePoint })
        );
        assert!(matches!(b.push(obs(0.4)), Err(EstimateError::OutOfOrder { index: 1, .. })));
        assert!(matches!(b.push(obs(-0.1)), Err(EstimateError::OutOfOrder { .. })));
        assert_eq!((b.len(), b.rejected()), (1, 3));
    }

    #[test]
    fn the_default_capacity_holds_a_long_flight() {
        assert!(ObservationBuffer::<512>::new().observations.capacity() >= 512);
        let default: ObservationBuffer = ObservationBuffer::new();
        assert_eq!(default.observations.capacity(), 512);
    }
}
