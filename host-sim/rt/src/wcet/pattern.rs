//! The adversarial pattern, designed from the detector's code (firmware/src/vision) to
//! make one call work the most without reaching its early exits:
//!
//! - a background that passes both colour classes' saturation and lightness tests but
//!   neither hue window, so every 2×2 cell passes the pre-test and every pixel takes the
//!   full colour test (the hue as well);
//! - bands of squares one sample apart, the ball's colour and the glove's taking turns
//!   band by band, so both masks are labelled: in a window classified pixel by pixel each
//!   square is the smallest blob the 3×3 opening keeps, [`SQUARE`] px and runs, 9 px,
//!   below `min_area_px`; in a sampled window (no opening) one sample, step² px, also
//!   below it — so never a ball (the tracker stays where it is);
//! - of each colour at most `MAX_RUNS` runs (⌊`MAX_RUNS` / [`SQUARE`]⌋ = 1365 squares,
//!   4095 runs, pixel by pixel): one more run than `MAX_RUNS` is the labeller's early exit.
//!   Of those blobs `MAX_BLOBS` are kept and each of the rest is weighed against the kept;
//! - optionally a ring which the detector takes for the ball ([`Ring`]), inscribed in the
//!   middle stripe of the full-image search and drawn in every window that holds it:
//!   found in that stripe, then in the RoI centred on it, never moving; there the
//!   detector also fills the ring's hole and adapts the ball's colour over its box, and the
//!   ball's squares make room for the ring's runs.
//!
//! A 150×150 RoI holds 925 squares of each colour in RGB and YUYV, 2775 runs (in Bayer,
//! whose squares are drawn larger, fewer); a sampled window as many one-sample squares as
//! fit one sample apart, up to `MAX_RUNS` (4096 in the sampled 256×256 RoI). The colours
//! are worked out from the config's classes per pixel format, so that the pixels the
//! detector decodes are exactly the squares (see [`Palette`]).

use firmware::vision::{
    Channel, ColourClass, Detection, MAX_FRAME_SAMPLES, MAX_RUNS, PixelFormat, VisionConfig, Window, roi,
};
use hal::recording::FrameRecord;

/// Side of the smallest square the detector's 3×3 opening keeps, and its runs.
pub const SQUARE: u32 = 3;

/// The runs of one square of the pattern in a window the detector samples every `step`-th
/// pixel: [`SQUARE`] where it classifies every pixel (and opens the masks), else one.
pub fn square_runs(step: u32) -> usize {
    if step <= 1 { SQUARE as usize } else { 1 }
}

/// Pixels a frame made for a window has around it, as the recorder crops one (a Bayer
/// pixel is demosaiced from its neighbours).
const MARGIN_PX: u32 = 2;

/// Pixels kept as recorded around a detected ball, beyond its major semi-axis: its blob,
/// and the box its colour adapts on, stay whole.
const KEEP_MARGIN_PX: f64 = 4.0;

/// Background pixels between a square and what a frame keeps as recorded: no blob of
/// the recording touches a square, even through a Bayer pixel's neighbours.
const CLEARANCE_PX: u32 = 2;

/// Margin on saturation and lightness (fractions) of the floating-point colour test
/// against the firmware's fixed-point one.
const EPS: f64 = 0.005;

/// How squares are drawn in one pixel format and window so that, decoded and sampled as
/// the detector samples the window, each is classified as a square of [`square_runs`]
/// samples.
#[derive(Clone, Copy, Debug)]
struct Layout {
    /// The window's sampling step.
    step: u32,
    /// Side of a square as classified, px: from its first sample to its last.
    side: u32,
    /// Pixels drawn around each square that decode as neither colour (Bayer).
    ring: u32,
    /// From one square to the next along a band, and from one band to the next, px.
    pitch: (u32, u32),
    /// From the window's top-left corner to the first square, px (a multiple of the step).
    inset: u32,
    /// Least background between a square's ring and the window's far edges, px.
    edge: u32,
}

