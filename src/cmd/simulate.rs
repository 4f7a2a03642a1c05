//! `spreadcam simulate SCENARIO --out DIR`: integrates the granules that are
//! on a vane or in flight during the scenario's exposure and writes their
//! ground truth to `DIR/truth.json` (the schema is `sim::truth::
//! SimulationTruth`; `summary.sd_speed` is the sample sd, n − 1):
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
use sim::physics::{TimeWindow, simulate};
use sim::scenario::Scenario;
use sim::truth::SimulationTruth;

use crate::outset::OutputSet;

pub fn run(scenario: &Path, out: &Path) -> Result<ExitCode> {
    let s = Scenario::load(scenario)?;
    let mut set = OutputSet::begin(out, "simulate")?;
    let sim = simulate(&s, TimeWindow::exposure(&s))?;
    let truth = SimulationTruth::new(scenario.display().to_string(), &sim);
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
