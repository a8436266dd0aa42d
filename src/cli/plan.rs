//! `danced plan`.

/// Arguments of `danced plan`.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs `danced plan`.
pub fn run(_args: Args) -> anyhow::Result<()> {
    Err(super::not_yet("danced plan"))
}
