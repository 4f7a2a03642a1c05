//! The sensor: an exposure in photoelectrons to a grayscale image.
//!
//! Per pixel, in this order: vignetting (the natural cos⁴ law of the field
//! angle, scaled by `vignetting`), Poisson shot noise, clipping at the full
//! well, Gaussian read noise, the dark offset, division by the gain and
//! rounding to `bit_depth` bits (clamped to `[0, 2^bits − 1]`). 8-bit images
//! are `Luma8`; 12- and 16-bit images are `Luma16`, a 12-bit value `n` being
//! stored as `16 n`.
//!
//! Noise comes from one ChaCha8 stream per image row, seeded by
//! `model::seed::stream_seed` from the exposure's seed and the row number,
//! so the image does not depend on the thread count.

use image::{DynamicImage, GrayImage, ImageBuffer, Luma};
use model::camera::{Lens, RawPixel};
use model::seed::stream_seed;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Poisson, StandardNormal};
use rayon::prelude::*;

use crate::scenario::optics::SensorConfig;

/// The relative illumination of each pixel: `1 − v (1 − cos⁴ θ)` with θ the
/// angle of the pixel's line of sight from the optical axis.
pub fn vignetting_factor(lens: &Lens, strength: f64, u: f64, v: f64) -> f64 {
    if strength == 0.0 {
        return 1.0;
    }
    let n = lens
        .normalized_from_raw(RawPixel(nalgebra::Point2::new(u, v)))
        .0;
    let cos2 = 1.0 / (1.0 + n.x * n.x + n.y * n.y);
    1.0 - strength * (1.0 - cos2 * cos2)
}

/// Digital numbers (as f64, already rounded and clamped) from electrons.
pub fn digitize(electrons: &[f64], lens: &Lens, cfg: &SensorConfig, seed: u64) -> Vec<f64> {
    let w = lens.width_px as usize;
    let max_dn = cfg.max_dn();
    let gain = cfg.gain();
    // Vignetting varies slowly: compute it on a coarse grid and interpolate
    // bilinearly (its error is far below one electron).
    let vig = VignetteGrid::new(lens, cfg.vignetting);
    let mut out = vec![0.0; electrons.len()];
    out.par_chunks_mut(w)
        .zip(electrons.par_chunks(w))
        .enumerate()
        .for_each(|(y, (dst, src))| {
            let mut rng = ChaCha8Rng::seed_from_u64(stream_seed(seed, y as u64));
            for (x, (d, e)) in dst.iter_mut().zip(src).enumerate() {
                let mean = (e * vig.at(x, y)).max(0.0);
                let mut signal = if cfg.shot_noise && mean > 0.0 {
                    poisson(&mut rng, mean)
                } else {
                    mean
                };
                signal = signal.min(cfg.full_well_e);
                if cfg.read_noise_e > 0.0 {
                    let z: f64 = rng.sample(StandardNormal);
                    signal += cfg.read_noise_e * z;
                }
                signal += cfg.dark_offset_e;
                *d = (signal / gain).round().clamp(0.0, max_dn);
            }
        });
    out
}

/// A Poisson draw; above λ = 100 electrons the normal approximation (same
/// mean and variance, skewness 1/√λ ≤ 0.1 ignored) keeps it fast.
fn poisson(rng: &mut ChaCha8Rng, mean: f64) -> f64 {
    if mean > 100.0 {
        let z: f64 = rng.sample(StandardNormal);
        return (mean + mean.sqrt() * z).max(0.0);
    }
    match Poisson::new(mean) {
        Ok(p) => p.sample(rng),
        Err(_) => mean,
    }
}

/// The digital numbers as an image: `Luma8` for 8 bits, `Luma16` otherwise
/// (12-bit values scaled by 16).
pub fn to_image(dn: &[f64], width: u32, height: u32, bit_depth: u32) -> DynamicImage {
    if bit_depth == 8 {
        let buf: Vec<u8> = dn.iter().map(|v| *v as u8).collect();
        let img = GrayImage::from_raw(width, height, buf).expect("buffer size matches");
        DynamicImage::ImageLuma8(img)
    } else {
        let scale = if bit_depth == 12 { 16.0 } else { 1.0 };
        let buf: Vec<u16> = dn.iter().map(|v| (v * scale) as u16).collect();
        let img: ImageBuffer<Luma<u16>, Vec<u16>> =
            ImageBuffer::from_raw(width, height, buf).expect("buffer size matches");
        DynamicImage::ImageLuma16(img)
    }
}

