//! One module per subcommand; each returns the process exit code.

pub mod budget;
pub mod check;
pub mod measure;
pub mod pose;
pub mod render;
pub mod rig;
pub mod simulate;
pub mod spread;
pub mod sweep;
pub mod trays;
pub mod validate;
