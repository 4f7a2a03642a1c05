//! The spread pattern validated (docs/model.md §16): for a scenario with a
//! `[field]`, the prediction made from its rendered images (the path of
//! `spreadcam spread`: each exposure's lines and angular flow,
//! `spread::predict::predict_measured`) and the prediction from its *true*
//! outlet states (`sim::field::outlet_states` fed to
//! `spread::predict::predict`, no image: flight and sampling error alone)
//! are both scored against the simulated tray test of the same scenario
//! (`sim::field::throw` binned by [`disc_pattern`], exactly as
//! `spreadcam trays` bins it); so is a third, from a perfect measurement
//! of the same exposures (every granule the ring's light holds, counted
//! by its share of the ring's width, and the detectable streaks at their
//! true outlet states, [`ImageInputs::predict_detectable`]): the floor the
//! exposures themselves set; and a fourth, from the measured lines with
//! that true flow ([`ImageInputs::predict_true_flow`]), which splits the
//! images' error between the flow estimator and the measured velocities.
//!
//! - [`scenario_config`]: the scenario → the `spread::config::Resolved` an
//!   operator of that run would write (material with its overrides, mass
//!   flow per disc, `[field]`, `[trays]`, widths 12 to 36 m by 0.5 m).
//! - [`predict_from_flow`]: measured lines and a combined flow table →
//!   the prediction, the one path of `spreadcam spread` and validate.
//! - [`ImageInputs`]: what each measured exposure gives the prediction
//!   (and its detectable streaks and ring crossings, for the floor);
//!   [`ring_share`], [`ring_shares`].
//! - [`score`] → [`PatternScore`]: pattern correlation, normalised RMS
//!   difference, ΔCV per width and mode, working widths and intervals.
//! - [`spread_run`] → [`SpreadRun`]: the three patterns and the
//!   [`SpreadBlock`] of `report.json`.

use std::time::Instant;

use serde::{Deserialize, Serialize};

use model::field::Disc;
use model::rig::Rig;
use nalgebra::Point2;
use pipeline::flow::{
    DEFAULT_FLOW_BIN_DEG, FlowTable, angular_flow, bin_count, bin_of_deg, shares_of,
};
use pipeline::{GrayImage, Trajectory};
use sim::field::{GROUND_STEP_S, Throw, outlet_states, throw};
use sim::scenario::Scenario;
use spread::config::{FlightConfig, MaterialConfig, Resolved, SpreadConfig, TraysConfig};
use spread::overlap::{CvPoint, Mode, admissible_intervals, cv_curve, working_width};
use spread::predict::{
    FlowEstimates, FlowShare, MeasuredOutlet, MeasuredPrediction, OutletState, Prediction, predict,
    predict_measured, smooth_outlets,
};
use spread::summary::CV_LIMIT_PCT;
use spread::trays::{Pattern, TrayRow};

use crate::error::Error;

/// Most true outlet states the "from true states" prediction flies (each
/// over every size node and disc): the first drops of the tray test's own.
pub const MAX_PREDICTED_STATES: usize = 100_000;

/// The scenario as an operator's SPREAD.toml would state it: the
/// scenario's material (preset and overrides resolved), air, gravity,
/// wind, mass flow per disc, `[field]` and `[trays]`, the widths 12 to
/// 36 m by 0.5 m, the sim's own ground-flight step. `None` without
/// `[field]`.
pub fn scenario_config(s: &Scenario) -> Result<Option<Resolved>, Error> {
    let Some(field) = s.field else {
        return Ok(None);
    };
    let m = s.granules.resolve();
    let trays = s.trays.unwrap_or_default();
    let cfg = SpreadConfig {
        material: MaterialConfig {
            preset: None,
            density_kg_per_m3: Some(m.density_kg_per_m3),
            diameter_mean_mm: Some(m.diameter_mean_mm),
            diameter_sd_mm: Some(m.diameter_sd_mm),
            sieve: None,
            drag_coefficient: Some(m.drag_coefficient),
            air_density_kg_per_m3: s.flight.air_density_kg_per_m3,
        },
        mass_flow_kg_per_s: s.feed.mass_flow_kg_per_s,
        field,
        trays: TraysConfig {
            size_m: trays.size_m,
            span_m: trays.span_m,
        },
        working_widths_m: Default::default(),
        flight: FlightConfig {
            step_ms: GROUND_STEP_S * 1e3,
            gravity_m_s2: s.flight.gravity_m_s2,
            wind_m_s: s.flight.wind_m_s,
            ..FlightConfig::default()
        },
        flow: Default::default(),
    };
    Ok(Some(cfg.resolve()?))
}

