//! Beat accuracy, as mir_eval's `beat` module computes it.
//!
//! - [`f_measure`]: beats before 5 s are dropped from both lists, an estimated beat is a hit when it
//!   lies within ±70 ms of a reference beat not matched yet (one-to-one, a maximum matching), and
//!   F = 2PR / (P + R).
//! - [`continuity`]: CMLc, CMLt, AMLc, AMLt of mir_eval's `continuity` (after Hainsworth, and Klapuri,
//!   Eronen & Astola, "Analysis of the meter of acoustic musical signals"): a beat is correct when it
//!   lies within 17.5 % of the beat interval of a reference beat and the interval to its neighbour is
//!   within 17.5 % of the reference interval; "t" counts every correct beat, "c" only the longest run;
//!   "CML" is the annotated metrical level, "AML" also accepts the off-beat, double and half tempo.
//! - [`dancer_f`]: the F-measure at a tempo level a dancer may choose. A dancer may step at half a fast
//!   tempo or at double a slow one, but never on the off-beat: for a reference faster than
//!   [`DANCER_HALF_ABOVE_BPM`], its every-other-beat lists (either phase) count as well; for one slower
//!   than [`DANCER_DOUBLE_BELOW_BPM`], the list with the half-way points added counts as well; the best
//!   F of the lists allowed is the score.
//! - [`information_gain`]: mir_eval's information gain (Davies, Degara & Plumbley, "Evaluation
//!   methods for musical audio beat tracking algorithms", 2009): how far the histogram of beat
//!   errors, each as a fraction of the local beat interval, is from uniform; 1 for two identical
//!   lists, near 0 for unrelated ones, and high for lists at related tempi (double, off-beat), which
//!   is why a committee of trackers can vote with it.
//! - [`median_offset`]: the phase bias F hides: the median signed time of the estimated beats
//!   from the reference beats they match within ±70 ms, at the level [`dancer_f`] chose (a beat
//!   20–30 ms late scores F 1 and still makes a dancer's accents late).

/// mir_eval's default hit window, in seconds.
pub const F_MEASURE_WINDOW_S: f64 = 0.07;
/// mir_eval's `trim_beats` default: beats before this time (seconds) are ignored.
pub const MIN_BEAT_TIME_S: f64 = 5.0;

/// F-measure of `estimated` beat times against `reference` (seconds), mir_eval semantics (see the
/// module). 0 when either list is empty after trimming. The lists need not be sorted.
pub fn f_measure(reference: &[f64], estimated: &[f64]) -> f64 {
    f_measure_with(reference, estimated, F_MEASURE_WINDOW_S, MIN_BEAT_TIME_S)
}

/// [`f_measure`] with an explicit hit window and trim time (seconds).
pub fn f_measure_with(
    reference: &[f64],
    estimated: &[f64],
    window_s: f64,
    min_beat_time_s: f64,
) -> f64 {
    let r = trimmed_sorted(reference, min_beat_time_s);
    let e = trimmed_sorted(estimated, min_beat_time_s);
    if r.is_empty() || e.is_empty() {
        return 0.0;
    }
    let hits = count_matches(&r, &e, window_s) as f64;
    let precision = hits / e.len() as f64;
    let recall = hits / r.len() as f64;
    if precision == 0.0 && recall == 0.0 {
        0.0
    } else {
        2.0 * precision * recall / (precision + recall)
    }
}

fn trimmed_sorted(beats: &[f64], min_t: f64) -> Vec<f64> {
    let mut v: Vec<f64> = beats.iter().copied().filter(|&t| t >= min_t).collect();
    v.sort_by(f64::total_cmp);
    v
}

/// Size of a maximum one-to-one matching between sorted `r` and sorted `e` where a pair matches when
/// `|r - e| <= window`. Every reference beat has a window of the same width, so taking each
/// reference in turn and giving it the earliest free estimate inside its window is optimal (the
/// classic greedy for unit-interval matching), and equals mir_eval's bipartite matching.
fn count_matches(r: &[f64], e: &[f64], window: f64) -> usize {
    let mut j = 0;
    let mut hits = 0;
    for &rt in r {
        // Estimates too early for this reference are too early for every later one.
        while j < e.len() && e[j] < rt && (rt - e[j]).abs() > window {
            j += 1;
        }
        if j < e.len() && (rt - e[j]).abs() <= window {
            hits += 1;
            j += 1;
        }
    }
    hits
}

