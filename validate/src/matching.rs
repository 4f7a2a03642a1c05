//! Matching identified trajectories to the granule streaks they explain.
//!
//! Matching is geometric, never by index: a measured line explains a truth
//! streak when the two overlap along the line and the streak stays within a
//! few pixels of it, in ideal (distortion-corrected) pixels. Each measured
//! line takes its closest streak as the reference for its errors (one to
//! one, greedily by cost); other streaks it also lies on count as detected,
//! since granules leaving the same vane at nearly the same moment draw
//! streaks that no image can tell apart.

use nalgebra::{Point2, Vector2};
use serde::{Deserialize, Serialize};

/// A straight segment in ideal pixels, oriented along the motion.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Segment {
    pub a: Point2<f64>,
    pub b: Point2<f64>,
}

impl Segment {
    pub fn length(&self) -> f64 {
        (self.b - self.a).norm()
    }
}

/// Tolerances of the matcher.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MatchOptions {
    /// Largest perpendicular distance, in pixels, of the streak from the
    /// measured line over their common extent.
    pub max_distance_px: f64,
    /// Largest angle between the two, degrees.
    pub max_angle_deg: f64,
    /// Smallest overlap along the line, as a fraction of the measured
    /// segment's length.
    pub min_overlap: f64,
    /// A streak counts as detectable when at least this many pixels of it lie
    /// inside the examined ring.
    pub min_ring_length_px: f64,
}

impl Default for MatchOptions {
    fn default() -> Self {
        MatchOptions {
            max_distance_px: 3.0,
            max_angle_deg: 2.0,
            min_overlap: 0.5,
            min_ring_length_px: 60.0,
        }
    }
}

/// The outcome of matching one image.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Matching {
    /// `(measured index, streak index)` pairs, one to one.
    pub pairs: Vec<(usize, usize)>,
    /// Measured lines that explain no streak at all.
    pub false_detections: Vec<usize>,
    /// Measured lines whose every candidate streak was already taken by a
    /// better line: the same trajectory found twice.
    pub duplicates: Vec<usize>,
    /// Streaks that count as detectable (long enough inside the ring).
    pub detectable: Vec<usize>,
    /// Detectable streaks explained by some matched line.
    pub detected: Vec<usize>,
}

/// Distance and overlap of `streak` measured against `line`; `None` when
/// they are not compatible under `opts`.
fn cost(line: &Segment, streak: &Segment, opts: &MatchOptions) -> Option<f64> {
    let len = line.length();
    let sl = streak.length();
    if len < 1e-9 || sl < 1e-9 {
        return None;
    }
    let d: Vector2<f64> = (line.b - line.a) / len;
    let ds: Vector2<f64> = (streak.b - streak.a) / sl;
    let cos = d.dot(&ds);
    if cos < opts.max_angle_deg.to_radians().cos() {
        return None;
    }
    let n = Vector2::new(-d.y, d.x);
    // Extent of each along the measured line.
    let (t0, t1) = (0.0_f64, len);
    let (s0, s1) = {
        let a = (streak.a - line.a).dot(&d);
        let b = (streak.b - line.a).dot(&d);
        (a.min(b), a.max(b))
    };
    let lo = t0.max(s0);
    let hi = t1.min(s1);
    if hi - lo < opts.min_overlap * len {
        return None;
    }
    // Perpendicular offset of the streak's line at both ends of the overlap.
    let at = |t: f64| {
        // Point of the streak whose projection on d is t.
        let u = (t - (streak.a - line.a).dot(&d)) / ds.dot(&d);
        let p = streak.a + ds * u;
        (p - line.a).dot(&n).abs()
    };
    let dist = at(lo).max(at(hi));
    (dist <= opts.max_distance_px).then_some(dist)
}

/// Length of `seg` inside the annulus `r_in ≤ |p − c| ≤ r_out`, by sampling
/// at a tenth of a pixel (exact enough for a detectability threshold).
pub fn length_in_ring(seg: &Segment, c: Point2<f64>, r_in: f64, r_out: f64) -> f64 {
    let len = seg.length();
    let steps = (len * 10.0).ceil().max(1.0) as usize;
    let dl = len / steps as f64;
    (0..steps)
        .filter(|i| {
            let t = (*i as f64 + 0.5) / steps as f64;
            let p = seg.a + (seg.b - seg.a) * t;
            let r = (p - c).norm();
            r >= r_in && r <= r_out
        })
        .count() as f64
        * dl
}

