//! The sub-pixel profile fit along a streak (docs/model.md §18): the
//! refined line re-measured from the grey levels themselves.
//!
//! The ridge pixels the refinement fits carry a three-point parabola's
//! sub-pixel offset of the filter response, which is biased by the pixel
//! phase and uses little of the streak's light. Here, seeded by the refined
//! line, the streak is cut into slices across it, one per pixel column (or
//! row, for a streak steeper than 45° in the image), each of
//! `2 HALF_WIDTH_PX + 1` raw pixels; in each, a Gaussian ridge
//! `b + a exp(−(x − c)² / 2 s²)` is fitted to the pixel values
//! ([`fit_ridge_unit`], Newton / Levenberg–Marquardt), giving its centre c and the
//! centre's variance from the fit's covariance and the line's pooled noise.
//! Slices where another streak crosses are skipped: their fit is bad (a
//! second ridge in the window), its width or amplitude is off the streak's
//! median, or its centre is off the line fitted to the others. The line is
//! then the weighted principal axis ([`principal_axis`], the refinement's
//! own fit) of the slice centres, weighted by their precision.
//!
//! A line with exactly one other line within [`PARTNER_RADIUS_PX`] (its
//! partner: two granules thrown side by side) has the partner's ridge
//! fitted with it ([`fit_ridge_pair`]) in the slices the partner's flank
//! reaches into, which a lone Gaussian would lean toward. With more
//! neighbours the streaks no line stands for make the pair a worse model
//! than the lone ridge, and the slices stay lone.
//!
//! The neighbours are the lines' segments over their member pixels. A
//! line whose profile fails then is profiled once more beside the λ
//! ranges the others' profiles accepted: a line whose members run on into
//! a streak it meets end to end covers that streak's slices with its
//! segment, though its own slices there were rejected.
//!
//! [`profile_line_full`] does one line and returns a [`Profiled`]: the new
//! line with the slice centres (which the ballistic correction samples)
//! and each centre's slice amplitude and width (which the split of blends,
//! `stages::split`, reads); [`profile_lines_full`] does them all
//! ([`ProfiledLines`]). `profile_line` and `profile_lines`, the same
//! without the slices, serve the tests.

use nalgebra::Point2;
use rayon::prelude::*;

use model::camera::{IdealPixel, Lens, RawPixel};
use model::frame::{DiscFrame, DiscPoint, Line};

use super::crowding::{Neighbours, Segment, neighbour_indices_among, neighbours_among, segments};
use super::extract::{FittedLine, Refinement, principal_axis};
use super::rectify::Plane;
use super::{FramePoint, PolarLine};
use crate::gray::GrayImage;

mod ridge;
#[cfg(test)]
pub use ridge::fit_ridge;
pub use ridge::{RidgeFit, fit_ridge_pair, fit_ridge_unit};

/// Half-width of a slice, pixels: ±4 px covers ±3σ of the rendered
/// streaks (σ ≈ 1.1–1.4 px) and little of a neighbour.
pub const HALF_WIDTH_PX: i64 = 4;

/// Samples in a slice.
const SLICE_LEN: usize = 2 * HALF_WIDTH_PX as usize + 1;

/// Fewest accepted slices for a profiled line (else the line is kept).
pub const MIN_SLICES: usize = 20;

/// Slices this close (in λ) to either end of the members' range are left
/// out: a streak's end is a round cap, whose profile along an oblique
/// slice is lopsided (the window's reach along the line plus 3σ).
pub const END_TRIM_PX: f64 = 7.0;

/// A slice's centre may move this far from the seed line, pixels.
const MAX_SHIFT_PX: f64 = 1.5;

/// Accepted widths and amplitudes, as factors of the line's medians.
const WIDTH_RANGE: (f64, f64) = (0.6, 1.6);
const AMPLITUDE_RANGE: (f64, f64) = (0.4, 2.5);

/// A slice is a bad fit (a second ridge, a crossing) when its residual
/// variance passes this many times the line's pooled one.
const BAD_FIT_FACTOR: f64 = 6.0;

/// The smallest noise level assumed, as a fraction of the ridge amplitude.
pub(crate) const NOISE_FLOOR: f64 = 1e-4;

/// A centre is an outlier of the refit line beyond this many of its own
/// standard deviations (and `MIN_OUTLIER_PX`).
const OUTLIER_SD: f64 = 4.0;
const MIN_OUTLIER_PX: f64 = 0.25;

/// One slice's fit with where it lies.
#[derive(Debug, Clone, Copy)]
struct Slice {
    /// The centre in the frame.
    pos: DiscPoint,
    fit: RidgeFit,
}

/// The image's value at a raw pixel, `None` outside.
pub(crate) fn pixel(image: &GrayImage, u: i64, v: i64) -> Option<f64> {
    let (w, h) = (image.width as i64, image.height as i64);
    (u >= 0 && v >= 0 && u < w && v < h).then(|| image.data[(v * w + u) as usize] as f64)
}

/// The measurement plane's pixels and the raw image's: through the lens
/// and, for a camera with a pose, the rectification (docs/model.md §15), so
/// the slices are cut across the streak where the sensor recorded it.
#[derive(Debug, Clone, Copy)]
pub struct PlanePixels {
    pub lens: Lens,
    pub plane: Plane,
}

