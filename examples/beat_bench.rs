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
    let json_arg = |flag: &str| {
        args.iter()
            .position(|a| a == flag)
            .and_then(|i| args.get(i + 1))
            .cloned()
    };
    let paper: beats::PaperParams = merge(beats::PaperParams::default(), json_arg("--paper"))?;
    let tracker: beats::TrackerParams =
        merge(beats::TrackerParams::default(), json_arg("--tracker"))?;
    let root = std::env::var_os("DANCED_SHARED_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data"));
    let music = root.join("music");
    let mut songs: Vec<(String, PathBuf, PathBuf)> = vec![
        (
            "D_DDTBL2",
            "freedoom/D_DDTBL2_FluidR3.ogg",
            "freedoom/D_DDTBL2.beats",
        ),
        (
            "D_MESSAG",
            "freedoom/D_MESSAG_FluidR3.ogg",
            "freedoom/D_MESSAG.beats",
        ),
        (
            "D_RUNNIN",
            "freedoom/D_RUNNIN_FluidR3.ogg",
            "freedoom/D_RUNNIN.beats",
        ),
        (
            "music004 FluidR3",
            "planetblupi/music004_FluidR3_first60s.ogg",
            "planetblupi/music004.beats",
        ),
        (
            "music004 official",
            "planetblupi/music004_official_first60s.ogg",
            "planetblupi/music004.beats",
        ),
    ]
    .into_iter()
    .map(|(n, a, b)| (n.to_string(), music.join(a), music.join(b)))
    .collect();
    let demo = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("config/songs");
    songs.push((
        "demo (project)".into(),
        demo.join("demo.wav"),
        demo.join("demo.beats"),
    ));
    if let Some(i) = args.iter().position(|a| a == "--song") {
        songs = vec![(
            args[i + 1].clone(),
            PathBuf::from(&args[i + 1]),
            PathBuf::from(&args[i + 2]),
        )];
    }

    let mut process_rows = Vec::new();
    println!(
        "beat_bench: one core, best of {repeat} runs; speed = seconds of audio per CPU second"
    );
    println!(
        "{:<18} {:>7} {:>9} | {:>6} {:>11} {:>9} {:>9} | {:>6} {:>11} {:>9} {:>9} {:>7} | {:>8}",
        "song",
        "len s",
        "decode x",
        "paper F",
        "offset/hits",
        "analysis",
        "+decode",
        "dflt F",
        "offset/hits",
        "analysis",
        "+decode",
        "BPM",
        "ref BPM"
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
        process_rows.push((name.clone(), audio.clone(), decode_s));
    }
    // The whole `danced beats` process against decoding alone.
    let bin = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("target/release/danced");
    if !bin.exists() {
        println!("\n(build the binary with `cargo build --release` to time the whole `danced beats` process)");
        return Ok(());
    }
    println!("\nwhole process `danced beats SONG --json` (default method, CPU time) against decoding alone, best of {repeat}:");
    for (name, audio, decode_s) in process_rows {
        let (_, process_s) = best_of(repeat, || {
            let out = std::process::Command::new(&bin)
                .arg("beats")
                .arg(&audio)
                .arg("--json")
                .output()?;
            anyhow::ensure!(
                out.status.success(),
                "danced beats failed on {}",
                audio.display()
            );
            Ok(())
        })?;
        println!(
            "{name:<18} decode {:>7.3} s, process {:>7.3} s, ratio {:.2}",
            decode_s,
            process_s,
            process_s / decode_s
        );
    }
    Ok(())
}

/// Runs `f` `n` times; returns its value and the least CPU time (this process and its children,
/// seconds) one run took. CPU time rather than wall time, because the machine is shared: on a loaded
/// machine the wall time of a run mostly measures the other jobs. Best wall times go to stderr.
fn best_of<T>(n: usize, mut f: impl FnMut() -> anyhow::Result<T>) -> anyhow::Result<(T, f64)> {
    let mut best = f64::INFINITY;
    let mut best_wall = f64::INFINITY;
    let mut out = None;
    for _ in 0..n.max(1) {
        let (c0, t0) = (cpu_s(), Instant::now());
        let v = f()?;
        best = best.min(cpu_s() - c0);
        best_wall = best_wall.min(t0.elapsed().as_secs_f64());
        out = Some(v);
    }
    eprintln!("  (best wall {best_wall:.4} s, best cpu {best:.4} s)");
    Ok((out.expect("ran at least once"), best))
}

/// CPU time used so far by this process and its waited-for children, seconds.
fn cpu_s() -> f64 {
    let tv = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    let mut total = 0.0;
    for who in [libc::RUSAGE_SELF, libc::RUSAGE_CHILDREN] {
        // SAFETY: getrusage writes into the zeroed struct we own.
        let mut ru: libc::rusage = unsafe { std::mem::zeroed() };
        if unsafe { libc::getrusage(who, &mut ru) } == 0 {
            total += tv(ru.ru_utime) + tv(ru.ru_stime);
        }
    }
    total
}

/// `base` with the fields present in the JSON object `over` replaced.
fn merge<T: serde::Serialize + serde::de::DeserializeOwned>(
    base: T,
    over: Option<String>,
) -> anyhow::Result<T> {
    let Some(over) = over else { return Ok(base) };
    let mut v = serde_json::to_value(base)?;
    let o: serde_json::Value = serde_json::from_str(&over)?;
    for (k, x) in o
        .as_object()
        .ok_or_else(|| anyhow::anyhow!("expected a JSON object: {over}"))?
    {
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
        .filter_map(|&e| {
            reference
                .iter()
                .map(|&r| e - r)
                .min_by(|a, b| a.abs().total_cmp(&b.abs()))
        })
        .filter(|d| d.abs() <= 0.07)
        .collect();
    (
        if d.is_empty() {
            0.0
        } else {
            d.iter().sum::<f64>() / d.len() as f64
        },
        d.len(),
    )
}

fn ref_tempo(reference: &[f64]) -> f64 {
    let beats: Vec<beats::Beat> = reference
        .iter()
        .map(|&t| beats::Beat { t, strength: 1.0 })
        .collect();
    beats::tempo_of(&beats)
}
