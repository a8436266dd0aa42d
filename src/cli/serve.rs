//! `danced serve`.

/// Arguments of `danced serve`.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs `danced serve`.
pub fn run(_args: Args) -> anyhow::Result<()> {
    Err(super::not_yet("danced serve"))
}
