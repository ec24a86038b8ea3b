//! Scenario files (TOML): exact throws that users and tests can replay.
//!
//! ```toml
//! [[throw]]
//! release_position = [0.1, 1.7, 4.4]   # world frame, m
//! release_velocity = [-0.1, 4.3, -3.5] # m/s
//! spin = [20.0, 0.0, 0.0]              # rad/s, optional (none)
//! seed = 7                             # seed of this throw's world, optional (the campaign's)
//! ```
//!
//! Everything else (the ball's drag, the wind, the thrower's swing, the camera, arm and
//! hand) comes from the world config.

use std::path::Path;

use nalgebra::Vector3;
use serde::Deserialize;

use crate::files::FileError;
use crate::files::config_file::ConfigFileErrorKind;
use crate::world::ball::{Ball, BallState, Spin};
use crate::world::throw::{NOMINAL_DRAG_COEFFICIENT, Scripted, Throw, Windup};

/// One `[[throw]]`.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioThrow {
    /// Release position, m (world).
    pub release_position: [f64; 3],
    /// Release velocity, m/s (world).
    pub release_velocity: [f64; 3],
    /// Spin, rad/s (world).
    #[serde(default)]
    pub spin: Option<[f64; 3]>,
    /// Seed of this throw's world (camera noise, arm, hand, calibration).
    #[serde(default)]
    pub seed: Option<u64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ScenarioFile {
    throw: Vec<ScenarioThrow>,
}

impl ScenarioThrow {
    /// The throw, with the nominal ball and no wind.
    pub fn to_throw(&self) -> Throw {
        let release =
            BallState { p: Vector3::from(self.release_position), v: Vector3::from(self.release_velocity) };
        Throw {
            ball: Ball::paper(NOMINAL_DRAG_COEFFICIENT),
            release,
            target: release.p,
            flight_s: 0.0,
            spin: Spin { rad_s: self.spin.map_or(Vector3::zeros(), Vector3::from), decay_per_s: 0.0 },
            wind_m_s: Vector3::zeros(),
            windup: Windup::DEFAULT,
        }
    }
}

/// What is wrong with a scenario file.
#[derive(Debug)]
pub enum ScenarioErrorKind {
    /// Not readable, or not TOML of these fields (the message has line and column).
    Config(ConfigFileErrorKind),
    /// A value that is not a finite number.
    NotFinite {
        /// Which `[[throw]]`, from 0.
        throw: usize,
        /// Which of its fields.
        field: &'static str,
    },
}

impl std::fmt::Display for ScenarioErrorKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Config(e) => write!(f, "{e}"),
            Self::NotFinite { throw, field } => write!(f, "throw {throw}: {field} must be finite"),
        }
    }
}

/// A bad scenario file: `FILE: problem`.
pub type ScenarioError = FileError<ScenarioErrorKind>;

/// Reads a scenario file; a bad field is named, with its line or its throw.
pub fn load_scenarios(path: &Path) -> Result<Vec<Scripted>, ScenarioError> {
    let error = |kind| FileError { path: path.to_path_buf(), kind };
    let text = std::fs::read_to_string(path)
        .map_err(|e| error(ScenarioErrorKind::Config(ConfigFileErrorKind::Read(e))))?;
    parse_scenarios(&text).map_err(error)
}

/// Parses and checks scenario-file text.
pub fn parse_scenarios(text: &str) -> Result<Vec<Scripted>, ScenarioErrorKind> {
    let file: ScenarioFile =
        toml::from_str(text).map_err(|e| ScenarioErrorKind::Config(ConfigFileErrorKind::Parse(e)))?;
    for (i, t) in file.throw.iter().enumerate() {
        let fields = [
            ("release_position", Some(t.release_position)),
            ("release_velocity", Some(t.release_velocity)),
            ("spin", t.spin),
        ];
        for (field, value) in fields {
            if value.is_some_and(|v| !v.iter().all(|x| x.is_finite())) {
                return Err(ScenarioErrorKind::NotFinite { throw: i, field });
            }
        }
    }
    Ok(file.throw.iter().map(|t| Scripted { throw: t.to_throw(), seed: t.seed }).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_scenario_file_gives_its_throws_and_bad_ones_are_named() {
        let dir = std::env::temp_dir().join(format!("eyecatch-scenarios-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let good = dir.join("good.toml");
        std::fs::write(
            &good,
            "[[throw]]\nrelease_position = [0.1, 1.7, 4.4]\nrelease_velocity = [-0.1, 4.3, -3.5]\n\
             [[throw]]\nrelease_position = [0, 1.8, 4]\nrelease_velocity = [0, 4, -3]\nspin = [20, 0, 0]\nseed = 7\n",
        )
        .unwrap();
        let s = load_scenarios(&good).unwrap();
        assert_eq!(s.len(), 2);
        assert_eq!(s[0].throw.release.v, Vector3::new(-0.1, 4.3, -3.5));
        assert_eq!((s[1].seed, s[1].throw.spin.rad_s.x), (Some(7), 20.0));
        // The flight follows from the release state alone.
        let mut flight = s[0].throw.flight();
        assert!(flight.advance_to(0.5).p.y > 1.7);
        let bad = dir.join("bad.toml");
        std::fs::write(&bad, "[[throw]]\nrelease_position = [0, 1.8]\nrelease_velocity = [0, 4, -3]\n")
            .unwrap();
        let e = load_scenarios(&bad).unwrap_err().to_string();
        assert!(e.contains("bad.toml") && e.contains("release_position"), "{e}");
        std::fs::write(
            &bad,
            "[[throw]]\nrelease_position = [0, 1, 2]\nrelease_velocity = [0, 4, -3]\nspinn = 1\n",
        )
        .unwrap();
        assert!(load_scenarios(&bad).unwrap_err().to_string().contains("spinn"));
        std::fs::write(&bad, "[[throw]]\nrelease_position = [0, 1, nan]\nrelease_velocity = [0, 4, -3]\n")
            .unwrap();
        let e = load_scenarios(&bad).unwrap_err().to_string();
        assert!(e.contains("throw 0: release_position must be finite"), "{e}");
    }
}
