//! Parameter sweeps: a grid over any scenario fields, each case run with N
//! exposures, resumable and shardable.
//!
//! A sweep file names a base scenario and a list of axes:
//!
//! ```toml
//! base = "paper-concave-kcl.toml"   # relative to the sweep file
//! images = 3                         # exposures per case
//! seed = 7                           # per-case seeds derive from it
//!
//! [[axis]]
//! field = "disc.speed_rpm"
//! values = [500.0, 625.0, 750.0, 875.0, 1000.0]
//!
//! [[axis]]
//! field = "disc.cone_angle_deg"
//! linspace = [0.0, 20.0, 5]          # from, to, count (instead of values)
//! ```
//!
//! Cases are numbered row-major over the axes (the last axis varies
//! fastest). Each finished case, successful or not, is stored as
//! `DIR/cases/case-NNNN.json` (written whole or not at all), so an
//! interrupted sweep resumes where it stopped and never redoes a finished
//! case. `--shard K/N` runs the cases whose number is `K − 1` modulo `N`.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use model::io::write_atomic;
use serde::{Deserialize, Serialize};

use crate::error::Error;

/// One axis of the grid.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Axis {
    /// Dotted path of a scenario field, e.g. `disc.speed_rpm`.
    pub field: String,
    /// Explicit values.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub values: Option<Vec<f64>>,
    /// `[from, to, count]`, evenly spaced and inclusive.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub linspace: Option<(f64, f64, usize)>,
}

impl Axis {
    /// The axis values.
    pub fn points(&self) -> Result<Vec<f64>, Error> {
        match (&self.values, &self.linspace) {
            (Some(v), None) if !v.is_empty() => Ok(v.clone()),
            (None, Some((a, b, n))) if *n >= 1 && *n <= 10_000 => Ok(if *n == 1 {
                vec![*a]
            } else {
                (0..*n)
                    .map(|i| a + (b - a) * i as f64 / (*n - 1) as f64)
                    .collect()
            }),
            _ => Err(Error::Sweep(format!(
                "axis {}: give exactly one of `values` (non-empty) or `linspace = [from, to, count]` (count 1 to 10000)",
                self.field
            ))),
        }
    }
}

/// A sweep file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepSpec {
    /// Base scenario file, relative to the sweep file.
    pub base: String,
    /// Exposures per case.
    #[serde(default = "default_images")]
    pub images: usize,
    /// Seed from which every case's seed is derived.
    #[serde(default)]
    pub seed: u64,
    /// The grid's axes, in order.
    #[serde(rename = "axis")]
    pub axes: Vec<Axis>,
}

fn default_images() -> usize {
    3
}

/// One point of the grid.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Case {
    /// Row-major number of the case in the whole grid.
    pub index: usize,
    /// `(field, value)` for each axis, in axis order.
    pub values: Vec<(String, f64)>,
    /// The case's scenario seed.
    pub seed: u64,
}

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

/// A sweep loaded from its file, with the base scenario's text.
#[derive(Debug, Clone)]
pub struct Sweep {
    pub spec: SweepSpec,
    /// The base scenario as a TOML tree, to which each case's values are applied.
    pub base: toml::Table,
    pub cases: Vec<Case>,
}

