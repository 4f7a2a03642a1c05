//! SPREAD.toml: what an operator knows about a spreading run (the granule
//! material, the mass flow, the field layout, the tray row, the working
//! widths to evaluate), parsed with unknown keys refused and every value
//! checked with its field's name, then resolved into what the prediction
//! needs ([`Resolved`]).
//!
//! ```toml
//! mass_flow_kg_per_s = 0.15          # per disc
//! working_widths_m = { lo = 12.0, hi = 36.0, step = 0.5 }   # or a list
//!
//! [material]
//! preset = "kcl"                     # any scenario preset; fields override it
//! # diameter_mean_mm = 3.0, diameter_sd_mm = 0.6 (normal, truncated at ±3 sd)
//! # sieve = [[2.0, 0.2], [3.0, 0.5], [4.0, 0.3]]   # (diameter_mm, mass_share)
//! # density_kg_per_m3, drag_coefficient, air_density_kg_per_m3 = 1.2
//!
//! [field]                            # the scenario's [field] keys
//! [trays]                            # size_m = 0.5, span_m = 30
//! [flight]                           # step_ms = 2, gravity_m_s2, wind_m_s, size_nodes = 12
//! [flow]                             # estimator = "streak-light" (default) | "corrected-lines" | "crossings" | "lines" | "light"
//! ```

use nalgebra::Vector3;
use serde::Deserialize;

use model::Error;
use model::field::Field;
use model::flight::FlightParams;
use model::limits::Limit;
use model::material::{Material, MaterialPreset};

use crate::trays::TrayRow;

/// Mass flow per disc, kg/s.
pub const MASS_FLOW_KG_PER_S: Limit = Limit::left_open(0.0, 100.0);
/// Particle density, kg/m³.
pub const DENSITY_KG_PER_M3: Limit = Limit::closed(100.0, 20_000.0);
/// Diameter, mm.
pub const DIAMETER_MM: Limit = Limit::left_open(0.0, 50.0);
/// Drag coefficient.
pub const DRAG_COEFFICIENT: Limit = Limit::closed(0.0, 5.0);
/// Air density, kg/m³.
pub const AIR_DENSITY_KG_PER_M3: Limit = Limit::closed(0.0, 5.0);
/// Flight step, ms.
pub const STEP_MS: Limit = Limit::closed(0.01, 20.0);
/// Gravity, m/s².
pub const GRAVITY_M_S2: Limit = Limit::left_open(0.0, 30.0);
/// Wind component, m/s.
pub const WIND_M_S: Limit = Limit::closed(-50.0, 50.0);
/// Most working widths evaluated.
pub const MAX_WIDTHS: usize = 10_000;
/// Most quadrature nodes or sieve classes of the size distribution.
pub const MAX_SIZE_NODES: usize = 200;

/// The whole file.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpreadConfig {
    pub material: MaterialConfig,
    /// Mass flow of each disc, kg/s.
    pub mass_flow_kg_per_s: f64,
    #[serde(default)]
    pub field: Field,
    #[serde(default)]
    pub trays: TraysConfig,
    #[serde(default)]
    pub working_widths_m: Widths,
    #[serde(default)]
    pub flight: FlightConfig,
    #[serde(default)]
    pub flow: FlowConfig,
}

/// `[flow]`: which angular flow weights the outlet states.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct FlowConfig {
    #[serde(default)]
    pub estimator: FlowEstimator,
}

/// The angular flow estimator.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum FlowEstimator {
    /// The light the streaks deposit (unbiased where streaks overlap, but
    /// it assumes even lighting across the ring: under the renderer's
    /// spotlight fall-off it follows the light, not the flow).
    Light,
    /// The share of resolved lines (biased low where streaks overlap, high
    /// where they are sparse).
    Lines,
    /// The streaks crossing the ring's circles, counted through their
    /// overlaps (`pipeline::flow`'s crossing estimator: runs of lit samples
    /// and the lit fraction). Nearly blind to overlap and lighting, but
    /// noisier than the lines.
    Crossings,
    /// The share of resolved lines, each bin's divided by the lines'
    /// detection efficiency at its lit fraction (lines / crossings fitted
    /// linearly against the lit fraction over the bins): the lines' low
    /// noise, the crossings' account of what crowding hides.
    CorrectedLines,
    /// The light each bin's streaks deposit over the background between
    /// them, divided by the brightness of one streak there (the lines
    /// nearby): every granule counts, resolved or not, whatever the
    /// lighting. The default: on the paper's case it follows the trays
    /// best (README, "From one image to the spread pattern").
    #[default]
    StreakLight,
}

