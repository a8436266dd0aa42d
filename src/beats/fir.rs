//! FIR filters for the beat trackers: windowed-sinc low-pass design, convolution by FFT
//! (overlap-add, so a long filter stays fast) and the frequency response used to test them.

use realfft::RealFftPlanner;
use std::f64::consts::PI;

/// Taps of a linear-phase low-pass FIR: a sinc with cutoff `cutoff_hz` under a Hamming window,
/// `n_taps` long (made odd so the delay is a whole number of samples), unity gain at DC.
pub fn lowpass_taps(cutoff_hz: f64, sample_rate: f64, n_taps: usize) -> Vec<f32> {
    let n = if n_taps % 2 == 0 {
        n_taps + 1
    } else {
        n_taps.max(1)
    };
    let fc = (cutoff_hz / sample_rate).clamp(0.0, 0.5);
    let mid = (n / 2) as f64;
    let mut taps: Vec<f64> = (0..n)
        .map(|i| {
            let x = i as f64 - mid;
            let sinc = if x == 0.0 {
                2.0 * fc
            } else {
                (2.0 * PI * fc * x).sin() / (PI * x)
            };
            let window = if n == 1 {
                1.0
            } else {
                0.54 - 0.46 * (2.0 * PI * i as f64 / (n - 1) as f64).cos()
            };
            sinc * window
        })
        .collect();
    let sum: f64 = taps.iter().sum();
    if sum.abs() > 1e-12 {
        taps.iter_mut().for_each(|t| *t /= sum);
    }
    taps.into_iter().map(|t| t as f32).collect()
}

/// Gain (magnitude, linear) of the FIR `taps` at `freq_hz` for a signal sampled at `sample_rate`.
pub fn gain_at(taps: &[f32], freq_hz: f64, sample_rate: f64) -> f64 {
    let w = 2.0 * PI * freq_hz / sample_rate;
    let (re, im) = taps
        .iter()
        .enumerate()
        .fold((0.0, 0.0), |(re, im), (i, &t)| {
            let ph = w * i as f64;
            (re + t as f64 * ph.cos(), im - t as f64 * ph.sin())
        });
    (re * re + im * im).sqrt()
}

/// `signal` filtered by the odd-length linear-phase FIR `taps`, delay-compensated ("same" mode:
/// output sample `i` lines up with input sample `i`; the signal is taken as zero outside its ends).
/// Computed by FFT overlap-add.
pub fn convolve_same(signal: &[f32], taps: &[f32]) -> Vec<f32> {
    if signal.is_empty() || taps.is_empty() {
        return vec![0.0; signal.len()];
    }
    let m = taps.len();
    let delay = (m - 1) / 2;
    if m <= 32 {
        return convolve_direct_same(signal, taps);
    }
    let fft_len = (4 * m).next_power_of_two().max(1024);
    let block = fft_len - m + 1;
    let mut planner = RealFftPlanner::<f32>::new();
    let fwd = planner.plan_fft_forward(fft_len);
    let inv = planner.plan_fft_inverse(fft_len);
    let mut h = vec![0.0f32; fft_len];
    h[..m].copy_from_slice(taps);
    let mut hspec = fwd.make_output_vec();
    fwd.process(&mut h, &mut hspec)
        .expect("buffer lengths come from the planner");
    let scale = 1.0 / fft_len as f32;
    hspec.iter_mut().for_each(|c| *c *= scale);

    let full_len = signal.len() + m - 1;
    let mut out = vec![0.0f32; full_len];
    let mut buf = fwd.make_input_vec();
    let mut spec = fwd.make_output_vec();
    let mut scratch_f = fwd.make_scratch_vec();
    let mut scratch_i = inv.make_scratch_vec();
    for (bi, chunk) in signal.chunks(block).enumerate() {
        buf[..chunk.len()].copy_from_slice(chunk);
        buf[chunk.len()..].fill(0.0);
        fwd.process_with_scratch(&mut buf, &mut spec, &mut scratch_f)
            .expect("planner lengths");
        spec.iter_mut().zip(&hspec).for_each(|(s, h)| *s *= h);
        // The imaginary parts of the DC and Nyquist bins are zero up to rounding; realfft insists.
        spec[0].im = 0.0;
        if let Some(last) = spec.last_mut() {
            last.im = 0.0;
        }
        inv.process_with_scratch(&mut spec, &mut buf, &mut scratch_i)
            .expect("planner lengths");
        let start = bi * block;
        let n = (chunk.len() + m - 1).min(full_len - start);
        out[start..start + n]
            .iter_mut()
            .zip(&buf[..n])
            .for_each(|(o, b)| *o += b);
    }
    out.drain(..delay);
    out.truncate(signal.len());
    out
}

fn convolve_direct_same(signal: &[f32], taps: &[f32]) -> Vec<f32> {
    let m = taps.len() as isize;
    let delay = (m - 1) / 2;
    let n = signal.len() as isize;
    (0..n)
        .map(|i| {
            let mut acc = 0.0f32;
            for (k, &t) in taps.iter().enumerate() {
                let j = i + delay - k as isize;
                if (0..n).contains(&j) {
                    acc += t * signal[j as usize];
                }
            }
            acc
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lowpass_passes_below_and_stops_above_the_cutoff() {
        let taps = lowpass_taps(200.0, 44_100.0, 1001);
        assert_eq!(taps.len(), 1001);
        assert!((gain_at(&taps, 0.0, 44_100.0) - 1.0).abs() < 1e-6);
        assert!((gain_at(&taps, 100.0, 44_100.0) - 1.0).abs() < 0.01);
        assert!(
            (gain_at(&taps, 200.0, 44_100.0) - 0.5).abs() < 0.05,
            "-6 dB at the cutoff"
        );
        assert!(
            gain_at(&taps, 400.0, 44_100.0) < 0.003,
            "Hamming stop band is below -50 dB"
        );
        assert!(gain_at(&taps, 5_000.0, 44_100.0) < 0.003);
    }

    #[test]
    fn fft_convolution_matches_direct_convolution() {
        let taps = lowpass_taps(300.0, 8000.0, 301);
        let signal: Vec<f32> = (0..10_000)
            .map(|i| ((i * 7919) % 1000) as f32 / 500.0 - 1.0)
            .collect();
        let fast = convolve_same(&signal, &taps);
        let slow = convolve_direct_same(&signal, &taps);
        assert_eq!(fast.len(), signal.len());
        let worst = fast
            .iter()
            .zip(&slow)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0f32, f32::max);
        assert!(worst < 1e-4, "worst difference {worst}");
    }

    #[test]
    fn convolution_is_delay_compensated() {
        let taps = lowpass_taps(1000.0, 8000.0, 101);
        let mut signal = vec![0.0f32; 2000];
        signal[700] = 1.0;
        let out = convolve_same(&signal, &taps);
        let peak = out
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.total_cmp(b.1))
            .unwrap()
            .0;
        assert_eq!(peak, 700);
    }
}
