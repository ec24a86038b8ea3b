//! Bounded reads, and each file kind's fixed-length arrays refusing extra and missing
//! elements (issue 16, defects 7 and 3: serde's own arrays ignored extra ones).

use std::path::Path;

use super::{ReadError, SizeLimit, config_file, read_bounded, read_text_bounded, robot_file, scenario_file};
use crate::world::config::WorldConfig;

/// Every fixed-length array in the TOML `text`, one at a time, given one element too many
/// (a string, as in `[.., "junk"]`) and one too few: `parse` must refuse each with
/// serde's `invalid length` and the true count. Arrays of tables (read into `Vec`s) keep
/// their lengths; the arrays inside them are checked. Returns how many were checked.
fn assert_every_array_has_its_length_checked(
    text: &str,
    parse: impl Fn(&str) -> Result<(), String>,
) -> usize {
    fn arrays(value: &toml::Value, path: &mut Vec<String>, out: &mut Vec<(Vec<String>, usize)>) {
        match value {
            toml::Value::Table(t) => t.iter().for_each(|(k, v)| {
                path.push(k.clone());
                arrays(v, path, out);
                path.pop();
            }),
            toml::Value::Array(a) => {
                if !a.iter().any(|v| v.is_table()) {
                    out.push((path.clone(), a.len()));
                }
                for (i, v) in a.iter().enumerate() {
                    path.push(i.to_string());
                    arrays(v, path, out);
                    path.pop();
                }
            }
            _ => {}
        }
    }
    fn at<'a>(value: &'a mut toml::Value, path: &[String]) -> &'a mut Vec<toml::Value> {
        let node = path.iter().fold(value, |node, key| match node {
            toml::Value::Table(t) => &mut t[key],
            toml::Value::Array(a) => &mut a[key.parse::<usize>().unwrap()],
            _ => unreachable!("{path:?}"),
        });
        node.as_array_mut().unwrap()
    }
    let root: toml::Value = toml::from_str(text).unwrap();
    let mut found = Vec::new();
    arrays(&root, &mut Vec::new(), &mut found);
    for (path, len) in &found {
        for (change, expected) in [(1isize, len + 1), (-1, len - 1)] {
            let mut doc = root.clone();
            let array = at(&mut doc, path);
            if change > 0 {
                array.push(toml::Value::String("junk".into()));
            } else {
                array.pop();
            }
            let e = parse(&toml::to_string(&doc).unwrap()).expect_err(&format!("{path:?} with {expected}"));
            assert!(
                e.contains(&format!("invalid length {expected}, expected an array of length {len}")),
                "{path:?}: {e}"
            );
        }
    }
    found.len()
}

#[test]
fn every_fixed_length_array_of_the_firmware_config_refuses_extra_and_missing_elements() {
    let text = config_file::to_toml(&config_file::ConfigFile::default()).unwrap();
    let checked = assert_every_array_has_its_length_checked(&text, |t| {
        config_file::parse_config(t).map(|_| ()).map_err(|e| e.to_string())
    });
    // Gravity, 2 catch-region corners, home and 4 joint limits, the hand's open and closed
    // goals, the prior's mean, its covariance and its 6 rows, 2 redundancy weights.
    assert_eq!(checked, 20);
}

#[test]
fn every_fixed_length_array_of_the_world_file_refuses_extra_and_missing_elements() {
    let text = toml::to_string(&WorldConfig::default()).unwrap();
    let checked = assert_every_array_has_its_length_checked(&text, |t| {
        toml::from_str::<WorldConfig>(t).map(|_| ()).map_err(|e| e.to_string())
    });
    // The camera's lighting gradient and light direction, the distractors' region
    // corners, the glove's semi-axes, the ball's and the glove's colours, the arm's 4
    // joint limits.
    assert_eq!(checked, 11);
}

#[test]
fn every_fixed_length_array_of_a_scenario_throw_refuses_extra_and_missing_elements() {
    let text =
        "release_position = [0.1, 1.7, 4.4]\nrelease_velocity = [-0.1, 4.3, -3.5]\nspin = [20.0, 0.0, 0.0]\n";
    let checked = assert_every_array_has_its_length_checked(text, |t| {
        toml::from_str::<scenario_file::ScenarioThrow>(t).map(|_| ()).map_err(|e| e.to_string())
    });
    assert_eq!(checked, 3);
}

#[test]
fn every_fixed_length_array_of_a_robot_file_refuses_extra_and_missing_elements() {
    let text = "[base]\nxyz = [0.0, 0.0, 0.5]\nrpy = [0.0, 0.0, 0.0]\n[tool]\nxyz = [0.0, 0.0, 0.1]\n\
                [[joint]]\ntype = \"revolute\"\nxyz = [0.0, 0.0, 0.3]\nrpy = [0.0, 0.0, 0.0]\naxis = [0.0, 0.0, 1.0]\n";
    let checked = assert_every_array_has_its_length_checked(text, |t| {
        robot_file::parse_robot_toml(t).map(|_| ()).map_err(|e| e.to_string())
    });
    assert_eq!(checked, 6);
}

const TINY: SizeLimit = SizeLimit { kind: "a test file", bytes: 4 << 20 };

#[test]
fn a_file_up_to_its_limit_is_read_and_one_byte_more_is_refused() {
    let dir = std::env::temp_dir().join(format!("eyecatch-files-limit-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("f");
    std::fs::write(&path, vec![b'a'; TINY.bytes as usize]).unwrap();
    assert_eq!(read_text_bounded(&path, TINY).unwrap().len() as u64, TINY.bytes);
    std::fs::write(&path, vec![b'a'; TINY.bytes as usize + 1]).unwrap();
    let e = read_bounded(&path, TINY).unwrap_err();
    assert!(matches!(e, ReadError::TooLarge(l) if l == TINY), "{e}");
    assert_eq!(e.to_string(), "too large: more than 4 MiB, the most a test file may be");
    std::fs::write(&path, [b'a', 0xff, 0xfe]).unwrap();
    assert_eq!(read_text_bounded(&path, TINY).unwrap_err().to_string(), "not UTF-8 text (byte 1)");
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn an_endless_file_is_refused_at_the_limit() {
    let e = read_bounded(Path::new("/dev/zero"), TINY).unwrap_err();
    assert!(matches!(e, ReadError::TooLarge(_)), "{e}");
}
