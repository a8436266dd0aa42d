//! `danced analyze`.

/// Arguments of `danced analyze`.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs `danced analyze`.
pub fn run(_args: Args) -> anyhow::Result<()> {
    Err(super::not_yet("danced analyze"))
}
