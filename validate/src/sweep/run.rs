//! Running a sweep: the pending cases of a shard in parallel, each recorded
//! as soon as it finishes (the journal), then the summary over every record
//! found, written wherever the caller stages its output set.

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};

use rayon::prelude::*;

use super::grid::{Case, Sweep};
use super::store::{
    CaseRecord, case_path, ensure_manifest, load_records, shard_cases, write_record,
};
use super::summary::{case_stats, write_summary};
use crate::error::Error;

/// What a sweep run did.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepOutcome {
    /// Cases of this shard.
    pub cases: usize,
    /// Of those, already finished before this run (skipped).
    pub resumed: usize,
    /// Of those, failed (recorded with their error).
    pub failed: usize,
}

/// The statistics of one case: its scenario, N exposures, the errors.
fn case_result(sweep: &Sweep, case: &Case) -> Result<BTreeMap<String, f64>, Error> {
    let text = sweep.case_scenario(case)?;
    let s = sim::scenario::Scenario::from_toml_str(&text)?;
    let opts = crate::run::ValidateOptions {
        images: sweep.spec.images,
        reference_frames: sweep.spec.reference_frames,
        ..Default::default()
    };
    let run = crate::run::validate_scenario(&s, &opts, &|_| {})?;
    Ok(case_stats(&run.report))
}

/// Runs one case. A failure is recorded, not returned: one bad corner of
/// the grid must not stop the rest.
pub fn run_case(sweep: &Sweep, case: &Case) -> CaseRecord {
    let t = std::time::Instant::now();
    let (stats, error) = match case_result(sweep, case) {
        Ok(s) => (Some(s), None),
        Err(e) => (None, Some(e.to_string())),
    };
    CaseRecord {
        case: case.clone(),
        stats,
        error,
        elapsed_s: t.elapsed().as_secs_f64(),
    }
}

/// Runs the sweep's cases (or one shard's) into `dir`, in parallel, skipping
/// finished ones, then writes `sweep.csv` and the heatmaps into `dir`.
/// `progress` is called with (done, total) after each case.
pub fn run_sweep(
    sweep: &Sweep,
    dir: &Path,
    shard: Option<(usize, usize)>,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<SweepOutcome, Error> {
    let outcome = run_cases(sweep, dir, shard, progress)?;
    let axes: Vec<String> = sweep.spec.axes.iter().map(|a| a.field.clone()).collect();
    write_summary(dir, &axes, &load_records(dir)?)?;
    Ok(outcome)
}

/// Runs the sweep's pending cases (or one shard's) into the journal `dir`
/// (its manifest and `cases/`), in parallel, skipping finished ones; writes
/// no summary. `progress` is called with (done, total) after each case.
pub fn run_cases(
    sweep: &Sweep,
    dir: &Path,
    shard: Option<(usize, usize)>,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<SweepOutcome, Error> {
    ensure_manifest(dir, sweep)?;
    let mine = shard_cases(&sweep.cases, shard);
    let pending: Vec<&Case> = mine
        .iter()
        .filter(|c| !case_path(dir, c.index).exists())
        .collect();
    let resumed = mine.len() - pending.len();
    let done = AtomicUsize::new(resumed);
    progress(resumed, mine.len());
    pending
        .par_iter()
        .map(|case| {
            write_record(dir, &run_case(sweep, case))?;
            progress(done.fetch_add(1, Ordering::SeqCst) + 1, mine.len());
            Ok(())
        })
        .collect::<Result<Vec<()>, Error>>()?;
    let records = load_records(dir)?;
    let failed = records
        .iter()
        .filter(|r| r.error.is_some() && mine.iter().any(|c| c.index == r.case.index))
        .count();
    Ok(SweepOutcome {
        cases: mine.len(),
        resumed,
        failed,
    })
}
