//! What a plan achieves, measured on the choreography itself (not on what a search believed), and
//! the score the searches maximise.

use super::{Choreography, Segment, SynthOptions};
use crate::beats::BeatTrack;
use crate::mocap::MotionGraph;
use serde::{Deserialize, Serialize};

/// The measures of a plan (the `danced plan --json` fields).
///
/// A *move* of the dance is an instant at which some body part's move plays (moves of several parts
/// at one frame count once), after time-warping, within the song. The move at a figure's last frame
/// is the next figure's first; it counts only for the last figure.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PlanMetrics {
    /// Beats of the song.
    pub song_beats: usize,
    /// Beats with a dance move within the match window (±50 ms).
    pub matched_beats: usize,
    /// `song_beats − matched_beats`.
    pub missed_beats: usize,
    /// Dance moves within the song.
    pub moves: usize,
    /// Dance moves within the match window of some beat.
    pub matched_moves: usize,
    /// Beats inside the span the dance covers.
    pub coverage_beats: usize,
    /// The part of the song's duration the dance covers, in [0, 1].
    pub coverage_fraction: f64,
    /// Duration-weighted mean of |speed − 1| over the dance.
    pub avg_speed_deviation: f64,
    /// Figures used at least once.
    pub distinct_figures: usize,
    /// Shannon entropy of figure use (by segment count), bits.
    pub figure_entropy_bits: f64,
    /// AIST++ Beat Alignment Score: mean over dance moves of `exp(−d²/2σ²)`, `d` the distance to the
    /// nearest beat (0 when there are no beats or no moves).
    pub beat_alignment_score: f64,
    /// Sum over matched beats of beat strength × strength of the nearest move, over the sum of all
    /// beat strengths (0 with no beats).
    pub strength_match: f64,
    /// Figures in the library (normalises the entropy in the score).
    pub library_figures: usize,
    /// Share of the segments taken by the most used figure, in [0, 1].
    pub top_figure_share: f64,
    /// Strong dance moves (at least `score.off_beat_strength`, or at least `score.off_beat_rise`
    /// deep) off the beat: farther than the match
    /// window from every beat, but within a beat period of one (a passage without beats has no "off").
    #[serde(default)]
    pub off_beat_moves: usize,
}

/// Song time at which a segment plays figure time `local` (inverse of the warp).
pub fn song_time(seg: &Segment, local: f64) -> f64 {
    let w = &seg.warp;
    if w.is_empty() {
        return seg.start_s;
    }
    if local <= w[0].local_s {
        return w[0].song_s;
    }
    for k in w.windows(2) {
        if local <= k[1].local_s {
            let span = k[1].local_s - k[0].local_s;
            if span <= 0.0 {
                return k[0].song_s;
            }
            return k[0].song_s + (local - k[0].local_s) / span * (k[1].song_s - k[0].song_s);
        }
    }
    w[w.len() - 1].song_s
}

/// The dance's moves `(song time, strength)` in time order, within `[0, duration]`.
pub fn dance_moves(graph: &MotionGraph, plan: &Choreography) -> Vec<(f64, f32)> {
    dance_moves_deep(graph, plan)
        .into_iter()
        .map(|(t, s, _)| (t, s))
        .collect()
}

/// Whether a move of `strength` and `rise` counts as an accent for an off-beat charge that takes
/// moves at least `min_strength` strong or, with `min_rise` above 0, at least `min_rise` deep.
pub(crate) fn is_accent(strength: f32, rise: f32, min_strength: f64, min_rise: f64) -> bool {
    strength as f64 >= min_strength || (min_rise > 0.0 && rise as f64 >= min_rise)
}

