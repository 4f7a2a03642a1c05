//! The twin of a line (issue 10 item 1; docs/model.md §18): a second
//! streak running inside the line's own ridge, which no other line stands
//! for.
//!
//! Two granules of one vane thrown together draw streaks 1.5–4 px apart
//! over much of the ring (one or two ridge widths), which the extraction
//! takes as one line and the profile fit as one ridge: the line lies
//! between them or on the brighter, and the other streak has no line at
//! all. Here a profiled line whose profile is a blend's
//! ([`uncertainty::is_blend`]) or whose slices were mostly rejected (under
//! [`MIN_ACCEPTED`] of its raw extent: a second ridge in the window is a
//! bad fit) has its slices fitted again with two ridges
//! ([`fit_ridge_pair`], started about the lone fit's centre). Where the
//! pair beats the lone ridge by [`MIN_GAIN`] noise variances in at least
//! [`MIN_SHARE`] of the slices, the two centres of each such slice are two
//! tracks; where the streaks cross inside the line the tracks swap sides
//! (the swap that leaves the least χ² about two quadratics in λ, as for
//! the centres of one streak); and when both tracks follow their
//! quadratics within [`MAX_TRACK_CHI2`] of their noise, each is a line
//! ([`split::piece_line`]) in the place of the one. Each knows the other
//! ([`RidgeShape::beside`]), which its strip occupancy leaves out, and
//! its brightness step is the pair's ([`pair_step`]).
//!
//! Every eighth slice ([`SCREEN_STEP`]) is fitted first: most blends hold
//! no twin, and the screen leaves them after an eighth of the work. In
//! the full pass a slice whose lone ridge leaves less than [`MIN_GAIN`]
//! noise variances unexplained is not fitted twice: no pair can gain
//! more than that. Nearly every line of a crowd is a blend by the
//! profile's flags, so there the screen is most of the cost (README,
//! "Twins inside one ridge").
//!
//! [`uncertainty::is_blend`]: super::uncertainty::is_blend
//! [`split::piece_line`]: super::split::piece_line

use nalgebra::Point2;
use rayon::prelude::*;

use model::camera::RawPixel;
use model::frame::{DiscFrame, DiscPoint};

use super::FramePoint;
use super::crowding::{Neighbours, neighbours_among, segments};
use super::extract::FittedLine;
use super::profile::{
    CROWD_RADIUS_PX, END_TRIM_PX, MIN_SLICES, NOISE_FLOOR, PlanePixels, RidgeFit, RidgeShape,
    START_WIDTH_PX, SeedTrack, SliceSeed, amplitude_step, fit_ridge_pair, fit_ridge_unit, median,
    quadratic_chi2, slice_pixel,
};
use super::split::{LinePiece, Piece, piece_line, replace_lines};
use super::uncertainty::is_blend;
use crate::gray::GrayImage;

/// Half-width of a twin's window, raw pixels: the profile's slice and room
/// for a second ridge beside the first.
const HALF_PX: i64 = 6;

/// Samples in a twin's window.
const WINDOW: usize = 2 * HALF_PX as usize + 1;

/// Both ridges' centres must lie this far inside the window (raw pixels):
/// a ridge at its edge is whatever lies beyond.
const EDGE_PX: f64 = 1.5;

/// The pair's gain over the lone ridge, in noise variances, past which a
/// slice holds two ridges: far past the three more parameters' ~3 by
/// chance (a single rendered streak's slices pass it in 0–2 % of them;
/// a twin's in 30–100 %).
pub const MIN_GAIN: f64 = 40.0;

/// The share of a line's fitted slices that must hold two ridges.
/// Diverging twins are resolved only where they have parted: 30–45 % of
/// the slices on the flat disc's sphere pairs.
pub const MIN_SHARE: f64 = 0.3;

/// The screen passes a line whose sampled slices hold two ridges in this
/// share of [`MIN_SHARE`] (the sample's share scatters about the line's).
const SCREEN_SHARE: f64 = 0.7;

/// Every this many slices are fitted in the screen.
pub const SCREEN_STEP: usize = 8;

/// A line is tried when its accepted slices cover less than this share of
/// its raw extent (and it is not a blend already).
pub const MIN_ACCEPTED: f64 = 0.8;

/// The two ridges of a twin slice must lie this far apart at least (raw
/// pixels): nearer, the pair is one ridge split in two.
const MIN_SEPARATION_PX: f64 = 1.0;

