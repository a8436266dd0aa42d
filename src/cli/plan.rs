//! `danced plan`: find the song's beats, analyse the motion library, plan a dance and report it
//! (summary on stdout, or one JSON document with `--json`; `--plot` draws the timeline as SVG).

use crate::beats::{Beat, BeatTrack, Method};
use crate::mocap::{AnalyzeOptions, MotionGraph};
use crate::synth::{self, Algorithm, Choreography, PlanMetrics, SynthOptions};
use anyhow::Context;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Arguments of `danced plan`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The song (WAV, FLAC, OGG/Vorbis or MP3).
    #[arg(long)]
    pub song: PathBuf,
    /// A robot description: adds how often its joint and speed limits bite during the dance.
    #[arg(long)]
    pub robot: Option<PathBuf>,
    /// Motion library: a directory of BVH files (default: the shipped `config/library`).
    #[arg(long)]
    pub library: Option<PathBuf>,
    /// Frames per second of the library's clips, overriding their files.
    #[arg(long)]
    pub fps: Option<f64>,
    /// The search that builds the dance.
    #[arg(long, default_value = "genetic", value_parser = parse_algorithm)]
    pub algorithm: Algorithm,
    /// Seed of the random choices (the same seed gives the same dance).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Beat tracker.
    #[arg(long, value_enum, default_value_t = Method::Default)]
    pub method: Method,
    /// Use these beat times (a `*.beats` file: one time in seconds per line) instead of tracking.
    #[arg(long)]
    pub beats: Option<PathBuf>,
    /// The synthesizer's weights and limits (default: `config/synth.toml` when it exists).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Print one JSON document on stdout.
    #[arg(long)]
    pub json: bool,
    /// Draw the plan's timeline (beats, moves, figures, speed) into this SVG file.
    #[arg(long, value_name = "OUT.svg")]
    pub plot: Option<PathBuf>,
    /// With --plot: overlay the accents of the dance as performed, from a simulator log written by
    /// `python3 -m sim dance` (its `performance.accent_times`, song seconds).
    #[arg(long, value_name = "LOG.json", requires = "plot")]
    pub accents: Option<PathBuf>,
}

/// The performed accents (song seconds) of a simulator log: `performance.accent_times`.
pub fn performed_accents(path: &Path) -> anyhow::Result<Vec<f64>> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("{}: cannot read the simulator log", path.display()))?;
    let doc: serde_json::Value = serde_json::from_str(&text)
        .with_context(|| format!("{}: not JSON (expected a simulator log)", path.display()))?;
    let times = doc
        .get("performance")
        .and_then(|p| p.get("accent_times"))
        .and_then(|a| a.as_array())
        .with_context(|| {
            format!(
                "{}: no performance.accent_times (a log of `python3 -m sim dance` on a song with beats)",
                path.display()
            )
        })?;
    times
        .iter()
        .enumerate()
        .map(|(i, v)| {
            v.as_f64().with_context(|| {
                format!(
                    "{}: performance.accent_times[{i}]: expected seconds, got {v}",
                    path.display()
                )
            })
        })
        .collect()
}

fn parse_algorithm(s: &str) -> Result<Algorithm, String> {
    s.parse()
}

/// A file of the repository: `rel` under the working directory when it is there, else under the
/// source tree the binary was built from.
pub(crate) fn repo_path(rel: &str) -> PathBuf {
    let here = PathBuf::from(rel);
    if here.exists() {
        return here;
    }
    let built = Path::new(env!("CARGO_MANIFEST_DIR")).join(rel);
    if built.exists() {
        built
    } else {
        here
    }
}

/// The synthesizer's options: `path`, else `config/synth.toml` when it exists, else the defaults.
pub fn load_options(path: Option<&Path>) -> anyhow::Result<SynthOptions> {
    let path = match path {
        Some(p) => p.to_path_buf(),
        None => {
            let p = repo_path("config/synth.toml");
            if !p.exists() {
                return Ok(SynthOptions::default());
            }
            p
        }
    };
    let text = std::fs::read_to_string(&path)
        .with_context(|| format!("{}: cannot read", path.display()))?;
    Ok(SynthOptions::from_toml_str(
        &text,
        &path.display().to_string(),
    )?)
}

