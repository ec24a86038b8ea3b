//! Recording and replay end to end, through the built `eyecatch` binary: logs of
//! simulated throws replay bit for bit in another process and are the same whatever the
//! campaign's thread count; a perturbed input fails `--verify` at its tick; every kind of
//! bad log is refused with an error naming the problem.

use std::collections::BTreeMap;
use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use firmware::catcher::{CatcherConfig, Outputs, Phase};
use hal::recording::{
    CONFIG_TOPIC, INPUTS_TOPIC, LOG_FORMAT_VERSION, Log, RUST_SCHEMA, Recorder, RecorderOptions, TickInput,
    first_difference, read_log,
};

mod common;
mod mcap_records;

use common::TempDir;

fn eyecatch(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_eyecatch")).args(args).output().unwrap()
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Records throw `index` of campaign `seed` into `dir/name`.
fn record(dir: &TempDir, name: &str, seed: u64, index: u64) -> PathBuf {
    let log = dir.path(name);
    let out = dir.path(&format!("{name}.out"));
    let (seed, index) = (seed.to_string(), index.to_string());
    let run = eyecatch(&["throw", "--seed", &seed, "--index", &index, "--out", s(&out), "--record", s(&log)]);
    assert!(run.status.success(), "{}", text(&run.stderr));
    log
}

/// Writes `log`'s ticks into a new log at `path`, `edit` applied to each tick's inputs.
fn rewrite(log: &Log, path: &Path, mut edit: impl FnMut(&mut TickInput)) {
    let sensor = (log.config.camera.width_px, log.config.camera.height_px);
    let mut recorder = Recorder::create(
        path,
        &log.config,
        &log.metadata["config_toml"],
        &log.metadata,
        &[],
        RecorderOptions { wait_when_full: true, ..RecorderOptions::default() },
    )
    .unwrap();
    for (input, output) in log.inputs.iter().zip(&log.outputs) {
        let mut input = input.clone();
        edit(&mut input);
        hal::TickSink::record(&mut recorder, &input.inputs(sensor).unwrap(), &output.outputs);
    }
    recorder.finish().unwrap();
}

#[test]
fn twenty_throws_replay_bit_for_bit_in_another_process_and_logs_do_not_depend_on_threads() {
    let dir = TempDir::new("twenty");
    let (two, one) = (dir.path("two"), dir.path("one"));
    for (threads, d) in [("2", &two), ("1", &one)] {
        let run = eyecatch(&[
            "campaign",
            "--throws",
            "20",
            "--seed",
            "5",
            "--threads",
            threads,
            "--record-dir",
            s(d),
        ]);
        assert!(run.status.success(), "{}", text(&run.stderr));
    }
    let mut logs = Vec::new();
    for index in 0..20 {
        let name = format!("throw_{index:04}.mcap");
        let (a, b) = (two.join(&name), one.join(&name));
        // The same ticks, bit for bit (the files' summaries may list channels in another
        // order).
        let (log, other) = (read_log(&a).unwrap(), read_log(&b).unwrap());
        let bits =
            |l: &Log| -> Vec<Vec<u8>> { l.inputs.iter().map(|i| postcard::to_stdvec(i).unwrap()).collect() };
        assert!(bits(&log) == bits(&other), "{name}: inputs differ between 1 and 2 threads");
        assert_eq!(log.outputs.len(), other.outputs.len());
        for (x, y) in log.outputs.iter().zip(&other.outputs) {
            assert_eq!(first_difference(&x.outputs, &y.outputs), None, "{name}, tick {}", x.tick);
        }
        let run = eyecatch(&["replay", s(&a), "--verify"]);
        let out = text(&run.stdout);
        assert!(run.status.success(), "{name}: {out}{}", text(&run.stderr));
        let ticks = log.inputs.len();
        assert!(ticks > 500 && log.outputs.len() == ticks && log.damage.is_none(), "{name}: {ticks} ticks");
        assert!(out.contains(&format!("verified: {ticks} of {ticks} ticks bit for bit")), "{out}");
        // The field list that names a divergence covers every bit of the outputs.
        for o in &log.outputs {
            let whole = postcard::to_stdvec(&o.outputs).unwrap();
            assert_eq!(hal::recording::output_fields(&o.outputs).concat(), whole, "{name}, tick {}", o.tick);
        }
        logs.push(a);
    }
    // The prior from the recorded throws: each throw's last estimate taken back to the
    // firmware's release (its first sighting less the release lead), against the world's
    // truth at that instant, averaged over the throws.
    let mut args = vec!["prior"];
    args.extend(logs.iter().map(|p| s(p)));
    let run = eyecatch(&args);
    assert!(run.status.success(), "{}", text(&run.stderr));
    #[derive(serde::Deserialize)]
    struct Table {
        prior: firmware::estimate::ThrowPrior,
    }
    let fitted: Table = toml::from_str(&text(&run.stdout)).unwrap();
    let mut truth_mean = [0.0; 6];
    for path in &logs {
        let log = read_log(path).unwrap();
        let first = log.outputs.iter().find(|o| o.outputs.phase == Phase::Baseline).unwrap();
        let c = &log.config.catch;
        let seen_ns =
            first.outputs.telemetry.detection.unwrap().t_mid_exposure_ns as i64 + c.camera_time_offset_ns;
        let release_s = seen_ns as f64 * 1e-9 - c.release_lead_s;
        let truth = host_sim::sim_log::truth(&log).unwrap().unwrap();
        let k = truth.partition_point(|t| t.t_s < release_s);
        for i in 0..3 {
            truth_mean[i] += truth[k].ball_p[i] / logs.len() as f64;
            truth_mean[i + 3] += truth[k].ball_v[i] / logs.len() as f64;
        }
    }
    for (i, (fit, truth)) in fitted.prior.mean.iter().zip(truth_mean).enumerate() {
        // 5 cm and 0.1 m/s: the estimates' own error, and the prior's drag-free 30 ms.
        let tolerance = if i < 3 { 0.05 } else { 0.1 };
        assert!((fit - truth).abs() < tolerance, "prior mean {i}: {fit} vs truth {truth}");
    }
}

/// The first tick at which `pick` holds, with its index.
fn first_tick(log: &Log, pick: impl Fn(&TickInput, &Outputs) -> bool) -> u64 {
    log.inputs.iter().zip(&log.outputs).find(|(i, o)| pick(i, &o.outputs)).map(|(i, _)| i.tick).unwrap()
}

#[test]
fn one_changed_pixel_or_joint_reading_fails_verify_at_its_tick() {
    let dir = TempDir::new("perturbed");
    let log = read_log(&record(&dir, "throw.mcap", 1, 0)).unwrap();
    // One pixel of the first ball seen while tracking, blue instead of orange: the first
    // along the row through its centroid, outward, that the blob's cleaning does not
    // erase (the firmware's opening and closing are made to ignore lone pixels).
    let tick = first_tick(&log, |_, o| o.telemetry.detection.is_some() && o.phase == Phase::Tracking);
    let d = log.outputs[tick as usize].outputs.telemetry.detection.unwrap();
    let blue = |input: &mut TickInput, dx: u32| {
        let f = input.frame.as_mut().unwrap();
        let (x, y) = (d.u_px.round() as u32 + dx - f.offset.0, d.v_px.round() as u32 - f.offset.1);
        let at = (y * f.width + x) as usize * 3;
        f.pixels[at..at + 3].copy_from_slice(&[0, 0, 255]);
    };
    let changes = |dx: u32| {
        let mut inputs = log.inputs[..=tick as usize].to_vec();
        blue(&mut inputs[tick as usize], dx);
        let mut last = None;
        hal::recording::replay_outputs(&log.config, &inputs, |_, o| {
            last = Some(*o);
            true
        })
        .unwrap();
        first_difference(&last.unwrap(), &log.outputs[tick as usize].outputs).is_some()
    };
    let dx = (0..40).find(|&dx| changes(dx)).expect("some pixel of the blob matters");
    let pixel = dir.path("pixel.mcap");
    rewrite(&log, &pixel, |input| {
        if input.tick == tick {
            blue(input, dx);
        }
    });
    let run = eyecatch(&["replay", s(&pixel), "--verify"]);
    let err = text(&run.stderr);
    assert_eq!(run.status.code(), Some(3), "{err}");
    assert!(err.contains(&format!("diverged at tick {tick} ")), "{err}");
    // A joint reading beyond its limit: the supervisor's fault, at that tick.
    let tick = first_tick(&log, |i, o| i.arm.is_some() && o.phase == Phase::Baseline);
    let joint = dir.path("joint.mcap");
    rewrite(&log, &joint, |input| {
        if input.tick == tick {
            input.arm.as_mut().unwrap().q[3] = 0.5;
        }
    });
    let run = eyecatch(&["replay", s(&joint), "--verify"]);
    let err = text(&run.stderr);
    assert_eq!(run.status.code(), Some(3), "{err}");
    assert!(err.contains(&format!("diverged at tick {tick} ")), "{err}");
    // Unchanged, the rewritten log verifies: the rewriting is not what fails.
    let same = dir.path("same.mcap");
    rewrite(&log, &same, |_| {});
    assert!(eyecatch(&["replay", s(&same), "--verify"]).status.success());
}

#[test]
fn a_cut_log_verifies_its_readable_prefix_and_says_so() {
    let dir = TempDir::new("cut");
    let full = record(&dir, "throw.mcap", 1, 1);
    let bytes = fs::read(&full).unwrap();
    let ticks = read_log(&full).unwrap().inputs.len();
    let cut = dir.path("cut.mcap");
    fs::write(&cut, &bytes[..bytes.len() * 6 / 10]).unwrap();
    let log = read_log(&cut).unwrap();
    assert!(matches!(log.damage, Some(hal::recording::LogError::Truncated { .. })), "{:?}", log.damage);
    let run = eyecatch(&["replay", s(&cut), "--verify"]);
    let (out, err) = (text(&run.stdout), text(&run.stderr));
    let n = log.inputs.len();
    assert!(n > 100 && n < ticks, "{n} of {ticks}");
    assert!(out.contains("the log is damaged: cut short") && out.contains("verified: "), "{out}");
    assert!(!run.status.success() && err.contains("cut short after"), "{err}");
}

#[test]
fn a_corrupted_chunk_is_named_and_the_log_before_it_is_used() {
    let dir = TempDir::new("corrupt");
    let full = record(&dir, "throw.mcap", 1, 2);
    let clean = fs::read(&full).unwrap();
    let ticks = read_log(&full).unwrap().inputs.len();
    // Damage at a quarter, half and three quarters of the file: inside a chunk's data, so
    // only its checksum (or its decompressor, where the damage breaks the compressed
    // stream first) can tell, and none of its records may be used.
    for quarter in 1..4 {
        let mut bytes = clean.clone();
        let at = bytes.len() * quarter / 4;
        for b in &mut bytes[at..at + 64] {
            *b ^= 0x5a;
        }
        let bad = dir.path("bad.mcap");
        fs::write(&bad, &bytes).unwrap();
        let run = eyecatch(&["replay", s(&bad), "--verify"]);
        let (out, err) = (text(&run.stdout), text(&run.stderr));
        assert_eq!(run.status.code(), Some(2), "{err}");
        let named = err.contains("CRC") || err.contains("decompression");
        assert!(err.contains("bad.mcap: damaged after") && named, "{err}");
        let log = read_log(&bad).unwrap();
        let n = log.inputs.len().min(log.outputs.len());
        assert!(n > 10 && n < ticks, "{n} of {ticks}");
        assert!(out.contains(&format!("verified: {n} of {n} ticks bit for bit")), "{out}");
    }
}

/// Damage early in a log (its metadata, its first chunk with the config) is named where it
/// is, not as a missing channel or "not an eyecatch log"; a zeroed chunk is damage, not
/// skipped; the CRC message is whole; the file is named once (issue 16, defect C).
#[test]
fn damage_is_named_by_its_record_and_byte_and_the_file_once() {
    let dir = TempDir::new("where");
    let clean = fs::read(record(&dir, "throw.mcap", 1, 5)).unwrap();
    let all = mcap_records::records(&clean);
    let index =
        |opcode: u8, nth: usize| all.iter().enumerate().filter(|(_, r)| r.1 == opcode).nth(nth).unwrap();
    let (meta_k, &(meta, _, meta_len)) = index(0x0c, 0);
    let (chunk_k, &(chunk, _, chunk_len)) = index(0x06, 0);
    let (middle_k, &(middle, _, middle_len)) = index(0x06, 3);
    let failed = |name: &str, bytes: &[u8]| {
        let path = dir.path(name);
        fs::write(&path, bytes).unwrap();
        let run = eyecatch(&["replay", s(&path), "--verify"]);
        let err = text(&run.stderr);
        assert_eq!(run.status.code(), Some(2), "{name}: {err}");
        assert_eq!(err.matches(name).count(), 1, "{name} named once: {err}");
        err
    };
    // The metadata zeroed.
    let mut bytes = clean.clone();
    bytes[meta..meta + meta_len].fill(0);
    let err = failed("meta.mcap", &bytes);
    let said = format!(
        "meta.mcap: damaged after 0 messages, in record {meta_k} (opcode 0x00, zeroed bytes) at byte {meta}: zeroed bytes"
    );
    assert!(err.contains(&said), "{err}");
    // The first chunk's records changed: its checksum, with both values and its parenthesis.
    let mut bytes = clean.clone();
    for b in &mut bytes[chunk + chunk_len - 200..chunk + chunk_len - 100] {
        *b ^= 0x5a;
    }
    let err = failed("first.mcap", &bytes);
    let said =
        format!("first.mcap: damaged after 0 messages, in record {chunk_k} (a chunk) at byte {chunk}: ");
    assert!(err.contains(&said), "{err}");
    let crc = err.contains("chunk CRC failed (expected ") && err.trim_end().ends_with(')');
    assert!(crc || err.contains("decompress"), "{err}");
    // A chunk in the middle zeroed: the ticks before it verify, then the damage, named.
    let mut bytes = clean.clone();
    bytes[middle..middle + middle_len].fill(0);
    let err = failed("zeroed.mcap", &bytes);
    let said = format!("in record {middle_k} (opcode 0x00, zeroed bytes) at byte {middle}: zeroed bytes");
    assert!(err.contains("zeroed.mcap: damaged after ") && err.contains(&said), "{err}");
    // Cut inside a chunk: that chunk named.
    let err = failed("cut.mcap", &clean[..middle + middle_len / 2]);
    let said = format!("messages: the file ends in record {middle_k} (a chunk) at byte {middle}");
    assert!(err.contains("cut.mcap: cut short after ") && err.contains(&said), "{err}");
    // A file that is not there, named once.
    let run = eyecatch(&["replay", s(&dir.path("absent.mcap")), "--verify"]);
    let err = text(&run.stderr);
    assert_eq!(run.status.code(), Some(2), "{err}");
    assert_eq!(err.matches("absent.mcap").count(), 1, "{err}");
}

/// `from` copied into `to` as another MCAP writer would, every message as it is, with the
/// `eyecatch` metadata that `edit` makes (the checksums are the new file's own).
fn with_metadata(from: &Path, to: &Path, edit: impl FnOnce(&mut BTreeMap<String, String>)) {
    copy_log(from, to, edit, |_, _| {});
}

/// Copies the log `from` to `to`, its metadata edited by `edit` and the bytes of each
/// config and tick input message by `message` (given the topic).
fn copy_log(
    from: &Path,
    to: &Path,
    edit: impl FnOnce(&mut BTreeMap<String, String>),
    edit_message: impl Fn(&str, &mut Vec<u8>),
) {
    let bytes = fs::read(from).unwrap();
    let mut metadata = read_log(from).unwrap().metadata;
    edit(&mut metadata);
    let file = std::io::BufWriter::new(fs::File::create(to).unwrap());
    let mut w = mcap::WriteOptions::new().compression(Some(mcap::Compression::Zstd)).create(file).unwrap();
    w.write_metadata(&mcap::records::Metadata { name: "eyecatch".into(), metadata }).unwrap();
    for message in mcap::MessageStream::new(&bytes).unwrap() {
        let mut message = message.unwrap();
        if [INPUTS_TOPIC, CONFIG_TOPIC].contains(&message.channel.topic.as_str()) {
            let mut data = message.data.into_owned();
            edit_message(&message.channel.topic, &mut data);
            message.data = data.into();
        }
        w.write(&message).unwrap();
    }
    w.finish().unwrap();
}

/// Logs of format 3 (before the tick's inputs had `estop`), 4 (before `transient_errors`
/// and the config's `[supervisor]`), 5 (before `supervisor.jerk_max`), 6 (before its
/// keep-out boxes) and 7 (before its speed cap) still replay bit for bit: made here from
/// one of today's, each input and config without the last fields that format had not
/// (issue 16).
#[test]
fn logs_of_formats_3_to_7_still_verify_with_the_supervisor_they_ran_with() {
    let dir = TempDir::new("format3");
    let log = record(&dir, "today.mcap", 1, 0);
    let now = read_log(&log).unwrap();
    let sup = now.config.supervisor;
    let bytes = |fields: &[Vec<u8>]| fields.concat();
    let transient = postcard::to_stdvec(&sup.transient).unwrap();
    let jerk = postcard::to_stdvec(&sup.jerk_max).unwrap();
    let boxes = postcard::to_stdvec(&(sup.keep_out, sup.hand_radius_m)).unwrap();
    let cap = postcard::to_stdvec(&sup.cartesian_speed_max_m_s).unwrap();
    // The text of an older config: without `[supervisor]` (before format 5), or without
    // its keep-out keys (5, 6: they are its first key and its last tables). The default has
    // no jerk limit and no speed cap, so no `jerk_max` or speed key to cut (7).
    let no_supervisor = |t: &str| t[..t.find("[supervisor").expect("a [supervisor] table")].to_string();
    let no_boxes = |t: &str| {
        let t = t.replacen(&format!("hand_radius_m = {}\n", sup.hand_radius_m), "", 1);
        t[..t.find("[[supervisor.keep_out]]").expect("keep-out boxes")].to_string()
    };
    // (format, the config's missing tail, the input's missing zero bytes, its text)
    type OldText<'a> = &'a dyn Fn(&str) -> String;
    let same = |t: &str| t.to_string();
    let cases: [(u32, Vec<u8>, usize, OldText<'_>); 5] = [
        (3, bytes(&[transient.clone(), jerk.clone(), boxes.clone(), cap.clone()]), 2, &no_supervisor),
        (4, bytes(&[transient, jerk.clone(), boxes.clone(), cap.clone()]), 1, &no_supervisor),
        (5, bytes(&[jerk, boxes.clone(), cap.clone()]), 0, &no_boxes),
        (6, bytes(&[boxes, cap.clone()]), 0, &no_boxes),
        (7, cap, 0, &same),
    ];
    for (format, tail, input_bytes, old_text) in cases {
        let old = dir.path(&format!("format{format}.mcap"));
        copy_log(
            &log,
            &old,
            |m| {
                let was = m.insert("log_format".into(), format.to_string());
                assert_eq!(was, Some(LOG_FORMAT_VERSION.to_string()));
                let text = m["config_toml"].clone();
                assert!(!text.contains("jerk_max"));
                m.insert("config_toml".into(), old_text(&text));
            },
            |topic, data| {
                if topic == CONFIG_TOPIC {
                    assert!(data.ends_with(&tail), "the supervisor's fields are the config's last");
                    data.truncate(data.len() - tail.len());
                    return;
                }
                // estop (not asserted) and transient_errors (none): one zero byte each.
                for _ in 0..input_bytes {
                    assert_eq!(data.pop(), Some(0), "the input's last fields, unset");
                }
            },
        );
        let run = eyecatch(&["replay", s(&old), "--verify"]);
        assert_eq!(run.status.code(), Some(0), "{format}: {}{}", text(&run.stdout), text(&run.stderr));
        let then = read_log(&old).unwrap();
        assert!(then.inputs.len() > 100 && then.inputs == now.inputs);
        // What the firmware did before: every transient error stopped (before format 5), no
        // boxes (before 7).
        let legacy = firmware::supervisor::SupervisorConfig::LEGACY;
        let transient = if format < 5 { legacy.transient } else { sup.transient };
        let keep_out = if format < 7 { legacy.keep_out } else { sup.keep_out };
        let expected = firmware::supervisor::SupervisorConfig { transient, keep_out, ..legacy };
        assert_eq!(then.config.supervisor, expected);
        assert_eq!(then.config, CatcherConfig { supervisor: then.config.supervisor, ..now.config });
    }
}

/// `--verify` checks the metadata it can: `config_toml` must be the config the firmware
/// was rebuilt from (the log's `/eyecatch/config`), and `source_hash` is compared with
/// this build's and the verdict said, since the log holds nothing to check it against
/// (issue 16, defect B).
#[test]
fn verify_checks_the_metadatas_config_and_says_whose_source_it_is() {
    let dir = TempDir::new("metadata");
    let log = record(&dir, "throw.mcap", 1, 6);
    let ours = hal::recording::SOURCE_HASH;
    let verify = |name: &str, edit: &dyn Fn(&mut BTreeMap<String, String>)| {
        let path = dir.path(name);
        with_metadata(&log, &path, edit);
        let run = eyecatch(&["replay", s(&path), "--verify"]);
        (run.status.code(), text(&run.stdout), text(&run.stderr))
    };
    // As recorded (copied): both said.
    let (code, out, err) = verify("same.mcap", &|_| {});
    assert_eq!(code, Some(0), "{out}{err}");
    assert!(out.contains("config_toml: the config it was replayed with"), "{out}");
    assert!(out.contains(&format!("source_hash {ours}: this build's")), "{out}");
    // Another gain in the text than in the config the firmware ran with.
    let (code, out, err) = verify("gain.mcap", &|m| {
        let text = m["config_toml"].replacen("k_p = 5.0", "k_p = 10.0", 1);
        assert_ne!(text, m["config_toml"]);
        m.insert("config_toml".into(), text);
    });
    assert_eq!(code, Some(2), "{out}{err}");
    let said = "gain.mcap: metadata config_toml is not the config the log's firmware ran with \
                (/eyecatch/config): servo.k_p is 10.0 in it, 5.0 in the config";
    assert!(err.contains(said), "{err}");
    // Text that is no config.
    let (code, _, err) = verify("junk.mcap", &|m| {
        m.insert("config_toml".into(), "[servo\nk_p = ".into());
    });
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("junk.mcap: metadata config_toml: TOML parse error"), "{err}");
    // Another build's hash: the outputs still verify, and the report says whose firmware
    // that was.
    let (code, out, err) = verify("hash.mcap", &|m| {
        m.insert("source_hash".into(), "0123456789abcdef".into());
    });
    assert_eq!(code, Some(0), "{out}{err}");
    let said = format!(
        "source_hash 0123456789abcdef: not this build's ({ours}): the outputs were checked against this build's firmware"
    );
    assert!(out.contains(&said), "{out}");
    // None at all: said too.
    let (code, out, err) = verify("nohash.mcap", &|m| {
        m.remove("source_hash");
    });
    assert_eq!(code, Some(0), "{out}{err}");
    assert!(out.contains("source_hash: none recorded"), "{out}");
}

/// A minimal MCAP with the eyecatch metadata `log_format` and one inputs channel with
/// schema `schema` (`None`: no schema).
fn handmade(path: &Path, log_format: &str, schema: Option<(&str, &str)>) {
    let mut w =
        mcap::WriteOptions::new().create(std::io::BufWriter::new(fs::File::create(path).unwrap())).unwrap();
    let meta = BTreeMap::from([("log_format".to_string(), log_format.to_string())]);
    w.write_metadata(&mcap::records::Metadata { name: "eyecatch".into(), metadata: meta }).unwrap();
    let schema_id = schema.map_or(0, |(name, encoding)| w.add_schema(name, encoding, b"").unwrap());
    let channel = w.add_channel(schema_id, INPUTS_TOPIC, "postcard", &BTreeMap::new()).unwrap();
    let header =
        mcap::records::MessageHeader { channel_id: channel, sequence: 0, log_time: 0, publish_time: 0 };
    w.write_to_known_channel(&header, &[0]).unwrap();
    w.finish().unwrap();
}

#[test]
fn wrong_or_missing_schemas_other_versions_and_other_files_are_refused_by_name() {
    let dir = TempDir::new("bad");
    let current = LOG_FORMAT_VERSION.to_string();
    let format2 = format!("log format 2, but this build reads formats 3 to {current}");
    let format999 = format!("log format 999, but this build reads formats 3 to {current}");
    type Make<'a> = Box<dyn Fn(&Path) + 'a>;
    let cases: [(&str, Make<'_>, &str); 6] = [
        // Format 2: before the tick's inputs had the oracle.
        ("format2.mcap", Box::new(|p| handmade(p, "2", None)), &format2),
        ("version.mcap", Box::new(|p| handmade(p, "999", None)), &format999),
        (
            "schema.mcap",
            Box::new(|p| handmade(p, &current, Some(("other.Type", RUST_SCHEMA)))),
            "schema other.Type",
        ),
        ("none.mcap", Box::new(|p| handmade(p, &current, None)), "schema none, expected eyecatch.TickInput"),
        ("nometa.mcap", Box::new(handmade_without_metadata), "no `eyecatch` metadata"),
        ("text.mcap", Box::new(|p| fs::write(p, "not a log").unwrap()), "not an MCAP file"),
    ];
    for (name, make, expected) in cases {
        let path = dir.path(name);
        make(&path);
        let run = eyecatch(&["replay", s(&path), "--verify"]);
        let err = text(&run.stderr);
        assert_eq!(run.status.code(), Some(2), "{name}: {err}");
        assert!(err.contains(name) && err.contains(expected), "{name}: {err}");
    }
}

fn handmade_without_metadata(path: &Path) {
    let mut w =
        mcap::WriteOptions::new().create(std::io::BufWriter::new(fs::File::create(path).unwrap())).unwrap();
    w.finish().unwrap();
}

#[test]
fn what_if_reports_changed_outputs_and_plots_come_from_the_log_alone() {
    let dir = TempDir::new("whatif");
    let log = record(&dir, "throw.mcap", 1, 3);
    let config = dir.path("gains.toml");
    fs::write(&config, "[servo]\nk_p = 10.0\n").unwrap();
    let plots = dir.path("plots");
    let run = eyecatch(&["replay", s(&log), "--config", s(&config), "--plot", s(&plots)]);
    let out = text(&run.stdout);
    assert!(run.status.success(), "{out}{}", text(&run.stderr));
    let json: serde_json::Value =
        serde_json::from_str(out.lines().find(|l| l.starts_with('{')).unwrap()).unwrap();
    let differing = json["arm_commands_differing"].as_u64().unwrap();
    assert!(differing > 0 && differing <= json["ticks"].as_u64().unwrap(), "{json}");
    // The same config changes nothing.
    let same = dir.path("same.toml");
    fs::write(&same, "[servo]\nk_p = 5.0\n").unwrap();
    let run = eyecatch(&["replay", s(&log), "--config", s(&same)]);
    let json: serde_json::Value =
        serde_json::from_str(text(&run.stdout).lines().find(|l| l.starts_with('{')).unwrap()).unwrap();
    assert_eq!(json["ticks_differing"].as_u64(), Some(0), "{json}");
    for name in ["throw_3d.png", "throw_interceptions.svg", "throw_interception_error.png"] {
        assert!(fs::metadata(plots.join(name)).unwrap().len() > 1000, "{name}");
    }
}

#[test]
fn a_recorder_that_cannot_keep_up_counts_every_dropped_tick_in_the_log() {
    let dir = TempDir::new("drops");
    let log = read_log(&record(&dir, "throw.mcap", 1, 4)).unwrap();
    let sensor = (log.config.camera.width_px, log.config.camera.height_px);
    let path = dir.path("dropping.mcap");
    let options = RecorderOptions { queue_ticks: 1, ..RecorderOptions::default() };
    let config_toml = &log.metadata["config_toml"];
    let mut recorder =
        Recorder::create(&path, &log.config, config_toml, &log.metadata, &[], options).unwrap();
    let sent = log.inputs.len() as u64;
    for (input, output) in log.inputs.iter().zip(&log.outputs) {
        hal::TickSink::record(&mut recorder, &input.inputs(sensor).unwrap(), &output.outputs);
    }
    let summary = recorder.finish().unwrap();
    let written = read_log(&path).unwrap();
    assert!(summary.dropped_ticks > 0, "the writer kept up with a queue of one");
    assert_eq!(summary.ticks + summary.dropped_ticks, sent);
    assert_eq!(written.inputs.len() as u64 + summary.dropped_ticks, sent);
    assert_eq!(written.notices.iter().map(|n| n.dropped_ticks).max(), Some(summary.dropped_ticks));
    let run = eyecatch(&["replay", s(&path), "--verify"]);
    let (out, err) = (text(&run.stdout), text(&run.stderr));
    assert!(out.contains("the recorder dropped"), "{out}");
    assert_eq!(run.status.code(), Some(3), "{err}");
    assert!(err.contains("could be verified"), "{err}");
}

#[test]
fn a_log_without_frames_keeps_every_output_but_refuses_replay() {
    let dir = TempDir::new("noframes");
    let (full, light) = (dir.path("full.mcap"), dir.path("light.mcap"));
    for (log, extra) in [(&full, None), (&light, Some("--no-frames"))] {
        let out = dir.path("out");
        let mut args = vec!["throw", "--index", "5", "--out", s(&out), "--record", s(log)];
        args.extend(extra);
        assert!(eyecatch(&args).status.success());
    }
    let (a, b) = (read_log(&full).unwrap(), read_log(&light).unwrap());
    assert_eq!(a.outputs.len(), b.outputs.len());
    for (x, y) in a.outputs.iter().zip(&b.outputs) {
        assert_eq!(first_difference(&x.outputs, &y.outputs), None, "tick {}", x.tick);
    }
    assert!(fs::metadata(&light).unwrap().len() * 5 < fs::metadata(&full).unwrap().len());
    let run = eyecatch(&["replay", s(&light), "--verify"]);
    assert_eq!(run.status.code(), Some(2));
    assert!(text(&run.stderr).contains("recorded without the frames' pixels"), "{}", text(&run.stderr));
}

#[test]
fn a_recorder_killed_mid_throw_leaves_a_log_that_verifies_up_to_its_last_chunk() {
    let dir = TempDir::new("killed");
    let logs = dir.path("logs");
    // Paced in real time, the throw takes about 2 s: kill it once its log holds more
    // than 50 ticks (a chunk holds about 15), however slow the machine.
    let mut child = Command::new(env!("CARGO_BIN_EXE_eyecatch"))
        .args(["rt-sim", "--throws", "1", "--record-dir", s(&logs)])
        .stdout(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let path = logs.join("throw_0000.mcap");
    let started = std::time::Instant::now();
    while read_log(&path).map_or(0, |l| l.inputs.len()) <= 50 {
        assert!(child.try_wait().unwrap().is_none(), "rt-sim ended before it was killed");
        assert!(started.elapsed().as_secs() < 60, "no 50 ticks logged in a minute");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let log = read_log(&path).unwrap();
    assert!(log.inputs.len() > 50, "{} ticks before the kill", log.inputs.len());
    assert!(matches!(log.damage, Some(hal::recording::LogError::Truncated { .. })), "{:?}", log.damage);
    let run = eyecatch(&["replay", s(&path), "--verify"]);
    let out = text(&run.stdout);
    let n = log.inputs.len().min(log.outputs.len());
    assert!(out.contains(&format!("verified: {n} of {n} ticks bit for bit")), "{out}");
    assert_eq!(run.status.code(), Some(2), "{}", text(&run.stderr));
}

#[test]
fn a_throw_paced_in_real_time_gives_the_virtual_time_outputs_bit_for_bit() {
    // `rt-sim` is tick-locked: the world advances one tick per 2 ms period of the host's
    // clock, so its log must hold the outputs of the same throw on virtual time.
    let dir = TempDir::new("paced");
    let logs = dir.path("paced");
    let run = eyecatch(&["rt-sim", "--throws", "1", "--seed", "2", "--record-dir", s(&logs)]);
    assert!(run.status.success(), "{}", text(&run.stderr));
    let paced = read_log(&logs.join("throw_0000.mcap")).unwrap();
    let virtual_time = read_log(&record(&dir, "virtual.mcap", 2, 0)).unwrap();
    assert!(paced.notices.is_empty(), "the paced recorder dropped ticks: {:?}", paced.notices);
    assert_eq!(paced.outputs.len(), virtual_time.outputs.len());
    for (p, v) in paced.outputs.iter().zip(&virtual_time.outputs) {
        assert_eq!(first_difference(&p.outputs, &v.outputs), None, "tick {}", p.tick);
    }
}

#[test]
fn a_free_running_throw_is_checked_by_replaying_its_log() {
    // Free-running, the world keeps the host's time on its own thread: what reaches each
    // tick depends on this machine, so the log is the record, and it must replay exactly.
    let dir = TempDir::new("free");
    let logs = dir.path("free");
    let run =
        eyecatch(&["rt-sim", "--throws", "1", "--seed", "2", "--free-running", "--record-dir", s(&logs)]);
    assert!(run.status.success(), "{}", text(&run.stderr));
    let path = logs.join("throw_0000.mcap");
    let free = read_log(&path).unwrap();
    assert!(free.notices.is_empty(), "the recorder dropped ticks: {:?}", free.notices);
    let n = free.outputs.len();
    assert!(n > 50, "{n} ticks");
    // Not the tick-locked world: its inputs are not the virtual-time run's.
    let virtual_time = read_log(&record(&dir, "virtual.mcap", 2, 0)).unwrap();
    let same = free.inputs.iter().zip(&virtual_time.inputs).take_while(|(f, v)| f == v).count();
    assert!(same < n, "{same} of {n} ticks had the virtual-time inputs");
    let verify = eyecatch(&["replay", s(&path), "--verify"]);
    assert!(verify.status.success(), "{}", text(&verify.stderr));
    let out = text(&verify.stdout);
    assert!(out.contains(&format!("verified: {n} of {n} ticks bit for bit")), "{out}");
}

#[test]
fn a_caught_throws_log_draws_the_hand_and_the_ball_through_the_contact_phase() {
    let dir = TempDir::new("scene");
    let path = dir.path("throw.mcap");
    let out = dir.path("out");
    let run = eyecatch(&["throw", "--out", s(&out), "--record", s(&path), "--no-frames"]);
    assert!(run.status.success(), "{}", text(&run.stderr));
    let log = read_log(&path).unwrap();
    let truth = host_sim::sim_log::truth(&log).unwrap().unwrap();
    let scenes = &log.extras[host_sim::sim_log::SCENE_TOPIC];
    let contact: Vec<_> = truth.iter().filter(|t| t.contact_phase).collect();
    let (first, last) = (contact[0].t_s, contact[contact.len() - 1].t_s);
    // Every 2 ms of the contact phase (the check move's too), and only then.
    let period_s = host_sim::sim_log::SCENE_PERIOD_NS as f64 * 1e-9;
    assert!(scenes.len() as f64 >= (last - first) / period_s - 1.0, "{} scenes", scenes.len());
    let geometry = host_sim::world::hand_geometry::HandGeometry::shipped().unwrap();
    let parts = geometry.palm.len() + geometry.links.iter().map(|l| l.parts.len()).sum::<usize>();
    for (t_ns, bytes) in scenes {
        let t_s = *t_ns as f64 * 1e-9;
        assert!((first - 1e-9..=last + 1e-9).contains(&t_s), "a scene at {t_s} s, outside contact");
        let scene: serde_json::Value = serde_json::from_slice(bytes).unwrap();
        let [hand, ball] = [&scene["entities"][0], &scene["entities"][1]];
        assert_eq!((hand["id"].as_str(), ball["id"].as_str()), (Some("hand"), Some("ball")));
        // Every collider the URDF gives the hand, and the ball where the truth has it.
        let drawn = ["cubes", "spheres", "cylinders"].map(|k| hand[k].as_array().unwrap().len());
        assert_eq!(drawn.iter().sum::<usize>(), parts, "at {t_s} s");
        let sample = truth.iter().find(|t| (t.t_s - t_s).abs() < 1e-7).unwrap();
        let p = &ball["spheres"][0]["pose"]["position"];
        let at = [p["x"].as_f64().unwrap(), p["y"].as_f64().unwrap(), p["z"].as_f64().unwrap()];
        for i in 0..3 {
            assert!((at[i] - sample.ball_p[i]).abs() < 1e-9, "ball at {t_s} s: {at:?} vs {}", sample.ball_p);
        }
        let diameter = ball["spheres"][0]["size"]["x"].as_f64().unwrap();
        assert!((diameter - 0.07).abs() < 0.01, "{diameter}");
    }
}

/// `--reduced-speed` (ISO 10218-1's 250 mm/s): over a whole simulated throw the world's true
/// palm never moves faster than the cap, though the world's arm follows its commands with
/// its own lag; the log records the config it ran with.
#[test]
fn at_reduced_speed_the_worlds_true_palm_stays_under_250_mm_s() {
    let dir = TempDir::new("reduced");
    let (log, out) = (dir.path("slow.mcap"), dir.path("slow.out"));
    let run = eyecatch(&["throw", "--reduced-speed", "--out", s(&out), "--record", s(&log)]);
    assert!(run.status.success(), "{}", text(&run.stderr));
    let log = read_log(&log).unwrap();
    assert_eq!(log.config.supervisor.cartesian_speed_max_m_s, Some(0.25));
    let truth = host_sim::sim_log::truth(&log).unwrap().unwrap();
    let fastest = truth.iter().map(|t| t.palm_v.norm()).fold(0.0, f64::max);
    eprintln!("fastest true palm speed: {fastest} m/s over {} samples", truth.len());
    assert!(fastest <= 0.25, "{fastest} m/s");
    // It did move (the baseline and the reach for the ball).
    assert!(fastest > 0.1, "{fastest} m/s");
}
