//! Scenario validation: every field against its range, the fields that must
//! agree with each other, and the rig file the scenario implies.
//!
//! A quantity the scenario shares with the rig file (disc speed, vane
//! radius and pitch, cone angle, image size, lens) is checked against the
//! same `model::limits` constant the rig uses. The rig itself is then built
//! ([`crate::render::rig_for`]) and validated, and a failure there (the disc
//! centre imaged far outside the frame, say) is reported against the
//! scenario fields that determine it: a scenario that validates always
//! renders, and every error names a field the user wrote.

use model::limits::{self, check_closed, check_left_open, check_right_open};

use super::{Scenario, optics};
use crate::error::Error;

impl Scenario {
    /// Checks every field against its allowed range, and the fields that
    /// must agree with each other.
    pub fn validate(&self) -> Result<(), Error> {
        self.validate_disc()?;
        self.validate_granules()?;
        self.validate_feed()?;
        self.validate_exposure_and_flight()?;
        optics::validate_sections(self)?;
        self.validate_rig()
    }

    fn validate_exposure_and_flight(&self) -> Result<(), Error> {
        let e = &self.exposure;
        check_closed("exposure.start_s", e.start_s, -1e6, 1e6)?;
        check_left_open("exposure.duration_ms", e.duration_ms, 0.0, 10_000.0)?;
        let f = &self.flight;
        check_left_open(
            "flight.max_radius_m",
            f.max_radius_m,
            self.disc.vane_radius_m,
            1000.0,
        )?;
        check_left_open("flight.max_time_s", f.max_time_s, 0.0, 100.0)?;
        check_left_open("flight.step_ms", f.step_ms, 0.0, 10.0)?;
        check_closed(
            "flight.air_density_kg_per_m3",
            f.air_density_kg_per_m3,
            0.0,
            100.0,
        )?;
        check_closed("flight.gravity_m_s2", f.gravity_m_s2, 0.0, 100.0)?;
        for (w, axis) in f.wind_m_s.iter().zip(["x", "y", "z"]) {
            check_closed(&format!("flight.wind_m_s ({axis})"), *w, -100.0, 100.0)?;
        }
        Ok(())
    }

    fn validate_disc(&self) -> Result<(), Error> {
        let d = &self.disc;
        limits::SPEED_RPM.check("disc.speed_rpm", d.speed_rpm)?;
        limits::CONE_ANGLE_DEG.check("disc.cone_angle_deg", d.cone_angle_deg)?;
        if d.vane_count == 0 || d.vane_count > 64 {
            return Err(Error::invalid("disc.vane_count", d.vane_count, "1 to 64"));
        }
        if let Some(offsets) = &d.vane_offsets_deg {
            if offsets.len() != d.vane_count {
                return Err(Error::Inconsistent {
                    field: "disc.vane_offsets_deg".into(),
                    message: format!(
                        "has {} entries but disc.vane_count = {}",
                        offsets.len(),
                        d.vane_count
                    ),
                });
            }
            for (i, o) in offsets.iter().enumerate() {
                check_closed(&format!("disc.vane_offsets_deg[{i}]"), *o, -360.0, 720.0)?;
            }
        }
        limits::VANE_RADIUS_M.check("disc.vane_radius_m", d.vane_radius_m)?;
        if !(d.inner_radius_m.is_finite()
            && d.inner_radius_m > 0.0
            && d.inner_radius_m < d.vane_radius_m)
        {
            return Err(Error::invalid(
                "disc.inner_radius_m",
                d.inner_radius_m,
                format!("(0, disc.vane_radius_m = {}) exclusive", d.vane_radius_m),
            ));
        }
        if d.vane_offset_m.is_some() && d.vane_pitch_deg.is_some() {
            return Err(Error::Inconsistent {
                field: "disc.vane_offset_m".into(),
                message: "give at most one of disc.vane_offset_m and disc.vane_pitch_deg".into(),
            });
        }
        if let Some(a) = d.vane_pitch_deg {
            limits::VANE_PITCH_DEG.check("disc.vane_pitch_deg", a)?;
        }
        if let Some(rp) = d.vane_offset_m
            && !rp.is_finite()
        {
            return Err(Error::invalid("disc.vane_offset_m", rp, "a finite number"));
        }
        let rp = self.vane_offset_m();
        if rp.abs() >= d.inner_radius_m {
            let field = if d.vane_pitch_deg.is_some() {
                "disc.vane_pitch_deg"
            } else {
                "disc.vane_offset_m"
            };
            let value = d.vane_pitch_deg.unwrap_or(rp);
            return Err(Error::invalid(
                field,
                value,
                format!(
                    "|r_p| < disc.inner_radius_m = {} (r_p = {rp:.6} m: the vane line must reach inside its inner end)",
                    d.inner_radius_m
                ),
            ));
        }
        self.validate_derived_pitch()?;
        check_closed("disc.step_deg", d.step_deg, 1e-3, 5.0)?;
        Ok(())
    }

