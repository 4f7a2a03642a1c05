//! How far each line can be trusted (issue 10 item 4): the standard
//! deviation of its θ_out, how many other lines share its strip, and its
//! [`Quality`].
//!
//! The line is the weighted principal axis of its samples (the profile's
//! slice centres, or the member pixels where the profile fit failed). Its
//! covariance in (θ_T, ρ) is that of a weighted least-squares line about
//! the samples' centroid — the rotation φ with variance s²/Σw(λ − λ̄)², the
//! offset δ with variance s²/Σw, independent — moved to A_i's origin
//! (ρ = δ + λ̄ φ). The scale s² is the reduced χ² of the samples about a
//! quadratic in λ (the quadratic takes up gravity's bend, which the
//! ballistic correction models): the slice weights are precisions from the
//! image's own pooled noise, so s² ≈ 1 for a clean streak and s² > 1 says
//! the slices scatter more than their noise (a neighbour, a blend); the
//! member pixels' weights are line strengths, not precisions, so theirs is
//! scaled by s² whatever its value. [`Assessment::of`] propagates the
//! covariance through eqs. 10 and 18 by central differences of
//! [`Kinematics::theta_out`] — the one function that turns a line into
//! θ_out. A floor for the model's residual (drag, which the ballistic
//! model leaves out, and the pixel-phase bias of the cross profiles) is
//! added in quadrature, and so are the confusion terms (the line's strip
//! occupancy, less a twin's ridge fitted with it, and the image's) and,
//! for a blend alone in its strip, the divergence its width implies
//! ([`Assessment::divergence_sd_deg`]).

use nalgebra::{Matrix2, Vector2};
use rayon::prelude::*;

use super::crowding::neighbour_indices;
use super::extract::FittedLine;
use super::geometry::Kinematics;
use super::profile::{CROWD_RADIUS_PX, RidgeShape, median, quadratic_chi2, span};
use super::{FramePoint, PolarLine};
use crate::gray::BinaryImage;
use crate::output::Quality;
use model::frame::{DiscPoint, Line};

/// A line whose θ_out sd passes this (degrees) is ambiguous: a fragment or
/// a line the profile fit could not follow.
pub const MAX_SD_DEG: f64 = 0.05;

/// Added in quadrature to every sd, degrees: the model's residual
/// (the drag the ballistic correction leaves out, the cross profile's
/// pixel-phase bias), which no noise estimate sees. 0.0015° until the
/// rendered footprint became the sampled Gaussian (2026-12-24), which took
/// the phase bias from 32 % of a cross profile's peak to 1.5 % and the
/// concave disc's bias at × 0.05 from +0.0014° to +0.0005°; 0.0012° since
/// (with [`IMAGE_OCCUPANCY_REF`], over the runs it cites).
pub const SD_FLOOR_DEG: f64 = 0.0012;

/// The confusion terms, degrees per unit of strip occupancy and per pixel
/// of the streak's ridge width σ, added in quadrature: one for the line's
/// own strip ([`strip_occupancy`]), one for the image's mean over its lines,
/// scaled as [`IMAGE_OCCUPANCY_REF`] says (streaks coincident with the
/// line, or crossing it within its own ridge, occupy no strip beside it but
/// are as frequent as the image is crowded).
/// Neither the slice noise nor the χ² sees a neighbour the profile fit
/// locks onto or blends with, and how far a neighbour pulls a fitted
/// centre scales with the width of the ridges (a wide ridge reaches its
/// neighbours' light): the flat disc's 6 mm spheres draw ridges 1.6× as
/// wide as the concave disc's KCl, and with a width-blind term fitted on
/// the concave disc their error / sd had a standard deviation of 1.87 at
/// × 1. One constant, fitted over validate's strict matches of both
/// discs (paper-concave-kcl at × 0.05, 0.25, 1 and 4, flat-plastic-spheres
/// at × 0.05 and 1, 4 exposures each; README), kept that standard
/// deviation within [0.8, 1.25] in all six (0.82–1.19) when it was fitted,
/// on the earlier footprint with the image term linear; no width-blind
/// constant did.
pub const K_STRIP_DEG_PER_PX: f64 = 0.326;
pub const K_IMAGE_DEG_PER_PX: f64 = 0.326;

