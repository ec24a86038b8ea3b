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
//! **The ball.** The camera sees a sphere of radius R centred at p (camera frame) along the
//! rays d = (X, Y, 1) through the *undistorted* normalized coordinates of each pixel. A ray
//! hits the sphere iff d·p > 0 and (d·p)² ≥ |d|² (|p|² − R²), i.e. iff its angle γ to p is
//! at most the sphere's angular radius α, sin α = R / |p|. Nothing here assumes the image
//! is a circle: off the optical axis it is an ellipse whose centre lies outward of the
//! projection of p (see the tests), as on a real camera. The shading is Lambert plus
//! ambient, with an optional Blinn–Phong highlight:
//!
//! ```text
//! c = albedo · (a + (1 − a) max(0, n·l)) + 255 · k_s · max(0, n·h)^m,   h = (l + v) / |l + v|
//! ```
//!
//! (n the surface normal at the hit point, l toward the light, v toward the camera.)
//!
//! **Anti-aliasing.** A pixel covers [u − ½, u + ½] × [v − ½, v + ½] (centres at integers).
//! Its corners are undistorted exactly ([`Intrinsics::undistort`]); inside the pixel the
//! normalized coordinates are interpolated bilinearly between them, which is exact without
//! distortion and off by less than 1e-3 px for a strong wide-angle lens (a test measures
//! it). A pixel whose whole footprint lies within α − δ of p (δ bounds the footprint's
//! angular radius: the plane z = 1 is tangent to the unit sphere, so plane distances bound
//! angles) is inside and shaded once at its centre; one beyond α + δ is outside; only the
//! pixels in between are supersampled, 8 × 8 rays for the coverage and one shading along
//! their mean hit ray. This is done per sub-frame, so motion blur does not widen the
//! supersampled band. In the tests the coverage-weighted centroid matches the analytic
//! silhouette's to 0.005 px (on-axis, off-axis at 0.3 m, through a distorting lens), and
//! a test checks that these shortcuts give exactly what supersampling every pixel gives.
//! The painter works a row at a time, each sub-frame over the whole row in fixed-length
//! loops that vectorize (a ball 5 cm from the lens covers the whole image in 16
//! sub-frames); a test checks it against the pixel-by-pixel painter to 1e-9 DN.
//!
//! **Motion blur.** The exposure of length T is averaged over N sub-frames at
//! t_k = T ((k + ½)/N − ½) around mid-exposure, the ball at p + v t_k. The frame's truth
//! is the ball at mid-exposure: s = (x/z, y/z) and the pixel `intrinsics.distort(s)`.
//!
//! **Noise.** Per channel, σ² = σ_read² + S / g with S the signal in DN and g the
//! conversion gain in electrons per DN (shot noise: S·g electrons have variance S·g, so
//! S has variance S/g), times a standard normal sample of the frame's [`PixelNoise`]: a
//! pure function of (noise seed, frame index, sensor pixel), so a window sees exactly the
//! noise of the same pixels of the full frame. The background comes from its own seed.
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
//! delivers (RGB8, BGR8, YUYV, Bayer8), ready for [`Frame::new`].

use core::fmt;

use firmware::camera::Intrinsics;
use firmware::config::ConfigError;
use firmware::vision::Window;
use firmware::vision::frame::{BayerPattern, Frame, FrameError, PixelFormat};
use std::sync::{Arc, Mutex, OnceLock, PoisonError};

