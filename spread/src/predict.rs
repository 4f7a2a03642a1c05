//! The prediction of a tray test from outlet states (docs/model.md §16).
//!
//! The input is generic: [`OutletState`]s in the measured disc's frame
//! (ejection point, velocity, the share of the mass flow each stands for),
//! whoever made them — the measurement (through [`smooth_outlets`], a smooth
//! model of the measured lines weighted by the angular flow of their
//! vane-angle bins) or
//! the simulator's true outlet states (for validation). [`predict`] flies
//! each state over the size distribution to the ground with
//! [`model::field::Field::land`], for every disc of the field (the twin
//! mirrored by the field), and bins the landings into the single-pass
//! pattern of each disc and their sum.

use nalgebra::{Point3, Vector3};
use rayon::prelude::*;

use model::frame::Sense;
use model::kinematics::OutletVelocity;

use crate::config::{FlowEstimator, Resolved};
use crate::trays::Pattern;

/// One outlet state of the measured disc, in its (world) frame: origin at
/// the axle in the ejection plane, `z` up (docs/model.md §1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OutletState {
    /// Ejection point, m.
    pub point_m: Point3<f64>,
    /// Outlet velocity, m/s.
    pub velocity_m_s: Vector3<f64>,
    /// The share of the disc's mass flow this state stands for (any
    /// positive unit: the weights are normalised).
    pub weight: f64,
}

/// The predicted single pass.
#[derive(Debug, Clone, PartialEq)]
pub struct Prediction {
    /// One pattern per disc of the field, in [`model::field::Field::disc_list`] order.
    pub per_disc: Vec<Pattern>,
    /// Their sum.
    pub total: Pattern,
    /// Share of the mass that landed off the row or did not land within
    /// [`model::field::MAX_FLIGHT_TIME_S`] (per disc, same order).
    pub lost_share: Vec<f64>,
}

/// Flies every state over the size distribution to the ground, for each
/// disc, and bins the landings: disc `i`'s pattern holds its mass flow
/// `cfg.mass_flow_per_disc_kg_per_s`. Deterministic: the flights run in
/// parallel and are collected in order.
pub fn predict(states: &[OutletState], cfg: &Resolved) -> Prediction {
    let g = &cfg.granules;
    let params: Vec<_> = g
        .sizes
        .iter()
        .map(|&(d, share)| {
            let p = g.flight_params(d, cfg.g_m_s2, cfg.wind_tractor_m_s, cfg.step_s);
            (p, share)
        })
        .collect();
    let mut per_disc = Vec::new();
    let mut lost_share = Vec::new();
    for &disc in cfg.field.disc_list() {
        let landings: Vec<(f64, f64)> = states
            .par_iter()
            .flat_map_iter(|s| {
                params.iter().map(move |(p, share)| {
                    let y = cfg
                        .field
                        .land(disc, &s.point_m, &s.velocity_m_s, p)
                        .map_or(f64::INFINITY, |l| l.point.y);
                    (y, s.weight * share)
                })
            })
            .collect();
        let total: f64 = landings.iter().map(|l| l.1).sum();
        let on_row: f64 = landings
            .iter()
            .filter(|l| cfg.row.tray_of(l.0).is_some())
            .map(|l| l.1)
            .sum();
        lost_share.push(if total > 0.0 {
            1.0 - on_row / total
        } else {
            1.0
        });
        per_disc.push(Pattern::from_landings(
            cfg.row,
            landings,
            cfg.mass_flow_per_disc_kg_per_s,
            cfg.field.forward_speed_m_s,
        ));
    }
    let total = per_disc[1..]
        .iter()
        .fold(per_disc[0].clone(), |acc, p| acc.plus(p));
    Prediction {
        per_disc,
        total,
        lost_share,
    }
}

/// A measured line's outlet state, as the measurement reports it: world
/// vane angle and the radial / tangential (along the rotation) / vertical
/// components.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeasuredOutlet {
    pub theta_vane_deg: f64,
    pub velocity: OutletVelocity,
}

/// The mass share of one vane-angle bin `[lo, hi)` (degrees, world).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlowShare {
    pub theta_vane_lo_deg: f64,
    pub theta_vane_hi_deg: f64,
    pub mass_share: f64,
}

/// The ejection point and velocity of a measured outlet on the vane circle
/// of radius `vane_radius_m` (z = 0) of a disc turning `sense`.
pub fn outlet_state(
    m: &MeasuredOutlet,
    vane_radius_m: f64,
    sense: Sense,
    weight: f64,
) -> OutletState {
    let th = m.theta_vane_deg.to_radians();
    OutletState {
        point_m: Point3::new(vane_radius_m * th.cos(), vane_radius_m * th.sin(), 0.0),
        velocity_m_s: m.velocity.world_vector(th, sense),
        weight,
    }
}

/// The outlet states' budget of [`smooth_outlets`] (the flight's cost
/// grows with them): past it each pooled line is spread over fewer
/// sub-angles (down to one) and the deviation pool narrows
/// ([`deviation_pool_bins`]), so the states stay under twice this, or
/// the lines' count once that alone passes it.
pub const MAX_STATES: usize = 12_000;
/// Most sub-angles a line is spread over.
pub const MAX_SUB_ANGLES: usize = 5;

/// Bins either side of a bin whose lines lend it their velocity deviations
/// in [`smooth_outlets`] (±10° at 5° bins), with few lines.
pub const DEVIATION_POOL_BINS: usize = 2;

