//! The exposure accumulator: point deposits and whole images, each blurred
//! with its Gaussian and summed in electrons.
//!
//! For speed a moving source's footprint is applied in two separable
//! stages:
//! 1. each sample is deposited with a 3 × 3 separable kernel into an
//!    *impulse layer*. Per axis, three taps at −1, 0, +1 with weights
//!    `((v + f² − f)/2, 1 − v − f², (v + f² + f)/2)` for the sample's
//!    sub-pixel phase `f` ∈ [−½, ½] sum to 1, have mean `f` exactly and
//!    variance `v` exactly, for any `v` in [¼, ¾] (all weights stay ≥ 0),
//!    so streaks keep their centroid and do not change width with their
//!    position on the pixel grid;
//! 2. each layer is convolved once with a separable Gaussian whose
//!    variance is a multiple of [`LAYER_VARIANCE_STEP`]. A footprint of
//!    variance σ² (PSF plus the granule's projected disc, d²/16 per axis)
//!    goes to the layer of variance `L = σ² − v` with `v` ∈ (¼, ¾], so the
//!    total variance is exactly σ² (footprints below ¼ px² are widened to
//!    ¼ px²) with only a handful of layers.
//!
//! Whole images (the static scene) are added to layers of their own with an
//! exact Gaussian kernel. Layers are stored in f32 (an exposure's dynamic
//! range is far within its 24-bit mantissa), the final sum is f64. All sums
//! are done in a fixed order, so the result does not depend on the thread
//! count.

use std::collections::BTreeMap;

use rayon::prelude::*;

/// Variance step between the impulse layers' Gaussian kernels, px².
pub const LAYER_VARIANCE_STEP: f64 = 0.5;
/// Smallest variance per axis of the deposit kernel, px².
pub const MIN_DEPOSIT_VARIANCE: f64 = 0.25;
/// Border (pixels) kept around the image so that sources just outside the
/// frame blur into it as they would on a real sensor; also the largest
/// kernel radius.
const MARGIN: usize = 24;
/// Largest kernel standard deviation (its radius ⌈3.5 σ⌉ fits the margin).
const MAX_KERNEL_SIGMA: f64 = 6.5;

/// Where a footprint of standard deviation `sigma_px` goes: its layer and
/// the variance of its deposit kernel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Footprint {
    /// Layer index: the layer's kernel variance is `layer · LAYER_VARIANCE_STEP`.
    pub layer: u32,
    /// Variance per axis of the 3-tap deposit, in [¼, ¾].
    pub deposit_variance: f64,
}

impl Footprint {
    /// The split of a footprint of standard deviation `sigma_px`.
    pub fn new(sigma_px: f64) -> Self {
        let max_var = MAX_KERNEL_SIGMA * MAX_KERNEL_SIGMA;
        let s2 = (sigma_px * sigma_px).clamp(MIN_DEPOSIT_VARIANCE, max_var);
        let hi = MIN_DEPOSIT_VARIANCE + LAYER_VARIANCE_STEP;
        let layer = ((s2 - hi) / LAYER_VARIANCE_STEP).ceil().max(0.0) as u32;
        let deposit_variance =
            (s2 - layer as f64 * LAYER_VARIANCE_STEP).clamp(MIN_DEPOSIT_VARIANCE, hi);
        Footprint {
            layer,
            deposit_variance,
        }
    }
}

/// A floating-point exposure being accumulated, in electrons.
#[derive(Debug, Clone)]
pub struct Accumulator {
    width: usize,
    height: usize,
    layers: BTreeMap<u32, Vec<f32>>,
    images: Vec<(f64, Vec<f32>)>,
}

impl Accumulator {
    /// An empty exposure of `width × height` pixels.
    pub fn new(width: usize, height: usize) -> Self {
        Accumulator {
            width,
            height,
            layers: BTreeMap::new(),
            images: Vec::new(),
        }
    }

    fn padded_width(&self) -> usize {
        self.width + 2 * MARGIN
    }

