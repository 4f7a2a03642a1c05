//! One validation run: render a scenario's exposures, measure each with the
//! pipeline as a user would (image and rig file only), match the identified
//! trajectories to the truth streaks, and gather the errors.

use std::time::Instant;

use model::camera::{Lens, RawPixel};
use model::rig::Rig;
use nalgebra::Point2;
use pipeline::{GrayImage, MeasureOptions, Measurement};
use serde::{Deserialize, Serialize};
use sim::render::{self, RenderedExposure};
use sim::scenario::{Kind, Scenario};

use crate::error::Error;
use crate::matching::{MatchOptions, Segment, match_lines};
use crate::stats::{ErrorStats, mean};

/// Options of a validation run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ValidateOptions {
    /// Exposures to render and measure.
    pub images: usize,
    /// First exposure index (exposures are independent; see `sim::render`).
    pub first_image: usize,
    /// The measurement's options.
    pub measure: MeasureOptions,
    /// The matcher's tolerances.
    pub matching: MatchOptions,
}

impl Default for ValidateOptions {
    fn default() -> Self {
        ValidateOptions {
            images: 1,
            first_image: 0,
            measure: MeasureOptions::default(),
            matching: MatchOptions::default(),
        }
    }
}

/// What the truth says about one thing the image shows: a granule's streak
/// or a rope.
#[derive(Debug, Clone, Copy, PartialEq)]
struct TruthItem {
    id: usize,
    segment: Segment,
    theta_vane_deg: f64,
    theta_out_deg: f64,
    omega_out_deg: f64,
    /// `(v_r, v_t, v_k, speed)`; ropes have none.
    velocity: Option<[f64; 4]>,
}

/// The errors of one matched trajectory (measured − true).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PairError {
    pub exposure: usize,
    /// Granule (or rope) index in the exposure's truth.
    pub truth_id: usize,
    /// Line pixels of the measured trajectory.
    pub pixels: usize,
    pub theta_vane_true_deg: f64,
    pub theta_out_true_deg: f64,
    pub theta_out_measured_deg: f64,
    pub omega_out_true_deg: f64,
    pub omega_out_measured_deg: f64,
    pub theta_out_err_deg: f64,
    /// Wrapped to [−180°, 180°).
    pub theta_vane_err_deg: f64,
    pub omega_out_err_deg: f64,
    pub speed_true: Option<f64>,
    pub speed_measured: f64,
    pub speed_err_m_s: Option<f64>,
    pub speed_err_pct: Option<f64>,
    pub v_r_err_m_s: Option<f64>,
    pub v_t_err_m_s: Option<f64>,
    pub v_k_err_m_s: Option<f64>,
    pub v_r_err_pct: Option<f64>,
    pub v_t_err_pct: Option<f64>,
}

/// Error statistics over all matched trajectories.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct ErrorSummary {
    pub theta_out_deg: ErrorStats,
    pub theta_vane_deg: ErrorStats,
    pub omega_out_deg: ErrorStats,
    pub speed_pct: ErrorStats,
    pub speed_m_s: ErrorStats,
    pub v_r_pct: ErrorStats,
    pub v_r_m_s: ErrorStats,
    pub v_t_pct: ErrorStats,
    pub v_t_m_s: ErrorStats,
    /// Vertical component: m/s only (it is zero on a flat disc, so a
    /// percentage would be meaningless there).
    pub v_k_m_s: ErrorStats,
}

/// A trajectory that explains no truth streak.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FalseDetection {
    pub exposure: usize,
    pub theta_vane_deg: f64,
    pub theta_out_deg: f64,
    pub speed: f64,
    pub pixels: usize,
    /// First and last member pixel along the motion, raw image coordinates.
    pub segment_raw_px: [[f64; 2]; 2],
}

/// Per-exposure counts.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ImageSummary {
    pub index: usize,
    /// Truth items with a streak in the frame.
    pub truth_streaks: usize,
    /// Of those, long enough inside the ring to be found.
    pub detectable: usize,
    /// Detectable items explained by a matched trajectory.
    pub detected: usize,
    pub trajectories: usize,
    pub matched: usize,
    pub false_detections: usize,
    pub duplicates: usize,
    pub pipeline_ms: f64,
    pub render_ms: f64,
}

/// `report.json`: the whole run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Report {
    pub kind: String,
    pub images: usize,
    pub detectable: usize,
    pub detected: usize,
    /// detected / detectable.
    pub detection_rate: f64,
    pub trajectories: usize,
    pub matched: usize,
    pub false_detections: usize,
    pub duplicates: usize,
    pub errors: ErrorSummary,
    /// Means over matched trajectories, true and measured.
    pub mean_speed_true: Option<f64>,
    pub mean_speed_measured: Option<f64>,
    pub mean_omega_out_true_deg: Option<f64>,
    pub mean_omega_out_measured_deg: Option<f64>,
    /// Mean over all measured trajectories (matched or not), as a user
    /// without ground truth would report it.
    pub mean_speed_all_measured: Option<f64>,
    pub mean_omega_out_all_measured_deg: Option<f64>,
    pub mean_pipeline_ms: f64,
    pub per_image: Vec<ImageSummary>,
    pub pairs: Vec<PairError>,
    /// The trajectories that explain no streak, for diagnosis.
    pub false_lines: Vec<FalseDetection>,
}

