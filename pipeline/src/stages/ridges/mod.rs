//! From filter responses to line pixels (docs/model.md §8): line strength
//! and orientation, non-maximum suppression across the line, hysteresis
//! thresholding, sub-pixel ridge positions.
//!
//! Main types:
//! - [`LineOptions`]: hysteresis thresholds (absolute overrides or multiples
//!   of the response's robust noise level);
//! - [`LinePixel`]: one pixel of a line axis, with the sub-pixel position of
//!   the ridge (parabolic fit of the strength across the line);
//! - [`LineDetection`]: the thresholds actually used (the pixels go to a
//!   list the caller owns and reuses).
//!
//! The median and the hysteresis themselves are in [`select`].
//!
//! The strength of a bright line is the largest eigenvalue of the matrix
//! `[[r_x, m], [m, r_y]]`, where `r_x`, `r_y` are Ziou's responses across
//! columns and across rows and `m = −∂²S/∂x∂y` is the mixed second
//! difference of the smoothed image `S`: the two responses alone give the
//! normal's direction only up to the sign of a diagonal, the mixed term
//! resolves it. The eigenvector is the line's normal.

use nalgebra::{UnitVector2, Vector2};
use rayon::prelude::*;

mod select;

use select::{hysteresis, median};

use crate::stages::filter::{Responses, resize_dirty};

/// Hysteresis settings. The defaults derive both thresholds from the image:
/// `median + k · σ` of the strength over the examined region, with `σ`
/// the robust noise level `1.4826 · MAD`, so dark and cluttered backgrounds
/// need no hand tuning.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LineOptions {
    /// Absolute high threshold (strength units), overriding `high_k`.
    pub high: Option<f32>,
    /// Absolute low threshold (strength units), overriding `low_k`.
    pub low: Option<f32>,
    /// High threshold in robust noise levels above the median.
    pub high_k: f32,
    /// Low threshold in robust noise levels above the median.
    pub low_k: f32,
}

impl Default for LineOptions {
    fn default() -> Self {
        LineOptions {
            high: None,
            low: None,
            high_k: 5.0,
            low_k: 2.5,
        }
    }
}

/// One pixel of a line axis, in window coordinates plus the window origin.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinePixel {
    /// Integer pixel (raw image coordinates).
    pub iu: u32,
    pub iv: u32,
    /// Sub-pixel ridge position (raw image coordinates).
    pub u: f64,
    pub v: f64,
    /// Line strength at the pixel.
    pub strength: f32,
    /// Unit normal of the line in image axes (u right, v down), defined up
    /// to sign; `None` where the structure tensor gives no direction.
    pub normal: Option<UnitVector2<f64>>,
}

/// Thresholds and counts of [`detect_lines`].
#[derive(Debug, Clone, PartialEq)]
pub struct LineDetection {
    pub high: f32,
    pub low: f32,
    /// Median and robust σ of the strength over the sampled region.
    pub median: f32,
    pub sigma: f32,
    /// Pixels that survived non-maximum suppression above the low threshold.
    pub candidates: usize,
}

