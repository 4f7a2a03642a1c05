//! The built-in suite of the paper's own checks (docs/model.md §13), run end to
//! end on scenarios embedded in the binary, so `spreadcam check` needs no
//! argument.
//!
//! Every row carries the paper's figure, the measured one, the target (at
//! least as good as the paper) and the aim (five times better, or the
//! paper's own wish where it states one). A row passes when it meets the
//! target; the aim is printed beside it.

use serde::{Deserialize, Serialize};
use sim::references::impact::impact_screen;
use sim::scenario::Scenario;
use sim::scenario::optics::{Ambient, BackgroundKind, RopeConfig};

use crate::error::Error;
use model::stats::{mean, sd};

use crate::run::{ValidateOptions, ValidationRun, validate_scenario};

/// Scenario `kind` names (defined beside the report that writes them).
pub use crate::run::kind_name;

/// The paper's concave-disc KCl case (Ω = 10.7°, r_vane = 391 mm,
/// r_p = −24 mm, 800 rpm, 35 ms).
pub const PAPER_CONCAVE_KCL: &str = include_str!("../../scenarios/paper-concave-kcl.toml");
/// The flat disc with 6 mm plastic spheres (the stroboscopic comparison).
pub const FLAT_PLASTIC_SPHERES: &str = include_str!("../../scenarios/flat-plastic-spheres.toml");
/// Rope model, first vertical angle (the paper's concave disc).
pub const ROPE_CONCAVE: &str = include_str!("../../scenarios/rope-concave.toml");
/// Rope model, second vertical angle (a steeper cone).
pub const ROPE_STEEP: &str = include_str!("../../scenarios/rope-steep.toml");
/// The carbon-paper impact screen on the paper's concave disc.
pub const IMPACT_SCREEN: &str = include_str!("../../scenarios/impact-screen-kcl.toml");

/// The paper's concave case with its field: twin discs, EN 13739 trays.
pub const PAPER_CONCAVE_FIELD: &str = include_str!("../../scenarios/paper-concave-field.toml");

/// Every embedded scenario, by the name `spreadcam check --out` uses.
pub const BUILTIN: &[(&str, &str)] = &[
    ("paper-concave-field", PAPER_CONCAVE_FIELD),
    ("paper-concave-kcl", PAPER_CONCAVE_KCL),
    ("flat-plastic-spheres", FLAT_PLASTIC_SPHERES),
    ("rope-concave", ROPE_CONCAVE),
    ("rope-steep", ROPE_STEEP),
    ("impact-screen-kcl", IMPACT_SCREEN),
];

/// One row of the check table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CheckRow {
    pub check: String,
    /// The paper's figure (absent where the paper has none).
    pub paper: Option<f64>,
    /// What this run measured (absent when it could not be measured, which
    /// fails the row).
    pub measured: Option<f64>,
    /// Pass threshold: at least as good as the paper (absent for rows that
    /// only inform).
    pub target: Option<f64>,
    /// Five times better than the paper, or the paper's own wish.
    pub aim: Option<f64>,
    pub unit: String,
    pub pass: bool,
    /// Whether the aim is met (absent where there is no aim).
    pub aim_met: Option<bool>,
    /// What was measured on what, in a few words.
    pub note: String,
}

impl CheckRow {
    /// A row whose figure must not exceed `target`.
    fn at_most(
        check: &str,
        paper: Option<f64>,
        measured: Option<f64>,
        target: f64,
        aim: f64,
        unit: &str,
        note: String,
    ) -> Self {
        let ok = |t: f64| measured.is_some_and(|m| m.is_finite() && m <= t);
        CheckRow {
            check: check.into(),
            paper,
            measured,
            target: Some(target),
            aim: Some(aim),
            unit: unit.into(),
            pass: ok(target),
            aim_met: Some(ok(aim)),
            note,
        }
    }

    /// A row whose figure must reach at least `target`.
    fn at_least(
        check: &str,
        paper: Option<f64>,
        measured: Option<f64>,
        target: f64,
        aim: f64,
        unit: &str,
        note: String,
    ) -> Self {
        let ok = |t: f64| measured.is_some_and(|m| m.is_finite() && m >= t);
        CheckRow {
            pass: ok(target),
            aim_met: Some(ok(aim)),
            ..CheckRow::at_most(check, paper, measured, target, aim, unit, note)
        }
    }