impl PlanePixels {
    /// A plane point's raw pixel.
    pub(crate) fn raw(&self, q: IdealPixel) -> RawPixel {
        self.lens.raw_from_ideal(self.plane.ideal_point(q))
    }

    /// A raw pixel's plane point.
    pub(crate) fn plane(&self, r: RawPixel) -> IdealPixel {
        self.plane.plane_point(self.lens.ideal_from_raw(r))
    }
}

/// The slices across `line` from λ = `lam_min` to `lam_max`: one per raw
/// column (or row) the seed line crosses, each fitted, but for those whose
/// seed lies so near another line (`others`) that the fitted centre,
/// which moves at most [`MAX_SHIFT_PX`] raw pixels from it, cannot be
/// clear of it: [`profile_line`] would drop them, and a crowded slice is
/// where the fit takes longest (a second ridge in the window), so they are
/// not fitted. `others: None` fits every slice (the plain path, which
/// the tests hold this one to). `partner`, a neighbour's seed as a raw
/// polyline, is fitted with the slices its ridge reaches into
/// ([`fit_beside`]).
fn slices(
    image: &GrayImage,
    px: &PlanePixels,
    frame: &DiscFrame,
    line: &PolarLine,
    lam: (f64, f64),
    others: Option<&Neighbours>,
    partner: Option<&[Point2<f64>]>,
) -> Vec<Slice> {
    let track = SeedTrack::of(px, frame, line, lam);
    let (poly, by_column) = (&track.poly, track.by_column);
    let n = poly.len() - 1;
    let lam_at = |k: f64| lam.0 + (lam.1 - lam.0) * k / n as f64;
    let (a, b) = (poly[0], poly[n]);
    let (along, across) = axes(by_column);
    // The radius within which a seed's slice is left unfitted: the crowding
    // radius less the frame distance a shift of MAX_SHIFT_PX raw pixels
    // across can cover (the largest of the line's ends and middle, with 10 %
    // to spare for the lens's variation between them).
    let skip_radius = others.map(|o| {
        let step = |p: Point2<f64>| {
            let e = if by_column {
                Point2::new(p.x, p.y + 1.0)
            } else {
                Point2::new(p.x + 1.0, p.y)
            };
            let f = |q: Point2<f64>| frame.from_ideal(px.plane(RawPixel(q))).0;
            (f(e) - f(p)).norm()
        };
        let scale = [a, poly[n / 2], b]
            .into_iter()
            .map(step)
            .fold(0.0, f64::max);
        (o, o.radius_px - 1.1 * MAX_SHIFT_PX * scale)
    });
    let mut out = Vec::new();
    let mut ys = [0.0; SLICE_LEN];
    for SliceSeed { k, seed, at } in track.seeds() {
        let kf = k as f64;
        if let Some((o, r)) = skip_radius {
            let at = line.line.point_at(lam_at(at)).0;
            if r > 0.0 && o.within([at.x, at.y], r) {
                continue;
            }
        }
        let lone = lone_fit(image, by_column, k, seed, &mut ys);
        // Where the partner's ridge reaches into the window it is fitted
        // with the slice: its flank would pull a lone Gaussian toward it.
        let beside = partner
            .and_then(|poly| crossing(poly, kf, along, across))
            .filter(|c| (c - seed).abs() <= reach_px(lone.map_or(START_WIDTH_PX, |f| f.width)));
        let fit = match beside {
            Some(c) => fit_beside(image, by_column, k, seed, lone, c).or(lone),
            None => lone,
        };
        let Some(fit) = fit else {
            continue;
        };
        let c = if by_column {
            Point2::new(kf, fit.centre)
        } else {
            Point2::new(fit.centre, kf)
        };
        let pos = frame.from_ideal(px.plane(RawPixel(c)));
        out.push(Slice { pos, fit });
    }
    out
}

/// A seed line's image in the raw pixels: the polyline through its points
/// one frame pixel of λ apart, and the axis its slices are cut along.
pub(crate) struct SeedTrack {
    pub poly: Vec<Point2<f64>>,
    /// Slices by column (a streak flatter than 45° in the raw image), else
    /// by row: the axis the streak runs less along.
    pub by_column: bool,
}

impl SeedTrack {
    pub(crate) fn of(
        px: &PlanePixels,
        frame: &DiscFrame,
        line: &PolarLine,
        lam: (f64, f64),
    ) -> Self {
        let raw = |l: f64| px.raw(frame.to_ideal(line.line.point_at(l))).0;
        let n = ((lam.1 - lam.0).ceil() as usize).max(1);
        let lam_at = |k: f64| lam.0 + (lam.1 - lam.0) * k / n as f64;
        let poly: Vec<Point2<f64>> = (0..=n).map(|k| raw(lam_at(k as f64))).collect();
        let (a, b) = (poly[0], poly[n]);
        let by_column = (b.x - a.x).abs() >= (b.y - a.y).abs();
        SeedTrack { poly, by_column }
    }