use nalgebra::{Vector2, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::noise::{NoiseKey, PixelNoise, uniform};
use super::{FieldError, require};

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

/// Rays per pixel side where the ball's edge crosses a pixel.
const SUPERSAMPLING: usize = 8;
/// Points on the silhouette's boundary that bound the ball's pixel box.
const BOUNDARY_SAMPLES: usize = 64;
/// Margin around that box, px: covers the polygon's sag and the lens's bending of it.
const BOX_MARGIN_PX: f64 = 2.0;
/// A silhouette ray closer to the image plane than this (d_z/|d|) makes the box the whole
/// image: the silhouette is then too large or unbounded to sample.
const MIN_BOUNDARY_DZ: f64 = 0.05;
/// Most sub-frames of motion blur.
pub const MAX_BLUR_SUBFRAMES: u32 = 64;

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

fn finite3(v: &Vector3<f64>) -> bool {
    v.x.is_finite() && v.y.is_finite() && v.z.is_finite()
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

/// Corners per chunk of a row of the [`LensMap`].
const LENS_CHUNK: usize = 32;

/// The true lens's inverse at every pixel corner (x − ½, y − ½), x = 0..=W, y = 0..=H:
/// exactly [`Intrinsics::undistort`]'s values (`None` where it has no inverse), each
/// computed once, on first use, in chunks of [`LENS_CHUNK`] corners of a row (a throw's
/// ball visits a small part of the image; the whole map would cost ≈ 20 ms).
#[derive(Clone)]
struct LensMap {
    intrinsics: Intrinsics,
    /// Corners per row, W + 1.
    columns: usize,
    chunks_per_row: usize,
    chunks: Vec<OnceLock<CornerChunk>>,
    /// [`lens_field`] of the lens.
    field: f64,
}

/// Consecutive corners of a row of the [`LensMap`].
type CornerChunk = Box<[Option<Vector2<f64>>]>;

/// The normalized coordinates of the pixel corner (x − ½, y − ½) through the lens.
fn lens_corner(intrinsics: &Intrinsics, x: u32, y: u32) -> Option<Vector2<f64>> {
    intrinsics.undistort(&Vector2::new(x as f64 - 0.5, y as f64 - 0.5)).ok()
}

impl LensMap {
    fn new(intrinsics: Intrinsics) -> Self {
        let columns = intrinsics.width_px as usize + 1;
        let chunks_per_row = columns.div_ceil(LENS_CHUNK);
        let rows = intrinsics.height_px as usize + 1;
        Self {
            intrinsics,
            columns,
            chunks_per_row,
            chunks: (0..rows * chunks_per_row).map(|_| OnceLock::new()).collect(),
            field: lens_field(&intrinsics),
        }
    }

    /// Chunk `c` of corner row `y` (empty outside the map).
    fn chunk(&self, y: u32, c: usize) -> &[Option<Vector2<f64>>] {
        let Some(cell) = self.chunks.get(y as usize * self.chunks_per_row + c) else { return &[] };
        cell.get_or_init(|| {
            let x0 = c * LENS_CHUNK;
            let x1 = (x0 + LENS_CHUNK).min(self.columns);
            (x0..x1).map(|x| lens_corner(&self.intrinsics, x as u32, y)).collect()
        })
    }

    /// Appends corners [x0, x1] × [y0, y1] (inclusive), row after row, to `out`; a corner
    /// outside the map is `None`.
    fn corners(&self, (x0, x1): (u32, u32), (y0, y1): (u32, u32), out: &mut Vec<Option<Vector2<f64>>>) {
        for y in y0..=y1 {
            let mut x = x0 as usize;
            while x <= x1 as usize {
                let c = x / LENS_CHUNK;
                let end = ((c + 1) * LENS_CHUNK - 1).min(x1 as usize);
                let chunk = self.chunk(y, c);
                let got = chunk.get(x - c * LENS_CHUNK..=end - c * LENS_CHUNK).unwrap_or(&[]);
                out.extend_from_slice(got);
                out.extend((got.len()..end + 1 - x).map(|_| None));
                x = end + 1;
            }
        }
    }
}

/// Lens maps kept for reuse by [`shared_lens_map`].
const LENS_MAPS_KEPT: usize = 4;

/// The [`LensMap`] of `intrinsics`, shared by every camera with that lens in the process
/// (the last [`LENS_MAPS_KEPT`] lenses asked for are kept): its corners are a pure function
/// of the lens, so which camera, thread or throw fills one first changes no value, and a
/// campaign undistorts each corner once rather than once per throw (the near ball of a
/// throw's last frames visits the whole map: ≈ 10 ms).
fn shared_lens_map(intrinsics: Intrinsics) -> Arc<LensMap> {
    static MAPS: Mutex<Vec<Arc<LensMap>>> = Mutex::new(Vec::new());
    let mut maps = MAPS.lock().unwrap_or_else(PoisonError::into_inner);
    if let Some(map) = maps.iter().find(|m| m.intrinsics == intrinsics) {
        return Arc::clone(map);
    }
    let map = Arc::new(LensMap::new(intrinsics));
    maps.push(Arc::clone(&map));
    if maps.len() > LENS_MAPS_KEPT {
        maps.remove(0);
    }
    map
}

/// What stays the same from one frame of a camera to the next, prepared once (docs/design.md
/// §6 asks for a world fast enough to render and process every frame): the background at
/// full light (f64, for painting the objects over it), the background under the
/// lighting gradient (f32, what most pixels of a frame are before gain and noise), the
/// gradient's factor per column and row, and the true lens's inverse at every pixel
/// corner (a `LensMap`, filled on demand). Built for one background, lens and gradient;
/// [`render_window`] refuses a scene with others.
#[derive(Clone)]
pub struct Backdrop {
    background: Background,
    gradient: Vector2<f64>,
    canvas: Canvas,
    /// `canvas` times the gradient's factor, f32, R G B per pixel, row after row.
    lit: Vec<f32>,
    /// g_x (u/W − ½) per column u.
    column_terms: Vec<f64>,
    /// g_y (v/H − ½) per row v.
    row_terms: Vec<f64>,
    /// Shared by every backdrop of the same lens ([`shared_lens_map`]).
    lens: Arc<LensMap>,
}

impl Backdrop {
    /// `background` painted on the sensor of `intrinsics` (exactly as [`render`] paints
    /// it), lit by the lighting `gradient` (see [`Lighting::gradient`]).
    pub fn new(background: Background, intrinsics: Intrinsics, gradient: Vector2<f64>) -> Self {
        let (width, height) = (intrinsics.width_px, intrinsics.height_px);
        let mut canvas = Canvas::new(width, height);
        match background {
            Background::Indoor { seed } => canvas.paint_indoor(seed),
            Background::Uniform(c) => canvas.fill(c),
        }
        let lighting = Lighting { gradient, ..Lighting::flat() };
        let column_terms = lighting.column_terms(0, width, width);
        let row_terms: Vec<f64> = (0..height).map(|v| lighting.row_term(v, height)).collect();
        let mut lit = Vec::with_capacity(canvas.rgb.len());
        if width > 0 {
            for (row, &row_term) in canvas.rgb.chunks_exact(3 * width as usize).zip(&row_terms) {
                for (px, &column_term) in row.chunks_exact(3).zip(&column_terms) {
                    let factor = light_factor(column_term, row_term);
                    lit.extend(px.iter().map(|&v| (v * factor) as f32));
                }
            }
        }
        Self { background, gradient, canvas, lit, column_terms, row_terms, lens: shared_lens_map(intrinsics) }
    }

    /// [`Self::new`] for `scene`'s background, lens and lighting gradient.
    pub fn for_scene(scene: &Scene) -> Self {
        Self::new(scene.background, scene.intrinsics, scene.lighting.gradient)
    }

    /// Width, px.
    pub fn width(&self) -> u32 {
        self.canvas.width
    }

    /// Height, px.
    pub fn height(&self) -> u32 {
        self.canvas.height
    }

    /// The gradient's factor at sensor pixel (x, y) (inside, by the callers' checks).
    fn factor(&self, x: u32, y: u32) -> f64 {
        let column = self.column_terms.get(x as usize).copied().unwrap_or(0.0);
        let row = self.row_terms.get(y as usize).copied().unwrap_or(0.0);
        light_factor(column, row)
    }
}

/// The lighting gradient's factor max(0, 1 + column term + row term) (see
/// [`Lighting::column_terms`]); the gain multiplies it.
fn light_factor(column_term: f64, row_term: f64) -> f64 {
    (1.0 + column_term + row_term).max(0.0)
}

/// Renders only the window `roi` of `scene` (sensor coordinates) over `backdrop`, which
/// must have been built for the scene's background, lens and lighting gradient, with the
/// sensor noise of frame `noise` ([`PixelNoise`]; ignored if the scene has no noise).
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

/// Pixels [x0, x1] × [y0, y1], inclusive, sensor coordinates.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct PixelBox {
    x0: u32,
    y0: u32,
    x1: u32,
    y1: u32,
}

/// One thing drawn over the background.
enum Layer<'a> {
    Distractor(&'a Distractor),
    Glove(&'a GloveLook),
    Ball(&'a BallPainter),
}

/// The pixels of `window` within a box around (min, max); `None` if there are none.
fn clamp_box(window: PixelBox, min: Vector2<f64>, max: Vector2<f64>) -> Option<PixelBox> {
    let x0 = libm::floor(min.x).max(window.x0 as f64);
    let y0 = libm::floor(min.y).max(window.y0 as f64);
    let x1 = libm::ceil(max.x).min(window.x1 as f64);
    let y1 = libm::ceil(max.y).min(window.y1 as f64);
    (x0 <= x1 && y0 <= y1).then_some(PixelBox { x0: x0 as u32, y0: y0 as u32, x1: x1 as u32, y1: y1 as u32 })
}

fn contains(outer: PixelBox, inner: PixelBox) -> bool {
    outer.x0 <= inner.x0 && outer.y0 <= inner.y0 && inner.x1 <= outer.x1 && inner.y1 <= outer.y1
}

fn overlap(a: PixelBox, b: PixelBox) -> bool {
    a.x0 <= b.x1 && b.x0 <= a.x1 && a.y0 <= b.y1 && b.y0 <= a.y1
}

/// Boxes grown into disjoint patches: any two that overlap (directly or through others)
/// become their common bounding box, until no two patches overlap.
fn merge_boxes(mut boxes: Vec<PixelBox>) -> Vec<PixelBox> {
    let mut merged = true;
    while merged {
        merged = false;
        'outer: for i in 0..boxes.len() {
            for j in i + 1..boxes.len() {
                if overlap(boxes[i], boxes[j]) {
                    let (a, b) = (boxes[i], boxes.swap_remove(j));
                    boxes[i] = PixelBox {
                        x0: a.x0.min(b.x0),
                        y0: a.y0.min(b.y0),
                        x1: a.x1.max(b.x1),
                        y1: a.y1.max(b.y1),
                    };
                    merged = true;
                    break 'outer;
                }
            }
        }
    }
    boxes
}

/// Light, noise, clamping and rounding (ties to even) of the window `roi`: the sensor's
/// output. Per sample, s = gain · L with L the lit background (or a patch's pixel times
/// the gradient's factor), then s + σ z with σ² = σ_read² + s / g and z the frame's
/// [`PixelNoise`] at that sensor sample; in f32, a row at a time (it vectorizes).
fn expose(
    backdrop: &Backdrop,
    patches: &[Canvas],
    roi: Window,
    lighting: &Lighting,
    noise: &SensorNoise,
    key: NoiseKey,
) -> RgbImage {
    let sensor_row = 3 * backdrop.canvas.width as usize;
    let len = 3 * roi.width as usize;
    let start = 3 * roi.x as usize;
    let gain = lighting.gain as f32;
    let field = (!noise.is_none()).then(|| PixelNoise::new(key));
    let read_var = (noise.read_sigma_dn * noise.read_sigma_dn) as f32;
    // 1/∞ = 0: no shot noise.
    let per_dn = (1.0 / noise.electrons_per_dn) as f32;
    let mut data = vec![0u8; len * roi.height as usize];
    let mut scratch = vec![0f32; len];
    for (y, out) in (roi.y..).zip(data.chunks_exact_mut(len)) {
        let offset = y as usize * sensor_row + start;
        let mut lit = backdrop.lit.get(offset..offset + len).unwrap_or(&[]);
        let mut covering = patches.iter().filter(|p| (p.y0..p.y0 + p.height).contains(&y)).peekable();
        if covering.peek().is_some() {
            scratch.copy_from_slice(lit);
            for p in covering {
                for x in p.x0..p.x0 + p.width {
                    let factor = backdrop.factor(x, y);
                    let i = 3 * (x - roi.x) as usize;
                    for (s, &v) in scratch[i..i + 3].iter_mut().zip(p.get(x, y)) {
                        *s = (v * factor) as f32;
                    }
                }
            }
            lit = &scratch;
        }
        match &field {
            None => {
                for (o, &l) in out.iter_mut().zip(lit) {
                    *o = quantize(gain * l);
                }
            }
            Some(field) => field.row(y, start, len, |i, za, zb| {
                let (out, lit) = (&mut out[i..i + za.len()], &lit[i..i + za.len()]);
                let sensor = Sensor { gain, read_var, per_dn };
                let whole = out.len() / EXPOSE_CHUNK * EXPOSE_CHUNK;
                let (out_chunks, out_rest) = out.split_at_mut(whole);
                let chunks = out_chunks
                    .chunks_exact_mut(EXPOSE_CHUNK)
                    .zip(lit.chunks_exact(EXPOSE_CHUNK))
                    .zip(za.chunks_exact(EXPOSE_CHUNK).zip(zb.chunks_exact(EXPOSE_CHUNK)));
                for ((o, l), (a, b)) in chunks {
                    sensor.chunk(o, l, a, b);
                }
                let rest = (lit.iter().zip(za).zip(zb)).skip(whole);
                for (o, ((&l, &a), &b)) in out_rest.iter_mut().zip(rest) {
                    *o = sensor.sample(l, a + b);
                }
            }),
        }
    }
    RgbImage { width: roi.width, height: roi.height, data }
}

/// Samples per step of [`Sensor::chunk`].
const EXPOSE_CHUNK: usize = 16;

/// The sensor's response to a lit sample: gain, noise, clamping and rounding.
struct Sensor {
    gain: f32,
    /// σ_read², DN².
    read_var: f32,
    /// 1/g, DN per electron (0: no shot noise).
    per_dn: f32,
}

impl Sensor {
    /// The output of lit signal `l` with the standard normal sample `z`.
    fn sample(&self, l: f32, z: f32) -> u8 {
        let s = self.gain * l;
        let sigma = (self.read_var + s.max(0.0) * self.per_dn).sqrt();
        quantize(s + sigma * z)
    }

    /// [`Self::sample`] over [`EXPOSE_CHUNK`] samples, with z = a + b: the same numbers, in
    /// two fixed-length loops (the arithmetic, then rounding and packing to bytes: they
    /// vectorize better than one loop over the row).
    #[inline(always)]
    fn chunk(&self, out: &mut [u8], lit: &[f32], za: &[f32], zb: &[f32]) {
        const MAGIC: f32 = 8_388_608.0;
        let array = |v: &[f32]| -> [f32; EXPOSE_CHUNK] { v.try_into().unwrap_or([0.0; EXPOSE_CHUNK]) };
        let (lit, za, zb) = (array(lit), array(za), array(zb));
        let mut rounded = [0f32; EXPOSE_CHUNK];
        for i in 0..EXPOSE_CHUNK {
            let s = self.gain * lit[i];
            let sigma = (self.read_var + s.max(0.0) * self.per_dn).sqrt();
            // `quantize`, spelled out.
            rounded[i] = (s + sigma * (za[i] + zb[i])).clamp(0.0, 255.0) + MAGIC;
        }
        let mut bytes = [0u8; EXPOSE_CHUNK];
        for i in 0..EXPOSE_CHUNK {
            bytes[i] = rounded[i].to_bits() as u8;
        }
        out.copy_from_slice(&bytes);
    }
}

/// A signal in DN to a byte: clamped to [0, 255] and rounded to the nearest integer, ties
/// to even (IEEE rounding; an exact tie needs a noiseless signal on a half DN). Without a
/// float to integer conversion (whose saturation does not vectorize): adding 2²³ rounds
/// c ∈ [0, 255] so, and leaves it in the low mantissa bits. (Exact: a test checks every
/// f32 in [−1, 256].)
fn quantize(s: f32) -> u8 {
    const MAGIC: f32 = 8_388_608.0;
    (s.clamp(0.0, 255.0) + MAGIC).to_bits() as u8
}

/// The scene in linear DN at full light, before lighting and noise: the pixels
/// [x0, x0 + width) × [y0, y0 + height) of the sensor.
#[derive(Clone)]
struct Canvas {
    x0: u32,
    y0: u32,
    width: u32,
    height: u32,
    /// R G B per pixel, row after row.
    rgb: Vec<f64>,
}

/// Blends `colour` over `under` with coverage `alpha`.
fn blend(under: &mut [f64], colour: [f64; 3], alpha: f64) {
    for (u, c) in under.iter_mut().zip(colour) {
        *u += alpha * (c - *u);
    }
}

fn sq(x: f64) -> f64 {
    x * x
}

fn to_f64(c: Rgb) -> [f64; 3] {
    c.map(f64::from)
}

/// Value noise for the background's texture: values uniform in [−1, 1] at the corners
/// of `cell`-px squares, interpolated with smoothstep weights w(t) = t² (3 − 2t). Evaluated
/// a row at a time: the lattice is first interpolated in y, then each pixel in x, with the
/// per-column lattice index and weight computed once.
struct ValueNoise {
    cell: f64,
    columns: usize,
    values: Vec<f64>,
    /// For each pixel column x: the lattice column left of it and its weight in x.
    column_weights: Vec<(usize, f64)>,
}

fn smoothstep(t: f64) -> f64 {
    t * t * (3.0 - 2.0 * t)
}

impl ValueNoise {
    fn new(rng: &mut ChaCha8Rng, width: u32, height: u32, cell: f64) -> Self {
        let columns = (width as f64 / cell) as usize + 2;
        let rows = (height as f64 / cell) as usize + 2;
        let values = (0..columns * rows).map(|_| uniform(rng, -1.0, 1.0)).collect();
        let column_weights = (0..width)
            .map(|x| {
                let gx = x as f64 / cell;
                let ix = gx as usize;
                (ix, smoothstep(gx - ix as f64))
            })
            .collect();
        Self { cell, columns, values, column_weights }
    }

    /// The noise along row `y` at every pixel x = 0, 1, …, `out.len()` − 1.
    fn row(&self, y: f64, lattice_row: &mut Vec<f64>, out: &mut [f64]) {
        let gy = y / self.cell;
        let iy = gy as usize;
        let fy = smoothstep(gy - iy as f64);
        let top = self.values.get(iy * self.columns..(iy + 1) * self.columns).unwrap_or(&[]);
        let bottom = self.values.get((iy + 1) * self.columns..(iy + 2) * self.columns).unwrap_or(&[]);
        lattice_row.clear();
        lattice_row.extend(top.iter().zip(bottom).map(|(t, b)| t + fy * (b - t)));
        for (v, &(ix, fx)) in out.iter_mut().zip(&self.column_weights) {
            let (a, b) = (
                lattice_row.get(ix).copied().unwrap_or(0.0),
                lattice_row.get(ix + 1).copied().unwrap_or(0.0),
            );
            *v = a + fx * (b - a);
        }
    }
}

/// A grey with a warm tint: t = 0 neutral, t = 1 beige (HLS saturation ≲ 0.2).
fn beige(level: f64, tint: f64) -> [f64; 3] {
    [level, level * (1.0 - 0.06 * tint), level * (1.0 - 0.16 * tint)]
}

impl Canvas {
    /// The whole sensor, black.
    fn new(width: u32, height: u32) -> Self {
        Self { x0: 0, y0: 0, width, height, rgb: vec![0.0; 3 * width as usize * height as usize] }
    }

    /// The pixels of `b` (sensor coordinates, inside the canvas by the callers' checks) as
    /// a canvas of their own.
    fn crop(&self, b: PixelBox) -> Self {
        let (width, height) = (b.x1 + 1 - b.x0, b.y1 + 1 - b.y0);
        let row_len = 3 * self.width as usize;
        let mut rgb = Vec::with_capacity(3 * width as usize * height as usize);
        for y in b.y0..=b.y1 {
            let start = (y - self.y0) as usize * row_len + 3 * (b.x0 - self.x0) as usize;
            rgb.extend_from_slice(self.rgb.get(start..start + 3 * width as usize).unwrap_or(&[]));
        }
        Self { x0: b.x0, y0: b.y0, width, height, rgb }
    }

    fn fill(&mut self, c: Rgb) {
        let c = to_f64(c);
        for px in self.rgb.chunks_exact_mut(3) {
            px.copy_from_slice(&c);
        }
    }

    /// Index of sensor pixel (x, y) (inside the canvas, by the callers' checks).
    fn index(&self, x: u32, y: u32) -> usize {
        3 * ((y - self.y0) as usize * self.width as usize + (x - self.x0) as usize)
    }

    /// Sensor pixel (x, y) as a mutable R G B triple.
    fn at(&mut self, x: u32, y: u32) -> &mut [f64] {
        let i = self.index(x, y);
        self.rgb.get_mut(i..i + 3).unwrap_or(&mut [])
    }

    /// Sensor pixel (x, y): R G B.
    fn get(&self, x: u32, y: u32) -> &[f64] {
        let i = self.index(x, y);
        self.rgb.get(i..i + 3).unwrap_or(&[])
    }

    /// Pixels [x0, x1] × [y0, y1] (sensor coordinates) of a box around (min, max), clamped
    /// to the canvas; `None` if none is in it.
    fn pixel_box(&self, min: Vector2<f64>, max: Vector2<f64>) -> Option<PixelBox> {
        if self.width == 0 || self.height == 0 {
            return None;
        }
        let whole = PixelBox {
            x0: self.x0,
            y0: self.y0,
            x1: self.x0 + self.width - 1,
            y1: self.y0 + self.height - 1,
        };
        clamp_box(whole, min, max)
    }

    /// The indoor background: a back wall with a corner, a door with its frame, a
    /// baseboard, a floor with seams that get wider apart toward the camera; each surface
    /// a beige-grey with two octaves of value-noise texture (±5 %, ±2.5 %).
    fn paint_indoor(&mut self, seed: u64) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let (w, h) = (self.width as f64, self.height as f64);
        let horizon = h * uniform(&mut rng, 0.55, 0.75);
        let slope = uniform(&mut rng, -0.05, 0.05);
        let corner_x = w * uniform(&mut rng, 0.15, 0.85);
        let wall = beige(uniform(&mut rng, 150.0, 190.0), uniform(&mut rng, 0.0, 1.0));
        let side_shade = uniform(&mut rng, 0.8, 0.92);
        let floor = beige(uniform(&mut rng, 95.0, 140.0), uniform(&mut rng, 0.3, 1.0));
        let board = beige(uniform(&mut rng, 60.0, 200.0), 0.0);
        let board_px = uniform(&mut rng, 6.0, 14.0);
        let door = beige(uniform(&mut rng, 110.0, 180.0), uniform(&mut rng, 0.0, 1.0));
        let door_x0 = w * uniform(&mut rng, 0.05, 0.7);
        let door_x1 = door_x0 + w * uniform(&mut rng, 0.12, 0.22);
        let door_top = horizon * uniform(&mut rng, 0.1, 0.4);
        let frame_px = 4.0;
        // Floor seams s₀ 1.6ᵏ below the horizon: equally spaced planks seen in perspective.
        let mut seams = vec![uniform(&mut rng, 4.0, 10.0)];
        while let Some(&last) = seams.last().filter(|&&s| s < h) {
            seams.push(1.6 * last);
        }
        let coarse = ValueNoise::new(&mut rng, self.width, self.height, 32.0);
        let fine = ValueNoise::new(&mut rng, self.width, self.height, 8.0);
        let row_len = self.width as usize;
        let (mut lattice_row, mut coarse_row, mut fine_row) =
            (Vec::new(), vec![0.0; row_len], vec![0.0; row_len]);
        for (y, row) in self.rgb.chunks_exact_mut(3 * row_len).enumerate() {
            let yf = y as f64;
            coarse.row(yf, &mut lattice_row, &mut coarse_row);
            fine.row(yf, &mut lattice_row, &mut fine_row);
            for (x, (px, (c1, c2))) in
                row.chunks_exact_mut(3).zip(coarse_row.iter().zip(&fine_row)).enumerate()
            {
                let xf = x as f64;
                let floor_y = horizon + slope * (xf - 0.5 * w);
                let c = if yf >= floor_y {
                    let below = yf - floor_y;
                    if seams.iter().any(|s| (below - s).abs() < 0.75) {
                        floor.map(|v| 0.75 * v)
                    } else {
                        floor
                    }
                } else if yf >= floor_y - board_px {
                    board
                } else if (door_x0..door_x1).contains(&xf) && yf >= door_top {
                    let inner =
                        xf >= door_x0 + frame_px && xf < door_x1 - frame_px && yf >= door_top + frame_px;
                    if inner { door } else { door.map(|v| 0.75 * v) }
                } else if xf >= corner_x {
                    wall.map(|v| side_shade * v)
                } else {
                    wall
                };
                let texture = 1.0 + 0.05 * c1 + 0.025 * c2;
                for (d, v) in px.iter_mut().zip(c) {
                    *d = v * texture;
                }
            }
        }
    }

    /// A flat distractor. Rectangles get their exact pixel coverage; discs the coverage of
    /// a straight edge at the centre's distance, clamp(r − d + ½, 0, 1).
    fn paint_distractor(&mut self, d: &Distractor) {
        let colour = to_f64(d.colour);
        let (min, max) = d.bounds();
        let Some(PixelBox { x0, y0, x1, y1 }) = self.pixel_box(min, max) else { return };
        for y in y0..=y1 {
            for x in x0..=x1 {
                let (xf, yf) = (x as f64, y as f64);
                let alpha = match d.shape {
                    Shape::Disc { centre_px, radius_px } => {
                        let dist = libm::sqrt(sq(xf - centre_px.x) + sq(yf - centre_px.y));
                        (radius_px - dist + 0.5).clamp(0.0, 1.0)
                    }
                    Shape::Rect { min_px, max_px } => {
                        let overlap =
                            |lo: f64, hi: f64, c: f64| ((c + 0.5).min(hi) - (c - 0.5).max(lo)).max(0.0);
                        overlap(min_px.x, max_px.x, xf) * overlap(min_px.y, max_px.y, yf)
                    }
                };
                if alpha > 0.0 {
                    blend(self.at(x, y), colour, alpha);
                }
            }
        }
    }

    /// The glove: an ellipse q(x) = |(x′/a, y′/b)| ≤ 1 in its rotated axes, shaded by
    /// 0.7 + 0.3 √(1 − q²) (a rounded blob), with edge coverage clamp(½ − (q − 1)/|∇q|, 0, 1).
    fn paint_glove(&mut self, g: &GloveLook) {
        let colour = to_f64(g.colour);
        let (a, b) = (g.semi_axes_px.x, g.semi_axes_px.y);
        let (sin, cos) = (libm::sin(g.angle_rad), libm::cos(g.angle_rad));
        let (min, max) = g.bounds();
        let Some(PixelBox { x0, y0, x1, y1 }) = self.pixel_box(min, max) else { return };
        for y in y0..=y1 {
            for x in x0..=x1 {
                let (dx, dy) = (x as f64 - g.centre_px.x, y as f64 - g.centre_px.y);
                let (u, v) = (cos * dx + sin * dy, -sin * dx + cos * dy);
                let q = libm::sqrt(sq(u / a) + sq(v / b));
                let alpha = if q < 0.5 {
                    1.0
                } else {
                    let grad = libm::sqrt(sq(u / (a * a)) + sq(v / (b * b))) / q;
                    (0.5 - (q - 1.0) / grad).clamp(0.0, 1.0)
                };
                if alpha > 0.0 {
                    let shade = 0.7 + 0.3 * libm::sqrt((1.0 - q * q).max(0.0));
                    blend(self.at(x, y), colour.map(|c| c * shade), alpha);
                }
            }
        }
    }
}

/// One sub-frame's sphere, with what the ray tests need.
struct SubSphere {
    /// Centre, camera frame, m.
    p: Vector3<f64>,
    /// |p|.
    norm: f64,
    /// |p|² − R²: a ray d hits iff d·p > 0 and (d·p)² ≥ |d|² (|p|² − R²).
    c2: f64,
    /// Angular radius α (sin α = R/|p|).
    alpha: f64,
    /// p·l, l the unit vector toward the light.
    p_light: f64,
}

/// A ray d's part of the shading, the same for every sub-frame.
struct ShadingRay {
    /// |d|².
    dd: f64,
    /// d·l.
    d_light: f64,
    /// The unit half vector h = (l − d̂)/|l − d̂|.
    half: Vector3<f64>,
    /// d·h.
    d_half: f64,
}

/// A pixel's footprint in normalized coordinates: its four corners (top-left, top-right,
/// bottom-left, bottom-right), interpolated bilinearly in between.
#[derive(Clone, Copy)]
struct Footprint([Vector2<f64>; 4]);

impl Footprint {
    /// The ray through the point (a, b) ∈ [0, 1]² of the pixel.
    fn ray(&self, a: f64, b: f64) -> Vector3<f64> {
        let [c00, c10, c01, c11] = self.0;
        let s = c00 * ((1.0 - a) * (1.0 - b)) + c10 * (a * (1.0 - b)) + c01 * ((1.0 - a) * b) + c11 * (a * b);
        Vector3::new(s.x, s.y, 1.0)
    }

    /// The square of the largest distance from the centre to a corner (and so to any point
    /// of the patch, a convex combination of the corners), normalized units: a bound on the
    /// angle between the centre ray and any ray of the pixel.
    fn radius_squared(&self) -> f64 {
        let c = self.ray(0.5, 0.5).xy();
        self.0.iter().map(|k| (k - c).norm_squared()).fold(0.0, f64::max)
    }
}

/// A pixel's [`SUPERSAMPLING`]² rays, row after row, with their squared lengths: the
/// same for every sub-frame, so computed once per pixel.
struct PixelRays([(Vector3<f64>, f64); SUPERSAMPLING * SUPERSAMPLING]);

impl PixelRays {
    fn new(f: &Footprint) -> Self {
        Self(core::array::from_fn(|k| {
            let (j, i) = (k / SUPERSAMPLING, k % SUPERSAMPLING);
            let b = (j as f64 + 0.5) / SUPERSAMPLING as f64;
            let a = (i as f64 + 0.5) / SUPERSAMPLING as f64;
            let d = f.ray(a, b);
            (d, d.norm_squared())
        }))
    }
}

/// xⁿ by repeated squaring: a fixed sequence of IEEE products, the same everywhere
/// (unlike `powi`, whose precision the standard library leaves open).
fn power(mut x: f64, mut n: u32) -> f64 {
    let mut result = 1.0;
    while n > 0 {
        if n & 1 == 1 {
            result *= x;
        }
        x *= x;
        n >>= 1;
    }
    result
}

/// The ball of one exposure, split into its sub-frames.
struct BallPainter {
    albedo: [f64; 3],
    radius_m: f64,
    specular: f64,
    shininess: u32,
    ambient: f64,
    /// Unit vector toward the light.
    light: Vector3<f64>,
    spheres: Vec<SubSphere>,
}

impl BallPainter {
    fn new(ball: &BallLook, lighting: &Lighting, exposure_s: f64, subframes: u32) -> Self {
        let light = lighting.towards_light / libm::sqrt(lighting.towards_light.norm_squared());
        let spheres = subframe_centres(ball, exposure_s, subframes)
            .map(|p| {
                let norm = libm::sqrt(p.norm_squared());
                SubSphere {
                    p,
                    norm,
                    c2: norm * norm - ball.radius_m * ball.radius_m,
                    alpha: libm::asin(ball.radius_m / norm),
                    p_light: p.dot(&light),
                }
            })
            .collect();
        Self {
            albedo: to_f64(ball.albedo),
            radius_m: ball.radius_m,
            specular: ball.specular,
            shininess: ball.shininess,
            ambient: lighting.ambient,
            light,
            spheres,
        }
    }

    /// The colour where ray `d` meets sphere `s` (it must hit it).
    fn shade(&self, s: &SubSphere, d: &Vector3<f64>) -> [f64; 3] {
        self.shade_ray(s, &self.ray(d), d.dot(&s.p))
    }

    /// What shading needs of ray `d` in every sub-frame.
    fn ray(&self, d: &Vector3<f64>) -> ShadingRay {
        let dd = d.norm_squared();
        let half = self.light - d / libm::sqrt(dd);
        let half = half / libm::sqrt(half.norm_squared());
        ShadingRay { dd, d_light: d.dot(&self.light), half, d_half: d.dot(&half) }
    }

    /// [`Self::shade`] with the ray's part precomputed and q = d·p: the hit at distance
    /// t = (q − √(q² − |d|² (|p|² − R²))) / |d|² along d, the normal n = (t d − p)/R, so
    /// n·l = (t d·l − p·l)/R and n·h = (t d·h − p·h)/R.
    fn shade_ray(&self, s: &SubSphere, r: &ShadingRay, q: f64) -> [f64; 3] {
        if self.ambient >= 1.0 && self.specular == 0.0 {
            return self.albedo;
        }
        let t = (q - libm::sqrt((q * q - r.dd * s.c2).max(0.0))) / r.dd;
        let lambert = ((t * r.d_light - s.p_light) / self.radius_m).max(0.0);
        let diffuse = self.ambient + (1.0 - self.ambient) * lambert;
        let mut highlight = 0.0;
        if self.specular > 0.0 && lambert > 0.0 {
            let cos_h = (t * r.d_half - s.p.dot(&r.half)) / self.radius_m;
            highlight = 255.0 * self.specular * power(cos_h.max(0.0), self.shininess);
        }
        self.albedo.map(|c| c * diffuse + highlight)
    }

    /// Premultiplied colour and coverage of sphere `s` over a pixel: the coverage from a
    /// regular grid of [`SUPERSAMPLING`]² rays, the colour shaded once, along the mean of
    /// the rays that hit (it hits too: the silhouette is convex). Shading varies little
    /// across one pixel; coverage is what places the ball's edge. (The reference for the
    /// tests; the renderer shares the rays between sub-frames, [`Self::supersampled_rays`].)
    #[cfg(test)]
    fn supersampled(&self, s: &SubSphere, f: &Footprint) -> ([f64; 3], f64) {
        self.supersampled_rays(s, &PixelRays::new(f))
    }

    /// [`Self::supersampled`] with the pixel's rays computed once for all sub-frames.
    fn supersampled_rays(&self, s: &SubSphere, rays: &PixelRays) -> ([f64; 3], f64) {
        let mut sum = Vector3::zeros();
        let mut hits = 0usize;
        for (d, dd) in &rays.0 {
            let q = d.dot(&s.p);
            if q > 0.0 && q * q >= dd * s.c2 {
                hits += 1;
                sum += d;
            }
        }
        if hits == 0 {
            return ([0.0; 3], 0.0);
        }
        let coverage = hits as f64 / (SUPERSAMPLING * SUPERSAMPLING) as f64;
        (self.shade(s, &(sum / hits as f64)).map(|c| c * coverage), coverage)
    }

    /// Premultiplied colour and coverage of the whole exposure over one pixel (the reference
    /// for the [`RowPainter`]).
    /// `cos_inside[k]` and `cos_outside[k]` are cos(α_k − δ) and cos(α_k + δ) for sub-frame
    /// k, with δ a bound on every pixel's [`Footprint::radius`] (the angle clamped to π;
    /// +∞ if α_k ≤ δ, when no pixel lies wholly inside).
    #[cfg(test)]
    fn pixel(&self, f: &Footprint, cos_inside: &[f64], cos_outside: &[f64]) -> ([f64; 3], f64) {
        let d = f.ray(0.5, 0.5);
        let d_norm = libm::sqrt(d.norm_squared());
        let weight = 1.0 / self.spheres.len() as f64;
        let (mut rays, mut shading) = (None, None);
        let mut colour = [0.0; 3];
        let mut coverage = 0.0;
        for ((s, &cos_in), &cos_out) in self.spheres.iter().zip(cos_inside).zip(cos_outside) {
            let q = d.dot(&s.p);
            let cos_gamma = q / (d_norm * s.norm);
            let (c, a) = if cos_gamma >= cos_in {
                (self.shade_ray(s, shading.get_or_insert_with(|| self.ray(&d)), q), 1.0)
            } else if cos_gamma > cos_out {
                self.supersampled_rays(s, rays.get_or_insert_with(|| PixelRays::new(f)))
            } else {
                continue;
            };
            for (acc, c) in colour.iter_mut().zip(c) {
                *acc += weight * c;
            }
            coverage += weight * a;
        }
        (colour, coverage)
    }

    /// The pixels the ball may cover: the silhouette of every sub-frame sampled at
    /// [`BOUNDARY_SAMPLES`] rays d(φ) = cos α p̂ + sin α (cos φ e₁ + sin φ e₂), projected,
    /// distorted, and boxed with a [`BOX_MARGIN_PX`] margin. A point beyond the lens's
    /// field (radius `field`, normalized) is first pulled in radially to 1.05 × `field`:
    /// what lies beyond cannot be in the image, and what lies within stays inside the hull
    /// (each visible point lies on a ray from the origin between two boundary points, the
    /// farther one moved out no nearer than it). The whole image if a silhouette ray is
    /// nearly parallel to the image plane.
    fn pixel_box(&self, intrinsics: &Intrinsics, field: f64) -> (Vector2<f64>, Vector2<f64>) {
        let whole =
            (Vector2::new(-1.0, -1.0), Vector2::new(intrinsics.width_px as f64, intrinsics.height_px as f64));
        let mut min = Vector2::repeat(f64::INFINITY);
        let mut max = Vector2::repeat(f64::NEG_INFINITY);
        let directions: [(f64, f64); BOUNDARY_SAMPLES] = core::array::from_fn(|k| {
            let phi = 2.0 * core::f64::consts::PI * k as f64 / BOUNDARY_SAMPLES as f64;
            (libm::cos(phi), libm::sin(phi))
        });
        for s in &self.spheres {
            let axis = s.p / s.norm;
            let helper = if axis.x.abs() < 0.9 { Vector3::x() } else { Vector3::y() };
            let e1 = axis.cross(&helper).normalize();
            let e2 = axis.cross(&e1);
            let (sin_a, cos_a) = (libm::sin(s.alpha), libm::cos(s.alpha));
            for &(cos_phi, sin_phi) in &directions {
                let d = axis * cos_a + (e1 * cos_phi + e2 * sin_phi) * sin_a;
                if d.z < MIN_BOUNDARY_DZ {
                    return whole;
                }
                let mut n = Vector2::new(d.x / d.z, d.y / d.z);
                let r = libm::sqrt(n.norm_squared());
                if r > 1.05 * field {
                    n *= 1.05 * field / r;
                }
                let uv = intrinsics.distort(&n);
                min = min.inf(&uv);
                max = max.sup(&uv);
            }
        }
        let margin = Vector2::repeat(BOX_MARGIN_PX);
        (min - margin, max + margin)
    }

    /// A box around every pixel the ball may cover ([`Self::pixel_box`]); `None` if it is
    /// entirely behind the camera's plane in every sub-frame (no ray reaches it).
    /// `field` is [`lens_field`] of `intrinsics`.
    fn bounds(&self, intrinsics: &Intrinsics, field: f64) -> Option<(Vector2<f64>, Vector2<f64>)> {
        (!self.spheres.iter().all(|s| s.p.z <= -self.radius_m)).then(|| self.pixel_box(intrinsics, field))
    }

    /// Composites the ball over `canvas` (sensor coordinates) through the lens
    /// `intrinsics`, its pixel corners from `lens` (a map of the same lens) or, without
    /// one, undistorted here. A row at a time and a sub-frame at a time over the row
    /// ([`RowPainter`]): the same numbers as [`Self::pixel`] for every pixel, bit for bit
    /// (a test checks it), in loops that vectorize.
    fn paint(&self, canvas: &mut Canvas, intrinsics: &Intrinsics, lens: Option<&LensMap>) {
        let Some(area) = self.area(canvas, intrinsics, lens) else { return };
        let mut row = RowPainter::new(self, &area);
        let mut footprints = Vec::with_capacity(area.columns - 1);
        for y in area.y0..=area.y1 {
            footprints.clear();
            footprints.extend((area.x0..=area.x1).map(|x| area.footprint(x, y)));
            row.paint(&footprints);
            for ((x, colour), &coverage) in (area.x0..).zip(&row.colour).zip(&row.coverage) {
                if coverage > 0.0 {
                    let px = canvas.at(x, y);
                    for (u, &c) in px.iter_mut().zip(colour) {
                        *u = c + (1.0 - coverage) * *u;
                    }
                }
            }
        }
    }

    /// [`Self::paint`] one pixel at a time through [`Self::pixel`]: the reference for the
    /// row painter.
    #[cfg(test)]
    fn paint_per_pixel(&self, canvas: &mut Canvas, intrinsics: &Intrinsics, lens: Option<&LensMap>) {
        let Some(area) = self.area(canvas, intrinsics, lens) else { return };
        for y in area.y0..=area.y1 {
            for x in area.x0..=area.x1 {
                let Some(f) = area.footprint(x, y) else { continue };
                let (colour, coverage) = self.pixel(&f, &area.cos_inside, &area.cos_outside);
                if coverage > 0.0 {
                    let px = canvas.at(x, y);
                    for (u, c) in px.iter_mut().zip(colour) {
                        *u = c + (1.0 - coverage) * *u;
                    }
                }
            }
        }
    }

    /// The pixels of `canvas` the ball may cover, their corners through the lens and the
    /// bounds of [`Self::pixel`]; `None` if there are none.
    fn area(&self, canvas: &Canvas, intrinsics: &Intrinsics, lens: Option<&LensMap>) -> Option<PaintArea> {
        let field = lens.map_or_else(|| lens_field(intrinsics), |l| l.field);
        let (min, max) = self.bounds(intrinsics, field)?;
        let PixelBox { x0, y0, x1, y1 } = canvas.pixel_box(min, max)?;
        // Pixel corners (x − ½, y − ½), undistorted once each; `None` where the lens
        // model has no inverse (such pixels see no ball).
        let columns = (x1 - x0 + 2) as usize;
        let corners: Vec<Option<Vector2<f64>>> = match lens {
            Some(map) => {
                let mut corners = Vec::with_capacity(columns * (y1 - y0 + 2) as usize);
                map.corners((x0, x1 + 1), (y0, y1 + 1), &mut corners);
                corners
            }
            None => (y0..=y1 + 1)
                .flat_map(|y| (x0..=x1 + 1).map(move |x| lens_corner(intrinsics, x, y)))
                .collect(),
        };
        let mut area =
            PaintArea { x0, y0, x1, y1, columns, corners, cos_inside: Vec::new(), cos_outside: Vec::new() };
        // The largest footprint radius: the square root of the largest squared one (the
        // same number, the root being monotonic and correctly rounded).
        let mut delta2: f64 = 0.0;
        for y in y0..=y1 {
            for x in x0..=x1 {
                if let Some(f) = area.footprint(x, y) {
                    delta2 = delta2.max(f.radius_squared());
                }
            }
        }
        let delta = libm::sqrt(delta2);
        let pi = core::f64::consts::PI;
        area.cos_inside = self
            .spheres
            .iter()
            .map(|s| if s.alpha > delta { libm::cos(s.alpha - delta) } else { f64::INFINITY })
            .collect();
        area.cos_outside = self.spheres.iter().map(|s| libm::cos((s.alpha + delta).min(pi))).collect();
        Some(area)
    }
}

/// What [`BallPainter::paint`] paints over: pixels [x0, x1] × [y0, y1], their corners
/// through the lens, and the per-sub-frame bounds of [`BallPainter::pixel`].
struct PaintArea {
    x0: u32,
    y0: u32,
    x1: u32,
    y1: u32,
    /// Corners per row, x1 − x0 + 2.
    columns: usize,
    /// Corners [x0, x1 + 1] × [y0, y1 + 1], row after row.
    corners: Vec<Option<Vector2<f64>>>,
    cos_inside: Vec<f64>,
    cos_outside: Vec<f64>,
}

impl PaintArea {
    /// The footprint of pixel (x, y) of the area; `None` if a corner has no inverse.
    fn footprint(&self, x: u32, y: u32) -> Option<Footprint> {
        let i = (y - self.y0) as usize * self.columns + (x - self.x0) as usize;
        let get = |k: usize| self.corners.get(k).copied().flatten();
        Some(Footprint([get(i)?, get(i + 1)?, get(i + self.columns)?, get(i + self.columns + 1)?]))
    }
}

/// Pixels per step of the [`RowPainter`].
const LANES: usize = 8;

/// One value per pixel of a step of the [`RowPainter`].
type Lanes = [f64; LANES];

/// [`BallPainter::pixel`] for a row of pixels at once: the sub-frames one after the other,
/// each over the row [`LANES`] pixels at a time in fixed-length loops without branches
/// (they vectorize). The tests of `pixel` become products: γ ≤ α − δ is
/// d·p ≥ |d| |p| cos(α − δ), and so on. The pixels wholly inside a sub-frame are shaded
/// along their centre ray, and their sums over the sub-frames are kept as two numbers
/// (Σ w · diffuse, Σ w · highlight: the colour is albedo · the first plus the second); the
/// pixels of a sub-frame's band at the silhouette are supersampled one by one
/// ([`BallPainter::supersampled_rays`]), their rays computed once per pixel. The same
/// picture as `pixel` up to rounding (a test checks it to 1e-9 DN).
struct RowPainter<'a> {
    ball: &'a BallPainter,
    /// Per sub-frame: |p| cos(α − δ) and |p| cos(α + δ) (see [`BallPainter::pixel`]).
    inside_bound: Vec<f64>,
    outside_bound: Vec<f64>,
    /// Pixels in the row.
    len: usize,
    /// The centre ray d = (x, y, 1) of each pixel, 1/|d|², |d| (NaN: no footprint, or
    /// padding beyond the row), d·l, the unit half vector h = (l − d̂)/|l − d̂|, d·h.
    x: Vec<Lanes>,
    y: Vec<Lanes>,
    dd: Vec<Lanes>,
    inv_dd: Vec<Lanes>,
    d_norm: Vec<Lanes>,
    d_light: Vec<Lanes>,
    hx: Vec<Lanes>,
    hy: Vec<Lanes>,
    hz: Vec<Lanes>,
    d_half: Vec<Lanes>,
    /// The sums over the sub-frames of the pixels wholly inside: Σ w, Σ w · diffuse,
    /// Σ w · highlight.
    inside: Vec<Lanes>,
    diffuse: Vec<Lanes>,
    highlight: Vec<Lanes>,
    /// The band's share: premultiplied colour and coverage.
    band_colour: Vec<[f64; 3]>,
    band_coverage: Vec<f64>,
    /// The result: premultiplied colour and coverage of each pixel.
    colour: Vec<[f64; 3]>,
    coverage: Vec<f64>,
    /// One sub-frame's band pixels.
    band: Vec<usize>,
    /// The supersampling rays of the row's band pixels, and which of them each pixel has.
    rays: Vec<PixelRays>,
    ray_index: Vec<usize>,
}

