//! SVG plots of validation results: errors against vane angle, error
//! histograms, and sweep heatmaps. SVG keeps the build free of font and
//! system libraries; any browser or Markdown viewer shows it.

use plotters::prelude::*;

use crate::error::Error;
use crate::run::PairError;

fn plot_err(e: impl std::fmt::Display) -> Error {
    Error::Plot(e.to_string())
}

/// θ_out error (deg) and speed error (%) against the true vane angle.
pub fn error_vs_vane_svg(pairs: &[PairError]) -> Result<String, Error> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (900, 600)).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err)?;
        let (top, bottom) = root.split_vertically(300);
        let xs: Vec<f64> = pairs.iter().map(|p| p.theta_vane_true_deg).collect();
        let (x0, x1) = bounds(&xs, 0.0, 360.0);
        for (area, label, values) in [
            (
                top,
                "θ_out error (deg)",
                pairs
                    .iter()
                    .map(|p| (p.theta_vane_true_deg, p.theta_out_err_deg))
                    .collect::<Vec<_>>(),
            ),
            (
                bottom,
                "speed error (%)",
                pairs
                    .iter()
                    .filter_map(|p| p.speed_err_pct.map(|e| (p.theta_vane_true_deg, e)))
                    .collect::<Vec<_>>(),
            ),
        ] {
            let ys: Vec<f64> = values.iter().map(|v| v.1).collect();
            let m = ys.iter().fold(0.05_f64, |m, y| m.max(y.abs())) * 1.1;
            let mut chart = ChartBuilder::on(&area)
                .margin(10)
                .x_label_area_size(35)
                .y_label_area_size(60)
                .build_cartesian_2d(x0..x1, -m..m)
                .map_err(plot_err)?;
            chart
                .configure_mesh()
                .x_desc("vane angle θ_vane (deg)")
                .y_desc(label)
                .draw()
                .map_err(plot_err)?;
            chart
                .draw_series(
                    values
                        .iter()
                        .map(|&(x, y)| Circle::new((x, y), 3, BLUE.filled())),
                )
                .map_err(plot_err)?;
            chart
                .draw_series(LineSeries::new([(x0, 0.0), (x1, 0.0)], BLACK))
                .map_err(plot_err)?;
        }
        root.present().map_err(plot_err)?;
    }
    Ok(svg)
}

/// Histogram of θ_out errors (deg).
pub fn histogram_svg(pairs: &[PairError]) -> Result<String, Error> {
    let errs: Vec<f64> = pairs.iter().map(|p| p.theta_out_err_deg).collect();
    let m = errs.iter().fold(0.05_f64, |m, e| m.max(e.abs())) * 1.05;
    let bins = 30usize;
    let w = 2.0 * m / bins as f64;
    let mut counts = vec![0usize; bins];
    for e in &errs {
        let k = (((e + m) / w).floor() as isize).clamp(0, bins as isize - 1) as usize;
        counts[k] += 1;
    }
    let top = counts.iter().copied().max().unwrap_or(1).max(1) as f64 * 1.1;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (700, 400)).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err)?;
        let mut chart = ChartBuilder::on(&root)
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(50)
            .build_cartesian_2d(-m..m, 0.0..top)
            .map_err(plot_err)?;
        chart
            .configure_mesh()
            .x_desc("θ_out error (deg)")
            .y_desc("trajectories")
            .draw()
            .map_err(plot_err)?;
        chart
            .draw_series(counts.iter().enumerate().map(|(k, &c)| {
                let x = -m + k as f64 * w;
                Rectangle::new([(x, 0.0), (x + w, c as f64)], BLUE.mix(0.6).filled())
            }))
            .map_err(plot_err)?;
        root.present().map_err(plot_err)?;
    }
    Ok(svg)
}

