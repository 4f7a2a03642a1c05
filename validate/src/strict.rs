//! Strict scoring: one-to-one matches within the tolerance that matters.
//!
//! The geometric matcher ([`crate::matching`]) pairs a line with any streak
//! within 3 px and 2°, which on the concave disc is more than a degree of
//! θ_out: it says what was *found*, not what was *measured right*. Here a
//! measured line and a detectable truth streak match only when their
//! outlet angles agree within 0.15° and their vane angles within 0.5°, and
//! the pairs are one to one: the assignment with the most pairs, and among
//! those the least total error (a min-cost assignment, solved exactly per
//! connected group of compatible pairs by the Hungarian method).
//!
//! From the pairs: strict recall (share of detectable streaks matched),
//! strict precision (share of reported lines matched), the θ_out error's
//! bias, RMS, 95th percentile and largest value, and coverage: the share
//! of 5° vane-angle bins of the true flow sector holding at least three
//! matched lines (the paper: misses do not matter while the whole angular
//! range is covered).

use serde::{Deserialize, Serialize};

use crate::stats::wrap_deg;

/// What strict matching compares of a line or a streak.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Angles {
    pub theta_out_deg: f64,
    pub theta_vane_deg: f64,
}

/// The tolerances of a strict match.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StrictOptions {
    pub max_theta_out_deg: f64,
    pub max_theta_vane_deg: f64,
    /// Width of the vane-angle bins of the coverage, degrees.
    pub coverage_bin_deg: f64,
    /// Matched lines a bin needs to count as covered.
    pub coverage_min_lines: usize,
}

impl Default for StrictOptions {
    fn default() -> Self {
        StrictOptions {
            max_theta_out_deg: 0.15,
            max_theta_vane_deg: 0.5,
            coverage_bin_deg: 5.0,
            coverage_min_lines: 3,
        }
    }
}

/// The cost of pairing line `l` with streak `t`, `None` beyond tolerance.
fn cost(l: &Angles, t: &Angles, o: &StrictOptions) -> Option<f64> {
    let d_out = (l.theta_out_deg - t.theta_out_deg).abs();
    let d_vane = wrap_deg(l.theta_vane_deg - t.theta_vane_deg).abs();
    (d_out <= o.max_theta_out_deg && d_vane <= o.max_theta_vane_deg)
        .then(|| d_out / o.max_theta_out_deg + d_vane / o.max_theta_vane_deg)
}

/// The strict one-to-one pairs `(line, streak)`, sorted by line: the most
/// pairs possible, and among those the least total cost.
pub fn strict_pairs(lines: &[Angles], truths: &[Angles], o: &StrictOptions) -> Vec<(usize, usize)> {
    let edges = compatible(lines, truths, o);
    let mut pairs = Vec::new();
    for (ls, ts) in components(lines.len(), truths.len(), &edges) {
        let c: Vec<Vec<Option<f64>>> = ls
            .iter()
            .map(|&i| ts.iter().map(|&j| cost(&lines[i], &truths[j], o)).collect())
            .collect();
        for (a, b) in assign(&c) {
            pairs.push((ls[a], ts[b]));
        }
    }
    pairs.sort_unstable();
    pairs
}

/// Every compatible `(line, streak)`, found through the streaks sorted by
/// vane angle (only those within the vane tolerance can match).
fn compatible(lines: &[Angles], truths: &[Angles], o: &StrictOptions) -> Vec<(usize, usize)> {
    let mut sorted: Vec<(f64, usize)> = truths
        .iter()
        .enumerate()
        .map(|(j, t)| (t.theta_vane_deg.rem_euclid(360.0), j))
        .collect();
    sorted.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut edges = Vec::new();
    for (i, l) in lines.iter().enumerate() {
        let v = l.theta_vane_deg.rem_euclid(360.0);
        // The window may wrap past 0° / 360°: look at the three copies.
        for shift in [-360.0, 0.0, 360.0] {
            let lo = v + shift - o.max_theta_vane_deg;
            let start = sorted.partition_point(|p| p.0 < lo);
            for &(key, j) in &sorted[start..] {
                if key > v + shift + o.max_theta_vane_deg {
                    break;
                }
                if cost(l, &truths[j], o).is_some() {
                    edges.push((i, j));
                }
            }
        }
    }
    edges.sort_unstable();
    edges.dedup();
    edges
}

