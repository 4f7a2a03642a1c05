//! The one camera model of the workspace: a pinhole with OpenCV's
//! Brown–Conrady distortion (docs/model.md §6), and a rigid pose in the world.
//!
//! Three 2-D frames are kept apart by type, because mixing them is the
//! classic calibration bug:
//! - [`Normalized`]: ideal (undistorted) image-plane coordinates `X_c/Z_c`, `Y_c/Z_c`;
//! - [`RawPixel`]: pixel coordinates as the sensor records them (distorted);
//! - [`IdealPixel`]: pixel coordinates after distortion correction, `K · Normalized`.
//!
//! The renderer projects world points to [`RawPixel`]; the pipeline maps raw
//! pixels to [`IdealPixel`] and measures there.

use nalgebra::{Isometry3, Matrix3, Point2, Point3, Rotation3, Translation3, UnitQuaternion};
use serde::{Deserialize, Serialize};

/// Ideal image-plane coordinates (`x = X_c/Z_c`, `y = Y_c/Z_c`), dimensionless.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Normalized(pub Point2<f64>);

/// Pixel coordinates in the recorded (distorted) image; pixel centres at integers.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RawPixel(pub Point2<f64>);

/// Pixel coordinates of an ideal pinhole camera with the same camera matrix.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IdealPixel(pub Point2<f64>);

/// The camera matrix in OpenCV form, in pixels.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Intrinsics {
    /// Focal length over horizontal pixel pitch, `f / Δp_x`.
    pub fx_px: f64,
    /// Focal length over vertical pixel pitch, `f / Δp_y`.
    pub fy_px: f64,
    /// Principal point, column.
    pub cx_px: f64,
    /// Principal point, row.
    pub cy_px: f64,
}

/// OpenCV's five distortion coefficients, in OpenCV's order `k1, k2, p1, p2, k3`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Distortion {
    pub k1: f64,
    pub k2: f64,
    pub p1: f64,
    pub p2: f64,
    pub k3: f64,
}

impl Distortion {
    /// No distortion: an ideal pinhole.
    pub const NONE: Distortion = Distortion {
        k1: 0.0,
        k2: 0.0,
        p1: 0.0,
        p2: 0.0,
        k3: 0.0,
    };

    /// The coefficients as OpenCV lists them.
    pub fn as_array(&self) -> [f64; 5] {
        [self.k1, self.k2, self.p1, self.p2, self.k3]
    }

    /// From OpenCV's order `[k1, k2, p1, p2, k3]`.
    pub fn from_array(d: [f64; 5]) -> Self {
        Distortion {
            k1: d[0],
            k2: d[1],
            p1: d[2],
            p2: d[3],
            k3: d[4],
        }
    }

    /// True when every coefficient is zero.
    pub fn is_none(&self) -> bool {
        self.as_array().iter().all(|c| *c == 0.0)
    }

    /// Applies the distortion to ideal normalized coordinates (docs/model.md §6).
    pub fn distort(&self, n: Normalized) -> Normalized {
        let (d, _) = self.distort_with_jacobian(n.0.x, n.0.y);
        Normalized(Point2::new(d[0], d[1]))
    }

    /// The distortion polynomial at normalized `(x, y)` and its Jacobian
    /// (rows `x_d`, `y_d`; columns `x`, `y`; symmetric off the diagonal):
    /// the workspace's one evaluation of it, for projection, for
    /// [`Distortion::undistort`] and for the pipeline's fast undistortion.
    #[inline]
    pub fn distort_with_jacobian(&self, x: f64, y: f64) -> ([f64; 2], [[f64; 2]; 2]) {
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (self.k1 + r2 * (self.k2 + r2 * self.k3));
        let xd = x * radial + 2.0 * self.p1 * x * y + self.p2 * (r2 + 2.0 * x * x);
        let yd = y * radial + self.p1 * (r2 + 2.0 * y * y) + 2.0 * self.p2 * x * y;
        // d radial / d r².
        let dr = self.k1 + r2 * (2.0 * self.k2 + 3.0 * self.k3 * r2);
        let jxx = radial + 2.0 * x * x * dr + 2.0 * self.p1 * y + 6.0 * self.p2 * x;
        let jxy = 2.0 * x * y * dr + 2.0 * self.p1 * x + 2.0 * self.p2 * y;
        let jyy = radial + 2.0 * y * y * dr + 6.0 * self.p1 * y + 2.0 * self.p2 * x;
        ([xd, yd], [[jxx, jxy], [jxy, jyy]])
    }

