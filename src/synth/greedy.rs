//! Greedy search with backtracking, and the probabilistic greedy.
//!
//! Figure by figure from the start of the song, every successor of the current figure is laid out
//! ([`Ctx::place`]) and ranked by its local objective (beats hit, beats missed, strength, speed
//! costs). Before committing to one, the search looks `lookahead_s` seconds ahead with a beam of
//! `beam_width` partial paths and takes the first step of the best (the paper's greedy with
//! backtracking: a choice that leads into a passage where no move meets the beats is undone in the
//! beam before it is made).
//!
//! The probabilistic variant charges a figure for each use already in the dance or earlier in the
//! look-ahead path (`reuse_cost · (1 − exp(−reject_rate · uses))`), so its beam looks for paths
//! through figures not danced yet; the best path of each of the `candidates` best next figures is
//! kept, and it walks down their ranking rejecting a candidate with probability
//! `1 − exp(−reject_rate · uses)`, among candidates within `reject_margin` of the best. The greedy
//! charges nothing and keeps only the `beam_width` best paths.

use super::timing::{Ctx, Placement};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use std::collections::HashMap;
use std::rc::Rc;

/// Placements already laid out in one search, by figure, start time and arriving speed: the
/// look-ahead of consecutive choices explores mostly the same placements, and [`Ctx::place`] is a
/// function of those three, so each is laid out once.
#[derive(Default)]
pub(crate) struct Memo(HashMap<(usize, u64, u64), Rc<Placement>>);

impl Memo {
    fn place(&mut self, ctx: &Ctx, figure: usize, t0: f64, s_in: f64) -> Rc<Placement> {
        if self.0.len() > 1 << 16 {
            // Nothing before the earliest start still asked for is needed again.
            self.0.retain(|_, p| p.t0 >= t0);
        }
        self.0
            .entry((figure, t0.to_bits(), s_in.to_bits()))
            .or_insert_with(|| Rc::new(ctx.place(figure, t0, s_in)))
            .clone()
    }
}

/// The ranking key of a placement: its local objective, with a dance that runs past the song's end
/// charged for the overrun, and speed deviation beyond the plan's limit (`score.speed_dev_limit`
/// on average over the figure) charged steeply.
fn key(ctx: &Ctx, p: &Placement) -> f64 {
    let over = (p.t_end - ctx.end).max(0.0);
    let dev: f64 = p
        .knots
        .windows(2)
        .map(|k| {
            let dt = k[1].song_s - k[0].song_s;
            if dt > 0.0 {
                ((k[1].local_s - k[0].local_s) / dt - 1.0).abs() * dt
            } else {
                0.0
            }
        })
        .sum();
    let excess = (dev - ctx.opts.score.speed_dev_limit * (p.t_end - p.t0)).max(0.0);
    p.net - 2.0 * ctx.opts.local.miss * over - ctx.opts.local.speed_dev_excess * excess
}

/// What the probabilistic greedy charges a figure for being used again: `reuse_cost · (1 −
/// exp(−reject_rate · uses))`, `uses` counting the dance so far and the look-ahead path. The plain
/// greedy has none.
#[derive(Clone, Copy)]
struct Reuse<'u> {
    uses: &'u [u32],
    cost: f64,
    rate: f64,
}

impl Reuse<'_> {
    fn charge(&self, figure: usize, path: &[usize]) -> f64 {
        let n = self.uses[figure] + path.iter().filter(|&&f| f == figure).count() as u32;
        self.cost * (1.0 - (-self.rate * n as f64).exp())
    }
}

/// All successors laid out from where `prev` ends, best first (ties keep the smoothest transition),
/// each ranked by its key less the reuse charge (`path`: the figures of the look-ahead path so far).
fn ranked(
    ctx: &Ctx,
    prev: Option<&Placement>,
    reuse: Option<Reuse>,
    path: &[usize],
    memo: &mut Memo,
) -> Vec<(f64, Rc<Placement>)> {
    let (t, s, f) = match prev {
        Some(p) => (p.t_end, p.s_out, Some(p.figure)),
        None => (0.0, 1.0, None),
    };
    let mut v: Vec<(f64, Rc<Placement>)> = ctx
        .candidates(f)
        .iter()
        .map(|&c| {
            let p = memo.place(ctx, c, t, s);
            let charge = reuse.map_or(0.0, |r| r.charge(c, path));
            (key(ctx, &p) - charge, p)
        })
        .collect();
    v.sort_by(|a, b| b.0.total_cmp(&a.0));
    v
}

/// One partial path of the look-ahead beam.
struct Path {
    /// Sum of the keys of its placements.
    sum: f64,
    last: Rc<Placement>,
    /// Index of its first step in the candidates.
    first: usize,
    /// Its figures, when reuse is charged (empty otherwise).
    figs: Vec<usize>,
}

