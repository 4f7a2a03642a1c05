//! The measurement's files, as bytes (so callers choose how to write them)
//! and, for convenience, written whole into a directory.
//!
//! - `trajectories.csv`: one row per trajectory (see [`CSV_HEADER`]);
//!   angles in degrees, velocities in m/s, positions in pixels (segment end
//!   points in raw image coordinates, the ejection point in ideal pixels);
//! - `summary.json`: [`crate::Summary`] flattened, plus
//!   `timings_ms` and `diagnostics`;
//! - `overlay.png`: the image in gray with the trajectories in colour
//!   (the paper's Fig. 7);
//! - `binary.png`: the line pixels inside the ring (Fig. 5);
//! - `velocity.svg`: speed and its components against vane angle (Fig. 11).

use std::io::Cursor;
use std::path::Path;

use nalgebra::Point2;
use plotters::prelude::*;
use serde::Serialize;

use crate::error::Error;
use crate::gray::GrayImage;
use crate::output::{Measurement, StageTimings, Summary};
use model::camera::{IdealPixel, Lens};

/// Header of `trajectories.csv`.
pub const CSV_HEADER: &str = "theta_vane_deg,theta_out_im_deg,theta_out_deg,omega_out_deg,v_r,v_t,v_k,speed,rho_px,theta_t_deg,pixels,rms_px,start_u_px,start_v_px,end_u_px,end_v_px,ejection_u_ideal_px,ejection_v_ideal_px,theta_out_sd_deg,overlap,quality";

/// `trajectories.csv`.
pub fn trajectories_csv(m: &Measurement) -> String {
    let mut s = String::from(CSV_HEADER);
    s.push('\n');
    for t in &m.trajectories {
        s.push_str(&format!(
            "{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{},{:.4},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{:.6},{},{}\n",
            t.theta_vane_deg,
            t.theta_out_im_deg,
            t.theta_out_deg,
            t.omega_out_deg,
            t.v_r,
            t.v_t,
            t.v_k,
            t.speed,
            t.rho_px,
            t.theta_t_deg,
            t.pixels,
            t.rms_px,
            t.segment_raw_px[0][0],
            t.segment_raw_px[0][1],
            t.segment_raw_px[1][0],
            t.segment_raw_px[1][1],
            t.ejection_point_ideal_px[0],
            t.ejection_point_ideal_px[1],
            t.theta_out_sd_deg,
            t.overlap,
            t.quality.as_str(),
        ));
    }
    s
}

#[derive(Serialize)]
struct Report<'a> {
    #[serde(flatten)]
    summary: &'a Summary,
    timings_ms: &'a StageTimings,
    diagnostics: &'a [String],
}

/// `summary.json`.
pub fn summary_json(m: &Measurement) -> String {
    let r = Report {
        summary: &m.summary,
        timings_ms: &m.timings_ms,
        diagnostics: &m.diagnostics,
    };
    serde_json::to_string_pretty(&r).unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"))
}

fn encode_png(
    data: &[u8],
    w: u32,
    h: u32,
    color: image::ExtendedColorType,
) -> Result<Vec<u8>, Error> {
    use image::ImageEncoder;
    let mut buf = Vec::new();
    image::codecs::png::PngEncoder::new(Cursor::new(&mut buf))
        .write_image(data, w, h, color)
        .map_err(|e| Error::Io {
            path: "<png>".into(),
            message: e.to_string(),
        })?;
    Ok(buf)
}

/// `binary.png`: 8-bit gray, 255 on line pixels.
pub fn binary_png(m: &Measurement) -> Result<Vec<u8>, Error> {
    let b = &m.binary;
    encode_png(&b.data, b.width, b.height, image::ExtendedColorType::L8)
}

/// Eight distinguishable colours for the overlay.
const PALETTE: [[u8; 3]; 8] = [
    [255, 60, 60],
    [60, 220, 60],
    [70, 140, 255],
    [255, 200, 0],
    [255, 0, 255],
    [0, 230, 230],
    [255, 130, 0],
    [170, 110, 255],
];

