//! One module per subcommand; each returns the process exit code.

pub mod check;
pub mod measure;
pub mod pose;
pub mod render;
pub mod rig;
pub mod simulate;
pub mod sweep;
pub mod validate;