/// Connected groups of the bipartite compatibility graph, as (lines,
/// streaks) index lists; isolated vertices are left out.
fn components(
    n_lines: usize,
    n_truths: usize,
    edges: &[(usize, usize)],
) -> Vec<(Vec<usize>, Vec<usize>)> {
    let mut parent: Vec<usize> = (0..n_lines + n_truths).collect();
    fn find(p: &mut [usize], mut x: usize) -> usize {
        while p[x] != x {
            p[x] = p[p[x]];
            x = p[x];
        }
        x
    }
    for &(i, j) in edges {
        let (a, b) = (find(&mut parent, i), find(&mut parent, n_lines + j));
        parent[a.max(b)] = a.min(b);
    }
    let mut groups: std::collections::BTreeMap<usize, (Vec<usize>, Vec<usize>)> =
        Default::default();
    let mut seen = vec![false; n_lines + n_truths];
    for &(i, j) in edges {
        for v in [i, n_lines + j] {
            if !seen[v] {
                seen[v] = true;
                let r = find(&mut parent, v);
                let g = groups.entry(r).or_default();
                if v < n_lines {
                    g.0.push(v)
                } else {
                    g.1.push(v - n_lines)
                }
            }
        }
    }
    groups.into_values().collect()
}

/// Min-cost assignment with the most pairs on a small cost matrix (`None`
/// = not allowed): the Hungarian method on the square matrix padded with a
/// penalty larger than any sum of allowed costs, so every extra pair is
/// worth more than any saving in cost.
fn assign(c: &[Vec<Option<f64>>]) -> Vec<(usize, usize)> {
    let (rows, cols) = (c.len(), c.first().map_or(0, |r| r.len()));
    let n = rows.max(cols);
    let allowed_max = c.iter().flatten().flatten().fold(0.0_f64, |m, &v| m.max(v));
    let big = (allowed_max + 1.0) * (n as f64 + 1.0);
    let at = |i: usize, j: usize| -> f64 {
        if i < rows && j < cols {
            c[i][j].unwrap_or(big)
        } else {
            big
        }
    };
    // Shortest augmenting paths with potentials (1-based, column 0 a sentinel).
    let inf = f64::INFINITY;
    let (mut u, mut v) = (vec![0.0; n + 1], vec![0.0; n + 1]);
    let (mut p, mut way) = (vec![0usize; n + 1], vec![0usize; n + 1]);
    for i in 1..=n {
        p[0] = i;
        let mut j0 = 0;
        let mut minv = vec![inf; n + 1];
        let mut used = vec![false; n + 1];
        loop {
            used[j0] = true;
            let i0 = p[j0];
            let mut delta = inf;
            let mut j1 = 0;
            for j in 1..=n {
                if !used[j] {
                    let cur = at(i0 - 1, j - 1) - u[i0] - v[j];
                    if cur < minv[j] {
                        minv[j] = cur;
                        way[j] = j0;
                    }
                    if minv[j] < delta {
                        delta = minv[j];
                        j1 = j;
                    }
                }
            }
            for j in 0..=n {
                if used[j] {
                    u[p[j]] += delta;
                    v[j] -= delta;
                } else {
                    minv[j] -= delta;
                }
            }
            j0 = j1;
            if p[j0] == 0 {
                break;
            }
        }
        loop {
            let j1 = way[j0];
            p[j0] = p[j1];
            j0 = j1;
            if j0 == 0 {
                break;
            }
        }
    }
    (1..=n)
        .filter_map(|j| {
            let (i, j) = (p[j] - 1, j - 1);
            (i < rows && j < cols && c[i][j].is_some()).then_some((i, j))
        })
        .collect()
}

/// The strict figures of a set of images.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct StrictScore {
    pub lines: usize,
    pub detectable: usize,
    pub matched: usize,
    pub strict_recall: f64,
    pub strict_precision: f64,
    /// θ_out error (measured − true) over strict matches, degrees.
    pub theta_out_bias_deg: f64,
    pub theta_out_rms_deg: f64,
    pub theta_out_p95_deg: f64,
    pub theta_out_max_deg: f64,
    /// Share of the true flow sector's vane-angle bins that hold enough
    /// matched lines.
    pub coverage: f64,
    /// Standard deviation of error / θ_out sd over the strict matches: 1
    /// when the reported sd is honest (0 without two matches).
    #[serde(default)]
    pub z_sd: f64,
}

