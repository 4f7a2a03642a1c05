//! `spreadcam simulate SCENARIO --out DIR`: integrates the granules that are
//! on a vane or in flight during the scenario's exposure and writes their
//! ground truth to `DIR/truth.json`.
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

use std::path::Path;
use std::process::ExitCode;

use anyhow::{Context, Result};
use serde::Serialize;
use sim::physics::{GranuleTruth, TimeWindow, simulate};
use sim::scenario::Scenario;

use crate::outset::OutputSet;

/// One granule in `truth.json`: the truth plus when it was picked up and how
/// bright it is.
#[derive(Serialize)]
struct Entry<'a> {
    index: usize,
    #[serde(flatten)]
    truth: &'a GranuleTruth,
    t_pickup_s: f64,
    reflectance: f64,
}

#[derive(Serialize)]
struct Summary {
    count: usize,
    stuck: usize,
    drops: usize,
    mean_speed: f64,
    sd_speed: f64,
    mean_theta_out_deg: f64,
    mean_omega_out_deg: f64,
}

#[derive(Serialize)]
struct Truth<'a> {
    scenario: String,
    window_s: [f64; 2],
    summary: Summary,
    granules: Vec<Entry<'a>>,
}

fn mean(xs: impl Iterator<Item = f64>) -> Option<f64> {
    let (n, sum) = xs.fold((0usize, 0.0), |(n, s), x| (n + 1, s + x));
    (n > 0).then(|| sum / n as f64)
}

pub fn run(scenario: &Path, out: &Path) -> Result<ExitCode> {
    let s = Scenario::load(scenario)?;
    let mut set = OutputSet::begin(out, "simulate")?;
    let window = TimeWindow::exposure(&s);
    let sim = simulate(&s, window)?;
    let g = &sim.granules;
    // JSON has no NaN: an empty simulation reports zeros and count 0.
    let mean_speed = mean(g.iter().map(|g| g.truth.speed)).unwrap_or(0.0);
    let sd_speed = mean(g.iter().map(|g| (g.truth.speed - mean_speed).powi(2)))
        .map(f64::sqrt)
        .unwrap_or(0.0);
    let truth = Truth {
        scenario: scenario.display().to_string(),
        window_s: [window.start_s, window.end_s],
        summary: Summary {
            count: g.len(),
            stuck: sim.stuck,
            drops: sim.drops,
            mean_speed,
            sd_speed,
            mean_theta_out_deg: mean(g.iter().map(|g| g.truth.theta_out_deg)).unwrap_or(0.0),
            mean_omega_out_deg: mean(g.iter().map(|g| g.truth.omega_out_deg)).unwrap_or(0.0),
        },
        granules: g
            .iter()
            .map(|g| Entry {
                index: g.index,
                truth: &g.truth,
                t_pickup_s: g.t_pickup_s,
                reflectance: g.reflectance,
            })
            .collect(),
    };
    let json = serde_json::to_vec_pretty(&truth).context("serialising truth.json")?;
    let path = out.join("truth.json");
    set.write("truth.json", &json)?;
    set.commit()?;
    let sm = &truth.summary;
    println!(
        "{}: {} granules ({} stuck of {} drops), mean speed {:.2} ± {:.2} m/s, θ_out {:.2}°, Ω_out {:.2}°",
        path.display(),
        sm.count,
        sm.stuck,
        sm.drops,
        sm.mean_speed,
        sm.sd_speed,
        sm.mean_theta_out_deg,
        sm.mean_omega_out_deg
    );
    Ok(ExitCode::SUCCESS)
}
