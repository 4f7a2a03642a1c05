use std::path::Path;
use std::process::ExitCode;

pub fn run(_scenario: &Path, _out: &Path) -> anyhow::Result<ExitCode> {
    anyhow::bail!("simulate: not implemented yet")
}
