//! A committee of beat trackers that votes by mutual agreement, after Zapata, Davies & Gómez,
//! "Multi-feature beat tracking" (IEEE/ACM TASLP 22(4), 2014).
//!
//! Every member tracks the whole song with the same dynamic programme ([`super::tracker::dp_beats`])
//! but hears it through a different onset function, or measures its tempo a different way:
//!
//! - onset functions on the full band, from a Hann STFT of about 46 ms with half-window hops,
//!   interpolated to twice the frame rate: the complex-domain difference (Bello, Duxbury, Davies &
//!   Sandler, "On the use of phase and energy for musical onset detection in the complex domain",
//!   2004), spectral flux (half-wave rectified, linear magnitudes), energy flux (the rise of the
//!   frame's RMS) and high-frequency content;
//! - two tempo models: the local comb of [`super::tracker::local_period`], and the beat period
//!   method of Davies & Plumbley ("Context-dependent beat tracking of musical audio", 2007): 6-s
//!   windows of the onset function, each autocorrelation read through a bank of four combs under a
//!   Rayleigh tempo preference peaking at 120 BPM, the periods smoothed by Viterbi (as essentia's
//!   `TempoTapDegara` computes them);
//! - the beats of every member are placed on its own onset function (the tracker's low band may
//!   be added, `TrackerParams::committee_low_weight`, 0 by default: added to every member, a kick
//!   and bass pushing on the "and" through a phrase pulled all of them onto the pushes together,
//!   so they agreed on the same wrong beats; the phase is the kick's to decide afterwards,
//!   [`super::tracker::off_beat_ratio`]);
//! - each member's beats are put back by its onset function's latency when one is given
//!   (`TrackerParams::latency`, [`super::tracker::OnsetLatency`]: the complex-domain difference
//!   peaks about 27 ms after an attack, the spectral flux about 6 ms);
//! - and the default tracker's own beats are a member too.
//!
//! The committee's answer is the member whose beats agree best with all the others, by mean
//! [`super::eval::information_gain`] (the "maximum mean mutual agreement" of Zapata et al.): the
//! members err in different ways (a metrical level one confuses, another gets right), and the
//! sequence most others corroborate is rarely the wrong one. Which members sit on the committee
//! was chosen on the tuning halves of the benchmark (`BENCHMARKS.md`).

use super::tracker::{dp_beats, local_period, weighted_sum, Onsets, TrackerParams};
use crate::audio::Pcm;
use realfft::RealFftPlanner;

/// The full-band onset functions, one value per (interpolated) frame.
#[derive(Clone, Debug, PartialEq)]
pub struct FullBandOnsets {
    /// Complex-domain difference (magnitude and phase prediction error), summed over bins.
    pub complex: Vec<f32>,
    /// Spectral flux: the half-wave rectified rise of each bin's magnitude, summed.
    pub flux: Vec<f32>,
    /// Energy flux: the half-wave rectified rise of the frame's RMS magnitude.
    pub energy: Vec<f32>,
    /// High-frequency content: the frame's power weighted by bin number.
    pub hfc: Vec<f32>,
    /// Frames per second (exact), twice the STFT's hop rate.
    pub frame_rate: f64,
}

/// The STFT window: the power of two nearest above 46 ms of samples (2048 at 44.1 kHz).
pub(crate) fn window_len(sample_rate: u32) -> usize {
    ((0.046 * sample_rate as f64).round() as usize)
        .next_power_of_two()
        .max(16)
}

/// Linear interpolation to twice the rate (`n` values become `2n - 1`).
pub(crate) fn upsample2(v: &[f32]) -> Vec<f32> {
    if v.len() < 2 {
        return v.to_vec();
    }
    let mut out = Vec::with_capacity(2 * v.len() - 1);
    for w in v.windows(2) {
        out.push(w[0]);
        out.push(0.5 * (w[0] + w[1]));
    }
    out.push(v[v.len() - 1]);
    out
}

/// The full-band onset functions of `pcm` (frame `i` is centred at `i / frame_rate` seconds), the
/// signal first box-decimated by the whole factor that brings it to at most `max_rate_hz` (0: not
/// at all): a Hann STFT of [`window_len`] samples with half-window hops, each bin's magnitude and
/// phase predicted from the two frames before. Computed by [`super::stream::FrontEnd`], which takes
/// the song a piece at a time.
pub fn full_band_onsets(pcm: &Pcm, max_rate_hz: f64) -> FullBandOnsets {
    super::stream::full_band(&pcm.samples, pcm.sample_rate, max_rate_hz)
}

