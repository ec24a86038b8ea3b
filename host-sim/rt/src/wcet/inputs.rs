//! What `wcet` times: a recorded log's ticks as recorded, or with adversarial frames
//! ([`super::pattern`]). Every input but the frames' pixels stays as recorded (arm and
//! hand states, times, which ticks have a frame, its format and exposure time); a frame
//! made all pattern covers the window the catcher asked for.

use std::borrow::Cow;
use std::collections::HashMap;

use firmware::catcher::{Catcher, Outputs, Phase};
use firmware::vision::{Detection, PixelFormat, Window, roi};
use hal::recording::{Log, TickInput};
use serde::Serialize;

use super::WcetError;
use super::pattern::{Palette, pattern_background, pattern_frame_with, ring_window};

/// Which inputs a timed log is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum InputKind {
    /// A simulated throw, as recorded.
    Simulated,
    /// A robot's log (`--log`), as recorded.
    Recorded,
    /// Every frame all pattern, in the window the catcher asks for (a camera that sends
    /// the requested window): it never sees a ball, so it searches the full image in
    /// stripes, each at its worst.
    AdversarialFrames,
    /// As adversarial-frames, with a ring the detector takes for the ball, inscribed in
    /// the middle search stripe: it finds it there, then keeps it in the RoI, where besides
    /// labelling the most runs it fills the ring's hole and adapts the ball's colour over
    /// its box, nearly the whole window. Never moving, it is never thrown.
    AdversarialBall,
    /// Once the throw has started, the recorded frames with everything but the detected
    /// ball replaced by the pattern: the catcher tracks, estimates and plans as recorded
    /// while vision is at its worst, and a window without the ball (the RoI widened after
    /// misses) is all pattern.
    AdversarialBackground,
}

impl InputKind {
    /// The inputs made of each source log, in log-index order: log index =
    /// [`super::VARIANTS`] × source + k.
    pub fn variants(robot: bool) -> [Self; super::VARIANTS] {
        let recorded = if robot { Self::Recorded } else { Self::Simulated };
        [recorded, Self::AdversarialFrames, Self::AdversarialBall, Self::AdversarialBackground]
    }
}

/// A fresh catcher on a log's ticks as one kind of inputs gives them: adversarial frames
/// are made tick by tick for the window the catcher will search, which is the one it
/// asked for at the end of the tick before.
pub struct Replay<'a> {
    log: &'a Log,
    kind: InputKind,
    catcher: Catcher,
    sensor: (u32, u32),
    /// The window the catcher searches next.
    window: Window,
    /// Whether its throw has started (its phase after the last tick).
    throwing: bool,
    /// The recorded ball detections, by tick: what adversarial-background keeps.
    detections: HashMap<u64, Detection>,
    palette: Option<(PixelFormat, Palette)>,
    /// The squares of each class in the last frame made.
    squares: [usize; 2],
    next: usize,
}

impl<'a> Replay<'a> {
    /// At the log's first tick.
    pub fn new(log: &'a Log, kind: InputKind) -> Result<Self, WcetError> {
        let sensor = (log.config.camera.width_px, log.config.camera.height_px);
        let detections =
            log.outputs.iter().filter_map(|o| o.outputs.telemetry.detection.map(|d| (o.tick, d))).collect();
        Ok(Self {
            log,
            kind,
            catcher: Catcher::new(&log.config).map_err(WcetError::Firmware)?,
            sensor,
            // A new detector's window: the first stripe.
            window: roi::stripe(&log.config.vision, sensor, 0),
            throwing: false,
            detections,
            palette: None,
            squares: [0; 2],
            next: 0,
        })
    }

    /// The sensor the frames are on.
    pub fn sensor(&self) -> (u32, u32) {
        self.sensor
    }

    /// The catcher, before the tick of the last [`Self::next_input`].
    pub fn catcher(&self) -> &Catcher {
        &self.catcher
    }

    /// The squares of each class (ball, glove) in the frame of the last
    /// [`Self::next_input`]: none in a frame as recorded.
    pub fn squares(&self) -> [usize; 2] {
        self.squares
    }

    /// The next tick's inputs; `None` after the last.
    pub fn next_input(&mut self) -> Option<Cow<'a, TickInput>> {
        let input = self.log.inputs.get(self.next)?;
        self.next += 1;
        self.squares = [0; 2];
        let Some(recorded) = &input.frame else { return Some(Cow::Borrowed(input)) };
        let adversarial = match self.kind {
            InputKind::AdversarialFrames | InputKind::AdversarialBall => true,
            // A frame without its pixels cannot keep the ball: as recorded (it fails).
            InputKind::AdversarialBackground => self.throwing && !recorded.pixels.is_empty(),
            InputKind::Simulated | InputKind::Recorded => false,
        };
        if !adversarial {
            return Some(Cow::Borrowed(input));
        }
        let format = recorded.format;
        let palette = match self.palette {
            Some((f, p)) if f == format => p,
            _ => self.palette.insert((format, Palette::new(&self.log.config.vision, format))).1,
        };
        let (frame, squares) = match self.kind {
            InputKind::AdversarialFrames | InputKind::AdversarialBall => {
                // Once found, the RoI stays on the ring, at its most samples (the
                // paper's 150×150, pixel by pixel).
                let ring = (self.kind == InputKind::AdversarialBall)
                    .then(|| ring_window(&self.log.config.vision, self.sensor));
                pattern_frame_with(
                    &palette,
                    format,
                    self.sensor,
                    self.window,
                    ring,
                    recorded.t_mid_exposure_ns,
                )
            }
            _ => pattern_background(
                &self.log.config.vision,
                &palette,
                recorded,
                self.window,
                self.detections.get(&input.tick),
            ),
        };
        self.squares = squares;
        Some(Cow::Owned(TickInput {
            tick: input.tick,
            now_ns: input.now_ns,
            arm: input.arm,
            hand: input.hand,
            frame: Some(frame),
            frames_dropped: input.frames_dropped,
            device_fault: input.device_fault,
            overrun: input.overrun,
            oracle: input.oracle,
            transient_errors: input.transient_errors,
            estop: input.estop,
        }))
    }

    /// Runs `input`'s tick (the last [`Self::next_input`]); `None` if its frame is
    /// corrupt (no tick).
    pub fn tick(&mut self, input: &TickInput) -> Option<Outputs> {
        let out = self.catcher.tick(&input.inputs(self.sensor).ok()?);
        self.window = out.roi;
        self.throwing = out.phase != Phase::WaitForThrow;
        Some(out)
    }
}