impl Layout {
    fn of(format: PixelFormat, window: &Window) -> Self {
        let step = window.sampling_step(MAX_FRAME_SAMPLES);
        let runs = square_runs(step) as u32;
        let side = step * (runs - 1) + 1;
        // Squares and bands start on samples, one background sample apart at least.
        let grid = |px: u32| px.div_ceil(step) * step;
        let pitch = |least: u32, samples: u32| grid(side + least).max(step * samples);
        match format {
            // Every pixel whose neighbourhood reaches the background fails both tests (see
            // `Palette::bayer`): a square is drawn with a 1 px ring. Three pixels apart
            // (two rings and the background), four between bands, no pixel mixes two
            // squares; inset, none is mirrored about the image's edge (which would keep
            // its ring there).
            PixelFormat::Bayer8(_) => Self {
                step,
                side,
                ring: 1,
                pitch: (pitch(3, runs + 1), pitch(4, runs)),
                inset: grid(2),
                edge: 1,
            },
            _ => Self { step, side, ring: 0, pitch: (pitch(1, runs + 1), pitch(0, runs)), inset: 0, edge: 0 },
        }
    }

    /// The pixels drawn for the square at (x, y): it and its ring.
    fn drawn(&self, x: u32, y: u32) -> Window {
        let side = self.side + 2 * self.ring;
        Window { x: x - self.ring, y: y - self.ring, width: side, height: side }
    }
}

/// Pixels between a window's edges and a ring inscribed in it: clear of the edges, the
/// ring is not cut (which would make it no ball).
const RING_MARGIN_PX: f64 = 3.0;

/// Width of a ring, px: thick enough that the opening keeps it whole.
const RING_WIDTH_PX: f64 = 4.0;

/// The window the pattern's ring is inscribed in: the middle stripe of the full-image
/// search. The ring stays there whatever the catcher searches (one inscribed in each
/// window would move with the RoI, and so be thrown).
pub fn ring_window(vision: &VisionConfig, sensor: (u32, u32)) -> Window {
    let stripes: Vec<Window> = roi::stripes(vision, sensor).collect();
    stripes[stripes.len() / 2]
}

/// A ring of the ball's colour inscribed in a window: a ball to the detector (round, a
/// few thousand pixels, within the area bounds, not cut by the window), whose holes it
/// fills and over whose box it adapts the ball's colour.
#[derive(Clone, Copy, Debug)]
struct Ring {
    centre: (f64, f64),
    /// Inner and outer radius, px.
    radii: (f64, f64),
    /// YUYV: whole pixel pairs (their chroma is shared).
    pairs: bool,
}

impl Ring {
    fn new(window: Window, format: PixelFormat) -> Self {
        let half = |x: u32, n: u32| f64::from(x) + 0.5 * (f64::from(n) - 1.0);
        // A Bayer ring loses a pixel on each side, as the squares do.
        let drawn = f64::from(2 * Layout::of(format, &window).ring);
        let outer = 0.5 * f64::from(window.width.min(window.height)) - RING_MARGIN_PX - 1.0;
        Self {
            centre: (half(window.x, window.width), half(window.y, window.height)),
            radii: (outer - RING_WIDTH_PX - drawn, outer),
            pairs: format == PixelFormat::Yuyv,
        }
    }

    fn contains(&self, x: u32, y: u32) -> bool {
        let at = |x: u32| {
            let r = (f64::from(x) - self.centre.0).hypot(f64::from(y) - self.centre.1);
            (self.radii.0..=self.radii.1).contains(&r)
        };
        if self.pairs { at(x & !1) || at(x | 1) } else { at(x) }
    }

    /// Whether it lies in `window`, clear of its edges.
    fn inside(&self, window: &Window) -> bool {
        let reach = self.radii.1 + RING_MARGIN_PX;
        let within = |c: f64, start: u32, n: u32| {
            c - reach >= f64::from(start) && c + reach <= f64::from(start + n) - 1.0
        };
        within(self.centre.0, window.x, window.width) && within(self.centre.1, window.y, window.height)
    }

