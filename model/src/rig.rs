//! The rig (calibration) file: everything the measurement knows about a
//! setup, and nothing it could only know from a simulator. A user writes it
//! by hand for a real camera (OpenCV's camera matrix and distortion, the
//! disc's geometry and speed); the renderer writes the same format.
//!
//! ```toml
//! [image]
//! width_px = 1008
//! height_px = 1018
//!
//! [camera]
//! fx_px = 944.44
//! fy_px = 944.44
//! cx_px = 503.5
//! cy_px = 508.5
//! dist = [-0.08, 0.01, 0.0, 0.0, 0.0]   # OpenCV order k1, k2, p1, p2, k3
//! pixel_pitch_m = 9e-6
//! focal_length_m = 8.5e-3
//! height_above_ejection_plane_m = 1.0  # optional with a pose
//! # rvec = [3.141592653589793, 0.0, 0.0] # optional pose (both or neither):
//! # tvec = [0.0, 0.0, 1.0]               # x_cam = R(rvec) X_disc + tvec
//!
//! [disc]
//! center_px = [503.5, 508.5]            # image of the axle in the ejection plane, raw pixels (optional with a pose)
//! speed_rpm = 800.0
//! sense = "ccw"                         # seen from above (from the camera)
//! vane_radius_m = 0.391
//! vane_pitch_deg = -3.518
//! cone_angle_deg = 10.7
//!
//! [measurement]                          # optional
//! theta_out_min_deg = 15.0
//! theta_out_max_deg = 75.0
//! ring_inner_px = 390.0
//! ring_width_px = 300.0
//! granule = "kcl"                        # the ballistic correction flies it with drag
//! granule_diameter_mm = 3.0              # default the preset's mean
//! ```

use std::path::Path;

use nalgebra::{Point2, Vector3};
use serde::{Deserialize, Serialize};

use crate::camera::{Distortion, Intrinsics, Lens, RawPixel};
use crate::error::Error;
use crate::flight::{FlightParams, STANDARD_AIR_DENSITY_KG_PER_M3};
use crate::frame::Sense;
use crate::kinematics::VaneGeometry;
use crate::limits::{self, check_closed, check_open};
use crate::material::MaterialPreset;
use crate::pose::{Pose, Rectification};

/// `[image]`: the sensor size the calibration belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ImageSection {
    pub width_px: u32,
    pub height_px: u32,
}

/// `[camera]`: OpenCV intrinsics plus the physical quantities the paper's
/// geometry uses.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraSection {
    pub fx_px: f64,
    pub fy_px: f64,
    pub cx_px: f64,
    pub cy_px: f64,
    /// OpenCV's `[k1, k2, p1, p2, k3]`.
    pub dist: [f64; 5],
    pub pixel_pitch_m: f64,
    pub focal_length_m: f64,
    /// Height of the optical centre above the ejection plane Π. Optional in
    /// the file when the pose is given (then `C.z` of the pose; if given too,
    /// the two must agree within [`POSE_HEIGHT_TOLERANCE_M`]); after parsing
    /// it always holds the value the measurement uses.
    #[serde(default = "unset")]
    pub height_above_ejection_plane_m: f64,
    /// Optional pose, OpenCV's convention (`x_camera = R(rvec) X_disc +
    /// tvec`, radians and metres; [`crate::pose::Pose`]). Both or neither;
    /// [`Rig::pose`] gives it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rvec: Option<[f64; 3]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tvec: Option<[f64; 3]>,
}

/// `[disc]`: the spinner as measured on the setup.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DiscSection {
    /// Image of the axle's point in the ejection plane, raw (distorted)
    /// pixels. Optional in the file when the camera's pose is given (then
    /// the pose's projection of the axle point through the lens; if given
    /// too, the two must agree within [`POSE_CENTER_TOLERANCE_PX`]); after
    /// parsing it always holds the value the measurement uses.
    #[serde(default = "unset2")]
    pub center_px: [f64; 2],
    pub speed_rpm: f64,
    pub sense: Sense,
    pub vane_radius_m: f64,
    /// Horizontal pitch α at the tip; positive when the tip trails the root.
    pub vane_pitch_deg: f64,
    /// Vertical angle Ω of the vanes; 0 for a flat disc.
    pub cone_angle_deg: f64,
}

/// `[measurement]`: optional settings; anything left out takes its default.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct MeasurementSection {
    /// Smallest plausible horizontal outlet angle (default 5°: a granule
    /// dropped near the tip leaves almost tangentially).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub theta_out_min_deg: Option<f64>,
    /// Largest plausible horizontal outlet angle (default: the frictionless
    /// bound of the disc's geometry plus a margin, see
    /// [`Rig::default_theta_out_max_deg`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub theta_out_max_deg: Option<f64>,
    /// Inner radius of the examined ring about the disc centre, ideal pixels
    /// (default: 1.05 × the vane radius in pixels).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ring_inner_px: Option<f64>,
    /// Width of the examined ring, pixels (default 300).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ring_width_px: Option<f64>,
    /// The granules' material, a preset: the ballistic correction flies
    /// its granule with drag (default: none, a drag-free flight).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub granule: Option<MaterialPreset>,
    /// That granule's diameter, mm (default: the preset's mean); needs
    /// `granule`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub granule_diameter_mm: Option<f64>,
}

