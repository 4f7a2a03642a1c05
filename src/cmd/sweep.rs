//! `spreadcam sweep SWEEP.toml --out DIR [--shard K/N | --shard auto]
//! [--allow-partial]` and `spreadcam merge PART… --out DIR [--allow-partial]`.
//!
//! A sweep's `DIR` is both its journal and an output set (see `outset`):
//! each finished case is written straight into `DIR/cases` (whole), so an
//! interrupted sweep resumes; at the end the summary set — every record
//! (hard-linked, not copied), `manifest.json`, `sweep.csv`, the heatmaps and
//! `outputs.json` — replaces `DIR` whole, by one atomic exchange.
//!
//! Both commands exit 0 only when every case of the job finished without
//! error; otherwise they still write the partial result, print a one-line
//! summary on stderr and exit 3 (0 with `--allow-partial`).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use indicatif::{ProgressBar, ProgressStyle};
use validate::sweep::{CaseRecord, Completion, Sweep};

use crate::outset::{self, OutputSet};

/// The exit code of a partial result.
pub const PARTIAL: u8 = 3;

/// The journal's marker: a directory holding it is a sweep of ours.
const MANIFEST: &str = "manifest.json";

/// The Slurm job-array variables `--shard auto` reads.
const TASK_ID: &str = "SLURM_ARRAY_TASK_ID";
const TASK_COUNT: &str = "SLURM_ARRAY_TASK_COUNT";
const TASK_MIN: &str = "SLURM_ARRAY_TASK_MIN";
const TASK_STEP: &str = "SLURM_ARRAY_TASK_STEP";

/// The shard of this task of a Slurm job array: task ids MIN, MIN + STEP, …
/// (STEP 1 unless Slurm sets it) are shards 1, 2, … of COUNT.
fn shard_from_slurm(var: &dyn Fn(&str) -> Option<String>) -> Result<(usize, usize)> {
    let get = |name: &str, default: Option<usize>| -> Result<usize> {
        match (var(name), default) {
            (None, Some(d)) => Ok(d),
            (None, None) => bail!(
                "--shard auto: {name} is not set (run inside a Slurm job array, \
                 sbatch --array=1-N, or give --shard K/N)"
            ),
            (Some(v), _) => v
                .trim()
                .parse()
                .with_context(|| format!("--shard auto: {name} = {v:?} is not a whole number ≥ 0")),
        }
    };
    let (id, count, min) = (
        get(TASK_ID, None)?,
        get(TASK_COUNT, None)?,
        get(TASK_MIN, None)?,
    );
    let step = get(TASK_STEP, Some(1))?.max(1);
    let k = (id >= min && (id - min) % step == 0).then(|| (id - min) / step + 1);
    match k {
        Some(k) if count >= 1 && k <= count => Ok((k, count)),
        _ => bail!(
            "--shard auto: {TASK_ID} = {id}, {TASK_MIN} = {min}, {TASK_STEP} = {step} and \
             {TASK_COUNT} = {count} name no shard: the task ids must run from {TASK_MIN} \
             in steps of {TASK_STEP}, {TASK_COUNT} of them (e.g. sbatch --array=1-{count})"
        ),
    }
}

/// `--shard K/N`, `--shard auto` (from Slurm's variables), or none.
fn shard(arg: Option<&str>) -> Result<Option<(usize, usize)>> {
    match arg {
        None => Ok(None),
        Some("auto") => {
            let (k, n) = shard_from_slurm(&|name| std::env::var(name).ok())?;
            eprintln!("shard {k}/{n} (from {TASK_ID} and {TASK_COUNT})");
            Ok(Some((k, n)))
        }
        Some(s) => Ok(Some(validate::sweep::parse_shard(s)?)),
    }
}

/// 0 for a whole result; 3, with the summary on stderr, for a partial one
/// (0 with `--allow-partial`, still printing the summary).
fn exit_code(c: &Completion, allow_partial: bool, hint: &str) -> ExitCode {
    if c.is_whole() {
        return ExitCode::SUCCESS;
    }
    eprintln!("{}{hint}", c.summary_line());
    if allow_partial {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(PARTIAL)
    }
}

/// Stages every record of the journal `dir` and its manifest into `set`.
fn link_journal(set: &mut OutputSet, dir: &Path, records: &[CaseRecord]) -> Result<()> {
    for r in records {
        let src = validate::sweep::case_path(dir, r.case.index);
        let name = src.file_name().expect("a record's name").to_string_lossy();
        set.link(&src, &format!("cases/{name}"))?;
    }
    set.link(&dir.join(MANIFEST), MANIFEST)
}

