//! Trajectory lines from line pixels: iterative Hough peak extraction and
//! inertia-axis refinement (docs/model.md §9 and §10).
//!
//! Main types:
//! - [`ExtractOptions`]: Hough cells, thresholds, refinement windows;
//! - [`Refinement`]: the outcome of one principal-axis fit, a line or the
//!   reason there is none;
//! - [`FittedLine`]: one identified line ([`PolarLine`]) with its member
//!   pixels;
//! - [`ExtractScratch`]: the buffers of one extraction, reused from one
//!   measurement to the next.
//!
//! The loop takes the accumulator's global maximum (a lazy max-heap: votes
//! only ever decrease, so a popped cell whose count is still current is the
//! true maximum), gathers the unassigned pixels in a band about the cell's
//! line, refines the line by the principal axis of those pixels (weighted by
//! strength, at their sub-pixel positions), re-gathers in a thinner band,
//! and on acceptance subtracts the members' votes before the next peak.
//! The pixels near a line are found through the bins of [`bins`].

mod bins;

use std::cmp::Reverse;
use std::collections::BinaryHeap;
use std::time::Instant;

use model::frame::Line;

use super::hough::{HoughSpace, Vote, VoteLists};
use super::{FramePoint, PolarLine};
use bins::Sorted;

/// Settings of the extraction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExtractOptions {
    /// Hough θ cell, radians.
    pub theta_cell_rad: f64,
    /// Hough ρ cell, pixels.
    pub rho_cell_px: f64,
    /// ρ range from the outlet-angle bounds, pixels.
    pub rho_min_px: f64,
    pub rho_max_px: f64,
    /// Fewest member pixels of an accepted line.
    pub min_pixels: usize,
    /// Peak threshold in Poisson σ above the mean count of the non-empty
    /// cells: `μ + k √μ`.
    pub peak_k: f64,
    /// Half-width of the band gathered about a Hough cell's line, pixels.
    pub band_px: f64,
    /// Half-width of the band about a refined line, pixels.
    pub refine_band_px: f64,
    /// Inertia-axis refinement (false: keep the Hough cell's line).
    pub refine: bool,
    /// Smallest ratio of member pixels to the segment's length in pixels:
    /// a streak is a continuous line, accidental alignments are sparse.
    pub min_fill: f64,
    /// Largest RMS distance of the members from the refined line, pixels.
    pub max_rms_px: f64,
    /// Stop after this many lines.
    pub max_lines: usize,
    /// Each pixel votes only for θ_T within this of its local normal
    /// (radians; `None`: over the whole ρ window).
    pub orientation_tol_rad: Option<f64>,
    /// Most votes the lists may hold (4 bytes each).
    pub max_votes: usize,
}

/// The points would cast more than `limit` votes: the extraction stopped
/// before its lists grew past it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TooManyVotes {
    pub points: usize,
    pub limit: usize,
}

/// One identified line, members moving along its direction `d`.
#[derive(Debug, Clone, PartialEq)]
pub struct FittedLine {
    pub line: PolarLine,
    /// Indices (into the caller's pixel list) of the members.
    pub members: Vec<usize>,
    /// Range of `λ = p·d` over the members.
    pub lam_min: f64,
    pub lam_max: f64,
    /// RMS distance of the members from the line, pixels.
    pub rms_px: f64,
}

/// What the extraction did, for diagnostics.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ExtractStats {
    pub total_votes: u64,
    pub cell_threshold: f64,
    pub peaks_examined: usize,
    pub peaks_rejected: usize,
    pub hough_ms: f64,
    pub refine_ms: f64,
}

/// Why a principal-axis fit gave no line.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FailReason {
    /// Fewer than two members, or no positive total weight.
    Degenerate,
    /// The centroid lies at λ < 0: the same line travelled towards the
    /// disc, not an outlet path of a ccw disc.
    Inward,
    /// The fit is not a number (non-finite input).
    NotFinite,
}

/// The outcome of one principal-axis fit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Refinement {
    /// The axis, with `ρ ≥ 0` and θ_T in [0, 2π).
    Refined(PolarLine),
    Failed(FailReason),
}

/// The buffers of one extraction: the votes, their cell lists, the
/// accumulator and the per-pixel and per-cell flags. Every one is emptied
/// or zeroed before use.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ExtractScratch {
    votes: Vec<Vote>,
    lists: VoteLists,
    acc: Vec<u32>,
    assigned: Vec<bool>,
    rejected: Vec<bool>,
}

