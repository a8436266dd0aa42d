//! How late each onset function of the default tracker peaks after the annotated beats of a song:
//! the mean of each function (over its standard deviation) at every lag from -60 to +60 ms around
//! the beats after the first 2 s, its peak and its centroid (over the positive part). On the
//! generator's songs, whose drums start at the annotated times to the sample, this is each
//! function's latency ([`danced::beats::tracker::OnsetLatency`]).
//!
//! `cargo run --release --example onset_latency -- SONG.wav SONG.beats`

use danced::audio::decode_file;
use danced::beats::{self, stream::FrontEnd, TrackerParams};

/// Prints the peak and centroid lag (ms) of `f` (frames at `rate`) around the beats `refs`.
fn profile(name: &str, f: &[f32], rate: f64, refs: &[f64]) {
    let n = f.len();
    if n < 2 {
        println!("{name:<8} (empty)");
        return;
    }
    let m = f.iter().map(|&x| x as f64).sum::<f64>() / n as f64;
    let sd = (f.iter().map(|&x| (x as f64 - m).powi(2)).sum::<f64>() / n as f64)
        .sqrt()
        .max(1e-12);
    let mut best = (f64::MIN, 0.0);
    let mut line = String::new();
    let (mut acc_w, mut acc_t) = (0.0, 0.0);
    for k in -60i32..=60 {
        let lag = k as f64 * 1e-3;
        let (mut s, mut c) = (0.0, 0usize);
        for &r in refs.iter().filter(|&&r| r > 2.0) {
            let x = (r + lag) * rate;
            let i = x.floor() as usize;
            let fr = x - i as f64;
            if i + 1 < n {
                s += ((1.0 - fr) * f[i] as f64 + fr * f[i + 1] as f64 - m) / sd;
                c += 1;
            }
        }
        let v = s / c.max(1) as f64;
        if v > best.0 {
            best = (v, lag);
        }
        if v > 0.0 {
            acc_w += v;
            acc_t += v * lag;
        }
        if k % 10 == 0 {
            line += &format!(" {v:+.2}");
        }
    }
    println!(
        "{name:<8} peak {:+6.1} ms  centroid {:+6.1} ms  | at -60..60 ms, every 10:{line}",
        best.1 * 1e3,
        acc_t / acc_w.max(1e-12) * 1e3
    );
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    anyhow::ensure!(
        args.len() == 2,
        "usage: onset_latency SONG BEATS (a song and its .beats file)"
    );
    let pcm = decode_file(std::path::Path::new(&args[0]))?;
    let refs = beats::load_beats_file(&std::fs::read_to_string(&args[1])?)?;
    let p = TrackerParams::default();
    let mut front = FrontEnd::new(pcm.sample_rate, &p);
    for piece in pcm.samples.chunks(1 << 16) {
        front.push(piece);
    }
    let f = front.finish();
    let on = &f.onsets;
    profile("all", &on.all, on.frame_rate, &refs);
    profile("low", &on.low, on.frame_rate, &refs);
    profile("kick", &on.kick, on.frame_rate, &refs);
    if let Some(fb) = &f.full_band {
        profile("complex", &fb.complex, fb.frame_rate, &refs);
        profile("flux", &fb.flux, fb.frame_rate, &refs);
        profile("energy", &fb.energy, fb.frame_rate, &refs);
        profile("hfc", &fb.hfc, fb.frame_rate, &refs);
    }
    Ok(())
}