/// The sum of `x` (times `w`, element by element, when given), in eight lanes so the compiler can
/// vectorise it.
pub(crate) fn lane_sum(x: &[f32], w: Option<&[f32]>) -> f64 {
    let mut acc = [0.0f32; 8];
    let mut tail = 0.0f64;
    match w {
        None => {
            let mut it = x.chunks_exact(8);
            for c in &mut it {
                for (a, &v) in acc.iter_mut().zip(c) {
                    *a += v;
                }
            }
            tail += it.remainder().iter().map(|&v| v as f64).sum::<f64>();
        }
        Some(w) => {
            let mut it = x.chunks_exact(8).zip(w.chunks_exact(8));
            for (c, d) in &mut it {
                for ((a, &v), &u) in acc.iter_mut().zip(c).zip(d) {
                    *a += v * u;
                }
            }
            let done = x.len() / 8 * 8;
            tail += x[done..]
                .iter()
                .zip(&w[done..])
                .map(|(&v, &u)| (v * u) as f64)
                .sum::<f64>();
        }
    }
    acc.iter().map(|&a| a as f64).sum::<f64>() + tail
}

/// `x` minus its moving average over `2 h + 1` values (the ends held), half-wave rectified.
fn adaptive_threshold(x: &[f64], h: usize) -> Vec<f64> {
    let n = x.len();
    if n == 0 {
        return Vec::new();
    }
    let at = |i: isize| x[i.clamp(0, n as isize - 1) as usize];
    let w = (2 * h + 1) as f64;
    let mut sum: f64 = (-(h as isize)..=h as isize).map(at).sum();
    let mut out = Vec::with_capacity(n);
    for i in 0..n as isize {
        out.push((x[i as usize] - sum / w).max(0.0));
        sum += at(i + h as isize + 1) - at(i - h as isize);
    }
    out
}

