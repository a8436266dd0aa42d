//! Motion synthesis: a choreography that covers the song and puts dance moves on its beats.
//!
//! [`plan`] takes the beats of a song and the transition graph of a motion library and returns a
//! [`Choreography`]: a walk of the graph (each figure may follow the one before), every figure
//! time-warped within `[min_speed, max_speed]` so that chosen moves land exactly on beats, from the
//! start of the song to its end — through passages with no beat too, where figures play at normal
//! speed. Three searches share one layout of figures on the song (`timing`): greedy with
//! backtracking, probabilistic greedy, and a genetic algorithm. [`metrics`] measures any plan and
//! [`score`] is the objective. Pure and deterministic for a seed (`ChaCha8Rng`); no I/O, no clock.

mod genetic;
mod greedy;
mod metrics;
mod options;
pub mod plot;
mod timing;

pub use metrics::{
    dance_moves, metrics, metrics_with, performed_bas, score, song_time, PerformedBas, PlanMetrics,
};
pub use options::{GeneticOptions, GreedyOptions, LocalWeights, ScoreWeights, SynthOptions};

use crate::beats::BeatTrack;
use crate::mocap::MotionGraph;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// One point of a segment's time warp: at song time `song_s` the figure is `local_s` seconds in
/// (at normal speed).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct WarpKnot {
    pub song_s: f64,
    pub local_s: f64,
}

/// One figure of the dance, played from `start_s` to `end_s` of the song.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Segment {
    /// Index in `MotionGraph::figures`.
    pub figure: usize,
    /// Song time at which the figure starts, seconds.
    pub start_s: f64,
    /// Song time at which it ends, seconds.
    pub end_s: f64,
    /// Piecewise-linear, increasing map from song time to figure time: the first knot is
    /// `(start_s, 0)`, the last `(end_s, figure duration)`. Speed between knots is the slope.
    pub warp: Vec<WarpKnot>,
}

impl Segment {
    /// The figure danced at its own speed from `start_s` for `duration_s` (its whole length).
    pub fn at_own_speed(figure: usize, start_s: f64, duration_s: f64) -> Segment {
        Segment {
            figure,
            start_s,
            end_s: start_s + duration_s,
            warp: vec![
                WarpKnot {
                    song_s: start_s,
                    local_s: 0.0,
                },
                WarpKnot {
                    song_s: start_s + duration_s,
                    local_s: duration_s,
                },
            ],
        }
    }

    /// Average speed (figure seconds per song second).
    pub fn speed(&self) -> f64 {
        let (a, b) = (self.warp.first(), self.warp.last());
        match (a, b) {
            (Some(a), Some(b)) if b.song_s > a.song_s => {
                (b.local_s - a.local_s) / (b.song_s - a.song_s)
            }
            _ => 1.0,
        }
    }

    /// Figure time at song time `t` (clamped to the segment).
    pub fn local_at(&self, t: f64) -> f64 {
        let w = &self.warp;
        if w.is_empty() {
            return 0.0;
        }
        if t <= w[0].song_s {
            return w[0].local_s;
        }
        for k in w.windows(2) {
            if t <= k[1].song_s {
                let span = k[1].song_s - k[0].song_s;
                let a = if span > 0.0 {
                    (t - k[0].song_s) / span
                } else {
                    1.0
                };
                return k[0].local_s + a * (k[1].local_s - k[0].local_s);
            }
        }
        w[w.len() - 1].local_s
    }

    /// Figure time at song time `t`, [`Segment::local_at`] inside the segment and extended beyond
    /// it at the speed of its first piece before it and of its last piece after it (so it may be
    /// below 0 or past the figure's duration).
    pub fn local_extended(&self, t: f64) -> f64 {
        let w = &self.warp;
        let slope = |a: &WarpKnot, b: &WarpKnot| {
            let span = b.song_s - a.song_s;
            if span > 0.0 {
                (b.local_s - a.local_s) / span
            } else {
                1.0
            }
        };
        match w.len() {
            0 => 0.0,
            1 => w[0].local_s,
            _ if t < w[0].song_s => w[0].local_s + (t - w[0].song_s) * slope(&w[0], &w[1]),
            n if t > w[n - 1].song_s => {
                w[n - 1].local_s + (t - w[n - 1].song_s) * slope(&w[n - 2], &w[n - 1])
            }
            _ => self.local_at(t),
        }
    }
}

