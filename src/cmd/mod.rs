//! One module per subcommand; each returns the process exit code.

pub mod check;
pub mod measure;
pub mod render;
pub mod simulate;
pub mod spread;
pub mod sweep;
pub mod validate;