/// The deviation pool's reach, in bins either side, for `lines` lines in
/// a table of `bins` bins: [`DEVIATION_POOL_BINS`], fewer in a short table
/// (no bin twice in a pool) and as the lines grow, so that the pooled
/// lines (each line is in `2 p + 1` pools) stay within [`MAX_STATES`].
/// Where the lines are that many, a bin holds enough of its own to sample
/// its scatter.
pub fn deviation_pool_bins(lines: usize, bins: usize) -> usize {
    let mut p = DEVIATION_POOL_BINS.min(bins.saturating_sub(1) / 2);
    while p > 0 && lines * (2 * p + 1) > MAX_STATES {
        p -= 1;
    }
    p
}

/// The weighted outlet states of the measured flow: each bin's mass share
/// is carried, equally, by the lines of the bins within
/// [`deviation_pool_bins`] of it (by angle too, so that a table that does
/// not go round the circle does not wrap). Each line keeps its place and
/// its scatter:
/// - its place: its quantile in its own bin's flow ([`BinDensity`]), put
///   at the same quantile of this bin's flow and spread over `K` sub-angles
///   across its own slot there, the bin's width over its own bin's count
///   of lines (`K` from [`MAX_SUB_ANGLES`] down to 1 as the pooled lines
///   grow past [`MAX_STATES`]; reflected at the bin's edges);
/// - its scatter: its velocity less the trend at its own angle in its own
///   bin, added to the trend at its new angle in this bin (the trend:
///   linear between the bins' means, a bin's mean at its centre).
///
/// A bin with flow and no line of its own takes the trend of its
/// neighbours alone.
///
/// So where a bin's own lines alone carry it at one sub-angle each (past
/// [`MAX_STATES`] lines), each is flown as measured, at its own angle with
/// its own velocity. Before, every line was spread evenly across its bin
/// and kept its deviation from the bin's mean: that flattens the flow
/// inside each bin (wrong at the fan's edges, where it changes by a factor
/// of ten across one) and severs a line's angle from its velocity, and it
/// made every prediction too even: from the true outlet states it moved
/// the CV by −0.3 to −0.6 points at 14–36 m, and the floor of 1 024
/// exposures from 0.30 to 0.66 points (docs/model.md §16).
///
/// Why pool the deviations: a bin of one exposure holds a handful of
/// lines, too few to sample the scatter that widens its landings; the
/// scatter about the mean changes slowly with the vane angle, so the
/// neighbours' lines sample it too (on the paper's field case, the mean of
/// the largest |ΔCV| over eight sets of 8 exposures went 5.78 → 5.49,
/// 4.27 → 3.92 and 6.20 → 6.01 on seeds 2026, 7 and 11 at 650 rpm; at 64
/// exposures, where the pool now narrows to nothing, it gave 2.90 → 2.81,
/// 0.61 → 0.67 and 2.59 → 2.33: nothing to pay for five times the states).
/// Wider pools (±20°) blur the scatter's own trend: 0.61 → 1.23 on seed 7
/// at 64.
///
/// Why the lines themselves: their scatter in speed *and direction*
/// against vane angle is what widens each bin's landings, and a bin's mean
/// with a speed spread alone (the model before) narrows it. Returns the
/// states and the share no line could carry.
pub fn smooth_outlets(
    lines: &[MeasuredOutlet],
    bins: &[FlowShare],
    vane_radius_m: f64,
    sense: Sense,
) -> (Vec<OutletState>, f64) {
    let by_bin = lines_by_bin(lines, bins);
    let n = bins.len();
    let pool = deviation_pool_bins(lines.len(), n);
    let means = bin_stats(&by_bin, bins);
    let densities: Vec<BinDensity> = (0..n).map(|i| BinDensity::of(bins, i)).collect();
    let model = Placing {
        bins,
        lendable: lendable(&by_bin, bins, &means, &densities),
        means,
        densities,
        k_sub: MAX_STATES
            .div_ceil((lines.len() * (2 * pool + 1)).max(1))
            .clamp(1, MAX_SUB_ANGLES),
        vane_radius_m,
        sense,
    };
    let mut states = Vec::new();
    let mut unplaced = 0.0;
    for (i, b) in bins.iter().enumerate() {
        if b.mass_share <= 0.0 {
            continue;
        }
        let Some((centre, mean)) = model.means[i] else {
            unplaced += model.trend_alone(i, &mut states);
            continue;
        };
        // The pool's bins with lines (a neighbour by index is one by angle
        // only where the table goes round the circle).
        let width = b.theta_vane_hi_deg - b.theta_vane_lo_deg;
        let reach = pool as f64 * width + 1e-9 * width;
        let pooled: Vec<usize> = (0..=2 * pool)
            .map(|d| (i + n + d - pool) % n)
            .filter(|&j| model.means[j].is_some_and(|(c, _)| signed_deg(c - centre).abs() <= reach))
            .collect();
        let count: usize = pooled.iter().map(|&j| model.lendable[j].len()).sum();
        let w = b.mass_share / (count * model.k_sub) as f64;
        for &j in &pooled {
            // Each line's slot: its own bin's width over its own bin's lines.
            let slot = 1.0 / model.lendable[j].len() as f64;
            for x in &model.lendable[j] {
                model.lend(x, slot, (i, mean), w, &mut states);
            }
        }
    }
    (states, unplaced)
}

/// What [`smooth_outlets`] places the lines with: the table, its lines by
/// bin as they are lent, each bin's centre and mean velocity, each bin's
/// flow inside it, and the sub-angles per line.
struct Placing<'a> {
    bins: &'a [FlowShare],
    lendable: Vec<Vec<Lendable>>,
    means: Vec<Option<(f64, OutletVelocity)>>,
    densities: Vec<BinDensity>,
    k_sub: usize,
    vane_radius_m: f64,
    sense: Sense,
}

