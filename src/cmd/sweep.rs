use std::path::{Path, PathBuf};
use std::process::ExitCode;

pub fn run(_sweep: &Path, _out: &Path, _shard: Option<&str>) -> anyhow::Result<ExitCode> {
    anyhow::bail!("sweep: not implemented yet")
}

pub fn merge(_parts: &[PathBuf], _out: &Path) -> anyhow::Result<ExitCode> {
    anyhow::bail!("merge: not implemented yet")
}
