//! [`MeasureOptions`]: every tunable of the measurement, with the paper's
//! values as defaults, its validation, and the settings of the stages it
//! makes.

use crate::error::Error;
use crate::stages::extract::ExtractOptions;
use crate::stages::hough::HoughSpace;
use crate::stages::ridges::LineOptions;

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
    /// Correct each refined line for gravity's bend of the path
    /// (docs/model.md §18; false: the straight-line fit as it is).
    pub ballistic: bool,
    /// Re-fit each refined line to sub-pixel Gaussian cross-profiles of the
    /// grey levels along it (docs/model.md §18; false: to its ridge pixels).
    pub profile_fit: bool,
    /// Re-fit the lines whose strips overlap jointly, K Gaussian ridges per
    /// bundle with K chosen by BIC (docs/model.md §18, issue 10 item 1;
    /// needs `profile_fit`). Off by default: it is 25–650× slower, and not
    /// better on every case (README, dense flows, "The joint fit's
    /// candidates"; `validate`, strict matches / precision without → with,
    /// 4 exposures, 2026-12-25: paper-concave-kcl × 0.25 136 / 81.9 % →
    /// 154 / 83.7 %, × 1 178 / 50.0 % → 210 / 50.1 %, × 4 162 / 37.1 % →
    /// 192 / 39.3 %, flat-plastic-spheres × 1 126 / 36.1 % → 117 /
    /// 27.7 %). Before that day's candidates it
    /// traded precision for recall and its `ok` lines were 66–71 % right
    /// in a crowd; on the earlier, flat-topped footprint it also split
    /// single streaks (concave × 0.05 97.6 / 95.3 % → 88.9 / 93.0 %).
    pub joint_fit: bool,
    /// Fit two ridges along each profiled line whose profile is a blend's
    /// or whose slices were mostly rejected, and replace it by two lines
    /// where it holds two streaks no other line stands for (docs/model.md
    /// §18, issue 10 item 1; `stages::twin`; needs `profile_fit`).
    pub twins: bool,
    /// Split a profiled line whose brightness steps or whose centres
    /// kink into its streaks (docs/model.md §18, issue 10 item 1;
    /// `stages::split`; needs `profile_fit`).
    pub split_blends: bool,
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
    /// Keep the `ambiguous` trajectories in the result (flagged); false
    /// keeps the `ok` ones only. The summary's statistics are the `ok`
    /// ones' either way.
    pub keep_ambiguous: bool,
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
            ballistic: true,
            profile_fit: true,
            joint_fit: false,
            twins: true,
            split_blends: true,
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
            keep_ambiguous: false,
        }
    }
}

/// Most cells of the Hough accumulator, `n_theta × n_rho`: 2^26, 256 MiB
/// of `u32` votes (and 64 MiB of rejection flags). The paper's 0.5° × 1.5 px
/// cells over its rig's ρ range make about 10^5.
pub const MAX_HOUGH_CELLS: u64 = 1 << 26;

/// Most votes of the Hough transform's lists, 2^26 (256 MiB of `u32`,
/// twice that while the threads' lists are joined): the paper's image casts
/// about 6 × 10^5 with the default options. The number depends on the line
/// pixels found, so it is checked while the lists are built.
pub const MAX_HOUGH_VOTES: usize = 1 << 26;

/// Most trajectories one image may be asked for.
pub const MAX_TRAJECTORIES: usize = 100_000;

/// Longest trajectory segment one may demand, line pixels.
pub const MAX_MIN_SEGMENT_PX: usize = 1_000_000;

