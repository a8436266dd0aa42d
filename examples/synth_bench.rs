//! Benchmark of the motion synthesizer: Table I of the paper per algorithm × song.
//!
//! `cargo run --release --example synth_bench` plans every song × library × algorithm on one core:
//! songs `freedoom/D_DDTBL2`, `D_MESSAG`, `D_RUNNIN` from `../shared/data/music` with the beats of
//! the default tracker, and the demo song `config/songs/demo.wav`; libraries the CMU salsa takes
//! (`../shared/data/motion/cmu-salsa`, 60 fps) and the shipped `config/library`. Anything missing is
//! reported and skipped.
//!
//! `-- --synthetic` uses a generated salsa-like library and a steady 145 BPM song instead (no data
//! needed). `-- --config FILE` takes the synthesizer's options from FILE; `-- --seed N` seeds every search (default 1); `-- --song TEXT` and
//! `-- --library TEXT` keep only the songs and libraries whose names contain TEXT; `-- --robot FILE`
//! finds the moves on the parts that robot's joints follow (`Robot::move_parts`; default every part).

use danced::beats::{Beat, BeatTrack};
use danced::mocap::{BodyPart, Clip, Edge, Figure, MotionGraph, Move};
use danced::synth::{self, Algorithm, SynthOptions};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::{Path, PathBuf};
use std::time::Instant;

fn synthetic_graph(seed: u64) -> MotionGraph {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut g = MotionGraph::default();
    let dt = 1.0 / 60.0;
    for c in 0..8 {
        let frames = rng.gen_range(1200..2200);
        g.clips.push(Clip {
            name: format!("clip{c}"),
            frame_time_s: dt,
            poses: Vec::new(),
        });
        let step = 0.375 * rng.gen_range(0.9..1.1);
        let mut moves = Vec::new();
        let mut t = rng.gen_range(0.0..step);
        while t < frames as f64 * dt {
            moves.push(((t + rng.gen_range(-0.03..0.03)) / dt).round().max(0.0) as usize);
            if rng.gen::<f64>() < 0.3 {
                moves.push(((t + step / 2.0) / dt) as usize);
            }
            t += step;
        }
        let mut f0 = 0;
        while f0 + 18 < frames {
            let f1 = (f0 + rng.gen_range(18..180)).min(frames - 1);
            g.figures.push(Figure {
                id: g.figures.len(),
                clip: c,
                start_frame: f0,
                end_frame: f1,
                moves: moves
                    .iter()
                    .filter(|&&m| m >= f0 && m <= f1)
                    .map(|&m| Move {
                        frame: m,
                        part: BodyPart::LeftFoot,
                        strength: rng.gen_range(0.2..1.0),
                        rise: 0.5,
                    })
                    .collect(),
                legs: Default::default(),
            });
            f0 = f1;
        }
    }
    let n = g.figures.len();
    for i in 0..n {
        let mut e = Vec::new();
        if i + 1 < n && g.figures[i + 1].clip == g.figures[i].clip {
            e.push(Edge {
                to: i + 1,
                rot_y: 0.0,
                offset_xz: [0.0; 2],
                distance: 0.0,
            });
        }
        for _ in 0..rng.gen_range(2..10) {
            e.push(Edge {
                to: rng.gen_range(0..n),
                rot_y: 0.0,
                offset_xz: [0.0; 2],
                distance: rng.gen_range(0.01..0.1),
            });
        }
        g.next.push(e);
    }
    g
}

fn steady_song(bpm: f64, dur: f64, seed: u64) -> BeatTrack {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let p = 60.0 / bpm;
    let beats = (0..)
        .map(|k| 0.2 + k as f64 * p)
        .take_while(|&t| t < dur)
        .map(|t| Beat {
            t,
            strength: rng.gen_range(0.3..1.0),
        })
        .collect();
    BeatTrack {
        duration_s: dur,
        tempo_bpm: bpm,
        half_way_onset: None,
        beats,
    }
}

