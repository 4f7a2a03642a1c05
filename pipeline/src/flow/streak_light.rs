//! The streak-light estimator of the angular flow (docs/model.md §16): the
//! light each bin's streaks deposit in the ring, divided by the light one
//! streak deposits there.
//!
//! Light adds where streaks overlap, so the light of a bin counts every
//! granule in it, resolved or not; what makes the plain light estimator
//! follow the lighting rather than the flow is that one granule's light
//! varies across the ring (the spotlights' fall-off, the speed: a streak's
//! light per unit length falls as 1 / v, which the `v · cos α` weight
//! undoes only for the speed). So each bin's light is divided by the
//! brightness of one streak there, measured on the `ok` lines of the same
//! exposures with at most [`MAX_OVERLAP`] neighbours in their strip: the
//! light of a Gaussian ridge fitted across the line ([`cut_light`]), times
//! its horizontal speed (the light estimator's weight), its median over
//! the line's steps through the ring. A bin's lines are few and their
//! brightness broad, so the brightness of a bin is read off a line fitted
//! through the bins within [`POOL_BINS`] of it: each bin's lines give
//! their mean with the brightest and the dimmest [`TRIM_SHARE`] left out
//! ([`trimmed_mean`]), weighted by their count, and the fit is taken at
//! the bin itself ([`pooled_brightness`]).
//!
//! Why corrected: a share is the bin's light *over* its brightness, and
//! the mean of 1 / B̂ for a noisy estimate B̂ of B is not 1 / B but about
//! (1 / B)(1 + var B̂ / B²) (the delta method to second order). Where the
//! pool holds few lines, at the flow's edges and in few exposures, the
//! share is inflated by that much more than in the middle. So each share
//! is multiplied by 1 − var B̂ / B̂² ([`pooled_variance`], at least
//! [`MIN_RATIO_CORRECTION`]). On eight disjoint sets of 8 exposures of the
//! paper's field case the mean largest |ΔCV| went 5.49 → 5.33 points and
//! the error common to the sets (its RMS over the widths) 1.39 → 1.12
//! (seed 7: 3.92 → 3.87 and 0.95 → 1.05; 650 rpm: 6.01 → 5.83 and
//! 1.09 → 0.98).
//!
//! Why trimmed: a line in the crowded middle of the flow is now and then
//! two coincident streaks fitted as one, twice as bright, and
//! a line clipped by the ring's edge or a gap is dimmer. Any statistic
//! that is the same function of the brightness distribution in every bin
//! keeps the shares unbiased (the shares are ratios), so trimming costs
//! nothing where the granules' sizes do not vary with the vane angle.
//! Why a line and not the pool's mean: at the flow sector's edges the pool
//! is one-sided (no lines beyond the flow) while the brightness halves
//! over 20° there, so a mean borrows the middle's brightness and the
//! edge's share falls (to 0.6–0.85 of the ring's own count at 145–155° on
//! the paper's field case); a line through the pool follows a gradient to
//! first order, and in a symmetric pool on a straight gradient it is the
//! mean.
//!
//! The light here is taken over the background *between* the streaks (the
//! mode of each sector's pixels, [`between_streaks`]), not the plain
//! light's clipped mean: in the crowded middle of the flow most pixels of
//! a sector are on a streak's tail, the clipped mean rises with them and
//! the light of the densest bins fell by up to half (on the paper's field
//! case, 64 exposures: 0.5–0.8 of their true share with the clipped mean,
//! 0.85–1.2 with a low quantile).
//!
//! Why `ok` lines, the mode and a short pool together (docs/model.md §16,
//! 2026-12-24): each undoes a bias that the others had been offsetting.
//! In a crowd a line with at most one neighbour is often a blend; over
//! 128 exposures of the paper's field case rendered without noise or haze
//! such lines read 1.4–1.7 times as bright in the middle of the flow as
//! the lines of the same case at a twentieth of its flow, 1.0 at the
//! fan's edges, which lifted the edges' shares by 10–20 %; its `ok` lines
//! (the profile's blend flags passed) read 0.88–1.24 times, with no trend.
//! The quantile background took as much from the edges' light. And the
//! spotlights give the brightness a peak of ±10 % over 10–15° that a line
//! through ±30° flattens.

use model::camera::IdealPixel;
use model::frame::DiscFrame;
use model::rig::Rig;
use nalgebra::{Point2, Vector2};
use rayon::prelude::*;

