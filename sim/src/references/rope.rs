//! The rope model: static ropes standing for trajectories.
//!
//! Rope `i` starts at the vane tip E at world polar angle
//! `rope.theta_vane_deg[i]` (in the ejection plane, at the vane radius) and
//! runs straight along the outlet velocity that the set horizontal outlet
//! angle θ_out implies on this disc (`model::kinematics::
//! outlet_from_theta_out`), so its vertical angle is Ω_out of docs/model.md §4
//! (eq. 6). A tightened rope does not sag: gravity's curvature of a real
//! path is absent, which is what makes the rope a clean check of the
//! concave correction. One scenario holds one disc (one cone angle, hence
//! one Ω_out); the shipped `scenarios/rope-*.toml` pair gives the two
//! vertical angles of the paper's check, each with several vane locations.

use model::camera::Camera;
use model::kinematics::{omega_out_from_theta_out, outlet_from_theta_out};
use nalgebra::{Point3, Unit, Vector3};
use serde::{Deserialize, Serialize};

use crate::error::Error;
use crate::scenario::Scenario;

/// One rope in the world.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rope {
    /// The vane tip it starts from, m.
    pub start_w: Point3<f64>,
    /// Unit direction along the rope (the outlet velocity's).
    pub direction_w: Unit<Vector3<f64>>,
    pub length_m: f64,
    pub diameter_m: f64,
    pub theta_vane_deg: f64,
    pub theta_out_deg: f64,
    pub omega_out_deg: f64,
}

/// A rope's set angles and its image (the reference for validation).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RopeTruth {
    /// World polar angle of the rope's start E, degrees.
    pub theta_vane_deg: f64,
    /// Set horizontal outlet angle, degrees.
    pub theta_out_deg: f64,
    /// Vertical angle of the rope, degrees (eq. 6 of the disc's geometry).
    pub omega_out_deg: f64,
    /// Start E of the rope, world, m.
    pub ejection_point_m: [f64; 3],
    /// Raw-pixel image of E (absent when out of frame).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub start_px: Option<[f64; 2]>,
    /// Raw-pixel image of the rope's last in-frame point.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub end_px: Option<[f64; 2]>,
}

impl Rope {
    /// Where the rope is in the raw image, with its set angles.
    pub fn truth(&self, cam: &Camera) -> RopeTruth {
        let proj = |s: f64| {
            cam.project(&(self.start_w + self.direction_w.into_inner() * s))
                .filter(|q| cam.lens.contains(*q))
        };
        let start = proj(0.0).map(|q| [q.0.x, q.0.y]);
        // Last in-frame point: scan back from the far end, then bisect.
        let n = 400;
        let mut end = None;
        for i in (0..=n).rev() {
            let s = self.length_m * i as f64 / n as f64;
            if proj(s).is_some() {
                let (mut lo, mut hi) = (s, (s + self.length_m / n as f64).min(self.length_m));
                if i < n {
                    for _ in 0..50 {
                        let mid = 0.5 * (lo + hi);
                        if proj(mid).is_some() {
                            lo = mid
                        } else {
                            hi = mid
                        }
                    }
                }
                end = proj(lo).map(|q| [q.0.x, q.0.y]);
                break;
            }
        }
        RopeTruth {
            theta_vane_deg: self.theta_vane_deg,
            theta_out_deg: self.theta_out_deg,
            omega_out_deg: self.omega_out_deg,
            ejection_point_m: [self.start_w.x, self.start_w.y, self.start_w.z],
            start_px: start,
            end_px: end,
        }
    }
}

/// The ropes of a `rope` scenario (its `[rope]` section, or the defaults).
pub fn ropes_for(s: &Scenario) -> Result<Vec<Rope>, Error> {
    let cfg = s.rope.clone().unwrap_or_default();
    let geom = s.vane_geometry();
    let omega = s.omega_rad_s();
    let theta_out = cfg.theta_out_deg.to_radians();
    let v = outlet_from_theta_out(&geom, omega, theta_out);
    let omega_out = omega_out_from_theta_out(&geom, theta_out);
    let sign = s.disc.sense.sign();
    Ok(cfg
        .theta_vane_deg
        .iter()
        .map(|tv| {
            let (st, ct) = tv.to_radians().sin_cos();
            let radial = Vector3::new(ct, st, 0.0);
            // Tangential is the rotation direction: mirrored for a cw disc.
            let tangential = Vector3::new(-st, ct, 0.0) * sign;
            let dir = v.v_r * radial + v.v_t * tangential + Vector3::new(0.0, 0.0, v.v_k);
            Rope {
                start_w: Point3::from(radial * geom.vane_radius_m),
                direction_w: Unit::new_normalize(dir),
                length_m: cfg.length_m,
                diameter_m: cfg.diameter_m,
                theta_vane_deg: *tv,
                theta_out_deg: cfg.theta_out_deg,
                omega_out_deg: omega_out.to_degrees(),
            }
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ropes_leave_the_tip_at_their_set_angles() {
        let s =
            Scenario::from_toml_str(include_str!("../../../scenarios/rope-steep.toml")).unwrap();
        let cfg = s.rope.clone().unwrap();
        let ropes = ropes_for(&s).unwrap();
        assert_eq!(ropes.len(), cfg.theta_vane_deg.len());
        // Eq. 6 by hand: tan Ω_out = sin θ_out tan Ω / cos α, sin α = r_p / r_vane.
        let alpha = (-0.024f64 / 0.391).asin();
        let th = cfg.theta_out_deg.to_radians();
        let omega_out = (th.sin() * 20f64.to_radians().tan() / alpha.cos()).atan();
        for (r, tv) in ropes.iter().zip(&cfg.theta_vane_deg) {
            let (st, ct) = tv.to_radians().sin_cos();
            assert!((r.start_w - Point3::new(0.391 * ct, 0.391 * st, 0.0)).norm() < 1e-12);
            let d = r.direction_w.into_inner();
            let radial = d.x * ct + d.y * st;
            let tangential = -d.x * st + d.y * ct;
            assert!((radial.atan2(tangential) - th).abs() < 1e-12);
            assert!((d.z.atan2(radial.hypot(tangential)) - omega_out).abs() < 1e-12);
            assert!((r.omega_out_deg - omega_out.to_degrees()).abs() < 1e-10);
        }
    }
}
