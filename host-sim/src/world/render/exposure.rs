//! The sensor (docs/design.md §6): light, noise, clamping and rounding of a window, over
//! the backdrop and the frame's painted patches.
//!
//! **Noise.** Per channel, σ² = σ_read² + S / g with S the signal in DN and g the
//! conversion gain in electrons per DN (shot noise: S·g electrons have variance S·g, so
//! S has variance S/g), times a standard normal sample of the frame's [`PixelNoise`]: a
//! pure function of (noise seed, frame index, sensor pixel), so a window sees exactly the
//! noise of the same pixels of the full frame. The background comes from its own seed.

use firmware::vision::Window;

use super::backdrop::Backdrop;
use super::canvas::Canvas;
use super::{Lighting, RgbImage, SensorNoise};
use crate::world::noise::{NoiseKey, PixelNoise};

/// Light, noise, clamping and rounding (ties to even) of the window `roi`: the sensor's
/// output. Per sample, s = gain · L with L the lit background (or a patch's pixel times
/// the gradient's factor), then s + σ z with σ² = σ_read² + s / g and z the frame's
/// [`PixelNoise`] at that sensor sample; in f32, a row at a time (it vectorizes).
pub(super) fn expose(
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
pub(super) fn quantize(s: f32) -> u8 {
    const MAGIC: f32 = 8_388_608.0;
    (s.clamp(0.0, 255.0) + MAGIC).to_bits() as u8
}
