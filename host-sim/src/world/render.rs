//! The simulated camera's pictures (docs/design.md §6): RGB frames of a scene with a known
//! truth, written apart from the firmware's vision code so that they can test it.
//!
//! A frame is built in linear DN ("digital numbers", 0–255 per channel) at full light,
//! back to front:
//!
//! 1. the background: an ordinary indoor scene (walls, floor, a door, a baseboard, floor
//!    seams) in greys and beiges with a low-saturation texture, the same for the same seed;
//! 2. the distractors: flat discs and rectangles in colours near the ball's hue;
//! 3. the glove, if the scene puts it behind the ball;
//! 4. the ball, by true perspective through the true lens, anti-aliased and motion-blurred;
//! 5. the glove, if it is in front of the ball (holding it, partly hiding it).
//!
//! Then every pixel is multiplied by the scene's lighting (a global gain and a gradient
//! across the image), sensor noise is added (read noise plus shot noise), and the result
//! is clamped to [0, 255] and rounded.
//!
//! **Only what changes is rendered** ([`render_window`]): the background at full light,
//! its lit copy under the lighting gradient and the lens's inverse at every pixel corner
//! are a camera's [`Backdrop`], prepared once; a frame paints the distractors, the glove
//! and the ball into small patches over their pixel boxes, and exposes the window a row at
//! a time in f32 (it vectorizes). A test checks the result against a straightforward
//! reference (everything painted in f64 over the whole sensor, corners undistorted per
//! frame): at most one sample in 10⁴ rounds the other way.
//!
//! **Cost** (`cargo bench -p host-sim --bench throw`, the shared 2-core machine): a full
//! 500 × 375 frame with a blurred ball at 1 m ≈ 0.8 ms, a 150 × 150 RoI of it ≈ 0.5 ms
//! (most of it the ball's anti-aliasing and blur), the background's light and noise alone
//! ≈ 0.6 ns a sample (0.32 ms a full frame); a ball 5 cm from the lens over the whole
//! image in 16 sub-frames ≈ 25 ms; the backdrop ≈ 3 ms once per camera, the lens map
//! (shared by the cameras of one lens) ≈ 10 ms once per process when filled.
//!
//! [`encode`] crops a region of interest and converts it to the bytes a camera driver
//! delivers (RGB8, BGR8, YUYV, Bayer8), ready for [`Frame::new`](firmware::vision::Frame::new).
//!
//! The scene and its truth, [`render`] and [`render_window`] are here; the rest in
//! child modules:
//!
//! - `lens`: the true lens's inverse at every pixel corner, shared by the cameras of a lens;
//! - `canvas`: the scene at full light over a box of sensor pixels, the distractors and
//!   the glove painted on it, and pixel boxes merged into patches;
//! - `backdrop`: what stays the same from frame to frame (the background, lit, and the
//!   lens map), and the indoor background's painting;
//! - `ball`: the ball: true perspective, shading, anti-aliasing, motion blur;
//! - `exposure`: light, sensor noise, clamping and rounding;
//! - `encoding`: a region of interest as a camera's bytes ([`encode`]).

mod backdrop;
mod ball;
mod canvas;
mod encoding;
mod exposure;
mod lens;

use core::fmt;

use firmware::camera::Intrinsics;
use firmware::config::ConfigError;
use firmware::vision::Window;

use nalgebra::{Vector2, Vector3};
use rand::RngExt;
use rand_chacha::ChaCha8Rng;

use super::noise::NoiseKey;
use super::{FieldError, finite3, require};
use ball::BallPainter;
use canvas::{Canvas, PixelBox, clamp_box, contains, merge_boxes};
use exposure::expose;

pub use backdrop::Backdrop;
pub use encoding::{EncodedFrame, encode};
pub(crate) use lens::lens_field;

/// A colour at full light, DN per channel: R, G, B.
pub type Rgb = [u8; 3];

