//! Renders the project's demo song with a small synthesizer (kick, snare, hi-hat, bass, a pad) and
//! writes it with its exact beat times:
//!
//! `cargo run --release --example make_demo_song [-- OUT_DIR]` → `OUT_DIR/demo.wav` (22.05 kHz mono
//! 16-bit) and `OUT_DIR/demo.beats` (`time<TAB>beat_in_bar`), `OUT_DIR` defaulting to `config/songs`.
//!
//! The song (51.5 s): 0.5 s lead-in; 8 bars at 100 BPM (kick on 1, 3 and the "and" of 3); 6 bars at
//! 128 BPM (four on the floor, open hats on the off-beats); 8 s of pad alone (no percussion, no
//! bass: no beats are listed there); 6 more bars at 128 BPM and a final hit. Rendering is seeded, so
//! the output is the same on every run.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::TAU;
use std::fmt::Write as _;
use std::path::PathBuf;

const SR: u32 = 22_050;

/// One section of the song.
struct Section {
    bpm: f64,
    bars: usize,
    /// Drums and bass play (false: the pad alone, and no beats).
    groove: bool,
    /// Four on the floor (true) or kick on 1, 3 and the "and" of 3 (false).
    four_on_floor: bool,
    /// Length in seconds when `groove` is false.
    free_s: f64,
}

/// Chord roots of the progression, one per bar (A minor, F, C, G), as MIDI notes.
const ROOTS: [u8; 4] = [45, 41, 48, 43];
/// Minor or major third over each root.
const THIRDS: [u8; 4] = [3, 4, 4, 4];

fn midi_hz(note: f64) -> f64 {
    440.0 * 2f64.powf((note - 69.0) / 12.0)
}

struct Mix {
    buf: Vec<f64>,
    rng: ChaCha8Rng,
}

impl Mix {
    fn add(&mut self, start_s: f64, sound: impl Iterator<Item = f64>) {
        let s0 = (start_s * SR as f64).round() as usize;
        for (i, v) in sound.enumerate() {
            if let Some(x) = self.buf.get_mut(s0 + i) {
                *x += v;
            }
        }
    }

    fn noise(&mut self, n: usize) -> Vec<f64> {
        (0..n).map(|_| self.rng.gen_range(-1.0..1.0)).collect()
    }

    fn kick(&mut self, t0: f64, gain: f64) {
        let n = (0.4 * SR as f64) as usize;
        let click = self.noise(110);
        let mut phase = 0.0;
        let sound = (0..n).map(move |i| {
            let t = i as f64 / SR as f64;
            let f = 48.0 + 110.0 * (-t / 0.03).exp();
            phase += TAU * f / SR as f64;
            let body = phase.sin() * (-t / 0.22).exp();
            let c = click.get(i).map_or(0.0, |c| c * 0.3 * (-t / 0.002).exp());
            gain * (0.9 * body + c)
        });
        self.add(t0, sound);
    }

    fn snare(&mut self, t0: f64, gain: f64) {
        let n = (0.3 * SR as f64) as usize;
        let noise = self.noise(n);
        let mut prev = 0.0;
        let sound = (0..n).map(move |i| {
            let t = i as f64 / SR as f64;
            // First difference: noise tilted towards the highs, the snare wires.
            let hp = noise[i] - prev;
            prev = noise[i];
            let tone = (TAU * 185.0 * t).sin() * (-t / 0.06).exp();
            gain * (0.45 * hp * (-t / 0.1).exp() + 0.5 * tone)
        });
        self.add(t0, sound);
    }

    fn hat(&mut self, t0: f64, open: bool, gain: f64) {
        let decay = if open { 0.12 } else { 0.025 };
        let n = ((decay * 5.0) * SR as f64) as usize;
        let noise = self.noise(n + 2);
        let sound = (0..n).map(move |i| {
            let t = i as f64 / SR as f64;
            // Second difference: only the top octaves.
            let hp = noise[i + 2] - 2.0 * noise[i + 1] + noise[i];
            gain * 0.12 * hp * (-t / decay).exp()
        });
        self.add(t0, sound);
    }

    fn bass(&mut self, t0: f64, note: f64, len_s: f64, gain: f64) {
        let n = ((len_s + 0.05) * SR as f64) as usize;
        let f = midi_hz(note);
        let mut lp = 0.0;
        let sound = (0..n).map(move |i| {
            let t = i as f64 / SR as f64;
            let saw = 2.0 * ((f * t) % 1.0) - 1.0;
            lp += 0.08 * (saw - lp);
            let env = (t / 0.005).min(1.0)
                * (0.4 + 0.6 * (-t / 0.15).exp())
                * if t > len_s {
                    (-(t - len_s) / 0.01).exp()
                } else {
                    1.0
                };
            gain * lp * env
        });
        self.add(t0, sound);
    }

