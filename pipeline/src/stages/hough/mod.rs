//! The polar Hough transform about the disc centre (docs/model.md §9).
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
//! [`HoughSpace::vote_reference`] (votes over every θ_T, for tests), and
//! [`VoteLists`], the per-point cell lists a measurement keeps (and reuses
//! from one measurement to the next). The vector block of the vote is in
//! `block`.

#[allow(unsafe_code)]
mod block;

use std::f64::consts::TAU;

use nalgebra::UnitVector2;

/// Votes a chunk of points lists before adding them to the shared count
/// [`HoughSpace::cell_lists`] checks against its limit.
const VOTE_FLUSH: usize = 1 << 14;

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
    /// Cosine and sine of each θ column, in `f32`: the votes are computed
    /// in single precision, four to a vector register, to 1e-4 px.
    ///
    /// The tables run on past the last column, repeating from column 0,
    /// twice round and a block more, so a window reads on without a wrap;
    /// `col_base[i]` is the first cell number of column `i mod n_theta`.
    cos: Vec<f32>,
    sin: Vec<f32>,
    col_base: Vec<u32>,
    /// The ρ range in single precision, for the votes.
    rho_min_f32: f32,
    rho_max_f32: f32,
    /// Votes, `acc[i_theta * n_rho + i_rho]`.
    pub acc: Vec<u32>,
    /// When set, a point with a known normal votes only for θ_T within
    /// this many radians of the normal's angle (modulo π): the local
    /// orientation of the line pixel, which cuts the votes several-fold.
    /// Set with [`HoughSpace::set_orientation_tol`].
    orientation_tol: Option<f64>,
    /// `cos` of the tolerance (1 when there is none).
    cos_tol: f64,
    /// Half-width in cells of the oriented window (the tolerance plus a
    /// spare cell).
    half_window: usize,
    inv_theta_cell: f64,
    inv_rho_cell: f32,
}

/// The cells each point of a list votes for (see
/// [`HoughSpace::cell_lists`]), with the per-thread parts they are built
/// in: buffers a measurement reuses.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct VoteLists {
    /// Every point's cells, concatenated in point order.
    pub cells: Vec<u32>,
    /// Point `k`'s cells are `cells[offsets[k]..offsets[k + 1]]`.
    pub offsets: Vec<usize>,
    /// Per-thread lists, concatenated into the two above.
    parts: Vec<(Vec<u32>, Vec<usize>)>,
}

/// Columns per block of the fast vote.
const LANE_CELLS: usize = 4;

/// `⌊v⌋` for a moderate `v`, without the library call that `f64::floor`
/// is on baseline x86-64.
#[inline]
fn floor_i64(v: f64) -> i64 {
    let t = v as i64;
    t - ((t as f64) > v) as i64
}

/// One voting point: position in the frame and its local line normal
/// (a unit vector, defined up to sign; `None` when unknown).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Vote {
    pub x: f64,
    pub y: f64,
    pub normal: Option<UnitVector2<f64>>,
}

/// `atan2(y, x)` to within 1e-5 rad, without a library call: the odd
/// minimax polynomial of atan on [0, 1] (Abramowitz & Stegun 4.4.49's
/// kind) and the octant symmetries. It only places windows that are
/// widened by whole cells and then tested exactly, so its error never
/// changes a result.
#[inline]
pub(crate) fn atan2_approx(y: f64, x: f64) -> f64 {
    use std::f64::consts::{FRAC_PI_2, PI};
    let (ax, ay) = (x.abs(), y.abs());
    let (num, den) = (ax.min(ay), ax.max(ay));
    if den == 0.0 {
        return 0.0;
    }
    let a = num / den;
    let s = a * a;
    let r = a
        * (0.999_977_26
            + s * (-0.332_623_47
                + s * (0.193_543_46
                    + s * (-0.116_432_87 + s * (0.052_653_32 - s * 0.011_721_20)))));
    // Selects rather than branches: the octant of a line pixel's normal
    // is as good as random.
    let r = if ay > ax { FRAC_PI_2 - r } else { r };
    let r = if x < 0.0 { PI - r } else { r };
    r.copysign(y)
}

impl HoughSpace {
    /// Cells of about `theta_cell` radians and `rho_cell` pixels, with a
    /// fresh accumulator.
    #[cfg(test)]
    pub fn new(theta_cell: f64, rho_min: f64, rho_max: f64, rho_cell: f64) -> Self {
        Self::with_buffer(theta_cell, rho_min, rho_max, rho_cell, Vec::new())
    }