/// A whole rig file. Construct with [`Rig::from_toml_str`] or [`Rig::load`],
/// which validate every field; a `Rig` built by hand should be passed
/// through [`Rig::validate`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Rig {
    pub image: ImageSection,
    pub camera: CameraSection,
    pub disc: DiscSection,
    #[serde(default)]
    pub measurement: MeasurementSection,
}

/// A field left out of the file (resolved from the pose, or an error).
fn unset() -> f64 {
    f64::NAN
}

fn unset2() -> [f64; 2] {
    [f64::NAN; 2]
}

/// How far a stated `disc.center_px` may lie from the pose's projection of
/// the axle point, raw pixels.
pub const POSE_CENTER_TOLERANCE_PX: f64 = 0.5;
/// How far a stated `camera.height_above_ejection_plane_m` may lie from the
/// pose's `C.z`, metres.
pub const POSE_HEIGHT_TOLERANCE_M: f64 = 1e-3;
/// Largest `|rvec|`: a rotation vector needs no more than a half turn; the
/// slack admits a half turn written with rounding.
pub const MAX_RVEC_NORM: f64 = std::f64::consts::PI + 1e-6;
/// Largest `|tvec|`, metres.
pub const MAX_TVEC_NORM_M: f64 = 100.0;
/// The optical axis must point down the axle within this angle, degrees.
pub const MAX_AXIS_FROM_VERTICAL_DEG: f64 = 45.0;

/// Default bounds of the horizontal outlet angle, degrees.
pub const DEFAULT_THETA_OUT_MIN_DEG: f64 = 5.0;
/// Margin added to the frictionless bound for the default largest θ_out: it
/// covers the concave-disc difference between apparent and true angles and
/// measurement noise.
pub const THETA_OUT_MAX_MARGIN_DEG: f64 = 8.0;
/// Default ring width, pixels (the paper's "about 300 pixels").
pub const DEFAULT_RING_WIDTH_PX: f64 = 300.0;
/// Default inner ring radius as a multiple of the vane radius in pixels:
/// just outside the tips, so the turning vanes' blurred arcs stay out.
pub const DEFAULT_RING_INNER_FACTOR: f64 = 1.05;

impl Rig {
    /// Parses and validates a rig file's text.
    pub fn from_toml_str(text: &str) -> Result<Rig, Error> {
        let mut rig: Rig = toml::from_str(text).map_err(|e| Error::RigParse(e.to_string()))?;
        rig.resolve_pose()?;
        rig.validate()?;
        Ok(rig)
    }

    /// The camera's pose, when the rig gives one (`[camera] rvec` and `tvec`).
    pub fn pose(&self) -> Option<Pose> {
        match (self.camera.rvec, self.camera.tvec) {
            (Some(rvec), Some(tvec)) => Some(Pose { rvec, tvec }),
            _ => None,
        }
    }

    /// The rectification to the virtual straight-down camera when the rig
    /// gives a pose (docs/model.md §15); `None` for today's vertical camera.
    pub fn rectification(&self) -> Option<Rectification> {
        self.pose().map(|p| p.rectification(&self.lens()))
    }

    /// This rig with the camera's pose, the disc centre and the height
    /// derived from it, validated.
    pub fn with_pose(&self, pose: Pose) -> Result<Rig, Error> {
        let mut rig = *self;
        rig.camera.rvec = Some(pose.rvec);
        rig.camera.tvec = Some(pose.tvec);
        rig.camera.height_above_ejection_plane_m = f64::NAN;
        rig.disc.center_px = [f64::NAN; 2];
        rig.resolve_pose()?;
        rig.validate()?;
        Ok(rig)
    }

    /// Fills the disc centre and the height from the pose where the file
    /// left them out, and checks them against it where it did not.
    fn resolve_pose(&mut self) -> Result<(), Error> {
        self.check_pose()?;
        let Some(pose) = self.pose() else {
            if self.camera.height_above_ejection_plane_m.is_nan() {
                return Err(Error::invalid(
                    "camera.height_above_ejection_plane_m",
                    "missing",
                    "required unless [camera] rvec and tvec give the camera's pose",
                ));
            }
            if self.disc.center_px.iter().any(|x| x.is_nan()) {
                return Err(Error::invalid(
                    "disc.center_px",
                    "missing",
                    "required unless [camera] rvec and tvec give the camera's pose",
                ));
            }
            return Ok(());
        };
        let (centre, height) = self.pose_derived(&pose)?;
        if self.camera.height_above_ejection_plane_m.is_nan() {
            self.camera.height_above_ejection_plane_m = height;
        }
        if self.disc.center_px.iter().any(|x| x.is_nan()) {
            self.disc.center_px = centre;
        }
        self.check_pose_agreement(&pose)
    }