/// A dance: consecutive segments, each a figure that may follow the one before in the graph.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Choreography {
    /// Length of the song, seconds.
    pub duration_s: f64,
    /// Segments in time order; each starts where the one before ends.
    pub segments: Vec<Segment>,
}

impl Choreography {
    /// Which segment plays at song time `t`, and how far into its figure: `(segment index, figure
    /// seconds)`. Before the first segment it is the first frame, after the last the last frame;
    /// `None` only for an empty choreography.
    pub fn locate(&self, t: f64) -> Option<(usize, f64)> {
        if self.segments.is_empty() {
            return None;
        }
        let i = self
            .segments
            .partition_point(|s| s.end_s < t)
            .min(self.segments.len() - 1);
        Some((i, self.segments[i].local_at(t)))
    }
}

/// What can go wrong when planning.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SynthError {
    /// The options file is not valid TOML for [`SynthOptions`].
    #[error("{file}: {message}")]
    Config { file: String, message: String },
    /// An option is out of range.
    #[error("{file}: `{field}` must be {expected}")]
    BadOption {
        file: String,
        field: String,
        expected: String,
    },
    /// The song's beat track is unusable.
    #[error("beat track: `{field}` is {got}, expected {expected}")]
    BadSong {
        field: String,
        got: f64,
        expected: String,
    },
    /// A beat is out of order or not a time.
    #[error("beat track: beat {index} is at {t} s, expected {expected}")]
    BadBeat {
        index: usize,
        t: f64,
        expected: String,
    },
    /// The motion graph has no figures.
    #[error("motion graph: no figures to dance")]
    EmptyGraph,
    /// The motion graph is inconsistent.
    #[error("motion graph: figure {figure}: expected {expected}")]
    BadGraph { figure: usize, expected: String },
    /// No walk of the graph can go on for ever, so no dance can cover every song.
    #[error("motion graph: none of its {figures} figures lies on a cycle of transitions, so no dance can go on to the end of a song (analyse more clips, or a looser similarity threshold)")]
    NoCycle { figures: usize },
    /// The timeline could not be drawn.
    #[error("plot: {message}")]
    Plot { message: String },
    /// A choreography breaks a rule (see [`validate`]).
    #[error("plan: segment {segment}: expected {expected}")]
    InvalidPlan { segment: usize, expected: String },
}

/// The search that builds the dance.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Algorithm {
    /// Greedy with backtracking (the paper's Algorithms VI.1 and VI.2).
    Greedy,
    /// Greedy that rejects often-used figures at random, for variety.
    Probabilistic,
    /// A genetic algorithm over walks of the graph.
    Genetic,
}

impl Algorithm {
    /// Every algorithm, in the order of the paper's table.
    pub const ALL: [Algorithm; 3] = [
        Algorithm::Greedy,
        Algorithm::Probabilistic,
        Algorithm::Genetic,
    ];

    /// The name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Algorithm::Greedy => "greedy",
            Algorithm::Probabilistic => "probabilistic",
            Algorithm::Genetic => "genetic",
        }
    }
}

impl std::fmt::Display for Algorithm {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Algorithm {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "greedy" => Ok(Algorithm::Greedy),
            "probabilistic" => Ok(Algorithm::Probabilistic),
            "genetic" => Ok(Algorithm::Genetic),
            _ => Err(format!(
                "unknown algorithm `{s}`, expected greedy, probabilistic or genetic"
            )),
        }
    }
}

/// Plans a dance for the song: see the module documentation. Deterministic for a given `seed`
/// (greedy ignores it).
pub fn plan(
    track: &BeatTrack,
    graph: &MotionGraph,
    opts: &SynthOptions,
    algorithm: Algorithm,
    seed: u64,
) -> Result<Choreography, SynthError> {
    plan_with_progress(track, graph, opts, algorithm, seed, &|_, _| {})
}

