//! The angular flow distribution from the light the streaks deposit
//! (docs/model.md §16): the share of the mass flow leaving each vane-angle
//! bin, estimated from the background-subtracted brightness in the
//! examined ring rather than from the count of resolved lines, so it stays
//! unbiased where streaks overlap.
//!
//! Each ring pixel is mapped back to the vane angle of the straight streak
//! through it (with the apparent outlet angle the lines measured there
//! give, linear between the bins' centres), and its excess brightness is
//! weighted by `v · cos α` (light per unit length ∝ 1 / speed; path length
//! in the ring ∝ 1 / cos α, α the angle of the streak to the radial). A
//! bin only partly inside the image is scaled by its coverage. [`angular_flow`] gives a [`FlowTable`] for
//! one image; [`FlowTable::combine`] adds several exposures;
//! [`count_shares`] is the count-based estimator it is compared with.
//! The table also carries what the other estimators need: the crossing
//! count ([`crossings`]), and the light over the background between the
//! streaks with the lines' brightness ([`streak_light`]).

use std::borrow::Borrow;

use model::camera::IdealPixel;
use model::frame::DiscFrame;
use model::rig::Rig;
use nalgebra::Point2;
use rayon::prelude::*;

use crate::error::Error;
use crate::gray::GrayImage;
use crate::output::Trajectory;
use crate::stages::undistort::UndistortMap;

/// Default width of a vane-angle bin, degrees.
pub const DEFAULT_FLOW_BIN_DEG: f64 = 5.0;
/// Fewest lines for a bin in the efficiency fit.
pub const MIN_FIT_LINES: usize = 10;
/// The smallest efficiency a corrected line count is divided by.
pub const MIN_EFFICIENCY: f64 = 0.2;
/// Bins less covered by the image than this hold no estimate.
pub const MIN_COVERAGE: f64 = 0.5;
/// A bin's light counts when above this many standard deviations of the
/// background noise summed over its pixels.
pub const SIGNIFICANCE: f64 = 4.0;
/// Width of the background sectors (image polar angle), degrees.
const BACKGROUND_SECTOR_DEG: f64 = 10.0;

/// One vane-angle bin of the flow table.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct FlowBin {
    pub theta_vane_lo_deg: f64,
    pub theta_vane_hi_deg: f64,
    /// Σ excess brightness · v · cos α over the bin's pixels, divided by
    /// the coverage (0 where the coverage is below [`MIN_COVERAGE`]).
    pub light: f64,
    /// Share of the bin's part of the ring inside the image.
    pub coverage: f64,
    /// Streaks of the bin crossing a circle of the ring, averaged over the
    /// ring's circles and scaled to the bin's whole arc (the crossing
    /// estimator, [`crossings`]); summed over the exposures of a combined
    /// table.
    pub crossings: f64,
    /// Share of the ring's samples of the bin that streaks light (pooled
    /// over its circles and exposures), and their count.
    pub lit_fraction: f64,
    pub ring_samples: f64,
    /// The light over the background between the streaks (the streak-light
    /// estimator, [`streak_light`]): as `light`, with a low quantile of each
    /// sector for the background; summed over the exposures.
    pub streak_light: f64,
    /// The bin's lines with a brightness (at most
    /// [`streak_light::MAX_OVERLAP`] others in their strip), and their mean
    /// brightness (the light of the ridge fitted across the line × v_h,
    /// [`streak_light::cut_light`]; `None` without one).
    pub bright_lines: usize,
    pub line_brightness: Option<f64>,
    /// Each of those lines' brightness, ascending (what the streak-light
    /// estimator pools; `bright_lines` copies of the mean for a flow.csv
    /// written before the column).
    pub brightness_values: Vec<f64>,
    /// `light` over the table's total (0 for negative light).
    pub mass_share: f64,
    /// Measured lines in the bin, and their means (`None` without lines).
    pub lines: usize,
    pub mean_speed: Option<f64>,
    pub mean_theta_out_deg: Option<f64>,
    pub mean_omega_out_deg: Option<f64>,
}

/// The flow of one or more exposures, bins over [0, 360) world degrees.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct FlowTable {
    pub bin_deg: f64,
    pub bins: Vec<FlowBin>,
}

/// The per-bin geometry the mapping needs: apparent outlet angle (from the
/// tangent, radians) and horizontal speed, measured or interpolated.
#[derive(Debug, Clone, Copy)]
struct BinShape {
    theta_out_im: f64,
    v_h: f64,
}

/// The number of `bin_deg` bins round the circle (the tables' bins, which
/// [`bin_of_deg`] indexes).
pub fn bin_count(bin_deg: f64) -> usize {
    (360.0 / bin_deg).round() as usize
}

/// The bin of `n` of `bin_deg` that a world angle falls in, degrees taken
/// round the circle (a line's vane angle, a pixel's, a circle's sample):
/// one rule for every estimator, so that a line and the light it leaves
/// are never counted in neighbouring bins. The last bin takes what
/// rounding puts past 360°.
pub fn bin_of_deg(angle_deg: f64, bin_deg: f64, n: usize) -> usize {
    ((angle_deg.rem_euclid(360.0) / bin_deg) as usize).min(n - 1)
}

/// The measured means per bin, the gaps filled from the nearest bins with
/// lines on either side (around the circle; all bins equal to the overall
/// mean with fewer than two such bins).
fn shapes(trajectories: &[Trajectory], bin_deg: f64) -> Option<Vec<BinShape>> {
    let n = bin_count(bin_deg);
    let mut sums = vec![(0.0, 0.0, 0usize); n];
    for t in trajectories {
        let b = bin_of_deg(t.theta_vane_deg, bin_deg, n);
        sums[b].0 += t.theta_out_im_deg.to_radians();
        sums[b].1 += t.v_h();
        sums[b].2 += 1;
    }
    let known: Vec<(usize, BinShape)> = sums
        .iter()
        .enumerate()
        .filter(|(_, s)| s.2 > 0)
        .map(|(b, s)| {
            let k = s.2 as f64;
            (
                b,
                BinShape {
                    theta_out_im: s.0 / k,
                    v_h: s.1 / k,
                },
            )
        })
        .collect();
    if known.is_empty() {
        return None;
    }
    Some(
        (0..n)
            .map(|b| {
                if let Some((_, s)) = known.iter().find(|(k, _)| *k == b) {
                    return *s;
                }
                // The nearest known bins before and after, around the circle.
                let dist_after = |k: usize| (k + n - b) % n;
                let before = known.iter().max_by_key(|(k, _)| dist_after(*k)).unwrap();
                let after = known.iter().min_by_key(|(k, _)| dist_after(*k)).unwrap();
                let (d0, d1) = (
                    (n - dist_after(before.0)) as f64,
                    dist_after(after.0) as f64,
                );
                let a = d0 / (d0 + d1);
                BinShape {
                    theta_out_im: before.1.theta_out_im
                        + a * (after.1.theta_out_im - before.1.theta_out_im),
                    v_h: before.1.v_h + a * (after.1.v_h - before.1.v_h),
                }
            })
            .collect(),
    )
}