impl FlowEstimator {
    /// Its name in SPREAD.toml and in the reports.
    pub fn name(self) -> &'static str {
        match self {
            FlowEstimator::Light => "light",
            FlowEstimator::Lines => "lines",
            FlowEstimator::Crossings => "crossings",
            FlowEstimator::CorrectedLines => "corrected-lines",
            FlowEstimator::StreakLight => "streak-light",
        }
    }
}

/// `[material]`: a preset, overridden field by field, or no preset and
/// every value given.
#[derive(Debug, Clone, PartialEq, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct MaterialConfig {
    pub preset: Option<MaterialPreset>,
    pub density_kg_per_m3: Option<f64>,
    /// Normal diameter distribution (by count), truncated at ±3 sd, mm.
    pub diameter_mean_mm: Option<f64>,
    pub diameter_sd_mm: Option<f64>,
    /// A sieve analysis instead: `(diameter_mm, mass_share)` classes; the
    /// shares are normalised.
    pub sieve: Option<Vec<[f64; 2]>>,
    pub drag_coefficient: Option<f64>,
    #[serde(default = "default_air_density")]
    pub air_density_kg_per_m3: f64,
}

fn default_air_density() -> f64 {
    model::flight::STANDARD_AIR_DENSITY_KG_PER_M3
}

/// `[trays]`: the row, from −span to +span.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TraysConfig {
    #[serde(default = "default_tray_size")]
    pub size_m: f64,
    #[serde(default = "default_span")]
    pub span_m: f64,
}

fn default_tray_size() -> f64 {
    0.5
}
fn default_span() -> f64 {
    30.0
}

impl Default for TraysConfig {
    fn default() -> Self {
        TraysConfig {
            size_m: default_tray_size(),
            span_m: default_span(),
        }
    }
}

/// The working widths: a list, or a range `lo..=hi` by `step`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(untagged)]
pub enum Widths {
    List(Vec<f64>),
    Range { lo: f64, hi: f64, step: f64 },
}

impl Default for Widths {
    fn default() -> Self {
        Widths::Range {
            lo: 12.0,
            hi: 36.0,
            step: 0.5,
        }
    }
}

/// `[flight]`: the integration and the air.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FlightConfig {
    /// RK4 step, ms.
    #[serde(default = "default_step_ms")]
    pub step_ms: f64,
    #[serde(default = "default_gravity")]
    pub gravity_m_s2: f64,
    /// Wind in the measured disc's frame (as a scenario's `[flight]`), m/s.
    #[serde(default)]
    pub wind_m_s: [f64; 3],
    /// Quadrature nodes over a normal size distribution.
    #[serde(default = "default_size_nodes")]
    pub size_nodes: usize,
}

fn default_step_ms() -> f64 {
    2.0
}
fn default_gravity() -> f64 {
    9.81
}
fn default_size_nodes() -> usize {
    12
}

impl Default for FlightConfig {
    fn default() -> Self {
        FlightConfig {
            step_ms: default_step_ms(),
            gravity_m_s2: default_gravity(),
            wind_m_s: [0.0; 3],
            size_nodes: default_size_nodes(),
        }
    }
}

/// The granules the prediction flies: diameters with their mass shares,
/// and what sets their drag.
#[derive(Debug, Clone, PartialEq)]
pub struct Granules {
    /// `(diameter_m, mass_share)`, shares summing to 1.
    pub sizes: Vec<(f64, f64)>,
    pub density_kg_per_m3: f64,
    pub drag_coefficient: f64,
    pub air_density_kg_per_m3: f64,
}

impl Granules {
    /// The flight constants of one diameter, wind in the tractor frame.
    pub fn flight_params(
        &self,
        diameter_m: f64,
        g_m_s2: f64,
        wind: Vector3<f64>,
        step_s: f64,
    ) -> FlightParams {
        FlightParams {
            drag_k_per_m: FlightParams::drag_k(
                self.air_density_kg_per_m3,
                self.drag_coefficient,
                self.density_kg_per_m3,
                diameter_m,
            ),
            g_m_s2,
            wind_m_s: wind,
            step_s,
        }
    }
}

