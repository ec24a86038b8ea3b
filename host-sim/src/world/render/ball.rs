//! The ball (docs/design.md §6): painted by true perspective through the true lens,
//! shaded, anti-aliased and motion-blurred.
//!
//! **Perspective and shading.** The camera sees a sphere of radius R centred at p (camera frame) along the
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

use firmware::camera::Intrinsics;
use nalgebra::{Vector2, Vector3};

use super::canvas::{Canvas, PixelBox};
use super::lens::{LensMap, lens_corner, lens_field};
use super::{BallLook, Lighting, subframe_centres, to_f64};

/// Rays per pixel side where the ball's edge crosses a pixel.
const SUPERSAMPLING: usize = 8;
/// Points on the silhouette's boundary that bound the ball's pixel box.
const BOUNDARY_SAMPLES: usize = 64;
/// Margin around that box, px: covers the polygon's sag and the lens's bending of it.
const BOX_MARGIN_PX: f64 = 2.0;
/// A silhouette ray closer to the image plane than this (d_z/|d|) makes the box the whole
/// image: the silhouette is then too large or unbounded to sample.
const MIN_BOUNDARY_DZ: f64 = 0.05;

/// One sub-frame's sphere, with what the ray tests need.
pub(super) struct SubSphere {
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
pub(super) struct Footprint(pub(super) [Vector2<f64>; 4]);

impl Footprint {
    /// The ray through the point (a, b) ∈ [0, 1]² of the pixel.
    pub(super) fn ray(&self, a: f64, b: f64) -> Vector3<f64> {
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
pub(super) struct BallPainter {
    albedo: [f64; 3],
    radius_m: f64,
    specular: f64,
    shininess: u32,
    ambient: f64,
    /// Unit vector toward the light.
    light: Vector3<f64>,
    pub(super) spheres: Vec<SubSphere>,
}

impl BallPainter {
    pub(super) fn new(ball: &BallLook, lighting: &Lighting, exposure_s: f64, subframes: u32) -> Self {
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
    pub(super) fn supersampled(&self, s: &SubSphere, f: &Footprint) -> ([f64; 3], f64) {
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
    pub(super) fn bounds(&self, intrinsics: &Intrinsics, field: f64) -> Option<(Vector2<f64>, Vector2<f64>)> {
        (!self.spheres.iter().all(|s| s.p.z <= -self.radius_m)).then(|| self.pixel_box(intrinsics, field))
    }

    /// Composites the ball over `canvas` (sensor coordinates) through the lens
    /// `intrinsics`, its pixel corners from `lens` (a map of the same lens) or, without
    /// one, undistorted here. A row at a time and a sub-frame at a time over the row
    /// ([`RowPainter`]): the same numbers as [`Self::pixel`] for every pixel, bit for bit
    /// (a test checks it), in loops that vectorize.
    pub(super) fn paint(&self, canvas: &mut Canvas, intrinsics: &Intrinsics, lens: Option<&LensMap>) {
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
    pub(super) fn paint_per_pixel(
        &self,
        canvas: &mut Canvas,
        intrinsics: &Intrinsics,
        lens: Option<&LensMap>,
    ) {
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
    pub(super) fn area(
        &self,
        canvas: &Canvas,
        intrinsics: &Intrinsics,
        lens: Option<&LensMap>,
    ) -> Option<PaintArea> {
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
pub(super) struct PaintArea {
    x0: u32,
    y0: u32,
    x1: u32,
    y1: u32,
    /// Corners per row, x1 − x0 + 2.
    columns: usize,
    /// Corners [x0, x1 + 1] × [y0, y1 + 1], row after row.
    pub(super) corners: Vec<Option<Vector2<f64>>>,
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