impl Placing<'_> {
    /// Bin `i`, with flow and no line of its own: its neighbours' trend at
    /// [`SUB_ANGLES`] angles across it. Returns the share no neighbour
    /// could carry.
    fn trend_alone(&self, i: usize, states: &mut Vec<OutletState>) -> f64 {
        let b = &self.bins[i];
        let width = b.theta_vane_hi_deg - b.theta_vane_lo_deg;
        let w_sub = b.mass_share / SUB_ANGLES as f64;
        let mut unplaced = 0.0;
        for k in 0..SUB_ANGLES {
            let theta = b.theta_vane_lo_deg + (k as f64 + 0.5) * width / SUB_ANGLES as f64;
            match velocity_at(&self.means, i, theta) {
                Some(velocity) => {
                    let m = MeasuredOutlet {
                        theta_vane_deg: theta,
                        velocity,
                    };
                    states.push(outlet_state(&m, self.vane_radius_m, self.sense, w_sub));
                }
                None => unplaced += w_sub,
            }
        }
        unplaced
    }

    /// A line lent to bin `i` (of mean velocity `mean`; its own bin or a
    /// neighbour in its pool), at weight `w` a sub-angle: at its quantile
    /// of bin `i`'s flow, spread across its `slot`; its deviation added to
    /// bin `i`'s trend at each sub-angle.
    fn lend(
        &self,
        x: &Lendable,
        slot: f64,
        (i, mean): (usize, OutletVelocity),
        w: f64,
        states: &mut Vec<OutletState>,
    ) {
        let b = &self.bins[i];
        let width = b.theta_vane_hi_deg - b.theta_vane_lo_deg;
        for k in 0..self.k_sub {
            let qk = reflect_unit(x.q + ((k as f64 + 0.5) / self.k_sub as f64 - 0.5) * slot);
            let theta = b.theta_vane_lo_deg + self.densities[i].quantile(qk) * width;
            // Bin i has lines, so its trend exists everywhere in it.
            let trend = velocity_at(&self.means, i, theta).unwrap_or(mean);
            let velocity = OutletVelocity {
                v_r: x.deviation.v_r + trend.v_r,
                v_t: x.deviation.v_t + trend.v_t,
                v_k: x.deviation.v_k + trend.v_k,
            };
            let m = MeasuredOutlet {
                theta_vane_deg: theta,
                velocity,
            };
            states.push(outlet_state(&m, self.vane_radius_m, self.sense, w));
        }
    }
}

/// A line as [`smooth_outlets`] lends it to the bins of its pool: its
/// quantile in its own bin's flow, and its velocity less its own bin's
/// trend at its own angle. Both depend on the line alone, so they are
/// taken once, not once per bin it is lent to.
struct Lendable {
    q: f64,
    deviation: OutletVelocity,
}

/// Each bin's lines (`by_bin`) as [`Lendable`]s, in the same order.
fn lendable(
    by_bin: &[Vec<&MeasuredOutlet>],
    bins: &[FlowShare],
    means: &[Option<(f64, OutletVelocity)>],
    densities: &[BinDensity],
) -> Vec<Vec<Lendable>> {
    by_bin
        .iter()
        .enumerate()
        .map(|(j, lines)| {
            let own = &bins[j];
            let own_width = own.theta_vane_hi_deg - own.theta_vane_lo_deg;
            lines
                .iter()
                .map(|l| {
                    let u =
                        ((l.theta_vane_deg - own.theta_vane_lo_deg) / own_width).clamp(0.0, 1.0);
                    // A bin with lines has a mean, so its trend exists.
                    let own_trend = velocity_at(means, j, l.theta_vane_deg)
                        .or(means[j].map(|(_, m)| m))
                        .unwrap_or(l.velocity);
                    Lendable {
                        q: densities[j].cdf(u),
                        deviation: OutletVelocity {
                            v_r: l.velocity.v_r - own_trend.v_r,
                            v_t: l.velocity.v_t - own_trend.v_t,
                            v_k: l.velocity.v_k - own_trend.v_k,
                        },
                    }
                })
                .collect()
        })
        .collect()
}

/// The flow inside one bin, as [`smooth_outlets`] places its lines: a
/// density linear across the bin's relative position `u` ∈ [0, 1], from
/// the mean of its share and its lower neighbour's at `u = 0` to the mean
/// of its share and its upper neighbour's at `u = 1` (a neighbour by angle:
/// none past the table's ends), so that it follows the fan's steep edges
/// and is flat where the flow is. Uniform where both ends are 0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BinDensity {
    /// Density at `u = 0` and at `u = 1` (any common unit).
    pub lo: f64,
    pub hi: f64,
}

impl BinDensity {
    /// Bin `i`'s density in `bins`.
    pub fn of(bins: &[FlowShare], i: usize) -> BinDensity {
        let b = &bins[i];
        let width = b.theta_vane_hi_deg - b.theta_vane_lo_deg;
        let n = bins.len() as isize;
        let share_at = |d: isize| {
            let o = &bins[(i as isize + d).rem_euclid(n) as usize];
            let gap = signed_deg(o.theta_vane_lo_deg - b.theta_vane_lo_deg) * d as f64;
            // Only the next bin by angle, on that side (a lone bin is its
            // own neighbour at a gap of 0, so it has none).
            if (gap - width).abs() < 1e-6 * width {
                o.mass_share
            } else {
                0.0
            }
        };
        BinDensity {
            lo: 0.5 * (share_at(-1) + b.mass_share),
            hi: 0.5 * (share_at(1) + b.mass_share),
        }
    }

