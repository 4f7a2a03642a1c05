//! How far the prediction from images can be trusted, from the exposures
//! themselves: a bootstrap over exposures (docs/model.md §16).
//!
//! A tray test predicted from a handful of exposures is mostly sampling:
//! on the paper's field case, sets of 8 exposures give a largest |ΔCV|
//! of 2–10 points even when every granule they hold is measured
//! perfectly (README "How many exposures"). No truth is at hand in a real
//! trial, so the spread of the prediction is estimated by the exposures'
//! own scatter: each replicate draws as many exposures as there are, with
//! replacement, and predicts the pattern from their lines and flow
//! exactly as the whole set is predicted ([`predict_from_flow`]). The
//! quantiles over the replicates, per working width, bound the CV; their
//! working widths bound the working width. They cover the sampling of the
//! exposures, not a bias of the estimator common to every exposure.
//!
//! Replicate `k` draws from its own ChaCha8 stream (seed `seed + k`), so
//! the result is the same whatever the threads.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use model::rig::Rig;
use pipeline::flow::FlowTable;
use spread::config::Resolved;
use spread::overlap::{CvPoint, Mode, cv_curve, working_width};
use spread::predict::MeasuredOutlet;
use spread::summary::CV_LIMIT_PCT;

use super::predict_from_flow;
use crate::error::Error;

/// Most replicates asked for (each is one prediction, about a second on
/// the paper's field case).
pub const MAX_REPLICATES: usize = 1000;

/// The lower and upper quantiles reported: a 90 % interval.
pub const LOW_QUANTILE: f64 = 0.05;
pub const HIGH_QUANTILE: f64 = 0.95;

/// The seed of the replicates' draws when none is given.
pub const DEFAULT_SEED: u64 = 0x5eed_b007;

/// One exposure as the prediction takes it: its lines and its flow.
#[derive(Debug, Clone)]
pub struct Exposure {
    pub lines: Vec<MeasuredOutlet>,
    pub flow: FlowTable,
}

/// A quantity's 5 %, 50 % and 95 % quantiles over the replicates where it
/// is defined, and how many those were.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Spread {
    pub p05: f64,
    pub p50: f64,
    pub p95: f64,
    pub replicates: usize,
}

/// One working width's CV over the replicates, both driving modes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CvSpread {
    pub working_width_m: f64,
    pub cv_racetrack_pct: Option<Spread>,
    pub cv_to_and_fro_pct: Option<Spread>,
}

/// The bootstrap's result.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Bootstrap {
    /// Replicates asked for, and those that gave no prediction (a draw
    /// whose exposures hold no line).
    pub replicates: usize,
    pub failed: usize,
    pub seed: u64,
    pub exposures: usize,
    pub cv: Vec<CvSpread>,
    /// The largest width with CV ≤ 15 %, per mode (replicates with no
    /// such width are left out of the quantiles).
    pub working_width_racetrack_m: Option<Spread>,
    pub working_width_to_and_fro_m: Option<Spread>,
}

/// The `q` quantile of ascending `sorted` (linear between order
/// statistics; `None` when empty).
pub fn quantile(sorted: &[f64], q: f64) -> Option<f64> {
    let n = sorted.len();
    if n == 0 {
        return None;
    }
    let x = q.clamp(0.0, 1.0) * (n - 1) as f64;
    let i = x.floor() as usize;
    let j = (i + 1).min(n - 1);
    Some(sorted[i] + (x - i as f64) * (sorted[j] - sorted[i]))
}

/// The [`Spread`] of the defined values.
pub fn spread_of(values: impl Iterator<Item = Option<f64>>) -> Option<Spread> {
    let mut v: Vec<f64> = values.flatten().filter(|x| x.is_finite()).collect();
    v.sort_by(f64::total_cmp);
    Some(Spread {
        p05: quantile(&v, LOW_QUANTILE)?,
        p50: quantile(&v, 0.5)?,
        p95: quantile(&v, HIGH_QUANTILE)?,
        replicates: v.len(),
    })
}