impl<'a> RowPainter<'a> {
    fn new(ball: &'a BallPainter, area: &'a PaintArea) -> Self {
        let len = area.columns - 1;
        let steps = len.div_ceil(LANES);
        let lanes = || vec![[0.0; LANES]; steps];
        let bound = |cos: &[f64]| ball.spheres.iter().zip(cos).map(|(s, c)| c * s.norm).collect();
        Self {
            ball,
            inside_bound: bound(&area.cos_inside),
            outside_bound: bound(&area.cos_outside),
            len,
            x: lanes(),
            y: lanes(),
            dd: lanes(),
            inv_dd: lanes(),
            d_norm: lanes(),
            d_light: lanes(),
            hx: lanes(),
            hy: lanes(),
            hz: lanes(),
            d_half: lanes(),
            inside: lanes(),
            diffuse: lanes(),
            highlight: lanes(),
            band_colour: vec![[0.0; 3]; len],
            band_coverage: vec![0.0; len],
            colour: vec![[0.0; 3]; len],
            coverage: vec![0.0; len],
            band: Vec::new(),
            rays: Vec::new(),
            ray_index: vec![usize::MAX; len],
        }
    }

    /// Fills `colour` and `coverage` for the row's pixels, `footprints` (as many as the
    /// row has pixels).
    fn paint(&mut self, footprints: &[Option<Footprint>]) {
        let ball = self.ball;
        let light = ball.light;
        for (j, (xs, ys)) in self.x.iter_mut().zip(&mut self.y).enumerate() {
            for l in 0..LANES {
                let d = footprints.get(j * LANES + l).copied().flatten().map(|f| f.ray(0.5, 0.5));
                (xs[l], ys[l]) = d.map_or((f64::NAN, f64::NAN), |d| (d.x, d.y));
            }
        }
        // The ray's part of the shading, as `BallPainter::ray` computes it.
        for j in 0..self.x.len() {
            let (xs, ys) = (self.x[j], self.y[j]);
            let mut v = [[0.0; LANES]; 8];
            for l in 0..LANES {
                let (x, y) = (xs[l], ys[l]);
                let dd = x * x + y * y + 1.0;
                let norm = dd.sqrt();
                let (hx, hy, hz) = (light.x - x / norm, light.y - y / norm, light.z - 1.0 / norm);
                let h_norm = (hx * hx + hy * hy + hz * hz).sqrt();
                let (hx, hy, hz) = (hx / h_norm, hy / h_norm, hz / h_norm);
                v[0][l] = 1.0 / dd;
                v[1][l] = norm;
                v[2][l] = x * light.x + y * light.y + light.z;
                v[3][l] = hx;
                v[4][l] = hy;
                v[5][l] = hz;
                v[6][l] = x * hx + y * hy + hz;
                v[7][l] = dd;
            }
            [self.inv_dd[j], self.d_norm[j], self.d_light[j], self.hx[j], self.hy[j], self.hz[j]] =
                [v[0], v[1], v[2], v[3], v[4], v[5]];
            [self.d_half[j], self.dd[j]] = [v[6], v[7]];
        }
        for acc in [&mut self.inside, &mut self.diffuse, &mut self.highlight] {
            acc.fill([0.0; LANES]);
        }
        self.band_colour.fill([0.0; 3]);
        self.band_coverage.fill(0.0);
        self.rays.clear();
        self.ray_index.fill(usize::MAX);
        let weight = 1.0 / ball.spheres.len() as f64;
        for (k, s) in ball.spheres.iter().enumerate() {
            let (inside_bound, outside_bound) = (self.inside_bound[k], self.outside_bound[k]);
            self.band.clear();
            for j in 0..self.x.len() {
                let (xs, ys, norms) = (&self.x[j], &self.y[j], &self.d_norm[j]);
                let mut q = [0.0; LANES];
                let mut inside = [false; LANES];
                let mut band = [false; LANES];
                for l in 0..LANES {
                    q[l] = xs[l] * s.p.x + ys[l] * s.p.y + s.p.z;
                    inside[l] = q[l] >= norms[l] * inside_bound;
                    band[l] = !inside[l] && q[l] > norms[l] * outside_bound;
                }
                if band.iter().any(|&b| b) {
                    self.band.extend((0..LANES).filter(|&l| band[l]).map(|l| j * LANES + l));
                }
                if inside.iter().any(|&i| i) {
                    self.shade(s, j, &q, &inside, weight);
                }
            }
            for &i in &self.band {
                let Some(f) = footprints.get(i).copied().flatten() else { continue };
                if self.ray_index[i] == usize::MAX {
                    self.ray_index[i] = self.rays.len();
                    self.rays.push(PixelRays::new(&f));
                }
                let (c, a) = ball.supersampled_rays(s, &self.rays[self.ray_index[i]]);
                for (acc, c) in self.band_colour[i].iter_mut().zip(c) {
                    *acc += weight * c;
                }
                self.band_coverage[i] += weight * a;
            }
        }
        for i in 0..self.len {
            let (j, l) = (i / LANES, i % LANES);
            let (diffuse, highlight) = (self.diffuse[j][l], self.highlight[j][l]);
            let band = self.band_colour[i];
            self.colour[i] = core::array::from_fn(|c| ball.albedo[c] * diffuse + highlight + band[c]);
            self.coverage[i] = self.inside[j][l] + self.band_coverage[i];
        }
    }

