//! The report's SVG plots, in the look of a tray-test report: bars per
//! tray for the single pass (each disc and the total) and the overlapped
//! pattern at the working width; CV against working width with the 15 %
//! line; the angular flow. SVG text needs no system font.

use plotters::prelude::*;

use crate::overlap::{CvPoint, Mode, overlapped};
use crate::predict::FlowShare;
use crate::summary::CV_LIMIT_PCT;
use crate::trays::Pattern;
use model::Error;

fn plot_err(e: impl std::fmt::Display) -> Error {
    Error::invalid("plot", e, "a drawable figure")
}

const DISC_COLOURS: [RGBColor; 2] = [RGBColor(70, 110, 200), RGBColor(220, 120, 40)];

/// Bars of one pattern (kg/ha) on an area.
fn bars<'a>(
    p: &'a Pattern,
    rate: impl Fn(usize) -> f64 + 'a,
    style: ShapeStyle,
) -> impl Iterator<Item = Rectangle<(f64, f64)>> + 'a {
    let h = p.row.size_m / 2.0;
    (0..p.row.count).map(move |k| {
        let c = p.row.center_m(k);
        Rectangle::new([(c - 0.9 * h, 0.0), (c + 0.9 * h, rate(k))], style)
    })
}

/// pattern.svg: the single pass of each disc and the total (top), and the
/// total overlapped racetrack and to and fro at `width_m` (bottom), kg/ha.
pub fn pattern_svg(
    per_disc: &[Pattern],
    total: &Pattern,
    width_m: Option<f64>,
) -> Result<String, Error> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (1000, 700)).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err)?;
        let (top, bottom) = root.split_vertically(380);
        let half = total.row.half_length_m();
        let ha = |r: f64| r * 1e4;
        let peak = total
            .rate_kg_per_m2
            .iter()
            .fold(1e-12_f64, |m, r| m.max(ha(*r)))
            * 1.1;
        let mut chart = ChartBuilder::on(&top)
            .caption("single pass", ("sans-serif", 18))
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
        for (i, p) in per_disc.iter().enumerate() {
            let colour = DISC_COLOURS[i % 2];
            chart
                .draw_series(bars(
                    p,
                    |k| ha(p.rate_kg_per_m2[k]),
                    colour.mix(0.55).filled(),
                ))
                .map_err(plot_err)?
                .label(format!("disc {}", i + 1))
                .legend(move |(x, y)| {
                    Rectangle::new([(x, y - 5), (x + 12, y + 5)], colour.filled())
                });
        }
        if per_disc.len() > 1 {
            chart
                .draw_series(LineSeries::new(
                    (0..total.row.count)
                        .map(|k| (total.row.center_m(k), ha(total.rate_kg_per_m2[k]))),
                    BLACK.stroke_width(2),
                ))
                .map_err(plot_err)?
                .label("total")
                .legend(|(x, y)| PathElement::new([(x, y), (x + 12, y)], BLACK));
        }
        chart
            .configure_series_labels()
            .border_style(BLACK)
            .background_style(WHITE)
            .draw()
            .map_err(plot_err)?;

        if let Some(w) = width_m {
            overlapped_chart(&bottom, total, w)?;
        }
        root.present().map_err(plot_err)?;
    }
    Ok(svg)
}

/// The overlapped total at `w`: two periods of racetrack and one of to
/// and fro, side by side in each tray, kg/ha.
fn overlapped_chart(
    bottom: &DrawingArea<SVGBackend<'_>, plotters::coord::Shift>,
    total: &Pattern,
    w: f64,
) -> Result<(), Error> {
    let ha = |r: f64| r * 1e4;
    let race = overlapped(total, w, Mode::Racetrack)?;
    let fro = overlapped(total, w, Mode::ToAndFro)?;
    let s = total.row.size_m;
    let top_rate = race
        .iter()
        .chain(&fro)
        .fold(1e-12_f64, |m, r| m.max(ha(*r)))
        * 1.15;
    let mut chart = ChartBuilder::on(bottom)
        .caption(
            format!("overlapped at W = {w} m (two periods of racetrack, one of to and fro)"),
            ("sans-serif", 18),
        )
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..2.0 * w, 0.0..top_rate)
        .map_err(plot_err)?;
    chart
        .configure_mesh()
        .x_desc("position in the period (m)")
        .y_desc("rate (kg/ha)")
        .draw()
        .map_err(plot_err)?;
    let n = race.len();
    chart
        .draw_series((0..2 * n).map(|k| {
            let x = k as f64 * s;
            Rectangle::new(
                [(x + 0.05 * s, 0.0), (x + 0.5 * s, ha(race[k % n]))],
                DISC_COLOURS[0].mix(0.7).filled(),
            )
        }))
        .map_err(plot_err)?
        .label("racetrack")
        .legend(|(x, y)| Rectangle::new([(x, y - 5), (x + 12, y + 5)], DISC_COLOURS[0].filled()));
    chart
        .draw_series(fro.iter().enumerate().map(|(k, r)| {
            let x = k as f64 * s;
            Rectangle::new(
                [(x + 0.5 * s, 0.0), (x + 0.95 * s, ha(*r))],
                DISC_COLOURS[1].mix(0.7).filled(),
            )
        }))
        .map_err(plot_err)?
        .label("to and fro")
        .legend(|(x, y)| Rectangle::new([(x, y - 5), (x + 12, y + 5)], DISC_COLOURS[1].filled()));
    chart
        .configure_series_labels()
        .border_style(BLACK)
        .background_style(WHITE)
        .draw()
        .map_err(plot_err)?;
    Ok(())
}