impl StrictScore {
    /// From the θ_out errors of the strict matches, the vane angles of the
    /// matched lines and of every detectable streak.
    pub fn of(
        errors_deg: &[f64],
        matched_vane_deg: &[f64],
        detectable_vane_deg: &[f64],
        lines: usize,
        o: &StrictOptions,
    ) -> StrictScore {
        let matched = errors_deg.len();
        let ratio = |a: usize, b: usize| if b == 0 { 0.0 } else { a as f64 / b as f64 };
        let mut abs: Vec<f64> = errors_deg.iter().map(|e| e.abs()).collect();
        abs.sort_by(f64::total_cmp);
        StrictScore {
            lines,
            detectable: detectable_vane_deg.len(),
            matched,
            strict_recall: ratio(matched, detectable_vane_deg.len()),
            strict_precision: ratio(matched, lines),
            theta_out_bias_deg: model::stats::mean(errors_deg).unwrap_or(0.0),
            theta_out_rms_deg: model::stats::rms(errors_deg).unwrap_or(0.0),
            theta_out_p95_deg: percentile(&abs, 0.95),
            theta_out_max_deg: abs.last().copied().unwrap_or(0.0),
            coverage: coverage(matched_vane_deg, detectable_vane_deg, o),
            z_sd: 0.0,
        }
    }
}

impl StrictScore {
    /// The score with `z_sd` of the matches' error / sd values.
    pub fn with_z(self, z: &[f64]) -> StrictScore {
        StrictScore {
            z_sd: model::stats::sd(z).unwrap_or(0.0),
            ..self
        }
    }
}

/// The nearest-rank percentile of sorted values (0 when empty).
fn percentile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return 0.0;
    }
    let rank = (q * sorted.len() as f64).ceil() as usize;
    sorted[rank.clamp(1, sorted.len()) - 1]
}

/// The share of bins spanned by the detectable streaks' vane angles (the
/// true flow sector, taken as the shortest arc holding them all) that
/// hold at least `coverage_min_lines` matched lines.
fn coverage(matched: &[f64], detectable: &[f64], o: &StrictOptions) -> f64 {
    let Some(start) = sector_start(detectable) else {
        return 0.0;
    };
    let offset = |a: f64| (a - start).rem_euclid(360.0);
    let span = detectable.iter().map(|&a| offset(a)).fold(0.0, f64::max);
    let bins = ((span / o.coverage_bin_deg).floor() as usize + 1).min(360);
    let mut counts = vec![0usize; bins];
    for &a in matched {
        let b = (offset(a) / o.coverage_bin_deg).floor() as usize;
        if b < bins {
            counts[b] += 1;
        }
    }
    counts
        .iter()
        .filter(|&&c| c >= o.coverage_min_lines)
        .count() as f64
        / bins as f64
}

