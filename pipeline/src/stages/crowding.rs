//! Where lines have neighbours: a line another line's segment passes
//! within a few pixels of shares its strip there, so a cross-profile fitted
//! there may lock onto the neighbour's ridge. The profile fit (§18) skips
//! the slices near another line ([`Neighbours::clear`]).

use super::extract::FittedLine;

/// Samples along each segment when measuring how close two lines come.
const SAMPLES: usize = 24;

/// The distance from point `p` to the segment `a`–`b`.
pub(crate) fn to_segment(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let len2 = dx * dx + dy * dy;
    let t = if len2 > 0.0 {
        (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let (qx, qy) = (a[0] + t * dx - p[0], a[1] + t * dy - p[1]);
    (qx * qx + qy * qy).sqrt()
}

/// A segment, end points in the frame's pixels.
pub type Segment = ([f64; 2], [f64; 2]);

/// The segments near one line.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Neighbours {
    pub segments: Vec<Segment>,
    pub radius_px: f64,
}

impl Neighbours {
    /// True when `p` is farther than the radius from every neighbour.
    pub fn clear(&self, p: [f64; 2]) -> bool {
        self.segments
            .iter()
            .all(|&(c, d)| to_segment(p, c, d) > self.radius_px)
    }

    /// True when `p` is within `r` of a neighbour (`r` below the radius:
    /// a point that moves less than the difference is then not clear).
    pub fn within(&self, p: [f64; 2], r: f64) -> bool {
        self.segments.iter().any(|&(c, d)| to_segment(p, c, d) <= r)
    }
}

pub(crate) fn segment(l: &FittedLine) -> Segment {
    let a = l.line.line.point_at(l.lam_min).0;
    let b = l.line.line.point_at(l.lam_max).0;
    ([a.x, a.y], [b.x, b.y])
}

/// Every line's segment, in order.
pub(crate) fn segments(lines: &[FittedLine]) -> Vec<Segment> {
    lines.iter().map(segment).collect()
}

/// For each line of segment `segs[i]`, the other lines' segments that come
/// within `radius_px` of its own (in the frame's pixels).
pub(crate) fn neighbours_among(segs: &[Segment], radius_px: f64) -> Vec<Neighbours> {
    neighbour_indices_among(segs, radius_px)
        .into_iter()
        .map(|near| Neighbours {
            segments: near.into_iter().map(|j| segs[j]).collect(),
            radius_px,
        })
        .collect()
}

/// For each line, the indices of the other lines whose segments come
/// within `radius_px` of its own (in the frame's pixels), in order.
pub fn neighbour_indices(lines: &[FittedLine], radius_px: f64) -> Vec<Vec<usize>> {
    neighbour_indices_among(&segments(lines), radius_px)
}

/// [`neighbour_indices`] of the lines whose segments are `segs`.
pub(crate) fn neighbour_indices_among(segs: &[Segment], radius_px: f64) -> Vec<Vec<usize>> {
    // Two segments whose bounding boxes, grown by the radius, are apart
    // cannot come within it: most pairs of an image are rejected so,
    // before the sampled distances (the same result, without their cost).
    let boxes: Vec<[f64; 4]> = segs
        .iter()
        .map(|&(a, b)| {
            [
                a[0].min(b[0]),
                a[1].min(b[1]),
                a[0].max(b[0]),
                a[1].max(b[1]),
            ]
        })
        .collect();
    let apart = |i: usize, j: usize| {
        let (p, q) = (&boxes[i], &boxes[j]);
        p[0] - radius_px > q[2]
            || q[0] - radius_px > p[2]
            || p[1] - radius_px > q[3]
            || q[1] - radius_px > p[3]
    };
    segs.iter()
        .enumerate()
        .map(|(i, &(a, b))| {
            segs.iter()
                .enumerate()
                .filter(|&(j, &(c, d))| {
                    j != i
                        && !apart(i, j)
                        && (0..=SAMPLES).any(|k| {
                            let t = k as f64 / SAMPLES as f64;
                            let p = [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])];
                            to_segment(p, c, d) <= radius_px
                        })
                })
                .map(|(j, _)| j)
                .collect()
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn point_to_segment_distances() {
        assert_eq!(to_segment([0.0, 1.0], [-1.0, 0.0], [1.0, 0.0]), 1.0);
        assert_eq!(to_segment([3.0, 4.0], [0.0, 0.0], [0.0, 0.0]), 5.0);
        // Beyond an end: the distance to that end.
        assert_eq!(to_segment([4.0, 4.0], [0.0, 0.0], [1.0, 0.0]), 5.0);
        let n = Neighbours {
            segments: vec![([0.0, 0.0], [10.0, 0.0])],
            radius_px: 2.0,
        };
        assert!(!n.clear([5.0, 1.5]));
        assert!(n.clear([5.0, 2.5]));
        assert!(Neighbours::default().clear([0.0, 0.0]));
    }

    /// The bounding-box test only skips pairs the sampled distances
    /// reject: the same neighbours as every pair sampled, on a fan of
    /// short lines about A like an image's.
    #[test]
    fn box_test_keeps_every_neighbour() {
        use super::super::PolarLine;
        let lines: Vec<FittedLine> = (0..120)
            .map(|k| {
                let t = k as f64;
                FittedLine {
                    line: PolarLine::new((t * 0.37) % 6.2, 60.0 + (t * 7.3) % 40.0),
                    members: Vec::new(),
                    lam_min: 20.0 + (t * 13.7) % 150.0,
                    lam_max: 200.0 + (t * 29.1) % 150.0,
                    rms_px: 0.0,
                }
            })
            .collect();
        let segs = segments(&lines);
        let near = neighbours_among(&segs, 4.0);
        let mut found = 0;
        for (i, &(a, b)) in segs.iter().enumerate() {
            let plain: Vec<Segment> = segs
                .iter()
                .enumerate()
                .filter(|&(j, &(c, d))| {
                    j != i
                        && (0..=SAMPLES).any(|k| {
                            let t = k as f64 / SAMPLES as f64;
                            let p = [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])];
                            to_segment(p, c, d) <= 4.0
                        })
                })
                .map(|(_, s)| *s)
                .collect();
            found += plain.len();
            assert_eq!(near[i].segments, plain);
        }
        assert!(found > 20, "the fan must have neighbours: {found}");
    }
}