    /// A row that reports a figure without a threshold.
    fn info(
        check: &str,
        paper: Option<f64>,
        measured: Option<f64>,
        unit: &str,
        note: String,
    ) -> Self {
        CheckRow {
            check: check.into(),
            paper,
            measured,
            target: None,
            aim: None,
            unit: unit.into(),
            pass: measured.is_some_and(f64::is_finite),
            aim_met: None,
            note,
        }
    }
}

/// One check's rows and the named validation runs behind them.
pub type CheckOutput = (Vec<CheckRow>, Vec<(String, ValidationRun)>);

/// The whole suite's result.
pub struct CheckSuite {
    pub rows: Vec<CheckRow>,
    /// Each validation run, named, for `--out`.
    pub runs: Vec<(String, ValidationRun)>,
}

impl CheckSuite {
    pub fn all_pass(&self) -> bool {
        self.rows.iter().all(|r| r.pass)
    }
}

fn parse(text: &str) -> Result<Scenario, Error> {
    Ok(Scenario::from_toml_str(text)?)
}

fn opts(images: usize) -> ValidateOptions {
    ValidateOptions {
        images,
        ..ValidateOptions::default()
    }
}

/// Check 1: the rope model, two vertical angles, several vane locations.
pub fn rope_check(progress: &(dyn Fn(&str) + Sync)) -> Result<CheckOutput, Error> {
    let mut worst: Option<f64> = Some(0.0);
    let mut found = 0;
    let mut total = 0;
    let mut runs = Vec::new();
    let mut cones = Vec::new();
    for (name, text) in [("rope-concave", ROPE_CONCAVE), ("rope-steep", ROPE_STEEP)] {
        progress(name);
        let s = parse(text)?;
        let ropes = s.rope.clone().unwrap_or_else(RopeConfig::default);
        total += ropes.theta_vane_deg.len();
        cones.push(s.disc.cone_angle_deg);
        let run = validate_scenario(&s, &opts(1), &|_| {})?;
        found += run.report.matched;
        let m = run.report.errors.theta_out_deg.max_abs;
        worst = worst.map(|w| w.max(m));
        runs.push((name.to_string(), run));
    }
    if found < total {
        worst = None;
    }
    let note = format!(
        "{found} of {total} ropes identified; cone angles {:?}°",
        cones
    );
    Ok((
        vec![CheckRow::at_most(
            "rope model: largest |Δθ_out|",
            Some(0.23),
            worst,
            0.23,
            0.05,
            "deg",
            note,
        )],
        runs,
    ))
}

/// Check 2: flat disc, 6 mm plastic spheres, about 60 trajectories: the
/// standard deviation of the per-trajectory speed differences, over every
/// line matched and over the `ok` lines alone (what `measure` reports by
/// default), each from about 60 pairs.
pub fn flat_disc_check(progress: &(dyn Fn(&str) + Sync)) -> Result<CheckOutput, Error> {
    progress("flat-plastic-spheres");
    let s = parse(FLAT_PLASTIC_SPHERES)?;
    // Add exposures until about 60 trajectories are matched, as in the
    // paper's comparison (the `ok` ones too), but never more than eight
    // images.
    let ok_pairs = |r: &crate::run::Report| r.pairs.iter().filter(|p| p.ok).count();
    let mut images = 1;
    let mut run = validate_scenario(&s, &opts(images), &|_| {})?;
    while ok_pairs(&run.report) < 60 && images < 8 {
        images = (images * 60 / ok_pairs(&run.report).max(1) + 1).clamp(images + 1, 8);
        run = validate_scenario(&s, &opts(images), &|_| {})?;
    }
    let r = &run.report;
    let mean_true = r.mean_speed_true.unwrap_or(f64::NAN);
    // Fewer than ten pairs make no standard deviation worth comparing.
    let sd_pct = |ok_only: bool| {
        let diffs: Vec<f64> = r
            .pairs
            .iter()
            .filter(|p| p.ok || !ok_only)
            .filter_map(|p| p.speed_err_m_s)
            .collect();
        let sd = sd(&diffs)
            .filter(|_| diffs.len() >= 10)
            .map(|sd| 100.0 * sd / mean_true);
        (sd, diffs.len())
    };
    let (all, n_all) = sd_pct(false);
    let (ok, n_ok) = sd_pct(true);
    let rows = vec![
        CheckRow::at_most(
            "flat disc: std of per-trajectory speed differences",
            Some(1.3),
            all,
            1.3,
            0.3,
            "%",
            format!(
                "every line: {n_all} trajectories matched over {images} images; mean true speed {mean_true:.2} m/s"
            ),
        ),
        CheckRow::at_most(
            "flat disc: the same, ok lines",
            None,
            ok,
            1.3,
            0.3,
            "%",
            format!("the ok lines measure reports by default: {n_ok} matched over {images} images"),
        ),
        CheckRow::info(
            "flat disc: mean measured speed",
            Some(43.7),
            r.mean_speed_measured,
            "m/s",
            format!("true mean of the matched granules {mean_true:.2} m/s"),
        ),
    ];
    Ok((rows, vec![("flat-plastic-spheres".into(), run)]))
}