    fn validate_granules(&self) -> Result<(), Error> {
        let m = self.granules.resolve();
        check_left_open(
            "granules.density_kg_per_m3",
            m.density_kg_per_m3,
            0.0,
            30_000.0,
        )?;
        check_left_open("granules.diameter_mean_mm", m.diameter_mean_mm, 0.0, 100.0)?;
        // The truncated normal must stay positive: mean − 3 sd > 0.
        check_right_open(
            "granules.diameter_sd_mm",
            m.diameter_sd_mm,
            0.0,
            m.diameter_mean_mm / 3.0,
        )?;
        check_closed("granules.friction_vane", m.friction_vane, 0.0, 5.0)?;
        check_closed("granules.friction_disc", m.friction_disc, 0.0, 5.0)?;
        check_closed("granules.friction_sd", m.friction_sd, 0.0, 1.0)?;
        check_closed("granules.drag_coefficient", m.drag_coefficient, 0.0, 10.0)?;
        check_closed("granules.reflectance", m.reflectance, 0.0, 1.0)?;
        check_closed("granules.reflectance_sd", m.reflectance_sd, 0.0, 1.0)?;
        Ok(())
    }

    fn validate_feed(&self) -> Result<(), Error> {
        let f = &self.feed;
        let (lo, hi) = (self.disc.inner_radius_m, self.disc.vane_radius_m);
        let allowed = format!("[disc.inner_radius_m = {lo}, disc.vane_radius_m = {hi})");
        if !(f.radius_min_m.is_finite() && f.radius_min_m >= lo && f.radius_min_m < hi) {
            return Err(Error::invalid("feed.radius_min_m", f.radius_min_m, allowed));
        }
        if !(f.radius_max_m.is_finite() && f.radius_max_m >= f.radius_min_m && f.radius_max_m < hi)
        {
            return Err(Error::invalid(
                "feed.radius_max_m",
                f.radius_max_m,
                format!(
                    "[feed.radius_min_m = {}, disc.vane_radius_m = {hi})",
                    f.radius_min_m
                ),
            ));
        }
        check_closed("feed.sector_start_deg", f.sector_start_deg, -360.0, 720.0)?;
        check_left_open("feed.sector_width_deg", f.sector_width_deg, 0.0, 360.0)?;
        check_left_open("feed.mass_flow_kg_per_s", f.mass_flow_kg_per_s, 0.0, 1000.0)?;
        Ok(())
    }

    /// The pitch the rig file states, `asin(r_p / r_vane)`, whichever of
    /// `disc.vane_pitch_deg` and `disc.vane_offset_m` gave it, within the
    /// rig's range (an offset can ask for a pitch up to 90°).
    fn validate_derived_pitch(&self) -> Result<(), Error> {
        let d = &self.disc;
        let pitch_deg = self.vane_geometry().pitch_rad.to_degrees();
        if limits::VANE_PITCH_DEG.contains(pitch_deg) {
            return Ok(());
        }
        Err(match d.vane_pitch_deg {
            Some(a) => Error::invalid(
                "disc.vane_pitch_deg",
                a,
                format!(
                    "{} degrees for the pitch asin(r_p / disc.vane_radius_m) = {pitch_deg} it gives",
                    limits::VANE_PITCH_DEG
                ),
            ),
            None => Error::invalid(
                "disc.vane_offset_m",
                self.vane_offset_m(),
                format!(
                    "a pitch asin(r_p / disc.vane_radius_m) within {} degrees (it gives {pitch_deg:.3}°)",
                    limits::VANE_PITCH_DEG
                ),
            ),
        })
    }

    /// The rig file the renderer writes for this scenario must be valid:
    /// build it and pass on the failure, already named in scenario terms.
    fn validate_rig(&self) -> Result<(), Error> {
        crate::render::rig_for(self).map(|_| ())
    }
}
