//! # sim: the spreader, the camera exposure and the physical references
//!
//! The simulator knows the truth and makes the evidence. It depends on the
//! shared `model` crate (camera, frames, kinematics, flight, rig, limits,
//! seeds), never on the measurement. Its modules:
//!
//! - [`scenario`]: the scenario file (one TOML file, one experiment):
//!   [`scenario::Scenario`] with its disc, granule material
//!   ([`scenario::material`]: named presets plus overrides), feed, exposure
//!   and flight sections, and the renderer's [`scenario::optics`] sections.
//!   [`scenario::Scenario::validate`] rejects every impossible value with an
//!   error naming the scenario field, and checks the rig file the scenario
//!   implies, so a scenario that validates always renders.
//! - [`physics`]: the granules. [`physics::simulate`] drops granules at the
//!   scenario's mass flow, lets the vanes pick them up, slides them to the
//!   tip ([`physics::vane`], RK4 in the disc frame, exact stop at the tip)
//!   and flies them (`model::flight`, gravity and quadratic drag with dense
//!   output). Each [`physics::Granule`] carries its [`physics::GranuleTruth`]
//!   and its path (`position_at`, `velocity_at`).
//! - [`render`]: the motion-blurred exposure ([`render::render_exposure`]),
//!   the rig file ([`render::rig_for`]) and the truth of each image; its
//!   parts are the ray grid, the backgrounds, the static scene and vanes,
//!   the lighting, the path sampler, the accumulator and the sensor.
//! - [`truth`]: the two `truth.json` schemas, `simulate`'s
//!   ([`truth::SimulationTruth`]) and `render`'s ([`truth::RenderTruth`]),
//!   sharing one granule record ([`truth::GranuleRecord`]).
//! - [`field`]: the flight to the ground (docs/model.md §14):
//!   [`field::Ground`] lands a granule in the tractor frame of the
//!   scenario's `[field]` (`truth.json`'s `landing_m`, `t_land_s`);
//!   [`field::outlet_states`] gives the true outlet states of N granules
//!   of a steady feed and [`field::throw`] flies them from each disc of the
//!   field, in parallel and in drop order, for `spreadcam trays`.
//! - [`references`]: the tightened-rope model and the carbon-paper impact
//!   screen of the paper's validation.
//! - [`error`]: the crate's one error type, [`Error`]; range errors are
//!   `model`'s, passed on unchanged.
//!
//! # Conventions
//!
//! - Frames as docs/model.md §1: the world origin is the axle's point in the
//!   ejection plane Π (the plane of the vane tips), `z` up along the axle;
//!   polar angles are measured counter-clockwise from `+x` seen from above.
//! - The model disc turns counter-clockwise; a clockwise disc is simulated
//!   as the mirror image (world `y → −y`) of a ccw one, mirrored back on
//!   output, so there is one code path. The mirror itself is
//!   `model::frame::Sense` (and `model::flight::FlightPath::mirror`), never
//!   re-derived here.
//! - SI units inside the code (m, s, rad, kg, m/s); degrees, rpm and
//!   millimetres only in files, in fields whose names say so (`_deg`,
//!   `_rpm`, `_mm`, `_ms`); rpm → rad/s through `model::units`.
//! - Pixels follow OpenCV: `u` right, `v` down, pixel centres at integer
//!   coordinates (see `model::camera`, the one camera model).
//! - Randomness is reproducible and thread-independent: every granule
//!   draws from its own ChaCha8 stream (scenario seed, stream = drop
//!   number); derived seeds (exposures, noise rows, textures) come from
//!   `model::seed` (docs/model.md §12).
//! - Range checks are `model::limits`; a quantity the scenario shares with
//!   the rig file is held to the rig's own limit.

#![forbid(unsafe_code)]

pub mod error;
pub mod field;
pub mod physics;
pub mod references;
pub mod render;
pub mod scenario;
pub mod truth;

pub use error::Error;
