//! One validation run: render a scenario's exposures, measure each with the
//! pipeline as a user would (image and rig file only), match the identified
//! trajectories to the truth streaks, and gather the errors.

use std::time::Instant;

use model::camera::{IdealPixel, Lens, RawPixel};
use model::limits::check_closed;
use model::pose::Rectification;
use model::rig::Rig;
use model::stats::mean;
use nalgebra::Point2;
use pipeline::{GrayImage, MeasureOptions, Measurement, Quality, Scratch, Trajectory};
use serde::{Deserialize, Serialize};
use sim::render::camera::RigPose;
use sim::render::{self, RenderedExposure};
use sim::scenario::{Kind, Scenario};
use spread::predict::MeasuredOutlet;

use crate::error::Error;
use crate::matching::{MatchOptions, Matching, Segment, match_lines};
use crate::stats::{ErrorStats, wrap_deg};
use crate::strict::{Angles, StrictOptions, StrictScore, strict_pairs};

/// Most exposures one run may render.
const MAX_IMAGES: usize = 10_000;
/// The highest first exposure index (`--first-image`): far past any
/// trial, and far from the index arithmetic's overflow.
pub const MAX_FIRST_IMAGE: usize = 1_000_000_000;
/// Most reference frames (`validate --reference-frames`, sweep files,
/// `render`): each is a whole rendered exposure, so the bound keeps a run's
/// rendering within a few dozen of them.
pub const MAX_REFERENCE_FRAMES: usize = 64;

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
    /// What the rig states about the camera's pose: the nominal
    /// straight-down belief (default) or the exact simulated pose.
    pub rig_pose: RigPose,
    /// Frames of the scene without flow ([`render::render_reference`]) the
    /// images' angular flow is measured against, averaged; 0 for none (the
    /// default). Only a scenario with a `[field]` uses them.
    pub reference_frames: usize,
    /// Replicates of the bootstrap over exposures of the prediction from
    /// images ([`crate::spread::bootstrap`]), scored against the trays; 0
    /// for none (the default). Only a scenario with a `[field]` uses it.
    pub bootstrap: usize,
}

