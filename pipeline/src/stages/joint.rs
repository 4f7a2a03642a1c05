//! Joint extraction of overlapping streaks (issue 10 item 1): the lines
//! whose strips overlap, refitted together on the grey levels.
//!
//! The profile fit (§18) fits one Gaussian per slice and skips the slices
//! a neighbour comes near, so two streaks running together over their
//! length leave it nothing, and a line fitted to two streaks stays a
//! blend. Here the lines are grouped into bundles ([`bundles`]: another
//! line within [`BUNDLE_RADIUS_PX`] and crossing at under
//! [`BUNDLE_MAX_DEG`]); each bundle's strip is cut from the raw image
//! ([`strip`]) and K Gaussian ridges are fitted to it together
//! ([`fit`]: each ridge a track, a width and a smooth amplitude over its
//! own extent), with K and the ridges chosen by BIC among candidate sets
//! ([`select`], [`candidates`]: lines removed, doubled, trimmed, split
//! where their amplitude steps, a ridge added where the residual holds
//! one). Each resolved ridge gives a line (the principal axis of its
//! fitted centres, which the ballistic stage then samples, as it does the
//! profile's slices) and the covariance of its (θ_T, ρ) from the joint
//! fit's, propagated by differences.
//!
//! [`joint_lines`] runs the stage on every bundle; lines in no bundle, and
//! bundles the fit cannot resolve, are left as the profile fit left them.

pub mod candidates;
pub mod fit;
pub mod select;
pub mod strip;

use nalgebra::{Matrix2, Matrix2x3, Matrix3};
use rayon::prelude::*;

use model::frame::DiscFrame;

use super::crowding::{Neighbours, Segment, segment, to_segment};
use super::extract::FittedLine;
use super::profile::{CROWD_RADIUS_PX, END_TRIM_PX, PlanePixels, RidgeShape};
use super::{FramePoint, PolarLine};
use crate::gray::GrayImage;
use select::{Model, axis, choose};
use strip::{Cut, Seed};

/// Lines within this distance of each other (somewhere along their
/// segments), pixels, share a strip: the profile slices' half width plus
/// a ridge's.
pub const BUNDLE_RADIUS_PX: f64 = 5.0;

/// Lines crossing at more than this (degrees) share only a short stretch,
/// which the profile fit skips; they are not bundled.
pub const BUNDLE_MAX_DEG: f64 = 6.0;

/// Bundles of more lines than this are left alone (a chain of crossings
/// through a dense image, whose joint fit would be large and ill-posed).
pub const MAX_BUNDLE: usize = 4;

/// Samples along a segment when measuring how close two lines come.
const SAMPLES: usize = 24;

/// Step of the covariance's differences, pixels (of the track).
const COV_STEP_PX: f64 = 1e-3;

/// The lines after the joint fit: each with its samples (for the
/// ballistic stage), whether a profile (single or joint) fitted it, its
/// ridge shape where either gives one, and the covariance of its (θ_T, ρ)
/// where the joint fit gives it.
#[derive(Debug, Clone, Default)]
pub struct JointLines {
    pub lines: Vec<FittedLine>,
    pub samples: Vec<Vec<FramePoint>>,
    pub profiled: Vec<bool>,
    pub shape: Vec<Option<RidgeShape>>,
    pub cov: Vec<Option<Matrix2<f64>>>,
}

/// True when segments `a` and `b` come within `radius` somewhere.
fn near(a: &Segment, b: &Segment, radius: f64) -> bool {
    (0..=SAMPLES).any(|k| {
        let t = k as f64 / SAMPLES as f64;
        let p = [
            a.0[0] + t * (a.1[0] - a.0[0]),
            a.0[1] + t * (a.1[1] - a.0[1]),
        ];
        to_segment(p, b.0, b.1) <= radius
    }) || (0..=SAMPLES).any(|k| {
        let t = k as f64 / SAMPLES as f64;
        let p = [
            b.0[0] + t * (b.1[0] - b.0[0]),
            b.0[1] + t * (b.1[1] - b.0[1]),
        ];
        to_segment(p, a.0, a.1) <= radius
    })
}

