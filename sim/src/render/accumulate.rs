//! The exposure accumulator: point deposits and whole images, each blurred
//! with its Gaussian and summed in electrons.
//!
//! For speed a moving source's footprint is applied in two separable
//! stages:
//! 1. each sample is deposited with a 4 × 4 separable kernel into an
//!    *impulse layer*. Per axis, four taps at the pixels ⌊x⌋ − 1 … ⌊x⌋ + 2
//!    about the sample's position `x` ([`taps4`]) sum to 1, have mean `x`,
//!    variance `v` and third central moment 0 exactly, and are ≥ 0 for any
//!    `v` in [⅓, ⅔], so streaks keep their centroid, do not change width
//!    with their position on the pixel grid, and stay symmetric about it;
//! 2. each layer is convolved once with a separable Gaussian whose
//!    variance is a multiple of [`LAYER_VARIANCE_STEP`]. A footprint of
//!    variance σ² (PSF plus the granule's projected disc, d²/16 per axis)
//!    goes to the layer of variance `L = σ² − v` with `v` in
//!    (0.35, 0.475] px² (layers ⅛ px² apart up to 2 px², then ½ px² apart,
//!    `v` up to 0.85 px², where the layer dwarfs the deposit), so the total
//!    variance is exactly σ² with a few layers per material. A footprint
//!    of at most 0.475 px² is the deposit alone (below ⅓ px², where four
//!    symmetric taps cannot all be ≥ 0, three taps whose skewness follows
//!    the phase; footprints below ¼ px² are widened to it).
//!
//! The deposit's share of the variance is kept small, and its skewness 0,
//! because the sum is meant to be the sampled Gaussian of σ that the
//! pipeline fits to cross profiles. Until 2026-12-24 the deposit had three
//! taps (its skewness left to the sub-pixel phase) and up to ¾ px² of the
//! variance (layers ½ px² apart), past ⅔ px² of which its middle tap falls
//! below the outer two: a footprint of σ = 1.1 px, the concave disc's KCl,
//! drew a flat-topped cross profile 32 % of its peak off the Gaussian's,
//! which the profile fit read as a pixel-phase bias and a joint fit as two
//! ridges. Now the sum is within 1.5 % of the Gaussian's peak at every phase
//! (the test below), for more layers to blur and 16 taps a sample instead
//! of 9: about 24 % more time in the render benchmark, 40 % for a whole
//! `render` at the paper's density.
//!
//! Whole images (the static scene) are added to layers of their own with an
//! exact Gaussian kernel. Layers are stored in f32 (an exposure's dynamic
//! range is far within its 24-bit mantissa), the final sum is f64. All sums
//! are done in a fixed order, so the result does not depend on the thread
//! count.

use std::collections::BTreeMap;

use rayon::prelude::*;

/// Variance step between the impulse layers' Gaussian kernels up to
/// [`FINE_LAYERS_UP_TO`], px² (the granules' footprints).
pub const LAYER_VARIANCE_STEP: f64 = 0.125;
/// The largest layer variance of the fine steps, px²; past it the layers
/// are [`COARSE_LAYER_VARIANCE_STEP`] apart, which bounds their count (96
/// for a footprint of up to [`MAX_KERNEL_SIGMA`]) while the layer, 2 px²
/// or more, smooths the deposit's shape.
pub const FINE_LAYERS_UP_TO: f64 = 2.0;
/// Variance step between the layers past [`FINE_LAYERS_UP_TO`], px².
pub const COARSE_LAYER_VARIANCE_STEP: f64 = 0.5;
/// Smallest variance per axis of the deposit kernel, px².
pub const MIN_DEPOSIT_VARIANCE: f64 = 0.25;
/// Smallest variance of the four-tap deposit, px²: below it four taps of
/// zero skewness cannot all be ≥ 0, and the deposit has three.
pub const MIN_SYMMETRIC_DEPOSIT_VARIANCE: f64 = 1.0 / 3.0;
/// Smallest deposit variance of a footprint that is blurred (layer ≥ 1),
/// px²: a little above [`MIN_SYMMETRIC_DEPOSIT_VARIANCE`].
pub const MIN_LAYERED_DEPOSIT_VARIANCE: f64 = 0.35;

/// The fine layers' count past layer 0.
const FINE_LAYERS: u32 = (FINE_LAYERS_UP_TO / LAYER_VARIANCE_STEP) as u32;