    /// The disc centre (raw pixels) and the height the pose implies.
    fn pose_derived(&self, pose: &Pose) -> Result<([f64; 2], f64), Error> {
        let c = pose.disc_centre_raw(&self.lens()).ok_or_else(|| {
            Error::invalid(
                "camera.tvec",
                format!("{:?}", pose.tvec),
                "a pose with the axle point in front of the camera (tvec z > 0)",
            )
        })?;
        Ok(([c.0.x, c.0.y], pose.centre_disc().z))
    }

    /// The pose fields on their own: both or neither, finite, bounded, and a
    /// camera that looks down at the disc.
    fn check_pose(&self) -> Result<(), Error> {
        let c = &self.camera;
        let pose = match (c.rvec, c.tvec) {
            (None, None) => return Ok(()),
            (Some(rvec), Some(tvec)) => Pose { rvec, tvec },
            (r, _) => {
                let (given, missing) = if r.is_some() {
                    ("camera.rvec", "camera.tvec")
                } else {
                    ("camera.tvec", "camera.rvec")
                };
                return Err(Error::invalid(
                    missing,
                    "missing",
                    format!("given together with {given} (both or neither)"),
                ));
            }
        };
        for (name, v) in [("camera.rvec", pose.rvec), ("camera.tvec", pose.tvec)] {
            if !v.iter().all(|x| x.is_finite()) {
                return Err(Error::invalid(name, format!("{v:?}"), "finite components"));
            }
        }
        let norm = |v: [f64; 3]| Vector3::from(v).norm();
        if norm(pose.rvec) > MAX_RVEC_NORM {
            return Err(Error::invalid(
                "camera.rvec",
                format!("{:?} (|rvec| = {:.6})", pose.rvec, norm(pose.rvec)),
                format!("|rvec| ≤ π = {MAX_RVEC_NORM:.6} rad (a rotation vector)"),
            ));
        }
        if norm(pose.tvec) > MAX_TVEC_NORM_M {
            return Err(Error::invalid(
                "camera.tvec",
                format!("{:?} (|tvec| = {:.3} m)", pose.tvec, norm(pose.tvec)),
                format!("|tvec| ≤ {MAX_TVEC_NORM_M} m"),
            ));
        }
        if pose.tvec[2] <= 0.0 {
            return Err(Error::invalid(
                "camera.tvec",
                format!("{:?}", pose.tvec),
                "the axle point in front of the camera (tvec z > 0)",
            ));
        }
        let down = -pose.optical_axis_disc().z;
        let max = MAX_AXIS_FROM_VERTICAL_DEG.to_radians().cos();
        if down < max {
            return Err(Error::invalid(
                "camera.rvec",
                format!(
                    "{:?} (optical axis {:.2}° from straight down)",
                    pose.rvec,
                    down.clamp(-1.0, 1.0).acos().to_degrees()
                ),
                format!(
                    "a camera looking down the axle within {MAX_AXIS_FROM_VERTICAL_DEG}° \
                     (rvec = [π, 0, 0] looks straight down)"
                ),
            ));
        }
        Ok(())
    }

    /// A stated disc centre and height must be the pose's, within tolerance.
    fn check_pose_agreement(&self, pose: &Pose) -> Result<(), Error> {
        let (centre, height) = self.pose_derived(pose)?;
        let d = &self.disc.center_px;
        let off = (d[0] - centre[0]).hypot(d[1] - centre[1]);
        if off.is_nan() || off > POSE_CENTER_TOLERANCE_PX {
            return Err(Error::invalid(
                "disc.center_px",
                format!("[{}, {}]", d[0], d[1]),
                format!(
                    "the pose's image of the axle point, [{:.3}, {:.3}], within \
                     {POSE_CENTER_TOLERANCE_PX} px (it is {off:.3} px away; leave \
                     disc.center_px out to use the pose's)",
                    centre[0], centre[1]
                ),
            ));
        }
        let h = self.camera.height_above_ejection_plane_m;
        let dh = (h - height).abs();
        if dh.is_nan() || dh > POSE_HEIGHT_TOLERANCE_M {
            return Err(Error::invalid(
                "camera.height_above_ejection_plane_m",
                h,
                format!(
                    "the pose's height of the optical centre, {height:.6} m, within \
                     {POSE_HEIGHT_TOLERANCE_M} m (it is {:.6} m away; leave it out to use \
                     the pose's)",
                    (h - height).abs()
                ),
            ));
        }
        Ok(())
    }

