//! The audio clock against the monotonic clock: plays a song on the default (or named) output
//! device and samples the music position every 10 ms.
//!
//! `cargo run --release --example audio_clock_bench [-- --secs 30] [--device NAME] [--song PATH]`
//!
//! Prints the device, its rate and reported latency, how long after `start` the position began
//! to move, the rate of the position against monotonic time (parts per million off real time),
//! how smooth it is from one 10 ms reading to the next (what the tick loop sees when the music
//! is the clock), and the corrections it made when the device lost or gained time. Without a sound card, a PulseAudio null sink plays
//! in real time (`.ci/audio` starts one); ALSA's `null` device is refused (it is not a clock).

use danced::clock::MusicClock;
use danced::clock::{AudioClock, AudioOptions};
use std::time::{Duration, Instant};

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let arg = |name: &str| {
        args.iter()
            .position(|a| a == name)
            .and_then(|i| args.get(i + 1).cloned())
    };
    let secs: f64 = arg("--secs")
        .map(|s| s.parse())
        .transpose()?
        .unwrap_or(30.0);
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let song = arg("--song")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| root.join("config/songs/demo.wav"));
    let pcm = danced::audio::decode_file(&song)?;
    let opts = AudioOptions {
        device: arg("--device"),
        ..AudioOptions::default()
    };
    let mut clock = AudioClock::open(&pcm, &opts)?;
    println!(
        "device `{}` at {} Hz, reported output latency {:.1} ms; song {}",
        clock.device(),
        clock.sample_rate(),
        clock.latency_s() * 1e3,
        song.display()
    );

    // Half a second of pre-roll, then the song; a reading every 10 ms of monotonic time.
    let pre = -0.5;
    let n = (secs * 100.0) as usize;
    let mut samples: Vec<(f64, f64)> = Vec::with_capacity(n);
    let t0 = Instant::now();
    clock.start(pre);
    for k in 1..=n {
        let due = t0 + Duration::from_millis(10 * k as u64);
        std::thread::sleep(due.saturating_duration_since(Instant::now()));
        samples.push((t0.elapsed().as_secs_f64(), clock.now()));
    }
    if args.iter().any(|a| a == "--trace") {
        for &(w, p) in samples.iter().step_by(25) {
            println!(
                "  at {w:7.3} s: position {p:8.4} s, position − time {:+8.3} ms",
                (p - w) * 1e3
            );
        }
    }
    let moving = samples.iter().position(|&(_, p)| p > pre);
    let Some(first) = moving else {
        anyhow::bail!("the music position never moved in {secs} s: the device plays nothing");
    };
    println!(
        "the position began to move {:.1} ms after start",
        samples[first].0 * 1e3
    );
    // After a second to settle: the rate over the whole run, the smoothness from one reading to
    // the next (what consecutive ticks see), and the corrections — the offset of the music
    // against the monotonic clock changing by more than 2 ms within half a second, which is the
    // device losing or gaining time (an underrun of the sound server), followed by slewing.
    let settled: Vec<(f64, f64)> = samples[first..]
        .iter()
        .copied()
        .filter(|&(w, _)| w > samples[first].0 + 1.0)
        .collect();
    anyhow::ensure!(
        settled.len() > 100,
        "too short a run: use --secs 10 or more"
    );
    let (w0, p0) = settled[0];
    let (w1, p1) = settled[settled.len() - 1];
    let rate = (p1 - p0) / (w1 - w0);
    let mut step: Vec<f64> = settled
        .windows(2)
        .map(|w| ((w[1].1 - w[0].1) - (w[1].0 - w[0].0)).abs())
        .collect();
    step.sort_by(|a, b| a.total_cmp(b));
    let q = |v: &[f64], f: f64| v[((f * v.len() as f64) as usize).min(v.len() - 1)];
    let backwards = samples.windows(2).filter(|w| w[1].1 < w[0].1).count();
    let offsets: Vec<(f64, f64)> = settled
        .iter()
        .step_by(50)
        .map(|&(w, p)| (w, p - w))
        .collect();
    let corrections: Vec<(f64, f64)> = offsets
        .windows(2)
        .filter(|w| (w[1].1 - w[0].1).abs() > 0.002)
        .map(|w| (w[1].0, (w[1].1 - w[0].1) * 1e3))
        .collect();
    println!(
        "over {:.1} s: the music ran at {:.6} of monotonic time ({:+.0} ppm, corrections included); {} readings going backwards",
        w1 - w0,
        rate,
        (rate - 1.0) * 1e6,
        backwards
    );
    println!(
        "reading to reading (10 ms), music advance minus time advance: p50 {:.3} ms, p99 {:.3} ms, max {:.3} ms",
        q(&step, 0.5) * 1e3,
        q(&step, 0.99) * 1e3,
        step.last().copied().unwrap_or(0.0) * 1e3
    );
    let listed: Vec<String> = corrections
        .iter()
        .map(|(w, d)| format!("{d:+.1} ms at {w:.1} s"))
        .collect();
    println!(
        "corrections (the device's time against the monotonic clock moving > 2 ms in 0.5 s): {}{}",
        corrections.len(),
        if listed.is_empty() {
            String::new()
        } else {
            format!(": {}", listed.join(", "))
        }
    );
    Ok(())
}
