//! A camera's pose in the disc frame, in OpenCV's convention
//! (docs/model.md §6): `x_camera = R(rvec) · X_disc + tvec`, with `rvec` a
//! Rodrigues rotation vector (axis × angle, radians) and `tvec` in metres.
//! [`Pose`] is what a rig file's optional `[camera] rvec`/`tvec` hold and
//! what `spreadcam pose` solves for; [`Pose::camera_from_disc`] is the same
//! rigid transform as [`crate::camera::Camera::camera_from_world`].
//!
//! # Conventions
//! - The disc frame is the world frame of docs/model.md §1 (origin at the
//!   axle in the ejection plane, `z` up the axle).
//! - The nominal camera looks straight down with image `u` along disc `+x`
//!   and image `v` along disc `−y` ([`crate::camera::Camera::new`]); its
//!   `rvec` is `(π, 0, 0)`.

use nalgebra::{Isometry3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// A rigid camera pose: camera coordinates from disc coordinates.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    /// Rodrigues rotation vector, radians.
    pub rvec: [f64; 3],
    /// Translation, metres.
    pub tvec: [f64; 3],
}

impl Pose {
    /// The rotation `R(rvec)`.
    pub fn rotation(&self) -> Rotation3<f64> {
        Rotation3::new(Vector3::from(self.rvec))
    }

    /// The rigid transform `X_c = R X_d + t`.
    pub fn camera_from_disc(&self) -> Isometry3<f64> {
        Isometry3::from_parts(
            Translation3::from(Vector3::from(self.tvec)),
            UnitQuaternion::from_rotation_matrix(&self.rotation()),
        )
    }

    /// The pose of a rigid transform (the inverse of [`Pose::camera_from_disc`]).
    pub fn from_camera_from_disc(iso: &Isometry3<f64>) -> Pose {
        let r = iso.rotation.scaled_axis();
        let t = iso.translation.vector;
        Pose {
            rvec: [r.x, r.y, r.z],
            tvec: [t.x, t.y, t.z],
        }
    }

    /// The optical centre in the disc frame, `C = −Rᵀ t`.
    pub fn centre_disc(&self) -> Point3<f64> {
        Point3::from(-(self.rotation().transpose() * Vector3::from(self.tvec)))
    }

    /// The optical axis (camera `+z`) in the disc frame.
    pub fn optical_axis_disc(&self) -> Vector3<f64> {
        self.rotation().transpose() * Vector3::z()
    }

    /// True when every component is finite.
    pub fn is_finite(&self) -> bool {
        self.rvec.iter().chain(&self.tvec).all(|x| x.is_finite())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn nominal_down_looking_camera() {
        // rvec (π, 0, 0): a half turn about x maps disc (x, y, z) to
        // camera (x, −y, −z); a centre 0.5 m above the axle gives t = (0, 0, 0.5).
        let pose = Pose {
            rvec: [std::f64::consts::PI, 0.0, 0.0],
            tvec: [0.0, 0.0, 0.5],
        };
        let p = pose.camera_from_disc() * Point3::new(0.1, 0.2, 0.0);
        assert_relative_eq!(p, Point3::new(0.1, -0.2, 0.5), epsilon = 1e-15);
        assert_relative_eq!(
            pose.centre_disc(),
            Point3::new(0.0, 0.0, 0.5),
            epsilon = 1e-15
        );
        assert_relative_eq!(pose.optical_axis_disc(), -Vector3::z(), epsilon = 1e-15);
    }

    #[test]
    fn rodrigues_round_trip_matches_the_formula() {
        // R = cos θ I + (1 − cos θ) k kᵀ + sin θ [k]×, written out.
        let r: Vector3<f64> = Vector3::new(0.1, -0.3, 0.2);
        let th: f64 = r.norm();
        let k: Vector3<f64> = r / th;
        let kx = nalgebra::Matrix3::new(0.0, -k.z, k.y, k.z, 0.0, -k.x, -k.y, k.x, 0.0);
        let expected: nalgebra::Matrix3<f64> = nalgebra::Matrix3::identity() * th.cos()
            + k * k.transpose() * (1.0 - th.cos())
            + kx * th.sin();
        let pose = Pose {
            rvec: [r.x, r.y, r.z],
            tvec: [0.01, 0.02, 0.6],
        };
        assert_relative_eq!(*pose.rotation().matrix(), expected, epsilon = 1e-15);
        let back = Pose::from_camera_from_disc(&pose.camera_from_disc());
        for i in 0..3 {
            assert_relative_eq!(back.rvec[i], pose.rvec[i], epsilon = 1e-14);
            assert_relative_eq!(back.tvec[i], pose.tvec[i], epsilon = 1e-15);
        }
    }
}