    /// Whether `square` comes within [`CLEARANCE_PX`] of the ring.
    fn near(&self, square: &Window) -> bool {
        let mid = |x: u32, n: u32| f64::from(x) + 0.5 * f64::from(n - 1);
        let r =
            (mid(square.x, square.width) - self.centre.0).hypot(mid(square.y, square.height) - self.centre.1);
        // The square's half diagonal, the clearance, and a YUYV pair's second pixel.
        let reach = 0.75 * f64::from(square.width) + f64::from(CLEARANCE_PX) + 1.0;
        r + reach >= self.radii.0 && r - reach <= self.radii.1
    }

    /// Its runs in `window` sampled every `step`-th pixel and row.
    fn runs(&self, window: Window, step: u32) -> usize {
        let step = step as usize;
        (window.y..window.y + window.height)
            .step_by(step)
            .map(|y| {
                let xs = (window.x..window.x + window.width).step_by(step);
                let mut previous = false;
                xs.filter(|&x| {
                    let start = self.contains(x, y) && !previous;
                    previous = self.contains(x, y);
                    start
                })
                .count()
            })
            .sum()
    }
}

/// Inks in the format's own terms ([R, G, B], or [Y, U, V] for YUYV): each class's
/// squares (none where no colour decodes right) and each band's background.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Palette {
    squares: [Option<[u8; 3]>; 2],
    background: [[u8; 3]; 2],
}

impl Palette {
    pub(crate) fn new(vision: &VisionConfig, format: PixelFormat) -> Self {
        match format {
            PixelFormat::Rgb8 | PixelFormat::Bgr8 => Self::rgb(vision),
            PixelFormat::Yuyv => Self::yuyv(vision),
            PixelFormat::Bayer8(_) => Self::bayer(vision),
        }
    }

    /// All three colours with the same saturation and lightness, inside both classes'
    /// bands: each passes both tables, then the hue decides. The background's hue is
    /// the farthest from both windows (at their widest adaptation).
    fn rgb(vision: &VisionConfig) -> Self {
        let [b, g] = [&vision.ball, &vision.glove];
        let s = 0.5 * (b.saturation_min.max(g.saturation_min) + b.saturation_max.min(g.saturation_max));
        let l = 0.5 * (b.lightness_min.max(g.lightness_min) + b.lightness_max.min(g.lightness_max));
        let ink = |c: &ColourClass| {
            let own = |x: (f64, f64)| 0.5 * (x.0 + x.1);
            let own = (own((c.saturation_min, c.saturation_max)), own((c.lightness_min, c.lightness_max)));
            // A class outside the common band gets its own.
            [(s, l), own].into_iter().map(|(s, l)| hls(c.hue_deg, s, l)).find(|&rgb| admits(c, rgb, false))
        };
        let clear = |c: &ColourClass, h: f64| {
            let dh = (h - c.hue_deg).rem_euclid(360.0);
            dh.min(360.0 - dh) - c.hue_half_width_deg - c.max_hue_shift_deg
        };
        let far = (0..360).map(f64::from).max_by(|&x, &y| {
            let m = |h| clear(b, h).min(clear(g, h));
            m(x).total_cmp(&m(y))
        });
        let background = far
            .map(|h| hls(h, s, l))
            .filter(|&rgb| !admits(b, rgb, true) && !admits(g, rgb, true))
            .unwrap_or([128; 3]);
        Self { squares: [ink(b), ink(g)], background: [background; 2] }
    }

    /// YUYV pairs share their chroma: each band's background has its squares' chroma and
    /// the brightest luma that fails both classes, so every pair decodes exactly, whatever
    /// its two pixels (no cell pre-test to defeat in YUYV).
    fn yuyv(vision: &VisionConfig) -> Self {
        let rgb = Self::rgb(vision);
        let squares = rgb.squares.map(|ink| ink.map(yuv));
        let background = squares.map(|ink| {
            let [_, u, v] = ink.unwrap_or([0, 128, 128]);
            let fails = |y: u8| {
                let rgb = rgb_of_yuv(y, u, v);
                !admits(&vision.ball, rgb, true) && !admits(&vision.glove, rgb, true)
            };
            [(16..=235).rev().find(|&y| fails(y)).unwrap_or(16), u, v]
        });
        Self { squares, background }
    }

