//! A vane's pose on the turning disc: disc-frame states (distance `s` along
//! the vane and its rate) to world positions and velocities. The model disc
//! turns counter-clockwise; a clockwise disc's states are mirrored out
//! through `model::frame::Sense`, the one place the mirror is written.

use model::frame::Sense;
use nalgebra::{Point3, Vector3};

/// The disc quantities a granule's path needs to turn disc-frame states
/// into world positions.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct DiscPose {
    pub(super) omega: f64,
    pub(super) offset: f64,
    pub(super) cone: f64,
    pub(super) s_tip: f64,
    /// Model-frame (ccw) angle of the vane's h at t = 0.
    pub(super) phase: f64,
    /// The disc's sense: model-frame states are mirrored out through it.
    pub(super) sense: Sense,
}

impl DiscPose {
    /// Model-frame world position and velocity of a point at `(s, ṡ)` on the
    /// vane at time `t`.
    pub(super) fn state(&self, t: f64, s: f64, sdot: f64) -> (Point3<f64>, Vector3<f64>) {
        let beta = self.phase + self.omega * t;
        let (sb, cb) = beta.sin_cos();
        let h = Vector3::new(cb, sb, 0.0);
        let tdir = Vector3::new(-sb, cb, 0.0);
        let (so, co) = self.cone.sin_cos();
        let ell = s * co;
        let p = Point3::from(
            self.offset * tdir + ell * h + Vector3::new(0.0, 0.0, (s - self.s_tip) * so),
        );
        let e = co * h + Vector3::new(0.0, 0.0, so);
        let v = self.omega * Vector3::new(-p.y, p.x, 0.0) + sdot * e;
        (p, v)
    }

    /// A model-frame point in the world (the mirror for a cw disc).
    pub(super) fn world_point(&self, p: Point3<f64>) -> Point3<f64> {
        self.sense.mirror_point(p)
    }

    /// A model-frame vector in the world (the mirror for a cw disc).
    pub(super) fn world_vector(&self, v: Vector3<f64>) -> Vector3<f64> {
        self.sense.mirror_vector(v)
    }
}
