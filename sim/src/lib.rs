//! # sim: the spreader, the camera exposure and the physical references
//!
//! (Overview to be completed as the modules land.)

pub mod error;
pub mod physics;
pub mod references;
pub mod render;
pub mod scenario;

pub use error::Error;