/// Line strength (largest eigenvalue, clamped at 0) of every window pixel.
/// The outermost row and column of the window, where the mixed difference is
/// undefined, get 0. Written into `out` (resized to the window).
pub fn strength(resp: &Responses<f32>, out: &mut Vec<f32>) {
    let (w, h) = (resp.w, resp.h);
    if w < 3 || h < 3 {
        out.clear();
        out.resize(w * h, 0.0);
        return;
    }
    // Every value is written below (the border ones with 0), so the buffer
    // needs no zeroing pass.
    resize_dirty(out, w * h);
    let s = &resp.smooth;
    // Whole rows at a time, the neighbours as shifted slices, so the loop
    // vectorises; the arithmetic is that of `tensor`, term for term.
    out.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
        if y == 0 || y + 1 >= h {
            row.fill(0.0);
            return;
        }
        row[0] = 0.0;
        row[w - 1] = 0.0;
        let up = &s[(y - 1) * w..y * w];
        let dn = &s[(y + 1) * w..(y + 2) * w];
        let rx = &resp.across_columns[y * w + 1..(y + 1) * w - 1];
        let ry = &resp.across_rows[y * w + 1..(y + 1) * w - 1];
        let it = row[1..w - 1]
            .iter_mut()
            .zip(dn[2..].iter().zip(&dn[..w - 2]))
            .zip(up[2..].iter().zip(&up[..w - 2]))
            .zip(rx.iter().zip(ry));
        for (((o, (dr, dl)), (ur, ul)), (rx, ry)) in it {
            let m = -0.25 * (dr - dl - ur + ul);
            let half = 0.5 * (rx - ry);
            let lam = 0.5 * (rx + ry) + (half * half + m * m).sqrt();
            *o = lam.max(0.0);
        }
    });
}

/// The eigenvector of the largest eigenvalue `lam` of `[[rx, m], [m, ry]]`
/// (unnormalised, from the better conditioned of its two forms).
#[inline]
fn eigenvector(rx: f32, ry: f32, m: f32, lam: f32) -> (f32, f32) {
    let (a, b) = (m, lam - rx);
    let (c, d) = (lam - ry, m);
    let first = a * a + b * b >= c * c + d * d;
    (if first { a } else { c }, if first { b } else { d })
}

/// The non-maximum suppression step, `(du, dv)`: of the four
/// neighbour directions, the one nearest the normal `(nx, ny)`.
#[inline]
fn nms_step(nx: f32, ny: f32) -> (isize, isize) {
    let (ax, ay) = (nx.abs(), ny.abs());
    const TAN_22_5: f32 = 0.414_213_57;
    if ay <= TAN_22_5 * ax {
        (1, 0)
    } else if ax <= TAN_22_5 * ay {
        (0, 1)
    } else if nx * ny > 0.0 {
        (1, 1)
    } else {
        (1, -1)
    }
}

#[inline]
fn tensor(resp: &Responses<f32>, s: &[f32], x: usize, y: usize) -> (f32, f32, f32) {
    let w = resp.w;
    let i = y * w + x;
    let m = -0.25 * (s[i + w + 1] - s[i + w - 1] - s[i - w + 1] + s[i - w - 1]);
    (resp.across_columns[i], resp.across_rows[i], m)
}

/// The line normal at `(x, y)` (unnormalised, image axes).
#[inline]
fn normal_at(resp: &Responses<f32>, x: usize, y: usize, lam: f32) -> (f32, f32) {
    let (rx, ry, m) = tensor(resp, &resp.smooth, x, y);
    eigenvector(rx, ry, m, lam)
}

/// One candidate of the non-maximum suppression.
#[derive(Debug, Clone, Copy)]
struct Candidate {
    x: usize,
    strength: f32,
    /// Sub-pixel ridge position in window coordinates.
    u: f64,
    v: f64,
    /// Unnormalised normal, image axes.
    nx: f32,
    ny: f32,
}