/// SplitMix64: a well-mixed, platform-independent way to derive case seeds.
pub fn splitmix64(mut x: u64) -> u64 {
    x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = x;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

impl Sweep {
    /// Reads a sweep file and its base scenario.
    pub fn load(path: &Path) -> Result<Sweep, Error> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        let spec: SweepSpec =
            toml::from_str(&text).map_err(|e| Error::Sweep(format!("{}: {e}", path.display())))?;
        let base_path = path.parent().unwrap_or(Path::new(".")).join(&spec.base);
        let base_text =
            std::fs::read_to_string(&base_path).map_err(|e| Error::io(&base_path, e))?;
        Sweep::from_parts(spec, &base_text)
    }

    /// Builds a sweep from a spec and the base scenario's text.
    pub fn from_parts(spec: SweepSpec, base_text: &str) -> Result<Sweep, Error> {
        if spec.images == 0 || spec.images > 1000 {
            return Err(Error::Sweep(format!(
                "images = {} is out of range: allowed [1, 1000]",
                spec.images
            )));
        }
        if spec.axes.is_empty() {
            return Err(Error::Sweep("a sweep needs at least one [[axis]]".into()));
        }
        let base: toml::Table = toml::from_str(base_text)
            .map_err(|e| Error::Sweep(format!("base scenario {}: {e}", spec.base)))?;
        let points: Vec<Vec<f64>> = spec
            .axes
            .iter()
            .map(Axis::points)
            .collect::<Result<_, _>>()?;
        let total: usize = points.iter().map(Vec::len).product();
        if total > 100_000 {
            return Err(Error::Sweep(format!(
                "the grid has {total} cases: allowed at most 100000"
            )));
        }
        let mut cases = Vec::with_capacity(total);
        for index in 0..total {
            let mut rem = index;
            let mut values = vec![(String::new(), 0.0); points.len()];
            for (k, p) in points.iter().enumerate().rev() {
                values[k] = (spec.axes[k].field.clone(), p[rem % p.len()]);
                rem /= p.len();
            }
            let seed = splitmix64(spec.seed ^ splitmix64(index as u64));
            cases.push(Case {
                index,
                values,
                seed,
            });
        }
        Ok(Sweep { spec, base, cases })
    }

    /// The scenario text of one case: the base with the case's values and seed.
    pub fn case_scenario(&self, case: &Case) -> Result<String, Error> {
        let mut t = self.base.clone();
        for (field, v) in &case.values {
            set_dotted(&mut t, field, *v)?;
        }
        t.insert("seed".into(), toml::Value::Integer((case.seed >> 1) as i64));
        toml::to_string(&t).map_err(|e| Error::Sweep(e.to_string()))
    }

    /// A digest of the grid, so parts of different sweeps are never mixed.
    pub fn digest(&self) -> u64 {
        let text = serde_json::to_string(&(&self.spec, &self.cases)).unwrap_or_default();
        text.bytes().fold(0xcbf2_9ce4_8422_2325_u64, |h, b| {
            (h ^ b as u64).wrapping_mul(0x0100_0000_01b3)
        })
    }
}