/// The graph facts that bound variety: out-degree (distinct successors) of each figure, figure
/// durations, and how many figures one step, two steps and any number of steps can reach.
fn graph_stats(graph: &MotionGraph, opts: &SynthOptions) -> String {
    let n = graph.figures.len();
    let usable: Vec<bool> = (0..n)
        .map(|i| graph.duration_s(i) >= opts.min_figure_s)
        .collect();
    let succ: Vec<Vec<usize>> = graph
        .next
        .iter()
        .map(|es| {
            let mut v: Vec<usize> = es.iter().map(|e| e.to).filter(|&t| usable[t]).collect();
            v.sort_unstable();
            v.dedup();
            v
        })
        .collect();
    let mut deg: Vec<usize> = (0..n)
        .filter(|&i| usable[i])
        .map(|i| succ[i].len())
        .collect();
    deg.sort_unstable();
    let mut dur: Vec<f64> = (0..n)
        .filter(|&i| usable[i])
        .map(|i| graph.duration_s(i))
        .collect();
    dur.sort_by(f64::total_cmp);
    let q = |v: &[usize], f: f64| v[((v.len() - 1) as f64 * f).round() as usize];
    let qd = |f: f64| dur[((dur.len() - 1) as f64 * f).round() as usize];
    let mean = deg.iter().sum::<usize>() as f64 / deg.len().max(1) as f64;
    let two: Vec<usize> = (0..n)
        .filter(|&i| usable[i])
        .map(|i| {
            let mut r: Vec<usize> = succ[i]
                .iter()
                .flat_map(|&j| succ[j].iter().copied())
                .collect();
            r.sort_unstable();
            r.dedup();
            r.len()
        })
        .collect();
    let mean2 = two.iter().sum::<usize>() as f64 / two.len().max(1) as f64;
    let mut seen = vec![false; n];
    let mut stack: Vec<usize> = (0..n).filter(|&i| usable[i]).take(1).collect();
    let mut reach = 0;
    while let Some(i) = stack.pop() {
        if !std::mem::replace(&mut seen[i], true) {
            reach += 1;
            stack.extend(succ[i].iter().copied().filter(|&j| !seen[j]));
        }
    }
    format!(
        "{} usable figures, duration median {:.2} s (10%–90% {:.2}–{:.2} s); out-degree (distinct \
         successors) min {} / median {} / mean {:.1} / 90% {} / max {}, {} with 1; mean figures \
         reachable in 2 steps {:.1}; reachable from the first figure {}",
        deg.len(),
        qd(0.5),
        qd(0.1),
        qd(0.9),
        deg[0],
        q(&deg, 0.5),
        mean,
        q(&deg, 0.9),
        deg[deg.len() - 1],
        deg.iter().filter(|&&d| d == 1).count(),
        mean2,
        reach
    )
}

/// `--seed N` (default 1): the seed of every search.
static SEED: std::sync::OnceLock<u64> = std::sync::OnceLock::new();

fn table(name: &str, track: &BeatTrack, graph: &MotionGraph, opts: &SynthOptions) {
    let seed = *SEED.get_or_init(|| 1);
    let runs = |alg: Algorithm| if alg == Algorithm::Genetic { 1 } else { 5 };
    println!(
        "\n{name}: {} beats, {:.0} s; library {} figures",
        track.beats.len(),
        track.duration_s,
        graph.figures.len()
    );
    println!("| algorithm | Time s | Score | Matched Beat | Missed Beat | Avg.Sp.Dv | Length (beats) | coverage | segments | distinct | entropy bits | BAS |");
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|");
    for alg in Algorithm::ALL {
        // The fastest of a few runs for the quick searches (the machine is shared).
        let mut el = f64::INFINITY;
        let mut plan = None;
        for _ in 0..runs(alg) {
            let t0 = Instant::now();
            plan = Some(synth::plan(track, graph, opts, alg, seed).expect("plan"));
            el = el.min(t0.elapsed().as_secs_f64());
        }
        let plan = plan.expect("at least one run");
        synth::validate(graph, &plan, opts).expect("valid plan");
        let m = synth::metrics(track, graph, &plan);
        let sb = m.song_beats.max(1) as f64;
        println!(
            "| {alg} | {el:.3} | {:.3} | {} ({:.0}%) | {} ({:.0}%) | {:.3} | {} | {:.1}% | {} | {} | {:.2} | {:.3} |",
            synth::score(&m, opts),
            m.matched_beats,
            100.0 * m.matched_beats as f64 / sb,
            m.missed_beats,
            100.0 * m.missed_beats as f64 / sb,
            m.avg_speed_deviation,
            m.coverage_beats,
            100.0 * m.coverage_fraction,
            plan.segments.len(),
            m.distinct_figures,
            m.figure_entropy_bits,
            m.beat_alignment_score
        );
    }
}

