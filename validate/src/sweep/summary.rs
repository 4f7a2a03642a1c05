//! The sweep's tables: the statistic columns of a case, `sweep.csv` (one row
//! per case, in case order) and, for two or more axes, heatmaps of the
//! errors over the first two.

use std::collections::BTreeMap;
use std::path::Path;

use model::io::write_atomic;

use super::store::CaseRecord;
use crate::error::Error;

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
    "strict_recall",
    "strict_precision",
    "strict_theta_out_bias_deg",
    "strict_theta_out_rms_deg",
    "strict_theta_out_p95_deg",
    "strict_theta_out_max_deg",
    "coverage",
];

/// The spread columns of a case whose scenario has `[field]` (racetrack
/// working widths from the trays, the images and the true outlet states;
/// the images' largest |ΔCV| of both modes and their correlation; the
/// same of the true states, and the largest |ΔCV| of the perfect
/// measurement of the detectable streaks, and of the measured lines with
/// the true angular flow);
/// `sweep.csv` carries them only when some case has them.
pub const SPREAD_COLUMNS: &[&str] = &[
    "working_width_trays_m",
    "working_width_images_m",
    "working_width_true_states_m",
    "spread_images_max_abs_dcv_pts",
    "spread_images_correlation",
    "spread_true_states_max_abs_dcv_pts",
    "spread_true_states_correlation",
    "spread_detectable_max_abs_dcv_pts",
    "spread_true_flow_max_abs_dcv_pts",
];

/// The spread columns of one case (none without a `spread` block).
fn spread_stats(r: &crate::run::Report, m: &mut BTreeMap<String, f64>) {
    let Some(b) = &r.spread else { return };
    let dcv = crate::spread::PatternScore::max_abs_dcv_both_pts;
    let img = b.from_images.as_ref();
    let t = &b.from_true_states;
    for (k, v) in [
        ("working_width_trays_m", b.trays.working_width_m.racetrack),
        (
            "working_width_images_m",
            img.and_then(|p| p.working_width_m.racetrack),
        ),
        ("working_width_true_states_m", t.working_width_m.racetrack),
        ("spread_images_max_abs_dcv_pts", img.and_then(dcv)),
        ("spread_images_correlation", img.and_then(|p| p.correlation)),
        ("spread_true_states_max_abs_dcv_pts", dcv(t)),
        ("spread_true_states_correlation", t.correlation),
        (
            "spread_detectable_max_abs_dcv_pts",
            b.from_detectable_streaks.as_ref().and_then(dcv),
        ),
        (
            "spread_true_flow_max_abs_dcv_pts",
            b.from_true_flow.as_ref().and_then(dcv),
        ),
    ] {
        if let Some(v) = v.filter(|v| v.is_finite()) {
            m.insert(k.to_string(), v);
        }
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
        ("strict_recall", r.strict.strict_recall),
        ("strict_precision", r.strict.strict_precision),
        ("strict_theta_out_bias_deg", r.strict.theta_out_bias_deg),
        ("strict_theta_out_rms_deg", r.strict.theta_out_rms_deg),
        ("strict_theta_out_p95_deg", r.strict.theta_out_p95_deg),
        ("strict_theta_out_max_deg", r.strict.theta_out_max_deg),
        ("coverage", r.strict.coverage),
    ] {
        // Cases without a matched trajectory have no error statistics: leave
        // those cells empty rather than print a misleading zero.
        let empty = (r.matched == 0 && k.contains("_err_"))
            || (r.strict.matched == 0 && k.starts_with("strict_theta_out"));
        if !empty && v.is_finite() {
            m.insert(k.to_string(), v);
        }
    }
    spread_stats(r, &mut m);
    m
}

/// The columns of `sweep.csv`: [`STAT_COLUMNS`], and [`SPREAD_COLUMNS`]
/// when some record has them (so sweeps without `[field]` keep their
/// columns).
fn columns(records: &[CaseRecord]) -> Vec<&'static str> {
    let spread = records.iter().any(|r| {
        r.stats
            .as_ref()
            .is_some_and(|s| SPREAD_COLUMNS.iter().any(|c| s.contains_key(*c)))
    });
    let mut c = STAT_COLUMNS.to_vec();
    if spread {
        c.extend_from_slice(SPREAD_COLUMNS);
    }
    c
}

/// `sweep.csv`: one row per case, inputs then statistics, in case order.
pub fn csv_text(axes: &[String], records: &[CaseRecord]) -> String {
    let mut recs: Vec<&CaseRecord> = records.iter().collect();
    recs.sort_by_key(|r| r.case.index);
    let mut s = String::from("case,seed");
    for a in axes {
        s.push(',');
        s.push_str(a);
    }
    let cols = columns(records);
    for c in &cols {
        s.push(',');
        s.push_str(c);
    }
    s.push_str(",elapsed_s,status,error\n");
    for r in recs {
        s.push_str(&format!("{},{}", r.case.index, r.case.seed));
        for (_, v) in &r.case.values {
            s.push_str(&format!(",{v}"));
        }
        for c in &cols {
            match r.stats.as_ref().and_then(|st| st.get(*c)) {
                Some(v) => s.push_str(&format!(",{v}")),
                None => s.push(','),
            }
        }
        let status = if r.error.is_some() { "error" } else { "ok" };
        // The message is one quoted field: no quotes or line breaks inside.
        let err = r
            .error
            .as_deref()
            .unwrap_or("")
            .replace(['"', '\n', '\r'], " ");
        s.push_str(&format!(",{:.3},{status},\"{err}\"\n", r.elapsed_s));
    }
    s
}