/// mir_eval's default continuity thresholds (fraction of the beat interval).
pub const CONTINUITY_PHASE_THRESHOLD: f64 = 0.175;
/// mir_eval's default period threshold.
pub const CONTINUITY_PERIOD_THRESHOLD: f64 = 0.175;
/// A reference faster than this (BPM) may also be danced at half its tempo.
pub const DANCER_HALF_ABOVE_BPM: f64 = 150.0;
/// A reference slower than this (BPM) may also be danced at double its tempo.
pub const DANCER_DOUBLE_BELOW_BPM: f64 = 70.0;

/// mir_eval's four continuity scores.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Continuity {
    /// Correct metrical level, longest continuous run.
    pub cml_c: f64,
    /// Correct metrical level, all correct beats.
    pub cml_t: f64,
    /// Any metrical level, longest continuous run.
    pub aml_c: f64,
    /// Any metrical level, all correct beats.
    pub aml_t: f64,
}

/// Every score the benchmark reports for one song.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Scores {
    /// mir_eval's F-measure.
    pub f: f64,
    /// F at a tempo level a dancer may choose ([`dancer_f`]).
    pub dancer_f: f64,
    /// Continuity scores.
    pub continuity: Continuity,
}

/// F, the dancer's F and the continuity scores of `estimated` against `reference`.
pub fn scores(reference: &[f64], estimated: &[f64]) -> Scores {
    Scores {
        f: f_measure(reference, estimated),
        dancer_f: dancer_f(reference, estimated),
        continuity: continuity(reference, estimated),
    }
}

/// The tempo (BPM) of a beat list: 60 over its median interval, 0 for fewer than two beats.
pub fn tempo_bpm(beats: &[f64]) -> f64 {
    let mut d: Vec<f64> = beats
        .windows(2)
        .map(|w| w[1] - w[0])
        .filter(|&d| d > 0.0)
        .collect();
    if d.is_empty() {
        return 0.0;
    }
    d.sort_by(f64::total_cmp);
    let m = d.len() / 2;
    let median = if d.len() % 2 == 1 {
        d[m]
    } else {
        0.5 * (d[m - 1] + d[m])
    };
    60.0 / median
}

/// `beats` with the half-way point inserted between each pair (mir_eval's double-tempo variation:
/// linear interpolation at half indices, so no point after the last beat).
fn doubled(beats: &[f64]) -> Vec<f64> {
    let mut out = Vec::with_capacity(2 * beats.len());
    for (i, &b) in beats.iter().enumerate() {
        out.push(b);
        if let Some(&n) = beats.get(i + 1) {
            out.push(0.5 * (b + n));
        }
    }
    out
}

fn every_other(beats: &[f64], from: usize) -> Vec<f64> {
    beats.iter().skip(from).step_by(2).copied().collect()
}

/// The reference lists a dancer may follow (see the module): the reference itself, and its half
/// (both phases) or double tempo when the reference is fast or slow. Trimmed and sorted first.
pub fn dancer_levels(reference: &[f64]) -> Vec<Vec<f64>> {
    let r = trimmed_sorted(reference, MIN_BEAT_TIME_S);
    let bpm = tempo_bpm(&r);
    let mut levels = vec![r.clone()];
    if bpm > DANCER_HALF_ABOVE_BPM {
        levels.push(every_other(&r, 0));
        levels.push(every_other(&r, 1));
    } else if bpm > 0.0 && bpm < DANCER_DOUBLE_BELOW_BPM {
        levels.push(doubled(&r));
    }
    levels
}

/// The dancer's F-measure: the best [`f_measure`] over [`dancer_levels`] of the reference.
pub fn dancer_f(reference: &[f64], estimated: &[f64]) -> f64 {
    dancer_levels(reference)
        .iter()
        .map(|r| f_measure(r, estimated))
        .fold(0.0, f64::max)
}

/// Bins of the beat-error histogram of [`information_gain`] (mir_eval's default).
pub const INFORMATION_GAIN_BINS: usize = 41;

/// mir_eval's information gain of `estimated` against `reference` (sorted lists, no trimming), in
/// [0, 1]: the larger of the two directions' histogram entropies, as a gain over the uniform
/// histogram. 0 when either list has fewer than two beats.
pub fn information_gain(reference: &[f64], estimated: &[f64]) -> f64 {
    if reference.len() < 2 || estimated.len() < 2 {
        return 0.0;
    }
    let bins = INFORMATION_GAIN_BINS;
    let forward = error_entropy(reference, estimated, bins);
    let backward = error_entropy(estimated, reference, bins);
    let norm = (bins as f64).log2();
    (norm - forward.max(backward)) / norm
}