/// One disc's single pass of a tray test: its granules' landings binned
/// into `row`, scaled to `mass_flow_kg_per_s` and the field's forward
/// speed. A granule still in the air after the flight-time limit lands
/// nowhere: its mass counts as thrown, off the row. `spreadcam trays` bins
/// with this very function.
pub fn disc_pattern(row: TrayRow, t: &Throw, disc: Disc, mass_flow_kg_per_s: f64) -> Pattern {
    let landings = t.landed.iter().filter(|l| l.disc == disc).map(|l| {
        let y = l.landing_m.map_or(f64::INFINITY, |p| p[1]);
        (y, l.mass_kg)
    });
    Pattern::from_landings(row, landings, mass_flow_kg_per_s, t.field.forward_speed_m_s)
}

/// The sum of several single passes on one row.
fn sum(patterns: &[Pattern]) -> Pattern {
    patterns[1..]
        .iter()
        .fold(patterns[0].clone(), |acc, p| acc.plus(p))
}

/// A measured line as the prediction takes it.
pub fn measured_outlet(t: &Trajectory) -> MeasuredOutlet {
    MeasuredOutlet {
        theta_vane_deg: t.theta_vane_deg,
        velocity: model::kinematics::OutletVelocity {
            v_r: t.v_r,
            v_t: t.v_t,
            v_k: t.v_k,
        },
    }
}

/// A flow table's bins with their light shares.
pub fn flow_shares(flow: &FlowTable) -> Vec<FlowShare> {
    flow.bins
        .iter()
        .map(|b| FlowShare {
            theta_vane_lo_deg: b.theta_vane_lo_deg,
            theta_vane_hi_deg: b.theta_vane_hi_deg,
            mass_share: b.mass_share,
        })
        .collect()
}

/// The prediction from measured lines and their combined flow table, as
/// `spreadcam spread` and the validation both make it: every estimator's
/// shares of `flow` ([`FlowEstimates`]), `cfg`'s estimator chosen by
/// `spread::predict::predict_measured`.
pub fn predict_from_flow(
    lines: &[MeasuredOutlet],
    flow: &FlowTable,
    cfg: &Resolved,
    rig: &Rig,
) -> Result<MeasuredPrediction, model::Error> {
    let (light, counts, crossings, corrected, streak) = (
        flow_shares(flow),
        flow.line_shares(),
        flow.crossing_shares(),
        flow.corrected_line_shares(),
        flow.streak_light_shares(),
    );
    predict_measured(
        lines,
        &FlowEstimates {
            light: &light,
            lines: &counts,
            crossings: &crossings,
            corrected_lines: &corrected,
            streak_light: &streak,
        },
        cfg,
        rig.disc.vane_radius_m,
        rig.disc.sense,
    )
}