pub fn run(
    sweep: &Path,
    out: &Path,
    shard_arg: Option<&str>,
    allow_partial: bool,
) -> Result<ExitCode> {
    let sw = Sweep::load(sweep).context("reading the sweep")?;
    let shard = shard(shard_arg)?;
    // A directory of someone else's files is refused before any case runs.
    outset::check_replaceable(out, Some(MANIFEST))?;
    let bar = ProgressBar::new(0).with_style(
        ProgressStyle::with_template(
            "sweep [{bar:30}] {pos}/{len} cases, {elapsed} elapsed, ETA {eta}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let t = std::time::Instant::now();
    let outcome = validate::sweep::run_cases(&sw, out, shard, &|done, total| {
        bar.set_length(total as u64);
        bar.set_position(done as u64);
    })?;
    bar.finish_and_clear();
    let records = validate::sweep::load_records(out)?;
    let mut set = OutputSet::begin_journal(out, "sweep", MANIFEST)?;
    link_journal(&mut set, out, &records)?;
    let axes: Vec<String> = sw.spec.axes.iter().map(|a| a.field.clone()).collect();
    validate::sweep::write_summary(set.dir(), &axes, &records)?;
    set.commit()?;
    println!(
        "{} cases ({} resumed, {} failed) in {:.1} s → {}",
        outcome.cases,
        outcome.resumed,
        outcome.failed,
        t.elapsed().as_secs_f64(),
        out.join("sweep.csv").display()
    );
    let mine: Vec<usize> = validate::sweep::shard_cases(&sw.cases, shard)
        .iter()
        .map(|c| c.index)
        .collect();
    Ok(exit_code(
        &Completion::of(&mine, &records),
        allow_partial,
        "",
    ))
}

/// Notes a part whose own sweep did not finish: no `outputs.json`, or
/// records its listing does not hold (a resumed run under way or killed).
/// Its finished records are merged all the same: each is whole.
fn note_unfinished(part: &Path) -> Result<()> {
    let records = validate::sweep::load_records(part)?;
    match outset::read_listing(part) {
        Err(_) => eprintln!(
            "note: {}: no {}: its sweep did not finish ({} case records found)",
            part.display(),
            outset::LISTING,
            records.len()
        ),
        Ok(listing) => {
            let unlisted = records
                .iter()
                .filter(|r| {
                    let p = validate::sweep::case_path(Path::new(""), r.case.index);
                    !listing
                        .files
                        .contains(&p.to_string_lossy().replace('\\', "/"))
                })
                .count();
            if unlisted > 0 {
                eprintln!(
                    "note: {}: {unlisted} case records are not in its {} (run id {}): \
                     a later run of its sweep did not finish",
                    part.display(),
                    outset::LISTING,
                    listing.run_id
                );
            }
        }
    }
    Ok(())
}

pub fn merge(parts: &[PathBuf], out: &Path, allow_partial: bool) -> Result<ExitCode> {
    for p in parts {
        outset::refuse_input_dir(out, p, "a part")?;
    }
    let set = OutputSet::begin(out, "merge")?;
    for p in parts {
        note_unfinished(p)?;
    }
    let n = validate::sweep::merge(parts, set.dir())?;
    let manifest = validate::sweep::load_manifest(set.dir())?;
    let records = validate::sweep::load_records(set.dir())?;
    set.commit()?;
    println!("{n} cases merged → {}", out.join("sweep.csv").display());
    let all: Vec<usize> = (0..manifest.total_cases).collect();
    let c = Completion::of(&all, &records);
    let hint = if c.missing > 0 {
        " (merge every shard's directory, or run the missing shards)"
    } else {
        ""
    };
    Ok(exit_code(&c, allow_partial, hint))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn slurm(vars: &[(&str, &str)]) -> Result<(usize, usize)> {
        let vars: Vec<(String, String)> = vars
            .iter()
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect();
        shard_from_slurm(&|name| vars.iter().find(|(k, _)| k == name).map(|(_, v)| v.clone()))
    }

    #[test]
    fn slurm_task_ids_map_to_shards_from_the_array_minimum() {
        let one_based = [(TASK_MIN, "1"), (TASK_COUNT, "8")];
        for (id, k) in [("1", 1), ("5", 5), ("8", 8)] {
            let mut v = one_based.to_vec();
            v.push((TASK_ID, id));
            assert_eq!(slurm(&v).unwrap(), (k, 8));
        }
        // --array=0-3: task 0 is shard 1 of 4.
        let v = [(TASK_ID, "0"), (TASK_MIN, "0"), (TASK_COUNT, "4")];
        assert_eq!(slurm(&v).unwrap(), (1, 4));
        // --array=10-16:2 (ids 10, 12, 14, 16): task 14 is shard 3 of 4.
        let v = [
            (TASK_ID, "14"),
            (TASK_MIN, "10"),
            (TASK_COUNT, "4"),
            (TASK_STEP, "2"),
        ];
        assert_eq!(slurm(&v).unwrap(), (3, 4));
    }

    #[test]
    fn missing_or_inconsistent_slurm_variables_are_named() {
        let e = slurm(&[(TASK_COUNT, "4"), (TASK_MIN, "1")]).unwrap_err();
        assert!(
            e.to_string().contains("SLURM_ARRAY_TASK_ID is not set"),
            "{e}"
        );
        let e = slurm(&[(TASK_ID, "2"), (TASK_MIN, "1")]).unwrap_err();
        assert!(
            e.to_string().contains("SLURM_ARRAY_TASK_COUNT is not set"),
            "{e}"
        );
        let e = slurm(&[(TASK_ID, "x"), (TASK_MIN, "1"), (TASK_COUNT, "2")]).unwrap_err();
        assert!(
            format!("{e:#}").contains("SLURM_ARRAY_TASK_ID = \"x\""),
            "{e:#}"
        );
        // Task 5 of an array 1-4, and a task below the minimum.
        for id in ["5", "0"] {
            let e = slurm(&[(TASK_ID, id), (TASK_MIN, "1"), (TASK_COUNT, "4")]).unwrap_err();
            let msg = e.to_string();
            assert!(
                msg.contains(&format!("SLURM_ARRAY_TASK_ID = {id}")),
                "{msg}"
            );
            assert!(msg.contains("SLURM_ARRAY_TASK_COUNT = 4"), "{msg}");
        }
    }
}
