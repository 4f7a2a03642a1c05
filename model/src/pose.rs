//! A camera's pose in the disc frame, in OpenCV's convention
//! (docs/model.md §6): `x_camera = R(rvec) · X_disc + tvec`, with `rvec` a
//! Rodrigues rotation vector (axis × angle, radians) and `tvec` in metres.
//! [`Pose`] is what a rig file's optional `[camera] rvec`/`tvec` hold and
//! what `spreadcam pose` solves for; [`Pose::camera_from_disc`] is the same
//! rigid transform as [`crate::camera::Camera::camera_from_world`].
//!
//! [`Rectification`] (docs/model.md §15) is what makes a camera in any pose
//! measurable exactly: a rotation about the optical centre maps rays to
//! rays, so the homography `H = K_v · R_v · K⁻¹` turns the real camera's
//! ideal pixels into those of a *virtual* camera at the same optical centre
//! looking straight down (the nominal attitude), in which the vertical
//! camera's geometry (eq. 10, 11, 18) holds exactly.
//!
//! # Conventions
//! - The disc frame is the world frame of docs/model.md §1 (origin at the
//!   axle in the ejection plane, `z` up the axle).
//! - The nominal camera looks straight down with image `u` along disc `+x`
//!   and image `v` along disc `−y` ([`crate::camera::Camera::new`]); its
//!   `rvec` is `(π, 0, 0)`.

use nalgebra::{
    Isometry3, Matrix3, Point2, Point3, Rotation3, Translation3, UnitQuaternion, Vector2, Vector3,
};
use serde::{Deserialize, Serialize};

use crate::camera::{IdealPixel, Lens, Normalized, RawPixel};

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

    /// The nominal (straight-down) pose with optical centre `c` (disc
    /// frame): `R = R_nom` (rows `x_c = +x_d`, `y_c = −y_d`, `z_c = −z_d`,
    /// the half turn `rvec = (π, 0, 0)`) and `t = −R_nom c = (−c.x, c.y, c.z)`.
    pub fn nominal(c: Point3<f64>) -> Pose {
        Pose {
            rvec: [std::f64::consts::PI, 0.0, 0.0],
            tvec: [-c.x, c.y, c.z],
        }
    }

    /// Where the axle's point in the ejection plane (the disc frame's
    /// origin) is recorded, through the lens's distortion; `None` when it
    /// is not in front of the camera.
    pub fn disc_centre_raw(&self, lens: &Lens) -> Option<RawPixel> {
        let t = self.tvec;
        (t[2] > 0.0)
            .then(|| lens.raw_from_normalized(Normalized(Point2::new(t[0] / t[2], t[1] / t[2]))))
    }

    /// The rectification of a lens in this pose (docs/model.md §15).
    pub fn rectification(&self, lens: &Lens) -> Rectification {
        Rectification::new(self, lens)
    }
}

/// The rotation of the nominal, straight-down camera: camera axes written
/// in the disc frame, `x_c = +x_d`, `y_c = −y_d`, `z_c = −z_d`.
fn nominal_rotation() -> Matrix3<f64> {
    Matrix3::new(1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0)
}

/// The map from a real camera's ideal pixels to those of the virtual camera
/// at the same optical centre in the nominal attitude, with square pixels
/// `f̄ = (f_x + f_y) / 2` and the real principal point (docs/model.md §15).
///
/// A ray `d_c = R (X − C)` of the real camera is `d_v = R_nom Rᵀ d_c` in the
/// virtual one, so `q_v ≃ K_v R_nom Rᵀ K⁻¹ q` (homogeneous). The map is a
/// homography: straight lines stay straight. A real pixel whose ray points
/// at or above the virtual camera's horizon has no virtual image
/// ([`Rectification::to_virtual`] gives NaN).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rectification {
    /// Real ideal pixels → virtual ideal pixels (homogeneous).
    h: Matrix3<f64>,
    /// Its inverse.
    h_inv: Matrix3<f64>,
    /// The optical centre in the disc frame.
    centre: Point3<f64>,
    /// `f̄`, the virtual camera's focal length in pixels.
    f_px: f64,
    /// The principal point, shared by both cameras.
    principal: Point2<f64>,
}