    /// The share of the bin's flow below `u`.
    pub fn cdf(&self, u: f64) -> f64 {
        let (a, b) = (self.lo, self.hi);
        if a + b <= 0.0 {
            return u;
        }
        (a * u + 0.5 * (b - a) * u * u) / (0.5 * (a + b))
    }

    /// The position below which a share `q` of the bin's flow lies: the
    /// inverse of [`BinDensity::cdf`], the root of `(b − a)/2 u² + a u −
    /// q (a + b)/2` written so that it stays exact as `a → b`.
    pub fn quantile(&self, q: f64) -> f64 {
        let (a, b) = (self.lo, self.hi);
        if a + b <= 0.0 {
            return q;
        }
        let s = q * (a + b);
        if s <= 0.0 {
            return 0.0;
        }
        s / (a + (a * a + (b - a) * s).max(0.0).sqrt())
    }
}

/// `x` folded into [0, 1] by reflection at its ends.
fn reflect_unit(x: f64) -> f64 {
    let y = x.rem_euclid(2.0);
    if y > 1.0 { 2.0 - y } else { y }
}

/// Sub-angles of a bin with flow and no line in [`smooth_outlets`].
pub const SUB_ANGLES: usize = 25;

/// Each bin's lines, in their input order (the order their golden-ratio
/// phases follow).
fn lines_by_bin<'a>(
    lines: &'a [MeasuredOutlet],
    bins: &[FlowShare],
) -> Vec<Vec<&'a MeasuredOutlet>> {
    bins.iter()
        .map(|b| {
            lines
                .iter()
                .filter(|l| {
                    l.theta_vane_deg >= b.theta_vane_lo_deg
                        && l.theta_vane_deg < b.theta_vane_hi_deg
                })
                .collect()
        })
        .collect()
}

/// An angle difference in degrees, taken into [−180, 180).
fn signed_deg(x: f64) -> f64 {
    (x + 180.0).rem_euclid(360.0) - 180.0
}

/// Per bin with lines (`by_bin`, [`lines_by_bin`]): its centre and the
/// mean velocity of its lines.
fn bin_stats(
    by_bin: &[Vec<&MeasuredOutlet>],
    bins: &[FlowShare],
) -> Vec<Option<(f64, OutletVelocity)>> {
    bins.iter()
        .zip(by_bin)
        .map(|(b, m)| {
            (!m.is_empty()).then(|| {
                let n = m.len() as f64;
                let avg = |f: &dyn Fn(&OutletVelocity) -> f64| {
                    m.iter().map(|l| f(&l.velocity)).sum::<f64>() / n
                };
                (
                    0.5 * (b.theta_vane_lo_deg + b.theta_vane_hi_deg),
                    OutletVelocity {
                        v_r: avg(&|v| v.v_r),
                        v_t: avg(&|v| v.v_t),
                        v_k: avg(&|v| v.v_k),
                    },
                )
            })
        })
        .collect()
}

/// The velocity at vane angle `theta` in bin `i`: linear between the bin's
/// own mean (at its centre) and its neighbour's on that side, constant
/// beyond the last bin with lines; between the neighbours for a bin
/// without lines.
fn velocity_at(
    means: &[Option<(f64, OutletVelocity)>],
    i: usize,
    theta: f64,
) -> Option<OutletVelocity> {
    let Some((c, v)) = means[i] else {
        return interpolate(means, i, theta);
    };
    let n = means.len();
    let step: isize = if theta < c { -1 } else { 1 };
    let j = (i as isize + step).rem_euclid(n as isize) as usize;
    // The neighbour on theta's side (its centre's signed angular distance
    // has the step's sign; a short table's wrap-around does not count).
    match means[j].filter(|(cj, _)| signed_deg(cj - c) * step as f64 > 0.0) {
        None => Some(v),
        Some((cj, vj)) => {
            let d = signed_deg(cj - c).abs();
            let a = if d > 0.0 { (theta - c).abs() / d } else { 0.0 };
            let mix = |x: f64, y: f64| x + a * (y - x);
            Some(OutletVelocity {
                v_r: mix(v.v_r, vj.v_r),
                v_t: mix(v.v_t, vj.v_t),
                v_k: mix(v.v_k, vj.v_k),
            })
        }
    }
}

/// The prediction from measured lines and their angular flow, as the
/// spread command and the validation both make it: the estimator of
/// `cfg.flow_estimator` picks the bins' mass shares from `flow`
/// ([`FlowEstimates`]), [`smooth_outlets`] weights the lines with them and
/// [`predict`] flies them.
#[derive(Debug, Clone, PartialEq)]
pub struct MeasuredPrediction {
    pub prediction: Prediction,
    /// The shares that weighted the states (the chosen estimator's).
    pub shares: Vec<FlowShare>,
    /// Outlet states flown.
    pub states: usize,
    /// Mass share with no line to carry it.
    pub unplaced: f64,
}

/// The angular flow's estimates, bin by bin: the bins with their light
/// shares, and the lines', the crossings' and the corrected lines' shares
/// of the same bins.
#[derive(Debug, Clone, Copy)]
pub struct FlowEstimates<'a> {
    pub light: &'a [FlowShare],
    pub lines: &'a [f64],
    pub crossings: &'a [f64],
    pub corrected_lines: &'a [f64],
    pub streak_light: &'a [f64],
}

