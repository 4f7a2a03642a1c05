//! The ground-truth files, defined once: `truth.json` of `spreadcam
//! simulate` ([`SimulationTruth`]) and of `spreadcam render`
//! ([`RenderTruth`]). Both describe a granule with the same
//! [`GranuleRecord`], so a rendered granule and a simulated one with the
//! same `index` can be matched field by field; only the rendered one has a
//! streak.
//!
//! ```json
//! { "scenario": "scenarios/paper-concave-kcl.toml",
//!   "window_s": [0.0, 0.035],
//!   "summary": { "count": 412, "stuck": 0, "drops": 1536,
//!                "mean_speed": 35.1, "sd_speed": 0.9,
//!                "mean_theta_out_deg": 20.3, "mean_omega_out_deg": 3.7 },
//!   "granules": [ { "index": 0, "vane": 0, "t_out_s": 0.0012, "theta_vane_deg": 251.3,
//!                   "theta_out_deg": 20.1, "omega_out_deg": 3.6,
//!                   "v_r": 11.6, "v_t": 33.2, "v_k": 2.2, "speed": 35.2,
//!                   "ejection_point_m": [x, y, z], "diameter_m": 0.0031,
//!                   "t_pickup_s": -0.02, "reflectance": 0.77 } ] }
//! ```
//!
//! The render file is `{ "exposures": [{ "index", "t0_s", "duration_s",
//! "granules": [GranuleRecord…, each with an optional "streak"], "ropes"? }] }`.

use serde::{Deserialize, Serialize};

use crate::physics::{Granule, GranuleTruth, Simulation};
use crate::references::rope::RopeTruth;

/// The visible part of a granule's flight during the exposure, raw pixels.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StreakTruth {
    /// First in-frame point of the flight during the exposure.
    pub start_px: [f64; 2],
    /// Last in-frame point of the flight during the exposure.
    pub end_px: [f64; 2],
    /// True when the streak starts at the ejection point: the granule left
    /// the vane while the shutter was open, with its ejection point in frame.
    pub reaches_ejection_point: bool,
}

/// One granule in either truth file: its drop ordinal, its physics truth,
/// when a vane picked it up and how bright it is, and (rendered only) its
/// streak.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GranuleRecord {
    /// The granule's index ([`Granule::index`]).
    pub index: usize,
    #[serde(flatten)]
    pub truth: GranuleTruth,
    /// Time a vane picked it up, s.
    pub t_pickup_s: f64,
    /// Its diffuse reflectance.
    pub reflectance: f64,
    /// Where it lands, `[x_along, y_across]` in the tractor frame, m (only
    /// with a `[field]`; docs/model.md §14).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub landing_m: Option<[f64; 2]>,
    /// When it lands, s (the clock of `t_out_s`; only with a `[field]`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub t_land_s: Option<f64>,
    /// Absent from `simulate`'s file, and from `render`'s when the granule's
    /// flight is not in frame during the exposure (or it is still on its
    /// vane when the shutter closes).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub streak: Option<StreakTruth>,
}

impl GranuleRecord {
    /// The record of `g`, with its streak if it was rendered.
    pub fn new(g: &Granule, streak: Option<StreakTruth>) -> Self {
        GranuleRecord {
            index: g.index,
            truth: g.truth.clone(),
            t_pickup_s: g.t_pickup_s,
            reflectance: g.reflectance,
            landing_m: g.landing.map(|l| [l.point.x, l.point.y]),
            t_land_s: g.landing.map(|l| g.t_out_s + l.t_s),
            streak,
        }
    }
}

/// The ground truth of one exposure.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ExposureTruth {
    pub index: usize,
    /// Shutter opening, s.
    pub t0_s: f64,
    /// Shutter duration, s.
    pub duration_s: f64,
    /// Every granule on a vane or in flight during the exposure.
    pub granules: Vec<GranuleRecord>,
    /// The ropes of a rope scenario (empty otherwise).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub ropes: Vec<RopeTruth>,
}

/// `render`'s `truth.json`: `{ "exposures": [ExposureTruth, …] }`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RenderTruth {
    pub exposures: Vec<ExposureTruth>,
}