impl Default for ValidateOptions {
    fn default() -> Self {
        ValidateOptions {
            images: 1,
            first_image: 0,
            measure: MeasureOptions::default(),
            matching: MatchOptions::default(),
            rig_pose: RigPose::Nominal,
            reference_frames: 0,
            bootstrap: 0,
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
    /// Whether the measured line is `ok` (what `measure` reports by
    /// default) rather than `ambiguous`; records written before it read as
    /// `ok`.
    #[serde(default = "yes")]
    pub ok: bool,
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
    /// Strict scoring: one-to-one matches within 0.15° of θ_out and 0.5° of
    /// θ_vane ([`crate::strict`]).
    pub strict: StrictScore,
    /// The same over the `ok` lines only (what `measure` writes without
    /// `--all`).
    #[serde(default)]
    pub strict_ok: StrictScore,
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
    /// With `[field]`: the spread pattern predicted and scored
    /// ([`crate::spread`]); absent otherwise.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub spread: Option<crate::spread::SpreadBlock>,
}

/// A run's report, plus the first exposure and its measurement for plots.
pub struct ValidationRun {
    pub report: Report,
    pub rig: Rig,
    pub first: Option<(GrayImage, Measurement)>,
    /// With `[field]`: the patterns behind `report.spread`.
    pub spread: Option<crate::spread::SpreadRun>,
}

/// Where the matching is done: the pipeline's measurement plane (ideal
/// pixels, of the virtual straight-down camera when the rig gives a pose,
/// docs/model.md §15), so that the examined ring is the pipeline's.
#[derive(Debug, Clone, Copy)]
struct MatchPlane {
    lens: Lens,
    rect: Option<Rectification>,
}

impl MatchPlane {
    fn of(rig: &Rig) -> Self {
        MatchPlane {
            lens: rig.lens(),
            rect: rig.rectification(),
        }
    }

    /// A real camera's ideal pixel in the plane.
    fn of_ideal(&self, p: [f64; 2]) -> Point2<f64> {
        let q = IdealPixel(Point2::new(p[0], p[1]));
        self.rect.map_or(q, |r| r.to_virtual(q)).0
    }

    /// A raw pixel in the plane.
    fn of_raw(&self, p: [f64; 2]) -> Point2<f64> {
        let q = self
            .lens
            .ideal_from_raw(RawPixel(Point2::new(p[0], p[1])))
            .0;
        self.of_ideal([q.x, q.y])
    }

    /// The disc centre in the plane.
    fn centre(&self, rig: &Rig) -> Point2<f64> {
        match &self.rect {
            Some(r) => r.disc_centre().0,
            None => self.lens.ideal_from_raw(rig.center_raw()).0,
        }
    }
}

fn truth_items(exposure: &RenderedExposure, plane: &MatchPlane) -> Vec<TruthItem> {
    let t = &exposure.truth;
    let mut items = Vec::new();
    for (id, g) in t.granules.iter().enumerate() {
        if let Some(s) = &g.streak {
            items.push(TruthItem {
                id,
                segment: Segment {
                    a: plane.of_raw(s.start_px),
                    b: plane.of_raw(s.end_px),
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
                    a: plane.of_raw(a),
                    b: plane.of_raw(b),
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

/// Scenario `kind` names, as `report.json` writes them.
pub fn kind_name(k: Kind) -> &'static str {
    match k {
        Kind::Exposure => "exposure",
        Kind::Rope => "rope",
        Kind::ImpactScreen => "impact-screen",
    }
}

/// One exposure rendered, with its image: what the measurement sees.
pub struct RenderedImage {
    pub index: usize,
    pub exposure: RenderedExposure,
    pub image: GrayImage,
    pub render_ms: f64,
}

/// Renders exposure `index` of `s` and converts it to the pipeline's image.
pub fn render_image(s: &Scenario, index: usize) -> Result<RenderedImage, Error> {
    let t_render = Instant::now();
    let exposure = render::render_exposure(s, index)?;
    let render_ms = t_render.elapsed().as_secs_f64() * 1e3;
    let image = GrayImage::from_dynamic(&exposure.image)?;
    Ok(RenderedImage {
        index,
        exposure,
        image,
        render_ms,
    })
}

/// One exposure measured from its image and a rig alone: `m` holds every
/// line, the ambiguous ones included (validate scores them all: keeping
/// the `ok` lines only costs far more recall than it gains precision, see
/// README), `ok` the `ok` ones (for the `strict_ok` figures).
struct Measured {
    m: Measurement,
    ok: Vec<Trajectory>,
    pipeline_ms: f64,
}

fn measure_image(
    x: &RenderedImage,
    rig: &Rig,
    opts: &MeasureOptions,
    scratch: &mut Scratch,
) -> Result<Measured, Error> {
    let t_measure = Instant::now();
    let every = MeasureOptions {
        keep_ambiguous: true,
        ..*opts
    };
    let m = pipeline::measure_with(scratch, &x.image, rig, &every)?;
    let pipeline_ms = t_measure.elapsed().as_secs_f64() * 1e3;
    let ok = m
        .trajectories
        .iter()
        .filter(|t| t.quality == Quality::Ok)
        .cloned()
        .collect();
    Ok(Measured { m, ok, pipeline_ms })
}

/// Where the truth is placed and the matching done: the plane of the rig
/// the scenario implies (with the run's pose choice), whatever rig the
/// measurement was given, so a perturbed rig never moves the truth.
struct TruthFrame {
    plane: MatchPlane,
    center: Point2<f64>,
    ring: (f64, f64),
    /// The measurement's rig has this frame's lens and pose, so its
    /// reported ideal pixels are in this plane's terms; otherwise its raw
    /// pixels (the only pixels both rigs agree on) are used.
    same_rig: bool,
}

impl TruthFrame {
    fn of(true_rig: &Rig, measure_rig: &Rig) -> TruthFrame {
        let plane = MatchPlane::of(true_rig);
        TruthFrame {
            plane,
            center: plane.centre(true_rig),
            ring: true_rig.ring_px(),
            same_rig: true_rig == measure_rig,
        }
    }

    /// The measured trajectories as segments in the matching plane.
    fn measured_segments(&self, m: &Measurement) -> Vec<Segment> {
        let seg = |p: &[[f64; 2]; 2], f: &dyn Fn([f64; 2]) -> Point2<f64>| Segment {
            a: f(p[0]),
            b: f(p[1]),
        };
        m.trajectories
            .iter()
            .map(|t| {
                if self.same_rig {
                    seg(&t.segment_ideal_px, &|p| self.plane.of_ideal(p))
                } else {
                    seg(&t.segment_raw_px, &|p| self.plane.of_raw(p))
                }
            })
            .collect()
    }
}

fn yes() -> bool {
    true
}

/// The errors of trajectory `t` against the truth item it explains.
fn pair_error(exposure: usize, t: &Trajectory, tr: &TruthItem) -> PairError {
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
    PairError {
        exposure,
        truth_id: tr.id,
        pixels: t.pixels,
        ok: t.quality == Quality::Ok,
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
    }
}

fn false_detection(exposure: usize, t: &Trajectory) -> FalseDetection {
    FalseDetection {
        exposure,
        theta_vane_deg: t.theta_vane_deg,
        theta_out_deg: t.theta_out_deg,
        speed: t.speed,
        pixels: t.pixels,
        segment_raw_px: t.segment_raw_px,
    }
}

/// What a run gathers, exposure by exposure, in exposure order.
#[derive(Default)]
struct Gathered {
    per_image: Vec<ImageSummary>,
    pairs: Vec<PairError>,
    false_lines: Vec<FalseDetection>,
    /// Speed and Ω_out of every measured trajectory, matched or not.
    all_speed: Vec<f64>,
    all_omega: Vec<f64>,
    strict: StrictGathered,
    strict_ok: StrictGathered,
    first: Option<(GrayImage, Measurement)>,
    /// The true outlet state of every detectable granule streak: what a
    /// perfect measurement of the exposures would give the spread
    /// prediction (its sampling floor).
    detectable_outlets: Vec<MeasuredOutlet>,
    /// Every granule streak's true vane angle and its share of the ring's
    /// width crossed during the exposure
    /// ([`crate::spread::ring_share`]): what the ring's light holds.
    ring_weights: Vec<(f64, f64)>,
}

/// What strict scoring gathers over the exposures.
#[derive(Default)]
struct StrictGathered {
    lines: usize,
    errors_deg: Vec<f64>,
    matched_vane_deg: Vec<f64>,
    detectable_vane_deg: Vec<f64>,
    /// error / sd of each strict match.
    z: Vec<f64>,
}

impl StrictGathered {
    /// One exposure: every measured line against every detectable streak.
    fn add(&mut self, trajectories: &[Trajectory], items: &[TruthItem], detectable: &[usize]) {
        let lines: Vec<Angles> = trajectories
            .iter()
            .map(|t| Angles {
                theta_out_deg: t.theta_out_deg,
                theta_vane_deg: t.theta_vane_deg,
            })
            .collect();
        let truths: Vec<Angles> = detectable
            .iter()
            .map(|&j| Angles {
                theta_out_deg: items[j].theta_out_deg,
                theta_vane_deg: items[j].theta_vane_deg,
            })
            .collect();
        for (i, j) in strict_pairs(&lines, &truths, &StrictOptions::default()) {
            let e = lines[i].theta_out_deg - truths[j].theta_out_deg;
            self.errors_deg.push(e);
            self.z.push(e / trajectories[i].theta_out_sd_deg);
            self.matched_vane_deg.push(lines[i].theta_vane_deg);
        }
        self.lines += lines.len();
        self.detectable_vane_deg
            .extend(truths.iter().map(|t| t.theta_vane_deg));
    }

    fn score(&self) -> StrictScore {
        StrictScore::of(
            &self.errors_deg,
            &self.matched_vane_deg,
            &self.detectable_vane_deg,
            self.lines,
            &StrictOptions::default(),
        )
        .with_z(&self.z)
    }
}

impl Gathered {
    /// Adds exposure `index`: its measurement `x`, its truth `items` and
    /// how the two matched.
    fn add(&mut self, x: &RenderedImage, measured: Measured, items: &[TruthItem], mt: &Matching) {
        let (index, m) = (x.index, &measured.m);
        self.pairs.extend(
            mt.pairs
                .iter()
                .map(|&(i, j)| pair_error(index, &m.trajectories[i], &items[j])),
        );
        self.false_lines.extend(
            mt.false_detections
                .iter()
                .map(|&i| false_detection(index, &m.trajectories[i])),
        );
        self.strict.add(&m.trajectories, items, &mt.detectable);
        self.strict_ok.add(&measured.ok, items, &mt.detectable);
        self.detectable_outlets
            .extend(mt.detectable.iter().filter_map(|&j| {
                let t = &items[j];
                t.velocity.map(|[v_r, v_t, v_k, _]| MeasuredOutlet {
                    theta_vane_deg: t.theta_vane_deg,
                    velocity: model::kinematics::OutletVelocity { v_r, v_t, v_k },
                })
            }));
        self.all_speed
            .extend(m.trajectories.iter().map(|t| t.speed));
        self.all_omega
            .extend(m.trajectories.iter().map(|t| t.omega_out_deg));
        self.per_image.push(ImageSummary {
            index,
            truth_streaks: items.len(),
            detectable: mt.detectable.len(),
            detected: mt.detected.len(),
            trajectories: m.trajectories.len(),
            matched: mt.pairs.len(),
            false_detections: mt.false_detections.len(),
            duplicates: mt.duplicates.len(),
            pipeline_ms: measured.pipeline_ms,
            render_ms: x.render_ms,
        });
        if self.first.is_none() {
            self.first = Some((x.image.clone(), measured.m));
        }
    }
}

/// One column of the pairs: the values `f` gives, in pair order.
fn column(pairs: &[PairError], f: impl Fn(&PairError) -> Option<f64>) -> Vec<f64> {
    pairs.iter().filter_map(f).collect()
}

fn error_summary(pairs: &[PairError]) -> ErrorSummary {
    let stats = |f: fn(&PairError) -> Option<f64>| ErrorStats::of(&column(pairs, f));
    ErrorSummary {
        theta_out_deg: stats(|p| Some(p.theta_out_err_deg)),
        theta_vane_deg: stats(|p| Some(p.theta_vane_err_deg)),
        omega_out_deg: stats(|p| Some(p.omega_out_err_deg)),
        speed_pct: stats(|p| p.speed_err_pct),
        speed_m_s: stats(|p| p.speed_err_m_s),
        v_r_pct: stats(|p| p.v_r_err_pct),
        v_r_m_s: stats(|p| p.v_r_err_m_s),
        v_t_pct: stats(|p| p.v_t_err_pct),
        v_t_m_s: stats(|p| p.v_t_err_m_s),
        v_k_m_s: stats(|p| p.v_k_err_m_s),
    }
}

impl Gathered {
    /// The whole run's report: totals, error statistics and means.
    fn into_report(self, kind: &str, images: usize) -> Report {
        let per_image = self.per_image;
        let pairs = self.pairs;
        let sum = |f: fn(&ImageSummary) -> usize| per_image.iter().map(f).sum::<usize>();
        let detectable = sum(|i| i.detectable);
        let detected = sum(|i| i.detected);
        let pipeline_ms: Vec<f64> = per_image.iter().map(|i| i.pipeline_ms).collect();
        Report {
            kind: kind.into(),
            images,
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
            strict: self.strict.score(),
            strict_ok: self.strict_ok.score(),
            errors: error_summary(&pairs),
            mean_speed_true: mean(&column(&pairs, |p| p.speed_true)),
            mean_speed_measured: mean(&column(&pairs, |p| p.speed_true.map(|_| p.speed_measured))),
            mean_omega_out_true_deg: mean(&column(&pairs, |p| Some(p.omega_out_true_deg))),
            mean_omega_out_measured_deg: mean(&column(&pairs, |p| Some(p.omega_out_measured_deg))),
            mean_speed_all_measured: mean(&self.all_speed),
            mean_omega_out_all_measured_deg: mean(&self.all_omega),
            mean_pipeline_ms: mean(&pipeline_ms).unwrap_or(0.0),
            per_image,
            pairs,
            false_lines: self.false_lines,
            spread: None,
        }
    }
}

/// Renders, measures and matches `opts.images` exposures of `s`, with
/// the rig the scenario implies. `progress` is called after each exposure
/// with the number done.
///
/// The stages, per exposure: render it (with its truth), measure the image
/// with the rig alone, turn the truth into streaks in ideal pixels, match;
/// then gather everything into the report.
pub fn validate_scenario(
    s: &Scenario,
    opts: &ValidateOptions,
    progress: &(dyn Fn(usize) + Sync),
) -> Result<ValidationRun, Error> {
    validate_scenario_with_rig(s, opts, None, progress)
}

/// [`validate_scenario`], measuring with `measure_rig` instead of the rig
/// the scenario implies (a user's own, or a perturbed one); the truth is
/// still placed with the scenario's true camera.
pub fn validate_scenario_with_rig(
    s: &Scenario,
    opts: &ValidateOptions,
    measure_rig: Option<&Rig>,
    progress: &(dyn Fn(usize) + Sync),
) -> Result<ValidationRun, Error> {
    check_run(s, opts)?;
    let opts = &measure_options_for(s, opts);
    let true_rig = render::camera::rig_for_pose(s, opts.rig_pose)?;
    let rig = measure_rig.copied().unwrap_or(true_rig);
    let frame = TruthFrame::of(&true_rig, &rig);
    let mut gathered = Gathered::default();
    // One set of buffers for every exposure: no fresh pages per image.
    let mut scratch = Scratch::default();
    let mut spread_inputs = crate::spread::ImageInputs {
        bootstrap_replicates: opts.bootstrap,
        ..Default::default()
    };
    if s.field.is_some() && opts.reference_frames > 0 {
        spread_inputs.reference = Some(reference_frame(s, opts.reference_frames)?);
        spread_inputs.reference_frames = opts.reference_frames;
    }
    for k in 0..opts.images {
        let x = render_image(s, opts.first_image + k)?;
        let measured = measure_image(&x, &rig, &opts.measure, &mut scratch)?;
        if s.field.is_some() {
            spread_inputs.add(&x.image, &rig, &measured.m.trajectories)?;
        }
        gathered.score(&x, measured, &frame, &opts.matching);
        progress(k + 1);
    }
    let first = gathered.first.take();
    spread_inputs.detectable = std::mem::take(&mut gathered.detectable_outlets);
    spread_inputs.ring = std::mem::take(&mut gathered.ring_weights);
    let mut report = gathered.into_report(kind_name(s.kind), opts.images);
    let spread = crate::spread::spread_run(s, &rig, &spread_inputs)?;
    report.spread = spread.as_ref().map(|r| r.block.clone());
    Ok(ValidationRun {
        report,
        rig,
        first,
        spread,
    })
}

/// The mean of `n` frames of `s` without flow, as the measurement reads
/// them (one rendered frame held at a time).
fn reference_frame(s: &Scenario, n: usize) -> Result<GrayImage, Error> {
    let mut mean = pipeline::flow::FrameMean::default();
    for k in 0..n {
        mean.add(&GrayImage::from_dynamic(
            &render::render_reference(s, k)?.image,
        )?)?;
    }
    Ok(mean.mean()?)
}

/// The options a scenario is measured with: a rope is straight, so its
/// lines get no correction for gravity's bend (`measure --straight`).
fn measure_options_for(s: &Scenario, opts: &ValidateOptions) -> ValidateOptions {
    let mut o = *opts;
    if s.kind == Kind::Rope {
        o.measure.ballistic = false;
    }
    o
}

/// The scenario and the exposure count, checked before anything renders.
fn check_run(s: &Scenario, opts: &ValidateOptions) -> Result<(), Error> {
    s.validate()?;
    check_closed("images", opts.images as f64, 1.0, MAX_IMAGES as f64)?;
    check_closed(
        "first_image",
        opts.first_image as f64,
        0.0,
        MAX_FIRST_IMAGE as f64,
    )?;
    check_closed(
        "reference_frames",
        opts.reference_frames as f64,
        0.0,
        MAX_REFERENCE_FRAMES as f64,
    )?;
    check_closed(
        "bootstrap",
        opts.bootstrap as f64,
        0.0,
        crate::spread::bootstrap::MAX_REPLICATES as f64,
    )?;
    // Refused before anything renders: a draw needs two exposures.
    if opts.bootstrap > 0 && opts.images < 2 {
        return Err(model::Error::invalid(
            "bootstrap",
            format!("{} replicates over {} image", opts.bootstrap, opts.images),
            "at least 2 images (--images) to draw from",
        )
        .into());
    }
    Ok(())
}

/// Renders `opts.images` exposures of `s` once, to be measured with several
/// rigs ([`score_rendered`]); in parallel, in index order.
pub fn render_images(s: &Scenario, opts: &ValidateOptions) -> Result<Vec<RenderedImage>, Error> {
    use rayon::prelude::*;
    check_run(s, opts)?;
    (0..opts.images)
        .into_par_iter()
        .map(|k| render_image(s, opts.first_image + k))
        .collect()
}

/// Measures already rendered exposures of `s` with `rig` and scores them
/// against their truth, as [`validate_scenario_with_rig`] would; `scratch`
/// is reused across the exposures.
pub fn score_rendered(
    s: &Scenario,
    images: &[RenderedImage],
    rig: &Rig,
    opts: &ValidateOptions,
    scratch: &mut Scratch,
) -> Result<Report, Error> {
    let opts = &measure_options_for(s, opts);
    let frame = TruthFrame::of(&render::camera::rig_for_pose(s, opts.rig_pose)?, rig);
    let mut gathered = Gathered::default();
    for x in images {
        let measured = measure_image(x, rig, &opts.measure, scratch)?;
        gathered.score(x, measured, &frame, &opts.matching);
    }
    Ok(gathered.into_report(kind_name(s.kind), images.len()))
}

impl Gathered {
    /// Matches one measured exposure to its truth and adds it.
    fn score(
        &mut self,
        x: &RenderedImage,
        measured: Measured,
        frame: &TruthFrame,
        matching: &MatchOptions,
    ) {
        let items = truth_items(&x.exposure, &frame.plane);
        self.ring_weights.extend(
            items
                .iter()
                .filter(|i| i.velocity.is_some())
                .filter_map(|i| {
                    let w = crate::spread::ring_share(
                        i.segment.a,
                        i.segment.b,
                        frame.center,
                        frame.ring,
                    );
                    (w > 0.0).then_some((i.theta_vane_deg, w))
                }),
        );
        let streaks: Vec<Segment> = items.iter().map(|i| i.segment).collect();
        let mt = match_lines(
            &frame.measured_segments(&measured.m),
            &streaks,
            (frame.center, frame.ring.0, frame.ring.1),
            matching,
        );
        self.add(x, measured, &items, &mt);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn vane_angle_errors_wrap_to_a_half_open_turn() {
        assert_eq!(wrap_deg(190.0), -170.0);
        assert_eq!(wrap_deg(-190.0), 170.0);
        assert_eq!(wrap_deg(180.0), -180.0);
        assert_eq!(wrap_deg(-180.0), -180.0);
        assert_eq!(wrap_deg(359.5), -0.5);
    }

    #[test]
    fn the_image_count_is_range_checked_by_name() {
        let s = Scenario::from_toml_str(crate::checks::ROPE_CONCAVE).unwrap();
        let opts = ValidateOptions {
            images: 0,
            ..ValidateOptions::default()
        };
        let e = validate_scenario(&s, &opts, &|_| {}).err().unwrap();
        assert_eq!(
            e.to_string(),
            "images = 0 is out of range: allowed [1, 10000]"
        );
    }

    #[test]
    fn pair_errors_are_measured_minus_true() {
        let tr = TruthItem {
            id: 7,
            segment: Segment {
                a: Point2::new(0.0, 0.0),
                b: Point2::new(1.0, 0.0),
            },
            theta_vane_deg: 350.0,
            theta_out_deg: 20.0,
            omega_out_deg: 3.0,
            velocity: Some([10.0, 30.0, 2.0, 40.0]),
        };
        let t = Trajectory {
            theta_vane_deg: 10.0,
            theta_out_im_deg: 0.0,
            theta_out_deg: 21.0,
            omega_out_deg: 2.5,
            v_r: 11.0,
            v_t: 27.0,
            v_k: 2.5,
            speed: 42.0,
            rho_px: 0.0,
            theta_t_deg: 0.0,
            pixels: 99,
            rms_px: 0.0,
            segment_raw_px: [[0.0; 2]; 2],
            segment_ideal_px: [[0.0; 2]; 2],
            ejection_point_ideal_px: [0.0; 2],
            theta_out_sd_deg: 0.0,
            overlap: 0,
            quality: Default::default(),
        };
        let p = pair_error(3, &t, &tr);
        assert_eq!((p.exposure, p.truth_id, p.pixels), (3, 7, 99));
        assert_eq!(p.theta_out_err_deg, 1.0);
        // 10° − 350° is −340°, which is +20° once wrapped.
        assert_eq!(p.theta_vane_err_deg, 20.0);
        assert_eq!(p.omega_out_err_deg, -0.5);
        assert_eq!(p.speed_err_m_s, Some(2.0));
        assert_eq!(p.speed_err_pct, Some(5.0));
        assert_eq!(p.v_r_err_pct, Some(10.0));
        assert_eq!(p.v_t_err_pct, Some(-10.0));
        assert_eq!(p.v_k_err_m_s, Some(0.5));
        // A rope has no velocity: no speed errors at all.
        let rope = pair_error(
            0,
            &t,
            &TruthItem {
                velocity: None,
                ..tr
            },
        );
        assert_eq!((rope.speed_true, rope.speed_err_pct), (None, None));
    }

    #[test]
    fn ropes_are_all_strictly_matched() {
        // Taut ropes of known angles, well apart: every one is found within
        // the strict tolerance, and no line is spare.
        let s = Scenario::from_toml_str(crate::checks::ROPE_CONCAVE).unwrap();
        let ropes = s.rope.as_ref().unwrap().theta_vane_deg.len();
        let run = validate_scenario(&s, &ValidateOptions::default(), &|_| {}).unwrap();
        let st = run.report.strict;
        assert_eq!(st.detectable, ropes, "{st:?}");
        assert_eq!((st.matched, st.lines), (ropes, ropes), "{st:?}");
        assert_eq!((st.strict_recall, st.strict_precision), (1.0, 1.0));
        // The rope check's own bound (its largest |Δθ_out| is 0.011°).
        assert!(st.theta_out_max_deg < 0.05, "{st:?}");
    }

    #[test]
    fn a_streak_is_detectable_in_the_ring_the_scenario_examines() {
        // The scenario's [measurement] is its rig's, and the truth is
        // counted in that ring: a ring 30 px wide just outside the tips
        // holds under 60 px of each rope, which leaves them at 55° from
        // the radius (30 px / cos 55° = 52 px), so none is detectable,
        // where the default ring holds all five.
        let text = format!(
            "{}\n[measurement]\nring_width_px = 30.0\n",
            crate::checks::ROPE_CONCAVE
        );
        let s = Scenario::from_toml_str(&text).unwrap();
        let run = validate_scenario(&s, &ValidateOptions::default(), &|_| {}).unwrap();
        assert_eq!(run.report.strict.detectable, 0, "{:?}", run.report.strict);
    }
}
