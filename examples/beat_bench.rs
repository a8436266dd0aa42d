//! Beat-tracking benchmark: danced's tracker beside essentia's multifeature extractor and librosa's
//! `beat_track`, on every annotated song of the shared data and on the project's synthetic suite,
//! per song and per set, and the tracker's speed on one core.
//!
//! `cargo run --release --example beat_bench [-- OPTIONS]`
//!
//! - `--sets a,b,…` only these sets (default all): `tuned` (the four songs the first tracker was
//!   tuned on, both music004 renders and the demo), `fm-tune` / `fm-held` (the fixed halves of
//!   `freedoom-more`, see [`FM_TUNE`]), `synth-tune` / `synth-held` (the halves of
//!   `danced::songgen::suite`), `recordings` (librosa's recordings: no annotations, tempo only),
//!   and, only when named, `synth-dev` (the generator's songs after the suite: more of its
//!   changing grooves, a development set for tuning that nothing is reported on).
//! - `--only A,B` only the songs whose names contain one of these.
//! - `--no-peers` skip essentia and librosa; `--method paper|default`; `--tracker JSON` parameter
//!   overrides; `--repeat N` best-of-N timing (default 1); `--quiet` means only; `--no-process`
//!   skip timing the whole `danced beats` process.
//! - Environment: `DANCED_BEATS_DEBUG=1` prints, per song, the phase of our beats against the
//!   reference in eighths of a beat for each fifth of the song; `DANCED_BEATS_DUMP=DIR` writes our
//!   beat times to `DIR/SONG.txt`.
//!
//! The peers run through `tools/beat_peers.py` (cached by file hash under `target/beat_peers`);
//! when python or its modules are missing, their columns say why and are skipped. Every score is
//! `danced::beats::eval`: F (mir_eval), the dancer's F (half a fast tempo or double a slow one may
//! count, never the off-beat), CMLt and AMLt; and beside the dancer's F, `off`, the median signed
//! offset of the beats (ms, positive late) from the reference beats they match within ±70 ms at
//! the dancer's level ([`eval::median_offset`]), per song and, per set, the median of the songs'
//! with the number of songs beyond ±10 ms. The shared data folder is `../shared/data` (or
//! `DANCED_SHARED_DATA`).

use danced::audio::{decode_file, Pcm};
use danced::beats::{self, eval, Method};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The tuning half of `freedoom-more`, fixed before any tuning: the songs in sorted order, taken
/// alternately, a humanized render always in the same half as its plain render, two of the four
/// humanized bases in each half. The other nine are held out.
const FM_TUNE: [&str; 9] = [
    "D_COUNT2",
    "D_COUNT2_human14",
    "D_DDTBL3",
    "D_E1M7",
    "D_E1M7_human11",
    "D_E2M5",
    "D_E3M2",
    "D_EVIL",
    "D_STLKS2",
];
/// The held-out half of `freedoom-more`.
const FM_HELD: [&str; 9] = [
    "D_DOOM2",
    "D_DOOM2_human13",
    "D_E1M2",
    "D_E2M7",
    "D_E2M8",
    "D_E2M8_human12",
    "D_E3M7",
    "D_SHAWN3",
    "D_THEDA2",
];
/// Songs in the synthetic suite.
const SUITE_N: usize = 72;
/// Songs after the suite, from the same generator, that `synth-dev` renders: more of the grooves
/// that change on the way (from song 104 on, pushes through a cheap speaker among them,
/// `songgen::PUSH_SPEAKER_FROM`; from song 136 on, pushes from half-way to the end and an
/// off-beat middle third, `songgen::SECTION_FROM`; from song 152 on, half-time feels at 125–150 BPM
/// and reggae at 70–85, `songgen::LEVEL_FROM`; from song 184 on, a hemiola and 3+3+2 at 140–160,
/// `songgen::METER_FROM`), for tuning only (not part of the default run).
const DEV_N: usize = 128;

struct Song {
    set: &'static str,
    name: String,
    audio: PathBuf,
    reference: Option<Vec<f64>>,
}

