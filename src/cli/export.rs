//! `danced export`: plan a dance for a song and write the robot's servo trajectory at its tick rate
//! (CSV or JSON, by the output's extension) — for users who want to inspect or replay it. The
//! trajectory is [`crate::dance::prepare`]'s: the frames the main job streams for the same flags.

use super::dance_args::{flag_error, DanceArgs};
use anyhow::{bail, Context};
use std::path::PathBuf;

/// Arguments of `danced export`.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub dance: DanceArgs,
    /// Where to write the trajectory: `*.csv` or `*.json`.
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
}

/// Runs `danced export`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let ext = args
        .out
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    if !matches!(ext.as_deref(), Some("csv" | "json")) {
        bail!(
            "--out {}: expected a file name ending in .csv or .json",
            args.out.display()
        );
    }
    if args.dance.robot.is_none() {
        bail!("--robot FILE is required (e.g. --robot robots/humanoid.toml); see --help");
    }
    let spec = args.dance.spec()?;
    let d = crate::dance::prepare(&spec, args.dance.cache().as_ref()).map_err(flag_error)?;
    let (Some(robot), Some(traj)) = (&d.robot, &d.trajectory) else {
        bail!("no robot to export for");
    };
    let text = match ext.as_deref() {
        Some("csv") => traj.to_csv(robot),
        _ => serde_json::to_string(&traj.to_json())?,
    };
    std::fs::write(&args.out, text)
        .with_context(|| format!("cannot write {}", args.out.display()))?;
    if let Some((j, share)) = traj.stats.worst_clamped() {
        tracing::info!(
            "{}: {} frames of {} joints at {} Hz; most clamped joint {} ({:.1}% of frames)",
            args.out.display(),
            traj.len(),
            traj.joints(),
            traj.tick_hz,
            traj.names[j],
            100.0 * share
        );
    }
    Ok(())
}
