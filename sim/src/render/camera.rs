//! From the `[camera]` section to the workspace's one camera model
//! (`model::camera::{Lens, Camera}`) and to the rig file a user would
//! write for that camera, with the rig's failures told in scenario terms.

use model::camera::{Attitude, Camera, Distortion, Intrinsics, Lens, RawPixel};
use model::frame::Sense;
use model::kinematics::VaneGeometry;
use model::pose::Pose;
use model::rig::{CameraSection, DiscSection, ImageSection, MeasurementSection, Rig};
use nalgebra::{Point2, Point3};

use crate::error::Error;
use crate::scenario::Scenario;
use crate::scenario::optics::CameraConfig;

/// The lens the configuration describes: `f_x = f_y = f / Δp`, principal
/// point at the sensor centre unless given.
pub fn lens_from_config(c: &CameraConfig) -> Lens {
    let f_px = c.focal_length_m / c.pixel_pitch_m;
    Lens {
        width_px: c.width_px,
        height_px: c.height_px,
        intrinsics: Intrinsics {
            fx_px: f_px,
            fy_px: f_px,
            cx_px: c.cx_px.unwrap_or((c.width_px as f64 - 1.0) / 2.0),
            cy_px: c.cy_px.unwrap_or((c.height_px as f64 - 1.0) / 2.0),
        },
        distortion: Distortion::from_array(c.dist),
    }
}

/// The camera placed in the world: optical centre at
/// `(offset_x_m, offset_y_m, height_m)`, attitude from the tilts and roll.
pub fn camera_from_config(c: &CameraConfig) -> Camera {
    Camera::new(
        lens_from_config(c),
        Point3::new(c.offset_x_m, c.offset_y_m, c.height_m),
        Attitude {
            tilt_x_deg: c.tilt_x_deg,
            tilt_y_deg: c.tilt_y_deg,
            roll_deg: c.roll_deg,
        },
    )
}

/// The disc quantities a rig file states.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DiscFacts {
    pub geometry: VaneGeometry,
    pub speed_rpm: f64,
    pub sense: Sense,
}

/// Why the rig a camera and disc imply is unusable, in the rig's terms;
/// [`scenario_error`] names the scenario fields behind it.
#[derive(Debug)]
pub enum RigProblem {
    /// The axle's point in the ejection plane does not image at all.
    CentreBehindCamera,
    /// A rig field is out of its range ([`Rig::validate`]).
    Invalid(model::Error),
}

/// What the rig written for a rendered scenario says about the camera's
/// pose (`spreadcam render --rig-pose`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum RigPose {
    /// The calibration a user would write without measuring the pose: the
    /// nominal straight-down camera (no `rvec`/`tvec`), whatever the tilts.
    #[default]
    Nominal,
    /// The exact simulated pose (`[camera] rvec`, `tvec`), with the disc
    /// centre and height derived from it.
    Exact,
}

/// The rig (calibration) file for a camera and disc, as a user would write
/// it: the calibrated intrinsics and distortion, the camera's height above
/// the ejection plane, and the disc centre as seen in the raw image. For a
/// tilted camera it still states the nominal (untilted) belief, because
/// that is what the measurement model assumes. The rig is validated.
pub fn rig_from_parts(c: &CameraConfig, disc: &DiscFacts) -> Result<Rig, RigProblem> {
    rig_from_parts_with(c, disc, MeasurementSection::default(), RigPose::Nominal)
}

/// [`rig_from_parts`], with the rig's `[measurement]` (the examined ring,
/// the outlet-angle bounds, the granule) and the pose it states: with
/// [`RigPose::Exact`], the camera's exact pose, from which the measurement
/// derives the disc centre and the height (docs/model.md §15).
pub fn rig_from_parts_with(
    c: &CameraConfig,
    disc: &DiscFacts,
    measurement: MeasurementSection,
    pose: RigPose,
) -> Result<Rig, RigProblem> {
    let cam = camera_from_config(c);
    let centre = cam
        .project(&Point3::origin())
        .ok_or(RigProblem::CentreBehindCamera)?;
    let k = cam.lens.intrinsics;
    let rig = Rig {
        image: ImageSection {
            width_px: c.width_px,
            height_px: c.height_px,
        },
        camera: CameraSection {
            fx_px: k.fx_px,
            fy_px: k.fy_px,
            cx_px: k.cx_px,
            cy_px: k.cy_px,
            dist: c.dist,
            pixel_pitch_m: c.pixel_pitch_m,
            focal_length_m: c.focal_length_m,
            height_above_ejection_plane_m: c.height_m,
            rvec: None,
            tvec: None,
        },
        disc: DiscSection {
            center_px: [centre.0.x, centre.0.y],
            speed_rpm: disc.speed_rpm,
            sense: disc.sense,
            vane_radius_m: disc.geometry.vane_radius_m,
            vane_pitch_deg: disc.geometry.pitch_rad.to_degrees(),
            cone_angle_deg: disc.geometry.cone_rad.to_degrees(),
        },
        measurement,
    };
    rig.validate().map_err(RigProblem::Invalid)?;
    match pose {
        RigPose::Nominal => Ok(rig),
        RigPose::Exact => rig
            .with_pose(Pose::from_camera_from_disc(&cam.camera_from_world))
            .map_err(RigProblem::Invalid),
    }
}

