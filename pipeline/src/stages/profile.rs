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
//! [`profile_line`] does one line and returns the new line with the slice
//! centres (which the ballistic correction samples); [`profile_lines`] all.

use nalgebra::Point2;

use model::camera::{IdealPixel, Lens, RawPixel};
use model::frame::{DiscFrame, DiscPoint};

use super::crowding::{Neighbours, neighbours};
use super::extract::{FittedLine, Refinement, principal_axis};
use super::rectify::Plane;
use super::{FramePoint, PolarLine};
use crate::gray::GrayImage;

mod ridge;
#[cfg(test)]
pub use ridge::fit_ridge;
pub use ridge::{RidgeFit, fit_ridge_unit};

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
const NOISE_FLOOR: f64 = 1e-4;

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
/// the tests hold this one to).
fn slices(
    image: &GrayImage,
    px: &PlanePixels,
    frame: &DiscFrame,
    line: &PolarLine,
    lam: (f64, f64),
    others: Option<&Neighbours>,
) -> Vec<Slice> {
    let raw = |l: f64| px.raw(frame.to_ideal(line.line.point_at(l))).0;
    let n = ((lam.1 - lam.0).ceil() as usize).max(1);
    let lam_at = |k: f64| lam.0 + (lam.1 - lam.0) * k / n as f64;
    let poly: Vec<Point2<f64>> = (0..=n).map(|k| raw(lam_at(k as f64))).collect();
    let (a, b) = (poly[0], poly[n]);
    // Slices along the axis the streak runs less along: columns for a
    // streak flatter than 45°, rows otherwise. `along(p)` is the slice
    // index axis, `across(p)` the sample axis.
    let by_column = (b.x - a.x).abs() >= (b.y - a.y).abs();
    type Axis = fn(Point2<f64>) -> f64;
    let (along, across): (Axis, Axis) = if by_column {
        (|p: Point2<f64>| p.x, |p: Point2<f64>| p.y)
    } else {
        (|p: Point2<f64>| p.y, |p: Point2<f64>| p.x)
    };
    let sign = if along(b) >= along(a) { 1.0 } else { -1.0 };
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
    let (lo, hi) = (
        along(a).min(along(b)).ceil() as i64,
        along(a).max(along(b)).floor() as i64,
    );
    let mut out = Vec::new();
    let mut ys = [0.0; SLICE_LEN];
    let mut seg = 0usize;
    // Slices in the polyline's order, so its segment index only advances.
    let order: Box<dyn Iterator<Item = i64>> = if sign > 0.0 {
        Box::new(lo..=hi)
    } else {
        Box::new((lo..=hi).rev())
    };
    for k in order {
        // The seed's crossing of slice k on the raw polyline (monotone in
        // `along` for a streak flatter than the slice's normal).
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
        let seed = across(p) + t * (across(q) - across(p));
        if let Some((o, r)) = skip_radius {
            let at = line.line.point_at(lam_at(seg as f64 + t)).0;
            if r > 0.0 && o.within([at.x, at.y], r) {
                continue;
            }
        }
        let mid = seed.round() as i64;
        // The slice's raw pixels (all inside the image, else no slice).
        let x0 = mid - HALF_WIDTH_PX;
        let mut ok = true;
        for (o, y) in ys.iter_mut().enumerate() {
            let (u, v) = if by_column {
                (k, x0 + o as i64)
            } else {
                (x0 + o as i64, k)
            };
            match pixel(image, u, v) {
                Some(val) => *y = val,
                None => {
                    ok = false;
                    break;
                }
            }
        }
        if !ok {
            continue;
        }
        // From the reference's start: a start from the neighbouring
        // slice's fit saves two iterations but carries that slice's offset
        // into crowded ones (concave × 1: strict bias −0.0067° against
        // −0.0007°).
        let Some(fit) = fit_ridge_unit(x0 as f64, &ys, seed, 1.2) else {
            continue;
        };
        if (fit.centre - seed).abs() > MAX_SHIFT_PX {
            continue;
        }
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

/// The weighted least-squares quadratic `y ≈ c₀ + c₁ x + c₂ x²` of the
/// points, `x` centred on its weighted mean for conditioning; the
/// coefficients are returned for the original `x`.
pub(crate) fn quadratic(xy: &[(f64, f64)], w: &[f64]) -> Option<[f64; 3]> {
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
    let c = a.try_inverse()? * b;
    // y = c0 + c1 (x − m) + c2 (x − m)².
    Some([c[0] - c[1] * m + c[2] * m * m, c[1] - 2.0 * c[2] * m, c[2]])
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
}

/// Slices per window of [`amplitude_step`]: an eighth of the line's,
/// and at least this many.
pub const STEP_WINDOW_MIN: usize = 10;

/// How far the brightness along a line departs from a smooth one: the
/// amplitudes `(λ, a)` of its slices less their least-squares quadratic in
/// λ, averaged over windows of an eighth of the slices (at least
/// [`STEP_WINDOW_MIN`]); the largest |mean| over the median amplitude.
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
    if m > 0.0 && worst.is_finite() {
        worst / m
    } else {
        0.0
    }
}

/// The profiled line of `fitted`, its accepted slice centres (weighted
/// by their precision, in the frame) and its [`RidgeShape`], or `None`
/// when fewer than [`MIN_SLICES`] remain.
pub fn profile_line(
    image: &GrayImage,
    px: &PlanePixels,
    frame: &DiscFrame,
    fitted: &FittedLine,
    others: &Neighbours,
) -> Option<(PolarLine, Vec<FramePoint>, RidgeShape)> {
    let lam = (fitted.lam_min + END_TRIM_PX, fitted.lam_max - END_TRIM_PX);
    if lam.1 <= lam.0 {
        return None;
    }
    let mut all = slices(image, px, frame, &fitted.line, lam, Some(others));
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
    let shape = RidgeShape {
        width_px: width,
        amplitude_step: amplitude_step(
            all.iter()
                .filter(|s| good(s))
                .map(|s| (fitted.line.line.along(s.pos), s.fit.amplitude))
                .collect(),
        ),
    };
    let mut pts: Vec<FramePoint> = all
        .iter()
        .filter(|s| good(s))
        .map(|s| FramePoint {
            pos: s.pos,
            w: 1.0 / (noise_var * s.fit.centre_var_unit),
            normal: None,
        })
        .collect();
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
        let mut k = 0;
        pts.retain(|p| {
            let (l, e) = lam_e[k];
            k += 1;
            let r = e - (q[0] + q[1] * l + q[2] * l * l);
            r.abs() <= MIN_OUTLIER_PX.max(OUTLIER_SD / p.w.sqrt())
        });
        if pts.len() == before {
            break;
        }
    }
    (pts.len() >= MIN_SLICES).then_some((line, pts, shape))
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
pub fn profile_lines(
    image: &GrayImage,
    px: &PlanePixels,
    frame: &DiscFrame,
    points: &[FramePoint],
    lines: &mut [FittedLine],
) -> (Vec<Vec<FramePoint>>, Vec<Option<RidgeShape>>) {
    let near = neighbours(lines, CROWD_RADIUS_PX);
    lines
        .iter_mut()
        .zip(&near)
        .map(
            |(l, others)| match profile_line(image, px, frame, l, others) {
                Some((line, pts, shape)) => {
                    l.line = line;
                    (pts, Some(shape))
                }
                None => (member_points(points, l), None),
            },
        )
        .unzip()
}

/// The member pixels of a line, as its samples.
pub fn member_points(points: &[FramePoint], l: &FittedLine) -> Vec<FramePoint> {
    l.members.iter().map(|&k| points[k]).collect()
}

#[cfg(test)]
mod tests;
