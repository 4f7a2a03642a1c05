//! # sim: the spreader, the camera exposure and the physical references
//!
//! The simulator knows the truth and makes the evidence. Its modules:
//!
//! - [`scenario`]: the scenario file (one TOML file, one experiment):
//!   [`scenario::Scenario`] with its disc, granule material (named presets
//!   plus overrides), feed, exposure and flight sections, and the renderer's
//!   optics sections; every impossible value is an error naming the field.
//! - [`physics`]: the granules. [`physics::simulate`] drops granules at the
//!   scenario's mass flow, lets the vanes pick them up, slides them to the
//!   tip ([`physics::vane`], RK4 in the disc frame, exact stop at the tip)
//!   and flies them ([`physics::flight`], gravity and quadratic drag with
//!   dense output). Each [`physics::Granule`] carries its
//!   [`physics::GranuleTruth`] and its path (`position_at`, `velocity_at`).
//! - [`render`]: the motion-blurred exposure, the rig file and the truth
//!   for each image.
//! - [`references`]: the tightened-rope model and the carbon-paper impact
//!   screen of the paper's validation.
//! - [`error`]: the crate's one error type, [`Error`].
//!
//! # Conventions
//!
//! - Frames as MODEL.md §1: the world origin is the axle's point in the
//!   ejection plane Π (the plane of the vane tips), `z` up along the axle;
//!   polar angles are measured counter-clockwise from `+x` seen from above.
//! - The model disc turns counter-clockwise; a clockwise disc is simulated
//!   as the mirror image (world `y → −y`) of a ccw one, mirrored back on
//!   output, so there is one code path.
//! - SI units inside the code (m, s, rad, kg, m/s); degrees, rpm and
//!   millimetres only in files, in fields whose names say so (`_deg`,
//!   `_rpm`, `_mm`, `_ms`).
//! - Pixels follow OpenCV: `u` right, `v` down, pixel centres at integer
//!   coordinates (see `model::camera`).
//! - Randomness is reproducible and thread-independent: every granule
//!   draws from its own ChaCha8 stream (scenario seed, stream = drop number).

pub mod error;
pub mod physics;
pub mod references;
pub mod render;
pub mod scenario;

pub use error::Error;
