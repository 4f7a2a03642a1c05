//! Parameter sweeps: a grid over any scenario fields, each case run with N
//! exposures, resumable and shardable.
//!
//! A sweep file names a base scenario and a list of axes:
//!
//! ```toml
//! base = "paper-concave-kcl.toml"   # relative to the sweep file
//! images = 3                         # exposures per case
//! seed = 7                           # per-case seeds derive from it
//! reference_frames = 0               # frames without flow per case (optional)
//!
//! [[axis]]
//! field = "disc.speed_rpm"
//! values = [500.0, 625.0, 750.0, 875.0, 1000.0]
//!
//! [[axis]]
//! field = "disc.cone_angle_deg"
//! linspace = [0.0, 20.0, 5]          # from, to, count (instead of values)
//! ```
//!
//! Cases are numbered row-major over the axes (the last axis varies
//! fastest). Each finished case, successful or not, is stored as
//! `DIR/cases/case-NNNN.json` (written whole or not at all), so an
//! interrupted sweep resumes where it stopped and never redoes a finished
//! case. `--shard K/N` runs the cases whose number is `K − 1` modulo `N`.
//!
//! The parts, in the order a sweep uses them:
//! - [`grid`]: the sweep file ([`SweepSpec`], [`Axis`]), the cases of the
//!   grid and their seeds ([`Sweep`], [`Case`]), each case's scenario text.
//! - [`store`]: what lives on disk and lets a sweep resume: the case records
//!   ([`CaseRecord`]), the [`Manifest`] naming the grid, shards, and
//!   [`merge`] of shard directories.
//! - [`summary`]: the statistic columns of a case ([`case_stats`]),
//!   `sweep.csv` and the heatmaps.
//! - [`run`]: running the pending cases in parallel ([`run_cases`]; with the
//!   summary in the same directory, [`run_sweep`]).
//! - [`completion`]: whether the job was whole ([`Completion`]: cases done,
//!   failed, missing, and the one-line summary of a partial result).

pub mod completion;
pub mod grid;
pub mod run;
pub mod store;
pub mod summary;

pub use completion::Completion;
pub use grid::{Axis, Case, Sweep, SweepSpec};
pub use run::{SweepOutcome, run_case, run_cases, run_sweep};
pub use store::{
    CaseRecord, Manifest, case_path, ensure_manifest, load_manifest, load_records, merge,
    parse_shard, shard_cases,
};
pub use summary::{SPREAD_COLUMNS, STAT_COLUMNS, case_stats, csv_text, write_summary};
