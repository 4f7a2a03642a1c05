//! Scenario files (stub).
pub mod optics;
