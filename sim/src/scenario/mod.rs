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
//! start_spread_ms = 0.0        # optional: exposures open at random times
//!
//! [flight]                   # all optional
//! max_radius_m = 1.5
//! max_time_s = 1.0
//! step_ms = 1.0
//! air_density_kg_per_m3 = 1.2
//! gravity_m_s2 = 9.81
//! wind_m_s = [0.0, 0.0, 0.0]
//!
//! [field]                    # optional: landings in truth.json (see [`field`])
//! [trays]                    # optional: `spreadcam trays` (see [`field`])
//!
//! [measurement]              # optional: the rig file's [measurement], as written
//! ring_inner_px = 600.0      # the examined ring (default 1.05 × the vane radius)
//! ring_width_px = 300.0
//! granule = "kcl"            # the ballistic correction flies it with drag
//! ```
//!
//! # Conventions
//! World frame as docs/model.md §1: origin at the axle in the ejection plane Π,
//! `z` up. Angles in files are degrees, inside the code radians. The feed
//! sector and the vane offsets are world polar angles at `t = 0`, measured
//! counter-clockwise seen from above whatever the disc's sense.

pub mod budget;
mod checks;
pub mod field;
pub mod markers;
pub mod material;
pub mod optics;

use std::path::Path;

use model::frame::Sense;
use model::kinematics::VaneGeometry;
use model::rig::MeasurementSection;
use serde::{Deserialize, Serialize};

use crate::error::Error;
pub use material::{GranuleConfig, Material, MaterialPreset};

/// What the scenario produces when rendered.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Kind {
    /// A motion-blurred exposure of granules in flight (the default).
    #[default]
    Exposure,
    /// The static rope standing for a trajectory (docs/model.md §13).
    Rope,
    /// The carbon-paper impact screen (docs/model.md §13).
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
    /// The field (docs/model.md §14); absent, no landing is computed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub field: Option<field::Field>,
    /// The simulated tray test of `spreadcam trays`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub trays: Option<field::TraysConfig>,
    /// Disc-frame points whose exact pixels `render` writes (`markers.csv`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub markers: Option<markers::MarkersConfig>,
    /// The measurement settings of the rig file the scenario implies (the
    /// rig's own `[measurement]`, copied as written: the examined ring,
    /// the outlet-angle bounds, the granule). Validate counts a streak
    /// detectable in that ring, so its placement can be swept.
    #[serde(default, skip_serializing_if = "is_default_measurement")]
    pub measurement: MeasurementSection,
}

fn is_default_measurement(m: &MeasurementSection) -> bool {
    *m == MeasurementSection::default()
}

/// `[disc]`: the spinner and its straight vanes (docs/model.md §2).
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
    /// Exposure k opens `u_k · start_spread_ms` after `start_s`, `u_k`
    /// uniform in [0, 1) from the exposure's own seed: a camera that is
    /// not triggered by the disc opens at any vane phase (one vane passage,
    /// 60 / (rpm · vanes) s, spreads them over all). 0, the default: every
    /// exposure opens at `start_s`, at the same vane phase.
    #[serde(default)]
    pub start_spread_ms: f64,
}

fn default_duration_ms() -> f64 {
    35.0
}

impl Default for ExposureConfig {
    fn default() -> Self {
        ExposureConfig {
            start_s: 0.0,
            duration_ms: default_duration_ms(),
            start_spread_ms: 0.0,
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
    model::flight::STANDARD_AIR_DENSITY_KG_PER_M3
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
        let s: Scenario =
            toml::from_str(text).map_err(|source| Error::Parse { file: None, source })?;
        s.validate()?;
        Ok(s)
    }

    /// Reads, parses and validates a scenario file.
    pub fn load(path: &Path) -> Result<Scenario, Error> {
        let text = std::fs::read_to_string(path).map_err(|source| Error::Io {
            path: path.display().to_string(),
            source,
        })?;
        Scenario::from_toml_str(&text).map_err(|e| match e {
            Error::Parse { source, .. } => Error::Parse {
                file: Some(path.display().to_string()),
                source,
            },
            other => other,
        })
    }

    /// The scenario as TOML text (round-trips through [`Scenario::from_toml_str`]).
    pub fn to_toml_string(&self) -> Result<String, Error> {
        toml::to_string(self).map_err(Error::Serialize)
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
        model::units::rad_per_s_from_rpm(self.disc.speed_rpm)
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