/// Check 3: concave disc, mean vertical outlet angle from the images
/// against the carbon-paper impact-screen reference.
pub fn impact_screen_check(progress: &(dyn Fn(&str) + Sync)) -> Result<CheckOutput, Error> {
    progress("impact-screen-kcl");
    let s = parse(IMPACT_SCREEN)?;
    let screen = impact_screen(&s)?;
    let run = validate_scenario(&s, &opts(3), &|_| {})?;
    let r = &run.report;
    let image_mean = r.mean_omega_out_all_measured_deg;
    let reference = screen.reference_mean_omega_out_deg;
    let rows = vec![
        CheckRow::at_most(
            "impact screen: |mean Ω_out image − screen reference|",
            Some(0.26),
            image_mean.map(|m| (m - reference).abs()),
            0.26,
            0.05,
            "deg",
            format!(
                "image mean {:.3}° over {} trajectories; screen reference {:.3}° from {} impacts",
                image_mean.unwrap_or(f64::NAN),
                r.trajectories,
                reference,
                screen.impacts.len()
            ),
        ),
        CheckRow::at_most(
            "impact screen: |screen reference − true mean Ω_out|",
            None,
            Some((reference - screen.true_mean_omega_out_deg).abs()),
            0.26,
            0.05,
            "deg",
            format!(
                "true mean of the impacting granules {:.3}°",
                screen.true_mean_omega_out_deg
            ),
        ),
        CheckRow::at_most(
            "impact screen: |mean Ω_out image − truth| (matched)",
            None,
            match (r.mean_omega_out_measured_deg, r.mean_omega_out_true_deg) {
                (Some(m), Some(t)) => Some((m - t).abs()),
                _ => None,
            },
            0.26,
            0.05,
            "deg",
            format!("{} matched trajectories", r.matched),
        ),
    ];
    Ok((rows, vec![("impact-screen-kcl".into(), run)]))
}

/// Check 4: the paper's KCl case on two cluttered backgrounds under
/// spotlights plus laboratory lighting, seven images each. Both series
/// show the same granule flow (the same seeds), as the paper's two series
/// threw the same fertilizer with the same machine: the comparison then
/// measures what the background does to the measurement, not sampling luck.
pub fn background_check(progress: &(dyn Fn(&str) + Sync)) -> Result<CheckOutput, Error> {
    let base = parse(PAPER_CONCAVE_KCL)?;
    let mut runs = Vec::new();
    let mut means = Vec::new();
    let mut rows = Vec::new();
    for (kind, paper) in [
        (BackgroundKind::Canvas, 35.28),
        (BackgroundKind::Land, 35.23),
    ] {
        let name = format!("paper-concave-kcl-{}", kind.name());
        progress(&name);
        let mut s = base.clone();
        s.background.kind = kind;
        s.lighting.ambient = Ambient::Laboratory;
        let run = validate_scenario(&s, &opts(7), &|_| {})?;
        let r = &run.report;
        let measured = r.mean_speed_all_measured;
        means.push(measured);
        rows.push(CheckRow::info(
            &format!("backgrounds: mean speed, {}", kind.name()),
            Some(paper),
            measured,
            "m/s",
            format!("{} trajectories over 7 images", r.trajectories),
        ));
        let vs_truth = match (r.mean_speed_measured, r.mean_speed_true) {
            (Some(m), Some(t)) => Some(100.0 * (m - t).abs() / t),
            _ => None,
        };
        rows.push(CheckRow::at_most(
            &format!("backgrounds: |mean speed − truth|, {}", kind.name()),
            None,
            vs_truth,
            1.3,
            0.3,
            "%",
            format!(
                "{} matched; true mean {:.2} m/s",
                r.matched,
                r.mean_speed_true.unwrap_or(f64::NAN)
            ),
        ));
        runs.push((name, run));
    }
    let diff = match (means[0], means[1]) {
        (Some(a), Some(b)) => Some(100.0 * (a - b).abs() / (0.5 * (a + b))),
        _ => None,
    };
    rows.push(CheckRow::at_most(
        "backgrounds: |canvas − land| mean speeds",
        Some(100.0 * 0.05 / 35.255),
        diff,
        100.0 * 0.05 / 35.255,
        0.1,
        "%",
        "same granule flow on both backgrounds".into(),
    ));
    Ok((rows, runs))
}

