//! Outlet kinematics (MODEL.md §4): the one place where the velocity of a
//! granule leaving a vane tip is related to its relative speed along the
//! vane (what the simulator integrates) and to its horizontal outlet angle
//! (what the measurement inverts).
//!
//! All angles in radians, speeds in m/s. The disc turns counter-clockwise
//! seen from above; a clockwise disc is handled by mirroring before calling
//! these functions, so `omega_rad_s` is always the positive magnitude.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::frame::Sense;

/// The vane quantities the kinematics need.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct VaneGeometry {
    /// Horizontal radius of the vane tip in the ejection plane, metres.
    pub vane_radius_m: f64,
    /// Horizontal pitch angle α at the tip (sin α = r_p / r_vane), radians;
    /// positive when the tip trails the root (backward pitch).
    pub pitch_rad: f64,
    /// Vertical angle Ω of the vane (cone angle), radians; 0 for a flat disc.
    pub cone_rad: f64,
}

impl VaneGeometry {
    /// From the signed perpendicular offset `r_p` of the vane line from the axle.
    pub fn from_offset(vane_radius_m: f64, vane_offset_m: f64, cone_rad: f64) -> Self {
        VaneGeometry {
            vane_radius_m,
            pitch_rad: (vane_offset_m / vane_radius_m).asin(),
            cone_rad,
        }
    }

    /// The signed perpendicular offset `r_p = r_vane sin α`.
    pub fn offset_m(&self) -> f64 {
        self.vane_radius_m * self.pitch_rad.sin()
    }
}

/// Outlet velocity in the radial / tangential / vertical basis at the
/// ejection point: `v_t` is positive in the rotation direction, `v_k` up.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct OutletVelocity {
    pub v_r: f64,
    pub v_t: f64,
    pub v_k: f64,
}

impl OutletVelocity {
    /// Horizontal speed `v_H`.
    pub fn v_h(&self) -> f64 {
        self.v_r.hypot(self.v_t)
    }

    /// Total speed.
    pub fn speed(&self) -> f64 {
        (self.v_r * self.v_r + self.v_t * self.v_t + self.v_k * self.v_k).sqrt()
    }

    /// Horizontal outlet angle θ_out = atan2(v_R, v_T), from the tangent.
    pub fn theta_out(&self) -> f64 {
        self.v_r.atan2(self.v_t)
    }

    /// Vertical outlet angle Ω_out = atan2(v_K, v_H).
    pub fn omega_out(&self) -> f64 {
        self.v_k.atan2(self.v_h())
    }

    /// The velocity vector in the world frame of a disc turning `sense`,
    /// at the ejection point of world polar angle `theta_world` (radians):
    /// `v_R e_R + v_T e_T + v_K z` in the model's ccw frame (docs/model.md
    /// §1), where `e_T` points along the rotation, mirrored into the world.
    pub fn world_vector(&self, theta_world: f64, sense: Sense) -> Vector3<f64> {
        let (s, c) = sense.mirror_angle(theta_world).sin_cos();
        let model = Vector3::new(
            self.v_r * c - self.v_t * s,
            self.v_r * s + self.v_t * c,
            self.v_k,
        );
        sense.mirror_vector(model)
    }
}

/// Forward kinematics: the outlet velocity of a granule leaving the tip with
/// relative speed `u` (m/s) along the vane.
pub fn outlet_from_relative_speed(geom: &VaneGeometry, omega_rad_s: f64, u: f64) -> OutletVelocity {
    let (so, co) = geom.cone_rad.sin_cos();
    let (sa, ca) = geom.pitch_rad.sin_cos();
    OutletVelocity {
        v_r: u * co * ca,
        v_t: omega_rad_s * geom.vane_radius_m - u * co * sa,
        v_k: u * so,
    }
}

