//! Integration tests of the motion synthesizer: the public API on hand-built graphs, and
//! `danced plan` run as a user would on the shipped demo song and motion library.

use danced::beats::{Beat, BeatTrack};
use danced::mocap::{BodyPart, Clip, Edge, Figure, MotionGraph, Move};
use danced::synth::{self, Algorithm, SynthOptions};
use std::path::{Path, PathBuf};
use std::process::Command;

/// A ring of `n` figures of varying length with moves every `step` s, plus a chord from every
/// `chord_every`-th figure across the ring.
fn ring(n: usize, step: f64, chord_every: usize) -> MotionGraph {
    let fps = 60.0;
    let mut g = MotionGraph::default();
    for i in 0..n {
        let dur = 1.0 + 0.25 * (i % 5) as f64;
        g.clips.push(Clip {
            name: format!("c{i}"),
            frame_time_s: 1.0 / fps,
            poses: Vec::new(),
        });
        let moves = (1..)
            .map(|k| k as f64 * step)
            .take_while(|&t| t < dur)
            .map(|t| Move {
                frame: (t * fps).round() as usize,
                part: BodyPart::RightHand,
                strength: 0.8,
                rise: 0.8,
            })
            .collect();
        g.figures.push(Figure {
            id: i,
            clip: i,
            start_frame: 0,
            end_frame: (dur * fps) as usize,
            moves,
            legs: Default::default(),
        });
        let mut next = vec![Edge {
            to: (i + 1) % n,
            rot_y: 0.0,
            offset_xz: [0.0; 2],
            distance: 0.05,
        }];
        if i % chord_every == 0 {
            next.push(Edge {
                to: (i + n / 2) % n,
                rot_y: 0.3,
                offset_xz: [0.1, 0.0],
                distance: 0.08,
            });
        }
        g.next.push(next);
    }
    g
}

fn steady(bpm: f64, dur: f64) -> BeatTrack {
    let p = 60.0 / bpm;
    let beats = (0..)
        .map(|k| 0.25 + k as f64 * p)
        .take_while(|&t| t <= dur)
        .map(|t| Beat { t, strength: 0.7 })
        .collect();
    BeatTrack {
        duration_s: dur,
        tempo_bpm: bpm,
        half_way_onset: None,
        beats,
    }
}

fn quick() -> SynthOptions {
    let mut o = SynthOptions::default();
    o.genetic.population = 16;
    o.genetic.generations = 10;
    o
}

#[test]
fn every_algorithm_plans_a_valid_covering_dance_on_the_beats() {
    let g = ring(12, 0.4, 3);
    let track = steady(140.0, 60.0);
    let opts = quick();
    let mut distinct = Vec::new();
    for alg in Algorithm::ALL {
        let plan = synth::plan(&track, &g, &opts, alg, 11).unwrap();
        synth::validate(&g, &plan, &opts).unwrap();
        let m = synth::metrics(&track, &g, &plan);
        assert_eq!(m.coverage_fraction, 1.0, "{alg}");
        assert_eq!(m.coverage_beats, m.song_beats, "{alg}");
        // Moves every 0.4 s against beats every 0.43 s: warping puts most beats on moves (a figure
        // boundary without a move costs a beat now and then).
        assert!(
            m.matched_beats as f64 >= 0.7 * m.song_beats as f64,
            "{alg}: {m:?}"
        );
        assert!(m.avg_speed_deviation <= 0.15, "{alg}: {m:?}");
        assert!(synth::score(&m, &opts) > 1.0, "{alg}");
        distinct.push(m.distinct_figures);
    }
    assert!(distinct.iter().all(|&d| d >= 2), "{distinct:?}");
}

#[test]
fn the_same_seed_gives_the_same_plan_and_another_seed_may_differ() {
    let g = ring(12, 0.4, 3);
    let track = steady(128.0, 40.0);
    let opts = quick();
    for alg in [Algorithm::Probabilistic, Algorithm::Genetic] {
        let a = synth::plan(&track, &g, &opts, alg, 5).unwrap();
        let b = synth::plan(&track, &g, &opts, alg, 5).unwrap();
        assert_eq!(a, b, "{alg}");
    }
    let g = ring(12, 0.4, 1);
    let plans: Vec<_> = (0..6)
        .map(|s| synth::plan(&track, &g, &opts, Algorithm::Probabilistic, s).unwrap())
        .collect();
    assert!(
        plans.windows(2).any(|w| w[0] != w[1]),
        "six seeds gave one plan"
    );
}