/// Where the shortest arc holding every angle starts: just after the
/// widest gap between neighbouring angles.
fn sector_start(angles: &[f64]) -> Option<f64> {
    let mut a: Vec<f64> = angles.iter().map(|x| x.rem_euclid(360.0)).collect();
    a.sort_by(f64::total_cmp);
    let (first, last) = (*a.first()?, *a.last()?);
    let mut best = (first + 360.0 - last, first);
    for w in a.windows(2) {
        if w[1] - w[0] > best.0 {
            best = (w[1] - w[0], w[1]);
        }
    }
    Some(best.1)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn a(out: f64, vane: f64) -> Angles {
        Angles {
            theta_out_deg: out,
            theta_vane_deg: vane,
        }
    }

    #[test]
    fn z_sd_is_the_sample_sd_of_the_ratios() {
        // 1, −1, 1, −1: mean 0, Σ x² = 4, sd √(4/3).
        let s = StrictScore::default().with_z(&[1.0, -1.0, 1.0, -1.0]);
        assert!((s.z_sd - (4.0f64 / 3.0).sqrt()).abs() < 1e-15);
        assert_eq!(StrictScore::default().with_z(&[2.0]).z_sd, 0.0);
    }

    #[test]
    fn the_assignment_maximises_pairs_before_minimising_error() {
        // Line 0 is closest to streak 0 but also fits streak 1; line 1 fits
        // only streak 0. Greedy by cost would pair (0, 0) and leave line 1
        // unmatched; the strict assignment takes both pairs.
        let lines = [a(20.00, 100.0), a(20.10, 100.2)];
        let truths = [a(20.01, 100.1), a(19.90, 99.8)];
        let o = StrictOptions::default();
        assert_eq!(strict_pairs(&lines, &truths, &o), vec![(0, 1), (1, 0)]);
        // Beyond tolerance in θ_out (0.16°) or θ_vane (0.6°): no pair.
        assert!(strict_pairs(&[a(20.16, 100.0)], &[a(20.0, 100.0)], &o).is_empty());
        assert!(strict_pairs(&[a(20.0, 100.6)], &[a(20.0, 100.0)], &o).is_empty());
        // Across 0°/360°.
        assert_eq!(
            strict_pairs(&[a(30.0, 359.8)], &[a(30.05, 0.1)], &o),
            vec![(0, 0)]
        );
    }

    #[test]
    fn score_of_a_known_sample() {
        let o = StrictOptions::default();
        // Errors 0.1, −0.1, 0.05, 0.0: bias 0.0125, RMS √(0.0225/4) = 0.075.
        let errors = [0.1, -0.1, 0.05, 0.0];
        // Sector 100–114°: bins [100,105), [105,110), [110,115); 3 lines in the first only.
        let matched = [101.0, 102.0, 103.0, 111.0];
        let detectable = [100.0, 101.0, 102.0, 103.0, 108.0, 111.0, 114.0, 114.0];
        let s = StrictScore::of(&errors, &matched, &detectable, 5, &o);
        assert!((s.theta_out_bias_deg - 0.0125).abs() < 1e-15);
        assert!((s.theta_out_rms_deg - 0.075).abs() < 1e-15);
        assert_eq!(s.theta_out_max_deg, 0.1);
        // Nearest rank: ⌈0.95 · 4⌉ = 4th of [0, 0.05, 0.1, 0.1].
        assert_eq!(s.theta_out_p95_deg, 0.1);
        assert_eq!((s.strict_recall, s.strict_precision), (0.5, 0.8));
        assert!((s.coverage - 1.0 / 3.0).abs() < 1e-15);
    }

    #[test]
    fn the_sector_may_straddle_zero() {
        assert_eq!(sector_start(&[350.0, 355.0, 5.0, 10.0]), Some(350.0));
        assert_eq!(sector_start(&[10.0, 20.0, 200.0]), Some(200.0));
    }

    /// Every one-to-one assignment of a tiny problem, for the reference.
    fn brute_force(c: &[Vec<Option<f64>>]) -> (usize, f64) {
        fn go(
            c: &[Vec<Option<f64>>],
            i: usize,
            used: &mut Vec<bool>,
            n: usize,
            cost: f64,
            best: &mut (usize, f64),
        ) {
            if i == c.len() {
                if n > best.0 || (n == best.0 && cost < best.1 - 1e-12) {
                    *best = (n, cost);
                }
                return;
            }
            go(c, i + 1, used, n, cost, best);
            for j in 0..used.len() {
                if let (false, Some(x)) = (used[j], c[i][j]) {
                    used[j] = true;
                    go(c, i + 1, used, n + 1, cost + x, best);
                    used[j] = false;
                }
            }
        }
        let mut best = (0, 0.0);
        let cols = c.first().map_or(0, |r| r.len());
        go(c, 0, &mut vec![false; cols], 0, 0.0, &mut best);
        best
    }

    proptest! {
        #[test]
        fn the_assignment_is_optimal(
            rows in 1usize..6, cols in 1usize..6,
            cells in proptest::collection::vec(proptest::option::weighted(0.5, 0.0..2.0f64), 36),
        ) {
            let c: Vec<Vec<Option<f64>>> = (0..rows).map(|i| (0..cols).map(|j| cells[i * 6 + j]).collect()).collect();
            let got = assign(&c);
            let (n, cost) = brute_force(&c);
            let got_cost: f64 = got.iter().map(|&(i, j)| c[i][j].unwrap()).sum();
            prop_assert_eq!(got.len(), n);
            prop_assert!((got_cost - cost).abs() < 1e-9, "{} vs {}", got_cost, cost);
            let mut rs: Vec<_> = got.iter().map(|p| p.0).collect();
            let mut cs: Vec<_> = got.iter().map(|p| p.1).collect();
            rs.sort(); rs.dedup(); cs.sort(); cs.dedup();
            prop_assert_eq!(rs.len(), got.len());
            prop_assert_eq!(cs.len(), got.len());
        }
    }
}
