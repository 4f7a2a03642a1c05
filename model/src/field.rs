//! The field a spreader works in (docs/model.md §14): how high the
//! ejection plane is over the ground, how fast the tractor drives, which
//! way it drives in the measured disc's frame, and whether a second,
//! mirrored disc throws beside the first. [`Field`] maps a granule's outlet
//! state from a disc's frame into the tractor's frame, where it flies to
//! the ground with [`crate::flight::land`]; [`Field::land`] does both.
//!
//! Both sides use it: `sim` to fly its granules into simulated trays (the
//! truth), the measurement side to fly measured outlet states into a
//! predicted pattern. One convention, in one place.
//!
//! # Conventions
//! - Tractor frame: origin on the ground below the middle of the disc pair
//!   (below the axle for one disc), `x` along the driving direction
//!   (forward), `y` across it, positive to the left, `z` up. It moves with
//!   the tractor; the flight is integrated in the ground's frame with the
//!   tractor's position at the outlet instant as its origin, so the initial
//!   velocity gains `+v_forward` along `x`.
//! - `forward_deg` is the driving direction in the measured disc's frame
//!   (the angle θ_vane is counted from, ccw seen from above): the tractor's
//!   `x` axis is `(cos φ, sin φ, 0)` and its `y` axis `(−sin φ, cos φ, 0)`
//!   there. The default 90° puts the throw of the shipped ccw scenarios
//!   (fan centred near disc −y) behind the tractor.
//! - Twin discs: the measured disc sits at `y = +disc_spacing_m / 2`; the
//!   second turns the other way and is its mirror image about the centre
//!   line `y = 0` (outlet position and velocity mirrored `y → −y` in the
//!   tractor frame). This assumes identical discs, vanes, settings and feed
//!   on both sides; the wind is not mirrored, so a cross wind breaks the
//!   symmetry as it should.
//! - Wind is given in the measured disc's frame (as `[flight] wind_m_s`)
//!   and turned into the tractor frame by [`Field::vector_to_tractor`].

use nalgebra::{Point3, Vector3};
use serde::{Deserialize, Serialize};

use crate::error::Error;
use crate::flight::{FlightParams, Landing, land};
use crate::limits::Limit;

/// Height of the ejection plane above the ground, m.
pub const DISC_HEIGHT_M: Limit = Limit::left_open(0.0, 5.0);
/// Forward speed, m/s (0.36 to 72 km/h: the rate, mass / (v W), must stay
/// finite; the fuzz harness found 1e-300 m/s accepted).
pub const FORWARD_SPEED_M_S: Limit = Limit::closed(0.1, 20.0);
/// Driving direction in the disc frame, degrees.
pub const FORWARD_DEG: Limit = Limit::closed(-360.0, 360.0);
/// Distance between the two axles of a pair, m.
pub const DISC_SPACING_M: Limit = Limit::closed(0.0, 5.0);
/// Longest flight to the ground, s: a granule still in the air after this
/// long (thrown up at 60 m/s it is down in under 13 s) is a wrong input.
pub const MAX_FLIGHT_TIME_S: f64 = 30.0;

/// Most trays in one row: a ±100 m row of 1 cm trays; far past any test.
pub const MAX_TRAYS: usize = 20_000;

/// The number of trays in a transverse row from `−span_m` to `+span_m` in
/// trays of side `size_m` (EN 13739-2: 0.5 m), checked: the span must be a
/// whole number of trays on each side. One check for the scenario's
/// `[trays]` and the measurement side's row; `section` prefixes the field
/// names in the error (`trays.size_m`, `trays.span_m`).
pub fn tray_count(section: &str, size_m: f64, span_m: f64) -> Result<usize, Error> {
    let name = |f: &str| format!("{section}.{f}");
    if !(size_m.is_finite() && size_m > 0.0 && size_m <= 10.0) {
        return Err(Error::invalid(&name("size_m"), size_m, "(0, 10]"));
    }
    if !(span_m.is_finite() && span_m >= size_m && span_m <= 100.0) {
        return Err(Error::invalid(
            &name("span_m"),
            span_m,
            format!("[{size_m}, 100]"),
        ));
    }
    let half = span_m / size_m;
    if (half - half.round()).abs() > 1e-9 {
        return Err(Error::invalid(
            &name("span_m"),
            span_m,
            format!("a whole number of {size_m} m trays on each side"),
        ));
    }
    // Checked before the cast: a tiny tray makes `half` too large for any
    // integer (found by the fuzz harness: 1e-300 m trays).
    if 2.0 * half.round() > MAX_TRAYS as f64 {
        return Err(Error::invalid(
            &name("span_m"),
            span_m,
            format!("at most {MAX_TRAYS} trays of {size_m} m in all"),
        ));
    }
    Ok(2 * half.round() as usize)
}