use super::{bin_count, crossings};
use crate::gray::GrayImage;
use crate::output::{Quality, Trajectory};
use crate::stages::crowding::to_segment;

/// A bin's streak brightness is fitted over the lines within
/// this many bins of it (±15° at 5° bins): a bin holds a handful of them
/// per exposure, and the brightness varies smoothly with the vane angle,
/// but not linearly over ±30° (the spotlights' peak at 200–215° on the
/// paper's field case, which ±30° flattened into a 7–13 % excess of its
/// shares; see the module's notes).
pub const POOL_BINS: usize = 3;
/// A pool with fewer than [`MIN_POOLED_LINES`] lines widens, one bin each
/// side at a time, up to this many bins (±30°): the fan's outer bins in a
/// few exposures hold a line or none, and a bin with no brightness loses
/// its light from the flow.
pub const MAX_POOL_BINS: usize = 6;
/// Fewest lines with a brightness in the pool for a bin to hold an estimate.
pub const MIN_POOLED_LINES: usize = 3;
/// Share of a bin's lines left out at each end (the brightest,
/// the dimmest) of its brightness mean.
pub const TRIM_SHARE: f64 = 0.1;
/// The fitted brightness is kept within this factor of the pool's
/// weighted mean (a guard on the line's extrapolation at a pool's edge).
pub const MAX_FIT_FACTOR: f64 = 2.0;
/// The smallest factor the second-order correction of a share takes
/// (1 − var B̂ / B̂², see the module's notes): past it the expansion is no
/// longer small and the correction no longer meaningful.
pub const MIN_RATIO_CORRECTION: f64 = 0.5;

/// A line's cross-profile: a Gaussian ridge on a constant fitted over
/// ±[`PROFILE_HALF_PX`] (the profile stage's ridge fit), sampled every
/// [`CROSS_STEP_PX`]; steps every [`ALONG_STEP_PX`] along the line, the
/// ends ([`END_PX`]) and the ring's edges ([`EDGE_PX`]) left out.
const PROFILE_HALF_PX: f64 = 4.0;
const CROSS_STEP_PX: f64 = 0.5;
const ALONG_STEP_PX: f64 = 2.0;
const END_PX: f64 = 8.0;
const EDGE_PX: f64 = 5.0;
/// A cut whose fitted ridge is centred further than this from the line is
/// another streak's (or none): left out.
const MAX_CENTRE_OFFSET_PX: f64 = 1.5;
/// The ridge fit's start width, pixels (the rendered KCl streaks' σ is
/// about 1.05 px, the flat disc's spheres' 1.65).
const START_SIGMA_PX: f64 = 1.0;
/// A line gives a brightness when at most this many other lines share its
/// strip. Why one: the isolated lines alone are too few in the crowded
/// bins (at the paper's density about a third of the lines), and the lines
/// in a crowd more often carry a coincident streak's light; with one
/// neighbour allowed the paper's field case gave, over eight disjoint sets
/// of 8 exposures, 4.82 / 3.98 / 4.35 points on three cases against every
/// line's 5.41 / 4.03 / 4.72, and at 128 exposures 1.73 / 1.08 / 1.10
/// against 1.47 / 1.98 / 1.71 (docs/model.md §16).
pub const MAX_OVERLAP: usize = 1;
/// Fewest steps, and shortest line, for a brightness.
const MIN_STEPS: usize = 5;
const MIN_LENGTH_PX: f64 = 20.0;

/// Samples on each side of a cut's centre.
pub const CUT_HALF: usize = (PROFILE_HALF_PX / CROSS_STEP_PX) as usize;

/// The light of one cut across a line (`2 CUT_HALF + 1` values, one every
/// [`CROSS_STEP_PX`], the line at the middle): a · σ · √(2π) of the
/// Gaussian ridge fitted on a constant, in image values × pixels; `None`
/// when the fit fails or its centre is more than [`MAX_CENTRE_OFFSET_PX`]
/// off the line. Why a fit and not the integral above the lower of the
/// two sides' medians: in a crowd those sides often lie on other streaks'
/// flanks, and the integral then read a fraction of the line's light or
/// less than none (on the paper's field case, 64 exposures, the tenth
/// percentile of the isolated lines' brightness was 0.15 of their median,
/// against 0.41 with the fit, and 5 % were negative). A neighbour's flank
/// inside the cut still biases the fit (low, by lifting the constant), as
/// it biased the integral (high).
pub fn cut_light(cut: &[f64]) -> Option<f64> {
    let c = CUT_HALF as f64;
    let f = crate::stages::profile::fit_ridge_unit(-c, cut, 0.0, START_SIGMA_PX / CROSS_STEP_PX)?;
    (f.centre.abs() * CROSS_STEP_PX <= MAX_CENTRE_OFFSET_PX)
        .then(|| f.amplitude * f.width * std::f64::consts::TAU.sqrt() * CROSS_STEP_PX)
}

