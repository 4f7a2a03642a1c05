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

use super::Scenario;
use super::optics::{
    BackgroundConfig, CameraConfig, ImpactScreenConfig, LightingConfig, RopeConfig, SensorConfig,
};
use crate::error::Error;

impl Scenario {
    /// Checks every field against its allowed range, and the fields that
    /// must agree with each other.
    pub fn validate(&self) -> Result<(), Error> {
        self.validate_disc()?;
        self.validate_granules()?;
        self.validate_feed()?;
        self.validate_exposure_and_flight()?;
        validate_sections(self)?;
        self.validate_field()?;
        self.validate_budget()?;
        self.validate_markers()?;
        self.validate_rig()
    }

    fn validate_exposure_and_flight(&self) -> Result<(), Error> {
        let e = &self.exposure;
        check_closed("exposure.start_s", e.start_s, -1e6, 1e6)?;
        check_left_open("exposure.duration_ms", e.duration_ms, 0.0, 10_000.0)?;
        check_closed("exposure.start_spread_ms", e.start_spread_ms, 0.0, 10_000.0)?;
        let f = &self.flight;
        // Named with the vane radius it must exceed: the default radius
        // fails only because disc.vane_radius_m, the field written, is large.
        if !(f.max_radius_m.is_finite()
            && f.max_radius_m > self.disc.vane_radius_m
            && f.max_radius_m <= 1000.0)
        {
            return Err(Error::invalid(
                "flight.max_radius_m",
                f.max_radius_m,
                format!("(disc.vane_radius_m = {}, 1000]", self.disc.vane_radius_m),
            ));
        }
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
        // The slide is followed for up to 100 revolutions: 36000 / step_deg
        // nodes, 3.6 million (115 MB) at the finest step.
        check_closed("disc.step_deg", d.step_deg, 0.01, 5.0)?;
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

/// Checks a scenario's optics sections (called by `Scenario::validate`).
pub fn validate_sections(s: &Scenario) -> Result<(), Error> {
    validate_optics(
        &s.camera,
        &s.lighting,
        &s.background,
        &s.sensor,
        s.rope.as_ref(),
        s.impact_screen.as_ref(),
    )?;
    if let Some(i) = &s.impact_screen
        && i.radius_m <= s.disc.vane_radius_m
    {
        return Err(Error::invalid(
            "impact_screen.radius_m",
            i.radius_m,
            format!("> disc.vane_radius_m = {}", s.disc.vane_radius_m),
        ));
    }
    Ok(())
}

/// Checks the optics sections, naming the field, the value and the
/// allowed range on error.
pub fn validate_optics(
    camera: &CameraConfig,
    lighting: &LightingConfig,
    background: &BackgroundConfig,
    sensor: &SensorConfig,
    rope: Option<&RopeConfig>,
    impact_screen: Option<&ImpactScreenConfig>,
) -> Result<(), Error> {
    validate_camera(camera)?;
    validate_light_and_sensor(lighting, background, sensor)?;
    validate_references(rope, impact_screen)
}

fn validate_camera(c: &CameraConfig) -> Result<(), Error> {
    // The quantities the rig file states too are held to the rig's limits.
    limits::IMAGE_SIDE_PX.check("camera.width_px", c.width_px as f64)?;
    limits::IMAGE_SIDE_PX.check("camera.height_px", c.height_px as f64)?;
    limits::FOCAL_LENGTH_M.check("camera.focal_length_m", c.focal_length_m)?;
    limits::PIXEL_PITCH_M.check("camera.pixel_pitch_m", c.pixel_pitch_m)?;
    // The rig's camera matrix holds f / Δp.
    let f_px = c.focal_length_m / c.pixel_pitch_m;
    if !limits::FOCAL_PX.contains(f_px) {
        return Err(Error::invalid(
            "camera.focal_length_m",
            c.focal_length_m,
            format!(
                "[{}, {}] for camera.pixel_pitch_m = {} (f / Δp within {} pixels)",
                limits::FOCAL_PX.lo * c.pixel_pitch_m,
                limits::FOCAL_PX.hi * c.pixel_pitch_m,
                c.pixel_pitch_m,
                limits::FOCAL_PX
            ),
        ));
    }
    if let Some(cx) = c.cx_px {
        check_closed("camera.cx_px", cx, 0.0, c.width_px as f64)?;
    }
    if let Some(cy) = c.cy_px {
        check_closed("camera.cy_px", cy, 0.0, c.height_px as f64)?;
    }
    for (k, name) in c.dist.iter().zip(["k1", "k2", "p1", "p2", "k3"]) {
        limits::DISTORTION_COEFFICIENT.check(&format!("camera.dist ({name})"), *k)?;
    }
    check_closed("camera.height_m", c.height_m, 0.2, 10.0)?;
    check_closed("camera.offset_x_m", c.offset_x_m, -5.0, 5.0)?;
    check_closed("camera.offset_y_m", c.offset_y_m, -5.0, 5.0)?;
    check_closed("camera.tilt_x_deg", c.tilt_x_deg, -30.0, 30.0)?;
    check_closed("camera.tilt_y_deg", c.tilt_y_deg, -30.0, 30.0)?;
    check_closed("camera.roll_deg", c.roll_deg, -180.0, 180.0)?;
    check_closed("camera.psf_sigma_px", c.psf_sigma_px, 0.0, 5.0)?;
    Ok(())
}

fn validate_light_and_sensor(
    lighting: &LightingConfig,
    background: &BackgroundConfig,
    sensor: &SensorConfig,
) -> Result<(), Error> {
    let l = lighting;
    if l.spot_azimuths_deg.len() > 16 {
        return Err(Error::invalid(
            "lighting.spot_azimuths_deg",
            format!("{} spotlights", l.spot_azimuths_deg.len()),
            "at most 16 spotlights",
        ));
    }
    for a in &l.spot_azimuths_deg {
        check_closed("lighting.spot_azimuths_deg", *a, -360.0, 360.0)?;
    }
    check_left_open("lighting.spot_radius_m", l.spot_radius_m, 0.0, 20.0)?;
    check_closed("lighting.spot_height_m", l.spot_height_m, -1.0, 2.0)?;
    check_left_open(
        "lighting.spot_beam_half_angle_deg",
        l.spot_beam_half_angle_deg,
        0.0,
        90.0,
    )?;
    check_left_open(
        "lighting.spot_beam_vertical_half_angle_deg",
        l.spot_beam_vertical_half_angle_deg,
        0.0,
        90.0,
    )?;
    check_closed(
        "lighting.spot_white_e_per_s_at_1m",
        l.spot_white_e_per_s_at_1m,
        0.0,
        1e12,
    )?;
    check_left_open(
        "lighting.spot_min_distance_m",
        l.spot_min_distance_m,
        0.0,
        10.0,
    )?;
    check_closed("lighting.haze", l.haze, 0.0, 1.0)?;
    check_closed("lighting.vane_e_per_s", l.vane_e_per_s, 0.0, 1e12)?;
    check_left_open("lighting.vane_width_m", l.vane_width_m, 0.0, 0.1)?;

    let b = background;
    check_left_open("background.depth_m", b.depth_m, 0.0, 20.0)?;
    if let Some(a) = b.albedo {
        check_closed("background.albedo", a, 0.0, 1.0)?;
    }
    check_closed("background.disc_e_per_s", b.disc_e_per_s, 0.0, 1e12)?;

    let s = sensor;
    if ![8, 12, 16].contains(&s.bit_depth) {
        return Err(Error::invalid(
            "sensor.bit_depth",
            s.bit_depth,
            "8, 12 or 16",
        ));
    }
    check_left_open("sensor.full_well_e", s.full_well_e, 0.0, 1e7)?;
    check_closed("sensor.read_noise_e", s.read_noise_e, 0.0, 1e4)?;
    check_closed("sensor.dark_offset_e", s.dark_offset_e, 0.0, s.full_well_e)?;
    if let Some(g) = s.gain_e_per_dn {
        check_left_open("sensor.gain_e_per_dn", g, 0.0, 1e6)?;
    }
    check_closed("sensor.vignetting", s.vignetting, 0.0, 1.0)?;
    Ok(())
}

fn validate_references(
    rope: Option<&RopeConfig>,
    impact_screen: Option<&ImpactScreenConfig>,
) -> Result<(), Error> {
    if let Some(r) = rope {
        check_right_open("rope.theta_out_deg", r.theta_out_deg, 1.0, 89.0)?;
        if r.theta_vane_deg.is_empty() || r.theta_vane_deg.len() > 64 {
            return Err(Error::invalid(
                "rope.theta_vane_deg",
                format!("{} entries", r.theta_vane_deg.len()),
                "1 to 64 vane locations",
            ));
        }
        for a in &r.theta_vane_deg {
            check_closed("rope.theta_vane_deg", *a, -360.0, 360.0)?;
        }
        check_left_open("rope.diameter_m", r.diameter_m, 0.0, 0.05)?;
        // The camera sees about a metre of the ejection plane; a longer rope
        // adds nothing, and one that rises to the camera's height projects
        // without bound (an 8 m rope took 444 s to render).
        check_left_open("rope.length_m", r.length_m, 0.0, 2.0)?;
        check_left_open("rope.brightness", r.brightness, 0.0, 1.0)?;
    }
    if let Some(i) = impact_screen {
        check_left_open("impact_screen.radius_m", i.radius_m, 0.0, 20.0)?;
        check_closed("impact_screen.z_min_m", i.z_min_m, -5.0, 5.0)?;
        check_left_open("impact_screen.z_max_m", i.z_max_m, i.z_min_m, 5.0)?;
        check_closed(
            "impact_screen.azimuth_min_deg",
            i.azimuth_min_deg,
            -360.0,
            360.0,
        )?;
        check_left_open(
            "impact_screen.azimuth_max_deg",
            i.azimuth_max_deg,
            i.azimuth_min_deg,
            i.azimuth_min_deg + 360.0,
        )?;
        // The thrown granules are all kept (`simulate_count`).
        check_closed(
            "impact_screen.granules",
            i.granules as f64,
            1.0,
            super::budget::MAX_KEPT as f64,
        )?;
    }
    Ok(())
}
