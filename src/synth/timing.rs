//! Placing one figure on the song: the time warp that pins its moves onto beats.
//!
//! A figure starts at song time `t0` (where the one before ended) with the previous warp piece's
//! speed. A small dynamic programme over (move, beat) pins chooses which moves land exactly on which
//! beats: between consecutive knots the speed stays in `[min_speed, max_speed]` and changes by at
//! most `max_speed_step`; after the last pin the figure plays out at a speed eased back towards 1.
//! Every search in this module (greedy, probabilistic, genetic) lays figures out with
//! [`Ctx::place`], so a walk of the graph always maps to the same timing.

use super::{Choreography, Segment, SynthError, SynthOptions, WarpKnot};
use crate::beats::BeatTrack;
use crate::mocap::MotionGraph;

/// A figure's timing facts at normal speed.
#[derive(Clone, Debug)]
pub(crate) struct FigInfo {
    /// Duration, seconds.
    pub dur: f64,
    /// Distinct move times in `(0, dur)`, increasing, with the strongest strength at that time.
    pub moves: Vec<(f64, f32)>,
    /// The times of the strong moves among them (`local.off_beat_strength`, or at least
    /// `local.off_beat_rise` deep), increasing.
    pub strong: Vec<f64>,
}

/// Everything the searches share: the song's beats, the usable figures, their successors.
pub(crate) struct Ctx<'a> {
    pub opts: &'a SynthOptions,
    /// Song length, seconds.
    pub end: f64,
    pub beats: Vec<f64>,
    pub strength: Vec<f32>,
    pub figs: Vec<FigInfo>,
    /// Usable successors of each figure, smoothest transition first.
    pub succ: Vec<Vec<usize>>,
    /// The live figures, in index order (the candidates of the first figure).
    pub starts: Vec<usize>,
    /// The shortest duration among each figure's usable successors (infinite for none).
    pub succ_min_dur: Vec<f64>,
    /// The median beat interval, seconds (a move farther than this from every beat is not "off" it).
    pub period: f64,
}

/// One figure laid out on the song.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Placement {
    pub figure: usize,
    pub t0: f64,
    pub t_end: f64,
    /// Speed of the last warp piece (the next figure starts from it).
    pub s_out: f64,
    pub knots: Vec<WarpKnot>,
    /// The local objective (hits, misses, strength, speed costs).
    pub net: f64,
    pub hits: u32,
    pub misses: u32,
    /// The dance ends with this figure (at the song's end, or past it when nothing else fits).
    pub is_final: bool,
}

#[derive(Clone, Copy, Debug)]
struct Node {
    local: f64,
    song: f64,
    /// Speed of the piece that arrives here.
    s_in: f64,
    /// First beat not yet accounted for (hit or missed).
    cursor: usize,
    value: f64,
    hits: u32,
    misses: u32,
    prev: usize,
}

const EPS: f64 = 1e-9;