    /// Bayer: a grey background and, per class, a colour whose middle channel is that
    /// grey (G, on half the sites, in the classes' sectors 0 and 3) and whose saturation
    /// just passes. A demosaiced pixel that draws on the background has a quarter of it
    /// or more in its largest or smallest channel, which lowers the saturation below the
    /// class's: it fails both tests. So a square's pixels away from its edge are exact,
    /// and the rest of the frame is nothing.
    fn bayer(vision: &VisionConfig) -> Self {
        let classes = [&vision.ball, &vision.glove];
        let fails = |rgb| classes.iter().all(|c| !admits(c, rgb, true));
        let ink = |c: &ColourClass, grey: u8| {
            let h = c.hue_deg / 60.0;
            let (sector, f) = (h.floor(), h.fract());
            if sector != 0.0 && sector != 3.0 {
                return None;
            }
            (grey + 1..=255).map(f64::from).find_map(|max| {
                let grey = f64::from(grey);
                let d = ((c.saturation_min + EPS) * max).ceil();
                let min = max - d;
                let mid = if sector == 0.0 { min + f * d } else { max - f * d };
                if min < 0.0 || mid.round() != grey {
                    return None;
                }
                // A quarter of the background, in place of the largest or the smallest.
                let mix = |x: f64| ((3.0 * x + grey + 2.0) / 4.0).floor();
                let rgb = |[a, b]: [f64; 2]| {
                    let (a, b) = (a as u8, b as u8);
                    if sector == 0.0 { [a, grey as u8, b] } else { [b, grey as u8, a] }
                };
                let mixes = [rgb([mix(max), min]), rgb([max, mix(min)])];
                let exact = rgb([max, min]);
                (admits(c, exact, false) && mixes.into_iter().all(fails)).then_some(exact)
            })
        };
        let found = |need: usize| {
            (1..=254u8).rev().find_map(|grey| {
                let squares = classes.map(|c| ink(c, grey));
                (squares.iter().flatten().count() >= need)
                    .then_some(Self { squares, background: [[grey; 3]; 2] })
            })
        };
        found(2).or_else(|| found(1)).unwrap_or(Self { squares: [None; 2], background: [[128; 3]; 2] })
    }
}

/// Whether `rgb` is in `class`: the test of firmware/src/vision/colour/hls.rs in floating
/// point (hue, S = d/max, L = (max + min)/510), at its widest (`wide`: the hue window
/// moved as far as adaptation may, the bands widened by `EPS`) or its narrowest.
fn admits(class: &ColourClass, rgb: [u8; 3], wide: bool) -> bool {
    let [r, g, b] = rgb.map(f64::from);
    let (max, min) = (r.max(g).max(b), r.min(g).min(b));
    let d = max - min;
    if d <= 0.0 {
        return false;
    }
    let h = if max == r {
        60.0 * (g - b) / d
    } else if max == g {
        60.0 * ((b - r) / d + 2.0)
    } else {
        60.0 * ((r - g) / d + 4.0)
    };
    let sign = if wide { 1.0 } else { -1.0 };
    let dh = (h - class.hue_deg + 540.0).rem_euclid(360.0) - 180.0;
    let within = |x: f64, lo: f64, hi: f64| x >= lo - sign * EPS && x <= hi + sign * EPS;
    dh.abs() <= class.hue_half_width_deg + sign * class.max_hue_shift_deg
        && within(d / max, class.saturation_min, class.saturation_max)
        && within((max + min) / 510.0, class.lightness_min, class.lightness_max)
}

