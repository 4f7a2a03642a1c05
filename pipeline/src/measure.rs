//! The whole measurement: image + rig → trajectories and velocities.
//!
//! Main types:
//! - [`MeasureOptions`]: every tunable of the pipeline, with the paper's
//!   values as defaults;
//! - [`Measurement`]: what [`measure`] returns — the [`Trajectory`] list,
//!   a [`Summary`], [`StageTimings`], diagnostics and the binary line image.
//!
//! Stages (MODEL.md §8): the Ziou filter on the bounding box of the ring ∩
//! image; strength, non-maximum suppression and hysteresis; distortion
//! correction of the line pixels' sub-pixel positions; the polar Hough
//! transform about A_i with iterative peak extraction and inertia-axis
//! refinement; eq. 10, 11 and 18 and the outlet kinematics.
//!
//! Geometry is done in the frame seen from above, in ideal pixels:
//! `x = u − A_i.u`, `y = −(v − A_i.v)` for a ccw disc, `y = +(v − A_i.v)`
//! for a cw disc (its mirror image), so one ccw computation serves both.

use std::time::Instant;

use nalgebra::{Point2, UnitVector2, Vector2};
use serde::Serialize;

use crate::error::Error;
use crate::extract::{ExtractOptions, FramePoint, extract};
use crate::gray::{BinaryImage, GrayImage};
use crate::lines::{LineOptions, detect_lines, strength};
use crate::undistort::UndistortMap;
use crate::ziou::{Hole, ZiouFilter, responses};
use model::camera::{IdealPixel, RawPixel};
use model::frame::Sense;
use model::kinematics::{concave_correction, omega_out_from_theta_out, outlet_from_theta_out};
use model::rig::Rig;

/// Every tunable of the measurement. `Default` gives the paper's filter
/// (α = 0.75, ω = 0.01) and thresholds derived from the image itself.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeasureOptions {
    /// Ziou filter α (the paper: 0.75).
    pub alpha: f64,
    /// Ziou filter ω (the paper: 0.01).
    pub omega: f64,
    /// Absolute hysteresis thresholds on the line strength, overriding the
    /// automatic ones (`median + k σ` of the ring's strength).
    pub hysteresis_high: Option<f32>,
    pub hysteresis_low: Option<f32>,
    /// Automatic hysteresis thresholds, in robust noise levels σ = 1.4826 MAD.
    pub hysteresis_high_k: f32,
    pub hysteresis_low_k: f32,
    /// Fewest line pixels of a trajectory segment.
    pub min_segment_px: usize,
    /// Inertia-axis refinement of the Hough lines (false: the paper's fast
    /// variant, lines to the Hough cell).
    pub refine: bool,
    /// Hough θ_T cell, degrees.
    pub theta_cell_deg: f64,
    /// Hough ρ cell, pixels.
    pub rho_cell_px: f64,
    /// Peak threshold in Poisson σ above the mean non-empty cell count.
    pub peak_k: f64,
    /// Half-width of the band of pixels gathered about a Hough line, pixels.
    pub band_px: f64,
    /// Half-width of the thin window about a refined line, pixels.
    pub refine_band_px: f64,
    /// Smallest member-pixels / segment-length ratio of a trajectory.
    pub min_fill: f64,
    /// Largest RMS distance of the members from their line, pixels.
    pub max_rms_px: f64,
    /// Most trajectories extracted from one image.
    pub max_trajectories: usize,
    /// Width in degrees of the vane-angle bins of the summary's profile.
    pub profile_bin_deg: f64,
    /// Each line pixel votes only for θ_T within this many degrees of its
    /// local normal (from the filter's Hessian); `None` votes over the whole
    /// window of the outlet-angle bounds, as the paper does (slower).
    pub orientation_tol_deg: Option<f64>,
}

impl Default for MeasureOptions {
    fn default() -> Self {
        let l = LineOptions::default();
        MeasureOptions {
            alpha: 0.75,
            omega: 0.01,
            hysteresis_high: None,
            hysteresis_low: None,
            hysteresis_high_k: l.high_k,
            hysteresis_low_k: l.low_k,
            min_segment_px: 40,
            refine: true,
            theta_cell_deg: 0.5,
            rho_cell_px: 1.5,
            peak_k: 5.0,
            band_px: 2.0,
            refine_band_px: 1.0,
            min_fill: 0.5,
            max_rms_px: 0.6,
            max_trajectories: 2000,
            profile_bin_deg: 10.0,
            orientation_tol_deg: Some(5.0),
        }
    }
}

impl MeasureOptions {
    /// Checks every option, naming the first bad one.
    pub fn validate(&self) -> Result<(), Error> {
        let bad = |field: &str, value: String, allowed: &str| {
            Err(Error::InvalidOption {
                field: field.into(),
                value,
                allowed: allowed.into(),
            })
        };
        let pos = |field: &str, v: f64, hi: f64| {
            if v.is_finite() && v > 0.0 && v <= hi {
                Ok(())
            } else {
                bad(field, format!("{v}"), &format!("(0, {hi}]"))
            }
        };
        pos("alpha", self.alpha, 10.0)?;
        pos("omega", self.omega, 1.0)?;
        pos("theta_cell_deg", self.theta_cell_deg, 10.0)?;
        pos("rho_cell_px", self.rho_cell_px, 50.0)?;
        pos("band_px", self.band_px, 50.0)?;
        pos("refine_band_px", self.refine_band_px, 50.0)?;
        pos("max_rms_px", self.max_rms_px, 50.0)?;
        pos("profile_bin_deg", self.profile_bin_deg, 360.0)?;
        pos("hysteresis_high_k", self.hysteresis_high_k as f64, 1e3)?;
        pos("hysteresis_low_k", self.hysteresis_low_k as f64, 1e3)?;
        if !(self.peak_k.is_finite() && self.peak_k >= 0.0) {
            return bad("peak_k", format!("{}", self.peak_k), "[0, ∞)");
        }
        if !(self.min_fill.is_finite() && (0.0..=1.0).contains(&self.min_fill)) {
            return bad("min_fill", format!("{}", self.min_fill), "[0, 1]");
        }
        if let Some(t) = self.orientation_tol_deg {
            pos("orientation_tol_deg", t, 90.0)?;
        }
        if self.min_segment_px < 3 {
            return bad("min_segment_px", format!("{}", self.min_segment_px), "≥ 3");
        }
        for (name, v) in [
            ("hysteresis_high", self.hysteresis_high),
            ("hysteresis_low", self.hysteresis_low),
        ] {
            if let Some(v) = v
                && !(v.is_finite() && v > 0.0)
            {
                return bad(name, format!("{v}"), "a positive number");
            }
        }
        Ok(())
    }
}

