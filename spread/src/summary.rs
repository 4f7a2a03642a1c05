//! The figures of a tray-test report (spread.json): working width and
//! admissible intervals per driving mode, the mean rate against the target
//! at the working width, left/right asymmetry, and each disc's fan.

use serde::Serialize;

use crate::overlap::{CvPoint, Mode, admissible_intervals, overlapped, working_width};
use crate::trays::Pattern;
use model::Error;

/// The EN 13739 limit on the overlapped CV, %.
pub const CV_LIMIT_PCT: f64 = 15.0;

/// Where a single-pass pattern puts its mass across the row.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Fan {
    /// Mass-weighted mean of the tray centres, m (positive to the left).
    pub centroid_m: f64,
    /// Distance between the 5 % and 95 % points of the cumulative mass
    /// across the row (tray centres), m.
    pub width_m: f64,
}

impl Fan {
    /// The fan of a pattern; `None` if it holds no mass.
    pub fn of(p: &Pattern) -> Option<Fan> {
        let total: f64 = p.rate_kg_per_m2.iter().sum();
        if total <= 0.0 {
            return None;
        }
        let centroid_m = p
            .rate_kg_per_m2
            .iter()
            .enumerate()
            .map(|(k, r)| r * p.row.center_m(k))
            .sum::<f64>()
            / total;
        let quantile = |q: f64| {
            let mut acc = 0.0;
            for (k, r) in p.rate_kg_per_m2.iter().enumerate() {
                acc += r;
                if acc >= q * total {
                    return p.row.center_m(k);
                }
            }
            p.row.center_m(p.row.count - 1)
        };
        Some(Fan {
            centroid_m,
            width_m: quantile(0.95) - quantile(0.05),
        })
    }
}

/// Left minus right mass over their sum (left is `y > 0`): 0 for a
/// symmetric pattern.
pub fn asymmetry(p: &Pattern) -> Option<f64> {
    let (mut left, mut right) = (0.0, 0.0);
    for (k, r) in p.rate_kg_per_m2.iter().enumerate() {
        if p.row.center_m(k) > 0.0 {
            left += r;
        } else {
            right += r;
        }
    }
    (left + right > 0.0).then(|| (left - right) / (left + right))
}

/// One driving mode's result.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ModeSummary {
    /// The largest evaluated width with CV ≤ 15 %, m.
    pub working_width_m: Option<f64>,
    /// Every run of admissible widths, `[first, last]`, m.
    pub admissible_intervals_m: Vec<[f64; 2]>,
    /// CV at the working width, %.
    pub cv_pct: Option<f64>,
    /// Mean overlapped rate at the working width, kg/ha.
    pub mean_rate_kg_per_ha: Option<f64>,
    /// ṁ_total / (v W) at the working width, kg/ha.
    pub target_rate_kg_per_ha: Option<f64>,
}

/// The summary of one mode over a CV curve.
pub fn mode_summary(
    total: &Pattern,
    curve: &[CvPoint],
    mode: Mode,
    mass_flow_total_kg_per_s: f64,
    forward_speed_m_s: f64,
) -> Result<ModeSummary, Error> {
    let w = working_width(curve, mode, CV_LIMIT_PCT);
    let cv = w.and_then(|w| {
        curve
            .iter()
            .find(|c| c.working_width_m == w)
            .and_then(|c| match mode {
                Mode::Racetrack => c.cv_racetrack_pct,
                Mode::ToAndFro => c.cv_to_and_fro_pct,
            })
    });
    let mean = match w {
        Some(w) => model::stats::mean(&overlapped(total, w, mode)?).map(|m| m * 1e4),
        None => None,
    };
    Ok(ModeSummary {
        working_width_m: w,
        admissible_intervals_m: admissible_intervals(curve, mode, CV_LIMIT_PCT),
        cv_pct: cv,
        mean_rate_kg_per_ha: mean,
        target_rate_kg_per_ha: w.map(|w| mass_flow_total_kg_per_s / (forward_speed_m_s * w) * 1e4),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trays::TrayRow;

    #[test]
    fn fan_and_asymmetry_of_a_literal_pattern() {
        // Trays centred at −1.5, −0.5, 0.5, 1.5 m holding 0, 1, 3, 0:
        // centroid (−0.5 + 1.5) / 4 = 0.25 m; left 3, right 1 → 0.5.
        let p = Pattern {
            row: TrayRow::new(1.0, 2.0).unwrap(),
            rate_kg_per_m2: vec![0.0, 1.0, 3.0, 0.0],
        };
        let f = Fan::of(&p).unwrap();
        assert!((f.centroid_m - 0.25).abs() < 1e-15);
        // 5 % of the mass is reached in the tray at −0.5, 95 % at 0.5.
        assert_eq!(f.width_m, 1.0);
        assert_eq!(asymmetry(&p), Some(0.5));
    }
}
