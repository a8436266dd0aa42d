//! `danced plan`: find the song's beats, analyse the motion library, plan a dance and report it
//! (summary on stdout, or one JSON document with `--json`; `--plot` draws the timeline as SVG).
//! The dance is [`crate::dance::prepare`]'s, with the flags and defaults of the main job.

use super::dance_args::{flag_error, DanceArgs};
use crate::dance::{self, Progress};
use anyhow::Context;
use std::path::PathBuf;

/// Arguments of `danced plan`.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub dance: DanceArgs,
    /// Print one JSON document on stdout.
    #[arg(long)]
    pub json: bool,
    /// Draw the plan's timeline (the beats it used, moves, figures, speed) into this SVG file.
    #[arg(long, value_name = "OUT.svg")]
    pub plot: Option<PathBuf>,
    /// With --plot: overlay the accents of the dance as performed, from a simulator log written by
    /// `python3 -m sim dance` (its `performance.accent_times`, song seconds).
    #[arg(long, value_name = "LOG.json", requires = "plot")]
    pub accents: Option<PathBuf>,
}

/// The performed accents (song seconds) of a simulator log: `performance.accent_times`.
pub fn performed_accents(path: &std::path::Path) -> anyhow::Result<Vec<f64>> {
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

/// The genetic search's generations on a bar.
struct Bar(indicatif::ProgressBar);

impl Progress for Bar {
    fn stage(&self, what: &str) {
        self.0.set_message(what.to_string());
    }
    fn generation(&self, done: usize, total: usize) {
        self.0.set_length(total as u64);
        self.0.set_position(done as u64);
    }
}

/// Runs `danced plan`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let spec = args.dance.spec()?;
    let cache = args.dance.cache();
    let bar = indicatif::ProgressBar::new(0);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{msg} [{bar:30}] {pos}/{len}")
            .expect("a valid template")
            .progress_chars("=> "),
    );
    let bar = Bar(bar);
    let d = dance::prepare_with(&spec, cache.as_ref(), &bar).map_err(flag_error)?;
    bar.0.finish_and_clear();
    let report = d.report(&spec);
    let m = &report.metrics;
    let (score, elapsed_s) = (report.score, report.elapsed_s);
    if let Some(out) = &args.plot {
        let title = format!(
            "{} — {} (seed {}): {}/{} beats matched, speed dev {:.3}",
            std::path::Path::new(&report.song)
                .file_name()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default(),
            spec.algorithm,
            spec.seed,
            m.matched_beats,
            m.song_beats,
            m.avg_speed_deviation
        );
        let graph = d.graph_or_load(&spec)?;
        let accents = match &args.accents {
            Some(p) => performed_accents(p)?,
            None => Vec::new(),
        };
        let svg = crate::synth::plot::plot_svg_with_accents(
            &d.beats,
            &graph,
            &d.plan,
            &spec.synth,
            &title,
            &accents,
        )?;
        std::fs::write(out, svg)
            .with_context(|| format!("{}: cannot write the plot", out.display()))?;
    }
    if args.json {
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
            report.song, spec.algorithm, spec.seed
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
            report.segments.len(),
            m.distinct_figures,
            m.figure_entropy_bits
        );
        println!("  beat alignment score  {:.3}", m.beat_alignment_score);
        if let Some(r) = &report.robot {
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