/// Members of `line`: unassigned candidates with `λ > 0` within `band` of
/// it, in index order.
fn gather(
    points: &[FramePoint],
    assigned: &[bool],
    cand: &[usize],
    line: &Line,
    band: f64,
) -> Vec<usize> {
    let mut m: Vec<usize> = cand
        .iter()
        .copied()
        .filter(|&k| {
            let p = points[k].pos;
            !assigned[k] && line.distance(p).abs() <= band && line.along(p) > 0.0
        })
        .collect();
    m.sort_unstable();
    m
}

/// Principal axis of the weighted points `members`: `(θ_T, ρ)` with
/// `ρ ≥ 0` (docs/model.md §10).
pub fn principal_axis(points: &[FramePoint], members: &[usize]) -> Refinement {
    let (mut sw, mut sx, mut sy) = (0.0, 0.0, 0.0);
    for &k in members {
        let p = &points[k];
        sw += p.w;
        sx += p.w * p.pos.0.x;
        sy += p.w * p.pos.0.y;
    }
    if sw.is_nan() || sw <= 0.0 || members.len() < 2 {
        return Refinement::Failed(FailReason::Degenerate);
    }
    let (cx, cy) = (sx / sw, sy / sw);
    let (mut cxx, mut cyy, mut cxy) = (0.0, 0.0, 0.0);
    for &k in members {
        let p = &points[k];
        let (dx, dy) = (p.pos.0.x - cx, p.pos.0.y - cy);
        cxx += p.w * dx * dx;
        cyy += p.w * dy * dy;
        cxy += p.w * dx * dy;
    }
    // Direction of largest inertia: the line's direction d = (cos β, sin β).
    let beta = 0.5 * (2.0 * cxy).atan2(cxx - cyy);
    // d = (−sin θ, cos θ) ⇒ θ = β − π/2.
    let mut theta = beta - std::f64::consts::FRAC_PI_2;
    let mut rho = cx * theta.cos() + cy * theta.sin();
    if rho < 0.0 {
        theta += std::f64::consts::PI;
        rho = -rho;
    }
    // The granules move outward along +d: the centroid has λ > 0.
    let lam = -cx * theta.sin() + cy * theta.cos();
    if lam < 0.0 {
        return Refinement::Failed(FailReason::Inward);
    }
    let theta = theta.rem_euclid(std::f64::consts::TAU);
    if !theta.is_finite() {
        return Refinement::Failed(FailReason::NotFinite);
    }
    Refinement::Refined(PolarLine::new(theta, rho))
}

/// `(λ_min, λ_max, RMS distance)` of the members about `line`.
fn line_stats(points: &[FramePoint], members: &[usize], line: &Line) -> (f64, f64, f64) {
    let (mut lo, mut hi, mut ss) = (f64::INFINITY, f64::NEG_INFINITY, 0.0);
    for &k in members {
        let p = points[k].pos;
        let lam = line.along(p);
        lo = lo.min(lam);
        hi = hi.max(lam);
        let e = line.distance(p);
        ss += e * e;
    }
    (lo, hi, (ss / members.len().max(1) as f64).sqrt())
}

/// Refines and tests the line of one Hough cell (docs/model.md §10): the
/// accepted line with its members, or `None`. `cand` is a buffer.
fn examine(
    points: &[FramePoint],
    assigned: &[bool],
    sorted: &Sorted,
    cell: PolarLine,
    opts: &ExtractOptions,
    cand: &mut Vec<usize>,
) -> Option<FittedLine> {
    let mut line = cell;
    // The pool: pixels within band + refine band of the cell's line. The
    // refined line stays within a pixel or so of the cell's, so its thin
    // window is gathered from the pool instead of the whole φ window.
    let wide = opts.band_px + opts.refine_band_px + 1.0;
    sorted.candidates(line.theta_t, line.rho(), wide, cand);
    let pool = gather(points, assigned, cand, &line.line, wide);
    let mut members = gather(points, assigned, &pool, &line.line, opts.band_px);
    if members.len() < opts.min_pixels {
        return None;
    }
    if opts.refine {
        for _ in 0..4 {
            match principal_axis(points, &members) {
                Refinement::Refined(l) => line = l,
                Refinement::Failed(_) => return None,
            }
            let next = gather(points, assigned, &pool, &line.line, opts.refine_band_px);
            let stable = next == members;
            members = next;
            if members.len() < opts.min_pixels {
                return None;
            }
            if stable {
                break;
            }
        }
        match principal_axis(points, &members) {
            Refinement::Refined(l) => line = l,
            Refinement::Failed(_) => return None,
        }
    }
    let (lam_min, lam_max, mut rms) = line_stats(points, &members, &line.line);
    if !opts.refine {
        // The quality of a Hough-only line is judged by the members'
        // straightness (about their own axis), not by the cell's offset.
        if let Refinement::Refined(axis) = principal_axis(points, &members) {
            rms = line_stats(points, &members, &axis.line).2;
        }
    }
    let fill = members.len() as f64 / (lam_max - lam_min + 1.0);
    let accepted =
        members.len() >= opts.min_pixels && fill >= opts.min_fill && rms <= opts.max_rms_px;
    accepted.then_some(FittedLine {
        line,
        members,
        lam_min,
        lam_max,
        rms_px: rms,
    })
}