fn main() {
    // One core, as the goals say.
    rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build_global()
        .expect("rayon pool");
    let args: Vec<String> = std::env::args().skip(1).collect();
    let config = args
        .iter()
        .position(|a| a == "--config")
        .and_then(|i| args.get(i + 1))
        .map(PathBuf::from);
    let opts = match &config {
        Some(p) => danced::dance::load_synth(p).expect("synthesizer options"),
        None => danced::synth::SynthOptions::default(),
    };
    // `--song TEXT`, `--library TEXT`: only the songs (libraries) whose names contain TEXT.
    let filter = |flag: &str| {
        args.iter()
            .position(|a| a == flag)
            .and_then(|i| args.get(i + 1))
            .cloned()
    };
    let (song_filter, lib_filter) = (filter("--song"), filter("--library"));
    if let Some(seed) = filter("--seed") {
        let _ = SEED.set(seed.parse().expect("--seed N"));
    }
    let wanted =
        |f: &Option<String>, name: &str| f.as_ref().is_none_or(|x| name.contains(x.as_str()));
    if args.iter().any(|a| a == "--synthetic") {
        let g = synthetic_graph(42);
        println!("synthetic library: {}", graph_stats(&g, &opts));
        table(
            "synthetic 145 BPM",
            &steady_song(145.0, 223.0, 1),
            &g,
            &opts,
        );
        return;
    }
    let music = Path::new("../shared/data/music/freedoom");
    let songs: Vec<PathBuf> = ["D_DDTBL2", "D_MESSAG", "D_RUNNIN"]
        .iter()
        .map(|s| music.join(format!("{s}_FluidR3.ogg")))
        .chain(std::iter::once(PathBuf::from("config/songs/demo.wav")))
        .filter(|p| wanted(&song_filter, &p.to_string_lossy()))
        .collect();
    let libraries: [(&str, PathBuf, Option<f64>); 2] = [
        (
            "cmu-salsa (60 fps)",
            PathBuf::from("../shared/data/motion/cmu-salsa"),
            Some(60.0),
        ),
        ("config/library", PathBuf::from("config/library"), None),
    ];
    let tracks: Vec<(String, BeatTrack)> = songs
        .iter()
        .filter_map(|p| {
            match danced::audio::decode_file(p)
                .map(|pcm| danced::beats::track(&pcm, danced::beats::Method::Default))
            {
                Ok(t) => Some((
                    p.file_name()
                        .unwrap_or_default()
                        .to_string_lossy()
                        .into_owned(),
                    t,
                )),
                Err(e) => {
                    println!("skipped {}: {e:#}", p.display());
                    None
                }
            }
        })
        .collect();
    let robot = filter("--robot")
        .map(|r| danced::robot::load(Path::new(&r)).expect("--robot FILE: a robot description"));
    for (lib, dir, fps) in libraries.iter().filter(|l| wanted(&lib_filter, l.0)) {
        let t0 = Instant::now();
        let graph = match danced::dance::library_graph(dir, *fps, robot.as_ref(), None) {
            Ok(g) => g,
            Err(e) => {
                println!("\nskipped library {lib}: {e:#}");
                continue;
            }
        };
        println!(
            "\nlibrary {lib}: {} figures, analysed in {:.2} s",
            graph.figures.len(),
            t0.elapsed().as_secs_f64()
        );
        println!("{}", graph_stats(&graph, &opts));
        for (name, track) in &tracks {
            table(&format!("{name} × {lib}"), track, &graph, &opts);
        }
    }
}