/// The image's mean strip occupancy at which the image term is
/// [`K_IMAGE_DEG_PER_PX`] · σ · occupancy, about the paper's density (× 1:
/// 0.08 on the concave disc, 0.063 on the flat); elsewhere it is that
/// times √(occupancy / this). In a sparse image the mean counts the few
/// lines that have a neighbour beside them (the strip term's), not a
/// crowd hiding coincident streaks, and with the term linear in it the sd
/// of the sparse images' clean lines was about three times their error
/// (flat disc at × 0.05: median sd 0.0093°, median error 0.0021°).
/// Over validate's strict matches of 21 runs of 16 exposures (both discs
/// at × 0.05 and 1 and the concave disc at × 0.25, seeds 2026 / 437, 7,
/// 11 and 23; the concave disc at × 4, shipped seed), error / sd had a
/// standard deviation within [0.8, 1.25] in 12 of them with the term
/// linear and the floor at 0.0015°, in 18 with this (the other three at
/// 0.65–0.79: the figure is ruled by a handful of lines in its tails and
/// moves from 0.65 to 1.18 between seeds at × 0.25; README, dense flows).
pub const IMAGE_OCCUPANCY_REF: f64 = 0.08;

/// A line whose brightness steps by more than this fraction of its median
/// amplitude ([`super::profile::amplitude_step`]) is ambiguous: a second
/// streak joins or leaves its ridge, which its profile does not otherwise
/// show (a blend of two nearly collinear streaks of the flat disc at
/// × 0.05 was 0.107° off with a fit sd of 0.004°). Of validate's lines
/// above it (flat disc at × 0.05, 16 exposures; both discs at × 1, 4)
/// 24–34 % are strictly right, of those below 99 % at × 0.05 and 64–73 %
/// at × 1. The sd is left as it is: the confusion terms already count
/// the crowding such blends come from, and a blend term on top made the
/// sd too large for the crowded lines.
pub const MAX_AMPLITUDE_STEP: f64 = 0.03;

/// A line whose slices' width grows or shrinks along it by more than this
/// fraction of their median ([`super::profile::width_trend`]) is
/// ambiguous: two streaks leaving one point nearly together diverge along
/// it, with no step in the brightness where both span the ring. Over
/// validate's `ok` lines (2026-12-23): flat disc × 0.05, 32 exposures, 2
/// of 262 are past it, one 0.149° off with an sd of 0.002° (z = −64), one
/// 0.398° off; concave KCl × 1, 8 exposures, 9 of 73, 4 of them wrong (the
/// `ok` lines' precision 91.8 → 96.9 %). One streak's width stays within
/// ±0.02.
pub const MAX_WIDTH_TREND: f64 = 0.05;

/// A line whose slices' width bends along it by more than this fraction
/// of their median ([`super::profile::width_bend`]) is ambiguous: two
/// streaks crossing at a small angle inside the line, narrowest where
/// they cross, whose width neither trends nor whose brightness steps.
/// Calibration and figures: README, dense flows ("A crossing inside a
/// line").
pub const MAX_WIDTH_BEND: f64 = 0.05;

/// Is a line's profile that of a blend the split of blends
/// (`stages::split`) can cut into its streaks: its brightness steps past
/// [`MAX_AMPLITUDE_STEP`] or its width trends past [`MAX_WIDTH_TREND`]
/// (each statistic net of the slices' own noise,
/// [`super::profile::NOISE_ALLOWANCE`])? A crossing's bend is not one:
/// its streaks share the whole line, and neither a step nor a kink parts
/// them.
pub fn is_parted_blend(shape: &RidgeShape) -> bool {
    shape.amplitude_step > MAX_AMPLITUDE_STEP || shape.width_trend.abs() > MAX_WIDTH_TREND
}

/// Is a line's profile that of a blend: [`is_parted_blend`], or its width
/// bends past [`MAX_WIDTH_BEND`]? Such a line is ambiguous.
pub fn is_blend(shape: &RidgeShape) -> bool {
    is_parted_blend(shape) || shape.width_bend.abs() > MAX_WIDTH_BEND
}