    /// The first and last raw slice the polyline spans.
    pub(crate) fn slice_range(&self) -> (i64, i64) {
        let (along, _) = axes(self.by_column);
        let (a, b) = (along(self.poly[0]), along(self.poly[self.poly.len() - 1]));
        (a.min(b).ceil() as i64, a.max(b).floor() as i64)
    }

    /// Where the seed crosses each slice it spans, in the polyline's
    /// order, so that the segment index only advances (one pass over the
    /// polyline for all the slices; the image of a line is monotone along
    /// the slicing axis for a streak flatter than the slice's normal).
    pub(crate) fn seeds(&self) -> Vec<SliceSeed> {
        let poly = &self.poly;
        let n = poly.len() - 1;
        let (along, across) = axes(self.by_column);
        let sign = if along(poly[n]) >= along(poly[0]) {
            1.0
        } else {
            -1.0
        };
        let (lo, hi) = self.slice_range();
        let order: Box<dyn Iterator<Item = i64>> = if sign > 0.0 {
            Box::new(lo..=hi)
        } else {
            Box::new((lo..=hi).rev())
        };
        let mut seg = 0usize;
        order
            .map(|k| {
                let kf = k as f64;
                while seg + 1 < n && sign * (along(poly[seg + 1]) - kf) < 0.0 {
                    seg += 1;
                }
                let (p, q) = (poly[seg], poly[seg + 1]);
                let span = along(q) - along(p);
                let t = if span != 0.0 {
                    ((kf - along(p)) / span).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                SliceSeed {
                    k,
                    seed: across(p) + t * (across(q) - across(p)),
                    at: seg as f64 + t,
                }
            })
            .collect()
    }
}

/// Where a seed crosses raw slice `k`: its across-coordinate there and
/// its place on the polyline (points from the first, fractional).
#[derive(Debug, Clone, Copy)]
pub(crate) struct SliceSeed {
    pub k: i64,
    pub seed: f64,
    pub at: f64,
}

/// A raw point's coordinate along a slicing axis.
type Axis = fn(Point2<f64>) -> f64;

/// `(along, across)` for slices by column or by row: `along(p)` is the
/// slice index axis, `across(p)` the sample axis.
fn axes(by_column: bool) -> (Axis, Axis) {
    if by_column {
        (|p: Point2<f64>| p.x, |p: Point2<f64>| p.y)
    } else {
        (|p: Point2<f64>| p.y, |p: Point2<f64>| p.x)
    }
}

/// Sample `o` of slice `k`: the raw pixel at column `k`, row `o` for a
/// slice by column, else at row `k`, column `o`; `None` outside.
pub(crate) fn slice_pixel(image: &GrayImage, by_column: bool, k: i64, o: i64) -> Option<f64> {
    if by_column {
        pixel(image, k, o)
    } else {
        pixel(image, o, k)
    }
}

/// The lone Gaussian of slice `k` about `seed` ([`HALF_WIDTH_PX`] either
/// side, into `ys`), `None` when the window leaves the image, the fit
/// fails or its centre moves more than [`MAX_SHIFT_PX`].
fn lone_fit(
    image: &GrayImage,
    by_column: bool,
    k: i64,
    seed: f64,
    ys: &mut [f64; SLICE_LEN],
) -> Option<RidgeFit> {
    let x0 = seed.round() as i64 - HALF_WIDTH_PX;
    for (o, y) in ys.iter_mut().enumerate() {
        *y = slice_pixel(image, by_column, k, x0 + o as i64)?;
    }
    // From the reference's start: a start from the neighbouring slice's
    // fit saves two iterations but carries that slice's offset into
    // crowded ones (concave × 1: strict bias −0.0067° against −0.0007°).
    let fit = fit_ridge_unit(x0 as f64, ys, seed, START_WIDTH_PX)?;
    ((fit.centre - seed).abs() <= MAX_SHIFT_PX).then_some(fit)
}

/// The start width of every slice's fit, raw pixels.
pub(crate) const START_WIDTH_PX: f64 = 1.2;

/// A neighbour at most this far from a line (frame pixels) may be its
/// partner ([`profile_lines_full`]).
pub const PARTNER_RADIUS_PX: f64 = 10.0;

/// How far from the seed a neighbour's ridge of about the streak's width
/// `s` still lifts the window's far end: past its [`HALF_WIDTH_PX`] by
/// 2.5 s, where a Gaussian is 4 % of its peak (σ ≈ 1.1 px on the concave
/// disc's KCl: 6.8 px; 1.7 px on the flat disc's spheres: 8.3 px).
fn reach_px(s: f64) -> f64 {
    (HALF_WIDTH_PX as f64 + 2.5 * s).min(PARTNER_RADIUS_PX)
}

/// Where the polyline `poly` crosses slice `k`: its across-coordinate at
/// along-coordinate `k`, on the first of its segments that spans it.
fn crossing(poly: &[Point2<f64>], k: f64, along: Axis, across: Axis) -> Option<f64> {
    poly.windows(2).find_map(|w| {
        let (p, q) = (along(w[0]), along(w[1]));
        let spans = (p - k) * (q - k) <= 0.0 && p != q;
        spans.then(|| across(w[0]) + (k - p) / (q - p) * (across(w[1]) - across(w[0])))
    })
}

/// The partner's side of the window reaches this far past its seed:
/// its near flank and peak fix its ridge, and its far flank would bring
/// in whatever lies beyond.
const PARTNER_REACH_PX: f64 = 2.0;

/// Slice `k` at `seed` fitted with the partner's ridge at `beside`
/// ([`fit_ridge_pair`], from the lone fit's centre and width where there
/// is one) over the streak's ± [`HALF_WIDTH_PX`] and the partner's side
/// up to [`PARTNER_REACH_PX`] past it. The result is the streak's own
/// ridge, its residual scaled to a lone slice's degrees of freedom so
/// that [`profile_line`]'s pooled noise and bad-fit test read it as they
/// read the others. `None` when the window leaves the image, the fit
/// fails, or either ridge moves more than [`MAX_SHIFT_PX`] from its seed.
fn fit_beside(
    image: &GrayImage,
    by_column: bool,
    k: i64,
    seed: f64,
    lone: Option<RidgeFit>,
    beside: f64,
) -> Option<RidgeFit> {
    let half = HALF_WIDTH_PX as f64;
    let (lo, hi) = if beside < seed {
        ((beside - PARTNER_REACH_PX).min(seed - half), seed + half)
    } else {
        (seed - half, (beside + PARTNER_REACH_PX).max(seed + half))
    };
    let (lo, hi) = (lo.round() as i64, hi.round() as i64);
    let ys = (lo..=hi)
        .map(|o| slice_pixel(image, by_column, k, o))
        .collect::<Option<Vec<f64>>>()?;
    let (c0, s0) = lone.map_or((seed, START_WIDTH_PX), |f| (f.centre, f.width));
    let fit = fit_ridge_pair(lo as f64, &ys, [c0, beside], [s0, s0])?;
    let [own, other] = fit.ridges;
    if (own.centre - seed).abs() > MAX_SHIFT_PX || (other.centre - beside).abs() > MAX_SHIFT_PX {
        return None;
    }
    let lone_dof = (SLICE_LEN - 4) as f64;
    Some(RidgeFit {
        ssr: own.ssr * lone_dof / fit.dof as f64,
        ..own
    })
}

/// The weighted least-squares quadratic `y ≈ c₀ + c₁ x + c₂ x²` of the
/// points, `x` centred on its weighted mean for conditioning; the
/// coefficients are returned for the original `x`.
pub(crate) fn quadratic(xy: &[(f64, f64)], w: &[f64]) -> Option<[f64; 3]> {
    quadratic_fit(xy, w).map(|(q, _)| q)
}

/// [`quadratic`] and the variance factor of its `c₂`, the `(2, 2)` element
/// of the inverse normal matrix (the same in `x` as in `x` centred: `c₂`'s
/// variance is that times the points' variance for unit weights).
pub(crate) fn quadratic_fit(xy: &[(f64, f64)], w: &[f64]) -> Option<([f64; 3], f64)> {
    let sw: f64 = w.iter().sum();
    let m = xy.iter().zip(w).map(|((x, _), w)| w * x).sum::<f64>() / sw;
    let mut a = nalgebra::Matrix3::zeros();
    let mut b = nalgebra::Vector3::zeros();
    for ((x, y), w) in xy.iter().zip(w) {
        let t = x - m;
        let v = nalgebra::Vector3::new(1.0, t, t * t);
        a += *w * v * v.transpose();
        b += *w * *y * v;
    }
    let inv = a.try_inverse()?;
    let c = inv * b;
    // y = c0 + c1 (x − m) + c2 (x − m)².
    Some((
        [c[0] - c[1] * m + c[2] * m * m, c[1] - 2.0 * c[2] * m, c[2]],
        inv[(2, 2)],
    ))
}

/// The weighted residual sum `Σ w (y − q(x))²` of the points about their
/// [`quadratic`] q; `None` when it is degenerate.
pub(crate) fn quadratic_chi2(xy: &[(f64, f64)], w: &[f64]) -> Option<f64> {
    let q = quadratic(xy, w)?;
    Some(
        xy.iter()
            .zip(w)
            .map(|(&(x, e), w)| w * (e - (q[0] + q[1] * x + q[2] * x * x)).powi(2))
            .sum(),
    )
}

/// The upper median of a list (NaN when empty).
pub(crate) fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// What a line's slices say of its ridge beside its position.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RidgeShape {
    /// The median width σ of the slices' ridges, raw pixels along the
    /// slice.
    pub width_px: f64,
    /// The largest departure of the slices' amplitudes from a smooth
    /// brightness along the line ([`amplitude_step`]), as a fraction of
    /// their median.
    pub amplitude_step: f64,
    /// How much the slices' widths grow (or shrink) along the line, as a
    /// fraction of their median ([`width_trend`]).
    pub width_trend: f64,
    /// How much the slices' widths bend along the line (narrower or
    /// wider in its middle than at its ends), as a fraction of their
    /// median ([`width_bend`]).
    pub width_bend: f64,
    /// The other ridge fitted with this one in its slices, if any (a
    /// twin's, `stages::twin`): its pull on the centres is in their fit,
    /// so its pixels are no unmodelled neighbour in the line's strip
    /// ([`super::uncertainty::strip_occupancy`]).
    pub beside: Option<Line>,
}

