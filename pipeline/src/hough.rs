//! The polar Hough transform about the disc centre (MODEL.md §8.3).
//!
//! Points are given in the frame "seen from above" with origin at the disc
//! centre's image A_i, mirrored for a clockwise disc so the geometry is
//! always that of a ccw disc. A line `(θ_T, ρ)` has normal
//! `n = (cos θ_T, sin θ_T)` and direction `d = (−sin θ_T, cos θ_T)`; a
//! granule leaving the vane circle moves along `+d`, so a streak's points
//! have `λ = p·d > 0`. ρ is bounded by the outlet-angle bounds, so a point
//! at polar `(r, φ)` votes only over the narrow window
//! `θ_T = φ − acos(ρ / r)`, `ρ ∈ [ρ_min, ρ_max]`.
//!
//! Main types: [`HoughSpace`] (cells and accumulator), with
//! [`HoughSpace::vote`] (the fast windowed vote) and
//! [`HoughSpace::vote_reference`] (votes over every θ_T, for tests).

use std::f64::consts::TAU;

/// The accumulator: `n_theta` cells over `[0, 2π)`, `n_rho` cells over
/// `[rho_min, rho_max)`.
#[derive(Debug, Clone, PartialEq)]
pub struct HoughSpace {
    pub n_theta: usize,
    pub theta_cell: f64,
    pub rho_min: f64,
    pub rho_max: f64,
    pub rho_cell: f64,
    pub n_rho: usize,
    cos: Vec<f64>,
    sin: Vec<f64>,
    /// Votes, `acc[i_theta * n_rho + i_rho]`.
    pub acc: Vec<u32>,
    /// When set, a point with a known normal angle β votes only for θ_T
    /// within this many radians of β (modulo π): the local orientation of
    /// the line pixel, which cuts the votes several-fold.
    pub orientation_tol: Option<f64>,
}

/// One voting point: position in the frame and the angle of its local
/// normal (modulo π; NaN when unknown).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Vote {
    pub x: f64,
    pub y: f64,
    pub normal: f64,
}

impl HoughSpace {
    /// Cells of about `theta_cell` radians and `rho_cell` pixels.
    pub fn new(theta_cell: f64, rho_min: f64, rho_max: f64, rho_cell: f64) -> Self {
        let n_theta = (TAU / theta_cell).round().max(8.0) as usize;
        let theta_cell = TAU / n_theta as f64;
        let n_rho = ((rho_max - rho_min) / rho_cell).ceil().max(1.0) as usize;
        let (sin, cos): (Vec<f64>, Vec<f64>) = (0..n_theta)
            .map(|i| Self::theta_of(theta_cell, i).sin_cos())
            .unzip();
        HoughSpace {
            n_theta,
            theta_cell,
            rho_min,
            rho_max,
            rho_cell,
            n_rho,
            cos,
            sin,
            acc: vec![0; n_theta * n_rho],
            orientation_tol: None,
        }
    }

    /// True when θ column `i` agrees with the normal whose cosine and sine
    /// are `cb`, `sb`: |cos(θ_i − β)| ≥ cos(tol), i.e. within tol modulo π.
    #[inline]
    fn orientation_ok(&self, i: usize, cb: f64, sb: f64, cos_tol: f64) -> bool {
        (self.cos[i] * cb + self.sin[i] * sb).abs() >= cos_tol
    }

    /// The orientation test's constants for a point: `(cos β, sin β, cos tol)`,
    /// or a test that always passes.
    #[inline]
    fn orientation_of(&self, beta: f64) -> (f64, f64, f64) {
        match self.orientation_tol {
            Some(tol) if beta.is_finite() => {
                let (sb, cb) = beta.sin_cos();
                (cb, sb, tol.cos())
            }
            _ => (0.0, 0.0, 0.0),
        }
    }

    fn theta_of(cell: f64, i: usize) -> f64 {
        (i as f64 + 0.5) * cell
    }

    /// Centre angle of θ cell `i`.
    pub fn theta(&self, i: usize) -> f64 {
        Self::theta_of(self.theta_cell, i)
    }

    /// Centre distance of ρ cell `j`.
    pub fn rho(&self, j: usize) -> f64 {
        self.rho_min + (j as f64 + 0.5) * self.rho_cell
    }