    /// Reads, parses and validates a rig file.
    pub fn load(path: &Path) -> Result<Rig, Error> {
        let text = std::fs::read_to_string(path).map_err(|source| Error::Io {
            path: path.display().to_string(),
            source,
        })?;
        Rig::from_toml_str(&text).map_err(|e| Error::InFile {
            path: path.display().to_string(),
            source: Box::new(e),
        })
    }

    /// The rig file's text.
    pub fn to_toml_string(&self) -> String {
        toml::to_string(self).expect("a rig always serialises")
    }

    /// Checks every field against its allowed range.
    pub fn validate(&self) -> Result<(), Error> {
        let i = &self.image;
        limits::IMAGE_SIDE_PX.check("image.width_px", i.width_px as f64)?;
        limits::IMAGE_SIDE_PX.check("image.height_px", i.height_px as f64)?;
        let pixels = i.width_px as u64 * i.height_px as u64;
        if pixels > limits::IMAGE_PIXELS {
            return Err(Error::invalid(
                "image.width_px × image.height_px",
                pixels,
                format!("at most {} pixels", limits::IMAGE_PIXELS),
            ));
        }
        let c = &self.camera;
        limits::FOCAL_PX.check("camera.fx_px", c.fx_px)?;
        limits::FOCAL_PX.check("camera.fy_px", c.fy_px)?;
        check_closed("camera.cx_px", c.cx_px, 0.0, i.width_px as f64)?;
        check_closed("camera.cy_px", c.cy_px, 0.0, i.height_px as f64)?;
        for (k, name) in c.dist.iter().zip(["k1", "k2", "p1", "p2", "k3"]) {
            limits::DISTORTION_COEFFICIENT.check(&format!("camera.dist ({name})"), *k)?;
        }
        limits::PIXEL_PITCH_M.check("camera.pixel_pitch_m", c.pixel_pitch_m)?;
        limits::FOCAL_LENGTH_M.check("camera.focal_length_m", c.focal_length_m)?;
        check_closed(
            "camera.height_above_ejection_plane_m",
            c.height_above_ejection_plane_m,
            0.05,
            100.0,
        )?;
        let nominal = c.focal_length_m / c.pixel_pitch_m;
        if (c.fx_px - nominal).abs() > 0.1 * nominal {
            return Err(Error::invalid(
                "camera.fx_px",
                c.fx_px,
                format!(
                    "within 10 % of focal_length_m / pixel_pitch_m = {nominal:.2} (the two must describe the same lens)"
                ),
            ));
        }
        let d = &self.disc;
        let (w, h) = (i.width_px as f64, i.height_px as f64);
        check_closed("disc.center_px (u)", d.center_px[0], -2.0 * w, 3.0 * w)?;
        check_closed("disc.center_px (v)", d.center_px[1], -2.0 * h, 3.0 * h)?;
        limits::SPEED_RPM.check("disc.speed_rpm", d.speed_rpm)?;
        limits::VANE_RADIUS_M.check("disc.vane_radius_m", d.vane_radius_m)?;
        limits::VANE_PITCH_DEG.check("disc.vane_pitch_deg", d.vane_pitch_deg)?;
        limits::CONE_ANGLE_DEG.check("disc.cone_angle_deg", d.cone_angle_deg)?;
        self.check_pose()?;
        if let Some(pose) = self.pose() {
            self.check_pose_agreement(&pose)?;
        }
        let m = &self.measurement;
        let lo = m.theta_out_min_deg.unwrap_or(DEFAULT_THETA_OUT_MIN_DEG);
        let hi = m
            .theta_out_max_deg
            .unwrap_or_else(|| self.default_theta_out_max_deg());
        check_open("measurement.theta_out_min_deg", lo, 0.0, 90.0)?;
        check_open("measurement.theta_out_max_deg", hi, lo, 90.0)?;
        if let Some(r) = m.ring_inner_px {
            check_open("measurement.ring_inner_px", r, 0.0, 1e5)?;
        }
        if let Some(r) = m.ring_width_px {
            check_open("measurement.ring_width_px", r, 0.0, 1e5)?;
        }
        if let Some(d) = m.granule_diameter_mm {
            if m.granule.is_none() {
                return Err(Error::invalid(
                    "measurement.granule_diameter_mm",
                    d,
                    "only with measurement.granule (the material whose granule it sizes)",
                ));
            }
            limits::check_left_open("measurement.granule_diameter_mm", d, 0.0, 100.0)?;
        }
        self.check_pixel_sizes()
    }