/// A path the beam may keep: `last` after path `from` of the beam before (`usize::MAX`: none),
/// or that path itself when it is not `grown`.
struct Next {
    sum: f64,
    last: Rc<Placement>,
    first: usize,
    from: usize,
    grown: bool,
}

/// Looks `lookahead_s` seconds ahead with a beam of `beam_width` partial paths that start with the
/// given candidates, ranked by their objective per song second; returns the order in which the
/// candidates' best paths rank (indices into `cands`), with each path's objective over the horizon
/// (its rate times the horizon). Besides the `beam_width` best paths, the best path of each of the
/// first `keep_firsts` candidates stays in the beam, so that many first steps come back valued.
fn look_ahead(
    ctx: &Ctx,
    cands: &[(f64, Rc<Placement>)],
    reuse: Option<Reuse>,
    keep_firsts: usize,
    memo: &mut Memo,
) -> Vec<(usize, f64)> {
    let g = &ctx.opts.greedy;
    let t0 = cands[0].1.t0;
    let horizon = t0 + g.lookahead_s;
    let rate = |sum: f64, p: &Placement| sum / (p.t_end - t0).max(1e-6);
    let done = |p: &Placement| p.is_final || p.t_end >= horizon;
    // Keeps the best paths of `next` (the `beam_width` best, and the best of each of the first
    // `keep_firsts` first steps) and makes them the beam after `old`.
    let prune = |mut next: Vec<Next>, old: &[Path]| -> Vec<Path> {
        next.sort_by(|x, y| {
            rate(y.sum, &y.last)
                .total_cmp(&rate(x.sum, &x.last))
                .then(x.first.cmp(&y.first))
        });
        if keep_firsts == 0 {
            next.truncate(g.beam_width);
        } else {
            let mut seen = vec![false; keep_firsts];
            let mut kept = 0;
            next.retain(|e| {
                let new_first =
                    e.first < keep_firsts && !std::mem::replace(&mut seen[e.first], true);
                let keep = kept < g.beam_width || new_first;
                kept += keep as usize;
                keep
            });
        }
        next.into_iter()
            .map(|n| {
                let mut figs = old.get(n.from).map_or_else(Vec::new, |p| p.figs.clone());
                if n.grown && reuse.is_some() {
                    figs.push(n.last.figure);
                }
                Path {
                    sum: n.sum,
                    last: n.last,
                    first: n.first,
                    figs,
                }
            })
            .collect()
    };
    let start: Vec<Next> = cands
        .iter()
        .enumerate()
        .map(|(i, (k, p))| Next {
            sum: *k,
            last: p.clone(),
            first: i,
            from: usize::MAX,
            grown: true,
        })
        .collect();
    let mut beam = prune(start, &[]);
    while !beam.iter().all(|e| done(&e.last)) {
        let mut next = Vec::with_capacity(beam.len() * 4);
        for (from, e) in beam.iter().enumerate() {
            if done(&e.last) {
                next.push(Next {
                    sum: e.sum,
                    last: e.last.clone(),
                    first: e.first,
                    from,
                    grown: false,
                });
            } else {
                for (k, q) in ranked(ctx, Some(&e.last), reuse, &e.figs, memo) {
                    next.push(Next {
                        sum: e.sum + k,
                        last: q,
                        first: e.first,
                        from,
                        grown: true,
                    });
                }
            }
        }
        beam = prune(next, &beam);
    }
    let mut order: Vec<(usize, f64)> = Vec::with_capacity(cands.len());
    for e in &beam {
        if !order.iter().any(|o| o.0 == e.first) {
            order.push((e.first, rate(e.sum, &e.last) * g.lookahead_s));
        }
    }
    order
}

