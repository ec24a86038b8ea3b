//! "Ball held" or "ball thrown" (paper Sec. II): the glove-tuned detector tells whether
//! the ball is still in the thrower's hand, so the robot does not move before the release.
//!
//! Evidence per frame: *held* when the glove is seen and the ball is hidden in it or
//! touching it; *thrown* when the ball is seen clear of the glove (or with no glove in
//! view), moving, and — with a glove in view — moving away from it. "Thrown" is declared
//! after `thrown_debounce_frames` consecutive frames of thrown evidence and then latched
//! until [`ReleaseDetector::reset`].

use super::config::VisionConfig;

/// The release decision.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Release {
    /// No glove seen yet and no throw either.
    Unknown,
    /// The ball is in the thrower's hand.
    Held,
    /// The ball has left the hand and is flying (latched).
    Thrown,
}

/// A blob seen in one frame: centroid (sensor px) and area (px).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sighting {
    /// Centroid u, px.
    pub u_px: f64,
    /// Centroid v, px.
    pub v_px: f64,
    /// Area, px.
    pub area_px: u32,
}

impl Sighting {
    fn radius_px(&self) -> f64 {
        libm::sqrt(f64::from(self.area_px) / core::f64::consts::PI)
    }

    fn distance_px(&self, other: &Self) -> f64 {
        libm::hypot(self.u_px - other.u_px, self.v_px - other.v_px)
    }
}

/// The debounced held/thrown state machine.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReleaseDetector {
    state: Release,
    streak: u32,
    last_ball: Option<Sighting>,
    last_separation_px: Option<f64>,
}

impl Default for ReleaseDetector {
    fn default() -> Self {
        Self::new()
    }
}

impl ReleaseDetector {
    /// Before anything was seen.
    pub const fn new() -> Self {
        Self { state: Release::Unknown, streak: 0, last_ball: None, last_separation_px: None }
    }

    /// For the next throw.
    pub fn reset(&mut self) {
        *self = Self::new();
    }

    /// The current decision.
    pub fn state(&self) -> Release {
        self.state
    }

    /// Folds in one frame's sightings.
    pub fn update(
        &mut self,
        config: &VisionConfig,
        ball: Option<&Sighting>,
        glove: Option<&Sighting>,
    ) -> Release {
        if self.state == Release::Thrown {
            return self.state;
        }
        let separation = match (ball, glove) {
            (Some(b), Some(g)) => Some(b.distance_px(g) - b.radius_px() - g.radius_px()),
            _ => None,
        };
        let touching = separation.is_some_and(|s| s <= config.held_distance_px);
        let held = glove.is_some() && (ball.is_none() || touching);
        let moving = match (ball, &self.last_ball) {
            (Some(b), Some(last)) => b.distance_px(last) >= config.thrown_min_speed_px,
            _ => false,
        };
        let receding = match (separation, self.last_separation_px) {
            (Some(now), Some(before)) => now > before,
            (Some(_), None) => false,
            (None, _) => glove.is_none(),
        };
        let thrown = ball.is_some() && !touching && moving && receding;
        if held {
            self.state = Release::Held;
            self.streak = 0;
        } else if thrown {
            self.streak += 1;
            if self.streak >= config.thrown_debounce_frames {
                self.state = Release::Thrown;
            }
        } else {
            self.streak = 0;
        }
        self.last_ball = ball.copied();
        self.last_separation_px = separation;
        self.state
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(u: f64, v: f64, area: u32) -> Sighting {
        Sighting { u_px: u, v_px: v, area_px: area }
    }

    #[test]
    fn a_scripted_release_is_declared_once_debounced() {
        let config = VisionConfig::default();
        let mut d = ReleaseDetector::new();
        let glove = at(200.0, 200.0, 2000); // radius ≈ 25 px
        // Held: ball inside the glove, or hidden by it; the hand swings (ball moves with it).
        for k in 0..10 {
            let swing = f64::from(k) * 3.0;
            let g = at(200.0 + swing, 200.0, 2000);
            let ball = (k % 3 != 0).then(|| at(215.0 + swing, 195.0, 300));
            assert_eq!(d.update(&config, ball.as_ref(), Some(&g)), Release::Held, "frame {k}");
        }
        // Release: the ball leaves, the glove stays; thrown after 3 frames of evidence.
        let mut states = heapless::Vec::<Release, 8>::new();
        for k in 1..=6 {
            let ball = at(230.0 + 12.0 * f64::from(k), 190.0 - 6.0 * f64::from(k), 300);
            states.push(d.update(&config, Some(&ball), Some(&glove))).unwrap();
        }
        // Frame 1 still touches (separation ≤ 12 px); 2, 3, 4 are evidence.
        assert_eq!(
            states.as_slice(),
            &[Release::Held, Release::Held, Release::Held, Release::Thrown, Release::Thrown, Release::Thrown]
        );
        // Latched: the glove coming back does not undo it.
        assert_eq!(d.update(&config, None, Some(&glove)), Release::Thrown);
    }

    #[test]
    fn a_still_ball_beside_the_glove_or_jitter_is_not_a_throw() {
        let config = VisionConfig::default();
        let mut d = ReleaseDetector::new();
        let glove = at(200.0, 200.0, 2000);
        for k in 0..20 {
            // A ball lying 60 px away, jittering by half a pixel: not moving away.
            let ball = at(260.0 + 0.5 * f64::from(k % 2), 200.0, 300);
            assert_ne!(d.update(&config, Some(&ball), Some(&glove)), Release::Thrown);
        }
        // Two frames of flight then lost: not enough evidence.
        let mut d = ReleaseDetector::new();
        d.update(&config, None, Some(&glove));
        d.update(&config, Some(&at(260.0, 190.0, 300)), Some(&glove));
        d.update(&config, Some(&at(275.0, 185.0, 300)), Some(&glove));
        d.update(&config, None, None);
        assert_eq!(d.update(&config, None, Some(&glove)), Release::Held);
    }
}
