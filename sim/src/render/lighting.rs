//! The light on the scene: spotlights with horizontal Gaussian beams, and
//! the ambient light.
//!
//! Irradiances are expressed as the signal a white Lambertian surface would
//! produce at the sensor (electrons per second per pixel), so a surface of
//! albedo ρ under irradiance E has radiance ρ E in the same units.

use nalgebra::{Point3, Unit, Vector3};

use crate::scenario::optics::LightingConfig;

/// One spotlight.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Spot {
    pub position_w: Point3<f64>,
    /// Beam axis (horizontal, toward the axle).
    pub axis: Unit<Vector3<f64>>,
    /// Horizontal half-width of the beam at 1/e² of the intensity, radians.
    pub half_angle_rad: f64,
    /// Vertical half-width of the beam, radians.
    pub vertical_half_angle_rad: f64,
    /// On-axis irradiance at 1 m.
    pub at_1m: f64,
}

/// The scene's lights.
#[derive(Debug, Clone, PartialEq)]
pub struct Lights {
    pub spots: Vec<Spot>,
    pub ambient: f64,
    pub min_distance_m: f64,
}

impl Lights {
    /// From the `[lighting]` section: the spotlights stand at
    /// `spot_radius_m` from the axle at the given azimuths, `spot_height_m`
    /// above the ejection plane, aimed horizontally at the axle.
    pub fn from_config(c: &LightingConfig) -> Self {
        let spots = c
            .spot_azimuths_deg
            .iter()
            .map(|az| {
                let (s, co) = az.to_radians().sin_cos();
                Spot {
                    position_w: Point3::new(
                        c.spot_radius_m * co,
                        c.spot_radius_m * s,
                        c.spot_height_m,
                    ),
                    axis: Unit::new_normalize(Vector3::new(-co, -s, 0.0)),
                    half_angle_rad: c.spot_beam_half_angle_deg.to_radians(),
                    vertical_half_angle_rad: c.spot_beam_vertical_half_angle_deg.to_radians(),
                    at_1m: c.spot_white_e_per_s_at_1m,
                }
            })
            .collect();
        Lights {
            spots,
            ambient: c.ambient.white_e_per_s(),
            min_distance_m: c.spot_min_distance_m,
        }
    }

    /// Irradiance from the spotlights at `p` on a surface facing them
    /// (the granules: small spheres, always lit on some side).
    pub fn spot_irradiance(&self, p: &Point3<f64>) -> f64 {
        self.spots.iter().map(|s| self.one_spot(s, p, None)).sum()
    }

    /// Irradiance from the spotlights and the ambient light on an upward-
    /// facing horizontal surface at `p` (the background, the disc).
    pub fn horizontal_irradiance(&self, p: &Point3<f64>) -> f64 {
        let up = Vector3::z();
        self.ambient
            + self
                .spots
                .iter()
                .map(|s| self.one_spot(s, p, Some(&up)))
                .sum::<f64>()
    }

    /// Radiance of a granule of diffuse reflectance `reflectance` at `p`.
    pub fn granule_radiance(&self, p: &Point3<f64>, reflectance: f64) -> f64 {
        reflectance * (self.ambient + self.spot_irradiance(p))
    }

    fn one_spot(&self, s: &Spot, p: &Point3<f64>, normal: Option<&Vector3<f64>>) -> f64 {
        let d = p - s.position_w;
        let dist = d.norm();
        if dist < 1e-9 {
            return 0.0;
        }
        // An elliptical Gaussian beam exp(−2 (a/a_h)² − 2 (e/e_v)²) in the
        // azimuth a and elevation e of `d` about the (horizontal) axis,
        // with 2 (1 − cos a) for a² and sin² e for e² (equal to fourth
        // order, and free of inverse trigonometric functions).
        let sin_el = d.z / dist;
        let dh = Vector3::new(d.x, d.y, 0.0);
        let dh_norm = dh.norm();
        if dh_norm < 1e-12 {
            return 0.0;
        }
        let cos_az = dh.dot(&s.axis) / dh_norm;
        if cos_az <= 0.0 {
            return 0.0;
        }
        let beam = (-4.0 * (1.0 - cos_az) / (s.half_angle_rad * s.half_angle_rad)
            - 2.0 * sin_el * sin_el / (s.vertical_half_angle_rad * s.vertical_half_angle_rad))
            .exp();
        let incidence = match normal {
            Some(n) => (-d.dot(n) / dist).max(0.0),
            None => 1.0,
        };
        let r = dist.max(self.min_distance_m);
        s.at_1m * beam * incidence / (r * r)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::optics::Ambient;

    #[test]
    fn spot_follows_inverse_square_and_beam() {
        let c = LightingConfig {
            ambient: Ambient::None,
            spot_azimuths_deg: vec![0.0],
            spot_radius_m: 2.0,
            spot_height_m: 0.1,
            spot_beam_half_angle_deg: 20.0,
            spot_beam_vertical_half_angle_deg: 10.0,
            spot_white_e_per_s_at_1m: 1000.0,
            spot_min_distance_m: 0.1,
            ..LightingConfig::default()
        };
        let l = Lights::from_config(&c);
        // On the axis 1 m and 0.5 m from the lamp.
        let a = l.spot_irradiance(&Point3::new(1.0, 0.0, 0.1));
        let b = l.spot_irradiance(&Point3::new(1.5, 0.0, 0.1));
        assert!((a - 1000.0).abs() < 1e-9);
        assert!((b - 4000.0).abs() < 1e-9);
        // 20° off the axis (the beam's half-width), 1 m away: 1/e² to
        // within the fourth-order difference of 2 (1 − cos θ) and θ².
        let (s, co) = 20f64.to_radians().sin_cos();
        let c20 = l.spot_irradiance(&Point3::new(2.0 - co, s, 0.1));
        assert!(
            (c20 / (1000.0 * (-2.0f64).exp()) - 1.0).abs() < 0.03,
            "{c20}"
        );
        // 10° below the axis (the vertical half-width), 1 m away: 1/e² to
        // within the difference of sin² e and e².
        let (s, co) = 10f64.to_radians().sin_cos();
        let c10 = l.spot_irradiance(&Point3::new(2.0 - co, 0.0, 0.1 - s));
        assert!(
            (c10 / (1000.0 * (-2.0f64).exp()) - 1.0).abs() < 0.03,
            "{c10}"
        );
        // Behind the lamp: dark.
        assert_eq!(l.spot_irradiance(&Point3::new(3.0, 0.0, 0.1)), 0.0);
    }
}
