//! The project's demo song (`config/songs/demo.wav` and `demo.beats`).
//!
//! 51.5 s at 22.05 kHz: 0.5 s lead-in; 8 bars at 100 BPM (kick on 1, 3 and the "and" of 3); 6 bars
//! at 128 BPM (four on the floor, open hats on the off-beats); 8 s of pad alone (no percussion, no
//! bass: no beats are listed there); 6 more bars at 128 BPM and a final hit.

use super::synth::Mix;
use super::Song;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::fmt::Write as _;

const SR: u32 = 22_050;

struct Section {
    bpm: f64,
    bars: usize,
    groove: bool,
    four_on_floor: bool,
    free_s: f64,
}

/// Chord roots of the progression, one per bar (A minor, F, C, G), as MIDI notes.
pub(crate) const ROOTS: [u8; 4] = [45, 41, 48, 43];
/// Minor or major third over each root.
pub(crate) const THIRDS: [u8; 4] = [3, 4, 4, 4];

/// The demo song, the same on every run.
pub fn demo() -> Song {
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
    let mut mix = Mix::new(total, SR, ChaCha8Rng::seed_from_u64(2026));
    let mut text = String::from(
        "# demo song of danced, rendered by examples/make_demo_song.rs: exact beat times (s) and beat-in-bar\n\
         # 100 BPM from 0.5 s, 128 BPM from 19.7 s, no beats in the pad-only passage 30.95-38.95 s\n",
    );
    let mut beats = Vec::new();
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
                let _ = writeln!(text, "{bt:.6}\t{}", b + 1);
                beats.push((bt, b as u32 + 1));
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
    let _ = writeln!(text, "{t:.6}\t1");
    beats.push((t, 1));
    mix.kick(t, 1.0);
    mix.hat(t, true, 0.8);
    mix.pad(t, &[57.0, 60.0, 64.0], 0.8, 0.05, 0.35);
    Song::from_mix(mix.buf, SR, beats, text)
}