/// Per sector of frame polar angle (its values ascending), the background
/// between the streaks: the mode of the sector's values ([`background_mode`]),
/// 0 for an empty sector.
///
/// Why the mode and not the crossing estimator's low quantile plus the
/// quantile of pure noise: that needs the noise of the sector, and the
/// image's one noise figure (`pixel_noise`) is its brighter parts' (shot
/// noise grows with the signal): on the paper's field case it is 1.05
/// levels where the dark ground between the streaks has 0.6, and the
/// quantile's level stood 0.7–1 level above the ground's mean, which over
/// a sparse bin's thousands of pixels took 20–35 % of its light (the
/// fan's edges); where the streaks crowd, the tenth of a sector's pixels
/// already lies on their tails and the quantile rose with them (1–2
/// levels). The background's pixels are the one narrow peak of a sector's
/// values (the streaks' are spread over tens to hundreds of levels), so
/// its mode is their level whatever the noise and the crowding: on the
/// flow-free sectors within 0.05 level of their clipped mean, and on the
/// same case rendered without noise or haze, where the level is known
/// (0 against the reference), the shares came out as with the true level.
pub(super) fn between_streaks(sectors: &[Vec<f32>], noise: f64) -> Vec<f64> {
    sectors
        .iter()
        .map(|v| {
            if v.is_empty() {
                return 0.0;
            }
            let sorted: Vec<f64> = v.iter().map(|&x| x as f64).collect();
            background_mode(&sorted, noise)
        })
        .collect()
}

/// Largest histogram of [`background_mode`], bins.
const MODE_MAX_BINS: f64 = 4096.0;

/// The mode of `sorted` (ascending, not empty) whose noise has standard
/// deviation about `noise`: the peak of their density smoothed by a
/// Gaussian of half the noise, located to a fraction of a bin by a
/// parabola through the highest bin and its neighbours, searched below the
/// median plus three noise deviations (the background is the lowest of
/// the values, and below the median while it holds less than half).
///
/// Quantised values (whole levels, or quarter-levels against the mean of
/// four reference frames) would make the density a comb; each value is
/// spread over its level's width by a fixed dither (the golden-ratio
/// sequence in rank order, zero mean, variance 1/12, which goes into the
/// noise), so the result is the same on every run.
pub fn background_mode(sorted: &[f64], noise: f64) -> f64 {
    let mut d: Vec<f64> = sorted
        .iter()
        .enumerate()
        .map(|(i, x)| x + ((i as f64 * 0.618_033_988_749_895).fract() - 0.5))
        .collect();
    // The histogram needs only the least value and the median, not an order.
    let least = d.iter().copied().fold(f64::INFINITY, f64::min);
    let mid = d.len() / 2;
    let median = *d.select_nth_unstable_by(mid, f64::total_cmp).1;
    let s0 = (noise * noise + 1.0 / 12.0).sqrt();
    let lo = least - 3.0 * s0;
    let hi = median + 3.0 * s0;
    let h = (s0 / 4.0).max((hi - lo) / MODE_MAX_BINS);
    let nb = ((hi - lo) / h).ceil().max(3.0) as usize;
    let mut hist = vec![0.0; nb];
    for x in d.iter().filter(|x| **x < hi) {
        hist[(((x - lo) / h) as usize).min(nb - 1)] += 1.0;
    }
    let sigma_bins = (0.5 * s0 / h).max(0.5);
    let half = (4.0 * sigma_bins).ceil() as i64;
    let kernel: Vec<f64> = (-half..=half)
        .map(|j| (-0.5 * (j as f64 / sigma_bins).powi(2)).exp())
        .collect();
    let smooth: Vec<f64> = (0..nb as i64)
        .map(|i| {
            (-half..=half)
                .filter(|j| (0..nb as i64).contains(&(i + j)))
                .map(|j| hist[(i + j) as usize] * kernel[(j + half) as usize])
                .sum()
        })
        .collect();
    let best = (1..nb - 1).fold(1, |b, i| if smooth[i] > smooth[b] { i } else { b });
    let (a, b, c) = (smooth[best - 1], smooth[best], smooth[best + 1]);
    let curvature = a - 2.0 * b + c;
    let offset = if curvature < 0.0 {
        0.5 * (a - c) / curvature
    } else {
        0.0
    };
    lo + (best as f64 + 0.5 + offset) * h
}