/// Slices per window of [`amplitude_step`]: an eighth of the line's,
/// and at least this many.
pub const STEP_WINDOW_MIN: usize = 10;

/// How far the brightness along a line departs from a smooth one: the
/// amplitudes `(λ, a)` of its slices less their least-squares quadratic in
/// λ, averaged over windows of an eighth of the slices (at least
/// [`STEP_WINDOW_MIN`]); the largest |mean|, less [`NOISE_ALLOWANCE`]
/// standard deviations of a window's mean ([`successive_noise`] of the
/// residuals over √window; at least 0), over the median amplitude.
/// One streak's brightness varies smoothly along it (with its speed and
/// the lighting): 0.005–0.011 on the rendered streaks. A second streak
/// joining or leaving the ridge, as the next vane's nearly collinear one
/// does, steps it: 0.16–0.32 on the blends of a sparse flat-disc exposure
/// whose profile is otherwise as clean as one streak's. 0 for too few
/// slices or a degenerate fit.
pub fn amplitude_step(mut amps: Vec<(f64, f64)>) -> f64 {
    let n = amps.len();
    let win = (n / 8).max(STEP_WINDOW_MIN);
    if n < win + 3 {
        return 0.0;
    }
    amps.sort_by(|a, b| a.0.total_cmp(&b.0));
    let m = median(amps.iter().map(|x| x.1).collect());
    let Some(q) = quadratic(&amps, &vec![1.0; n]) else {
        return 0.0;
    };
    let r: Vec<f64> = amps
        .iter()
        .map(|(l, a)| a - (q[0] + q[1] * l + q[2] * l * l))
        .collect();
    let worst = r
        .windows(win)
        .map(|w| (w.iter().sum::<f64>() / win as f64).abs())
        .fold(0.0, f64::max);
    // Less what the slices' own noise puts into a window's mean.
    let allowance = NOISE_ALLOWANCE * successive_noise(&r) / (win as f64).sqrt();
    let step = (worst - allowance).max(0.0);
    if m > 0.0 && step.is_finite() {
        step / m
    } else {
        0.0
    }
}