const PEERS: [&str; 2] = ["essentia", "librosa"];

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let value = |flag: &str| {
        args.iter()
            .position(|a| a == flag)
            .and_then(|i| args.get(i + 1))
            .cloned()
    };
    let has = |flag: &str| args.iter().any(|a| a == flag);
    let repeat: usize = value("--repeat")
        .map(|s| s.parse())
        .transpose()?
        .unwrap_or(1);
    let method: Method = match value("--method").as_deref() {
        Some("paper") => Method::Paper,
        _ => Method::Default,
    };
    let tracker: beats::TrackerParams = merge(beats::TrackerParams::default(), value("--tracker"))?;
    let all_sets = [
        "tuned",
        "fm-tune",
        "fm-held",
        "synth-tune",
        "synth-held",
        "recordings",
        "synth-dev",
    ];
    let sets: Vec<String> = value("--sets")
        .map(|s| s.split(',').map(str::to_string).collect())
        .unwrap_or_else(|| {
            all_sets
                .iter()
                .filter(|s| **s != "synth-dev")
                .map(|s| s.to_string())
                .collect()
        });
    for s in &sets {
        anyhow::ensure!(
            all_sets.contains(&s.as_str()),
            "--sets: unknown set {s:?}, expected some of {all_sets:?}"
        );
    }
    let want = |s: &str| sets.iter().any(|x| x == s);
    let manifest = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let root = std::env::var_os("DANCED_SHARED_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| manifest.join("../shared/data"));
    let music = root.join("music");
    let mut songs: Vec<Song> = Vec::new();
    // The shared data's README: the upstream studio render of music004 "runs 64 ms early against
    // the MIDI times" its beat file was written from, so its reference is the file moved that much.
    let shift_of = |name: &str| {
        if name == "music004 official" {
            -0.064
        } else {
            0.0
        }
    };
    let annotated = |set, name: &str, audio: PathBuf, beats: PathBuf| -> anyhow::Result<Song> {
        let reference = if beats.exists() {
            let shift = shift_of(name);
            let r = beats::load_beats_file(&std::fs::read_to_string(&beats)?)?;
            Some(
                r.into_iter()
                    .map(|t| t + shift)
                    .filter(|&t| t >= 0.0)
                    .collect(),
            )
        } else {
            None
        };
        Ok(Song {
            set,
            name: name.to_string(),
            audio,
            reference,
        })
    };
    if want("tuned") {
        for (n, a, b) in [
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
        ] {
            songs.push(annotated("tuned", n, music.join(a), music.join(b))?);
        }
        songs.push(annotated(
            "tuned",
            "demo (project)",
            manifest.join("config/songs/demo.wav"),
            manifest.join("config/songs/demo.beats"),
        )?);
    }
    for (set, names) in [("fm-tune", &FM_TUNE), ("fm-held", &FM_HELD)] {
        if want(set) {
            for n in names.iter() {
                let dir = music.join("freedoom-more");
                songs.push(annotated(
                    set,
                    n,
                    dir.join(format!("{n}_FluidR3.ogg")),
                    dir.join(format!("{n}.beats")),
                )?);
            }
        }
    }
    if want("synth-tune") || want("synth-held") || want("synth-dev") {
        let dir = manifest.join("target/beat_bench/synth");
        std::fs::create_dir_all(&dir)?;
        for (i, s) in danced::songgen::suite(SUITE_N + DEV_N)
            .into_iter()
            .enumerate()
        {
            let set = if i >= SUITE_N {
                "synth-dev"
            } else if s.tune {
                "synth-tune"
            } else {
                "synth-held"
            };
            if !want(set) {
                continue;
            }
            let song = danced::songgen::render(s.seed, &s.style);
            let path = dir.join(format!("{}.wav", s.name));
            song.write_wav(&path)?;
            std::fs::write(path.with_extension("beats"), &song.beats_text)?;
            songs.push(Song {
                set,
                name: s.name.clone(),
                audio: path,
                reference: Some(song.times()),
            });
        }
    }
    if want("recordings") {
        let dir = music.join("librosa-data");
        if let Ok(rd) = std::fs::read_dir(&dir) {
            let mut v: Vec<PathBuf> = rd
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.extension().is_some_and(|x| x == "ogg"))
                .collect();
            v.sort();
            for p in v {
                let name: String = p
                    .file_stem()
                    .unwrap_or_default()
                    .to_string_lossy()
                    .chars()
                    .take(24)
                    .collect();
                songs.push(Song {
                    set: "recordings",
                    name,
                    audio: p,
                    reference: None,
                });
            }
        }
    }
    if let Some(only) = value("--only") {
        songs.retain(|s| only.split(',').any(|o| s.name.contains(o)));
    }
    songs.retain(|s| {
        let ok = s.audio.exists();
        if !ok {
            println!("{:<24} missing: {}", s.name, s.audio.display());
        }
        ok
    });

    // The peers, all files at once (cached).
    let peers = if has("--no-peers") {
        Err("skipped: --no-peers".to_string())
    } else {
        run_peers(&manifest, &songs)
    };
    match &peers {
        Ok((v, _)) => println!("peers: {v}"),
        Err(why) => println!("peers {why}"),
    }

    println!(
        "beat_bench: method {method}, one core; dF = dancer's F, off = median offset from the reference (ms, + late), F = mir_eval F, CMLt, AMLt; speed = seconds of audio per CPU second of analysis"
    );
    let hdr_peer = |p: &str| format!("| {:<26}", format!("{p} dF/off/F/CMLt/AMLt BPM"));
    let mut header = format!(
        "{:<10} {:<24} {:>6} {:>6} | {:<33}",
        "set", "song", "len s", "ref", "ours dF/off/F/CMLt/AMLt BPM"
    );
    for p in PEERS {
        header += &hdr_peer(p);
    }
    header += " | speed";
    if !has("--quiet") {
        println!("{header}");
    }
    let mut by_set: BTreeMap<&str, Vec<[Option<Scored>; 3]>> = BTreeMap::new();
    let mut audio_s = 0.0;
    let mut analysis_s = 0.0;
    let mut process_rows = Vec::new();
    for song in &songs {
        let (pcm, decode_s) = best_of(1, || decode_file(&song.audio).map_err(anyhow::Error::from))?;
        let len = pcm.duration_s();
        let reference = song.reference.clone().map(|mut r| {
            // music004's renders are its first 60 s; its annotations cover the whole piece.
            r.retain(|&t| t <= len);
            r
        });
        if std::env::var_os("DANCED_BEATS_DEBUG").is_some() {
            eprintln!("== {}", song.name);
        }
        let (track, a_s) = best_of(repeat, || Ok(run(&pcm, method, &tracker)))?;
        audio_s += len;
        analysis_s += a_s;
        let ours = track.times();
        if let Some(dir) = std::env::var_os("DANCED_BEATS_DUMP") {
            // Our beats, one time a line, for looking at by hand.
            let text: String = ours.iter().map(|t| format!("{t:.4}\n")).collect();
            std::fs::write(Path::new(&dir).join(format!("{}.txt", song.name)), text)?;
        }
        if let (Some(r), true) = (&reference, std::env::var_os("DANCED_BEATS_DEBUG").is_some()) {
            // Phase of each estimate against the reference beat before it, in eighths of a beat,
            // per fifth of the song.
            for part in 0..5 {
                let mut h = [0usize; 8];
                for &e in ours.iter().filter(|&&e| {
                    let f = e / len;
                    f >= part as f64 / 5.0 && f < (part + 1) as f64 / 5.0
                }) {
                    if let Some(i) = r.iter().rposition(|&x| x <= e) {
                        if i + 1 < r.len() {
                            let ph = (e - r[i]) / (r[i + 1] - r[i]);
                            h[((ph * 8.0 + 0.5) as usize) % 8] += 1;
                        }
                    }
                }
                eprintln!("  phase part {part}: {h:?}");
            }
        }
        let mut cells = vec![cell(reference.as_deref(), Some(&ours), track.tempo_bpm, 33)];
        let mut row: [Option<Scored>; 3] = [None, None, None];
        row[0] = reference.as_ref().map(|r| scored(r, &ours));
        for (pi, p) in PEERS.iter().enumerate() {
            let got = peers.as_ref().ok().and_then(|(_, m)| {
                m.get(&song.audio.display().to_string())
                    .and_then(|f| f.get(*p))
                    .cloned()
            });
            let beats: Option<Vec<f64>> = got.as_ref().and_then(|g| {
                g.get("beats")
                    .and_then(|b| b.as_array())
                    .map(|a| a.iter().filter_map(|x| x.as_f64()).collect())
            });
            let bpm = got
                .as_ref()
                .and_then(|g| g.get("bpm").and_then(|b| b.as_f64()))
                .unwrap_or(0.0);
            row[pi + 1] = match (&reference, &beats) {
                (Some(r), Some(b)) => Some(scored(r, b)),
                _ => None,
            };
            cells.push(cell(reference.as_deref(), beats.as_deref(), bpm, 26));
        }
        if !has("--quiet") {
            println!(
                "{:<10} {:<24} {:>6.1} {:>6} | {} | {:>6.0}x",
                song.set,
                song.name,
                len,
                reference
                    .as_ref()
                    .map_or("-".to_string(), |r| format!("{:.1}", eval::tempo_bpm(r))),
                cells.join(" | "),
                len / a_s
            );
        }
        if reference.is_some() {
            by_set.entry(song.set).or_default().push(row);
        }
        process_rows.push((song.name.clone(), song.audio.clone(), decode_s));
    }
    println!("\nmeans per set (n songs; dF = dancer's F; min = the lowest dancer's F of the set; off = the median of the songs' median offsets, ms, and how many songs are beyond ±10 ms):");
    println!(
        "{:<11} {:>3} | {:<46} | {:<46} | {:<46}",
        "set", "n", "ours dF / F / CMLt / AMLt  min  off (>10)", "essentia", "librosa"
    );
    for set in all_sets {
        let Some(rows) = by_set.get(set) else {
            continue;
        };
        let mut line = format!("{:<11} {:>3}", set, rows.len());
        for k in 0..3 {
            let v: Vec<eval::Scores> = rows.iter().filter_map(|r| r[k].map(|s| s.0)).collect();
            if v.len() < rows.len() {
                line += &format!(" | {:<46}", "-");
                continue;
            }
            let offs: Vec<f64> = rows.iter().filter_map(|r| r[k].and_then(|s| s.1)).collect();
            let beyond = offs.iter().filter(|o| o.abs() > 0.010).count();
            let n = v.len() as f64;
            let m = |f: fn(&eval::Scores) -> f64| v.iter().map(f).sum::<f64>() / n;
            let min = v.iter().map(|s| s.dancer_f).fold(1.0, f64::min);
            let off = eval::median(offs).map_or("-".to_string(), |o| format!("{:+.1}", 1e3 * o));
            line += &format!(
                " | {:.3} / {:.3} / {:.3} / {:.3}  {:.2}  {off:>5} ({beyond:>2})",
                m(|s| s.dancer_f),
                m(|s| s.f),
                m(|s| s.continuity.cml_t),
                m(|s| s.continuity.aml_t),
                min
            );
        }
        println!("{line}");
    }
    println!(
        "\nanalysis speed, all songs: {:.1} s of audio in {:.3} CPU s = {:.0}x real time (best of {repeat})",
        audio_s,
        analysis_s,
        audio_s / analysis_s.max(1e-9)
    );
    if has("--no-process") {
        return Ok(());
    }
    // The whole `danced beats` process against decoding alone.
    let bin = manifest.join("target/release/danced");
    if !bin.exists() {
        println!("(build the binary with `cargo build --release` to time the whole `danced beats` process)");
        return Ok(());
    }
    println!(
        "\nwhole process `danced beats SONG --json` (CPU time) against decoding alone, best of 3:"
    );
    let mut ratios = Vec::new();
    for (name, audio, _) in process_rows.iter().take(8) {
        let (_, d_s) = best_of(3, || decode_file(audio).map_err(anyhow::Error::from))?;
        let (_, p_s) = best_of(3, || {
            let out = std::process::Command::new(&bin)
                .arg("beats")
                .arg(audio)
                .arg("--json")
                .output()?;
            anyhow::ensure!(
                out.status.success(),
                "danced beats failed on {}",
                audio.display()
            );
            Ok(())
        })?;
        ratios.push(p_s / d_s);
        println!(
            "{name:<24} decode {d_s:>7.3} s, process {p_s:>7.3} s, ratio {:.2}",
            p_s / d_s
        );
    }
    if !ratios.is_empty() {
        println!(
            "mean ratio {:.2}",
            ratios.iter().sum::<f64>() / ratios.len() as f64
        );
    }
    Ok(())
}

