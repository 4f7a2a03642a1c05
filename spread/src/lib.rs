//! # spread: from outlet velocities to the spread pattern
//!
//! The arithmetic of a tray test (EN 13739-2, ISO 5690-1) on the
//! measurement side: it depends on `model` only, never on the simulator.
//!
//! - [`trays::TrayRow`]: a transverse row of collecting trays across the
//!   driving direction, and [`trays::Pattern`], the single-pass application
//!   rate in each tray (kg/m²), built from landing points and their masses.
//! - [`overlap`]: the overlapped pattern of adjacent passes at a working
//!   width W, racetrack or to-and-fro; its coefficient of variation;
//!   CV against W; the working width and every admissible interval.
//! - [`fan::Fan`]: a disc's fan, the mass-weighted centroid and width
//!   (standard deviation) of its landings across the driving direction.
//! - [`config`]: SPREAD.toml ([`config::SpreadConfig`]) and what it
//!   resolves into ([`config::Resolved`], [`config::Granules`]: diameters
//!   with mass shares, density, drag).
//! - [`predict`]: the prediction from outlet states:
//!   [`predict::OutletState`] (disc-frame ejection point, velocity,
//!   weight) → [`predict::predict`] → [`predict::Prediction`] (the single
//!   pass of each disc and their sum); [`predict::smooth_outlets`] makes
//!   the states of measured lines weighted by the angular flow.
//! - [`summary`]: the report's figures (working widths, intervals, mean
//!   rate against target, asymmetry, each disc's fan).
//! - [`report`] and [`plots`]: pattern.csv, cv.csv, spread.json
//!   ([`report::SpreadReport`]) and the SVG figures.
//! - Errors are `model::Error` (a field, its value and the allowed range).
//!
//! # Conventions
//! - Tractor frame: `x` along the driving direction (forward), `y` across
//!   it, positive to the left; the spreader's centre line is `y = 0`.
//! - Rates are in kg/m² inside the code (× 10⁴ for kg/ha in files).
//! - Tray `k` of a row of `n` trays of size `s` covers
//!   `[−n s / 2 + k s, −n s / 2 + (k + 1) s)`: the row is symmetric about
//!   the centre line, so mirroring a pattern maps tray `k` to `n − 1 − k`.
//! - Working widths are whole multiples of the tray size, so passes shift
//!   by whole trays and the overlap is exact (no interpolation).
//! - CV = 100 · s / x̄ with the sample standard deviation s (n − 1) over the
//!   trays of one period (`model::stats`).

#![forbid(unsafe_code)]

pub mod config;
pub mod fan;
pub mod overlap;
pub mod plots;
pub mod predict;
pub mod report;
pub mod summary;
pub mod trays;

pub use model::Error;