/// One identified trajectory.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Trajectory {
    /// World polar angle of the ejection point, degrees in [0, 360).
    pub theta_vane_deg: f64,
    /// Apparent outlet angle acos(ρ / r_vane_pix) (eq. 10), degrees.
    pub theta_out_im_deg: f64,
    /// Horizontal outlet angle after the concave correction (eq. 18), degrees.
    pub theta_out_deg: f64,
    /// Vertical outlet angle (eq. 6), degrees.
    pub omega_out_deg: f64,
    /// Radial, tangential (rotation direction) and vertical components, m/s.
    pub v_r: f64,
    pub v_t: f64,
    pub v_k: f64,
    /// Outlet speed, m/s.
    pub speed: f64,
    /// Line distance from A_i, ideal pixels.
    pub rho_px: f64,
    /// Line normal angle in the ccw frame seen from above (mirrored for a cw
    /// disc), degrees in [0, 360).
    pub theta_t_deg: f64,
    /// Member line pixels.
    pub pixels: usize,
    /// RMS distance of the members from the line, pixels.
    pub rms_px: f64,
    /// First and last member along the motion, projected on the line, raw
    /// image coordinates `[u, v]`.
    pub segment_raw_px: [[f64; 2]; 2],
    /// The same in ideal pixels.
    pub segment_ideal_px: [[f64; 2]; 2],
    /// Ejection point E in ideal pixels.
    pub ejection_point_ideal_px: [f64; 2],
}

/// Mean, standard deviation (n − 1), min and max of one quantity; `None`
/// where undefined (no trajectory; one trajectory for the deviation).
#[derive(Debug, Clone, PartialEq, Serialize, Default)]
pub struct Stats {
    pub mean: Option<f64>,
    pub std: Option<f64>,
    pub min: Option<f64>,
    pub max: Option<f64>,
}

impl Stats {
    pub fn of(values: &[f64]) -> Stats {
        let n = values.len();
        if n == 0 {
            return Stats::default();
        }
        let mean = values.iter().sum::<f64>() / n as f64;
        let std = (n > 1).then(|| {
            (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt()
        });
        Stats {
            mean: Some(mean),
            std,
            min: values.iter().copied().reduce(f64::min),
            max: values.iter().copied().reduce(f64::max),
        }
    }
}

/// Means of one bin of the profile against vane angle.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ProfileBin {
    pub theta_vane_lo_deg: f64,
    pub theta_vane_hi_deg: f64,
    pub count: usize,
    pub speed: Option<f64>,
    pub v_r: Option<f64>,
    pub v_t: Option<f64>,
    pub v_k: Option<f64>,
}

/// Thresholds and counts the measurement used: what to look at when a
/// result is surprising.
#[derive(Debug, Clone, PartialEq, Serialize, Default)]
pub struct Detection {
    /// Filtered window (raw pixels): `[u0, v0, width, height]`.
    pub window_px: [usize; 4],
    /// Examined ring about A_i, ideal pixels.
    pub ring_px: [f64; 2],
    pub center_ideal_px: [f64; 2],
    pub vane_radius_px: f64,
    /// Hough ρ range from the outlet-angle bounds, pixels.
    pub rho_range_px: [f64; 2],
    pub strength_median: f64,
    pub strength_sigma: f64,
    pub hysteresis_high: f64,
    pub hysteresis_low: f64,
    /// Pixels surviving non-maximum suppression above the low threshold.
    pub nms_candidates: usize,
    /// Line pixels after hysteresis, and those inside the ring.
    pub line_pixels: usize,
    pub ring_line_pixels: usize,
    pub assigned_pixels: usize,
    pub hough_votes: u64,
    pub hough_cell_threshold: f64,
    pub peaks_examined: usize,
    pub peaks_rejected: usize,
    pub rejected_outside_bounds: usize,
}

/// The summary of one measurement.
#[derive(Debug, Clone, PartialEq, Serialize, Default)]
pub struct Summary {
    pub count: usize,
    pub speed: Stats,
    pub v_r: Stats,
    pub v_t: Stats,
    pub v_k: Stats,
    pub theta_out_deg: Stats,
    pub omega_out_deg: Stats,
    /// Means against vane angle, `profile_bin_deg` wide bins over [0, 360).
    pub profile: Vec<ProfileBin>,
    pub detection: Detection,
}

/// Wall time of each stage, milliseconds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct StageTimings {
    /// Undistortion map, ring mask, filter window.
    pub setup_ms: f64,
    /// Ziou filter and line strength.
    pub filter_ms: f64,
    pub lines_ms: f64,
    pub undistort_ms: f64,
    pub hough_ms: f64,
    pub refine_ms: f64,
    pub kinematics_ms: f64,
    pub total_ms: f64,
}

/// Everything one measurement produced.
#[derive(Debug, Clone, PartialEq)]
pub struct Measurement {
    /// Sorted by vane angle.
    pub trajectories: Vec<Trajectory>,
    pub summary: Summary,
    pub timings_ms: StageTimings,
    pub diagnostics: Vec<String>,
    /// The line pixels inside the ring (the paper's Fig. 5), image size.
    pub binary: BinaryImage,
}

