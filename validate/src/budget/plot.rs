//! `budget.svg`: the tornado chart of a budget. One bar pair per quantity,
//! sorted with the largest effect on top: the change of the mean θ_out
//! error (left panel) and of the mean speed error (right panel) from the
//! baseline when the quantity is off by one of the user's standard
//! deviations, or by the perturbation step where no uncertainty is given.

use plotters::prelude::*;

use super::table::{BudgetResult, QuantityRow};
use crate::error::Error;

fn plot_err(e: impl std::fmt::Display) -> Error {
    Error::Plot(e.to_string())
}

/// The size of the error the bars show, and how they are scaled.
fn delta(q: &QuantityRow) -> f64 {
    if q.sd > 0.0 { q.sd } else { q.step }
}

/// The tornado chart, as SVG text.
pub fn tornado_svg(r: &BudgetResult) -> Result<String, Error> {
    let mut rows: Vec<&QuantityRow> = r.quantities.iter().collect();
    let size = |q: &QuantityRow| {
        q.theta_out_deg_per_unit
            .map_or(0.0, |s| (s * delta(q)).abs())
    };
    rows.sort_by(|a, b| size(a).total_cmp(&size(b)));
    let labels: Vec<String> = rows
        .iter()
        .map(|q| format!("{} ± {}", q.label, delta(q)))
        .collect();
    let by_sd = r.quantities.iter().any(|q| q.sd > 0.0);
    let what = if by_sd {
        "± one sd (step where none given)"
    } else {
        "± one step"
    };
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (1100, 60 + 34 * rows.len() as u32))
            .into_drawing_area();
        root.fill(&WHITE).map_err(plot_err)?;
        let (left, right) = root.split_horizontally(620);
        for (area, title, slope, labelled) in [
            (
                left,
                format!("change of mean θ_out error (deg), {what}"),
                (|q: &QuantityRow| q.theta_out_deg_per_unit) as fn(&QuantityRow) -> Option<f64>,
                true,
            ),
            (
                right,
                "change of mean speed error (%)".to_string(),
                |q: &QuantityRow| q.speed_pct_per_unit,
                false,
            ),
        ] {
            let effects: Vec<f64> = rows
                .iter()
                .map(|q| slope(q).map_or(0.0, |s| s * delta(q)))
                .collect();
            let m = effects.iter().fold(1e-6_f64, |m, e| m.max(e.abs())) * 1.1;
            let mut chart = ChartBuilder::on(&area)
                .caption(title, ("sans-serif", 16))
                .margin(10)
                .x_label_area_size(30)
                .y_label_area_size(if labelled { 250 } else { 10 })
                .build_cartesian_2d(-m..m, 0.0..rows.len() as f64)
                .map_err(plot_err)?;
            let labels = &labels;
            chart
                .configure_mesh()
                .y_labels(rows.len() * 2 + 1)
                .y_label_formatter(&|v| {
                    let k = v.floor() as usize;
                    let centred = (v - v.floor() - 0.5).abs() < 1e-6;
                    if labelled && centred && k < labels.len() {
                        labels[k].clone()
                    } else {
                        String::new()
                    }
                })
                .disable_y_mesh()
                .draw()
                .map_err(plot_err)?;
            for (k, e) in effects.iter().enumerate() {
                let y = k as f64;
                // + side in blue, − side (the mirror, as the model is
                // linear to first order) in orange.
                for (v, colour) in [(*e, BLUE), (-*e, RGBColor(230, 120, 20))] {
                    chart
                        .draw_series(std::iter::once(Rectangle::new(
                            [(0.0, y + 0.2), (v, y + 0.8)],
                            colour.mix(0.7).filled(),
                        )))
                        .map_err(plot_err)?;
                }
            }
            chart
                .draw_series(LineSeries::new(
                    [(0.0, 0.0), (0.0, rows.len() as f64)],
                    BLACK,
                ))
                .map_err(plot_err)?;
        }
        root.present().map_err(plot_err)?;
    }
    Ok(svg)
}
