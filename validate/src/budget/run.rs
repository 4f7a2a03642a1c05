//! Running a budget: the scenario's exposures rendered once, then measured
//! with every perturbed rig (the cases), in parallel, each case journalled
//! as soon as it finishes with the sweep's own records
//! ([`crate::sweep::CaseRecord`], `DIR/cases/case-NNNNN.json`), so an
//! interrupted budget resumes where it stopped.
//!
//! The cases, numbered in this order: 0 the true rig (the baseline); then
//! for each quantity of [`Quantity::ALL`] its `+step` and `−step`; then the
//! Monte Carlo samples, each perturbing every quantity with a user
//! uncertainty at once by a normal draw of that standard deviation.

use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use model::rig::Rig;
use pipeline::Scratch;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use sim::scenario::Scenario;

use super::perturb::perturbed;
use super::spec::{BudgetSpec, Quantity};
use crate::error::Error;
use crate::run::{RenderedImage, ValidateOptions, render_images, score_rendered};
use crate::sweep::grid::fnv1a;
use crate::sweep::store::write_record;
use crate::sweep::{Case, CaseRecord, case_stats, load_records};

/// What one case perturbs.
#[derive(Debug, Clone, PartialEq)]
pub struct BudgetCase {
    pub index: usize,
    /// `baseline`, `k1+`, `k1-`, `mc-0003`, …
    pub name: String,
    pub deltas: Vec<(Quantity, f64)>,
}

impl BudgetCase {
    /// The case as the sweep journal records it: the deltas as its values.
    fn as_case(&self) -> Case {
        Case {
            index: self.index,
            values: self
                .deltas
                .iter()
                .map(|&(q, d)| (q.key().to_string(), d))
                .collect(),
            seed: 0,
        }
    }
}

/// Every case of a budget, in order.
pub fn budget_cases(spec: &BudgetSpec) -> Vec<BudgetCase> {
    let mut cases = vec![BudgetCase {
        index: 0,
        name: "baseline".into(),
        deltas: Vec::new(),
    }];
    for (q, step) in &spec.steps {
        for (sign, tag) in [(1.0, '+'), (-1.0, '-')] {
            cases.push(BudgetCase {
                index: cases.len(),
                name: format!("{}{tag}", q.key()),
                deltas: vec![(*q, sign * step)],
            });
        }
    }
    let uncertain: Vec<(Quantity, f64)> = spec.sd.iter().copied().filter(|s| s.1 > 0.0).collect();
    if !uncertain.is_empty() {
        // One ChaCha8 stream for the whole Monte Carlo, drawn in case order:
        // the samples depend on the seed alone, never on the threads.
        let mut rng = ChaCha8Rng::seed_from_u64(spec.monte_carlo.seed);
        for k in 0..spec.monte_carlo.samples {
            let deltas = uncertain
                .iter()
                .map(|&(q, sd)| {
                    let d = Normal::new(0.0, sd).map_or(0.0, |n| n.sample(&mut rng));
                    (q, d)
                })
                .collect();
            cases.push(BudgetCase {
                index: cases.len(),
                name: format!("mc-{k:04}"),
                deltas,
            });
        }
    }
    cases
}

/// The manifest beside the journal: which budget its records belong to.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct BudgetManifest {
    digest: String,
    cases: usize,
    images: usize,
}

fn ensure_manifest(dir: &Path, digest: u64, cases: usize, images: usize) -> Result<(), Error> {
    let path = dir.join("manifest.json");
    let m = BudgetManifest {
        digest: format!("{digest:016x}"),
        cases,
        images,
    };
    if let Ok(text) = std::fs::read_to_string(&path) {
        let old: BudgetManifest =
            serde_json::from_str(&text).map_err(|e| Error::BudgetParse(Box::new(e)))?;
        if old.digest != m.digest {
            return Err(Error::Budget(format!(
                "{} holds another budget (digest {} ≠ {}): use another --out directory",
                dir.display(),
                old.digest,
                m.digest
            )));
        }
        return Ok(());
    }
    let text = serde_json::to_string_pretty(&m).map_err(|e| Error::Report(Box::new(e)))?;
    Ok(model::io::write_atomic(&path, text.as_bytes())?)
}