/// The indices replicate `k` draws: `n` exposures with replacement.
pub fn draw(n: usize, seed: u64, k: usize) -> Vec<usize> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed.wrapping_add(k as u64));
    (0..n).map(|_| rng.random_range(0..n)).collect()
}

/// Several exposures as one: their lines in order and their flow tables
/// combined ([`FlowTable::combine`]); `None` for none or different bins.
pub fn pooled<'a>(
    exposures: impl IntoIterator<Item = &'a Exposure>,
) -> Option<(Vec<MeasuredOutlet>, FlowTable)> {
    let exposures: Vec<&Exposure> = exposures.into_iter().collect();
    let tables: Vec<&FlowTable> = exposures.iter().map(|e| &e.flow).collect();
    let flow = FlowTable::combine(&tables)?;
    let lines = exposures
        .iter()
        .flat_map(|e| e.lines.iter().copied())
        .collect();
    Some((lines, flow))
}

/// One replicate's CV curve, or `None` when its draw predicts nothing.
fn replicate(
    exposures: &[Exposure],
    picks: &[usize],
    cfg: &Resolved,
    rig: &Rig,
) -> Result<Option<Vec<CvPoint>>, Error> {
    let Some((lines, flow)) = pooled(picks.iter().map(|&i| &exposures[i])) else {
        return Err(model::Error::invalid(
            "flow tables",
            "different bins",
            "one bin layout in every exposure",
        )
        .into());
    };
    match predict_from_flow(&lines, &flow, cfg, rig) {
        Ok(p) => Ok(Some(cv_curve(&p.prediction.total, &cfg.widths_m)?)),
        // No line or no flow in this draw: a replicate without a pattern.
        Err(_) => Ok(None),
    }
}

/// The bootstrap of `replicates` draws (1 to [`MAX_REPLICATES`]) over
/// `exposures` (at least 2); `progress` is called after each replicate.
pub fn bootstrap(
    exposures: &[Exposure],
    cfg: &Resolved,
    rig: &Rig,
    replicates: usize,
    seed: u64,
    progress: &(dyn Fn() + Sync),
) -> Result<Bootstrap, Error> {
    if !(1..=MAX_REPLICATES).contains(&replicates) {
        return Err(model::Error::invalid(
            "bootstrap",
            replicates,
            format!("1 to {MAX_REPLICATES} replicates"),
        )
        .into());
    }
    if exposures.len() < 2 {
        return Err(model::Error::invalid(
            "bootstrap",
            format!("{} exposure", exposures.len()),
            "at least 2 exposures to draw from",
        )
        .into());
    }
    let n = exposures.len();
    let curves: Vec<Option<Vec<CvPoint>>> = (0..replicates)
        .into_par_iter()
        .map(|k| {
            let r = replicate(exposures, &draw(n, seed, k), cfg, rig);
            progress();
            r
        })
        .collect::<Result<_, Error>>()?;
    let ok: Vec<&Vec<CvPoint>> = curves.iter().flatten().collect();
    let cv = cfg
        .widths_m
        .iter()
        .enumerate()
        .map(|(i, &w)| CvSpread {
            working_width_m: w,
            cv_racetrack_pct: spread_of(ok.iter().map(|c| c[i].cv_racetrack_pct)),
            cv_to_and_fro_pct: spread_of(ok.iter().map(|c| c[i].cv_to_and_fro_pct)),
        })
        .collect();
    let ww = |mode| spread_of(ok.iter().map(|c| working_width(c, mode, CV_LIMIT_PCT)));
    Ok(Bootstrap {
        replicates,
        failed: replicates - ok.len(),
        seed,
        exposures: n,
        cv,
        working_width_racetrack_m: ww(Mode::Racetrack),
        working_width_to_and_fro_m: ww(Mode::ToAndFro),
    })
}