/// The rig file for the scenario's camera and disc, stating the pose as
/// `pose` asks; [`super::rig_for`] is its nominal case.
pub fn rig_for_pose(s: &Scenario, pose: RigPose) -> Result<Rig, Error> {
    rig_from_parts_with(
        &s.camera,
        &DiscFacts {
            geometry: s.vane_geometry(),
            speed_rpm: s.disc.speed_rpm,
            sense: s.disc.sense,
        },
        s.measurement,
        pose,
    )
    .map_err(|p| scenario_error(p, s))
}

/// Does the scenario's `[measurement]` set rig field `field` itself? The
/// section's keys are read from its own serialisation (a field left out is
/// not written), so a field added to it needs no entry here.
fn scenario_sets(m: &MeasurementSection, field: &str) -> bool {
    field.strip_prefix("measurement.").is_some_and(|key| {
        toml::Value::try_from(m)
            .ok()
            .and_then(|v| v.as_table().map(|t| t.contains_key(key)))
            .unwrap_or(false)
    })
}

/// The pose fields that place the disc centre's image.
const POSE_FIELDS: &str = "camera.offset_x_m, camera.offset_y_m";

/// A rig problem as an error naming the scenario fields that determine the
/// failing rig field (the user wrote a scenario, not the rig).
pub fn scenario_error(problem: RigProblem, s: &Scenario) -> Error {
    let (field, value, allowed) = match problem {
        RigProblem::CentreBehindCamera => {
            return Error::Inconsistent {
                field: POSE_FIELDS.into(),
                message: "the disc centre (the axle in the ejection plane) is behind the camera; \
                          place the camera over the disc (with camera.height_m and the tilts)"
                    .into(),
            };
        }
        RigProblem::Invalid(model::Error::InvalidField {
            field,
            value,
            allowed,
        }) => (field, value, allowed),
        RigProblem::Invalid(other) => return Error::Model(other),
    };
    let pitch_field = if s.disc.vane_pitch_deg.is_some() {
        "disc.vane_pitch_deg"
    } else {
        "disc.vane_offset_m"
    };
    let (names, hint) = match field.as_str() {
        "image.width_px" => ("camera.width_px", ""),
        "image.height_px" => ("camera.height_px", ""),
        "camera.fx_px" | "camera.fy_px" => ("camera.focal_length_m, camera.pixel_pitch_m", ""),
        "camera.cx_px" => ("camera.cx_px", ""),
        "camera.cy_px" => ("camera.cy_px", ""),
        "camera.pixel_pitch_m" => ("camera.pixel_pitch_m", ""),
        "camera.focal_length_m" => ("camera.focal_length_m", ""),
        "camera.height_above_ejection_plane_m" => ("camera.height_m", ""),
        "disc.speed_rpm" => ("disc.speed_rpm", ""),
        // Set in the scenario's own [measurement]: named alike in both files.
        f if scenario_sets(&s.measurement, f) => (f, ""),
        "disc.vane_radius_m" | "measurement.ring_inner_px" => (
            "disc.vane_radius_m, camera.height_m",
            "; the vane tips (and the examined ring just outside them) must image \
             inside the frame: widen the field of view (camera.focal_length_m, \
             camera.pixel_pitch_m, camera.width_px, camera.height_px) or place the camera \
             over the disc",
        ),
        "disc.vane_pitch_deg" => (pitch_field, ""),
        "disc.cone_angle_deg" => ("disc.cone_angle_deg", ""),
        "camera.rvec" | "camera.tvec" => (
            "camera.tilt_x_deg, camera.tilt_y_deg, camera.roll_deg, camera.height_m",
            "; the exact pose (--rig-pose exact) must look down at the disc",
        ),
        // Named alike in both files: "camera.dist (k1)", ….
        f if f.starts_with("camera.dist") => (f, ""),
        f if f.starts_with("disc.center_px") => (
            POSE_FIELDS,
            "; the disc centre (the axle in the ejection plane) images too far outside \
             the frame: place the camera over the disc (camera.offset_x_m, \
             camera.offset_y_m, camera.height_m, the tilts) or widen the image",
        ),
        // The measurement defaults follow from the vane geometry.
        _ => ("disc.vane_pitch_deg, disc.cone_angle_deg", ""),
    };
    Error::Inconsistent {
        field: names.into(),
        message: format!(
            "the rig file this scenario implies would have {field} = {value}, \
             outside its allowed {allowed}{hint}"
        ),
    }
}

