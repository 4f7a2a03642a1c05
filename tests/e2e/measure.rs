//! End-to-end tests of `spreadcam measure`.
