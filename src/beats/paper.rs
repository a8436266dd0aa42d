//! The seed paper's Find-Beats, faithfully: low-pass FIR `lp1` (windowed sinc, cutoff in the bass
//! range), absolute value, subsample to 100 Hz, very low-pass FIR `lp2` for the envelope, local
//! maxima of the envelope, and every maximum above the mean of all maxima is a beat. Both FIRs are
//! applied by FFT convolution. It is the baseline the default tracker is measured against.

use super::fir::{convolve_same, lowpass_taps};
use super::{Beat, BeatTrack};
use crate::audio::Pcm;
use serde::{Deserialize, Serialize};

/// The parameters of Find-Beats. [`PaperParams::default`] gives the documented defaults.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct PaperParams {
    /// Cutoff of `lp1` in Hz: the bass range, where kick drum and bass carry the beat. Default 150.
    pub lp1_cutoff_hz: f64,
    /// Length of `lp1` in seconds (taps = length × sample rate, made odd). Default 0.025 s (1103
    /// taps at 44.1 kHz: a transition band about 130 Hz wide, stop band below −50 dB).
    pub lp1_length_s: f64,
    /// Rate of the subsampled envelope in Hz. Default 100. Each envelope sample is the mean of
    /// `|lp1(x)|` over its 10 ms: keeping every n-th sample instead aliases the bass notes (a 60 Hz
    /// kick sampled at 100 Hz beats at 20 Hz and loses whole beats).
    pub envelope_rate_hz: f64,
    /// Cutoff of `lp2` in Hz, on the envelope. Default 4 Hz: keeps the beat-rate swell (2–3 Hz)
    /// and smooths the cycles of the bass notes.
    pub lp2_cutoff_hz: f64,
    /// Length of `lp2` in taps at the envelope rate. Default 101 (1 s).
    pub lp2_taps: usize,
}

impl Default for PaperParams {
    fn default() -> Self {
        PaperParams {
            lp1_cutoff_hz: 150.0,
            lp1_length_s: 0.025,
            envelope_rate_hz: 100.0,
            lp2_cutoff_hz: 4.0,
            lp2_taps: 101,
        }
    }
}

/// The envelope Find-Beats looks for maxima in, at `params.envelope_rate_hz`, with the exact rate
/// (the sample rate divided by a whole step).
pub fn envelope(pcm: &Pcm, params: &PaperParams) -> (Vec<f32>, f64) {
    let sr = pcm.sample_rate as f64;
    if pcm.samples.is_empty() || sr <= 0.0 {
        return (Vec::new(), params.envelope_rate_hz);
    }
    let lp1 = lowpass_taps(
        params.lp1_cutoff_hz,
        sr,
        (params.lp1_length_s * sr).round() as usize,
    );
    let step = ((sr / params.envelope_rate_hz).round() as usize).max(1);
    let rate = sr / step as f64;
    let low = convolve_same(&pcm.samples, &lp1);
    let inv = 1.0 / step as f32;
    let sub: Vec<f32> = low
        .chunks(step)
        .map(|c| c.iter().map(|x| x.abs()).sum::<f32>() * inv)
        .collect();
    let lp2 = lowpass_taps(params.lp2_cutoff_hz, rate, params.lp2_taps);
    (convolve_same(&sub, &lp2), rate)
}

/// Find-Beats on `pcm` with `params`. Strength is the envelope maximum over the largest one.
pub fn find_beats(pcm: &Pcm, params: &PaperParams) -> BeatTrack {
    let (env, rate) = envelope(pcm, params);
    let maxima: Vec<usize> = (1..env.len().saturating_sub(1))
        .filter(|&i| env[i] > env[i - 1] && env[i] >= env[i + 1] && env[i] > 0.0)
        .collect();
    let mut beats = Vec::new();
    if !maxima.is_empty() {
        let mean = maxima.iter().map(|&i| env[i] as f64).sum::<f64>() / maxima.len() as f64;
        let top = maxima.iter().map(|&i| env[i]).fold(0.0f32, f32::max);
        beats = maxima
            .iter()
            .filter(|&&i| env[i] as f64 > mean)
            .map(|&i| Beat {
                t: i as f64 / rate,
                strength: (env[i] / top).clamp(0.0, 1.0),
            })
            .collect();
    }
    BeatTrack {
        duration_s: pcm.duration_s(),
        tempo_bpm: super::tempo_of(&beats),
        beats,
        half_way_onset: None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::beats::fir::gain_at;

    #[test]
    fn lp1_and_lp2_have_the_documented_responses() {
        let p = PaperParams::default();
        let lp1 = lowpass_taps(
            p.lp1_cutoff_hz,
            44_100.0,
            (p.lp1_length_s * 44_100.0).round() as usize,
        );
        assert_eq!(lp1.len(), 1103);
        assert!(
            gain_at(&lp1, 60.0, 44_100.0) > 0.97,
            "a kick drum's fundamental passes"
        );
        assert!(
            gain_at(&lp1, 1_000.0, 44_100.0) < 0.003,
            "a snare's body is stopped"
        );
        let lp2 = lowpass_taps(p.lp2_cutoff_hz, 100.0, p.lp2_taps);
        assert!(
            gain_at(&lp2, 2.0, 100.0) > 0.95,
            "the beat rate (120 BPM) passes"
        );
        assert!(
            gain_at(&lp2, 10.0, 100.0) < 0.003,
            "the 10 Hz wobble is stopped"
        );
    }

    #[test]
    fn finds_the_kicks_of_a_steady_bass_drum() {
        // A 60 Hz burst every 0.5 s (120 BPM) under a 2 kHz hiss that lp1 removes.
        let sr = 22_050;
        let n = sr * 12;
        let samples: Vec<f32> = (0..n)
            .map(|i| {
                let t = i as f64 / sr as f64;
                let since = t % 0.5;
                let kick =
                    (2.0 * std::f64::consts::PI * 60.0 * since).sin() * (-since * 12.0).exp();
                let hiss = 0.3 * (2.0 * std::f64::consts::PI * 2000.0 * t).sin();
                (0.8 * kick + hiss) as f32
            })
            .collect();
        let track = find_beats(
            &Pcm {
                samples,
                sample_rate: sr as u32,
            },
            &PaperParams::default(),
        );
        assert!(
            (track.tempo_bpm - 120.0).abs() < 2.0,
            "tempo {}",
            track.tempo_bpm
        );
        let times: Vec<f64> = track.beats.iter().map(|b| b.t).collect();
        let reference: Vec<f64> = (0..24).map(|i| i as f64 * 0.5).collect();
        // The envelope peaks a little after the attack (the decay is smoothed), so allow 0.1 s.
        assert!(
            crate::beats::eval::f_measure_with(&reference, &times, 0.1, 1.0) > 0.9,
            "{times:?}"
        );
    }

    #[test]
    fn silence_has_no_beats() {
        let track = find_beats(
            &Pcm {
                samples: vec![0.0; 44_100 * 3],
                sample_rate: 44_100,
            },
            &PaperParams::default(),
        );
        assert!(track.beats.is_empty());
        assert_eq!(track.tempo_bpm, 0.0);
        assert!((track.duration_s - 3.0).abs() < 1e-9);
    }
}