fn run(pcm: &Pcm, method: Method, tracker: &beats::TrackerParams) -> beats::BeatTrack {
    match method {
        Method::Paper => beats::paper::find_beats(pcm, &Default::default()),
        Method::Default => beats::tracker::track(pcm, tracker),
    }
}

/// A song's scores and the median offset of its beats (seconds, when any beat matches).
type Scored = (eval::Scores, Option<f64>);

fn scored(reference: &[f64], est: &[f64]) -> Scored {
    (
        eval::scores(reference, est),
        eval::median_offset(reference, est),
    )
}

/// `dF off F CMLt AMLt BPM` of `est` against `reference` (off in ms), or the tempo alone.
fn cell(reference: Option<&[f64]>, est: Option<&[f64]>, bpm: f64, width: usize) -> String {
    let s = match (reference, est) {
        (_, None) => "-".to_string(),
        (Some(r), Some(e)) => {
            let (s, off) = scored(r, e);
            let off = off.map_or("-".to_string(), |o| format!("{:+.0}", 1e3 * o));
            format!(
                "{:.2} {off:>3} {:.2} {:.2} {:.2} {:>5.1}",
                s.dancer_f, s.f, s.continuity.cml_t, s.continuity.aml_t, bpm
            )
        }
        (None, Some(_)) => format!("{bpm:>5.1} BPM"),
    };
    format!("{s:<width$}")
}