/// What the measured exposures give the prediction from images: each
/// one's lines and angular flow table; and, for the sampling floor, the
/// true outlet states of their detectable streaks.
#[derive(Debug, Clone, Default)]
pub struct ImageInputs {
    /// Each exposure's lines and angular flow table, in order.
    pub exposures: Vec<bootstrap::Exposure>,
    /// Every detectable granule streak of the exposures (long enough
    /// inside the ring, validate's own definition), with its true outlet
    /// state.
    pub detectable: Vec<MeasuredOutlet>,
    /// Every granule streak crossing the ring: its true vane angle and its
    /// share of the ring's width crossed during the exposure
    /// ([`ring_share`]).
    pub ring: Vec<(f64, f64)>,
    /// The reference frame the angular flow is measured against (the
    /// scene without flow, `spreadcam spread --background`), and how many
    /// frames it averages (0: none).
    pub reference: Option<GrayImage>,
    pub reference_frames: usize,
    /// Replicates of the bootstrap over exposures to score (0: none).
    pub bootstrap_replicates: usize,
}

impl ImageInputs {
    /// Adds one measured exposure (as `spreadcam spread` measures it).
    pub fn add(&mut self, image: &GrayImage, rig: &Rig, lines: &[Trajectory]) -> Result<(), Error> {
        let flow = angular_flow(
            image,
            self.reference.as_ref(),
            rig,
            lines,
            DEFAULT_FLOW_BIN_DEG,
        )?;
        self.exposures.push(bootstrap::Exposure {
            lines: lines.iter().map(measured_outlet).collect(),
            flow,
        });
        Ok(())
    }

    /// The prediction from these exposures with `cfg` (its estimator),
    /// with the shares that weighted it.
    pub fn predict(&self, cfg: &Resolved, rig: &Rig) -> Result<MeasuredPrediction, Error> {
        let (lines, flow) = bootstrap::pooled(&self.exposures).ok_or_else(|| {
            model::Error::invalid("flow tables", "none or different bins", "one bin layout")
        })?;
        Ok(predict_from_flow(&lines, &flow, cfg, rig)?)
    }

    /// The prediction a perfect measurement of these exposures would make:
    /// the angular flow the ring's light holds, every granule counted by
    /// its share of the ring's width crossed ([`ring_shares`]), carried by the
    /// detectable streaks at their true outlet states through
    /// `smooth_outlets` and `predict` exactly as the measured lines are.
    /// What it misses is the exposures' own sampling: the few hundred
    /// granules each one's ring holds.
    pub fn predict_detectable(&self, cfg: &Resolved, rig: &Rig) -> Option<Prediction> {
        self.with_true_flow(&self.detectable, cfg, rig)
    }

    /// The prediction from the measured lines with the true angular flow
    /// of these exposures (as [`ImageInputs::predict_detectable`] takes
    /// it) in place of the flow estimated from their light: against the
    /// images' figures, what the flow estimator costs; against the floor,
    /// what the lines' measured outlet velocities cost.
    pub fn predict_true_flow(&self, cfg: &Resolved, rig: &Rig) -> Option<Prediction> {
        let lines: Vec<MeasuredOutlet> = self
            .exposures
            .iter()
            .flat_map(|e| e.lines.iter().copied())
            .collect();
        self.with_true_flow(&lines, cfg, rig)
    }

    /// The exposures' true angular flow: the ring's shares
    /// ([`ring_shares`] of [`ImageInputs::ring`] in the flow's bins).
    pub fn true_flow(&self) -> Vec<FlowShare> {
        ring_shares(&self.ring, DEFAULT_FLOW_BIN_DEG)
    }

    /// `outlets` carried with the exposures' true flow
    /// ([`ImageInputs::true_flow`]) through `smooth_outlets` and `predict`,
    /// as the measured lines are.
    fn with_true_flow(
        &self,
        outlets: &[MeasuredOutlet],
        cfg: &Resolved,
        rig: &Rig,
    ) -> Option<Prediction> {
        let shares = self.true_flow();
        let (states, _) = smooth_outlets(outlets, &shares, rig.disc.vane_radius_m, rig.disc.sense);
        (!states.is_empty()).then(|| predict(&states, cfg))
    }
}

