//! Bounded reads, each TOML kind's format version, and each file kind's fixed-length
//! arrays refusing extra and missing elements (issue 16, defects 7 and 3: serde's own
//! arrays ignored extra ones).

use std::path::Path;

use super::format::FileFormat;
use super::{ReadError, SizeLimit, config_file, read_bounded, read_text_bounded, robot_file, scenario_file};
use crate::campaign;
use crate::world::config::WorldConfig;

/// A parser of one TOML kind: what it read (as `Debug`), or its message.
type Parse = fn(&str) -> Result<String, String>;

/// The format rules of docs/configuration.md for the kind `format` read by `parse`, on
/// `body`, a valid file of it that starts with a table header.
fn assert_format_rules(format: FileFormat, body: &str, parse: Parse) {
    let kind = format.kind;
    let read = parse(body).unwrap_or_else(|e| panic!("{kind}: {e}"));
    assert_eq!(parse(&format!("format = 1\n{body}")).as_ref(), Ok(&read), "{kind}");
    assert_eq!(
        parse(&format!("format = 2\n{body}")),
        Err(format!("{kind} file format 2 is newer than this eyecatch reads (newest: 1)"))
    );
    for value in ["0", "-1", "\"1\"", "1.5"] {
        assert_eq!(
            parse(&format!("format = {value}\n{body}")),
            Err(format!("key `format`: `{value}` is not a {kind} file format (a whole number, 1 to 1)"))
        );
    }
    // A later line's error, from the kind's parser (an unknown key) or from TOML's, is at
    // its place in the file: the same as with that line a comment.
    for (last, column) in [("  bogus = 1\n", 3), ("  [oops\n", 8)] {
        let text = format!("# one\n  format = 1 # two\n{body}{last}");
        let e = parse(&text).unwrap_err();
        assert_eq!(Err(&e), parse(&text.replace("  format = 1", "")).as_ref(), "{kind}");
        assert!(e.contains(&format!("line {}, column {column}", 3 + body.lines().count())), "{kind}: {e}");
    }
    // Inside a table, `format` is a key like any other: unknown.
    let e = parse(&body.replacen("]\n", "]\nformat = 1\n", 1)).unwrap_err();
    assert!(e.contains("line 2") && e.contains("unknown field `format`"), "{kind}: {e}");
}

#[test]
fn every_toml_kind_reads_format_1_or_none_and_names_the_others() {
    fn shown<T: std::fmt::Debug, E: std::fmt::Display>(r: Result<T, E>) -> Result<String, String> {
        r.map(|v| format!("{v:?}")).map_err(|e| e.to_string())
    }
    let kinds: [(FileFormat, &str, Parse); 4] = [
        (config_file::FORMAT, "[servo]\nk_o = 5.0\n", |t| shown(config_file::parse_config(t))),
        (campaign::WORLD_FORMAT, "[hand]\nclose_time_s = 0.3\n", |t| shown(campaign::parse_world(t))),
        (
            scenario_file::FORMAT,
            "[[throw]]\nrelease_position = [0.1, 1.7, 4.4]\nrelease_velocity = [-0.1, 4.3, -3.5]\n",
            |t| shown(scenario_file::parse_scenarios(t)),
        ),
        (robot_file::FORMAT, "[[joint]]\ntype = \"revolute\"\naxis = [0, 0, 1]\n", |t| {
            shown(robot_file::parse_robot_toml(t))
        }),
    ];
    for (format, body, parse) in kinds {
        assert_format_rules(format, body, parse);
    }
}

#[test]
fn the_written_world_file_is_of_the_current_format_and_reads_back() {
    let world = campaign::world_to_toml(&WorldConfig::default()).unwrap();
    assert!(world.starts_with("format = 1\n"), "{world}");
    assert_eq!(campaign::parse_world(&world).unwrap(), WorldConfig::default());
}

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
    // goals, the prior's mean, its covariance and its 6 rows, 2 redundancy weights, the
    // 2 default keep-out boxes' corners.
    assert_eq!(checked, 24);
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