/// Sets `a.b.c = v` in a TOML tree, keeping the value's integer type when
/// the base had an integer there.
fn set_dotted(t: &mut toml::Table, field: &str, v: f64) -> Result<(), Error> {
    let parts: Vec<&str> = field.split('.').collect();
    let mut cur = t;
    for p in &parts[..parts.len() - 1] {
        let entry = cur
            .entry(p.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        cur = entry.as_table_mut().ok_or_else(|| {
            Error::Sweep(format!(
                "axis {field}: `{p}` is not a table in the base scenario"
            ))
        })?;
    }
    let last = parts[parts.len() - 1];
    let value = match cur.get(last) {
        Some(toml::Value::Integer(_)) if v.fract() == 0.0 => toml::Value::Integer(v as i64),
        _ => toml::Value::Float(v),
    };
    cur.insert(last.to_string(), value);
    Ok(())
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

/// Loads the records found under `dir/cases`.
pub fn load_records(dir: &Path) -> Result<Vec<CaseRecord>, Error> {
    let cases_dir = dir.join("cases");
    let mut out = Vec::new();
    let rd = match std::fs::read_dir(&cases_dir) {
        Ok(rd) => rd,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(out),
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
    for p in paths {
        let text = std::fs::read_to_string(&p).map_err(|e| Error::io(&p, e))?;
        let rec: CaseRecord = serde_json::from_str(&text)
            .map_err(|e| Error::Sweep(format!("{}: {e}", p.display())))?;
        out.push(rec);
    }
    Ok(out)
}

/// The manifest kept beside the case records, naming the grid they belong to.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    pub digest: String,
    pub total_cases: usize,
    pub axes: Vec<String>,
    pub spec: SweepSpec,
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
        let old: Manifest = serde_json::from_str(&text)
            .map_err(|e| Error::Sweep(format!("{}: {e}", path.display())))?;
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
    let text = serde_json::to_string_pretty(&m).map_err(|e| Error::Sweep(e.to_string()))?;
    Ok(write_atomic(&path, text.as_bytes())?)
}

/// Reads a manifest.
pub fn load_manifest(dir: &Path) -> Result<Manifest, Error> {
    let path = dir.join("manifest.json");
    let text = std::fs::read_to_string(&path).map_err(|e| Error::io(&path, e))?;
    serde_json::from_str(&text).map_err(|e| Error::Sweep(format!("{}: {e}", path.display())))
}

/// The statistic columns every case row carries, in order.
pub const STAT_COLUMNS: &[&str] = &[
    "images",
    "truth_streaks",
    "matched",
    "detection_rate",
    "false_detections",
    "theta_out_err_mean_deg",
    "theta_out_err_std_deg",
    "theta_out_err_rms_deg",
    "theta_out_err_max_deg",
    "omega_out_err_mean_deg",
    "omega_out_err_rms_deg",
    "speed_err_mean_pct",
    "speed_err_std_pct",
    "speed_err_rms_pct",
    "speed_err_max_pct",
    "mean_speed_true",
    "mean_speed_measured",
];

/// `sweep.csv`: one row per case, inputs then statistics, in case order.
pub fn csv_text(axes: &[String], records: &[CaseRecord]) -> String {
    let mut recs: Vec<&CaseRecord> = records.iter().collect();
    recs.sort_by_key(|r| r.case.index);
    let mut s = String::from("case,seed");
    for a in axes {
        s.push(',');
        s.push_str(a);
    }
    for c in STAT_COLUMNS {
        s.push(',');
        s.push_str(c);
    }
    s.push_str(",elapsed_s,status,error\n");
    for r in recs {
        s.push_str(&format!("{},{}", r.case.index, r.case.seed));
        for (_, v) in &r.case.values {
            s.push_str(&format!(",{v}"));
        }
        for c in STAT_COLUMNS {
            match r.stats.as_ref().and_then(|st| st.get(*c)) {
                Some(v) => s.push_str(&format!(",{v}")),
                None => s.push(','),
            }
        }
        let status = if r.error.is_some() { "error" } else { "ok" };
        let err = r
            .error
            .as_deref()
            .unwrap_or("")
            .replace(['"', '\n', '\r'], " ");
        s.push_str(&format!(",{:.3},{status},\"{err}\"\n", r.elapsed_s));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    const BASE: &str = "seed = 1\n[disc]\nspeed_rpm = 800.0\ncone_angle_deg = 10.7\nvanes = 4\n";

    fn spec() -> SweepSpec {
        toml::from_str(
            r#"
base = "x.toml"
images = 2
seed = 9
[[axis]]
field = "disc.speed_rpm"
values = [500.0, 1000.0]
[[axis]]
field = "disc.cone_angle_deg"
linspace = [0.0, 20.0, 3]
"#,
        )
        .unwrap()
    }

    #[test]
    fn grid_is_row_major_and_seeds_are_distinct() {
        let s = Sweep::from_parts(spec(), BASE).unwrap();
        assert_eq!(s.cases.len(), 6);
        assert_eq!(s.cases[0].values[0].1, 500.0);
        assert_eq!(s.cases[0].values[1].1, 0.0);
        assert_eq!(s.cases[1].values[1].1, 10.0);
        assert_eq!(s.cases[3].values[0].1, 1000.0);
        assert_eq!(s.cases[5].values[1].1, 20.0);
        let mut seeds: Vec<u64> = s.cases.iter().map(|c| c.seed).collect();
        seeds.sort();
        seeds.dedup();
        assert_eq!(seeds.len(), 6);
        let text = s.case_scenario(&s.cases[4]).unwrap();
        let t: toml::Table = toml::from_str(&text).unwrap();
        assert_eq!(t["disc"]["speed_rpm"].as_float(), Some(1000.0));
        assert_eq!(t["disc"]["cone_angle_deg"].as_float(), Some(10.0));
        assert_eq!(t["disc"]["vanes"].as_integer(), Some(4));
    }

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
    fn bad_axes_are_refused() {
        let mut sp = spec();
        sp.axes[0].values = None;
        assert!(Sweep::from_parts(sp, BASE).is_err());
    }
}

/// The statistic columns of one case, from its validation report.
pub fn case_stats(r: &crate::run::Report) -> BTreeMap<String, f64> {
    let mut m = BTreeMap::new();
    let e = &r.errors;
    let truth_streaks: usize = r.per_image.iter().map(|i| i.truth_streaks).sum();
    for (k, v) in [
        ("images", r.images as f64),
        ("truth_streaks", truth_streaks as f64),
        ("matched", r.matched as f64),
        ("detection_rate", r.detection_rate),
        ("false_detections", r.false_detections as f64),
        ("theta_out_err_mean_deg", e.theta_out_deg.mean),
        ("theta_out_err_std_deg", e.theta_out_deg.std),
        ("theta_out_err_rms_deg", e.theta_out_deg.rms),
        ("theta_out_err_max_deg", e.theta_out_deg.max_abs),
        ("omega_out_err_mean_deg", e.omega_out_deg.mean),
        ("omega_out_err_rms_deg", e.omega_out_deg.rms),
        ("speed_err_mean_pct", e.speed_pct.mean),
        ("speed_err_std_pct", e.speed_pct.std),
        ("speed_err_rms_pct", e.speed_pct.rms),
        ("speed_err_max_pct", e.speed_pct.max_abs),
        ("mean_speed_true", r.mean_speed_true.unwrap_or(f64::NAN)),
        (
            "mean_speed_measured",
            r.mean_speed_measured.unwrap_or(f64::NAN),
        ),
    ] {
        // Cases without a matched trajectory have no error statistics: leave
        // those cells empty rather than print a misleading zero.
        let empty = r.matched == 0 && k.contains("_err_");
        if !empty && v.is_finite() {
            m.insert(k.to_string(), v);
        }
    }
    m
}

/// Runs one case: its scenario, N exposures, the error statistics.
pub fn run_case(sweep: &Sweep, case: &Case) -> CaseRecord {
    let t = std::time::Instant::now();
    let result = (|| -> Result<BTreeMap<String, f64>, Error> {
        let text = sweep.case_scenario(case)?;
        let s = sim::scenario::Scenario::from_toml_str(&text)?;
        let opts = crate::run::ValidateOptions {
            images: sweep.spec.images,
            ..Default::default()
        };
        let run = crate::run::validate_scenario(&s, &opts, &|_| {})?;
        Ok(case_stats(&run.report))
    })();
    let (stats, error) = match result {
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

/// Runs the sweep's cases (or one shard's) into `dir`, in parallel, skipping
/// finished ones, then writes `sweep.csv` and the heatmaps. `progress` is
/// called with (done, total) after each case.
pub fn run_sweep(
    sweep: &Sweep,
    dir: &Path,
    shard: Option<(usize, usize)>,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<SweepOutcome, Error> {
    use rayon::prelude::*;
    use std::sync::atomic::{AtomicUsize, Ordering};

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
            let rec = run_case(sweep, case);
            let text =
                serde_json::to_string_pretty(&rec).map_err(|e| Error::Sweep(e.to_string()))?;
            write_atomic(&case_path(dir, case.index), text.as_bytes())?;
            progress(done.fetch_add(1, Ordering::SeqCst) + 1, mine.len());
            Ok(())
        })
        .collect::<Result<Vec<()>, Error>>()?;
    let records = load_records(dir)?;
    let axes: Vec<String> = sweep.spec.axes.iter().map(|a| a.field.clone()).collect();
    write_summary(dir, &axes, &records)?;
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

/// Writes `sweep.csv` and, for a grid of two or more axes, heatmaps of the
/// θ_out and speed errors over the first two (`heatmap_theta_out.svg`,
/// `heatmap_speed.svg`; other axes averaged).
pub fn write_summary(dir: &Path, axes: &[String], records: &[CaseRecord]) -> Result<(), Error> {
    write_atomic(&dir.join("sweep.csv"), csv_text(axes, records).as_bytes())?;
    if axes.len() < 2 {
        return Ok(());
    }
    let mut xs: Vec<f64> = records.iter().map(|r| r.case.values[0].1).collect();
    let mut ys: Vec<f64> = records.iter().map(|r| r.case.values[1].1).collect();
    for v in [&mut xs, &mut ys] {
        v.sort_by(f64::total_cmp);
        v.dedup();
    }
    for (file, col, title) in [
        (
            "heatmap_theta_out.svg",
            "theta_out_err_rms_deg",
            "RMS θ_out error (deg)",
        ),
        (
            "heatmap_speed.svg",
            "speed_err_rms_pct",
            "RMS speed error (%)",
        ),
    ] {
        let values: Vec<Vec<Option<f64>>> = xs
            .iter()
            .map(|x| {
                ys.iter()
                    .map(|y| {
                        let cell: Vec<f64> = records
                            .iter()
                            .filter(|r| r.case.values[0].1 == *x && r.case.values[1].1 == *y)
                            .filter_map(|r| r.stats.as_ref().and_then(|s| s.get(col)).copied())
                            .collect();
                        (!cell.is_empty()).then(|| crate::stats::mean(&cell))
                    })
                    .collect()
            })
            .collect();
        let svg = crate::plots::heatmap_svg(title, &axes[0], &axes[1], &xs, &ys, &values)?;
        write_atomic(&dir.join(file), svg.as_bytes())?;
    }
    Ok(())
}

/// Joins the case records of several shard directories (all of the same
/// sweep) into `out`, and writes the combined `sweep.csv` and heatmaps.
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
        let text = serde_json::to_string_pretty(r).map_err(|e| Error::Sweep(e.to_string()))?;
        write_atomic(&case_path(out, r.case.index), text.as_bytes())?;
    }
    let text = serde_json::to_string_pretty(&m).map_err(|e| Error::Sweep(e.to_string()))?;
    write_atomic(&out.join("manifest.json"), text.as_bytes())?;
    let recs: Vec<CaseRecord> = records.into_values().collect();
    write_summary(out, &m.axes, &recs)?;
    Ok(recs.len())
}