/// Inverse kinematics (the paper's eqs. 2–5, with eq. 5 corrected): the
/// outlet velocity implied by a horizontal outlet angle. Written with sines
/// and cosines rather than tangents so it stays finite as θ_out → 90°.
pub fn outlet_from_theta_out(
    geom: &VaneGeometry,
    omega_rad_s: f64,
    theta_out: f64,
) -> OutletVelocity {
    let (st, ct) = theta_out.sin_cos();
    let (sa, ca) = geom.pitch_rad.sin_cos();
    let v_r = geom.vane_radius_m * omega_rad_s * st * ca / (ct * ca + st * sa);
    let v_t = v_r * ct / st;
    let v_k = v_r * geom.cone_rad.tan() / ca;
    OutletVelocity { v_r, v_t, v_k }
}

/// The paper's eq. 6: tan Ω_out = sin θ_out tan Ω / cos α.
pub fn omega_out_from_theta_out(geom: &VaneGeometry, theta_out: f64) -> f64 {
    (theta_out.sin() * geom.cone_rad.tan() / geom.pitch_rad.cos()).atan()
}

/// The concave-disc correction (the paper's eq. 18, conventions of MODEL.md
/// §8.4): the true horizontal outlet angle from the apparent one.
///
/// `y_et_p_px` is the signed distance in pixels from the principal point to
/// the trajectory's image line, `(P − E_i)·j_ET`, measured in image axes
/// oriented as the world seen from above (x right, y up) with `j_ET` the
/// direction of motion turned +90°; `f_over_dp` is `f / Δp` in pixels.
pub fn concave_correction(
    geom: &VaneGeometry,
    theta_out_im: f64,
    y_et_p_px: f64,
    f_over_dp: f64,
) -> f64 {
    let k = y_et_p_px / f_over_dp * geom.cone_rad.tan() / geom.pitch_rad.cos();
    theta_out_im.sin().atan2(theta_out_im.cos() + k)
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn world_vector_of_both_senses() {
        // At θ = 90° the radial direction is +y; along a ccw rotation the
        // tangent is −x, along a cw one +x; a cw disc's radial stays +y.
        let v = OutletVelocity {
            v_r: 3.0,
            v_t: 4.0,
            v_k: 1.0,
        };
        let th = std::f64::consts::FRAC_PI_2;
        let ccw = v.world_vector(th, Sense::Ccw);
        let cw = v.world_vector(th, Sense::Cw);
        assert!((ccw - Vector3::new(-4.0, 3.0, 1.0)).norm() < 1e-12);
        assert!((cw - Vector3::new(4.0, 3.0, 1.0)).norm() < 1e-12);
    }

    #[test]
    fn inverse_undoes_forward() {
        let geom = VaneGeometry::from_offset(0.391, -0.024, 10.7_f64.to_radians());
        let omega = 800.0 * std::f64::consts::TAU / 60.0;
        for u in [5.0, 20.0, 33.0, 60.0] {
            let fwd = outlet_from_relative_speed(&geom, omega, u);
            let inv = outlet_from_theta_out(&geom, omega, fwd.theta_out());
            assert_relative_eq!(inv.v_r, fwd.v_r, max_relative = 1e-12);
            assert_relative_eq!(inv.v_t, fwd.v_t, max_relative = 1e-12);
            assert_relative_eq!(inv.v_k, fwd.v_k, max_relative = 1e-12);
            assert_relative_eq!(
                omega_out_from_theta_out(&geom, fwd.theta_out()),
                fwd.omega_out(),
                max_relative = 1e-12
            );
        }
    }

    #[test]
    fn radial_flat_vane_closed_form() {
        // Flat radial vane: v_T = ω r, v_R = u, so θ_out = atan(u / ω r).
        let geom = VaneGeometry::from_offset(0.3, 0.0, 0.0);
        let v = outlet_from_relative_speed(&geom, 50.0, 15.0);
        assert_relative_eq!(v.theta_out(), (15.0_f64 / 15.0).atan(), epsilon = 1e-15);
        assert_eq!(v.v_k, 0.0);
    }
}
