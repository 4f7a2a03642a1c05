//! The output files of a prediction: pattern.csv, cv.csv and the
//! spread.json report ([`SpreadReport`]), as text.

use serde::Serialize;

use crate::config::Resolved;
use crate::overlap::{CvPoint, Mode, cv_curve};
use crate::predict::Prediction;
use crate::summary::{CV_LIMIT_PCT, Fan, ModeSummary, asymmetry, mode_summary};
use model::Error;

/// pattern.csv: `y_center_m, rate_disc1_kg_per_ha, rate_disc2_kg_per_ha,
/// rate_total_kg_per_ha` (disc 2 is 0 with one disc).
pub fn pattern_csv(p: &Prediction) -> String {
    let mut s =
        String::from("y_center_m,rate_disc1_kg_per_ha,rate_disc2_kg_per_ha,rate_total_kg_per_ha\n");
    let row = p.total.row;
    for k in 0..row.count {
        let disc = |i: usize| p.per_disc.get(i).map_or(0.0, |d| d.rate_kg_per_m2[k] * 1e4);
        s.push_str(&format!(
            "{:.4},{:.6},{:.6},{:.6}\n",
            row.center_m(k),
            disc(0),
            disc(1),
            p.total.rate_kg_per_m2[k] * 1e4
        ));
    }
    s
}

/// cv.csv: `working_width_m, cv_racetrack_pct, cv_to_and_fro_pct` (empty
/// where the CV is undefined).
pub fn cv_csv(curve: &[CvPoint]) -> String {
    let mut s = String::from("working_width_m,cv_racetrack_pct,cv_to_and_fro_pct\n");
    let opt = |v: Option<f64>| v.map(|x| format!("{x:.4}")).unwrap_or_default();
    for c in curve {
        s.push_str(&format!(
            "{},{},{}\n",
            c.working_width_m,
            opt(c.cv_racetrack_pct),
            opt(c.cv_to_and_fro_pct)
        ));
    }
    s
}

/// One disc's single pass in the report.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DiscReport {
    pub fan: Option<Fan>,
    /// Share of its mass off the row (or not landed).
    pub lost_share: f64,
}

/// spread.json.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SpreadReport {
    pub cv_limit_pct: f64,
    pub racetrack: ModeSummary,
    pub to_and_fro: ModeSummary,
    /// Left minus right mass over their sum, total single pass.
    pub left_right_asymmetry: Option<f64>,
    pub discs: Vec<DiscReport>,
    pub mass_flow_total_kg_per_s: f64,
    pub forward_speed_m_s: f64,
    /// What the prediction was made from (filled in by the caller).
    pub inputs: serde_json::Value,
    /// The bootstrap over the inputs (`spread --bootstrap`; filled in by
    /// the caller, left out without it).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub bootstrap: Option<serde_json::Value>,
}

/// The CV curve over the configured widths and the report.
pub fn report(
    p: &Prediction,
    cfg: &Resolved,
    inputs: serde_json::Value,
) -> Result<(Vec<CvPoint>, SpreadReport), Error> {
    let curve = cv_curve(&p.total, &cfg.widths_m)?;
    let m = cfg.mass_flow_total_kg_per_s();
    let v = cfg.field.forward_speed_m_s;
    let report = SpreadReport {
        cv_limit_pct: CV_LIMIT_PCT,
        racetrack: mode_summary(&p.total, &curve, Mode::Racetrack, m, v)?,
        to_and_fro: mode_summary(&p.total, &curve, Mode::ToAndFro, m, v)?,
        left_right_asymmetry: asymmetry(&p.total),
        discs: p
            .per_disc
            .iter()
            .zip(&p.lost_share)
            .map(|(d, l)| DiscReport {
                fan: Fan::of(d),
                lost_share: *l,
            })
            .collect(),
        mass_flow_total_kg_per_s: m,
        forward_speed_m_s: v,
        inputs,
        bootstrap: None,
    };
    Ok((curve, report))
}
