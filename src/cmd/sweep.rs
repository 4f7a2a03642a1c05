//! `spreadcam sweep SWEEP.toml --out DIR [--shard K/N]` and
//! `spreadcam merge PART… --out DIR`.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use indicatif::{ProgressBar, ProgressStyle};

pub fn run(sweep: &Path, out: &Path, shard: Option<&str>) -> anyhow::Result<ExitCode> {
    let sw = validate::sweep::Sweep::load(sweep).context("reading the sweep")?;
    let shard = shard.map(validate::sweep::parse_shard).transpose()?;
    let bar = ProgressBar::new(0).with_style(
        ProgressStyle::with_template(
            "sweep [{bar:30}] {pos}/{len} cases, {elapsed} elapsed, ETA {eta}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let t = std::time::Instant::now();
    let outcome = validate::sweep::run_sweep(&sw, out, shard, &|done, total| {
        bar.set_length(total as u64);
        bar.set_position(done as u64);
    })?;
    bar.finish_and_clear();
    println!(
        "{} cases ({} resumed, {} failed) in {:.1} s → {}",
        outcome.cases,
        outcome.resumed,
        outcome.failed,
        t.elapsed().as_secs_f64(),
        out.join("sweep.csv").display()
    );
    Ok(ExitCode::SUCCESS)
}

pub fn merge(parts: &[PathBuf], out: &Path) -> anyhow::Result<ExitCode> {
    let n = validate::sweep::merge(parts, out)?;
    println!("{n} cases merged → {}", out.join("sweep.csv").display());
    Ok(ExitCode::SUCCESS)
}
