//! `danced export`.

/// Arguments of `danced export`.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs `danced export`.
pub fn run(_args: Args) -> anyhow::Result<()> {
    Err(super::not_yet("danced export"))
}
