//! Trajectory lines from line pixels: iterative Hough peak extraction and
//! inertia-axis refinement (MODEL.md §8.3).
//!
//! Main types:
//! - [`FramePoint`]: a line pixel in the frame seen from above (origin A_i,
//!   mirrored for a cw disc), with its strength;
//! - [`ExtractOptions`]: Hough cells, thresholds, refinement windows;
//! - [`FittedLine`]: one identified line with its member pixels.
//!
//! The loop takes the accumulator's global maximum (a lazy max-heap: votes
//! only ever decrease, so a popped cell whose count is still current is the
//! true maximum), gathers the unassigned pixels in a band about the cell's
//! line, refines the line by the principal axis of those pixels (weighted by
//! strength, at their sub-pixel positions), re-gathers in a thinner band,
//! and on acceptance subtracts the members' votes before the next peak.

use std::cmp::Reverse;
use std::collections::BinaryHeap;
use std::time::Instant;

use nalgebra::UnitVector2;

use crate::hough::{HoughSpace, Vote, atan2_approx};

/// A line pixel in the ccw frame seen from above, in ideal pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FramePoint {
    pub x: f64,
    pub y: f64,
    /// Line strength: the weight of the pixel in the refinement.
    pub w: f64,
    /// Local line normal in the frame (up to sign), if known.
    pub normal: Option<UnitVector2<f64>>,
    /// Index of the pixel in the caller's list.
    pub index: usize,
}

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
}

/// One identified line, `x cos θ_T + y sin θ_T = ρ`, members moving along
/// `d = (−sin θ_T, cos θ_T)`.
#[derive(Debug, Clone, PartialEq)]
pub struct FittedLine {
    pub theta_t: f64,
    pub rho: f64,
    /// Indices (into the caller's pixel list) of the members.
    pub members: Vec<usize>,
    /// Range of `λ = p·d` over the members.
    pub lam_min: f64,
    pub lam_max: f64,
    /// RMS distance of the members from the line, pixels.
    pub rms_px: f64,
    /// Votes of the Hough cell the line came from.
    pub votes: u32,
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

/// The points binned by radius and polar angle φ about the origin: rings
/// `R_BIN` pixels wide, each cut into `BINS` equal sectors over [−π, π),
/// each bin listing its points in index order (a counting sort). A line's
/// points at radius r lie at φ = θ + acos(ρ / r), so each ring is searched
/// only over its own narrow sector range. φ comes from [`atan2_approx`];
/// queries widen their range by a whole sector each side, far more than
/// its error, and the caller tests every candidate exactly.
struct Sorted {
    /// `order[start[k]..start[k + 1]]`: the points of bin `k = ring · BINS +
    /// sector`.
    start: Vec<u32>,
    order: Vec<usize>,
    /// Radius of ring 0's inner edge, and the number of rings.
    r0: f64,
    rings: usize,
    /// The largest radius: the last ring reaches it (the ring count is
    /// capped, so the last ring may be wider than the others).
    r_max: f64,
}

/// Sectors of [`Sorted`]: about 0.35° each.
const BINS: usize = 1024;

/// Width of the rings of [`Sorted`], pixels.
const R_BIN: f64 = 16.0;

impl Sorted {
    fn bin_width() -> f64 {
        std::f64::consts::TAU / BINS as f64
    }

    /// The sector of an angle in [−π, π] (π joins the last sector).
    fn sector_of(phi: f64) -> usize {
        (((phi + std::f64::consts::PI) / Self::bin_width()) as usize).min(BINS - 1)
    }