/// Davies & Plumbley's beat period for every frame of `onset` (frames at `frame_rate`), inside
/// `min_bpm..=max_bpm`; `None` when the onset function is silent.
pub fn davies_period(
    onset: &[f32],
    frame_rate: f64,
    min_bpm: f64,
    max_bpm: f64,
) -> Option<Vec<f64>> {
    const COMBS: usize = 4;
    let n = onset.len();
    let peak = onset.iter().copied().fold(0.0f32, f32::max);
    if n == 0 || peak <= 0.0 {
        return None;
    }
    let x: Vec<f64> = onset.iter().map(|&v| v as f64 / peak as f64).collect();
    let x = adaptive_threshold(&x, (0.1 * frame_rate).floor() as usize);
    // Windows of about 6 s, hops of a quarter of that.
    let frame = ((5.944_308_390_022_676 * frame_rate).round() as usize).max(8 * COMBS);
    let hop = frame / COMBS;
    // The Rayleigh preference, its mode at 120 BPM.
    let ray2 = (60.0 * frame_rate / 120.0).round().powi(2);
    let mut tw: Vec<f64> = (1..=hop)
        .map(|tau| {
            let t = tau as f64;
            t / ray2 * (-0.5 * t * t / ray2).exp()
        })
        .collect();
    let s: f64 = tw.iter().sum();
    tw.iter_mut().for_each(|w| *w /= s);
    let p_min = COMBS - 1;
    let p_max = (frame - (COMBS - 1)) / COMBS - 1;
    let u_max = (((60.0 / min_bpm * frame_rate).ceil() as usize).saturating_sub(1)).min(hop - 1);
    let u_min = (((60.0 / max_bpm * frame_rate).floor() as usize).saturating_sub(1)).min(hop - 1);

    let len = (2 * frame).next_power_of_two();
    let mut planner = RealFftPlanner::<f64>::new();
    let fwd = planner.plan_fft_forward(len);
    let inv = planner.plan_fft_inverse(len);
    let mut buf = fwd.make_input_vec();
    let mut spec = fwd.make_output_vec();
    let mut obs: Vec<Vec<f64>> = Vec::new();
    let mut start = 0;
    loop {
        buf.fill(0.0);
        let end = (start + frame).min(n);
        buf[..end - start].copy_from_slice(&x[start..end]);
        fwd.process(&mut buf, &mut spec).expect("planner lengths");
        spec.iter_mut()
            .for_each(|z| *z = realfft::num_complex::Complex::new(z.norm_sqr(), 0.0));
        inv.process(&mut spec, &mut buf).expect("planner lengths");
        // Unbiased autocorrelation (the FFT's scale cancels in the normalisation below).
        let r: Vec<f64> = (0..frame).map(|l| buf[l] / (frame - l) as f64).collect();
        let mut o = vec![0.0f64; hop];
        for comb in 1..=COMBS {
            let width = (2 * comb - 1) as f64;
            for region in 1 - comb as isize..=comb as isize - 1 {
                for (period, v) in o.iter_mut().enumerate().take(p_max + 1).skip(p_min) {
                    let idx = ((period + 1) * comb) as isize - 1 + region;
                    if (0..frame as isize).contains(&idx) {
                        *v += tw[period] * r[idx as usize] / width;
                    }
                }
            }
        }
        let mut o = adaptive_threshold(&o, 8);
        o.iter_mut().take(u_min + 1).for_each(|v| *v = 0.0);
        o.iter_mut().skip(u_max + 1).for_each(|v| *v = 0.0);
        let s: f64 = o.iter().sum();
        if s > 0.0 {
            o.iter_mut().for_each(|v| *v /= s);
        }
        obs.push(o);
        start += hop;
        if start + hop > n {
            break;
        }
    }
    // Viterbi over periods: Gaussian transitions (8 lags at 86 Hz), periods of 28–108 lags there.
    let scale = frame_rate / (44_100.0 / 512.0);
    let sigma = 8.0 * scale;
    let reach = (4.0 * sigma).ceil() as usize;
    let lo = ((28.0 * scale).floor() as usize).saturating_sub(1);
    let hi = (((108.0 * scale).ceil() as usize).saturating_sub(1)).min(hop - 1);
    // The transition weight of a change of `d` lags, for |d| <= reach.
    let gauss: Vec<f64> = (0..=reach)
        .map(|d| (-0.5 * (d as f64 / sigma).powi(2)).exp())
        .collect();
    let norm = |v: &mut Vec<f64>| {
        let s: f64 = v.iter().sum();
        if s > 0.0 {
            v.iter_mut().for_each(|x| *x /= s);
        }
    };
    let mut delta: Vec<f64> = tw.iter().zip(&obs[0]).map(|(a, b)| a * b).collect();
    norm(&mut delta);
    let mut psi: Vec<Vec<usize>> = Vec::with_capacity(obs.len());
    psi.push(vec![0; hop]);
    for o in obs.iter().skip(1) {
        let mut next = vec![0.0f64; hop];
        let mut back = vec![0usize; hop];
        for j in 0..hop {
            let (mut best, mut arg) = (0.0f64, 0usize);
            if j < lo || j > hi {
                back[j] = j;
                continue;
            }
            let (a, b) = (j.saturating_sub(reach).max(lo), (j + reach).min(hi));
            for (i, &d) in delta.iter().enumerate().take(b + 1).skip(a) {
                let v = d * gauss[i.abs_diff(j)];
                if v > best {
                    best = v;
                    arg = i;
                }
            }
            next[j] = best * o[j];
            back[j] = arg;
        }
        norm(&mut next);
        delta = next;
        psi.push(back);
    }
    let mut path = vec![0usize; obs.len()];
    let mut cur = delta
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(b.1))
        .map(|x| x.0)?;
    if delta[cur] <= 0.0 {
        return None;
    }
    for w in (0..obs.len()).rev() {
        path[w] = cur;
        cur = psi[w][cur];
    }
    Some(
        (0..n)
            .map(|t| (path[(t / hop).min(path.len() - 1)] + 1) as f64)
            .collect(),
    )
}

/// One member's beats: times in seconds, `latency` (how late its onset function peaks) earlier
/// than the frames they are placed on.
fn member_times(
    place: &[f32],
    period: &[f64],
    frame_rate: f64,
    latency: f64,
    p: &TrackerParams,
) -> Vec<f64> {
    let frames = dp_beats(place, period, p.tightness);
    let mut out: Vec<f64> = frames
        .iter()
        .map(|&t| {
            let f = if p.refine {
                super::tracker::refine_peak(place, t)
            } else {
                t as f64
            };
            f / frame_rate - latency
        })
        .collect();
    out.dedup_by(|b, a| *b <= *a);
    out
}

