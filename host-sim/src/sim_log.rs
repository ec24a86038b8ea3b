//! Logs of simulated throws: hal's recorder with the world beside the firmware — the
//! seed, the throw's index and the world config in the metadata, the world's ground
//! truth on [`TRUTH_TOPIC`] (for plots; replay never reads it), and the hand's and the
//! ball's bodies in the contact phase on [`SCENE_TOPIC`], as `foxglove.SceneUpdate`.

use std::collections::BTreeMap;
use std::path::Path;

use firmware::catcher::CatcherConfig;
use hal::recording::{
    ExtraChannel, Log, POSTCARD, RUST_SCHEMA, RecordError, RecordSummary, Recorder, RecorderOptions,
};

use crate::files::config_file::toml_or_note;
use crate::world::config::WorldConfig;
use crate::world::contact::{Body, DrawnKind, DrawnShape};
use crate::world::judge::TruthSample;

/// The world's truth every world step, postcard [`TruthSample`].
pub const TRUTH_TOPIC: &str = "/sim/truth";

/// The contact phase's bodies, `foxglove.SceneUpdate` (JSON) every [`SCENE_PERIOD_NS`]:
/// one entity for the hand, one for the ball.
pub const SCENE_TOPIC: &str = "/sim/scene";

/// How often a log draws the hand's and the ball's bodies in the contact phase, ns: 500
/// scenes per simulated second, to watch in slow motion.
pub const SCENE_PERIOD_NS: u64 = 2_000_000;

/// The parts of `foxglove.SceneUpdate`'s JSON schema a scene here uses (Foxglove knows
/// the type by its name).
const SCENE_SCHEMA: &str = r#"{"title":"foxglove.SceneUpdate","type":"object","properties":{"deletions":{"type":"array"},"entities":{"type":"array","items":{"type":"object","properties":{"timestamp":{"type":"object","properties":{"sec":{"type":"integer"},"nsec":{"type":"integer"}}},"frame_id":{"type":"string"},"id":{"type":"string"},"lifetime":{"type":"object"},"frame_locked":{"type":"boolean"},"metadata":{"type":"array"},"cubes":{"type":"array"},"spheres":{"type":"array"},"cylinders":{"type":"array"}}}}}}"#;

/// Starts the log of throw `index` of campaign `seed`; `config` is the firmware's as the
/// throw runs it (with the intrinsics the world gave it); `frames`: with their pixels;
/// `wait_when_full`: on virtual time, where waiting for the writer misses no deadline.
pub fn create(
    path: &Path,
    world: &WorldConfig,
    config: &CatcherConfig,
    (seed, index): (u64, u64),
    frames: bool,
    wait_when_full: bool,
) -> Result<Recorder, RecordError> {
    let metadata = BTreeMap::from([
        ("source".to_string(), "simulator".to_string()),
        ("seed".to_string(), seed.to_string()),
        ("index".to_string(), index.to_string()),
        ("world_toml".to_string(), toml_or_note(world)),
    ]);
    let truth = ExtraChannel {
        topic: TRUTH_TOPIC.into(),
        schema_name: "eyecatch.sim.TruthSample".into(),
        schema_encoding: RUST_SCHEMA.into(),
        schema: b"eyecatch.sim.TruthSample, postcard".to_vec(),
        message_encoding: POSTCARD.into(),
    };
    let scene = ExtraChannel {
        topic: SCENE_TOPIC.into(),
        schema_name: "foxglove.SceneUpdate".into(),
        schema_encoding: "jsonschema".into(),
        schema: SCENE_SCHEMA.as_bytes().to_vec(),
        message_encoding: "json".into(),
    };
    let options = RecorderOptions { wait_when_full, frames, ..RecorderOptions::default() };
    Recorder::create(path, config, &toml_or_note(config), &metadata, &[truth, scene], options)
}