/// At most this many rounds of the search that maps a ring pixel to its
/// vane angle ([`streak_through`]), on the [`AlongTable`], which stop when
/// a round moves it by under [`MAPPING_TOLERANCE_RAD`] (6 · 10⁻⁴ degree:
/// the bins are 5°); one exact round follows.
const MAPPING_ROUNDS: usize = 16;
/// See [`MAPPING_ROUNDS`].
const MAPPING_TOLERANCE_RAD: f64 = 1e-5;
/// The [`AlongTable`]'s node spacing: 1 px of `q = √(r² − R²)` and 0.1°
/// of outlet angle (bilinear error about 10⁻⁶ rad on the paper's rig),
/// wider only to keep to [`ALONG_TABLE_MAX_NODES`] per axis.
const ALONG_TABLE_STEP: (f64, f64) = (1.0, 0.1);
/// See [`ALONG_TABLE_STEP`]: a wide ring or a wild spread of outlet
/// angles costs a coarser table, not an unbounded one.
const ALONG_TABLE_MAX_NODES: usize = 1024;

/// The outlet angle and horizontal speed at vane angle `theta_deg`:
/// linear between the centres of the two bins it lies between (round the
/// circle; the bins tile it, `bin_deg` a whole part of 360°).
#[cfg(test)]
fn shape_at(shapes: &[BinShape], theta_deg: f64, bin_deg: f64) -> BinShape {
    shape_at_bins(shapes, theta_deg / bin_deg)
}

/// [`shape_at`] with the vane angle in bins (`theta_deg / bin_deg`): in
/// [`streak_through`]'s rounds a multiplication, no division, and the
/// wrap an integer's, no fmod.
fn shape_at_bins(shapes: &[BinShape], bins: f64) -> BinShape {
    shape_and_slope_at_bins(shapes, bins).0
}

/// [`shape_at_bins`] and the outlet angle's slope there, radians per bin.
fn shape_and_slope_at_bins(shapes: &[BinShape], bins: f64) -> (BinShape, f64) {
    let n = shapes.len() as i64;
    let x = bins - 0.5;
    let lo = floor(x);
    let a = x - lo;
    // lo is −1 below the first centre: the last bin's.
    let lo = lo as i64;
    let i0 = if (0..n).contains(&lo) {
        lo
    } else {
        lo.rem_euclid(n)
    };
    let i1 = if i0 + 1 == n { 0 } else { i0 + 1 };
    let (s0, s1) = (shapes[i0 as usize], shapes[i1 as usize]);
    let slope = s1.theta_out_im - s0.theta_out_im;
    let shape = BinShape {
        theta_out_im: s0.theta_out_im + a * slope,
        v_h: s0.v_h + a * (s1.v_h - s0.v_h),
    };
    (shape, slope)
}

/// ⌊x⌋ by truncation (exact for |x| < 2⁶³; no libm call where the
/// target lacks a rounding instruction).
fn floor(x: f64) -> f64 {
    let t = x as i64 as f64;
    if t > x { t - 1.0 } else { t }
}

/// [`along`]'s `δ` on a grid of the ring's radii and the bins' outlet
/// angles (which [`shape_at`] never leaves), bilinear between the nodes:
/// the rounds of [`streak_through`]'s search cost a few loads, not a
/// square root, an arctangent and a sine each (they were a quarter of
/// `spread`'s time). It also holds where the search starts: the bins'
/// mean outlet angle. The radius axis is uniform in `q = √(r² − R²)`, in
/// which `δ` is smooth down to the vane circle (`s = q` for θ_o = 0), not
/// in `r` (its curvature near R made the inner edge 10× worse).
struct AlongTable {
    r_v: f64,
    /// The bins' mean outlet angle (rad), where [`streak_through`] starts.
    start_theta_out: f64,
    /// The axes: `q` ([`AlongTable::radius`], px) and outlet angle (rad).
    q: Axis,
    o: Axis,
    /// `δ` at node (`q` i, angle j), row-major `i · o.n + j`.
    delta: Vec<f64>,
}

/// A uniform axis of an [`AlongTable`]: first node, nodes per unit (the
/// spacing's inverse: a multiplication per lookup), node count (≥ 2).
#[derive(Debug, Clone, Copy)]
struct Axis {
    first: f64,
    per_unit: f64,
    n: usize,
}

/// Where a value falls on an [`Axis`]: the node below and the fraction of
/// the way to the next (clamped to the axis).
#[derive(Debug, Clone, Copy)]
struct Cell {
    i: usize,
    a: f64,
}

impl Axis {
    /// At least two nodes over `[lo, hi]`, `step` apart or wider to keep
    /// to [`ALONG_TABLE_MAX_NODES`].
    fn new(lo: f64, hi: f64, step: f64) -> Axis {
        let n = (((hi - lo) / step).ceil() as usize + 1).clamp(2, ALONG_TABLE_MAX_NODES);
        let step = ((hi - lo) / (n - 1) as f64).max(step);
        Axis {
            first: lo,
            per_unit: 1.0 / step,
            n,
        }
    }

    fn node(&self, i: usize) -> f64 {
        self.first + i as f64 / self.per_unit
    }

    fn cell(&self, x: f64) -> Cell {
        let t = ((x - self.first) * self.per_unit).clamp(0.0, (self.n - 1) as f64);
        let i = (t as usize).min(self.n - 2);
        Cell { i, a: t - i as f64 }
    }
}