impl<'a> Ctx<'a> {
    /// Checks the inputs and precomputes what the searches reuse.
    pub fn new(
        track: &BeatTrack,
        graph: &'a MotionGraph,
        opts: &'a SynthOptions,
    ) -> Result<Ctx<'a>, SynthError> {
        opts.validate()
            .map_err(|(field, expected)| SynthError::BadOption {
                file: "SynthOptions".into(),
                field,
                expected,
            })?;
        if !(track.duration_s.is_finite() && track.duration_s > 0.0) {
            return Err(SynthError::BadSong {
                field: "duration_s".into(),
                got: track.duration_s,
                expected: "seconds above 0".into(),
            });
        }
        let mut beats = Vec::with_capacity(track.beats.len());
        let mut strength = Vec::with_capacity(track.beats.len());
        let mut last = f64::NEG_INFINITY;
        for (i, b) in track.beats.iter().enumerate() {
            if !b.t.is_finite() || b.t < 0.0 {
                return Err(SynthError::BadBeat {
                    index: i,
                    t: b.t,
                    expected: "a finite time ≥ 0".into(),
                });
            }
            if b.t <= last {
                return Err(SynthError::BadBeat {
                    index: i,
                    t: b.t,
                    expected: format!("a time after the beat before ({last})"),
                });
            }
            last = b.t;
            if b.t > track.duration_s {
                continue; // a tracker may put the last beat at the very end; nothing can dance after it
            }
            beats.push(b.t);
            strength.push(if b.strength.is_finite() {
                b.strength.clamp(0.0, 1.0)
            } else {
                0.0
            });
        }
        let n = graph.figures.len();
        if n == 0 {
            return Err(SynthError::EmptyGraph);
        }
        if graph.next.len() != n {
            return Err(SynthError::BadGraph {
                figure: n.min(graph.next.len()),
                expected: format!(
                    "`next` with one list per figure ({n}), got {}",
                    graph.next.len()
                ),
            });
        }
        let mut figs = Vec::with_capacity(n);
        for (i, f) in graph.figures.iter().enumerate() {
            let clip = graph
                .clips
                .get(f.clip)
                .ok_or_else(|| SynthError::BadGraph {
                    figure: i,
                    expected: format!("a clip index below {}, got {}", graph.clips.len(), f.clip),
                })?;
            let past_clip = !clip.poses.is_empty() && f.end_frame >= clip.poses.len();
            if f.end_frame < f.start_frame || past_clip {
                return Err(SynthError::BadGraph {
                    figure: i,
                    expected: format!(
                        "start_frame ≤ end_frame < {} frames, got {}..={}",
                        clip.poses.len(),
                        f.start_frame,
                        f.end_frame
                    ),
                });
            }
            if !(clip.frame_time_s.is_finite() && clip.frame_time_s > 0.0) {
                return Err(SynthError::BadGraph {
                    figure: i,
                    expected: format!(
                        "clip `{}` with a frame time above 0, got {}",
                        clip.name, clip.frame_time_s
                    ),
                });
            }
            let dur = graph.duration_s(i);
            let mut moves: Vec<(f64, f32)> = Vec::with_capacity(f.moves.len());
            let mut strong: Vec<f64> = Vec::new();
            let l = &opts.local;
            for m in &f.moves {
                if m.frame <= f.start_frame || m.frame >= f.end_frame {
                    continue; // the start is fixed by the figure before; the end belongs to the next
                }
                let t = (m.frame - f.start_frame) as f64 * clip.frame_time_s;
                let s = if m.strength.is_finite() {
                    m.strength.clamp(0.0, 1.0)
                } else {
                    0.0
                };
                match moves.iter_mut().find(|(u, _)| (*u - t).abs() < EPS) {
                    Some(e) => e.1 = e.1.max(s),
                    None => moves.push((t, s)),
                }
                let rise = if m.rise.is_finite() { m.rise } else { 0.0 };
                if super::metrics::is_accent(s, rise, l.off_beat_strength, l.off_beat_rise)
                    && !strong.iter().any(|u| (*u - t).abs() < EPS)
                {
                    strong.push(t);
                }
            }
            moves.sort_by(|a, b| a.0.total_cmp(&b.0));
            strong.sort_by(f64::total_cmp);
            figs.push(FigInfo { dur, moves, strong });
        }
        for (i, edges) in graph.next.iter().enumerate() {
            for e in edges {
                if e.to >= n {
                    return Err(SynthError::BadGraph {
                        figure: i,
                        expected: format!("edges to figures below {n}, got one to {}", e.to),
                    });
                }
            }
        }
        let usable: Vec<bool> = figs.iter().map(|f| f.dur >= opts.min_figure_s).collect();
        // Live = usable and with a usable successor that is live: prune dead ends until none is left.
        let mut live = usable.clone();
        loop {
            let mut changed = false;
            for i in 0..n {
                if live[i] && !graph.next[i].iter().any(|e| live[e.to]) {
                    live[i] = false;
                    changed = true;
                }
            }
            if !changed {
                break;
            }
        }
        let starts: Vec<usize> = (0..n).filter(|&i| live[i]).collect();
        if starts.is_empty() {
            return Err(SynthError::NoCycle { figures: n });
        }
        let succ: Vec<Vec<usize>> = graph
            .next
            .iter()
            .map(|edges| {
                let mut v: Vec<(f32, usize)> = edges
                    .iter()
                    .filter(|e| live[e.to])
                    .map(|e| (e.distance, e.to))
                    .collect();
                v.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
                v.dedup_by_key(|x| x.1);
                v.into_iter().map(|x| x.1).collect()
            })
            .collect();
        let succ_min_dur = succ
            .iter()
            .map(|v: &Vec<usize>| v.iter().map(|&j| figs[j].dur).fold(f64::INFINITY, f64::min))
            .collect();
        let period = super::metrics::beat_period(&beats);
        Ok(Ctx {
            period,
            opts,
            end: track.duration_s,
            beats,
            strength,
            figs,
            succ,
            starts,
            succ_min_dur,
        })
    }

    /// Index of the first beat at or after `t`.
    pub fn lower(&self, t: f64) -> usize {
        self.beats.partition_point(|&b| b < t)
    }

    /// Whether a move at song time `t` is off the beat: farther than the match window from every
    /// beat, within a beat period of one.
    fn is_off_beat(&self, t: f64) -> bool {
        let i = self.lower(t);
        let mut d = f64::INFINITY;
        if i > 0 {
            d = t - self.beats[i - 1];
        }
        if let Some(&b) = self.beats.get(i) {
            d = d.min(b - t);
        }
        d > self.opts.match_window_s + EPS && d <= self.period
    }

    /// The cost of the strong moves of `fig` strictly between figure times `a` and `b` that fall off
    /// the beat when figure time `a` plays at song time `song` at speed `s`.
    fn off_beat_cost(&self, fig: &FigInfo, a: f64, b: f64, song: f64, s: f64) -> f64 {
        let w = self.opts.local.off_beat;
        if w == 0.0 || fig.strong.is_empty() {
            return 0.0;
        }
        let from = fig.strong.partition_point(|&m| m <= a + EPS);
        let mut n = 0u32;
        for &m in &fig.strong[from..] {
            if m >= b - EPS {
                break;
            }
            if self.is_off_beat(song + (m - a) / s) {
                n += 1;
            }
        }
        w * n as f64
    }

    /// The speed after the last pin: eased back towards 1 by at most one speed step.
    fn ease(&self, s: f64) -> f64 {
        let step = self.opts.max_speed_step;
        s + (1.0 - s).clamp(-step, step)
    }

    /// Lays out `figure` from song time `t0`, arriving with speed `s_in`.
    pub fn place(&self, figure: usize, t0: f64, s_in: f64) -> Placement {
        let o = self.opts;
        let lw = &o.local;
        let fig = &self.figs[figure];
        let (smin, smax, step) = (o.min_speed, o.max_speed, o.max_speed_step);
        let mut nodes: Vec<Node> = Vec::with_capacity(1 + fig.moves.len() * 3);
        nodes.push(Node {
            local: 0.0,
            song: t0,
            s_in,
            cursor: self.lower(t0),
            value: 0.0,
            hits: 0,
            misses: 0,
            prev: usize::MAX,
        });
        for &(m, ms) in &fig.moves {
            let lo = t0 + m / smax;
            let hi = (t0 + m / smin).min(self.end);
            let first = self.lower(lo - EPS);
            let layer_start = nodes.len();
            for j in first..self.beats.len() {
                let b = self.beats[j];
                if b > hi + EPS {
                    break;
                }
                let gain = lw.hit + lw.strength * (self.strength[j] * ms) as f64;
                let mut best: Option<Node> = None;
                for (pi, p) in nodes[..layer_start].iter().enumerate() {
                    if p.local >= m || p.song >= b || p.cursor > j {
                        continue;
                    }
                    let dt = b - p.song;
                    let s = (m - p.local) / dt;
                    if s < smin - EPS || s > smax + EPS || (s - p.s_in).abs() > step + EPS {
                        continue;
                    }
                    let missed = (j - p.cursor) as u32;
                    let v = p.value + gain
                        - lw.miss * missed as f64
                        - lw.speed_dev * dt * (s - 1.0).abs()
                        - lw.speed_step * (s - p.s_in).abs()
                        - self.off_beat_cost(fig, p.local, m, p.song, s);
                    if best.is_none_or(|q| v > q.value) {
                        best = Some(Node {
                            local: m,
                            song: b,
                            s_in: s,
                            cursor: j + 1,
                            value: v,
                            hits: p.hits + 1,
                            misses: p.misses + missed,
                            prev: pi,
                        });
                    }
                }
                if let Some(n) = best {
                    nodes.push(n);
                }
            }
        }
        // Close the figure from each node: play the rest at an eased speed, or, near the end of the
        // song, warp the rest so the dance ends exactly with the song.
        let natural = |p: &Node| {
            let s = self.ease(p.s_in);
            let t_end = p.song + (fig.dur - p.local) / s;
            (s, t_end)
        };
        let close = |p: &Node, s: f64, t_end: f64| {
            let c = self.lower(t_end).max(p.cursor);
            let missed = (c - p.cursor) as u32;
            let dt = t_end - p.song;
            let v = p.value
                - lw.miss * missed as f64
                - lw.speed_dev * dt * (s - 1.0).abs()
                - lw.speed_step * (s - p.s_in).abs()
                - self.off_beat_cost(fig, p.local, fig.dur, p.song, s);
            (v, missed)
        };
        let mut best_nat: Option<(f64, usize, f64, f64, u32)> = None;
        for (i, p) in nodes.iter().enumerate() {
            let (s, t_end) = natural(p);
            let (v, missed) = close(p, s, t_end);
            if best_nat.is_none_or(|b| v > b.0) {
                best_nat = Some((v, i, s, t_end, missed));
            }
        }
        let (mut v, mut at, mut s_out, mut t_end, mut missed) =
            best_nat.expect("the start node always closes");
        let mut is_final = t_end >= self.end - EPS;
        // The shortest gap another figure can fill after this one, starting at speed s_out.
        let fill = self.succ_min_dur[figure] / smax.min(s_out + step);
        if is_final || self.end - t_end < fill {
            // End exactly at the song's end if some node can reach it within the speed limits.
            let mut best_fin: Option<(f64, usize, f64, u32)> = None;
            for (i, p) in nodes.iter().enumerate() {
                if p.song >= self.end - EPS {
                    continue;
                }
                let s = (fig.dur - p.local) / (self.end - p.song);
                if s < smin - EPS || s > smax + EPS || (s - p.s_in).abs() > step + EPS {
                    continue;
                }
                let (fv, fm) = close(p, s, self.end);
                if best_fin.is_none_or(|b| fv > b.0) {
                    best_fin = Some((fv, i, s, fm));
                }
            }
            if let Some((fv, i, s, fm)) = best_fin {
                (v, at, s_out, t_end, missed, is_final) = (fv, i, s, self.end, fm, true);
            }
        }
        let mut chain = Vec::new();
        let mut k = at;
        while k != usize::MAX {
            chain.push(k);
            k = nodes[k].prev;
        }
        chain.reverse();
        let mut knots: Vec<WarpKnot> = chain
            .iter()
            .map(|&k| WarpKnot {
                song_s: nodes[k].song,
                local_s: nodes[k].local,
            })
            .collect();
        knots.push(WarpKnot {
            song_s: t_end,
            local_s: fig.dur,
        });
        let last = &nodes[at];
        Placement {
            figure,
            t0,
            t_end,
            s_out,
            knots,
            net: v,
            hits: last.hits,
            misses: last.misses + missed,
            is_final,
        }
    }

    /// The successors a walk may take after `prev` (`None`: the first figure).
    pub fn candidates(&self, prev: Option<usize>) -> &[usize] {
        match prev {
            Some(p) => &self.succ[p],
            None => &self.starts,
        }
    }

    /// Lays out a whole walk, as far as it goes or until the dance ends.
    #[cfg(test)]
    pub fn layout(&self, walk: &[usize]) -> Vec<Placement> {
        let mut out: Vec<Placement> = Vec::with_capacity(walk.len());
        let (mut t, mut s) = (0.0, 1.0);
        for &f in walk {
            let p = self.place(f, t, s);
            t = p.t_end;
            s = p.s_out;
            let fin = p.is_final;
            out.push(p);
            if fin {
                break;
            }
        }
        out
    }
}

