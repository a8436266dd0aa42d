//! Two whole-song checks on the committee's beats: the metrical level, chosen from the bar-level
//! periodicity among the levels the committee's members found ([`choose_level`]), and the phase
//! where the drums say nothing, from where the harmony changes ([`harmonic_change_ratio`]).
//!
//! ## The metrical level
//!
//! The committee ([`super::committee`]) votes by mutual agreement, but its members are not
//! independent: members that share a tempo model (the local comb, or Davies & Plumbley's comb bank)
//! tend to make the same mistake together, and four members at 133 BPM outvote three at 100 on a
//! song whose dotted-eighth figures repeat every 0.45 s. What the wrong level lacks is the bar: a
//! song repeats itself every bar and every phrase, so the onsets' autocorrelation over the whole
//! song peaks at four, eight, twelve and sixteen beats of the true period, while four beats of a
//! dotted-eighth period (three true beats) fall across the bar lines. This is the measure of the
//! metre's periodicity that Gouyon & Herrera ("Determination of the meter of musical audio signals:
//! seeking recurrences in beat segment descriptors", 2003) and Klapuri, Eronen & Astola ("Analysis
//! of the meter of acoustic musical signals", 2006) read at the bar level rather than the beat's.
//!
//! The check only arbitrates between levels the members found that are not octaves of each other
//! (a ratio of 1.2–1.8 either way: 4:3, 3:2): between a level and its double the bar comb cannot
//! tell (the multiples of the one are half the multiples of the other), and the dancer's measure
//! forgives those anyway. It switches only when the other level's bar evidence exceeds the chosen
//! level's by `TrackerParams::level_ratio` (1.5; on the tuning halves the one switch measured 1.9,
//! the nearest non-switch 1.08).
//!
//! ## The phase, from the harmony
//!
//! Chords and bass notes change on the beat far more often than on the "and" (Goto & Muraoka,
//! "Real-time beat tracking for drumless audio signals: chord change detection for musical
//! decisions", 1999, build a beat tracker on that). The measure is Harte, Sandler & Gasser's idea
//! ("Detecting harmonic change in musical audio", 2006), the distance between successive chroma
//! vectors, read only where it matters: the chroma (80–1300 Hz folded to 12 pitch classes, from
//! one 186-ms Hann window on a copy decimated to 2.8 kHz) of each half-beat segment, compared
//! across every beat and across every midpoint. Two FFTs a beat: about 1 % of the analysis.
//!
//! The tracker consults it only when the kick says nothing either way
//! ([`super::tracker::off_beat_ratio`] within a factor `phase_ratio` of 1): there, a song whose
//! chroma changes 1.5 times more across the midpoints than across the beats has its beats moved
//! half a beat. On the tuning halves, right answers with an even kick measured at most 1.13 and
//! the off-beat locks of the generator's harmony-led songs (kick even, snare on the "and") 2.5–9.

use super::tracker::autocorrelation;

/// The largest `acf` within 2 % (at least one lag) of lag `l`.
pub fn acf_peak(acf: &[f64], l: f64) -> f64 {
    let c = l.round() as usize;
    let w = ((l * 0.02).round() as usize).max(1);
    (c.saturating_sub(w)..=c + w)
        .filter_map(|i| acf.get(i).copied())
        .fold(0.0, f64::max)
}

/// The bar-level evidence for a beat period of `lag` frames: the mean of the autocorrelation's
/// peaks at 4, 8, 12 and 16 periods.
pub fn bar_evidence(acf: &[f64], lag: f64) -> f64 {
    [4.0, 8.0, 12.0, 16.0]
        .iter()
        .map(|&k| acf_peak(acf, k * lag))
        .sum::<f64>()
        / 4.0
}

/// The median interval of `times` (seconds), in frames at `frame_rate`; 0 with fewer than two.
pub fn median_lag(times: &[f64], frame_rate: f64) -> f64 {
    let mut d: Vec<f64> = times.windows(2).map(|w| w[1] - w[0]).collect();
    if d.is_empty() {
        return 0.0;
    }
    d.sort_by(f64::total_cmp);
    d[d.len() / 2] * frame_rate
}

/// Which of `lists` (beat times, seconds) to take: `chosen` (the committee's pick), unless a member
/// at a level 1.2–1.8 times faster or slower has more than `ratio` times its bar-level evidence on
/// `onset` (frames at `frame_rate`); among those, the one with the most `agreement`.
pub fn choose_level(
    lists: &[Vec<f64>],
    agreement: &[f64],
    chosen: usize,
    onset: &[f32],
    frame_rate: f64,
    ratio: f64,
) -> usize {
    let lags: Vec<f64> = lists.iter().map(|l| median_lag(l, frame_rate)).collect();
    let base = lags[chosen];
    let other = |l: f64| {
        let r = if l > base { l / base } else { base / l };
        l > 0.0 && (1.2..=1.8).contains(&r)
    };
    if base <= 0.0 || ratio <= 0.0 || !lags.iter().any(|&l| other(l)) {
        return chosen;
    }
    let max_lag = (16.5 * lags.iter().copied().fold(0.0, f64::max)).ceil() as usize;
    if max_lag >= onset.len() {
        return chosen;
    }
    let acf = autocorrelation(onset, max_lag);
    let own = bar_evidence(&acf, base);
    let mut best = chosen;
    for (k, &l) in lags.iter().enumerate() {
        if other(l)
            && bar_evidence(&acf, l) > ratio * own
            && (best == chosen || agreement[k] > agreement[best])
        {
            best = k;
        }
    }
    best
}