/// A heatmap of `values[i][j]` over `xs[i]` × `ys[j]`; `None` cells (failed
/// cases) are drawn grey. Each cell is labelled with its value.
pub fn heatmap_svg(
    title: &str,
    x_label: &str,
    y_label: &str,
    xs: &[f64],
    ys: &[f64],
    values: &[Vec<Option<f64>>],
) -> Result<String, Error> {
    let finite: Vec<f64> = values
        .iter()
        .flatten()
        .flatten()
        .copied()
        .filter(|v| v.is_finite())
        .collect();
    let lo = finite.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = finite.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let span = if hi > lo { hi - lo } else { 1.0 };
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (760, 600)).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err)?;
        let nx = xs.len();
        let ny = ys.len();
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 20))
            .margin(15)
            .x_label_area_size(40)
            .y_label_area_size(80)
            .build_cartesian_2d(-0.5..nx as f64 - 0.5, -0.5..ny as f64 - 0.5)
            .map_err(plot_err)?;
        let xl: Vec<String> = xs.iter().map(|x| format!("{x}")).collect();
        let yl: Vec<String> = ys.iter().map(|y| format!("{y}")).collect();
        chart
            .configure_mesh()
            .disable_mesh()
            .x_labels(nx)
            .y_labels(ny)
            .x_label_formatter(&|v| label_at(&xl, *v))
            .y_label_formatter(&|v| label_at(&yl, *v))
            .x_desc(x_label)
            .y_desc(y_label)
            .draw()
            .map_err(plot_err)?;
        for (i, row) in values.iter().enumerate() {
            for (j, v) in row.iter().enumerate() {
                let color = match v {
                    Some(v) if v.is_finite() => {
                        let t = ((v - lo) / span).clamp(0.0, 1.0);
                        RGBColor(
                            (40.0 + 215.0 * t) as u8,
                            (80.0 + 100.0 * (1.0 - t)) as u8,
                            (230.0 * (1.0 - t)) as u8,
                        )
                    }
                    _ => RGBColor(190, 190, 190),
                };
                let (x, y) = (i as f64, j as f64);
                chart
                    .draw_series(std::iter::once(Rectangle::new(
                        [(x - 0.5, y - 0.5), (x + 0.5, y + 0.5)],
                        color.filled(),
                    )))
                    .map_err(plot_err)?;
                let label = v.map_or("failed".to_string(), |v| format!("{v:.3}"));
                chart
                    .draw_series(std::iter::once(Text::new(
                        label,
                        (x - 0.2, y + 0.05),
                        ("sans-serif", 14),
                    )))
                    .map_err(plot_err)?;
            }
        }
        root.present().map_err(plot_err)?;
    }
    Ok(svg)
}

/// The label of the cell whose centre is at `v` (cells are centred on the
/// integers), or nothing between cells.
fn label_at(labels: &[String], v: f64) -> String {
    let k = v.round();
    if (v - k).abs() < 1e-6 && k >= 0.0 && (k as usize) < labels.len() {
        labels[k as usize].clone()
    } else {
        String::new()
    }
}

fn bounds(xs: &[f64], lo: f64, hi: f64) -> (f64, f64) {
    if xs.is_empty() {
        return (lo, hi);
    }
    let a = xs.iter().copied().fold(f64::INFINITY, f64::min);
    let b = xs.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if b - a < 1.0 {
        (a - 1.0, b + 1.0)
    } else {
        (a - 2.0, b + 2.0)
    }
}

/// `spread_pattern.svg`: the simulated trays' single pass (bars) against
/// the predictions from the true outlet states and from the images
/// (lines), kg/ha over the row.
pub fn spread_pattern_svg(run: &crate::spread::SpreadRun) -> Result<String, Error> {
    let t = &run.truth;
    let ha = |r: f64| r * 1e4;
    let mut series: Vec<(&str, &spread::trays::Pattern, RGBColor)> = vec![(
        "from true outlet states",
        &run.from_true_states,
        RGBColor(30, 140, 60),
    )];
    if let Some(p) = &run.from_images {
        series.push(("from the images", p, RGBColor(200, 40, 40)));
    }
    let peak = std::iter::once(t)
        .chain(series.iter().map(|s| s.1))
        .flat_map(|p| p.rate_kg_per_m2.iter())
        .fold(1e-12_f64, |m, r| m.max(ha(*r)))
        * 1.1;
    let half = t.row.half_length_m();
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (1000, 450)).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(
                "single pass: simulated trays and predictions",
                ("sans-serif", 18),
            )
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(60)
            .build_cartesian_2d(-half..half, 0.0..peak)
            .map_err(plot_err)?;
        chart
            .configure_mesh()
            .x_desc("across the driving direction y (m, left positive)")
            .y_desc("rate (kg/ha)")
            .draw()
            .map_err(plot_err)?;
        let h = 0.45 * t.row.size_m;
        chart
            .draw_series((0..t.row.count).map(|k| {
                let c = t.row.center_m(k);
                Rectangle::new(
                    [(c - h, 0.0), (c + h, ha(t.rate_kg_per_m2[k]))],
                    RGBColor(150, 170, 210).filled(),
                )
            }))
            .map_err(plot_err)?
            .label("simulated trays")
            .legend(|(x, y)| {
                Rectangle::new(
                    [(x, y - 5), (x + 12, y + 5)],
                    RGBColor(150, 170, 210).filled(),
                )
            });
        for (name, p, colour) in series {
            chart
                .draw_series(LineSeries::new(
                    (0..p.row.count).map(|k| (p.row.center_m(k), ha(p.rate_kg_per_m2[k]))),
                    colour.stroke_width(2),
                ))
                .map_err(plot_err)?
                .label(name)
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 12, y)], colour));
        }
        chart
            .configure_series_labels()
            .border_style(BLACK)
            .background_style(WHITE)
            .draw()
            .map_err(plot_err)?;
        root.present().map_err(plot_err)?;
    }
    Ok(svg)
}
