//! End-to-end tests of the `spreadcam` binary: one test binary, one module
//! per subcommand.

mod measure;
mod render;
mod simulate;
mod validate;