    /// Inverts [`Distortion::distort`]. Starts with OpenCV's fixed-point
    /// iteration (as `undistortPoints`) and finishes with Newton steps on the
    /// exact Jacobian, so the residual is far below 1e-6 px for any lens a
    /// real calibration produces.
    pub fn undistort(&self, d: Normalized) -> Normalized {
        if self.is_none() {
            return d;
        }
        let (xd, yd) = (d.0.x, d.0.y);
        let (mut x, mut y) = (xd, yd);
        for _ in 0..8 {
            let r2 = x * x + y * y;
            let icdist = 1.0 / (1.0 + r2 * (self.k1 + r2 * (self.k2 + r2 * self.k3)));
            if !icdist.is_finite() || icdist <= 0.0 {
                break;
            }
            let dx = 2.0 * self.p1 * x * y + self.p2 * (r2 + 2.0 * x * x);
            let dy = self.p1 * (r2 + 2.0 * y * y) + 2.0 * self.p2 * x * y;
            x = (xd - dx) * icdist;
            y = (yd - dy) * icdist;
        }
        for _ in 0..20 {
            let (cur, j) = self.distort_with_jacobian(x, y);
            let (ex, ey) = (cur[0] - xd, cur[1] - yd);
            if ex.abs() < 1e-15 && ey.abs() < 1e-15 {
                break;
            }
            let det = j[0][0] * j[1][1] - j[0][1] * j[1][0];
            if det.abs() < 1e-300 {
                break;
            }
            x -= (j[1][1] * ex - j[0][1] * ey) / det;
            y -= (-j[1][0] * ex + j[0][0] * ey) / det;
        }
        Normalized(Point2::new(x, y))
    }
}

/// The intrinsic part of the camera: sensor size, camera matrix, distortion.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lens {
    pub width_px: u32,
    pub height_px: u32,
    pub intrinsics: Intrinsics,
    pub distortion: Distortion,
}

impl Lens {
    /// Ideal normalized coordinates to recorded pixel coordinates.
    pub fn raw_from_normalized(&self, n: Normalized) -> RawPixel {
        let d = self.distortion.distort(n).0;
        let k = &self.intrinsics;
        RawPixel(Point2::new(
            k.fx_px * d.x + k.cx_px,
            k.fy_px * d.y + k.cy_px,
        ))
    }

    /// Recorded pixel coordinates to ideal normalized coordinates.
    pub fn normalized_from_raw(&self, p: RawPixel) -> Normalized {
        let k = &self.intrinsics;
        let d = Normalized(Point2::new(
            (p.0.x - k.cx_px) / k.fx_px,
            (p.0.y - k.cy_px) / k.fy_px,
        ));
        self.distortion.undistort(d)
    }

    /// Ideal normalized coordinates to ideal pixel coordinates (`K · n`).
    pub fn ideal_from_normalized(&self, n: Normalized) -> IdealPixel {
        let k = &self.intrinsics;
        IdealPixel(Point2::new(
            k.fx_px * n.0.x + k.cx_px,
            k.fy_px * n.0.y + k.cy_px,
        ))
    }

    /// Ideal pixel coordinates to ideal normalized coordinates (`K⁻¹ · p`).
    pub fn normalized_from_ideal(&self, p: IdealPixel) -> Normalized {
        let k = &self.intrinsics;
        Normalized(Point2::new(
            (p.0.x - k.cx_px) / k.fx_px,
            (p.0.y - k.cy_px) / k.fy_px,
        ))
    }

    /// Distortion correction of one recorded pixel position.
    pub fn ideal_from_raw(&self, p: RawPixel) -> IdealPixel {
        self.ideal_from_normalized(self.normalized_from_raw(p))
    }

    /// Where an ideal pixel position is recorded on the sensor.
    pub fn raw_from_ideal(&self, p: IdealPixel) -> RawPixel {
        self.raw_from_normalized(self.normalized_from_ideal(p))
    }

    /// The raw image's area per unit area of the ideal image at `p` (the
    /// determinant of ∂raw/∂ideal; below 1 where a barrel lens compresses
    /// the image). A granule's light is the same whatever the lens, so its
    /// image's raw pixel values, per unit ideal area, read that much too
    /// low: what a profile integrated over ideal pixels is multiplied by.
    pub fn raw_area_per_ideal(&self, p: IdealPixel) -> f64 {
        let n = self.normalized_from_ideal(p).0;
        let (_, [[jxx, jxy], [jyx, jyy]]) = self.distortion.distort_with_jacobian(n.x, n.y);
        // In pixels diag(fx, fy) · J · diag(1/fx, 1/fy): the same determinant.
        jxx * jyy - jxy * jyx
    }

    /// The principal point `P`.
    pub fn principal_point(&self) -> IdealPixel {
        IdealPixel(Point2::new(self.intrinsics.cx_px, self.intrinsics.cy_px))
    }