/// The share of the ring `(inner, outer)` (radii about `centre`) that the
/// segment `a`–`b` crosses radially: the radii it covers inside the ring
/// over the ring's width. 1 for a streak crossing the whole ring, the
/// fraction of the width for one starting or ending inside it. The
/// distance to the centre falls then rises along a segment, so it is
/// split at the point nearest the centre into two monotone pieces.
pub fn ring_share(
    a: Point2<f64>,
    b: Point2<f64>,
    centre: Point2<f64>,
    (r0, r1): (f64, f64),
) -> f64 {
    if r1 <= r0 {
        return 0.0;
    }
    let d = b - a;
    let len2 = d.norm_squared();
    let s = if len2 > 0.0 {
        ((centre - a).dot(&d) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let near = a + d * s;
    let inside = |p: Point2<f64>, q: Point2<f64>| {
        let (x, y) = ((p - centre).norm(), (q - centre).norm());
        (x.max(y).min(r1) - x.min(y).max(r0)).max(0.0)
    };
    (inside(a, near) + inside(near, b)) / (r1 - r0)
}

/// Bins of `bin_deg` around the circle, each with its share of the
/// weights of `(vane angle in degrees, weight)` pairs.
pub fn ring_shares(weights: &[(f64, f64)], bin_deg: f64) -> Vec<FlowShare> {
    let n = bin_count(bin_deg);
    let mut w = vec![0.0; n];
    for &(theta, x) in weights {
        w[bin_of_deg(theta, bin_deg, n)] += x;
    }
    shares_of(w)
        .into_iter()
        .enumerate()
        .map(|(i, mass_share)| FlowShare {
            theta_vane_lo_deg: i as f64 * bin_deg,
            theta_vane_hi_deg: (i + 1) as f64 * bin_deg,
            mass_share,
        })
        .collect()
}

/// A figure for each driving mode.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ByMode<T> {
    pub racetrack: T,
    pub to_and_fro: T,
}

impl<T> ByMode<T> {
    fn of(f: impl Fn(Mode) -> T) -> Self {
        ByMode {
            racetrack: f(Mode::Racetrack),
            to_and_fro: f(Mode::ToAndFro),
        }
    }
}

/// The CV of the truth and of a prediction at one width, %.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CvPair {
    pub working_width_m: f64,
    pub truth_pct: ByMode<Option<f64>>,
    pub predicted_pct: ByMode<Option<f64>>,
    /// |predicted − truth|, percentage points.
    pub abs_diff_pts: ByMode<Option<f64>>,
}

/// One prediction scored against the simulated trays.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PatternScore {
    /// Pearson correlation over the trays of the total single pass.
    pub correlation: Option<f64>,
    /// RMS difference over the mean truth, over the trays where either is
    /// non-zero.
    pub normalised_rms: Option<f64>,
    /// The largest |ΔCV| over the widths, percentage points.
    pub max_abs_dcv_pts: ByMode<Option<f64>>,
    pub working_width_m: ByMode<Option<f64>>,
    /// Predicted − truth working width, m.
    pub working_width_err_m: ByMode<Option<f64>>,
    pub admissible_intervals_m: ByMode<Vec<[f64; 2]>>,
    pub cv: Vec<CvPair>,
}

impl PatternScore {
    /// The largest |ΔCV| of both driving modes, percentage points (`None`
    /// when either mode has none).
    pub fn max_abs_dcv_both_pts(&self) -> Option<f64> {
        let m = self.max_abs_dcv_pts;
        Some(m.racetrack?.max(m.to_and_fro?))
    }
}

/// Pearson's correlation of two equally long series.
pub fn correlation(a: &[f64], b: &[f64]) -> Option<f64> {
    let (ma, mb) = (model::stats::mean(a)?, model::stats::mean(b)?);
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (x, y) in a.iter().zip(b) {
        sab += (x - ma) * (y - mb);
        saa += (x - ma) * (x - ma);
        sbb += (y - mb) * (y - mb);
    }
    (saa > 0.0 && sbb > 0.0).then(|| sab / (saa * sbb).sqrt())
}