/// The distinct values of axis `k` over the records, ascending.
fn axis_values(records: &[CaseRecord], k: usize) -> Vec<f64> {
    let mut v: Vec<f64> = records.iter().map(|r| r.case.values[k].1).collect();
    v.sort_by(f64::total_cmp);
    v.dedup();
    v
}

/// Column `col` on the grid `xs` × `ys` of the first two axes: each cell the
/// mean over the cases there (other axes averaged), `None` where no case of
/// the cell has the column.
fn heatmap_cells(
    records: &[CaseRecord],
    col: &str,
    xs: &[f64],
    ys: &[f64],
) -> Vec<Vec<Option<f64>>> {
    xs.iter()
        .map(|x| {
            ys.iter()
                .map(|y| {
                    let cell: Vec<f64> = records
                        .iter()
                        .filter(|r| r.case.values[0].1 == *x && r.case.values[1].1 == *y)
                        .filter_map(|r| r.stats.as_ref().and_then(|s| s.get(col)).copied())
                        .collect();
                    model::stats::mean(&cell)
                })
                .collect()
        })
        .collect()
}

/// Writes `sweep.csv` and, for a grid of two or more axes, heatmaps of the
/// θ_out and speed errors and of the strict recall over the first two
/// (`heatmap_theta_out.svg`, `heatmap_speed.svg`,
/// `heatmap_strict_recall.svg`; other axes averaged).
pub fn write_summary(dir: &Path, axes: &[String], records: &[CaseRecord]) -> Result<(), Error> {
    write_atomic(&dir.join("sweep.csv"), csv_text(axes, records).as_bytes())?;
    if axes.len() < 2 {
        return Ok(());
    }
    let xs = axis_values(records, 0);
    let ys = axis_values(records, 1);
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
        (
            "heatmap_strict_recall.svg",
            "strict_recall",
            "strict recall (within 0.15° θ_out)",
        ),
    ] {
        let values = heatmap_cells(records, col, &xs, &ys);
        let svg = crate::plots::heatmap_svg(title, &axes[0], &axes[1], &xs, &ys, &values)?;
        write_atomic(&dir.join(file), svg.as_bytes())?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sweep::grid::Case;

    fn record(index: usize, values: [f64; 2], rms: Option<f64>, error: Option<&str>) -> CaseRecord {
        CaseRecord {
            case: Case {
                index,
                values: vec![("a".into(), values[0]), ("b".into(), values[1])],
                seed: 100 + index as u64,
            },
            stats: rms.map(|v| BTreeMap::from([("theta_out_err_rms_deg".to_string(), v)])),
            error: error.map(str::to_string),
            elapsed_s: 1.23456,
        }
    }

    #[test]
    fn csv_rows_are_in_case_order_with_empty_missing_cells() {
        let recs = [
            record(1, [1.0, 2.5], None, Some("bad \"x\"\nvalue")),
            record(0, [1.0, 2.0], Some(0.25), None),
        ];
        let text = csv_text(&["a".into(), "b".into()], &recs);
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), 3);
        assert!(lines[0].starts_with("case,seed,a,b,images,"));
        assert!(lines[0].ends_with(",mean_speed_measured,strict_recall,strict_precision,strict_theta_out_bias_deg,strict_theta_out_rms_deg,strict_theta_out_p95_deg,strict_theta_out_max_deg,coverage,elapsed_s,status,error"));
        // 24 statistic columns, of which only the RMS θ_out (the eighth) is set.
        let stats = ",,,,,,,,0.25,,,,,,,,,,,,,,,,";
        assert_eq!(lines[1], format!("0,100,1,2{stats},1.235,ok,\"\""));
        let empty = ",".repeat(STAT_COLUMNS.len());
        assert_eq!(
            lines[2],
            format!("1,101,1,2.5{empty},1.235,error,\"bad  x  value\"")
        );
    }

    #[test]
    fn heatmap_cells_average_over_other_cases() {
        let recs = [
            record(0, [1.0, 2.0], Some(1.0), None),
            record(1, [1.0, 2.0], Some(3.0), None),
            record(2, [1.0, 3.0], None, Some("failed")),
            record(3, [4.0, 2.0], Some(0.5), None),
        ];
        let xs = axis_values(&recs, 0);
        let ys = axis_values(&recs, 1);
        assert_eq!(xs, vec![1.0, 4.0]);
        assert_eq!(ys, vec![2.0, 3.0]);
        let cells = heatmap_cells(&recs, "theta_out_err_rms_deg", &xs, &ys);
        assert_eq!(cells, vec![vec![Some(2.0), None], vec![Some(0.5), None]]);
    }
}