/// `simulate`'s summary of the granules in the window. JSON has no NaN: an
/// empty simulation reports zeros and count 0.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub count: usize,
    pub stuck: usize,
    pub drops: usize,
    /// Mean outlet speed, m/s.
    pub mean_speed: f64,
    /// Sample standard deviation of the outlet speed (n − 1, docs/model.md
    /// §12), m/s; 0 for fewer than two granules.
    pub sd_speed: f64,
    pub mean_theta_out_deg: f64,
    pub mean_omega_out_deg: f64,
}

/// `simulate`'s `truth.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SimulationTruth {
    /// The scenario file, as given on the command line.
    pub scenario: String,
    /// The window simulated, `[start, end]`, s.
    pub window_s: [f64; 2],
    pub summary: Summary,
    pub granules: Vec<GranuleRecord>,
}

impl SimulationTruth {
    /// The truth of `sim`, simulated from the scenario file `scenario`.
    pub fn new(scenario: String, sim: &Simulation) -> Self {
        let g = &sim.granules;
        let of = |f: fn(&GranuleTruth) -> f64| g.iter().map(|g| f(&g.truth)).collect::<Vec<_>>();
        let speeds = of(|t| t.speed);
        let mean = |xs: &[f64]| model::stats::mean(xs).unwrap_or(0.0);
        SimulationTruth {
            scenario,
            window_s: [sim.window.start_s, sim.window.end_s],
            summary: Summary {
                count: g.len(),
                stuck: sim.stuck,
                drops: sim.drops,
                mean_speed: mean(&speeds),
                sd_speed: model::stats::sd(&speeds).unwrap_or(0.0),
                mean_theta_out_deg: mean(&of(|t| t.theta_out_deg)),
                mean_omega_out_deg: mean(&of(|t| t.omega_out_deg)),
            },
            granules: g.iter().map(|g| GranuleRecord::new(g, None)).collect(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn truth(speed: f64) -> GranuleTruth {
        GranuleTruth {
            vane: 1,
            t_out_s: 0.01,
            theta_vane_deg: 250.0,
            theta_out_deg: 20.0,
            omega_out_deg: 3.0,
            v_r: 1.0,
            v_t: 2.0,
            v_k: 0.5,
            speed,
            ejection_point_m: [0.1, -0.2, 0.0],
            diameter_m: 0.003,
        }
    }

    #[test]
    fn record_fields_are_in_the_documented_order() {
        // README: index, vane, t_out_s, theta_vane_deg, theta_out_deg,
        // omega_out_deg, v_r, v_t, v_k, speed, ejection_point_m, diameter_m,
        // t_pickup_s, reflectance (with a [field], landing_m and t_land_s;
        // rendered, streak).
        let r = GranuleRecord {
            index: 7,
            truth: truth(2.25),
            t_pickup_s: -0.02,
            reflectance: 0.75,
            landing_m: Some([-12.5, 3.25]),
            t_land_s: Some(0.91),
            streak: Some(StreakTruth {
                start_px: [1.0, 2.0],
                end_px: [3.0, 4.0],
                reaches_ejection_point: true,
            }),
        };
        let json = serde_json::to_string(&r).unwrap();
        let keys = [
            "index",
            "vane",
            "t_out_s",
            "theta_vane_deg",
            "theta_out_deg",
            "omega_out_deg",
            "v_r",
            "v_t",
            "v_k",
            "speed",
            "ejection_point_m",
            "diameter_m",
            "t_pickup_s",
            "reflectance",
            "landing_m",
            "t_land_s",
            "streak",
        ];
        let at: Vec<usize> = keys
            .iter()
            .map(|k| json.find(&format!("\"{k}\":")).unwrap())
            .collect();
        assert!(at.windows(2).all(|w| w[0] < w[1]), "{json}");
        let back: GranuleRecord = serde_json::from_str(&json).unwrap();
        assert_eq!(back, r);
        let plain = GranuleRecord {
            streak: None,
            landing_m: None,
            t_land_s: None,
            ..r
        };
        let json = serde_json::to_string(&plain).unwrap();
        // Without a streak or a [field], the record is the one written
        // before landings existed.
        for absent in ["streak", "landing_m", "t_land_s"] {
            assert!(!json.contains(absent), "{json}");
        }
    }
}