/// [`dance_moves`] with each move's rise: `(song time, strength, rise)`.
fn dance_moves_deep(graph: &MotionGraph, plan: &Choreography) -> Vec<(f64, f32, f32)> {
    let mut out: Vec<(f64, f32, f32)> = Vec::new();
    let n = plan.segments.len();
    for (k, seg) in plan.segments.iter().enumerate() {
        let Some(fig) = graph.figures.get(seg.figure) else {
            continue;
        };
        let Some(clip) = graph.clips.get(fig.clip) else {
            continue;
        };
        let dt = clip.frame_time_s;
        let mut last_frame = usize::MAX;
        let mut mv: Vec<(usize, f32, f32)> = fig
            .moves
            .iter()
            .filter(|m| {
                m.frame >= fig.start_frame
                    && (m.frame < fig.end_frame || (k + 1 == n && m.frame == fig.end_frame))
            })
            .map(|m| (m.frame, m.strength, m.rise))
            .collect();
        mv.sort_by(|a, b| a.0.cmp(&b.0).then(b.1.total_cmp(&a.1)));
        for (frame, s, r) in mv {
            if frame == last_frame {
                continue;
            }
            last_frame = frame;
            let t = song_time(seg, (frame - fig.start_frame) as f64 * dt);
            if t >= 0.0 && t <= plan.duration_s {
                out.push((t, s, r));
            }
        }
    }
    out.sort_by(|a, b| a.0.total_cmp(&b.0));
    out
}

/// Index of the element of sorted `xs` nearest to `t`.
fn nearest(xs: &[f64], t: f64) -> Option<usize> {
    if xs.is_empty() {
        return None;
    }
    let i = xs.partition_point(|&x| x < t);
    match (i.checked_sub(1), xs.get(i)) {
        (Some(a), Some(&b)) => Some(if t - xs[a] <= b - t { a } else { i }),
        (Some(a), None) => Some(a),
        (None, _) => Some(i),
    }
}

/// Measures a plan with the default match window and σ (50 ms).
pub fn metrics(track: &BeatTrack, graph: &MotionGraph, plan: &Choreography) -> PlanMetrics {
    metrics_with(track, graph, plan, &SynthOptions::default())
}

/// Measures a plan with the match window and σ of `opts`.
pub fn metrics_with(
    track: &BeatTrack,
    graph: &MotionGraph,
    plan: &Choreography,
    opts: &SynthOptions,
) -> PlanMetrics {
    let song = if plan.duration_s > 0.0 {
        plan.duration_s
    } else {
        track.duration_s
    };
    let beats: Vec<f64> = track
        .beats
        .iter()
        .map(|b| b.t)
        .filter(|&t| t <= song)
        .collect();
    let bstr: Vec<f32> = track
        .beats
        .iter()
        .filter(|b| b.t <= song)
        .map(|b| b.strength.clamp(0.0, 1.0))
        .collect();
    let moves = dance_moves_deep(graph, plan);
    let mtimes: Vec<f64> = moves.iter().map(|m| m.0).collect();
    let win = opts.match_window_s + 1e-9;

    let mut matched_beats = 0;
    let mut strength_hit = 0.0;
    for (j, &b) in beats.iter().enumerate() {
        if let Some(i) = nearest(&mtimes, b) {
            if (mtimes[i] - b).abs() <= win {
                matched_beats += 1;
                strength_hit += (bstr[j] * moves[i].1) as f64;
            }
        }
    }
    let total_strength: f64 = bstr.iter().map(|&s| s as f64).sum();
    let mut matched_moves = 0;
    let mut off_beat_moves = 0;
    let mut bas = 0.0;
    let two_s2 = 2.0 * opts.bas_sigma_s * opts.bas_sigma_s;
    let period = beat_period(&beats);
    let w = &opts.score;
    for &(t, strength, rise) in &moves {
        if let Some(j) = nearest(&beats, t) {
            let d = beats[j] - t;
            if d.abs() <= win {
                matched_moves += 1;
            } else if d.abs() <= period
                && is_accent(strength, rise, w.off_beat_strength, w.off_beat_rise)
            {
                off_beat_moves += 1;
            }
            bas += (-d * d / two_s2).exp();
        }
    }

    let mut covered = 0.0;
    let mut dev = 0.0;
    let mut coverage_beats = 0;
    let mut counted_to = f64::NEG_INFINITY;
    // The song time the plan covers, as a union of runs: contiguous segments make one run whose
    // length is exact, where a sum of segment lengths would drift by rounding.
    let mut union = 0.0;
    let mut run: Option<(f64, f64)> = None;
    for seg in &plan.segments {
        let (a, b) = (seg.start_s.max(0.0), seg.end_s.min(song));
        if b > a {
            covered += b - a;
            run = match run {
                Some((s, e)) if a <= e => Some((s, e.max(b))),
                Some((s, e)) => {
                    union += e - s;
                    Some((a, b))
                }
                None => Some((a, b)),
            };
            let from = a.max(counted_to);
            coverage_beats += beats
                .iter()
                .filter(|&&t| t >= from && t <= b && t > counted_to)
                .count();
            counted_to = counted_to.max(b);
        }
        for k in seg.warp.windows(2) {
            let (x, y) = (k[0].song_s.max(0.0), k[1].song_s.min(song));
            let span = k[1].song_s - k[0].song_s;
            if y > x && span > 0.0 {
                let s = (k[1].local_s - k[0].local_s) / span;
                dev += (y - x) * (s - 1.0).abs();
            }
        }
    }
    if let Some((s, e)) = run {
        union += e - s;
    }
    let mut counts = std::collections::BTreeMap::new();
    for seg in &plan.segments {
        *counts.entry(seg.figure).or_insert(0usize) += 1;
    }
    let nseg = plan.segments.len() as f64;
    let entropy = counts
        .values()
        .map(|&c| c as f64 / nseg)
        .map(|p| -p * p.log2())
        .sum::<f64>();
    PlanMetrics {
        song_beats: beats.len(),
        matched_beats,
        missed_beats: beats.len() - matched_beats,
        moves: mtimes.len(),
        matched_moves,
        coverage_beats,
        coverage_fraction: if song > 0.0 {
            (union / song).min(1.0)
        } else {
            0.0
        },
        avg_speed_deviation: if covered > 0.0 { dev / covered } else { 0.0 },
        distinct_figures: counts.len(),
        figure_entropy_bits: entropy.max(0.0),
        beat_alignment_score: if mtimes.is_empty() || beats.is_empty() {
            0.0
        } else {
            bas / mtimes.len() as f64
        },
        strength_match: if total_strength > 0.0 {
            strength_hit / total_strength
        } else {
            0.0
        },
        library_figures: graph.figures.len(),
        off_beat_moves,
        top_figure_share: if nseg > 0.0 {
            counts.values().copied().max().unwrap_or(0) as f64 / nseg
        } else {
            0.0
        },
    }
}

