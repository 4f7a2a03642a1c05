use std::path::Path;
use std::process::ExitCode;

pub fn run(_image: &Path, _rig: &Path, _out: &Path, _no_refine: bool) -> anyhow::Result<ExitCode> {
    anyhow::bail!("measure: not implemented yet")
}