    fn padded_height(&self) -> usize {
        self.height + 2 * MARGIN
    }

    /// The impulse layer of index `layer`, created empty on first use.
    pub fn layer(&mut self, layer: u32) -> Layer<'_> {
        let (pw, ph) = (self.padded_width(), self.padded_height());
        let data = self
            .layers
            .entry(layer)
            .or_insert_with(|| vec![0.0; pw * ph]);
        Layer { data, pw, ph }
    }

    /// Adds a whole unpadded image (row-major, `width × height`) that will be
    /// blurred with a Gaussian of standard deviation `sigma_px`.
    pub fn add_image(&mut self, sigma_px: f64, image: &[f64]) {
        assert_eq!(image.len(), self.width * self.height, "image size");
        let (w, pw) = (self.width, self.padded_width());
        let mut data = vec![0.0f32; pw * self.padded_height()];
        for (y, row) in image.chunks_exact(w).enumerate() {
            let off = (y + MARGIN) * pw + MARGIN;
            for (d, v) in data[off..off + w].iter_mut().zip(row) {
                *d = *v as f32;
            }
        }
        self.images
            .push((sigma_px.clamp(0.0, MAX_KERNEL_SIGMA), data));
    }

    /// Convolves every layer and image with its kernel and sums them (in a
    /// fixed order) into the final `width × height` exposure.
    pub fn finish(self) -> Vec<f64> {
        let (w, h) = (self.width, self.height);
        let pw = w + 2 * MARGIN;
        let mut out = vec![0.0; w * h];
        let kernels = self
            .layers
            .into_iter()
            .map(|(k, d)| ((k as f64 * LAYER_VARIANCE_STEP).sqrt(), d))
            .chain(self.images);
        for (sigma, data) in kernels {
            blur_add_cropped(&data, pw, w, h, sigma, &mut out);
        }
        out
    }
}

/// Mutable access to one impulse layer.
pub struct Layer<'a> {
    data: &'a mut Vec<f32>,
    pw: usize,
    ph: usize,
}

impl Layer<'_> {
    /// Deposits `weight` at raw pixel position `(u, v)` with the 3-tap
    /// kernel of variance `variance` (in [¼, ¾]) per axis. Deposits outside
    /// the padded frame are dropped.
    #[inline]
    pub fn deposit(&mut self, u: f64, v: f64, weight: f64, variance: f64) {
        let x = u + MARGIN as f64;
        let y = v + MARGIN as f64;
        // Bounds first (this also rejects NaN), then round by truncation of
        // the positive coordinate: cheaper than `f64::round` without SSE4.1.
        if !(x >= 0.5
            && y >= 0.5
            && x < (self.pw - 2) as f64 + 0.5
            && y < (self.ph - 2) as f64 + 0.5)
        {
            return;
        }
        let (ix, iy) = ((x + 0.5) as usize, (y + 0.5) as usize);
        let wx = taps3(x - ix as f64, variance);
        let wy = taps3(y - iy as f64, variance);
        for (j, wyj) in wy.iter().enumerate() {
            let row = (iy + j - 1) * self.pw + ix - 1;
            let s = weight * wyj;
            let cells = &mut self.data[row..row + 3];
            cells[0] += (s * wx[0]) as f32;
            cells[1] += (s * wx[1]) as f32;
            cells[2] += (s * wx[2]) as f32;
        }
    }
}

/// Three taps at −1, 0, +1 with sum 1, mean `f` and variance `var`.
#[inline]
fn taps3(f: f64, var: f64) -> [f64; 3] {
    let m2 = var + f * f;
    [0.5 * (m2 - f), 1.0 - m2, 0.5 * (m2 + f)]
}

/// Normalised sampled Gaussian taps of standard deviation `sigma`.
fn gaussian_taps(sigma: f64) -> Vec<f64> {
    if sigma < 1e-6 {
        return vec![1.0];
    }
    let r = (3.5 * sigma).ceil().clamp(1.0, MARGIN as f64) as i64;
    let mut taps: Vec<f64> = (-r..=r)
        .map(|i| (-(i * i) as f64 / (2.0 * sigma * sigma)).exp())
        .collect();
    let sum: f64 = taps.iter().sum();
    taps.iter_mut().for_each(|t| *t /= sum);
    taps
}