impl AlongTable {
    fn new(r_v: f64, (r_lo, r_hi): (f64, f64), shapes: &[BinShape]) -> AlongTable {
        let (o_lo, o_hi) = shapes.iter().fold((f64::MAX, f64::MIN), |(lo, hi), s| {
            (lo.min(s.theta_out_im), hi.max(s.theta_out_im))
        });
        let start_theta_out =
            shapes.iter().map(|s| s.theta_out_im).sum::<f64>() / shapes.len() as f64;
        let q = Axis::new(abscissa(r_v, r_lo), abscissa(r_v, r_hi), ALONG_TABLE_STEP.0);
        let o = Axis::new(o_lo, o_hi, ALONG_TABLE_STEP.1.to_radians());
        let angles: Vec<(f64, f64)> = (0..o.n).map(|j| o.node(j).sin_cos()).collect();
        let delta = (0..q.n)
            .flat_map(|i| {
                let radius = q.node(i).hypot(r_v);
                angles.iter().map(move |&sc| along_sc(r_v, sc, radius).0)
            })
            .collect();
        AlongTable {
            r_v,
            start_theta_out,
            q,
            o,
            delta,
        }
    }

    /// Where radius `r` falls on the table ([`abscissa`]), once per pixel,
    /// not once per round.
    fn radius(&self, r: f64) -> Cell {
        self.q.cell(abscissa(self.r_v, r))
    }

    /// `δ` at radius `at` ([`AlongTable::radius`]) and outlet angle `th_o`,
    /// bilinear (clamped to the grid), and its slope in `th_o` there.
    fn delta(&self, at: Cell, th_o: f64) -> (f64, f64) {
        let Cell { i: j, a: b } = self.o.cell(th_o);
        let no = self.o.n;
        let k = at.i * no + j;
        let d = &self.delta;
        let (rise_near, rise_far) = (d[k + 1] - d[k], d[k + no + 1] - d[k + no]);
        let near = d[k] + b * rise_near;
        let far = d[k + no] + b * rise_far;
        let rise = rise_near + at.a * (rise_far - rise_near);
        (near + at.a * (far - near), rise * self.o.per_unit)
    }
}

/// The [`AlongTable`]'s abscissa of radius `r`: `q = √(r² − R²)`, R the
/// vane circle's `r_v` (0 inside it).
fn abscissa(r_v: f64, r: f64) -> f64 {
    (r * r - r_v * r_v).max(0.0).sqrt()
}

/// The streak through the ring point at frame angle `phi` and radius `r`
/// (pixels): its vane angle θ (frame, radians), the bins' shape there and
/// its `cos α` there. θ solves θ = φ − δ(r, θ_out(θ)) ([`along`]), θ_out
/// and v_h taken between the bins' centres ([`shape_at`]) so that the map
/// is continuous: one bin's outlet angle for all its pixels leaves gaps
/// and overlaps at the bins' edges, where the next bin's streaks leave at
/// another angle. The search starts at the bins' mean outlet angle
/// ([`AlongTable`]'s) and takes Newton's steps (a plain fixed-point round
/// where the slope is flat), δ moving by a small part of θ's change
/// through θ_out; its rounds run on `table`, and one exact fixed-point
/// round ([`along_sc`]) ends it, so the answer does not carry the table's
/// interpolation error.
fn streak_through(
    shapes: &[BinShape],
    table: &AlongTable,
    (phi, r): (f64, f64),
    sense: model::frame::Sense,
    bin_deg: f64,
) -> (f64, BinShape, f64) {
    // A frame angle in world bins, in one multiplication.
    let to_bins = sense.mirror_angle(1.0).to_degrees() / bin_deg;
    let shape_of = |theta_frame: f64| shape_at_bins(shapes, theta_frame * to_bins);
    let at = table.radius(r);
    let mut theta = phi - table.delta(at, table.start_theta_out).0;
    for _ in 0..MAPPING_ROUNDS {
        let (shape, slope) = shape_and_slope_at_bins(shapes, theta * to_bins);
        let (delta, rise) = table.delta(at, shape.theta_out_im);
        // Newton on θ + δ(θ_out(θ)) − φ, its slope 1 + δ′ θ_out′; a plain
        // round where that is flat or turns (a wild jump of the bins'
        // outlet angles), as the fixed point did.
        let gain = 1.0 + rise * slope * to_bins;
        let next = if gain > 0.2 {
            theta - (theta + delta - phi) / gain
        } else {
            phi - delta
        };
        let moved = (next - theta).abs();
        theta = next;
        if moved < MAPPING_TOLERANCE_RAD {
            break;
        }
    }
    let shape = shape_of(theta);
    let (delta, cos_a) = along_sc(table.r_v, shape.theta_out_im.sin_cos(), r);
    (phi - delta, shape, cos_a)
}

/// Where a streak from the vane circle (radius `r_v`) at outlet angle `th_o`
/// (from the tangent) is at radius `r`: the angle `δ` it has turned past its
/// ejection point (ccw frame) and `cos α`, α its angle to the radial.
/// With `s` the distance along the streak, `r² = R² + s² + 2 R s sin θ_o`
/// and `δ = atan2(s cos θ_o, R + s sin θ_o)`.
fn along(r_v: f64, th_o: f64, r: f64) -> (f64, f64) {
    along_sc(r_v, th_o.sin_cos(), r)
}

/// [`along`] given the outlet angle's sine and cosine (once per bin, not
/// once per pixel).
fn along_sc(r_v: f64, (so, co): (f64, f64), r: f64) -> (f64, f64) {
    let s = -r_v * so + (r * r - r_v * r_v * co * co).max(0.0).sqrt();
    let delta = (s * co).atan2(r_v + s * so);
    (delta, (s + r_v * so) / r)
}

/// A sigma-clipped mean and standard deviation: the background level of a
/// sector and its pixel noise, robust to the streaks crossing it (values
/// beyond 3 σ of the centre left out, three rounds, from the median and
/// 1.4826 MAD), unbiased for symmetric noise.
fn clipped_mean(values: &mut [f32]) -> (f64, f64) {
    if values.is_empty() {
        return (0.0, 0.0);
    }
    values.sort_by(f32::total_cmp);
    let median = values[values.len() / 2] as f64;
    let mut dev: Vec<f32> = values
        .iter()
        .map(|v| (*v as f64 - median).abs() as f32)
        .collect();
    dev.sort_by(f32::total_cmp);
    let mut sigma = 1.4826 * dev[dev.len() / 2] as f64;
    let mut centre = median;
    for _ in 0..3 {
        let keep: Vec<f64> = values
            .iter()
            .map(|v| *v as f64)
            .filter(|v| (v - centre).abs() <= 3.0 * sigma.max(1e-12))
            .collect();
        if keep.is_empty() {
            break;
        }
        centre = keep.iter().sum::<f64>() / keep.len() as f64;
        sigma = model::stats::sd(&keep).unwrap_or(sigma);
    }
    (centre, sigma)
}

