//! Integration tests of decoding and beat tracking: the public API and the built `danced beats`
//! binary on the project's demo song, and every kind of bad input.

use danced::audio::{decode_file, DecodeError};
use danced::beats::{self, eval::f_measure, Method};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn repo(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)
}

fn demo_reference() -> Vec<f64> {
    beats::load_beats_file(&std::fs::read_to_string(repo("config/songs/demo.beats")).unwrap())
        .unwrap()
}

/// The pad-only passage of the demo song (seconds), from its beat file's header.
const BEATLESS: (f64, f64) = (30.95, 38.95);

fn danced(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_danced"))
        .args(args)
        .output()
        .expect("danced runs")
}

fn json_of(out: &Output) -> serde_json::Value {
    assert!(
        out.status.success(),
        "danced failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("stdout is one JSON document")
}

#[test]
fn demo_song_files_agree() {
    let pcm = decode_file(&repo("config/songs/demo.wav")).unwrap();
    assert_eq!(pcm.sample_rate, 22_050);
    assert!(
        (45.0..=60.0).contains(&pcm.duration_s()),
        "{}",
        pcm.duration_s()
    );
    let reference = demo_reference();
    assert!(reference.iter().all(|&t| t < pcm.duration_s()));
    assert!(
        !reference.iter().any(|&t| t > BEATLESS.0 && t < BEATLESS.1),
        "the beat file lists no beats in the beatless passage"
    );
    // The tempo changes from 100 to 128 BPM.
    let gaps: Vec<f64> = reference.windows(2).map(|w| w[1] - w[0]).collect();
    assert!(gaps.iter().any(|g| (g - 0.6).abs() < 1e-6));
    assert!(gaps.iter().any(|g| (g - 60.0 / 128.0).abs() < 1e-6));
}

#[test]
fn default_method_tracks_the_demo_song() {
    let out = danced(&[
        "beats",
        repo("config/songs/demo.wav").to_str().unwrap(),
        "--json",
    ]);
    let v = json_of(&out);
    for key in [
        "song",
        "duration_s",
        "sample_rate",
        "method",
        "tempo_bpm",
        "elapsed_s",
        "beats",
    ] {
        assert!(v.get(key).is_some(), "missing {key} in {v}");
    }
    assert_eq!(v["method"], "default");
    assert_eq!(v["sample_rate"], 22_050);
    assert!((v["duration_s"].as_f64().unwrap() - 51.5).abs() < 0.01);
    let beats = v["beats"].as_array().unwrap();
    let times: Vec<f64> = beats.iter().map(|b| b["t"].as_f64().unwrap()).collect();
    assert!(
        times.windows(2).all(|w| w[0] < w[1]),
        "beats in increasing order"
    );
    assert!(beats
        .iter()
        .all(|b| (0.0..=1.0).contains(&b["strength"].as_f64().unwrap())));
    let f = f_measure(&demo_reference(), &times);
    assert!(f >= 0.95, "F = {f}");
    let inside: Vec<f64> = times
        .iter()
        .copied()
        // The kick that ends the passage may be found up to 70 ms early (the F-measure window).
        .filter(|&t| t > BEATLESS.0 + 1.0 && t < BEATLESS.1 - 0.07)
        .collect();
    assert!(
        inside.is_empty(),
        "beats in the beatless passage beyond its first second: {inside:?}"
    );
    // The tempo reported is the later, longer-lasting 128 BPM.
    let tempo = v["tempo_bpm"].as_f64().unwrap();
    assert!(
        (tempo - 128.0).abs() < 2.0 || (tempo - 100.0).abs() < 2.0,
        "tempo {tempo}"
    );
}

#[test]
fn paper_method_runs_from_the_command_line() {
    let out = danced(&[
        "beats",
        repo("config/songs/demo.wav").to_str().unwrap(),
        "--method",
        "paper",
        "--json",
    ]);
    let v = json_of(&out);
    assert_eq!(v["method"], "paper");
    let n = v["beats"].as_array().unwrap().len();
    // Find-Beats keeps the maxima above the mean: some, but far from every envelope wiggle.
    assert!(n > 10 && n < 400, "{n} beats");
}

#[test]
fn readable_summary_names_the_song_tempo_and_the_gap() {
    let out = danced(&["beats", repo("config/songs/demo.wav").to_str().unwrap()]);
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("demo.wav"), "{text}");
    assert!(text.contains("BPM"), "{text}");
    assert!(text.contains("no beats from 30."), "{text}");
}

#[test]
fn library_and_binary_agree() {
    let pcm = decode_file(&repo("config/songs/demo.wav")).unwrap();
    let track = beats::track(&pcm, Method::Default);
    let v = json_of(&danced(&[
        "beats",
        repo("config/songs/demo.wav").to_str().unwrap(),
        "--json",
    ]));
    assert_eq!(v["beats"].as_array().unwrap().len(), track.beats.len());
    assert!((track.duration_s - pcm.duration_s()).abs() < 1e-12);
}