    /// Adds sub-frame `s`'s shading (times `weight`) of the pixels of step `j` wholly inside
    /// it, as [`BallPainter::shade_ray`] shades them, to the sums; `q` is d·p.
    fn shade(&mut self, s: &SubSphere, j: usize, q: &Lanes, inside: &[bool; LANES], weight: f64) {
        let ball = self.ball;
        let (inv_r, ambient) = (1.0 / ball.radius_m, ball.ambient);
        let (dd, inv_dd) = (&self.dd[j], &self.inv_dd[j]);
        let (d_light, d_half) = (&self.d_light[j], &self.d_half[j]);
        let (hx, hy, hz) = (&self.hx[j], &self.hy[j], &self.hz[j]);
        let mut lambert = [0.0; LANES];
        let mut base = [0.0; LANES];
        for l in 0..LANES {
            let t = (q[l] - (q[l] * q[l] - dd[l] * s.c2).max(0.0).sqrt()) * inv_dd[l];
            lambert[l] = ((t * d_light[l] - s.p_light) * inv_r).max(0.0);
            let p_half = s.p.x * hx[l] + s.p.y * hy[l] + s.p.z * hz[l];
            base[l] = ((t * d_half[l] - p_half) * inv_r).max(0.0);
        }
        let mut power = [1.0; LANES];
        if ball.specular > 0.0 {
            // `power`, bit after bit of the exponent, over the lanes.
            let mut n = ball.shininess;
            while n > 0 {
                let odd = n & 1 == 1;
                for l in 0..LANES {
                    if odd {
                        power[l] *= base[l];
                    }
                    base[l] *= base[l];
                }
                n >>= 1;
            }
        }
        let peak = 255.0 * ball.specular;
        let (sum_in, sum_d, sum_h) = (&mut self.inside[j], &mut self.diffuse[j], &mut self.highlight[j]);
        for l in 0..LANES {
            let diffuse = ambient + (1.0 - ambient) * lambert[l];
            let highlight = if lambert[l] > 0.0 { peak * power[l] } else { 0.0 };
            let inside = inside[l];
            sum_in[l] += if inside { weight } else { 0.0 };
            sum_d[l] += if inside { weight * diffuse } else { 0.0 };
            sum_h[l] += if inside { weight * highlight } else { 0.0 };
        }
    }
}