/// A 200 × 200 camera with the default one's field of view, over the axle:
/// the small camera of the render tests.
#[cfg(test)]
pub(crate) fn small_test_camera() -> Camera {
    camera_from_config(&crate::scenario::optics::CameraConfig {
        width_px: 200,
        height_px: 200,
        pixel_pitch_m: 9e-6 * 1008.0 / 200.0,
        offset_y_m: 0.0,
        ..crate::scenario::optics::CameraConfig::default()
    })
}

/// Where a raw pixel's line of sight meets the horizontal plane `z = z_w`
/// (world), or `None` if it never does in front of the camera.
pub fn ray_to_plane(cam: &Camera, p: RawPixel, z_w: f64) -> Option<Point3<f64>> {
    let n = cam.lens.normalized_from_raw(p).0;
    let world_from_camera = cam.camera_from_world.inverse();
    let origin = world_from_camera * Point3::origin();
    let dir = world_from_camera.rotation * nalgebra::Vector3::new(n.x, n.y, 1.0);
    if dir.z.abs() < 1e-12 {
        return None;
    }
    let s = (z_w - origin.z) / dir.z;
    if s <= 0.0 {
        return None;
    }
    Some(origin + dir * s)
}

/// The raw pixel at integer column `u`, row `v`.
pub fn pixel(u: usize, v: usize) -> RawPixel {
    RawPixel(Point2::new(u as f64, v as f64))
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Every field of `[measurement]` by its name in the files (literal,
    /// as the README writes them): set ones are the scenario's own, unset
    /// ones and other sections' are not.
    #[test]
    fn scenario_sets_names_each_measurement_field() {
        let fields = [
            "measurement.theta_out_min_deg",
            "measurement.theta_out_max_deg",
            "measurement.ring_inner_px",
            "measurement.ring_width_px",
            "measurement.granule",
            "measurement.granule_diameter_mm",
        ];
        let none = MeasurementSection::default();
        let all = MeasurementSection {
            theta_out_min_deg: Some(5.0),
            theta_out_max_deg: Some(60.0),
            ring_inner_px: Some(400.0),
            ring_width_px: Some(300.0),
            granule: Some(model::material::MaterialPreset::Kcl),
            granule_diameter_mm: Some(3.0),
        };
        for f in fields {
            assert!(scenario_sets(&all, f), "{f}");
            assert!(!scenario_sets(&none, f), "{f}");
        }
        let one = MeasurementSection {
            ring_width_px: Some(250.0),
            ..MeasurementSection::default()
        };
        assert!(scenario_sets(&one, "measurement.ring_width_px"));
        assert!(!scenario_sets(&one, "measurement.ring_inner_px"));
        assert!(!scenario_sets(&all, "disc.speed_rpm"));
        assert!(!scenario_sets(&all, "ring_width_px"));
    }

    #[test]
    fn nominal_projection_matches_hand_computation() {
        // Distortion-free camera 1 m above the plane at (0, −0.42): a point
        // at world (x, y, 0) images at u = cx + f x', v = cy − f y' with
        // x', y' relative to the camera centre, divided by the depth.
        let c = CameraConfig {
            dist: [0.0; 5],
            offset_x_m: 0.0,
            offset_y_m: -0.42,
            ..CameraConfig::default()
        };
        let cam = camera_from_config(&c);
        let f = 8.5e-3 / 9e-6;
        let (cx, cy) = (503.5, 508.5);
        let cases = [
            (0.0, 0.0, 0.0),
            (0.2, -0.5, 0.0),
            (-0.3, -0.1, 0.25),
            (0.1, -0.8, -0.3),
        ];
        for (x, y, z) in cases {
            let p = cam.project(&Point3::new(x, y, z)).unwrap().0;
            let depth = 1.0 - z;
            assert!((p.x - (cx + f * x / depth)).abs() < 1e-9);
            assert!((p.y - (cy - f * (y + 0.42) / depth)).abs() < 1e-9);
        }
    }

    #[test]
    fn distorted_projection_matches_hand_computation() {
        let c = CameraConfig {
            offset_x_m: 0.0,
            offset_y_m: -0.42,
            ..CameraConfig::default()
        };
        let cam = camera_from_config(&c);
        let f = 8.5e-3 / 9e-6;
        let (x, y) = (0.3, -0.6);
        // Camera frame: x_c = x, y_c = −(y − y_C), depth 1.
        let (xn, yn) = (x, -(y + 0.42));
        let r2 = xn * xn + yn * yn;
        let radial = 1.0 - 0.08 * r2 + 0.01 * r2 * r2;
        let p = cam.project(&Point3::new(x, y, 0.0)).unwrap().0;
        assert!((p.x - (503.5 + f * xn * radial)).abs() < 1e-9);
        assert!((p.y - (508.5 + f * yn * radial)).abs() < 1e-9);
    }

    #[test]
    fn rig_states_the_true_disc_centre() {
        let c = CameraConfig {
            offset_x_m: 0.0,
            offset_y_m: -0.42,
            ..CameraConfig::default()
        };
        let facts = DiscFacts {
            geometry: VaneGeometry::from_offset(0.391, -0.024, 10.7_f64.to_radians()),
            speed_rpm: 800.0,
            sense: Sense::Ccw,
        };
        let rig = rig_from_parts(&c, &facts).unwrap();
        let again = Rig::from_toml_str(&rig.to_toml_string()).unwrap();
        assert_eq!(rig, again);
        let f = 8.5e-3 / 9e-6;
        let (xn, yn) = (0.0_f64, -0.42_f64);
        let radial = 1.0 - 0.08 * (xn * xn + yn * yn) + 0.01 * (xn * xn + yn * yn).powi(2);
        assert!((rig.disc.center_px[1] - (508.5 + f * yn * radial)).abs() < 1e-9);
        assert!((rig.camera.fx_px - f).abs() < 1e-9);
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]

        /// Distortion then undistortion returns every point of the sensor.
        #[test]
        fn undistortion_inverts_distortion_over_the_sensor(
            u in -0.5f64..1007.5, v in -0.5f64..1017.5,
            k1 in -0.15f64..0.0, k2 in -0.02f64..0.05, p1 in -1e-3f64..1e-3, p2 in -1e-3f64..1e-3,
        ) {
            let c = CameraConfig { dist: [k1, k2, p1, p2, 0.0], ..CameraConfig::default() };
            let lens = lens_from_config(&c);
            let raw = RawPixel(Point2::new(u, v));
            let back = lens.raw_from_normalized(lens.normalized_from_raw(raw));
            prop_assert!((back.0 - raw.0).norm() < 1e-3);
        }

        /// Back-projection to a plane and projection are inverse.
        #[test]
        fn ray_to_plane_inverts_projection(
            u in 0.0f64..1007.0, v in 0.0f64..1017.0, z in -0.8f64..0.3, tilt in -5.0f64..5.0,
        ) {
            let c = CameraConfig { tilt_x_deg: tilt, ..CameraConfig::default() };
            let cam = camera_from_config(&c);
            let raw = RawPixel(Point2::new(u, v));
            let w = ray_to_plane(&cam, raw, z).unwrap();
            prop_assert!((w.z - z).abs() < 1e-9);
            let back = cam.project(&w).unwrap();
            prop_assert!((back.0 - raw.0).norm() < 1e-6);
        }
    }

    #[test]
    fn exact_rig_pose_is_the_rendered_camera() {
        let c = CameraConfig {
            tilt_x_deg: 2.0,
            tilt_y_deg: -1.5,
            roll_deg: 3.0,
            ..CameraConfig::default()
        };
        let disc = DiscFacts {
            geometry: VaneGeometry {
                vane_radius_m: 0.391,
                pitch_rad: 0.0,
                cone_rad: 0.0,
            },
            speed_rpm: 800.0,
            sense: Sense::Ccw,
        };
        let nominal = rig_from_parts(&c, &disc).unwrap();
        assert!(nominal.pose().is_none());
        let exact =
            rig_from_parts_with(&c, &disc, MeasurementSection::default(), RigPose::Exact).unwrap();
        let pose = exact.pose().unwrap();
        // The pose maps world points as the rendering camera does.
        let cam = camera_from_config(&c);
        for p in [Point3::new(0.3, -0.2, 0.0), Point3::new(-0.1, 0.4, 0.05)] {
            let a = pose.camera_from_disc() * p;
            assert!((a - cam.to_camera(&p)).norm() < 1e-12);
        }
        // Derived centre and height: the same as the nominal rig states.
        assert!(
            (Point2::from(exact.disc.center_px) - Point2::from(nominal.disc.center_px)).norm()
                < 1e-9
        );
        assert!((exact.camera.height_above_ejection_plane_m - c.height_m).abs() < 1e-12);
        let text = exact.to_toml_string();
        assert!(text.contains("rvec") && text.contains("tvec"), "{text}");
        assert_eq!(Rig::from_toml_str(&text).unwrap(), exact);
    }
}