    /// The camera matrix `K`.
    pub fn matrix(&self) -> Matrix3<f64> {
        let k = &self.intrinsics;
        Matrix3::new(k.fx_px, 0.0, k.cx_px, 0.0, k.fy_px, k.cy_px, 0.0, 0.0, 1.0)
    }

    /// True when a raw pixel position lies on the sensor (pixel centres at
    /// integers, so the sensor spans `[-0.5, width - 0.5]`).
    pub fn contains(&self, p: RawPixel) -> bool {
        p.0.x >= -0.5
            && p.0.y >= -0.5
            && p.0.x <= self.width_px as f64 - 0.5
            && p.0.y <= self.height_px as f64 - 0.5
    }
}

/// Camera attitude as small deviations from the nominal one (optical axis
/// straight down along −z of the world, image `u` along world +x, image `v`
/// along world −y). Angles rotate the camera about its own axes, applied in
/// the order roll (about the optical axis), then tilt about camera x, then
/// tilt about camera y.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Attitude {
    /// Rotation about the camera's x axis (image rows tip), degrees.
    #[serde(default)]
    pub tilt_x_deg: f64,
    /// Rotation about the camera's y axis (image columns tip), degrees.
    #[serde(default)]
    pub tilt_y_deg: f64,
    /// Rotation about the optical axis, degrees.
    #[serde(default)]
    pub roll_deg: f64,
}

/// A calibrated camera placed in the world.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    pub lens: Lens,
    /// Rigid transform taking world coordinates (metres) to camera coordinates.
    pub camera_from_world: Isometry3<f64>,
}

impl Camera {
    /// A camera with optical centre `centre_w` (world, metres) and the given
    /// attitude about the nominal straight-down one.
    pub fn new(lens: Lens, centre_w: Point3<f64>, attitude: Attitude) -> Self {
        // Rows of the nominal rotation are the camera axes written in the world:
        // x_c = +x_w, y_c = −y_w, z_c = −z_w (a proper rotation: x × y = z).
        let nominal = Rotation3::from_matrix_unchecked(Matrix3::new(
            1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0,
        ));
        let extra = Rotation3::from_axis_angle(
            &nalgebra::Vector3::y_axis(),
            attitude.tilt_y_deg.to_radians(),
        ) * Rotation3::from_axis_angle(
            &nalgebra::Vector3::x_axis(),
            attitude.tilt_x_deg.to_radians(),
        ) * Rotation3::from_axis_angle(
            &nalgebra::Vector3::z_axis(),
            attitude.roll_deg.to_radians(),
        );
        let rot = extra * nominal;
        let q = UnitQuaternion::from_rotation_matrix(&rot);
        // X_c = R (X_w − C) = R X_w − R C.
        let t = -(rot * centre_w.coords);
        Camera {
            lens,
            camera_from_world: Isometry3::from_parts(Translation3::from(t), q),
        }
    }

    /// The optical centre in the world.
    pub fn centre_w(&self) -> Point3<f64> {
        self.camera_from_world.inverse() * Point3::origin()
    }

    /// World point to camera coordinates.
    pub fn to_camera(&self, p_w: &Point3<f64>) -> Point3<f64> {
        self.camera_from_world * p_w
    }

    /// Ideal normalized projection of a world point; `None` at or behind the
    /// camera plane.
    pub fn project_normalized(&self, p_w: &Point3<f64>) -> Option<Normalized> {
        let c = self.to_camera(p_w);
        if c.z <= 1e-9 {
            return None;
        }
        Some(Normalized(Point2::new(c.x / c.z, c.y / c.z)))
    }

    /// Where a world point is recorded on the sensor (through the distortion).
    pub fn project(&self, p_w: &Point3<f64>) -> Option<RawPixel> {
        self.project_normalized(p_w)
            .map(|n| self.lens.raw_from_normalized(n))
    }