/// The colour of hue `hue_deg`, saturation d/max = `s` and lightness (max + min)/510 = `l`.
fn hls(hue_deg: f64, s: f64, l: f64) -> [u8; 3] {
    let max = 510.0 * l / (2.0 - s);
    let min = max * (1.0 - s);
    let h = hue_deg.rem_euclid(360.0) / 60.0;
    let (sector, f) = (h.floor() as usize % 6, h.fract());
    // The middle channel rises with f in even sectors and falls in odd ones.
    let mid = if sector % 2 == 0 { min + f * (max - min) } else { max - f * (max - min) };
    let [x, y, z] = [max, mid, min].map(|c| c.round().clamp(0.0, 255.0) as u8);
    match sector {
        0 => [x, y, z],
        1 => [y, x, z],
        2 => [z, x, y],
        3 => [z, y, x],
        4 => [y, z, x],
        _ => [x, z, y],
    }
}

/// BT.601 limited-range Y, Cb, Cr of an RGB colour (integer, the usual ×256 form).
fn yuv([r, g, b]: [u8; 3]) -> [u8; 3] {
    let [r, g, b] = [r, g, b].map(i32::from);
    let at = |k: [i32; 3], offset: i32| {
        (((k[0] * r + k[1] * g + k[2] * b + 128) >> 8) + offset).clamp(0, 255) as u8
    };
    [at([66, 129, 25], 16), at([-38, -74, 112], 128), at([112, -94, -18], 128)]
}

/// The detector's YUYV decoding (firmware/src/vision/colour/formats.rs).
fn rgb_of_yuv(y: u8, u: u8, v: u8) -> [u8; 3] {
    let c = 298 * (i32::from(y) - 16);
    let (d, e) = (i32::from(u) - 128, i32::from(v) - 128);
    let clamp = |x: i32| ((x + 128) >> 8).clamp(0, 255) as u8;
    [clamp(c + 409 * e), clamp(c - 100 * d - 208 * e), clamp(c + 516 * d)]
}

/// The squares of the pattern over `window`, as (x, y, class): bands top to bottom,
/// squares left to right, each class's up to its cap, none within [`CLEARANCE_PX`] of
/// `keep` or of `ring`.
fn squares(
    window: Window,
    layout: Layout,
    palette: &Palette,
    keep: Option<Window>,
    ring: Option<&Ring>,
) -> Vec<(u32, u32, usize)> {
    // What `keep` may add to each mask: a row of n samples holds at most ⌊(n + 1)/2⌋
    // runs, or ⌊(n + 1)/4⌋ of 3 px or more where the opening runs.
    let step = layout.step;
    let per_run = if step == 1 { 4 } else { 2 };
    let reserve = keep
        .and_then(|k| k.intersect(&window))
        .map_or(0, |k| k.height.div_ceil(step) as usize * (k.width.div_ceil(step) as usize + 1) / per_run);
    // In the ball's mask, the ring's own runs, and one per row for any the opening splits.
    let ring_reserve = ring.map_or(0, |r| r.runs(window, step) + window.height.div_ceil(step) as usize);
    let caps = [reserve + ring_reserve, reserve].map(|r| MAX_RUNS.saturating_sub(r) / square_runs(step));
    let clear = keep.map(|k| Window {
        x: k.x.saturating_sub(CLEARANCE_PX),
        y: k.y.saturating_sub(CLEARANCE_PX),
        width: k.width + 2 * CLEARANCE_PX,
        height: k.height + 2 * CLEARANCE_PX,
    });
    // Where a square's ring may end.
    let reach = layout.side + layout.ring + layout.edge;
    let (right, bottom) = (window.x + window.width, window.y + window.height);
    let mut placed = Vec::new();
    let mut counts = [0; 2];
    let bands =
        (window.y + layout.inset..).step_by(layout.pitch.1 as usize).take_while(|y| y + reach <= bottom);
    for (band, y) in bands.enumerate() {
        let class = band % 2;
        if palette.squares[class].is_none() {
            continue;
        }
        let columns = (window.x + layout.inset..).step_by(layout.pitch.0 as usize);
        for x in columns.take_while(|x| x + reach <= right) {
            if counts[class] == caps[class] {
                break;
            }
            let square = layout.drawn(x, y);
            if clear.is_none_or(|c| c.intersect(&square).is_none()) && ring.is_none_or(|r| !r.near(&square)) {
                placed.push((x, y, class));
                counts[class] += 1;
            }
        }
    }
    placed
}