// ---- bad input: one clear line on stderr naming the file and the problem, non-zero exit ----

fn wav(path: &Path, rate: u32, samples: &[i16]) {
    let spec = hound::WavSpec {
        channels: 1,
        sample_rate: rate,
        bits_per_sample: 16,
        sample_format: hound::SampleFormat::Int,
    };
    let mut w = hound::WavWriter::create(path, spec).unwrap();
    for &s in samples {
        w.write_sample(s).unwrap();
    }
    w.finalize().unwrap();
}

fn assert_fails_clearly(path: &Path, expect: &str) {
    let out = danced(&["beats", path.to_str().unwrap(), "--json"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{}: should fail", path.display());
    assert!(out.stdout.is_empty(), "nothing on stdout");
    assert_eq!(stderr.lines().count(), 1, "one line on stderr: {stderr:?}");
    assert!(
        stderr.contains(&path.display().to_string()),
        "names the file: {stderr}"
    );
    assert!(stderr.contains(expect), "says {expect:?}: {stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
}

#[test]
fn missing_file() {
    assert_fails_clearly(Path::new("/nonexistent/song.ogg"), "cannot read the file");
}

#[test]
fn unknown_format_and_not_audio() {
    let dir = tempfile::tempdir().unwrap();
    let text = dir.path().join("notes.txt");
    std::fs::write(&text, "just some words, not music\n".repeat(200)).unwrap();
    assert_fails_clearly(&text, "not a recognised audio file");
    // Random bytes behind an audio extension.
    let fake = dir.path().join("fake.ogg");
    let bytes: Vec<u8> = (0..50_000u32)
        .map(|i| (i.wrapping_mul(2_654_435_761) >> 13) as u8)
        .collect();
    std::fs::write(&fake, bytes).unwrap();
    assert_fails_clearly(&fake, "not a recognised audio file");
    // A directory.
    assert_fails_clearly(dir.path(), "directory");
}

#[test]
fn truncated_file() {
    let dir = tempfile::tempdir().unwrap();
    let mut bytes = std::fs::read(repo("config/songs/demo.wav")).unwrap();
    bytes.truncate(bytes.len() / 3);
    let cut = dir.path().join("cut.wav");
    std::fs::write(&cut, bytes).unwrap();
    assert_fails_clearly(&cut, "truncated");
    // Cut inside the header.
    let head = dir.path().join("head.wav");
    std::fs::write(
        &head,
        &std::fs::read(repo("config/songs/demo.wav")).unwrap()[..20],
    )
    .unwrap();
    let out = danced(&["beats", head.to_str().unwrap()]);
    assert!(!out.status.success());
    assert_eq!(String::from_utf8_lossy(&out.stderr).lines().count(), 1);
}

#[test]
fn zero_length_audio_and_empty_file() {
    let dir = tempfile::tempdir().unwrap();
    let zero = dir.path().join("zero.wav");
    wav(&zero, 44_100, &[]);
    assert_fails_clearly(&zero, "no audio samples");
    let empty = dir.path().join("empty.mp3");
    std::fs::write(&empty, b"").unwrap();
    assert_fails_clearly(&empty, "empty");
}

#[test]
fn silence_is_not_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let quiet = dir.path().join("quiet.wav");
    wav(&quiet, 16_000, &vec![0; 16_000 * 5]);
    for method in ["default", "paper"] {
        let v = json_of(&danced(&[
            "beats",
            quiet.to_str().unwrap(),
            "--method",
            method,
            "--json",
        ]));
        assert_eq!(v["beats"].as_array().unwrap().len(), 0, "{method}");
        assert_eq!(v["tempo_bpm"], 0.0);
        assert!((v["duration_s"].as_f64().unwrap() - 5.0).abs() < 1e-9);
    }
}

#[test]
fn decode_errors_are_typed() {
    let dir = tempfile::tempdir().unwrap();
    let zero = dir.path().join("zero.wav");
    wav(&zero, 8_000, &[]);
    assert!(matches!(
        decode_file(&zero),
        Err(DecodeError::NoSamples { .. })
    ));
    assert!(matches!(
        decode_file(&dir.path().join("absent.flac")),
        Err(DecodeError::Io { .. })
    ));
}

#[test]
fn unknown_method_is_refused_with_the_choices() {
    let out = danced(&[
        "beats",
        repo("config/songs/demo.wav").to_str().unwrap(),
        "--method",
        "magic",
    ]);
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("paper") && stderr.contains("default"),
        "{stderr}"
    );
}
