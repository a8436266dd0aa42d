//! The whole `danced beats SONG --json` process against decoding the song alone, per song, in CPU
//! time and in wall time.
//!
//! `cargo build --release && cargo run --release --example process_bench [-- OPTIONS]`
//!
//! - `--repeat N` runs of each (default 5); the best run of each counts, and the spread of the
//!   ratios of the runs taken in pairs is printed beside it.
//! - `--only A,B` only the songs whose paths contain one of these.
//! - `--bin PATH` the `danced` binary (default `target/release/danced`).
//!
//! The songs are every audio file (OGG, WAV, FLAC, MP3) under `../shared/data/music/` (or
//! `$DANCED_SHARED_DATA/music`), and the project's demo song. Decoding alone is a process too: this
//! benchmark run again as a child with `--decode SONG`, which decodes the song with
//! `danced::audio::decode_file` (its mono PCM in memory, what every command starts from) and exits;
//! the decode's CPU time inside this process (warm, as earlier measurements took it) is printed
//! beside it. The whole process is the `danced` binary as a child, from its start to its exit, its
//! JSON read and thrown away. CPU time is user plus system time of the child, all its threads; wall
//! time is what a user waits. Each repeat runs the decodes and then the process, so they see the
//! same load; the machine's load average is printed before and after.

use std::path::{Path, PathBuf};
use std::time::Instant;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if let [flag, song] = &args[..] {
        if flag == "--decode" {
            danced::audio::decode_file(Path::new(song))?;
            return Ok(());
        }
    }
    let me = std::env::current_exe()?;
    let value = |flag: &str| {
        args.iter()
            .position(|a| a == flag)
            .and_then(|i| args.get(i + 1))
            .cloned()
    };
    let repeat: usize = value("--repeat")
        .map(|s| s.parse())
        .transpose()?
        .unwrap_or(5)
        .max(1);
    let manifest = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let bin = value("--bin")
        .map(PathBuf::from)
        .unwrap_or_else(|| manifest.join("target/release/danced"));
    anyhow::ensure!(
        bin.exists(),
        "{}: no such binary; build it first with `cargo build --release`",
        bin.display()
    );
    let root = std::env::var_os("DANCED_SHARED_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| manifest.join("../shared/data"));
    let music = root.join("music");
    let mut songs = Vec::new();
    if music.is_dir() {
        audio_files(&music, &mut songs)?;
        songs.sort();
    } else {
        println!(
            "{}: not there, so only the project's own demo song is timed",
            music.display()
        );
    }
    songs.push(manifest.join("config/songs/demo.wav"));
    if let Some(only) = value("--only") {
        songs.retain(|s| only.split(',').any(|o| s.display().to_string().contains(o)));
    }

    println!(
        "process_bench: `{} beats SONG --json` against decoding alone (danced::audio::decode_file), best of {repeat}",
        bin.display()
    );
    println!("load average before: {}", load_average());
    println!(
        "{:<40} {:>6} | {:>7} {:>8} {:>7} | {:>7} {:>8} | {:>16} | {:>16}",
        "song",
        "len s",
        "dec cpu",
        "dec wall",
        "in-proc",
        "all cpu",
        "all wall",
        "cpu ratio",
        "wall ratio"
    );
    let mut cpu_ratios = Vec::new();
    let mut wall_ratios = Vec::new();
    for song in &songs {
        let name = song
            .strip_prefix(&music)
            .or_else(|_| song.strip_prefix(&manifest))
            .unwrap_or(song)
            .display()
            .to_string();
        let mut runs: Vec<[f64; 5]> = Vec::with_capacity(repeat);
        let mut len_s = 0.0;
        for _ in 0..repeat {
            let c0 = cpu_s(Who::Me);
            let pcm = danced::audio::decode_file(song)?;
            let in_process = cpu_s(Who::Me) - c0;
            len_s = pcm.duration_s();
            drop(pcm);
            let (dec_cpu, dec_wall) =
                timed_child(std::process::Command::new(&me).arg("--decode").arg(song))?;
            let (all_cpu, all_wall) = timed_child(
                std::process::Command::new(&bin)
                    .arg("beats")
                    .arg(song)
                    .arg("--json"),
            )?;
            runs.push([dec_cpu, dec_wall, all_cpu, all_wall, in_process]);
        }
        let best = |i: usize| runs.iter().map(|r| r[i]).fold(f64::INFINITY, f64::min);
        let spread = |num: usize, den: usize| {
            let v: Vec<f64> = runs.iter().map(|r| r[num] / r[den].max(1e-9)).collect();
            (
                v.iter().copied().fold(f64::INFINITY, f64::min),
                v.iter().copied().fold(0.0, f64::max),
            )
        };
        let cpu_ratio = best(2) / best(0).max(1e-9);
        let wall_ratio = best(3) / best(1).max(1e-9);
        let (c_lo, c_hi) = spread(2, 0);
        let (w_lo, w_hi) = spread(3, 1);
        println!(
            "{:<40} {:>6.1} | {:>7.3} {:>8.3} {:>7.3} | {:>7.3} {:>8.3} | {:>4.2} ({:.2}-{:.2}) | {:>4.2} ({:.2}-{:.2})",
            truncate(&name, 40),
            len_s,
            best(0),
            best(1),
            best(4),
            best(2),
            best(3),
            cpu_ratio,
            c_lo,
            c_hi,
            wall_ratio,
            w_lo,
            w_hi
        );
        cpu_ratios.push(cpu_ratio);
        wall_ratios.push(wall_ratio);
    }
    println!("load average after: {}", load_average());
    for (what, v) in [("cpu", &cpu_ratios), ("wall", &wall_ratios)] {
        if v.is_empty() {
            continue;
        }
        let mean = v.iter().sum::<f64>() / v.len() as f64;
        let max = v.iter().copied().fold(0.0, f64::max);
        let min = v.iter().copied().fold(f64::INFINITY, f64::min);
        let within = v.iter().filter(|&&r| r <= 1.5).count();
        println!(
            "{what} ratio over {} songs: mean {mean:.2}, min {min:.2}, max {max:.2}; {within} of {} at most 1.5",
            v.len(),
            v.len()
        );
    }
    Ok(())
}