    /// The accumulator's `(n_theta, n_rho)` for cells of about
    /// `theta_cell` radians and `rho_cell` pixels over `[rho_min,
    /// rho_max]`: what [`HoughSpace::with_buffer`] allocates, for checking
    /// before it does.
    pub fn size(theta_cell: f64, rho_min: f64, rho_max: f64, rho_cell: f64) -> (usize, usize) {
        let n_theta = (TAU / theta_cell).round().max(8.0) as usize;
        let n_rho = ((rho_max - rho_min) / rho_cell).ceil().max(1.0) as usize;
        (n_theta, n_rho)
    }

    /// Cells of about `theta_cell` radians and `rho_cell` pixels, with the
    /// accumulator in `acc` (emptied and zeroed first), a buffer from a
    /// previous measurement ([`HoughSpace::into_buffer`]).
    pub fn with_buffer(
        theta_cell: f64,
        rho_min: f64,
        rho_max: f64,
        rho_cell: f64,
        mut acc: Vec<u32>,
    ) -> Self {
        let (n_theta, n_rho) = Self::size(theta_cell, rho_min, rho_max, rho_cell);
        let theta_cell = TAU / n_theta as f64;
        let (sin, cos): (Vec<f32>, Vec<f32>) = (0..2 * n_theta + LANE_CELLS)
            .map(|i| {
                let (s, c) = Self::theta_of(theta_cell, i % n_theta).sin_cos();
                (s as f32, c as f32)
            })
            .unzip();
        let col_base = (0..2 * n_theta + LANE_CELLS)
            .map(|i| ((i % n_theta) * n_rho) as u32)
            .collect();
        HoughSpace {
            n_theta,
            theta_cell,
            rho_min,
            rho_max,
            rho_cell,
            n_rho,
            cos,
            sin,
            col_base,
            rho_min_f32: rho_min as f32,
            rho_max_f32: rho_max as f32,
            acc: {
                crate::scratch::reset_zeroed(&mut acc, n_theta * n_rho);
                acc
            },
            orientation_tol: None,
            cos_tol: 1.0,
            half_window: 0,
            inv_theta_cell: 1.0 / theta_cell,
            inv_rho_cell: (1.0 / rho_cell) as f32,
        }
    }

    /// The accumulator's buffer, for [`HoughSpace::with_buffer`].
    pub fn into_buffer(self) -> Vec<u32> {
        self.acc
    }

    /// Restricts each point's votes to θ_T within `tol` radians of its
    /// normal (modulo π); `None` lifts the restriction.
    pub fn set_orientation_tol(&mut self, tol: Option<f64>) {
        self.orientation_tol = tol;
        self.cos_tol = tol.map_or(1.0, f64::cos);
        self.half_window = tol.map_or(0, |t| (t / self.theta_cell).ceil() as usize + 1);
    }

    /// True when points with a normal vote over the orientation window
    /// alone (a tolerance below π/4).
    #[inline]
    fn oriented(&self) -> bool {
        self.orientation_tol
            .is_some_and(|t| t < std::f64::consts::FRAC_PI_4)
    }

    /// True when θ column `i` agrees with the normal whose cosine and sine
    /// are `cb`, `sb`: |cos(θ_i − β)| ≥ cos(tol), i.e. within tol modulo π.
    #[inline]
    fn orientation_ok(&self, i: usize, cb: f32, sb: f32, cos_tol: f32) -> bool {
        (self.cos[i] * cb + self.sin[i] * sb).abs() >= cos_tol
    }