/// The crossing angle of two lines, degrees in [0, 90].
fn crossing_deg(a: &PolarLine, b: &PolarLine) -> f64 {
    let c = a.line.direction().dot(&b.line.direction()).abs();
    c.min(1.0).acos().to_degrees()
}

/// The bundles: connected sets of two or more lines, each near another
/// of the set at a small crossing angle; in order of their first line.
pub fn bundles(lines: &[FittedLine]) -> Vec<Vec<usize>> {
    let n = lines.len();
    let segs: Vec<Segment> = lines.iter().map(segment).collect();
    let mut parent: Vec<usize> = (0..n).collect();
    fn root(p: &mut [usize], mut i: usize) -> usize {
        while p[i] != i {
            p[i] = p[p[i]];
            i = p[i];
        }
        i
    }
    for i in 0..n {
        for j in i + 1..n {
            if crossing_deg(&lines[i].line, &lines[j].line) < BUNDLE_MAX_DEG
                && near(&segs[i], &segs[j], BUNDLE_RADIUS_PX)
            {
                let (a, b) = (root(&mut parent, i), root(&mut parent, j));
                parent[a.max(b)] = a.min(b);
            }
        }
    }
    let mut groups: Vec<Vec<usize>> = vec![Vec::new(); n];
    for i in 0..n {
        let r = root(&mut parent, i);
        groups[r].push(i);
    }
    groups.into_iter().filter(|g| g.len() >= 2).collect()
}

/// One line the joint fit resolved.
#[derive(Debug, Clone)]
pub struct Resolved {
    pub line: FittedLine,
    pub samples: Vec<FramePoint>,
    pub cov: Matrix2<f64>,
    /// Its ridge, for the quality flag and the sd's width terms.
    pub shape: RidgeShape,
}

/// The covariance of ridge `j`'s line in (θ_T, ρ): the joint fit's
/// covariance of its track (δ, φ, κ) through the line's differences.
fn line_cov(m: &Model, cut: &Cut, j: usize, line: &PolarLine) -> Option<Matrix2<f64>> {
    let g = m.fit.params.global[j];
    let mut jac = Matrix2x3::zeros();
    for k in 0..3 {
        let mut gp = g;
        gp[k] += COV_STEP_PX;
        let l = axis(&m.samples(cut, j, &gp))?;
        let dt = (l.theta_t - line.theta_t + std::f64::consts::PI)
            .rem_euclid(std::f64::consts::TAU)
            - std::f64::consts::PI;
        jac[(0, k)] = dt / COV_STEP_PX;
        jac[(1, k)] = (l.rho() - line.rho()) / COV_STEP_PX;
    }
    let c = Matrix3::from_fn(|a, b| m.fit.cov[(fit::NG * j + a, fit::NG * j + b)]);
    Some(jac * c * jac.transpose())
}

/// The λ range of samples along `line`, widened by the trim the seeds
/// dropped at each end.
fn extent(line: &PolarLine, s: &[FramePoint]) -> (f64, f64) {
    let lam = s.iter().map(|p| line.line.along(p.pos));
    let lo = lam.clone().fold(f64::INFINITY, f64::min);
    let hi = lam.fold(f64::NEG_INFINITY, f64::max);
    (lo - END_TRIM_PX, hi + END_TRIM_PX)
}

