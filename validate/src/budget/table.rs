//! From a budget's case records to its results: the sensitivity of each
//! error to each quantity, the tolerance that keeps each contribution
//! within the targets, and the combined error of the user's uncertainties,
//! by root-sum-square and by Monte Carlo; then `budget.csv`, `budget.md`
//! and `budget.json`.
//!
//! The errors are those of the loose matcher's pairs (`validate`'s
//! `errors`: every matched trajectory): a perturbation moves every line
//! by about the same amount, which the strict 0.15° matcher would turn
//! into lost matches instead of an error.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::run::BudgetCase;
use super::spec::{BudgetSpec, Quantity, Targets};
use crate::sweep::CaseRecord;

/// The error statistics a budget follows, as `case_stats` names them.
pub const MEAN_THETA: &str = "theta_out_err_mean_deg";
pub const MEAN_OMEGA: &str = "omega_out_err_mean_deg";
pub const MEAN_SPEED: &str = "speed_err_mean_pct";
pub const RMS_THETA: &str = "theta_out_err_rms_deg";
pub const RMS_OMEGA: &str = "omega_out_err_rms_deg";
pub const RMS_SPEED: &str = "speed_err_rms_pct";

/// One statistic at the baseline and on each side of a quantity's step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Sides {
    pub minus: Option<f64>,
    pub plus: Option<f64>,
}

/// What one quantity does to the errors.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct QuantityRow {
    pub quantity: Quantity,
    pub label: String,
    pub step: f64,
    /// The user's standard deviation (0: not given).
    pub sd: f64,
    /// Sides of the step that measured (2: central difference; 1: one-sided,
    /// where the other side is not a valid rig; 0: none).
    pub sides: usize,
    /// d(mean error)/d(quantity), per unit of the quantity.
    pub theta_out_deg_per_unit: Option<f64>,
    pub omega_out_deg_per_unit: Option<f64>,
    pub speed_pct_per_unit: Option<f64>,
    /// The mean θ_out error and the RMS errors at each side.
    pub theta_out_mean_deg: Sides,
    pub theta_out_rms_deg: Sides,
    pub omega_out_rms_deg: Sides,
    pub speed_mean_pct: Sides,
    pub speed_rms_pct: Sides,
    /// The error of the quantity that alone moves the mean θ_out (speed)
    /// error by the target; the tolerance is the smaller of the two.
    pub tolerance_theta_out: Option<f64>,
    pub tolerance_speed: Option<f64>,
    pub tolerance: Option<f64>,
    /// |sensitivity| × sd: the quantity's share of the combined error.
    pub contribution_theta_out_deg: Option<f64>,
    pub contribution_speed_pct: Option<f64>,
}

/// The combined error of the user's uncertainties.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Combined {
    /// Root-sum-square of the contributions (linear, independent).
    pub rss_theta_out_deg: f64,
    pub rss_omega_out_deg: f64,
    pub rss_speed_pct: f64,
    /// Monte Carlo over the same renders: the standard deviation (n − 1)
    /// over the samples of the change in the mean error from the baseline.
    pub mc_samples: usize,
    pub mc_failed: usize,
    pub mc_theta_out_deg: Option<f64>,
    pub mc_omega_out_deg: Option<f64>,
    pub mc_speed_pct: Option<f64>,
    /// The mean over samples of the θ_out error RMS (bias and scatter).
    pub mc_theta_out_rms_deg: Option<f64>,
}

/// A whole budget.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BudgetResult {
    pub scenario: String,
    pub images: usize,
    pub targets: Targets,
    /// The baseline's statistics (the true rig).
    pub baseline: BTreeMap<String, f64>,
    pub quantities: Vec<QuantityRow>,
    pub combined: Option<Combined>,
    /// Cases that failed, with their errors.
    pub failures: Vec<(String, String)>,
}

fn stat(rec: Option<&CaseRecord>, key: &str) -> Option<f64> {
    rec?.stats
        .as_ref()?
        .get(key)
        .copied()
        .filter(|v| v.is_finite())
}

/// d(stat)/d(quantity) from whichever sides measured.
fn slope(base: Option<f64>, minus: Option<f64>, plus: Option<f64>, step: f64) -> Option<f64> {
    match (minus, plus) {
        (Some(m), Some(p)) => Some((p - m) / (2.0 * step)),
        (None, Some(p)) => Some((p - base?) / step),
        (Some(m), None) => Some((base? - m) / step),
        (None, None) => None,
    }
}

