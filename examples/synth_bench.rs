//! Benchmark of the motion synthesizer (issue 4): Table I of the paper per algorithm × song.
//!
//! `cargo run --release --example synth_bench -- --synthetic` uses a generated salsa-like library
//! and a steady 145 BPM song (no data needed).

use danced::beats::{Beat, BeatTrack};
use danced::mocap::{BodyPart, Clip, Edge, Figure, MotionGraph, Move};
use danced::synth::{self, Algorithm, SynthOptions};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::time::Instant;

fn synthetic_graph(seed: u64) -> MotionGraph {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut g = MotionGraph::default();
    let dt = 1.0 / 60.0;
    for c in 0..8 {
        let frames = rng.gen_range(1200..2200);
        g.clips.push(Clip { name: format!("clip{c}"), frame_time_s: dt, poses: Vec::new() });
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
                    .map(|&m| Move { frame: m, part: BodyPart::LeftFoot, strength: rng.gen_range(0.2..1.0) })
                    .collect(),
            });
            f0 = f1;
        }
    }
    let n = g.figures.len();
    for i in 0..n {
        let mut e = Vec::new();
        if i + 1 < n && g.figures[i + 1].clip == g.figures[i].clip {
            e.push(Edge { to: i + 1, rot_y: 0.0, offset_xz: [0.0; 2], distance: 0.0 });
        }
        for _ in 0..rng.gen_range(2..10) {
            e.push(Edge { to: rng.gen_range(0..n), rot_y: 0.0, offset_xz: [0.0; 2], distance: rng.gen_range(0.01..0.1) });
        }
        g.next.push(e);
    }
    g
}

fn steady_song(bpm: f64, dur: f64, seed: u64) -> BeatTrack {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let p = 60.0 / bpm;
    let beats = (0..).map(|k| 0.2 + k as f64 * p).take_while(|&t| t < dur).map(|t| Beat { t, strength: rng.gen_range(0.3..1.0) }).collect();
    BeatTrack { duration_s: dur, tempo_bpm: bpm, beats }
}

fn table(name: &str, track: &BeatTrack, graph: &MotionGraph, opts: &SynthOptions) {
    println!("\n{name}: {} beats, {:.0} s; library {} figures", track.beats.len(), track.duration_s, graph.figures.len());
    println!("| algorithm | Time s | Score | Matched Beat | Missed Beat | Avg.Sp.Dv | Length (beats) | coverage | distinct | entropy bits | BAS |");
    println!("|---|---|---|---|---|---|---|---|---|---|---|");
    for alg in Algorithm::ALL {
        let t0 = Instant::now();
        let plan = synth::plan(track, graph, opts, alg, 1).expect("plan");
        let el = t0.elapsed().as_secs_f64();
        synth::validate(graph, &plan, opts).expect("valid plan");
        let m = synth::metrics(track, graph, &plan);
        let sb = m.song_beats.max(1) as f64;
        println!(
            "| {alg} | {el:.3} | {:.3} | {} ({:.0}%) | {} ({:.0}%) | {:.3} | {} | {:.1}% | {} | {:.2} | {:.3} |",
            synth::score(&m, opts),
            m.matched_beats,
            100.0 * m.matched_beats as f64 / sb,
            m.missed_beats,
            100.0 * m.missed_beats as f64 / sb,
            m.avg_speed_deviation,
            m.coverage_beats,
            100.0 * m.coverage_fraction,
            m.distinct_figures,
            m.figure_entropy_bits,
            m.beat_alignment_score
        );
    }
}

fn main() {
    // One core, as the targets say.
    rayon::ThreadPoolBuilder::new().num_threads(1).build_global().expect("rayon pool");
    let opts = SynthOptions::default();
    let g = synthetic_graph(42);
    table("synthetic 145 BPM", &steady_song(145.0, 223.0, 1), &g, &opts);
}