/// The song's beats: tracked from the audio, or read from a `*.beats` file (strength 1).
pub fn song_beats(
    song: &Path,
    method: Method,
    beats_file: Option<&Path>,
) -> anyhow::Result<BeatTrack> {
    let pcm = crate::audio::decode_file(song)?;
    match beats_file {
        None => Ok(crate::beats::track(&pcm, method)),
        Some(p) => {
            let text = std::fs::read_to_string(p)
                .with_context(|| format!("{}: cannot read", p.display()))?;
            let times =
                crate::beats::load_beats_file(&text).with_context(|| format!("{}", p.display()))?;
            let beats: Vec<Beat> = times
                .into_iter()
                .map(|t| Beat { t, strength: 1.0 })
                .collect();
            let tempo_bpm = crate::beats::tempo_of(&beats);
            Ok(BeatTrack {
                duration_s: pcm.duration_s(),
                tempo_bpm,
                beats,
            })
        }
    }
}

/// The motion graph of a library directory (default: the shipped one), its moves found on
/// `move_parts` (a robot's `Robot::move_parts()`; empty: every part the analysis watches by default).
pub fn library_graph(
    library: Option<&Path>,
    fps: Option<f64>,
    move_parts: &[crate::mocap::BodyPart],
) -> anyhow::Result<MotionGraph> {
    let dir = library
        .map(Path::to_path_buf)
        .unwrap_or_else(|| repo_path("config/library"));
    let opts = AnalyzeOptions {
        fps,
        move_parts: move_parts.to_vec(),
        ..AnalyzeOptions::default()
    };
    Ok(crate::mocap::load_library(&[dir], &opts)?)
}

/// How the robot fares with the plan: what the retargeting reports (issue 5). This is the hook
/// through which `--robot` adds robot statistics to the plan report.
#[derive(Debug, Serialize)]
pub struct RobotReport {
    pub robot: String,
    pub tick_hz: f64,
    pub frames: usize,
    /// Per joint: share of frames clamped into the joint's limits, and share changed by its speed
    /// limit.
    pub joints: Vec<JointReport>,
}

/// One joint of a [`RobotReport`].
#[derive(Debug, Serialize)]
pub struct JointReport {
    pub name: String,
    pub clamped_share: f64,
    pub speed_limited_share: f64,
}

/// The retargeting statistics of `plan` on the robot described in `path`.
pub fn robot_report(
    path: &Path,
    graph: &MotionGraph,
    plan: &Choreography,
) -> anyhow::Result<RobotReport> {
    let robot = crate::robot::load(path)?;
    let traj = crate::retarget::trajectory(&robot, graph, plan, robot.tick_hz);
    let s = &traj.stats;
    Ok(RobotReport {
        robot: robot.name.clone(),
        tick_hz: traj.tick_hz,
        frames: s.frames,
        joints: (0..s.joints.len())
            .map(|j| JointReport {
                name: s.joints[j].clone(),
                clamped_share: s.clamped_share(j),
                speed_limited_share: s.speed_limited_share(j),
            })
            .collect(),
    })
}

/// One segment in the JSON report.
#[derive(Debug, Serialize)]
struct SegmentOut {
    figure: usize,
    start_s: f64,
    end_s: f64,
    speed: f64,
}

/// The `--json` document.
#[derive(Debug, Serialize)]
struct Report<'a> {
    song: String,
    algorithm: &'static str,
    seed: u64,
    elapsed_s: f64,
    score: f64,
    #[serde(flatten)]
    metrics: &'a PlanMetrics,
    tempo_bpm: f64,
    duration_s: f64,
    segments: Vec<SegmentOut>,
    #[serde(skip_serializing_if = "Option::is_none")]
    robot: Option<RobotReport>,
}

