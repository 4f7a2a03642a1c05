//! What a measurement gives: the [`Trajectory`] rows, their [`Summary`]
//! (with [`Stats`], the [`ProfileBin`]s against vane angle and the
//! [`Detection`] diagnostics), the [`StageTimings`], and all of it together
//! in a [`Measurement`]. [`summarise`] makes the summary of the rows.

use serde::Serialize;

use crate::gray::BinaryImage;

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
    /// Standard deviation of θ_out from the line fit's covariance and the
    /// image's noise (stages::uncertainty), degrees.
    pub theta_out_sd_deg: f64,
    /// Other lines within the profile strip of this one's segment.
    pub overlap: usize,
    pub quality: Quality,
}

impl Trajectory {
    /// Horizontal outlet speed √(v_r² + v_t²), m/s.
    pub fn v_h(&self) -> f64 {
        self.v_r.hypot(self.v_t)
    }
}

/// Whether a trajectory's line can be trusted (stages::uncertainty).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Quality {
    /// Fitted to its own streak's profile, within the precision bound.
    #[default]
    Ok,
    /// The profile fit failed, the sd is large, or the profile is a
    /// blend's (its brightness steps or its width trends): the line may be
    /// a blend or a fragment.
    Ambiguous,
}

impl Quality {
    pub fn as_str(self) -> &'static str {
        match self {
            Quality::Ok => "ok",
            Quality::Ambiguous => "ambiguous",
        }
    }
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
    /// The statistics of a sample (`model::stats`: the one definition of
    /// the workspace, n − 1 in the deviation).
    pub fn of(values: &[f64]) -> Stats {
        if values.is_empty() {
            return Stats::default();
        }
        Stats {
            mean: model::stats::mean(values),
            std: model::stats::sd(values),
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
    /// `ok` trajectories: the statistics and the profile are theirs.
    pub count: usize,
    /// Trajectories flagged `ambiguous` (left out of the statistics).
    pub ambiguous: usize,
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
    /// The profile fit, the ballistic correction and the kinematics, the
    /// assessment included.
    pub kinematics_ms: f64,
    /// Of which the assessment (sd, overlap, quality).
    pub assess_ms: f64,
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

/// The summary of the trajectories: statistics of the `ok` ones, the
/// profile of theirs in `bin_deg` wide bins of vane angle over [0, 360),
/// the count of ambiguous ones, and `detection`.
pub fn summarise(all: &[Trajectory], bin_deg: f64, detection: Detection) -> Summary {
    let t: Vec<Trajectory> = all
        .iter()
        .filter(|x| x.quality == Quality::Ok)
        .cloned()
        .collect();
    let col = |f: fn(&Trajectory) -> f64| t.iter().map(f).collect::<Vec<f64>>();
    let nbins = (360.0 / bin_deg).ceil() as usize;
    let profile = (0..nbins)
        .map(|b| {
            let lo = b as f64 * bin_deg;
            let hi = (lo + bin_deg).min(360.0);
            let sel: Vec<&Trajectory> = t
                .iter()
                .filter(|x| x.theta_vane_deg >= lo && x.theta_vane_deg < hi)
                .collect();
            let m = |f: fn(&Trajectory) -> f64| {
                model::stats::mean(&sel.iter().map(|x| f(x)).collect::<Vec<_>>())
            };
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
        ambiguous: all.len() - t.len(),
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

/// The diagnostics of a measurement: why there is no trajectory, lines
/// dropped for their ρ, and the line limit reached.
pub fn diagnostics(
    d: &Detection,
    trajectories: usize,
    lines: usize,
    max_lines: usize,
) -> Vec<String> {
    let mut out = Vec::new();
    if trajectories == 0 {
        out.push(format!(
            "no trajectory found: {} line pixels in the ring, Hough cell threshold {:.1} votes, {} peaks examined and rejected",
            d.ring_line_pixels, d.hough_cell_threshold, d.peaks_rejected
        ));
    }
    if d.rejected_outside_bounds > 0 {
        out.push(format!(
            "{} lines dropped: ρ outside (0, r_vane_pix) after refinement",
            d.rejected_outside_bounds
        ));
    }
    if lines >= max_lines {
        out.push(format!("stopped at max_trajectories = {max_lines}"));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stats_of_a_known_sample() {
        // 1, 2, 3, 6: mean 3, Σ(x − 3)² = 4 + 1 + 0 + 9 = 14, sd √(14/3).
        let s = Stats::of(&[2.0, 6.0, 1.0, 3.0]);
        assert_eq!(s.mean, Some(3.0));
        assert!((s.std.unwrap() - (14.0f64 / 3.0).sqrt()).abs() < 1e-15);
        assert_eq!((s.min, s.max), (Some(1.0), Some(6.0)));
        assert_eq!(Stats::of(&[4.0]).std, None);
        assert_eq!(Stats::of(&[]), Stats::default());
    }
}