/// A budget's inputs, checked.
pub struct BudgetInputs<'a> {
    pub scenario: &'a Scenario,
    /// The scenario's text, for the journal's digest.
    pub scenario_text: &'a str,
    /// The true rig (the one the scenario implies).
    pub rig: &'a Rig,
    pub spec: &'a BudgetSpec,
    pub images: usize,
}

/// Runs every pending case into the journal `dir` and returns all records
/// (resumed ones included), in case order. `progress(done, total)` is
/// called as cases finish.
pub fn run_budget(
    inputs: &BudgetInputs,
    cases: &[BudgetCase],
    dir: &Path,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<Vec<CaseRecord>, Error> {
    let digest_text = serde_json::to_string(&(inputs.scenario_text, inputs.spec, inputs.images))
        .map_err(|e| Error::Report(Box::new(e)))?;
    ensure_manifest(dir, fnv1a(&digest_text), cases.len(), inputs.images)?;
    let done: Vec<usize> = load_records(dir)?.iter().map(|r| r.case.index).collect();
    let pending: Vec<&BudgetCase> = cases.iter().filter(|c| !done.contains(&c.index)).collect();
    let finished = AtomicUsize::new(cases.len() - pending.len());
    progress(finished.load(Ordering::Relaxed), cases.len());
    if !pending.is_empty() {
        let opts = ValidateOptions {
            images: inputs.images,
            rig_pose: sim::render::camera::RigPose::Exact,
            ..Default::default()
        };
        let images = render_images(inputs.scenario, &opts)?;
        pending
            .par_iter()
            .map_init(Scratch::default, |scratch, c| {
                let rec = run_case(inputs, &images, &opts, c, scratch);
                write_record(dir, &rec)?;
                let n = finished.fetch_add(1, Ordering::Relaxed) + 1;
                progress(n, cases.len());
                Ok(())
            })
            .collect::<Result<Vec<()>, Error>>()?;
    }
    let mut records = load_records(dir)?;
    records.retain(|r| r.case.index < cases.len());
    Ok(records)
}

/// Measures the rendered exposures with the case's rig. A rig the
/// perturbation makes invalid (a cone angle below 0, say) is recorded as
/// the case's error: that side of the difference is then missing.
fn run_case(
    inputs: &BudgetInputs,
    images: &[RenderedImage],
    opts: &ValidateOptions,
    c: &BudgetCase,
    scratch: &mut Scratch,
) -> CaseRecord {
    let t = Instant::now();
    let result = perturbed(inputs.rig, &c.deltas)
        .and_then(|rig| score_rendered(inputs.scenario, images, &rig, opts, scratch));
    let (stats, error) = match result {
        Ok(report) => (Some(case_stats(&report)), None),
        Err(e) => (None, Some(e.to_string())),
    };
    CaseRecord {
        case: c.as_case(),
        stats,
        error,
        elapsed_s: t.elapsed().as_secs_f64(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cases_are_the_baseline_both_sides_then_the_samples() {
        let spec = BudgetSpec::from_toml_str(
            "[budget]\nk1 = 0.01\ntilt_x_deg = 0.2\n[monte_carlo]\nsamples = 3\n",
        )
        .unwrap();
        let cases = budget_cases(&spec);
        assert_eq!(cases.len(), 1 + 2 * 12 + 3);
        assert_eq!(cases[0].deltas, vec![]);
        assert_eq!(cases[1].name, "center_u_px+");
        assert_eq!(cases[2].deltas, vec![(Quantity::CenterUPx, -2.0)]);
        for (i, c) in cases.iter().enumerate() {
            assert_eq!(c.index, i);
        }
        let mc = &cases[25..];
        assert!(mc.iter().all(|c| c.deltas.len() == 2));
        // Same seed, same draws; another seed, others.
        assert_eq!(budget_cases(&spec)[25..], *mc);
        let mut other = spec.clone();
        other.monte_carlo.seed = 2;
        assert_ne!(budget_cases(&other)[25..], *mc);
        assert_eq!(budget_cases(&BudgetSpec::default()).len(), 25);
    }
}
