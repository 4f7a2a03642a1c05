//! `spreadcam budget SCENARIO --out DIR [--uncertainties FILE] [--images N]`:
//! the error budget of the scenario's rig (see `validate::budget`).
//!
//! Like a sweep's, the budget's `DIR` is both its journal and an output set:
//! each finished case is written straight into `DIR/cases` (whole), so an
//! interrupted budget resumes; at the end the result set — every record
//! (hard-linked), `manifest.json`, `budget.csv`, `budget.md`, `budget.svg`,
//! `budget.json`, the perturbed rigs and `outputs.json` — replaces `DIR`
//! whole. Exit 3 when some case failed for another reason than an invalid
//! perturbed rig (0 with `--allow-partial`).

use std::path::Path;
use std::process::ExitCode;

use anyhow::{Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use validate::budget::{BudgetInputs, BudgetSpec, budget_cases, budget_files, budget_result};

use crate::outset::{self, OutputSet};

/// The journal's marker, as a sweep's.
const MANIFEST: &str = "manifest.json";

/// Most exposures a budget renders (each is measured by every case).
const MAX_IMAGES: usize = 64;

pub fn run(
    scenario: &Path,
    out: &Path,
    uncertainties: Option<&Path>,
    images: usize,
    allow_partial: bool,
) -> Result<ExitCode> {
    model::limits::check_closed("--images", images as f64, 1.0, MAX_IMAGES as f64)?;
    let text = std::fs::read_to_string(scenario)
        .with_context(|| format!("reading {}", scenario.display()))?;
    let s = sim::scenario::Scenario::from_toml_str(&text)
        .with_context(|| format!("reading the scenario {}", scenario.display()))?;
    let spec = match uncertainties {
        Some(p) => {
            let t =
                std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?;
            BudgetSpec::from_toml_str(&t).with_context(|| format!("reading {}", p.display()))?
        }
        None => BudgetSpec::default(),
    };
    // The truth is the exact rig (the simulated pose): every perturbation
    // is then an error against what the camera really is.
    let rig = sim::render::camera::rig_for_pose(&s, sim::render::camera::RigPose::Exact)
        .context("the scenario's rig")?;
    outset::check_replaceable(out, Some(MANIFEST))?;
    let inputs = BudgetInputs {
        scenario: &s,
        scenario_text: &text,
        rig: &rig,
        spec: &spec,
        images,
    };
    let cases = budget_cases(&spec);
    let bar = ProgressBar::new(cases.len() as u64).with_style(
        ProgressStyle::with_template(
            "budget [{bar:30}] {pos}/{len} rigs measured, {elapsed} elapsed, ETA {eta}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let t = std::time::Instant::now();
    let records = validate::budget::run_budget(&inputs, &cases, out, &|done, _| {
        bar.set_position(done as u64)
    })?;
    bar.finish_and_clear();
    let name = scenario
        .file_stem()
        .map_or_else(|| "scenario".into(), |n| n.to_string_lossy().to_string());
    let result = budget_result(&name, images, &spec, &cases, &records);
    let mut set = OutputSet::begin_journal(out, "budget", MANIFEST)?;
    for r in &records {
        let src = validate::sweep::case_path(out, r.case.index);
        let file = src.file_name().expect("a record's name").to_string_lossy();
        set.link(&src, &format!("cases/{file}"))?;
    }
    set.link(&out.join(MANIFEST), MANIFEST)?;
    for (file, bytes) in budget_files(&result, &inputs, &cases)? {
        set.write(&file, &bytes)?;
    }
    set.commit()?;
    print_summary(&result, t.elapsed().as_secs_f64(), out);
    // A perturbation that leaves the rig's range (a cone angle below 0) is
    // a one-sided difference, not a failure.
    let failed = result
        .failures
        .iter()
        .filter(|(_, e)| !e.contains("out of range"))
        .count();
    if failed > 0 && !allow_partial {
        eprintln!("{failed} budget cases failed; see budget.md");
        return Ok(ExitCode::from(super::sweep::PARTIAL));
    }
    Ok(ExitCode::SUCCESS)
}

fn print_summary(r: &validate::budget::BudgetResult, seconds: f64, out: &Path) {
    println!(
        "{:<28} {:>12} {:>12} {:>12}",
        "quantity", "θ_out °/unit", "speed %/unit", "tolerance"
    );
    for q in &r.quantities {
        let f = |v: Option<f64>| v.map_or("—".to_string(), |v| format!("{v:.4}"));
        println!(
            "{:<28} {:>12} {:>12} {:>12}",
            q.label,
            f(q.theta_out_deg_per_unit),
            f(q.speed_pct_per_unit),
            f(q.tolerance)
        );
    }
    if let Some(c) = &r.combined {
        let f = |v: Option<f64>| v.map_or("—".to_string(), |v| format!("{v:.4}"));
        println!(
            "combined: θ_out {:.4}° RSS, {} MC; speed {:.3} % RSS, {} MC ({} samples)",
            c.rss_theta_out_deg,
            f(c.mc_theta_out_deg),
            c.rss_speed_pct,
            f(c.mc_speed_pct),
            c.mc_samples
        );
    }
    println!(
        "budget in {seconds:.1} s → {}",
        out.join("budget.md").display()
    );
}