/// The error of a quantity that alone moves the mean by `target`; none
/// when a whole step moves it by less than a millionth of the target (the
/// quantity does not enter that error: roll about a centred optical axis
/// leaves θ_out alone, the disc speed leaves every angle alone).
fn tolerance(target: f64, per_unit: Option<f64>, step: f64) -> Option<f64> {
    per_unit
        .filter(|s| s.abs() * step > 1e-6 * target)
        .map(|s| target / s.abs())
}

/// The results of a budget from its records.
pub fn budget_result(
    scenario: &str,
    images: usize,
    spec: &BudgetSpec,
    cases: &[BudgetCase],
    records: &[CaseRecord],
) -> BudgetResult {
    let by_index: BTreeMap<usize, &CaseRecord> =
        records.iter().map(|r| (r.case.index, r)).collect();
    let base = by_index.get(&0).copied();
    let quantities = Quantity::ALL
        .iter()
        .enumerate()
        .map(|(i, &q)| {
            quantity_row(
                q,
                spec,
                base,
                by_index.get(&(1 + 2 * i)).copied(),
                by_index.get(&(2 + 2 * i)).copied(),
            )
        })
        .collect::<Vec<_>>();
    let failures = cases
        .iter()
        .filter_map(|c| {
            let e = by_index.get(&c.index)?.error.clone()?;
            Some((c.name.clone(), e))
        })
        .collect();
    let mc: Vec<&CaseRecord> = cases
        .iter()
        .filter(|c| c.name.starts_with("mc-"))
        .filter_map(|c| by_index.get(&c.index).copied())
        .collect();
    let combined = spec
        .has_uncertainties
        .then(|| combined(&quantities, base, &mc));
    BudgetResult {
        scenario: scenario.into(),
        images,
        targets: spec.targets,
        baseline: base.and_then(|b| b.stats.clone()).unwrap_or_default(),
        quantities,
        combined,
        failures,
    }
}

fn quantity_row(
    q: Quantity,
    spec: &BudgetSpec,
    base: Option<&CaseRecord>,
    plus: Option<&CaseRecord>,
    minus: Option<&CaseRecord>,
) -> QuantityRow {
    let step = spec.step(q);
    let sides = |key: &str| Sides {
        minus: stat(minus, key),
        plus: stat(plus, key),
    };
    let per_unit = |key: &str| {
        let s = sides(key);
        slope(stat(base, key), s.minus, s.plus, step)
    };
    let theta = per_unit(MEAN_THETA);
    let speed = per_unit(MEAN_SPEED);
    let (tt, ts) = (
        tolerance(spec.targets.theta_out_deg, theta, step),
        tolerance(spec.targets.speed_pct, speed, step),
    );
    let sd = spec.sd(q);
    let t_mean = sides(MEAN_THETA);
    QuantityRow {
        quantity: q,
        label: q.label().into(),
        step,
        sd,
        sides: usize::from(t_mean.minus.is_some()) + usize::from(t_mean.plus.is_some()),
        theta_out_deg_per_unit: theta,
        omega_out_deg_per_unit: per_unit(MEAN_OMEGA),
        speed_pct_per_unit: speed,
        theta_out_mean_deg: t_mean,
        theta_out_rms_deg: sides(RMS_THETA),
        omega_out_rms_deg: sides(RMS_OMEGA),
        speed_mean_pct: sides(MEAN_SPEED),
        speed_rms_pct: sides(RMS_SPEED),
        tolerance_theta_out: tt,
        tolerance_speed: ts,
        tolerance: match (tt, ts) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        },
        contribution_theta_out_deg: theta.map(|s| s.abs() * sd),
        contribution_speed_pct: speed.map(|s| s.abs() * sd),
    }
}