    /// The sizes in pixels that the rig implies, bounded by the image before
    /// anything is allocated from them: the Hough accumulator grows with the
    /// vane radius in pixels, and a vane circle (or ring) beyond the
    /// farthest image corner leaves nothing to measure.
    fn check_pixel_sizes(&self) -> Result<(), Error> {
        let reach = self.farthest_corner_px();
        let r_vane = self.vane_radius_px();
        if r_vane.is_nan() || r_vane > reach {
            return Err(Error::invalid(
                "disc.vane_radius_m",
                self.disc.vane_radius_m,
                format!(
                    "a vane circle inside the image's reach: with camera.fx_px, fy_px = {}, {} and \
                     camera.height_above_ejection_plane_m = {} the vane radius is {r_vane:.4e} px, \
                     but the farthest image corner is {reach:.1} px from the disc centre",
                    self.camera.fx_px, self.camera.fy_px, self.camera.height_above_ejection_plane_m
                ),
            ));
        }
        let (inner, _) = self.ring_px();
        if inner.is_nan() || inner >= reach {
            return Err(Error::invalid(
                "measurement.ring_inner_px",
                inner,
                format!(
                    "less than {reach:.1} px, the distance from the disc centre to the farthest image corner"
                ),
            ));
        }
        Ok(())
    }

    /// The distance from the disc centre's ideal image A_i to the farthest
    /// corner of the image, ideal pixels (of the virtual camera when the rig
    /// gives a pose, docs/model.md §15).
    pub fn farthest_corner_px(&self) -> f64 {
        let lens = self.lens();
        let rect = self.rectification();
        let a = match &rect {
            Some(r) => r.disc_centre().0,
            None => lens.ideal_from_raw(self.center_raw()).0,
        };
        self.corners()
            .iter()
            .map(|&(u, v)| {
                let q = lens.ideal_from_raw(RawPixel(Point2::new(u, v)));
                let q = rect.map_or(q, |r| r.to_virtual(q)).0;
                // A corner beyond the virtual camera's horizon reaches
                // arbitrarily far.
                let d = (q - a).norm();
                if d.is_nan() { f64::INFINITY } else { d }
            })
            .fold(0.0, f64::max)
    }

    /// The image corners, raw pixels.
    fn corners(&self) -> [(f64, f64); 4] {
        let (w, h) = (
            self.image.width_px as f64 - 0.5,
            self.image.height_px as f64 - 0.5,
        );
        [(-0.5, -0.5), (w, -0.5), (-0.5, h), (w, h)]
    }

    /// The lens (sensor size, camera matrix, distortion).
    pub fn lens(&self) -> Lens {
        Lens {
            width_px: self.image.width_px,
            height_px: self.image.height_px,
            intrinsics: Intrinsics {
                fx_px: self.camera.fx_px,
                fy_px: self.camera.fy_px,
                cx_px: self.camera.cx_px,
                cy_px: self.camera.cy_px,
            },
            distortion: Distortion::from_array(self.camera.dist),
        }
    }

    /// The disc centre's image as recorded.
    pub fn center_raw(&self) -> RawPixel {
        RawPixel(Point2::new(self.disc.center_px[0], self.disc.center_px[1]))
    }

    /// Vane geometry for the kinematics.
    pub fn vane_geometry(&self) -> VaneGeometry {
        VaneGeometry {
            vane_radius_m: self.disc.vane_radius_m,
            pitch_rad: self.disc.vane_pitch_deg.to_radians(),
            cone_rad: self.disc.cone_angle_deg.to_radians(),
        }
    }

    /// Angular speed magnitude, rad/s.
    pub fn omega_rad_s(&self) -> f64 {
        crate::units::rad_per_s_from_rpm(self.disc.speed_rpm)
    }

    /// `f / Δp` in pixels, taken from the calibrated camera matrix (the
    /// mean of fx and fy; square pixels are assumed, as in the paper).
    pub fn f_over_dp(&self) -> f64 {
        0.5 * (self.camera.fx_px + self.camera.fy_px)
    }

    /// The drag constant K (1/m) of the granule `[measurement]` names, in
    /// still air of standard density (docs/model.md §5); 0 when it names
    /// none.
    pub fn drag_k_per_m(&self) -> f64 {
        let m = &self.measurement;
        m.granule.map_or(0.0, |g| {
            let mat = g.material();
            let d_mm = m.granule_diameter_mm.unwrap_or(mat.diameter_mean_mm);
            FlightParams::drag_k(
                STANDARD_AIR_DENSITY_KG_PER_M3,
                mat.drag_coefficient,
                mat.density_kg_per_m3,
                d_mm * 1e-3,
            )
        })
    }

    /// The vane radius in ideal pixels: `r_vane · f / (Δp · H)` (docs/model.md §6).
    pub fn vane_radius_px(&self) -> f64 {
        self.disc.vane_radius_m * self.f_over_dp() / self.camera.height_above_ejection_plane_m
    }