/// Entropy (bits) of the histogram of the errors of `estimated` against the nearest beat of
/// `reference`, each error a fraction of the reference interval on its side, wrapped to (-½, ½].
/// The interval rule is mir_eval's to the letter, including its first beat: an estimate before
/// the first reference beat is measured against the interval from the last reference beat (the
/// wrap-around of its `reference_beats[closest_beat - 1]`), so the golden vectors agree.
fn error_entropy(reference: &[f64], estimated: &[f64], bins: usize) -> f64 {
    let n = reference.len();
    let mut hist = vec![0usize; bins];
    for &e in estimated {
        // The nearest reference beat, the first of two equally near (numpy's argmin).
        let j = reference.partition_point(|&r| r < e);
        let k = if j == 0 {
            0
        } else if j == n || (e - reference[j - 1]) <= (reference[j] - e) {
            j - 1
        } else {
            j
        };
        let err = e - reference[k];
        let interval = if k == n - 1 {
            0.5 * (reference[n - 1] - reference[n - 2])
        } else if err < 0.0 {
            let before = if k == 0 { n - 1 } else { k - 1 };
            0.5 * (reference[k] - reference[before])
        } else {
            0.5 * (reference[k + 1] - reference[k])
        };
        let x = if interval != 0.0 {
            0.5 * err / interval
        } else {
            0.0
        };
        // numpy's mod(x + 0.5, -1) + 0.5: into (-0.5, 0.5].
        let a = x + 0.5;
        let x = a + (-a).floor() + 0.5;
        let b = (((x + 0.5) * bins as f64).floor() as usize).min(bins - 1);
        hist[b] += 1;
    }
    let total = estimated.len() as f64;
    hist.iter()
        .filter(|&&c| c > 0)
        .map(|&c| {
            let p = c as f64 / total;
            -p * p.log2()
        })
        .sum()
}

/// mir_eval's `continuity` with its default thresholds, after trimming the first 5 s from both
/// lists as its `evaluate` does.
pub fn continuity(reference: &[f64], estimated: &[f64]) -> Continuity {
    continuity_with(
        &trimmed_sorted(reference, MIN_BEAT_TIME_S),
        &trimmed_sorted(estimated, MIN_BEAT_TIME_S),
        CONTINUITY_PHASE_THRESHOLD,
        CONTINUITY_PERIOD_THRESHOLD,
    )
}

/// mir_eval's `continuity` on sorted lists (no trimming), explicit thresholds.
pub fn continuity_with(
    reference: &[f64],
    estimated: &[f64],
    phase_threshold: f64,
    period_threshold: f64,
) -> Continuity {
    if reference.is_empty() || estimated.is_empty() {
        return Continuity::default();
    }
    // True, off-beat, double, half (odd), half (even): mir_eval's order.
    let d = doubled(reference);
    let variations = [
        reference.to_vec(),
        every_other(&d, 1),
        d.clone(),
        every_other(reference, 0),
        every_other(reference, 1),
    ];
    let mut cont = [0.0f64; 5];
    let mut total = [0.0f64; 5];
    for (vi, r) in variations.iter().enumerate() {
        if r.is_empty() {
            continue;
        }
        let (c, t) = continuity_one(r, estimated, phase_threshold, period_threshold);
        cont[vi] = c;
        total[vi] = t;
    }
    Continuity {
        cml_c: cont[0],
        cml_t: total[0],
        aml_c: cont.iter().copied().fold(0.0, f64::max),
        aml_t: total.iter().copied().fold(0.0, f64::max),
    }
}

/// Python's `a[i]` with negative indices counting from the end, as mir_eval relies on.
fn at(a: &[f64], i: isize) -> f64 {
    if i < 0 {
        a[(a.len() as isize + i) as usize]
    } else {
        a[i as usize]
    }
}