    /// The orientation test's constants for a point: `(cos β, sin β, cos tol)`,
    /// or a test that always passes.
    #[inline]
    fn orientation_of(&self, normal: Option<UnitVector2<f64>>) -> (f32, f32, f32) {
        match (self.orientation_tol, normal) {
            (Some(_), Some(n)) => (n.x as f32, n.y as f32, self.cos_tol as f32),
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

    /// The cell a point votes for in θ column `i`, if any (`i` may run on
    /// past the last column, as the tables do).
    #[inline]
    fn cell(&self, i: usize, x: f32, y: f32) -> Option<usize> {
        let (c, s) = (self.cos[i], self.sin[i]);
        let rho = x * c + y * s;
        let lam = -x * s + y * c;
        if lam <= 0.0 || rho < self.rho_min_f32 || rho >= self.rho_max_f32 {
            return None;
        }
        let j = ((rho - self.rho_min_f32) * self.inv_rho_cell) as usize;
        (j < self.n_rho).then_some(j)
    }

    /// θ columns the point can vote in: those of `φ − acos(ρ/r)` for
    /// `ρ ∈ [rho_min, min(rho_max, r)]`, widened by one cell each side so
    /// the per-cell test decides at the edges. Returns the first column
    /// (possibly negative: columns wrap) and the count.
    ///
    /// With a known normal and a tolerance below π/4 the orientation window
    /// alone is scanned, placed without a library call: a cell can pass
    /// only with `ρ > 0` and `λ > 0`, i.e. θ_T within π/2 of `φ − π/4`, and
    /// of the normal's two senses only the one within π/2 of that
    /// direction can put its window there. Its angle comes from
    /// [`atan2_approx`]; a spare cell each side absorbs its error.
    #[inline]
    fn window(&self, x: f64, y: f64, normal: Option<UnitVector2<f64>>) -> (i64, i64) {
        if let Some(n) = normal
            && self.oriented()
        {
            // (x + y, y − x) is the point's direction turned by −π/4.
            let sense = 1.0f64.copysign(n.x * (x + y) + n.y * (y - x));
            let (nx, ny) = (sense * n.x, sense * n.y);
            let h = self.half_window as i64;
            // Over the window, |θ − b| ≤ (h + 1) cells, so ρ = p·n_θ and
            // λ = p·d_θ stay within r·Δ of their values at b: a point whose
            // window cannot reach the ρ range or λ > 0 is dropped before the
            // scan. The 1e-3 px spare covers the single-precision cell tests.
            let reach = (x * x + y * y).sqrt() * (h + 1) as f64 * self.theta_cell + 1e-3;
            let rho_b = x * nx + y * ny;
            let lam_b = -x * ny + y * nx;
            if rho_b + reach < self.rho_min || rho_b - reach >= self.rho_max || lam_b + reach <= 0.0
            {
                return (0, 0);
            }
            let b = atan2_approx(ny, nx);
            // b lies in cell c: the window is c ± half_window, which holds
            // every θ within the tolerance of b with half a cell to spare,
            // far more than the error of b.
            let c = floor_i64(b * self.inv_theta_cell);
            return (c - h, (2 * h + 1).min(self.n_theta as i64));
        }
        let r = (x * x + y * y).sqrt();
        if r <= self.rho_min.max(0.0) {
            return (0, 0);
        }
        let phi = y.atan2(x);
        let lo = phi - (self.rho_min.max(0.0) / r).min(1.0).acos();
        let hi = phi - (self.rho_max / r).min(1.0).acos();
        let i_lo = (lo / self.theta_cell - 0.5).floor() as i64 - 1;
        let i_hi = (hi / self.theta_cell - 0.5).ceil() as i64 + 1;
        (i_lo, (i_hi - i_lo + 1).clamp(0, self.n_theta as i64))
    }

    /// Adds (`delta = 1`) or removes (`delta = −1`) a point's votes.
    #[cfg(test)]
    pub fn vote(&mut self, p: &Vote, delta: i32) {
        let mut buf = Vec::new();
        self.append_cells(p, &mut buf);
        for c in buf {
            let c = c as usize;
            self.acc[c] = self.acc[c].wrapping_add_signed(delta);
        }
    }

    /// Appends the cells a point votes for (fast window), in θ order. The
    /// window's columns are tested in blocks of `LANE_CELLS` without
    /// branches (four to a vector register on x86-64), and the passing
    /// cells packed into `out`: the tests' outcomes are too irregular for a
    /// branch predictor.
    pub fn append_cells(&self, p: &Vote, out: &mut Vec<u32>) {
        let (i_lo, count) = self.window(p.x, p.y, p.normal);
        let (nt, count) = (self.n_theta as i64, count as usize);
        // Windows start within n_theta below column 0: one conditional
        // wrap, without a branch (and `rem_euclid` for anything else).
        let mut first = i_lo + (nt & (i_lo >> 63));
        if !(0..nt).contains(&first) {
            first = i_lo.rem_euclid(nt);
        }
        let orient = self.orientation_of(p.normal);
        let mut k = 0;
        while k < count {
            // first < n_theta and k < count ≤ n_theta: within the tables.
            let i = first as usize + k;
            let (cells, mut pass) = self.mark(p.x as f32, p.y as f32, orient, i);
            // Lanes past the window's end do not count.
            pass &= (1u32 << (count - k).min(LANE_CELLS)) - 1;
            let mut packed = [0u32; LANE_CELLS];
            let mut n = 0;
            for (l, &c) in cells.iter().enumerate() {
                packed[n] = c;
                n += ((pass >> l) & 1) as usize;
            }
            out.extend_from_slice(&packed[..n]);
            k += LANE_CELLS;
        }
    }

    /// The plain reference: votes over every θ column.
    #[cfg(test)]
    pub fn vote_reference(&mut self, p: &Vote) {
        let (cb, sb, ct) = self.orientation_of(p.normal);
        for i in 0..self.n_theta {
            if let Some(j) = self.cell(i, p.x as f32, p.y as f32)
                && self.orientation_ok(i, cb, sb, ct)
            {
                self.acc[i * self.n_rho + j] += 1;
            }
        }
    }

    /// The cells every point votes for, computed on rayon's threads and
    /// concatenated in point order into `lists` (its old contents
    /// replaced): point `k` votes for `lists.cells[lists.offsets[k]..
    /// lists.offsets[k + 1]]`. Kept by the caller, the lists make removing
    /// a point's votes a matter of decrements.
    ///
    /// The lists stop once they would pass `max_votes` in all, and the
    /// result is then `false`: each chunk adds its count to a shared total
    /// every [`VOTE_FLUSH`] votes, a total that never exceeds the true one,
    /// so the lists stop exactly when the whole would pass the limit,
    /// whatever the chunking, and hold at most `max_votes` plus a flush
    /// and a point's votes per chunk.
    pub fn cell_lists(&self, points: &[Vote], lists: &mut VoteLists, max_votes: usize) -> bool {
        use rayon::prelude::*;
        use std::sync::atomic::{AtomicUsize, Ordering::Relaxed};
        // One chunk per thread: with one thread the lists are built in
        // place, with no copy. The concatenation is the same whatever the
        // chunking.
        let chunk = points
            .len()
            .div_ceil(rayon::current_num_threads().max(1))
            .max(1024);
        let VoteLists {
            cells,
            offsets,
            parts,
        } = lists;
        let total = AtomicUsize::new(0);
        let fill = |pts: &[Vote], cells: &mut Vec<u32>, offsets: &mut Vec<usize>| {
            cells.clear();
            offsets.clear();
            offsets.push(0);
            let mut flushed = 0;
            for p in pts {
                self.append_cells(p, cells);
                offsets.push(cells.len());
                if cells.len() - flushed >= VOTE_FLUSH {
                    let new = cells.len() - flushed;
                    flushed = cells.len();
                    if total.fetch_add(new, Relaxed) + new > max_votes {
                        return;
                    }
                }
            }
            total.fetch_add(cells.len() - flushed, Relaxed);
        };
        let n_parts = points.len().div_ceil(chunk);
        if n_parts <= 1 {
            fill(points, cells, offsets);
            return total.into_inner() <= max_votes;
        }
        if parts.len() < n_parts {
            parts.resize_with(n_parts, Default::default);
        }
        parts[..n_parts]
            .par_iter_mut()
            .zip(points.par_chunks(chunk))
            .for_each(|((c, o), pts)| fill(pts, c, o));
        if total.into_inner() > max_votes {
            return false;
        }
        cells.clear();
        offsets.clear();
        offsets.push(0);
        for (part_cells, part_offsets) in &parts[..n_parts] {
            let base = cells.len();
            offsets.extend(part_offsets[1..].iter().map(|o| base + o));
            cells.extend_from_slice(part_cells);
        }
        true
    }

    /// Accumulates all points; returns the total number of votes. Chunks
    /// of points vote into their own accumulators on rayon's threads, summed
    /// afterwards: integer counts, so the result is the same whatever the
    /// thread count.
    #[cfg(test)]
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
                    buf.clear();
                    this.append_cells(p, &mut buf);
                    for &c in &buf {
                        acc[c as usize] += 1;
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
mod vote_limit;

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector2;
    use proptest::prelude::*;

    fn unit(angle: f64) -> UnitVector2<f64> {
        UnitVector2::new_normalize(Vector2::new(angle.cos(), angle.sin()))
    }

    #[test]
    fn approximate_atan2_is_within_its_bound() {
        let mut worst = 0.0f64;
        for k in 0..200_001 {
            let t = -std::f64::consts::PI + k as f64 * std::f64::consts::TAU / 200_000.0;
            for r in [1e-3, 1.0, 700.0] {
                let (y, x) = (r * t.sin(), r * t.cos());
                let d = (atan2_approx(y, x) - y.atan2(x)).abs();
                // ±π are the same angle.
                worst = worst.max(d.min((d - std::f64::consts::TAU).abs()));
            }
        }
        assert!(worst < 1e-5, "largest error {worst:e} rad");
    }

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
            fast.set_orientation_tol(tol_deg.map(f64::to_radians));
            let mut slow = fast.clone();
            // Some points without an orientation vote over the whole window.
            let points: Vec<Vote> = pts
                .iter()
                .enumerate()
                .map(|(k, &(x, y, b))| Vote { x, y, normal: (k % 4 != unknown).then(|| unit(b)) })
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
                    normal: Some(unit(theta + 0.01)),
                }
            })
            .collect();
        let mut h = HoughSpace::new(0.25_f64.to_radians(), 90.0, 360.0, 1.0);
        h.set_orientation_tol(Some(3f64.to_radians()));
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
