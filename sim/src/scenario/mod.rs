//! Scenario files: one TOML file, one experiment.
//!
//! A [`Scenario`] gathers the spinning disc ([`DiscConfig`]), the granule
//! material ([`GranuleConfig`], resolved into [`Material`] from a named preset
//! plus per-field overrides), the feed ([`FeedConfig`]), the shutter window
//! ([`ExposureConfig`]), the flight settings ([`FlightConfig`]) and the
//! renderer's sections (camera, lighting, background, sensor, rope, impact
//! screen: see [`optics`]). Every section rejects unknown keys, and
//! [`Scenario::validate`] rejects every impossible value with an error naming
//! the field by its dotted path (`disc.speed_rpm`), the value and the allowed
//! range.
//!
//! ```toml
//! kind = "exposure"          # "exposure" (default) | "rope" | "impact-screen"
//! seed = 7
//!
//! [disc]
//! speed_rpm = 800.0
//! sense = "ccw"              # seen from above
//! cone_angle_deg = 10.7      # Ω; 0 = flat (default)
//! vane_count = 4
//! # vane_offsets_deg = [0.0, 90.0, 180.0, 270.0]   # default: evenly spaced
//! vane_radius_m = 0.391      # tip radius in the ejection plane
//! inner_radius_m = 0.20      # horizontal radius of the vane's inner end
//! vane_offset_m = -0.024     # r_p; or vane_pitch_deg = α; neither: radial
//! # step_deg = 1.0           # disc rotation per integration step on the vane
//!
//! [granules]
//! material = "kcl"           # "kcl" | "ammonium-nitrate" | "npk" | "plastic-6mm"
//! # any field of the preset may be overridden:
//! # density_kg_per_m3, diameter_mean_mm, diameter_sd_mm, friction_vane,
//! # friction_disc, friction_sd, drag_coefficient, reflectance, reflectance_sd
//!
//! [feed]
//! radius_min_m = 0.21        # drop radius, uniform in [min, max]
//! radius_max_m = 0.25
//! sector_start_deg = 200.0   # world polar angle where the feed sector starts
//! sector_width_deg = 60.0
//! mass_flow_kg_per_s = 0.5
//!
//! [exposure]
//! start_s = 0.0
//! duration_ms = 35.0
//!
//! [flight]                   # all optional
//! max_radius_m = 1.5
//! max_time_s = 1.0
//! step_ms = 1.0
//! air_density_kg_per_m3 = 1.2
//! gravity_m_s2 = 9.81
//! wind_m_s = [0.0, 0.0, 0.0]
//! ```
//!
//! # Conventions
//! World frame as MODEL.md §1: origin at the axle in the ejection plane Π,
//! `z` up. Angles in files are degrees, inside the code radians. The feed
//! sector and the vane offsets are world polar angles at `t = 0`, measured
//! counter-clockwise seen from above whatever the disc's sense.

pub mod optics;

use std::path::Path;

use model::frame::Sense;
use model::kinematics::VaneGeometry;
use serde::{Deserialize, Serialize};

use crate::error::{Error, check_closed, check_left_open, check_right_open};

/// What the scenario produces when rendered.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Kind {
    /// A motion-blurred exposure of granules in flight (the default).
    #[default]
    Exposure,
    /// The static rope standing for a trajectory (MODEL.md §9).
    Rope,
    /// The carbon-paper impact screen (MODEL.md §9).
    ImpactScreen,
}

/// A whole scenario file. Build with [`Scenario::from_toml_str`] or
/// [`Scenario::load`], which validate; a hand-built one should be passed
/// through [`Scenario::validate`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// What to produce.
    #[serde(default)]
    pub kind: Kind,
    /// Seed of every random draw (granule properties, drop times).
    #[serde(default)]
    pub seed: u64,
    /// The spinning disc and its vanes.
    pub disc: DiscConfig,
    /// The granule material.
    pub granules: GranuleConfig,
    /// Where and how fast granules are dropped onto the disc.
    pub feed: FeedConfig,
    /// The shutter window.
    #[serde(default)]
    pub exposure: ExposureConfig,
    /// Flight integration and the air.
    #[serde(default)]
    pub flight: FlightConfig,
    #[serde(default)]
    pub camera: optics::CameraConfig,
    #[serde(default)]
    pub lighting: optics::LightingConfig,
    #[serde(default)]
    pub background: optics::BackgroundConfig,
    #[serde(default)]
    pub sensor: optics::SensorConfig,
    #[serde(default)]
    pub rope: Option<optics::RopeConfig>,
    #[serde(default)]
    pub impact_screen: Option<optics::ImpactScreenConfig>,
}