/// Check 5: the spread pattern of the paper's case with twin discs,
/// predicted from 8 images and from the true outlet states, against the
/// simulated trays (issue 13's targets; the paper has no such figure, the
/// published image-based one is a correlation of 0.90, Cool et al. 2014).
pub fn spread_check(progress: &(dyn Fn(&str) + Sync)) -> Result<CheckOutput, Error> {
    progress("paper-concave-field");
    let run = validate_scenario(&parse(PAPER_CONCAVE_FIELD)?, &opts(8), &|_| {})?;
    let b = run.report.spread.clone().ok_or_else(|| {
        model::Error::invalid("paper-concave-field", "no [field]", "a field scenario")
    })?;
    let mut rows = Vec::new();
    let mut add = |what: &str, p: Option<&crate::spread::PatternScore>, t: [f64; 3]| {
        let dcv = p.and_then(crate::spread::PatternScore::max_abs_dcv_both_pts);
        let ww = p.and_then(|p| p.working_width_err_m.racetrack.map(f64::abs));
        rows.push(CheckRow::at_least(
            &format!("spread {what}: pattern correlation"),
            Some(0.90),
            p.and_then(|p| p.correlation),
            t[0],
            1.0 - (1.0 - t[0]) / 5.0,
            "",
            "total single pass against the simulated trays, twin discs".into(),
        ));
        rows.push(CheckRow::at_most(
            &format!("spread {what}: max |ΔCV| 12–36 m"),
            None,
            dcv,
            t[1],
            t[1] / 5.0,
            "pts",
            "racetrack and to and fro, every 0.5 m".into(),
        ));
        rows.push(CheckRow::at_most(
            &format!("spread {what}: |working width error|"),
            None,
            ww,
            t[2],
            t[2],
            "m",
            "racetrack, CV ≤ 15 %".into(),
        ));
    };
    add(
        "from true outlet states",
        Some(&b.from_true_states),
        [0.995, 0.5, 0.5],
    );
    add("from 8 images", b.from_images.as_ref(), [0.97, 1.5, 0.5]);
    // The same exposures measured perfectly: every granule crossing the
    // ring counted (its share of the ring's width), the detectable
    // streaks at their true outlet states. What no estimator of the
    // ring's light can beat: the few hundred granules each ring holds.
    let floor = b
        .from_detectable_streaks
        .as_ref()
        .and_then(crate::spread::PatternScore::max_abs_dcv_both_pts);
    rows.push(CheckRow::at_most(
        "spread, 8 images measured perfectly: max |ΔCV| 12–36 m",
        None,
        floor,
        1.5,
        0.3,
        "pts",
        "every granule the ring holds, at its true state: the floor of these exposures".into(),
    ));
    Ok((rows, vec![("paper-concave-field".into(), run)]))
}

/// Check 6: pipeline time per image beside the paper's 32.5 s.
fn timing_row(runs: &[(String, ValidationRun)]) -> CheckRow {
    let times: Vec<f64> = runs
        .iter()
        .flat_map(|(_, r)| r.report.per_image.iter().map(|i| i.pipeline_ms))
        .collect();
    let m = mean(&times).map(|ms| ms / 1e3);
    CheckRow::at_most(
        "timing: pipeline per image",
        Some(32.5),
        m,
        32.5,
        2.0,
        "s",
        format!(
            "mean over {} images, {} threads; the aim is the paper's 2 s for feedback control",
            times.len(),
            rayon::current_num_threads()
        ),
    )
}

/// The strict figures' targets of one density: precision and recall (%,
/// at least) and θ_out RMS (°, at most), each (target, aim). The aims are
/// issue 10's; the targets what the pipeline met when the rows were added
/// (README), a margin below, so a regression fails.
struct DensityTargets {
    precision: (f64, f64),
    recall: (f64, f64),
    rms_deg: (f64, f64),
}

