//! `[markers]`: points of known position in the disc frame (painted marks
//! on the disc rim and the frame, the hub) whose exact raw pixels `render`
//! writes to `markers.csv`, so that `spreadcam pose` can be checked against
//! the scenario's true (possibly tilted) camera.
//!
//! ```toml
//! [markers]
//! points_m = [[-0.35, 0.0, 0.0], [0.0, -0.35, 0.0], [0.15, -0.75, 0.3]]
//! ```
//!
//! Each point must be finite, within [`MAX_MARKER_DISTANCE_M`] of the axle,
//! in front of the camera and inside its image: an error names
//! `markers.points_m[i]`.

use model::camera::Camera;
use nalgebra::Point3;
use serde::{Deserialize, Serialize};

use super::Scenario;
use crate::error::Error;
use crate::render::camera_for;

/// The most markers a scenario may list.
pub const MAX_MARKERS: usize = 1000;
/// How far from the axle a marker may be, metres (per coordinate).
pub const MAX_MARKER_DISTANCE_M: f64 = 20.0;

/// `[markers]`: disc-frame points, metres.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MarkersConfig {
    pub points_m: Vec<[f64; 3]>,
}

/// The header of `markers.csv` (the columns `spreadcam pose` reads).
pub const MARKERS_CSV_HEADER: &str = "x_m,y_m,z_m,u_px,v_px";

impl MarkersConfig {
    /// Checks every point against the camera (see the module docs).
    pub fn validate(&self, cam: &Camera) -> Result<(), Error> {
        let n = self.points_m.len();
        if n == 0 || n > MAX_MARKERS {
            return Err(Error::invalid(
                "markers.points_m",
                format!("{n} points"),
                format!("1 to {MAX_MARKERS} points"),
            ));
        }
        for (i, p) in self.points_m.iter().enumerate() {
            let field = format!("markers.points_m[{i}]");
            if !p
                .iter()
                .all(|x| x.is_finite() && x.abs() <= MAX_MARKER_DISTANCE_M)
            {
                return Err(Error::invalid(
                    &field,
                    format!("{p:?}"),
                    format!("finite coordinates within ±{MAX_MARKER_DISTANCE_M} m"),
                ));
            }
            let raw = cam
                .project(&Point3::from(*p))
                .ok_or_else(|| Error::Inconsistent {
                    field: field.clone(),
                    message: format!("{p:?} lies behind the camera"),
                })?;
            if !cam.lens.contains(raw) {
                return Err(Error::Inconsistent {
                    field,
                    message: format!(
                        "{p:?} images at raw pixel ({:.1}, {:.1}), outside the {} × {} image",
                        raw.0.x, raw.0.y, cam.lens.width_px, cam.lens.height_px
                    ),
                });
            }
        }
        Ok(())
    }

    /// `markers.csv`: each point and its exact raw pixel through the camera
    /// (distortion included), full precision.
    pub fn to_csv(&self, cam: &Camera) -> String {
        let mut out = format!("{MARKERS_CSV_HEADER}\n");
        for p in &self.points_m {
            // Validated: every point images.
            if let Some(q) = cam.project(&Point3::from(*p)) {
                out.push_str(&format!("{},{},{},{},{}\n", p[0], p[1], p[2], q.0.x, q.0.y));
            }
        }
        out
    }
}

impl Scenario {
    /// `[markers]` against the scenario's camera (after the camera itself
    /// is checked).
    pub(super) fn validate_markers(&self) -> Result<(), Error> {
        match &self.markers {
            Some(m) => m.validate(&camera_for(self)),
            None => Ok(()),
        }
    }

    /// `markers.csv` for `render`, when the scenario lists markers.
    pub fn markers_csv(&self) -> Option<String> {
        self.markers.as_ref().map(|m| m.to_csv(&camera_for(self)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scenario(markers: &str) -> Result<Scenario, Error> {
        let base = include_str!("../../../scenarios/flat-plastic-spheres.toml");
        Scenario::from_toml_str(&format!("{base}\n[markers]\npoints_m = {markers}\n"))
    }

    #[test]
    fn markers_image_where_the_camera_sees_them() {
        // The default camera: 1 m above the plane at (−0.2, −0.4), straight
        // down, f/Δp = 8.5 mm / 9 µm, principal point (503.5, 508.5), barrel
        // k1 = −0.08, k2 = 0.01: a point at (x, y, z) images at
        // c + f/Δp · x_n · (1 + k1 r² + k2 r⁴), x_n = (x + 0.2, −(y + 0.4)) / (1 − z).
        let s = scenario("[[0.1, -0.2, 0.0], [-0.3, -0.5, 0.25]]").unwrap();
        let csv = s.markers_csv().unwrap();
        let mut lines = csv.lines();
        assert_eq!(lines.next(), Some(MARKERS_CSV_HEADER));
        let f = 8.5e-3 / 9e-6;
        for (line, (x, y, z)) in lines.zip([(0.1, -0.2, 0.0), (-0.3, -0.5, 0.25)]) {
            let v: Vec<f64> = line.split(',').map(|t| t.parse().unwrap()).collect();
            let (xn, yn) = ((x + 0.2) / (1.0 - z), -(y + 0.4) / (1.0 - z));
            let r2: f64 = xn * xn + yn * yn;
            let radial = 1.0 - 0.08 * r2 + 0.01 * r2 * r2;
            assert_eq!(&v[..3], &[x, y, z]);
            assert!((v[3] - (503.5 + f * xn * radial)).abs() < 1e-9, "{line}");
            assert!((v[4] - (508.5 + f * yn * radial)).abs() < 1e-9, "{line}");
        }
        assert!(scenario("[[0.0, 0.0, 0.0]]").unwrap().markers.is_some());
    }

    #[test]
    fn bad_markers_are_named() {
        let cases = [
            ("[]", "markers.points_m"),
            ("[[0.0, -0.3, 0.0], [1e9, 0.0, 0.0]]", "markers.points_m[1]"),
            (
                "[[0.0, -0.3, 0.0], [0.0, 0.0, 0.0], [0.0, -0.3, 2.0]]",
                "markers.points_m[2]: [0.0, -0.3, 2.0] lies behind",
            ),
            (
                "[[3.0, -0.3, 0.0]]",
                "markers.points_m[0]: [3.0, -0.3, 0.0] images at raw pixel",
            ),
        ];
        for (points, want) in cases {
            let err = scenario(points).unwrap_err().to_string();
            assert!(err.contains(want), "{points}: {err}");
        }
    }
}