/// How many standard deviations of their own noise [`amplitude_step`] and
/// [`width_trend`] give up: the largest of a line's ~8 windows' means
/// reaches about two of them by noise alone. Why: the slices' amplitudes
/// and widths of a faint streak are noisier, so a fixed fraction flagged
/// faint streaks as blends more often than bright ones; in a crowd under
/// the sensor's noise the `ok` lines were then the brighter granules
/// (diameter² × reflectance 1.05–1.12 of their bins' on the paper's field
/// case under even light, 0.97–1.06 at the fan's sparse edges, and flat
/// without noise), which biased the flow's streak-light shares.
pub const NOISE_ALLOWANCE: f64 = 3.0;

/// The noise standard deviation of a sequence's values from their
/// successive differences (1.4826 MAD of the differences over √2): smooth
/// trends cancel in a difference, and a step is one difference among many,
/// which the median ignores. 0 for fewer than three values.
pub fn successive_noise(values: &[f64]) -> f64 {
    if values.len() < 3 {
        return 0.0;
    }
    let d: Vec<f64> = values.windows(2).map(|w| w[1] - w[0]).collect();
    let centre = median(d.clone());
    1.4826 * median(d.iter().map(|x| (x - centre).abs()).collect()) / std::f64::consts::SQRT_2
}

/// How much the widths `(λ, s)` of a line's slices change along it: the
/// least-squares slope of s in λ times the λ range the slices span, over
/// their median width, moved towards 0 by [`NOISE_ALLOWANCE`] standard
/// errors of that slope (the widths' [`successive_noise`] in λ order).
/// One streak's width stays put (within ±0.02 on the rendered ones); two
/// streaks leaving one point nearly together, as the next vane's does
/// 18.75 ms later, diverge along the ring, and their sum's width grows with their separation (+0.096 for two spheres' streaks
/// 0.3° of θ_out apart, whose line is 0.149° off with a fit sd of
/// 0.002°), or shrinks where they converge. 0 for fewer than three slices.
pub fn width_trend(widths: &[(f64, f64)]) -> f64 {
    let n = widths.len();
    if n < 3 {
        return 0.0;
    }
    let (ml, mw) = widths.iter().fold((0.0, 0.0), |(a, b), &(l, w)| {
        (a + l / n as f64, b + w / n as f64)
    });
    let sxx: f64 = widths.iter().map(|&(l, _)| (l - ml).powi(2)).sum();
    let sxy: f64 = widths.iter().map(|&(l, w)| (l - ml) * (w - mw)).sum();
    let (lo, hi) = lambda_range(widths);
    let med = median(widths.iter().map(|&(_, w)| w).collect());
    let t = sxy / sxx * (hi - lo) / med;
    let se = noise_in_lambda_order(widths) / sxx.sqrt() * (hi - lo) / med;
    net_of_noise(t, se)
}