/// A ring pixel: frame radius and polar angle, and its value.
struct RingPixel {
    r: f64,
    phi: f64,
    value: f32,
}

/// The ring's pixels (ideal positions inside the rig's examined ring),
/// each less the reference frame's value there when there is one.
fn ring_pixels(
    image: &GrayImage,
    reference: Option<&GrayImage>,
    rig: &Rig,
    frame: &DiscFrame,
) -> Vec<RingPixel> {
    let lens = rig.lens();
    let (w, h) = (image.width as usize, image.height as usize);
    let map = UndistortMap::new(&lens, -0.5, -0.5, w as f64 - 0.5, h as f64 - 0.5, 32.0);
    let (r0, r1) = rig.ring_px();
    // Rows in parallel, joined in their order: the pixels' order (which
    // the bins' sums follow) does not depend on the threads.
    let rows: Vec<Vec<RingPixel>> = (0..h)
        .into_par_iter()
        .map_init(
            || vec![[0.0; 2]; w],
            |row, v| {
                map.approx_row(v as f64, 0.0, 1.0, row);
                let mut out = Vec::new();
                for (u, q) in row.iter().enumerate() {
                    let p = frame.from_ideal(IdealPixel(Point2::new(q[0], q[1]))).0;
                    let r = p.coords.norm();
                    if r >= r0 && r < r1 {
                        let i = v * w + u;
                        out.push(RingPixel {
                            r,
                            phi: p.y.atan2(p.x),
                            value: image.data[i] - reference.map_or(0.0, |f| f.data[i]),
                        });
                    }
                }
                out
            },
        )
        .collect();
    rows.into_iter().flatten().collect()
}

/// The share of each bin's part of the ring that the image sees: a grid of
/// (radius, vane angle) samples mapped to raw pixels.
fn coverage(rig: &Rig, frame: &DiscFrame, shapes: &[BinShape], bin_deg: f64) -> Vec<f64> {
    const NR: usize = 12;
    const NA: usize = 8;
    let lens = rig.lens();
    let (r0, r1) = rig.ring_px();
    let r_v = rig.vane_radius_px();
    let (w, h) = (rig.image.width_px as f64, rig.image.height_px as f64);
    shapes
        .iter()
        .enumerate()
        .map(|(b, s)| {
            let mut inside = 0;
            for i in 0..NR {
                let r = r0 + (r1 - r0) * (i as f64 + 0.5) / NR as f64;
                let (delta, _) = along(r_v, s.theta_out_im, r);
                for j in 0..NA {
                    let world = (b as f64 + (j as f64 + 0.5) / NA as f64) * bin_deg;
                    let phi = frame.sense.mirror_angle(world.to_radians()) + delta;
                    let p = model::frame::DiscPoint(Point2::new(r * phi.cos(), r * phi.sin()));
                    let q = lens.raw_from_ideal(frame.to_ideal(p)).0;
                    if q.x >= -0.5 && q.x < w - 0.5 && q.y >= -0.5 && q.y < h - 0.5 {
                        inside += 1;
                    }
                }
            }
            inside as f64 / (NR * NA) as f64
        })
        .collect()
}

/// The background sector of a frame polar angle.
fn sector_of(phi: f64) -> usize {
    let sectors = (360.0 / BACKGROUND_SECTOR_DEG) as usize;
    ((phi.rem_euclid(std::f64::consts::TAU).to_degrees() / BACKGROUND_SECTOR_DEG) as usize)
        .min(sectors - 1)
}

/// The ring pixels' values per sector of frame polar angle, ascending.
fn sector_values(pixels: &[RingPixel]) -> Vec<Vec<f32>> {
    let sectors = (360.0 / BACKGROUND_SECTOR_DEG) as usize;
    let mut by_sector: Vec<Vec<f32>> = vec![Vec::new(); sectors];
    for p in pixels {
        by_sector[sector_of(p.phi)].push(p.value);
    }
    for v in &mut by_sector {
        v.sort_by(f32::total_cmp);
    }
    by_sector
}

/// Background level and noise per sector ([`sector_values`]).
fn backgrounds(sectors: &mut [Vec<f32>]) -> Vec<(f64, f64)> {
    sectors.iter_mut().map(|v| clipped_mean(v)).collect()
}

/// The crossing estimator ([`crossings`]) of one exposure: streaks
/// crossing the ring per bin, averaged over its circles, and scaled to the
/// bin's whole arc; nothing in a bin the image covers less than
/// [`MIN_COVERAGE`] (`cover`), as for the light (and most of the circles
/// are outside the image: not walking them is most of the cost).
fn crossing_counts(
    image: &GrayImage,
    rig: &Rig,
    frame: &DiscFrame,
    shapes: &[BinShape],
    cover: &[f64],
    bin_deg: f64,
    noise: f64,
) -> Vec<crossings::Crossed> {
    let lens = rig.lens();
    let theta: Vec<f64> = shapes
        .iter()
        .zip(cover)
        .map(|(s, c)| {
            if *c >= MIN_COVERAGE {
                s.theta_out_im
            } else {
                f64::NAN
            }
        })
        .collect();
    let g = crossings::Geometry {
        lens: &lens,
        frame,
        ring_px: rig.ring_px(),
        r_vane_px: rig.vane_radius_px(),
        bin_deg,
        theta_out_im: &theta,
        noise,
    };
    crossings::crossings(image, &g)
}