/// RMS of `b − a` over the mean of `a`, both over the entries where either
/// is non-zero.
pub fn normalised_rms(a: &[f64], b: &[f64]) -> Option<f64> {
    let kept: Vec<(f64, f64)> = a
        .iter()
        .zip(b)
        .filter(|(x, y)| **x != 0.0 || **y != 0.0)
        .map(|(x, y)| (*x, *y))
        .collect();
    let n = kept.len() as f64;
    let mean = kept.iter().map(|k| k.0).sum::<f64>() / n;
    let rms = (kept.iter().map(|k| (k.1 - k.0).powi(2)).sum::<f64>() / n).sqrt();
    (!kept.is_empty() && mean > 0.0).then(|| rms / mean)
}

/// Scores `predicted` against `truth` (the same row) over `widths_m`.
pub fn score(
    truth: &Pattern,
    predicted: &Pattern,
    widths_m: &[f64],
) -> Result<PatternScore, Error> {
    let (t, p) = (&truth.rate_kg_per_m2, &predicted.rate_kg_per_m2);
    let ct = cv_curve(truth, widths_m)?;
    let cp = cv_curve(predicted, widths_m)?;
    let pick = |c: &CvPoint, m: Mode| match m {
        Mode::Racetrack => c.cv_racetrack_pct,
        Mode::ToAndFro => c.cv_to_and_fro_pct,
    };
    let cv: Vec<CvPair> = ct
        .iter()
        .zip(&cp)
        .map(|(a, b)| CvPair {
            working_width_m: a.working_width_m,
            truth_pct: ByMode::of(|m| pick(a, m)),
            predicted_pct: ByMode::of(|m| pick(b, m)),
            abs_diff_pts: ByMode::of(|m| Some((pick(b, m)? - pick(a, m)?).abs())),
        })
        .collect();
    let max_abs = |m: Mode| {
        cv.iter()
            .map(|c| match m {
                Mode::Racetrack => c.abs_diff_pts.racetrack,
                Mode::ToAndFro => c.abs_diff_pts.to_and_fro,
            })
            .try_fold(0.0_f64, |acc, d| Some(acc.max(d?)))
    };
    let ww = |c: &[CvPoint], m: Mode| working_width(c, m, CV_LIMIT_PCT);
    Ok(PatternScore {
        correlation: correlation(t, p),
        normalised_rms: normalised_rms(t, p),
        max_abs_dcv_pts: ByMode::of(max_abs),
        working_width_m: ByMode::of(|m| ww(&cp, m)),
        working_width_err_m: ByMode::of(|m| Some(ww(&cp, m)? - ww(&ct, m)?)),
        admissible_intervals_m: ByMode::of(|m| admissible_intervals(&cp, m, CV_LIMIT_PCT)),
        cv,
    })
}

/// The simulated tray test's own figures.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TraysTruth {
    pub granules_per_disc: usize,
    pub seed: u64,
    pub working_width_m: ByMode<Option<f64>>,
    pub admissible_intervals_m: ByMode<Vec<[f64; 2]>>,
}

