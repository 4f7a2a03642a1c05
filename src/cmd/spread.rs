//! `spreadcam spread INPUT… --rig RIG --spread SPREAD.toml --out DIR [--background FRAME …]
//! [--bootstrap N]`: the
//! spread pattern predicted from images (measured here, in parallel) or
//! from `measure` output directories (their trajectories.csv and
//! flow.csv): the angular flow from the streak light, each measured outlet
//! state flown to the ground over the size distribution, the single pass
//! per disc, the overlapped CV against working width. Writes pattern.csv,
//! cv.csv, flow.csv, spread.json, pattern.svg, cv.svg and flow.svg as one
//! set. The measurement lives in `pipeline`, the tray arithmetic in
//! `spread`; this module only joins them.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, bail};
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;

use model::kinematics::OutletVelocity;
use model::rig::Rig;
use pipeline::flow::{DEFAULT_FLOW_BIN_DEG, FlowTable, angular_flow};
use spread::config::SpreadConfig;
use spread::predict::{FlowShare, MeasuredOutlet, MeasuredPrediction};
use validate::spread::bootstrap::{
    Bootstrap, DEFAULT_SEED, Exposure, MAX_REPLICATES, bootstrap, bootstrap_csv, pooled,
};
use validate::spread::{measured_outlet, predict_from_flow};

use crate::outset::{self, OutputSet};

/// One input's lines and flow.
type Measured = Exposure;

/// A line read back from trajectories.csv.
fn outlet(theta_vane_deg: f64, v_r: f64, v_t: f64, v_k: f64) -> MeasuredOutlet {
    MeasuredOutlet {
        theta_vane_deg,
        velocity: OutletVelocity { v_r, v_t, v_k },
    }
}

/// Measures image files in parallel, each thread reusing one scratch.
fn measure_images(
    images: &[PathBuf],
    rig: &Rig,
    reference: Option<&pipeline::GrayImage>,
    bar: &ProgressBar,
) -> anyhow::Result<Vec<Measured>> {
    // Every line: the flow and the outlet states need the ambiguous lines
    // too (they still mark mass at their vane angle).
    let opts = pipeline::MeasureOptions {
        keep_ambiguous: true,
        ..pipeline::MeasureOptions::default()
    };
    images
        .par_iter()
        .map_init(pipeline::Scratch::default, |scratch, path| {
            let img = pipeline::load_image_for(path, rig.image.width_px, rig.image.height_px)
                .with_context(|| format!("reading {}", path.display()))?;
            let m = pipeline::measure_with(scratch, &img, rig, &opts)
                .with_context(|| format!("measuring {}", path.display()))?;
            let flow = angular_flow(&img, reference, rig, &m.trajectories, DEFAULT_FLOW_BIN_DEG)?;
            bar.inc(1);
            Ok(Measured {
                lines: m.trajectories.iter().map(measured_outlet).collect(),
                flow,
            })
        })
        .collect()
}

/// A `measure` output directory: its trajectories.csv and flow.csv.
fn read_measure_dir(dir: &Path) -> anyhow::Result<Measured> {
    let read = |name: &str| {
        let p = dir.join(name);
        outset::check_listed(&p).with_context(|| format!("{}", p.display()))?;
        std::fs::read_to_string(&p).with_context(|| format!("reading {}", p.display()))
    };
    let flow = FlowTable::from_csv(&read("flow.csv")?)
        .with_context(|| format!("{}/flow.csv", dir.display()))?;
    let text = read("trajectories.csv")?;
    let mut rows = text.lines();
    let header: Vec<&str> = rows.next().unwrap_or_default().split(',').collect();
    let col = |name: &str| {
        header
            .iter()
            .position(|h| *h == name)
            .with_context(|| format!("{}/trajectories.csv: no column {name}", dir.display()))
    };
    let cols = [
        col("theta_vane_deg")?,
        col("v_r")?,
        col("v_t")?,
        col("v_k")?,
    ];
    let mut lines = Vec::new();
    for (k, row) in rows.enumerate() {
        let f: Vec<&str> = row.split(',').collect();
        let num = |i: usize| -> anyhow::Result<f64> {
            let v: f64 = f.get(i).and_then(|s| s.parse().ok()).with_context(|| {
                format!(
                    "{}/trajectories.csv line {}: column {i} is not a number",
                    dir.display(),
                    k + 2
                )
            })?;
            if !v.is_finite() {
                bail!(
                    "{}/trajectories.csv line {}: non-finite value",
                    dir.display(),
                    k + 2
                );
            }
            Ok(v)
        };
        lines.push(outlet(
            num(cols[0])?,
            num(cols[1])?,
            num(cols[2])?,
            num(cols[3])?,
        ));
    }
    Ok(Measured { lines, flow })
}