    /// The cell a point votes for in θ column `i`, if any.
    #[inline]
    fn cell(&self, i: usize, x: f64, y: f64, inv_cell: f64) -> Option<usize> {
        let (c, s) = (self.cos[i], self.sin[i]);
        let rho = x * c + y * s;
        let lam = -x * s + y * c;
        if lam <= 0.0 || rho < self.rho_min || rho >= self.rho_max {
            return None;
        }
        let j = ((rho - self.rho_min) * inv_cell) as usize;
        (j < self.n_rho).then_some(j)
    }

    /// θ columns the point can vote in: those of `φ − acos(ρ/r)` for
    /// `ρ ∈ [rho_min, min(rho_max, r)]`, widened by one cell each side so
    /// the per-cell test decides at the edges. Returns the first column
    /// (possibly negative: columns wrap) and the count.
    #[inline]
    fn window(&self, x: f64, y: f64, beta: f64) -> (i64, i64) {
        let r = (x * x + y * y).sqrt();
        if r <= self.rho_min.max(0.0) {
            return (0, 0);
        }
        let phi = y.atan2(x);
        let mut lo = phi - (self.rho_min.max(0.0) / r).min(1.0).acos();
        let mut hi = phi - (self.rho_max / r).min(1.0).acos();
        // The orientation window β + kπ ± tol nearest the ρ window; only one
        // can meet it while tol < π/4 (the ρ window is narrower than π/2).
        if let Some(tol) = self.orientation_tol
            && beta.is_finite()
            && tol < std::f64::consts::FRAC_PI_4
        {
            let pi = std::f64::consts::PI;
            let k = ((0.5 * (lo + hi) - beta) / pi).round();
            let b = beta + k * pi;
            lo = lo.max(b - tol);
            hi = hi.min(b + tol);
            if hi < lo - 2.0 * self.theta_cell {
                return (0, 0);
            }
        }
        let i_lo = (lo / self.theta_cell - 0.5).floor() as i64 - 1;
        let i_hi = (hi / self.theta_cell - 0.5).ceil() as i64 + 1;
        (i_lo, (i_hi - i_lo + 1).clamp(0, self.n_theta as i64))
    }

    /// Adds (`delta = 1`) or removes (`delta = −1`) a point's votes.
    pub fn vote(&mut self, p: &Vote, delta: i32) {
        let mut buf = Vec::new();
        self.cells_of(p, &mut buf);
        for c in buf {
            self.acc[c] = self.acc[c].wrapping_add_signed(delta);
        }
    }

    /// The cells a point votes for (fast window), in θ order.
    pub fn cells_of(&self, p: &Vote, out: &mut Vec<usize>) {
        out.clear();
        let (x, y) = (p.x, p.y);
        let (i_lo, count) = self.window(x, y, p.normal);
        let n = self.n_theta as i64;
        let inv = 1.0 / self.rho_cell;
        let (cb, sb, ct) = self.orientation_of(p.normal);
        let mut i = i_lo.rem_euclid(n) as usize;
        for _ in 0..count {
            if let Some(j) = self.cell(i, x, y, inv)
                && self.orientation_ok(i, cb, sb, ct)
            {
                out.push(i * self.n_rho + j);
            }
            i += 1;
            if i == self.n_theta {
                i = 0;
            }
        }
    }

    /// The plain reference: votes over every θ column.
    pub fn vote_reference(&mut self, p: &Vote) {
        let inv = 1.0 / self.rho_cell;
        let (cb, sb, ct) = self.orientation_of(p.normal);
        for i in 0..self.n_theta {
            if let Some(j) = self.cell(i, p.x, p.y, inv)
                && self.orientation_ok(i, cb, sb, ct)
            {
                self.acc[i * self.n_rho + j] += 1;
            }
        }
    }

    /// The cells every point votes for, computed on rayon's threads and
    /// concatenated in point order: point `k` votes for
    /// `cells[offsets[k]..offsets[k + 1]]`. Kept by the caller, the lists make
    /// removing a point's votes a matter of decrements.
    pub fn cell_lists(&self, points: &[Vote]) -> (Vec<u32>, Vec<usize>) {
        use rayon::prelude::*;
        let parts: Vec<(Vec<u32>, Vec<usize>)> = points
            .par_chunks(512)
            .map(|pts| {
                let mut flat = Vec::new();
                let mut lens = Vec::with_capacity(pts.len());
                let mut buf = Vec::new();
                for p in pts {
                    self.cells_of(p, &mut buf);
                    lens.push(buf.len());
                    flat.extend(buf.iter().map(|&c| c as u32));
                }
                (flat, lens)
            })
            .collect();
        let total: usize = parts.iter().map(|p| p.0.len()).sum();
        let mut cells = Vec::with_capacity(total);
        let mut offsets = Vec::with_capacity(points.len() + 1);
        offsets.push(0);
        for (flat, lens) in parts {
            for l in lens {
                let last = offsets.last().copied().unwrap_or(0);
                offsets.push(last + l);
            }
            cells.extend_from_slice(&flat);
        }
        (cells, offsets)
    }

