//! Granule materials: the named presets (potassium chloride, ammonium
//! nitrate, NPK, 6 mm plastic spheres) and the values each stands for.
//!
//! Both sides use the table: the simulator's `[granules]` resolves a preset
//! (with its overrides) into a [`Material`], and the measurement side's
//! SPREAD.toml names the same presets for the size distribution, density
//! and drag of the granules it flies to the ground. One table, in one place.

use serde::{Deserialize, Serialize};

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

impl Material {
    /// The mass of one granule of diameter `diameter_m` (a sphere), kg.
    pub fn granule_mass_kg(&self, diameter_m: f64) -> f64 {
        self.density_kg_per_m3 * std::f64::consts::PI / 6.0 * diameter_m.powi(3)
    }

    /// Mean granule mass, kg (E[d³] of the normal, truncation neglected):
    /// the mass that sets the simulation's drop slots.
    pub fn mean_mass_kg(&self) -> f64 {
        let d = self.diameter_mean_mm * 1e-3;
        let sd = self.diameter_sd_mm * 1e-3;
        self.density_kg_per_m3 * std::f64::consts::PI / 6.0 * (d * d * d + 3.0 * d * sd * sd)
    }
}
