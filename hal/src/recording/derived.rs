//! Channels for people: JSON numeric topics Foxglove can plot and `foxglove.RawImage`
//! frames, derived from each tick's inputs and outputs. Never read back (replay uses the
//! lossless channels); NaN becomes `null` here.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::string::String;
use std::vec::Vec;

use base64::Engine as _;
use firmware::catcher::Outputs;
use firmware::hand::load_fraction;
use firmware::vision::{BayerPattern, PixelFormat};
use mcap::records::MessageHeader;
use mcap::{McapResult, Writer};
use serde_json::{Value, json};

use super::TickInput;

/// The derived topics, in channel order.
pub const TOPICS: [&str; 11] = [
    "/eyecatch/tick",
    "/arm/state",
    "/arm/command",
    "/hand/command",
    "/eyecatch/detection",
    "/eyecatch/estimate",
    "/eyecatch/interception",
    "/eyecatch/committed",
    "/eyecatch/observation",
    "/hand/state",
    "/camera/image",
];

/// The hand state channel.
const HAND_STATE: usize = 9;
/// The image channel: last, as it exists only with `images`.
const IMAGE: usize = 10;

/// Foxglove's RawImage, JSON-encoded (bytes as base64).
const RAW_IMAGE_SCHEMA: &str = r#"{"title":"foxglove.RawImage","type":"object","properties":{"timestamp":{"type":"object","properties":{"sec":{"type":"integer"},"nsec":{"type":"integer"}}},"frame_id":{"type":"string"},"width":{"type":"integer"},"height":{"type":"integer"},"encoding":{"type":"string"},"step":{"type":"integer"},"data":{"type":"string","contentEncoding":"base64"}}}"#;

/// The derived channels of one log.
pub struct Derived {
    ids: Vec<u16>,
    images: bool,
}