impl FlowEstimates<'_> {
    /// The bins with the mass shares of `estimator`.
    pub fn shares(&self, estimator: FlowEstimator) -> Vec<FlowShare> {
        let with = |other: &[f64]| {
            self.light
                .iter()
                .zip(other)
                .map(|(b, &c)| FlowShare {
                    mass_share: c,
                    ..*b
                })
                .collect()
        };
        match estimator {
            FlowEstimator::Light => self.light.to_vec(),
            FlowEstimator::Lines => with(self.lines),
            FlowEstimator::Crossings => with(self.crossings),
            FlowEstimator::CorrectedLines => with(self.corrected_lines),
            FlowEstimator::StreakLight => with(self.streak_light),
        }
    }
}

/// See [`MeasuredPrediction`]. Errors when there is no line, or no flow
/// any line could carry.
pub fn predict_measured(
    lines: &[MeasuredOutlet],
    flow: &FlowEstimates,
    cfg: &Resolved,
    vane_radius_m: f64,
    sense: Sense,
) -> Result<MeasuredPrediction, model::Error> {
    if lines.is_empty() {
        return Err(model::Error::invalid(
            "inputs",
            "no trajectory in any input",
            "at least one measured line to predict a pattern from",
        ));
    }
    let shares = flow.shares(cfg.flow_estimator);
    let (states, unplaced) = smooth_outlets(lines, &shares, vane_radius_m, sense);
    if states.is_empty() {
        return Err(model::Error::invalid(
            "inputs",
            "no streak light above the background noise in any input",
            "an angular flow carried by at least one line",
        ));
    }
    Ok(MeasuredPrediction {
        prediction: predict(&states, cfg),
        shares,
        states: states.len(),
        unplaced,
    })
}