/// The mass-weighted quadrature of a normal diameter distribution (by
/// count) truncated at ±3 sd: `n` midpoint nodes in z ∈ [−3, 3], each
/// weighted by the count density φ(z) times the granule mass ∝ d³.
pub fn normal_sizes(mean_mm: f64, sd_mm: f64, n: usize) -> Vec<(f64, f64)> {
    if sd_mm == 0.0 || n == 1 {
        return vec![(mean_mm * 1e-3, 1.0)];
    }
    let dz = 6.0 / n as f64;
    let raw: Vec<(f64, f64)> = (0..n)
        .map(|i| {
            let z = -3.0 + (i as f64 + 0.5) * dz;
            let d = (mean_mm + sd_mm * z) * 1e-3;
            (d, (-0.5 * z * z).exp() * d * d * d)
        })
        .collect();
    let total: f64 = raw.iter().map(|x| x.1).sum();
    raw.into_iter().map(|(d, w)| (d, w / total)).collect()
}

/// Everything the prediction needs, checked.
#[derive(Debug, Clone, PartialEq)]
pub struct Resolved {
    pub granules: Granules,
    pub field: Field,
    pub mass_flow_per_disc_kg_per_s: f64,
    pub row: TrayRow,
    pub widths_m: Vec<f64>,
    pub g_m_s2: f64,
    /// Wind in the tractor frame, m/s.
    pub wind_tractor_m_s: Vector3<f64>,
    pub step_s: f64,
    pub flow_estimator: FlowEstimator,
}

impl Resolved {
    /// Total mass flow of all discs, kg/s.
    pub fn mass_flow_total_kg_per_s(&self) -> f64 {
        self.mass_flow_per_disc_kg_per_s * self.field.discs as f64
    }
}

impl SpreadConfig {
    /// Parses a SPREAD.toml text.
    pub fn from_toml(text: &str) -> Result<SpreadConfig, Error> {
        toml::from_str(text).map_err(|e| Error::Parse {
            what: "SPREAD.toml".into(),
            message: e.to_string(),
        })
    }

    /// Checks every value and resolves the material and the widths.
    pub fn resolve(&self) -> Result<Resolved, Error> {
        MASS_FLOW_KG_PER_S.check("mass_flow_kg_per_s", self.mass_flow_kg_per_s)?;
        self.field.validate("field")?;
        let row = TrayRow::new(self.trays.size_m, self.trays.span_m)?;
        let f = &self.flight;
        STEP_MS.check("flight.step_ms", f.step_ms)?;
        GRAVITY_M_S2.check("flight.gravity_m_s2", f.gravity_m_s2)?;
        for (k, w) in f.wind_m_s.iter().enumerate() {
            WIND_M_S.check(&format!("flight.wind_m_s[{k}]"), *w)?;
        }
        if !(1..=MAX_SIZE_NODES).contains(&f.size_nodes) {
            return Err(Error::invalid(
                "flight.size_nodes",
                f.size_nodes,
                format!("1 to {MAX_SIZE_NODES}"),
            ));
        }
        let granules = self.material.resolve(f.size_nodes)?;
        let widths_m = self.widths(&row)?;
        let w = f.wind_m_s;
        Ok(Resolved {
            granules,
            field: self.field,
            mass_flow_per_disc_kg_per_s: self.mass_flow_kg_per_s,
            row,
            widths_m,
            g_m_s2: f.gravity_m_s2,
            wind_tractor_m_s: self
                .field
                .vector_to_tractor(&Vector3::new(w[0], w[1], w[2])),
            step_s: f.step_ms * 1e-3,
            flow_estimator: self.flow.estimator,
        })
    }

    /// The widths, each a whole number of trays.
    fn widths(&self, row: &TrayRow) -> Result<Vec<f64>, Error> {
        let list = match &self.working_widths_m {
            Widths::List(v) => v.clone(),
            &Widths::Range { lo, hi, step } => {
                let n = (hi - lo) / step;
                let ok = lo.is_finite() && hi >= lo && step > 0.0 && n < MAX_WIDTHS as f64;
                if !ok {
                    return Err(Error::invalid(
                        "working_widths_m",
                        format!("lo = {lo}, hi = {hi}, step = {step}"),
                        format!("0 < lo ≤ hi, step > 0, at most {MAX_WIDTHS} widths"),
                    ));
                }
                (0..=(n + 1e-9).floor() as usize)
                    .map(|k| lo + k as f64 * step)
                    .collect()
            }
        };
        if list.is_empty() || list.len() > MAX_WIDTHS {
            return Err(Error::invalid(
                "working_widths_m",
                format!("{} widths", list.len()),
                format!("1 to {MAX_WIDTHS}"),
            ));
        }
        for &w in &list {
            let n = w / row.size_m;
            if !(w.is_finite() && n >= 0.5 && (n - n.round()).abs() < 1e-9) {
                return Err(Error::invalid(
                    "working_widths_m",
                    w,
                    format!("a positive whole number of {} m trays", row.size_m),
                ));
            }
        }
        Ok(list)
    }
}

