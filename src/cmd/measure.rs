//! `spreadcam measure IMAGE --rig RIG --out DIR [--no-refine] [--straight] [--all]
//! [--background FRAME …]`: measures one
//! exposure and writes `trajectories.csv`, `summary.json`, `overlay.png`,
//! `binary.png`, `velocity.svg` and `flow.csv` (the angular flow) into DIR, as one whole set (`outputs.json`
//! beside them; see `outset`).
//!
//! A rig (and an image beside it) read from a directory holding a set's
//! `outputs.json` must be listed there: a rig dropped into a render set
//! from elsewhere would silently measure with the wrong calibration.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;

use crate::outset::{self, OutputSet};

/// Whether two paths lie in the same directory.
fn same_dir(a: &Path, b: &Path) -> bool {
    match (
        outset::parent_of(a).canonicalize(),
        outset::parent_of(b).canonicalize(),
    ) {
        (Ok(x), Ok(y)) => x == y,
        _ => false,
    }
}

/// The reference frame of `--background` (their mean, one frame held at
/// a time), if any; each file must be the rig's size.
pub fn load_reference(
    paths: &[PathBuf],
    rig: &model::rig::Rig,
) -> anyhow::Result<Option<pipeline::GrayImage>> {
    if paths.is_empty() {
        return Ok(None);
    }
    let mut mean = pipeline::flow::FrameMean::default();
    for p in paths {
        let frame = pipeline::load_image_for(p, rig.image.width_px, rig.image.height_px)
            .with_context(|| format!("reading --background {}", p.display()))?;
        mean.add(&frame)?;
    }
    Ok(Some(mean.mean()?))
}

pub fn run(
    image: &Path,
    rig: &Path,
    out: &Path,
    backgrounds: &[PathBuf],
    (no_refine, straight, all): (bool, bool, bool),
) -> anyhow::Result<ExitCode> {
    outset::check_listed(rig).context("--rig")?;
    if same_dir(image, rig) {
        outset::check_listed(image).context("the image")?;
    }
    outset::refuse_input_dir(out, &outset::parent_of(rig), "the rig")?;
    outset::refuse_input_dir(out, &outset::parent_of(image), "the image")?;
    for b in backgrounds {
        outset::refuse_input_dir(out, &outset::parent_of(b), "the background")?;
    }
    let mut set = OutputSet::begin(out, "measure")?;
    let rig = model::rig::Rig::load(rig).context("reading the rig file")?;
    // The rig's size bounds the image before it is decoded.
    let img = pipeline::load_image_for(image, rig.image.width_px, rig.image.height_px)
        .context("reading the image")?;
    let reference = load_reference(backgrounds, &rig)?;
    // Every line is measured; the angular flow counts them all (an
    // ambiguous line still marks mass at its vane angle), and the table
    // keeps only the ok ones unless --all.
    let opts = pipeline::MeasureOptions {
        refine: !no_refine,
        ballistic: !straight,
        keep_ambiguous: true,
        ..pipeline::MeasureOptions::default()
    };
    let mut m = pipeline::measure(&img, &rig, &opts).context("measuring")?;
    // The angular flow from the streak light, for `spreadcam spread`.
    let flow = pipeline::flow::angular_flow(
        &img,
        reference.as_ref(),
        &rig,
        &m.trajectories,
        pipeline::flow::DEFAULT_FLOW_BIN_DEG,
    )?;
    if !all {
        m.trajectories
            .retain(|t| t.quality == pipeline::Quality::Ok);
    }
    for (name, bytes) in pipeline::report::output_files(&img, &m, &rig.lens())? {
        set.write(name, &bytes)?;
    }
    set.write("flow.csv", flow.to_csv(None).as_bytes())?;
    set.commit()?;
    let s = &m.summary;
    match (s.speed.mean, s.speed.std) {
        (Some(mean), std) => println!(
            "{} trajectories ({} ambiguous {}), speed {:.2} ± {:.2} m/s, {:.1} ms → {}",
            s.count,
            s.ambiguous,
            if all { "kept, flagged" } else { "left out" },
            mean,
            std.unwrap_or(0.0),
            m.timings_ms.total_ms,
            out.display()
        ),
        (None, _) => println!(
            "no trajectory found ({:.1} ms) → {}",
            m.timings_ms.total_ms,
            out.display()
        ),
    }
    for d in &m.diagnostics {
        eprintln!("note: {d}");
    }
    Ok(ExitCode::SUCCESS)
}
