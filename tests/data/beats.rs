//! Data-suite tests for `danced::audio` and `danced::beats`: mir_eval's golden vectors, decoding the
//! real songs, and the default tracker's accuracy bounds on every annotated song.

use crate::shared;
use danced::audio::{decode_bytes, decode_file, DecodeError};
use danced::beats::{self, eval::f_measure, Method};

/// mir_eval's `load_events`: one number per line, `#` comments.
fn load_events(rel: &str) -> Vec<f64> {
    beats::load_beats_file(&std::fs::read_to_string(shared(rel)).unwrap()).unwrap()
}

fn golden_f(rel: &str) -> f64 {
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(shared(rel)).unwrap()).unwrap();
    v["F-measure"].as_f64().unwrap()
}

#[test]
fn f_measure_matches_mir_eval_golden_vectors() {
    for i in ["00", "01"] {
        let r = load_events(&format!("music/mir-eval-vectors/ref{i}.txt"));
        let e = load_events(&format!("music/mir-eval-vectors/est{i}.txt"));
        let want = golden_f(&format!("music/mir-eval-vectors/output{i}.json"));
        let got = f_measure(&r, &e);
        assert!(
            (got - want).abs() < 1e-6,
            "vector {i}: got {got}, mir_eval {want}"
        );
    }
}

#[test]
fn continuity_matches_mir_eval_golden_vectors() {
    for i in ["00", "01"] {
        let r = load_events(&format!("music/mir-eval-vectors/ref{i}.txt"));
        let e = load_events(&format!("music/mir-eval-vectors/est{i}.txt"));
        let v: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(shared(&format!("music/mir-eval-vectors/output{i}.json")))
                .unwrap(),
        )
        .unwrap();
        let c = beats::eval::continuity(&r, &e);
        for (key, got) in [
            ("Correct Metric Level Continuous", c.cml_c),
            ("Correct Metric Level Total", c.cml_t),
            ("Any Metric Level Continuous", c.aml_c),
            ("Any Metric Level Total", c.aml_t),
        ] {
            let want = v[key].as_f64().unwrap();
            assert!(
                (got - want).abs() < 1e-9,
                "vector {i} {key}: got {got}, mir_eval {want}"
            );
        }
        // The dancer's F is never below plain F.
        assert!(beats::eval::dancer_f(&r, &e) >= f_measure(&r, &e));
    }
}

#[test]
fn information_gain_matches_mir_eval_golden_vectors() {
    for i in ["00", "01"] {
        let trim = |v: Vec<f64>| -> Vec<f64> { v.into_iter().filter(|&t| t >= 5.0).collect() };
        let r = trim(load_events(&format!("music/mir-eval-vectors/ref{i}.txt")));
        let e = trim(load_events(&format!("music/mir-eval-vectors/est{i}.txt")));
        let v: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(shared(&format!("music/mir-eval-vectors/output{i}.json")))
                .unwrap(),
        )
        .unwrap();
        let want = v["Information gain"].as_f64().unwrap();
        let got = beats::eval::information_gain(&r, &e);
        assert!(
            (got - want).abs() < 1e-6,
            "vector {i}: got {got}, mir_eval {want}"
        );
    }
}

fn reference(rel: &str, duration_s: f64) -> Vec<f64> {
    let mut r = load_events(rel);
    // music004's renders are its first 60 s; its beat file covers the whole piece.
    r.retain(|&t| t <= duration_s);
    r
}

fn default_f(song: &str, beats_file: &str) -> (f64, f64) {
    default_f_shifted(song, beats_file, 0.0)
}

/// As [`default_f`], against the beat file's times moved by `shift_s`.
fn default_f_shifted(song: &str, beats_file: &str, shift_s: f64) -> (f64, f64) {
    let pcm = decode_file(&shared(song)).unwrap();
    assert_eq!(pcm.sample_rate, 44_100, "{song}");
    let track = beats::track(&pcm, Method::Default);
    let r: Vec<f64> = reference(beats_file, pcm.duration_s())
        .into_iter()
        .map(|t| t + shift_s)
        .collect();
    (f_measure(&r, &track.times()), track.tempo_bpm)
}

