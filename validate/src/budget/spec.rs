//! What a budget perturbs and by how much: the rig [`Quantity`]s a user can
//! get wrong, their perturbation steps, the targets a tolerance is sized
//! for, and the user's own uncertainties (the budget file).
//!
//! ```toml
//! [budget]            # one standard deviation per quantity (absent: 0)
//! center_u_px = 0.5
//! tilt_x_deg = 0.1
//! speed_pct = 0.5
//!
//! [steps]             # the perturbation step per quantity (defaults below)
//! k1 = 0.02
//!
//! [targets]           # what a tolerance keeps each contribution within
//! theta_out_deg = 0.05
//! speed_pct = 0.2
//!
//! [monte_carlo]
//! samples = 32        # 0: no Monte Carlo
//! seed = 1
//! ```

use std::collections::BTreeMap;

use model::limits::Limit;
use serde::{Deserialize, Serialize};

use crate::error::Error;

/// A rig quantity a user can get wrong, in the unit its key names.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Quantity {
    /// Disc centre in the raw image, u (px).
    CenterUPx,
    /// Disc centre in the raw image, v (px).
    CenterVPx,
    /// Camera height above the ejection plane (m).
    HeightM,
    /// Focal length, relative (%): f_x, f_y and focal_length_m together.
    FocalPct,
    /// First radial distortion coefficient.
    K1,
    /// Camera tilt about its own x axis (deg).
    TiltXDeg,
    /// Camera tilt about its own y axis (deg).
    TiltYDeg,
    /// Rotation about the optical axis (deg).
    RollDeg,
    /// Disc speed, relative (%).
    SpeedPct,
    /// Vane radius (m).
    VaneRadiusM,
    /// Vane pitch (deg).
    VanePitchDeg,
    /// Disc cone angle (deg).
    ConeAngleDeg,
}

impl Quantity {
    /// Every quantity, in report order.
    pub const ALL: [Quantity; 12] = [
        Quantity::CenterUPx,
        Quantity::CenterVPx,
        Quantity::HeightM,
        Quantity::FocalPct,
        Quantity::K1,
        Quantity::TiltXDeg,
        Quantity::TiltYDeg,
        Quantity::RollDeg,
        Quantity::SpeedPct,
        Quantity::VaneRadiusM,
        Quantity::VanePitchDeg,
        Quantity::ConeAngleDeg,
    ];

    /// The key in the budget file and the name in the outputs.
    pub fn key(self) -> &'static str {
        match self {
            Quantity::CenterUPx => "center_u_px",
            Quantity::CenterVPx => "center_v_px",
            Quantity::HeightM => "height_m",
            Quantity::FocalPct => "focal_pct",
            Quantity::K1 => "k1",
            Quantity::TiltXDeg => "tilt_x_deg",
            Quantity::TiltYDeg => "tilt_y_deg",
            Quantity::RollDeg => "roll_deg",
            Quantity::SpeedPct => "speed_pct",
            Quantity::VaneRadiusM => "vane_radius_m",
            Quantity::VanePitchDeg => "vane_pitch_deg",
            Quantity::ConeAngleDeg => "cone_angle_deg",
        }
    }

    /// What it is, for a design review.
    pub fn label(self) -> &'static str {
        match self {
            Quantity::CenterUPx => "disc centre u (px)",
            Quantity::CenterVPx => "disc centre v (px)",
            Quantity::HeightM => "camera height (m)",
            Quantity::FocalPct => "focal length (%)",
            Quantity::K1 => "distortion k1",
            Quantity::TiltXDeg => "tilt about camera x (deg)",
            Quantity::TiltYDeg => "tilt about camera y (deg)",
            Quantity::RollDeg => "roll (deg)",
            Quantity::SpeedPct => "disc speed (%)",
            Quantity::VaneRadiusM => "vane radius (m)",
            Quantity::VanePitchDeg => "vane pitch (deg)",
            Quantity::ConeAngleDeg => "cone angle (deg)",
        }
    }

    /// The default perturbation step: about what a careful set-up gets
    /// wrong, large enough to stand clear of the measurement's own noise.
    pub fn default_step(self) -> f64 {
        match self {
            Quantity::CenterUPx | Quantity::CenterVPx => 2.0,
            Quantity::HeightM => 0.005,
            Quantity::FocalPct => 0.5,
            Quantity::K1 => 0.02,
            Quantity::TiltXDeg | Quantity::TiltYDeg | Quantity::RollDeg => 0.5,
            Quantity::SpeedPct => 1.0,
            Quantity::VaneRadiusM => 0.002,
            Quantity::VanePitchDeg | Quantity::ConeAngleDeg => 1.0,
        }
    }

    /// The allowed step (and standard deviation): positive and bounded so a
    /// perturbed rig stays a rig.
    fn step_limit(self) -> Limit {
        match self {
            Quantity::CenterUPx | Quantity::CenterVPx => Limit::left_open(0.0, 100.0),
            Quantity::HeightM | Quantity::VaneRadiusM => Limit::left_open(0.0, 0.1),
            Quantity::FocalPct | Quantity::SpeedPct => Limit::left_open(0.0, 20.0),
            Quantity::K1 => Limit::left_open(0.0, 1.0),
            _ => Limit::left_open(0.0, 10.0),
        }
    }

    fn from_key(key: &str) -> Option<Quantity> {
        Quantity::ALL.into_iter().find(|q| q.key() == key)
    }
}

/// Targets a tolerance is sized for.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Targets {
    #[serde(default = "default_theta_target")]
    pub theta_out_deg: f64,
    #[serde(default = "default_speed_target")]
    pub speed_pct: f64,
}