/// (continuous, total) accuracy of `e` against one reference variation `r`, as mir_eval's loop body.
fn continuity_one(r: &[f64], e: &[f64], phase_thr: f64, period_thr: f64) -> (f64, f64) {
    let n = r.len().max(e.len());
    let mut used = vec![false; r.len()];
    let mut success = vec![false; n];
    for m in 0..e.len() {
        // Nearest reference (the first of equals, as numpy's argmin).
        let mut nearest = 0;
        let mut min_d = f64::INFINITY;
        for (j, &rt) in r.iter().enumerate() {
            let dd = (e[m] - rt).abs();
            if dd < min_d {
                min_d = dd;
                nearest = j;
            }
        }
        if used[nearest] {
            continue;
        }
        let (mi, ni) = (m as isize, nearest as isize);
        let (phase, period) = if m == 0 || nearest == 0 {
            let ref_iv = if nearest + 1 < r.len() {
                r[nearest + 1] - r[nearest]
            } else {
                r[nearest] - at(r, ni - 1)
            };
            let est_iv = if m + 1 < e.len() {
                e[m + 1] - e[m]
            } else {
                e[m] - at(e, mi - 1)
            };
            if ref_iv == 0.0 {
                (
                    if min_d == 0.0 { 1.0 } else { f64::INFINITY },
                    if est_iv == 0.0 { 0.0 } else { f64::INFINITY },
                )
            } else {
                ((min_d / ref_iv).abs(), (1.0 - est_iv / ref_iv).abs())
            }
        } else {
            let ref_iv = r[nearest] - r[nearest - 1];
            let est_iv = e[m] - e[m - 1];
            ((min_d / ref_iv).abs(), (1.0 - est_iv / ref_iv).abs())
        };
        if phase < phase_thr && period < period_thr {
            used[nearest] = true;
            success[m] = true;
        }
    }
    let mut longest = 0usize;
    let mut run = 0usize;
    for &s in &success {
        if s {
            run += 1;
            longest = longest.max(run);
        } else {
            run = 0;
        }
    }
    let hits = success.iter().filter(|&&s| s).count();
    (longest as f64 / n as f64, hits as f64 / n as f64)
}

/// The signed times `estimated - reference` (seconds) of the pairs of a maximum one-to-one
/// matching within `window` of sorted `r` and sorted `e` (the matching [`count_matches`] counts).
fn matched_offsets(r: &[f64], e: &[f64], window: f64) -> Vec<f64> {
    let mut j = 0;
    let mut out = Vec::new();
    for &rt in r {
        while j < e.len() && e[j] < rt && (rt - e[j]).abs() > window {
            j += 1;
        }
        if j < e.len() && (rt - e[j]).abs() <= window {
            out.push(e[j] - rt);
            j += 1;
        }
    }
    out
}

/// The median signed offset (seconds, positive: the estimates late) of the estimated beats from
/// the reference beats they match within ±[`F_MEASURE_WINDOW_S`], beats before
/// [`MIN_BEAT_TIME_S`] dropped, at the reference level of [`dancer_levels`] where the F-measure
/// is best (the dancer's level, the first of equals); `None` when no beat matches.
pub fn median_offset(reference: &[f64], estimated: &[f64]) -> Option<f64> {
    let e = trimmed_sorted(estimated, MIN_BEAT_TIME_S);
    let levels = dancer_levels(reference);
    let best = levels
        .iter()
        .map(|r| f_measure(r, &e))
        .enumerate()
        .fold((0, f64::NEG_INFINITY), |a, b| if b.1 > a.1 { b } else { a })
        .0;
    median(matched_offsets(&levels[best], &e, F_MEASURE_WINDOW_S))
}