/// Largest reduced χ² of the two tracks about their quadratics: a twin
/// whose tracks scatter more (a third streak, pairs fitted on a crossing
/// neighbour) is not two streaks. On validate's twins of both discs at
/// × 0.05 (32 exposures), the right ones 0.95–3.75, the wrong ones 8–61.
pub const MAX_TRACK_CHI2: f64 = 5.0;

/// The separations of the pair's start about the lone ridge's centre, raw
/// pixels: a pair nearly merged (where the lone fit sits between two
/// ridges) and, only where that one fails, one a ridge width apart (the
/// better of both, as first tried, matched the same lines but one of
/// 2 900 on validate's runs, at 1.13× the time at × 1).
const STARTS_PX: [f64; 2] = [1.2, 2.5];

/// A twin slice: its two ridges' centres in the frame (the lower
/// across-coordinate first) and their fits, and the pair's gain over the
/// lone ridge (residual sum of squares).
#[derive(Debug, Clone, Copy)]
struct TwinSlice {
    pos: [DiscPoint; 2],
    fit: [RidgeFit; 2],
    gain: f64,
}

/// A slice fitted: whether it holds a pair, and the pair's noise variance.
type Fitted = Option<(TwinSlice, f64)>;

/// Every line whose profile holds a twin, replaced by the two lines, in
/// its place; the others as they are.
pub fn twin_lines(
    image: &GrayImage,
    px: &PlanePixels,
    frame: &DiscFrame,
    points: &[FramePoint],
    lines: Vec<FittedLine>,
    samples: Vec<Vec<FramePoint>>,
    shapes: Vec<Option<RidgeShape>>,
) -> (
    Vec<FittedLine>,
    Vec<Vec<FramePoint>>,
    Vec<Option<RidgeShape>>,
) {
    let segs = segments(&lines);
    let near = neighbours_among(&segs, CROWD_RADIUS_PX);
    // Each line reads the image and writes nothing: in parallel, collected
    // in order (the same result whatever the threads).
    let twins: Vec<Option<Vec<LinePiece>>> = lines
        .par_iter()
        .zip(&shapes)
        .zip(&samples)
        .zip(&near)
        .map(|(((l, sh), s), others)| {
            let shape = sh.as_ref()?;
            let mostly_rejected = (s.len() as f64) < MIN_ACCEPTED * raw_extent(px, frame, l);
            if !(is_blend(shape) || mostly_rejected) {
                return None;
            }
            twin(
                &Cut {
                    image,
                    px,
                    frame,
                    others,
                },
                points,
                l,
            )
            .map(Vec::from)
        })
        .collect();
    replace_lines(lines, samples, shapes, twins)
}

/// How many raw slices the profile cut across `l` (its λ range less the
/// end trims, along its slicing axis).
fn raw_extent(px: &PlanePixels, frame: &DiscFrame, l: &FittedLine) -> f64 {
    let raw = |t: f64| px.raw(frame.to_ideal(l.line.line.point_at(t))).0;
    let (a, b) = (raw(l.lam_min), raw(l.lam_max));
    (b.x - a.x).abs().max((b.y - a.y).abs()) - 2.0 * END_TRIM_PX
}

/// Where the slices are cut: the image, its mapping to the frame and the
/// other lines near this one, whose slices are left out.
struct Cut<'a> {
    image: &'a GrayImage,
    px: &'a PlanePixels,
    frame: &'a DiscFrame,
    others: &'a Neighbours,
}

