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
use super::rectify::Plane;
use super::extract::FittedLine;
use crate::output::Trajectory;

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

    /// The trajectory of one line, or `None` when its ρ is outside
    /// (0, r_vane_px) (no ejection point on the vane circle).
    pub fn trajectory(&self, fitted: &FittedLine) -> Option<Trajectory> {
        let line = &fitted.line;
        let rho = line.rho();
        if !(rho > 0.0 && rho < self.r_vane_px) {
            return None;
        }
        let g = line_geometry(line, self.r_vane_px, self.principal);
        let theta_o = g.theta_out_im;
        let theta_out = concave_correction(&self.vane, theta_o, g.y_et_p_px, self.f_over_dp);
        let vel = outlet_from_theta_out(&self.vane, self.omega, theta_out);
        let omega_out = omega_out_from_theta_out(&self.vane, theta_out);
        let theta_vane = self
            .frame
            .world_angle(g.theta_vane)
            .to_degrees()
            .rem_euclid(360.0);
        // Positions are reported in the real camera's ideal pixels.
        let ideal = |p: DiscPoint| {
            let q = self.plane.to_ideal(self.frame.to_ideal(p)).0;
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
        })
    }

    /// The trajectories of the lines, sorted by vane angle (then ρ), and
    /// the number of lines dropped for a ρ outside (0, r_vane_px).
    pub fn trajectories(&self, lines: &[FittedLine]) -> (Vec<Trajectory>, usize) {
        let mut trajectories: Vec<Trajectory> =
            lines.iter().filter_map(|l| self.trajectory(l)).collect();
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
    use crate::stages::extract::{Refinement, principal_axis};
    use model::camera::{Attitude, Camera, Distortion};
    use model::kinematics::outlet_from_relative_speed;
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
}