    /// Accumulates all points; returns the total number of votes. Chunks
    /// of points vote into their own accumulators on rayon's threads, summed
    /// afterwards: integer counts, so the result is the same whatever the
    /// thread count.
    pub fn accumulate(&mut self, points: &[Vote]) -> u64 {
        use rayon::prelude::*;
        let chunk = points
            .len()
            .div_ceil(rayon::current_num_threads().max(1))
            .max(1024);
        let this = &*self;
        let parts: Vec<(Vec<u32>, u64)> = points
            .par_chunks(chunk)
            .map(|pts| {
                let mut acc = vec![0u32; this.acc.len()];
                let mut buf = Vec::new();
                let mut total = 0u64;
                for p in pts {
                    this.cells_of(p, &mut buf);
                    for &c in &buf {
                        acc[c] += 1;
                    }
                    total += buf.len() as u64;
                }
                (acc, total)
            })
            .collect();
        let mut total = 0;
        for (acc, t) in parts {
            total += t;
            for (a, b) in self.acc.iter_mut().zip(&acc) {
                *a += *b;
            }
        }
        total
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        #[test]
        fn fast_vote_equals_reference(
            pts in proptest::collection::vec((-700.0f64..700.0, -700.0f64..700.0, -10.0f64..10.0), 1..40),
            cell_deg in 0.1f64..1.0,
            rho_min in 20.0f64..150.0,
            span in 50.0f64..300.0,
            rho_cell in 0.5f64..3.0,
            tol_deg in proptest::option::of(0.5f64..50.0),
            unknown in 0usize..4,
        ) {
            let mut fast = HoughSpace::new(cell_deg.to_radians(), rho_min, rho_min + span, rho_cell);
            fast.orientation_tol = tol_deg.map(f64::to_radians);
            let mut slow = fast.clone();
            // Some points without an orientation (NaN) vote over the whole window.
            let points: Vec<Vote> = pts
                .iter()
                .enumerate()
                .map(|(k, &(x, y, b))| Vote { x, y, normal: if k % 4 == unknown { f64::NAN } else { b } })
                .collect();
            fast.accumulate(&points);
            for p in &points {
                slow.vote_reference(p);
            }
            prop_assert_eq!(&fast.acc, &slow.acc);
            for p in &points {
                fast.vote(p, -1);
            }
            prop_assert!(fast.acc.iter().all(|&a| a == 0));
        }
    }

    #[test]
    fn points_of_a_line_meet_in_its_cell() {
        let (theta, rho) = (1.234_f64, 211.3);
        let (n, d) = ((theta.cos(), theta.sin()), (-theta.sin(), theta.cos()));
        let pts: Vec<Vote> = (0..200)
            .map(|k| {
                let lam = 300.0 + k as f64;
                Vote {
                    x: rho * n.0 + lam * d.0,
                    y: rho * n.1 + lam * d.1,
                    normal: theta + 0.01,
                }
            })
            .collect();
        let mut h = HoughSpace::new(0.25_f64.to_radians(), 90.0, 360.0, 1.0);
        h.orientation_tol = Some(3f64.to_radians());
        h.accumulate(&pts);
        let (best, _) = h
            .acc
            .iter()
            .enumerate()
            .max_by_key(|(k, a)| (**a, std::cmp::Reverse(*k)))
            .unwrap();
        let (i, j) = (best / h.n_rho, best % h.n_rho);
        assert!(
            (h.theta(i) - theta).abs() <= h.theta_cell,
            "{} vs {theta}",
            h.theta(i)
        );
        assert!(
            (h.rho(j) - rho).abs() <= 1.0 + 200.0 * h.theta_cell,
            "{} vs {rho}",
            h.rho(j)
        );
    }
}
