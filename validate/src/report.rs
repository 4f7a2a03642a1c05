//! The files of a validation run: `report.json` (the [`Report`], stable
//! field names), `report.md` (a readable summary with plots),
//! `error_vs_vane.svg`, `error_hist.svg` and `overlay.png` (the first
//! exposure's identified trajectories).

use crate::error::Error;
use crate::plots::{error_vs_vane_svg, histogram_svg};
use crate::run::{Report, ValidationRun};
use crate::stats::ErrorStats;

/// Every file of a run, by name, as bytes.
pub fn report_files(name: &str, run: &ValidationRun) -> Result<Vec<(String, Vec<u8>)>, Error> {
    let r = &run.report;
    let mut files = vec![
        (
            "report.json".to_string(),
            serde_json::to_string_pretty(r)
                .map_err(|e| Error::Report(e.into()))?
                .into_bytes(),
        ),
        (
            "error_vs_vane.svg".to_string(),
            error_vs_vane_svg(&r.pairs)?.into_bytes(),
        ),
        (
            "error_hist.svg".to_string(),
            histogram_svg(&r.pairs)?.into_bytes(),
        ),
    ];
    let has_overlay = if let Some((image, m)) = &run.first {
        files.push((
            "overlay.png".to_string(),
            pipeline::report::overlay_png(image, m, &run.rig.lens())?,
        ));
        true
    } else {
        false
    };
    let mut md = markdown(name, r, has_overlay);
    if let Some(sp) = &run.spread {
        files.push((
            "spread_pattern.svg".to_string(),
            crate::plots::spread_pattern_svg(sp)?.into_bytes(),
        ));
        md.push_str(&spread_markdown(&sp.block));
    }
    files.push(("report.md".to_string(), md.into_bytes()));
    Ok(files)
}

fn row(name: &str, unit: &str, s: &ErrorStats) -> String {
    format!(
        "| {name} | {unit} | {} | {:.4} | {:.4} | {:.4} | {:.4} |\n",
        s.n, s.mean, s.std, s.rms, s.max_abs
    )
}

/// `report.md`.
pub fn markdown(name: &str, r: &Report, has_overlay: bool) -> String {
    let f = |x: Option<f64>| x.map_or("—".into(), |v| format!("{v:.3}"));
    let mut s = format!("# Validation report: {name}\n\n");
    s.push_str(&format!(
        "Scenario kind `{}`, {} exposure(s). Pipeline time {:.1} ms per image (mean).\n\n",
        r.kind, r.images, r.mean_pipeline_ms
    ));
    s.push_str("| detectable streaks | detected | detection rate | trajectories | matched | false detections | duplicates |\n|---:|---:|---:|---:|---:|---:|---:|\n");
    s.push_str(&format!(
        "| {} | {} | {:.1} % | {} | {} | {} | {} |\n\n",
        r.detectable,
        r.detected,
        100.0 * r.detection_rate,
        r.trajectories,
        r.matched,
        r.false_detections,
        r.duplicates
    ));
    s.push_str("Errors of the matched trajectories (measured − true):\n\n| quantity | unit | n | mean | std | RMS | largest |\n|---|---|---:|---:|---:|---:|---:|\n");
    let e = &r.errors;
    s.push_str(&row("θ_out", "deg", &e.theta_out_deg));
    s.push_str(&row("θ_vane", "deg", &e.theta_vane_deg));
    s.push_str(&row("Ω_out", "deg", &e.omega_out_deg));
    s.push_str(&row("speed", "%", &e.speed_pct));
    s.push_str(&row("speed", "m/s", &e.speed_m_s));
    s.push_str(&row("v_R", "%", &e.v_r_pct));
    s.push_str(&row("v_R", "m/s", &e.v_r_m_s));
    s.push_str(&row("v_T", "%", &e.v_t_pct));
    s.push_str(&row("v_T", "m/s", &e.v_t_m_s));
    s.push_str(&row("v_K", "m/s", &e.v_k_m_s));
    s.push_str(&format!(
        "\nMean speed of the matched granules: true {} m/s, measured {} m/s; over every trajectory found: {} m/s.\n\
         Mean Ω_out: true {}°, measured {}°.\n\n",
        f(r.mean_speed_true),
        f(r.mean_speed_measured),
        f(r.mean_speed_all_measured),
        f(r.mean_omega_out_true_deg),
        f(r.mean_omega_out_measured_deg)
    ));
    s.push_str("![errors against vane angle](error_vs_vane.svg)\n\n![θ_out error histogram](error_hist.svg)\n\n");
    if has_overlay {
        s.push_str("![identified trajectories on the first exposure](overlay.png)\n");
    }
    s
}

/// `report.md`'s spread section: both predictions against the trays.
pub fn spread_markdown(b: &crate::spread::SpreadBlock) -> String {
    let f = |x: Option<f64>, d: usize| x.map_or("—".into(), |v| format!("{v:.d$}"));
    let w = |x: Option<f64>| x.map_or("none".into(), |v| format!("{v} m"));
    let mut s = format!(
        "\n## Spread pattern\n\n{} disc(s); simulated trays from {} granules per disc (seed {}): working width {} racetrack, {} to and fro (CV ≤ {} %).\n\n",
        b.discs,
        b.trays.granules_per_disc,
        b.trays.seed,
        w(b.trays.working_width_m.racetrack),
        w(b.trays.working_width_m.to_and_fro),
        b.cv_limit_pct
    );
    s.push_str("| prediction | correlation | normalised RMS | max \\|ΔCV\\| racetrack (pts) | max \\|ΔCV\\| to and fro (pts) | working width racetrack | error |\n|---|---:|---:|---:|---:|---:|---:|\n");
    let mut row = |name: String, p: &crate::spread::PatternScore| {
        s.push_str(&format!(
            "| {name} | {} | {} | {} | {} | {} | {} |\n",
            f(p.correlation, 4),
            f(p.normalised_rms, 3),
            f(p.max_abs_dcv_pts.racetrack, 2),
            f(p.max_abs_dcv_pts.to_and_fro, 2),
            w(p.working_width_m.racetrack),
            f(p.working_width_err_m.racetrack, 1)
        ));
    };
    row(
        format!("from {} true outlet states", b.true_states),
        &b.from_true_states,
    );
    if let Some(p) = &b.from_images {
        row(format!("from the images ({} flow)", b.flow_estimator), p);
    }
    if let Some(p) = &b.from_detectable_streaks {
        row(
            format!(
                "from the {} detectable streaks, measured perfectly (the exposures' floor)",
                b.detectable_streaks
            ),
            p,
        );
    }
    if let Some(p) = &b.from_true_flow {
        row(
            "from the images' lines with the true angular flow (the flow estimator's share of the error)".into(),
            p,
        );
    }
    if let Some(e) = &b.from_images_error {
        s.push_str(&format!("\nNo prediction from the images: {e}\n"));
    }
    s.push_str(
        "\nWidths 12 to 36 m by 0.5 m. ![single pass: trays and predictions](spread_pattern.svg)\n",
    );
    s
}