/// The bytes of a frame of `extent` (sensor px) in `format`: the pattern over `window`
/// (background only where there is none), with `keep` (a part of `recorded`, which
/// covers `extent`) as recorded; and the squares of each class drawn.
fn paint(
    format: PixelFormat,
    palette: &Palette,
    extent: Window,
    window: Option<Window>,
    keep: Option<(Window, &FrameRecord)>,
    ring: Option<Window>,
) -> (Vec<u8>, [usize; 2]) {
    let layout = Layout::of(format, &window.unwrap_or(extent));
    let (w, h) = (extent.width as usize, extent.height as usize);
    let mut inks = Vec::with_capacity(w * h);
    for y in extent.y..extent.y + extent.height {
        let band = window
            .filter(|win| (win.y..win.y + win.height).contains(&y))
            .map_or(0, |win| ((y - win.y) / layout.pitch.1) as usize % 2);
        inks.extend(std::iter::repeat_n(palette.background[band], w));
    }
    let ring = ring
        .map(|r| Ring::new(r, format))
        .filter(|r| window.is_some_and(|w| r.inside(&w)))
        .zip(palette.squares[0]);
    if let Some((r, ink)) = &ring {
        for (i, y) in (extent.y..extent.y + extent.height).enumerate() {
            for (px, x) in inks[i * w..(i + 1) * w].iter_mut().zip(extent.x..) {
                if r.contains(x, y) {
                    *px = *ink;
                }
            }
        }
    }
    let placed = window.map_or_else(Vec::new, |win| {
        squares(win, layout, palette, keep.map(|k| k.0), ring.as_ref().map(|r| &r.0))
    });
    let mut counts = [0; 2];
    for &(x, y, class) in &placed {
        counts[class] += 1;
        let Some(ink) = palette.squares[class] else { continue };
        let d = layout.drawn(x, y);
        for row in (d.y - extent.y)..(d.y - extent.y + d.height) {
            let start = row as usize * w + (d.x - extent.x) as usize;
            inks[start..start + d.width as usize].fill(ink);
        }
    }
    let mut bytes = Vec::with_capacity(format.row_bytes(extent.width) * h);
    for (row, y) in inks.chunks_exact(w).zip(extent.y..) {
        match format {
            PixelFormat::Rgb8 => bytes.extend(row.iter().flatten()),
            PixelFormat::Bgr8 => bytes.extend(row.iter().flat_map(|&[r, g, b]| [b, g, r])),
            PixelFormat::Yuyv => bytes.extend(
                row.chunks_exact(2)
                    .flat_map(|p| [p[0][0], avg(p[0][1], p[1][1]), p[1][0], avg(p[0][2], p[1][2])]),
            ),
            PixelFormat::Bayer8(sensor) => {
                bytes.extend(row.iter().zip(extent.x..).map(|(ink, x)| match sensor.channel(x, y) {
                    Channel::Red => ink[0],
                    Channel::Green => ink[1],
                    Channel::Blue => ink[2],
                }))
            }
        }
    }
    if let Some((k, recorded)) = keep {
        let row_bytes = format.row_bytes(extent.width);
        let (from, to) = (format.row_bytes(k.x - extent.x), format.row_bytes(k.x + k.width - extent.x));
        for row in (k.y - extent.y) as usize..(k.y + k.height - extent.y) as usize {
            let span = row * row_bytes + from..row * row_bytes + to;
            if let Some(src) = recorded.pixels.get(span.clone()) {
                bytes[span].copy_from_slice(src);
            }
        }
    }
    (bytes, counts)
}

fn avg(a: u8, b: u8) -> u8 {
    ((u16::from(a) + u16::from(b)).div_ceil(2)) as u8
}