/// `report.json`'s `spread` block.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SpreadBlock {
    pub discs: u8,
    pub cv_limit_pct: f64,
    pub trays: TraysTruth,
    /// The prediction from the first true outlet states of the tray test.
    pub from_true_states: PatternScore,
    pub true_states: usize,
    /// The prediction from the rendered images (absent with no line).
    pub from_images: Option<PatternScore>,
    /// Why there is no prediction from images.
    pub from_images_error: Option<String>,
    /// The prediction a perfect measurement of the same exposures would
    /// make: the angular flow of every granule the ring holds, carried by
    /// the detectable streaks at their true outlet states
    /// ([`ImageInputs::predict_detectable`]), the floor of the images'
    /// figures set by the granules the exposures hold.
    #[serde(default)]
    pub from_detectable_streaks: Option<PatternScore>,
    /// (0 in a record written before the floor was reported.)
    #[serde(default)]
    pub detectable_streaks: usize,
    /// The prediction from the measured lines with the exposures' true
    /// angular flow ([`ImageInputs::predict_true_flow`]): between it and
    /// `from_images`, the flow estimator's error; between it and
    /// `from_detectable_streaks`, the measured outlet velocities' (absent
    /// in a record written before it was reported).
    #[serde(default)]
    pub from_true_flow: Option<PatternScore>,
    pub flow_estimator: String,
    /// Frames of the scene without flow the images' angular flow was
    /// measured against (`validate --reference-frames`; 0: none, as in a
    /// record written before the option).
    #[serde(default)]
    pub reference_frames: usize,
    /// The angular flow bin by bin ([`flow_bins`]; empty in a record
    /// written before it was reported).
    #[serde(default)]
    pub flow_bins: Vec<FlowBinScore>,
    /// The bootstrap over exposures of the prediction from images, against
    /// the trays (`validate --bootstrap`; absent without it, as in a record
    /// written before the option).
    #[serde(default)]
    pub bootstrap: Option<bootstrap::BootstrapScore>,
    pub trays_s: f64,
    pub true_states_s: f64,
    pub images_s: f64,
}

/// One vane-angle bin of the angular flow: the images' estimate beside
/// the flow itself and beside what the exposures held, so that a bias of
/// the estimator shows bin by bin (the max |ΔCV| folds every bin's error
/// into one figure, which moves by points between sets of exposures).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FlowBinScore {
    pub theta_vane_lo_deg: f64,
    pub theta_vane_hi_deg: f64,
    /// Mass share of the true outlet states the `from_true_states`
    /// prediction flies (the flow itself, ±1–2 % of sampling per bin).
    pub true_share: f64,
    /// Share of the granules crossing the ring during the exposures, each
    /// counted by the share of the ring's width it crosses (the floor's
    /// flow: what these exposures hold).
    pub ring_share: f64,
    /// The images' estimate: the chosen estimator's share, the one
    /// `spread` writes to flow.csv (absent without a prediction from
    /// images).
    pub estimated_share: Option<f64>,
}

/// The bins where any of the three shares is positive, in order.
pub fn flow_bins(
    true_shares: &[FlowShare],
    ring: &[FlowShare],
    estimated: Option<&[FlowShare]>,
) -> Vec<FlowBinScore> {
    true_shares
        .iter()
        .zip(ring)
        .enumerate()
        .map(|(i, (t, r))| FlowBinScore {
            theta_vane_lo_deg: t.theta_vane_lo_deg,
            theta_vane_hi_deg: t.theta_vane_hi_deg,
            true_share: t.mass_share,
            ring_share: r.mass_share,
            estimated_share: estimated.and_then(|e| e.get(i)).map(|e| e.mass_share),
        })
        .filter(|b| {
            b.true_share > 0.0 || b.ring_share > 0.0 || b.estimated_share.is_some_and(|e| e > 0.0)
        })
        .collect()
}

/// The three single passes and the block.
#[derive(Debug, Clone, PartialEq)]
pub struct SpreadRun {
    pub truth: Pattern,
    pub from_true_states: Pattern,
    pub from_images: Option<Pattern>,
    pub block: SpreadBlock,
}

/// The simulated tray test of `s` ([`disc_pattern`] per disc, summed).
pub fn tray_truth(
    s: &Scenario,
    cfg: &Resolved,
    granules: usize,
    seed: u64,
) -> Result<Pattern, Error> {
    let t = throw(s, &cfg.field, granules, seed, &|_| {})?;
    let discs: Vec<Pattern> = cfg
        .field
        .disc_list()
        .iter()
        .map(|&d| disc_pattern(cfg.row, &t, d, cfg.mass_flow_per_disc_kg_per_s))
        .collect();
    Ok(sum(&discs))
}

