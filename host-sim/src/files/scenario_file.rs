//! Scenario files (TOML): exact throws that users and tests can replay.
//!
//! ```toml
//! format = 1                           # optional (docs/configuration.md#format-versions)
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

use crate::files::config_file::ConfigFileErrorKind;
use crate::files::format::{FileFormat, read_format};
use crate::files::{FileError, SizeLimit, read_text_bounded};
use crate::world::ball::{Ball, BallState, Spin};
use crate::world::throw::{NOMINAL_DRAG_COEFFICIENT, Scripted, Throw, Windup};
use crate::world::thrower::MAX_SPIN_REV_S;

/// The most throws a scenario file may hold: ten times the README's campaign. Parsing
/// costs about 3.5 KiB a throw, so they are counted before the file is parsed.
pub const MAX_THROWS: usize = 10_000;

/// The largest scenario file read: [`MAX_THROWS`] throws of about 110 bytes, with room
/// for comments.
pub const MAX_FILE: SizeLimit = SizeLimit { kind: "a scenario file", bytes: 2 << 20 };

/// The scenario file's format.
pub const FORMAT: FileFormat = FileFormat { kind: "scenario", current: 1 };

/// One `[[throw]]`.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioThrow {
    /// Release position, m (world).
    #[serde(deserialize_with = "firmware::config::exact::array")]
    pub release_position: [f64; 3],
    /// Release velocity, m/s (world).
    #[serde(deserialize_with = "firmware::config::exact::array")]
    pub release_velocity: [f64; 3],
    /// Spin, rad/s (world).
    #[serde(default, deserialize_with = "firmware::config::exact::option_array")]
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

/// Fastest release a scenario may give, m/s (a pitched baseball is 45).
pub const MAX_RELEASE_SPEED_M_S: f64 = 50.0;

impl ScenarioThrow {
    /// A release a real cell can have: in front of the robot (the thrower stands at +z),
    /// above the floor, within 20 m, slower than [`MAX_RELEASE_SPEED_M_S`], spinning at
    /// most the thrower's [`MAX_SPIN_REV_S`]. The field and the requirement it breaks.
    pub fn check(&self) -> Result<(), (&'static str, &'static str)> {
        let [x, y, z] = self.release_position;
        if !(x.abs() <= 20.0 && (0.0..=5.0).contains(&y) && z > 0.5 && z <= 20.0) {
            return Err((
                "release_position",
                "must be finite and a release in front of the robot: z in (0.5, 20] m, y (height) in [0, 5] m, |x| ≤ 20 m",
            ));
        }
        let norm = |v: [f64; 3]| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        if !norm(self.release_velocity).is_finite() || norm(self.release_velocity) > MAX_RELEASE_SPEED_M_S {
            return Err(("release_velocity", "must be finite and at most 50 m/s"));
        }
        if self
            .spin
            .is_some_and(|w| !norm(w).is_finite() || norm(w) > MAX_SPIN_REV_S * 2.0 * core::f64::consts::PI)
        {
            return Err(("spin", "must be finite and at most 20 rev/s (125.7 rad/s)"));
        }
        Ok(())
    }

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
    /// Not readable, of a format not read, or not TOML of these fields (the message has line
    /// and column).
    Config(ConfigFileErrorKind),
    /// More than [`MAX_THROWS`] throws.
    TooManyThrows,
    /// A value no real throw has (NaN included).
    Implausible {
        /// Which `[[throw]]`, from 0.
        throw: usize,
        /// Which of its fields.
        field: &'static str,
        /// What is required of it.
        requirement: &'static str,
    },
}

impl std::fmt::Display for ScenarioErrorKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Config(e) => write!(f, "{e}"),
            Self::TooManyThrows => {
                write!(f, "more than {MAX_THROWS} throws, the most a scenario file may hold (split it)")
            }
            Self::Implausible { throw, field, requirement } => {
                write!(f, "throw {throw}: {field} {requirement}")
            }
        }
    }
}

/// A bad scenario file: `FILE: problem`.
pub type ScenarioError = FileError<ScenarioErrorKind>;

/// Reads a scenario file; a bad field is named, with its line or its throw.
pub fn load_scenarios(path: &Path) -> Result<Vec<Scripted>, ScenarioError> {
    let error = |kind| FileError { path: path.to_path_buf(), kind };
    let text = read_text_bounded(path, MAX_FILE)
        .map_err(|e| error(ScenarioErrorKind::Config(ConfigFileErrorKind::Read(e))))?;
    parse_scenarios(&text).map_err(error)
}

