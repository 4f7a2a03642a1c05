//! The disc's rotation sense and the measurement's frame "seen from above"
//! (docs/model.md §1), and the straight line of that frame.
//!
//! The model has one rotation sense, counter-clockwise seen from above. A
//! clockwise disc is its mirror image: in the world, `y → −y`; in the image,
//! the frame's `y` axis flips with it. [`Sense`] holds that mirror and is the
//! only place it is written; [`DiscFrame`] applies it to ideal pixels.

use nalgebra::{Point2, Point3, UnitVector2, Vector2, Vector3};
use serde::{Deserialize, Serialize};

use crate::camera::IdealPixel;

/// Rotation sense of the disc, seen from above.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Sense {
    /// Counter-clockwise seen from above: the positive sense of the model.
    #[default]
    Ccw,
    /// Clockwise seen from above: handled as the mirror image of `Ccw`.
    Cw,
}

impl Sense {
    /// +1 for ccw, −1 for cw: the factor on `y` (and on polar angles) of
    /// the mirror that takes this disc to the model's ccw disc and back.
    pub fn sign(self) -> f64 {
        match self {
            Sense::Ccw => 1.0,
            Sense::Cw => -1.0,
        }
    }

    /// A world point of this disc in the model's ccw frame (an involution:
    /// the same map takes it back).
    pub fn mirror_point(self, p: Point3<f64>) -> Point3<f64> {
        match self {
            Sense::Ccw => p,
            Sense::Cw => Point3::new(p.x, -p.y, p.z),
        }
    }

    /// A world vector of this disc in the model's ccw frame (an involution).
    pub fn mirror_vector(self, v: Vector3<f64>) -> Vector3<f64> {
        match self {
            Sense::Ccw => v,
            Sense::Cw => Vector3::new(v.x, -v.y, v.z),
        }
    }

    /// A world polar angle of this disc in the model's ccw frame, radians
    /// (an involution).
    pub fn mirror_angle(self, theta: f64) -> f64 {
        self.sign() * theta
    }
}

/// A point of the measurement's frame: ideal pixels about A_i, `x` along
/// image `u`, `y` up the image (against `v`) for a ccw disc and down it for
/// a cw disc, so that every disc looks like the model's ccw disc.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DiscPoint(pub Point2<f64>);

/// The frame seen from above about the ideal image of the disc centre.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DiscFrame {
    /// A_i, the ideal image of the axle's point in the ejection plane.
    pub center: IdealPixel,
    pub sense: Sense,
}

impl DiscFrame {
    pub fn new(center: IdealPixel, sense: Sense) -> Self {
        DiscFrame { center, sense }
    }

    /// `x = u − A_i.u`, `y = −s (v − A_i.v)` with `s` the sense's sign.
    #[inline]
    pub fn from_ideal(&self, q: IdealPixel) -> DiscPoint {
        let a = self.center.0;
        DiscPoint(Point2::new(q.0.x - a.x, -self.sense.sign() * (q.0.y - a.y)))
    }

    /// The inverse of [`DiscFrame::from_ideal`].
    #[inline]
    pub fn to_ideal(&self, p: DiscPoint) -> IdealPixel {
        let a = self.center.0;
        IdealPixel(Point2::new(a.x + p.0.x, a.y - self.sense.sign() * p.0.y))
    }

    /// A direction in ideal pixels (`du`, `dv`) as a direction of the frame.
    #[inline]
    pub fn vector_from_ideal(&self, d: Vector2<f64>) -> Vector2<f64> {
        Vector2::new(d.x, -self.sense.sign() * d.y)
    }

    /// A polar angle of the frame as a world polar angle, radians.
    pub fn world_angle(&self, theta_frame: f64) -> f64 {
        self.sense.mirror_angle(theta_frame)
    }
}

/// A straight line of the frame: the points `ρ n + λ d`, with the unit
/// normal `n = (cos θ_T, sin θ_T)` and the direction `d = n` turned +90°
/// (`(−sin θ_T, cos θ_T)`), granules moving along `+d` (docs/model.md §1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Line {
    pub normal: UnitVector2<f64>,
    /// Signed distance of the line from the origin A_i, pixels.
    pub rho: f64,
}

impl Line {
    /// The line of normal angle `theta_t` (radians) at distance `rho`.
    pub fn from_polar(theta_t: f64, rho: f64) -> Line {
        let (s, c) = theta_t.sin_cos();
        Line {
            normal: UnitVector2::new_unchecked(Vector2::new(c, s)),
            rho,
        }
    }

    /// The normal angle θ_T, radians in (−π, π].
    pub fn theta_t(&self) -> f64 {
        self.normal.y.atan2(self.normal.x)
    }

    /// The direction of motion `d` (the normal turned +90°).
    pub fn direction(&self) -> Vector2<f64> {
        Vector2::new(-self.normal.y, self.normal.x)
    }

    /// Signed distance of `p` from the line (positive on the normal's side).
    pub fn distance(&self, p: DiscPoint) -> f64 {
        p.0.x * self.normal.x + p.0.y * self.normal.y - self.rho
    }

    /// Position of `p`'s foot along the line, λ.
    pub fn along(&self, p: DiscPoint) -> f64 {
        -p.0.x * self.normal.y + p.0.y * self.normal.x
    }

    /// The point at λ along the line: `ρ n + λ d`.
    pub fn point_at(&self, lambda: f64) -> DiscPoint {
        let (n, d) = (self.normal, self.direction());
        DiscPoint(Point2::new(
            self.rho * n.x + lambda * d.x,
            self.rho * n.y + lambda * d.y,
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_is_seen_from_above_and_mirrored_for_cw() {
        let a = IdealPixel(Point2::new(100.0, 200.0));
        let ccw = DiscFrame::new(a, Sense::Ccw);
        let cw = DiscFrame::new(a, Sense::Cw);
        // 10 px right of and 20 px above A_i in the image.
        let q = IdealPixel(Point2::new(110.0, 180.0));
        assert_eq!(ccw.from_ideal(q).0, Point2::new(10.0, 20.0));
        assert_eq!(cw.from_ideal(q).0, Point2::new(10.0, -20.0));
        for f in [ccw, cw] {
            assert_eq!(f.to_ideal(f.from_ideal(q)), q);
        }
        assert_eq!(cw.world_angle(0.3), -0.3);
        let p = Point3::new(1.0, 2.0, 3.0);
        assert_eq!(Sense::Cw.mirror_point(p), Point3::new(1.0, -2.0, 3.0));
        assert_eq!(Sense::Cw.mirror_point(Sense::Cw.mirror_point(p)), p);
    }

    #[test]
    fn line_distance_and_along() {
        // θ_T = 90°: the horizontal line y = 5, moving towards −x.
        let l = Line::from_polar(std::f64::consts::FRAC_PI_2, 5.0);
        let p = DiscPoint(Point2::new(-3.0, 7.0));
        assert!((l.distance(p) - 2.0).abs() < 1e-12);
        assert!((l.along(p) - 3.0).abs() < 1e-12);
        let q = l.point_at(3.0);
        assert!((q.0.x + 3.0).abs() < 1e-12 && (q.0.y - 5.0).abs() < 1e-12);
        assert!((l.theta_t() - std::f64::consts::FRAC_PI_2).abs() < 1e-15);
    }
}