/// `[disc]`: the spinner and its straight vanes (MODEL.md §2).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DiscConfig {
    /// Rotation speed, rpm (> 0).
    pub speed_rpm: f64,
    /// Rotation sense seen from above.
    #[serde(default)]
    pub sense: Sense,
    /// Vertical angle Ω of the vanes, degrees, in [0, 45); 0 = flat disc.
    #[serde(default)]
    pub cone_angle_deg: f64,
    /// Number of vanes (≥ 1).
    pub vane_count: usize,
    /// World polar angle of each vane's horizontal direction at t = 0,
    /// degrees; default evenly spaced from 0.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub vane_offsets_deg: Option<Vec<f64>>,
    /// Horizontal radius of the vane tips in the ejection plane, m.
    pub vane_radius_m: f64,
    /// Horizontal radius of the vanes' inner ends, m.
    pub inner_radius_m: f64,
    /// Signed perpendicular offset r_p of the vane line from the axle, m
    /// (positive: backward pitch). Give at most one of this and
    /// `vane_pitch_deg`; neither means radial vanes.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub vane_offset_m: Option<f64>,
    /// Horizontal pitch α at the tip, degrees (sin α = r_p / r_vane).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub vane_pitch_deg: Option<f64>,
    /// Disc rotation per integration step along the vane, degrees
    /// (default 1°, i.e. ωh ≈ 0.017; halving it changes the outlet speed
    /// by well under 1e-6 relative).
    #[serde(default = "default_step_deg")]
    pub step_deg: f64,
}

fn default_step_deg() -> f64 {
    1.0
}

/// The named material presets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum MaterialPreset {
    /// Potassium chloride (muriate of potash), the paper's concave-disc tests.
    Kcl,
    /// Prilled ammonium nitrate.
    AmmoniumNitrate,
    /// A compound NPK granule.
    Npk,
    /// 6 mm plastic spheres, the paper's stroboscopic comparison.
    #[serde(rename = "plastic-6mm")]
    Plastic6mm,
}

/// The resolved granule material: the preset with the overrides applied.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Material {
    /// Particle density, kg/m³.
    pub density_kg_per_m3: f64,
    /// Mean diameter, mm.
    pub diameter_mean_mm: f64,
    /// Standard deviation of the diameter, mm (normal, truncated at ±3 sd).
    pub diameter_sd_mm: f64,
    /// Mean Coulomb friction coefficient against the vane.
    pub friction_vane: f64,
    /// Mean Coulomb friction coefficient against the disc.
    pub friction_disc: f64,
    /// Standard deviation of both friction coefficients per granule
    /// (normal, truncated at ±3 sd and at 0).
    pub friction_sd: f64,
    /// Drag coefficient C_d.
    pub drag_coefficient: f64,
    /// Mean diffuse reflectance in [0, 1].
    pub reflectance: f64,
    /// Standard deviation of the reflectance per granule.
    pub reflectance_sd: f64,
}

impl MaterialPreset {
    /// The preset's values. Densities are particle densities; friction
    /// coefficients are typical of fertilizer on painted steel; drag
    /// coefficients are those of a sphere at Re ~ 10⁴ (plus a little for
    /// irregular crystals).
    pub fn material(self) -> Material {
        match self {
            MaterialPreset::Kcl => Material {
                density_kg_per_m3: 1990.0,
                diameter_mean_mm: 3.0,
                diameter_sd_mm: 0.6,
                friction_vane: 0.45,
                friction_disc: 0.45,
                friction_sd: 0.03,
                drag_coefficient: 0.5,
                reflectance: 0.75,
                reflectance_sd: 0.08,
            },
            MaterialPreset::AmmoniumNitrate => Material {
                density_kg_per_m3: 1650.0,
                diameter_mean_mm: 2.8,
                diameter_sd_mm: 0.5,
                friction_vane: 0.35,
                friction_disc: 0.35,
                friction_sd: 0.03,
                drag_coefficient: 0.45,
                reflectance: 0.85,
                reflectance_sd: 0.05,
            },
            MaterialPreset::Npk => Material {
                density_kg_per_m3: 1700.0,
                diameter_mean_mm: 3.3,
                diameter_sd_mm: 0.7,
                friction_vane: 0.42,
                friction_disc: 0.42,
                friction_sd: 0.04,
                drag_coefficient: 0.47,
                reflectance: 0.55,
                reflectance_sd: 0.1,
            },
            MaterialPreset::Plastic6mm => Material {
                density_kg_per_m3: 1050.0,
                diameter_mean_mm: 6.0,
                diameter_sd_mm: 0.02,
                friction_vane: 0.25,
                friction_disc: 0.25,
                friction_sd: 0.01,
                drag_coefficient: 0.47,
                reflectance: 0.9,
                reflectance_sd: 0.02,
            },
        }
    }
}

