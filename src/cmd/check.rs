//! `spreadcam check [--out DIR] [--json]`: the built-in suite of the paper's
//! checks. Exits 1 when any check fails its target. With `--out`, the
//! reports are one whole set (`outputs.json` beside them; see `outset`),
//! and the directory is found writable before the suite runs.

use std::path::Path;
use std::process::ExitCode;

use indicatif::{ProgressBar, ProgressStyle};

use crate::outset::OutputSet;

pub fn run(out: Option<&Path>, json: bool) -> anyhow::Result<ExitCode> {
    // Before the suite's minutes of work: a bad --out fails now.
    let set = out.map(|dir| OutputSet::begin(dir, "check")).transpose()?;
    let bar = ProgressBar::new_spinner().with_style(
        ProgressStyle::with_template("{spinner} {elapsed} {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_spinner()),
    );
    bar.enable_steady_tick(std::time::Duration::from_millis(200));
    let suite = validate::checks::run_checks(&|name| bar.set_message(format!("running {name}")))?;
    bar.finish_and_clear();
    if let Some(mut set) = set {
        for (name, run) in &suite.runs {
            for (file, bytes) in validate::report::report_files(name, run)? {
                set.write(&format!("{name}/{file}"), &bytes)?;
            }
        }
        set.write(
            "checks.json",
            serde_json::to_string_pretty(&suite.rows)?.as_bytes(),
        )?;
        set.write(
            "checks.md",
            validate::checks::table_markdown(&suite.rows).as_bytes(),
        )?;
        set.commit()?;
    }
    if json {
        println!("{}", serde_json::to_string_pretty(&suite.rows)?);
    } else {
        print!("{}", validate::checks::table_text(&suite.rows));
        let failed = suite.rows.iter().filter(|r| !r.pass).count();
        if failed == 0 {
            println!("all {} checks pass", suite.rows.len());
        } else {
            println!("{failed} of {} checks FAIL", suite.rows.len());
        }
    }
    Ok(if suite.all_pass() {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}