/// A line with no other line near and less than this share of its strip
/// occupied ([`strip_occupancy`]) takes its blend's divergence into its sd
/// ([`Assessment::divergence_sd_deg`]); in a crowd a width trends and
/// bends with the neighbours' light too, and the confusion terms count
/// it. One line of the flat disc at × 0.05 (32 exposures) made validate's
/// error / sd std 6.10: two spheres' streaks of successive vanes thrown
/// through one place 0.30° of θ_out apart, the line between them 0.148°
/// off one with a fit sd of 0.0014° (its width trending by 0.09, its strip
/// empty). README, dense flows ("A blend's divergence in its sd").
pub const ISOLATED_OCCUPANCY: f64 = 0.02;

/// The ridge width assumed for a line without one when no line of the
/// image has one either (the profile fit not run), pixels: about the
/// concave disc's KCl, on which the constants above were fitted.
pub const REFERENCE_WIDTH_PX: f64 = 1.05;

/// Steps of the central differences, radians and pixels.
const STEP_THETA_RAD: f64 = 1e-6;
const STEP_RHO_PX: f64 = 1e-4;

/// The covariance of a line's (θ_T, ρ), radians and pixels, from the
/// samples it was fitted to; `calibrated` when their weights are
/// precisions (the profile's slices). `None` for fewer than 4 samples or
/// a degenerate spread.
pub fn line_covariance(
    samples: &[FramePoint],
    line: &PolarLine,
    calibrated: bool,
) -> Option<Matrix2<f64>> {
    let n = samples.len();
    if n < 4 {
        return None;
    }
    let l = &line.line;
    let le: Vec<(f64, f64)> = samples
        .iter()
        .map(|p| (l.along(p.pos), l.distance(p.pos)))
        .collect();
    let w: Vec<f64> = samples.iter().map(|p| p.w).collect();
    let sw: f64 = w.iter().sum();
    let lam_bar = le.iter().zip(&w).map(|((x, _), w)| w * x).sum::<f64>() / sw;
    let sll: f64 = le
        .iter()
        .zip(&w)
        .map(|((x, _), w)| w * (x - lam_bar).powi(2))
        .sum();
    let chi2 = quadratic_chi2(&le, &w)?;
    let s2 = chi2 / (n - 3) as f64;
    let scale = if calibrated { s2.max(1.0) } else { s2 };
    if !(sw > 0.0 && sll > 0.0 && scale.is_finite()) {
        return None;
    }
    let var_phi = scale / sll;
    let var_delta = scale / sw;
    Some(Matrix2::new(
        var_phi,
        lam_bar * var_phi,
        lam_bar * var_phi,
        var_delta + lam_bar * lam_bar * var_phi,
    ))
}

/// The strip beside a line where other streaks' ridges are counted:
/// offsets beyond the line's own ridge (its pixels lie within a pixel of
/// it) up to the profile slices' half width, pixels.
const STRIP_PX: (f64, f64) = (2.0, 6.0);

/// The share of the strip beside `line` over its members' λ range that
/// holds line pixels of `binary`: how much of its profile window other
/// streaks occupy, whether or not they were extracted as lines. The
/// ridge `beside` it, fitted with it (a twin's, [`RidgeShape::beside`]),
/// is no such streak: the strip leaves out its own ridge, as the line's.
pub fn strip_occupancy(
    binary: &BinaryImage,
    kin: &Kinematics,
    l: &FittedLine,
    beside: Option<&Line>,
) -> f64 {
    let line = &l.line.line;
    let n = line.normal.into_inner();
    let (w, h) = (binary.width as i64, binary.height as i64);
    let raw = |p: DiscPoint| {
        kin.lens
            .raw_from_ideal(kin.plane.ideal_point(kin.frame.to_ideal(p)))
            .0
    };
    let (mut hit, mut all) = (0usize, 0usize);
    let mut lam = l.lam_min;
    while lam <= l.lam_max {
        // The strip's raw pixels from the centre's raw image and the raw
        // normal there: over 6 px the lens and the rectification are
        // linear to far below a pixel, and two mappings per step instead
        // of ten keep the stage cheap.
        let c = line.point_at(lam).0;
        let r0 = raw(DiscPoint(c));
        let rn = raw(DiscPoint(c + n)) - r0;
        let mut o = STRIP_PX.0;
        while o <= STRIP_PX.1 {
            for side in [-1.0, 1.0] {
                if beside
                    .is_some_and(|b| b.distance(DiscPoint(c + n * (side * o))).abs() < STRIP_PX.0)
                {
                    continue;
                }
                let r = r0 + rn * (side * o);
                let (u, v) = (r.x.round() as i64, r.y.round() as i64);
                if u >= 0 && v >= 0 && u < w && v < h {
                    all += 1;
                    hit += (binary.data[(v * w + u) as usize] != 0) as usize;
                }
            }
            o += 1.0;
        }
        lam += 1.0;
    }
    if all == 0 {
        0.0
    } else {
        hit as f64 / all as f64
    }
}