fn ms(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}

/// Measures one exposure with a rig. Errors only for unusable input (an
/// invalid rig or options, an image of the wrong size, a ring outside the
/// image); an image without trajectories gives an empty result with a
/// diagnostic.
///
/// The whole measurement runs on one of rayon's threads, whose nested
/// parallel loops then stay on the pool: called from outside it, each
/// parallel loop would otherwise hand its work to the pool and wait, and
/// with one thread that is a round trip between threads (and often
/// between cores, with their caches) for every stage.
pub fn measure(image: &GrayImage, rig: &Rig, opts: &MeasureOptions) -> Result<Measurement, Error> {
    rayon::scope(|_| measure_in_pool(image, rig, opts))
}

fn measure_in_pool(
    image: &GrayImage,
    rig: &Rig,
    opts: &MeasureOptions,
) -> Result<Measurement, Error> {
    let t_all = Instant::now();
    rig.validate()?;
    opts.validate()?;
    if image.width != rig.image.width_px || image.height != rig.image.height_px {
        return Err(Error::ImageSizeMismatch {
            got_w: image.width,
            got_h: image.height,
            want_w: rig.image.width_px,
            want_h: rig.image.height_px,
        });
    }
    if image.data.len() != image.width as usize * image.height as usize {
        return Err(model::Error::invalid(
            "image data",
            format!("{} values", image.data.len()),
            format!(
                "width × height = {}",
                image.width as usize * image.height as usize
            ),
        )
        .into());
    }
    let mut diagnostics = Vec::new();
    let mut timings = StageTimings::default();
    let (w, h) = (image.width as usize, image.height as usize);
    let lens = rig.lens();
    let a = lens.ideal_from_raw(rig.center_raw()).0;
    let (inner, outer) = rig.ring_px();
    let r_vane = rig.vane_radius_px();
    let (th_min, th_max) = rig.theta_out_bounds_rad();
    let (rho_min, rho_max) = (r_vane * th_max.cos(), r_vane * th_min.cos());
    let mirror = match rig.disc.sense {
        Sense::Ccw => 1.0,
        Sense::Cw => -1.0,
    };
    // Frame seen from above (ccw): x right, y up; mirrored for cw.
    let to_frame = |q: [f64; 2]| [q[0] - a.x, -mirror * (q[1] - a.y)];
    let from_frame = |p: [f64; 2]| [a.x + p[0], a.y - mirror * p[1]];

    // Window: bounding box of ring ∩ image plus the filter's margin.
    let t = Instant::now();
    let step = 32.0;
    let map = UndistortMap::new(&lens, -0.5, -0.5, w as f64 - 0.5, h as f64 - 0.5, step);
    // A coarse mask of the ring in 4 × 4 px blocks (block centres within the
    // ring widened by the block's half-diagonal): cheap membership tests for
    // the statistics and the candidates; the exact test is made on the
    // line pixels' ideal positions later.
    const BLOCK: usize = 4;
    let (mw, mh) = (w.div_ceil(BLOCK), h.div_ceil(BLOCK));
    let mut mask = vec![false; mw * mh];
    let (mut bx0, mut by0, mut bx1, mut by1) = (usize::MAX, usize::MAX, 0usize, 0usize);
    let mut hits = 0usize;
    let slack = 3.0;
    let (lo2, hi2) = ((inner - slack).max(0.0).powi(2), (outer + slack).powi(2));
    let mut centres = vec![[0.0; 2]; mw];
    for bj in 0..mh {
        let v = (bj * BLOCK) as f64 + 1.5;
        map.approx_row(v, 1.5, BLOCK as f64, &mut centres);
        for (bi, q) in centres.iter().enumerate() {
            let r2 = (q[0] - a.x).powi(2) + (q[1] - a.y).powi(2);
            if r2 >= lo2 && r2 <= hi2 {
                mask[bj * mw + bi] = true;
                hits += 1;
                bx0 = bx0.min(bi * BLOCK);
                by0 = by0.min(bj * BLOCK);
                bx1 = bx1.max(bi * BLOCK + BLOCK - 1);
                by1 = by1.max(bj * BLOCK + BLOCK - 1);
            }
        }
    }
    if hits == 0 {
        return Err(Error::RingOutsideImage {
            inner_px: inner,
            outer_px: outer,
            center: format!("A_i = ({:.1}, {:.1}) ideal px", a.x, a.y),
            why: format!(
                "no pixel of the {w} × {h} image lies at that distance from the disc centre"
            ),
        });
    }
    let margin = 24usize;
    let (x0, y0) = (bx0.saturating_sub(margin), by0.saturating_sub(margin));
    let (x1, y1) = ((bx1 + margin).min(w - 1), (by1 + margin).min(h - 1));
    let (ww, wh) = (x1 - x0 + 1, y1 - y0 + 1);
    // The window's pixels; the whole image is used in place.
    let copied: Vec<f32>;
    let window: &[f32] = if (x0, y0, ww, wh) == (0, 0, w, h) {
        &image.data
    } else {
        let mut v = Vec::with_capacity(ww * wh);
        for row in y0..=y1 {
            v.extend_from_slice(&image.data[row * w + x0..=row * w + x1]);
        }
        copied = v;
        &copied
    };
    // The inside of the ring, less the margin, need not be filtered: the
    // largest raw-pixel disc about the recorded centre inside the ring's
    // inner circle (mapped through the lens).
    let c_raw = rig.center_raw().0;
    let hole_r = (0..360)
        .map(|k| {
            let t = (k as f64).to_radians();
            let q = IdealPixel(Point2::new(a.x + inner * t.cos(), a.y + inner * t.sin()));
            let r = lens.raw_from_ideal(q).0;
            (r.x - c_raw.x).hypot(r.y - c_raw.y)
        })
        .fold(f64::INFINITY, f64::min)
        - margin as f64;
    let hole = (hole_r > 0.0).then(|| Hole {
        cx: c_raw.x - x0 as f64,
        cy: c_raw.y - y0 as f64,
        radius: hole_r,
    });
    timings.setup_ms = ms(t);
    let t = Instant::now();
    let filter = ZiouFilter::new(opts.alpha, opts.omega);
    let resp = responses(&filter, window, ww, wh, hole);
    let lam = strength(&resp);
    timings.filter_ms = ms(t);

    let t = Instant::now();
    let line_opts = LineOptions {
        high: opts.hysteresis_high,
        low: opts.hysteresis_low,
        high_k: opts.hysteresis_high_k,
        low_k: opts.hysteresis_low_k,
    };
    // Pixels within a few pixels of the image border are not examined: the
    // replicated border makes a ridge of any intensity step there.
    let border = 3usize;
    let region = |x: usize, y: usize| {
        let (u, v) = (x + x0, y + y0);
        u >= border
            && v >= border
            && u + border < w
            && v + border < h
            && mask[(v / BLOCK) * mw + u / BLOCK]
    };
    let level = resp.input_max_abs;
    let mut det = detect_lines(&resp, &lam, (x0, y0), &region, level, &line_opts);
    // The filter's image-sized buffers serve the next measurement.
    crate::ziou::recycle_responses(resp);
    crate::pool::recycle_buffer(lam);
    timings.lines_ms = ms(t);

    // Distortion correction of the sub-pixel line positions; keep the ring.
    let t = Instant::now();
    let mut binary = BinaryImage::new(image.width, image.height);
    let mut points = crate::pool::take_empty::<FramePoint>(det.pixels.len());
    // The Newton polish is the costly part: on rayon's threads, in pixel
    // order.
    let mut exact = crate::pool::take_buffer_dirty::<[f64; 2]>(det.pixels.len());
    {
        use rayon::prelude::*;
        exact
            .par_chunks_mut(1024)
            .zip(det.pixels.par_chunks(1024))
            .for_each_init(Vec::new, |raw, (q, px)| {
                raw.clear();
                raw.extend(px.iter().map(|p| [p.u, p.v]));
                map.exact_many(raw, q);
            });
    }
    for (k, (p, &q)) in det.pixels.iter().zip(&exact).enumerate() {
        let f = to_frame(q);
        let r = f[0].hypot(f[1]);
        if r < inner || r > outer {
            continue;
        }
        binary.data[p.iv as usize * w + p.iu as usize] = 255;
        // The normal in the frame: v flipped (and mirrored for cw).
        points.push(FramePoint {
            x: f[0],
            y: f[1],
            w: p.strength as f64,
            normal: p
                .normal
                .map(|n| UnitVector2::new_unchecked(Vector2::new(n.x, -mirror * n.y))),
            index: k,
        });
    }
    crate::pool::recycle_buffer(exact);
    let line_pixels = det.pixels.len();
    crate::pool::recycle_buffer(std::mem::take(&mut det.pixels));
    timings.undistort_ms = ms(t);

    let ex_opts = ExtractOptions {
        theta_cell_rad: opts.theta_cell_deg.to_radians(),
        rho_cell_px: opts.rho_cell_px,
        rho_min_px: rho_min,
        rho_max_px: rho_max,
        min_pixels: opts.min_segment_px,
        peak_k: opts.peak_k,
        band_px: opts.band_px,
        refine_band_px: opts.refine_band_px,
        refine: opts.refine,
        min_fill: opts.min_fill,
        max_rms_px: opts.max_rms_px,
        max_lines: opts.max_trajectories,
        orientation_tol_rad: opts.orientation_tol_deg.map(f64::to_radians),
    };
    let (lines, ex_stats) = extract(&points, &ex_opts);
    let ring_line_pixels = points.len();
    crate::pool::recycle_buffer(points);
    timings.hough_ms = ex_stats.hough_ms;
    timings.refine_ms = ex_stats.refine_ms;

    let t = Instant::now();
    let geom = rig.vane_geometry();
    let omega = rig.omega_rad_s();
    let f_over_dp = rig.f_over_dp();
    let pp = lens.principal_point().0;
    let p_frame = to_frame([pp.x, pp.y]);
    let mut trajectories = Vec::new();
    let mut outside = 0usize;
    let mut assigned = 0usize;
    for line in &lines {
        assigned += line.members.len();
        if !(line.rho > 0.0 && line.rho < r_vane) {
            outside += 1;
            continue;
        }
        let g = line_geometry(line.theta_t, line.rho, r_vane, p_frame);
        let (theta_o, e, n, d) = (g.theta_out_im, g.ejection, g.normal, g.direction);
        let theta_out = concave_correction(&geom, theta_o, g.y_et_p_px, f_over_dp);
        let vel = outlet_from_theta_out(&geom, omega, theta_out);
        let omega_out = omega_out_from_theta_out(&geom, theta_out);
        let theta_vane_frame = g.theta_vane;
        let theta_vane = (mirror * theta_vane_frame).to_degrees().rem_euclid(360.0);
        let at =
            |lam: f64| from_frame([line.rho * n[0] + lam * d[0], line.rho * n[1] + lam * d[1]]);
        let seg_ideal = [at(line.lam_min), at(line.lam_max)];
        let raw = |q: [f64; 2]| {
            let r: RawPixel = lens.raw_from_ideal(IdealPixel(Point2::new(q[0], q[1])));
            [r.0.x, r.0.y]
        };
        trajectories.push(Trajectory {
            theta_vane_deg: theta_vane,
            theta_out_im_deg: theta_o.to_degrees(),
            theta_out_deg: theta_out.to_degrees(),
            omega_out_deg: omega_out.to_degrees(),
            v_r: vel.v_r,
            v_t: vel.v_t,
            v_k: vel.v_k,
            speed: vel.speed(),
            rho_px: line.rho,
            theta_t_deg: line.theta_t.to_degrees().rem_euclid(360.0),
            pixels: line.members.len(),
            rms_px: line.rms_px,
            segment_raw_px: [raw(seg_ideal[0]), raw(seg_ideal[1])],
            segment_ideal_px: seg_ideal,
            ejection_point_ideal_px: from_frame(e),
        });
    }
    trajectories.sort_by(|p, q| {
        p.theta_vane_deg
            .total_cmp(&q.theta_vane_deg)
            .then(p.rho_px.total_cmp(&q.rho_px))
    });
    timings.kinematics_ms = ms(t);

    if trajectories.is_empty() {
        diagnostics.push(format!(
            "no trajectory found: {} line pixels in the ring, Hough cell threshold {:.1} votes, {} peaks examined and rejected",
            ring_line_pixels,
            ex_stats.cell_threshold,
            ex_stats.peaks_rejected
        ));
    }
    if outside > 0 {
        diagnostics.push(format!(
            "{outside} lines dropped: ρ outside (0, r_vane_pix) after refinement"
        ));
    }
    if lines.len() >= opts.max_trajectories {
        diagnostics.push(format!(
            "stopped at max_trajectories = {}",
            opts.max_trajectories
        ));
    }
    let detection = Detection {
        window_px: [x0, y0, ww, wh],
        ring_px: [inner, outer],
        center_ideal_px: [a.x, a.y],
        vane_radius_px: r_vane,
        rho_range_px: [rho_min, rho_max],
        strength_median: det.median as f64,
        strength_sigma: det.sigma as f64,
        hysteresis_high: det.high as f64,
        hysteresis_low: det.low as f64,
        nms_candidates: det.candidates,
        line_pixels,
        ring_line_pixels,
        assigned_pixels: assigned,
        hough_votes: ex_stats.total_votes,
        hough_cell_threshold: ex_stats.cell_threshold,
        peaks_examined: ex_stats.peaks_examined,
        peaks_rejected: ex_stats.peaks_rejected,
        rejected_outside_bounds: outside,
    };
    let summary = summarise(&trajectories, opts.profile_bin_deg, detection);
    timings.total_ms = ms(t_all);
    Ok(Measurement {
        trajectories,
        summary,
        timings_ms: timings,
        diagnostics,
        binary,
    })
}

