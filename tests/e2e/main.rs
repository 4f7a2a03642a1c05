//! End-to-end tests of the `spreadcam` binary: one test binary, one module
//! per subcommand, and one for the workspace's architecture.

mod architecture;
mod determinism;
mod exit_codes;
mod measure;
mod outsets;
mod render;
mod simulate;
mod validate;