fn default_theta_target() -> f64 {
    0.05
}
fn default_speed_target() -> f64 {
    0.2
}

impl Default for Targets {
    fn default() -> Self {
        Targets {
            theta_out_deg: default_theta_target(),
            speed_pct: default_speed_target(),
        }
    }
}

/// The Monte Carlo over the user's uncertainties.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MonteCarlo {
    #[serde(default = "default_samples")]
    pub samples: usize,
    #[serde(default = "default_mc_seed")]
    pub seed: u64,
}

fn default_samples() -> usize {
    32
}
fn default_mc_seed() -> u64 {
    1
}

impl Default for MonteCarlo {
    fn default() -> Self {
        MonteCarlo {
            samples: default_samples(),
            seed: default_mc_seed(),
        }
    }
}

/// Most Monte Carlo samples (each is a measurement of every exposure).
pub const MAX_SAMPLES: usize = 10_000;

/// The budget file as written.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct BudgetFile {
    #[serde(default)]
    budget: BTreeMap<String, f64>,
    #[serde(default)]
    steps: BTreeMap<String, f64>,
    #[serde(default)]
    targets: Targets,
    #[serde(default)]
    monte_carlo: MonteCarlo,
}

/// A checked budget specification.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BudgetSpec {
    /// The step of each quantity, in [`Quantity::ALL`] order.
    pub steps: Vec<(Quantity, f64)>,
    /// The user's standard deviation of each quantity (0 where not given).
    pub sd: Vec<(Quantity, f64)>,
    pub targets: Targets,
    pub monte_carlo: MonteCarlo,
    /// True when the user gave uncertainties (a `[budget]` section).
    pub has_uncertainties: bool,
}

impl Default for BudgetSpec {
    fn default() -> Self {
        BudgetSpec::from_file(BudgetFile::default()).expect("the defaults are valid")
    }
}

impl BudgetSpec {
    /// Parses and checks a budget file; every bad key or value is named.
    pub fn from_toml_str(text: &str) -> Result<BudgetSpec, Error> {
        let file: BudgetFile = toml::from_str(text).map_err(|e| Error::BudgetParse(Box::new(e)))?;
        BudgetSpec::from_file(file)
    }

    fn from_file(file: BudgetFile) -> Result<BudgetSpec, Error> {
        let table = |section: &str, m: &BTreeMap<String, f64>, default: fn(Quantity) -> f64| {
            for key in m.keys() {
                if Quantity::from_key(key).is_none() {
                    let known: Vec<&str> = Quantity::ALL.iter().map(|q| q.key()).collect();
                    return Err(Error::Budget(format!(
                        "{section}.{key} is not a quantity of the budget; known: {}",
                        known.join(", ")
                    )));
                }
            }
            Quantity::ALL
                .into_iter()
                .map(|q| {
                    let v = m.get(q.key()).copied().unwrap_or_else(|| default(q));
                    Ok((q, v))
                })
                .collect::<Result<Vec<_>, Error>>()
        };
        let steps = table("steps", &file.steps, Quantity::default_step)?;
        for &(q, v) in &steps {
            q.step_limit().check(&format!("steps.{}", q.key()), v)?;
        }
        let sd = table("budget", &file.budget, |_| 0.0)?;
        for &(q, v) in &sd {
            if v != 0.0 {
                q.step_limit().check(&format!("budget.{}", q.key()), v)?;
            }
        }
        Limit::left_open(0.0, 90.0).check("targets.theta_out_deg", file.targets.theta_out_deg)?;
        Limit::left_open(0.0, 100.0).check("targets.speed_pct", file.targets.speed_pct)?;
        Limit::closed(0.0, MAX_SAMPLES as f64)
            .check("monte_carlo.samples", file.monte_carlo.samples as f64)?;
        Ok(BudgetSpec {
            steps,
            sd,
            targets: file.targets,
            monte_carlo: file.monte_carlo,
            has_uncertainties: !file.budget.is_empty(),
        })
    }

    /// The step of `q`.
    pub fn step(&self, q: Quantity) -> f64 {
        self.steps.iter().find(|s| s.0 == q).map_or(0.0, |s| s.1)
    }

    /// The user's standard deviation of `q`.
    pub fn sd(&self, q: Quantity) -> f64 {
        self.sd.iter().find(|s| s.0 == q).map_or(0.0, |s| s.1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_and_overrides() {
        let s =
            BudgetSpec::from_toml_str("[steps]\nk1 = 0.05\n[budget]\ntilt_x_deg = 0.1\n").unwrap();
        assert_eq!(s.step(Quantity::K1), 0.05);
        assert_eq!(s.step(Quantity::HeightM), 0.005);
        assert_eq!(s.sd(Quantity::TiltXDeg), 0.1);
        assert_eq!(s.sd(Quantity::K1), 0.0);
        assert!(s.has_uncertainties);
        assert!(!BudgetSpec::default().has_uncertainties);
    }

    #[test]
    fn bad_keys_and_values_are_named() {
        let e = BudgetSpec::from_toml_str("[budget]\ntilt_z_deg = 0.1\n").unwrap_err();
        assert!(e.to_string().contains("budget.tilt_z_deg"), "{e}");
        let e = BudgetSpec::from_toml_str("[steps]\nheight_m = -0.01\n").unwrap_err();
        assert!(e.to_string().contains("steps.height_m"), "{e}");
        let e = BudgetSpec::from_toml_str("[monte_carlo]\nsamples = 100000\n").unwrap_err();
        assert!(e.to_string().contains("monte_carlo.samples"), "{e}");
        let e = BudgetSpec::from_toml_str("[target]\nspeed_pct = 1\n").unwrap_err();
        assert!(e.to_string().contains("target"), "{e}");
    }
}