/// cv.svg: CV against working width, both modes, with the 15 % limit.
pub fn cv_svg(curve: &[CvPoint]) -> Result<String, Error> {
    cv_svg_with_band(curve, &[])
}

/// [`cv_svg`] with a shaded band behind the racetrack curve: `band` is
/// `(working_width_m, low_pct, high_pct)` per width (`spread --bootstrap`'s
/// 90 % interval); empty for none.
pub fn cv_svg_with_band(curve: &[CvPoint], band: &[(f64, f64, f64)]) -> Result<String, Error> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (900, 500)).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err)?;
        let xs: Vec<f64> = curve.iter().map(|c| c.working_width_m).collect();
        let x0 = xs.iter().copied().fold(f64::INFINITY, f64::min);
        let x1 = xs
            .iter()
            .copied()
            .fold(f64::NEG_INFINITY, f64::max)
            .max(x0 + 1.0);
        let y1 = curve
            .iter()
            .flat_map(|c| [c.cv_racetrack_pct, c.cv_to_and_fro_pct])
            .flatten()
            .fold(2.0 * CV_LIMIT_PCT, f64::max)
            .min(200.0);
        let mut chart = ChartBuilder::on(&root)
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(60)
            .build_cartesian_2d(x0..x1, 0.0..y1)
            .map_err(plot_err)?;
        chart
            .configure_mesh()
            .x_desc("working width W (m)")
            .y_desc("CV (%)")
            .draw()
            .map_err(plot_err)?;
        if band.len() >= 2 {
            // Up the low edge and back down the high one.
            let outline: Vec<(f64, f64)> = band
                .iter()
                .map(|&(w, lo, _)| (w, lo.min(y1)))
                .chain(band.iter().rev().map(|&(w, _, hi)| (w, hi.min(y1))))
                .collect();
            let shade = DISC_COLOURS[0].mix(0.2);
            chart
                .draw_series(std::iter::once(Polygon::new(outline, shade.filled())))
                .map_err(plot_err)?
                .label("racetrack, bootstrap 90 %")
                .legend(move |(x, y)| {
                    Rectangle::new([(x, y - 4), (x + 12, y + 4)], shade.filled())
                });
        }
        for (colour, name, f) in [
            (
                DISC_COLOURS[0],
                "racetrack",
                (|c: &CvPoint| c.cv_racetrack_pct) as fn(&CvPoint) -> Option<f64>,
            ),
            (DISC_COLOURS[1], "to and fro", |c: &CvPoint| {
                c.cv_to_and_fro_pct
            }),
        ] {
            let pts: Vec<(f64, f64)> = curve
                .iter()
                .filter_map(|c| f(c).map(|v| (c.working_width_m, v.min(y1))))
                .collect();
            chart
                .draw_series(LineSeries::new(pts.clone(), colour.stroke_width(2)))
                .map_err(plot_err)?
                .label(name)
                .legend(move |(x, y)| {
                    PathElement::new([(x, y), (x + 12, y)], colour.stroke_width(2))
                });
            chart
                .draw_series(pts.iter().map(|&p| Circle::new(p, 2, colour.filled())))
                .map_err(plot_err)?;
        }
        chart
            .draw_series(LineSeries::new(
                [(x0, CV_LIMIT_PCT), (x1, CV_LIMIT_PCT)],
                RED.stroke_width(1),
            ))
            .map_err(plot_err)?
            .label("15 % (EN 13739)")
            .legend(|(x, y)| PathElement::new([(x, y), (x + 12, y)], RED));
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

/// flow.svg: the mass share per vane-angle bin from the streak light
/// (bars), with the share of resolved lines (`count_share`, points).
pub fn flow_svg(bins: &[FlowShare], count_share: &[f64]) -> Result<String, Error> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (900, 450)).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err)?;
        let y1 = bins
            .iter()
            .map(|b| b.mass_share)
            .chain(count_share.iter().copied())
            .fold(1e-3, f64::max)
            * 1.15;
        let mut chart = ChartBuilder::on(&root)
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..360.0, 0.0..y1)
            .map_err(plot_err)?;
        chart
            .configure_mesh()
            .x_desc("vane angle θ_vane (deg)")
            .y_desc("mass share per bin")
            .draw()
            .map_err(plot_err)?;
        chart
            .draw_series(bins.iter().map(|b| {
                Rectangle::new(
                    [
                        (b.theta_vane_lo_deg, 0.0),
                        (b.theta_vane_hi_deg, b.mass_share),
                    ],
                    DISC_COLOURS[0].mix(0.7).filled(),
                )
            }))
            .map_err(plot_err)?
            .label("from streak light")
            .legend(|(x, y)| {
                Rectangle::new([(x, y - 5), (x + 12, y + 5)], DISC_COLOURS[0].filled())
            });
        chart
            .draw_series(bins.iter().zip(count_share).map(|(b, c)| {
                Circle::new(
                    (0.5 * (b.theta_vane_lo_deg + b.theta_vane_hi_deg), *c),
                    3,
                    DISC_COLOURS[1].filled(),
                )
            }))
            .map_err(plot_err)?
            .label("share of resolved lines")
            .legend(|(x, y)| Circle::new((x + 6, y), 3, DISC_COLOURS[1].filled()));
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