/// The brightness of one line, or `None` for a short one or one with too
/// few steps inside the ring and the image with a light: the median over
/// its steps of their [`cut_light`] (image values × ideal pixels) times
/// the lens's raw area per ideal area there, times its horizontal speed.
///
/// Why the area: a granule's light is the same wherever the lens puts
/// it, while a cut integrates raw pixel values over ideal pixels, so where
/// a barrel lens squeezes the image onto fewer raw pixels the cut reads
/// that much too bright. The bin's light, a plain sum of raw pixels, does
/// not, so the shares came out in proportion to the area ratio: on the
/// paper's field case 0.90 at the fan's near edge (145°) against 0.99 at
/// 210°, the near edge's shares read 3–6 % low by it alone.
pub(super) fn line_brightness(
    image: &GrayImage,
    rig: &Rig,
    frame: &DiscFrame,
    t: &Trajectory,
) -> Option<f64> {
    let lens = rig.lens();
    let (r0, r1) = rig.ring_px();
    let [a, b] = t.segment_ideal_px;
    let a = Point2::new(a[0], a[1]);
    let d = Vector2::new(b[0], b[1]) - a.coords;
    let len = d.norm();
    if len.is_nan() || len < MIN_LENGTH_PX {
        return None;
    }
    let (u, n) = (d / len, Vector2::new(-d.y, d.x) / len);
    let side = CUT_HALF as i64;
    let mut integrals = Vec::new();
    let mut s = END_PX;
    while s <= len - END_PX {
        let p = a + u * s;
        s += ALONG_STEP_PX;
        let r = frame.from_ideal(IdealPixel(p)).0.coords.norm();
        if r < r0 + EDGE_PX || r > r1 - EDGE_PX {
            continue;
        }
        let value = |k: i64| {
            let raw = lens.raw_from_ideal(IdealPixel(p + n * (k as f64 * CROSS_STEP_PX)));
            crossings::bilinear(image, raw.0.x, raw.0.y)
        };
        let cut: Option<Vec<f64>> = (-side..=side).map(value).collect();
        if let Some(light) = cut.as_deref().and_then(cut_light) {
            integrals.push(light * lens.raw_area_per_ideal(IdealPixel(p)));
        }
    }
    if integrals.len() < MIN_STEPS {
        return None;
    }
    let mid = integrals.len() / 2;
    let (_, m, _) = integrals.select_nth_unstable_by(mid, f64::total_cmp);
    Some(*m * t.v_h())
}

/// Per bin, the brightness of each `ok` line that has one and shares its
/// strip with at most [`MAX_OVERLAP`] others, ascending (an ambiguous line
/// may be a blend, and blends made the crowded bins' brightness up to 1.7
/// times a streak's: see the module's notes). An exposure with fewer than
/// [`MIN_POOLED_LINES`] such `ok` lines gives every such line's instead:
/// where the profile cannot judge a line (a low-resolution image flags
/// nearly all of them ambiguous: at 320 px square, the paper's case has
/// none `ok`) a blend's brightness is better than no flow. Not only the isolated
/// lines (no other line in the strip): the crowded bins hold few of them,
/// so theirs was the noisiest brightness, and with the fitted cut a
/// crowded line's no longer reads its neighbours' flanks as its baseline.
/// Isolated lines alone, with the fit, did worse on the paper's field case
/// at 8 and 64 exposures (64: 2.78 against 2.31 points), every line worse
/// at 128 on two cases of three (docs/model.md §16).
pub(super) fn bin_brightness(
    image: &GrayImage,
    rig: &Rig,
    frame: &DiscFrame,
    trajectories: &[Trajectory],
    bin_deg: f64,
) -> Vec<Vec<f64>> {
    let n = bin_count(bin_deg);
    let bin_of = |t: &Trajectory| super::bin_of_deg(t.theta_vane_deg, bin_deg, n);
    // The lines' fits in parallel, gathered in the lines' order (each
    // bin's values are sorted after: the same whatever the threads).
    // The ambiguous lines are fitted only when the ok ones are too few.
    let fit = |ok: bool| -> Vec<(usize, f64)> {
        trajectories
            .par_iter()
            .enumerate()
            .filter(|&(i, t)| {
                t.overlap <= MAX_OVERLAP
                    && (t.quality == Quality::Ok) == ok
                    && !alongside(trajectories, i)
            })
            .map(|(_, t)| t)
            .filter_map(|t| Some((bin_of(t), line_brightness(image, rig, frame, t)?)))
            .collect()
    };
    let mut each = fit(true);
    if each.len() < MIN_POOLED_LINES {
        each.extend(fit(false));
    }
    let mut out = vec![Vec::new(); n];
    for (bin, b) in each {
        out[bin].push(b);
    }
    for v in &mut out {
        v.sort_by(f64::total_cmp);
    }
    out
}

