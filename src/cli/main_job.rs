//! The main job: `danced --robot R --song S ...`: plan, then dance with the music (owner: issue 7).

/// Arguments of the main job.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs the main job.
pub fn run(_args: Args) -> anyhow::Result<()> {
    Err(super::not_yet("danced --robot R --song S"))
}