/// The prediction from the scenario's first `count` true outlet states
/// (those the tray test with `seed` throws first), each weighted by its
/// mass and flown over the size distribution as a measured one would be.
pub fn true_state_prediction(
    s: &Scenario,
    cfg: &Resolved,
    count: usize,
    seed: u64,
) -> Result<(Prediction, usize, Vec<FlowShare>), Error> {
    let o = outlet_states(s, count, seed)?;
    let states: Vec<OutletState> = o
        .states
        .iter()
        .map(|x| OutletState {
            point_m: x.point_m,
            velocity_m_s: x.velocity_m_s,
            weight: x.mass_kg,
        })
        .collect();
    let by_angle: Vec<(f64, f64)> = states
        .iter()
        .map(|x| (x.point_m.y.atan2(x.point_m.x).to_degrees(), x.weight))
        .collect();
    let shares = ring_shares(&by_angle, DEFAULT_FLOW_BIN_DEG);
    Ok((predict(&states, cfg), states.len(), shares))
}

/// Scores both predictions of a `[field]` scenario against its trays;
/// `images` are the measured exposures. `None` without `[field]`.
pub fn spread_run(
    s: &Scenario,
    rig: &Rig,
    images: &ImageInputs,
) -> Result<Option<SpreadRun>, Error> {
    let Some(cfg) = scenario_config(s)? else {
        return Ok(None);
    };
    let granules = s.trays.unwrap_or_default().granules;
    let t0 = Instant::now();
    let truth = tray_truth(s, &cfg, granules, s.seed)?;
    let trays_s = t0.elapsed().as_secs_f64();
    let t1 = Instant::now();
    let (states, n_states, true_shares) =
        true_state_prediction(s, &cfg, granules.min(MAX_PREDICTED_STATES), s.seed)?;
    let true_states_s = t1.elapsed().as_secs_f64();
    let t2 = Instant::now();
    let (from_images, estimated, from_images_error) = match images.predict(&cfg, rig) {
        Ok(p) => (Some(p.prediction.total), Some(p.shares), None),
        Err(e) => (None, None, Some(e.to_string())),
    };
    let images_s = t2.elapsed().as_secs_f64();
    let from_detectable = images.predict_detectable(&cfg, rig).map(|p| p.total);
    let from_true_flow = images.predict_true_flow(&cfg, rig).map(|p| p.total);
    let truth_cv = cv_curve(&truth, &cfg.widths_m)?;
    let boot = match images.bootstrap_replicates {
        0 => None,
        k => {
            let b = bootstrap::bootstrap(
                &images.exposures,
                &cfg,
                rig,
                k,
                bootstrap::DEFAULT_SEED,
                &|| {},
            )?;
            Some(bootstrap::score(&b, &truth_cv))
        }
    };
    let scored = |p: Option<&Pattern>| p.map(|p| score(&truth, p, &cfg.widths_m)).transpose();
    let block = SpreadBlock {
        discs: cfg.field.discs,
        cv_limit_pct: CV_LIMIT_PCT,
        trays: TraysTruth {
            granules_per_disc: granules,
            seed: s.seed,
            working_width_m: ByMode::of(|m| working_width(&truth_cv, m, CV_LIMIT_PCT)),
            admissible_intervals_m: ByMode::of(|m| {
                admissible_intervals(&truth_cv, m, CV_LIMIT_PCT)
            }),
        },
        from_true_states: score(&truth, &states.total, &cfg.widths_m)?,
        true_states: n_states,
        from_images: scored(from_images.as_ref())?,
        from_images_error,
        from_detectable_streaks: scored(from_detectable.as_ref())?,
        detectable_streaks: images.detectable.len(),
        from_true_flow: scored(from_true_flow.as_ref())?,
        flow_estimator: cfg.flow_estimator.name().to_string(),
        reference_frames: images.reference_frames,
        flow_bins: flow_bins(&true_shares, &images.true_flow(), estimated.as_deref()),
        bootstrap: boot,
        trays_s,
        true_states_s,
        images_s,
    };
    Ok(Some(SpreadRun {
        truth,
        from_true_states: states.total,
        from_images,
        block,
    }))
}

pub mod bootstrap;

#[cfg(test)]
mod tests;