/// Vignetting on a 16-px grid, interpolated bilinearly.
struct VignetteGrid {
    step: usize,
    gw: usize,
    values: Vec<f64>,
}

impl VignetteGrid {
    fn new(lens: &Lens, strength: f64) -> Self {
        let step = 16;
        let gw = lens.width_px as usize / step + 2;
        let gh = lens.height_px as usize / step + 2;
        let mut values = Vec::with_capacity(gw * gh);
        for gy in 0..gh {
            for gx in 0..gw {
                values.push(vignetting_factor(
                    lens,
                    strength,
                    (gx * step) as f64,
                    (gy * step) as f64,
                ));
            }
        }
        VignetteGrid { step, gw, values }
    }

    fn at(&self, x: usize, y: usize) -> f64 {
        let (gx, gy) = (x / self.step, y / self.step);
        let fx = (x % self.step) as f64 / self.step as f64;
        let fy = (y % self.step) as f64 / self.step as f64;
        let i = gy * self.gw + gx;
        let a = self.values[i] * (1.0 - fx) + self.values[i + 1] * fx;
        let b = self.values[i + self.gw] * (1.0 - fx) + self.values[i + self.gw + 1] * fx;
        a * (1.0 - fy) + b * fy
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use model::camera::{Distortion, Intrinsics};

    fn lens() -> Lens {
        Lens {
            width_px: 40,
            height_px: 30,
            intrinsics: Intrinsics {
                fx_px: 50.0,
                fy_px: 50.0,
                cx_px: 19.5,
                cy_px: 14.5,
            },
            distortion: Distortion::NONE,
        }
    }

    fn quiet(bits: u32) -> SensorConfig {
        SensorConfig {
            bit_depth: bits,
            read_noise_e: 0.0,
            dark_offset_e: 0.0,
            vignetting: 0.0,
            shot_noise: false,
            ..SensorConfig::default()
        }
    }

    #[test]
    fn noiseless_sensor_is_linear_and_saturates() {
        let l = lens();
        let cfg = quiet(12);
        let gain = 20000.0 / 4095.0;
        let mut e = vec![0.0; 1200];
        e[0] = 100.0 * gain;
        e[1] = 1e9;
        let dn = digitize(&e, &l, &cfg, 1);
        assert_eq!(dn[0], 100.0);
        assert_eq!(dn[1], 4095.0);
        let img = to_image(&dn, 40, 30, 12);
        let DynamicImage::ImageLuma16(buf) = img else {
            panic!("12-bit is Luma16")
        };
        assert_eq!(buf.get_pixel(0, 0).0[0], 1600);
        assert_eq!(buf.get_pixel(1, 0).0[0], 65520);
    }

    #[test]
    fn shot_noise_has_poisson_statistics() {
        let l = lens();
        let cfg = SensorConfig {
            gain_e_per_dn: Some(1.0),
            bit_depth: 16,
            ..quiet(16)
        };
        let cfg = SensorConfig {
            shot_noise: true,
            ..cfg
        };
        let e = vec![400.0; 1200];
        let dn = digitize(&e, &l, &cfg, 7);
        let mean = dn.iter().sum::<f64>() / dn.len() as f64;
        let var = dn.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (dn.len() - 1) as f64;
        // Mean 400 ± 3 standard errors (0.58 each); variance 400 within 15 %.
        assert!((mean - 400.0).abs() < 2.0, "mean {mean}");
        assert!((var - 400.0).abs() < 60.0, "variance {var}");
    }

    #[test]
    fn vignetting_follows_cos4() {
        let l = lens();
        // At 50 px from the principal point along u with f = 50 px: θ = 45°.
        let f = vignetting_factor(&l, 1.0, 19.5 + 50.0, 14.5);
        assert!((f - 0.25).abs() < 1e-12);
        assert_eq!(vignetting_factor(&l, 0.0, 0.0, 0.0), 1.0);
        let half = vignetting_factor(&l, 0.5, 19.5 + 50.0, 14.5);
        assert!((half - 0.625).abs() < 1e-12);
    }
}
