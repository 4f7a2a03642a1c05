//! `spreadcam measure IMAGE --rig RIG --out DIR [--no-refine]`: measures one
//! exposure and writes `trajectories.csv`, `summary.json`, `overlay.png`,
//! `binary.png` and `velocity.svg` into DIR (each whole or not at all).

use std::path::Path;
use std::process::ExitCode;

use anyhow::Context;

use crate::cmd::output::write_atomic;

pub fn run(image: &Path, rig: &Path, out: &Path, no_refine: bool) -> anyhow::Result<ExitCode> {
    let rig = model::rig::Rig::load(rig).context("reading the rig file")?;
    // The rig's size bounds the image before it is decoded.
    let img = pipeline::load_image_for(image, rig.image.width_px, rig.image.height_px)
        .context("reading the image")?;
    let opts = pipeline::MeasureOptions {
        refine: !no_refine,
        ..pipeline::MeasureOptions::default()
    };
    let m = pipeline::measure(&img, &rig, &opts).context("measuring")?;
    for (name, bytes) in pipeline::report::output_files(&img, &m, &rig.lens())? {
        write_atomic(&out.join(name), &bytes)?;
    }
    let s = &m.summary;
    match (s.speed.mean, s.speed.std) {
        (Some(mean), std) => println!(
            "{} trajectories, speed {:.2} ± {:.2} m/s, {:.1} ms → {}",
            s.count,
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