/// [`plan`], calling `progress(done, total)` as the genetic algorithm finishes each generation.
pub fn plan_with_progress(
    track: &BeatTrack,
    graph: &MotionGraph,
    opts: &SynthOptions,
    algorithm: Algorithm,
    seed: u64,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<Choreography, SynthError> {
    let ctx = timing::Ctx::new(track, graph, opts)?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let placements = match algorithm {
        Algorithm::Greedy => greedy::run(&ctx, None),
        Algorithm::Probabilistic => greedy::run(&ctx, Some(&mut rng)),
        Algorithm::Genetic => genetic::run(&ctx, track, graph, &mut rng, progress),
    };
    Ok(timing::to_choreography(ctx.end, &placements))
}

/// The genetic search's `k` best distinct plans, best first (at least one; fewer when its final
/// population holds fewer distinct ones); the other algorithms give their one plan. The first is
/// [`plan_with_progress`]'s.
pub fn plan_candidates(
    track: &BeatTrack,
    graph: &MotionGraph,
    opts: &SynthOptions,
    algorithm: Algorithm,
    seed: u64,
    k: usize,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<Vec<Choreography>, SynthError> {
    if algorithm != Algorithm::Genetic {
        return Ok(vec![plan_with_progress(
            track, graph, opts, algorithm, seed, progress,
        )?]);
    }
    let ctx = timing::Ctx::new(track, graph, opts)?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    Ok(genetic::run_best(&ctx, track, graph, &mut rng, progress, k)
        .iter()
        .map(|p| timing::to_choreography(ctx.end, p))
        .collect())
}

/// [`plan_with_progress`] for the genetic search with `genetic.rerank` above 1: its best distinct
/// plans, and children bred from them for `genetic.rerank_generations`, judged by `judge` (higher
/// is better), the best kept among those that match at least as many beats as the search's best
/// (see the genetic module). Other algorithms, or `rerank` 0 or 1: the plan alone. Returns the
/// plan and its judgement (`None` when nothing was judged).
pub fn plan_judged(
    track: &BeatTrack,
    graph: &MotionGraph,
    opts: &SynthOptions,
    algorithm: Algorithm,
    seed: u64,
    progress: &(dyn Fn(usize, usize) + Sync),
    judge: &(dyn Fn(&Choreography) -> f64 + Sync),
) -> Result<(Choreography, Option<f64>), SynthError> {
    if algorithm != Algorithm::Genetic || opts.genetic.rerank <= 1 {
        let p = plan_with_progress(track, graph, opts, algorithm, seed, progress)?;
        return Ok((p, None));
    }
    let ctx = timing::Ctx::new(track, graph, opts)?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (ps, j) = genetic::run_judged(&ctx, track, graph, &mut rng, progress, judge);
    Ok((timing::to_choreography(ctx.end, &ps), Some(j)))
}

/// Checks that a plan is a dance of `graph` within `opts`' limits: segments start at 0, follow one
/// another without gaps, each figure may follow the one before (an edge of the graph), every warp
/// runs from `(start_s, 0)` to `(end_s, figure duration)` with each piece's speed in
/// `[min_speed, max_speed]` and changes between pieces of at most `max_speed_step`, and the last
/// segment reaches the end of the song.
pub fn validate(
    graph: &MotionGraph,
    plan: &Choreography,
    opts: &SynthOptions,
) -> Result<(), SynthError> {
    const TOL: f64 = 1e-6;
    let bad = |segment: usize, expected: String| Err(SynthError::InvalidPlan { segment, expected });
    if plan.segments.is_empty() {
        return bad(0, "at least one segment".into());
    }
    let mut prev_speed: Option<f64> = None;
    for (i, seg) in plan.segments.iter().enumerate() {
        if seg.figure >= graph.figures.len() {
            return bad(
                i,
                format!("a figure below {}, got {}", graph.figures.len(), seg.figure),
            );
        }
        let want_start = if i == 0 {
            0.0
        } else {
            plan.segments[i - 1].end_s
        };
        if (seg.start_s - want_start).abs() > TOL {
            return bad(i, format!("a start at {want_start} s, got {}", seg.start_s));
        }
        if i > 0 {
            let from = plan.segments[i - 1].figure;
            if !graph.next[from].iter().any(|e| e.to == seg.figure) {
                return bad(
                    i,
                    format!(
                        "figure {} to follow figure {from} (no such transition)",
                        seg.figure
                    ),
                );
            }
        }
        let w = &seg.warp;
        let dur = graph.duration_s(seg.figure);
        if w.len() < 2 {
            return bad(i, "a warp with at least two knots".into());
        }
        let (a, b) = (w[0], w[w.len() - 1]);
        if (a.song_s - seg.start_s).abs() > TOL || a.local_s.abs() > TOL {
            return bad(
                i,
                format!(
                    "a first warp knot at ({}, 0), got ({}, {})",
                    seg.start_s, a.song_s, a.local_s
                ),
            );
        }
        if (b.song_s - seg.end_s).abs() > TOL || (b.local_s - dur).abs() > TOL {
            return bad(
                i,
                format!(
                    "a last warp knot at ({}, {dur}), got ({}, {})",
                    seg.end_s, b.song_s, b.local_s
                ),
            );
        }
        for (k, p) in w.windows(2).enumerate() {
            let dt = p[1].song_s - p[0].song_s;
            if dt <= 0.0 {
                return bad(
                    i,
                    format!("warp knot {} after knot {k} in song time", k + 1),
                );
            }
            let s = (p[1].local_s - p[0].local_s) / dt;
            if s < opts.min_speed - TOL || s > opts.max_speed + TOL {
                return bad(
                    i,
                    format!(
                        "speeds in [{}, {}], piece {k} plays at {s}",
                        opts.min_speed, opts.max_speed
                    ),
                );
            }
            if let Some(q) = prev_speed {
                if (s - q).abs() > opts.max_speed_step + TOL {
                    return bad(
                        i,
                        format!(
                            "speed changes of at most {}, piece {k} goes from {q} to {s}",
                            opts.max_speed_step
                        ),
                    );
                }
            }
            prev_speed = Some(s);
        }
    }
    let last = &plan.segments[plan.segments.len() - 1];
    if last.end_s < plan.duration_s - TOL {
        return bad(
            plan.segments.len() - 1,
            format!(
                "the dance to reach the end of the song at {} s, it stops at {}",
                plan.duration_s, last.end_s
            ),
        );
    }
    Ok(())
}

/// Hand-built graphs and beat lists for the tests.
#[cfg(test)]
pub(crate) mod testutil {
    use crate::beats::{Beat, BeatTrack};
    use crate::mocap::{BodyPart, Clip, Edge, Figure, MotionGraph, Move};

    /// Frames per second of the test clips.
    pub const FPS: f64 = 100.0;

    /// A graph with one clip per figure: `(duration s, move times s)`, and edges `(from, to)`.
    pub fn graph(figs: &[(f64, &[f64])], edges: &[(usize, usize)]) -> MotionGraph {
        let mut g = MotionGraph::default();
        for (i, (dur, moves)) in figs.iter().enumerate() {
            g.clips.push(Clip {
                name: format!("clip{i}"),
                frame_time_s: 1.0 / FPS,
                poses: Vec::new(),
            });
            g.figures.push(Figure {
                id: i,
                clip: i,
                start_frame: 0,
                end_frame: (dur * FPS).round() as usize,
                moves: moves
                    .iter()
                    .map(|t| Move {
                        frame: (t * FPS).round() as usize,
                        part: BodyPart::LeftHand,
                        strength: 1.0,
                        rise: 1.0,
                    })
                    .collect(),
                legs: Default::default(),
            });
            g.next.push(Vec::new());
        }
        for &(a, b) in edges {
            g.next[a].push(Edge {
                to: b,
                rot_y: 0.0,
                offset_xz: [0.0, 0.0],
                distance: 0.1,
            });
        }
        g
    }

    /// Beats every `period` s from `first` up to `duration`, strength 1.
    pub fn steady(period: f64, duration: f64, first: f64) -> BeatTrack {
        let n = ((duration - first) / period + 1e-9).floor() as usize + 1;
        let ts: Vec<f64> = (0..n).map(|k| first + k as f64 * period).collect();
        beats_at(&ts, duration)
    }

    /// Beats at the given times, strength 1.
    pub fn beats_at(ts: &[f64], duration: f64) -> BeatTrack {
        BeatTrack {
            duration_s: duration,
            tempo_bpm: 0.0,
            half_way_onset: None,
            beats: ts.iter().map(|&t| Beat { t, strength: 1.0 }).collect(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::testutil::*;
    use super::*;
    use proptest::prelude::*;

    fn small_ga() -> SynthOptions {
        let mut o = SynthOptions::default();
        o.genetic.population = 10;
        o.genetic.generations = 5;
        o
    }

    /// Ten figures of 2 s, each with moves at 0.5, 1 and 1.5 s, any of which may follow any.
    fn interchangeable() -> MotionGraph {
        let figs: Vec<(f64, &[f64])> = (0..10).map(|_| (2.0, &[0.5, 1.0, 1.5][..])).collect();
        let edges: Vec<(usize, usize)> =
            (0..10).flat_map(|a| (0..10).map(move |b| (a, b))).collect();
        graph(&figs, &edges)
    }

    /// Figure 0 has moves every 0.5 s, figure 1 none; both may follow either.
    fn two_figures() -> MotionGraph {
        graph(
            &[(2.0, &[0.5, 1.0, 1.5]), (2.0, &[])],
            &[(0, 0), (0, 1), (1, 0), (1, 1)],
        )
    }

    #[test]
    fn greedy_takes_the_figure_whose_moves_hit_the_beats() {
        let g = two_figures();
        let track = steady(0.5, 10.0, 0.5);
        let plan = plan(&track, &g, &SynthOptions::default(), Algorithm::Greedy, 0).unwrap();
        validate(&g, &plan, &SynthOptions::default()).unwrap();
        assert!(plan.segments.iter().all(|s| s.figure == 0), "{plan:?}");
        let m = metrics(&track, &g, &plan);
        // Every beat but those at the figure boundaries (2, 4, 6, 8, 10 s) has a move: 20 − 5.
        assert_eq!(m.song_beats, 20);
        assert_eq!(m.matched_beats, 15, "{m:?}");
        assert_eq!(m.avg_speed_deviation, 0.0);
        assert_eq!(m.coverage_fraction, 1.0);
    }

    #[test]
    fn greedy_warps_to_a_tempo_other_than_the_figures() {
        // Moves every 0.45 s, beats every 0.5 s (speed 0.9) with no beat at figure boundaries.
        let g = graph(&[(1.8, &[0.45, 0.9, 1.35])], &[(0, 0)]);
        let track = steady(0.5, 12.0, 0.5);
        let opts = SynthOptions::default();
        let plan = plan(&track, &g, &opts, Algorithm::Greedy, 0).unwrap();
        validate(&g, &plan, &opts).unwrap();
        let m = metrics(&track, &g, &plan);
        assert_eq!(m.matched_moves, m.moves, "{m:?}");
        assert!(m.matched_beats as f64 >= 0.7 * m.song_beats as f64, "{m:?}");
        assert!(
            m.avg_speed_deviation > 0.05 && m.avg_speed_deviation <= 0.15,
            "{m:?}"
        );
    }

    #[test]
    fn every_algorithm_dances_through_a_20_second_gap_without_beats() {
        let g = two_figures();
        let mut ts: Vec<f64> = (1..=20).map(|k| k as f64 * 0.5).collect();
        ts.extend((0..20).map(|k| 30.0 + k as f64 * 0.5));
        let track = beats_at(&ts, 40.0);
        let opts = small_ga();
        for alg in Algorithm::ALL {
            let plan = plan(&track, &g, &opts, alg, 7).unwrap();
            validate(&g, &plan, &opts).unwrap();
            let m = metrics(&track, &g, &plan);
            assert_eq!(m.coverage_fraction, 1.0, "{alg}");
            // The last figure ends with the song, or plays on past it when no figure fits exactly.
            let end = plan.segments.last().unwrap().end_s;
            assert!((40.0..40.0 + 2.0 / 0.75).contains(&end), "{alg}: {end}");
            // In the gap the dance goes on at normal speed.
            let gap: Vec<&Segment> = plan
                .segments
                .iter()
                .filter(|s| s.start_s > 11.0 && s.end_s < 29.0)
                .collect();
            assert!(gap.len() >= 6, "{alg}: {gap:?}");
            assert!(gap.iter().all(|s| (s.speed() - 1.0).abs() < 1e-9), "{alg}");
        }
    }

    #[test]
    fn the_variety_searches_use_figures_the_greedy_leaves_alone() {
        // Ten interchangeable figures, every one with moves on the beats, each may follow any: the
        // greedy keeps taking the first (ties go to the smoothest transition, then the lowest
        // index); the probabilistic greedy and the genetic algorithm spread over the others at no
        // cost in beats.
        let g = interchangeable();
        let track = steady(0.5, 40.0, 0.5);
        let opts = small_ga();
        let m: Vec<PlanMetrics> = Algorithm::ALL
            .iter()
            .map(|&alg| {
                let plan = plan(&track, &g, &opts, alg, 3).unwrap();
                validate(&g, &plan, &opts).unwrap();
                metrics(&track, &g, &plan)
            })
            .collect();
        assert_eq!(m[0].distinct_figures, 1, "{:?}", m[0]);
        for (alg, v) in Algorithm::ALL.iter().zip(&m).skip(1) {
            assert!(v.distinct_figures >= 8, "{alg}: {v:?}");
            assert!(
                v.matched_beats >= m[0].matched_beats,
                "{alg}: {v:?} against {:?}",
                m[0]
            );
        }
    }

    /// The figure each plan dances at each of `ts`, compared over every pair of plans: the mean
    /// share of those times at which two plans dance different figures.
    fn spread(plans: &[Choreography], ts: &[f64]) -> f64 {
        let at = |p: &Choreography, t: f64| {
            p.segments
                .iter()
                .find(|s| s.start_s <= t && t < s.end_s)
                .map(|s| s.figure)
        };
        let mut sum = 0.0;
        let mut pairs = 0;
        for (i, a) in plans.iter().enumerate() {
            for b in &plans[i + 1..] {
                let differ = ts.iter().filter(|&&t| at(a, t) != at(b, t)).count();
                sum += differ as f64 / ts.len() as f64;
                pairs += 1;
            }
        }
        sum / pairs as f64
    }

    #[test]
    fn islands_hand_back_the_best_plans_of_separate_searches() {
        // Ten interchangeable figures: four islands hand back four plans, each the best of a
        // separate search.
        let g = interchangeable();
        let track = steady(0.5, 40.0, 0.5);
        let ts = track.times();
        let mut one = SynthOptions::default();
        one.genetic.population = 24;
        one.genetic.generations = 20;
        let mut islands = one.clone();
        islands.genetic.islands = 4;
        let best = |ps: &[Choreography]| {
            ps.iter()
                .map(|p| metrics(&track, &g, p).matched_beats)
                .max()
                .unwrap()
        };
        for seed in 0..4 {
            let candidates = |o: &SynthOptions| {
                plan_candidates(&track, &g, o, Algorithm::Genetic, seed, 4, &|_, _| {}).unwrap()
            };
            let (a, b) = (candidates(&one), candidates(&islands));
            assert_eq!(b.len(), 4);
            for p in &b {
                validate(&g, p, &islands).unwrap();
            }
            // The first candidate is the plan the search hands back alone.
            let alone = plan(&track, &g, &islands, Algorithm::Genetic, seed).unwrap();
            assert_eq!(b[0], alone, "seed {seed}");
            // Separate searches: their best plans differ through much of the song.
            let s4 = spread(&b, &ts);
            assert!(s4 > 0.25, "seed {seed}: {s4:.2}");
            // The islands' best plan matches as many beats as one population's.
            assert!(
                best(&b) >= best(&a),
                "seed {seed}: {} {}",
                best(&b),
                best(&a)
            );
        }
    }

    #[test]
    fn judged_children_find_what_the_judge_likes_without_losing_a_beat() {
        // Ten interchangeable figures; the judge likes figure 7, which the search has no reason to
        // prefer.
        let g = interchangeable();
        let track = steady(0.5, 40.0, 0.5);
        let judge = |p: &Choreography| {
            p.segments.iter().filter(|s| s.figure == 7).count() as f64 / p.segments.len() as f64
        };
        let mut opts = SynthOptions::default();
        opts.genetic.population = 24;
        opts.genetic.generations = 20;
        let plain = plan(&track, &g, &opts, Algorithm::Genetic, 2).unwrap();
        let judged = |o: &SynthOptions| {
            plan_judged(&track, &g, o, Algorithm::Genetic, 2, &|_, _| {}, &judge).unwrap()
        };
        // Without re-ranking: the search's plan, not judged.
        assert_eq!(judged(&opts), (plain.clone(), None));
        opts.genetic.rerank = 4;
        let (picked, j0) = judged(&opts);
        let j0 = j0.unwrap();
        assert_eq!(j0, judge(&picked));
        opts.genetic.rerank_generations = 8;
        opts.genetic.rerank_slack = 0.05;
        let (bred, j1) = judged(&opts);
        let j1 = j1.unwrap();
        validate(&g, &bred, &opts).unwrap();
        assert!(j1 > j0, "bred {j1:.3}, picked {j0:.3}");
        let beats = |p: &Choreography| metrics(&track, &g, p).matched_beats;
        assert!(beats(&bred) >= beats(&plain) && beats(&picked) >= beats(&plain));
        // The greedy plans alone.
        let (greedy, none) =
            plan_judged(&track, &g, &opts, Algorithm::Greedy, 2, &|_, _| {}, &judge).unwrap();
        assert_eq!(none, None);
        assert_eq!(
            greedy,
            plan(&track, &g, &opts, Algorithm::Greedy, 2).unwrap()
        );
    }

    #[test]
    fn a_song_without_beats_is_danced_end_to_end() {
        let g = two_figures();
        let track = beats_at(&[], 9.0);
        for alg in Algorithm::ALL {
            let plan = plan(&track, &g, &small_ga(), alg, 1).unwrap();
            validate(&g, &plan, &small_ga()).unwrap();
            assert_eq!(metrics(&track, &g, &plan).coverage_fraction, 1.0);
        }
    }

    #[test]
    fn dead_ends_are_never_entered() {
        // 0 ↔ 1 is a cycle; 2 is a dead end full of perfectly placed moves.
        let g = graph(
            &[(2.0, &[]), (2.0, &[]), (2.0, &[0.5, 1.0, 1.5])],
            &[(0, 1), (1, 0), (0, 2), (1, 2)],
        );
        let track = steady(0.5, 20.0, 0.5);
        for alg in Algorithm::ALL {
            let plan = plan(&track, &g, &small_ga(), alg, 3).unwrap();
            assert!(plan.segments.iter().all(|s| s.figure != 2), "{alg}");
            assert_eq!(metrics(&track, &g, &plan).coverage_fraction, 1.0);
        }
    }

    #[test]
    fn bad_inputs_are_clear_errors() {
        let g = two_figures();
        let o = SynthOptions::default();
        let e = plan(&beats_at(&[1.0, 0.5], 3.0), &g, &o, Algorithm::Greedy, 0).unwrap_err();
        assert!(matches!(e, SynthError::BadBeat { index: 1, .. }), "{e}");
        let e = plan(&beats_at(&[f64::NAN], 3.0), &g, &o, Algorithm::Greedy, 0).unwrap_err();
        assert!(matches!(e, SynthError::BadBeat { index: 0, .. }), "{e}");
        let e = plan(&beats_at(&[], 0.0), &g, &o, Algorithm::Greedy, 0).unwrap_err();
        assert!(e.to_string().contains("duration_s"), "{e}");
        let e = plan(
            &beats_at(&[], 3.0),
            &MotionGraph::default(),
            &o,
            Algorithm::Greedy,
            0,
        )
        .unwrap_err();
        assert!(matches!(e, SynthError::EmptyGraph));
        let acyclic = graph(&[(1.0, &[]), (1.0, &[])], &[(0, 1)]);
        let e = plan(&beats_at(&[], 3.0), &acyclic, &o, Algorithm::Greedy, 0).unwrap_err();
        assert!(matches!(e, SynthError::NoCycle { figures: 2 }), "{e}");
        let mut broken = two_figures();
        broken.next[1][0].to = 9;
        let e = plan(&beats_at(&[], 3.0), &broken, &o, Algorithm::Greedy, 0).unwrap_err();
        assert!(
            e.to_string().contains("figure 1") && e.to_string().contains("9"),
            "{e}"
        );
        let mut slow = o.clone();
        slow.min_speed = 1.5;
        let e = plan(&beats_at(&[], 3.0), &g, &slow, Algorithm::Greedy, 0).unwrap_err();
        assert!(e.to_string().contains("min_speed"), "{e}");
    }

    #[test]
    fn options_parse_and_reject_unknown_or_bad_fields() {
        let o =
            SynthOptions::from_toml_str("max_speed = 1.25\n[genetic]\npopulation = 20\n", "t.toml")
                .unwrap();
        assert_eq!(o.max_speed, 1.25);
        assert_eq!(o.genetic.population, 20);
        assert_eq!(o.min_speed, SynthOptions::default().min_speed);
        let e = SynthOptions::from_toml_str("max_sped = 1.2\n", "t.toml").unwrap_err();
        assert!(
            e.to_string().contains("t.toml") && e.to_string().contains("max_sped"),
            "{e}"
        );
        let e = SynthOptions::from_toml_str("[genetic]\nelite = 100\n", "t.toml").unwrap_err();
        assert!(e.to_string().contains("genetic.elite"), "{e}");
        for bad in ["islands = 0", "population = 8\nislands = 5"] {
            let e =
                SynthOptions::from_toml_str(&format!("[genetic]\n{bad}\n"), "t.toml").unwrap_err();
            assert!(e.to_string().contains("genetic.islands"), "{bad}: {e}");
        }
    }

    #[test]
    fn the_shipped_config_holds_the_defaults() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/config/synth.toml");
        let text = std::fs::read_to_string(path).unwrap();
        assert_eq!(
            SynthOptions::from_toml_str(&text, path).unwrap(),
            SynthOptions::default()
        );
    }

    #[test]
    fn validate_catches_a_jump_the_graph_does_not_allow() {
        let g = graph(&[(1.0, &[]), (1.0, &[])], &[(0, 0), (1, 1)]);
        let seg = |f: usize, a: f64| Segment::at_own_speed(f, a, 1.0);
        let plan = Choreography {
            duration_s: 2.0,
            segments: vec![seg(0, 0.0), seg(1, 1.0)],
        };
        let e = validate(&g, &plan, &SynthOptions::default()).unwrap_err();
        assert!(e.to_string().contains("no such transition"), "{e}");
        let ok = Choreography {
            duration_s: 2.0,
            segments: vec![seg(0, 0.0), seg(0, 1.0)],
        };
        validate(&g, &ok, &SynthOptions::default()).unwrap();
    }

    /// A random strongly connected graph: a ring plus extra edges, figures with random moves.
    fn arb_graph() -> impl Strategy<Value = MotionGraph> {
        (2usize..7)
            .prop_flat_map(|n| {
                (
                    proptest::collection::vec(
                        (0.3f64..3.0, proptest::collection::vec(0.0f64..1.0, 0..6)),
                        n,
                    ),
                    proptest::collection::vec((0..n, 0..n), 0..2 * n),
                )
            })
            .prop_map(|(figs, extra)| {
                let n = figs.len();
                let figs: Vec<(f64, Vec<f64>)> = figs
                    .into_iter()
                    .map(|(d, ms)| (d, ms.into_iter().map(|u| u * d).collect()))
                    .collect();
                let refs: Vec<(f64, &[f64])> =
                    figs.iter().map(|(d, m)| (*d, m.as_slice())).collect();
                let mut edges: Vec<(usize, usize)> = (0..n).map(|i| (i, (i + 1) % n)).collect();
                edges.extend(extra);
                graph(&refs, &edges)
            })
    }

    /// Beats at a random tempo with a random gap, in a song of random length.
    fn arb_track() -> impl Strategy<Value = BeatTrack> {
        (
            60.0f64..200.0,
            5.0f64..60.0,
            0.0f64..1.0,
            0.0f64..25.0,
            proptest::collection::vec(0.0f32..1.0, 8),
        )
            .prop_map(|(bpm, dur, gap_at, gap, strengths)| {
                let period = 60.0 / bpm;
                let (g0, g1) = (gap_at * dur, gap_at * dur + gap);
                let mut t = 0.3;
                let mut beats = Vec::new();
                let mut k = 0;
                while t <= dur {
                    if t < g0 || t > g1 {
                        beats.push(crate::beats::Beat {
                            t,
                            strength: strengths[k % 8],
                        });
                        k += 1;
                    }
                    t += period;
                }
                BeatTrack {
                    duration_s: dur,
                    tempo_bpm: bpm,
                    half_way_onset: None,
                    beats,
                }
            })
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

        #[test]
        fn every_plan_is_a_valid_walk_that_covers_the_song(
            g in arb_graph(), track in arb_track(), alg in 0usize..3, seed in any::<u64>()
        ) {
            let opts = small_ga();
            let alg = Algorithm::ALL[alg];
            let plan = plan(&track, &g, &opts, alg, seed).unwrap();
            // Valid walk, contiguous, speeds in range, speed steps bounded, reaches the end.
            prop_assert!(validate(&g, &plan, &opts).is_ok(), "{:?}", validate(&g, &plan, &opts));
            let m = metrics(&track, &g, &plan);
            prop_assert_eq!(m.coverage_fraction, 1.0);
            prop_assert_eq!(m.coverage_beats, m.song_beats);
            prop_assert!(m.avg_speed_deviation <= opts.max_speed - 1.0 + 1e-9);
            prop_assert!(m.matched_beats <= m.song_beats && m.matched_moves <= m.moves);
            // Same seed, same plan.
            let again = super::plan(&track, &g, &opts, alg, seed).unwrap();
            prop_assert_eq!(plan, again);
        }
    }
}