    /// The default largest horizontal outlet angle, degrees. θ_out is
    /// bounded (the paper's §3.2): a granule sliding without friction from
    /// the axle leaves with at most u = ω r_vane cos α (energy in the
    /// rotating frame; gravity on a concave disc only lowers it), so by
    /// docs/model.md §4 tan θ_out ≤ cos²α cos Ω / (1 − cos α sin α cos Ω), whatever
    /// the speed. Friction only lowers θ_out further. A margin is added.
    pub fn default_theta_out_max_deg(&self) -> f64 {
        let (sa, ca) = self.disc.vane_pitch_deg.to_radians().sin_cos();
        let co = self.disc.cone_angle_deg.to_radians().cos();
        let bound = (ca * ca * co).atan2(1.0 - ca * sa * co).to_degrees();
        (bound + THETA_OUT_MAX_MARGIN_DEG).min(85.0)
    }

    /// θ_out bounds in radians.
    pub fn theta_out_bounds_rad(&self) -> (f64, f64) {
        let m = &self.measurement;
        (
            m.theta_out_min_deg
                .unwrap_or(DEFAULT_THETA_OUT_MIN_DEG)
                .to_radians(),
            m.theta_out_max_deg
                .unwrap_or_else(|| self.default_theta_out_max_deg())
                .to_radians(),
        )
    }

    /// Ring `(inner, outer)` radii in ideal pixels.
    pub fn ring_px(&self) -> (f64, f64) {
        let m = &self.measurement;
        let inner = m
            .ring_inner_px
            .unwrap_or(DEFAULT_RING_INNER_FACTOR * self.vane_radius_px());
        let width = m.ring_width_px.unwrap_or(DEFAULT_RING_WIDTH_PX);
        (inner, inner + width)
    }
}

/// The paper's rig as a rig file (1008 × 1018 px, 8.5 mm lens, 9 µm pixels,
/// 1 m above the ejection plane, the concave disc of its Fig. 11), centred
/// disc: a starting point for a hand-written file, and the rig of tests and
/// benchmarks.
pub const EXAMPLE_RIG: &str = r#"
[image]
width_px = 1008
height_px = 1018

[camera]
fx_px = 944.44
fy_px = 944.44
cx_px = 503.5
cy_px = 508.5
dist = [-0.08, 0.01, 0.0, 0.0, 0.0]
pixel_pitch_m = 9e-6
focal_length_m = 8.5e-3
height_above_ejection_plane_m = 1.0

[disc]
center_px = [503.5, 508.5]
speed_rpm = 800.0
sense = "ccw"
vane_radius_m = 0.391
vane_pitch_deg = -3.518
cone_angle_deg = 10.7
"#;

#[cfg(test)]
mod tests {
    use super::*;

    const EXAMPLE: &str = EXAMPLE_RIG;

    #[test]
    fn example_parses_and_round_trips() {
        let rig = Rig::from_toml_str(EXAMPLE).unwrap();
        assert_eq!(rig.image.width_px, 1008);
        assert!((rig.vane_radius_px() - 0.391 * 944.44).abs() < 1e-9);
        let again = Rig::from_toml_str(&rig.to_toml_string()).unwrap();
        assert_eq!(rig, again);
    }

    #[test]
    fn default_theta_out_bound_is_the_frictionless_outlet() {
        // Flat radial vanes: frictionless from the axle, u = ω r, so θ_out = 45°.
        let flat = Rig::from_toml_str(
            &EXAMPLE
                .replace("vane_pitch_deg = -3.518", "vane_pitch_deg = 0.0")
                .replace("cone_angle_deg = 10.7", "cone_angle_deg = 0.0"),
        )
        .unwrap();
        assert!(
            (flat.default_theta_out_max_deg() - (45.0 + THETA_OUT_MAX_MARGIN_DEG)).abs() < 1e-12
        );
        // Pitched concave vanes: the same bound through the forward kinematics.
        let rig = Rig::from_toml_str(EXAMPLE).unwrap();
        let geom = rig.vane_geometry();
        let u = rig.omega_rad_s() * geom.vane_radius_m * geom.pitch_rad.cos();
        let v = crate::kinematics::outlet_from_relative_speed(&geom, rig.omega_rad_s(), u);
        let expected = v.theta_out().to_degrees() + THETA_OUT_MAX_MARGIN_DEG;
        assert!((rig.default_theta_out_max_deg() - expected).abs() < 1e-9);
        assert!((rig.theta_out_bounds_rad().1 - expected.to_radians()).abs() < 1e-9);
    }

    #[test]
    fn bad_values_name_the_field() {
        let cases = [
            ("speed_rpm = 800.0", "speed_rpm = -5.0", "disc.speed_rpm"),
            (
                "cone_angle_deg = 10.7",
                "cone_angle_deg = 50.0",
                "disc.cone_angle_deg",
            ),
            ("fx_px = 944.44", "fx_px = 2000.0", "camera.fx_px"),
            ("width_px = 1008", "width_px = 4", "image.width_px"),
            (
                "width_px = 1008\nheight_px = 1018",
                "width_px = 65536\nheight_px = 65536",
                "image.width_px × image.height_px",
            ),
        ];
        for (from, to, field) in cases {
            let err = Rig::from_toml_str(&EXAMPLE.replace(from, to)).unwrap_err();
            assert!(err.to_string().contains(field), "{err}");
        }
        let err = Rig::from_toml_str(&EXAMPLE.replace("[disc]", "[disc]\nbogus = 1")).unwrap_err();
        assert!(err.to_string().contains("bogus"), "{err}");
    }

