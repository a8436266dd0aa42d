//! The metrical level, chosen from the whole song's bar-level periodicity among the levels the
//! committee's members found.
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
}
