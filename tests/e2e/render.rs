//! End-to-end tests of `spreadcam render`.
