//! Data-suite tests for `danced::synth`: plans on the CMU salsa takes (60 fps) for Freedoom songs
//! with their exact beats. The floors are well under what the benchmark measures (BENCHMARKS.md),
//! so these catch a broken planner, not a slightly weaker one.

use super::shared;
use danced::beats::{Beat, BeatTrack};
use danced::mocap::{load_library, AnalyzeOptions, MotionGraph};
use danced::synth::{self, Algorithm, SynthOptions};

/// Two salsa takes (the whole library takes long to analyse in a debug build).
fn salsa() -> MotionGraph {
    let files = vec![
        shared("motion/cmu-salsa/60_01_scaled.bvh"),
        shared("motion/cmu-salsa/60_02_scaled.bvh"),
    ];
    load_library(
        &files,
        &AnalyzeOptions {
            fps: Some(60.0),
            ..AnalyzeOptions::default()
        },
    )
    .expect("salsa takes")
}

/// A song's annotated beats (strength 1), up to `duration_s`.
fn annotated(song: &str, duration_s: f64) -> BeatTrack {
    let text = std::fs::read_to_string(shared(&format!("music/freedoom/{song}.beats"))).unwrap();
    let beats: Vec<Beat> = danced::beats::load_beats_file(&text)
        .unwrap()
        .into_iter()
        .filter(|&t| t <= duration_s)
        .map(|t| Beat { t, strength: 1.0 })
        .collect();
    BeatTrack {
        duration_s,
        tempo_bpm: danced::beats::tempo_of(&beats),
        half_way_onset: None,
        beats,
    }
}

#[test]
fn salsa_plans_cover_d_runnin_and_put_most_beats_on_moves() {
    let g = salsa();
    let track = annotated("D_RUNNIN", 83.0);
    let mut opts = SynthOptions::default();
    opts.genetic.generations = 20;
    for alg in Algorithm::ALL {
        let plan = synth::plan(&track, &g, &opts, alg, 1).unwrap();
        synth::validate(&g, &plan, &opts).unwrap();
        let m = synth::metrics(&track, &g, &plan);
        assert_eq!(m.coverage_fraction, 1.0, "{alg}");
        assert!(
            m.matched_beats as f64 >= 0.5 * m.song_beats as f64,
            "{alg}: {m:?}"
        );
        assert!(m.avg_speed_deviation <= 0.15, "{alg}: {m:?}");
        assert!(m.beat_alignment_score > 0.4, "{alg}: {m:?}");
    }
    // The genetic algorithm starts from the greedy plan and keeps the best. Its fitness charges
    // a plan short of `variety_floor` times the greedy plan's distinct figures, so by default it
    // may trade score for variety; without that charge its fitness is the score, never worse.
    opts.genetic.variety_floor = 0.0;
    let greedy = synth::plan(&track, &g, &opts, Algorithm::Greedy, 1).unwrap();
    let genetic = synth::plan(&track, &g, &opts, Algorithm::Genetic, 1).unwrap();
    let (sg, sga) = (
        synth::score(&synth::metrics(&track, &g, &greedy), &opts),
        synth::score(&synth::metrics(&track, &g, &genetic), &opts),
    );
    assert!(sga >= sg - 1e-12, "genetic {sga} below greedy {sg}");
}

#[test]
fn a_long_beatless_passage_in_a_real_song_is_still_danced() {
    let g = salsa();
    // D_DDTBL2's beats with 20 s taken out of the middle.
    let mut track = annotated("D_DDTBL2", 90.0);
    track.beats.retain(|b| b.t < 30.0 || b.t > 50.0);
    for alg in [Algorithm::Greedy, Algorithm::Probabilistic] {
        let plan = synth::plan(&track, &g, &SynthOptions::default(), alg, 2).unwrap();
        let m = synth::metrics(&track, &g, &plan);
        assert_eq!(m.coverage_fraction, 1.0, "{alg}");
        let in_gap: f64 = plan
            .segments
            .iter()
            .filter(|s| s.start_s > 31.0 && s.end_s < 49.0)
            .map(|s| s.end_s - s.start_s)
            .sum();
        assert!(
            in_gap > 12.0,
            "{alg}: only {in_gap} s of whole figures inside the gap"
        );
    }
}