/// The median of `v` (the mean of the middle two for an even count), `None` when empty.
pub fn median(mut v: Vec<f64>) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let m = v.len() / 2;
    Some(if v.len() % 2 == 1 {
        v[m]
    } else {
        0.5 * (v[m - 1] + v[m])
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn the_median_offset_is_the_phase_bias_at_the_dancers_level() {
        let r: Vec<f64> = (0..60).map(|i| i as f64 * 0.5).collect();
        let late: Vec<f64> = r.iter().map(|t| t + 0.025).collect();
        assert!((median_offset(&r, &late).unwrap() - 0.025).abs() < 1e-9);
        let early: Vec<f64> = r.iter().map(|t| t - 0.012).collect();
        assert!((median_offset(&r, &early).unwrap() + 0.012).abs() < 1e-9);
        // Off by more than the window: nothing matches.
        let off: Vec<f64> = r.iter().map(|t| t + 0.25).collect();
        assert_eq!(median_offset(&r, &off), None);
        assert_eq!(median_offset(&r, &[]), None);
        // A fast reference (160 BPM) danced at half its tempo, on its second phase, 10 ms late.
        let fast: Vec<f64> = (0..120).map(|i| i as f64 * 0.375).collect();
        let half: Vec<f64> = fast.iter().skip(1).step_by(2).map(|t| t + 0.010).collect();
        assert!((median_offset(&fast, &half).unwrap() - 0.010).abs() < 1e-9);
    }

    #[test]
    fn perfect_and_empty() {
        let r: Vec<f64> = (0..40).map(|i| i as f64 * 0.5).collect();
        assert_eq!(f_measure(&r, &r), 1.0);
        assert_eq!(f_measure(&r, &[]), 0.0);
        assert_eq!(f_measure(&[], &r), 0.0);
        // Everything before 5 s: nothing is left to compare.
        assert_eq!(f_measure(&[1.0, 2.0], &[1.0, 2.0]), 0.0);
    }

    #[test]
    fn hand_computed_case() {
        // Reference 6, 7, 8, 9 s. Estimates: 6.05 (hit), 7.08 (miss: 80 ms), 8.0 and 8.01 (one hit,
        // one false alarm), 3.0 (trimmed). Hits 2; P = 2/4, R = 2/4, F = 0.5.
        let r = [6.0, 7.0, 8.0, 9.0];
        let e = [3.0, 6.05, 7.08, 8.0, 8.01];
        assert!((f_measure(&r, &e) - 0.5).abs() < 1e-12);
        // Exactly at the window edge counts (mir_eval uses <=).
        assert_eq!(f_measure(&[6.0], &[6.0625]), 1.0);
    }

    #[test]
    fn one_estimate_never_counts_twice() {
        // One estimate between two references within the window of both: one hit only.
        let r = [10.0, 10.1];
        let e = [10.05];
        let p = 1.0;
        let rec = 0.5;
        assert!((f_measure(&r, &e) - 2.0 * p * rec / (p + rec)).abs() < 1e-12);
    }

    #[test]
    fn greedy_finds_the_maximum_matching() {
        // A naive "nearest reference" rule would give 10.0 to 10.06 and leave 9.95 unmatched.
        let r = [10.0, 10.1];
        let e = [9.95, 10.06];
        assert_eq!(f_measure(&r, &e), 1.0);
    }

    #[test]
    fn off_beat_scores_zero() {
        let r: Vec<f64> = (0..100).map(|i| i as f64 * 0.5).collect();
        let e: Vec<f64> = r.iter().map(|t| t + 0.25).collect();
        assert_eq!(f_measure(&r, &e), 0.0);
    }

    fn grid(from: f64, to: f64, period: f64) -> Vec<f64> {
        let n = ((to - from) / period).ceil() as usize;
        (0..n).map(|i| from + i as f64 * period).collect()
    }

    #[test]
    fn continuity_of_a_perfect_track_is_one_everywhere() {
        let r = grid(0.0, 60.0, 0.5);
        let c = continuity(&r, &r);
        assert_eq!((c.cml_c, c.cml_t, c.aml_c, c.aml_t), (1.0, 1.0, 1.0, 1.0));
        assert_eq!(continuity(&r, &[]), Continuity::default());
    }

    #[test]
    fn off_beat_and_double_count_only_at_any_metrical_level() {
        let r = grid(0.0, 60.0, 0.5);
        let off: Vec<f64> = r.iter().map(|t| t + 0.25).collect();
        let c = continuity(&r, &off);
        assert_eq!(c.cml_t, 0.0);
        assert!(c.aml_t > 0.97, "{c:?}");
        let half = every_other(&r, 1);
        let c = continuity(&r, &half);
        assert_eq!(c.cml_t, 0.0);
        assert!(c.aml_t > 0.97, "{c:?}");
    }

    #[test]
    fn a_gap_breaks_the_continuous_run_but_not_the_total() {
        // Beats 5..65 s every 0.5 s with the 20 s around the middle missing from the estimate.
        let r = grid(5.0, 65.0, 0.5);
        let e: Vec<f64> = r
            .iter()
            .copied()
            .filter(|&t| !(30.0..40.0).contains(&t))
            .collect();
        let c = continuity(&r, &e);
        let n = r.len() as f64;
        let first = r.iter().filter(|&&t| t < 30.0).count() as f64;
        let last = r.iter().filter(|&&t| t >= 40.0).count() as f64;
        // The first beat after the gap has a 10.5 s interval to its predecessor: not continuous.
        assert!((c.cml_c - first.max(last - 1.0) / n).abs() < 1e-12, "{c:?}");
        assert!((c.cml_t - (first + last - 1.0) / n).abs() < 1e-12, "{c:?}");
    }

    #[test]
    fn dancer_f_accepts_half_a_fast_tempo_and_double_a_slow_one_but_never_the_off_beat() {
        // 160 BPM: half tempo counts, either phase.
        let fast = grid(0.0, 60.0, 60.0 / 160.0);
        for phase in [0, 1] {
            let e = every_other(&fast, phase);
            assert!(f_measure(&fast, &e) < 0.7);
            assert_eq!(dancer_f(&fast, &e), 1.0);
        }
        // 120 BPM: half tempo does not count.
        let mid = grid(0.0, 60.0, 0.5);
        assert!(dancer_f(&mid, &every_other(&mid, 0)) < 0.7);
        // 60 BPM: double counts.
        let slow = grid(0.0, 60.0, 1.0);
        assert_eq!(dancer_f(&slow, &doubled(&slow)), 1.0);
        assert!(f_measure(&slow, &doubled(&slow)) < 0.7);
        // The off-beat never counts; at a slow tempo it is half of the double-tempo level only.
        for r in [&fast, &mid, &slow] {
            let iv = r[1] - r[0];
            let off: Vec<f64> = r.iter().map(|t| t + iv / 2.0).collect();
            if r == &slow {
                assert!(dancer_f(r, &off) < 0.7);
            } else {
                assert_eq!(dancer_f(r, &off), 0.0);
            }
        }
    }

    #[test]
    fn doubled_interpolates_half_way() {
        assert_eq!(doubled(&[0.0, 1.0, 3.0]), vec![0.0, 0.5, 1.0, 2.0, 3.0]);
        assert_eq!(doubled(&[]), Vec::<f64>::new());
        assert_eq!(tempo_bpm(&[0.0, 0.5, 1.0]), 120.0);
    }

    /// Maximum matching by brute force (augmenting paths), to check the greedy.
    fn max_matching(r: &[f64], e: &[f64], w: f64) -> usize {
        fn try_kuhn(
            i: usize,
            adj: &[Vec<usize>],
            seen: &mut [bool],
            owner: &mut [Option<usize>],
        ) -> bool {
            for &j in &adj[i] {
                if !seen[j] {
                    seen[j] = true;
                    if owner[j].is_none() || try_kuhn(owner[j].unwrap(), adj, seen, owner) {
                        owner[j] = Some(i);
                        return true;
                    }
                }
            }
            false
        }
        let adj: Vec<Vec<usize>> = r
            .iter()
            .map(|&rt| (0..e.len()).filter(|&j| (rt - e[j]).abs() <= w).collect())
            .collect();
        let mut owner = vec![None; e.len()];
        (0..r.len())
            .filter(|&i| try_kuhn(i, &adj, &mut vec![false; e.len()], &mut owner))
            .count()
    }

    proptest! {
        #[test]
        fn greedy_equals_bipartite_matching(
            mut r in proptest::collection::vec(0.0f64..3.0, 0..25),
            mut e in proptest::collection::vec(0.0f64..3.0, 0..25),
        ) {
            r.sort_by(f64::total_cmp);
            e.sort_by(f64::total_cmp);
            prop_assert_eq!(count_matches(&r, &e, 0.07), max_matching(&r, &e, 0.07));
        }

        #[test]
        fn f_is_symmetric_and_bounded(
            r in proptest::collection::vec(0.0f64..30.0, 0..40),
            e in proptest::collection::vec(0.0f64..30.0, 0..40),
        ) {
            let f = f_measure(&r, &e);
            prop_assert!((0.0..=1.0).contains(&f));
            prop_assert!((f - f_measure(&e, &r)).abs() < 1e-12);
            let d = dancer_f(&r, &e);
            prop_assert!(d >= f - 1e-12 && d <= 1.0);
            let c = continuity(&r, &e);
            for x in [c.cml_c, c.cml_t, c.aml_c, c.aml_t] {
                prop_assert!((0.0..=1.0).contains(&x));
            }
            prop_assert!(c.cml_c <= c.cml_t + 1e-12 && c.cml_t <= c.aml_t + 1e-12 && c.aml_c <= c.aml_t + 1e-12);
        }
    }
}