/// Separable Gaussian blur of a padded layer, adding the unpadded crop to
/// `out`. Rows are independent, so the passes run in parallel with
/// identical results; the kernel radius never exceeds the margin.
fn blur_add_cropped(data: &[f32], pw: usize, w: usize, h: usize, sigma: f64, out: &mut [f64]) {
    let taps64 = gaussian_taps(sigma);
    let taps: Vec<f32> = taps64.iter().map(|t| *t as f32).collect();
    let r = taps.len() / 2;
    // Vertical pass over the rows the crop needs (in f32, like the layers),
    // horizontal after (summed in f64).
    let mut vert = vec![0.0f32; h * pw];
    vert.par_chunks_mut(pw).enumerate().for_each(|(y, row)| {
        let first = y + MARGIN - r;
        for (k, t) in taps.iter().enumerate() {
            let src = &data[(first + k) * pw..(first + k + 1) * pw];
            for (o, s) in row.iter_mut().zip(src) {
                *o += t * s;
            }
        }
    });
    out.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
        let src = &vert[y * pw..(y + 1) * pw];
        for (x, o) in row.iter_mut().enumerate() {
            let window = &src[x + MARGIN - r..x + MARGIN + r + 1];
            let acc: f64 = window.iter().zip(&taps64).map(|(s, t)| *s as f64 * t).sum();
            *o += acc;
        }
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn deposit_taps_have_the_asked_mean_and_variance() {
        for var in [0.25, 0.4, 0.75] {
            for f in [-0.5, -0.3, 0.0, 0.17, 0.5] {
                let w = taps3(f, var);
                let sum: f64 = w.iter().sum();
                let mean = w[2] - w[0];
                let v = w[0] * (-1.0 - f).powi(2) + w[1] * f * f + w[2] * (1.0 - f).powi(2);
                assert!(w.iter().all(|t| *t >= -1e-15));
                assert!((sum - 1.0).abs() < 1e-15);
                assert!((mean - f).abs() < 1e-15);
                assert!((v - var).abs() < 1e-15);
            }
        }
    }

    #[test]
    fn footprints_split_exactly() {
        for sigma in [0.5, 0.7, 0.87, 1.0, 1.3, 2.2, 4.0] {
            let fp = Footprint::new(sigma);
            let total = fp.layer as f64 * LAYER_VARIANCE_STEP + fp.deposit_variance;
            assert!((total - sigma * sigma).abs() < 1e-12, "{sigma}");
            assert!((0.25..=0.75).contains(&fp.deposit_variance));
        }
    }

    #[test]
    fn blur_preserves_energy_and_centroid() {
        let mut acc = Accumulator::new(64, 48);
        let fp = Footprint::new(1.3);
        acc.layer(fp.layer)
            .deposit(30.3, 20.8, 5.0, fp.deposit_variance);
        let img = acc.finish();
        let sum: f64 = img.iter().sum();
        let (mut mu, mut mv) = (0.0, 0.0);
        for (i, v) in img.iter().enumerate() {
            mu += (i % 64) as f64 * v;
            mv += (i / 64) as f64 * v;
        }
        // Layers are f32: relative precision ~1e-7.
        assert!((sum - 5.0).abs() < 1e-5);
        assert!((mu / sum - 30.3).abs() < 1e-4);
        assert!((mv / sum - 20.8).abs() < 1e-4);
        let var_u: f64 = img
            .iter()
            .enumerate()
            .map(|(i, v)| ((i % 64) as f64 - 30.3).powi(2) * v)
            .sum::<f64>()
            / sum;
        // Sampled Gaussian kernels are a hair off their nominal variance.
        assert!((var_u.sqrt() - 1.3).abs() < 0.01, "{}", var_u.sqrt());
    }
}
