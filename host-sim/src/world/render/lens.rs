//! The true lens's inverse at every pixel corner (docs/design.md §6): a map filled on
//! demand, shared by every camera of one lens in the process, and the lens's field.

use std::sync::{Arc, Mutex, OnceLock, PoisonError};

use firmware::camera::Intrinsics;
use nalgebra::Vector2;

/// Corners per chunk of a row of the [`LensMap`].
const LENS_CHUNK: usize = 32;

/// The true lens's inverse at every pixel corner (x − ½, y − ½), x = 0..=W, y = 0..=H:
/// exactly [`Intrinsics::undistort`]'s values (`None` where it has no inverse), each
/// computed once, on first use, in chunks of [`LENS_CHUNK`] corners of a row (a throw's
/// ball visits a small part of the image; the whole map would cost ≈ 20 ms).
#[derive(Clone)]
pub(super) struct LensMap {
    pub(super) intrinsics: Intrinsics,
    /// Corners per row, W + 1.
    columns: usize,
    chunks_per_row: usize,
    chunks: Vec<OnceLock<CornerChunk>>,
    /// [`lens_field`] of the lens.
    pub(super) field: f64,
}

/// Consecutive corners of a row of the [`LensMap`].
type CornerChunk = Box<[Option<Vector2<f64>>]>;

/// The normalized coordinates of the pixel corner (x − ½, y − ½) through the lens.
pub(super) fn lens_corner(intrinsics: &Intrinsics, x: u32, y: u32) -> Option<Vector2<f64>> {
    intrinsics.undistort(&Vector2::new(x as f64 - 0.5, y as f64 - 0.5)).ok()
}

impl LensMap {
    pub(super) fn new(intrinsics: Intrinsics) -> Self {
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
    pub(super) fn corners(
        &self,
        (x0, x1): (u32, u32),
        (y0, y1): (u32, u32),
        out: &mut Vec<Option<Vector2<f64>>>,
    ) {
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
pub(super) fn shared_lens_map(intrinsics: Intrinsics) -> Arc<LensMap> {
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

/// The largest normalized radius the sensor sees: its border's pixels undistorted (the
/// pinhole radius where the lens has no inverse), the maximum over 64 points per side.
pub(crate) fn lens_field(intrinsics: &Intrinsics) -> f64 {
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
