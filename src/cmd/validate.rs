//! `spreadcam validate SCENARIO --out DIR [--images N] [--first-image K]
//! [--reference-frames F] [--bootstrap B] [--rig RIG] [--rig-pose nominal|exact]`: renders, measures and matches
//! N exposures from index K (0 by default)
//! (measured with RIG when given, as a user's own or a perturbed
//! calibration would be; the truth stays the scenario's) and writes the
//! report files into DIR, as one
//! whole set (`outputs.json` beside them; see `outset`).

use std::path::Path;
use std::process::ExitCode;

use anyhow::Context;
use indicatif::{ProgressBar, ProgressStyle};

use crate::outset::OutputSet;

pub fn run(
    scenario: &Path,
    out: &Path,
    (first_image, images, reference_frames, bootstrap): (usize, usize, usize, usize),
    rig: Option<&Path>,
    rig_pose: sim::render::camera::RigPose,
    (joint_fit, twins): (Option<bool>, Option<bool>),
) -> anyhow::Result<ExitCode> {
    let s = sim::scenario::Scenario::load(scenario).context("reading the scenario")?;
    let rig = rig
        .map(|p| model::rig::Rig::load(p).context("reading the rig"))
        .transpose()?;
    let mut set = OutputSet::begin(out, "validate")?;
    let mut opts = validate::run::ValidateOptions {
        images,
        first_image,
        rig_pose,
        reference_frames,
        bootstrap,
        ..Default::default()
    };
    if let Some(j) = joint_fit {
        opts.measure.joint_fit = j;
    }
    if let Some(t) = twins {
        opts.measure.twins = t;
    }
    let bar = ProgressBar::new(images as u64).with_style(
        ProgressStyle::with_template("{msg} [{bar:30}] {pos}/{len} images, ETA {eta}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar.set_message("validating");
    let run = validate::run::validate_scenario_with_rig(&s, &opts, rig.as_ref(), &|done| {
        bar.set_position(done as u64)
    })?;
    bar.finish_and_clear();
    let name = scenario
        .file_stem()
        .map(|n| n.to_string_lossy().to_string())
        .unwrap_or_else(|| "scenario".into());
    for (file, bytes) in validate::report::report_files(&name, &run)? {
        set.write(&file, &bytes)?;
    }
    set.commit()?;
    let r = &run.report;
    let e = &r.errors;
    println!(
        "{}: {} trajectories, {} matched, detection {:.1} %, {} false; θ_out error RMS {:.3}° (max {:.3}°), speed error std {:.2} % → {}",
        name,
        r.trajectories,
        r.matched,
        100.0 * r.detection_rate,
        r.false_detections,
        e.theta_out_deg.rms,
        e.theta_out_deg.max_abs,
        e.speed_pct.std,
        out.display()
    );
    Ok(ExitCode::SUCCESS)
}