/// The two lines of `l`'s twin, or `None` when it holds none.
fn twin(cut: &Cut, points: &[FramePoint], l: &FittedLine) -> Option<[LinePiece; 2]> {
    let lam = (l.lam_min + END_TRIM_PX, l.lam_max - END_TRIM_PX);
    if lam.1 <= lam.0 {
        return None;
    }
    let track = SeedTrack::of(cut.px, cut.frame, &l.line, lam);
    let (lo, _) = track.slice_range();
    let seeds = track.seeds();
    let screened = |s: &&SliceSeed| (s.k - lo) % SCREEN_STEP as i64 == 0;
    let mut slices = Slices::default();
    // The screen: every SCREEN_STEP-th slice.
    for s in seeds.iter().filter(screened) {
        slices.add(fit_slice(cut, track.by_column, s, 0.0));
    }
    // The pooled noise, floored for a noise-free image as the profile's.
    let amp = median(slices.found.iter().map(|t| t.fit[0].amplitude).collect());
    let noise_var = median(slices.noise.clone()).max((NOISE_FLOOR * amp).powi(2));
    // (A NaN noise, no pair at all, is no twin either.)
    if noise_var.is_nan()
        || noise_var <= 0.0
        || slices.twin_share(noise_var) < SCREEN_SHARE * MIN_SHARE
    {
        return None;
    }
    let skip_below = MIN_GAIN * noise_var;
    for s in seeds.iter().filter(|s| !screened(s)) {
        slices.add(fit_slice(cut, track.by_column, s, skip_below));
    }
    if slices.tried < MIN_SLICES || slices.twin_share(noise_var) < MIN_SHARE {
        return None;
    }
    let mut found = slices.found;
    found.retain(|t| t.gain > skip_below);
    if found.len() < MIN_SLICES {
        return None;
    }
    found.sort_by(|x, y| {
        l.line
            .line
            .along(x.pos[0])
            .total_cmp(&l.line.line.along(y.pos[0]))
    });
    let (swap_at, chi2) = best_swap(l, &found, noise_var)?;
    if chi2 > MAX_TRACK_CHI2 {
        return None;
    }
    if let Some(j) = swap_at {
        for t in &mut found[j..] {
            t.pos.swap(0, 1);
            t.fit.swap(0, 1);
        }
    }
    let side = |s: usize| -> Option<LinePiece> {
        let piece = Piece {
            pts: found
                .iter()
                .map(|t| FramePoint {
                    pos: t.pos[s],
                    w: 1.0 / (noise_var * t.fit[s].centre_var_unit),
                    normal: None,
                })
                .collect(),
            ridges: found
                .iter()
                .map(|t| (t.fit[s].amplitude, t.fit[s].width))
                .collect(),
        };
        let (fl, mut shape) = piece_line(&piece, l, points)?;
        shape.amplitude_step = pair_step(&found, s, &fl);
        Some((fl, piece.pts, shape))
    };
    let mut pair = [side(0)?, side(1)?];
    let lines = [pair[0].0.line.line, pair[1].0.line.line];
    pair[0].2.beside = Some(lines[1]);
    pair[1].2.beside = Some(lines[0]);
    Some(pair)
}

/// A ridge's light across its slice, in units of √(2π): amplitude times
/// width.
fn flux(f: &RidgeFit) -> f64 {
    f.amplitude * f.width
}

/// The brightness step of side `s` of a twin on its line `fl`: the step
/// ([`amplitude_step`]) of the pair's summed light ([`flux`]) along it,
/// as a fraction of the side's own median light. Where the two ridges
/// come within a width or two of each other the pair fit shares their
/// light between them loosely under noise (amplitudes and widths trade,
/// and each ridge alone steps where they close), but their sum it fits
/// as well as one ridge's; a third streak joining either ridge still
/// steps the sum by its own light. On validate's twins the ridges' own
/// amplitudes made three quarters of the right twin lines ambiguous
/// (README, "Twins inside one ridge").
fn pair_step(found: &[TwinSlice], s: usize, fl: &FittedLine) -> f64 {
    let line = &fl.line.line;
    let sum: Vec<(f64, f64)> = found
        .iter()
        .map(|t| (line.along(t.pos[s]), flux(&t.fit[0]) + flux(&t.fit[1])))
        .collect();
    let own = median(found.iter().map(|t| flux(&t.fit[s])).collect());
    let total = median(sum.iter().map(|x| x.1).collect());
    let step = amplitude_step(sum) * total / own;
    if step.is_finite() { step } else { 0.0 }
}

/// The slices of a line fitted so far: how many were fitted at all, the
/// pairs, and each pair's noise variance.
#[derive(Default)]
struct Slices {
    tried: usize,
    found: Vec<TwinSlice>,
    noise: Vec<f64>,
}

impl Slices {
    fn add(&mut self, f: Option<Fitted>) {
        let Some(f) = f else { return };
        self.tried += 1;
        if let Some((t, nv)) = f {
            self.found.push(t);
            self.noise.push(nv);
        }
    }

