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
}

pub(crate) fn segment(l: &FittedLine) -> Segment {
    let a = l.line.line.point_at(l.lam_min).0;
    let b = l.line.line.point_at(l.lam_max).0;
    ([a.x, a.y], [b.x, b.y])
}

/// For each line, the other lines' segments that come within `radius_px`
/// of its own (in the frame's pixels).
pub fn neighbours(lines: &[FittedLine], radius_px: f64) -> Vec<Neighbours> {
    let segs: Vec<Segment> = lines.iter().map(segment).collect();
    segs.iter()
        .enumerate()
        .map(|(i, &(a, b))| Neighbours {
            segments: segs
                .iter()
                .enumerate()
                .filter(|&(j, &(c, d))| {
                    j != i
                        && (0..=SAMPLES).any(|k| {
                            let t = k as f64 / SAMPLES as f64;
                            let p = [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])];
                            to_segment(p, c, d) <= radius_px
                        })
                })
                .map(|(_, s)| *s)
                .collect(),
            radius_px,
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
}
