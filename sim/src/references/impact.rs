//! The carbon-paper impact screen (docs/model.md §13).
//!
//! The screen is a vertical cylinder about the axle (radius
//! `impact_screen.radius_m`) covering an azimuth sector and a band of
//! heights. `impact_screen.granules` granules are thrown
//! ([`crate::physics::simulate_count`] over the exposure window) and each
//! flies from its ejection point with its outlet velocity
//! ([`model::flight::fly_until`], drag of its own diameter) until
//! it reaches the screen's radius; those arriving within the sector and the
//! band leave an impact.
//!
//! The reference is derived as the paper does: the mean impact height above
//! the outlet altitude (the ejection plane) and the computed ballistic
//! flight give one launch angle. Given the impacting granules' mean outlet
//! speed and mean horizontal outlet angle (which fix the horizontal distance
//! from the vane tip to the screen), the launch angle is solved for whose
//! flight with drag (nominal granule: the material's mean diameter) reaches
//! the screen at the mean height. It is reported beside the true mean Ω_out
//! of the same granules.

use nalgebra::{Point3, Vector3};
use serde::{Deserialize, Serialize};

use crate::error::Error;
use crate::physics::{TimeWindow, simulate_count};
use crate::scenario::Scenario;
use model::flight::{FlightParams, fly_until};

/// One impact on the screen.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Impact {
    /// The granule's index in the thrown population.
    pub granule: usize,
    /// World azimuth of the impact, degrees in [−180, 180).
    pub azimuth_deg: f64,
    /// Height of the impact above the ejection plane, m.
    pub height_m: f64,
    /// Impact point, world, m.
    pub position_m: [f64; 3],
    /// The granule's true vertical outlet angle, degrees.
    pub omega_out_deg: f64,
}

/// The impact screen's record and the reference derived from it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ImpactScreenResult {
    pub impacts: Vec<Impact>,
    /// Granules thrown at the screen (including those missing it).
    pub thrown: usize,
    /// Mean impact height above the outlet altitude, m.
    pub mean_height_m: f64,
    /// Mean outlet speed of the impacting granules, m/s.
    pub mean_speed_m_s: f64,
    /// Mean horizontal outlet angle of the impacting granules, degrees.
    pub mean_theta_out_deg: f64,
    /// Horizontal distance from the vane tip to the screen along the mean
    /// outlet direction, m.
    pub horizontal_distance_m: f64,
    /// The paper's reference: the launch angle whose computed flight hits
    /// the screen at the mean height, degrees.
    pub reference_mean_omega_out_deg: f64,
    /// The true mean Ω_out of the impacting granules, degrees.
    pub true_mean_omega_out_deg: f64,
}

impl ImpactScreenResult {
    /// `impacts.csv`: one line per impact.
    pub fn to_csv(&self) -> String {
        let mut out = String::from("granule,azimuth_deg,height_m,x_m,y_m,z_m,omega_out_deg\n");
        for i in &self.impacts {
            out.push_str(&format!(
                "{},{:.6},{:.7},{:.7},{:.7},{:.7},{:.6}\n",
                i.granule,
                i.azimuth_deg,
                i.height_m,
                i.position_m[0],
                i.position_m[1],
                i.position_m[2],
                i.omega_out_deg
            ));
        }
        out
    }
}

/// Throws the scenario's granules at its impact screen (its
/// `[impact_screen]` section, or the defaults) and derives the reference.
pub fn impact_screen(s: &Scenario) -> Result<ImpactScreenResult, Error> {
    s.validate()?;
    let cfg = s.impact_screen.clone().unwrap_or_default();
    let radius = cfg.radius_m;
    if radius <= s.disc.vane_radius_m {
        return Err(Error::invalid(
            "impact_screen.radius_m",
            radius,
            format!("> disc.vane_radius_m = {}", s.disc.vane_radius_m),
        ));
    }
    let sim = simulate_count(s, TimeWindow::exposure(s), cfg.granules)?;
    let material = s.granules.resolve();
    let f = &s.flight;
    let params_for = |d: f64| FlightParams {
        drag_k_per_m: FlightParams::drag_k(
            f.air_density_kg_per_m3,
            material.drag_coefficient,
            material.density_kg_per_m3,
            d,
        ),
        g_m_s2: f.gravity_m_s2,
        wind_m_s: Vector3::from(f.wind_m_s),
        step_s: f.step_ms * 1e-3,
    };
    let (az_lo, az_hi) = (cfg.azimuth_min_deg, cfg.azimuth_max_deg);
    let in_sector = |az: f64| {
        let a = az_lo + (az - az_lo).rem_euclid(360.0);
        a <= az_hi
    };
    let stop_low = cfg.z_min_m - 1.0;
    let mut impacts = Vec::new();
    let (mut sum_speed, mut sum_theta, mut sum_omega) = (0.0, 0.0, 0.0);
    for (i, g) in sim.granules.iter().enumerate() {
        let p0 = Point3::from(Vector3::from(g.truth.ejection_point_m));
        let Some(v0) = g.velocity_at(g.t_out_s) else {
            continue;
        };
        let path = fly_until(
            p0,
            v0,
            g.t_out_s,
            &params_for(g.diameter_m),
            f.max_time_s,
            |p| p.x.hypot(p.y) >= radius || p.z < stop_low,
        );
        let end = path.end_point();
        if end.x.hypot(end.y) < radius * (1.0 - 1e-9) {
            continue;
        }
        let az = end.y.atan2(end.x).to_degrees();
        if !in_sector(az) || end.z < cfg.z_min_m || end.z > cfg.z_max_m {
            continue;
        }
        sum_speed += g.truth.speed;
        sum_theta += g.truth.theta_out_deg;
        sum_omega += g.truth.omega_out_deg;
        impacts.push(Impact {
            granule: i,
            azimuth_deg: az,
            height_m: end.z - p0.z,
            position_m: [end.x, end.y, end.z],
            omega_out_deg: g.truth.omega_out_deg,
        });
    }
    if impacts.is_empty() {
        return Err(Error::Inconsistent {
            field: "impact_screen".into(),
            message: format!(
                "no granule of {} struck the screen: check its sector and heights",
                sim.granules.len()
            ),
        });
    }
    let n = impacts.len() as f64;
    let mean_height = impacts.iter().map(|i| i.height_m).sum::<f64>() / n;
    let mean_speed = sum_speed / n;
    let mean_theta = (sum_theta / n).to_radians();
    let r_v = s.disc.vane_radius_m;
    let st = mean_theta.sin();
    let distance = -r_v * st + (r_v * r_v * st * st + radius * radius - r_v * r_v).sqrt();
    let nominal = params_for(material.diameter_mean_mm * 1e-3);
    let reference =
        launch_angle_for_height(&nominal, mean_speed, distance, mean_height, f.max_time_s)?;
    Ok(ImpactScreenResult {
        impacts,
        thrown: sim.granules.len(),
        mean_height_m: mean_height,
        mean_speed_m_s: mean_speed,
        mean_theta_out_deg: mean_theta.to_degrees(),
        horizontal_distance_m: distance,
        reference_mean_omega_out_deg: reference.to_degrees(),
        true_mean_omega_out_deg: sum_omega / n,
    })
}

