//! `spreadcam render SCENARIO --out DIR [--images N] [--rig-pose nominal|exact]
//! [--reference-frames K]`: renders N
//! motion-blurred exposures of a scenario and writes, as one whole set (with
//! `DIR/outputs.json`, see `outset`):
//! - `DIR/exposure-000.png`, …: 8-bit or 16-bit grayscale (a 12-bit sensor
//!   is stored in 16 bits, scaled by 16);
//! - `DIR/reference-000.png`, … (`--reference-frames K`): frames of the
//!   scene without flow (`sim::render::render_reference`), the trial's
//!   reference frames for `measure` and `spread --background`;
//! - `DIR/rig.toml`: the calibration a user would write for the camera
//!   (`--rig-pose nominal`, the default: the straight-down belief), or with
//!   the camera's exact pose (`--rig-pose exact`: `[camera] rvec`, `tvec`);
//! - `DIR/truth.json`: `{ "exposures": [{ "index", "t0_s", "duration_s",
//!   "granules": [the granule records of `simulate`'s truth + optional
//!   "streak"], "ropes"? }] }` (the schema is `sim::truth::RenderTruth`);
//! - `DIR/markers.csv` when the scenario lists `[markers]`: each point
//!   and its exact raw pixel through the true camera (`x_m,y_m,z_m,u_px,v_px`);
//! - for an `impact-screen` scenario, also `DIR/impacts.csv` and
//!   `DIR/impact-screen.json` (the reference mean Ω_out beside the truth).

use std::path::Path;
use std::process::ExitCode;

use anyhow::{Result, bail};
use rayon::prelude::*;
use sim::render::camera::{RigPose, rig_for_pose};
use sim::render::{ExposureTruth, RenderedExposure, TruthFile, render_exposure};
use sim::scenario::{Kind, Scenario};

use crate::outset::OutputSet;

/// Most reference frames one render writes (as `validate` renders).
const MAX_REFERENCE_FRAMES: usize = validate::run::MAX_REFERENCE_FRAMES;

/// `--rig-pose`: what the written rig states about the camera's pose.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum RigPoseArg {
    /// The nominal straight-down camera (no rvec/tvec).
    Nominal,
    /// The simulated camera's exact pose.
    Exact,
}

impl From<RigPoseArg> for RigPose {
    fn from(a: RigPoseArg) -> RigPose {
        match a {
            RigPoseArg::Nominal => RigPose::Nominal,
            RigPoseArg::Exact => RigPose::Exact,
        }
    }
}

/// Most exposures rendered at once: each holds its layers and scene until
/// it is written (`render` of the paper's 1008 × 1018 frames peaks at about
/// 85 MB resident on one thread, 170 MB on two).
const MAX_PARALLEL_EXPOSURES: usize = 8;

pub fn run(
    scenario: &Path,
    out: &Path,
    (images, reference_frames): (usize, usize),
    rig_pose: RigPose,
) -> Result<ExitCode> {
    if images == 0 || images > 10_000 {
        bail!("--images = {images} is out of range: allowed 1 to 10000");
    }
    if reference_frames > MAX_REFERENCE_FRAMES {
        bail!(
            "--reference-frames = {reference_frames} is out of range: allowed 0 to \
             {MAX_REFERENCE_FRAMES}"
        );
    }
    let s = Scenario::load(scenario)?;
    let rig = rig_for_pose(&s, rig_pose)?;
    let mut set = OutputSet::begin(out, "render")?;
    let mut exposures = Vec::with_capacity(images);
    // As many exposures at once as there are threads, up to
    // MAX_PARALLEL_EXPOSURES (each is its own seeded stream, so the bytes
    // do not depend on how they are grouped), written in their order.
    let group = rayon::current_num_threads().clamp(1, MAX_PARALLEL_EXPOSURES);
    for first in (0..images).step_by(group) {
        let rendered: Vec<_> = (first..(first + group).min(images))
            .into_par_iter()
            .map(|i| render_exposure(&s, i))
            .collect::<Result<_, _>>()?;
        for (i, r) in (first..).zip(rendered) {
            exposures.push(write_exposure(&mut set, out, i, r)?);
        }
    }
    for k in 0..reference_frames {
        let frame = sim::render::render_reference(&s, k)?;
        set.write(&format!("reference-{k:03}.png"), &frame.png_bytes()?)?;
    }
    set.write("rig.toml", rig.to_toml_string().as_bytes())?;
    if let Some(csv) = s.markers_csv() {
        set.write("markers.csv", csv.as_bytes())?;
    }
    let truth = serde_json::to_vec_pretty(&TruthFile { exposures })?;
    set.write("truth.json", &truth)?;
    if s.kind == Kind::ImpactScreen {
        let result = sim::references::impact_screen(&s)?;
        set.write("impacts.csv", result.to_csv().as_bytes())?;
        let summary = serde_json::json!({
            "thrown": result.thrown,
            "impacts": result.impacts.len(),
            "mean_height_m": result.mean_height_m,
            "mean_speed_m_s": result.mean_speed_m_s,
            "mean_theta_out_deg": result.mean_theta_out_deg,
            "horizontal_distance_m": result.horizontal_distance_m,
            "reference_mean_omega_out_deg": result.reference_mean_omega_out_deg,
            "true_mean_omega_out_deg": result.true_mean_omega_out_deg,
        });
        set.write("impact-screen.json", &serde_json::to_vec_pretty(&summary)?)?;
        eprintln!(
            "impact screen: {} impacts, reference mean Ω_out {:.3}°, true {:.3}°",
            result.impacts.len(),
            result.reference_mean_omega_out_deg,
            result.true_mean_omega_out_deg
        );
    }
    set.commit()?;
    Ok(ExitCode::SUCCESS)
}

/// Writes exposure `i`'s image into the set, says so on stderr with its
/// granule and streak counts, and gives back its truth.
fn write_exposure(
    set: &mut OutputSet,
    out: &Path,
    i: usize,
    r: RenderedExposure,
) -> Result<ExposureTruth> {
    let name = format!("exposure-{i:03}.png");
    set.write(&name, &r.png_bytes()?)?;
    let streaks = r
        .truth
        .granules
        .iter()
        .filter(|g| g.streak.is_some())
        .count();
    eprintln!(
        "{}: {} granules, {} streaks in frame{}",
        out.join(&name).display(),
        r.truth.granules.len(),
        streaks,
        if r.truth.ropes.is_empty() {
            String::new()
        } else {
            format!(", {} ropes", r.truth.ropes.len())
        }
    );
    Ok(r.truth)
}
