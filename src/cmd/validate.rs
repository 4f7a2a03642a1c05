use std::path::Path;
use std::process::ExitCode;

pub fn run(_scenario: &Path, _out: &Path, _images: usize) -> anyhow::Result<ExitCode> {
    anyhow::bail!("validate: not implemented yet")
}
