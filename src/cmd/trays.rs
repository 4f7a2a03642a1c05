//! `spreadcam trays SCENARIO --out DIR [--granules N | --mass-kg M] [--seed S]`:
//! the simulated tray test, the ground truth of a spread pattern
//! (docs/model.md §14). It throws N granules per disc through the sim's
//! own physics (feed, vane slide, outlet, flight to the ground:
//! `sim::field::throw`) and collects them in the scenario's transverse row
//! of trays (`spread::trays`, weighted by each granule's mass, scaled to the
//! scenario's mass flow per disc and forward speed), then overlaps the
//! pattern (`spread::overlap`). Writes, as one whole set:
//! - `trays.csv`: `tray, y_center_m, mass_g, rate_kg_per_ha` of the single
//!   pass (all discs), `mass_g` being what a tray holds for the pass;
//! - `trays.json`: the counts, recovery, CV against working width (12 to
//!   36 m), the working widths and admissible intervals, each disc's fan.
//!
//! Without `[field]` the layout is `model::field::Field::default()`, and
//! the command says so; without `[trays]`, `TraysConfig::default()`.

use std::fmt::Write as _;
use std::path::Path;
use std::process::ExitCode;

use anyhow::{Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use model::field::{Disc, Field};
use serde::Serialize;
use sim::field::{Throw, throw};
use sim::scenario::Scenario;
use sim::scenario::field::{MAX_TRAY_GRANULES, TraysConfig, check_granules};
use spread::fan::Fan;
use spread::overlap::{self, CvPoint, Mode};
use spread::trays::{Pattern, TrayRow};

use crate::outset::OutputSet;

/// EN 13739: the largest CV of an admissible working width, %.
const CV_LIMIT_PCT: f64 = 15.0;
/// The working widths evaluated, m: every multiple of the tray size from
/// 12 to 36 m, at least 0.5 m apart.
const WIDTHS_M: (f64, f64, f64) = (12.0, 36.0, 0.5);

/// The command line of `trays`.
pub struct Args<'a> {
    pub scenario: &'a Path,
    pub out: &'a Path,
    pub granules: Option<usize>,
    pub mass_kg: Option<f64>,
    pub seed: Option<u64>,
}

