//! `spreadcam check [--out DIR] [--json]`: the built-in suite of the paper's
//! checks. Exits 1 when any check fails its target.

use std::path::Path;
use std::process::ExitCode;

use indicatif::{ProgressBar, ProgressStyle};

use crate::cmd::output::write_atomic;

pub fn run(out: Option<&Path>, json: bool) -> anyhow::Result<ExitCode> {
    let bar = ProgressBar::new_spinner().with_style(
        ProgressStyle::with_template("{spinner} {elapsed} {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_spinner()),
    );
    bar.enable_steady_tick(std::time::Duration::from_millis(200));
    let suite = validate::checks::run_checks(&|name| bar.set_message(format!("running {name}")))?;
    bar.finish_and_clear();
    if let Some(dir) = out {
        for (name, run) in &suite.runs {
            for (file, bytes) in validate::report::report_files(name, run)? {
                write_atomic(&dir.join(name).join(file), &bytes)?;
            }
        }
        write_atomic(
            &dir.join("checks.json"),
            serde_json::to_string_pretty(&suite.rows)?.as_bytes(),
        )?;
        write_atomic(
            &dir.join("checks.md"),
            validate::checks::table_markdown(&suite.rows).as_bytes(),
        )?;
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