/// Which disc of the pair a granule leaves.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Disc {
    /// The disc the camera watches (and the only one of a single spreader).
    Measured,
    /// Its mirrored, counter-rotating twin.
    Twin,
}

/// The field layout: `[field]` in a scenario, the same keys in SPREAD.toml.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Field {
    /// Ejection plane above the ground, m.
    #[serde(default = "default_disc_height_m")]
    pub disc_height_m: f64,
    /// Tractor speed, m/s (3.33 m/s = 12 km/h).
    #[serde(default = "default_forward_speed_m_s")]
    pub forward_speed_m_s: f64,
    /// Driving direction in the measured disc's frame, degrees.
    #[serde(default = "default_forward_deg")]
    pub forward_deg: f64,
    /// 1 or 2 discs.
    #[serde(default = "default_discs")]
    pub discs: u8,
    /// Distance between the two axles, m (ignored with one disc).
    #[serde(default = "default_disc_spacing_m")]
    pub disc_spacing_m: f64,
}

fn default_disc_height_m() -> f64 {
    0.8
}
fn default_forward_speed_m_s() -> f64 {
    3.33
}
fn default_forward_deg() -> f64 {
    90.0
}
fn default_discs() -> u8 {
    1
}
fn default_disc_spacing_m() -> f64 {
    0.8
}

impl Default for Field {
    fn default() -> Self {
        Field {
            disc_height_m: default_disc_height_m(),
            forward_speed_m_s: default_forward_speed_m_s(),
            forward_deg: default_forward_deg(),
            discs: default_discs(),
            disc_spacing_m: default_disc_spacing_m(),
        }
    }
}

impl Field {
    /// Every field in its range; `section` prefixes the field names in the
    /// error (`"field"` for a scenario, `"field"` in SPREAD.toml too).
    pub fn validate(&self, section: &str) -> Result<(), Error> {
        let name = |f: &str| format!("{section}.{f}");
        DISC_HEIGHT_M.check(&name("disc_height_m"), self.disc_height_m)?;
        FORWARD_SPEED_M_S.check(&name("forward_speed_m_s"), self.forward_speed_m_s)?;
        FORWARD_DEG.check(&name("forward_deg"), self.forward_deg)?;
        DISC_SPACING_M.check(&name("disc_spacing_m"), self.disc_spacing_m)?;
        if !(1..=2).contains(&self.discs) {
            return Err(Error::invalid(&name("discs"), self.discs, "1 or 2"));
        }
        Ok(())
    }