#[test]
fn the_genetic_plan_is_deterministic_whatever_the_thread_count() {
    let g = ring(12, 0.4, 3);
    let track = steady(128.0, 30.0);
    let opts = quick();
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let three = rayon::ThreadPoolBuilder::new()
        .num_threads(3)
        .build()
        .unwrap();
    let a = one.install(|| synth::plan(&track, &g, &opts, Algorithm::Genetic, 9).unwrap());
    let b = three.install(|| synth::plan(&track, &g, &opts, Algorithm::Genetic, 9).unwrap());
    assert_eq!(a, b);
    // Islands evolve in parallel, each from its own random stream.
    let mut islands = opts.clone();
    islands.genetic.islands = 4;
    let candidates = |pool: &rayon::ThreadPool| {
        pool.install(|| {
            synth::plan_candidates(&track, &g, &islands, Algorithm::Genetic, 9, 4, &|_, _| {})
                .unwrap()
        })
    };
    assert_eq!(candidates(&one), candidates(&three));
}

// ---- the binary ----

fn danced() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_danced"));
    c.current_dir(env!("CARGO_MANIFEST_DIR"))
        .env("DANCED_LOG", "warn");
    c
}

fn repo(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)
}

/// A few figures of the shipped library, in a folder of their own (the whole library takes long to
/// analyse in a debug build).
fn small_library() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    let mut files: Vec<PathBuf> = std::fs::read_dir(repo("config/library"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "bvh"))
        .collect();
    files.sort();
    assert!(files.len() >= 6, "the shipped library has BVH files");
    for f in &files[..6] {
        std::fs::copy(f, dir.path().join(f.file_name().unwrap())).unwrap();
    }
    dir
}

#[test]
fn danced_plan_json_reports_a_dance_over_the_whole_demo_song() {
    let lib = small_library();
    let svg = lib.path().join("plan.svg");
    let out = danced()
        .args([
            "plan",
            "--song",
            "config/songs/demo.wav",
            "--beats",
            "config/songs/demo.beats",
            "--library",
        ])
        .arg(lib.path())
        .args(["--algorithm", "greedy", "--seed", "3", "--json", "--plot"])
        .arg(&svg)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    for key in [
        "algorithm",
        "seed",
        "elapsed_s",
        "score",
        "song_beats",
        "matched_beats",
        "missed_beats",
        "moves",
        "matched_moves",
        "coverage_beats",
        "coverage_fraction",
        "avg_speed_deviation",
        "distinct_figures",
        "figure_entropy_bits",
        "beat_alignment_score",
        "segments",
    ] {
        assert!(v.get(key).is_some(), "no `{key}` in {v}");
    }
    assert_eq!(v["algorithm"], "greedy");
    assert_eq!(v["seed"], 3);
    assert_eq!(v["coverage_fraction"], 1.0);
    let beats = v["song_beats"].as_u64().unwrap();
    assert!(beats > 50);
    assert_eq!(
        v["matched_beats"].as_u64().unwrap() + v["missed_beats"].as_u64().unwrap(),
        beats
    );
    let segs = v["segments"].as_array().unwrap();
    assert_eq!(segs[0]["start_s"], 0.0);
    for w in segs.windows(2) {
        assert_eq!(w[0]["end_s"], w[1]["start_s"]);
    }
    for s in segs {
        let sp = s["speed"].as_f64().unwrap();
        assert!((0.75..=1.33).contains(&sp), "{s}");
    }
    assert!(
        segs.last().unwrap()["end_s"].as_f64().unwrap() >= v["duration_s"].as_f64().unwrap() - 1e-9
    );
    let svg = std::fs::read_to_string(&svg).unwrap();
    assert!(svg.starts_with("<svg") && svg.contains("song time, s"));
}

#[test]
fn danced_plan_summary_and_robot_report() {
    let lib = small_library();
    let out = danced()
        .args([
            "plan",
            "--song",
            "config/songs/demo.wav",
            "--beats",
            "config/songs/demo.beats",
            "--library",
        ])
        .arg(lib.path())
        .args([
            "--algorithm",
            "probabilistic",
            "--robot",
            "robots/humanoid.toml",
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("beats matched") && text.contains("coverage              100.0%"),
        "{text}"
    );
    assert!(text.contains("robot "), "{text}");
}

#[test]
fn danced_plan_fails_with_one_clear_line() {
    let out = danced()
        .args(["plan", "--song", "no/such/song.wav"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("no/such/song.wav"), "{err}");

    let out = danced()
        .args([
            "plan",
            "--song",
            "config/songs/demo.wav",
            "--algorithm",
            "tango",
        ])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("tango"));

    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("bad.toml");
    std::fs::write(&cfg, "max_speed = 0.5\n").unwrap();
    let out = danced()
        .args(["plan", "--song", "config/songs/demo.wav", "--config"])
        .arg(&cfg)
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("bad.toml") && err.contains("max_speed"),
        "{err}"
    );
}
