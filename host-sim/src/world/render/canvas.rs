//! The canvas: the scene in linear DN at full light over a box of sensor pixels, the flat
//! objects painted on it (the distractors, the glove), and the pixel boxes that say where
//! a frame paints, merged into disjoint patches.

use nalgebra::Vector2;

use super::{Distractor, GloveLook, Rgb, Shape, to_f64};

/// The scene in linear DN at full light, before lighting and noise: the pixels
/// [x0, x0 + width) × [y0, y0 + height) of the sensor.
#[derive(Clone)]
pub(super) struct Canvas {
    pub(super) x0: u32,
    pub(super) y0: u32,
    pub(super) width: u32,
    pub(super) height: u32,
    /// R G B per pixel, row after row.
    pub(super) rgb: Vec<f64>,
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

impl Canvas {
    /// The whole sensor, black.
    pub(super) fn new(width: u32, height: u32) -> Self {
        Self { x0: 0, y0: 0, width, height, rgb: vec![0.0; 3 * width as usize * height as usize] }
    }

    /// The pixels of `b` (sensor coordinates, inside the canvas by the callers' checks) as
    /// a canvas of their own.
    pub(super) fn crop(&self, b: PixelBox) -> Self {
        let (width, height) = (b.x1 + 1 - b.x0, b.y1 + 1 - b.y0);
        let row_len = 3 * self.width as usize;
        let mut rgb = Vec::with_capacity(3 * width as usize * height as usize);
        for y in b.y0..=b.y1 {
            let start = (y - self.y0) as usize * row_len + 3 * (b.x0 - self.x0) as usize;
            rgb.extend_from_slice(self.rgb.get(start..start + 3 * width as usize).unwrap_or(&[]));
        }
        Self { x0: b.x0, y0: b.y0, width, height, rgb }
    }

    pub(super) fn fill(&mut self, c: Rgb) {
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
    pub(super) fn at(&mut self, x: u32, y: u32) -> &mut [f64] {
        let i = self.index(x, y);
        self.rgb.get_mut(i..i + 3).unwrap_or(&mut [])
    }

    /// Sensor pixel (x, y): R G B.
    pub(super) fn get(&self, x: u32, y: u32) -> &[f64] {
        let i = self.index(x, y);
        self.rgb.get(i..i + 3).unwrap_or(&[])
    }

    /// Pixels [x0, x1] × [y0, y1] (sensor coordinates) of a box around (min, max), clamped
    /// to the canvas; `None` if none is in it.
    pub(super) fn pixel_box(&self, min: Vector2<f64>, max: Vector2<f64>) -> Option<PixelBox> {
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

    /// A flat distractor. Rectangles get their exact pixel coverage; discs the coverage of
    /// a straight edge at the centre's distance, clamp(r − d + ½, 0, 1).
    pub(super) fn paint_distractor(&mut self, d: &Distractor) {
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
    pub(super) fn paint_glove(&mut self, g: &GloveLook) {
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

/// Pixels [x0, x1] × [y0, y1], inclusive, sensor coordinates.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) struct PixelBox {
    pub(super) x0: u32,
    pub(super) y0: u32,
    pub(super) x1: u32,
    pub(super) y1: u32,
}

/// The pixels of `window` within a box around (min, max); `None` if there are none.
pub(super) fn clamp_box(window: PixelBox, min: Vector2<f64>, max: Vector2<f64>) -> Option<PixelBox> {
    let x0 = libm::floor(min.x).max(window.x0 as f64);
    let y0 = libm::floor(min.y).max(window.y0 as f64);
    let x1 = libm::ceil(max.x).min(window.x1 as f64);
    let y1 = libm::ceil(max.y).min(window.y1 as f64);
    (x0 <= x1 && y0 <= y1).then_some(PixelBox { x0: x0 as u32, y0: y0 as u32, x1: x1 as u32, y1: y1 as u32 })
}

pub(super) fn contains(outer: PixelBox, inner: PixelBox) -> bool {
    outer.x0 <= inner.x0 && outer.y0 <= inner.y0 && inner.x1 <= outer.x1 && inner.y1 <= outer.y1
}

fn overlap(a: PixelBox, b: PixelBox) -> bool {
    a.x0 <= b.x1 && b.x0 <= a.x1 && a.y0 <= b.y1 && b.y0 <= a.y1
}

/// Boxes grown into disjoint patches: any two that overlap (directly or through others)
/// become their common bounding box, until no two patches overlap.
pub(super) fn merge_boxes(mut boxes: Vec<PixelBox>) -> Vec<PixelBox> {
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