impl Rectification {
    pub fn new(pose: &Pose, lens: &Lens) -> Rectification {
        let k = lens.matrix();
        let i = &lens.intrinsics;
        let f_px = 0.5 * (i.fx_px + i.fy_px);
        let k_v = Matrix3::new(f_px, 0.0, i.cx_px, 0.0, f_px, i.cy_px, 0.0, 0.0, 1.0);
        let k_inv = Matrix3::new(
            1.0 / i.fx_px,
            0.0,
            -i.cx_px / i.fx_px,
            0.0,
            1.0 / i.fy_px,
            -i.cy_px / i.fy_px,
            0.0,
            0.0,
            1.0,
        );
        let k_v_inv = Matrix3::new(
            1.0 / f_px,
            0.0,
            -i.cx_px / f_px,
            0.0,
            1.0 / f_px,
            -i.cy_px / f_px,
            0.0,
            0.0,
            1.0,
        );
        let r = *pose.rotation().matrix();
        let r_v = nominal_rotation() * r.transpose();
        Rectification {
            h: k_v * r_v * k_inv,
            h_inv: k * r_v.transpose() * k_v_inv,
            centre: pose.centre_disc(),
            f_px,
            principal: Point2::new(i.cx_px, i.cy_px),
        }
    }

    /// A real ideal pixel in the virtual camera; NaN when its ray does not
    /// point below the virtual camera's horizon.
    #[inline]
    pub fn to_virtual(&self, q: IdealPixel) -> IdealPixel {
        IdealPixel(apply(&self.h, q.0))
    }

    /// A virtual ideal pixel in the real camera; NaN when its ray is behind
    /// the real camera.
    #[inline]
    pub fn from_virtual(&self, q: IdealPixel) -> IdealPixel {
        IdealPixel(apply(&self.h_inv, q.0))
    }

    /// The image under [`Rectification::to_virtual`] of a direction `t`
    /// at the real ideal pixel `q`: `J(q) t`, with `J` the homography's
    /// Jacobian (so a line's tangent stays its tangent). Not normalised.
    pub fn direction_to_virtual(&self, q: IdealPixel, t: Vector2<f64>) -> Vector2<f64> {
        let h = &self.h;
        let p = q.0;
        let w = h[(2, 0)] * p.x + h[(2, 1)] * p.y + h[(2, 2)];
        let v = apply(h, p);
        // ∂(x/w)/∂p = (h_row0 − (x/w) h_row2) / w, alike for y.
        let dw = h[(2, 0)] * t.x + h[(2, 1)] * t.y;
        Vector2::new(
            (h[(0, 0)] * t.x + h[(0, 1)] * t.y - v.x * dw) / w,
            (h[(1, 0)] * t.x + h[(1, 1)] * t.y - v.y * dw) / w,
        )
    }

    /// The virtual image of the axle's point in the ejection plane: `P +
    /// f̄ (−C.x, C.y) / C.z` (the nominal camera's projection of the origin).
    pub fn disc_centre(&self) -> IdealPixel {
        let c = self.centre;
        IdealPixel(Point2::new(
            self.principal.x - self.f_px * c.x / c.z,
            self.principal.y + self.f_px * c.y / c.z,
        ))
    }

    /// The optical centre's height above the ejection plane, `C.z`, metres.
    pub fn height_m(&self) -> f64 {
        self.centre.z
    }

    /// `f̄ = (f_x + f_y) / 2`, the virtual camera's focal length, pixels.
    pub fn f_px(&self) -> f64 {
        self.f_px
    }

    /// The homography (real ideal → virtual ideal pixels), for tests and
    /// diagnostics.
    pub fn matrix(&self) -> Matrix3<f64> {
        self.h
    }
}