fn combined(rows: &[QuantityRow], base: Option<&CaseRecord>, mc: &[&CaseRecord]) -> Combined {
    let rss = |f: fn(&QuantityRow) -> Option<f64>| {
        rows.iter()
            .map(|r| f(r).map_or(0.0, |s| (s * r.sd).powi(2)))
            .sum::<f64>()
            .sqrt()
    };
    let spread = |key: &str| {
        let b = stat(base, key)?;
        let d: Vec<f64> = mc
            .iter()
            .filter_map(|r| stat(Some(r), key))
            .map(|v| v - b)
            .collect();
        model::stats::sd(&d)
    };
    let rms: Vec<f64> = mc.iter().filter_map(|r| stat(Some(r), RMS_THETA)).collect();
    Combined {
        rss_theta_out_deg: rss(|r| r.theta_out_deg_per_unit),
        rss_omega_out_deg: rss(|r| r.omega_out_deg_per_unit),
        rss_speed_pct: rss(|r| r.speed_pct_per_unit),
        mc_samples: mc.len(),
        mc_failed: mc.iter().filter(|r| r.error.is_some()).count(),
        mc_theta_out_deg: spread(MEAN_THETA),
        mc_omega_out_deg: spread(MEAN_OMEGA),
        mc_speed_pct: spread(MEAN_SPEED),
        mc_theta_out_rms_deg: model::stats::mean(&rms),
    }
}

fn opt(v: Option<f64>) -> String {
    v.map_or(String::new(), |v| format!("{v:.6e}"))
}

/// `budget.csv`: a row per quantity.
pub fn csv_text(r: &BudgetResult) -> String {
    let mut out = String::from(
        "quantity,step,sd,sides,theta_out_deg_per_unit,omega_out_deg_per_unit,speed_pct_per_unit,\
         theta_out_mean_minus_deg,theta_out_mean_plus_deg,theta_out_rms_minus_deg,theta_out_rms_plus_deg,\
         speed_rms_minus_pct,speed_rms_plus_pct,tolerance_theta_out,tolerance_speed,tolerance,\
         contribution_theta_out_deg,contribution_speed_pct\n",
    );
    for q in &r.quantities {
        let cells = [
            q.quantity.key().to_string(),
            format!("{}", q.step),
            format!("{}", q.sd),
            q.sides.to_string(),
            opt(q.theta_out_deg_per_unit),
            opt(q.omega_out_deg_per_unit),
            opt(q.speed_pct_per_unit),
            opt(q.theta_out_mean_deg.minus),
            opt(q.theta_out_mean_deg.plus),
            opt(q.theta_out_rms_deg.minus),
            opt(q.theta_out_rms_deg.plus),
            opt(q.speed_rms_pct.minus),
            opt(q.speed_rms_pct.plus),
            opt(q.tolerance_theta_out),
            opt(q.tolerance_speed),
            opt(q.tolerance),
            opt(q.contribution_theta_out_deg),
            opt(q.contribution_speed_pct),
        ];
        out.push_str(&cells.join(","));
        out.push('\n');
    }
    out
}

fn md(v: Option<f64>, digits: usize) -> String {
    v.map_or("—".into(), |v| format!("{v:.digits$}"))
}

