//! `[field]` and `[trays]`: the field the spreader works in and the
//! simulated tray test (docs/model.md §14).
//!
//! `[field]` is `model::field::Field` itself (disc height, forward speed and
//! heading, one disc or a mirrored pair), so the scenario and the
//! measurement side's SPREAD.toml read the same keys with the same checks.
//! Absent, no landing is computed and every existing output is unchanged.
//! `[trays]` lays out the row of collecting trays and says how many
//! granules `spreadcam trays` throws.
//!
//! ```toml
//! [field]                    # all optional
//! disc_height_m = 0.8        # ejection plane above the ground
//! forward_speed_m_s = 3.33   # 12 km/h
//! forward_deg = 90.0         # driving direction, world polar angle
//! discs = 1                  # or 2: a mirrored, counter-rotating twin
//! disc_spacing_m = 0.8
//!
//! [trays]                    # all optional
//! size_m = 0.5               # EN 13739-2
//! span_m = 30.0              # row from −span to +span
//! granules = 200000          # thrown per disc
//! ```

use serde::{Deserialize, Serialize};

pub use model::field::Field;

use super::Scenario;
use crate::error::Error;

/// Most granules one tray test throws per disc: on a pair of discs, 15 s of
/// CPU and 360 MB (README's limits table).
pub const MAX_TRAY_GRANULES: usize = 2_000_000;

/// `[trays]`: the transverse row of collecting trays of `spreadcam trays`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TraysConfig {
    /// Side of one square tray, m.
    #[serde(default = "default_size_m")]
    pub size_m: f64,
    /// The row runs from `−span_m` to `+span_m` across the driving direction, m.
    #[serde(default = "default_span_m")]
    pub span_m: f64,
    /// Granules thrown per disc.
    #[serde(default = "default_granules")]
    pub granules: usize,
}

fn default_size_m() -> f64 {
    0.5
}
fn default_span_m() -> f64 {
    30.0
}
fn default_granules() -> usize {
    200_000
}

impl Default for TraysConfig {
    fn default() -> Self {
        TraysConfig {
            size_m: default_size_m(),
            span_m: default_span_m(),
            granules: default_granules(),
        }
    }
}

/// The granule count, checked: `field` names where it came from
/// (`trays.granules`, or a command-line option).
pub fn check_granules(field: &str, granules: usize) -> Result<(), Error> {
    if granules == 0 || granules > MAX_TRAY_GRANULES {
        return Err(Error::invalid(
            field,
            granules,
            format!("1 to {MAX_TRAY_GRANULES}"),
        ));
    }
    Ok(())
}

impl TraysConfig {
    /// The row's layout (one check with the measurement side's tray row)
    /// and the granule count.
    pub fn validate(&self) -> Result<(), Error> {
        model::field::tray_count("trays", self.size_m, self.span_m)?;
        check_granules("trays.granules", self.granules)
    }
}

impl Scenario {
    /// `[field]` and `[trays]`, when present.
    pub(super) fn validate_field(&self) -> Result<(), Error> {
        if let Some(f) = &self.field {
            f.validate("field")?;
        }
        if let Some(t) = &self.trays {
            t.validate()?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The shipped paper case, which has neither section.
    fn base() -> String {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../scenarios/paper-concave-kcl.toml");
        std::fs::read_to_string(path).unwrap()
    }

    #[test]
    fn field_and_trays_parse_with_defaults_and_stay_optional() {
        let s = Scenario::from_toml_str(&base()).unwrap();
        assert!(s.field.is_none() && s.trays.is_none());
        // Absent sections are not written back (the file round-trips as it was).
        assert!(!s.to_toml_string().unwrap().contains("field"));
        let s =
            Scenario::from_toml_str(&format!("{}\n[field]\ndiscs = 2\n[trays]\n", base())).unwrap();
        let f = s.field.unwrap();
        assert_eq!((f.disc_height_m, f.forward_speed_m_s), (0.8, 3.33));
        assert_eq!((f.forward_deg, f.discs, f.disc_spacing_m), (90.0, 2, 0.8));
        let t = s.trays.unwrap();
        assert_eq!((t.size_m, t.span_m, t.granules), (0.5, 30.0, 200_000));
        let back = Scenario::from_toml_str(&s.to_toml_string().unwrap()).unwrap();
        assert_eq!(back, s);
    }

    #[test]
    fn field_and_trays_errors_name_the_field() {
        for (section, value) in [
            ("[field]\ndiscs = 3", "field.discs"),
            ("[field]\ndisc_height_m = 0.0", "field.disc_height_m"),
            (
                "[field]\nforward_speed_m_s = -1.0",
                "field.forward_speed_m_s",
            ),
            ("[field]\nforward_deg = 400.0", "field.forward_deg"),
            ("[field]\ndisc_spacing_m = 6.0", "field.disc_spacing_m"),
            ("[trays]\nsize_m = 0.0", "trays.size_m"),
            ("[trays]\nspan_m = 30.2", "trays.span_m"),
            ("[trays]\nspan_m = 0.25", "trays.span_m"),
            ("[trays]\ngranules = 0", "trays.granules"),
            ("[trays]\ngranules = 2000001", "trays.granules"),
        ] {
            let err = Scenario::from_toml_str(&format!("{}\n{section}\n", base()))
                .unwrap_err()
                .to_string();
            assert!(err.contains(value), "{section}: {err}");
        }
        // Unknown keys are refused, named by the parser.
        let err = Scenario::from_toml_str(&format!("{}\n[field]\nheight_m = 1.0\n", base()))
            .unwrap_err()
            .to_string();
        assert!(err.contains("height_m"), "{err}");
    }
}