/// `[granules]`: a preset plus optional overrides of any of its fields.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GranuleConfig {
    pub material: MaterialPreset,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub density_kg_per_m3: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub diameter_mean_mm: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub diameter_sd_mm: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub friction_vane: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub friction_disc: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub friction_sd: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub drag_coefficient: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reflectance: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reflectance_sd: Option<f64>,
}

impl GranuleConfig {
    /// A preset with no overrides.
    pub fn preset(material: MaterialPreset) -> Self {
        GranuleConfig {
            material,
            density_kg_per_m3: None,
            diameter_mean_mm: None,
            diameter_sd_mm: None,
            friction_vane: None,
            friction_disc: None,
            friction_sd: None,
            drag_coefficient: None,
            reflectance: None,
            reflectance_sd: None,
        }
    }

    /// The preset with the overrides applied.
    pub fn resolve(&self) -> Material {
        let p = self.material.material();
        Material {
            density_kg_per_m3: self.density_kg_per_m3.unwrap_or(p.density_kg_per_m3),
            diameter_mean_mm: self.diameter_mean_mm.unwrap_or(p.diameter_mean_mm),
            diameter_sd_mm: self.diameter_sd_mm.unwrap_or(p.diameter_sd_mm),
            friction_vane: self.friction_vane.unwrap_or(p.friction_vane),
            friction_disc: self.friction_disc.unwrap_or(p.friction_disc),
            friction_sd: self.friction_sd.unwrap_or(p.friction_sd),
            drag_coefficient: self.drag_coefficient.unwrap_or(p.drag_coefficient),
            reflectance: self.reflectance.unwrap_or(p.reflectance),
            reflectance_sd: self.reflectance_sd.unwrap_or(p.reflectance_sd),
        }
    }
}

/// `[feed]`: granules fall onto the disc at a radius uniform in
/// `[radius_min_m, radius_max_m]` and a world polar angle uniform in the
/// sector, at a steady mass flow.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FeedConfig {
    pub radius_min_m: f64,
    pub radius_max_m: f64,
    /// World polar angle where the sector starts (ccw from +x, seen from above).
    pub sector_start_deg: f64,
    /// Angular width of the sector, in (0, 360].
    pub sector_width_deg: f64,
    /// Mass flow onto the disc, kg/s.
    pub mass_flow_kg_per_s: f64,
}

/// `[exposure]`: the shutter is open over `[start_s, start_s + duration_ms]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExposureConfig {
    #[serde(default)]
    pub start_s: f64,
    #[serde(default = "default_duration_ms")]
    pub duration_ms: f64,
}

fn default_duration_ms() -> f64 {
    35.0
}

impl Default for ExposureConfig {
    fn default() -> Self {
        ExposureConfig {
            start_s: 0.0,
            duration_ms: default_duration_ms(),
        }
    }
}

impl ExposureConfig {
    /// Shutter opening, s.
    pub fn start(&self) -> f64 {
        self.start_s
    }
    /// Shutter closing, s.
    pub fn end(&self) -> f64 {
        self.start_s + self.duration_ms * 1e-3
    }
    /// Exposure duration, s.
    pub fn duration(&self) -> f64 {
        self.duration_ms * 1e-3
    }
}

/// `[flight]`: how far granules are followed and the air they fly through.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FlightConfig {
    /// Flight ends at this horizontal radius from the axle, m.
    #[serde(default = "default_max_radius_m")]
    pub max_radius_m: f64,
    /// ... or after this long in flight, s.
    #[serde(default = "default_max_time_s")]
    pub max_time_s: f64,
    /// RK4 step of the flight integration, ms.
    #[serde(default = "default_flight_step_ms")]
    pub step_ms: f64,
    /// Air density, kg/m³.
    #[serde(default = "default_air_density")]
    pub air_density_kg_per_m3: f64,
    /// Gravity, m/s² (on the vane and in flight).
    #[serde(default = "default_gravity")]
    pub gravity_m_s2: f64,
    /// Wind velocity in the world frame, m/s (default still air).
    #[serde(default)]
    pub wind_m_s: [f64; 3],
}

