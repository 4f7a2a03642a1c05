//! # validate: end-to-end accuracy of the imaging system against ground truth
//!
//! The one place where the simulator's truth meets the pipeline's
//! measurement, and the only library crate that depends on both `sim` and
//! `pipeline` (they share only `model`). Main types and how they relate:
//!
//! - [`run::validate_scenario`] renders a scenario's exposures with `sim`,
//!   measures each with `pipeline` from the image and the rig file only (as
//!   a user would), matches the identified trajectories to the truth streaks
//!   ([`matching::match_lines`]) and gathers the errors into a
//!   [`run::Report`] (`report.json`), with [`stats::ErrorStats`] for each
//!   quantity.
//! - [`strict::strict_pairs`] and [`strict::StrictScore`]: strict scoring,
//!   one-to-one matches within 0.15° of θ_out and 0.5° of θ_vane (a
//!   min-cost assignment), with recall, precision, bias, tails and the
//!   coverage of the flow sector.
//! - [`checks::run_checks`] is the built-in suite of the paper's checks
//!   (rope model, flat disc against truth, impact screen, backgrounds,
//!   timing; the references are docs/model.md §13) on scenarios embedded in
//!   the binary; each row a [`checks::CheckRow`] with the paper's figure,
//!   the measured one, the target and the aim.
//! - [`sweep::Sweep`] is a grid over scenario fields ([`sweep::grid`]);
//!   [`sweep::run_sweep`] runs it in parallel ([`sweep::run`]), resumably
//!   and by shard, [`sweep::merge`] joins shards ([`sweep::store`]), and
//!   [`sweep::summary`] writes `sweep.csv` and heatmaps.
//! - [`spread`]: for a scenario with `[field]`, the spread pattern predicted
//!   from the images and from the true outlet states, each scored against
//!   the simulated tray test ([`spread::SpreadBlock`], `report.json`'s
//!   optional `spread`).
//! - [`budget`]: the error budget of a rig: the sensitivity of the errors
//!   to each rig quantity a user can get wrong, the tolerances, and the
//!   combined error of the user's uncertainties (RSS and Monte Carlo).
//! - [`report`] and [`plots`] turn results into files (Markdown, SVG).
//! - [`error::Error`] is the crate's one error type; it wraps `sim`'s,
//!   `pipeline`'s and `model`'s errors unchanged.
//!
//! # Conventions
//!
//! - Errors are measured − true. Angles in degrees, speeds in m/s or in
//!   percent of the true value, as the field names say (`_deg`, `_pct`,
//!   `_m_s`). θ_vane errors are wrapped to [−180°, 180°).
//! - What the workspace shares comes from `model`, never a copy: sample
//!   statistics (`model::stats`: sd with n − 1, docs/model.md §12), seeds
//!   (`model::seed::splitmix64` for the sweep's case seeds, §12), range
//!   checks (`model::limits`, so a bad count is reported as
//!   `field = value is out of range: allowed [lo, hi]`) and the atomic
//!   writer (`model::io::write_atomic`).
//! - Matching is geometric, in ideal (distortion-corrected) pixels: truth
//!   streaks given in raw pixels are corrected with the rig's own lens
//!   (`model::camera::Lens`), the same correction the pipeline applies.
//! - Determinism: exposures, cases and matches are processed and reported
//!   in index order; only the timing fields vary from run to run.
//! - Means "as a user would report them" are over every identified
//!   trajectory; means "against truth" over matched ones only.
//! - Output files are written whole or not at all.

#![forbid(unsafe_code)]

pub mod budget;
pub mod checks;
pub mod error;
pub mod matching;
pub mod plots;
pub mod report;
pub mod run;
pub mod spread;
pub mod stats;
pub mod strict;
pub mod sweep;

pub use error::Error;