/// The accumulator of every point's votes, with the vote lists in
/// `scratch`; returns the Hough space and the peak threshold
/// `max(min_pixels / 2, μ + k √μ)` over the non-empty cells.
fn accumulate(
    points: &[FramePoint],
    opts: &ExtractOptions,
    scratch: &mut ExtractScratch,
    stats: &mut ExtractStats,
) -> Result<HoughSpace, TooManyVotes> {
    let mut hs = HoughSpace::with_buffer(
        opts.theta_cell_rad,
        opts.rho_min_px,
        opts.rho_max_px,
        opts.rho_cell_px,
        std::mem::take(&mut scratch.acc),
    );
    hs.set_orientation_tol(opts.orientation_tol_rad);
    let votes = &mut scratch.votes;
    votes.clear();
    votes.extend(points.iter().map(|p| Vote {
        x: p.pos.0.x,
        y: p.pos.0.y,
        normal: p.normal,
    }));
    if !hs.cell_lists(votes, &mut scratch.lists, opts.max_votes) {
        scratch.acc = hs.into_buffer();
        return Err(TooManyVotes {
            points: points.len(),
            limit: opts.max_votes,
        });
    }
    for &c in &scratch.lists.cells {
        hs.acc[c as usize] += 1;
    }
    stats.total_votes = scratch.lists.cells.len() as u64;
    let (mut nz, mut sum) = (0usize, 0u64);
    for &a in &hs.acc {
        if a > 0 {
            nz += 1;
            sum += a as u64;
        }
    }
    let mu = if nz > 0 { sum as f64 / nz as f64 } else { 0.0 };
    stats.cell_threshold = (0.5 * opts.min_pixels as f64).max(mu + opts.peak_k * mu.sqrt());
    Ok(hs)
}

/// Runs the extraction on the points, with the buffers of `scratch`; an
/// error when the vote lists would pass `opts.max_votes`.
pub fn extract(
    points: &[FramePoint],
    opts: &ExtractOptions,
    scratch: &mut ExtractScratch,
) -> Result<(Vec<FittedLine>, ExtractStats), TooManyVotes> {
    let mut stats = ExtractStats::default();
    let t0 = Instant::now();
    let mut hs = accumulate(points, opts, scratch, &mut stats)?;
    let thr = stats.cell_threshold;
    let mut heap: BinaryHeap<(u32, Reverse<usize>)> = hs
        .acc
        .iter()
        .enumerate()
        .filter(|(_, a)| **a as f64 >= thr)
        .map(|(k, a)| (*a, Reverse(k)))
        .collect();
    let sorted = Sorted::new(points);
    let ExtractScratch {
        lists,
        assigned,
        rejected,
        ..
    } = scratch;
    crate::scratch::reset_zeroed(assigned, points.len());
    crate::scratch::reset_zeroed(rejected, hs.acc.len());
    let mut lines = Vec::new();
    let mut cand = Vec::new();
    let mut refine_time = 0.0;
    while let Some((count, Reverse(cell))) = heap.pop() {
        if lines.len() >= opts.max_lines {
            break;
        }
        let now = hs.acc[cell];
        if now != count {
            if now as f64 >= thr {
                heap.push((now, Reverse(cell)));
            }
            continue;
        }
        if rejected[cell] {
            continue;
        }
        stats.peaks_examined += 1;
        let (i, j) = (cell / hs.n_rho, cell % hs.n_rho);
        let tr = Instant::now();
        let fitted = examine(
            points,
            assigned,
            &sorted,
            PolarLine::new(hs.theta(i), hs.rho(j)),
            opts,
            &mut cand,
        );
        refine_time += tr.elapsed().as_secs_f64();
        let Some(fitted) = fitted else {
            rejected[cell] = true;
            stats.peaks_rejected += 1;
            continue;
        };
        for &k in &fitted.members {
            assigned[k] = true;
            for &c in &lists.cells[lists.offsets[k]..lists.offsets[k + 1]] {
                hs.acc[c as usize] -= 1;
            }
        }
        lines.push(fitted);
    }
    scratch.acc = hs.into_buffer();
    let total = t0.elapsed().as_secs_f64();
    stats.refine_ms = refine_time * 1e3;
    stats.hough_ms = (total - refine_time) * 1e3;
    Ok((lines, stats))
}