/// The bootstrap over the inputs ([`validate::spread::bootstrap`]), with
/// a progress bar; `None` for 0 replicates.
fn bootstrapped(
    measured: &[Measured],
    cfg: &spread::config::Resolved,
    rig: &Rig,
    replicates: usize,
) -> anyhow::Result<Option<Bootstrap>> {
    if replicates == 0 {
        return Ok(None);
    }
    let bar = ProgressBar::new(replicates as u64).with_style(
        ProgressStyle::with_template("{msg} [{bar:30}] {pos}/{len} replicates, ETA {eta}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar.set_message("bootstrap");
    let b = bootstrap(measured, cfg, rig, replicates, DEFAULT_SEED, &|| bar.inc(1))
        .context("--bootstrap")?;
    bar.finish_and_clear();
    Ok(Some(b))
}

/// The flow table as written: its `mass_share` the chosen estimator's.
fn written(mut flow: FlowTable, shares: &[FlowShare]) -> FlowTable {
    for (b, s) in flow.bins.iter_mut().zip(shares) {
        b.mass_share = s.mass_share;
    }
    flow
}

pub fn run(
    inputs: &[PathBuf],
    rig_path: &Path,
    spread_path: &Path,
    out: &Path,
    backgrounds: &[PathBuf],
    replicates: usize,
) -> anyhow::Result<ExitCode> {
    let t0 = std::time::Instant::now();
    if replicates > MAX_REPLICATES {
        bail!("--bootstrap: {replicates} replicates; allowed 0 to {MAX_REPLICATES}");
    }
    // Refused before anything is measured (the library refuses it too).
    if replicates > 0 && inputs.len() < 2 {
        bail!(
            "--bootstrap: {} input; at least 2 exposures to draw from",
            inputs.len()
        );
    }
    outset::check_listed(rig_path).context("--rig")?;
    let text = std::fs::read_to_string(spread_path)
        .with_context(|| format!("reading {}", spread_path.display()))?;
    let cfg = SpreadConfig::from_toml(&text)
        .and_then(|c| c.resolve())
        .with_context(|| format!("{}", spread_path.display()))?;
    let rig = Rig::load(rig_path).context("reading the rig file")?;
    for i in inputs {
        let dir = if i.is_dir() {
            i.clone()
        } else {
            outset::parent_of(i)
        };
        outset::refuse_input_dir(out, &dir, "an input")?;
    }
    for b in backgrounds {
        outset::refuse_input_dir(out, &outset::parent_of(b), "the background")?;
    }
    let (dirs, images): (Vec<PathBuf>, Vec<PathBuf>) =
        inputs.iter().cloned().partition(|p| p.is_dir());
    if !backgrounds.is_empty() && images.is_empty() {
        bail!(
            "--background is for image inputs; a measure directory's flow.csv was \
             measured with its own (measure --background)"
        );
    }
    let reference = super::measure::load_reference(backgrounds, &rig)?;
    let mut set = OutputSet::begin(out, "spread")?;

    // 1. Lines and flow of every input (images measured in parallel).
    let bar = ProgressBar::new(images.len() as u64).with_style(
        ProgressStyle::with_template("{msg} [{bar:30}] {pos}/{len} images")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar.set_message("measuring");
    let mut measured = measure_images(&images, &rig, reference.as_ref(), &bar)?;
    bar.finish_and_clear();
    for d in &dirs {
        measured.push(read_measure_dir(d)?);
    }
    let (lines, flow) = pooled(&measured).context("flow tables with different bins")?;
    let boot = bootstrapped(&measured, &cfg, &rig, replicates)?;
    // 2. Weighted outlet states, flown to the ground (as `validate` does);
    // the report.
    let MeasuredPrediction {
        prediction,
        shares,
        states,
        unplaced,
    } = predict_from_flow(&lines, &flow, &cfg, &rig)?;
    let counts = flow.line_shares();
    let flow = written(flow, &shares);
    let inputs_json = serde_json::json!({
        "inputs": inputs.iter().map(|p| p.display().to_string()).collect::<Vec<_>>(),
        "images_measured": images.len(),
        "measure_dirs": dirs.len(),
        "background_frames": backgrounds.len(),
        "lines": lines.len(),
        "outlet_states": states,
        "flow_bins_with_flow": flow.bins.iter().filter(|b| b.mass_share > 0.0).count(),
        "mass_share_without_line": unplaced,
        "size_classes": cfg.granules.sizes.len(),
        "flow_estimator": cfg.flow_estimator.name().to_string(),
    });
    let (curve, mut report) = spread::report::report(&prediction, &cfg, inputs_json)?;
    report.bootstrap = boot.as_ref().map(serde_json::to_value).transpose()?;

    // 3. The files.
    set.write(
        "pattern.csv",
        spread::report::pattern_csv(&prediction).as_bytes(),
    )?;
    set.write("cv.csv", spread::report::cv_csv(&curve).as_bytes())?;
    set.write(
        "flow.csv",
        flow.to_csv(Some(cfg.mass_flow_per_disc_kg_per_s))
            .as_bytes(),
    )?;
    set.write(
        "spread.json",
        (serde_json::to_string_pretty(&report)? + "\n").as_bytes(),
    )?;
    let w = report.racetrack.working_width_m;
    set.write(
        "pattern.svg",
        spread::plots::pattern_svg(&prediction.per_disc, &prediction.total, w)?.as_bytes(),
    )?;
    let band: Vec<(f64, f64, f64)> = boot
        .iter()
        .flat_map(|b| &b.cv)
        .filter_map(|c| {
            c.cv_racetrack_pct
                .map(|q| (c.working_width_m, q.p05, q.p95))
        })
        .collect();
    set.write(
        "cv.svg",
        spread::plots::cv_svg_with_band(&curve, &band)?.as_bytes(),
    )?;
    if let Some(b) = &boot {
        set.write("bootstrap.csv", bootstrap_csv(b).as_bytes())?;
    }
    set.write(
        "flow.svg",
        spread::plots::flow_svg(&shares, &counts)?.as_bytes(),
    )?;
    set.commit()?;
    let fmt = |w: Option<f64>| w.map_or("none".to_string(), |w| format!("{w} m"));
    println!(
        "{} lines from {} inputs; working width {} racetrack, {} to and fro; {:.2} s → {}",
        lines.len(),
        inputs.len(),
        fmt(report.racetrack.working_width_m),
        fmt(report.to_and_fro.working_width_m),
        t0.elapsed().as_secs_f64(),
        out.display()
    );
    if unplaced > 0.0 {
        eprintln!(
            "note: {:.1} % of the flow found no line to carry it",
            100.0 * unplaced
        );
    }
    Ok(ExitCode::SUCCESS)
}