/// Runs `cmd` to its end, its output read and thrown away; its CPU time (user plus system, all its
/// threads) and wall time, seconds.
fn timed_child(cmd: &mut std::process::Command) -> anyhow::Result<(f64, f64)> {
    let (c0, w0) = (cpu_s(Who::Children), Instant::now());
    let out = cmd.output()?;
    let times = (cpu_s(Who::Children) - c0, w0.elapsed().as_secs_f64());
    anyhow::ensure!(
        out.status.success(),
        "{cmd:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    Ok(times)
}

/// Every audio file under `dir`, recursively.
fn audio_files(dir: &Path, out: &mut Vec<PathBuf>) -> anyhow::Result<()> {
    for e in std::fs::read_dir(dir)? {
        let p = e?.path();
        if p.is_dir() {
            audio_files(&p, out)?;
        } else if p.extension().and_then(|x| x.to_str()).is_some_and(|x| {
            ["ogg", "wav", "flac", "mp3"].contains(&x.to_ascii_lowercase().as_str())
        }) {
            out.push(p);
        }
    }
    Ok(())
}

fn truncate(s: &str, n: usize) -> String {
    if s.chars().count() <= n {
        s.to_string()
    } else {
        let tail: String = s
            .chars()
            .rev()
            .take(n - 1)
            .collect::<Vec<_>>()
            .into_iter()
            .rev()
            .collect();
        format!("…{tail}")
    }
}

enum Who {
    Me,
    Children,
}

/// User plus system CPU time so far of this process, or of its waited-for children, seconds.
fn cpu_s(who: Who) -> f64 {
    let tv = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    let who = match who {
        Who::Me => libc::RUSAGE_SELF,
        Who::Children => libc::RUSAGE_CHILDREN,
    };
    // SAFETY: getrusage writes into the zeroed struct we own.
    let mut ru: libc::rusage = unsafe { std::mem::zeroed() };
    if unsafe { libc::getrusage(who, &mut ru) } == 0 {
        tv(ru.ru_utime) + tv(ru.ru_stime)
    } else {
        0.0
    }
}

/// The first three fields of `/proc/loadavg` (1, 5 and 15 minutes), or why not.
fn load_average() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .map(|s| s.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_else(|e| format!("unknown ({e})"))
}
