//! The crossing estimator of the angular flow (docs/model.md §16): how many
//! streaks cross circles about the axle, counted where they overlap.
//!
//! Along a circle of the ring, each streak that crosses it lights a short
//! run of samples. Where streaks overlap their runs merge, so the count of
//! runs undercounts them, and the resolved lines even more. The streaks of
//! one bin sit at independent places along the arc (their ejection points
//! and times differ), which makes the lit samples a Boolean model on a
//! line: with `λ` streaks per unit length, each run begins at a streak
//! whose start is not already lit, so runs per unit length = `λ (1 − f)`,
//! `f` the lit fraction, whatever the streaks' widths. Hence
//! `λ̂ = runs / (L (1 − f))`: the streaks crossing an arc, from the runs
//! and the lit fraction alone, in theory unbiased by overlap and blind to
//! how wide (how bright) each streak is. On a bin's short arc (a few
//! streaks wide) it overcounts by 25–35 % at every density and counts a
//! 20× brighter bundle ~25 % higher (pipeline tests): far less than the
//! light (20×) or the resolved lines depend on either. Only the shares
//! are used.
//!
//! A sample is the mean of [`ALONG`] points along the local streak
//! direction (the streak's own light adds up, the noise averages down),
//! less the background of its sector, thresholded with hysteresis at
//! [`HIGH_SIGMA`] / [`LOW_SIGMA`] noise standard deviations. Each circle's
//! count per bin is averaged over [`RADII`] circles across the ring: the
//! count of streaks crossing a circle is the number of vane passages in a
//! window of the exposure's length, and averaging it over the ring's radii
//! averages over the passage phase.

use model::camera::Lens;
use model::frame::{DiscFrame, DiscPoint};
use nalgebra::{Point2, Vector2};
use rayon::prelude::*;

use crate::gray::GrayImage;

/// Circles across the ring.
pub const RADII: usize = 24;
/// Points averaged along the streak direction per sample, 1 px apart.
pub const ALONG: usize = 7;
/// Hysteresis thresholds, in standard deviations of a sample's noise.
/// Well above the noise: a low threshold lights the far tails of the
/// bright streaks, the lit fraction nears 1 and `1 / (1 − f)` amplifies
/// every error (2.5 / 5 σ gave a 20 % worse pattern than 10 / 20 σ on the
/// paper's case; 30 / 60 σ starts losing the faint streaks).
pub const HIGH_SIGMA: f64 = 20.0;
pub const LOW_SIGMA: f64 = 10.0;
/// The background is this quantile of an arc's samples, plus
/// `BACKGROUND_Z` noise standard deviations (the quantile of pure noise).
const BACKGROUND_QUANTILE: f64 = 0.1;
const BACKGROUND_Z: f64 = 1.2816;

/// The background between the streaks from `sorted` values (ascending,
/// not empty) whose noise has standard deviation `sigma`: their
/// [`BACKGROUND_QUANTILE`] plus [`BACKGROUND_Z`] σ.
pub(super) fn between_streaks_level(sorted: &[f64], sigma: f64) -> f64 {
    let k = ((sorted.len() as f64 * BACKGROUND_QUANTILE) as usize).min(sorted.len() - 1);
    sorted[k] + BACKGROUND_Z * sigma
}

/// The lit fraction is taken as at most this: past it the count of a
/// nearly all-lit arc is noise (1 / (1 − f) ≥ 20).
const MAX_LIT: f64 = 0.95;
/// Arc step between samples, pixels.
const STEP_PX: f64 = 0.5;
/// Circles this close to the ring's edges are left out, pixels (the
/// samples reach `ALONG / 2` px along the streak).
const EDGE_PX: f64 = 5.0;

/// What the estimator needs of one bin: the apparent outlet angle of its
/// streaks (from the tangent, radians) and whether it has a shape at all.
pub(crate) struct Geometry<'a> {
    pub lens: &'a Lens,
    pub frame: &'a DiscFrame,
    pub ring_px: (f64, f64),
    pub r_vane_px: f64,
    pub bin_deg: f64,
    /// Apparent outlet angle per bin (radians).
    pub theta_out_im: &'a [f64],
    /// The pixel noise's standard deviation.
    pub noise: f64,
}