/// The paper's orange ball (HLS hue 25°).
pub const BALL_ORANGE: Rgb = [235, 110, 20];
/// The thrower's blue glove.
pub const GLOVE_BLUE: Rgb = [40, 70, 190];
/// A red distractor (hue 0°).
pub const DISTRACTOR_RED: Rgb = [200, 30, 30];
/// A yellow distractor (hue 51°).
pub const DISTRACTOR_YELLOW: Rgb = [230, 200, 40];
/// Light skin (hue 34°): the thrower's face and arms.
pub const SKIN_LIGHT: Rgb = [224, 172, 105];
/// Dark skin (hue 28°).
pub const SKIN_DARK: Rgb = [141, 85, 36];
/// Brown wood (hue 25°, the ball's own, at low saturation): furniture, doors.
pub const WOOD_BROWN: Rgb = [133, 94, 66];
/// The distractor colours of nearby hue, for scenes that draw some.
pub const DISTRACTOR_PRESETS: [Rgb; 5] =
    [DISTRACTOR_RED, DISTRACTOR_YELLOW, SKIN_LIGHT, SKIN_DARK, WOOD_BROWN];

/// Most sub-frames of motion blur.
pub const MAX_BLUR_SUBFRAMES: u32 = 64;

/// A colour's channels as f64.
fn to_f64(c: Rgb) -> [f64; 3] {
    c.map(f64::from)
}

/// An RGB8 image: rows top to bottom, 3 bytes per pixel (R, G, B), no padding.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RgbImage {
    width: u32,
    height: u32,
    data: Vec<u8>,
}

impl RgbImage {
    /// An image from its bytes; `None` unless both sides are positive and
    /// `data.len() == 3 · width · height`.
    pub fn from_raw(width: u32, height: u32, data: Vec<u8>) -> Option<Self> {
        let len = (width as usize).checked_mul(height as usize)?.checked_mul(3)?;
        (width > 0 && height > 0 && data.len() == len).then_some(Self { width, height, data })
    }

    /// Width, px.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Height, px.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// The bytes, R G B per pixel, row after row.
    pub fn data(&self) -> &[u8] {
        &self.data
    }

    /// The colour at (x, y), or `None` outside the image.
    pub fn pixel(&self, x: u32, y: u32) -> Option<Rgb> {
        if x >= self.width || y >= self.height {
            return None;
        }
        let i = 3 * (y as usize * self.width as usize + x as usize);
        self.data.get(i..i + 3).and_then(|p| p.try_into().ok())
    }

    /// The whole image, as a region of interest.
    pub fn window(&self) -> Window {
        Window { x: 0, y: 0, width: self.width, height: self.height }
    }

    /// The bytes of row `y` (in bounds by the callers' checks; empty otherwise).
    fn row(&self, y: u32) -> &[u8] {
        let len = 3 * self.width as usize;
        let start = y as usize * len;
        self.data.get(start..start + len).unwrap_or(&[])
    }
}

/// The ball as the camera sees it during one exposure.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BallLook {
    /// Centre at mid-exposure, camera frame (z forward, x right, y down), m.
    pub centre_m: Vector3<f64>,
    /// Velocity relative to the camera, camera frame, m/s (motion blur).
    pub velocity_m_s: Vector3<f64>,
    /// Radius, m.
    pub radius_m: f64,
    /// Diffuse colour where fully lit.
    pub albedo: Rgb,
    /// Peak of the specular highlight, as a fraction of 255 DN (0: matte).
    pub specular: f64,
    /// Blinn–Phong exponent of the highlight (larger: smaller highlight).
    pub shininess: u32,
}

impl Default for BallLook {
    /// The paper's ball (r = 0.035 m, orange), 1 m ahead, still, with a small highlight.
    fn default() -> Self {
        Self {
            centre_m: Vector3::new(0.0, 0.0, 1.0),
            velocity_m_s: Vector3::zeros(),
            radius_m: 0.035,
            albedo: BALL_ORANGE,
            specular: 0.15,
            shininess: 40,
        }
    }
}

/// The thrower's glove: an elliptical blob in the image, shaded darker toward its rim.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GloveLook {
    /// Centre, px (sensor coordinates).
    pub centre_px: Vector2<f64>,
    /// Semi-axes before rotation (along image x, along image y), px.
    pub semi_axes_px: Vector2<f64>,
    /// Rotation of the first axis from image x toward image y, rad.
    pub angle_rad: f64,
    /// Colour where fully lit.
    pub colour: Rgb,
    /// Drawn over the ball (fingers in front of a held ball) instead of behind it.
    pub in_front_of_ball: bool,
}

