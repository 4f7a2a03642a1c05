//! The plane the measurement works in (docs/model.md §15): the real
//! camera's ideal pixels when the rig gives no pose (today's vertical
//! camera, untouched), otherwise the ideal pixels of the virtual camera at
//! the same optical centre looking straight down, reached through the
//! homography [`model::pose::Rectification`]. In that plane the vertical
//! camera's geometry (eq. 10, 11, 18) is exact for a camera in any pose.

use nalgebra::{UnitVector2, Vector2};

use model::camera::IdealPixel;
use model::pose::Rectification;
use model::rig::Rig;

/// Real ideal pixels ↔ the measurement plane.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plane {
    rect: Option<Rectification>,
}

impl Plane {
    /// The rig's plane: rectified when it gives a pose.
    /// The plane of an untilted camera: real ideal pixels themselves.
    #[cfg(test)]
    pub fn none() -> Plane {
        Plane { rect: None }
    }

    pub fn of(rig: &Rig) -> Plane {
        Plane {
            rect: rig.rectification(),
        }
    }

    /// True when the plane is a rectified (virtual) camera's.
    pub fn is_rectified(&self) -> bool {
        self.rect.is_some()
    }

    /// A real ideal pixel in the plane; NaN beyond the virtual camera's
    /// horizon (which no ring test passes).
    #[inline]
    pub fn plane_point(&self, q: IdealPixel) -> IdealPixel {
        match &self.rect {
            None => q,
            Some(r) => r.to_virtual(q),
        }
    }

    /// A point of the plane as a real ideal pixel.
    #[inline]
    pub fn ideal_point(&self, q: IdealPixel) -> IdealPixel {
        match &self.rect {
            None => q,
            Some(r) => r.from_virtual(q),
        }
    }

    /// A line's normal `n` at the real ideal pixel `q`, in the plane: the
    /// tangent is carried by the homography's Jacobian, then turned back.
    #[inline]
    pub fn plane_normal(&self, q: IdealPixel, n: UnitVector2<f64>) -> UnitVector2<f64> {
        match &self.rect {
            None => n,
            Some(r) => {
                let t = r.direction_to_virtual(q, Vector2::new(-n.y, n.x));
                UnitVector2::new_normalize(Vector2::new(t.y, -t.x))
            }
        }
    }

    /// A_i, the disc centre in the plane: the ideal image of the recorded
    /// centre, or the virtual image of the axle point.
    pub fn disc_centre(&self, rig: &Rig) -> IdealPixel {
        match &self.rect {
            None => rig.lens().ideal_from_raw(rig.center_raw()),
            Some(r) => r.disc_centre(),
        }
    }
}
