//! Beat-tracking benchmark: F-measure (mir_eval semantics) of both methods on every annotated song
//! of the shared data, and speed in seconds of audio per second, for the analysis alone and for
//! decode plus analysis, on one core.
//!
//! `cargo run --release --example beat_bench [-- --repeat N] [-- --song PATH.ogg PATH.beats]`
//! The shared data folder is `../shared/data` (or `DANCED_SHARED_DATA`); the demo song
//! `config/songs/demo.wav` is benchmarked too.

use danced::audio::decode_file;
use danced::beats::{self, eval::f_measure, Method};
use std::path::PathBuf;
use std::time::Instant;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let repeat: usize = args
        .iter()
        .position(|a| a == "--repeat")
        .and_then(|i| args.get(i + 1))
        .map(|s| s.parse())
        .transpose()?
        .unwrap_or(3);
    // Parameter overrides for tuning, as JSON: --paper '{"lp1_cutoff_hz": 120}' --tracker '{...}'.
    let json_arg = |flag: &str| args.iter().position(|a| a == flag).and_then(|i| args.get(i + 1)).cloned();
    let paper: beats::PaperParams = merge(beats::PaperParams::default(), json_arg("--paper"))?;
    let tracker: beats::TrackerParams = merge(beats::TrackerParams::default(), json_arg("--tracker"))?;
    let root = std::env::var_os("DANCED_SHARED_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data"));
    let music = root.join("music");
    let mut songs: Vec<(String, PathBuf, PathBuf)> = vec![
        ("D_DDTBL2", "freedoom/D_DDTBL2_FluidR3.ogg", "freedoom/D_DDTBL2.beats"),
        ("D_MESSAG", "freedoom/D_MESSAG_FluidR3.ogg", "freedoom/D_MESSAG.beats"),
        ("D_RUNNIN", "freedoom/D_RUNNIN_FluidR3.ogg", "freedoom/D_RUNNIN.beats"),
        ("music004 FluidR3", "planetblupi/music004_FluidR3_first60s.ogg", "planetblupi/music004.beats"),
        ("music004 official", "planetblupi/music004_official_first60s.ogg", "planetblupi/music004.beats"),
    ]
    .into_iter()
    .map(|(n, a, b)| (n.to_string(), music.join(a), music.join(b)))
    .collect();
    let demo = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("config/songs");
    songs.push(("demo (project)".into(), demo.join("demo.wav"), demo.join("demo.beats")));
    if let Some(i) = args.iter().position(|a| a == "--song") {
        songs = vec![(args[i + 1].clone(), PathBuf::from(&args[i + 1]), PathBuf::from(&args[i + 2]))];
    }

    println!("beat_bench: one core, best of {repeat} runs; speed = seconds of audio per second");
    println!(
        "{:<18} {:>7} {:>9} | {:>6} {:>11} {:>9} {:>9} | {:>6} {:>11} {:>9} {:>9} {:>7} | {:>8}",
        "song", "len s", "decode x", "paper F", "offset/hits", "analysis", "+decode", "dflt F", "offset/hits", "analysis", "+decode", "BPM", "ref BPM"
    );
    for (name, audio, beats_path) in &songs {
        if !audio.exists() {
            println!("{name:<18} missing: {}", audio.display());
            continue;
        }
        let mut reference = beats::load_beats_file(&std::fs::read_to_string(beats_path)?)?;
        let (pcm, decode_s) = best_of(repeat, || decode_file(audio).map_err(anyhow::Error::from))?;
        let len = pcm.duration_s();
        // music004's renders are its first 60 s; its annotations cover the whole piece.
        reference.retain(|&t| t <= len);
        let mut cells = Vec::new();
        let mut tempo = 0.0;
        for method in [Method::Paper, Method::Default] {
            let (track, analysis_s) = best_of(repeat, || {
                Ok(match method {
                    Method::Paper => beats::paper::find_beats(&pcm, &paper),
                    Method::Default => beats::tracker::track(&pcm, &tracker),
                })
            })?;
            let (offset, n) = mean_offset(&reference, &track.times());
            let f = f_measure(&reference, &track.times());
            if method == Method::Default {
                tempo = track.tempo_bpm;
            }
            cells.push(format!(
                "{:>6.3} {:>+6.0}ms/{:<4} {:>8.0}x {:>8.0}x",
                f,
                offset * 1000.0,
                n,
                len / analysis_s,
                len / (analysis_s + decode_s)
            ));
        }
        println!(
            "{:<18} {:>7.1} {:>8.0}x | {} | {} {:>7.1} | {:>8.1}",
            name,
            len,
            len / decode_s,
            cells[0],
            cells[1],
            tempo,
            ref_tempo(&reference)
        );
    }
    Ok(())
}

fn best_of<T>(n: usize, mut f: impl FnMut() -> anyhow::Result<T>) -> anyhow::Result<(T, f64)> {
    let mut best = f64::INFINITY;
    let mut out = None;
    for _ in 0..n.max(1) {
        let t0 = Instant::now();
        let v = f()?;
        best = best.min(t0.elapsed().as_secs_f64());
        out = Some(v);
    }
    Ok((out.expect("ran at least once"), best))
}

/// `base` with the fields present in the JSON object `over` replaced.
fn merge<T: serde::Serialize + serde::de::DeserializeOwned>(base: T, over: Option<String>) -> anyhow::Result<T> {
    let Some(over) = over else { return Ok(base) };
    let mut v = serde_json::to_value(base)?;
    let o: serde_json::Value = serde_json::from_str(&over)?;
    for (k, x) in o.as_object().ok_or_else(|| anyhow::anyhow!("expected a JSON object: {over}"))? {
        anyhow::ensure!(v.get(k).is_some(), "unknown parameter {k}");
        v[k] = x.clone();
    }
    Ok(serde_json::from_value(v)?)
}

/// Mean signed error (estimate minus reference, seconds) of the estimates within 70 ms of a
/// reference beat after 5 s, and how many there are.
fn mean_offset(reference: &[f64], estimated: &[f64]) -> (f64, usize) {
    let d: Vec<f64> = estimated
        .iter()
        .filter(|&&e| e >= 5.0)
        .filter_map(|&e| reference.iter().map(|&r| e - r).min_by(|a, b| a.abs().total_cmp(&b.abs())))
        .filter(|d| d.abs() <= 0.07)
        .collect();
    (if d.is_empty() { 0.0 } else { d.iter().sum::<f64>() / d.len() as f64 }, d.len())
}

fn ref_tempo(reference: &[f64]) -> f64 {
    let beats: Vec<beats::Beat> = reference.iter().map(|&t| beats::Beat { t, strength: 1.0 }).collect();
    beats::tempo_of(&beats)
}