    /// The discs that throw: the measured one, and its twin when there are two.
    pub fn disc_list(&self) -> &'static [Disc] {
        if self.discs == 2 {
            &[Disc::Measured, Disc::Twin]
        } else {
            &[Disc::Measured]
        }
    }

    /// The tractor's `x` (forward) and `y` (left) axes in the disc frame.
    fn axes(&self) -> (Vector3<f64>, Vector3<f64>) {
        let (s, c) = self.forward_deg.to_radians().sin_cos();
        (Vector3::new(c, s, 0.0), Vector3::new(-s, c, 0.0))
    }

    /// A vector of the measured disc's frame in the tractor frame.
    pub fn vector_to_tractor(&self, v: &Vector3<f64>) -> Vector3<f64> {
        let (fx, fy) = self.axes();
        Vector3::new(v.dot(&fx), v.dot(&fy), v.z)
    }

    /// Where the measured disc's axle stands, tractor frame (on the ground).
    fn axle_y_m(&self) -> f64 {
        if self.discs == 2 {
            self.disc_spacing_m / 2.0
        } else {
            0.0
        }
    }

    /// A granule's launch state in the tractor (ground) frame, from its
    /// outlet point and velocity in the measured disc's frame (the disc
    /// frame of docs/model.md §1, whatever the disc's sense): position above
    /// the ground, velocity over the ground (outlet velocity + forward speed).
    pub fn launch(
        &self,
        disc: Disc,
        point_disc: &Point3<f64>,
        velocity_disc: &Vector3<f64>,
    ) -> (Point3<f64>, Vector3<f64>) {
        let p = self.vector_to_tractor(&point_disc.coords);
        let v = self.vector_to_tractor(velocity_disc);
        let mut p = Point3::new(p.x, p.y + self.axle_y_m(), p.z + self.disc_height_m);
        let mut v = Vector3::new(v.x + self.forward_speed_m_s, v.y, v.z);
        if disc == Disc::Twin {
            p.y = -p.y;
            v.y = -v.y;
        }
        (p, v)
    }

    /// Flies a granule from its outlet state (measured disc's frame) to the
    /// ground (`z = 0` of the tractor frame). `params` carries the drag and
    /// the step; its wind must already be in the tractor frame
    /// ([`Field::vector_to_tractor`]). `None` if it is still in the air after
    /// [`MAX_FLIGHT_TIME_S`].
    pub fn land(
        &self,
        disc: Disc,
        point_disc: &Point3<f64>,
        velocity_disc: &Vector3<f64>,
        params: &FlightParams,
    ) -> Option<Landing> {
        let (p, v) = self.launch(disc, point_disc, velocity_disc);
        land(p, v, params, 0.0, MAX_FLIGHT_TIME_S)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn no_drag() -> FlightParams {
        FlightParams {
            drag_k_per_m: 0.0,
            g_m_s2: 9.81,
            wind_m_s: Vector3::zeros(),
            step_s: 1e-3,
        }
    }

    #[test]
    fn tray_counts_and_their_limits() {
        assert_eq!(tray_count("trays", 0.5, 30.0).unwrap(), 120);
        assert_eq!(tray_count("trays", 0.25, 0.25).unwrap(), 2);
        // 20 000 trays is the limit; one pair more is refused.
        assert_eq!(tray_count("trays", 0.005, 50.0).unwrap(), 20_000);
        let e = tray_count("trays", 0.005, 50.005).unwrap_err().to_string();
        assert!(e.contains("trays.span_m") && e.contains("20000"), "{e}");
        // So tiny a tray that the count overflows every integer: an error.
        let e = tray_count("trays", 1e-300, 30.0).unwrap_err().to_string();
        assert!(e.contains("trays.span_m"), "{e}");
        let e = tray_count("trays", 0.5, 30.2).unwrap_err().to_string();
        assert!(e.contains("whole number"), "{e}");
    }

    #[test]
    fn drag_free_landing_is_the_closed_form() {
        // R = v_h / g · (v_z + √(v_z² + 2 g h)), measured from the launch
        // point in the ground frame; forward speed adds to v_h along x.
        let field = Field {
            forward_deg: 0.0,
            ..Field::default()
        };
        let (vx, vy, vz, g, h) = (20.0, 5.0, 3.0, 9.81, field.disc_height_m);
        let landing = field
            .land(
                Disc::Measured,
                &Point3::new(0.5, 0.25, 0.0),
                &Vector3::new(vx, vy, vz),
                &no_drag(),
            )
            .unwrap();
        let t = (vz + (vz * vz + 2.0 * g * h).sqrt()) / g;
        assert_relative_eq!(landing.t_s, t, epsilon = 1e-10);
        assert_relative_eq!(
            landing.point.x,
            0.5 + (vx + field.forward_speed_m_s) * t,
            epsilon = 1e-9
        );
        assert_relative_eq!(landing.point.y, 0.25 + vy * t, epsilon = 1e-9);
        assert_relative_eq!(landing.point.z, 0.0);
    }

    #[test]
    fn default_heading_sends_disc_minus_y_backwards() {
        let field = Field::default();
        let v = field.vector_to_tractor(&Vector3::new(0.0, -1.0, 0.0));
        assert_relative_eq!(v, Vector3::new(-1.0, 0.0, 0.0), epsilon = 1e-15);
        let v = field.vector_to_tractor(&Vector3::new(1.0, 0.0, 0.0));
        // Disc +x is to the right of a tractor driving along disc +y.
        assert_relative_eq!(v, Vector3::new(0.0, -1.0, 0.0), epsilon = 1e-15);
    }

    #[test]
    fn twin_is_the_mirror_about_the_centre_line() {
        let field = Field {
            discs: 2,
            disc_spacing_m: 1.0,
            ..Field::default()
        };
        let (p, v) = (Point3::new(0.3, -0.2, 0.01), Vector3::new(10.0, -30.0, 2.0));
        let (pm, vm) = field.launch(Disc::Measured, &p, &v);
        let (pt, vt) = field.launch(Disc::Twin, &p, &v);
        // Disc +x is the tractor's right (−y): 0.5 − 0.3.
        assert_relative_eq!(pm.y, 0.5 - 0.3, epsilon = 1e-15);
        assert_relative_eq!(pt.y, -pm.y);
        assert_relative_eq!(vt.y, -vm.y);
        assert_relative_eq!(pt.x, pm.x);
        assert_relative_eq!(vt.x, vm.x);
        assert_eq!(field.disc_list(), &[Disc::Measured, Disc::Twin]);
    }

    #[test]
    fn bad_values_name_the_field() {
        let f = Field {
            discs: 3,
            ..Field::default()
        };
        assert!(
            f.validate("field")
                .unwrap_err()
                .to_string()
                .contains("field.discs")
        );
        let f = Field {
            disc_height_m: 0.0,
            ..Field::default()
        };
        let e = f.validate("field").unwrap_err().to_string();
        assert!(e.contains("field.disc_height_m"), "{e}");
    }
}
