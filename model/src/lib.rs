//! # model: what the simulator and the measurement share
//!
//! `sim` makes images from this model and `pipeline` inverts it; neither
//! depends on the other, so everything both need lives here, once, and
//! nothing here simulates or measures. The equations are in
//! `docs/model.md`, cited by section.
//!
//! - [`camera`]: the one camera model: [`camera::Lens`] (camera matrix and
//!   OpenCV distortion, with [`camera::Distortion::distort_with_jacobian`]
//!   the one evaluation of the polynomial) and [`camera::Camera`] (a lens in
//!   a pose); the 2-D frames [`camera::Normalized`], [`camera::RawPixel`],
//!   [`camera::IdealPixel`] are distinct types.
//! - [`frame`]: the rotation [`frame::Sense`] and its mirror, the
//!   measurement's frame seen from above ([`frame::DiscFrame`],
//!   [`frame::DiscPoint`]) and its straight [`frame::Line`].
//! - [`kinematics`]: the vane ([`kinematics::VaneGeometry`]) and the outlet
//!   kinematics of eqs. 2–6, forward and inverse, and eq. 18.
//! - [`flight`]: ballistic flight with gravity, quadratic drag and wind,
//!   with dense output.
//! - [`field`]: the field a spreader works in ([`field::Field`]: disc
//!   height, forward speed and heading, a mirrored twin disc) and the
//!   flight of an outlet state to the ground in the tractor's frame.
//! - [`material`]: the granule material presets ([`material::MaterialPreset`],
//!   [`material::Material`]) the scenario and SPREAD.toml share.
//! - [`pose`]: a camera pose in OpenCV's `rvec`/`tvec` convention, and
//!   [`pose::Rectification`], the homography to a virtual straight-down
//!   camera at the same optical centre (docs/model.md §15).
//! - [`rig`]: the rig (calibration) file and its validation.
//! - [`limits`]: the one range check, and the limits scenario and rig share.
//! - [`units`], [`seed`], [`stats`], [`roots`], [`io`]: unit conversions,
//!   seed derivation (SplitMix64), sample statistics (n − 1), a bracketed
//!   root finder, and the atomic file writer.
//! - [`error`]: the crate's one error type, [`Error`].
//!
//! # Conventions
//! - SI inside the code (m, s, rad, m/s); degrees and rpm only at the edges,
//!   in fields named `_deg`, `_rpm`.
//! - World frame: origin at the axle in the ejection plane Π, `z` up the
//!   axle; the model disc turns counter-clockwise seen from above and a
//!   clockwise disc is its mirror image (`y → −y`), through [`frame::Sense`].
//! - Pixels follow OpenCV: `u` right, `v` down, pixel centres at integers;
//!   camera frame `x` right, `y` down, `z` along the optical axis.

#![forbid(unsafe_code)]

pub mod camera;
pub mod error;
pub mod field;
pub mod flight;
pub mod frame;
pub mod io;
pub mod kinematics;
pub mod limits;
pub mod material;
pub mod pose;
pub mod rig;
pub mod roots;
pub mod seed;
pub mod stats;
pub mod units;

pub use error::Error;
