//! Two whole-song checks on the committee's beats: the metrical level, chosen from the bar-level
//! periodicity among the levels the committee's members found ([`choose_level`]), and the phase
//! where the drums say nothing, from where the harmony changes ([`harmonic_change_ratio`]); and,
//! after them, the phase decided bar by bar ([`sectioned_phase`]).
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
//! The bar comb favours a dotted-quarter pulse that runs across the bar lines (a hemiola: three
//! bars of four beats are two of its bars), so a second check reads the harmony
//! ([`harmony_level`]): when the chosen level's chords change more between its beats than at them
//! ([`harmonic_change_ratio`], as the phase check below reads it), a member at a level 1.2–1.8
//! times faster or slower whose chords change on its beats takes over, and so does one at twice
//! the tempo of a slow chosen level (a half level off the song's grid).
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

//!
//! ## The phase, bar by bar
//!
//! A passage whose kick and bass leave the beat (a phrase of pushes, an off-beat-accented middle
//! section) can take the committee's beats onto the "and" for its length and back after it, and a
//! whole-song check cannot mend a passage: the rest of the song outvotes it. [`sectioned_phase`]
//! reads, bar by bar, the evidence that stays on the beat there (the chords changing at the bar
//! line; the snare and the melody's attacks in the high-frequency content, read against the song's
//! own typical bar), and moves a stretch half a beat only where its evidence, summed, outweighs the
//! cost of changing the phase into it and out of it (a two-state Viterbi path): the hysteresis
//! that keeps one odd bar from moving. The kick is not read there: in such passages it is the
//! thing that misleads. A move is realized as one beat of one and a half at each end.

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