/// A run's report, plus the first exposure and its measurement for plots.
pub struct ValidationRun {
    pub report: Report,
    pub rig: Rig,
    pub first: Option<(GrayImage, Measurement)>,
}

fn to_ideal(lens: &Lens, p: [f64; 2]) -> Point2<f64> {
    lens.ideal_from_raw(RawPixel(Point2::new(p[0], p[1]))).0
}

fn truth_items(exposure: &RenderedExposure, lens: &Lens) -> Vec<TruthItem> {
    let t = &exposure.truth;
    let mut items = Vec::new();
    for (id, g) in t.granules.iter().enumerate() {
        if let Some(s) = &g.streak {
            items.push(TruthItem {
                id,
                segment: Segment {
                    a: to_ideal(lens, s.start_px),
                    b: to_ideal(lens, s.end_px),
                },
                theta_vane_deg: g.truth.theta_vane_deg,
                theta_out_deg: g.truth.theta_out_deg,
                omega_out_deg: g.truth.omega_out_deg,
                velocity: Some([g.truth.v_r, g.truth.v_t, g.truth.v_k, g.truth.speed]),
            });
        }
    }
    for (id, r) in t.ropes.iter().enumerate() {
        if let (Some(a), Some(b)) = (r.start_px, r.end_px) {
            items.push(TruthItem {
                id,
                segment: Segment {
                    a: to_ideal(lens, a),
                    b: to_ideal(lens, b),
                },
                theta_vane_deg: r.theta_vane_deg,
                theta_out_deg: r.theta_out_deg,
                omega_out_deg: r.omega_out_deg,
                velocity: None,
            });
        }
    }
    items
}

fn wrap_deg(d: f64) -> f64 {
    (d + 180.0).rem_euclid(360.0) - 180.0
}

fn opt_mean(xs: &[f64]) -> Option<f64> {
    (!xs.is_empty()).then(|| mean(xs))
}