    fn new(points: &[FramePoint]) -> Self {
        let radius = |p: &FramePoint| (p.x * p.x + p.y * p.y).sqrt();
        let (r_lo, r_hi) = points.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), p| {
            let r = radius(p);
            (lo.min(r), hi.max(r))
        });
        let r0 = if r_lo.is_finite() { r_lo } else { 0.0 };
        let rings = (((r_hi - r0) / R_BIN) as usize + 1).min(512);
        let keys: Vec<u32> = points
            .iter()
            .map(|p| {
                let ring = (((radius(p) - r0) / R_BIN) as usize).min(rings - 1);
                (ring * BINS + Self::sector_of(atan2_approx(p.y, p.x))) as u32
            })
            .collect();
        let mut start = vec![0u32; rings * BINS + 1];
        for &k in &keys {
            start[k as usize + 1] += 1;
        }
        for k in 0..rings * BINS {
            start[k + 1] += start[k];
        }
        let mut next = start.clone();
        let mut order = vec![0usize; points.len()];
        for (i, &k) in keys.iter().enumerate() {
            order[next[k as usize] as usize] = i;
            next[k as usize] += 1;
        }
        Sorted {
            start,
            order,
            r0,
            rings,
            r_max: r_hi,
        }
    }

    /// Every point index whose radius and polar angle allow it to lie on
    /// the line's λ > 0 branch within `band` pixels (and some more: the
    /// caller tests each).
    fn candidates(&self, theta: f64, rho: f64, band: f64, out: &mut Vec<usize>) {
        out.clear();
        if self.order.is_empty() {
            return;
        }
        let (bw, pi) = (Self::bin_width(), std::f64::consts::PI);
        for ring in 0..self.rings {
            // A point at radius r ∈ [a, b] within `band` of the line has
            // p·n = ρ' ∈ [ρ − band, ρ + band] and, on the λ > 0 branch,
            // φ = θ + acos(ρ' / r): acos falls as ρ' / r grows, so φ's
            // extremes are at the extremes of ρ' / r (a positive numerator
            // is largest over a, a negative one over b). The radii are
            // widened by a hair for rounding at the ring edges.
            let a = ((self.r0 + ring as f64 * R_BIN) * (1.0 - 1e-9)).max(1e-9);
            let outer = if ring + 1 == self.rings {
                self.r_max.max(self.r0 + (ring + 1) as f64 * R_BIN)
            } else {
                self.r0 + (ring + 1) as f64 * R_BIN
            };
            let b = outer * (1.0 + 1e-9);
            let (top, bottom) = (rho + band, rho - band);
            let ratio_max = top / if top >= 0.0 { a } else { b };
            let ratio_min = bottom / if bottom >= 0.0 { b } else { a };
            let lo = theta + ratio_max.clamp(-1.0, 1.0).acos();
            let hi = theta + ratio_min.clamp(-1.0, 1.0).acos();
            // Whole sectors from the one before `lo` to the one after `hi`,
            // the range wrapping at most once.
            let s_lo = ((lo + pi) / bw).floor() - 1.0;
            let s_hi = ((hi + pi) / bw).floor() + 1.0;
            let base = ring * BINS;
            let mut take = |s0: usize, s1: usize| {
                let (i0, i1) = (self.start[base + s0], self.start[base + s1]);
                out.extend_from_slice(&self.order[i0 as usize..i1 as usize]);
            };
            // (A NaN bound also takes every sector.)
            if (s_hi - s_lo + 1.0).partial_cmp(&(BINS as f64)) != Some(std::cmp::Ordering::Less) {
                take(0, BINS);
                continue;
            }
            let first = (s_lo as i64).rem_euclid(BINS as i64) as usize;
            let count = (s_hi - s_lo) as usize + 1;
            if first + count <= BINS {
                take(first, first + count);
            } else {
                take(first, BINS);
                take(0, first + count - BINS);
            }
        }
    }
}

/// Members of the line `(θ, ρ)`: unassigned candidates with `λ > 0` within
/// `band` of it.
fn gather(
    points: &[FramePoint],
    assigned: &[bool],
    cand: &[usize],
    theta: f64,
    rho: f64,
    band: f64,
) -> Vec<usize> {
    let (s, c) = theta.sin_cos();
    let mut m: Vec<usize> = cand
        .iter()
        .copied()
        .filter(|&k| {
            let p = &points[k];
            !assigned[k] && (p.x * c + p.y * s - rho).abs() <= band && -p.x * s + p.y * c > 0.0
        })
        .collect();
    m.sort_unstable();
    m
}

/// Principal axis of weighted points: `(θ_T, ρ)` with `ρ ≥ 0`.
pub fn principal_axis(points: &[FramePoint], members: &[usize]) -> Option<(f64, f64)> {
    let (mut sw, mut sx, mut sy) = (0.0, 0.0, 0.0);
    for &k in members {
        let p = &points[k];
        sw += p.w;
        sx += p.w * p.x;
        sy += p.w * p.y;
    }
    if sw.is_nan() || sw <= 0.0 || members.len() < 2 {
        return None;
    }
    let (cx, cy) = (sx / sw, sy / sw);
    let (mut cxx, mut cyy, mut cxy) = (0.0, 0.0, 0.0);
    for &k in members {
        let p = &points[k];
        let (dx, dy) = (p.x - cx, p.y - cy);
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
        // Same line, other direction of travel: not a ccw outlet path.
        return Some((f64::NAN, f64::NAN));
    }
    Some((theta.rem_euclid(std::f64::consts::TAU), rho))
}