    /// The share of the fitted slices whose pair gains past [`MIN_GAIN`].
    fn twin_share(&self, noise_var: f64) -> f64 {
        let n = self
            .found
            .iter()
            .filter(|t| t.gain > MIN_GAIN * noise_var)
            .count();
        if self.tried == 0 {
            0.0
        } else {
            n as f64 / self.tried as f64
        }
    }
}

/// The slice where the seed crosses at `s`: `None` when it is not fitted
/// (near another line, out of the image, no lone ridge), else its
/// pair when the pair fits two ridges apart (from the first start of
/// [`STARTS_PX`] that does) and the lone ridge leaves more than
/// `skip_below` unexplained.
fn fit_slice(cut: &Cut, by_column: bool, s: &SliceSeed, skip_below: f64) -> Option<Fitted> {
    let SliceSeed { k, seed, .. } = *s;
    let kf = k as f64;
    let at = |c: f64| {
        let r = if by_column {
            Point2::new(kf, c)
        } else {
            Point2::new(c, kf)
        };
        cut.frame.from_ideal(cut.px.plane(RawPixel(r)))
    };
    let sp = at(seed).0;
    if !cut.others.clear([sp.x, sp.y]) {
        return None;
    }
    let x0 = seed.round() as i64 - HALF_PX;
    let mut ys = [0.0; WINDOW];
    for (o, y) in ys.iter_mut().enumerate() {
        *y = slice_pixel(cut.image, by_column, k, x0 + o as i64)?;
    }
    let lone = fit_ridge_unit(x0 as f64, &ys, seed, START_WIDTH_PX)?;
    if lone.ssr <= skip_below {
        return Some(None);
    }
    let c = lone.centre;
    let s0 = (0.8 * lone.width).max(0.5);
    let pair = STARTS_PX
        .iter()
        .filter_map(|&d| fit_ridge_pair(x0 as f64, &ys, [c - 0.5 * d, c + 0.5 * d], [s0, s0]))
        .find(|p| {
            let [r, s] = p.ridges;
            (r.centre - s.centre).abs() >= MIN_SEPARATION_PX
                && [r, s]
                    .iter()
                    .all(|f| (f.centre - seed).abs() <= HALF_PX as f64 - EDGE_PX)
        });
    let Some(pair) = pair else {
        return Some(None);
    };
    let [mut r, mut s] = pair.ridges;
    if r.centre > s.centre {
        std::mem::swap(&mut r, &mut s);
    }
    Some(Some((
        TwinSlice {
            pos: [at(r.centre), at(s.centre)],
            fit: [r, s],
            gain: lone.ssr - r.ssr,
        },
        r.ssr / pair.dof as f64,
    )))
}

/// Where the two tracks of `found` (sorted by λ) swap sides, if the
/// streaks cross inside the line (the index of the first slice past the
/// crossing), and the reduced χ² of the two tracks about their quadratics
/// in λ with that swap. The swap is searched on a grid of about 40 places,
/// none within a grid step of either end.
fn best_swap(l: &FittedLine, found: &[TwinSlice], noise_var: f64) -> Option<(Option<usize>, f64)> {
    let n = found.len();
    let line = &l.line.line;
    let le: Vec<[(f64, f64); 2]> = found
        .iter()
        .map(|t| [0, 1].map(|s| (line.along(t.pos[s]), line.distance(t.pos[s]))))
        .collect();
    let w: Vec<[f64; 2]> = found
        .iter()
        .map(|t| [0, 1].map(|s| 1.0 / (noise_var * t.fit[s].centre_var_unit)))
        .collect();
    let chi2_at = |cut: usize| -> Option<f64> {
        let mut total = 0.0;
        for side in 0..2 {
            let pick = |i: usize| if i < cut { side } else { 1 - side };
            let xy: Vec<(f64, f64)> = (0..n).map(|i| le[i][pick(i)]).collect();
            let ww: Vec<f64> = (0..n).map(|i| w[i][pick(i)]).collect();
            total += quadratic_chi2(&xy, &ww)?;
        }
        Some(total / (2 * n - 6) as f64)
    };
    let step = (n / 40).max(1);
    let mut best = (None, chi2_at(n)?);
    for cut in (step..n.saturating_sub(step)).step_by(step) {
        if let Some(c) = chi2_at(cut) {
            if c < best.1 {
                best = (Some(cut), c);
            }
        }
    }
    Some(best)
}

#[cfg(test)]
mod tests;