    #[test]
    fn a_named_granule_gives_its_drag() {
        // No granule, no drag.
        assert_eq!(Rig::from_toml_str(EXAMPLE).unwrap().drag_k_per_m(), 0.0);
        // K = 3 ρ_air C_d / (4 ρ_p d): KCl (C_d 0.5, 1990 kg/m³) at its
        // mean 3 mm, then at 2 mm, in air of 1.2 kg/m³.
        let with = |extra: &str| Rig::from_toml_str(&format!("{EXAMPLE}\n[measurement]\n{extra}"));
        let kcl = with("granule = \"kcl\"").unwrap();
        let want = 3.0 * 1.2 * 0.5 / (4.0 * 1990.0 * 3e-3);
        assert!(
            (kcl.drag_k_per_m() - want).abs() < 1e-15,
            "{}",
            kcl.drag_k_per_m()
        );
        let small = with("granule = \"kcl\"\ngranule_diameter_mm = 2.0").unwrap();
        assert!((small.drag_k_per_m() - 1.5 * want).abs() < 1e-15);
        assert_eq!(Rig::from_toml_str(&small.to_toml_string()).unwrap(), small);
        // A diameter needs its material, and a positive size.
        for (extra, allowed) in [
            ("granule_diameter_mm = 2.0", "only with measurement.granule"),
            ("granule = \"kcl\"\ngranule_diameter_mm = 0.0", "(0, 100]"),
        ] {
            let err = with(extra).unwrap_err().to_string();
            assert!(err.contains("measurement.granule_diameter_mm"), "{err}");
            assert!(err.contains(allowed), "{err}");
        }
        let err = with("granule = \"sand\"").unwrap_err().to_string();
        assert!(err.contains("sand") && err.contains("kcl"), "{err}");
    }