/// The eq. 10–11 and eq. 18 geometry of a line `(θ_T, ρ)` in the ccw frame
/// seen from above (ideal pixels, origin A_i).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LineGeometry {
    /// θ_out_im = acos(ρ / r_vane_pix), radians (eq. 10).
    pub theta_out_im: f64,
    /// θ_vane = θ_T + θ_out_im in the frame, radians (eq. 11).
    pub theta_vane: f64,
    /// Ejection point E = ρ n + r_vane_pix sin θ_out_im · d.
    pub ejection: [f64; 2],
    /// Unit normal n = (cos θ_T, sin θ_T) and direction of motion d.
    pub normal: [f64; 2],
    pub direction: [f64; 2],
    /// y_ET(P) = (P − E)·j_ET with j_ET = d turned +90° = −n, pixels.
    pub y_et_p_px: f64,
}

/// Geometry of a trajectory line; `principal_frame` is the principal point
/// P in the same frame. Needs `0 < ρ < r_vane_px`.
pub fn line_geometry(
    theta_t: f64,
    rho: f64,
    r_vane_px: f64,
    principal_frame: [f64; 2],
) -> LineGeometry {
    let (st, ct) = theta_t.sin_cos();
    let n = [ct, st];
    let d = [-st, ct];
    let theta_o = (rho / r_vane_px).clamp(-1.0, 1.0).acos();
    let lam_e = r_vane_px * theta_o.sin();
    let e = [rho * n[0] + lam_e * d[0], rho * n[1] + lam_e * d[1]];
    let p = principal_frame;
    let y_et = -((p[0] - e[0]) * n[0] + (p[1] - e[1]) * n[1]);
    LineGeometry {
        theta_out_im: theta_o,
        theta_vane: theta_t + theta_o,
        ejection: e,
        normal: n,
        direction: d,
        y_et_p_px: y_et,
    }
}