/// `overlay.png`: the image in gray (stretched between its 0.5 % and
/// 99.5 % quantiles) with each trajectory drawn in colour from its first to
/// its last pixel along the ideal line mapped back through the lens, and
/// its ejection point marked.
pub fn overlay_png(image: &GrayImage, m: &Measurement, lens: &Lens) -> Result<Vec<u8>, Error> {
    let (w, h) = (image.width as usize, image.height as usize);
    let mut sample: Vec<f32> = image
        .data
        .iter()
        .step_by(7)
        .copied()
        .filter(|v| v.is_finite())
        .collect();
    sample.sort_by(|a, b| a.total_cmp(b));
    let q = |f: f64| {
        sample
            .get(((sample.len().max(1) - 1) as f64 * f) as usize)
            .copied()
            .unwrap_or(0.0)
    };
    let (lo, hi) = (q(0.005), q(0.995));
    let scale = if hi > lo { 255.0 / (hi - lo) } else { 1.0 };
    let mut rgb = vec![0u8; w * h * 3];
    for (k, v) in image.data.iter().enumerate() {
        let g = ((v - lo) * scale).clamp(0.0, 255.0) as u8;
        rgb[3 * k..3 * k + 3].copy_from_slice(&[g, g, g]);
    }
    let mut plot = |x: f64, y: f64, c: [u8; 3]| {
        let (u, v) = (x.round(), y.round());
        if u >= 0.0 && v >= 0.0 && (u as usize) < w && (v as usize) < h {
            let k = 3 * (v as usize * w + u as usize);
            rgb[k..k + 3].copy_from_slice(&c);
        }
    };
    for (i, t) in m.trajectories.iter().enumerate() {
        let c = PALETTE[i % PALETTE.len()];
        let [a, b] = t.segment_ideal_px;
        let len = (b[0] - a[0]).hypot(b[1] - a[1]);
        let steps = (2.0 * len).ceil().max(1.0) as usize;
        for s in 0..=steps {
            let f = s as f64 / steps as f64;
            let qi = IdealPixel(Point2::new(
                a[0] + f * (b[0] - a[0]),
                a[1] + f * (b[1] - a[1]),
            ));
            let r = lens.raw_from_ideal(qi).0;
            plot(r.x, r.y, c);
        }
        let e = t.ejection_point_ideal_px;
        let r = lens.raw_from_ideal(IdealPixel(Point2::new(e[0], e[1]))).0;
        for d in -3..=3 {
            plot(r.x + d as f64, r.y, c);
            plot(r.x, r.y + d as f64, c);
        }
    }
    encode_png(
        &rgb,
        image.width,
        image.height,
        image::ExtendedColorType::Rgb8,
    )
}

