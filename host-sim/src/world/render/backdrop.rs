//! What stays the same from one frame of a camera to the next (docs/design.md §6): the
//! [`Backdrop`], and the indoor background it is painted with (value-noise texture).

use std::sync::Arc;

use firmware::camera::Intrinsics;
use nalgebra::Vector2;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::canvas::Canvas;
use super::lens::{LensMap, shared_lens_map};
use super::{Background, Lighting, Scene};
use crate::world::noise::uniform;

/// What stays the same from one frame of a camera to the next, prepared once (docs/design.md
/// §6 asks for a world fast enough to render and process every frame): the background at
/// full light (f64, for painting the objects over it), the background under the
/// lighting gradient (f32, what most pixels of a frame are before gain and noise), the
/// gradient's factor per column and row, and the true lens's inverse at every pixel
/// corner (a `LensMap`, filled on demand). Built for one background, lens and gradient;
/// [`render_window`](super::render_window) refuses a scene with others.
#[derive(Clone)]
pub struct Backdrop {
    pub(super) background: Background,
    pub(super) gradient: Vector2<f64>,
    pub(super) canvas: Canvas,
    /// `canvas` times the gradient's factor, f32, R G B per pixel, row after row.
    pub(super) lit: Vec<f32>,
    /// g_x (u/W − ½) per column u.
    column_terms: Vec<f64>,
    /// g_y (v/H − ½) per row v.
    row_terms: Vec<f64>,
    /// Shared by every backdrop of the same lens ([`shared_lens_map`]).
    pub(super) lens: Arc<LensMap>,
}

impl Backdrop {
    /// `background` painted on the sensor of `intrinsics` (exactly as [`render`](super::render()) paints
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
    pub(super) fn factor(&self, x: u32, y: u32) -> f64 {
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
    /// The indoor background: a back wall with a corner, a door with its frame, a
    /// baseboard, a floor with seams that get wider apart toward the camera; each surface
    /// a beige-grey with two octaves of value-noise texture (±5 %, ±2.5 %).
    pub(super) fn paint_indoor(&mut self, seed: u64) {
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
}