/// The members' beat lists (seconds) for a song whose tracker onsets are `on` and full-band
/// onsets `fb` ([`full_band_onsets`]): first the default tracker's own (`base`), then the
/// committee's (see the module).
pub fn members(
    fb: &FullBandOnsets,
    on: &Onsets,
    p: &TrackerParams,
    base: Vec<f64>,
) -> Vec<Vec<f64>> {
    let mut out = vec![base];
    let n = fb.complex.len();
    if n < 4 {
        return out;
    }
    // The tracker's low band at the full band's frame times.
    let low: Vec<f32> = (0..n)
        .map(|j| {
            let x = j as f64 / fb.frame_rate * on.frame_rate;
            let i = x.floor() as usize;
            let f = (x - i as f64) as f32;
            match (on.low.get(i), on.low.get(i + 1)) {
                (Some(&a), Some(&b)) => a + f * (b - a),
                (Some(&a), None) => a,
                _ => 0.0,
            }
        })
        .collect();
    let (d_lo, d_hi) = (p.committee_min_bpm, p.committee_max_bpm);
    let davies = |odf: &[f32]| davies_period(odf, fb.frame_rate, d_lo, d_hi);
    let local = |odf: &[f32]| Some(local_period(odf, fb.frame_rate, p));
    type Tempo<'a> = &'a dyn Fn(&[f32]) -> Option<Vec<f64>>;
    let lat = &p.latency;
    let plan: [(&[f32], Tempo, f64); 6] = [
        (&fb.complex, &davies, lat.complex),
        (&fb.complex, &local, lat.complex),
        (&fb.flux, &davies, lat.flux),
        (&fb.flux, &local, lat.flux),
        (&fb.energy, &local, lat.energy),
        (&fb.hfc, &davies, lat.hfc),
    ];
    for (odf, tempo, latency) in plan {
        let Some(period) = tempo(odf) else { continue };
        if period.len() != n {
            continue;
        }
        let place = weighted_sum(odf, &low, p.committee_low_weight);
        out.push(member_times(&place, &period, fb.frame_rate, latency, p));
    }
    out
}

/// The index of the list that agrees best with the others (mean information gain over the beats
/// after `skip_s` seconds; the first list wins ties).
pub fn most_agreed(lists: &[Vec<f64>], skip_s: f64) -> usize {
    let sum = agreement(lists, skip_s);
    let k = sum.len();
    if k < 3 {
        return 0;
    }
    let mut best = 0;
    for i in 1..k {
        if sum[i] > sum[best] + 1e-12 {
            best = i;
        }
    }
    best
}

/// Each list's summed information gain against all the others, over the beats after `skip_s`
/// seconds.
pub fn agreement(lists: &[Vec<f64>], skip_s: f64) -> Vec<f64> {
    let trimmed: Vec<Vec<f64>> = lists
        .iter()
        .map(|l| l.iter().copied().filter(|&t| t >= skip_s).collect())
        .collect();
    let k = trimmed.len();
    let mut sum = vec![0.0f64; k];
    for a in 0..k {
        for b in a + 1..k {
            let g = super::eval::information_gain(&trimmed[a], &trimmed[b]);
            sum[a] += g;
            sum[b] += g;
        }
    }
    sum
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn upsampling_interpolates_between_frames() {
        assert_eq!(upsample2(&[0.0, 2.0, 4.0]), vec![0.0, 1.0, 2.0, 3.0, 4.0]);
        assert_eq!(upsample2(&[1.0]), vec![1.0]);
    }

    #[test]
    fn the_adaptive_threshold_keeps_only_peaks() {
        let x = [1.0, 1.0, 5.0, 1.0, 1.0];
        let y = adaptive_threshold(&x, 1);
        assert_eq!(y[0], 0.0);
        assert!(y[2] > 2.0);
        assert_eq!(y[1], 0.0);
    }

    #[test]
    fn davies_finds_the_period_of_a_pulse_train() {
        let fr = 86.0;
        // 120 BPM: a pulse every 43 frames, 30 s.
        let odf: Vec<f32> = (0..(30.0 * fr) as usize)
            .map(|i| if i % 43 == 0 { 1.0 } else { 0.01 })
            .collect();
        let per = davies_period(&odf, fr, 40.0, 208.0).unwrap();
        let mid = per[per.len() / 2];
        assert!((mid - 43.0).abs() <= 1.0, "{mid}");
        assert!(davies_period(&vec![0.0; 1000], fr, 40.0, 208.0).is_none());
    }

    #[test]
    fn the_list_most_others_agree_with_wins() {
        let grid = |from: f64, step: f64| -> Vec<f64> {
            (0..60).map(|i| from + step * i as f64).collect()
        };
        let lists = vec![
            grid(0.0, 0.37), // another tempo
            grid(0.0, 0.5),
            grid(0.01, 0.5),
            grid(0.02, 0.5),
        ];
        // The three lists at one tempo corroborate each other; the odd one out never wins.
        assert_ne!(most_agreed(&lists, 0.0), 0);
        // With fewer than three there is no majority: the first (the tracker's own) stands.
        assert_eq!(most_agreed(&lists[..2], 0.0), 0);
    }
}