/// Is another line within a cut's half width ([`PROFILE_HALF_PX`]) of
/// line `i`'s middle? Then the cut across it holds both ridges and its
/// fitted light is theirs together: two twins (the two streaks one ridge
/// held, `stages::twin`) each read as about their sum. On eight disjoint
/// sets of 8 exposures of the paper's field case with 4 reference frames
/// the largest |ΔCV| with the twins went 7.02 → 6.65 points on average with
/// this, and at 1024 exposures 1.32 → 1.21 (README, "Twins inside one
/// ridge").
fn alongside(trajectories: &[Trajectory], i: usize) -> bool {
    let [a, b] = trajectories[i].segment_ideal_px;
    let mid = [0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1])];
    trajectories.iter().enumerate().any(|(j, o)| {
        let [p, q] = o.segment_ideal_px;
        j != i && to_segment(mid, p, q) <= PROFILE_HALF_PX
    })
}

/// The mean of `sorted` (ascending) without its lowest and highest
/// [`TRIM_SHARE`]: ⌊n · TRIM_SHARE⌋ values off each end.
pub fn trimmed_mean(sorted: &[f64]) -> Option<f64> {
    let kept = trimmed(sorted);
    (!kept.is_empty()).then(|| kept.iter().sum::<f64>() / kept.len() as f64)
}

/// The values of `sorted` (ascending) [`trimmed_mean`] keeps.
fn trimmed(sorted: &[f64]) -> &[f64] {
    let cut = (sorted.len() as f64 * TRIM_SHARE) as usize;
    &sorted[cut..sorted.len() - cut]
}

/// The sum of squares behind the variance of [`trimmed_mean`] of `sorted`
/// (ascending), Tukey and McLaughlin's: the values winsorized (the ones
/// trimmed off each end set to the nearest kept one) about their mean,
/// over (1 − 2γ)², γ the share trimmed off each end; over n − 1 it is n
/// times the trimmed mean's variance. A blend the trim drops does not
/// widen it; with nothing trimmed it is the plain sum of squares.
pub fn trimmed_mean_spread(sorted: &[f64]) -> f64 {
    let n = sorted.len();
    if n == 0 {
        return 0.0;
    }
    let cut = (n as f64 * TRIM_SHARE) as usize;
    let (lo, hi) = (sorted[cut], sorted[n - 1 - cut]);
    let mean = sorted.iter().map(|z| z.clamp(lo, hi)).sum::<f64>() / n as f64;
    let kept = 1.0 - 2.0 * cut as f64 / n as f64;
    sorted
        .iter()
        .map(|z| (z.clamp(lo, hi) - mean).powi(2))
        .sum::<f64>()
        / (kept * kept)
}