/// `bootstrap.csv`: per working width, the CV's quantiles in both modes
/// (empty fields where no replicate defines it).
pub fn bootstrap_csv(b: &Bootstrap) -> String {
    let mut s = String::from(
        "working_width_m,cv_racetrack_p05_pct,cv_racetrack_p50_pct,cv_racetrack_p95_pct,\
         cv_to_and_fro_p05_pct,cv_to_and_fro_p50_pct,cv_to_and_fro_p95_pct\n",
    );
    let cell = |x: Option<Spread>| match x {
        Some(v) => format!("{:.4},{:.4},{:.4}", v.p05, v.p50, v.p95),
        None => ",,".to_string(),
    };
    for c in &b.cv {
        s += &format!(
            "{},{},{}\n",
            c.working_width_m,
            cell(c.cv_racetrack_pct),
            cell(c.cv_to_and_fro_pct)
        );
    }
    s
}

/// How the bootstrap's intervals hold the simulated trays' figures.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BootstrapScore {
    pub replicates: usize,
    pub failed: usize,
    /// Share of the widths (both modes counted) whose trays' CV lies in
    /// the replicates' 90 % interval.
    pub cv_coverage: f64,
    /// Median over the widths and modes of the interval's width, points.
    pub cv_interval_median_pts: f64,
    /// Whether the trays' working width lies in the replicates' 90 %
    /// interval, per mode (false where either is undefined).
    pub working_width_racetrack_covered: bool,
    pub working_width_to_and_fro_covered: bool,
    pub working_width_racetrack_m: Option<Spread>,
    pub working_width_to_and_fro_m: Option<Spread>,
    /// The intervals themselves, per width (the trays' CV is in the
    /// prediction's own `cv` list beside them).
    pub cv: Vec<CvSpread>,
}