/// How much the widths `(λ, s)` of a line's slices bend along it: the
/// coefficient `c` of `s = a + b u + c u²` fitted by least squares
/// ([`quadratic_fit`]), `u` the slice's place in the λ range the slices
/// span mapped to [−1, 1], over their median width (the quadratic's ends
/// less its middle, as a fraction of the width), moved towards 0 by
/// [`NOISE_ALLOWANCE`] standard errors of `c` (the widths'
/// [`successive_noise`] in λ order). Two streaks crossing at a small
/// angle inside the line leave a single ridge narrowest where they cross
/// and wider towards both ends, a V that [`width_trend`]'s slope misses
/// when the crossing is near the middle (two KCl streaks of one vane
/// thrown 1.5° apart, crossing at 0.8° in mid-ring: widths 2.3 → 0.8 →
/// 1.6 px along the line, which was 0.88° off with a fit sd of 0.006°).
/// One streak's width stays put. 0 for fewer than four slices or a
/// degenerate spread.
pub fn width_bend(widths: &[(f64, f64)]) -> f64 {
    if widths.len() < 4 {
        return 0.0;
    }
    let (lo, hi) = lambda_range(widths);
    if hi <= lo {
        return 0.0;
    }
    let Some((q, var_c)) = quadratic_fit(widths, &vec![1.0; widths.len()]) else {
        return 0.0;
    };
    // The coefficient of u² is that of λ² times the half range squared.
    let h2 = (0.5 * (hi - lo)).powi(2);
    let med = median(widths.iter().map(|&(_, w)| w).collect());
    let bend = q[2] * h2 / med;
    let se = noise_in_lambda_order(widths) * var_c.max(0.0).sqrt() * h2 / med;
    net_of_noise(bend, se)
}

/// The smallest and largest λ of `(λ, y)` samples.
fn lambda_range(v: &[(f64, f64)]) -> (f64, f64) {
    span(v.iter().map(|x| x.0))
}

/// The smallest and largest of `xs` (∞ and −∞ when there are none).
pub(crate) fn span(xs: impl IntoIterator<Item = f64>) -> (f64, f64) {
    xs.into_iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), x| {
            (lo.min(x), hi.max(x))
        })
}

/// The [`successive_noise`] of the `y` of `(λ, y)` samples taken in λ
/// order.
fn noise_in_lambda_order(v: &[(f64, f64)]) -> f64 {
    let mut sorted = v.to_vec();
    sorted.sort_by(|a, b| a.0.total_cmp(&b.0));
    let y: Vec<f64> = sorted.iter().map(|x| x.1).collect();
    successive_noise(&y)
}

/// A flag statistic `t` moved towards 0 by [`NOISE_ALLOWANCE`] standard
/// errors `se` (0 when that crosses 0, or when either is not finite).
fn net_of_noise(t: f64, se: f64) -> f64 {
    let t = t.signum() * (t.abs() - NOISE_ALLOWANCE * se).max(0.0);
    if t.is_finite() { t } else { 0.0 }
}

/// [`profile_line_full`] without the centres' slices: the line, its
/// centres and its [`RidgeShape`] (for the tests).
#[cfg(test)]
pub fn profile_line(
    image: &GrayImage,
    px: &PlanePixels,
    frame: &DiscFrame,
    fitted: &FittedLine,
    others: &Neighbours,
    partner: Option<&Segment>,
) -> Option<(PolarLine, Vec<FramePoint>, RidgeShape)> {
    profile_line_full(image, px, frame, fitted, others, partner).map(|p| (p.line, p.pts, p.shape))
}

/// A profiled line: its line, its accepted slice centres, its
/// [`RidgeShape`] and each centre's slice (amplitude, width).
#[derive(Debug, Clone)]
pub struct Profiled {
    pub line: PolarLine,
    pub pts: Vec<FramePoint>,
    pub shape: RidgeShape,
    pub ridges: Vec<(f64, f64)>,
}