/// Height at horizontal distance `distance` of a flight launched at `speed`
/// and elevation `angle` (still air is assumed by the reference: the flight
/// is planar), or `None` if it never gets there.
fn height_at(
    params: &FlightParams,
    speed: f64,
    angle: f64,
    distance: f64,
    max_time: f64,
) -> Option<f64> {
    let v0 = Vector3::new(angle.cos(), 0.0, angle.sin()) * speed;
    let path = fly_until(Point3::origin(), v0, 0.0, params, max_time, |p| {
        p.x >= distance
    });
    let end = path.end_point();
    (end.x >= distance * (1.0 - 1e-9)).then_some(end.z)
}

/// The launch angle (radians) whose computed flight reaches `height` at
/// horizontal `distance`: bisection, the height growing with the angle.
fn launch_angle_for_height(
    params: &FlightParams,
    speed: f64,
    distance: f64,
    height: f64,
    max_time: f64,
) -> Result<f64, Error> {
    let (mut lo, mut hi) = ((-40f64).to_radians(), 60f64.to_radians());
    let f = |a: f64| height_at(params, speed, a, distance, max_time).map(|z| z - height);
    match (f(lo), f(hi)) {
        (Some(a), Some(b)) if a <= 0.0 && b >= 0.0 => {}
        _ => {
            return Err(Error::Inconsistent {
                field: "impact_screen".into(),
                message: format!(
                    "no launch angle in [−40°, 60°] reaches the mean impact height {height:.4} m at {distance:.4} m"
                ),
            });
        }
    }
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        match f(mid) {
            Some(v) if v < 0.0 => lo = mid,
            _ => hi = mid,
        }
    }
    Ok(0.5 * (lo + hi))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shipped_screen_reference_matches_the_true_mean() {
        let s = Scenario::from_toml_str(include_str!("../../../scenarios/impact-screen-kcl.toml"))
            .unwrap();
        let r = impact_screen(&s).unwrap();
        assert!(r.impacts.len() > 500, "{} impacts", r.impacts.len());
        let cfg = s.impact_screen.clone().unwrap();
        for i in &r.impacts {
            let p = i.position_m;
            assert!((p[0].hypot(p[1]) - cfg.radius_m).abs() < 1e-6);
            assert!(i.height_m >= cfg.z_min_m && i.height_m <= cfg.z_max_m);
        }
        // The true mean, recomputed from the impacts themselves.
        let mean = r.impacts.iter().map(|i| i.omega_out_deg).sum::<f64>() / r.impacts.len() as f64;
        assert!((mean - r.true_mean_omega_out_deg).abs() < 1e-9);
        let diff = r.reference_mean_omega_out_deg - r.true_mean_omega_out_deg;
        assert!(
            diff.abs() < 0.05,
            "reference {} vs true {}",
            r.reference_mean_omega_out_deg,
            r.true_mean_omega_out_deg
        );
        assert!(
            r.true_mean_omega_out_deg > 1.0,
            "a concave disc throws upward"
        );
    }

    #[test]
    fn launch_angle_inverts_a_drag_free_parabola() {
        // Without drag: z(D) = D tan a − g D² / (2 v² cos² a).
        let params = FlightParams {
            drag_k_per_m: 0.0,
            g_m_s2: 9.81,
            wind_m_s: Vector3::zeros(),
            step_s: 1e-4,
        };
        let (v, d, a) = (30.0_f64, 0.3_f64, 4.0_f64.to_radians());
        let z = d * a.tan() - 9.81 * d * d / (2.0 * v * v * a.cos().powi(2));
        let got = launch_angle_for_height(&params, v, d, z, 1.0).unwrap();
        assert!(
            (got - a).abs() < 1e-7,
            "{} vs {}",
            got.to_degrees(),
            a.to_degrees()
        );
    }
}