/// What one line's assessment found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Assessment {
    pub theta_out_sd_deg: f64,
    /// Other lines within [`CROWD_RADIUS_PX`] of the segment.
    pub overlap: usize,
    pub quality: Quality,
}

impl Assessment {
    /// The sd of θ_out of `line` with covariance `cov` in (θ_T, ρ),
    /// degrees, the floor included; infinite where θ_out is undefined.
    pub fn theta_out_sd_deg(kin: &Kinematics, line: &PolarLine, cov: &Matrix2<f64>) -> f64 {
        let at =
            |dt: f64, dr: f64| kin.theta_out(&PolarLine::new(line.theta_t + dt, line.rho() + dr));
        let diff = |a: Option<f64>, b: Option<f64>, h: f64| Some((a? - b?) / (2.0 * h));
        let (Some(jt), Some(jr)) = (
            diff(
                at(STEP_THETA_RAD, 0.0),
                at(-STEP_THETA_RAD, 0.0),
                STEP_THETA_RAD,
            ),
            diff(at(0.0, STEP_RHO_PX), at(0.0, -STEP_RHO_PX), STEP_RHO_PX),
        ) else {
            return f64::INFINITY;
        };
        let j = Vector2::new(jt, jr);
        let var = (j.transpose() * cov * j)[(0, 0)];
        (var.max(0.0).sqrt().to_degrees()).hypot(SD_FLOOR_DEG)
    }

    /// The θ_out sd, degrees, of a line between two streaks whose width
    /// says how far they part, for a line whose width trends past
    /// [`MAX_WIDTH_TREND`] or bends past [`MAX_WIDTH_BEND`] (0 for any
    /// other): a line fitted to two streaks runs between them, half their
    /// angle off either. Two streaks of width σ a distance d apart make
    /// one ridge of width about √(σ² + d²/4). A width that grows by the
    /// fraction t over the λ range L of the samples (two streaks leaving
    /// one place) puts them d = 2σ√(2t) apart at its far end, at the
    /// angle d / L; a width that bends by b (two streaks crossing
    /// mid-line, d = α(λ − λ_c)) has them at α = 2σ√(8b) / L. The larger
    /// half angle is a rotation of the line about its samples' centroid,
    /// propagated as [`Self::theta_out_sd_deg`] (less its floor).
    pub fn divergence_sd_deg(
        kin: &Kinematics,
        line: &PolarLine,
        shape: &RidgeShape,
        samples: &[FramePoint],
    ) -> f64 {
        let flagged = |x: f64, limit: f64| if x.abs() > limit { x.abs() } else { 0.0 };
        let (t, b) = (
            flagged(shape.width_trend, MAX_WIDTH_TREND),
            flagged(shape.width_bend, MAX_WIDTH_BEND),
        );
        if (t == 0.0 && b == 0.0) || samples.len() < 2 {
            return 0.0;
        }
        let lam: Vec<f64> = samples.iter().map(|p| line.line.along(p.pos)).collect();
        let (lo, hi) = span(lam.iter().copied());
        let range = hi - lo;
        if range <= 0.0 {
            return 0.0;
        }
        let s = shape.width_px;
        let half = (s * (2.0 * t).sqrt() / range).max(s * (8.0 * b).sqrt() / range);
        let centre = lam.iter().sum::<f64>() / lam.len() as f64;
        let v = half * half;
        let cov = Matrix2::new(v, centre * v, centre * v, centre * centre * v);
        let sd = Self::theta_out_sd_deg(kin, line, &cov);
        // Less the floor theta_out_sd_deg adds, which the sd has already.
        (sd * sd - SD_FLOOR_DEG * SD_FLOOR_DEG).max(0.0).sqrt()
    }

