//! End-to-end tests of `spreadcam simulate`.
