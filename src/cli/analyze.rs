//! `danced analyze`: analyse BVH motion capture into figures, transitions and moves, and report.

use crate::legs::contacts::PhaseKind;
use crate::mocap::{self, AnalyzeOptions, MotionGraph};
use anyhow::Context;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::Instant;

/// Arguments of `danced analyze`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// BVH files (or directories of them) to analyse together.
    #[arg(value_name = "FILE.bvh")]
    pub files: Vec<PathBuf>,
    /// A motion library directory: all its `*.bvh`, with its `library.toml` if any.
    #[arg(long, value_name = "DIR")]
    pub library: Option<PathBuf>,
    /// Frames per second of the clips, overriding the files' Frame Time and library.toml.
    #[arg(long, value_name = "N")]
    pub fps: Option<f64>,
    /// Analysis settings (TOML with any fields of `AnalyzeOptions`: epsilon, min_figure_s, tau, ...).
    #[arg(long, value_name = "FILE.toml")]
    pub options: Option<PathBuf>,
    /// Print one JSON document with the counts and the figures.
    #[arg(long)]
    pub json: bool,
}

#[derive(Serialize)]
struct ClipReport<'a> {
    name: &'a str,
    frames: usize,
    frame_time_s: f64,
    duration_s: f64,
}

#[derive(Serialize)]
struct FigureReport<'a> {
    id: usize,
    clip: usize,
    start_frame: usize,
    end_frame: usize,
    moves: Vec<usize>,
    next: Vec<usize>,
    /// Its feet's contacts and leg phases, seconds from its start.
    legs: &'a crate::legs::contacts::FigureLegs,
}

/// How much of the library one kind of leg phase takes.
#[derive(Serialize)]
struct PhaseSummary {
    /// Phases of this kind over all figures.
    count: usize,
    /// Seconds in this kind over all figures.
    time_s: f64,
    /// Share of all figures' time.
    share: f64,
}

#[derive(Serialize)]
struct Report<'a> {
    clips: Vec<ClipReport<'a>>,
    frames: usize,
    duration_s: f64,
    figure_count: usize,
    mean_figure_s: f64,
    transitions: usize,
    dead_ends: usize,
    largest_scc: usize,
    moves: usize,
    moves_per_s: f64,
    similar_pairs: usize,
    local_minima: usize,
    time_s: f64,
    /// Of `time_s`, finding the feet's contacts and the leg phases.
    legs_time_s: f64,
    /// Per kind of leg phase (stand, weight_shift, step, turn, squat), over all figures.
    leg_phases: BTreeMap<&'static str, PhaseSummary>,
    figures: Vec<FigureReport<'a>>,
}

fn leg_phases(g: &MotionGraph) -> BTreeMap<&'static str, PhaseSummary> {
    let total: f64 = (0..g.figures.len()).map(|i| g.duration_s(i)).sum();
    PhaseKind::ALL
        .iter()
        .map(|&k| {
            let (mut count, mut time_s) = (0, 0.0);
            for f in &g.figures {
                for p in f.legs.phases.iter().filter(|p| p.kind == k) {
                    count += 1;
                    time_s += p.end_s - p.start_s;
                }
            }
            let share = if total > 0.0 { time_s / total } else { 0.0 };
            (
                k.name(),
                PhaseSummary {
                    count,
                    time_s,
                    share,
                },
            )
        })
        .collect()
}

fn report<'a>(g: &'a MotionGraph, stats: &mocap::graph::SearchStats, time_s: f64) -> Report<'a> {
    let clips: Vec<ClipReport> = g
        .clips
        .iter()
        .map(|c| ClipReport {
            name: &c.name,
            frames: c.poses.len(),
            frame_time_s: c.frame_time_s,
            duration_s: c.poses.len().saturating_sub(1) as f64 * c.frame_time_s,
        })
        .collect();
    let duration_s: f64 = clips.iter().map(|c| c.duration_s).sum();
    let moves: usize = g.figures.iter().map(|f| f.moves.len()).sum();
    let n = g.figures.len();
    Report {
        frames: clips.iter().map(|c| c.frames).sum(),
        duration_s,
        figure_count: n,
        mean_figure_s: if n == 0 {
            0.0
        } else {
            (0..n).map(|i| g.duration_s(i)).sum::<f64>() / n as f64
        },
        transitions: g.transition_count(),
        dead_ends: g.dead_ends().len(),
        largest_scc: g.largest_scc().len(),
        moves,
        moves_per_s: if duration_s > 0.0 {
            moves as f64 / duration_s
        } else {
            0.0
        },
        similar_pairs: stats.similar_pairs,
        local_minima: stats.local_minima,
        time_s,
        legs_time_s: stats.legs_s,
        leg_phases: leg_phases(g),
        figures: g
            .figures
            .iter()
            .map(|f| FigureReport {
                id: f.id,
                clip: f.clip,
                start_frame: f.start_frame,
                end_frame: f.end_frame,
                moves: f.moves.iter().map(|m| m.frame).collect(),
                next: g.next[f.id].iter().map(|e| e.to).collect(),
                legs: &f.legs,
            })
            .collect(),
        clips,
    }
}

/// Runs `danced analyze`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let started = Instant::now();
    let mut options = match &args.options {
        Some(p) => {
            let text =
                std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?;
            toml::from_str::<AnalyzeOptions>(&text).with_context(|| format!("{}", p.display()))?
        }
        None => AnalyzeOptions::default(),
    };
    if let Some(fps) = args.fps {
        options.fps = Some(fps);
        options.frame_time_s = None;
    }
    let mut paths = args.files.clone();
    paths.extend(args.library.iter().cloned());
    anyhow::ensure!(
        !paths.is_empty(),
        "nothing to analyse: give BVH files or --library DIR"
    );
    let inputs = mocap::load_inputs(&paths)?;
    let (g, stats) = mocap::analyze_inputs(inputs, &options)?;
    let r = report(&g, &stats, started.elapsed().as_secs_f64());
    if args.json {
        println!("{}", serde_json::to_string_pretty(&r)?);
        return Ok(());
    }
    println!("clips        {}", r.clips.len());
    for c in &r.clips {
        println!(
            "  {:<24} {:>6} frames  {:>7.2} s  ({:.1} fps)",
            c.name,
            c.frames,
            c.duration_s,
            1.0 / c.frame_time_s
        );
    }
    println!("frames       {}", r.frames);
    println!("duration     {:.2} s", r.duration_s);
    println!(
        "figures      {} (mean {:.2} s)",
        r.figure_count, r.mean_figure_s
    );
    println!(
        "transitions  {} (from {} local minima of {} similar frame pairs)",
        r.transitions, r.local_minima, r.similar_pairs
    );
    println!("dead ends    {}", r.dead_ends);
    let pct = if r.figure_count == 0 {
        0.0
    } else {
        100.0 * r.largest_scc as f64 / r.figure_count as f64
    };
    println!("largest SCC  {} figures ({pct:.0}%)", r.largest_scc);
    println!("moves        {} ({:.2} per second)", r.moves, r.moves_per_s);
    println!("leg phases   (count, share of the figures' time)");
    for (k, p) in &r.leg_phases {
        println!(
            "  {k:<12} {:>6}  {:>5.1}%  ({:.1} s)",
            p.count,
            100.0 * p.share,
            p.time_s
        );
    }
    println!(
        "time         {:.3} s (leg phases {:.3} s)",
        r.time_s, r.legs_time_s
    );
    Ok(())
}