/// A frame of the pattern for the catcher's request `window`, on a `sensor` (with the
/// ring the detector takes for the ball if `ball` and the window holds it): what a
/// camera delivering the window it is asked for sends, with the recorder's margin; and
/// the squares of each class (ball, glove) in it.
pub fn pattern_frame(
    vision: &VisionConfig,
    format: PixelFormat,
    sensor: (u32, u32),
    window: Window,
    ball: bool,
    t_mid_exposure_ns: u64,
) -> (FrameRecord, [usize; 2]) {
    let ring = ball.then(|| ring_window(vision, sensor));
    pattern_frame_with(&Palette::new(vision, format), format, sensor, window, ring, t_mid_exposure_ns)
}

/// [`pattern_frame`] with its palette and its ring's window worked out.
pub(crate) fn pattern_frame_with(
    palette: &Palette,
    format: PixelFormat,
    sensor: (u32, u32),
    window: Window,
    ring: Option<Window>,
    t_mid_exposure_ns: u64,
) -> (FrameRecord, [usize; 2]) {
    // Even columns and rows, as the recorder crops (YUYV pairs stay whole).
    let x0 = window.x.saturating_sub(MARGIN_PX) & !1;
    let y0 = window.y.saturating_sub(MARGIN_PX) & !1;
    let x1 = ((window.x + window.width + MARGIN_PX + 1) & !1).min(sensor.0);
    let y1 = ((window.y + window.height + MARGIN_PX + 1) & !1).min(sensor.1);
    let extent = Window { x: x0, y: y0, width: x1 - x0, height: y1 - y0 };
    let (pixels, squares) = paint(format, palette, extent, extent.intersect(&window), None, ring);
    let frame = FrameRecord {
        format,
        width: extent.width,
        height: extent.height,
        offset: (x0, y0),
        t_mid_exposure_ns,
        pixels,
    };
    (frame, squares)
}

/// `recorded` with everything but the `ball` detected in it replaced by the pattern over
/// `window` (the window the catcher searches); and the squares of each class in it.
pub(crate) fn pattern_background(
    vision: &VisionConfig,
    palette: &Palette,
    recorded: &FrameRecord,
    window: Window,
    ball: Option<&Detection>,
) -> (FrameRecord, [usize; 2]) {
    let extent =
        Window { x: recorded.offset.0, y: recorded.offset.1, width: recorded.width, height: recorded.height };
    let keep = ball.and_then(|d| keep_zone(vision, recorded, d));
    let (pixels, squares) =
        paint(recorded.format, palette, extent, window.intersect(&extent), keep.map(|k| (k, recorded)), None);
    let frame = FrameRecord {
        format: recorded.format,
        width: recorded.width,
        height: recorded.height,
        offset: recorded.offset,
        t_mid_exposure_ns: recorded.t_mid_exposure_ns,
        pixels,
    };
    (frame, squares)
}

/// Pixels at the edge of a kept zone that must hold neither colour: the opening reads
/// each pixel's 5×5 neighbourhood.
const RING_PX: u32 = 2;

