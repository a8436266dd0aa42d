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
    /// Instead of a song's dance, the library's clip NAME (repeatable; `all`: every clip;
    /// `NAME@K`: from its figure K on) danced as captured, its figures in order at their own speed,
    /// to beats at `--clip-bpm`: what the legs' physics gate simulates (`python3 -m sim gate`).
    /// JSON only: `{"gate", "clips": [...]}`, each clip a trajectory with its `segments`.
    #[arg(long, value_name = "NAME[@K]")]
    pub clip: Vec<String>,
    /// Tempo of the beats a `--clip` is danced to.
    #[arg(long, value_name = "BPM", default_value_t = 120.0)]
    pub clip_bpm: f64,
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
    if !args.clip.is_empty() {
        if ext.as_deref() != Some("json") {
            bail!("--clip: the clips are written as JSON (--out FILE.json)");
        }
        return export_clips(&args);
    }
    let spec = args.dance.spec()?;
    let d = crate::dance::prepare(&spec, args.dance.cache().as_ref()).map_err(flag_error)?;
    let (Some(robot), Some(traj)) = (&d.robot, &d.trajectory) else {
        bail!("no robot to export for");
    };
    let legs = &traj.stats.legs;
    let text = match ext.as_deref() {
        Some("csv") => traj.to_csv(robot),
        _ => {
            let mut json = traj.to_json();
            let graph = d.graph_or_load(&spec).map_err(flag_error)?;
            json["gate"] = legs.gate.clone().into();
            json["segments"] = segments_json(&graph, &d.plan, &legs.segment_modes);
            serde_json::to_string(&json)?
        }
    };
    let mut counts = std::collections::BTreeMap::new();
    for m in &legs.segment_modes {
        *counts.entry(m.as_str()).or_insert(0) += 1;
    }
    tracing::info!(
        "legs {}: segments by leg mode {counts:?}; gate: {}",
        legs.mode,
        legs.gate
    );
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

/// Each segment of a plan: its figure (index and gate key), times and leg mode.
fn segments_json(
    graph: &crate::mocap::MotionGraph,
    plan: &crate::synth::Choreography,
    modes: &[String],
) -> serde_json::Value {
    plan.segments
        .iter()
        .enumerate()
        .map(|(k, s)| {
            serde_json::json!({
                "figure": s.figure,
                "key": crate::legs::gate::figure_key(graph, s.figure),
                "start_s": s.start_s,
                "end_s": s.end_s,
                "leg_mode": modes.get(k),
            })
        })
        .collect()
}

/// `danced export --clip`: library clips danced as captured, for the physics gate.
fn export_clips(args: &Args) -> anyhow::Result<()> {
    let bpm = args.clip_bpm;
    if !(bpm.is_finite() && (20.0..=300.0).contains(&bpm)) {
        bail!("--clip-bpm {bpm}: expected a tempo in 20..300 BPM");
    }
    let d = &args.dance;
    let robot_path = d.robot.clone().context("--robot FILE is required")?;
    let robot = crate::robot::load(&robot_path)
        .with_context(|| format!("robot {}", robot_path.display()))?;
    let library = d
        .library
        .clone()
        .unwrap_or_else(|| PathBuf::from(crate::dance::DEFAULT_LIBRARY));
    let legs = d
        .legs
        .as_deref()
        .map(|s| {
            serde_json::from_value::<crate::robot::LegsMode>(s.into())
                .map_err(|_| anyhow::anyhow!("--legs {s}: expected stance, mocap or dance"))
        })
        .transpose()?;
    let graph =
        crate::dance::library_graph(&library, d.fps, Some(&robot), legs).map_err(flag_error)?;
    let gate_path = d.gate.clone().or_else(|| {
        Some(crate::legs::gate::default_path(&library, &robot_path)).filter(|p| p.is_file())
    });
    let gate = gate_path
        .as_deref()
        .map(crate::legs::gate::Gate::load)
        .transpose()?;
    let wanted: Vec<(usize, usize)> = if args.clip.iter().any(|c| c == "all") {
        (0..graph.clips.len()).map(|c| (c, 0)).collect()
    } else {
        args.clip
            .iter()
            .map(|arg| {
                let (name, from) = match arg.rsplit_once('@') {
                    Some((n, k)) => (
                        n,
                        k.parse::<usize>().with_context(|| {
                            format!(
                                "--clip {arg}: expected NAME@K, K a figure's number in the clip"
                            )
                        })?,
                    ),
                    None => (arg.as_str(), 0),
                };
                let c = graph
                    .clips
                    .iter()
                    .position(|c| c.name == name)
                    .with_context(|| {
                        format!(
                            "--clip {name}: {} has no such clip (clips: {})",
                            library.display(),
                            graph
                                .clips
                                .iter()
                                .map(|c| c.name.as_str())
                                .collect::<Vec<_>>()
                                .join(", ")
                        )
                    })?;
                Ok((c, from))
            })
            .collect::<anyhow::Result<_>>()?
    };
    let mut clips = Vec::new();
    for (c, from) in wanted {
        let Some(choreo) = crate::legs::gate::clip_choreography(&graph, c, from, 1.0) else {
            bail!(
                "--clip {}@{from}: the clip has no figure {from}",
                graph.clips[c].name
            );
        };
        let period = 60.0 / bpm;
        let beats: Vec<f64> = (0..)
            .map(|k| k as f64 * period)
            .take_while(|t| *t < choreo.duration_s)
            .collect();
        let opts = crate::retarget::RetargetOptions {
            beats,
            legs,
            leg_modes: crate::legs::gate::segment_modes(gate.as_ref(), &graph, &choreo),
            gate: gate_path
                .as_ref()
                .map_or("none".into(), |p| p.display().to_string()),
            ..Default::default()
        };
        let traj = crate::retarget::trajectory_with(&robot, &graph, &choreo, &opts, robot.tick_hz);
        let mut json = traj.to_json();
        json["clip"] = graph.clips[c].name.clone().into();
        json["from_figure"] = from.into();
        json["segments"] = segments_json(&graph, &choreo, &traj.stats.legs.segment_modes);
        clips.push(json);
    }
    let out = serde_json::json!({
        "gate": gate_path.map_or("none".into(), |p| p.display().to_string()),
        "clip_bpm": bpm,
        "clips": clips,
    });
    std::fs::write(&args.out, serde_json::to_string(&out)?)
        .with_context(|| format!("cannot write {}", args.out.display()))?;
    Ok(())
}
