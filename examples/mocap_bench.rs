//! Benchmark of the motion analyzer on the CMU salsa library (`../shared/data/motion/cmu-salsa`,
//! 60 fps): parse + FK + similarity search + graph, over 1, 2, 4 and 8 takes, and the pruned search
//! against brute force on the full library.
//!
//! `RAYON_NUM_THREADS=1 cargo run --release --example mocap_bench [-- --brute] [DIR]`

use danced::mocap::{self, graph, AnalyzeOptions};
use std::path::PathBuf;
use std::time::Instant;

fn peak_rss_mb() -> f64 {
    let s = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    s.lines()
        .find(|l| l.starts_with("VmHWM:"))
        .and_then(|l| l.split_whitespace().nth(1))
        .and_then(|v| v.parse::<f64>().ok())
        .map_or(f64::NAN, |kb| kb / 1024.0)
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let brute = args.iter().any(|a| a == "--brute");
    let dir = args
        .iter()
        .find(|a| !a.starts_with("--"))
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data/motion/cmu-salsa"));
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "bvh"))
        .collect();
    files.sort();
    anyhow::ensure!(!files.is_empty(), "no *.bvh in {}", dir.display());
    let opts = AnalyzeOptions { fps: Some(60.0), ..AnalyzeOptions::default() };
    println!("threads: {}", rayon::current_num_threads());
    println!(
        "takes frames   parse_s  total_s  pairs<eps  minima  figures  transitions  dead_ends  scc  mean_fig_s  moves/s"
    );
    for n in [1usize, 2, 4, 8] {
        if n > files.len() {
            break;
        }
        let t0 = Instant::now();
        let inputs = mocap::load_inputs(&files[..n])?;
        let parse_s = t0.elapsed().as_secs_f64();
        let (g, stats) = mocap::analyze_inputs(inputs, &opts)?;
        let total_s = t0.elapsed().as_secs_f64();
        let frames: usize = g.clips.iter().map(|c| c.poses.len()).sum();
        let dur: f64 = g.clips.iter().map(|c| (c.poses.len() - 1) as f64 * c.frame_time_s).sum();
        let figs = g.figures.len();
        let mean = (0..figs).map(|i| g.duration_s(i)).sum::<f64>() / figs as f64;
        let moves: usize = g.figures.iter().map(|f| f.moves.len()).sum();
        println!(
            "{n:5} {frames:6} {parse_s:9.3} {total_s:8.3} {:10} {:7} {figs:8} {:12} {:10} {:4} {mean:11.3} {:8.2}",
            stats.similar_pairs,
            stats.local_minima,
            g.transition_count(),
            g.dead_ends().len(),
            g.largest_scc().len(),
            moves as f64 / dur
        );
    }
    println!("peak RSS: {:.0} MB", peak_rss_mb());
    if brute {
        let inputs = mocap::load_inputs(&files)?;
        let (g, _) = mocap::analyze_inputs(inputs, &opts)?;
        let frames = graph::LibraryFrames::new(&g.clips, opts.min_figure_s);
        let t = Instant::now();
        let (pruned, work) = graph::similar_pairs_with_work(&frames, opts.epsilon);
        let tp = t.elapsed().as_secs_f64();
        let t = Instant::now();
        let full = graph::similar_pairs_brute(&frames, opts.epsilon);
        let tb = t.elapsed().as_secs_f64();
        println!(
            "search over {} frames: pruned {tp:.3} s, brute force {tb:.3} s ({:.1}x); same result: {}",
            frames.len(),
            tb / tp,
            pruned == full
        );
        let all = frames.len() as f64 * (frames.len() as f64 - 1.0) / 2.0;
        println!(
            "pairs looked at: grid {} ({:.2}% of all {all:.0}), within eps on 3 axes {}, full bound passed {}, similar {}",
            work.grid_pairs,
            100.0 * work.grid_pairs as f64 / all,
            work.axis_pairs,
            work.exact_pairs,
            pruned.len()
        );
    }
    Ok(())
}
