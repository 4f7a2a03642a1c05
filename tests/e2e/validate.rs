//! End-to-end tests of `spreadcam validate`.