/// Writes the truth and the contact phase's scenes (`(t_ns, bodies)`), and closes the log.
pub fn finish(
    mut recorder: Recorder,
    truth: &[TruthSample],
    scene: &[(u64, Vec<DrawnShape>)],
) -> Result<RecordSummary, RecordError> {
    for s in truth {
        let bytes = postcard::to_stdvec(s).unwrap_or_default();
        recorder.extra_waiting(0, (s.t_s * 1e9) as u64, bytes);
    }
    for (t_ns, shapes) in scene {
        let bytes = serde_json::to_vec(&scene_update(*t_ns, shapes)).unwrap_or_default();
        recorder.extra_waiting(1, *t_ns, bytes);
    }
    recorder.finish()
}

/// One `foxglove.SceneUpdate`: the hand (plate, housing and forearm grey, fingers dark)
/// and the ball (blue), in the world frame. Same ids every time: each replaces the last.
pub fn scene_update(t_ns: u64, shapes: &[DrawnShape]) -> serde_json::Value {
    use serde_json::json;
    let pose = |s: &DrawnShape| {
        let (t, q) = (s.pose.translation.vector, s.pose.rotation.quaternion().coords);
        json!({"position": {"x": t.x, "y": t.y, "z": t.z}, "orientation": {"x": q.x, "y": q.y, "z": q.z, "w": q.w}})
    };
    let color = |s: &DrawnShape| match s.body {
        None => json!({"r": 0.1, "g": 0.3, "b": 0.9, "a": 1.0}),
        Some(Body::PalmFace) => json!({"r": 0.8, "g": 0.9, "b": 1.0, "a": 0.4}),
        Some(Body::Finger) => json!({"r": 0.2, "g": 0.2, "b": 0.2, "a": 1.0}),
        Some(_) => json!({"r": 0.6, "g": 0.6, "b": 0.6, "a": 1.0}),
    };
    let stamp = json!({"sec": t_ns / 1_000_000_000, "nsec": t_ns % 1_000_000_000});
    let entity = |id: &str, of: &dyn Fn(&DrawnShape) -> bool| {
        let (mut cubes, mut spheres, mut cylinders) = (Vec::new(), Vec::new(), Vec::new());
        for s in shapes.iter().filter(|s| of(s)) {
            match s.shape {
                DrawnKind::Cuboid(h) => cubes.push(
                    json!({"pose": pose(s), "size": {"x": 2.0 * h.x, "y": 2.0 * h.y, "z": 2.0 * h.z}, "color": color(s)}),
                ),
                DrawnKind::Sphere(r) => spheres.push(
                    json!({"pose": pose(s), "size": {"x": 2.0 * r, "y": 2.0 * r, "z": 2.0 * r}, "color": color(s)}),
                ),
                DrawnKind::Cylinder { radius_m: r, half_length_m: l } => cylinders.push(json!({
                    "pose": pose(s), "size": {"x": 2.0 * r, "y": 2.0 * r, "z": 2.0 * l},
                    "bottom_scale": 1.0, "top_scale": 1.0, "color": color(s)
                })),
            }
        }
        json!({
            "timestamp": stamp, "frame_id": "world", "id": id, "lifetime": {"sec": 0, "nsec": 0},
            "frame_locked": false, "metadata": [], "arrows": [], "cubes": cubes, "spheres": spheres,
            "cylinders": cylinders, "lines": [], "triangles": [], "texts": [], "models": []
        })
    };
    json!({"deletions": [], "entities": [entity("hand", &|s| s.body.is_some()), entity("ball", &|s| s.body.is_none())]})
}

/// The truth of a simulated throw's log, if it has one.
pub fn truth(log: &Log) -> Option<Result<Vec<TruthSample>, postcard::Error>> {
    let messages = log.extras.get(TRUTH_TOPIC)?;
    Some(messages.iter().map(|(_, bytes)| postcard::from_bytes(bytes)).collect())
}

/// The world config of a simulated throw's log, if it has one.
pub fn world(log: &Log) -> Option<Result<WorldConfig, toml::de::Error>> {
    log.metadata.get("world_toml").map(|text| toml::from_str(text))
}