/// The chroma (12 pitch classes, 80–1300 Hz, unit length) of `x` (at `rate` Hz) in a Hann window
/// of `n` samples centred at `t` seconds.
fn chroma_at(
    stft: &mut super::tracker::HannStft,
    pc: &[(usize, usize)],
    x: &[f32],
    rate: f64,
    t: f64,
) -> [f32; 12] {
    let n = stft.window.len();
    let spec = stft.frame(x, (t * rate).round() as isize - n as isize / 2);
    let mut c = [0.0f32; 12];
    for &(bin, class) in pc {
        c[class] += spec[bin].norm();
    }
    let norm = c.iter().map(|v| v * v).sum::<f32>().sqrt();
    if norm > 0.0 {
        c.iter_mut().for_each(|v| *v /= norm);
    }
    c
}

/// How much more the harmony changes half-way between the beats `times` (seconds) than at them:
/// the chroma of each half-beat segment of `x` (at `rate` Hz) against the next, the change across
/// the midpoints over the change across the beats (the larger of all beats and of the strongest of
/// every four, as [`super::tracker::off_beat_ratio`] counts the kick). About 1 when the harmony
/// says nothing, below 1 when chords and bass notes change on the beats.
pub fn harmonic_change_ratio(times: &[f64], x: &[f32], rate: f64) -> f64 {
    if times.len() < 9 || x.is_empty() {
        return 0.0;
    }
    let n = ((0.18 * rate).round() as usize).next_power_of_two().max(16);
    let mut stft = super::tracker::HannStft::new(n);
    let bin_hz = rate / n as f64;
    let pc: Vec<(usize, usize)> = (1..n / 2)
        .filter_map(|b| {
            let f = b as f64 * bin_hz;
            (80.0..=1300.0).contains(&f).then(|| {
                let midi = 69.0 + 12.0 * (f / 440.0).log2();
                (b, (midi.round() as i64).rem_euclid(12) as usize)
            })
        })
        .collect();
    if pc.is_empty() {
        return 0.0;
    }
    // Half-beat segments: beat to midpoint, midpoint to the next beat.
    let mut seg = Vec::with_capacity(2 * times.len());
    for w in times.windows(2) {
        let m = 0.5 * (w[0] + w[1]);
        seg.push(chroma_at(&mut stft, &pc, x, rate, 0.5 * (w[0] + m)));
        seg.push(chroma_at(&mut stft, &pc, x, rate, 0.5 * (m + w[1])));
    }
    let d = |a: &[f32; 12], b: &[f32; 12]| {
        1.0 - a.iter().zip(b).map(|(x, y)| x * y).sum::<f32>() as f64
    };
    // Across beat i (i >= 1): segments 2i-1 and 2i; across midpoint i: 2i and 2i+1.
    let at: Vec<f64> = (1..times.len() - 1)
        .map(|i| d(&seg[2 * i - 1], &seg[2 * i]))
        .collect();
    let mid: Vec<f64> = (1..times.len() - 1)
        .map(|i| d(&seg[2 * i], &seg[2 * i + 1]))
        .collect();
    let ratio = |a: f64, m: f64| m / a.max(1e-12);
    let bar_max = |v: &[f64]| -> f64 {
        v.chunks_exact(4)
            .map(|c| c.iter().copied().fold(0.0, f64::max))
            .sum()
    };
    let every = ratio(at.iter().sum(), mid.iter().sum());
    every.max(ratio(bar_max(&at), bar_max(&mid)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_bar_decides_between_a_beat_and_a_dotted_eighth() {
        // 100 frames a beat, four-beat bars: a strong downbeat, and a figure every 75 frames
        // (a dotted eighth) that restarts at every bar line, so it repeats at 75 but not at 300.
        let n = 6_000;
        let mut onset = vec![0.0f32; n];
        for bar in (0..n).step_by(400) {
            onset[bar] += 2.0;
            for b in (0..400).step_by(100) {
                if bar + b < n {
                    onset[bar + b] += 0.5;
                }
            }
            for f in (0..400).step_by(75) {
                if bar + f < n {
                    onset[bar + f] += 1.0;
                }
            }
        }
        let grid = |lag: f64| -> Vec<f64> { (0..70).map(|i| i as f64 * lag / 100.0).collect() };
        let lists = vec![grid(75.0), grid(75.0), grid(100.0)];
        let agreement = [2.0, 2.0, 1.0];
        assert_eq!(choose_level(&lists, &agreement, 0, &onset, 100.0, 1.5), 2);
        // Off, or with only octaves on offer, the committee's pick stands.
        assert_eq!(choose_level(&lists, &agreement, 0, &onset, 100.0, 0.0), 0);
        let octaves = vec![grid(100.0), grid(200.0), grid(50.0)];
        assert_eq!(choose_level(&octaves, &agreement, 0, &onset, 100.0, 1.5), 0);
    }

    #[test]
    fn the_harmony_says_where_the_beat_is() {
        // 2 beats a second at 2756.25 Hz: a new chord (a sine pair) on every beat, held through it.
        let rate = 2756.25;
        let notes = [
            (220.0, 277.2),
            (293.7, 370.0),
            (246.9, 311.1),
            (329.6, 415.3),
        ];
        let x: Vec<f32> = (0..(20.0 * rate) as usize)
            .map(|i| {
                let t = i as f64 / rate;
                let (a, b) = notes[(t / 0.5) as usize % 4];
                let tau = std::f64::consts::TAU;
                ((tau * a * t).sin() + (tau * b * t).sin()) as f32
            })
            .collect();
        let on: Vec<f64> = (1..38).map(|i| i as f64 * 0.5).collect();
        let and: Vec<f64> = on.iter().map(|t| t + 0.25).collect();
        assert!(harmonic_change_ratio(&on, &x, rate) < 0.5);
        assert!(harmonic_change_ratio(&and, &x, rate) > 2.0);
        assert_eq!(harmonic_change_ratio(&on[..4], &x, rate), 0.0);
    }
}