fn line_stats(points: &[FramePoint], members: &[usize], theta: f64, rho: f64) -> (f64, f64, f64) {
    let (s, c) = theta.sin_cos();
    let (mut lo, mut hi, mut ss) = (f64::INFINITY, f64::NEG_INFINITY, 0.0);
    for &k in members {
        let p = &points[k];
        let lam = -p.x * s + p.y * c;
        lo = lo.min(lam);
        hi = hi.max(lam);
        let e = p.x * c + p.y * s - rho;
        ss += e * e;
    }
    (lo, hi, (ss / members.len().max(1) as f64).sqrt())
}

/// Runs the extraction on the points.
pub fn extract(points: &[FramePoint], opts: &ExtractOptions) -> (Vec<FittedLine>, ExtractStats) {
    let mut stats = ExtractStats::default();
    let t0 = Instant::now();
    let mut hs = HoughSpace::new(
        opts.theta_cell_rad,
        opts.rho_min_px,
        opts.rho_max_px,
        opts.rho_cell_px,
    );
    hs.set_orientation_tol(opts.orientation_tol_rad);
    let mut votes = crate::pool::take_empty::<Vote>(points.len());
    votes.extend(points.iter().map(|p| Vote {
        x: p.x,
        y: p.y,
        normal: p.normal,
    }));
    let (vote_cells, vote_offsets) = hs.cell_lists(&votes);
    for &c in &vote_cells {
        hs.acc[c as usize] += 1;
    }
    stats.total_votes = vote_cells.len() as u64;
    let (mut nz, mut sum) = (0usize, 0u64);
    for &a in &hs.acc {
        if a > 0 {
            nz += 1;
            sum += a as u64;
        }
    }
    let mu = if nz > 0 { sum as f64 / nz as f64 } else { 0.0 };
    let thr = (0.5 * opts.min_pixels as f64).max(mu + opts.peak_k * mu.sqrt());
    stats.cell_threshold = thr;
    let mut heap: BinaryHeap<(u32, Reverse<usize>)> = hs
        .acc
        .iter()
        .enumerate()
        .filter(|(_, a)| **a as f64 >= thr)
        .map(|(k, a)| (*a, Reverse(k)))
        .collect();
    let sorted = Sorted::new(points);
    let mut assigned = vec![false; points.len()];
    let mut rejected = vec![false; hs.acc.len()];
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
        let (mut theta, mut rho) = (hs.theta(i), hs.rho(j));
        let tr = Instant::now();
        // The pool: pixels within band + refine band of the cell's line. The
        // refined line stays within a pixel or so of the cell's, so its thin
        // window is gathered from the pool instead of the whole φ window.
        let wide = opts.band_px + opts.refine_band_px + 1.0;
        sorted.candidates(theta, rho, wide, &mut cand);
        let pool = gather(points, &assigned, &cand, theta, rho, wide);
        let mut members = gather(points, &assigned, &pool, theta, rho, opts.band_px);
        let mut ok = members.len() >= opts.min_pixels;
        if ok && opts.refine {
            for _ in 0..4 {
                match principal_axis(points, &members) {
                    Some((t, r)) if t.is_finite() => {
                        theta = t;
                        rho = r;
                    }
                    _ => {
                        ok = false;
                        break;
                    }
                }
                let next = gather(points, &assigned, &pool, theta, rho, opts.refine_band_px);
                let stable = next == members;
                members = next;
                if members.len() < opts.min_pixels {
                    ok = false;
                    break;
                }
                if stable {
                    break;
                }
            }
            if ok {
                match principal_axis(points, &members) {
                    Some((t, r)) if t.is_finite() => {
                        theta = t;
                        rho = r;
                    }
                    _ => ok = false,
                }
            }
        }
        let (lam_min, lam_max, mut rms) = line_stats(points, &members, theta, rho);
        if ok && !opts.refine {
            // The quality of a Hough-only line is judged by the members'
            // straightness (about their own axis), not by the cell's offset.
            if let Some((t, r)) = principal_axis(points, &members).filter(|(t, _)| t.is_finite()) {
                rms = line_stats(points, &members, t, r).2;
            }
        }
        if ok {
            let fill = members.len() as f64 / (lam_max - lam_min + 1.0);
            ok =
                members.len() >= opts.min_pixels && fill >= opts.min_fill && rms <= opts.max_rms_px;
        }
        refine_time += tr.elapsed().as_secs_f64();
        if !ok {
            rejected[cell] = true;
            stats.peaks_rejected += 1;
            continue;
        }
        for &k in &members {
            assigned[k] = true;
            for &c in &vote_cells[vote_offsets[k]..vote_offsets[k + 1]] {
                hs.acc[c as usize] -= 1;
            }
        }
        lines.push(FittedLine {
            theta_t: theta,
            rho,
            members,
            lam_min,
            lam_max,
            rms_px: rms,
            votes: count,
        });
    }
    crate::pool::recycle_buffer(votes);
    crate::pool::recycle_buffer(vote_cells);
    crate::pool::recycle_buffer(vote_offsets);
    let total = t0.elapsed().as_secs_f64();
    stats.refine_ms = refine_time * 1e3;
    stats.hough_ms = (total - refine_time) * 1e3;
    (lines, stats)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        /// The binned candidates hold every point within the band of the
        /// line on its λ > 0 branch, as a brute-force scan finds them.
        #[test]
        fn binned_candidates_hold_every_band_member(
            pts in proptest::collection::vec((0.0f64..std::f64::consts::TAU, 300.0f64..700.0), 1..400),
            theta in 0.0f64..std::f64::consts::TAU,
            rho in -50.0f64..400.0,
            band in 0.5f64..6.0,
            on_line in proptest::collection::vec((250.0f64..800.0, -8.0f64..8.0), 0..100),
        ) {
            // Random points, and points near the line itself.
            let (c, s) = (theta.cos(), theta.sin());
            let mut points: Vec<FramePoint> = pts
                .iter()
                .map(|&(phi, r)| (r * phi.cos(), r * phi.sin()))
                .chain(on_line.iter().map(|&(lam, e)| {
                    (
                        (rho + e) * c - lam * s,
                        (rho + e) * s + lam * c,
                    )
                }))
                .enumerate()
                .map(|(index, (x, y))| FramePoint { x, y, w: 1.0, normal: None, index })
                .collect();
            points.truncate(500);
            let sorted = Sorted::new(&points);
            let mut cand = Vec::new();
            sorted.candidates(theta, rho, band, &mut cand);
            let mut got = cand.clone();
            got.sort_unstable();
            got.dedup();
            prop_assert_eq!(got.len(), cand.len(), "a candidate listed twice");
            for (k, p) in points.iter().enumerate() {
                let member = (p.x * c + p.y * s - rho).abs() <= band && -p.x * s + p.y * c > 0.0;
                prop_assert!(
                    !member || got.binary_search(&k).is_ok(),
                    "point {} at ({:.2}, {:.2}) missed", k, p.x, p.y
                );
            }
        }
    }

    #[test]
    fn capped_rings_still_hold_far_points() {
        // Radii from 300 to 20,000 px: more rings than the cap, so the last
        // ring is wide; points along a line must all be found.
        let (theta, rho) = (0.7f64, 120.0);
        let (c, s) = (theta.cos(), theta.sin());
        let points: Vec<FramePoint> = (0..400)
            .map(|k| {
                let lam = 300.0 + 50.0 * k as f64;
                let e = if k % 2 == 0 { 0.8 } else { -0.8 };
                FramePoint {
                    x: (rho + e) * c - lam * s,
                    y: (rho + e) * s + lam * c,
                    w: 1.0,
                    normal: None,
                    index: k,
                }
            })
            .collect();
        let sorted = Sorted::new(&points);
        assert!(sorted.rings == 512, "{} rings", sorted.rings);
        let mut cand = Vec::new();
        sorted.candidates(theta, rho, 1.0, &mut cand);
        cand.sort_unstable();
        assert_eq!(cand, (0..400).collect::<Vec<_>>());
    }
}