/// `h · (p, 1)`, dehomogenised; NaN unless the third coordinate is positive
/// (the point is in front of the target camera).
#[inline]
fn apply(h: &Matrix3<f64>, p: Point2<f64>) -> Point2<f64> {
    let x = h[(0, 0)] * p.x + h[(0, 1)] * p.y + h[(0, 2)];
    let y = h[(1, 0)] * p.x + h[(1, 1)] * p.y + h[(1, 2)];
    let w = h[(2, 0)] * p.x + h[(2, 1)] * p.y + h[(2, 2)];
    if w > 0.0 {
        Point2::new(x / w, y / w)
    } else {
        Point2::new(f64::NAN, f64::NAN)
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

    fn lens(fx: f64, fy: f64) -> Lens {
        Lens {
            width_px: 1008,
            height_px: 1018,
            intrinsics: crate::camera::Intrinsics {
                fx_px: fx,
                fy_px: fy,
                cx_px: 503.5,
                cy_px: 508.5,
            },
            distortion: crate::camera::Distortion::NONE,
        }
    }

    #[test]
    fn rectification_is_the_straight_down_camera_at_the_same_centre() {
        use crate::camera::{Attitude, Camera};
        // A tilted, rolled camera with non-square pixels; the virtual camera
        // is the nominal one at the same centre with f̄ = (fx + fy) / 2.
        let centre = Point3::new(0.07, -0.12, 1.1);
        let att = Attitude {
            tilt_x_deg: 6.0,
            tilt_y_deg: -4.0,
            roll_deg: 9.0,
        };
        let real = Camera::new(lens(940.0, 950.0), centre, att);
        let virt = Camera::new(lens(945.0, 945.0), centre, Attitude::default());
        let pose = Pose::from_camera_from_disc(&real.camera_from_world);
        let rect = pose.rectification(&real.lens);
        assert_relative_eq!(rect.height_m(), 1.1, epsilon = 1e-12);
        assert_relative_eq!(rect.f_px(), 945.0);
        for k in 0..40 {
            let t = k as f64 * 0.7;
            let x = Point3::new(0.5 * t.cos(), 0.45 * t.sin(), 0.05 * (t * 1.3).sin());
            let q = real.project_ideal(&x).unwrap();
            let v = rect.to_virtual(q).0;
            assert_relative_eq!(v, virt.project_ideal(&x).unwrap().0, epsilon = 1e-8);
            assert_relative_eq!(rect.from_virtual(IdealPixel(v)).0, q.0, epsilon = 1e-8);
        }
        // The disc centre: P + f̄ (−C.x, C.y) / C.z, the nominal projection.
        let a = virt.project_ideal(&Point3::origin()).unwrap().0;
        assert_relative_eq!(rect.disc_centre().0, a, epsilon = 1e-9);
        assert_relative_eq!(
            a,
            Point2::new(503.5 - 945.0 * 0.07 / 1.1, 508.5 - 945.0 * 0.12 / 1.1),
            epsilon = 1e-9
        );
        // The raw disc centre is the real projection of the axle point.
        let c = pose.disc_centre_raw(&real.lens).unwrap().0;
        assert_relative_eq!(
            c,
            real.project(&Point3::origin()).unwrap().0,
            epsilon = 1e-9
        );
    }

    #[test]
    fn directions_follow_the_homography() {
        // J t against a central difference of the map itself.
        let pose = Pose {
            rvec: [3.0, 0.2, -0.1],
            tvec: [0.05, 0.1, 1.0],
        };
        let rect = pose.rectification(&lens(944.0, 944.0));
        let q = Point2::new(700.0, 300.0);
        let t = Vector2::new(0.6, -0.8);
        let h = 1e-4;
        let f = |s: f64| rect.to_virtual(IdealPixel(q + t * s)).0;
        let d = (f(h) - f(-h)) / (2.0 * h);
        let j = rect.direction_to_virtual(IdealPixel(q), t);
        assert_relative_eq!(j, d, epsilon = 1e-6);
    }

    #[test]
    fn nominal_pose_is_the_identity_rectification() {
        let c = Point3::new(0.03, -0.2, 0.9);
        let pose = Pose::nominal(c);
        assert_relative_eq!(pose.centre_disc(), c, epsilon = 1e-15);
        let rect = pose.rectification(&lens(944.44, 944.44));
        assert_relative_eq!(rect.matrix(), Matrix3::identity(), epsilon = 1e-12);
        // Beyond the virtual horizon there is no image.
        let side = Pose {
            rvec: [std::f64::consts::FRAC_PI_2, 0.0, 0.0],
            tvec: [0.0, 0.0, 1.0],
        };
        let r = side.rectification(&lens(944.44, 944.44));
        assert!(
            r.to_virtual(IdealPixel(Point2::new(503.5, 0.0)))
                .0
                .x
                .is_nan()
        );
    }
}