    #[test]
    fn load_errors_name_the_file_and_the_field() {
        let dir = std::env::temp_dir().join(format!("model-rig-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("bad-rig.toml");
        std::fs::write(
            &path,
            EXAMPLE.replace("speed_rpm = 800.0", "speed_rpm = -5.0"),
        )
        .unwrap();
        let err = Rig::load(&path).unwrap_err().to_string();
        assert!(
            err.contains("bad-rig.toml") && err.contains("disc.speed_rpm"),
            "{err}"
        );
        std::fs::write(&path, "[image]\nwidth_px = \"wide\"\n").unwrap();
        let err = Rig::load(&path).unwrap_err().to_string();
        assert!(
            err.contains("bad-rig.toml") && err.contains("width_px"),
            "{err}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn pixel_sizes_are_bounded_by_the_image() {
        // The example: A_i at the image centre, farthest corner at
        // √(503.5² + 508.5²) ≈ 715.6 px (pinhole-equivalent, a little more
        // through the barrel distortion); the vane circle is 369 px.
        let rig = Rig::from_toml_str(EXAMPLE).unwrap();
        let reach = rig.farthest_corner_px();
        assert!(reach > 715.0 && reach < 800.0, "{reach}");
        // A 4.9 m vane 5 cm under the lens: 9.3e4 px, far beyond the image.
        let far = EXAMPLE
            .replace("vane_radius_m = 0.391", "vane_radius_m = 4.9")
            .replace(
                "height_above_ejection_plane_m = 1.0",
                "height_above_ejection_plane_m = 0.05",
            );
        let err = Rig::from_toml_str(&far).unwrap_err().to_string();
        assert!(
            err.contains("disc.vane_radius_m") && err.contains("farthest image corner"),
            "{err}"
        );
        // A ring that starts beyond the image.
        let ring = format!("{EXAMPLE}\n[measurement]\nring_inner_px = 900.0\n");
        let err = Rig::from_toml_str(&ring).unwrap_err().to_string();
        assert!(err.contains("measurement.ring_inner_px"), "{err}");
    }

    /// The example with a pose: the nominal camera 1 m over the axle, with
    /// the given extra lines in `[camera]` and the two optional fields
    /// removed.
    fn posed(extra: &str) -> String {
        EXAMPLE
            .replace("height_above_ejection_plane_m = 1.0\n", "")
            .replace("center_px = [503.5, 508.5]\n", "")
            .replace("[camera]\n", &format!("[camera]\n{extra}\n"))
    }

    const NOMINAL_POSE: &str = "rvec = [3.141592653589793, 0.0, 0.0]\ntvec = [0.0, 0.0, 1.0]";

    #[test]
    fn a_pose_gives_the_centre_and_the_height() {
        let rig = Rig::from_toml_str(&posed(NOMINAL_POSE)).unwrap();
        assert!((rig.camera.height_above_ejection_plane_m - 1.0).abs() < 1e-15);
        assert!((rig.disc.center_px[0] - 503.5).abs() < 1e-9);
        assert!((rig.disc.center_px[1] - 508.5).abs() < 1e-9);
        // The pose's accessors and the round trip.
        assert_eq!(rig.pose().unwrap().tvec, [0.0, 0.0, 1.0]);
        let again = Rig::from_toml_str(&rig.to_toml_string()).unwrap();
        assert_eq!(rig, again);
        // An offset camera: the axle point images at P − f (t.x, t.y) / t.z
        // through the lens (k1 = −0.08, k2 = 0.01 at r² = 0.1² + 0.05²).
        let rig = Rig::from_toml_str(&posed(
            "rvec = [3.141592653589793, 0.0, 0.0]\ntvec = [0.12, -0.06, 1.2]",
        ))
        .unwrap();
        let (x, y) = (0.1, -0.05);
        let r2: f64 = x * x + y * y;
        let radial = 1.0 - 0.08 * r2 + 0.01 * r2 * r2;
        let expected = [503.5 + 944.44 * x * radial, 508.5 + 944.44 * y * radial];
        for (got, want) in rig.disc.center_px.iter().zip(expected) {
            assert!((got - want).abs() < 1e-6, "{:?}", rig.disc.center_px);
        }
        assert!((rig.camera.height_above_ejection_plane_m - 1.2).abs() < 1e-12);
        // No pose and no height: the height is missing.
        let err = Rig::from_toml_str(&EXAMPLE.replace("height_above_ejection_plane_m = 1.0\n", ""))
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("camera.height_above_ejection_plane_m") && err.contains("missing"),
            "{err}"
        );
        let err = Rig::from_toml_str(&EXAMPLE.replace("center_px = [503.5, 508.5]\n", ""))
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("disc.center_px") && err.contains("missing"),
            "{err}"
        );
    }

    #[test]
    fn stated_centre_and_height_must_agree_with_the_pose() {
        let with = |lines: &str| {
            let text = posed(NOMINAL_POSE).replace("[disc]\n", &format!("[disc]\n{lines}\n"));
            Rig::from_toml_str(&text)
        };
        assert!(with("center_px = [503.9, 508.5]").is_ok());
        let err = with("center_px = [504.5, 508.5]").unwrap_err().to_string();
        assert!(
            err.contains("disc.center_px") && err.contains("1.000 px away"),
            "{err}"
        );
        let height = |h: &str| {
            Rig::from_toml_str(&posed(NOMINAL_POSE).replace(
                "[disc]\n",
                &format!("height_above_ejection_plane_m = {h}\n[disc]\n"),
            ))
        };
        // (A key after [camera]'s other keys still belongs to [camera].)
        assert!(height("1.0005").is_ok());
        let err = height("1.01").unwrap_err().to_string();
        assert!(
            err.contains("camera.height_above_ejection_plane_m") && err.contains("0.010000 m away"),
            "{err}"
        );
    }

    #[test]
    fn bad_poses_name_the_field() {
        let cases = [
            ("rvec = [3.141592653589793, 0.0, 0.0]", "camera.tvec"),
            ("tvec = [0.0, 0.0, 1.0]", "camera.rvec"),
            ("rvec = [3.2, 0.0, 0.0]\ntvec = [0.0, 0.0, 1.0]", "|rvec|"),
            (
                "rvec = [3.14159, 0.0, 0.0]\ntvec = [0.0, 0.0, 150.0]",
                "|tvec|",
            ),
            (
                "rvec = [3.14159, 0.0, 0.0]\ntvec = [0.0, 0.0, -1.0]",
                "in front of the camera",
            ),
            // A half turn about x then 50° more: looking 50° off vertical.
            (
                "rvec = [2.2689, 0.0, 0.0]\ntvec = [0.0, 0.0, 1.0]",
                "from straight down",
            ),
            ("rvec = [nan, 0.0, 0.0]\ntvec = [0.0, 0.0, 1.0]", "finite"),
        ];
        for (lines, what) in cases {
            let err = Rig::from_toml_str(&posed(lines)).unwrap_err().to_string();
            assert!(
                err.contains(what) && err.contains("camera."),
                "{lines}: {err}"
            );
        }
        // A pose built by hand is checked by validate too.
        let mut rig = Rig::from_toml_str(EXAMPLE).unwrap();
        rig.camera.rvec = Some([std::f64::consts::PI, 0.0, 0.0]);
        let err = rig.validate().unwrap_err().to_string();
        assert!(err.contains("camera.tvec"), "{err}");
    }
}