/// The angular flow of one exposure, from its image, its rig and the
/// trajectories measured in it (their bins' outlet angles and speeds
/// shape the mapping). An image without trajectories gives an all-zero
/// table (nothing to map the light with).
///
/// `reference` is a frame of the same scene without flow
/// ([`reference_frame`]): the ring's light is then taken from the image
/// less the reference, whose backgrounds (the sectors' levels) are what
/// the scene left, such as the flow's dust. Why: a sector's low quantile
/// is the background between the streaks only where the background is
/// flat; under even lighting the ground's texture and gradients put light
/// at vane angles no granule leaves from. The crossings and the lines'
/// brightness, with their own local baselines, use the image alone.
/// A reference of another size than the image, or of another level
/// ([`MAX_REFERENCE_LEVEL_RATIO`]), is an error naming `background`.
pub fn angular_flow(
    image: &GrayImage,
    reference: Option<&GrayImage>,
    rig: &Rig,
    trajectories: &[Trajectory],
    bin_deg: f64,
) -> Result<FlowTable, Error> {
    if !((0.5..=90.0).contains(&bin_deg)
        && (360.0 / bin_deg - bin_count(bin_deg) as f64).abs() < 1e-9)
    {
        return Err(
            model::Error::invalid("flow_bin_deg", bin_deg, "[0.5, 90] dividing 360").into(),
        );
    }
    if let Some(f) = reference {
        check_reference(image, f)?;
    }
    let frame = DiscFrame::new(rig.lens().ideal_from_raw(rig.center_raw()), rig.disc.sense);
    let n = bin_count(bin_deg);
    let Some(shapes) = shapes(trajectories, bin_deg) else {
        return Ok(FlowTable::from_light(
            bin_deg,
            [vec![0.0; n], vec![0.0; n]],
            vec![Default::default(); n],
            trajectories,
        ));
    };
    let pixels = ring_pixels(image, reference, rig, &frame);
    let noise = crossings::pixel_noise(image);
    // The difference's own noise (the reference's adds to the image's).
    let light_noise = match reference {
        Some(f) => crossings::pixel_noise(&difference(image, f)),
        None => noise,
    };
    let mut sectors = sector_values(&pixels);
    let between = streak_light::between_streaks(&sectors, light_noise);
    let background = backgrounds(&mut sectors);
    let binned = BinnedLight::of(
        &pixels,
        (&background, &between),
        &shapes,
        rig,
        &frame,
        bin_deg,
    );
    let cover = coverage(rig, &frame, &shapes, bin_deg);
    let [light, streak] = binned.kept(&cover);
    let crossed = crossing_counts(image, rig, &frame, &shapes, &cover, bin_deg, noise);
    let brightness = streak_light::bin_brightness(image, rig, &frame, trajectories, bin_deg);
    let mut table = FlowTable::from_light(bin_deg, [light, cover], crossed, trajectories);
    for ((bin, s), values) in table.bins.iter_mut().zip(streak).zip(brightness) {
        bin.streak_light = s;
        bin.set_brightness(values);
    }
    Ok(table)
}

/// A reference frame (docs/model.md §16) from frames of the scene without
/// flow, taken with the trial's camera and lighting: their pixel mean (so
/// several frames lower its noise). No frames, or frames of different
/// sizes, are an error naming `background`.
pub fn reference_frame(frames: &[GrayImage]) -> Result<GrayImage, Error> {
    let mut mean = FrameMean::default();
    for f in frames {
        mean.add(f)?;
    }
    mean.mean()
}

/// The running pixel mean of frames of one size, added one at a time (so
/// that however many frames a user names, one is held at once).
#[derive(Debug, Clone, Default)]
pub struct FrameMean {
    size: (u32, u32),
    sum: Vec<f64>,
    frames: usize,
}

impl FrameMean {
    /// Adds a frame; one of another size than the first is an error
    /// naming `background`.
    pub fn add(&mut self, frame: &GrayImage) -> Result<(), Error> {
        if self.frames == 0 {
            self.size = (frame.width, frame.height);
            self.sum = vec![0.0; frame.data.len()];
        }
        check_same_size(self.size, frame)?;
        for (s, &v) in self.sum.iter_mut().zip(&frame.data) {
            *s += v as f64;
        }
        self.frames += 1;
        Ok(())
    }

    /// The mean of the frames added; none is an error naming `background`.
    pub fn mean(&self) -> Result<GrayImage, Error> {
        if self.frames == 0 {
            return Err(
                model::Error::invalid("background", "no frames", "at least one frame").into(),
            );
        }
        let n = self.frames as f64;
        Ok(GrayImage {
            width: self.size.0,
            height: self.size.1,
            data: self.sum.iter().map(|s| (s / n) as f32).collect(),
        })
    }
}

/// The widest ratio of a reference frame's median level to its image's
/// that is taken as the same camera settings: the flow brightens an image,
/// a frame of other settings (8 bits against 16, another gain) is off by
/// far more (16 and 256 between 8 and 12 or 16 bits).
pub const MAX_REFERENCE_LEVEL_RATIO: f64 = 4.0;

/// A reference frame must be the image's size, and its level the image's
/// within [`MAX_REFERENCE_LEVEL_RATIO`] (their medians, floored at one
/// level).
fn check_reference(image: &GrayImage, reference: &GrayImage) -> Result<(), Error> {
    check_same_size((image.width, image.height), reference)?;
    let median = |g: &GrayImage| {
        let mut v = g.data.clone();
        let mid = v.len() / 2;
        let (_, m, _) = v.select_nth_unstable_by(mid, f32::total_cmp);
        (*m as f64).max(1.0)
    };
    let (a, b) = (median(image), median(reference));
    let ratio = b / a;
    if (1.0 / MAX_REFERENCE_LEVEL_RATIO..=MAX_REFERENCE_LEVEL_RATIO).contains(&ratio) {
        return Ok(());
    }
    Err(model::Error::invalid(
        "background",
        format!("a median level of {b} against the image's {a}"),
        format!(
            "within {MAX_REFERENCE_LEVEL_RATIO}x of the image's (a frame of the same camera \
             settings and bit depth)"
        ),
    )
    .into())
}

/// A reference frame must be the image's size (`width`, `height`).
fn check_same_size((width, height): (u32, u32), reference: &GrayImage) -> Result<(), Error> {
    if (reference.width, reference.height) == (width, height) {
        return Ok(());
    }
    Err(model::Error::invalid(
        "background",
        format!("{} x {} px", reference.width, reference.height),
        format!("the image's {width} x {height} px"),
    )
    .into())
}