/// `budget.md`: the table a user pastes into a design review.
pub fn markdown(r: &BudgetResult) -> String {
    let mut s = format!(
        "# Error budget: {}\n\n{} exposures; errors of every matched trajectory (measured − true); \
         targets {}° θ_out and {} % speed per quantity.\n\n\
         Baseline (true rig): θ_out error mean {}°, RMS {}°; speed error mean {} %, RMS {} %.\n\n\
         | quantity | step | θ_out °/unit | Ω_out °/unit | speed %/unit | tolerance | your sd | θ_out share ° | speed share % |\n\
         |---|---:|---:|---:|---:|---:|---:|---:|---:|\n",
        r.scenario,
        r.images,
        r.targets.theta_out_deg,
        r.targets.speed_pct,
        md(r.baseline.get(MEAN_THETA).copied(), 4),
        md(r.baseline.get(RMS_THETA).copied(), 4),
        md(r.baseline.get(MEAN_SPEED).copied(), 3),
        md(r.baseline.get(RMS_SPEED).copied(), 3),
    );
    for q in &r.quantities {
        let one_sided = if q.sides == 1 { " (one-sided)" } else { "" };
        s.push_str(&format!(
            "| {}{} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
            q.label,
            one_sided,
            q.step,
            md(q.theta_out_deg_per_unit, 4),
            md(q.omega_out_deg_per_unit, 4),
            md(q.speed_pct_per_unit, 4),
            q.tolerance
                .map_or_else(|| "none needed".to_string(), |t| format!("± {t:.4}")),
            if q.sd > 0.0 {
                q.sd.to_string()
            } else {
                "—".into()
            },
            md(q.contribution_theta_out_deg.filter(|_| q.sd > 0.0), 4),
            md(q.contribution_speed_pct.filter(|_| q.sd > 0.0), 3),
        ));
    }
    if let Some(c) = &r.combined {
        s.push_str(&format!(
            "\nCombined error of your uncertainties (mean error over the exposures):\n\n\
             | | θ_out (°) | Ω_out (°) | speed (%) |\n|---|---:|---:|---:|\n\
             | root-sum-square | {:.4} | {:.4} | {:.3} |\n\
             | Monte Carlo, {} samples (sd) | {} | {} | {} |\n",
            c.rss_theta_out_deg,
            c.rss_omega_out_deg,
            c.rss_speed_pct,
            c.mc_samples,
            md(c.mc_theta_out_deg, 4),
            md(c.mc_omega_out_deg, 4),
            md(c.mc_speed_pct, 3),
        ));
    }
    if !r.failures.is_empty() {
        s.push_str("\nCases that did not measure:\n\n");
        for (name, e) in &r.failures {
            s.push_str(&format!("- {name}: {e}\n"));
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::budget::run::budget_cases;
    use crate::sweep::Case;

    fn record(index: usize, theta: f64, speed: f64) -> CaseRecord {
        let mut stats = BTreeMap::new();
        for (k, v) in [
            (MEAN_THETA, theta),
            (MEAN_OMEGA, 0.0),
            (MEAN_SPEED, speed),
            (RMS_THETA, theta.abs()),
            (RMS_OMEGA, 0.0),
            (RMS_SPEED, speed.abs()),
        ] {
            stats.insert(k.to_string(), v);
        }
        CaseRecord {
            case: Case {
                index,
                values: vec![],
                seed: 0,
            },
            stats: Some(stats),
            error: None,
            elapsed_s: 0.0,
        }
    }

    #[test]
    fn slopes_tolerances_and_rss_from_hand_made_records() {
        // θ_out error = 0.01 + 0.5·δ for tilt x (δ in degrees), speed
        // error = 0.4·δ: the slope is 0.5 °/°, the θ_out tolerance
        // 0.05 / 0.5 = 0.1°, the speed one 0.2 / 0.4 = 0.5°, so 0.1°.
        let spec =
            BudgetSpec::from_toml_str("[budget]\ntilt_x_deg = 0.2\n[monte_carlo]\nsamples = 0\n")
                .unwrap();
        let cases = budget_cases(&spec);
        let i = Quantity::ALL
            .iter()
            .position(|q| *q == Quantity::TiltXDeg)
            .unwrap();
        let h = spec.step(Quantity::TiltXDeg);
        let records = vec![
            record(0, 0.01, 0.0),
            record(1 + 2 * i, 0.01 + 0.5 * h, 0.4 * h),
            record(2 + 2 * i, 0.01 - 0.5 * h, -0.4 * h),
        ];
        let r = budget_result("s", 4, &spec, &cases, &records);
        let row = &r.quantities[i];
        assert_eq!(row.sides, 2);
        assert!((row.theta_out_deg_per_unit.unwrap() - 0.5).abs() < 1e-12);
        assert!((row.tolerance.unwrap() - 0.1).abs() < 1e-12);
        assert!((row.tolerance_speed.unwrap() - 0.5).abs() < 1e-12);
        let c = r.combined.unwrap();
        assert!((c.rss_theta_out_deg - 0.5 * 0.2).abs() < 1e-12);
        assert!((c.rss_speed_pct - 0.4 * 0.2).abs() < 1e-12);
        // A quantity with no record has no slope, and a one-sided one
        // differences against the baseline.
        assert_eq!(r.quantities[0].sides, 0);
        assert!(r.quantities[0].tolerance.is_none());
        let records = vec![record(0, 0.01, 0.0), record(1 + 2 * i, 0.01 + 0.5 * h, 0.0)];
        let r = budget_result("s", 4, &spec, &cases, &records);
        assert_eq!(r.quantities[i].sides, 1);
        assert!((r.quantities[i].theta_out_deg_per_unit.unwrap() - 0.5).abs() < 1e-12);
        assert!(markdown(&r).contains("(one-sided)"));
        assert_eq!(csv_text(&r).lines().count(), 13);
    }
}