/// The profiled line of `fitted` ([`Profiled`]: its line, its accepted
/// slice centres, weighted by their precision, in the frame, its
/// [`RidgeShape`] and the centres' slices), or `None` when fewer than
/// [`MIN_SLICES`] remain. The slices near `others` are skipped;
/// `partner`, a neighbour's segment (in the frame), is fitted with the
/// slices its ridge reaches into.
pub fn profile_line_full(
    image: &GrayImage,
    px: &PlanePixels,
    frame: &DiscFrame,
    fitted: &FittedLine,
    others: &Neighbours,
    partner: Option<&Segment>,
) -> Option<Profiled> {
    let lam = (fitted.lam_min + END_TRIM_PX, fitted.lam_max - END_TRIM_PX);
    if lam.1 <= lam.0 {
        return None;
    }
    let track = partner.map(|s| raw_track(px, frame, s));
    let mut all = slices(
        image,
        px,
        frame,
        &fitted.line,
        lam,
        Some(others),
        track.as_deref(),
    );
    all.retain(|s| others.clear([s.pos.0.x, s.pos.0.y]));
    if all.len() < MIN_SLICES {
        return None;
    }
    let dof = (2 * HALF_WIDTH_PX + 1 - 4) as f64;
    let width = median(all.iter().map(|s| s.fit.width).collect());
    let amp = median(all.iter().map(|s| s.fit.amplitude).collect());
    // The pooled noise, floored for a noise-free image at 1e-4 of the
    // ridge (above f32's rounding of the grey levels).
    let noise_var =
        median(all.iter().map(|s| s.fit.ssr / dof).collect()).max((NOISE_FLOOR * amp).powi(2));
    if noise_var.is_nan() || noise_var <= 0.0 {
        return None;
    }
    let good = |s: &Slice| {
        let f = &s.fit;
        f.ssr / dof <= BAD_FIT_FACTOR * noise_var
            && (WIDTH_RANGE.0 * width..=WIDTH_RANGE.1 * width).contains(&f.width)
            && (AMPLITUDE_RANGE.0 * amp..=AMPLITUDE_RANGE.1 * amp).contains(&f.amplitude)
    };
    let along = |f: fn(&RidgeFit) -> f64| -> Vec<(f64, f64)> {
        all.iter()
            .filter(|s| good(s))
            .map(|s| (fitted.line.line.along(s.pos), f(&s.fit)))
            .collect()
    };
    let widths = along(|f| f.width);
    let shape = RidgeShape {
        width_px: width,
        amplitude_step: amplitude_step(along(|f| f.amplitude)),
        width_trend: width_trend(&widths),
        width_bend: width_bend(&widths),
        beside: None,
    };
    let (mut pts, mut ridges): (Vec<FramePoint>, Vec<(f64, f64)>) = all
        .iter()
        .filter(|s| good(s))
        .map(|s| {
            (
                FramePoint {
                    pos: s.pos,
                    w: 1.0 / (noise_var * s.fit.centre_var_unit),
                    normal: None,
                },
                (s.fit.amplitude, s.fit.width),
            )
        })
        .unzip();
    let mut line = fitted.line;
    // Fit, drop the centres far off the streak, fit again. "Off" is
    // measured from a quadratic in λ through the centres' offsets, not from
    // the line: gravity bends a streak by up to about half a pixel, and its
    // ends must not look like outliers.
    for _ in 0..3 {
        if pts.len() < MIN_SLICES {
            return None;
        }
        let idx: Vec<usize> = (0..pts.len()).collect();
        let Refinement::Refined(l) = principal_axis(&pts, &idx) else {
            return None;
        };
        line = l;
        let lam_e: Vec<(f64, f64)> = pts
            .iter()
            .map(|p| (line.line.along(p.pos), line.line.distance(p.pos)))
            .collect();
        let w: Vec<f64> = pts.iter().map(|p| p.w).collect();
        let q = quadratic(&lam_e, &w)?;
        let before = pts.len();
        let keep: Vec<bool> = pts
            .iter()
            .zip(&lam_e)
            .map(|(p, &(l, e))| {
                let r = e - (q[0] + q[1] * l + q[2] * l * l);
                r.abs() <= MIN_OUTLIER_PX.max(OUTLIER_SD / p.w.sqrt())
            })
            .collect();
        let mut kept = keep.iter();
        pts.retain(|_| *kept.next().unwrap_or(&false));
        let mut kept = keep.iter();
        ridges.retain(|_| *kept.next().unwrap_or(&false));
        if pts.len() == before {
            break;
        }
    }
    (pts.len() >= MIN_SLICES).then_some(Profiled {
        line,
        pts,
        shape,
        ridges,
    })
}

/// Slices within this distance of another line (the slice half width) are
/// skipped: that line's ridge would pull the fit. Wider radii cost the
/// isolated lines of sparse images slices near the vane circle, where
/// neighbouring lines converge (8 px: concave × 0.05 RMS 0.030°, against
/// 0.017° at 4 px), and no radius keeps the flat × 1 check from a few
/// neighbour locks.
pub const CROWD_RADIUS_PX: f64 = 4.0;

/// Every line profiled in place (its line; its λ range stays the members',
/// where the streak's pixels are); returns each line's samples for the
/// ballistic correction — the slice centres, or the member pixels of a line
/// the profile could not fit — and, where the profile fitted it, its
/// [`RidgeShape`].
#[cfg(test)]
pub fn profile_lines(
    image: &GrayImage,
    px: &PlanePixels,
    frame: &DiscFrame,
    points: &[FramePoint],
    lines: &mut [FittedLine],
) -> (Vec<Vec<FramePoint>>, Vec<Option<RidgeShape>>) {
    let p = profile_lines_full(image, px, frame, points, lines);
    (p.samples, p.shapes)
}

/// Every line's profile, per line: its samples, its [`RidgeShape`] where
/// the profile fitted it, and each sample's slice (amplitude, width)
/// (empty for a line the profile could not fit).
#[derive(Debug, Clone, Default)]
pub struct ProfiledLines {
    pub samples: Vec<Vec<FramePoint>>,
    pub shapes: Vec<Option<RidgeShape>>,
    pub ridges: Vec<Vec<(f64, f64)>>,
}