type PeerMap = serde_json::Map<String, serde_json::Value>;

/// Runs `tools/beat_peers.py` on every song; the versions line and the per-file results.
fn run_peers(manifest: &Path, songs: &[Song]) -> Result<(String, PeerMap), String> {
    let script = manifest.join("tools/beat_peers.py");
    let check = std::process::Command::new("python3")
        .arg(&script)
        .arg("--check")
        .output()
        .map_err(|e| format!("skipped: cannot run python3 ({e})"))?;
    let msg = String::from_utf8_lossy(&check.stdout).trim().to_string();
    if !check.status.success() {
        return Err(format!("skipped: {msg}"));
    }
    let t0 = Instant::now();
    let out = std::process::Command::new("python3")
        .arg(&script)
        .arg("--cache")
        .arg(manifest.join("target/beat_peers"))
        .args(songs.iter().map(|s| &s.audio))
        .stderr(std::process::Stdio::null())
        .output()
        .map_err(|e| format!("skipped: {e}"))?;
    if !out.status.success() {
        return Err("skipped: tools/beat_peers.py failed".into());
    }
    let v: serde_json::Value = serde_json::from_slice(&out.stdout)
        .map_err(|e| format!("skipped: tools/beat_peers.py printed no JSON ({e})"))?;
    eprintln!("(peers took {:.1} s wall)", t0.elapsed().as_secs_f64());
    let files = v
        .get("files")
        .and_then(|f| f.as_object())
        .cloned()
        .unwrap_or_default();
    Ok((msg, files))
}

/// Runs `f` `n` times; returns its value and the least CPU time one run took (this process and its
/// children, seconds). CPU time rather than wall time, because the machine is shared.
fn best_of<T>(n: usize, mut f: impl FnMut() -> anyhow::Result<T>) -> anyhow::Result<(T, f64)> {
    let mut best = f64::INFINITY;
    let mut out = None;
    for _ in 0..n.max(1) {
        let c0 = cpu_s();
        let v = f()?;
        best = best.min(cpu_s() - c0);
        out = Some(v);
    }
    Ok((out.expect("ran at least once"), best.max(1e-9)))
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
