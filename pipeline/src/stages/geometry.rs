//! From a fitted line to a trajectory (docs/model.md §11 and §4): the
//! eq. 10–11 geometry of the line in the frame seen from above, the eq. 18
//! concave correction, and the outlet kinematics.
//!
//! - [`line_geometry`] → [`LineGeometry`]: θ_out_im, θ_vane, the ejection
//!   point E and y_ET(P) of one line;
//! - [`Kinematics`]: the rig's constants the velocities need, and
//!   [`Kinematics::trajectories`], which turns the extraction's lines into
//!   the sorted [`Trajectory`] rows.

use nalgebra::Point2;

use model::camera::{IdealPixel, Lens};
use model::frame::{DiscFrame, DiscPoint};
use model::kinematics::{
    VaneGeometry, concave_correction, omega_out_from_theta_out, outlet_from_theta_out,
};
use model::rig::Rig;

use super::PolarLine;
use super::extract::FittedLine;
use super::rectify::Plane;
use super::uncertainty::Assessment;
use crate::output::{Quality, Trajectory};

/// The eq. 10–11 and eq. 18 geometry of a line in the ccw frame seen from
/// above (ideal pixels, origin A_i).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LineGeometry {
    /// θ_out_im = acos(ρ / r_vane_pix), radians (eq. 10).
    pub theta_out_im: f64,
    /// θ_vane = θ_T + θ_out_im in the frame, radians (eq. 11).
    pub theta_vane: f64,
    /// Ejection point E = ρ n + r_vane_pix sin θ_out_im · d.
    pub ejection: DiscPoint,
    /// y_ET(P) = (P − E)·j_ET with j_ET = d turned +90° = −n, pixels.
    pub y_et_p_px: f64,
}

/// Geometry of a trajectory line; `principal` is the principal point P in
/// the same frame. Needs `0 < ρ < r_vane_px`.
pub fn line_geometry(line: &PolarLine, r_vane_px: f64, principal: DiscPoint) -> LineGeometry {
    let (rho, n) = (line.rho(), line.line.normal);
    let theta_o = (rho / r_vane_px).clamp(-1.0, 1.0).acos();
    let lam_e = r_vane_px * theta_o.sin();
    let e = line.line.point_at(lam_e);
    let p = principal.0;
    let y_et = -((p.x - e.0.x) * n.x + (p.y - e.0.y) * n.y);
    LineGeometry {
        theta_out_im: theta_o,
        theta_vane: line.theta_t + theta_o,
        ejection: e,
        y_et_p_px: y_et,
    }
}

/// What the velocities of a line need from the rig.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Kinematics {
    pub frame: DiscFrame,
    pub lens: Lens,
    pub r_vane_px: f64,
    pub vane: VaneGeometry,
    /// Disc speed, rad/s.
    pub omega: f64,
    /// f / Δp, pixels.
    pub f_over_dp: f64,
    /// The principal point in the frame.
    pub principal: DiscPoint,
    /// The measurement plane the frame lies in.
    pub plane: Plane,
}

impl Kinematics {
    /// The kinematics of lines in `frame`, a frame of `plane`. The
    /// principal point is the same in the real and the virtual camera.
    pub fn new(rig: &Rig, frame: DiscFrame, plane: Plane) -> Self {
        let lens = rig.lens();
        Kinematics {
            frame,
            plane,
            lens,
            r_vane_px: rig.vane_radius_px(),
            vane: rig.vane_geometry(),
            omega: rig.omega_rad_s(),
            f_over_dp: rig.f_over_dp(),
            principal: frame.from_ideal(lens.principal_point()),
        }
    }

    /// θ_out of a line (eqs. 10 and 18), radians, or `None` when its ρ is
    /// outside (0, r_vane_px).
    pub fn theta_out(&self, line: &PolarLine) -> Option<f64> {
        let rho = line.rho();
        if !(rho > 0.0 && rho < self.r_vane_px) {
            return None;
        }
        let g = line_geometry(line, self.r_vane_px, self.principal);
        Some(concave_correction(
            &self.vane,
            g.theta_out_im,
            g.y_et_p_px,
            self.f_over_dp,
        ))
    }