impl GloveLook {
    /// A box around every pixel it may touch, px.
    fn bounds(&self) -> (Vector2<f64>, Vector2<f64>) {
        let reach = Vector2::repeat(self.semi_axes_px.x.max(self.semi_axes_px.y) + 1.0);
        (self.centre_px - reach, self.centre_px + reach)
    }
}

/// A distractor's outline, px (sensor coordinates).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Shape {
    /// A disc.
    Disc {
        /// Centre, px.
        centre_px: Vector2<f64>,
        /// Radius, px.
        radius_px: f64,
    },
    /// An axis-aligned rectangle [min.x, max.x] × [min.y, max.y] (pixel edges at ±½).
    Rect {
        /// Top-left corner, px.
        min_px: Vector2<f64>,
        /// Bottom-right corner, px.
        max_px: Vector2<f64>,
    },
}

/// A flat coloured object of nearby hue that the detector must not take for the ball.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Distractor {
    /// Where it is.
    pub shape: Shape,
    /// Its colour where fully lit (see [`DISTRACTOR_PRESETS`]).
    pub colour: Rgb,
}

impl Distractor {
    /// A box around every pixel it may touch, px.
    fn bounds(&self) -> (Vector2<f64>, Vector2<f64>) {
        match self.shape {
            Shape::Disc { centre_px, radius_px } => {
                let r = Vector2::repeat(radius_px + 1.0);
                (centre_px - r, centre_px + r)
            }
            Shape::Rect { min_px, max_px } => (min_px, max_px),
        }
    }
}

/// The scene's illumination.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lighting {
    /// Global factor on every pixel: 1 nominal, 0.8…1.2 for ±20 % lighting changes.
    pub gain: f64,
    /// Relative change of the light across the image: factor
    /// 1 + g_x (u/W − ½) + g_y (v/H − ½) (clamped at 0).
    pub gradient: Vector2<f64>,
    /// Fraction of full light that reaches the ball's unlit side.
    pub ambient: f64,
    /// Direction from the scene toward the light, camera frame (need not be unit).
    pub towards_light: Vector3<f64>,
}

impl Default for Lighting {
    /// Ceiling light above and in front of the ball, 15 % brighter to the right, 10 %
    /// darker toward the top.
    fn default() -> Self {
        Self {
            gain: 1.0,
            gradient: Vector2::new(0.15, 0.10),
            ambient: 0.35,
            towards_light: Vector3::new(0.2, -1.0, -0.8),
        }
    }
}

impl Lighting {
    /// Uniform full light and no shading: every surface shows its colour exactly.
    pub fn flat() -> Self {
        Self {
            gain: 1.0,
            gradient: Vector2::zeros(),
            ambient: 1.0,
            towards_light: Vector3::new(0.0, -1.0, -1.0),
        }
    }

    /// The light at pixel (u, v) is `gain · max(0, 1 + column[u] + row(v))`: the
    /// gradient's terms g_x (u/W − ½) for every column of a W-px row.
    /// (For the `count` columns from sensor column `x0` of a `width`-px sensor.)
    fn column_terms(&self, x0: u32, count: u32, width: u32) -> Vec<f64> {
        (x0..x0 + count).map(|u| self.gradient.x * (u as f64 / width as f64 - 0.5)).collect()
    }

    /// The gradient's term g_y (v/H − ½) for row v of an H-px image.
    fn row_term(&self, v: u32, height: u32) -> f64 {
        self.gradient.y * (v as f64 / height as f64 - 0.5)
    }
}

/// What is behind everything.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Background {
    /// An ordinary indoor scene generated from this seed.
    Indoor {
        /// The same seed gives the same scene.
        seed: u64,
    },
    /// One colour everywhere (for measurements).
    Uniform(Rgb),
}

/// The sensor's noise.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SensorNoise {
    /// Read noise, DN (1σ).
    pub read_sigma_dn: f64,
    /// Conversion gain, electrons per DN: shot noise has variance S / g in DN² at signal S.
    /// `f64::INFINITY` turns shot noise off.
    pub electrons_per_dn: f64,
}

impl SensorNoise {
    /// No noise at all: the render is the exact scene, rounded.
    pub const NONE: Self = Self { read_sigma_dn: 0.0, electrons_per_dn: f64::INFINITY };

    fn is_none(&self) -> bool {
        self.read_sigma_dn == 0.0 && self.electrons_per_dn == f64::INFINITY
    }
}

