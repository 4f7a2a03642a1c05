//! Granule materials: the per-field overrides of a scenario's
//! `[granules]` section over the named presets of `model::material`.

use serde::{Deserialize, Serialize};

pub use model::material::{Material, MaterialPreset};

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