/// `velocity.svg`: speed, v_R, v_T and v_K of every trajectory against its
/// vane angle, with the binned means as lines.
pub fn velocity_svg(m: &Measurement) -> Result<String, Error> {
    let mut svg = String::new();
    let err = |e: String| Error::Io {
        path: "<velocity.svg>".into(),
        message: e,
    };
    {
        let root = SVGBackend::with_string(&mut svg, (900, 560)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
        let ts = &m.trajectories;
        let mut ymin = 0.0f64;
        let mut ymax = 1.0f64;
        for t in ts {
            for v in [t.speed, t.v_r, t.v_t, t.v_k] {
                ymin = ymin.min(v);
                ymax = ymax.max(v);
            }
        }
        let pad = 0.05 * (ymax - ymin);
        let mut chart = ChartBuilder::on(&root)
            .caption(
                format!(
                    "Outlet velocity against vane angle ({} trajectories)",
                    ts.len()
                ),
                ("sans-serif", 20),
            )
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(55)
            .build_cartesian_2d(0.0f64..360.0, (ymin - pad)..(ymax + pad))
            .map_err(|e| err(e.to_string()))?;
        chart
            .configure_mesh()
            .x_desc("vane angle θ_vane (deg)")
            .y_desc("velocity (m/s)")
            .draw()
            .map_err(|e| err(e.to_string()))?;
        type Pick = fn(&crate::output::Trajectory) -> f64;
        type PickBin = fn(&crate::output::ProfileBin) -> Option<f64>;
        let series: [(&str, RGBColor, Pick, PickBin); 4] = [
            ("speed", BLACK, |t| t.speed, |b| b.speed),
            ("v_R", RED, |t| t.v_r, |b| b.v_r),
            ("v_T", BLUE, |t| t.v_t, |b| b.v_t),
            ("v_K", GREEN, |t| t.v_k, |b| b.v_k),
        ];
        for (name, color, pick, pick_bin) in series {
            chart
                .draw_series(
                    ts.iter()
                        .map(|t| Circle::new((t.theta_vane_deg, pick(t)), 3, color.filled())),
                )
                .map_err(|e| err(e.to_string()))?
                .label(name)
                .legend(move |(x, y)| Circle::new((x + 10, y), 4, color.filled()));
            let line: Vec<(f64, f64)> = m
                .summary
                .profile
                .iter()
                .filter_map(|b| {
                    pick_bin(b).map(|v| (0.5 * (b.theta_vane_lo_deg + b.theta_vane_hi_deg), v))
                })
                .collect();
            chart
                .draw_series(LineSeries::new(line, color.stroke_width(1)))
                .map_err(|e| err(e.to_string()))?;
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(|e| err(e.to_string()))?;
        root.present().map_err(|e| err(e.to_string()))?;
    }
    Ok(svg)
}

/// All output files by name, as bytes.
pub fn output_files(
    image: &GrayImage,
    m: &Measurement,
    lens: &Lens,
) -> Result<Vec<(&'static str, Vec<u8>)>, Error> {
    Ok(vec![
        ("trajectories.csv", trajectories_csv(m).into_bytes()),
        ("summary.json", summary_json(m).into_bytes()),
        ("overlay.png", overlay_png(image, m, lens)?),
        ("binary.png", binary_png(m)?),
        ("velocity.svg", velocity_svg(m)?.into_bytes()),
    ])
}

/// Writes every output file into `dir` (created if needed), each whole or
/// not at all.
pub fn write_outputs(
    dir: &Path,
    image: &GrayImage,
    m: &Measurement,
    lens: &Lens,
) -> Result<(), Error> {
    for (name, bytes) in output_files(image, m, lens)? {
        model::io::write_atomic(&dir.join(name), &bytes)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::MeasureOptions;
    use crate::measure::{measure, tests::small_rig, tests::test_image};
    use model::frame::Sense;
    #[test]
    fn outputs_are_well_formed() {
        let center = [-60.0, 180.0];
        let rig = small_rig(360, 360, center, 150.0, 10.0, Sense::Ccw);
        let img = test_image(center, 150.0, 2);
        let m = measure(&img, &rig, &MeasureOptions::default()).unwrap();
        assert_eq!(m.trajectories.len(), 4);
        let csv = trajectories_csv(&m);
        assert!(csv.starts_with(CSV_HEADER));
        assert_eq!(csv.lines().count(), 1 + m.trajectories.len());
        let cols = CSV_HEADER.split(',').count();
        assert!(csv.lines().all(|l| l.split(',').count() == cols));
        let json: serde_json::Value = serde_json::from_str(&summary_json(&m)).unwrap();
        assert_eq!(
            json["count"].as_u64().unwrap() as usize,
            m.trajectories.len()
        );
        assert!(json["timings_ms"]["filter_ms"].is_number());
        assert!(json["profile"].as_array().unwrap().len() == 36);
        let png = overlay_png(&img, &m, &rig.lens()).unwrap();
        let back = image::load_from_memory(&png).unwrap();
        assert_eq!((back.width(), back.height()), (360, 360));
        assert!(matches!(back, image::DynamicImage::ImageRgb8(_)));
        let bin = image::load_from_memory(&binary_png(&m).unwrap()).unwrap();
        assert_eq!(
            bin.to_luma8().pixels().filter(|p| p.0[0] == 255).count(),
            m.binary.count()
        );
        let svg = velocity_svg(&m).unwrap();
        assert!(svg.starts_with("<svg") && svg.contains("</svg>"));
    }
}