/// What to keep of `recorded` around the ball `d`: its blob and the box its colour adapts
/// on, grown until no pixel of either colour class (at its widest) lies within
/// [`RING_PX`] of the zone's edge. So no blob crosses that edge, and the blobs inside
/// are the recording's, whole (a cut one could become a ball nearer the prediction).
fn keep_zone(vision: &VisionConfig, recorded: &FrameRecord, d: &Detection) -> Option<Window> {
    let (ox, oy) = recorded.offset;
    let (ex, ey) = (ox + recorded.width, oy + recorded.height);
    let half = d.semi_axes_px.0.ceil() + KEEP_MARGIN_PX;
    let at = |c: f64| ((c - half).floor().max(0.0) as u32, (c + half).ceil().max(0.0) as u32 + 1);
    // Even columns: YUYV pairs are kept or replaced whole.
    let ((x0, x1), (y0, y1)) = (at(d.u_px), at(d.v_px));
    let [mut x0, mut x1] = [(x0 & !1).max(ox), ((x1 + 1) & !1).min(ex)];
    let [mut y0, mut y1] = [y0.max(oy), y1.min(ey)];
    if x0 >= x1 || y0 >= y1 {
        return None;
    }
    let coloured = |x: u32, y: u32| {
        let rgb = decoded(recorded, x - ox, y - oy);
        admits(&vision.ball, rgb, true) || admits(&vision.glove, rgb, true)
    };
    let any = |xs: std::ops::Range<u32>, ys: std::ops::Range<u32>| {
        ys.into_iter().any(|y| xs.clone().any(|x| coloured(x, y)))
    };
    loop {
        let grow = [
            x0 > ox && any(x0..(x0 + RING_PX).min(x1), y0..y1),
            x1 < ex && any(x1.saturating_sub(RING_PX).max(x0)..x1, y0..y1),
            y0 > oy && any(x0..x1, y0..(y0 + RING_PX).min(y1)),
            y1 < ey && any(x0..x1, y1.saturating_sub(RING_PX).max(y0)..y1),
        ];
        if !grow.contains(&true) {
            break;
        }
        let step = |grow: bool| if grow { RING_PX } else { 0 };
        x0 = x0.saturating_sub(step(grow[0])).max(ox);
        x1 = (x1 + step(grow[1])).min(ex);
        y0 = y0.saturating_sub(step(grow[2])).max(oy);
        y1 = (y1 + step(grow[3])).min(ey);
    }
    Some(Window { x: x0, y: y0, width: x1 - x0, height: y1 - y0 })
}

/// The RGB the detector decodes at pixel (x, y) of `record` (frame coordinates): its
/// YUYV decoding and bilinear demosaic (firmware/src/vision/colour/formats.rs), the frame's
/// edges mirrored.
fn decoded(record: &FrameRecord, x: u32, y: u32) -> [u8; 3] {
    let (w, h) = (record.width as usize, record.height as usize);
    let (x, y) = (x as usize, y as usize);
    let byte = |i: usize| record.pixels.get(i).copied().unwrap_or(0);
    match record.format {
        PixelFormat::Rgb8 => [0, 1, 2].map(|c| byte(3 * (y * w + x) + c)),
        PixelFormat::Bgr8 => [2, 1, 0].map(|c| byte(3 * (y * w + x) + c)),
        PixelFormat::Yuyv => {
            let row = 2 * y * w;
            let pair = row + 2 * (x & !1);
            rgb_of_yuv(byte(row + 2 * x), byte(pair + 1), byte(pair + 3))
        }
        PixelFormat::Bayer8(sensor) => {
            let mirror = |i: usize, n: usize, step: isize| match i.checked_add_signed(step) {
                Some(j) if j < n => j,
                // Mirrored about the edge pixel.
                _ => i.checked_add_signed(-step).filter(|&j| j < n).unwrap_or(i),
            };
            let v = |dx: isize, dy: isize| u16::from(byte(mirror(y, h, dy) * w + mirror(x, w, dx)));
            let (horizontal, vertical) = ((v(-1, 0) + v(1, 0)).div_ceil(2), (v(0, -1) + v(0, 1)).div_ceil(2));
            let cross = (v(0, -1) + v(0, 1) + v(-1, 0) + v(1, 0) + 2) / 4;
            let diagonal = (v(-1, -1) + v(1, -1) + v(-1, 1) + v(1, 1) + 2) / 4;
            let (sx, sy) = (record.offset.0 + x as u32, record.offset.1 + y as u32);
            let rgb = match sensor.channel(sx, sy) {
                Channel::Red => [v(0, 0), cross, diagonal],
                Channel::Blue => [diagonal, cross, v(0, 0)],
                // A green site on a red row has red left and right.
                Channel::Green if sensor.channel(sx + 1, sy) == Channel::Red => {
                    [horizontal, v(0, 0), vertical]
                }
                Channel::Green => [vertical, v(0, 0), horizontal],
            };
            rgb.map(|c| c as u8)
        }
    }
}