    /// The trajectory of one line, or `None` when its ρ is outside
    /// (0, r_vane_px) (no ejection point on the vane circle). Its sd,
    /// overlap and quality are unassessed (NaN, 0, ok): see
    /// [`Kinematics::trajectories`].
    pub fn trajectory(&self, fitted: &FittedLine) -> Option<Trajectory> {
        let line = &fitted.line;
        let rho = line.rho();
        let theta_out = self.theta_out(line)?;
        let g = line_geometry(line, self.r_vane_px, self.principal);
        let theta_o = g.theta_out_im;
        let vel = outlet_from_theta_out(&self.vane, self.omega, theta_out);
        let omega_out = omega_out_from_theta_out(&self.vane, theta_out);
        let theta_vane = self
            .frame
            .world_angle(g.theta_vane)
            .to_degrees()
            .rem_euclid(360.0);
        // Positions are reported in the real camera's ideal pixels.
        let ideal = |p: DiscPoint| {
            let q = self.plane.ideal_point(self.frame.to_ideal(p)).0;
            [q.x, q.y]
        };
        let at = |lam: f64| ideal(line.line.point_at(lam));
        let seg_ideal = [at(fitted.lam_min), at(fitted.lam_max)];
        let raw = |q: [f64; 2]| {
            let r = self
                .lens
                .raw_from_ideal(IdealPixel(Point2::new(q[0], q[1])));
            [r.0.x, r.0.y]
        };
        Some(Trajectory {
            theta_vane_deg: theta_vane,
            theta_out_im_deg: theta_o.to_degrees(),
            theta_out_deg: theta_out.to_degrees(),
            omega_out_deg: omega_out.to_degrees(),
            v_r: vel.v_r,
            v_t: vel.v_t,
            v_k: vel.v_k,
            speed: vel.speed(),
            rho_px: rho,
            theta_t_deg: line.theta_t.to_degrees().rem_euclid(360.0),
            pixels: fitted.members.len(),
            rms_px: fitted.rms_px,
            segment_raw_px: [raw(seg_ideal[0]), raw(seg_ideal[1])],
            segment_ideal_px: seg_ideal,
            ejection_point_ideal_px: ideal(g.ejection),
            theta_out_sd_deg: f64::NAN,
            overlap: 0,
            quality: Quality::Ok,
        })
    }