/// The largest normalized radius the sensor sees: its border's pixels undistorted (the
/// pinhole radius where the lens has no inverse), the maximum over 64 points per side.
fn lens_field(intrinsics: &Intrinsics) -> f64 {
    let (w, h) = (intrinsics.width_px as f64, intrinsics.height_px as f64);
    let mut field: f64 = 0.0;
    for k in 0..=64 {
        let t = k as f64 / 64.0;
        for (u, v) in
            [(t * w - 0.5, -0.5), (t * w - 0.5, h - 0.5), (-0.5, t * h - 0.5), (w - 0.5, t * h - 0.5)]
        {
            let pinhole = Vector2::new(
                (u - intrinsics.cx_px) / intrinsics.fx_px,
                (v - intrinsics.cy_px) / intrinsics.fy_px,
            );
            let s = intrinsics.undistort(&Vector2::new(u, v)).unwrap_or(pinhole);
            field = field.max(libm::sqrt(s.norm_squared())).max(libm::sqrt(pinhole.norm_squared()));
        }
    }
    field
}

/// A region of interest in a camera's byte format, with everything [`Frame::new`] needs.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct EncodedFrame {
    /// The bytes, `stride` per row.
    pub data: Vec<u8>,
    /// Width, px.
    pub width: u32,
    /// Height, px.
    pub height: u32,
    /// Bytes per row.
    pub stride: usize,
    /// The encoding (a Bayer pattern is the sensor's, at sensor pixel (0, 0)).
    pub format: PixelFormat,
    /// Sensor pixel of the frame's (0, 0).
    pub offset: (u32, u32),
    /// Sensor size (width, height), px.
    pub sensor: (u32, u32),
}