/// Which of `lists` (beat times, seconds) to take after [`choose_level`] took `chosen`, from the
/// harmony: `chosen`, unless its chroma changes more than `chosen_above` times as much half-way
/// between its beats as at them ([`harmonic_change_ratio`] on `x`, at `rate` Hz) and a member at a
/// level 1.2–1.8 times faster or slower (4:3, 3:2; not an octave) measures below `member_below`
/// (its chords change on its beats); among those, the one with the most `agreement`. Chords and
/// bass notes change on the beat, and fall across the beats of a level two thirds or three
/// quarters as fast (a dotted-quarter pulse across the bar lines). A `chosen` list slower than
/// `double_below_bpm` also gives way so to a member at twice its tempo (within 5 %): a half level
/// whose chords change between its beats is off the song's grid. `chosen_above` or
/// `member_below` ≤ 0 turns it off.
#[allow(clippy::too_many_arguments)]
pub fn harmony_level(
    lists: &[Vec<f64>],
    agreement: &[f64],
    chosen: usize,
    x: &[f32],
    rate: f64,
    chosen_above: f64,
    member_below: f64,
    double_below_bpm: f64,
) -> usize {
    if member_below <= 0.0 || chosen_above <= 0.0 || chosen >= lists.len() {
        return chosen;
    }
    let lags: Vec<f64> = lists.iter().map(|l| median_lag(l, 1.0)).collect();
    let base = lags[chosen];
    let slow = base > 0.0 && 60.0 / base < double_below_bpm;
    let other = |l: f64| {
        let r = if l > base { l / base } else { base / l };
        l > 0.0 && ((1.2..=1.8).contains(&r) || (slow && (base / l - 2.0).abs() <= 0.1))
    };
    if base <= 0.0
        || !lags.iter().any(|&l| other(l))
        || harmonic_change_ratio(&lists[chosen], x, rate) <= chosen_above
    {
        return chosen;
    }
    let mut best = chosen;
    for (k, &l) in lags.iter().enumerate() {
        if other(l)
            && (best == chosen || agreement[k] > agreement[best])
            && (f64::MIN_POSITIVE..member_below)
                .contains(&harmonic_change_ratio(&lists[k], x, rate))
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

/// The chroma change (1 − the cosine of successive half-beat segments' chroma) across each beat
/// and across each midpoint of `times` (seconds), on `x` at `rate` Hz: entry `i` of the first is
/// across beat `i + 1`, of the second across the midpoint after beat `i + 1` (`times.len() − 2`
/// each); `None` with fewer than three beats or nothing to read.
pub fn harmonic_changes(times: &[f64], x: &[f32], rate: f64) -> Option<(Vec<f64>, Vec<f64>)> {
    let seg = chroma_segments(times, x, rate)?;
    // Across beat i (i >= 1): segments 2i-1 and 2i; across midpoint i: 2i and 2i+1.
    // The segments' chroma have unit length (or are zero).
    let d = |a: &[f32; 12], b: &[f32; 12]| {
        1.0 - a.iter().zip(b).map(|(x, y)| x * y).sum::<f32>() as f64
    };
    let at: Vec<f64> = (1..times.len() - 1)
        .map(|i| d(&seg[2 * i - 1], &seg[2 * i]))
        .collect();
    let mid: Vec<f64> = (1..times.len() - 1)
        .map(|i| d(&seg[2 * i], &seg[2 * i + 1]))
        .collect();
    Some((at, mid))
}

/// 1 − the cosine of two chroma vectors.
pub fn chroma_distance(a: &[f32; 12], b: &[f32; 12]) -> f64 {
    let dot: f32 = a.iter().zip(b).map(|(x, y)| x * y).sum();
    let na: f32 = a.iter().map(|x| x * x).sum::<f32>().sqrt();
    let nb: f32 = b.iter().map(|x| x * x).sum::<f32>().sqrt();
    if na <= 0.0 || nb <= 0.0 {
        return 0.0;
    }
    1.0 - (dot / (na * nb)) as f64
}

/// The chroma of each half-beat segment of `times` (beat to midpoint, midpoint to the next
/// beat), two per interval; `None` with fewer than three beats or nothing to read.
pub fn chroma_segments(times: &[f64], x: &[f32], rate: f64) -> Option<Vec<[f32; 12]>> {
    if times.len() < 3 || x.is_empty() {
        return None;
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
        return None;
    }
    let mut seg = Vec::with_capacity(2 * times.len());
    for w in times.windows(2) {
        let m = 0.5 * (w[0] + w[1]);
        seg.push(chroma_at(&mut stft, &pc, x, rate, 0.5 * (w[0] + m)));
        seg.push(chroma_at(&mut stft, &pc, x, rate, 0.5 * (m + w[1])));
    }
    Some(seg)
}

/// How much more the harmony changes half-way between the beats `times` (seconds) than at them:
/// the chroma of each half-beat segment of `x` (at `rate` Hz) against the next, the change across
/// the midpoints over the change across the beats (the larger of all beats and of the strongest of
/// every four, as [`super::tracker::off_beat_ratio`] counts the kick). About 1 when the harmony
/// says nothing, below 1 when chords and bass notes change on the beats.
pub fn harmonic_change_ratio(times: &[f64], x: &[f32], rate: f64) -> f64 {
    if times.len() < 9 {
        return 0.0;
    }
    let Some((at, mid)) = harmonic_changes(times, x, rate) else {
        return 0.0;
    };
    let ratio = |a: f64, m: f64| m / a.max(1e-12);
    let bar_max = |v: &[f64]| -> f64 {
        v.chunks_exact(4)
            .map(|c| c.iter().copied().fold(0.0, f64::max))
            .sum()
    };
    let every = ratio(at.iter().sum(), mid.iter().sum());
    every.max(ratio(bar_max(&at), bar_max(&mid)))
}

/// The phase decided section by section ([`super::tracker::TrackerParams::section_phase_cost`]):
/// `times` (seconds, the whole-song checks done) with every stretch of bars whose evidence says
/// its beats are on the "and" moved half a beat, on a song whose beats elsewhere are right.
///
/// The evidence is read bar by bar (four beats), from two sources that stay on the beat when the
/// kick and the bass leave it (a phrase of pushes, an off-beat-accented passage):
/// - the harmony: the largest chroma change across the bar's midpoints against the largest
///   across its beats, as a log ratio, from half-beat segments and from whole-beat segments
///   ([`chroma_segments`]; the chords change at the bar line, on a beat);
/// - the high-frequency content (the committee's [`super::committee::FullBandOnsets::hfc`]: the
///   snare and the melody's attacks): how much more of it is half-way through the bar's intervals
///   than at their beats, over its mean over the song, signed so that the song's own typical bar
///   reads negative (an off-beat snare song's high band is on the "and" throughout, and its beats
///   are right), and only where that typical bar is clear (its median at least
///   [`SECTION_HFC_CLEAR`]).
///
/// The bars' evidence (the high band's plus half the harmony's) is the emission of a two-state
/// Viterbi path (the beats as they are, or moved half a beat) whose every change of state costs
/// `cost`: a stretch is moved only when its evidence, summed, outweighs its changes (two, or one
/// for a stretch that runs to the song's start or end). A move is
/// realized as one beat of one and a half (the beat before the stretch is followed by the first
/// beat moved, and the first beat after it is dropped), never as a doubled or a missing beat.
/// The moved beats sit at the fraction of their intervals (0.35–0.65) where the onsets are
/// strongest over the stretch (the "and" of a swung beat is not half-way).
pub fn sectioned_phase(
    times: Vec<f64>,
    on: &super::tracker::Onsets,
    fb: Option<&super::committee::FullBandOnsets>,
    cost: f64,
) -> Vec<f64> {
    const BAR: usize = 4;
    let n = times.len();
    let Some(fb) = fb else { return times };
    if cost <= 0.0 || n < 4 * BAR + 1 || fb.hfc.is_empty() {
        return times;
    }
    let Some(seg) = chroma_segments(&times, &on.tonal, on.tonal_rate) else {
        return times;
    };
    let intervals = n - 1;
    // The high band half-way through each interval against at its first beat.
    let hfc = &fb.hfc;
    let last = hfc.len() - 1;
    let frame = |t: f64| ((t * fb.frame_rate).round().max(0.0) as usize).min(last);
    let mean = hfc.iter().map(|&v| v as f64).sum::<f64>() / hfc.len() as f64;
    if mean <= 1e-12 {
        return times;
    }
    let high: Vec<f64> = times
        .windows(2)
        .map(|w| {
            let r = ((w[1] - w[0]) * fb.frame_rate / 8.0).round() as usize;
            let a = super::tracker::peak_near(hfc, frame(w[0]), r);
            let m = super::tracker::peak_near(hfc, frame(0.5 * (w[0] + w[1])), r);
            (m - a) / mean
        })
        .collect();
    // The chroma change across beat i and across midpoint i, from half-beat and whole-beat
    // segments (0 where a segment is missing).
    let half = |i: usize| -> (f64, f64) {
        if i == 0 || 2 * i + 1 >= seg.len() {
            return (0.0, 0.0);
        }
        (
            chroma_distance(&seg[2 * i - 1], &seg[2 * i]),
            chroma_distance(&seg[2 * i], &seg[2 * i + 1]),
        )
    };
    let sum = |a: &[f32; 12], b: &[f32; 12]| -> [f32; 12] {
        let mut c = *a;
        c.iter_mut().zip(b).for_each(|(x, y)| *x += y);
        c
    };
    let whole = |i: usize| -> (f64, f64) {
        if i == 0 || 2 * i + 2 >= seg.len() {
            return (0.0, 0.0);
        }
        (
            chroma_distance(
                &sum(&seg[2 * i - 2], &seg[2 * i - 1]),
                &sum(&seg[2 * i], &seg[2 * i + 1]),
            ),
            chroma_distance(
                &sum(&seg[2 * i - 1], &seg[2 * i]),
                &sum(&seg[2 * i + 1], &seg[2 * i + 2]),
            ),
        )
    };
    let median_interval = median_lag(&times, 1.0);
    let bars = intervals / BAR;
    let mut harmony = Vec::with_capacity(bars);
    let mut band = Vec::with_capacity(bars);
    for b in 0..bars {
        let r = b * BAR..(b + 1) * BAR;
        // A bar across a pause (a fermata, a gap) says nothing.
        if r.clone()
            .any(|i| times[i + 1] - times[i] > 1.5 * median_interval)
        {
            harmony.push(0.0);
            band.push(f64::NAN);
            continue;
        }
        let max = |f: &dyn Fn(usize) -> (f64, f64)| {
            r.clone()
                .map(f)
                .fold((0.0f64, 0.0f64), |(a, m), (x, y)| (a.max(x), m.max(y)))
        };
        let (ha, hm) = max(&half);
        let (wa, wm) = max(&whole);
        harmony.push(((hm + 0.05) / (ha + 0.05)).ln() + ((wm + 0.02) / (wa + 0.02)).ln());
        band.push(high[r].iter().sum::<f64>() / BAR as f64);
    }
    let mut typical: Vec<f64> = band.iter().copied().filter(|v| v.is_finite()).collect();
    if typical.len() < 4 {
        return times;
    }
    typical.sort_by(f64::total_cmp);
    let med = typical[typical.len() / 2];
    let sign = if med.abs() >= SECTION_HFC_CLEAR {
        -med.signum()
    } else {
        0.0
    };
    let evidence: Vec<f64> = (0..bars)
        .map(|b| {
            let h = if band[b].is_finite() {
                sign * band[b]
            } else {
                0.0
            };
            h + 0.5 * harmony[b]
        })
        .collect();
    let moved = two_state_path(&evidence, cost);
    if !moved.iter().any(|&m| m) {
        return times;
    }
    // Beat i is moved with its bar (the last, partial bar's beats go with the bar before).
    let is_moved = |i: usize| moved[(i / BAR).min(bars - 1)];
    // Where in the moved intervals the onsets are strongest.
    let all_last = on.all.len().saturating_sub(1);
    let on_frame = |t: f64| ((t * on.frame_rate).round().max(0.0) as usize).min(all_last);
    let frac = (35..=65)
        .map(|k| k as f64 / 100.0)
        .map(|f| {
            let s: f64 = (0..n)
                .filter(|&i| is_moved(i) && i + 1 < n)
                .map(|i| {
                    super::tracker::peak_near(
                        &on.all,
                        on_frame(times[i] + f * interval(&times, i)),
                        1,
                    )
                })
                .sum();
            (f, s)
        })
        .fold((0.5, f64::MIN), |a, b| if b.1 > a.1 { b } else { a })
        .0;
    let moved_beats: Vec<bool> = (0..n).map(is_moved).collect();
    moved_by(&times, &moved_beats, frac)
}

/// `times` with each beat `i` where `moved[i]` moved `frac` of its interval on (the last beat by
/// the interval before it), and the first beat after each moved stretch dropped: a stretch moved
/// half a beat begins and ends with one beat of one and a half, never a doubled beat.
pub fn moved_by(times: &[f64], moved: &[bool], frac: f64) -> Vec<f64> {
    let n = times.len().min(moved.len());
    let mut out = Vec::with_capacity(n);
    for i in 0..n {
        if moved[i] {
            out.push(times[i] + frac * interval(&times[..n], i));
        } else if i > 0 && moved[i - 1] {
            // The first beat after a moved stretch would come half a beat after the last moved
            // one: it is dropped, so that the return is one long beat.
            continue;
        } else {
            out.push(times[i]);
        }
    }
    out
}

/// The interval from beat `i` of `times` to the next (from the one before for the last beat; 0
/// for a lone beat).
fn interval(times: &[f64], i: usize) -> f64 {
    if i + 1 < times.len() {
        times[i + 1] - times[i]
    } else if i > 0 {
        times[i] - times[i - 1]
    } else {
        0.0
    }
}

/// The high band's typical bar must read at least this far from even (its median, in means of
/// the band over the song) for [`sectioned_phase`] to count it.
pub const SECTION_HFC_CLEAR: f64 = 0.5;

/// The best path of two states (false: as they are, true: moved) through `evidence` (for the
/// moved state, per step), each change of state costing `cost`, starting unmoved (moving at the
/// start costs one change).
fn two_state_path(evidence: &[f64], cost: f64) -> Vec<bool> {
    let n = evidence.len();
    let (mut s0, mut s1) = (0.0f64, -cost);
    let mut back: Vec<(bool, bool)> = Vec::with_capacity(n);
    for &e in evidence {
        // Into state 0 from 0 or 1; into state 1 from 1 or 0.
        let (n0, b0) = if s0 >= s1 - cost {
            (s0, false)
        } else {
            (s1 - cost, true)
        };
        let (n1, b1) = if s1 >= s0 - cost {
            (s1, true)
        } else {
            (s0 - cost, false)
        };
        back.push((b0, b1));
        s0 = n0;
        s1 = n1 + e;
    }
    let mut state = s1 > s0;
    let mut path = vec![false; n];
    for i in (0..n).rev() {
        path[i] = state;
        state = if state { back[i].1 } else { back[i].0 };
    }
    path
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
    fn a_stretch_moves_only_on_evidence_that_outweighs_two_changes() {
        // Weak evidence, or a short strong burst, leaves the beats as they are.
        assert!(two_state_path(&[0.15; 12], 2.0).iter().all(|&m| !m));
        // Evidence to the end that outweighs the one change into it moves the end.
        let mut end = vec![-1.0; 12];
        for e in &mut end[8..] {
            *e = 1.0;
        }
        assert_eq!(
            two_state_path(&end, 2.0),
            (0..12).map(|i| i >= 8).collect::<Vec<_>>()
        );
        let mut burst = vec![-1.0; 12];
        burst[5] = 3.0;
        assert!(two_state_path(&burst, 2.0).iter().all(|&m| !m));
        // A stretch whose evidence sums past two changes moves, and only it.
        let mut stretch = vec![-1.0; 12];
        for e in &mut stretch[4..8] {
            *e = 1.5;
        }
        let path = two_state_path(&stretch, 2.0);
        assert_eq!(
            path,
            (0..12).map(|i| (4..8).contains(&i)).collect::<Vec<_>>()
        );
        assert!(two_state_path(&[], 2.0).is_empty());
    }

    #[test]
    fn a_moved_stretch_begins_and_ends_with_one_long_beat() {
        let times: Vec<f64> = (0..20).map(|i| i as f64 * 0.5).collect();
        let moved: Vec<bool> = (0..20).map(|i| (6..12).contains(&i)).collect();
        let out = moved_by(&times, &moved, 0.5);
        let gaps: Vec<f64> = out.windows(2).map(|w| w[1] - w[0]).collect();
        // One beat fewer (the one after the stretch), every interval a beat but the two joins,
        // which are a beat and a half: no doubled beat, no missing one.
        assert_eq!(out.len(), times.len() - 1);
        let long: Vec<usize> = (0..gaps.len())
            .filter(|&i| (gaps[i] - 0.75).abs() < 1e-9)
            .collect();
        assert_eq!(long, vec![5, 11], "{gaps:?}");
        assert!(gaps
            .iter()
            .enumerate()
            .all(|(i, g)| long.contains(&i) || (g - 0.5).abs() < 1e-9));
        // The moved beats are half-way between the old ones.
        assert!((out[6] - 3.25).abs() < 1e-9 && (out[11] - 5.75).abs() < 1e-9);
        assert_eq!(moved_by(&times, &[false; 20], 0.5), times);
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