/// Bilinear value of the raw image at `(u, v)`, `None` outside.
pub(super) fn bilinear(image: &GrayImage, u: f64, v: f64) -> Option<f64> {
    let (w, h) = (image.width as usize, image.height as usize);
    if !(u >= 0.0 && v >= 0.0 && u <= (w - 1) as f64 && v <= (h - 1) as f64) {
        return None;
    }
    let (u0, v0) = (u.floor() as usize, v.floor() as usize);
    let (u1, v1) = ((u0 + 1).min(w - 1), (v0 + 1).min(h - 1));
    let (fu, fv) = (u - u0 as f64, v - v0 as f64);
    let g = |x: usize, y: usize| image.data[y * w + x] as f64;
    Some(
        (1.0 - fv) * ((1.0 - fu) * g(u0, v0) + fu * g(u1, v0))
            + fv * ((1.0 - fu) * g(u0, v1) + fu * g(u1, v1)),
    )
}

/// Along one circle, per bin: the runs starting in it, its lit samples,
/// and its arc samples inside the image.
#[derive(Debug, Clone, Copy, Default)]
struct Tally {
    runs: f64,
    lit: f64,
    samples: f64,
}

/// What the circles of one exposure saw of a bin.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct Crossed {
    /// Streaks crossing a circle of the ring: each arc's runs / (1 − f),
    /// scaled to the bin's whole arc, averaged over the circles.
    pub streaks: f64,
    /// Lit samples over all samples of the arcs that count (0 for none).
    pub lit_fraction: f64,
    /// Those samples.
    pub samples: f64,
}

/// Per bin, what the ring's circles saw ([`Crossed`]); a bin without an
/// outlet angle (`NaN`) sees nothing.
pub(crate) fn crossings(image: &GrayImage, g: &Geometry) -> Vec<Crossed> {
    let n = g.theta_out_im.len();
    let (r0, r1) = (g.ring_px.0 + EDGE_PX, g.ring_px.1 - EDGE_PX);
    let mut count = vec![0.0; n];
    let mut lit = vec![0.0; n];
    let mut samples = vec![0.0; n];
    let mut seen = vec![0.0; n];
    let mut possible = vec![0.0; n];
    // The circles in parallel, tallied after in their order (the same
    // sums whatever the threads).
    let radius = |i: usize| r0 + (r1 - r0) * (i as f64 + 0.5) / RADII as f64;
    let circles: Vec<Vec<Tally>> = (0..RADII)
        .into_par_iter()
        .map(|i| circle(image, g, radius(i)))
        .collect();
    for (i, tallies) in circles.iter().enumerate() {
        let r = radius(i);
        for (b, t) in tallies.iter().enumerate() {
            let arc = r * g.bin_deg.to_radians() / STEP_PX;
            possible[b] += arc;
            if t.samples < 0.5 * arc {
                continue;
            }
            // λ̂ L = runs / (1 − f), scaled to the whole arc of the bin.
            let f = (t.lit / t.samples).min(MAX_LIT);
            count[b] += t.runs / (1.0 - f) * (arc / t.samples);
            lit[b] += t.lit;
            samples[b] += t.samples;
            seen[b] += arc;
        }
    }
    (0..n)
        .map(|b| {
            if seen[b] <= 0.0 {
                return Crossed::default();
            }
            Crossed {
                streaks: count[b] / seen[b] * possible[b] / RADII as f64,
                lit_fraction: lit[b] / samples[b],
                samples: samples[b],
            }
        })
        .collect()
}