/// `image − reference`, pixel by pixel (same sizes).
fn difference(image: &GrayImage, reference: &GrayImage) -> GrayImage {
    GrayImage {
        width: image.width,
        height: image.height,
        data: image
            .data
            .iter()
            .zip(&reference.data)
            .map(|(a, b)| a - b)
            .collect(),
    }
}

/// Each bin's light from the ring's pixels: the excess over the plain
/// background and over the background between the streaks, each weighted
/// by `v_h · cos α` (the streak's dwell per pixel undone), and the
/// variance of the first from the sectors' noise.
struct BinnedLight {
    light: Vec<f64>,
    streak: Vec<f64>,
    variance: Vec<f64>,
}

impl BinnedLight {
    /// Maps each pixel to its streak's vane angle and adds its light to
    /// that bin; `background` per sector is `(level, σ)`, `between` the
    /// between-streaks level.
    fn of(
        pixels: &[RingPixel],
        (background, between): (&[(f64, f64)], &[f64]),
        shapes: &[BinShape],
        rig: &Rig,
        frame: &DiscFrame,
        bin_deg: f64,
    ) -> BinnedLight {
        let n = shapes.len();
        let r_v = rig.vane_radius_px();
        let sense = frame.sense;
        let bin_of_frame =
            |theta_frame: f64| bin_of_deg(sense.mirror_angle(theta_frame).to_degrees(), bin_deg, n);
        let table = AlongTable::new(r_v, rig.ring_px(), shapes);
        let mut out = BinnedLight {
            light: vec![0.0; n],
            streak: vec![0.0; n],
            variance: vec![0.0; n],
        };
        // Each pixel's bin and terms in parallel (the mapping is most of
        // the cost), summed after in the pixels' order: the same sums
        // whatever the threads.
        let terms: Vec<(usize, [f64; 3])> = pixels
            .par_iter()
            .map(|p| {
                let (level, sigma) = background[sector_of(p.phi)];
                let excess = p.value as f64 - level;
                let (theta, shape, cos_a) =
                    streak_through(shapes, &table, (p.phi, p.r), sense, bin_deg);
                let b = bin_of_frame(theta);
                let weight = shape.v_h * cos_a;
                let streak = (p.value as f64 - between[sector_of(p.phi)]) * weight;
                (b, [excess * weight, streak, (sigma * weight).powi(2)])
            })
            .collect();
        for (b, [light, streak, variance]) in terms {
            out.light[b] += light;
            out.streak[b] += streak;
            out.variance[b] += variance;
        }
        out
    }

    /// The light and the streak light over each bin's coverage, 0 where
    /// the coverage is below [`MIN_COVERAGE`] or the light not
    /// [`SIGNIFICANCE`] times its noise. Why not clamp at zero: clamping
    /// every noisy bin would add the positive half of the noise of all the
    /// empty bins to the flow.
    fn kept(self, cover: &[f64]) -> [Vec<f64>; 2] {
        let variance = self.variance;
        [self.light, self.streak].map(|mut l| {
            for ((l, c), var) in l.iter_mut().zip(cover).zip(&variance) {
                let significant = *l > SIGNIFICANCE * var.sqrt();
                *l = if *c >= MIN_COVERAGE && significant {
                    *l / c
                } else {
                    0.0
                };
            }
            l
        })
    }
}

impl FlowBin {
    /// Sets the lines' brightness values (ascending), their count
    /// and their mean.
    fn set_brightness(&mut self, values: Vec<f64>) {
        self.bright_lines = values.len();
        self.line_brightness = model::stats::mean(&values);
        self.brightness_values = values;
    }
}

impl FlowTable {
    /// A table from per-bin light, coverage and crossings, with the lines'
    /// statistics.
    fn from_light(
        bin_deg: f64,
        [light, coverage]: [Vec<f64>; 2],
        crossed: Vec<crossings::Crossed>,
        trajectories: &[Trajectory],
    ) -> FlowTable {
        let n = light.len();
        // Each bin's lines, in their input order, binned in one pass.
        let mut by_bin: Vec<Vec<&Trajectory>> = vec![Vec::new(); n];
        for t in trajectories {
            by_bin[bin_of_deg(t.theta_vane_deg, bin_deg, n)].push(t);
        }
        let bins = by_bin
            .into_iter()
            .enumerate()
            .map(|(b, sel)| {
                let lo = b as f64 * bin_deg;
                let hi = if b + 1 == n { 360.0 } else { lo + bin_deg };
                let mean = |f: fn(&Trajectory) -> f64| {
                    model::stats::mean(&sel.iter().map(|t| f(t)).collect::<Vec<_>>())
                };
                FlowBin {
                    theta_vane_lo_deg: lo,
                    theta_vane_hi_deg: hi,
                    light: light[b],
                    coverage: coverage[b],
                    crossings: crossed[b].streaks,
                    lit_fraction: crossed[b].lit_fraction,
                    ring_samples: crossed[b].samples,
                    streak_light: 0.0,
                    bright_lines: 0,
                    line_brightness: None,
                    brightness_values: Vec::new(),
                    mass_share: 0.0,
                    lines: sel.len(),
                    mean_speed: mean(|t| t.speed),
                    mean_theta_out_deg: mean(|t| t.theta_out_deg),
                    mean_omega_out_deg: mean(|t| t.omega_out_deg),
                }
            })
            .collect();
        let mut t = FlowTable { bin_deg, bins };
        t.normalise();
        t
    }

    fn normalise(&mut self) {
        let shares = shares_of(self.bins.iter().map(|b| b.light.max(0.0)).collect());
        for (b, s) in self.bins.iter_mut().zip(shares) {
            b.mass_share = s;
        }
    }

