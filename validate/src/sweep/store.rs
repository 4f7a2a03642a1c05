//! What a sweep keeps on disk, so that it resumes and shards: one record per
//! finished case (`DIR/cases/case-NNNNN.json`, each written whole or not at
//! all), the manifest naming the grid they belong to (`DIR/manifest.json`),
//! the selection of a shard's cases, and the merge of shard directories.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use model::io::write_atomic;
use serde::{Deserialize, Serialize};

use super::grid::{Case, Sweep, SweepSpec};
use super::summary::write_summary;
use crate::error::Error;

/// What a finished case recorded.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CaseRecord {
    pub case: Case,
    /// Error statistics keyed by column name, when the case ran.
    pub stats: Option<BTreeMap<String, f64>>,
    /// Why the case failed, when it did.
    pub error: Option<String>,
    /// Wall time of the case, seconds.
    pub elapsed_s: f64,
}

/// The manifest kept beside the case records, naming the grid they belong to.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    pub digest: String,
    pub total_cases: usize,
    pub axes: Vec<String>,
    pub spec: SweepSpec,
}

/// Parses `K/N` (1 ≤ K ≤ N).
pub fn parse_shard(s: &str) -> Result<(usize, usize), Error> {
    let bad = || {
        Error::Sweep(format!(
            "--shard {s}: expected K/N with 1 ≤ K ≤ N, e.g. 2/8"
        ))
    };
    let (k, n) = s.split_once('/').ok_or_else(bad)?;
    let k: usize = k.trim().parse().map_err(|_| bad())?;
    let n: usize = n.trim().parse().map_err(|_| bad())?;
    if n == 0 || k == 0 || k > n {
        return Err(bad());
    }
    Ok((k, n))
}

/// The cases of shard `k` of `n` (1-based).
pub fn shard_cases(cases: &[Case], shard: Option<(usize, usize)>) -> Vec<Case> {
    match shard {
        None => cases.to_vec(),
        Some((k, n)) => cases
            .iter()
            .filter(|c| c.index % n == k - 1)
            .cloned()
            .collect(),
    }
}

/// Where a case's record lives.
pub fn case_path(dir: &Path, index: usize) -> PathBuf {
    dir.join("cases").join(format!("case-{index:05}.json"))
}

/// Writes a case's record to its place under `dir`, whole or not at all.
pub(crate) fn write_record(dir: &Path, rec: &CaseRecord) -> Result<(), Error> {
    let text = serde_json::to_string_pretty(rec).map_err(Error::sweep_write)?;
    Ok(write_atomic(
        &case_path(dir, rec.case.index),
        text.as_bytes(),
    )?)
}

/// The record files under `dir/cases`, sorted by name (so by case number).
fn record_paths(dir: &Path) -> Result<Vec<PathBuf>, Error> {
    let cases_dir = dir.join("cases");
    let rd = match std::fs::read_dir(&cases_dir) {
        Ok(rd) => rd,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(Error::io(&cases_dir, e)),
    };
    let mut paths: Vec<PathBuf> = rd
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.extension().is_some_and(|x| x == "json")
                && p.file_name()
                    .is_some_and(|n| n.to_string_lossy().starts_with("case-"))
        })
        .collect();
    paths.sort();
    Ok(paths)
}

/// Loads the records found under `dir/cases`.
pub fn load_records(dir: &Path) -> Result<Vec<CaseRecord>, Error> {
    let mut out = Vec::new();
    for p in record_paths(dir)? {
        let text = std::fs::read_to_string(&p).map_err(|e| Error::io(&p, e))?;
        let rec: CaseRecord =
            serde_json::from_str(&text).map_err(|e| Error::sweep_parse(p.display(), e))?;
        out.push(rec);
    }
    Ok(out)
}

fn write_manifest(dir: &Path, m: &Manifest) -> Result<(), Error> {
    let text = serde_json::to_string_pretty(m).map_err(Error::sweep_write)?;
    Ok(write_atomic(&dir.join("manifest.json"), text.as_bytes())?)
}