fn default_max_radius_m() -> f64 {
    1.5
}
fn default_max_time_s() -> f64 {
    1.0
}
fn default_flight_step_ms() -> f64 {
    1.0
}
fn default_air_density() -> f64 {
    1.2
}
fn default_gravity() -> f64 {
    9.81
}

impl Default for FlightConfig {
    fn default() -> Self {
        FlightConfig {
            max_radius_m: default_max_radius_m(),
            max_time_s: default_max_time_s(),
            step_ms: default_flight_step_ms(),
            air_density_kg_per_m3: default_air_density(),
            gravity_m_s2: default_gravity(),
            wind_m_s: [0.0; 3],
        }
    }
}

impl Scenario {
    /// Parses and validates a scenario file's text.
    pub fn from_toml_str(text: &str) -> Result<Scenario, Error> {
        let s: Scenario = toml::from_str(text).map_err(|e| Error::Parse(e.to_string()))?;
        s.validate()?;
        Ok(s)
    }

    /// Reads, parses and validates a scenario file.
    pub fn load(path: &Path) -> Result<Scenario, Error> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::Io {
            path: path.display().to_string(),
            message: e.to_string(),
        })?;
        Scenario::from_toml_str(&text).map_err(|e| match e {
            Error::Parse(m) => Error::Parse(format!("{}: {m}", path.display())),
            other => other,
        })
    }

    /// The scenario as TOML text (round-trips through [`Scenario::from_toml_str`]).
    pub fn to_toml_string(&self) -> Result<String, Error> {
        toml::to_string(self).map_err(|e| Error::Parse(e.to_string()))
    }

    /// Checks every field against its allowed range, and the fields that
    /// must agree with each other.
    pub fn validate(&self) -> Result<(), Error> {
        self.validate_disc()?;
        self.validate_granules()?;
        self.validate_feed()?;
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
        self.validate_optics()
    }

    /// The renderer's sections (camera, lighting, background, sensor, rope,
    /// impact screen) are validated by `optics`, which owns them.
    fn validate_optics(&self) -> Result<(), Error> {
        optics::validate_sections(self)
    }

    fn validate_disc(&self) -> Result<(), Error> {
        let d = &self.disc;
        check_left_open("disc.speed_rpm", d.speed_rpm, 0.0, 20_000.0)?;
        check_right_open("disc.cone_angle_deg", d.cone_angle_deg, 0.0, 45.0)?;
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
        check_left_open("disc.vane_radius_m", d.vane_radius_m, 0.0, 5.0)?;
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
            check_closed("disc.vane_pitch_deg", a, -89.0, 89.0)?;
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

    /// The signed perpendicular offset r_p of the vane lines, m.
    pub fn vane_offset_m(&self) -> f64 {
        let d = &self.disc;
        match (d.vane_offset_m, d.vane_pitch_deg) {
            (Some(rp), _) => rp,
            (None, Some(a)) => d.vane_radius_m * a.to_radians().sin(),
            (None, None) => 0.0,
        }
    }

    /// Vane geometry for the kinematics.
    pub fn vane_geometry(&self) -> VaneGeometry {
        VaneGeometry::from_offset(
            self.disc.vane_radius_m,
            self.vane_offset_m(),
            self.disc.cone_angle_deg.to_radians(),
        )
    }

    /// Angular speed magnitude, rad/s.
    pub fn omega_rad_s(&self) -> f64 {
        self.disc.speed_rpm * std::f64::consts::TAU / 60.0
    }

    /// World polar angle of each vane's horizontal direction at t = 0,
    /// radians (as written in the file, before any mirroring for a cw disc).
    pub fn vane_offsets_rad(&self) -> Vec<f64> {
        let n = self.disc.vane_count;
        match &self.disc.vane_offsets_deg {
            Some(o) => o.iter().map(|d| d.to_radians()).collect(),
            None => (0..n)
                .map(|i| i as f64 * std::f64::consts::TAU / n as f64)
                .collect(),
        }
    }
}

#[cfg(test)]
mod tests;