/// Renders, measures and matches `opts.images` exposures of `s`.
/// `progress` is called after each exposure with the number done.
pub fn validate_scenario(
    s: &Scenario,
    opts: &ValidateOptions,
    progress: &(dyn Fn(usize) + Sync),
) -> Result<ValidationRun, Error> {
    s.validate()?;
    if opts.images == 0 || opts.images > 10_000 {
        return Err(Error::Other(format!(
            "images = {} is out of range: allowed [1, 10000]",
            opts.images
        )));
    }
    let rig = render::rig_for(s)?;
    let lens = rig.lens();
    let center = lens.ideal_from_raw(rig.center_raw()).0;
    let (r_in, r_out) = rig.ring_px();
    let mut per_image = Vec::new();
    let mut pairs = Vec::new();
    let mut false_lines = Vec::new();
    let mut first = None;
    let mut all_speed = Vec::new();
    let mut all_omega = Vec::new();
    for k in 0..opts.images {
        let index = opts.first_image + k;
        let t_render = Instant::now();
        let exposure = render::render_exposure(s, index)?;
        let render_ms = t_render.elapsed().as_secs_f64() * 1e3;
        let image = GrayImage::from_dynamic(&exposure.image)?;
        let t_measure = Instant::now();
        let m = pipeline::measure(&image, &rig, &opts.measure)?;
        let pipeline_ms = t_measure.elapsed().as_secs_f64() * 1e3;
        let items = truth_items(&exposure, &lens);
        let measured: Vec<Segment> = m
            .trajectories
            .iter()
            .map(|t| Segment {
                a: Point2::new(t.segment_ideal_px[0][0], t.segment_ideal_px[0][1]),
                b: Point2::new(t.segment_ideal_px[1][0], t.segment_ideal_px[1][1]),
            })
            .collect();
        let streaks: Vec<Segment> = items.iter().map(|i| i.segment).collect();
        let mt = match_lines(&measured, &streaks, (center, r_in, r_out), &opts.matching);
        for &(i, j) in &mt.pairs {
            let t = &m.trajectories[i];
            let tr = &items[j];
            let (speed_true, sp_err, sp_pct, vr, vt, vk, vr_pct, vt_pct) = match tr.velocity {
                Some([v_r, v_t, v_k, speed]) => (
                    Some(speed),
                    Some(t.speed - speed),
                    Some(100.0 * (t.speed - speed) / speed),
                    Some(t.v_r - v_r),
                    Some(t.v_t - v_t),
                    Some(t.v_k - v_k),
                    Some(100.0 * (t.v_r - v_r) / v_r),
                    Some(100.0 * (t.v_t - v_t) / v_t),
                ),
                None => (None, None, None, None, None, None, None, None),
            };
            pairs.push(PairError {
                exposure: index,
                truth_id: tr.id,
                pixels: t.pixels,
                theta_vane_true_deg: tr.theta_vane_deg,
                theta_out_true_deg: tr.theta_out_deg,
                theta_out_measured_deg: t.theta_out_deg,
                omega_out_true_deg: tr.omega_out_deg,
                omega_out_measured_deg: t.omega_out_deg,
                theta_out_err_deg: t.theta_out_deg - tr.theta_out_deg,
                theta_vane_err_deg: wrap_deg(t.theta_vane_deg - tr.theta_vane_deg),
                omega_out_err_deg: t.omega_out_deg - tr.omega_out_deg,
                speed_true,
                speed_measured: t.speed,
                speed_err_m_s: sp_err,
                speed_err_pct: sp_pct,
                v_r_err_m_s: vr,
                v_t_err_m_s: vt,
                v_k_err_m_s: vk,
                v_r_err_pct: vr_pct,
                v_t_err_pct: vt_pct,
            });
        }
        false_lines.extend(mt.false_detections.iter().map(|&i| {
            let t = &m.trajectories[i];
            FalseDetection {
                exposure: index,
                theta_vane_deg: t.theta_vane_deg,
                theta_out_deg: t.theta_out_deg,
                speed: t.speed,
                pixels: t.pixels,
                segment_raw_px: t.segment_raw_px,
            }
        }));
        all_speed.extend(m.trajectories.iter().map(|t| t.speed));
        all_omega.extend(m.trajectories.iter().map(|t| t.omega_out_deg));
        per_image.push(ImageSummary {
            index,
            truth_streaks: items.len(),
            detectable: mt.detectable.len(),
            detected: mt.detected.len(),
            trajectories: m.trajectories.len(),
            matched: mt.pairs.len(),
            false_detections: mt.false_detections.len(),
            duplicates: mt.duplicates.len(),
            pipeline_ms,
            render_ms,
        });
        if first.is_none() {
            first = Some((image, m));
        }
        progress(k + 1);
    }
    let col = |f: &dyn Fn(&PairError) -> Option<f64>| -> Vec<f64> {
        pairs.iter().filter_map(f).collect()
    };
    let errors = ErrorSummary {
        theta_out_deg: ErrorStats::of(&col(&|p| Some(p.theta_out_err_deg))),
        theta_vane_deg: ErrorStats::of(&col(&|p| Some(p.theta_vane_err_deg))),
        omega_out_deg: ErrorStats::of(&col(&|p| Some(p.omega_out_err_deg))),
        speed_pct: ErrorStats::of(&col(&|p| p.speed_err_pct)),
        speed_m_s: ErrorStats::of(&col(&|p| p.speed_err_m_s)),
        v_r_pct: ErrorStats::of(&col(&|p| p.v_r_err_pct)),
        v_r_m_s: ErrorStats::of(&col(&|p| p.v_r_err_m_s)),
        v_t_pct: ErrorStats::of(&col(&|p| p.v_t_err_pct)),
        v_t_m_s: ErrorStats::of(&col(&|p| p.v_t_err_m_s)),
        v_k_m_s: ErrorStats::of(&col(&|p| p.v_k_err_m_s)),
    };
    let sum = |f: fn(&ImageSummary) -> usize| per_image.iter().map(f).sum::<usize>();
    let detectable = sum(|i| i.detectable);
    let detected = sum(|i| i.detected);
    let report = Report {
        kind: match s.kind {
            Kind::Exposure => "exposure",
            Kind::Rope => "rope",
            Kind::ImpactScreen => "impact-screen",
        }
        .into(),
        images: opts.images,
        detectable,
        detected,
        detection_rate: if detectable > 0 {
            detected as f64 / detectable as f64
        } else {
            0.0
        },
        trajectories: sum(|i| i.trajectories),
        matched: sum(|i| i.matched),
        false_detections: sum(|i| i.false_detections),
        duplicates: sum(|i| i.duplicates),
        errors,
        mean_speed_true: opt_mean(&col(&|p| p.speed_true)),
        mean_speed_measured: opt_mean(&col(&|p| p.speed_true.map(|_| p.speed_measured))),
        mean_omega_out_true_deg: opt_mean(&col(&|p| Some(p.omega_out_true_deg))),
        mean_omega_out_measured_deg: opt_mean(&col(&|p| Some(p.omega_out_measured_deg))),
        mean_speed_all_measured: opt_mean(&all_speed),
        mean_omega_out_all_measured_deg: opt_mean(&all_omega),
        mean_pipeline_ms: mean(&per_image.iter().map(|i| i.pipeline_ms).collect::<Vec<_>>()),
        per_image,
        pairs,
        false_lines,
    };
    Ok(ValidationRun { report, rig, first })
}