/// Check 6: dense flows, strict scoring (one-to-one within 0.15° of θ_out
/// and 0.5° of θ_vane) on the paper's concave KCl case at its own flow
/// (× 1) and at × 4, four exposures each.
pub fn density_check(progress: &(dyn Fn(&str) + Sync)) -> Result<CheckOutput, Error> {
    let cases = [
        (
            1.0,
            DensityTargets {
                precision: (40.0, 90.0),
                recall: (15.0, 60.0),
                rms_deg: (0.07, 0.05),
            },
        ),
        (
            4.0,
            DensityTargets {
                precision: (30.0, 85.0),
                recall: (3.0, 30.0),
                rms_deg: (0.09, 0.06),
            },
        ),
    ];
    let (mut rows, mut runs) = (Vec::new(), Vec::new());
    for (k, t) in cases {
        let name = format!("paper-concave-kcl-x{k}");
        progress(&name);
        let mut s = parse(PAPER_CONCAVE_KCL)?;
        s.feed.mass_flow_kg_per_s *= k;
        let run = validate_scenario(&s, &opts(4), &|_| {})?;
        let st = &run.report.strict;
        let note = format!(
            "{} lines, {} detectable streaks, {} strict matches over 4 images; error/sd std {:.2}",
            st.lines, st.detectable, st.matched, st.z_sd
        );
        let label = |what: &str| format!("density × {k}: strict {what}");
        let has = st.matched > 0;
        rows.push(CheckRow::at_least(
            &label("precision"),
            None,
            (st.lines > 0).then_some(100.0 * st.strict_precision),
            t.precision.0,
            t.precision.1,
            "%",
            note.clone(),
        ));
        rows.push(CheckRow::at_least(
            &label("recall"),
            None,
            (st.detectable > 0).then_some(100.0 * st.strict_recall),
            t.recall.0,
            t.recall.1,
            "%",
            note.clone(),
        ));
        rows.push(CheckRow::at_most(
            &label("θ_out RMS"),
            None,
            has.then_some(st.theta_out_rms_deg),
            t.rms_deg.0,
            t.rms_deg.1,
            "°",
            note,
        ));
        runs.push((name, run));
    }
    Ok((rows, runs))
}

/// Runs the whole suite. `progress` is told which scenario starts.
pub fn run_checks(progress: &(dyn Fn(&str) + Sync)) -> Result<CheckSuite, Error> {
    let mut rows = Vec::new();
    let mut runs = Vec::new();
    for check in [
        rope_check,
        flat_disc_check,
        impact_screen_check,
        background_check,
        spread_check,
    ] {
        let (r, v) = check(progress)?;
        rows.extend(r);
        runs.extend(v);
    }
    rows.push(timing_row(&runs));
    // After the timing row: the dense images are not the paper's.
    let (r, v) = density_check(progress)?;
    rows.extend(r);
    runs.extend(v);
    Ok(CheckSuite { rows, runs })
}

/// The table as text: one row per check.
pub fn table_text(rows: &[CheckRow]) -> String {
    let f = |x: Option<f64>| x.map_or("—".to_string(), |v| format!("{v:.3}"));
    let mut out = format!(
        "{:<56} {:>9} {:>9} {:>9} {:>9} {:<4} {:<6} {}\n",
        "check", "paper", "measured", "target", "aim", "unit", "pass", "aim"
    );
    for r in rows {
        out.push_str(&format!(
            "{:<56} {:>9} {:>9} {:>9} {:>9} {:<4} {:<6} {}\n",
            r.check,
            f(r.paper),
            f(r.measured),
            f(r.target),
            f(r.aim),
            r.unit,
            if r.pass { "PASS" } else { "FAIL" },
            match r.aim_met {
                Some(true) => "met",
                Some(false) => "not met",
                None => "",
            }
        ));
    }
    out
}

/// The table as Markdown (for reports and README).
pub fn table_markdown(rows: &[CheckRow]) -> String {
    let f = |x: Option<f64>| x.map_or("—".to_string(), |v| format!("{v:.3}"));
    let mut out = String::from(
        "| check | paper | measured | target | aim | unit | pass | aim met | note |\n|---|---:|---:|---:|---:|---|---|---|---|\n",
    );
    for r in rows {
        out.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
            r.check.replace('|', "\\|"),
            f(r.paper),
            f(r.measured),
            f(r.target),
            f(r.aim),
            r.unit,
            if r.pass { "pass" } else { "FAIL" },
            match r.aim_met {
                Some(true) => "yes",
                Some(false) => "no",
                None => "",
            },
            r.note.replace('|', "\\|")
        ));
    }
    out
}