/// The median interval between sorted beats (0 with fewer than two).
pub(crate) fn beat_period(beats: &[f64]) -> f64 {
    let mut iv: Vec<f64> = beats.windows(2).map(|w| w[1] - w[0]).collect();
    if iv.is_empty() {
        return 0.0;
    }
    iv.sort_by(f64::total_cmp);
    iv[iv.len() / 2]
}

fn frac(a: usize, b: usize) -> f64 {
    if b == 0 {
        0.0
    } else {
        a as f64 / b as f64
    }
}

/// The plan score: `w1·beatpercent + w2·movepercent + w3·length − w4·avgspeeddev` (the paper's), plus
/// `w5·strength_match + w6·entropy / log2(library figures)`, minus the steep penalties for an average
/// speed deviation above `speed_dev_limit` and for one figure taking more than `repeat_limit` of the
/// segments, and `off_beat` per strong move off the beat per song beat; the weights are those of
/// `opts.score`.
pub fn score(m: &PlanMetrics, opts: &SynthOptions) -> f64 {
    let w = &opts.score;
    let variety = if m.library_figures > 1 {
        m.figure_entropy_bits / (m.library_figures as f64).log2()
    } else {
        0.0
    };
    w.beat * frac(m.matched_beats, m.song_beats)
        + w.moves * frac(m.matched_moves, m.moves)
        + w.length * m.coverage_fraction
        - w.speed_dev * m.avg_speed_deviation
        + w.strength * m.strength_match
        + w.variety * variety
        - w.speed_dev_excess * (m.avg_speed_deviation - w.speed_dev_limit).max(0.0)
        - w.repeat * (m.top_figure_share - w.repeat_limit).max(0.0)
        - w.off_beat * frac(m.off_beat_moves, m.song_beats)
}

/// The beat alignment of a dance as a robot performs it, measured on joint angles (see
/// [`performed_bas`]).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PerformedBas {
    /// Accents within a beat period of a beat.
    pub accents: usize,
    /// BAS of those accents against the beats (0 without accents).
    pub on_beat: f64,
    /// The same against the beats moved half a beat later (the last by the interval before it).
    pub half_beat_off: f64,
}