impl Derived {
    /// Registers the channels (the image channel only with `images`).
    pub fn add(writer: &mut Writer<BufWriter<File>>, images: bool) -> McapResult<Self> {
        let mut ids = Vec::new();
        for (k, topic) in TOPICS.iter().enumerate().filter(|&(k, _)| k != IMAGE || images) {
            let (name, schema) = if k == IMAGE {
                ("foxglove.RawImage".into(), String::from(RAW_IMAGE_SCHEMA))
            } else {
                let name = topic.trim_start_matches('/').replace('/', ".");
                (name.clone(), std::format!(r#"{{"title":"{name}","type":"object"}}"#))
            };
            let schema_id = writer.add_schema(&name, "jsonschema", schema.as_bytes())?;
            ids.push(writer.add_channel(schema_id, topic, "json", &BTreeMap::new())?);
        }
        Ok(Self { ids, images })
    }

    /// The derived messages of one tick.
    pub fn write(
        &mut self,
        writer: &mut Writer<BufWriter<File>>,
        input: &TickInput,
        outputs: &Outputs,
    ) -> McapResult<()> {
        for (k, value) in messages(input, outputs, self.images) {
            // The image channel, last, exists only with `images`.
            let Some(&channel_id) = self.ids.get(k) else { continue };
            let header = MessageHeader {
                channel_id,
                sequence: input.tick as u32,
                log_time: input.now_ns,
                publish_time: input.now_ns,
            };
            let bytes = serde_json::to_vec(&value).unwrap_or_default();
            writer.write_to_known_channel(&header, &bytes)?;
        }
        Ok(())
    }
}

/// (channel index in [`TOPICS`], message) for each derived message of a tick.
fn messages(input: &TickInput, o: &Outputs, images: bool) -> Vec<(usize, Value)> {
    let t = &o.telemetry;
    let v = |x: &[f64]| Value::from(x.to_vec());
    let mut out = std::vec![(
        0,
        json!({
            "tick": input.tick,
            "phase": std::format!("{:?}", o.phase),
            "fault": o.fault.map(|f| std::format!("{f:?}")),
            "observations": t.observations,
            "pixels": o.work.pixels,
            "lm_iterations": o.work.lm_iterations,
            "reach_steps": o.work.reach_steps,
            "planned_position": v(t.planned_position.as_slice()),
            "twist": v(t.twist.as_slice()),
            "frames_dropped": input.frames_dropped,
        }),
    )];
    if let Some(a) = &input.arm {
        out.push((1, json!({"stamp_ns": a.stamp_ns, "q": v(a.q.as_slice()), "qdot": v(a.qdot.as_slice())})));
    }
    if let Some(a) = &o.arm {
        out.push((2, json!({"q": v(a.q.as_slice()), "qdot": v(a.qdot.as_slice())})));
    }
    if let Some(h) = &input.hand {
        // Loads as signed fractions of the maximum torque: the raw register jumps from
        // 1023 to 1024 where the load changes sign, which a plot would show as a spike.
        let loads: Vec<Option<f64>> = h.loads.iter().map(|&raw| load_fraction(raw).ok()).collect();
        out.push((
            HAND_STATE,
            json!({"stamp_ns": h.stamp_ns, "positions": h.positions.to_vec(), "loads": loads}),
        ));
    }
    if let Some(h) = &o.hand {
        out.push((3, json!({"goals": h.goals.to_vec(), "speeds": h.speeds.to_vec()})));
    }
    if let Some(d) = &t.detection {
        out.push((
            4,
            json!({"u_px": d.u_px, "v_px": d.v_px, "s": v(d.s.as_slice()), "area_px": d.area_px,
                   "t_mid_exposure_ns": d.t_mid_exposure_ns}),
        ));
    }
    if let Some(ob) = &t.observation {
        out.push((
            8,
            json!({"t_s": ob.t_s, "camera": v(ob.c.as_slice()), "rotation_wxyz": v(ob.r.coords.as_slice()),
                   "s": v(ob.s.as_slice())}),
        ));
    }
    if let Some(e) = &t.estimate {
        let sigma: Vec<f64> = (0..7).map(|i| libm::sqrt(e.covariance[(i, i)].max(0.0))).collect();
        out.push((
            5,
            json!({"p0": v(e.p0().as_slice()), "v0": v(e.v0().as_slice()), "k_d": e.params[6],
                   "sigma": sigma, "covariance": v(e.covariance.as_slice()),
                   "residual_rms": e.residual_rms, "iterations": e.iterations,
                   "observations": e.observations}),
        ));
    }
    if let Some((t_s, p)) = &t.interception {
        out.push((6, json!({"t_s": t_s, "point": v(p.as_slice())})));
    }
    if let Some((t_ns, p)) = &t.committed {
        out.push((7, json!({"contact_ns": t_ns, "point": v(p.as_slice())})));
    }
    if let Some(f) = input.frame.as_ref().filter(|_| images) {
        let encoding = match f.format {
            PixelFormat::Rgb8 => "rgb8",
            PixelFormat::Bgr8 => "bgr8",
            PixelFormat::Yuyv => "yuv422_yuy2",
            // The frame's own phase follows from its offset.
            PixelFormat::Bayer8(p) => match p.shifted(f.offset.0, f.offset.1) {
                BayerPattern::Rggb => "bayer_rggb8",
                BayerPattern::Bggr => "bayer_bggr8",
                BayerPattern::Grbg => "bayer_grbg8",
                BayerPattern::Gbrg => "bayer_gbrg8",
            },
        };
        let ns = f.t_mid_exposure_ns;
        out.push((
            IMAGE,
            json!({"timestamp": {"sec": ns / 1_000_000_000, "nsec": ns % 1_000_000_000},
                   "frame_id": std::format!("camera roi {} {}", f.offset.0, f.offset.1),
                   "width": f.width, "height": f.height, "encoding": encoding,
                   "step": f.format.row_bytes(f.width),
                   "data": base64::engine::general_purpose::STANDARD.encode(&f.pixels)}),
        ));
    }
    out
}

#[cfg(test)]
mod tests {
    use firmware::catcher::{Catcher, CatcherConfig};
    use firmware::hand::{HandState, SERVOS};

    use super::*;

    #[test]
    fn the_hand_state_shows_each_servos_position_next_to_its_signed_load() {
        let positions: [u16; SERVOS] = core::array::from_fn(|i| 300 + 10 * i as u16);
        let mut loads = [0u16; SERVOS];
        // 512 counter-clockwise, full clockwise, and a register no AX-12 sends.
        (loads[1], loads[2], loads[3]) = (512, 2047, 2048);
        let hand = HandState { stamp_ns: 5_000_000, positions, loads };
        let input = TickInput {
            tick: 3,
            now_ns: 6_000_000,
            arm: None,
            hand: Some(hand),
            frame: None,
            frames_dropped: 0,
            device_fault: false,
            overrun: false,
            transient_errors: 0,
            oracle: None,
            estop: false,
        };
        let config = CatcherConfig::default();
        let sensor = (config.camera.width_px, config.camera.height_px);
        let outputs = Catcher::new(&config).unwrap().tick(&input.inputs(sensor).unwrap());
        let all = messages(&input, &outputs, false);
        let states: Vec<&Value> = all.iter().filter(|(k, _)| *k == HAND_STATE).map(|(_, v)| v).collect();
        assert_eq!(TOPICS[HAND_STATE], "/hand/state");
        let [state] = states[..] else { panic!("{states:?}") };
        assert_eq!(state["stamp_ns"], 5_000_000);
        assert_eq!(state["positions"], json!(positions.to_vec()));
        let shown = state["loads"].as_array().unwrap();
        assert_eq!(shown.len(), SERVOS);
        assert_eq!(shown[0], 0.0);
        assert!((shown[1].as_f64().unwrap() - 0.5).abs() < 1e-3, "{shown:?}");
        assert_eq!((&shown[2], &shown[3]), (&json!(-1.0), &Value::Null));
        // No hand state this tick, no message.
        let quiet = TickInput { hand: None, ..input };
        assert!(messages(&quiet, &outputs, false).iter().all(|(k, _)| *k != HAND_STATE));
    }
}