impl Default for SensorNoise {
    /// 3 DN read noise; 20 e⁻/DN, so 3.2 DN of shot noise at 200 DN.
    fn default() -> Self {
        Self { read_sigma_dn: 3.0, electrons_per_dn: 20.0 }
    }
}

/// Everything one frame shows.
#[derive(Clone, Debug, PartialEq)]
pub struct Scene {
    /// The *true* lens and sensor (the firmware may be given a different calibration).
    pub intrinsics: Intrinsics,
    /// The ball, if it is in the scene.
    pub ball: Option<BallLook>,
    /// The glove, if it is in the scene.
    pub glove: Option<GloveLook>,
    /// Distractors, drawn in order.
    pub distractors: Vec<Distractor>,
    /// The illumination.
    pub lighting: Lighting,
    /// What is behind everything.
    pub background: Background,
    /// The sensor's noise.
    pub noise: SensorNoise,
    /// Exposure time, s (global shutter).
    pub exposure_s: f64,
    /// Sub-frames averaged over the exposure, 1..=[`MAX_BLUR_SUBFRAMES`].
    pub blur_subframes: u32,
}

impl Default for Scene {
    /// The paper's camera, its ball 1 m ahead, an indoor background (seed 0), default
    /// light and noise, a 2 ms exposure in 8 sub-frames; no glove, no distractors.
    fn default() -> Self {
        Self {
            intrinsics: Intrinsics::default(),
            ball: Some(BallLook::default()),
            glove: None,
            distractors: Vec::new(),
            lighting: Lighting::default(),
            background: Background::Indoor { seed: 0 },
            noise: SensorNoise::default(),
            exposure_s: 0.002,
            blur_subframes: 8,
        }
    }
}

/// Why a scene could not be rendered or a frame not encoded.
#[derive(Clone, Debug, PartialEq)]
pub enum RenderError {
    /// The scene's intrinsics are invalid.
    Intrinsics(ConfigError),
    /// A scene field is out of range: its path (e.g. `ball.radius_m` or
    /// `distractors[2].shape`) and what is required of it.
    Scene(FieldError),
    /// The region of interest is empty or not inside the image.
    Roi {
        /// The region asked for.
        roi: Window,
        /// The image's width, px.
        width: u32,
        /// The image's height, px.
        height: u32,
    },
    /// YUYV shares chroma between pixel pairs: it needs an even x and an even width.
    OddYuyv {
        /// The region asked for.
        roi: Window,
    },
}

impl fmt::Display for RenderError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Intrinsics(e) => write!(f, "scene intrinsics: {e}"),
            Self::Scene(e) => write!(f, "scene field {e}"),
            Self::Roi { roi, width, height } => write!(
                f,
                "region of interest {}×{} at ({}, {}) is empty or not inside the {width}×{height} image",
                roi.width, roi.height, roi.x, roi.y
            ),
            Self::OddYuyv { roi } => write!(
                f,
                "YUYV needs an even x and width; region of interest {}×{} at ({}, {})",
                roi.width, roi.height, roi.x, roi.y
            ),
        }
    }
}

impl std::error::Error for RenderError {}

impl From<FieldError> for RenderError {
    fn from(e: FieldError) -> Self {
        Self::Scene(e)
    }
}

fn finite2(v: &Vector2<f64>) -> bool {
    v.x.is_finite() && v.y.is_finite()
}

