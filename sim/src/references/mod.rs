//! The physical references the paper validated its measurement against
//! (docs/model.md §13):
//! - [`rope`]: static tightened ropes standing for trajectories, each from
//!   a simulated vane tip at a set horizontal outlet angle; rendered by
//!   [`crate::render::render_exposure`] for `kind = "rope"` scenarios, the
//!   reference being each rope's set angles ([`rope::RopeTruth`]).
//! - [`impact`]: the carbon-paper impact screen: every granule flies until
//!   it strikes a vertical screen about the axle; the mean impact height,
//!   through the computed ballistic flight, gives the reference mean
//!   vertical outlet angle ([`impact::impact_screen`]).

pub mod impact;
pub mod rope;

pub use impact::{Impact, ImpactScreenResult, impact_screen};
pub use rope::{Rope, RopeTruth, ropes_for};
