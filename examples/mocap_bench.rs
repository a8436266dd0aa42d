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

/// CPU seconds this process has used (user + system), to read through a loaded machine.
fn cpu_s() -> f64 {
    let mut u: libc::rusage = unsafe { std::mem::zeroed() };
    // SAFETY: getrusage writes into the struct we own.
    unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut u) };
    let tv = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    tv(u.ru_utime) + tv(u.ru_stime)
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let brute = args.iter().any(|a| a == "--brute");
    let dir = args
        .iter()
        .find(|a| !a.starts_with("--"))
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data/motion/cmu-salsa")
        });
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "bvh"))
        .collect();
    files.sort();
    anyhow::ensure!(!files.is_empty(), "no *.bvh in {}", dir.display());
    let opts = AnalyzeOptions {
        fps: Some(60.0),
        ..AnalyzeOptions::default()
    };
    println!("threads: {}", rayon::current_num_threads());
    println!(
        "takes frames   parse_s  total_s    cpu_s  pairs<eps  minima  figures  transitions  dead_ends  scc  mean_fig_s  moves/s"
    );
    for n in [1usize, 2, 4, 8] {
        if n > files.len() {
            break;
        }
        let (t0, c0) = (Instant::now(), cpu_s());
        let inputs = mocap::load_inputs(&files[..n])?;
        let parse_s = t0.elapsed().as_secs_f64();
        let (g, stats) = mocap::analyze_inputs(inputs, &opts)?;
        let total_s = t0.elapsed().as_secs_f64();
        let cpu = cpu_s() - c0;
        let frames: usize = g.clips.iter().map(|c| c.poses.len()).sum();
        let dur: f64 = g
            .clips
            .iter()
            .map(|c| (c.poses.len() - 1) as f64 * c.frame_time_s)
            .sum();
        let figs = g.figures.len();
        let mean = (0..figs).map(|i| g.duration_s(i)).sum::<f64>() / figs as f64;
        let moves: usize = g.figures.iter().map(|f| f.moves.len()).sum();
        println!(
            "{n:5} {frames:6} {parse_s:9.3} {total_s:8.3} {cpu:8.3} {:10} {:7} {figs:8} {:12} {:10} {:4} {mean:11.3} {:8.2}",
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
        let (t, c) = (Instant::now(), cpu_s());
        let (pruned, work) = graph::similar_pairs_with_work(&frames, opts.epsilon);
        let (tp, cp) = (t.elapsed().as_secs_f64(), cpu_s() - c);
        let (t, c) = (Instant::now(), cpu_s());
        let full = graph::similar_pairs_brute(&frames, opts.epsilon);
        let (tb, cb) = (t.elapsed().as_secs_f64(), cpu_s() - c);
        println!(
            "search over {} frames: pruned {tp:.3} s ({cp:.3} s CPU), brute force {tb:.3} s ({cb:.3} s CPU), {:.1}x CPU; same result: {}",
            frames.len(),
            cb / cp,
            pruned == full
        );
        let all = frames.len() as f64 * (frames.len() as f64 - 1.0) / 2.0;
        println!(
            "pairs looked at: {} ({:.1}% of all {all:.0}), within eps on {} axes {}, full bound passed {}, similar {}",
            work.slab_pairs,
            100.0 * work.slab_pairs as f64 / all,
            graph::AXES,
            work.axis_pairs,
            work.exact_pairs,
            pruned.len()
        );
    }
    Ok(())
}