/// The brightness of bin `b` of `values` (each bin's lines'
/// brightness, ascending; around the circle): a straight line in the bin
/// offset fitted by least squares through the trimmed means
/// ([`trimmed_mean`]) of the bins within `k` of it, each weighted by its
/// lines, taken at offset 0 and kept within [`MAX_FIT_FACTOR`] of the
/// pool's weighted mean; that mean when the pool's lines sit in one bin.
/// `None` with fewer than [`MIN_POOLED_LINES`] lines in the pool.
pub fn pooled_brightness(values: &[&[f64]], b: usize, k: usize) -> Option<f64> {
    let n = values.len();
    let (mut sw, mut sx, mut sy, mut sxx, mut sxy) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for d in 0..=2 * k {
        let v = values[(b + n + d - k) % n];
        let Some(y) = trimmed_mean(v) else { continue };
        let (w, x) = (v.len() as f64, d as f64 - k as f64);
        sw += w;
        sx += w * x;
        sy += w * y;
        sxx += w * x * x;
        sxy += w * x * y;
    }
    if sw < MIN_POOLED_LINES as f64 {
        return None;
    }
    let mean = sy / sw;
    let det = sw * sxx - sx * sx;
    // One bin (det = 0), or all but rounding in one: the mean. So too for
    // a pool whose mean is not positive (noise-level lines): no bound
    // keeps a line within a factor of it, and no share comes of it.
    if det <= 1e-9 * sw * sw || mean.is_nan() || mean <= 0.0 {
        return Some(mean);
    }
    let at_zero = (sxx * sy - sx * sxy) / det;
    Some(at_zero.clamp(mean / MAX_FIT_FACTOR, mean * MAX_FIT_FACTOR))
}

/// The variance of [`pooled_brightness`]'s estimate for bin `b` (the same
/// pool and weights): s² · Σwx² / (Σw Σwx² − (Σwx)²), the intercept's
/// variance of the weighted line, with s² the lines' variance as each
/// bin's trimmed mean sees it ([`trimmed_mean_spread`]) pooled over the
/// bins (s² / Σw when the pool's lines sit in one bin); 0 when no bin
/// holds two lines.
pub fn pooled_variance(values: &[&[f64]], b: usize, k: usize) -> f64 {
    let n = values.len();
    let (mut sw, mut sx, mut sxx, mut ss, mut dof) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for d in 0..=2 * k {
        let v = values[(b + n + d - k) % n];
        if v.is_empty() {
            continue;
        }
        let (w, x) = (v.len() as f64, d as f64 - k as f64);
        sw += w;
        sx += w * x;
        sxx += w * x * x;
        ss += trimmed_mean_spread(v);
        dof += w - 1.0;
    }
    if dof <= 0.0 {
        return 0.0;
    }
    let s2 = ss / dof;
    let det = sw * sxx - sx * sx;
    if det <= 1e-9 * sw * sw {
        return s2 / sw;
    }
    s2 * sxx / det
}

/// The factor that undoes the inflation of light / B̂ by B̂'s noise to
/// second order: 1 − var / B̂², kept within [[`MIN_RATIO_CORRECTION`], 1].
pub fn ratio_correction(brightness: f64, variance: f64) -> f64 {
    (1.0 - variance / (brightness * brightness)).clamp(MIN_RATIO_CORRECTION, 1.0)
}

/// The half-width of bin `b`'s pool: [`POOL_BINS`], or up to
/// [`MAX_POOL_BINS`] until it holds [`MIN_POOLED_LINES`] lines; fewer for
/// a short table, so that no bin is twice in its own pool.
pub fn pool_width(values: &[&[f64]], b: usize) -> usize {
    let n = values.len();
    let most = MAX_POOL_BINS.min(n.saturating_sub(1) / 2);
    let lines =
        |k: usize| -> usize { (0..=2 * k).map(|d| values[(b + n + d - k) % n].len()).sum() };
    (POOL_BINS.min(most)..=most)
        .find(|&k| lines(k) >= MIN_POOLED_LINES)
        .unwrap_or(most)
}

/// Each bin's share of the streaks: its streak light over its brightness
/// ([`pooled_brightness`] within [`pool_width`]) times [`ratio_correction`], 0
/// without a brightness or without light; normalised. Per bin: its light
/// and its lines' brightness (ascending).
pub fn shares(bins: &[(f64, &[f64])]) -> Vec<f64> {
    let n = bins.len();
    let values: Vec<&[f64]> = bins.iter().map(|b| b.1).collect();
    super::shares_of(
        (0..n)
            .map(|b| {
                let light = bins[b].0;
                if light <= 0.0 {
                    return 0.0;
                }
                let k = pool_width(&values, b);
                match pooled_brightness(&values, b, k) {
                    Some(m) if m > 0.0 => {
                        light / m * ratio_correction(m, pooled_variance(&values, b, k))
                    }
                    _ => 0.0,
                }
            })
            .collect(),
    )
}