impl MaterialConfig {
    /// The preset (if any) with the fields given here over it.
    fn resolve(&self, nodes: usize) -> Result<Granules, Error> {
        let p: Option<Material> = self.preset.map(MaterialPreset::material);
        let need = |name: &str, v: Option<f64>, from: Option<f64>| {
            v.or(from).ok_or_else(|| {
                Error::invalid(
                    &format!("material.{name}"),
                    "missing",
                    "a value, or a preset to take it from",
                )
            })
        };
        let density = need(
            "density_kg_per_m3",
            self.density_kg_per_m3,
            p.map(|m| m.density_kg_per_m3),
        )?;
        DENSITY_KG_PER_M3.check("material.density_kg_per_m3", density)?;
        let cd = need(
            "drag_coefficient",
            self.drag_coefficient,
            p.map(|m| m.drag_coefficient),
        )?;
        DRAG_COEFFICIENT.check("material.drag_coefficient", cd)?;
        AIR_DENSITY_KG_PER_M3
            .check("material.air_density_kg_per_m3", self.air_density_kg_per_m3)?;
        let sizes = match &self.sieve {
            Some(table) => sieve_sizes(table, self)?,
            None => {
                let mean = need(
                    "diameter_mean_mm",
                    self.diameter_mean_mm,
                    p.map(|m| m.diameter_mean_mm),
                )?;
                let sd = need(
                    "diameter_sd_mm",
                    self.diameter_sd_mm,
                    p.map(|m| m.diameter_sd_mm),
                )?;
                DIAMETER_MM.check("material.diameter_mean_mm", mean)?;
                // The truncated normal must stay positive: mean − 3 sd > 0.
                Limit::closed(0.0, mean / 3.0 * (1.0 - 1e-9))
                    .check("material.diameter_sd_mm", sd)?;
                normal_sizes(mean, sd, nodes)
            }
        };
        Ok(Granules {
            sizes,
            density_kg_per_m3: density,
            drag_coefficient: cd,
            air_density_kg_per_m3: self.air_density_kg_per_m3,
        })
    }
}