/// Non-maximum suppression and hysteresis. `origin` is the window's top-left
/// pixel in the image; `in_region(x, y)` (window coordinates) says which
/// pixels belong to the examined region, for the statistics, and which may
/// hold line pixels; `level` is the magnitude of the image's values (e.g.
/// their largest absolute value), for the floor of the noise level. The
/// line pixels replace the contents of `pixels`, in row-major order.
pub fn detect_lines<R: Fn(usize, usize) -> bool + Sync>(
    resp: &Responses<f32>,
    lam: &[f32],
    origin: (usize, usize),
    in_region: &R,
    level: f32,
    opts: &LineOptions,
    pixels: &mut Vec<LinePixel>,
) -> LineDetection {
    let (w, h) = (resp.w, resp.h);
    // Robust statistics over a regular subsample of the region.
    let mut sample: Vec<f32> = Vec::new();
    for y in (1..h.saturating_sub(1)).step_by(3) {
        for x in (1..w.saturating_sub(1)).step_by(3) {
            if in_region(x, y) {
                sample.push(lam[y * w + x]);
            }
        }
    }
    let med = median(&sample);
    let peak = sample.iter().fold(0.0f32, |m, v| m.max(*v));
    for v in sample.iter_mut() {
        *v = (*v - med).abs();
    }
    // A noise-free image has MAD 0: floor σ at a small fraction of the
    // strongest response, and at the f32 rounding level of the image's
    // values, so rounding residue is not taken for lines.
    let sigma = (1.4826 * median(&sample))
        .max(1e-3 * peak)
        .max(1e-5 * level)
        .max(f32::MIN_POSITIVE);
    let high = opts.high.unwrap_or(med + opts.high_k * sigma);
    let low = opts.low.unwrap_or(med + opts.low_k * sigma).min(high);
    // A threshold of zero would keep flat regions: demand a positive ridge.
    let low = low.max(f32::MIN_POSITIVE);
    let high = high.max(low);

    // NMS per row, in parallel; each row's candidates in column order.
    let rows: Vec<Vec<Candidate>> = (0..h)
        .into_par_iter()
        .map(|y| {
            let mut out = Vec::new();
            if y < 2 || y + 2 >= h || w < 5 {
                return out;
            }
            let row = &lam[y * w..(y + 1) * w];
            // Most pixels are below the low threshold: runs of 32 are
            // tested at once into a bit mask, and only its set bits visited
            // (a branch per pixel would be mispredicted at random).
            let (x_end, mut x0) = (w - 2, 2usize);
            while x0 < x_end {
                let run = (x_end - x0).min(32);
                let mut bits = 0u32;
                for (k, &v) in row[x0..x0 + run].iter().enumerate() {
                    bits |= ((v >= low) as u32) << k;
                }
                while bits != 0 {
                    let x = x0 + bits.trailing_zeros() as usize;
                    bits &= bits - 1;
                    let l0 = row[x];
                    let (nx, ny) = normal_at(resp, x, y, l0);
                    let (sx, sy) = nms_step(nx, ny);
                    let ip = ((y as isize + sy) as usize) * w + (x as isize + sx) as usize;
                    let im = ((y as isize - sy) as usize) * w + (x as isize - sx) as usize;
                    let (lp, lm) = (lam[ip], lam[im]);
                    if !(l0 > lm && l0 >= lp && in_region(x, y)) {
                        continue;
                    }
                    // Parabola through (−1, lm), (0, l0), (1, lp) along the step.
                    let den = lm as f64 - 2.0 * l0 as f64 + lp as f64;
                    let t = if den < 0.0 {
                        (0.5 * (lm as f64 - lp as f64) / den).clamp(-0.5, 0.5)
                    } else {
                        0.0
                    };
                    out.push(Candidate {
                        x,
                        strength: l0,
                        u: x as f64 + t * sx as f64,
                        v: y as f64 + t * sy as f64,
                        nx,
                        ny,
                    });
                }
                x0 += run;
            }
            out
        })
        .collect();

    // Hysteresis: the 8-connected groups of candidates holding a strong one.
    let keep = hysteresis(&rows, |c| (c.x, c.strength >= high));
    let (ox, oy) = origin;
    pixels.clear();
    pixels.reserve(keep.len());
    pixels.extend(
        rows.iter()
            .enumerate()
            .flat_map(|(y, r)| r.iter().map(move |c| (y, c)))
            .zip(&keep)
            .filter(|(_, k)| **k)
            .map(|((y, c), _)| LinePixel {
                iu: (c.x + ox) as u32,
                iv: (y + oy) as u32,
                u: c.u + ox as f64,
                v: c.v + oy as f64,
                strength: c.strength,
                normal: UnitVector2::try_new(Vector2::new(c.nx as f64, c.ny as f64), 0.0),
            }),
    );
    LineDetection {
        high,
        low,
        median: med,
        sigma,
        candidates: keep.len(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::stages::filter::{ZiouFilter, responses};
    use crate::synth;

    /// The line pixels of a whole image.
    struct Detected {
        pixels: Vec<LinePixel>,
    }

    fn detect(img: &crate::GrayImage) -> Detected {
        let (w, h) = (img.width as usize, img.height as usize);
        let resp = responses(&ZiouFilter::new(0.75, 0.01), &img.data, w, h, None);
        let mut lam = Vec::new();
        strength(&resp, &mut lam);
        let mut pixels = Vec::new();
        detect_lines(
            &resp,
            &lam,
            (0, 0),
            &|_, _| true,
            100.0,
            &LineOptions::default(),
            &mut pixels,
        );
        Detected { pixels }
    }

    #[test]
    fn nms_output_is_one_pixel_wide_at_every_angle() {
        for k in 0..24 {
            let ang = (k as f64 * 7.5 + 1.3).to_radians();
            let mut img = crate::GrayImage::filled(96, 96, 10.0);
            let (c, s) = (ang.cos(), ang.sin());
            synth::draw_line(
                &mut img,
                [48.0 - 45.0 * c, 48.0 - 45.0 * s],
                [48.0 + 45.0 * c, 48.0 + 45.0 * s],
                1.0,
                40.0,
            );
            synth::add_noise(&mut img, 1.0, k as u64);
            let d = detect(&img);
            let mut set = vec![false; 96 * 96];
            for p in &d.pixels {
                set[p.iv as usize * 96 + p.iu as usize] = true;
            }
            assert!(
                d.pixels.len() > 60,
                "angle {k}: only {} pixels",
                d.pixels.len()
            );
            for y in 0..95 {
                for x in 0..95 {
                    let block = set[y * 96 + x]
                        && set[y * 96 + x + 1]
                        && set[(y + 1) * 96 + x]
                        && set[(y + 1) * 96 + x + 1];
                    // Along the line, away from its rounded end caps.
                    let along = ((x as f64 + 0.5 - 48.0) * c + (y as f64 + 0.5 - 48.0) * s).abs();
                    assert!(
                        !block || along > 40.0,
                        "angle {:.1}°: 2×2 block at ({x},{y})",
                        ang.to_degrees()
                    );
                }
            }
            // Every pixel lies on the drawn line, to sub-pixel accuracy.
            for p in d
                .pixels
                .iter()
                .filter(|p| ((p.u - 48.0) * c + (p.v - 48.0) * s).abs() < 40.0)
            {
                let dist = (-(p.u - 48.0) * s + (p.v - 48.0) * c).abs();
                assert!(
                    dist < 0.35,
                    "angle {:.1}°: pixel {:?} at {dist:.2} px",
                    ang.to_degrees(),
                    p
                );
            }
        }
    }

    #[test]
    fn sub_pixel_ridge_follows_a_shifted_line() {
        // A horizontal line at v = 40.3: the ridge offsets recover the 0.3.
        let mut img = crate::GrayImage::filled(80, 80, 0.0);
        synth::draw_line(&mut img, [0.0, 40.3], [79.0, 40.3], 1.0, 50.0);
        let d = detect(&img);
        let inner: Vec<_> = d.pixels.iter().filter(|p| p.iu > 10 && p.iu < 70).collect();
        assert!(inner.len() > 50);
        for p in inner {
            assert!((p.v - 40.3).abs() < 0.05, "{p:?}");
        }
    }

    #[test]
    fn pure_noise_gives_few_strong_pixels() {
        let mut img = crate::GrayImage::filled(128, 128, 100.0);
        synth::add_noise(&mut img, 3.0, 5);
        let d = detect(&img);
        assert!(
            d.pixels.len() < 40,
            "{} pixels on pure noise",
            d.pixels.len()
        );
    }
}