    /// Several exposures together: light and lines add (so an exposure
    /// weighs by the light it caught), means weighted by line count, the
    /// coverage is the largest. `None` for no table or different bins.
    pub fn combine<T: std::borrow::Borrow<FlowTable>>(tables: &[T]) -> Option<FlowTable> {
        let tables: Vec<&FlowTable> = tables.iter().map(Borrow::borrow).collect();
        let first = *tables.first()?;
        if tables
            .iter()
            .any(|t| t.bins.len() != first.bins.len() || t.bin_deg != first.bin_deg)
        {
            return None;
        }
        let mut out = first.clone();
        for (b, bin) in out.bins.iter_mut().enumerate() {
            let all = tables.iter().map(|t| &t.bins[b]);
            bin.light = all.clone().map(|x| x.light).sum();
            bin.coverage = all.clone().map(|x| x.coverage).fold(0.0, f64::max);
            bin.crossings = all.clone().map(|x| x.crossings).sum();
            bin.ring_samples = all.clone().map(|x| x.ring_samples).sum();
            bin.streak_light = all.clone().map(|x| x.streak_light).sum();
            let mut values: Vec<f64> = all
                .clone()
                .flat_map(|x| x.brightness_values.iter().copied())
                .collect();
            values.sort_by(f64::total_cmp);
            bin.set_brightness(values);
            bin.lit_fraction = if bin.ring_samples > 0.0 {
                all.clone()
                    .map(|x| x.lit_fraction * x.ring_samples)
                    .sum::<f64>()
                    / bin.ring_samples
            } else {
                0.0
            };
            bin.lines = all.clone().map(|x| x.lines).sum();
            let wmean = |f: fn(&FlowBin) -> Option<f64>| {
                let (s, k) = all.clone().fold((0.0, 0usize), |(s, k), x| match f(x) {
                    Some(v) => (s + v * x.lines as f64, k + x.lines),
                    None => (s, k),
                });
                (k > 0).then(|| s / k as f64)
            };
            bin.mean_speed = wmean(|x| x.mean_speed);
            bin.mean_theta_out_deg = wmean(|x| x.mean_theta_out_deg);
            bin.mean_omega_out_deg = wmean(|x| x.mean_omega_out_deg);
        }
        out.normalise();
        Some(out)
    }

    /// Each bin's share of the table's lines (the count estimator).
    pub fn line_shares(&self) -> Vec<f64> {
        shares_of(self.bins.iter().map(|b| b.lines as f64).collect())
    }

    /// Each bin's share of the streaks crossing the ring (the crossing
    /// estimator).
    pub fn crossing_shares(&self) -> Vec<f64> {
        shares_of(self.bins.iter().map(|b| b.crossings.max(0.0)).collect())
    }

    /// Each bin's share of the streaks by their light ([`streak_light`]):
    /// its streak light over one streak's brightness, fitted through the
    /// lines near it.
    pub fn streak_light_shares(&self) -> Vec<f64> {
        let bins: Vec<(f64, &[f64])> = self
            .bins
            .iter()
            .map(|b| (b.streak_light, b.brightness_values.as_slice()))
            .collect();
        streak_light::shares(&bins)
    }

    /// The lines' detection efficiency against the lit fraction, fitted
    /// over the bins of at least [`MIN_FIT_LINES`] lines: `(a, b)` of
    /// lines / crossings ≈ a + b f, weighted by the lines. `None` with
    /// fewer than 3 such bins or no spread in f.
    pub fn efficiency_fit(&self) -> Option<(f64, f64)> {
        let pts: Vec<(f64, f64, f64)> = self
            .bins
            .iter()
            .filter(|b| b.lines >= MIN_FIT_LINES && b.crossings > 0.0 && b.ring_samples > 0.0)
            .map(|b| (b.lit_fraction, b.lines as f64 / b.crossings, b.lines as f64))
            .collect();
        if pts.len() < 3 {
            return None;
        }
        let sw: f64 = pts.iter().map(|p| p.2).sum();
        let mx = pts.iter().map(|p| p.2 * p.0).sum::<f64>() / sw;
        let my = pts.iter().map(|p| p.2 * p.1).sum::<f64>() / sw;
        let sxx: f64 = pts.iter().map(|p| p.2 * (p.0 - mx).powi(2)).sum();
        let sxy: f64 = pts.iter().map(|p| p.2 * (p.0 - mx) * (p.1 - my)).sum();
        if sxx <= 1e-12 * sw {
            return None;
        }
        let slope = sxy / sxx;
        Some((my - slope * mx, slope))
    }

    /// Each bin's share of its lines divided by the fitted efficiency at
    /// its lit fraction ([`FlowTable::efficiency_fit`], floored at
    /// [`MIN_EFFICIENCY`]): the count of lines, corrected for the streaks
    /// a crowded bin hides. The plain line shares without a fit.
    pub fn corrected_line_shares(&self) -> Vec<f64> {
        let Some((a, b)) = self.efficiency_fit() else {
            return self.line_shares();
        };
        shares_of(
            self.bins
                .iter()
                .map(|x| x.lines as f64 / (a + b * x.lit_fraction).max(MIN_EFFICIENCY))
                .collect(),
        )
    }

    /// flow.csv: one row per bin; with `mass_flow_kg_per_s` (the spread
    /// command) a `mass_flow_kg_per_s` column after `mass_share`. Empty
    /// cells where a bin has no line.
    pub fn to_csv(&self, mass_flow_kg_per_s: Option<f64>) -> String {
        let mut s = String::from("theta_vane_lo_deg,theta_vane_hi_deg,mass_share,");
        if mass_flow_kg_per_s.is_some() {
            s.push_str("mass_flow_kg_per_s,");
        }
        s.push_str(
            "light,coverage,crossings,lit_fraction,ring_samples,streak_light,bright_lines,\
             line_brightness,line_brightness_values,lines,mean_speed_m_s,\
             mean_theta_out_deg,mean_omega_out_deg\n",
        );
        let opt = |v: Option<f64>| v.map(|x| format!("{x:.6}")).unwrap_or_default();
        // Space-separated: the cell stays one CSV field.
        let values = |v: &[f64]| {
            v.iter()
                .map(|x| format!("{x:.9e}"))
                .collect::<Vec<_>>()
                .join(" ")
        };
        for b in &self.bins {
            s.push_str(&format!(
                "{},{},{:.9},",
                b.theta_vane_lo_deg, b.theta_vane_hi_deg, b.mass_share
            ));
            if let Some(m) = mass_flow_kg_per_s {
                s.push_str(&format!("{:.9},", b.mass_share * m));
            }
            s.push_str(&format!(
                "{:.6e},{:.4},{:.4},{:.6},{},{:.6e},{},{},{},{},{},{},{}\n",
                b.light,
                b.coverage,
                b.crossings,
                b.lit_fraction,
                b.ring_samples,
                b.streak_light,
                b.bright_lines,
                opt(b.line_brightness),
                values(&b.brightness_values),
                b.lines,
                opt(b.mean_speed),
                opt(b.mean_theta_out_deg),
                opt(b.mean_omega_out_deg)
            ));
        }
        s
    }