impl EncodedFrame {
    /// The firmware's checked view of these bytes, exposed at `t_mid_exposure_ns`.
    pub fn frame(&self, t_mid_exposure_ns: u64) -> Result<Frame<'_>, FrameError> {
        Frame::new(
            &self.data,
            self.width,
            self.height,
            self.stride,
            self.format,
            self.offset,
            self.sensor,
            t_mid_exposure_ns,
        )
    }
}

/// BT.601 limited range, 8 bit: Y = 16 + (65.481 R + 128.553 G + 24.966 B)/255 and
/// Cb, Cr = 128 + (…)/255 with R, G, B in DN; returns (Y, Cb, Cr) unrounded.
fn ycbcr(c: &[u8]) -> (f64, f64, f64) {
    let [r, g, b] = [0, 1, 2].map(|i| c.get(i).copied().map_or(0.0, f64::from) / 255.0);
    (
        16.0 + 65.481 * r + 128.553 * g + 24.966 * b,
        128.0 - 37.797 * r - 74.203 * g + 112.0 * b,
        128.0 + 112.0 * r - 93.786 * g - 18.214 * b,
    )
}

fn byte(v: f64) -> u8 {
    libm::round(v.clamp(0.0, 255.0)) as u8
}

/// The channel (0 R, 1 G, 2 B) of sensor pixel (x, y) under `pattern`, named by its
/// top-left 2×2 cell: R G / G B for `Rggb`, and so on.
fn bayer_channel(pattern: BayerPattern, x: u32, y: u32) -> usize {
    // Red's place in the cell; blue is diagonal to it; the other two are green.
    let red = match pattern {
        BayerPattern::Rggb => (0, 0),
        BayerPattern::Grbg => (1, 0),
        BayerPattern::Gbrg => (0, 1),
        BayerPattern::Bggr => (1, 1),
    };
    match ((x % 2 == red.0), (y % 2 == red.1)) {
        (true, true) => 0,
        (false, false) => 2,
        _ => 1,
    }
}