impl Scene {
    /// Checks every field; the first violation is returned.
    pub fn validate(&self) -> Result<(), RenderError> {
        self.intrinsics.validate().map_err(RenderError::Intrinsics)?;
        require(
            self.exposure_s.is_finite() && (0.0..=1.0).contains(&self.exposure_s),
            "exposure_s",
            "must be in [0, 1] s",
        )?;
        require(
            (1..=MAX_BLUR_SUBFRAMES).contains(&self.blur_subframes),
            "blur_subframes",
            "must be in 1..=64",
        )?;
        let n = &self.noise;
        require(
            n.read_sigma_dn.is_finite() && n.read_sigma_dn >= 0.0,
            "noise.read_sigma_dn",
            "must be finite and >= 0",
        )?;
        require(n.electrons_per_dn > 0.0, "noise.electrons_per_dn", "must be > 0 (infinity: no shot noise)")?;
        let l = &self.lighting;
        require(l.gain.is_finite() && l.gain >= 0.0, "lighting.gain", "must be finite and >= 0")?;
        require(finite2(&l.gradient), "lighting.gradient", "must be finite")?;
        require((0.0..=1.0).contains(&l.ambient), "lighting.ambient", "must be in [0, 1]")?;
        require(
            finite3(&l.towards_light) && l.towards_light.norm_squared() > 0.0,
            "lighting.towards_light",
            "must be finite and nonzero",
        )?;
        if let Some(b) = &self.ball {
            require(b.radius_m.is_finite() && b.radius_m > 0.0, "ball.radius_m", "must be finite and > 0")?;
            require(finite3(&b.centre_m), "ball.centre_m", "must be finite")?;
            require(finite3(&b.velocity_m_s), "ball.velocity_m_s", "must be finite")?;
            require(b.specular.is_finite() && b.specular >= 0.0, "ball.specular", "must be finite and >= 0")?;
            require(b.shininess >= 1, "ball.shininess", "must be >= 1")?;
            let outside = subframe_centres(b, self.exposure_s, self.blur_subframes)
                .all(|p| libm::sqrt(p.norm_squared()) > b.radius_m);
            require(outside, "ball.centre_m", "the camera must stay outside the ball during the exposure")?;
        }
        if let Some(g) = &self.glove {
            require(finite2(&g.centre_px), "glove.centre_px", "must be finite")?;
            require(
                finite2(&g.semi_axes_px) && g.semi_axes_px.x > 0.0 && g.semi_axes_px.y > 0.0,
                "glove.semi_axes_px",
                "must be finite and > 0",
            )?;
            require(g.angle_rad.is_finite(), "glove.angle_rad", "must be finite")?;
        }
        for (i, d) in self.distractors.iter().enumerate() {
            let ok = match d.shape {
                Shape::Disc { centre_px, radius_px } => {
                    finite2(&centre_px) && radius_px.is_finite() && radius_px > 0.0
                }
                Shape::Rect { min_px, max_px } => {
                    finite2(&min_px) && finite2(&max_px) && min_px.x <= max_px.x && min_px.y <= max_px.y
                }
            };
            require(ok, &format!("distractors[{i}].shape"), "must be finite, with radius > 0 or min <= max")?;
        }
        Ok(())
    }
}

/// The ball's centres at the N sub-frame times t_k = T ((k + ½)/N − ½).
fn subframe_centres(ball: &BallLook, exposure_s: f64, n: u32) -> impl Iterator<Item = Vector3<f64>> + '_ {
    (0..n).map(move |k| {
        let t = exposure_s * ((k as f64 + 0.5) / n as f64 - 0.5);
        ball.centre_m + ball.velocity_m_s * t
    })
}

/// The ball's centre at mid-exposure and where the camera sees it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BallTruth {
    /// Centre, camera frame, m.
    pub centre_m: Vector3<f64>,
    /// Normalized image coordinates s = (x/z, y/z).
    pub normalized: Vector2<f64>,
    /// Pixel of s through the true lens, `intrinsics.distort(s)`.
    pub pixel: Vector2<f64>,
}

/// The truth of `scene`'s frame; `None` without a ball or with its centre not in front
/// of the camera.
pub fn truth(scene: &Scene) -> Option<BallTruth> {
    let ball = scene.ball.as_ref()?;
    let p = ball.centre_m;
    // `p.z > 0` is false for NaN too: an unvalidated scene gets no truth rather than NaN.
    (p.z > 0.0).then(|| {
        let normalized = Vector2::new(p.x / p.z, p.y / p.z);
        BallTruth { centre_m: p, normalized, pixel: scene.intrinsics.distort(&normalized) }
    })
}

/// Renders `scene`; `rng` draws the frame's noise seed (and is not touched without noise).
/// The same as [`render_window`] over the whole sensor with a [`Backdrop`] built for the
/// scene, as frame 0 of a camera with that seed.
pub fn render(scene: &Scene, rng: &mut ChaCha8Rng) -> Result<RgbImage, RenderError> {
    scene.validate()?;
    let backdrop = Backdrop::for_scene(scene);
    let seed = if scene.noise.is_none() { 0 } else { rng.random() };
    let roi = Window { x: 0, y: 0, width: scene.intrinsics.width_px, height: scene.intrinsics.height_px };
    render_window(scene, &backdrop, roi, NoiseKey { seed, frame: 0 })
}