/// Parses and checks scenario-file text.
pub fn parse_scenarios(text: &str) -> Result<Vec<Scripted>, ScenarioErrorKind> {
    if text.lines().filter(|l| is_throw_header(l)).count() > MAX_THROWS {
        return Err(ScenarioErrorKind::TooManyThrows);
    }
    let text =
        read_format(text, FORMAT).map_err(|e| ScenarioErrorKind::Config(ConfigFileErrorKind::Format(e)))?;
    let file: ScenarioFile =
        toml::from_str(&text).map_err(|e| ScenarioErrorKind::Config(ConfigFileErrorKind::Parse(e)))?;
    // Throws written as one inline array have no headers to count.
    if file.throw.len() > MAX_THROWS {
        return Err(ScenarioErrorKind::TooManyThrows);
    }
    for (i, t) in file.throw.iter().enumerate() {
        t.check().map_err(|(field, requirement)| ScenarioErrorKind::Implausible {
            throw: i,
            field,
            requirement,
        })?;
    }
    Ok(file.throw.iter().map(|t| Scripted { throw: t.to_throw(), seed: t.seed }).collect())
}

/// A `[[throw]]` table header (TOML allows blanks inside the brackets and a comment after).
fn is_throw_header(line: &str) -> bool {
    let header = line.split('#').next().unwrap_or_default().trim();
    header.strip_prefix("[[").and_then(|h| h.strip_suffix("]]")).is_some_and(|name| name.trim() == "throw")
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
        // Finite, but no cell has it: behind the robot, underground, 10⁹ rad/s of spin.
        for (release, said) in [
            ("release_position = [0, 1.8, -4]\nrelease_velocity = [0, 4, 3]", "throw 0: release_position"),
            ("release_position = [0, -1, 4]\nrelease_velocity = [0, 4, -3]", "throw 0: release_position"),
            ("release_position = [0, 1.8, 4]\nrelease_velocity = [0, 400, -3]", "throw 0: release_velocity"),
            (
                "release_position = [0, 1.8, 4]\nrelease_velocity = [0, 4, -3]\nspin = [1e9, 0, 0]",
                "throw 0: spin",
            ),
        ] {
            std::fs::write(&bad, format!("[[throw]]\n{release}\n")).unwrap();
            let e = load_scenarios(&bad).unwrap_err().to_string();
            assert!(e.contains(said) && e.contains("must be finite and"), "{release}: {e}");
        }
    }

    #[test]
    fn files_beyond_the_most_throws_or_bytes_are_refused() {
        let dir = std::env::temp_dir().join(format!("eyecatch-scenarios-limits-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("many.toml");
        let one = "[[throw]]\nrelease_position = [0, 1.8, 4]\nrelease_velocity = [0, 4, -3]\n";
        std::fs::write(&path, one.repeat(MAX_THROWS)).unwrap();
        assert_eq!(load_scenarios(&path).unwrap().len(), MAX_THROWS);
        // Counted by their headers, however written, and as one inline array.
        let spaced =
            "[[ throw ]] # the last\nrelease_position = [0, 1.8, 4]\nrelease_velocity = [0, 4, -3]\n";
        std::fs::write(&path, one.repeat(MAX_THROWS) + spaced).unwrap();
        let e = load_scenarios(&path).unwrap_err();
        assert!(matches!(e.kind, ScenarioErrorKind::TooManyThrows), "{e}");
        let inline = "{ release_position = [0, 1.8, 4], release_velocity = [0, 4, -3] },";
        std::fs::write(&path, format!("throw = [{}]\n", inline.repeat(MAX_THROWS + 1))).unwrap();
        let e = load_scenarios(&path).unwrap_err();
        assert!(
            e.to_string().ends_with("more than 10000 throws, the most a scenario file may hold (split it)")
        );
        // One byte over the size, and endless.
        std::fs::write(&path, format!("#{}\n", "x".repeat(MAX_FILE.bytes as usize - 1))).unwrap();
        let e = load_scenarios(&path).unwrap_err().to_string();
        assert!(e.contains("too large: more than 2 MiB, the most a scenario file may be"), "{e}");
        let e = load_scenarios(Path::new("/dev/zero")).unwrap_err().to_string();
        assert!(e.starts_with("/dev/zero: too large"), "{e}");
        std::fs::remove_dir_all(dir).unwrap();
    }
}