/// One circle of radius `r`: its samples, walked in vane angle, with the
/// runs attributed to the bin where they start. The background of a bin
/// is a low quantile of the samples of its arc and its neighbours' (the
/// gaps between streaks), corrected for the noise's own spread.
fn circle(image: &GrayImage, g: &Geometry, r: f64) -> Vec<Tally> {
    let n = g.theta_out_im.len();
    let steps = (std::f64::consts::TAU * r / STEP_PX).ceil() as usize;
    let sigma = g.noise / (ALONG as f64).sqrt();
    let values: Vec<Option<(usize, f64)>> = (0..steps)
        .map(|k| {
            let world = k as f64 / steps as f64 * 360.0;
            let b = super::bin_of_deg(world, g.bin_deg, n);
            let th_o = g.theta_out_im[b];
            if th_o.is_nan() {
                return None;
            }
            sample(image, g, r, world, th_o).map(|v| (b, v))
        })
        .collect();
    let mut per_bin: Vec<Vec<f64>> = vec![Vec::new(); n];
    for (b, v) in values.iter().flatten() {
        per_bin[*b].push(*v);
    }
    let level: Vec<f64> = (0..n)
        .map(|b| {
            let mut pool: Vec<f64> = (0..3)
                .flat_map(|d| per_bin[(b + n + d - 1) % n].iter().copied())
                .collect();
            if pool.is_empty() {
                return f64::NAN;
            }
            pool.sort_by(f64::total_cmp);
            between_streaks_level(&pool, sigma)
        })
        .collect();
    // The runs: maximal stretches of lit samples holding a high one, each
    // counted in the bin where it starts; every lit sample counts in f.
    let mut tallies = vec![Tally::default(); n];
    let mut run: Option<(usize, bool)> = None;
    for v in &values {
        let Some((b, value)) = *v else {
            if let Some((rb, true)) = run.take() {
                tallies[rb].runs += 1.0;
            }
            continue;
        };
        tallies[b].samples += 1.0;
        let excess = value - level[b];
        if excess > LOW_SIGMA * sigma {
            tallies[b].lit += 1.0;
            let (rb, high) = run.get_or_insert((b, false));
            *high |= excess > HIGH_SIGMA * sigma;
            run = Some((*rb, *high));
        } else if let Some((rb, true)) = run.take() {
            tallies[rb].runs += 1.0;
        }
    }
    if let Some((rb, true)) = run {
        tallies[rb].runs += 1.0;
    }
    tallies
}

/// The sample of vane angle `world` (degrees) on the circle `r`: the mean
/// of [`ALONG`] raw values along the streak through it; `None` when any
/// point is outside the image.
fn sample(image: &GrayImage, g: &Geometry, r: f64, world: f64, th_o: f64) -> Option<f64> {
    let (delta, cos_a) = super::along(g.r_vane_px, th_o, r);
    let phi = g.frame.sense.mirror_angle(world.to_radians()) + delta;
    let radial = Vector2::new(phi.cos(), phi.sin());
    let tangent = Vector2::new(-phi.sin(), phi.cos());
    // The streak leans forward (ccw frame) from the radial by α.
    let sin_a = (1.0 - cos_a * cos_a).max(0.0).sqrt();
    let dir = radial * cos_a + tangent * sin_a;
    let centre = Point2::new(r * phi.cos(), r * phi.sin());
    let mut sum = 0.0;
    for j in 0..ALONG {
        let s = j as f64 - (ALONG / 2) as f64;
        let p = DiscPoint(centre + dir * s);
        let q = g.lens.raw_from_ideal(g.frame.to_ideal(p)).0;
        sum += bilinear(image, q.x, q.y)?;
    }
    Some(sum / ALONG as f64)
}

/// The pixel noise of an image: the robust spread (1.4826 MAD) of the
/// differences of horizontal neighbours, over √2, floored at the
/// quantisation's 1/√12 of a level.
pub(crate) fn pixel_noise(image: &GrayImage) -> f64 {
    let w = image.width as usize;
    let mut d: Vec<f32> = image
        .data
        .chunks(w)
        .flat_map(|row| row.windows(2).map(|p| (p[1] - p[0]).abs()))
        .collect();
    if d.is_empty() {
        return 12f64.sqrt().recip();
    }
    let mid = d.len() / 2;
    let (_, m, _) = d.select_nth_unstable_by(mid, f32::total_cmp);
    (1.4826 * *m as f64 / 2f64.sqrt()).max(12f64.sqrt().recip())
}