/// Bundle `group` of `lines` fitted jointly: its resolved lines, or
/// `None` to leave it as it is.
pub fn resolve(
    cut: &Cut,
    lines: &[FittedLine],
    group: &[usize],
    points: &[FramePoint],
) -> Option<Vec<Resolved>> {
    let seeds: Vec<Seed> = group
        .iter()
        .map(|&i| {
            let l = &lines[i];
            Seed {
                line: l.line,
                lam: (l.lam_min + END_TRIM_PX, l.lam_max - END_TRIM_PX),
            }
        })
        .collect();
    if seeds.iter().any(|s| s.lam.1 <= s.lam.0) {
        return None;
    }
    let m = choose(cut, seeds)?;
    let mut out = Vec::with_capacity(m.seeds.len());
    for j in 0..m.seeds.len() {
        let samples = m.samples(cut, j, &m.fit.params.global[j]);
        let line = axis(&samples)?;
        let cov = line_cov(&m, cut, j, &line)?;
        let fitted = match m.origin[j] {
            Some(o) => FittedLine {
                line,
                ..lines[group[o]].clone()
            },
            None => {
                let (lam_min, lam_max) = extent(&line, &samples);
                let members = group
                    .iter()
                    .flat_map(|&i| lines[i].members.iter().copied())
                    .filter(|&k| {
                        let p = points[k].pos;
                        let l = line.line.along(p);
                        line.line.distance(p).abs() <= 1.0 && l >= lam_min && l <= lam_max
                    })
                    .collect();
                FittedLine {
                    line,
                    members,
                    lam_min,
                    lam_max,
                    rms_px: 0.0,
                }
            }
        };
        out.push(Resolved {
            shape: m.shape(cut, j, &line),
            line: fitted,
            samples,
            cov,
        });
    }
    Some(out)
}

/// Is the line flatter than 45° in the raw image (slices by column)?
fn by_column(px: &PlanePixels, frame: &DiscFrame, l: &FittedLine) -> bool {
    let raw = |lam: f64| px.raw(frame.to_ideal(l.line.line.point_at(lam))).0;
    let (a, b) = (raw(l.lam_min), raw(l.lam_max));
    (b.x - a.x).abs() >= (b.y - a.y).abs()
}

/// Every bundle of `lines` fitted jointly; the profile's `samples` and
/// `profiled` flags of the other lines are kept.
pub fn joint_lines(
    image: &GrayImage,
    px: &PlanePixels,
    frame: &DiscFrame,
    points: &[FramePoint],
    lines: Vec<FittedLine>,
    samples: Vec<Vec<FramePoint>>,
    shapes: Vec<Option<RidgeShape>>,
) -> JointLines {
    let groups: Vec<Vec<usize>> = bundles(&lines)
        .into_iter()
        .filter(|g| g.len() <= MAX_BUNDLE)
        .collect();
    let segs: Vec<Segment> = lines.iter().map(segment).collect();
    let resolved: Vec<Option<Vec<Resolved>>> = groups
        .par_iter()
        .map(|g| {
            // The lines outside the bundle that come near it: their
            // slices are left out.
            let outside = Neighbours {
                segments: (0..lines.len())
                    .filter(|i| !g.contains(i))
                    .filter(|&i| g.iter().any(|&j| near(&segs[i], &segs[j], CROWD_RADIUS_PX)))
                    .map(|i| segs[i])
                    .collect(),
                radius_px: CROWD_RADIUS_PX,
            };
            let cut = Cut {
                image,
                px,
                frame,
                by_column: by_column(px, frame, &lines[g[0]]),
                outside: &outside,
            };
            resolve(&cut, &lines, g, points)
        })
        .collect();
    // Each resolved bundle's lines take the place of its first line.
    let mut replace: Vec<Option<Vec<Resolved>>> = vec![None; lines.len()];
    let mut gone = vec![false; lines.len()];
    for (g, r) in groups.iter().zip(resolved) {
        if let Some(r) = r {
            g.iter().for_each(|&i| gone[i] = true);
            replace[g[0]] = Some(r);
        }
    }
    let mut out = JointLines::default();
    for (((i, l), s), w) in lines.into_iter().enumerate().zip(samples).zip(shapes) {
        if let Some(r) = replace[i].take() {
            for x in r {
                out.lines.push(x.line);
                out.samples.push(x.samples);
                out.profiled.push(true);
                out.shape.push(Some(x.shape));
                out.cov.push(Some(x.cov));
            }
        } else if !gone[i] {
            out.lines.push(l);
            out.samples.push(s);
            out.profiled.push(w.is_some());
            out.shape.push(w);
            out.cov.push(None);
        }
    }
    out
}

#[cfg(test)]
mod tests;
