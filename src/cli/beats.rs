//! `danced beats`.

/// Arguments of `danced beats`.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs `danced beats`.
pub fn run(_args: Args) -> anyhow::Result<()> {
    Err(super::not_yet("danced beats"))
}