/// A sieve table: positive diameters, non-negative shares with a positive sum.
fn sieve_sizes(table: &[[f64; 2]], m: &MaterialConfig) -> Result<Vec<(f64, f64)>, Error> {
    if m.diameter_mean_mm.is_some() || m.diameter_sd_mm.is_some() {
        return Err(Error::invalid(
            "material.sieve",
            "given with diameter_mean_mm / diameter_sd_mm",
            "either a sieve table or a normal distribution",
        ));
    }
    if table.is_empty() || table.len() > MAX_SIZE_NODES {
        return Err(Error::invalid(
            "material.sieve",
            format!("{} classes", table.len()),
            format!("1 to {MAX_SIZE_NODES}"),
        ));
    }
    for (k, [d, s]) in table.iter().enumerate() {
        DIAMETER_MM.check(&format!("material.sieve[{k}] diameter_mm"), *d)?;
        Limit::closed(0.0, 1e12).check(&format!("material.sieve[{k}] mass_share"), *s)?;
    }
    let total: f64 = table.iter().map(|x| x[1]).sum();
    if total <= 0.0 {
        return Err(Error::invalid(
            "material.sieve",
            total,
            "mass shares with a positive sum",
        ));
    }
    Ok(table.iter().map(|[d, s]| (d * 1e-3, s / total)).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn err(text: &str) -> String {
        match SpreadConfig::from_toml(text).and_then(|c| c.resolve()) {
            Ok(_) => panic!("accepted:\n{text}"),
            Err(e) => e.to_string(),
        }
    }

    #[test]
    fn a_preset_and_the_defaults() {
        let c =
            SpreadConfig::from_toml("mass_flow_kg_per_s = 0.15\n[material]\npreset = \"kcl\"\n")
                .unwrap()
                .resolve()
                .unwrap();
        assert_eq!(c.field, Field::default());
        assert_eq!(c.row.count, 120);
        // 12, 12.5, …, 36: 49 widths.
        assert_eq!(c.widths_m.len(), 49);
        assert_eq!(c.widths_m[0], 12.0);
        assert_eq!(*c.widths_m.last().unwrap(), 36.0);
        assert_eq!(c.granules.density_kg_per_m3, 1990.0);
        assert_eq!(c.granules.sizes.len(), 12);
        let s: f64 = c.granules.sizes.iter().map(|x| x.1).sum();
        assert!((s - 1.0).abs() < 1e-12);
    }

    #[test]
    fn normal_sizes_weigh_by_mass() {
        // Two nodes at z = ±1.5 have equal count density; their mass
        // shares go as d³: (3 ∓ 1.5)³ / ((1.5)³ + (4.5)³) for mean 3, sd 1.
        let s = normal_sizes(3.0, 1.0, 2);
        assert!((s[0].0 - 1.5e-3).abs() < 1e-15);
        assert!((s[0].1 - 1.5f64.powi(3) / (1.5f64.powi(3) + 4.5f64.powi(3))).abs() < 1e-12);
    }

    #[test]
    fn a_sieve_table_is_normalised() {
        let c = SpreadConfig::from_toml(
            "mass_flow_kg_per_s = 1\nworking_widths_m = [12, 24]\n[material]\nsieve = [[2, 1], [4, 3]]\ndensity_kg_per_m3 = 1000\ndrag_coefficient = 0.5\n",
        )
        .unwrap()
        .resolve()
        .unwrap();
        assert_eq!(c.granules.sizes, vec![(2e-3, 0.25), (4e-3, 0.75)]);
        assert_eq!(c.widths_m, vec![12.0, 24.0]);
    }

    #[test]
    fn estimators_read_by_their_names() {
        let base = "mass_flow_kg_per_s = 1\n[material]\npreset = \"kcl\"\n";
        let c = SpreadConfig::from_toml(base).unwrap().resolve().unwrap();
        assert_eq!(c.flow_estimator, FlowEstimator::StreakLight);
        for e in [
            FlowEstimator::Light,
            FlowEstimator::Lines,
            FlowEstimator::Crossings,
            FlowEstimator::CorrectedLines,
            FlowEstimator::StreakLight,
        ] {
            let text = format!("{base}[flow]\nestimator = \"{}\"\n", e.name());
            let c = SpreadConfig::from_toml(&text).unwrap().resolve().unwrap();
            assert_eq!(c.flow_estimator, e);
        }
    }

    #[test]
    fn errors_name_the_field() {
        let base = "[material]\npreset = \"kcl\"\n";
        assert!(err(&format!("mass_flow_kg_per_s = -1\n{base}")).contains("mass_flow_kg_per_s"));
        assert!(
            err(&format!(
                "mass_flow_kg_per_s = 1\nworking_widths_m = [12.3]\n{base}"
            ))
            .contains("working_widths_m")
        );
        assert!(
            err(&format!(
                "mass_flow_kg_per_s = 1\n{base}density_kg_per_m3 = 1\n"
            ))
            .contains("material.density_kg_per_m3")
        );
        assert!(
            err(&format!(
                "mass_flow_kg_per_s = 1\n{base}[field]\ndiscs = 3\n"
            ))
            .contains("field.discs")
        );
        assert!(
            err(&format!(
                "mass_flow_kg_per_s = 1\n{base}[trays]\nspan_m = 30.2\n"
            ))
            .contains("trays.span_m")
        );
        assert!(
            err(&format!(
                "mass_flow_kg_per_s = 1\n{base}[flight]\nstep_ms = 0\n"
            ))
            .contains("flight.step_ms")
        );
        assert!(err(&format!("mass_flow_kg_per_s = 1\n{base}colour = 1\n")).contains("colour"));
        assert!(
            err("mass_flow_kg_per_s = 1\n[material]\ndrag_coefficient = 0.5\n")
                .contains("material.density_kg_per_m3")
        );
        assert!(
            err(&format!(
                "mass_flow_kg_per_s = 1\n{base}diameter_sd_mm = 1.5\n"
            ))
            .contains("material.diameter_sd_mm")
        );
    }
}