    fn pad(&mut self, t0: f64, notes: &[f64], len_s: f64, attack_s: f64, gain: f64) {
        let n = ((len_s + 0.6) * SR as f64) as usize;
        let freqs: Vec<f64> = notes
            .iter()
            .flat_map(|&m| [midi_hz(m) * 0.997, midi_hz(m) * 1.003])
            .collect();
        let mut lp = 0.0;
        let sound = (0..n).map(move |i| {
            let t = i as f64 / SR as f64;
            let raw: f64 = freqs
                .iter()
                .map(|f| 2.0 * ((f * t + 0.37 * f) % 1.0) - 1.0)
                .sum::<f64>()
                / freqs.len() as f64;
            lp += 0.05 * (raw - lp);
            let attack = (t / attack_s).min(1.0);
            let release = if t > len_s {
                (-(t - len_s) / 0.15).exp()
            } else {
                1.0
            };
            gain * lp * attack * attack * release
        });
        self.add(t0, sound);
    }
}

fn main() -> anyhow::Result<()> {
    let out_dir = std::env::args()
        .nth(1)
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("config/songs"));
    std::fs::create_dir_all(&out_dir)?;
    let sections = [
        Section {
            bpm: 100.0,
            bars: 8,
            groove: true,
            four_on_floor: false,
            free_s: 0.0,
        },
        Section {
            bpm: 128.0,
            bars: 6,
            groove: true,
            four_on_floor: true,
            free_s: 0.0,
        },
        Section {
            bpm: 0.0,
            bars: 0,
            groove: false,
            four_on_floor: false,
            free_s: 8.0,
        },
        Section {
            bpm: 128.0,
            bars: 6,
            groove: true,
            four_on_floor: true,
            free_s: 0.0,
        },
    ];
    let lead_in = 0.5;
    let tail = 1.3;
    let total: f64 = lead_in
        + sections
            .iter()
            .map(|s| {
                if s.groove {
                    s.bars as f64 * 4.0 * 60.0 / s.bpm
                } else {
                    s.free_s
                }
            })
            .sum::<f64>()
        + tail;
    let mut mix = Mix {
        buf: vec![0.0; (total * SR as f64).ceil() as usize],
        rng: ChaCha8Rng::seed_from_u64(2026),
    };
    let mut beats = String::from(
        "# demo song of danced, rendered by examples/make_demo_song.rs: exact beat times (s) and beat-in-bar\n\
         # 100 BPM from 0.5 s, 128 BPM from 19.7 s, no beats in the pad-only passage 30.95-38.95 s\n",
    );
    let mut t = lead_in;
    let mut bar_no = 0usize;
    for s in &sections {
        if !s.groove {
            // The pad alone: chords every 2 s with a slow swell, no pulse.
            let mut c = t;
            let mut k = 0;
            while c < t + s.free_s - 1e-9 {
                let i = (bar_no + k) % 4;
                let r = ROOTS[i] as f64 + 12.0;
                mix.pad(c, &[r, r + THIRDS[i] as f64, r + 7.0], 2.0, 0.8, 0.5);
                c += 2.0;
                k += 1;
            }
            t += s.free_s;
            continue;
        }
        let beat = 60.0 / s.bpm;
        for _ in 0..s.bars {
            let i = bar_no % 4;
            let root = ROOTS[i] as f64;
            let bar_t = t;
            let pad_root = root + 12.0;
            mix.pad(
                bar_t,
                &[pad_root, pad_root + THIRDS[i] as f64, pad_root + 7.0],
                4.0 * beat,
                0.3,
                0.35,
            );
            for b in 0..4 {
                let bt = bar_t + b as f64 * beat;
                writeln!(beats, "{bt:.6}\t{}", b + 1)?;
                if s.four_on_floor || b == 0 || b == 2 {
                    mix.kick(bt, 1.0);
                }
                if b == 1 || b == 3 {
                    mix.snare(bt, 0.8);
                }
                mix.hat(bt, false, 0.7);
                mix.hat(bt + beat / 2.0, s.four_on_floor, 0.6);
                if !s.four_on_floor && b == 2 {
                    mix.kick(bt + beat / 2.0, 0.7);
                }
                // Bass: root on the beat, root or fifth on the "and".
                mix.bass(bt, root, beat * 0.45, 0.55);
                mix.bass(
                    bt + beat / 2.0,
                    root + if b % 2 == 1 { 7.0 } else { 12.0 },
                    beat * 0.4,
                    0.45,
                );
            }
            t += 4.0 * beat;
            bar_no += 1;
        }
    }
    // The final hit, a downbeat.
    writeln!(beats, "{t:.6}\t1")?;
    mix.kick(t, 1.0);
    mix.hat(t, true, 0.8);
    mix.pad(t, &[57.0, 60.0, 64.0], 0.8, 0.05, 0.35);

    let peak = mix.buf.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let scale = 0.89 / peak.max(1e-9);
    let spec = hound::WavSpec {
        channels: 1,
        sample_rate: SR,
        bits_per_sample: 16,
        sample_format: hound::SampleFormat::Int,
    };
    let wav_path = out_dir.join("demo.wav");
    let mut w = hound::WavWriter::create(&wav_path, spec)?;
    for x in &mix.buf {
        w.write_sample((x * scale * 32767.0).round() as i16)?;
    }
    w.finalize()?;
    std::fs::write(out_dir.join("demo.beats"), beats)?;
    println!("wrote {} ({total:.2} s) and demo.beats", wav_path.display());
    Ok(())
}