    /// Every line assessed: `samples[k]` are line k's (the profile's slice
    /// centres when `profiled[k]`, else its member pixels); `profiled` is
    /// `None` when the profile fit was not run (`--no-refine`, or the
    /// options turn it off), which then flags no line. `joint[k]`, where
    /// given, is line k's (θ_T, ρ) covariance from the joint fit of its
    /// bundle (docs/model.md §18), used instead of its samples'.
    /// `shapes[k]`, where given, is line k's ridge (the profile's): its
    /// width scales the confusion terms (a line without one takes the
    /// median of the others', or [`REFERENCE_WIDTH_PX`]); a blend's shape
    /// ([`is_blend`]) makes the line ambiguous.
    pub fn of(
        kin: &Kinematics,
        lines: &[FittedLine],
        samples: &[Vec<FramePoint>],
        profiled: Option<&[bool]>,
        joint: Option<&[Option<Matrix2<f64>>]>,
        shapes: &[Option<RidgeShape>],
        binary: &BinaryImage,
    ) -> Vec<Assessment> {
        // Only the count of neighbours is needed (the overlap): their
        // indices, not copies of their segments.
        let near = neighbour_indices(lines, CROWD_RADIUS_PX);
        let shape = |k: usize| shapes.get(k).copied().flatten();
        // Each line's strip, and its own strip less a ridge fitted with it
        // (the same for a line without one). The image's crowd is the
        // mean of the first: a twin is two streaks in one place, as
        // crowded as any.
        let strips: Vec<(f64, f64)> = (0..lines.len())
            .into_par_iter()
            .map(|k| {
                let all = strip_occupancy(binary, kin, &lines[k], None);
                let own = match shape(k).and_then(|r| r.beside) {
                    Some(b) => strip_occupancy(binary, kin, &lines[k], Some(&b)),
                    None => all,
                };
                (all, own)
            })
            .collect();
        let all: Vec<f64> = strips.iter().map(|s| s.0).collect();
        let occupancy: Vec<f64> = strips.iter().map(|s| s.1).collect();
        let image = model::stats::mean(&all).unwrap_or(0.0);
        let image_scale = image * (image / IMAGE_OCCUPANCY_REF).sqrt();
        let known: Vec<f64> = shapes.iter().flatten().map(|r| r.width_px).collect();
        let typical = if known.is_empty() {
            REFERENCE_WIDTH_PX
        } else {
            median(known)
        };
        let width = |k: usize| shape(k).map_or(typical, |r| r.width_px);
        lines
            .iter()
            .zip(samples)
            .enumerate()
            .map(|(k, x)| (x, profiled.map(|p| p[k])))
            .zip(&near)
            .zip(&occupancy)
            .enumerate()
            .map(|(k, ((((l, s), prof), nb), &occ))| {
                let joint = joint.and_then(|j| j[k]);
                let image_term = K_IMAGE_DEG_PER_PX * width(k) * image_scale;
                let sd = joint
                    .or_else(|| line_covariance(s, &l.line, prof == Some(true)))
                    .map_or(f64::INFINITY, |c| Self::theta_out_sd_deg(kin, &l.line, &c))
                    .hypot(K_STRIP_DEG_PER_PX * width(k) * occ)
                    .hypot(image_term)
                    .hypot(match shape(k) {
                        Some(r) if nb.is_empty() && occ < ISOLATED_OCCUPANCY => {
                            Self::divergence_sd_deg(kin, &l.line, &r, s)
                        }
                        _ => 0.0,
                    });
                // A neighbour crossing at a small angle is no flag of its
                // own: the blend it may make is what the profile's two
                // blend flags test, and the lines it flagged alone were
                // nearly as often right as the `ok` ones (96 against
                // 97.5 %, docs/model.md §18).
                let blend = shape(k).is_some_and(|r| is_blend(&r));
                let quality = if prof == Some(false) || blend || sd.is_nan() || sd > MAX_SD_DEG {
                    Quality::Ambiguous
                } else {
                    Quality::Ok
                };
                Assessment {
                    theta_out_sd_deg: sd,
                    overlap: nb.len(),
                    quality,
                }
            })
            .collect()
    }
}

#[cfg(test)]
mod tests;
