use std::path::Path;
use std::process::ExitCode;

pub fn run(_out: Option<&Path>, _json: bool) -> anyhow::Result<ExitCode> {
    anyhow::bail!("check: not implemented yet")
}