    /// Ideal pinhole projection of a world point, in pixels.
    pub fn project_ideal(&self, p_w: &Point3<f64>) -> Option<IdealPixel> {
        self.project_normalized(p_w)
            .map(|n| self.lens.ideal_from_normalized(n))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn paper_lens(dist: Distortion) -> Lens {
        Lens {
            width_px: 1008,
            height_px: 1018,
            intrinsics: Intrinsics {
                fx_px: 8.5e-3 / 9e-6,
                fy_px: 8.5e-3 / 9e-6,
                cx_px: 503.5,
                cy_px: 508.5,
            },
            distortion: dist,
        }
    }

    #[test]
    fn nominal_camera_sees_world_from_above() {
        let cam = Camera::new(
            paper_lens(Distortion::NONE),
            Point3::new(0.0, 0.0, 1.0),
            Attitude::default(),
        );
        let f = 8.5e-3 / 9e-6;
        // A point 0.1 m along +x in the ejection plane, 1 m below the camera.
        let p = cam.project(&Point3::new(0.1, 0.0, 0.0)).unwrap();
        assert_relative_eq!(p.0.x, 503.5 + 0.1 * f, epsilon = 1e-9);
        assert_relative_eq!(p.0.y, 508.5, epsilon = 1e-9);
        // World +y is image up (v decreasing).
        let p = cam.project(&Point3::new(0.0, 0.2, 0.0)).unwrap();
        assert_relative_eq!(p.0.x, 503.5, epsilon = 1e-9);
        assert_relative_eq!(p.0.y, 508.5 - 0.2 * f, epsilon = 1e-9);
        // Height 0.5 above the plane doubles the image offset.
        let p = cam.project(&Point3::new(0.1, 0.0, 0.5)).unwrap();
        assert_relative_eq!(p.0.x, 503.5 + 0.2 * f, epsilon = 1e-9);
        assert!(cam.project(&Point3::new(0.0, 0.0, 1.5)).is_none());
        assert_relative_eq!(cam.centre_w().z, 1.0, epsilon = 1e-12);
    }

    #[test]
    fn distortion_matches_hand_computation() {
        let d = Distortion {
            k1: -0.2,
            k2: 0.05,
            p1: 0.001,
            p2: -0.002,
            k3: 0.01,
        };
        let (x, y) = (0.3_f64, -0.2_f64);
        let r2 = 0.13_f64;
        let radial = 1.0 - 0.2 * r2 + 0.05 * r2 * r2 + 0.01 * r2 * r2 * r2;
        let xd = x * radial + 2.0 * 0.001 * x * y - 0.002 * (r2 + 2.0 * x * x);
        let yd = y * radial + 0.001 * (r2 + 2.0 * y * y) + 2.0 * -0.002 * x * y;
        let got = d.distort(Normalized(Point2::new(x, y))).0;
        assert_relative_eq!(got.x, xd, epsilon = 1e-15);
        assert_relative_eq!(got.y, yd, epsilon = 1e-15);
    }

    #[test]
    fn undistort_inverts_distort_over_the_sensor() {
        let lens = paper_lens(Distortion {
            k1: -0.25,
            k2: 0.12,
            p1: 0.0012,
            p2: -0.0008,
            k3: -0.02,
        });
        for v in (0..1018).step_by(37) {
            for u in (0..1008).step_by(41) {
                let raw = RawPixel(Point2::new(u as f64, v as f64));
                let back = lens.raw_from_normalized(lens.normalized_from_raw(raw));
                assert!((back.0 - raw.0).norm() < 1e-6, "{u},{v}");
            }
        }
    }

    #[test]
    fn raw_area_per_ideal_pixel() {
        // A pure k1 barrel maps radius r to r (1 + k1 r²): radially
        // stretched by 1 + 3 k1 r², tangentially by 1 + k1 r².
        let k1 = -0.08;
        let lens = paper_lens(Distortion {
            k1,
            ..Distortion::NONE
        });
        let f = lens.intrinsics.fx_px;
        for (x, y) in [(0.0, 0.0), (0.3, 0.0), (-0.2, 0.4), (0.5, -0.5)] {
            let q = IdealPixel(Point2::new(503.5 + f * x, 508.5 + f * y));
            let r2 = x * x + y * y;
            let closed = (1.0 + k1 * r2) * (1.0 + 3.0 * k1 * r2);
            assert_relative_eq!(lens.raw_area_per_ideal(q), closed, epsilon = 1e-12);
        }
        // Any lens: the area of a small square's raw image, by the
        // shoelace formula on its mapped corners.
        let lens = paper_lens(Distortion {
            k1: -0.2,
            k2: 0.05,
            p1: 0.001,
            p2: -0.002,
            k3: 0.01,
        });
        for (u, v) in [(100.0, 900.0), (503.5, 508.5), (950.0, 60.0)] {
            let h = 0.01;
            let corners: Vec<Point2<f64>> = [(-h, -h), (h, -h), (h, h), (-h, h)]
                .iter()
                .map(|(du, dv)| {
                    lens.raw_from_ideal(IdealPixel(Point2::new(u + du, v + dv)))
                        .0
                })
                .collect();
            let area: f64 = (0..4)
                .map(|i| {
                    let (a, b) = (corners[i], corners[(i + 1) % 4]);
                    a.x * b.y - b.x * a.y
                })
                .sum::<f64>()
                / 2.0;
            let got = lens.raw_area_per_ideal(IdealPixel(Point2::new(u, v)));
            assert_relative_eq!(got, area / (4.0 * h * h), epsilon = 1e-6);
        }
    }
}