/// The variance of layer `k`'s Gaussian, px².
pub fn layer_variance(k: u32) -> f64 {
    if k <= FINE_LAYERS {
        k as f64 * LAYER_VARIANCE_STEP
    } else {
        FINE_LAYERS_UP_TO + (k - FINE_LAYERS) as f64 * COARSE_LAYER_VARIANCE_STEP
    }
}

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
    /// Layer index: the layer's kernel variance is [`layer_variance`]`(layer)`.
    pub layer: u32,
    /// Variance per axis of the deposit: the footprint's own (at least
    /// ¼ px²) when it is not blurred, else in (0.35, 0.475] px² on the fine
    /// layers and (0.35, 0.85] px² on the coarse ones.
    pub deposit_variance: f64,
}

impl Footprint {
    /// The split of a footprint of standard deviation `sigma_px`.
    pub fn new(sigma_px: f64) -> Self {
        let max_var = MAX_KERNEL_SIGMA * MAX_KERNEL_SIGMA;
        let s2 = (sigma_px * sigma_px).clamp(MIN_DEPOSIT_VARIANCE, max_var);
        let fine_hi = MIN_LAYERED_DEPOSIT_VARIANCE + LAYER_VARIANCE_STEP;
        let coarse_hi = MIN_LAYERED_DEPOSIT_VARIANCE + COARSE_LAYER_VARIANCE_STEP;
        let layer = if s2 <= fine_hi {
            0
        } else if s2 <= FINE_LAYERS_UP_TO + fine_hi {
            ((s2 - fine_hi) / LAYER_VARIANCE_STEP).ceil() as u32
        } else {
            let past = (s2 - FINE_LAYERS_UP_TO - coarse_hi) / COARSE_LAYER_VARIANCE_STEP;
            FINE_LAYERS + past.ceil().max(0.0) as u32
        };
        Footprint {
            layer,
            deposit_variance: s2 - layer_variance(layer),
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
            .map(|(k, d)| (layer_variance(k).sqrt(), d))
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
    /// Deposits `weight` at raw pixel position `(u, v)` with the 4-tap
    /// kernel ([`taps4`]) of variance `variance` per axis, or below ⅓ px²
    /// (where four symmetric taps cannot all be ≥ 0) the 3-tap one
    /// ([`taps3`]), whose skewness follows the sub-pixel phase. Deposits
    /// outside the padded frame are dropped.
    #[inline]
    pub fn deposit(&mut self, u: f64, v: f64, weight: f64, variance: f64) {
        let x = u + MARGIN as f64;
        let y = v + MARGIN as f64;
        // Bounds first (this also rejects NaN), then the floor by
        // truncation of the positive coordinate.
        if !(x >= 1.0 && y >= 1.0 && x < (self.pw - 2) as f64 && y < (self.ph - 2) as f64) {
            return;
        }
        if variance < MIN_SYMMETRIC_DEPOSIT_VARIANCE {
            let (ix, iy) = ((x + 0.5) as usize, (y + 0.5) as usize);
            let wx = taps3(x - ix as f64, variance);
            let wy = taps3(y - iy as f64, variance);
            self.add(ix - 1, iy - 1, weight, &wx, &wy);
        } else {
            let (ix, iy) = (x as usize, y as usize);
            let wx = taps4(x - ix as f64, variance);
            let wy = taps4(y - iy as f64, variance);
            self.add(ix - 1, iy - 1, weight, &wx, &wy);
        }
    }

    /// Adds `weight · wx ⊗ wy` with its corner at padded pixel `(x0, y0)`.
    #[inline]
    fn add<const N: usize>(
        &mut self,
        x0: usize,
        y0: usize,
        weight: f64,
        wx: &[f64; N],
        wy: &[f64; N],
    ) {
        for (j, wyj) in wy.iter().enumerate() {
            let row = (y0 + j) * self.pw + x0;
            let s = weight * wyj;
            let cells = &mut self.data[row..row + N];
            for (c, w) in cells.iter_mut().zip(wx) {
                *c += (s * w) as f32;
            }
        }
    }
}

/// Three taps at −1, 0, +1 with sum 1, mean `f` ∈ [−½, ½] and variance
/// `var` ∈ [¼, ¾] (all ≥ 0).
#[inline]
fn taps3(f: f64, var: f64) -> [f64; 3] {
    let m2 = var + f * f;
    [0.5 * (m2 - f), 1.0 - m2, 0.5 * (m2 + f)]
}

/// Four taps at −1, 0, +1, +2 (from the pixel below the position) for a
/// sub-pixel phase `phi` ∈ [0, 1): sum 1, mean `phi`, variance `var` and
/// third central moment 0, the moments of a symmetric kernel. With the
/// nodes `d_k = k − phi`, weight k is E[L_k] for the Lagrange cubic L_k of
/// the nodes under those moments: `(−abc − (a + b + c) var) / D_k`, where
/// a, b, c are the other nodes and `D_k = Π (d_k − d_i)` (−6, 2, −2, 6).
#[inline]
fn taps4(phi: f64, var: f64) -> [f64; 4] {
    let d = [-1.0 - phi, -phi, 1.0 - phi, 2.0 - phi];
    let den = [-6.0, 2.0, -2.0, 6.0];
    let mut w = [0.0; 4];
    for k in 0..4 {
        let (mut prod, mut sum) = (1.0, 0.0);
        for (i, &di) in d.iter().enumerate() {
            if i != k {
                prod *= di;
                sum += di;
            }
        }
        w[k] = (-prod - sum * var) / den[k];
    }
    w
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
    // The horizontal pass runs tap by tap across the row (an axpy, which
    // vectorises) rather than pixel by pixel; each pixel's sum still adds
    // its taps in order from zero, so the result is the same to the bit as
    // the plain per-pixel reduction (`tests::blur_matches_the_plain_sum`).
    out.par_chunks_mut(w).enumerate().for_each_init(
        || vec![0.0f64; w],
        |acc, (y, row)| {
            let src = &vert[y * pw..(y + 1) * pw];
            acc.fill(0.0);
            for (k, t) in taps64.iter().enumerate() {
                let shifted = &src[MARGIN - r + k..MARGIN - r + k + w];
                for (a, s) in acc.iter_mut().zip(shifted) {
                    *a += *s as f64 * t;
                }
            }
            for (o, a) in row.iter_mut().zip(acc.iter()) {
                *o += *a;
            }
        },
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn three_taps_have_the_asked_mean_and_variance() {
        for var in [0.25, 0.3, 1.0 / 3.0] {
            for f in [-0.5, -0.3, 0.0, 0.17, 0.5] {
                let w = taps3(f, var);
                let mean = w[2] - w[0];
                let v = w[0] * (-1.0 - f).powi(2) + w[1] * f * f + w[2] * (1.0 - f).powi(2);
                assert!(w.iter().all(|t| *t >= -1e-15));
                assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-15);
                assert!((mean - f).abs() < 1e-15);
                assert!((v - var).abs() < 1e-15);
            }
        }
    }

    #[test]
    fn deposit_taps_have_the_asked_moments() {
        for var in [0.35, 0.4, 0.475, 0.6, 2.0 / 3.0] {
            for phi in [0.0, 0.1, 0.25, 0.37, 0.5, 0.75, 0.99] {
                let w = taps4(phi, var);
                let at = [-1.0, 0.0, 1.0, 2.0];
                let moment =
                    |n: i32| -> f64 { w.iter().zip(at).map(|(w, k)| w * (k - phi).powi(n)).sum() };
                let mean: f64 = w.iter().zip(at).map(|(w, k)| w * k).sum();
                assert!(w.iter().all(|t| *t >= -1e-15), "{var} {phi} {w:?}");
                assert!((moment(0) - 1.0).abs() < 1e-14);
                assert!((mean - phi).abs() < 1e-14);
                assert!((moment(2) - var).abs() < 1e-14);
                assert!(moment(3).abs() < 1e-14);
            }
        }
    }

    #[test]
    fn footprints_split_exactly() {
        // Below ½ px a footprint is widened to it (the camera's PSF alone
        // is 0.6 px by default).
        let tiny = Footprint::new(0.3);
        assert_eq!(
            (tiny.layer, tiny.deposit_variance),
            (0, MIN_DEPOSIT_VARIANCE)
        );
        for sigma in [0.5, 0.6, 0.7, 0.87, 1.0, 1.3, 1.57, 1.6, 1.7, 2.2, 4.0, 6.5] {
            let fp = Footprint::new(sigma);
            let total = layer_variance(fp.layer) + fp.deposit_variance;
            assert!((total - sigma * sigma).abs() < 1e-12, "{sigma}");
            let (lo, hi) = match fp.layer {
                0 => (MIN_DEPOSIT_VARIANCE, 0.475),
                k if layer_variance(k) < FINE_LAYERS_UP_TO => (MIN_LAYERED_DEPOSIT_VARIANCE, 0.475),
                _ => (MIN_LAYERED_DEPOSIT_VARIANCE, 0.85),
            };
            assert!(
                fp.deposit_variance > lo - 1e-12 && fp.deposit_variance <= hi + 1e-12,
                "{sigma}: {fp:?}"
            );
        }
        // The layers' count stays bounded: 96 for the widest footprint.
        assert_eq!(Footprint::new(MAX_KERNEL_SIGMA).layer, 95);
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

    /// A footprint of σ deposited at column `30 + f` draws, along the row
    /// through it, the sampled Gaussian of σ about `30 + f`: the closed
    /// form exp(−(x − u)² / 2σ²), normalised over the columns, against the
    /// row normalised the same way. σ from the concave disc's KCl (about
    /// 1.1 px) to the flat disc's spheres (1.8 px), every sub-pixel phase.
    /// With the three-tap deposit and layers ½ px² apart the profile at
    /// σ = 1.1 px was 32 % of its peak off at a half-pixel phase.
    #[test]
    fn a_footprint_draws_the_sampled_gaussian_of_its_sigma() {
        for sigma in [0.9, 1.0, 1.05, 1.1, 1.2, 1.35, 1.5, 1.6, 1.7, 1.8, 2.2, 3.0] {
            for f in [-0.5, -0.25, 0.0, 0.1, 0.25, 0.4, 0.5] {
                let (w, h) = (64usize, 48usize);
                let mut acc = Accumulator::new(w, h);
                let fp = Footprint::new(sigma);
                let u = 30.0 + f;
                acc.layer(fp.layer)
                    .deposit(u, 20.0, 1.0, fp.deposit_variance);
                let img = acc.finish();
                let row = &img[20 * w..21 * w];
                let row_sum: f64 = row.iter().sum();
                let g: Vec<f64> = (0..w)
                    .map(|x| (-(x as f64 - u).powi(2) / (2.0 * sigma * sigma)).exp())
                    .collect();
                let g_sum: f64 = g.iter().sum();
                let peak = g.iter().copied().fold(0.0, f64::max) / g_sum;
                for x in 0..w {
                    let (got, want) = (row[x] / row_sum, g[x] / g_sum);
                    assert!(
                        (got - want).abs() <= 0.02 * peak,
                        "σ {sigma}, phase {f}, column {x}: {got} against {want}"
                    );
                }
            }
        }
    }

    /// The plain per-pixel blur the fast one must reproduce to the bit: a
    /// vertical f32 pass, then each output pixel's taps summed in order in
    /// f64 and added to it.
    fn plain_blur_add(data: &[f32], pw: usize, w: usize, h: usize, sigma: f64, out: &mut [f64]) {
        let taps64 = gaussian_taps(sigma);
        let taps: Vec<f32> = taps64.iter().map(|t| *t as f32).collect();
        let r = taps.len() / 2;
        for y in 0..h {
            let mut vert = vec![0.0f32; pw];
            for (k, t) in taps.iter().enumerate() {
                for (x, v) in vert.iter_mut().enumerate() {
                    *v += t * data[(y + MARGIN - r + k) * pw + x];
                }
            }
            for x in 0..w {
                let mut acc = 0.0f64;
                for (k, t) in taps64.iter().enumerate() {
                    acc += vert[x + MARGIN - r + k] as f64 * t;
                }
                out[y * w + x] += acc;
            }
        }
    }

    #[test]
    fn blur_matches_the_plain_sum() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(17);
        let (w, h) = (37usize, 23usize);
        let (pw, ph) = (w + 2 * MARGIN, h + 2 * MARGIN);
        for sigma in [0.0, 0.35, 0.7, 1.1, 2.5, MAX_KERNEL_SIGMA] {
            let data: Vec<f32> = (0..pw * ph).map(|_| rng.random::<f32>() * 1e4).collect();
            let start: Vec<f64> = (0..w * h).map(|_| rng.random::<f64>()).collect();
            let (mut fast, mut plain) = (start.clone(), start);
            blur_add_cropped(&data, pw, w, h, sigma, &mut fast);
            plain_blur_add(&data, pw, w, h, sigma, &mut plain);
            for (i, (a, b)) in fast.iter().zip(&plain).enumerate() {
                assert_eq!(
                    a.to_bits(),
                    b.to_bits(),
                    "σ {sigma}, pixel {i}: {a} against {b}"
                );
            }
        }
    }
}