    /// Reads [`FlowTable::to_csv`]'s output back (either form; a file
    /// from before the `crossings` column reads with no crossings, one
    /// from before `streak_light` with no streak light).
    pub fn from_csv(text: &str) -> Result<FlowTable, Error> {
        let bad = |line: usize, what: &str| {
            model::Error::invalid(
                &format!("flow.csv line {line}"),
                what,
                "the documented columns",
            )
            .into()
        };
        let mut lines = text.lines();
        let header: Vec<&str> = lines
            .next()
            .ok_or_else(|| bad(1, "empty file"))?
            .split(',')
            .collect();
        let col = |name: &str| header.iter().position(|h| *h == name);
        let need = |name: &str| col(name).ok_or_else(|| bad(1, &format!("no column {name}")));
        let (lo, hi, light, cover, count) = (
            need("theta_vane_lo_deg")?,
            need("theta_vane_hi_deg")?,
            need("light")?,
            need("coverage")?,
            need("lines")?,
        );
        let (sp, th, om) = (
            need("mean_speed_m_s")?,
            need("mean_theta_out_deg")?,
            need("mean_omega_out_deg")?,
        );
        let crossed = col("crossings");
        let (lit_col, samples_col) = (col("lit_fraction"), col("ring_samples"));
        // A flow.csv written before 2026-12-24 names the brightness
        // columns isolated_*: its lines were the isolated ones only, their
        // brightness an integral above the local baseline (README, Changes
        // to the formats). It is read as it is.
        let (streak_col, lines_col, bright_col, values_col) = (
            col("streak_light"),
            col("bright_lines").or(col("isolated_lines")),
            col("line_brightness").or(col("isolated_brightness")),
            col("line_brightness_values").or(col("isolated_brightness_values")),
        );
        let mut bins = Vec::new();
        for (k, line) in lines.enumerate() {
            let f: Vec<&str> = line.split(',').collect();
            if f.len() != header.len() {
                return Err(bad(k + 2, "wrong number of fields"));
            }
            let num = |i: usize| f[i].parse::<f64>().map_err(|_| bad(k + 2, f[i]));
            let opt = |i: usize| {
                if f[i].is_empty() {
                    Ok(None)
                } else {
                    num(i).map(Some)
                }
            };
            let bright_lines = lines_col
                .map(|i| f[i].parse().map_err(|_| bad(k + 2, f[i])))
                .transpose()?
                .unwrap_or(0);
            let line_brightness = bright_col.map(opt).transpose()?.flatten();
            let brightness_values = match values_col {
                Some(i) => brightness_cell(f[i], bright_lines).map_err(|w| bad(k + 2, &w))?,
                // Before the column: the mean for each line (as many as a
                // bin of one exposure can hold, not what a file claims).
                None if bright_lines > MAX_BRIGHT_LINES => {
                    return Err(model::Error::invalid(
                        &format!("flow.csv line {} bright_lines", k + 2),
                        bright_lines.to_string(),
                        format!("0 to {MAX_BRIGHT_LINES}"),
                    )
                    .into());
                }
                None => vec![line_brightness.unwrap_or(0.0); bright_lines],
            };
            bins.push(FlowBin {
                theta_vane_lo_deg: num(lo)?,
                theta_vane_hi_deg: num(hi)?,
                light: num(light)?,
                coverage: num(cover)?,
                crossings: crossed.map(num).transpose()?.unwrap_or(0.0),
                lit_fraction: lit_col.map(num).transpose()?.unwrap_or(0.0),
                ring_samples: samples_col.map(num).transpose()?.unwrap_or(0.0),
                streak_light: streak_col.map(num).transpose()?.unwrap_or(0.0),
                bright_lines,
                line_brightness,
                brightness_values,
                mass_share: 0.0,
                lines: f[count].parse().map_err(|_| bad(k + 2, f[count]))?,
                mean_speed: opt(sp)?,
                mean_theta_out_deg: opt(th)?,
                mean_omega_out_deg: opt(om)?,
            });
        }
        let first = bins.first().ok_or_else(|| bad(2, "no bin"))?;
        let bin_deg = first.theta_vane_hi_deg - first.theta_vane_lo_deg;
        let mut t = FlowTable { bin_deg, bins };
        t.normalise();
        Ok(t)
    }
}

/// Most lines a bin of a flow.csv without
/// `line_brightness_values` may claim (each becomes a value in memory).
pub const MAX_BRIGHT_LINES: usize = 1_000_000;

/// A flow.csv `line_brightness_values` cell: `count` finite numbers
/// separated by spaces, ascending; the offending text otherwise.
fn brightness_cell(cell: &str, count: usize) -> Result<Vec<f64>, String> {
    let v: Vec<f64> = cell
        .split_whitespace()
        .map(|x| match x.parse::<f64>() {
            Ok(y) if y.is_finite() => Ok(y),
            _ => Err(format!("line_brightness_values {x}")),
        })
        .collect::<Result<_, _>>()?;
    if v.len() != count {
        return Err(format!(
            "line_brightness_values holds {} values, bright_lines {count}",
            v.len()
        ));
    }
    if v.windows(2).any(|w| w[0] > w[1]) {
        return Err("line_brightness_values not ascending".into());
    }
    Ok(v)
}

/// The count-based estimator: each bin's share of the resolved lines.
pub fn count_shares(trajectories: &[Trajectory], bin_deg: f64) -> Vec<f64> {
    let n = bin_count(bin_deg);
    let mut c = vec![0.0; n];
    for t in trajectories {
        c[bin_of_deg(t.theta_vane_deg, bin_deg, n)] += 1.0;
    }
    shares_of(c)
}

/// Each of `weights` over their sum: the shares every estimator ends
/// with (and validate's floor, from the ring's true crossings); all 0 when
/// the sum is not positive.
pub fn shares_of(mut weights: Vec<f64>) -> Vec<f64> {
    let total: f64 = weights.iter().sum();
    for w in &mut weights {
        *w = if total > 0.0 { *w / total } else { 0.0 };
    }
    weights
}

mod crossings;
pub mod streak_light;

#[cfg(test)]
mod tests;
