//! Greedy search with backtracking, and the probabilistic greedy.
//!
//! Figure by figure from the start of the song, every successor of the current figure is laid out
//! ([`Ctx::place`]) and ranked by its local objective (beats hit, beats missed, strength, speed
//! costs). Before committing to one, the search looks `lookahead_s` seconds ahead with a beam of
//! `beam_width` partial paths and takes the first step of the best (the paper's greedy with
//! backtracking: a choice that leads into a passage where no move meets the beats is undone in the
//! beam before it is made). The probabilistic variant walks down the
//! ranking and rejects a candidate with a probability that grows with how often its figure was
//! already used, among candidates within `reject_margin` of the best.

use super::timing::{Ctx, Placement};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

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
) -> Vec<(f64, Placement)> {
    let (t, s, f) = match prev {
        Some(p) => (p.t_end, p.s_out, Some(p.figure)),
        None => (0.0, 1.0, None),
    };
    let mut v: Vec<(f64, Placement)> = ctx
        .candidates(f)
        .iter()
        .map(|&c| {
            let p = ctx.place(c, t, s);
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
    last: Placement,
    /// Index of its first step in the candidates.
    first: usize,
    /// Its figures, when reuse is charged (empty otherwise).
    figs: Vec<usize>,
}

/// Looks `lookahead_s` seconds ahead with a beam of `beam_width` partial paths that start with the
/// given candidates, ranked by their objective per song second; returns the order in which the
/// candidates' best paths rank (indices into `cands`), with each path's objective over the horizon
/// (its rate times the horizon). Besides the `beam_width` best paths, the best path of each of the
/// first `keep_firsts` candidates stays in the beam, so that many first steps come back valued.
fn look_ahead(
    ctx: &Ctx,
    cands: &[(f64, Placement)],
    reuse: Option<Reuse>,
    keep_firsts: usize,
) -> Vec<(usize, f64)> {
    let g = &ctx.opts.greedy;
    let t0 = cands[0].1.t0;
    let horizon = t0 + g.lookahead_s;
    let rate = |sum: f64, p: &Placement| sum / (p.t_end - t0).max(1e-6);
    let done = |p: &Placement| p.is_final || p.t_end >= horizon;
    let mut beam: Vec<Path> = cands
        .iter()
        .enumerate()
        .map(|(i, (k, p))| Path {
            sum: *k,
            last: p.clone(),
            first: i,
            figs: if reuse.is_some() {
                vec![p.figure]
            } else {
                Vec::new()
            },
        })
        .collect();
    let prune = |b: &mut Vec<Path>| {
        b.sort_by(|x, y| {
            rate(y.sum, &y.last)
                .total_cmp(&rate(x.sum, &x.last))
                .then(x.first.cmp(&y.first))
        });
        if keep_firsts == 0 {
            b.truncate(g.beam_width);
        } else {
            let mut seen = vec![false; keep_firsts];
            let mut kept = 0;
            b.retain(|e| {
                let new_first =
                    e.first < keep_firsts && !std::mem::replace(&mut seen[e.first], true);
                let keep = kept < g.beam_width || new_first;
                kept += keep as usize;
                keep
            });
        }
    };
    prune(&mut beam);
    while !beam.iter().all(|e| done(&e.last)) {
        let mut next = Vec::with_capacity(beam.len() * 4);
        for e in beam {
            if done(&e.last) {
                next.push(e);
            } else {
                for (k, q) in ranked(ctx, Some(&e.last), reuse, &e.figs) {
                    let mut figs = e.figs.clone();
                    if reuse.is_some() {
                        figs.push(q.figure);
                    }
                    next.push(Path {
                        sum: e.sum + k,
                        last: q,
                        first: e.first,
                        figs,
                    });
                }
            }
        }
        prune(&mut next);
        beam = next;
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
) -> Placement {
    let g = &ctx.opts.greedy;
    let reuse = rng.is_some().then_some(Reuse {
        uses,
        cost: g.reuse_cost,
        rate: g.reject_rate,
    });
    let mut cands = ranked(ctx, prev, reuse, &[]);
    if lookahead && g.lookahead_s > 0.0 && cands.len() > 1 {
        // Only candidates whose best path survived the beam stay, in its order, each with the
        // objective of that path (so the probabilistic choice below compares whole paths).
        let keep_firsts = if reuse.is_some() {
            g.candidates.min(cands.len())
        } else {
            0
        };
        let order = look_ahead(ctx, &cands, reuse, keep_firsts);
        let mut taken: Vec<Option<(f64, Placement)>> = cands.into_iter().map(Some).collect();
        cands = order
            .iter()
            .filter_map(|&(i, v)| taken[i].take().map(|(_, p)| (v, p)))
            .collect();
    }
    match rng {
        None => cands.swap_remove(0).1,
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
            cands.swap_remove(pick).1
        }
    }
}

/// Continues a dance from its last placement to the end of the song.
pub(crate) fn extend(
    ctx: &Ctx,
    out: &mut Vec<Placement>,
    lookahead: bool,
    mut rng: Option<&mut ChaCha8Rng>,
) {
    let mut uses = vec![0u32; ctx.figs.len()];
    for p in out.iter() {
        uses[p.figure] += 1;
    }
    // Each figure advances the song by at least min_figure_s / max_speed, so this always ends.
    while !out.last().is_some_and(|p| p.is_final) {
        let p = step(ctx, out.last(), &uses, lookahead, rng.as_deref_mut());
        uses[p.figure] += 1;
        out.push(p);
    }
}

/// Greedy with backtracking (`rng` None) or the probabilistic greedy (`rng` Some).
pub(crate) fn run(ctx: &Ctx, rng: Option<&mut ChaCha8Rng>) -> Vec<Placement> {
    let mut out = Vec::new();
    extend(ctx, &mut out, true, rng);
    out
}
