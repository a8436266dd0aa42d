//! The instruments: a mono mix buffer and a few synthesized sounds added into it at a time.

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use std::f64::consts::TAU;

/// MIDI note number to Hz.
pub fn midi_hz(note: f64) -> f64 {
    440.0 * 2f64.powf((note - 69.0) / 12.0)
}

/// A mono mix at `sr` Hz and the seeded generator every noise comes from.
pub struct Mix {
    /// The samples (any scale; normalised at the end).
    pub buf: Vec<f64>,
    /// The noise source.
    pub rng: ChaCha8Rng,
    /// Sample rate, Hz.
    pub sr: u32,
}

impl Mix {
    /// A silent mix of `len_s` seconds.
    pub fn new(len_s: f64, sr: u32, rng: ChaCha8Rng) -> Mix {
        Mix {
            buf: vec![0.0; (len_s * sr as f64).ceil() as usize],
            rng,
            sr,
        }
    }

    fn srf(&self) -> f64 {
        self.sr as f64
    }

    /// Adds `sound` into the mix from `start_s` on (what falls past the end is dropped).
    pub fn add(&mut self, start_s: f64, sound: impl Iterator<Item = f64>) {
        if start_s < 0.0 {
            return;
        }
        let s0 = (start_s * self.srf()).round() as usize;
        for (i, v) in sound.enumerate() {
            if let Some(x) = self.buf.get_mut(s0 + i) {
                *x += v;
            } else {
                break;
            }
        }
    }

    fn noise(&mut self, n: usize) -> Vec<f64> {
        (0..n).map(|_| self.rng.gen_range(-1.0..1.0)).collect()
    }

    /// A kick drum: a falling sine and a click.
    pub fn kick(&mut self, t0: f64, gain: f64) {
        self.kick_tuned(t0, gain, 48.0, 0.22);
    }

    /// A kick drum with its resting pitch (Hz) and body decay (s).
    pub fn kick_tuned(&mut self, t0: f64, gain: f64, base_hz: f64, decay_s: f64) {
        let sr = self.srf();
        let n = (0.4 * sr) as usize;
        let click = self.noise(110);
        let mut phase = 0.0;
        let sound = (0..n).map(move |i| {
            let t = i as f64 / sr;
            let f = base_hz + 110.0 * (-t / 0.03).exp();
            phase += TAU * f / sr;
            let body = phase.sin() * (-t / decay_s).exp();
            let c = click.get(i).map_or(0.0, |c| c * 0.3 * (-t / 0.002).exp());
            gain * (0.9 * body + c)
        });
        self.add(t0, sound);
    }

    /// A snare: high-tilted noise and a short tone.
    pub fn snare(&mut self, t0: f64, gain: f64) {
        self.snare_tuned(t0, gain, 185.0);
    }

    /// A snare with its tone at `tone_hz`.
    pub fn snare_tuned(&mut self, t0: f64, gain: f64, tone_hz: f64) {
        let sr = self.srf();
        let n = (0.3 * sr) as usize;
        let noise = self.noise(n);
        let mut prev = 0.0;
        let sound = (0..n).map(move |i| {
            let t = i as f64 / sr;
            // First difference: noise tilted towards the highs, the snare wires.
            let hp = noise[i] - prev;
            prev = noise[i];
            let tone = (TAU * tone_hz * t).sin() * (-t / 0.06).exp();
            gain * (0.45 * hp * (-t / 0.1).exp() + 0.5 * tone)
        });
        self.add(t0, sound);
    }

    /// A hi-hat, closed or open.
    pub fn hat(&mut self, t0: f64, open: bool, gain: f64) {
        let sr = self.srf();
        let decay = if open { 0.12 } else { 0.025 };
        let n = ((decay * 5.0) * sr) as usize;
        let noise = self.noise(n + 2);
        let sound = (0..n).map(move |i| {
            let t = i as f64 / sr;
            // Second difference: only the top octaves.
            let hp = noise[i + 2] - 2.0 * noise[i + 1] + noise[i];
            gain * 0.12 * hp * (-t / decay).exp()
        });
        self.add(t0, sound);
    }