/// Chooses the next placement after `prev`.
fn step(
    ctx: &Ctx,
    prev: Option<&Placement>,
    uses: &[u32],
    lookahead: bool,
    rng: Option<&mut ChaCha8Rng>,
    reuse_cost: f64,
    memo: &mut Memo,
) -> Placement {
    let g = &ctx.opts.greedy;
    let reuse = rng.is_some().then_some(Reuse {
        uses,
        cost: reuse_cost,
        rate: g.reject_rate,
    });
    let mut cands = ranked(ctx, prev, reuse, &[], memo);
    if lookahead && g.lookahead_s > 0.0 && cands.len() > 1 {
        // Only candidates whose best path survived the beam stay, in its order, each with the
        // objective of that path (so the probabilistic choice below compares whole paths).
        let keep_firsts = if reuse.is_some() {
            g.candidates.min(cands.len())
        } else {
            0
        };
        let order = look_ahead(ctx, &cands, reuse, keep_firsts, memo);
        let mut taken: Vec<Option<(f64, Rc<Placement>)>> = cands.into_iter().map(Some).collect();
        cands = order
            .iter()
            .filter_map(|&(i, v)| taken[i].take().map(|(_, p)| (v, p)))
            .collect();
    }
    match rng {
        None => Rc::unwrap_or_clone(cands.swap_remove(0).1),
        Some(rng) => {
            // Among candidates about as good as the choice, reject often-used figures at random.
            let best = cands[0].0;
            let eligible = 1 + cands[1..]
                .iter()
                .take_while(|(k, _)| *k >= best - g.reject_margin)
                .count();
            let mut pick = eligible - 1;
            for (i, (_, p)) in cands.iter().take(eligible).enumerate() {
                let reject = 1.0 - (-g.reject_rate * uses[p.figure] as f64).exp();
                if rng.gen::<f64>() >= reject {
                    pick = i;
                    break;
                }
            }
            Rc::unwrap_or_clone(cands.swap_remove(pick).1)
        }
    }
}

/// Continues a dance from its last placement to the end of the song: the greedy (`rng` None) or
/// the probabilistic greedy charging reused figures `reuse_cost` (`rng` Some).
pub(crate) fn extend(
    ctx: &Ctx,
    out: &mut Vec<Placement>,
    lookahead: bool,
    mut rng: Option<&mut ChaCha8Rng>,
    reuse_cost: f64,
) {
    let mut uses = vec![0u32; ctx.figs.len()];
    for p in out.iter() {
        uses[p.figure] += 1;
    }
    let mut memo = Memo::default();
    // Each figure advances the song by at least min_figure_s / max_speed, so this always ends.
    while !out.last().is_some_and(|p| p.is_final) {
        let p = step(
            ctx,
            out.last(),
            &uses,
            lookahead,
            rng.as_deref_mut(),
            reuse_cost,
            &mut memo,
        );
        uses[p.figure] += 1;
        out.push(p);
    }
}

/// Continues a dance with the probabilistic greedy (with look-ahead) until it reaches song time
/// `until` or the song's end, charging reused figures by `uses` (which counts what it adds).
pub(crate) fn extend_until(
    ctx: &Ctx,
    out: &mut Vec<Placement>,
    uses: &mut [u32],
    rng: &mut ChaCha8Rng,
    reuse_cost: f64,
    until: f64,
    memo: &mut Memo,
) {
    while !out.last().is_some_and(|p| p.is_final || p.t_end >= until) {
        let p = step(ctx, out.last(), uses, true, Some(rng), reuse_cost, memo);
        uses[p.figure] += 1;
        out.push(p);
    }
}

fn distinct(ctx: &Ctx, ps: &[Placement]) -> usize {
    let mut used = vec![false; ctx.figs.len()];
    for p in ps {
        used[p.figure] = true;
    }
    used.iter().filter(|&&u| u).count()
}

/// Greedy with backtracking (`rng` None) or the probabilistic greedy (`rng` Some).
///
/// The probabilistic greedy is asked for `greedy.variety_floor` times the distinct figures of
/// the greedy plan (at most every usable figure): while its plan falls short, it dances again with
/// the reuse charge doubled, at most `greedy.escalations` times, and keeps the first plan that
/// reaches the floor (or, if none does, the one with the most distinct figures). How much reuse
/// must cost depends on how many figures the song needs against how many the library has and how
/// they connect: a short song danced with a large library can avoid nearly every repeat, a long one
/// cannot, and one fixed charge does not fit both.
pub(crate) fn run(ctx: &Ctx, rng: Option<&mut ChaCha8Rng>) -> Vec<Placement> {
    let g = &ctx.opts.greedy;
    let mut out = Vec::new();
    let Some(rng) = rng else {
        extend(ctx, &mut out, true, None, g.reuse_cost);
        return out;
    };
    extend(ctx, &mut out, true, Some(&mut *rng), g.reuse_cost);
    if g.variety_floor <= 0.0 || g.escalations == 0 {
        return out;
    }
    let greedy_plan = run(ctx, None);
    let floor = (g.variety_floor * distinct(ctx, &greedy_plan) as f64).min(ctx.starts.len() as f64);
    let mut best_n = distinct(ctx, &out);
    let mut cost = g.reuse_cost;
    for _ in 0..g.escalations {
        if best_n as f64 >= floor {
            break;
        }
        cost *= 2.0;
        let mut again = Vec::new();
        extend(ctx, &mut again, true, Some(&mut *rng), cost);
        let n = distinct(ctx, &again);
        if n > best_n {
            best_n = n;
            out = again;
        }
    }
    out
}