pub fn run(a: &Args) -> Result<ExitCode> {
    let s = Scenario::load(a.scenario)?;
    let field = s.field.unwrap_or_else(|| {
        eprintln!(
            "note: {} has no [field]; using the default field (disc height 0.8 m, 3.33 m/s, heading 90°, one disc)",
            a.scenario.display()
        );
        Field::default()
    });
    let trays = s.trays.unwrap_or_default();
    let count = granule_count(&s, &trays, a.granules, a.mass_kg)?;
    let seed = a.seed.unwrap_or(s.seed);
    let mut set = OutputSet::begin(a.out, "trays")?;
    let bar = ProgressBar::new(count as u64).with_style(
        ProgressStyle::with_template("{msg} [{bar:30}] {pos}/{len} granules, ETA {eta}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar.set_message("throwing");
    let thrown = throw(&s, &field, count, seed, &|done| {
        bar.set_position(done as u64)
    })?;
    bar.finish_and_clear();
    let test = TrayTest::new(&s, &trays, &thrown)?;
    set.write("trays.csv", test.csv().as_bytes())?;
    let report = test.report(a.scenario.display().to_string(), seed, s.field.is_none());
    let json = serde_json::to_vec_pretty(&report).context("serialising trays.json")?;
    set.write("trays.json", &json)?;
    set.commit()?;
    let ww = |w: Option<f64>| w.map_or("none".into(), |w| format!("{w} m"));
    println!(
        "{}: {} granules per disc, recovery {:.2} %, working width {} racetrack, {} to and fro",
        a.out.join("trays.json").display(),
        count,
        report.recovery_pct,
        ww(report.working_width_m.racetrack),
        ww(report.working_width_m.to_and_fro),
    );
    Ok(ExitCode::SUCCESS)
}

/// N from `--granules`, `--mass-kg` (the mass thrown per disc, over the
/// material's mean granule mass) or `[trays] granules`.
fn granule_count(
    s: &Scenario,
    trays: &TraysConfig,
    granules: Option<usize>,
    mass_kg: Option<f64>,
) -> Result<usize> {
    if let Some(n) = granules {
        check_granules("--granules", n)?;
        return Ok(n);
    }
    if let Some(m) = mass_kg {
        let mean = s.granules.resolve().mean_mass_kg();
        let max = MAX_TRAY_GRANULES as f64 * mean;
        if !(m.is_finite() && m > 0.0 && (m / mean).ceil() <= MAX_TRAY_GRANULES as f64) {
            return Err(model::Error::invalid(
                "--mass-kg",
                m,
                format!("(0, {max:.3}] ({MAX_TRAY_GRANULES} granules of {mean:.3e} kg)"),
            )
            .into());
        }
        return Ok((m / mean).ceil() as usize);
    }
    Ok(trays.granules)
}

/// The binned throw: each disc's single pass, their sum, and the masses.
struct TrayTest {
    field: Field,
    trays: TraysConfig,
    mass_flow_kg_per_s: f64,
    granules: usize,
    stuck: usize,
    per_disc: Vec<(Disc, Pattern, DiscReport)>,
    total: Pattern,
    mass_thrown_kg: f64,
    mass_on_row_kg: f64,
}

/// One disc's line of `trays.json`.
#[derive(Debug, Clone, Serialize)]
struct DiscReport {
    disc: Disc,
    /// Granules that reached the ground (within the flight-time limit).
    landed: usize,
    /// ... and fell on the row.
    landed_on_row: usize,
    /// Mass-weighted centroid and sd of the landing `y`, m.
    fan: Option<Fan>,
}

impl TrayTest {
    fn new(s: &Scenario, trays: &TraysConfig, t: &Throw) -> Result<TrayTest> {
        let row = TrayRow::new(trays.size_m, trays.span_m)?;
        let flow = s.feed.mass_flow_kg_per_s;
        let mut per_disc = Vec::new();
        let (mut thrown, mut on_row) = (0.0, 0.0);
        for &disc in t.field.disc_list() {
            let mine = || t.landed.iter().filter(move |l| l.disc == disc);
            // A granule still in the air after the limit lands nowhere: its
            // mass counts as thrown, off the row (the binning is validate's,
            // so the spread validation's trays are these).
            let y = |l: &sim::field::Landed| l.landing_m.map_or(f64::INFINITY, |p| p[1]);
            let pattern = validate::spread::disc_pattern(row, t, disc, flow);
            let on: Vec<_> = mine().filter(|l| row.tray_of(y(l)).is_some()).collect();
            thrown += mine().map(|l| l.mass_kg).sum::<f64>();
            on_row += on.iter().map(|l| l.mass_kg).sum::<f64>();
            let landed: Vec<(f64, f64)> = mine()
                .filter_map(|l| l.landing_m.map(|p| (p[1], l.mass_kg)))
                .collect();
            let report = DiscReport {
                disc,
                landed: landed.len(),
                landed_on_row: on.len(),
                fan: Fan::of(landed),
            };
            per_disc.push((disc, pattern, report));
        }
        let total = per_disc
            .iter()
            .map(|d| d.1.clone())
            .reduce(|a, b| a.plus(&b))
            .context("a field has at least one disc")?;
        Ok(TrayTest {
            field: t.field,
            trays: *trays,
            mass_flow_kg_per_s: flow,
            granules: t.drops,
            stuck: t.stuck,
            per_disc,
            total,
            mass_thrown_kg: thrown,
            mass_on_row_kg: on_row,
        })
    }

    /// `trays.csv`: the single pass of all discs.
    fn csv(&self) -> String {
        let row = self.total.row;
        let area = row.size_m * row.size_m;
        let mut out = String::from("tray,y_center_m,mass_g,rate_kg_per_ha\n");
        for (k, rate) in self.total.rate_kg_per_m2.iter().enumerate() {
            let _ = writeln!(
                out,
                "{k},{:.3},{:.6},{:.4}",
                row.center_m(k),
                rate * area * 1e3,
                rate * 1e4
            );
        }
        out
    }

    /// The working widths evaluated (see [`WIDTHS_M`]).
    fn widths(&self) -> Vec<f64> {
        let size = self.total.row.size_m;
        let every = (WIDTHS_M.2 / size - 1e-9).ceil().max(1.0) as usize;
        let first = (WIDTHS_M.0 / size - 1e-9).ceil() as usize;
        let last = (WIDTHS_M.1 / size + 1e-9).floor() as usize;
        (first..=last)
            .step_by(every)
            .map(|n| n as f64 * size)
            .collect()
    }

    fn report(&self, scenario: String, seed: u64, field_defaulted: bool) -> TraysReport {
        let cv = overlap::cv_curve(&self.total, &self.widths()).unwrap_or_default();
        let working = ByMode::of(|m| overlap::working_width(&cv, m, CV_LIMIT_PCT));
        let discs = self.per_disc.len() as f64;
        let speed = self.field.forward_speed_m_s;
        let mean_at = |w: Option<f64>| {
            let a = overlap::overlapped(&self.total, w?, Mode::Racetrack).ok()?;
            Some(model::stats::mean(&a)? * 1e4)
        };
        TraysReport {
            scenario,
            seed,
            field: self.field,
            field_defaulted,
            trays: TraysLine {
                size_m: self.trays.size_m,
                span_m: self.trays.span_m,
                count: self.total.row.count,
            },
            mass_flow_kg_per_s_per_disc: self.mass_flow_kg_per_s,
            granules_per_disc: self.granules,
            stuck_per_disc: self.stuck,
            landed_on_row: self.per_disc.iter().map(|d| d.2.landed_on_row).sum(),
            mass_thrown_kg: self.mass_thrown_kg,
            mass_on_row_kg: self.mass_on_row_kg,
            recovery_pct: 100.0 * self.mass_on_row_kg / self.mass_thrown_kg,
            mean_rate_kg_per_ha: mean_at(working.racetrack),
            expected_rate_kg_per_ha: working
                .racetrack
                .map(|w| discs * self.mass_flow_kg_per_s / (speed * w) * 1e4),
            cv_limit_pct: CV_LIMIT_PCT,
            admissible_intervals_m: ByMode::of(|m| {
                overlap::admissible_intervals(&cv, m, CV_LIMIT_PCT)
            }),
            working_width_m: working,
            cv,
            discs: self.per_disc.iter().map(|d| d.2.clone()).collect(),
        }
    }
}

/// A figure for each driving mode.
#[derive(Debug, Clone, Serialize)]
struct ByMode<T> {
    racetrack: T,
    to_and_fro: T,
}

impl<T> ByMode<T> {
    fn of(f: impl Fn(Mode) -> T) -> Self {
        ByMode {
            racetrack: f(Mode::Racetrack),
            to_and_fro: f(Mode::ToAndFro),
        }
    }
}

#[derive(Debug, Clone, Serialize)]
struct TraysLine {
    size_m: f64,
    span_m: f64,
    count: usize,
}

/// `trays.json`.
#[derive(Debug, Clone, Serialize)]
struct TraysReport {
    scenario: String,
    seed: u64,
    field: Field,
    /// True when the scenario has no `[field]` (the default was used).
    field_defaulted: bool,
    trays: TraysLine,
    mass_flow_kg_per_s_per_disc: f64,
    granules_per_disc: usize,
    stuck_per_disc: usize,
    landed_on_row: usize,
    mass_thrown_kg: f64,
    mass_on_row_kg: f64,
    /// Mass on the row / mass thrown, %.
    recovery_pct: f64,
    /// Mean of the racetrack overlap at its working width, kg/ha ...
    mean_rate_kg_per_ha: Option<f64>,
    /// ... and what the flow implies there, ṁ_total / (v W).
    expected_rate_kg_per_ha: Option<f64>,
    cv_limit_pct: f64,
    working_width_m: ByMode<Option<f64>>,
    admissible_intervals_m: ByMode<Vec<[f64; 2]>>,
    cv: Vec<CvPoint>,
    discs: Vec<DiscReport>,
}

#[cfg(test)]
mod tests {
    use super::*;

    const SMALL: &str = r#"
seed = 4
[disc]
speed_rpm = 500.0
sense = "ccw"
cone_angle_deg = 10.7
vane_count = 4
vane_radius_m = 0.391
inner_radius_m = 0.20
vane_offset_m = -0.024
[granules]
material = "kcl"
[feed]
radius_min_m = 0.32
radius_max_m = 0.37
sector_start_deg = 120.0
sector_width_deg = 90.0
mass_flow_kg_per_s = 0.8
[field]
discs = 2
disc_spacing_m = 1.0
forward_speed_m_s = 3.0
[trays]
span_m = 30.0
"#;

    fn test_of(text: &str, n: usize) -> TrayTest {
        let s = Scenario::from_toml_str(text).unwrap();
        let t = throw(&s, &s.field.unwrap(), n, 1, &|_| {}).unwrap();
        TrayTest::new(&s, &s.trays.unwrap(), &t).unwrap()
    }

    #[test]
    fn rates_conserve_the_mass_flow_when_all_land_on_the_row() {
        // 500 rpm throws about 12 m: every granule lands within ±30 m, and
        // the row holds ṁ per disc × 2 discs / v per metre of travel.
        let t = test_of(SMALL, 3000);
        assert_eq!(t.mass_on_row_kg, t.mass_thrown_kg);
        let want = 2.0 * 0.8 / 3.0;
        let got = t.total.mass_per_metre_kg();
        assert!((got - want).abs() <= 1e-9 * want, "{got} vs {want}");
        let r = t.report("s".into(), 1, false);
        assert!((r.recovery_pct - 100.0).abs() < 1e-12);
        assert_eq!(r.landed_on_row, 2 * (3000 - r.stuck_per_disc));
        // The overlapped mean is the flow over the width (mass conservation).
        if let (Some(m), Some(e)) = (r.mean_rate_kg_per_ha, r.expected_rate_kg_per_ha) {
            assert!((m - e).abs() <= 1e-9 * e, "{m} vs {e}");
        }
        // mass_g is rate × tray area: the csv's masses sum to the mass per
        // metre × tray size.
        let csv = t.csv();
        let sum_g: f64 = csv
            .lines()
            .skip(1)
            .map(|l| l.split(',').nth(2).unwrap().parse::<f64>().unwrap())
            .sum();
        assert!((sum_g - want * 0.5 * 1e3).abs() < 1e-3, "{sum_g}");
    }

    #[test]
    fn the_twin_mirrors_the_pattern_without_wind() {
        let t = test_of(SMALL, 2000);
        let (m, w) = (&t.per_disc[0], &t.per_disc[1]);
        assert_eq!((m.0, w.0), (Disc::Measured, Disc::Twin));
        let mirrored = m.1.mirrored();
        for (a, b) in mirrored.rate_kg_per_m2.iter().zip(&w.1.rate_kg_per_m2) {
            assert!((a - b).abs() <= 1e-12 * a.abs().max(1e-300), "{a} vs {b}");
        }
        let (fm, fw) = (m.2.fan.unwrap(), w.2.fan.unwrap());
        assert!((fm.centroid_m + fw.centroid_m).abs() < 1e-9);
        assert!((fm.width_m - fw.width_m).abs() < 1e-9);
        // The sum of a pattern and its mirror is symmetric.
        let sym = t.total.mirrored();
        for (a, b) in sym.rate_kg_per_m2.iter().zip(&t.total.rate_kg_per_m2) {
            assert!((a - b).abs() <= 1e-12 * a.abs().max(1e-300));
        }
    }

    #[test]
    fn widths_are_whole_trays_from_12_to_36() {
        let t = test_of(SMALL, 10);
        let w = t.widths();
        assert_eq!(w.len(), 49);
        assert_eq!((w[0], w[1], w[48]), (12.0, 12.5, 36.0));
        let coarse = test_of(
            &SMALL.replace("span_m = 30.0", "size_m = 0.75\nspan_m = 30.0"),
            10,
        );
        let w = coarse.widths();
        assert_eq!((w[0], w[1], *w.last().unwrap()), (12.0, 12.75, 36.0));
    }

    #[test]
    fn granule_counts_from_the_command_line() {
        let s = Scenario::from_toml_str(SMALL).unwrap();
        let t = s.trays.unwrap();
        assert_eq!(granule_count(&s, &t, None, None).unwrap(), 200_000);
        assert_eq!(granule_count(&s, &t, Some(7), None).unwrap(), 7);
        // KCl: 1990 kg/m³ × π/6 × (d³ + 3 d sd²), d = 3 mm, sd = 0.6 mm.
        let mean = 1990.0 * std::f64::consts::PI / 6.0 * (27e-9 + 3.0 * 3e-3 * 0.36e-6);
        let n = granule_count(&s, &t, None, Some(1.0)).unwrap();
        assert_eq!(n, (1.0 / mean).ceil() as usize);
        for bad in [0.0, -1.0, f64::NAN, 1e6] {
            let e = granule_count(&s, &t, None, Some(bad)).unwrap_err();
            assert!(e.to_string().contains("--mass-kg"), "{e}");
        }
        let e = granule_count(&s, &t, Some(0), None).unwrap_err();
        assert!(e.to_string().contains("--granules"), "{e}");
    }
}