/// Writes the manifest, or checks that an existing one belongs to the same grid.
pub fn ensure_manifest(dir: &Path, sweep: &Sweep) -> Result<(), Error> {
    let path = dir.join("manifest.json");
    let m = Manifest {
        digest: format!("{:016x}", sweep.digest()),
        total_cases: sweep.cases.len(),
        axes: sweep.spec.axes.iter().map(|a| a.field.clone()).collect(),
        spec: sweep.spec.clone(),
    };
    if let Ok(text) = std::fs::read_to_string(&path) {
        let old: Manifest =
            serde_json::from_str(&text).map_err(|e| Error::sweep_parse(path.display(), e))?;
        if old.digest != m.digest {
            return Err(Error::Sweep(format!(
                "{} holds a different sweep (grid digest {} ≠ {}): use another --out directory",
                dir.display(),
                old.digest,
                m.digest
            )));
        }
        return Ok(());
    }
    write_manifest(dir, &m)
}

/// Reads a manifest.
pub fn load_manifest(dir: &Path) -> Result<Manifest, Error> {
    let path = dir.join("manifest.json");
    let text = std::fs::read_to_string(&path).map_err(|e| Error::io(&path, e))?;
    serde_json::from_str(&text).map_err(|e| Error::sweep_parse(path.display(), e))
}

/// Joins the case records of several shard directories (all of the same
/// sweep) into `out`, and writes the combined `sweep.csv` and heatmaps.
/// A case found in several parts is taken from the first.
pub fn merge(parts: &[PathBuf], out: &Path) -> Result<usize, Error> {
    let mut manifest: Option<Manifest> = None;
    let mut records: BTreeMap<usize, CaseRecord> = BTreeMap::new();
    for p in parts {
        let m = load_manifest(p)?;
        if let Some(first) = &manifest {
            if first.digest != m.digest {
                return Err(Error::Sweep(format!(
                    "{} belongs to another sweep (grid digest {} ≠ {})",
                    p.display(),
                    m.digest,
                    first.digest
                )));
            }
        } else {
            manifest = Some(m);
        }
        for r in load_records(p)? {
            records.entry(r.case.index).or_insert(r);
        }
    }
    let m = manifest.ok_or_else(|| Error::Sweep("merge needs at least one part".into()))?;
    for r in records.values() {
        write_record(out, r)?;
    }
    write_manifest(out, &m)?;
    let recs: Vec<CaseRecord> = records.into_values().collect();
    write_summary(out, &m.axes, &recs)?;
    Ok(recs.len())
}

#[cfg(test)]
mod tests {
    use super::super::grid::tests::{BASE, spec};
    use super::*;

    #[test]
    fn shards_partition_the_grid() {
        let s = Sweep::from_parts(spec(), BASE).unwrap();
        let mut all: Vec<usize> = (1..=4)
            .flat_map(|k| shard_cases(&s.cases, Some((k, 4))))
            .map(|c| c.index)
            .collect();
        all.sort();
        assert_eq!(all, (0..6).collect::<Vec<_>>());
        assert!(parse_shard("0/3").is_err());
        assert!(parse_shard("4/3").is_err());
        assert!(parse_shard("x").is_err());
        assert_eq!(parse_shard("2/3").unwrap(), (2, 3));
    }

    #[test]
    fn records_round_trip_and_a_foreign_manifest_is_refused() {
        let dir = std::env::temp_dir().join(format!("validate-store-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let s = Sweep::from_parts(spec(), BASE).unwrap();
        ensure_manifest(&dir, &s).unwrap();
        let rec = CaseRecord {
            case: s.cases[3].clone(),
            stats: None,
            error: Some("boom".into()),
            elapsed_s: 0.5,
        };
        write_record(&dir, &rec).unwrap();
        assert!(dir.join("cases").join("case-00003.json").is_file());
        assert_eq!(load_records(&dir).unwrap(), vec![rec]);
        // Another seed is another grid: the directory must not be reused.
        let mut other = spec();
        other.seed = 10;
        let o = Sweep::from_parts(other, BASE).unwrap();
        assert!(ensure_manifest(&dir, &o).is_err());
        assert!(ensure_manifest(&dir, &s).is_ok());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