impl MeasureOptions {
    /// Checks every option, naming the first bad one. Each range keeps the
    /// stage it feeds within bounded memory and finite arithmetic: the
    /// filter's constants stay finite in `f32` for α ∈ [0.05, 10] and
    /// ω ∈ [1e-4, 1]; θ cells of at least 0.01° (36000 columns) and ρ cells
    /// of at least 0.05 px, with the accumulator's size bound by
    /// [`MeasureOptions::check_hough_size`]; profile bins of at least 0.1°
    /// (3600 bins).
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
        let within = |field: &str, v: f64, lo: f64, hi: f64| {
            if v.is_finite() && (lo..=hi).contains(&v) {
                Ok(())
            } else {
                bad(field, format!("{v}"), &format!("[{lo}, {hi}]"))
            }
        };
        within("alpha", self.alpha, 0.05, 10.0)?;
        within("omega", self.omega, 1e-4, 1.0)?;
        within("theta_cell_deg", self.theta_cell_deg, 0.01, 10.0)?;
        within("rho_cell_px", self.rho_cell_px, 0.05, 50.0)?;
        pos("band_px", self.band_px, 50.0)?;
        pos("refine_band_px", self.refine_band_px, 50.0)?;
        pos("max_rms_px", self.max_rms_px, 50.0)?;
        within("profile_bin_deg", self.profile_bin_deg, 0.1, 360.0)?;
        pos("hysteresis_high_k", self.hysteresis_high_k as f64, 1e3)?;
        pos("hysteresis_low_k", self.hysteresis_low_k as f64, 1e3)?;
        within("peak_k", self.peak_k, 0.0, 1e6)?;
        within("min_fill", self.min_fill, 0.0, 1.0)?;
        if let Some(t) = self.orientation_tol_deg {
            pos("orientation_tol_deg", t, 90.0)?;
        }
        if !(3..=MAX_MIN_SEGMENT_PX).contains(&self.min_segment_px) {
            return bad(
                "min_segment_px",
                format!("{}", self.min_segment_px),
                &format!("[3, {MAX_MIN_SEGMENT_PX}]"),
            );
        }
        if self.max_trajectories > MAX_TRAJECTORIES {
            return bad(
                "max_trajectories",
                format!("{}", self.max_trajectories),
                &format!("[0, {MAX_TRAJECTORIES}]"),
            );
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

    /// The Hough accumulator these options make over the ρ range
    /// `[rho_min, rho_max]` (pixels, from the rig), checked against
    /// [`MAX_HOUGH_CELLS`] before it is allocated.
    pub fn check_hough_size(&self, rho_min: f64, rho_max: f64) -> Result<(), Error> {
        let (n_theta, n_rho) = HoughSpace::size(
            self.theta_cell_deg.to_radians(),
            rho_min,
            rho_max,
            self.rho_cell_px,
        );
        let cells = n_theta as u64 * n_rho as u64;
        if cells <= MAX_HOUGH_CELLS {
            return Ok(());
        }
        Err(Error::InvalidOption {
            field: "theta_cell_deg, rho_cell_px".into(),
            value: format!(
                "{}°, {} px: {n_theta} × {n_rho} = {cells} Hough cells over the ρ range \
                 {rho_min:.1}–{rho_max:.1} px (the vane radius in pixels, from \
                 disc.vane_radius_m, camera.fx_px/fy_px and \
                 camera.height_above_ejection_plane_m, times the cosines of the \
                 outlet-angle bounds, measurement.theta_out_min_deg/theta_out_max_deg \
                 or their defaults)",
                self.theta_cell_deg, self.rho_cell_px
            ),
            allowed: format!("at most {MAX_HOUGH_CELLS} cells: coarser cells"),
        })
    }

    /// The hysteresis settings of the ridge stage.
    pub(crate) fn line_options(&self) -> LineOptions {
        LineOptions {
            high: self.hysteresis_high,
            low: self.hysteresis_low,
            high_k: self.hysteresis_high_k,
            low_k: self.hysteresis_low_k,
        }
    }

    /// The extraction's settings, with the ρ range `[rho_min, rho_max]`
    /// from the rig's outlet-angle bounds.
    pub(crate) fn extract_options(&self, rho_min: f64, rho_max: f64) -> ExtractOptions {
        ExtractOptions {
            theta_cell_rad: self.theta_cell_deg.to_radians(),
            rho_cell_px: self.rho_cell_px,
            rho_min_px: rho_min,
            rho_max_px: rho_max,
            min_pixels: self.min_segment_px,
            peak_k: self.peak_k,
            band_px: self.band_px,
            refine_band_px: self.refine_band_px,
            refine: self.refine,
            min_fill: self.min_fill,
            max_rms_px: self.max_rms_px,
            max_lines: self.max_trajectories,
            orientation_tol_rad: self.orientation_tol_deg.map(f64::to_radians),
            max_votes: MAX_HOUGH_VOTES,
        }
    }
}
