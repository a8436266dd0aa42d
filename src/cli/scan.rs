//! `danced scan`.

/// Arguments of `danced scan`.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs `danced scan`.
pub fn run(_args: Args) -> anyhow::Result<()> {
    Err(super::not_yet("danced scan"))
}