    /// The trajectories of the lines with their assessments (`assessed[k]`
    /// line k's), sorted by vane angle (then ρ), and the number of lines
    /// dropped for a ρ outside (0, r_vane_px).
    pub fn trajectories(
        &self,
        lines: &[FittedLine],
        assessed: &[Assessment],
    ) -> (Vec<Trajectory>, usize) {
        let mut trajectories: Vec<Trajectory> = lines
            .iter()
            .zip(assessed)
            .filter_map(|(l, a)| {
                let mut t = self.trajectory(l)?;
                t.theta_out_sd_deg = a.theta_out_sd_deg;
                t.overlap = a.overlap;
                t.quality = a.quality;
                Some(t)
            })
            .collect();
        trajectories.sort_by(|p, q| {
            p.theta_vane_deg
                .total_cmp(&q.theta_vane_deg)
                .then(p.rho_px.total_cmp(&q.rho_px))
        });
        let outside = lines.len() - trajectories.len();
        (trajectories, outside)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::stages::FramePoint;
    use crate::stages::extract::FittedLine;
    use crate::stages::extract::{Refinement, principal_axis};
    use model::camera::{Attitude, Camera, Distortion};
    use model::frame::Sense;
    use model::kinematics::outlet_from_relative_speed;
    use model::pose::Pose;
    use model::units::rad_per_s_from_rpm;
    use nalgebra::Point3;
    use proptest::prelude::*;

    fn angle_diff_deg(a: f64, b: f64) -> f64 {
        ((a - b + 540.0).rem_euclid(360.0) - 180.0).abs()
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        /// Exact pinhole projections of 3-D trajectories from the vane tip:
        /// eq. 18 on the fitted image line returns the true θ_out. Pins the
        /// frame and sign conventions of docs/model.md §1 and §11 (the frame
        /// mapping here is the test's own, not `DiscFrame`).
        #[test]
        fn concave_correction_recovers_true_outlet_angle(
            cone_deg in 0.0f64..25.0,
            pitch_deg in -20.0f64..20.0,
            vane_deg in 0.0f64..360.0,
            u in 5.0f64..60.0,
            rpm in 300.0f64..1200.0,
            cam_x in -0.4f64..0.4,
            cam_y in -0.4f64..0.4,
            height in 0.8f64..1.5,
            cw in proptest::bool::ANY,
        ) {
            let f = 944.44;
            let lens = model::camera::Lens {
                width_px: 1008,
                height_px: 1018,
                intrinsics: model::camera::Intrinsics { fx_px: f, fy_px: f, cx_px: 503.5, cy_px: 508.5 },
                distortion: Distortion::NONE,
            };
            let cam = Camera::new(lens, Point3::new(cam_x, cam_y, height), Attitude::default());
            let r_m = 0.391;
            let geom = VaneGeometry { vane_radius_m: r_m, pitch_rad: pitch_deg.to_radians(), cone_rad: cone_deg.to_radians() };
            let omega = rad_per_s_from_rpm(rpm);
            let vel = outlet_from_relative_speed(&geom, omega, u);
            // Sense s: a cw disc is the mirror image (world y → −y).
            let s = if cw { -1.0 } else { 1.0 };
            let th = vane_deg.to_radians();
            let e_r = nalgebra::Vector3::new(th.cos(), th.sin(), 0.0);
            let e_t = nalgebra::Vector3::new(-th.sin(), th.cos(), 0.0) * s;
            let v = e_r * vel.v_r + e_t * vel.v_t + nalgebra::Vector3::z() * vel.v_k;
            let tip = Point3::new(r_m * th.cos(), r_m * th.sin(), 0.0);
            let a = cam.project_ideal(&Point3::origin()).unwrap().0;
            let to_frame = |q: Point2<f64>| DiscPoint(Point2::new(q.x - a.x, -s * (q.y - a.y)));
            let pts: Vec<FramePoint> = (0..50)
                .map(|k| {
                    let p = tip + v * (0.0005 * k as f64);
                    let pos = to_frame(cam.project_ideal(&p).unwrap().0);
                    FramePoint { pos, w: 1.0, normal: None }
                })
                .collect();
            let members: Vec<usize> = (0..pts.len()).collect();
            let Refinement::Refined(line) = principal_axis(&pts, &members) else {
                prop_assume!(false);
                unreachable!();
            };
            let r_px = r_m * f / height;
            let pp = to_frame(Point2::new(503.5, 508.5));
            let g = line_geometry(&line, r_px, pp);
            let theta_out = concave_correction(&geom, g.theta_out_im, g.y_et_p_px, f);
            let err = (theta_out - vel.theta_out()).to_degrees().abs();
            prop_assert!(err < 1e-9, "θ_out {} vs {} ({err:e}°)", theta_out.to_degrees(), vel.theta_out().to_degrees());
            // The ejection point is the image of the tip, θ_vane the tip's angle.
            let e_frame = to_frame(cam.project_ideal(&tip).unwrap().0).0;
            prop_assert!((g.ejection.0 - e_frame).norm() < 1e-6);
            let got_vane = (s * g.theta_vane).to_degrees().rem_euclid(360.0);
            prop_assert!(angle_diff_deg(got_vane, vane_deg) < 1e-6, "θ_vane {got_vane} vs {vane_deg}");
        }
    }

    /// A rig for the posed tests: the example's lens and vane radius, the
    /// given disc, the camera's exact pose (centre and height derived).
    fn posed_rig(cam: &Camera, cone_deg: f64, pitch_deg: f64, rpm: f64, cw: bool) -> Rig {
        let mut rig = Rig::from_toml_str(model::rig::EXAMPLE_RIG).unwrap();
        rig.disc.cone_angle_deg = cone_deg;
        rig.disc.vane_pitch_deg = pitch_deg;
        rig.disc.speed_rpm = rpm;
        rig.disc.sense = if cw { Sense::Cw } else { Sense::Ccw };
        rig.with_pose(Pose::from_camera_from_disc(&cam.camera_from_world))
            .unwrap()
    }

    /// The fitted line of the exact ideal images of a straight 3-D outlet
    /// trajectory, mapped into `plane` and `frame`.
    fn fitted_line(
        cam: &Camera,
        plane: &Plane,
        frame: &DiscFrame,
        tip: Point3<f64>,
        v: nalgebra::Vector3<f64>,
    ) -> Option<FittedLine> {
        let pts: Vec<FramePoint> = (0..50)
            .map(|k| {
                let q = cam.project_ideal(&(tip + v * (0.0005 * k as f64))).unwrap();
                let pos = frame.from_ideal(plane.plane_point(q));
                FramePoint {
                    pos,
                    w: 1.0,
                    normal: None,
                }
            })
            .collect();
        let members: Vec<usize> = (0..pts.len()).collect();
        let Refinement::Refined(line) = principal_axis(&pts, &members) else {
            return None;
        };
        let lam: Vec<f64> = pts.iter().map(|p| line.line.along(p.pos)).collect();
        Some(FittedLine {
            line,
            members,
            lam_min: lam.iter().cloned().fold(f64::INFINITY, f64::min),
            lam_max: lam.iter().cloned().fold(f64::NEG_INFINITY, f64::max),
            rms_px: 0.0,
        })
    }

    /// The outlet velocity at vane angle `vane_deg` (world) and its tip, for
    /// a disc of sense `cw` (the mirror image of the ccw disc).
    fn outlet(
        geom: &VaneGeometry,
        rpm: f64,
        u: f64,
        vane_deg: f64,
        cw: bool,
    ) -> (Point3<f64>, nalgebra::Vector3<f64>, f64) {
        let vel = outlet_from_relative_speed(geom, rad_per_s_from_rpm(rpm), u);
        let s = if cw { -1.0 } else { 1.0 };
        let th = vane_deg.to_radians();
        let e_r = nalgebra::Vector3::new(th.cos(), th.sin(), 0.0);
        let e_t = nalgebra::Vector3::new(-th.sin(), th.cos(), 0.0) * s;
        let v = e_r * vel.v_r + e_t * vel.v_t + nalgebra::Vector3::z() * vel.v_k;
        let r = geom.vane_radius_m;
        (
            Point3::new(r * th.cos(), r * th.sin(), 0.0),
            v,
            vel.theta_out(),
        )
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(96))]
        /// A camera in any pose (tilts and roll up to 10°, offsets up to
        /// 15 cm), with its exact pose in the rig: the exact images of 3-D
        /// trajectories leaving the vane tip, through the rectification,
        /// give the true θ_out and θ_vane (docs/model.md §15), cw and ccw,
        /// flat and concave. Against the nominal rig the same lines are
        /// off by about the tilt.
        #[test]
        fn any_pose_recovers_true_outlet_and_vane_angles(
            cone_deg in prop_oneof![Just(0.0f64), 0.0f64..25.0],
            pitch_deg in -20.0f64..20.0,
            vane_deg in 0.0f64..360.0,
            u in 5.0f64..60.0,
            rpm in 300.0f64..1200.0,
            cam_x in -0.15f64..0.15,
            cam_y in -0.15f64..0.15,
            height in 0.9f64..1.5,
            tilt_x in -10.0f64..10.0,
            tilt_y in -10.0f64..10.0,
            roll in -10.0f64..10.0,
            cw in proptest::bool::ANY,
        ) {
            let lens = Rig::from_toml_str(model::rig::EXAMPLE_RIG).unwrap().lens();
            let attitude = Attitude { tilt_x_deg: tilt_x, tilt_y_deg: tilt_y, roll_deg: roll };
            let cam = Camera::new(lens, Point3::new(cam_x, cam_y, height), attitude);
            let rig = posed_rig(&cam, cone_deg, pitch_deg, rpm, cw);
            // The derived height and centre are the camera's own.
            prop_assert!((rig.camera.height_above_ejection_plane_m - height).abs() < 1e-12);
            let c = cam.project(&Point3::origin()).unwrap().0;
            prop_assert!((Point2::from(rig.disc.center_px) - c).norm() < 1e-9);
            let plane = Plane::of(&rig);
            let frame = DiscFrame::new(plane.disc_centre(&rig), rig.disc.sense);
            let geom = rig.vane_geometry();
            let (tip, v, theta_out) = outlet(&geom, rpm, u, vane_deg, cw);
            let fitted = fitted_line(&cam, &plane, &frame, tip, v);
            prop_assume!(fitted.is_some());
            let t = Kinematics::new(&rig, frame, plane).trajectory(&fitted.unwrap());
            prop_assume!(t.is_some());
            let t = t.unwrap();
            let err = (t.theta_out_deg - theta_out.to_degrees()).abs();
            prop_assert!(err < 1e-9, "θ_out {} vs {} ({err:e}°)", t.theta_out_deg, theta_out.to_degrees());
            let dv = angle_diff_deg(t.theta_vane_deg, vane_deg);
            prop_assert!(dv < 1e-9, "θ_vane {} vs {vane_deg} ({dv:e}°)", t.theta_vane_deg);
            // The ejection point is reported where the real camera sees the tip.
            let e = cam.project_ideal(&tip).unwrap().0;
            prop_assert!((Point2::from(t.ejection_point_ideal_px) - e).norm() < 1e-6);
        }