/// Renders only the window `roi` of `scene` (sensor coordinates) over `backdrop`, which
/// must have been built for the scene's background, lens and lighting gradient, with the
/// sensor noise of frame `noise` ([`PixelNoise`](super::noise::PixelNoise); ignored if the
/// scene has no noise).
///
/// Only what changes is painted: the distractors, the glove and the ball are drawn (in
/// sensor coordinates, through the true lens) into patches of the background at full
/// light that cover their pixel boxes within the window (objects whose boxes overlap share
/// a patch and are drawn in order); every other pixel is the backdrop's lit background.
/// Then gain, noise, clamping and rounding. A pixel's value does not depend on the
/// window: every window is the crop of the full frame with the same key, with or without
/// noise (a test checks it bit for bit), and the cost scales with the window's area plus
/// the objects' boxes.
pub fn render_window(
    scene: &Scene,
    backdrop: &Backdrop,
    roi: Window,
    noise: NoiseKey,
) -> Result<RgbImage, RenderError> {
    scene.validate()?;
    let (width, height) = (scene.intrinsics.width_px, scene.intrinsics.height_px);
    require(
        backdrop.lens.intrinsics == scene.intrinsics
            && backdrop.background == scene.background
            && backdrop.gradient == scene.lighting.gradient,
        "backdrop",
        "must be built for the scene's background, lens and lighting gradient",
    )?;
    let right = roi.x.checked_add(roi.width);
    let bottom = roi.y.checked_add(roi.height);
    let inside = matches!((right, bottom), (Some(r), Some(b)) if r <= width && b <= height);
    if roi.width == 0 || roi.height == 0 || !inside {
        return Err(RenderError::Roi { roi, width, height });
    }
    // What is drawn, in order, with the pixel box it may touch within the window.
    let window = PixelBox { x0: roi.x, y0: roi.y, x1: roi.x + roi.width - 1, y1: roi.y + roi.height - 1 };
    let painter = scene
        .ball
        .as_ref()
        .map(|b| BallPainter::new(b, &scene.lighting, scene.exposure_s, scene.blur_subframes));
    let mut layers: Vec<(Layer<'_>, PixelBox)> = Vec::new();
    for d in &scene.distractors {
        let (min, max) = d.bounds();
        layers.extend(clamp_box(window, min, max).map(|b| (Layer::Distractor(d), b)));
    }
    let glove = |g: &GloveLook| {
        let (min, max) = g.bounds();
        clamp_box(window, min, max)
    };
    if let Some(g) = scene.glove.as_ref().filter(|g| !g.in_front_of_ball) {
        layers.extend(glove(g).map(|b| (Layer::Glove(g), b)));
    }
    if let Some((p, (min, max))) =
        painter.as_ref().and_then(|p| Some((p, p.bounds(&scene.intrinsics, backdrop.lens.field)?)))
    {
        layers.extend(clamp_box(window, min, max).map(|b| (Layer::Ball(p), b)));
    }
    if let Some(g) = scene.glove.as_ref().filter(|g| g.in_front_of_ball) {
        layers.extend(glove(g).map(|b| (Layer::Glove(g), b)));
    }
    let patches: Vec<Canvas> = merge_boxes(layers.iter().map(|(_, b)| *b).collect())
        .into_iter()
        .map(|patch| {
            let mut canvas = backdrop.canvas.crop(patch);
            for (layer, b) in &layers {
                if contains(patch, *b) {
                    match layer {
                        Layer::Distractor(d) => canvas.paint_distractor(d),
                        Layer::Glove(g) => canvas.paint_glove(g),
                        Layer::Ball(p) => p.paint(&mut canvas, &scene.intrinsics, Some(&backdrop.lens)),
                    }
                }
            }
            canvas
        })
        .collect();
    Ok(expose(backdrop, &patches, roi, &scene.lighting, &scene.noise, noise))
}

/// One thing drawn over the background.
enum Layer<'a> {
    Distractor(&'a Distractor),
    Glove(&'a GloveLook),
    Ball(&'a BallPainter),
}

#[cfg(test)]
mod tests;