fn summarise(t: &[Trajectory], bin_deg: f64, detection: Detection) -> Summary {
    let col = |f: fn(&Trajectory) -> f64| t.iter().map(f).collect::<Vec<f64>>();
    let nbins = (360.0 / bin_deg).ceil() as usize;
    let mean = |v: &[f64]| (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64);
    let profile = (0..nbins)
        .map(|b| {
            let lo = b as f64 * bin_deg;
            let hi = (lo + bin_deg).min(360.0);
            let sel: Vec<&Trajectory> = t
                .iter()
                .filter(|x| x.theta_vane_deg >= lo && x.theta_vane_deg < hi)
                .collect();
            let m = |f: fn(&Trajectory) -> f64| mean(&sel.iter().map(|x| f(x)).collect::<Vec<_>>());
            ProfileBin {
                theta_vane_lo_deg: lo,
                theta_vane_hi_deg: hi,
                count: sel.len(),
                speed: m(|x| x.speed),
                v_r: m(|x| x.v_r),
                v_t: m(|x| x.v_t),
                v_k: m(|x| x.v_k),
            }
        })
        .collect();
    Summary {
        count: t.len(),
        speed: Stats::of(&col(|x| x.speed)),
        v_r: Stats::of(&col(|x| x.v_r)),
        v_t: Stats::of(&col(|x| x.v_t)),
        v_k: Stats::of(&col(|x| x.v_k)),
        theta_out_deg: Stats::of(&col(|x| x.theta_out_deg)),
        omega_out_deg: Stats::of(&col(|x| x.omega_out_deg)),
        profile,
        detection,
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::extract::{FramePoint, principal_axis};
    use crate::synth;
    use model::camera::{Attitude, Camera, Distortion};
    use model::frame::Sense;
    use model::kinematics::{VaneGeometry, outlet_from_relative_speed};
    use model::rig::{CameraSection, DiscSection, ImageSection, MeasurementSection};
    use nalgebra::Point3;
    use proptest::prelude::*;

    /// A small rig: `w × h` image, no distortion, vane radius `r_px` in
    /// pixels (H = 1 m), disc centre at `center` (raw px).
    pub(crate) fn small_rig(
        w: u32,
        h: u32,
        center: [f64; 2],
        r_px: f64,
        cone_deg: f64,
        sense: Sense,
    ) -> Rig {
        let f = 944.44;
        let rig = Rig {
            image: ImageSection {
                width_px: w,
                height_px: h,
            },
            camera: CameraSection {
                fx_px: f,
                fy_px: f,
                cx_px: w as f64 / 2.0,
                cy_px: h as f64 / 2.0,
                dist: [0.0; 5],
                pixel_pitch_m: 9e-6,
                focal_length_m: f * 9e-6,
                height_above_ejection_plane_m: 1.0,
            },
            disc: DiscSection {
                center_px: center,
                speed_rpm: 800.0,
                sense,
                vane_radius_m: r_px / f,
                vane_pitch_deg: -3.5,
                cone_angle_deg: cone_deg,
            },
            // The test lines are drawn at outlet angles up to 62°, beyond
            // what this disc could throw without friction (the default upper
            // bound): widen the plausible range explicitly.
            measurement: MeasurementSection {
                theta_out_min_deg: Some(15.0),
                theta_out_max_deg: Some(75.0),
                ..MeasurementSection::default()
            },
        };
        rig.validate().unwrap();
        rig
    }

    /// Image point of frame point `(x, y)` for a ccw disc.
    fn img_of(center: [f64; 2], p: [f64; 2]) -> [f64; 2] {
        [center[0] + p[0], center[1] - p[1]]
    }

    /// Draws the line `(θ_T, ρ)` from λ = `lam0` to `lam1`.
    fn draw(
        img: &mut GrayImage,
        center: [f64; 2],
        theta_t: f64,
        rho: f64,
        lam0: f64,
        lam1: f64,
        amp: f64,
    ) {
        let (s, c) = theta_t.sin_cos();
        let at = |l: f64| img_of(center, [rho * c - l * s, rho * s + l * c]);
        synth::draw_line(img, at(lam0), at(lam1), 1.0, amp);
    }

    fn angle_diff_deg(a: f64, b: f64) -> f64 {
        ((a - b + 540.0).rem_euclid(360.0) - 180.0).abs()
    }

    /// The trajectory whose angle `key` (degrees) is nearest to `want`.
    fn nearest(m: &Measurement, key: fn(&Trajectory) -> f64, want: f64) -> &Trajectory {
        m.trajectories
            .iter()
            .min_by(|a, b| angle_diff_deg(key(a), want).total_cmp(&angle_diff_deg(key(b), want)))
            .expect("the measurement has trajectories")
    }

    /// Lines of a test image: (θ_vane, θ_o) in degrees.
    const LINES: [(f64, f64); 4] = [(-20.0, 35.0), (5.0, 50.0), (25.0, 28.0), (-45.0, 62.0)];

    pub(crate) fn test_image(center: [f64; 2], r: f64, seed: u64) -> GrayImage {
        let mut img = GrayImage::filled(360, 360, 20.0);
        for (k, &(vane, th_o)) in LINES.iter().enumerate() {
            let (vane, th_o) = (vane.to_radians(), th_o.to_radians());
            let lam0 = r * th_o.sin() + 10.0;
            draw(
                &mut img,
                center,
                vane - th_o,
                r * th_o.cos(),
                lam0,
                lam0 + 400.0,
                30.0 + 5.0 * k as f64,
            );
        }
        synth::add_noise(&mut img, 1.5, seed);
        img
    }

    #[test]
    fn hough_and_refinement_recover_theta_and_rho() {
        let center = [-60.0, 180.0];
        let r = 150.0;
        let rig = small_rig(360, 360, center, r, 0.0, Sense::Ccw);
        for seed in 0..3 {
            let img = test_image(center, r, seed);
            let m = measure(&img, &rig, &MeasureOptions::default()).unwrap();
            assert_eq!(
                m.trajectories.len(),
                LINES.len(),
                "seed {seed}: {:?}",
                m.trajectories
            );
            for &(vane, th_o) in &LINES {
                let theta_t = (vane - th_o).rem_euclid(360.0);
                let rho = r * th_o.to_radians().cos();
                let t = nearest(&m, |t| t.theta_t_deg, theta_t);
                let dt = angle_diff_deg(t.theta_t_deg, theta_t);
                let dr = (t.rho_px - rho).abs();
                eprintln!(
                    "seed {seed} line ({vane}, {th_o}): dθ_T = {dt:.5}°, dρ = {dr:.4} px, {} px",
                    t.pixels
                );
                assert!(
                    dt <= 0.02,
                    "seed {seed}: θ_T {} vs {theta_t}: {dt:.4}°",
                    t.theta_t_deg
                );
                assert!(
                    dr <= 0.05,
                    "seed {seed}: ρ {} vs {rho}: {dr:.4} px",
                    t.rho_px
                );
                assert!(
                    angle_diff_deg(t.theta_vane_deg, vane) < 0.05,
                    "θ_vane {} vs {vane}",
                    t.theta_vane_deg
                );
                assert!((t.theta_out_im_deg - th_o).abs() < 0.05);
                // Flat disc: no correction, no vertical component.
                assert!((t.theta_out_deg - t.theta_out_im_deg).abs() < 1e-12);
                assert!(t.v_k.abs() < 1e-12);
            }
        }
    }

    #[test]
    fn hough_only_is_within_its_cell() {
        let center = [-60.0, 180.0];
        let r = 150.0;
        let rig = small_rig(360, 360, center, r, 0.0, Sense::Ccw);
        let opts = MeasureOptions {
            refine: false,
            ..MeasureOptions::default()
        };
        let img = test_image(center, r, 7);
        let m = measure(&img, &rig, &opts).unwrap();
        assert_eq!(m.trajectories.len(), LINES.len());
        for &(vane, th_o) in &LINES {
            let theta_t = (vane - th_o).rem_euclid(360.0);
            let rho = r * th_o.to_radians().cos();
            let t = nearest(&m, |t| t.theta_t_deg, theta_t);
            assert!(
                angle_diff_deg(t.theta_t_deg, theta_t) <= opts.theta_cell_deg,
                "{} vs {theta_t}",
                t.theta_t_deg
            );
            assert!(
                (t.rho_px - rho).abs() <= opts.rho_cell_px,
                "{} vs {rho}",
                t.rho_px
            );
        }
    }

    #[test]
    fn clockwise_disc_is_the_mirror_image() {
        let center = [-60.0, 180.0];
        let r = 150.0;
        let ccw = small_rig(360, 360, center, r, 8.0, Sense::Ccw);
        let mut cw = small_rig(360, 360, [center[0], 359.0 - center[1]], r, 8.0, Sense::Cw);
        // The principal point is mirrored with the image (row v → 359 − v).
        cw.camera.cy_px = 359.0 - ccw.camera.cy_px;
        let img = test_image(center, r, 3);
        // Flip rows: the mirror image about a horizontal axis.
        let mut flipped = img.clone();
        for v in 0..360 {
            flipped.data[v * 360..(v + 1) * 360]
                .copy_from_slice(&img.data[(359 - v) * 360..(360 - v) * 360]);
        }
        let a = measure(&img, &ccw, &MeasureOptions::default()).unwrap();
        let b = measure(&flipped, &cw, &MeasureOptions::default()).unwrap();
        assert_eq!(a.trajectories.len(), LINES.len());
        assert_eq!(b.trajectories.len(), LINES.len());
        for ta in &a.trajectories {
            let want = (360.0 - ta.theta_vane_deg).rem_euclid(360.0);
            let tb = nearest(&b, |t| t.theta_vane_deg, want);
            assert!(
                angle_diff_deg(tb.theta_vane_deg, want) < 1e-6,
                "{} vs {want}",
                tb.theta_vane_deg
            );
            assert!((tb.theta_out_im_deg - ta.theta_out_im_deg).abs() < 1e-6);
            assert!((tb.speed - ta.speed).abs() < 1e-6 * ta.speed);
        }
    }

    #[test]
    fn results_do_not_depend_on_the_thread_count() {
        let center = [-60.0, 180.0];
        let rig = small_rig(360, 360, center, 150.0, 10.0, Sense::Ccw);
        let img = test_image(center, 150.0, 5);
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| measure(&img, &rig, &MeasureOptions::default()).unwrap())
        };
        let (a, b, c) = (run(1), run(2), run(3));
        assert_eq!(a.trajectories.len(), LINES.len());
        assert_eq!(a.trajectories, b.trajectories);
        assert_eq!(a.trajectories, c.trajectories);
        assert_eq!(a.binary, b.binary);
        assert_eq!(a.summary, c.summary);
    }

    #[test]
    fn blank_image_gives_no_trajectory_and_a_diagnostic() {
        let rig = small_rig(200, 200, [-60.0, 100.0], 150.0, 0.0, Sense::Ccw);
        let mut img = GrayImage::filled(200, 200, 50.0);
        synth::add_noise(&mut img, 2.0, 1);
        let m = measure(&img, &rig, &MeasureOptions::default()).unwrap();
        assert!(m.trajectories.is_empty());
        assert!(
            m.diagnostics.iter().any(|d| d.contains("no trajectory")),
            "{:?}",
            m.diagnostics
        );
        assert_eq!(m.summary.count, 0);
        assert!(m.summary.speed.mean.is_none());
    }

    #[test]
    fn bad_input_is_a_clear_error() {
        let rig = small_rig(200, 200, [-60.0, 100.0], 150.0, 0.0, Sense::Ccw);
        let img = GrayImage::filled(201, 200, 0.0);
        let e = measure(&img, &rig, &MeasureOptions::default()).unwrap_err();
        assert!(matches!(e, Error::ImageSizeMismatch { .. }), "{e}");
        let mut far = rig;
        far.disc.center_px = [-350.0, 100.0];
        far.measurement.ring_width_px = Some(50.0);
        let e = measure(
            &GrayImage::filled(200, 200, 0.0),
            &far,
            &MeasureOptions::default(),
        )
        .unwrap_err();
        assert!(matches!(e, Error::RingOutsideImage { .. }), "{e}");
        let opts = MeasureOptions {
            alpha: -1.0,
            ..MeasureOptions::default()
        };
        let e = measure(&GrayImage::filled(200, 200, 0.0), &rig, &opts).unwrap_err();
        assert!(e.to_string().contains("alpha"), "{e}");
    }

    #[test]
    fn clutter_gives_few_false_lines() {
        let rig = small_rig(512, 512, [-100.0, 256.0], 200.0, 0.0, Sense::Ccw);
        for seed in 0..4 {
            let mut img = GrayImage::filled(512, 512, 60.0);
            synth::add_clutter(&mut img, 40.0, 8, 120, seed);
            synth::add_noise(&mut img, 2.0, seed);
            let m = measure(&img, &rig, &MeasureOptions::default()).unwrap();
            eprintln!("clutter seed {seed}: {} false lines", m.trajectories.len());
            assert!(
                m.trajectories.len() <= 2,
                "seed {seed}: {} false lines",
                m.trajectories.len()
            );
        }
    }

    #[test]
    fn distorted_lines_are_measured_after_correction() {
        // Straight ideal lines drawn through the lens distortion (curved in
        // the raw image) are recovered as straight lines in ideal pixels.
        let center = [-60.0, 180.0];
        let r = 150.0;
        let mut rig = small_rig(360, 360, center, r, 0.0, Sense::Ccw);
        rig.camera.dist = [-0.3, 0.08, 0.001, -0.001, 0.0];
        let lens = rig.lens();
        let a = lens.ideal_from_raw(rig.center_raw()).0;
        let mut img = GrayImage::filled(360, 360, 20.0);
        for &(vane, th_o) in &LINES {
            let (vane, th_o) = (vane.to_radians(), th_o.to_radians());
            let (theta_t, rho) = (vane - th_o, r * th_o.cos());
            let (s, c) = theta_t.sin_cos();
            let lam0 = r * th_o.sin() + 10.0;
            let pts: Vec<[f64; 2]> = (0..=400)
                .map(|k| {
                    let l = lam0 + k as f64;
                    let q = [a.x + rho * c - l * s, a.y - (rho * s + l * c)];
                    let raw = lens.raw_from_ideal(IdealPixel(Point2::new(q[0], q[1]))).0;
                    [raw.x, raw.y]
                })
                .collect();
            synth::draw_polyline(&mut img, &pts, 1.0, 35.0);
        }
        synth::add_noise(&mut img, 1.5, 11);
        let m = measure(&img, &rig, &MeasureOptions::default()).unwrap();
        assert_eq!(m.trajectories.len(), LINES.len(), "{:?}", m.diagnostics);
        for &(vane, th_o) in &LINES {
            let theta_t = (vane - th_o).rem_euclid(360.0);
            let rho = r * th_o.to_radians().cos();
            let t = nearest(&m, |t| t.theta_t_deg, theta_t);
            assert!(
                angle_diff_deg(t.theta_t_deg, theta_t) <= 0.03,
                "θ_T {} vs {theta_t}",
                t.theta_t_deg
            );
            assert!((t.rho_px - rho).abs() <= 0.08, "ρ {} vs {rho}", t.rho_px);
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        /// Exact pinhole projections of 3-D trajectories from the vane tip:
        /// eq. 18 on the fitted image line returns the true θ_out. Pins the
        /// frame and sign conventions of MODEL.md §8.4.
        #[test]
        fn concave_correction_recovers_true_outlet_angle(
            cone_deg in 0.0f64..25.0,
            pitch_deg in -20.0f64..20.0,
            vane_deg in 0.0f64..360.0,
            u in 5.0f64..60.0,
            rpm in 300.0f64..1200.0,
            cam_x in -0.4f64..0.4,
            cam_y in -0.4f64..0.4,
            height in 0.8f64..1.5,
            cw in proptest::bool::ANY,
        ) {
            let f = 944.44;
            let lens = model::camera::Lens {
                width_px: 1008,
                height_px: 1018,
                intrinsics: model::camera::Intrinsics { fx_px: f, fy_px: f, cx_px: 503.5, cy_px: 508.5 },
                distortion: Distortion::NONE,
            };
            let cam = Camera::new(lens, Point3::new(cam_x, cam_y, height), Attitude::default());
            let r_m = 0.391;
            let geom = VaneGeometry { vane_radius_m: r_m, pitch_rad: pitch_deg.to_radians(), cone_rad: cone_deg.to_radians() };
            let omega = rpm * std::f64::consts::TAU / 60.0;
            let vel = outlet_from_relative_speed(&geom, omega, u);
            // Sense s: a cw disc is the mirror image (world y → −y).
            let s = if cw { -1.0 } else { 1.0 };
            let th = vane_deg.to_radians();
            let e_r = nalgebra::Vector3::new(th.cos(), th.sin(), 0.0);
            let e_t = nalgebra::Vector3::new(-th.sin(), th.cos(), 0.0) * s;
            let v = e_r * vel.v_r + e_t * vel.v_t + nalgebra::Vector3::z() * vel.v_k;
            let tip = Point3::new(r_m * th.cos(), r_m * th.sin(), 0.0);
            let a = cam.project_ideal(&Point3::origin()).unwrap().0;
            let to_frame = |q: Point2<f64>| [q.x - a.x, -s * (q.y - a.y)];
            let pts: Vec<FramePoint> = (0..50)
                .map(|k| {
                    let p = tip + v * (0.0005 * k as f64);
                    let q = to_frame(cam.project_ideal(&p).unwrap().0);
                    FramePoint { x: q[0], y: q[1], w: 1.0, normal: None, index: k }
                })
                .collect();
            let members: Vec<usize> = (0..pts.len()).collect();
            let (theta_t, rho) = principal_axis(&pts, &members).unwrap();
            prop_assume!(theta_t.is_finite());
            let r_px = r_m * f / height;
            let pp = to_frame(Point2::new(503.5, 508.5));
            let g = line_geometry(theta_t, rho, r_px, pp);
            let theta_out = concave_correction(&geom, g.theta_out_im, g.y_et_p_px, f);
            let err = (theta_out - vel.theta_out()).to_degrees().abs();
            prop_assert!(err < 1e-9, "θ_out {} vs {} ({err:e}°)", theta_out.to_degrees(), vel.theta_out().to_degrees());
            // The ejection point is the image of the tip, θ_vane the tip's angle.
            let e_img = cam.project_ideal(&tip).unwrap().0;
            let e_frame = to_frame(e_img);
            prop_assert!((g.ejection[0] - e_frame[0]).abs() < 1e-6 && (g.ejection[1] - e_frame[1]).abs() < 1e-6);
            let got_vane = (s * g.theta_vane).to_degrees().rem_euclid(360.0);
            prop_assert!(angle_diff_deg(got_vane, vane_deg) < 1e-6, "θ_vane {got_vane} vs {vane_deg}");
        }
    }
}