        /// The nominal pose (`rvec = (π, 0, 0)`, `t = (−C.x, C.y, C.z)`)
        /// reproduces the rig without a pose to 1e-9°.
        #[test]
        fn nominal_pose_reproduces_the_vertical_camera(
            cone_deg in 0.0f64..25.0,
            pitch_deg in -20.0f64..20.0,
            vane_deg in 0.0f64..360.0,
            u in 5.0f64..60.0,
            cam_x in -0.15f64..0.15,
            cam_y in -0.15f64..0.15,
            height in 0.9f64..1.5,
            cw in proptest::bool::ANY,
        ) {
            let rpm = 800.0;
            let lens = Rig::from_toml_str(model::rig::EXAMPLE_RIG).unwrap().lens();
            let centre = Point3::new(cam_x, cam_y, height);
            let cam = Camera::new(lens, centre, Attitude::default());
            let posed = posed_rig(&cam, cone_deg, pitch_deg, rpm, cw);
            let nominal = posed.with_pose(Pose::nominal(centre)).unwrap();
            let mut plain = posed;
            (plain.camera.rvec, plain.camera.tvec) = (None, None);
            let geom = posed.vane_geometry();
            let (tip, v, _) = outlet(&geom, rpm, u, vane_deg, cw);
            let run = |rig: &Rig| {
                let plane = Plane::of(rig);
                let frame = DiscFrame::new(plane.disc_centre(rig), rig.disc.sense);
                let f = fitted_line(&cam, &plane, &frame, tip, v)?;
                Kinematics::new(rig, frame, plane).trajectory(&f)
            };
            let (Some(a), Some(b), Some(c)) = (run(&plain), run(&nominal), run(&posed)) else {
                prop_assume!(false);
                unreachable!();
            };
            for t in [&b, &c] {
                prop_assert!((t.theta_out_deg - a.theta_out_deg).abs() < 1e-9);
                prop_assert!(angle_diff_deg(t.theta_vane_deg, a.theta_vane_deg) < 1e-9);
                prop_assert!((t.speed - a.speed).abs() < 1e-9 * a.speed);
            }
        }
    }
}