/// Matches measured lines to truth streaks. `ring` is `(centre, r_in, r_out)`
/// in ideal pixels, used to decide which streaks are detectable.
pub fn match_lines(
    measured: &[Segment],
    streaks: &[Segment],
    ring: (Point2<f64>, f64, f64),
    opts: &MatchOptions,
) -> Matching {
    let mut cands: Vec<(f64, usize, usize)> = Vec::new();
    for (i, line) in measured.iter().enumerate() {
        for (j, s) in streaks.iter().enumerate() {
            if let Some(c) = cost(line, s, opts) {
                cands.push((c, i, j));
            }
        }
    }
    // Sort by cost, ties by indices, so the result never depends on order of
    // evaluation.
    cands.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
    let mut line_used = vec![false; measured.len()];
    let mut streak_used = vec![false; streaks.len()];
    let mut pairs = Vec::new();
    for &(_, i, j) in &cands {
        if !line_used[i] && !streak_used[j] {
            line_used[i] = true;
            streak_used[j] = true;
            pairs.push((i, j));
        }
    }
    pairs.sort();
    let has_cand: Vec<bool> = (0..measured.len())
        .map(|i| cands.iter().any(|c| c.1 == i))
        .collect();
    let false_detections = (0..measured.len())
        .filter(|&i| !line_used[i] && !has_cand[i])
        .collect();
    let duplicates = (0..measured.len())
        .filter(|&i| !line_used[i] && has_cand[i])
        .collect();
    let (c, r_in, r_out) = ring;
    let detectable: Vec<usize> = (0..streaks.len())
        .filter(|&j| length_in_ring(&streaks[j], c, r_in, r_out) >= opts.min_ring_length_px)
        .collect();
    let detected = detectable
        .iter()
        .copied()
        .filter(|&j| cands.iter().any(|c| c.2 == j && line_used[c.1]))
        .collect();
    Matching {
        pairs,
        false_detections,
        duplicates,
        detectable,
        detected,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn seg(a: (f64, f64), b: (f64, f64)) -> Segment {
        Segment {
            a: Point2::new(a.0, a.1),
            b: Point2::new(b.0, b.1),
        }
    }

    #[test]
    fn matches_by_geometry_not_order() {
        let streaks = vec![
            seg((0.0, 100.0), (400.0, 100.0)),
            seg((0.0, 0.0), (400.0, 0.0)),
            seg((0.0, 0.0), (0.0, 400.0)),
        ];
        let measured = vec![
            seg((50.0, 1.0), (350.0, 1.5)),
            seg((20.0, 101.0), (300.0, 99.0)),
            seg((500.0, 500.0), (700.0, 700.0)),
        ];
        let m = match_lines(
            &measured,
            &streaks,
            (Point2::new(-1000.0, -1000.0), 0.0, 1e9),
            &MatchOptions::default(),
        );
        assert_eq!(m.pairs, vec![(0, 1), (1, 0)]);
        assert_eq!(m.false_detections, vec![2]);
        assert!(m.duplicates.is_empty());
        assert_eq!(m.detectable, vec![0, 1, 2]);
        assert_eq!(m.detected, vec![0, 1]);
    }

    #[test]
    fn a_second_line_on_a_taken_streak_is_a_duplicate() {
        let streaks = vec![seg((0.0, 0.0), (400.0, 0.0))];
        let measured = vec![
            seg((0.0, 0.2), (300.0, 0.2)),
            seg((10.0, 1.0), (390.0, 1.0)),
        ];
        let m = match_lines(
            &measured,
            &streaks,
            (Point2::origin(), 0.0, 1e9),
            &MatchOptions::default(),
        );
        assert_eq!(m.pairs, vec![(0, 0)]);
        assert_eq!(m.duplicates, vec![1]);
    }

    #[test]
    fn ring_length_of_a_radial_segment() {
        let s = seg((0.0, 0.0), (1000.0, 0.0));
        let l = length_in_ring(&s, Point2::origin(), 400.0, 700.0);
        assert!((l - 300.0).abs() < 0.2, "{l}");
    }
}