#[test]
fn default_tracker_d_ddtbl2() {
    let (f, bpm) = default_f(
        "music/freedoom/D_DDTBL2_FluidR3.ogg",
        "music/freedoom/D_DDTBL2.beats",
    );
    assert!(f >= 0.90, "F = {f} at {bpm} BPM (goal 0.90; 145 BPM)");
}

#[test]
fn default_tracker_d_messag() {
    let (f, bpm) = default_f(
        "music/freedoom/D_MESSAG_FluidR3.ogg",
        "music/freedoom/D_MESSAG.beats",
    );
    assert!(
        f >= 0.95,
        "F = {f} at {bpm} BPM (goal 0.95; 3/4, 135-140 BPM)"
    );
}

#[test]
fn default_tracker_d_runnin_is_not_fooled_by_the_off_beat_snare() {
    let (f, bpm) = default_f(
        "music/freedoom/D_RUNNIN_FluidR3.ogg",
        "music/freedoom/D_RUNNIN.beats",
    );
    assert!(f >= 0.5, "F = {f} at {bpm} BPM (goal 0.5; 115 BPM)");
}

#[test]
fn default_tracker_music004_both_renders() {
    // The data's README: the upstream studio render runs 64 ms early against the MIDI times the
    // beat file was written from.
    for (song, shift_s) in [
        ("music004_FluidR3_first60s.ogg", 0.0),
        ("music004_official_first60s.ogg", -0.064),
    ] {
        let (f, bpm) = default_f_shifted(
            &format!("music/planetblupi/{song}"),
            "music/planetblupi/music004.beats",
            shift_s,
        );
        assert!(
            f >= 0.95,
            "{song}: F = {f} at {bpm} BPM (goal 0.95; 104 BPM)"
        );
    }
}

#[test]
fn paper_method_is_a_weaker_baseline() {
    let pcm = decode_file(&shared("music/freedoom/D_MESSAG_FluidR3.ogg")).unwrap();
    let r = reference("music/freedoom/D_MESSAG.beats", pcm.duration_s());
    let paper = f_measure(&r, &beats::track(&pcm, Method::Paper).times());
    let default = f_measure(&r, &beats::track(&pcm, Method::Default).times());
    assert!(
        paper > 0.0 && paper < default,
        "paper {paper}, default {default}"
    );
}

#[test]
fn real_recordings_decode_at_their_rate() {
    for (song, rate, secs) in [
        (
            "music/librosa-data/Kevin_MacLeod_-_Vibe_Ace.ogg",
            22_050,
            61.0,
        ),
        (
            "music/librosa-data/sorohanro_-_solo-trumpet-06.ogg",
            22_050,
            5.0,
        ),
    ] {
        let pcm = decode_file(&shared(song)).unwrap();
        assert_eq!(pcm.sample_rate, rate, "{song}");
        assert!(pcm.duration_s() > secs, "{song}: {} s", pcm.duration_s());
        assert!(pcm.samples.iter().all(|s| s.is_finite() && s.abs() <= 1.0));
    }
}

#[test]
fn truncated_ogg_is_an_error() {
    let bytes = std::fs::read(shared("music/freedoom/D_RUNNIN_FluidR3.ogg")).unwrap();
    for keep in [bytes.len() / 2, bytes.len() - 1, 5_000] {
        let err = decode_bytes(bytes[..keep].to_vec(), Some("ogg"), "D_RUNNIN cut").unwrap_err();
        assert!(
            matches!(err, DecodeError::TruncatedOgg { .. }),
            "cut at {keep} of {} bytes: {err}",
            bytes.len()
        );
    }
}
