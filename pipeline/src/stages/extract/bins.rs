//! The line pixels binned by radius and polar angle about A_i, so that the
//! pixels near a line are found without scanning them all.

use super::FramePoint;
use crate::stages::hough::atan2_approx;

/// The points binned by radius and polar angle φ about the origin: rings
/// `R_BIN` pixels wide, each cut into `BINS` equal sectors over [−π, π),
/// each bin listing its points in index order (a counting sort). A line's
/// points at radius r lie at φ = θ + acos(ρ / r), so each ring is searched
/// only over its own narrow sector range. φ comes from [`atan2_approx`];
/// queries widen their range by a whole sector each side, far more than
/// its error, and the caller tests every candidate exactly.
pub(super) struct Sorted {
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

    pub(super) fn new(points: &[FramePoint]) -> Self {
        let radius = |p: &FramePoint| (p.pos.0.x * p.pos.0.x + p.pos.0.y * p.pos.0.y).sqrt();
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
                (ring * BINS + Self::sector_of(atan2_approx(p.pos.0.y, p.pos.0.x))) as u32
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
    pub(super) fn candidates(&self, theta: f64, rho: f64, band: f64, out: &mut Vec<usize>) {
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

#[cfg(test)]
mod tests {
    use super::*;
    use model::frame::DiscPoint;
    use nalgebra::Point2;
    use proptest::prelude::*;

    fn point(x: f64, y: f64) -> FramePoint {
        FramePoint {
            pos: DiscPoint(Point2::new(x, y)),
            w: 1.0,
            normal: None,
        }
    }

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
                .map(|(x, y)| point(x, y))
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
                let (x, y) = (p.pos.0.x, p.pos.0.y);
                let member = (x * c + y * s - rho).abs() <= band && -x * s + y * c > 0.0;
                prop_assert!(
                    !member || got.binary_search(&k).is_ok(),
                    "point {} at ({:.2}, {:.2}) missed", k, x, y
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
                point((rho + e) * c - lam * s, (rho + e) * s + lam * c)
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