/// The AIST++ Beat Alignment Score ("AI Choreographer: Music Conditioned 3D Dance Generation with
/// AIST++", Li, Yang, Ross, Kanazawa 2021) of joint angles sampled at `hz`: `angles` holds
/// `joints` values per frame, frame after frame. An accent is a local minimum of the joints' mean
/// |dq/dt| (central differences, smoothed by a Gaussian of σ `smooth_s`, edges held) around which
/// the speed rises by at least `min_rise` (rad/s) on both sides before the next minimum; accents
/// more than a beat period (the median interval) from every beat are left out; BAS is the mean
/// over accents of `exp(−d²/2σ²)`, `d` the distance to the nearest beat, σ `sigma_s`. The same
/// measure as the simulator's `sim.performance.measure`. Beats need not be sorted; non-finite
/// values are ignored. Fewer than two beats, three frames, or a non-positive `hz`: all zero.
pub fn performed_bas(
    angles: &[f64],
    joints: usize,
    hz: f64,
    beats: &[f64],
    smooth_s: f64,
    min_rise: f64,
    sigma_s: f64,
) -> PerformedBas {
    let mut b: Vec<f64> = beats.iter().copied().filter(|t| t.is_finite()).collect();
    b.sort_by(f64::total_cmp);
    let n = angles.len().checked_div(joints).unwrap_or(0);
    if b.len() < 2 || n < 3 || !(hz.is_finite() && hz > 0.0) {
        return PerformedBas::default();
    }
    let at = |k: usize, j: usize| angles[k * joints + j];
    let speed: Vec<f64> = (0..n)
        .map(|k| {
            let (a, c, dt) = match k {
                0 => (0, 1, 1.0 / hz),
                k if k == n - 1 => (n - 2, n - 1, 1.0 / hz),
                k => (k - 1, k + 1, 2.0 / hz),
            };
            (0..joints)
                .map(|j| ((at(c, j) - at(a, j)) / dt).abs())
                .sum::<f64>()
                / joints as f64
        })
        .collect();
    // The accent detector of the capture's moves, on the robot's joint speeds.
    let speed: Vec<f32> = speed.iter().map(|&v| v as f32).collect();
    let sigma = smooth_s * hz;
    let sigma = if sigma.is_finite() { sigma } else { 0.0 };
    let speed = crate::mocap::moves::gaussian_smooth(&speed, sigma);
    let period =
        crate::beats::eval::median(b.windows(2).map(|w| w[1] - w[0]).collect()).unwrap_or(0.0);
    let distance = |xs: &[f64], t: f64| nearest(xs, t).map_or(f64::INFINITY, |i| (t - xs[i]).abs());
    let accents: Vec<f64> = crate::mocap::moves::speed_minima(&speed, min_rise as f32)
        .into_iter()
        .map(|(i, _, _)| i as f64 / hz)
        .filter(|&t| distance(&b, t) <= period)
        .collect();
    if accents.is_empty() {
        return PerformedBas::default();
    }
    let mut half: Vec<f64> = b.windows(2).map(|w| w[0] + 0.5 * (w[1] - w[0])).collect();
    half.push(b[b.len() - 1] + 0.5 * (b[b.len() - 1] - b[b.len() - 2]));
    let bas = |xs: &[f64]| {
        accents
            .iter()
            .map(|&t| (-distance(xs, t).powi(2) / (2.0 * sigma_s * sigma_s)).exp())
            .sum::<f64>()
            / accents.len() as f64
    };
    PerformedBas {
        accents: accents.len(),
        on_beat: bas(&b),
        half_beat_off: bas(&half),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synth::testutil::*;
    use crate::synth::WarpKnot;

    /// One joint whose speed is `|sin(π f t)|`-like: it stops (an accent) every `1/f` seconds,
    /// starting at `phase_s`.
    fn stops_every(period_s: f64, phase_s: f64, hz: f64, dur_s: f64) -> Vec<f64> {
        let n = (dur_s * hz) as usize;
        (0..n)
            .map(|k| {
                let t = k as f64 / hz;
                // q = sin(2π (t − phase) / (2 period)): |dq/dt| is 0 every `period` from `phase`.
                (std::f64::consts::PI * (t - phase_s - 0.5 * period_s) / period_s).sin()
            })
            .collect()
    }

    #[test]
    fn performed_bas_scores_accents_on_the_beat_and_half_a_beat_off() {
        let beats: Vec<f64> = (0..20).map(|k| 0.5 * k as f64).collect();
        let on = stops_every(0.5, 0.0, 100.0, 10.0);
        let p = performed_bas(&on, 1, 100.0, &beats, 0.03, 0.05, 0.05);
        assert!(p.accents >= 18, "{p:?}");
        assert!(p.on_beat > 0.99, "{p:?}");
        assert!(p.half_beat_off < 0.01, "{p:?}");
        // Accents 50 ms late: exp(−0.05²/2·0.05²) = exp(−0.5).
        let late = stops_every(0.5, 0.05, 100.0, 10.0);
        let p = performed_bas(&late, 1, 100.0, &beats, 0.03, 0.05, 0.05);
        assert!((p.on_beat - (-0.5f64).exp()).abs() < 0.02, "{p:?}");
        // On the "and": the scores swap.
        let and = stops_every(0.5, 0.25, 100.0, 10.0);
        let p = performed_bas(&and, 1, 100.0, &beats, 0.03, 0.05, 0.05);
        assert!(p.on_beat < 0.01 && p.half_beat_off > 0.99, "{p:?}");
        // Two joints, one still: the mean speed stops where the moving one does.
        let two: Vec<f64> = on.iter().flat_map(|&q| [q, 0.3]).collect();
        let p2 = performed_bas(&two, 2, 100.0, &beats, 0.03, 0.05, 0.05);
        assert!(p2.on_beat > 0.99, "{p2:?}");
        // Ripples under the rise are not accents; nothing to score gives zeros, not a panic.
        let still: Vec<f64> = on.iter().map(|q| 0.0001 * q).collect();
        assert_eq!(
            performed_bas(&still, 1, 100.0, &beats, 0.03, 0.05, 0.05),
            PerformedBas::default()
        );
        assert_eq!(
            performed_bas(&on, 1, 100.0, &[1.0], 0.03, 0.05, 0.05),
            PerformedBas::default()
        );
        assert_eq!(
            performed_bas(&on, 0, 100.0, &beats, 0.03, 0.05, 0.05),
            PerformedBas::default()
        );
        assert_eq!(
            performed_bas(&on, 1, f64::NAN, &beats, 0.03, 0.05, 0.05),
            PerformedBas::default()
        );
    }

    fn seg(figure: usize, knots: &[(f64, f64)]) -> Segment {
        Segment {
            figure,
            start_s: knots[0].0,
            end_s: knots[knots.len() - 1].0,
            warp: knots
                .iter()
                .map(|&(s, l)| WarpKnot {
                    song_s: s,
                    local_s: l,
                })
                .collect(),
        }
    }

    #[test]
    fn known_answer_on_a_hand_built_plan() {
        // Figure 0: 2 s, moves at 0.5, 1.0, 1.5. Figure 1: 1 s, a move at 0.25.
        let g = graph(
            &[(2.0, &[0.5, 1.0, 1.5]), (1.0, &[0.25])],
            &[(0, 1), (1, 0)],
        );
        // Beats at 0.5 s steps up to 3.0 (6 beats: 0.5 … 3.0) in a 3 s song.
        let track = steady(0.5, 3.0, 0.5);
        assert_eq!(track.beats.len(), 6);
        // Figure 0 at normal speed on [0, 2]; figure 1 slowed to 0.8 on [2, 3.25] but the song ends at 3.
        let plan = Choreography {
            duration_s: 3.0,
            segments: vec![
                seg(0, &[(0.0, 0.0), (2.0, 2.0)]),
                seg(1, &[(2.0, 0.0), (3.25, 1.0)]),
            ],
        };
        let m = metrics(&track, &g, &plan);
        // Moves at 0.5, 1.0, 1.5 and 2.0 + 0.25/0.8 = 2.3125.
        assert_eq!(m.moves, 4);
        assert_eq!(m.song_beats, 6);
        assert_eq!(m.matched_beats, 3);
        assert_eq!(m.missed_beats, 3);
        assert_eq!(m.matched_moves, 3);
        assert_eq!(m.coverage_beats, 6);
        assert!((m.coverage_fraction - 1.0).abs() < 1e-12);
        // Speed 1 for 2 s, speed 0.8 for the 1 s inside the song: (0 + 1 × 0.2) / 3.
        assert!((m.avg_speed_deviation - 0.2 / 3.0).abs() < 1e-12, "{m:?}");
        assert_eq!(m.distinct_figures, 2);
        assert!((m.figure_entropy_bits - 1.0).abs() < 1e-12);
        // BAS: three moves at d = 0, one at d = 0.1875 from 2.5.
        let far = (-(0.1875f64 * 0.1875) / (2.0 * 0.05 * 0.05)).exp();
        assert!((m.beat_alignment_score - (3.0 + far) / 4.0).abs() < 1e-12);
        // Strengths are all 1 in the test graph and beats: 3 of 6.
        assert!((m.strength_match - 0.5).abs() < 1e-12);
        let opts = SynthOptions::default();
        let w = &opts.score;
        let want = w.beat * 0.5 + w.moves * 0.75 + w.length * 1.0 - w.speed_dev * (0.2 / 3.0)
            + w.strength * 0.5
            + w.variety * 1.0
            - w.repeat * (0.5 - w.repeat_limit)
            - w.off_beat * (1.0 / 6.0);
        assert_eq!(m.top_figure_share, 0.5);
        assert_eq!(
            m.off_beat_moves, 1,
            "the move 0.1875 s from a beat, strength 1"
        );
        assert!(
            (score(&m, &opts) - want).abs() < 1e-12,
            "{} {want}",
            score(&m, &opts)
        );
    }

    #[test]
    fn a_weak_move_off_the_beat_counts_by_its_rise_when_asked() {
        // Beats at 0.5 and 1.0; the figure hits both and has a move on the "and" at 0.75 that is
        // weak (the speed falls by a tenth) but deep (it rises 0.6 rad/s): a fast stroke that
        // slows sharply.
        let mut g = graph(&[(1.5, &[0.5, 0.75, 1.0])], &[(0, 0)]);
        let and = &mut g.figures[0].moves[1];
        (and.strength, and.rise) = (0.1, 0.6);
        let track = beats_at(&[0.5, 1.0], 1.5);
        let plan = Choreography {
            duration_s: 1.5,
            segments: vec![seg(0, &[(0.0, 0.0), (1.5, 1.5)])],
        };
        let mut opts = SynthOptions::default();
        opts.score.off_beat_rise = 0.0;
        assert_eq!(metrics_with(&track, &g, &plan, &opts).off_beat_moves, 0);
        opts.score.off_beat_rise = 0.5;
        let m = metrics_with(&track, &g, &plan, &opts);
        assert_eq!(m.off_beat_moves, 1, "{m:?}");
        assert_eq!(m.matched_beats, 2);
        opts.score.off_beat_rise = 0.7;
        assert_eq!(metrics_with(&track, &g, &plan, &opts).off_beat_moves, 0);
    }

    #[test]
    fn a_move_51_ms_off_is_not_matched_and_49_ms_is() {
        let g = graph(&[(1.0, &[0.5])], &[(0, 0)]);
        let track = beats_at(&[0.551, 1.451], 2.0);
        let plan = Choreography {
            duration_s: 2.0,
            segments: vec![
                seg(0, &[(0.0, 0.0), (1.0, 1.0)]),
                seg(0, &[(1.0, 0.0), (2.0, 1.0)]),
            ],
        };
        let m = metrics(&track, &g, &plan);
        assert_eq!(m.moves, 2);
        assert_eq!(m.matched_beats, 1, "{m:?}");
        assert_eq!(m.matched_moves, 1);
    }

    #[test]
    fn a_dance_that_stops_early_covers_part_of_the_song() {
        let g = graph(&[(1.0, &[])], &[(0, 0)]);
        let track = steady(0.5, 4.0, 0.5);
        let plan = Choreography {
            duration_s: 4.0,
            segments: vec![seg(0, &[(0.0, 0.0), (1.0, 1.0)])],
        };
        let m = metrics(&track, &g, &plan);
        assert!((m.coverage_fraction - 0.25).abs() < 1e-12);
        assert_eq!(m.coverage_beats, 2);
        assert_eq!(m.moves, 0);
        assert_eq!(m.beat_alignment_score, 0.0);
    }
}