    /// A low-passed saw bass note.
    pub fn bass(&mut self, t0: f64, note: f64, len_s: f64, gain: f64) {
        let sr = self.srf();
        let n = ((len_s + 0.05) * sr) as usize;
        let f = midi_hz(note);
        let mut lp = 0.0;
        let sound = (0..n).map(move |i| {
            let t = i as f64 / sr;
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

    /// A detuned saw pad chord with a slow attack.
    pub fn pad(&mut self, t0: f64, notes: &[f64], len_s: f64, attack_s: f64, gain: f64) {
        let sr = self.srf();
        let n = ((len_s + 0.6) * sr) as usize;
        let freqs: Vec<f64> = notes
            .iter()
            .flat_map(|&m| [midi_hz(m) * 0.997, midi_hz(m) * 1.003])
            .collect();
        let mut lp = 0.0;
        let sound = (0..n).map(move |i| {
            let t = i as f64 / sr;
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

    /// A melodic note in one of the [`Timbre`]s.
    pub fn note(&mut self, t0: f64, timbre: Timbre, note: f64, len_s: f64, gain: f64) {
        let sr = self.srf();
        let f = midi_hz(note);
        match timbre {
            Timbre::Piano => {
                let n = ((len_s + 0.3) * sr) as usize;
                let sound = (0..n).map(move |i| {
                    let t = i as f64 / sr;
                    let env = (t / 0.003).min(1.0)
                        * (-t / (0.25 + 0.4 * len_s)).exp()
                        * if t > len_s {
                            (-(t - len_s) / 0.05).exp()
                        } else {
                            1.0
                        };
                    let x = (TAU * f * t).sin()
                        + 0.5 * (TAU * 2.0 * f * t).sin() * (-t / 0.2).exp()
                        + 0.25 * (TAU * 3.0 * f * t).sin() * (-t / 0.1).exp();
                    gain * 0.5 * x * env
                });
                self.add(t0, sound);
            }
            Timbre::Pluck => {
                // Karplus-Strong: a noise burst in a delay line with a damped average.
                let period = ((sr / f).round() as usize).max(2);
                let mut line = self.noise(period);
                let n = ((len_s + 0.2) * sr) as usize;
                let mut k = 0;
                let sound = (0..n).map(move |i| {
                    let t = i as f64 / sr;
                    let j = (k + 1) % period;
                    let v = line[k];
                    line[k] = 0.497 * (line[k] + line[j]);
                    k = j;
                    let rel = if t > len_s {
                        (-(t - len_s) / 0.04).exp()
                    } else {
                        1.0
                    };
                    gain * 0.6 * v * rel
                });
                self.add(t0, sound);
            }
            Timbre::Organ => {
                let n = ((len_s + 0.05) * sr) as usize;
                let sound = (0..n).map(move |i| {
                    let t = i as f64 / sr;
                    let env = (t / 0.02).min(1.0)
                        * if t > len_s {
                            (-(t - len_s) / 0.01).exp()
                        } else {
                            1.0
                        };
                    let x = (TAU * f * t).sin()
                        + 0.4 * (TAU * 2.0 * f * t).sin()
                        + 0.2 * (TAU * 4.0 * f * t).sin();
                    gain * 0.35 * x * env
                });
                self.add(t0, sound);
            }
            Timbre::Strings => {
                // Slow swell, vibrato: onsets that do not mark time.
                let n = ((len_s + 0.3) * sr) as usize;
                let mut ph = 0.0;
                let mut lp = 0.0;
                let sound = (0..n).map(move |i| {
                    let t = i as f64 / sr;
                    let ff = f * (1.0 + 0.004 * (TAU * 5.5 * t).sin());
                    ph += ff / sr;
                    let saw = 2.0 * (ph % 1.0) - 1.0;
                    lp += 0.1 * (saw - lp);
                    let env = (t / (0.25 * len_s).max(0.05)).min(1.0)
                        * if t > len_s {
                            (-(t - len_s) / 0.1).exp()
                        } else {
                            1.0
                        };
                    gain * 0.6 * lp * env
                });
                self.add(t0, sound);
            }
        }
    }
}

/// The melodic instruments.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Timbre {
    /// Decaying harmonics, a hammer's attack.
    Piano,
    /// A plucked string (Karplus-Strong).
    Pluck,
    /// Steady harmonics, a fast attack.
    Organ,
    /// A bowed swell with vibrato.
    Strings,
}

/// A small room: four parallel feedback combs and two all-passes (Schroeder, "Natural sounding
/// artificial reverberation"), `wet` of it mixed in, decay about `rt60_s`.
pub fn reverb(x: &mut [f64], sr: u32, rt60_s: f64, wet: f64) {
    let srf = sr as f64;
    let combs_ms = [29.7, 37.1, 41.1, 43.7];
    let mut out = vec![0.0f64; x.len()];
    for &ms in &combs_ms {
        let d = ((ms * 1e-3 * srf) as usize).max(1);
        let g = 10f64.powf(-3.0 * ms * 1e-3 / rt60_s.max(0.05));
        let mut line = vec![0.0f64; d];
        let mut k = 0;
        for (o, &v) in out.iter_mut().zip(x.iter()) {
            let y = line[k];
            line[k] = v + g * y;
            k = (k + 1) % d;
            *o += 0.25 * y;
        }
    }
    for &(ms, g) in &[(5.0, 0.7), (1.7, 0.7)] {
        let d = ((ms * 1e-3 * srf) as usize).max(1);
        let mut line = vec![0.0f64; d];
        let mut k = 0;
        for o in out.iter_mut() {
            let b = line[k];
            let y = -g * *o + b;
            line[k] = *o + g * y;
            k = (k + 1) % d;
            *o = y;
        }
    }
    for (v, w) in x.iter_mut().zip(out) {
        *v = (1.0 - wet) * *v + wet * w;
    }
}

/// A cheap speaker: first-order high-pass at `lo_hz` and two first-order low-passes at `hi_hz`.
pub fn band_limit(x: &mut [f64], sr: u32, lo_hz: f64, hi_hz: f64) {
    let dt = 1.0 / sr as f64;
    let rc_hi = 1.0 / (TAU * lo_hz);
    let a_hp = rc_hi / (rc_hi + dt);
    let rc_lo = 1.0 / (TAU * hi_hz.min(0.45 * sr as f64));
    let a_lp = dt / (rc_lo + dt);
    let (mut px, mut py, mut l1, mut l2) = (0.0, 0.0, 0.0, 0.0);
    for v in x.iter_mut() {
        let hp = a_hp * (py + *v - px);
        px = *v;
        py = hp;
        l1 += a_lp * (hp - l1);
        l2 += a_lp * (l1 - l2);
        *v = l2;
    }
}

/// A feed-forward compressor: gain reduction above `threshold` (of the peak) at `ratio`, 5 ms
/// attack, 120 ms release.
pub fn compress(x: &mut [f64], sr: u32, threshold: f64, ratio: f64) {
    let peak = x.iter().fold(0.0f64, |m, v| m.max(v.abs())).max(1e-12);
    let thr = threshold * peak;
    let att = (-1.0 / (0.005 * sr as f64)).exp();
    let rel = (-1.0 / (0.120 * sr as f64)).exp();
    let mut env = 0.0f64;
    for v in x.iter_mut() {
        let a = v.abs();
        env = if a > env {
            att * env + (1.0 - att) * a
        } else {
            rel * env + (1.0 - rel) * a
        };
        if env > thr {
            let target = thr * (env / thr).powf(1.0 / ratio);
            *v *= target / env;
        }
    }
}