/// Linear interpolation at `centre` between the nearest bins with lines
/// before and after bin `i` (around the circle).
fn interpolate(
    means: &[Option<(f64, OutletVelocity)>],
    i: usize,
    centre: f64,
) -> Option<OutletVelocity> {
    let n = means.len();
    let find = |step: isize| {
        (1..n).find_map(|k| {
            let j = (i as isize + step * k as isize).rem_euclid(n as isize) as usize;
            means[j]
        })
    };
    let (t0, v0) = find(-1)?;
    let (t1, v1) = find(1)?;
    // Angular distances around the circle from the gap's centre.
    let d0 = (centre - t0).rem_euclid(360.0);
    let d1 = (t1 - centre).rem_euclid(360.0);
    let a = if d0 + d1 > 0.0 { d0 / (d0 + d1) } else { 0.5 };
    let mix = |x: f64, y: f64| x + a * (y - x);
    Some(OutletVelocity {
        v_r: mix(v0.v_r, v1.v_r),
        v_t: mix(v0.v_t, v1.v_t),
        v_k: mix(v0.v_k, v1.v_k),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{Granules, Resolved};
    use crate::overlap::{Mode, overlapped};
    use crate::trays::TrayRow;
    use model::field::Field;

    fn resolved(field: Field, row: TrayRow, cd: f64, sizes: Vec<(f64, f64)>) -> Resolved {
        Resolved {
            granules: Granules {
                sizes,
                density_kg_per_m3: 1990.0,
                drag_coefficient: cd,
                air_density_kg_per_m3: 1.2,
            },
            field,
            mass_flow_per_disc_kg_per_s: 0.7,
            row,
            widths_m: vec![],
            g_m_s2: 9.81,
            wind_tractor_m_s: Vector3::zeros(),
            step_s: 1e-3,
            flow_estimator: Default::default(),
        }
    }

    #[test]
    fn drag_free_landing_is_the_closed_form() {
        // θ_vane = 270° on a ccw disc: the point (0, −R), e_R = −y, e_T = +x,
        // so v = (v_T, −v_R, v_K) in the disc frame. The default heading
        // (forward along disc +y) puts disc −x on the tractor's +y: the
        // granule lands at y = −v_T · t with t = (v_K + √(v_K² + 2 g h)) / g
        // (x, the along-track position, does not matter to the row).
        let (v_t, v_k, h, g) = (20.0, 3.0, 0.8, 9.81);
        let row = TrayRow::new(0.01, 30.0).unwrap();
        let cfg = resolved(Field::default(), row, 0.0, vec![(3e-3, 1.0)]);
        let m = MeasuredOutlet {
            theta_vane_deg: 270.0,
            velocity: OutletVelocity { v_r: 5.0, v_t, v_k },
        };
        let states = [outlet_state(&m, 0.391, Sense::Ccw, 1.0)];
        let p = predict(&states, &cfg);
        let t = (v_k + (v_k * v_k + 2.0 * g * h).sqrt()) / g;
        let y = -v_t * t;
        let hit: Vec<usize> = (0..row.count)
            .filter(|&k| p.total.rate_kg_per_m2[k] > 0.0)
            .collect();
        assert_eq!(hit.len(), 1);
        assert!(
            (row.center_m(hit[0]) - y).abs() <= 0.005 + 1e-9,
            "{} vs {y}",
            row.center_m(hit[0])
        );
        // The whole flow in one 1 cm tray: ṁ / (v · 0.01 m).
        let rate = p.total.rate_kg_per_m2[hit[0]];
        assert!((rate - 0.7 / (3.33 * 0.01)).abs() < 1e-9);
        assert_eq!(p.lost_share, vec![0.0]);
    }

    #[test]
    fn overlapped_mean_conserves_the_mass_flow() {
        // Twin discs, drag, three sizes, states over half the circle: every
        // granule lands on the ±30 m row, so the overlapped mean over one
        // period is ṁ_total / (v W) exactly, in both modes.
        let field = Field {
            discs: 2,
            disc_spacing_m: 1.0,
            ..Field::default()
        };
        let row = TrayRow::new(0.5, 30.0).unwrap();
        let cfg = resolved(field, row, 0.5, vec![(2e-3, 0.3), (3e-3, 0.5), (4e-3, 0.2)]);
        let states: Vec<OutletState> = (0..24)
            .map(|k| {
                let m = MeasuredOutlet {
                    theta_vane_deg: 180.0 + 7.5 * k as f64,
                    velocity: OutletVelocity {
                        v_r: 8.0,
                        v_t: 25.0 + k as f64,
                        v_k: 2.0,
                    },
                };
                outlet_state(&m, 0.391, Sense::Ccw, 1.0 + (k % 3) as f64)
            })
            .collect();
        let p = predict(&states, &cfg);
        assert_eq!(p.lost_share, vec![0.0, 0.0]);
        for w in [12.0, 18.5, 24.0, 36.0] {
            for mode in [Mode::Racetrack, Mode::ToAndFro] {
                let a = overlapped(&p.total, w, mode).unwrap();
                let mean = a.iter().sum::<f64>() / a.len() as f64;
                let target = 2.0 * 0.7 / (3.33 * w);
                assert!(
                    (mean - target).abs() < 1e-9 * target,
                    "{w} {mode:?}: {mean} vs {target}"
                );
            }
        }
        // Without wind the twin is the mirror image of the measured disc.
        let m = p.per_disc[0].mirrored();
        for (a, b) in m.rate_kg_per_m2.iter().zip(&p.per_disc[1].rate_kg_per_m2) {
            assert!((a - b).abs() < 1e-12);
        }
    }

    #[test]
    fn empty_bins_with_flow_are_interpolated() {
        // Lines at 10° (v_T = 20) and 30° (v_T = 40); the empty bin [15, 25)
        // centred on 20° is halfway: v_T = 30, and carries its share.
        let line = |t: f64, v_t: f64| MeasuredOutlet {
            theta_vane_deg: t,
            velocity: OutletVelocity {
                v_r: 1.0,
                v_t,
                v_k: 0.0,
            },
        };
        let bins: Vec<FlowShare> = (0..3)
            .map(|k| FlowShare {
                theta_vane_lo_deg: 5.0 + 10.0 * k as f64,
                theta_vane_hi_deg: 15.0 + 10.0 * k as f64,
                mass_share: 0.2 + 0.1 * k as f64,
            })
            .collect();
        let (states, unplaced) = smooth_outlets(
            &[line(10.0, 20.0), line(30.0, 40.0)],
            &bins,
            1.0,
            Sense::Ccw,
        );
        // Two lines: each spread over MAX_SUB_ANGLES angles of its bin; the
        // empty middle bin over SUB_ANGLES.
        let k = MAX_SUB_ANGLES;
        assert_eq!((states.len(), unplaced), (2 * k + SUB_ANGLES, 0.0));
        // The middle bin's states: its angles, its share, v_T linear in angle
        // between 20 at 10° and 40 at 30°.
        let mid = &states[k..k + SUB_ANGLES];
        let share: f64 = mid.iter().map(|s| s.weight).sum();
        assert!((share - 0.3).abs() < 1e-12);
        for s in mid {
            let t = s.point_m.y.atan2(s.point_m.x).to_degrees();
            assert!((15.0..25.0).contains(&t), "{t}");
            let v_t = 20.0 + (t - 10.0);
            let speed_h = s.velocity_m_s.xy().norm();
            assert!(
                (speed_h - (1.0 + v_t * v_t).sqrt()).abs() < 1e-9,
                "{t}: {speed_h}"
            );
        }
        // No line anywhere: the share is reported, not invented.
        let (none, lost) = smooth_outlets(&[], &bins, 1.0, Sense::Ccw);
        assert!(none.is_empty() && (lost - 0.9).abs() < 1e-12);
    }

    #[test]
    fn the_deviation_pool_narrows_with_the_lines_and_a_short_table() {
        // 12 000 states: 2 400 lines fit ±2 bins (× 5 pools), 4 000 ±1 (× 3).
        assert_eq!(MAX_STATES, 12_000);
        for (lines, bins, want) in [
            (726, 72, 2),
            (2_400, 72, 2),
            (2_401, 72, 1),
            (4_000, 72, 1),
            (4_001, 72, 0),
            (6_000, 72, 0),
            (10, 5, 2),
            (10, 4, 1),
            (10, 3, 1),
            (10, 2, 0),
            (10, 1, 0),
            (0, 0, 0),
        ] {
            assert_eq!(deviation_pool_bins(lines, bins), want, "{lines} {bins}");
        }
    }

    #[test]
    fn a_bin_borrows_its_neighbours_deviations() {
        // Five 5° bins, the flow all in the middle one [10, 15). Its pool
        // (DEVIATION_POOL_BINS = 2) holds the lines of bins 1–3: speeds 8
        // and 12 at 6° and 9°, 20 at 12°, 30, 31, 32 at 16°, 17°, 19°, all
        // radial. The trend: each bin's mean at its centre (10 at 7.5°, 20
        // at 12.5°, 31 at 17.5°), linear between, flat past the last bin
        // with lines. Each line keeps its deviation from the trend at its
        // own angle in its own bin: 8 − 10, 12 − 13, 20 − 19, 30 − 27.7,
        // 31 − 29.9, 32 − 31.
        assert_eq!(deviation_pool_bins(6, 5), 2);
        let line = |t: f64, v_r: f64| MeasuredOutlet {
            theta_vane_deg: t,
            velocity: OutletVelocity {
                v_r,
                v_t: 0.0,
                v_k: 0.0,
            },
        };
        let bins: Vec<FlowShare> = (0..5)
            .map(|b| FlowShare {
                theta_vane_lo_deg: 5.0 * b as f64,
                theta_vane_hi_deg: 5.0 * (b + 1) as f64,
                mass_share: if b == 2 { 1.0 } else { 0.0 },
            })
            .collect();
        let lines = [
            line(6.0, 8.0),
            line(12.0, 20.0),
            line(16.0, 30.0),
            line(9.0, 12.0),
            line(17.0, 31.0),
            line(19.0, 32.0),
        ];
        let (states, unplaced) = smooth_outlets(&lines, &bins, 1.0, Sense::Ccw);
        let k = MAX_SUB_ANGLES;
        assert_eq!((states.len(), unplaced), (6 * k, 0.0));
        let trend = |t: f64| {
            if t < 12.5 {
                20.0 - 2.0 * (12.5 - t)
            } else {
                20.0 + 2.2 * (t - 12.5)
            }
        };
        // Places: the flow inside bin 1 rises as u² (0 at 5°, half the
        // middle's at 10°), inside bin 3 falls as 2u − u², inside bin 2 is
        // flat. The quantiles: 6° → 0.04, 9° → 0.64, 12° → 0.4, 16° → 0.36,
        // 17° → 0.64, 19° → 0.96, each the same quantile of [10, 15),
        // spread ±0.4 of its slot (1 / 2, 1 / 1, 1 / 3 of the bin for bins
        // 1, 2, 3) in five steps and reflected at 10° and 15°.
        let third = 1.0 / 3.0;
        let want: [([f64; 5], f64); 6] = [
            ([10.8, 10.3, 10.2, 10.7, 11.2], -2.0),
            ([12.2, 12.7, 13.2, 13.7, 14.2], -1.0),
            ([10.0, 11.0, 12.0, 13.0, 14.0], 1.0),
            (
                [
                    11.8 - 2.0 * third,
                    11.8 - third,
                    11.8,
                    11.8 + third,
                    11.8 + 2.0 * third,
                ],
                2.3,
            ),
            (
                [
                    13.2 - 2.0 * third,
                    13.2 - third,
                    13.2,
                    13.2 + third,
                    13.2 + 2.0 * third,
                ],
                1.1,
            ),
            (
                [
                    14.8 - 2.0 * third,
                    14.8 - third,
                    14.8,
                    15.2 - third,
                    15.2 - 2.0 * third,
                ],
                1.0,
            ),
        ];
        // Pool order: bin by bin, each bin's lines in input order.
        for (chunk, (angles, deviation)) in states.chunks(k).zip(want) {
            for (s, t_want) in chunk.iter().zip(angles) {
                let t = s.point_m.y.atan2(s.point_m.x).to_degrees();
                assert!((t - t_want).abs() < 1e-9, "{t} vs {t_want}");
                let speed = s.velocity_m_s.dot(&s.point_m.coords);
                assert!((speed - trend(t) - deviation).abs() < 1e-9, "{t}: {speed}");
                assert!((s.weight - 1.0 / (6 * k) as f64).abs() < 1e-15);
            }
        }
    }

    #[test]
    fn the_model_spreads_each_line_over_its_slot() {
        // One bin [10, 15) holding three lines of horizontal speeds 9, 10
        // and 11 m/s along the radius, at 11°, 12° and 14°. Each carries a
        // third of the bin's share, keeps its own velocity (one bin: the
        // trend is its mean, flat), and is spread over MAX_SUB_ANGLES
        // angles across its slot (the bin's width over its 3 lines) centred
        // on its own angle: the flow of a lone bin is flat.
        let line = |t: f64, v_r: f64| MeasuredOutlet {
            theta_vane_deg: t,
            velocity: OutletVelocity {
                v_r,
                v_t: 0.0,
                v_k: 0.0,
            },
        };
        let bins = [FlowShare {
            theta_vane_lo_deg: 10.0,
            theta_vane_hi_deg: 15.0,
            mass_share: 0.8,
        }];
        let lines = [line(11.0, 9.0), line(12.0, 10.0), line(14.0, 11.0)];
        let (states, unplaced) = smooth_outlets(&lines, &bins, 1.0, Sense::Ccw);
        let k = MAX_SUB_ANGLES;
        assert_eq!((states.len(), unplaced), (3 * k, 0.0));
        let total: f64 = states.iter().map(|s| s.weight).sum();
        assert!((total - 0.8).abs() < 1e-12);
        let offsets = [-2.0 / 3.0, -1.0 / 3.0, 0.0, 1.0 / 3.0, 2.0 / 3.0];
        for (chunk, (own, speed)) in
            states
                .chunks(k)
                .zip([(11.0_f64, 9.0), (12.0, 10.0), (14.0, 11.0)])
        {
            for (s, d) in chunk.iter().zip(offsets) {
                let th = (own + d).to_radians();
                assert!((s.point_m - Point3::new(th.cos(), th.sin(), 0.0)).norm() < 1e-9);
                // Radial at its own angle: v_r along the point's direction.
                assert!((s.velocity_m_s - s.point_m.coords * speed).norm() < 1e-9);
                assert!((s.weight - 0.8 / (3 * k) as f64).abs() < 1e-15);
            }
        }
        // Two bins with lines: the velocity runs linearly between centres.
        let bins = [
            FlowShare {
                theta_vane_lo_deg: 10.0,
                theta_vane_hi_deg: 20.0,
                mass_share: 0.5,
            },
            FlowShare {
                theta_vane_lo_deg: 20.0,
                theta_vane_hi_deg: 30.0,
                mass_share: 0.5,
            },
        ];
        let lines = [line(15.0, 10.0), line(25.0, 20.0)];
        let (states, _) = smooth_outlets(&lines, &bins, 1.0, Sense::Ccw);
        for s in &states {
            let t = s.point_m.y.atan2(s.point_m.x).to_degrees();
            let want = if t < 15.0 {
                10.0
            } else if t > 25.0 {
                20.0
            } else {
                10.0 + (t - 15.0)
            };
            assert!(
                (s.velocity_m_s.norm() - want).abs() < 1e-9,
                "{t}: {}",
                s.velocity_m_s.norm()
            );
        }
    }

    #[test]
    fn past_the_state_budget_each_line_is_flown_as_measured() {
        // 12 000 lines, 4 000 in each of three 5° bins of unequal shares (so
        // the flow inside the bins is not flat): the pool narrows to
        // nothing and each line takes one sub-angle, its own, with its own
        // velocity and its bin's share over its bin's lines.
        let shares = [0.2, 0.5, 0.3];
        let bins: Vec<FlowShare> = (0..3)
            .map(|b| FlowShare {
                theta_vane_lo_deg: 5.0 * b as f64,
                theta_vane_hi_deg: 5.0 * (b + 1) as f64,
                mass_share: shares[b],
            })
            .collect();
        let per_bin = 4_000;
        let lines: Vec<MeasuredOutlet> = (0..3 * per_bin)
            .map(|m| {
                let (b, r) = (m / per_bin, m % per_bin);
                MeasuredOutlet {
                    // Uneven inside the bin, as measured lines are.
                    theta_vane_deg: 5.0 * b as f64
                        + 5.0 * ((r as f64 + 0.5) / per_bin as f64).powi(2),
                    velocity: OutletVelocity {
                        v_r: 10.0 + (m as f64).sin(),
                        v_t: 30.0 + (0.7 * m as f64).cos(),
                        v_k: 2.0 + 0.1 * (1.3 * m as f64).sin(),
                    },
                }
            })
            .collect();
        assert_eq!(deviation_pool_bins(lines.len(), bins.len()), 0);
        let (states, unplaced) = smooth_outlets(&lines, &bins, 0.4, Sense::Cw);
        assert_eq!((states.len(), unplaced), (lines.len(), 0.0));
        for (m, (s, l)) in states.iter().zip(&lines).enumerate() {
            let want = outlet_state(l, 0.4, Sense::Cw, shares[m / per_bin] / per_bin as f64);
            assert!((s.point_m - want.point_m).norm() < 1e-9, "{m}");
            assert!((s.velocity_m_s - want.velocity_m_s).norm() < 1e-9, "{m}");
            assert!((s.weight - want.weight).abs() < 1e-15, "{m}");
        }
    }

    #[test]
    fn a_bins_flow_is_linear_between_its_neighbours_means() {
        let d = |lo: f64, hi: f64| BinDensity { lo, hi };
        for q in [0.0, 0.1, 0.5, 0.9, 1.0] {
            // Flat: the identity; zero: uniform too.
            assert!((d(1.0, 1.0).quantile(q) - q).abs() < 1e-15);
            assert!((d(0.0, 0.0).quantile(q) - q).abs() < 1e-15);
            // Rising from 0: F(u) = u², falling to 0: F(u) = 2u − u².
            assert!((d(0.0, 2.0).quantile(q) - q.sqrt()).abs() < 1e-12);
            assert!((d(2.0, 0.0).quantile(q) - (1.0 - (1.0 - q).sqrt())).abs() < 1e-12);
        }
        // 1 → 3: F(u) = (u + u²) / 2.
        assert!((d(1.0, 3.0).cdf(0.5) - 0.375).abs() < 1e-15);
        assert!((d(1.0, 3.0).quantile(0.375) - 0.5).abs() < 1e-15);
        assert!((d(1.0, 3.0).cdf(1.0) - 1.0).abs() < 1e-15);
        // Nearly flat stays exact.
        assert!((d(1.0, 1.0 + 1e-12).quantile(0.3) - 0.3).abs() < 1e-12);
        // From a table: the ends are the means with the neighbours by angle;
        // none past the table's ends or across a gap.
        let table = |los: &[f64], shares: &[f64]| -> Vec<FlowShare> {
            los.iter()
                .zip(shares)
                .map(|(&lo, &mass_share)| FlowShare {
                    theta_vane_lo_deg: lo,
                    theta_vane_hi_deg: lo + 5.0,
                    mass_share,
                })
                .collect()
        };
        let t = table(&[0.0, 5.0, 10.0], &[0.1, 0.4, 0.2]);
        assert_eq!(BinDensity::of(&t, 0), d(0.05, 0.25));
        assert_eq!(BinDensity::of(&t, 1), d(0.25, 0.30000000000000004));
        assert_eq!(BinDensity::of(&t, 2), d(0.30000000000000004, 0.1));
        let gap = table(&[0.0, 10.0], &[0.2, 0.4]);
        assert_eq!(BinDensity::of(&gap, 0), d(0.1, 0.1));
        assert_eq!(BinDensity::of(&gap, 1), d(0.2, 0.2));
        // Round the circle: bin 355° is bin 0°'s lower neighbour.
        let mut round = table(
            &(0..72).map(|k| 5.0 * k as f64).collect::<Vec<_>>(),
            &[0.0; 72],
        );
        round[0].mass_share = 0.6;
        round[71].mass_share = 0.2;
        assert_eq!(BinDensity::of(&round, 0), d(0.4, 0.3));
        assert_eq!(BinDensity::of(&round, 71), d(0.1, 0.4));
    }
}