/// The bootstrap `b` scored against the trays' CV curve `truth` (same
/// widths).
pub fn score(b: &Bootstrap, truth: &[CvPoint]) -> BootstrapScore {
    let (mut held, mut total, mut widths) = (0usize, 0usize, Vec::new());
    for (c, t) in b.cv.iter().zip(truth) {
        for (s, v) in [
            (c.cv_racetrack_pct, t.cv_racetrack_pct),
            (c.cv_to_and_fro_pct, t.cv_to_and_fro_pct),
        ] {
            if let (Some(s), Some(v)) = (s, v) {
                total += 1;
                held += usize::from(s.p05 <= v && v <= s.p95);
                widths.push(s.p95 - s.p05);
            }
        }
    }
    widths.sort_by(f64::total_cmp);
    let covered = |s: Option<Spread>, mode| match (s, working_width(truth, mode, CV_LIMIT_PCT)) {
        (Some(s), Some(w)) => s.p05 <= w && w <= s.p95,
        _ => false,
    };
    BootstrapScore {
        replicates: b.replicates,
        failed: b.failed,
        cv_coverage: if total > 0 {
            held as f64 / total as f64
        } else {
            0.0
        },
        cv_interval_median_pts: quantile(&widths, 0.5).unwrap_or(f64::NAN),
        working_width_racetrack_covered: covered(b.working_width_racetrack_m, Mode::Racetrack),
        working_width_to_and_fro_covered: covered(b.working_width_to_and_fro_m, Mode::ToAndFro),
        working_width_racetrack_m: b.working_width_racetrack_m,
        working_width_to_and_fro_m: b.working_width_to_and_fro_m,
        cv: b.cv.clone(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_interpolate_between_order_statistics() {
        let v = [1.0, 2.0, 3.0, 4.0, 5.0];
        assert_eq!(quantile(&v, 0.0), Some(1.0));
        assert_eq!(quantile(&v, 0.5), Some(3.0));
        assert_eq!(quantile(&v, 1.0), Some(5.0));
        // 0.05 · 4 = 0.2 of the way from 1 to 2; 0.95 · 4 = 3.8.
        assert!((quantile(&v, 0.05).unwrap() - 1.2).abs() < 1e-12);
        assert!((quantile(&v, 0.95).unwrap() - 4.8).abs() < 1e-12);
        assert_eq!(quantile(&[], 0.5), None);
        assert_eq!(quantile(&[7.0], 0.95), Some(7.0));
    }

    #[test]
    fn spread_leaves_out_undefined_values() {
        let s = spread_of([Some(2.0), None, Some(4.0), Some(f64::NAN)].into_iter()).unwrap();
        assert_eq!(s.replicates, 2);
        assert_eq!((s.p50, s.p05, s.p95), (3.0, 2.1, 3.9));
        assert_eq!(spread_of([None, None].into_iter()), None);
    }

    #[test]
    fn draws_are_seeded_in_range_and_with_replacement() {
        let a = draw(8, 42, 3);
        assert_eq!(a, draw(8, 42, 3));
        assert_ne!(a, draw(8, 42, 4));
        assert!(a.iter().all(|&i| i < 8));
        // Over many draws every index appears and some repeat within one.
        let many: Vec<Vec<usize>> = (0..200).map(|k| draw(8, 42, k)).collect();
        assert!((0..8).all(|i| many.iter().any(|d| d.contains(&i))));
        assert!(many.iter().any(|d| {
            let mut s = d.clone();
            s.sort();
            s.dedup();
            s.len() < 8
        }));
    }

    fn point(w: f64, r: Option<f64>, t: Option<f64>) -> CvPoint {
        CvPoint {
            working_width_m: w,
            cv_racetrack_pct: r,
            cv_to_and_fro_pct: t,
        }
    }

    fn spread(p05: f64, p95: f64) -> Option<Spread> {
        Some(Spread {
            p05,
            p50: 0.5 * (p05 + p95),
            p95,
            replicates: 10,
        })
    }

    #[test]
    fn score_counts_the_truths_inside_the_intervals() {
        let b = Bootstrap {
            replicates: 10,
            failed: 1,
            seed: 0,
            exposures: 4,
            cv: vec![
                CvSpread {
                    working_width_m: 12.0,
                    cv_racetrack_pct: spread(5.0, 9.0),
                    cv_to_and_fro_pct: spread(5.0, 7.0),
                },
                CvSpread {
                    working_width_m: 24.0,
                    cv_racetrack_pct: spread(10.0, 20.0),
                    cv_to_and_fro_pct: None,
                },
            ],
            working_width_racetrack_m: spread(23.0, 24.0),
            working_width_to_and_fro_m: spread(22.0, 22.5),
        };
        // Inside, outside (8 > 7), inside, and one width undefined.
        let truth = [
            point(12.0, Some(6.0), Some(8.0)),
            point(24.0, Some(14.0), Some(3.0)),
        ];
        let s = score(&b, &truth);
        assert!((s.cv_coverage - 2.0 / 3.0).abs() < 1e-12);
        // Widths 4, 2, 10: median 4.
        assert_eq!(s.cv_interval_median_pts, 4.0);
        // The trays' working width: 24 m racetrack (CV 14 ≤ 15), in
        // [23, 24]; 24 m to and fro (3 ≤ 15), outside [22, 22.5].
        assert!(s.working_width_racetrack_covered);
        assert!(!s.working_width_to_and_fro_covered);
        assert_eq!(s.failed, 1);
    }

    #[test]
    fn csv_has_a_row_per_width_and_empty_cells_where_undefined() {
        let b = Bootstrap {
            replicates: 2,
            failed: 0,
            seed: 0,
            exposures: 2,
            cv: vec![CvSpread {
                working_width_m: 12.5,
                cv_racetrack_pct: spread(1.0, 3.0),
                cv_to_and_fro_pct: None,
            }],
            working_width_racetrack_m: None,
            working_width_to_and_fro_m: None,
        };
        let csv = bootstrap_csv(&b);
        let rows: Vec<&str> = csv.lines().collect();
        assert_eq!(rows.len(), 2);
        assert_eq!(rows[0].split(',').count(), 7);
        assert_eq!(rows[1], "12.5,1.0000,2.0000,3.0000,,,");
    }
}
