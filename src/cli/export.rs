//! `danced export`: plan a dance for a song and write the robot's servo trajectory at its tick rate
//! (CSV or JSON, by the output's extension) — for users who want to inspect or replay it.

use super::plan::{library_graph, load_options, song_beats};
use crate::{beats, retarget, robot, synth};
use anyhow::{bail, Context};
use std::path::PathBuf;

/// Arguments of `danced export`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The song (WAV, FLAC, OGG/Vorbis, MP3).
    #[arg(long)]
    pub song: PathBuf,
    /// The robot description (`robots/*.toml`).
    #[arg(long)]
    pub robot: PathBuf,
    /// The motion library: a folder of BVH clips (default: the shipped `config/library`).
    #[arg(long)]
    pub library: Option<PathBuf>,
    /// Frames per second of the clips, overriding their files' frame time.
    #[arg(long)]
    pub fps: Option<f64>,
    /// How the dance is searched for (as `danced plan`).
    #[arg(long, default_value = "genetic")]
    pub algorithm: synth::Algorithm,
    /// Seed of the random choices (as `danced plan`: the same seed gives the same dance).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Use these beat times (a `*.beats` file) instead of tracking them.
    #[arg(long)]
    pub beats: Option<PathBuf>,
    /// Where to write the trajectory: `*.csv` or `*.json`.
    #[arg(long)]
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
    if let Some(f) = args.fps {
        anyhow::ensure!(
            f.is_finite() && f > 0.0,
            "--fps: expected frames per second above 0, got {f}"
        );
    }
    let robot = robot::load(&args.robot)?;
    let synth_opts = load_options(None)?;
    let track = song_beats(&args.song, beats::Method::Default, args.beats.as_deref())?;
    tracing::info!(
        "{}: {} beats, {:.1} BPM, {:.1} s",
        args.song.display(),
        track.beats.len(),
        track.tempo_bpm,
        track.duration_s
    );
    let graph = library_graph(args.library.as_deref(), args.fps, &robot.move_parts())?;
    let plan = synth::plan(&track, &graph, &synth_opts, args.algorithm, args.seed)?;
    let opts = retarget::RetargetOptions {
        beats: track.times(),
        ..Default::default()
    };
    let traj = retarget::trajectory_with(&robot, &graph, &plan, &opts, robot.tick_hz);
    let text = match ext.as_deref() {
        Some("csv") => traj.to_csv(&robot),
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