/// Runs `danced plan`.
pub fn run(args: Args) -> anyhow::Result<()> {
    if let Some(f) = args.fps {
        anyhow::ensure!(
            f.is_finite() && f > 0.0,
            "--fps: expected frames per second above 0, got {f}"
        );
    }
    let opts = load_options(args.config.as_deref())?;
    let t = Instant::now();
    let track = song_beats(&args.song, args.method, args.beats.as_deref())?;
    tracing::info!(
        "{}: {:.1} s, {} beats at {:.1} BPM ({:.2} s)",
        args.song.display(),
        track.duration_s,
        track.beats.len(),
        track.tempo_bpm,
        t.elapsed().as_secs_f64()
    );
    let t = Instant::now();
    let parts = match args.robot.as_deref() {
        Some(p) => crate::robot::load(p)?.move_parts(),
        None => Vec::new(),
    };
    let graph = library_graph(args.library.as_deref(), args.fps, &parts)?;
    tracing::info!(
        "library: {} clips, {} figures ({:.2} s)",
        graph.clips.len(),
        graph.figures.len(),
        t.elapsed().as_secs_f64()
    );

    let bar = indicatif::ProgressBar::new(0);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{msg} [{bar:30}] {pos}/{len} generations")
            .expect("a valid template")
            .progress_chars("=> "),
    );
    bar.set_message(format!("planning ({})", args.algorithm));
    let progress = |done: usize, total: usize| {
        bar.set_length(total as u64);
        bar.set_position(done as u64);
    };
    let t = Instant::now();
    let plan =
        synth::plan_with_progress(&track, &graph, &opts, args.algorithm, args.seed, &progress)?;
    let elapsed_s = t.elapsed().as_secs_f64();
    bar.finish_and_clear();
    let m = synth::metrics_with(&track, &graph, &plan, &opts);
    let score = synth::score(&m, &opts);

    let robot = args
        .robot
        .as_deref()
        .map(|p| robot_report(p, &graph, &plan))
        .transpose()?;
    if let Some(out) = &args.plot {
        let title = format!(
            "{} — {} (seed {}): {}/{} beats matched, speed dev {:.3}",
            args.song
                .file_name()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default(),
            args.algorithm,
            args.seed,
            m.matched_beats,
            m.song_beats,
            m.avg_speed_deviation
        );
        let accents = match &args.accents {
            Some(p) => performed_accents(p)?,
            None => Vec::new(),
        };
        let svg =
            synth::plot::plot_svg_with_accents(&track, &graph, &plan, &opts, &title, &accents)?;
        std::fs::write(out, svg)
            .with_context(|| format!("{}: cannot write the plot", out.display()))?;
    }
    if args.json {
        let report = Report {
            song: args.song.display().to_string(),
            algorithm: args.algorithm.name(),
            seed: args.seed,
            elapsed_s,
            score,
            metrics: &m,
            tempo_bpm: track.tempo_bpm,
            duration_s: track.duration_s,
            segments: plan
                .segments
                .iter()
                .map(|s| SegmentOut {
                    figure: s.figure,
                    start_s: s.start_s,
                    end_s: s.end_s,
                    speed: s.speed(),
                })
                .collect(),
            robot,
        };
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        let pct = |a: usize, b: usize| {
            if b == 0 {
                0.0
            } else {
                100.0 * a as f64 / b as f64
            }
        };
        println!(
            "{} — {} (seed {}), planned in {elapsed_s:.3} s",
            args.song.display(),
            args.algorithm,
            args.seed
        );
        println!("  score                 {score:.3}");
        println!(
            "  beats matched         {} of {} ({:.1}%), missed {}",
            m.matched_beats,
            m.song_beats,
            pct(m.matched_beats, m.song_beats),
            m.missed_beats
        );
        println!(
            "  moves on a beat       {} of {} ({:.1}%)",
            m.matched_moves,
            m.moves,
            pct(m.matched_moves, m.moves)
        );
        println!(
            "  coverage              {:.1}% of the song, {} beats",
            100.0 * m.coverage_fraction,
            m.coverage_beats
        );
        println!("  avg speed deviation   {:.3}", m.avg_speed_deviation);
        println!(
            "  figures               {} segments, {} distinct, entropy {:.2} bits",
            plan.segments.len(),
            m.distinct_figures,
            m.figure_entropy_bits
        );
        println!("  beat alignment score  {:.3}", m.beat_alignment_score);
        if let Some(r) = &robot {
            let worst = r
                .joints
                .iter()
                .max_by(|a, b| a.clamped_share.total_cmp(&b.clamped_share));
            println!(
                "  robot {}: {} frames at {} Hz",
                r.robot, r.frames, r.tick_hz
            );
            if let Some(w) = worst {
                println!(
                    "    most clamped joint  {} ({:.1}% of frames)",
                    w.name,
                    100.0 * w.clamped_share
                );
            }
        }
    }
    Ok(())
}