/// Every line profiled, with each sample's slice (the split of blends,
/// `stages::split`, reads their amplitudes).
pub fn profile_lines_full(
    image: &GrayImage,
    px: &PlanePixels,
    frame: &DiscFrame,
    points: &[FramePoint],
    lines: &mut [FittedLine],
) -> ProfiledLines {
    let segs = segments(lines);
    let near = neighbours_among(&segs, CROWD_RADIUS_PX);
    let wide = neighbour_indices_among(&segs, PARTNER_RADIUS_PX);
    // Each line's profile reads the image and the seeds' segments (taken
    // above, before any line moves) and writes only its own line, so the
    // lines run in parallel, collected in their order: the same result
    // whatever the threads.
    let mut each: Vec<LineProfile> = lines
        .par_iter_mut()
        .enumerate()
        .map(|(i, l)| {
            let neighbours = Around {
                near: &near[i],
                wide: &wide[i],
                segs: &segs,
            };
            profile_one(image, px, frame, l, &neighbours)
                .unwrap_or_else(|| (member_points(points, l), None, Vec::new()))
        })
        .collect();
    retry_unprofiled(image, px, frame, lines, &segs, &mut each);
    let mut out = ProfiledLines::default();
    for (pts, shape, ridges) in each {
        out.samples.push(pts);
        out.shapes.push(shape);
        out.ridges.push(ridges);
    }
    out
}

/// One line's profile: its samples, its shape (`None` when the profile
/// failed and the samples are its member pixels) and its slices.
type LineProfile = (Vec<FramePoint>, Option<RidgeShape>, Vec<(f64, f64)>);

/// A line's neighbours: those within the crowding radius, whose slices
/// it leaves out, and the indices into `segs` of those within the
/// partner's reach.
struct Around<'a> {
    near: &'a Neighbours,
    wide: &'a [usize],
    segs: &'a [Segment],
}

/// `l` profiled among its neighbours, moved onto its profiled line, or
/// `None` when the profile fails. One neighbour within reach is a
/// partner; in a crowd (two or more) the slices stay lone (see the
/// module's overview).
fn profile_one(
    image: &GrayImage,
    px: &PlanePixels,
    frame: &DiscFrame,
    l: &mut FittedLine,
    around: &Around,
) -> Option<LineProfile> {
    let partner = match around.wide {
        [j] => Some(&around.segs[*j]),
        _ => None,
    };
    let p = profile_line_full(image, px, frame, l, around.near, partner)?;
    l.line = p.line;
    Some((p.pts, Some(p.shape), p.ridges))
}

/// Each line whose profile failed profiled again, its neighbours taken
/// over the λ range their own profiles accepted rather than their member
/// pixels': a line whose members run on into a streak it meets end to end
/// (two streaks nearly collinear, one leaving where the other arrives)
/// covers that streak's whole slice track with its segment, and the
/// streak's slices were all left out as crowded (concave KCl × 0.05,
/// exposure 0: a streak 0.06° off from its member pixels, `ambiguous`).
fn retry_unprofiled(
    image: &GrayImage,
    px: &PlanePixels,
    frame: &DiscFrame,
    lines: &mut [FittedLine],
    segs: &[Segment],
    each: &mut [LineProfile],
) {
    if each.iter().all(|e| e.1.is_some()) {
        return;
    }
    let profiled: Vec<Segment> = lines
        .iter()
        .zip(each.iter())
        .zip(segs)
        .map(|((l, e), seg)| match e.1 {
            Some(_) => accepted_segment(l, &e.0).unwrap_or(*seg),
            None => *seg,
        })
        .collect();
    let near = neighbours_among(&profiled, CROWD_RADIUS_PX);
    let wide = neighbour_indices_among(&profiled, PARTNER_RADIUS_PX);
    let again: Vec<Option<LineProfile>> = lines
        .par_iter_mut()
        .enumerate()
        .map(|(i, l)| {
            if each[i].1.is_some() {
                return None;
            }
            let neighbours = Around {
                near: &near[i],
                wide: &wide[i],
                segs: &profiled,
            };
            profile_one(image, px, frame, l, &neighbours)
        })
        .collect();
    for (e, a) in each.iter_mut().zip(again) {
        if let Some(a) = a {
            *e = a;
        }
    }
}

/// The segment of `l`'s line over the λ range its accepted centres span.
fn accepted_segment(l: &FittedLine, pts: &[FramePoint]) -> Option<Segment> {
    let line = &l.line.line;
    let (lo, hi) = span(pts.iter().map(|p| line.along(p.pos)));
    if lo > hi {
        return None;
    }
    let (a, b) = (line.point_at(lo).0, line.point_at(hi).0);
    Some(([a.x, a.y], [b.x, b.y]))
}

/// Nodes this far apart (frame pixels) along a neighbour's segment make
/// its raw polyline: the lens bends it by well under a pixel between them.
const TRACK_STEP_PX: f64 = 16.0;

/// A frame segment's image in the raw pixels, as a polyline.
fn raw_track(px: &PlanePixels, frame: &DiscFrame, s: &Segment) -> Vec<Point2<f64>> {
    let (a, b) = (Point2::from(s.0), Point2::from(s.1));
    let n = (((b - a).norm() / TRACK_STEP_PX).ceil() as usize).max(1);
    (0..=n)
        .map(|k| {
            let p = a + (b - a) * (k as f64 / n as f64);
            px.raw(frame.to_ideal(DiscPoint(p))).0
        })
        .collect()
}

/// The member pixels of a line, as its samples.
pub fn member_points(points: &[FramePoint], l: &FittedLine) -> Vec<FramePoint> {
    l.members.iter().map(|&k| points[k]).collect()
}

#[cfg(test)]
pub(crate) mod tests;