/// The choreography of laid-out figures.
pub(crate) fn to_choreography(end: f64, placements: &[Placement]) -> Choreography {
    Choreography {
        duration_s: end,
        segments: placements
            .iter()
            .map(|p| Segment {
                figure: p.figure,
                start_s: p.t0,
                end_s: p.t_end,
                warp: p.knots.clone(),
            })
            .collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synth::testutil::*;

    #[test]
    fn a_figure_whose_moves_fall_on_the_beats_plays_at_normal_speed() {
        // Beats every 0.5 s; a 2 s figure with moves every 0.5 s starting at 0.
        let g = graph(&[(2.0, &[0.5, 1.0, 1.5])], &[(0, 0)]);
        let track = steady(0.5, 10.0, 0.0);
        let opts = SynthOptions::default();
        let ctx = Ctx::new(&track, &g, &opts).unwrap();
        let p = ctx.place(0, 0.0, 1.0);
        assert_eq!(p.hits, 3);
        assert!((p.t_end - 2.0).abs() < 1e-9, "{p:?}");
        assert!((p.s_out - 1.0).abs() < 1e-9);
    }

    #[test]
    fn strong_moves_left_on_the_and_cost_what_the_options_say() {
        // Beats every 0.5 s. Both figures hit the beats at 0.5, 1.0 and 1.5; the first also
        // accents the "and" at 0.75 and 1.25, which no warp within the speed limits can pin.
        let g = graph(
            &[(2.0, &[0.5, 0.75, 1.0, 1.25, 1.5]), (2.0, &[0.5, 1.0, 1.5])],
            &[(0, 1), (1, 0)],
        );
        let track = steady(0.5, 10.0, 0.0);
        let mut opts = SynthOptions::default();
        let ctx = Ctx::new(&track, &g, &opts).unwrap();
        let (eighths, quarters) = (ctx.place(0, 0.0, 1.0), ctx.place(1, 0.0, 1.0));
        assert_eq!((eighths.hits, quarters.hits), (3, 3));
        let cost = quarters.net - eighths.net;
        assert!((cost - 2.0 * opts.local.off_beat).abs() < 1e-9, "{cost}");
        opts.local.off_beat = 0.0;
        let ctx = Ctx::new(&track, &g, &opts).unwrap();
        assert!((ctx.place(1, 0.0, 1.0).net - ctx.place(0, 0.0, 1.0).net).abs() < 1e-9);
    }

    #[test]
    fn a_weak_but_deep_move_on_the_and_costs_the_warp_by_its_rise() {
        // As above, with the "and" accents weak (strength 0.1) and deep (rise 0.6 rad/s).
        let mut g = graph(
            &[(2.0, &[0.5, 0.75, 1.0, 1.25, 1.5]), (2.0, &[0.5, 1.0, 1.5])],
            &[(0, 1), (1, 0)],
        );
        for k in [1, 3] {
            let m = &mut g.figures[0].moves[k];
            (m.strength, m.rise) = (0.1, 0.6);
        }
        let track = steady(0.5, 10.0, 0.0);
        let mut opts = SynthOptions::default();
        opts.local.off_beat_rise = 0.0;
        let net = |opts: &SynthOptions| {
            let ctx = Ctx::new(&track, &g, opts).unwrap();
            ctx.place(1, 0.0, 1.0).net - ctx.place(0, 0.0, 1.0).net
        };
        assert!(
            net(&opts).abs() < 1e-9,
            "weak moves are free by strength alone"
        );
        opts.local.off_beat_rise = 0.5;
        assert!((net(&opts) - 2.0 * opts.local.off_beat).abs() < 1e-9);
    }

    #[test]
    fn moves_off_the_beat_are_warped_onto_it() {
        // Moves at 0.45 s intervals, beats at 0.5 s: speed 0.9 pins all of them.
        let g = graph(&[(1.8, &[0.45, 0.9, 1.35])], &[(0, 0)]);
        let track = steady(0.5, 10.0, 0.0);
        let opts = SynthOptions::default();
        let ctx = Ctx::new(&track, &g, &opts).unwrap();
        let p = ctx.place(0, 0.0, 1.0);
        assert_eq!(p.hits, 3, "{p:?}");
        for (k, want) in p.knots[1..4].iter().zip([0.5, 1.0, 1.5]) {
            assert!((k.song_s - want).abs() < 1e-9, "{:?}", p.knots);
        }
    }

    #[test]
    fn the_last_figure_is_warped_to_end_with_the_song() {
        let g = graph(&[(1.0, &[])], &[(0, 0)]);
        let track = steady(0.5, 2.1, 0.0);
        let opts = SynthOptions::default();
        let ctx = Ctx::new(&track, &g, &opts).unwrap();
        let ps = ctx.layout(&[0, 0, 0, 0]);
        assert_eq!(ps.len(), 2);
        assert!(ps[1].is_final);
        assert_eq!(ps[1].t_end, 2.1);
    }
}