/// Crops `roi` out of `image` (the full sensor) and encodes it as a camera delivers it:
/// RGB8, BGR8, YUYV (BT.601 limited range; the two pixels of a pair share the average of
/// their chroma) or Bayer8, where the pattern is the sensor's at sensor pixel (0, 0), so a
/// crop at an odd offset starts on another phase ([`BayerPattern::shifted`]).
pub fn encode(image: &RgbImage, format: PixelFormat, roi: Window) -> Result<EncodedFrame, RenderError> {
    let right = roi.x.checked_add(roi.width);
    let bottom = roi.y.checked_add(roi.height);
    let inside = matches!((right, bottom), (Some(r), Some(b)) if r <= image.width && b <= image.height);
    if roi.width == 0 || roi.height == 0 || !inside {
        return Err(RenderError::Roi { roi, width: image.width, height: image.height });
    }
    if format == PixelFormat::Yuyv && (roi.x % 2 == 1 || roi.width % 2 == 1) {
        return Err(RenderError::OddYuyv { roi });
    }
    let stride = format.row_bytes(roi.width);
    let mut data = Vec::with_capacity(stride * roi.height as usize);
    for y in roi.y..roi.y + roi.height {
        let row = image.row(y);
        let pixels = row.get(3 * roi.x as usize..3 * (roi.x + roi.width) as usize).unwrap_or(&[]);
        match format {
            PixelFormat::Rgb8 => data.extend_from_slice(pixels),
            PixelFormat::Bgr8 => {
                for p in pixels.chunks_exact(3) {
                    data.extend(p.iter().rev());
                }
            }
            PixelFormat::Yuyv => {
                for pair in pixels.chunks_exact(6) {
                    let (y0, cb0, cr0) = ycbcr(&pair[..3]);
                    let (y1, cb1, cr1) = ycbcr(&pair[3..]);
                    data.extend([byte(y0), byte(0.5 * (cb0 + cb1)), byte(y1), byte(0.5 * (cr0 + cr1))]);
                }
            }
            PixelFormat::Bayer8(pattern) => {
                for (p, x) in pixels.chunks_exact(3).zip(roi.x..) {
                    data.push(p.get(bayer_channel(pattern, x, y)).copied().unwrap_or(0));
                }
            }
        }
    }
    Ok(EncodedFrame {
        data,
        width: roi.width,
        height: roi.height,
        stride,
        format,
        offset: (roi.x, roi.y),
        sensor: (image.width, image.height),
    })
}

#[cfg(test)]
mod tests;
