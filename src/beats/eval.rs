//! Beat accuracy, as mir_eval's `beat.evaluate` computes its F-measure: beats before 5 s are
//! dropped from both lists, an estimated beat is a hit when it lies within ±70 ms of a reference beat
//! not matched yet (one-to-one, a maximum matching), and F = 2PR / (P + R).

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

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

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
        }
    }
}
