//! Greedy search with backtracking, and the probabilistic greedy.
//!
//! Figure by figure from the start of the song, every successor of the current figure is laid out
//! ([`Ctx::place`]) and ranked by its local objective (beats hit, beats missed, strength, speed
//! costs). When even the best one misses a beat, the search backs up and looks `backtrack_depth`
//! figures ahead over the `backtrack_width` best candidates at each level, and takes the first step
//! of the best path (the paper's greedy with backtracking). The probabilistic variant walks down the
//! ranking and rejects a candidate with a probability that grows with how often its figure was
//! already used, among candidates within `reject_margin` of the best.

use super::timing::{Ctx, Placement};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// The ranking key of a placement: its local objective, with a dance that runs past the song's end
/// charged for the overrun.
fn key(ctx: &Ctx, p: &Placement) -> f64 {
    let over = (p.t_end - ctx.end).max(0.0);
    p.net - 2.0 * ctx.opts.local.miss * over
}

/// All successors laid out from where `prev` ends, best first (ties keep the smoothest transition).
fn ranked(ctx: &Ctx, prev: Option<&Placement>) -> Vec<(f64, Placement)> {
    let (t, s, f) = match prev {
        Some(p) => (p.t_end, p.s_out, Some(p.figure)),
        None => (0.0, 1.0, None),
    };
    let mut v: Vec<(f64, Placement)> = ctx
        .candidates(f)
        .iter()
        .map(|&c| {
            let p = ctx.place(c, t, s);
            (key(ctx, &p), p)
        })
        .collect();
    v.sort_by(|a, b| b.0.total_cmp(&a.0));
    v
}

/// The best total key of `depth` more figures after `p`.
fn future(ctx: &Ctx, p: &Placement, depth: usize) -> f64 {
    if depth == 0 || p.is_final {
        return 0.0;
    }
    let w = ctx.opts.greedy.backtrack_width;
    ranked(ctx, Some(p))
        .into_iter()
        .take(w)
        .map(|(k, q)| k + future(ctx, &q, depth - 1))
        .fold(f64::NEG_INFINITY, f64::max)
}

/// Chooses the next placement after `prev`.
fn step(ctx: &Ctx, prev: Option<&Placement>, uses: &[u32], lookahead: bool, rng: Option<&mut ChaCha8Rng>) -> Placement {
    let mut cands = ranked(ctx, prev);
    let g = &ctx.opts.greedy;
    let beats_ahead = cands.first().is_some_and(|(_, p)| ctx.lower(p.t0) < ctx.beats.len());
    let near_end = cands.first().is_some_and(|(_, p)| !p.is_final && ctx.end - p.t_end < 2.0 * ctx.max_dur);
    if lookahead && g.backtrack_depth > 1 && ((beats_ahead && cands[0].1.misses > 0) || near_end) {
        let w = g.backtrack_width.min(cands.len());
        let mut top: Vec<(f64, Placement)> =
            cands.drain(..w).map(|(k, p)| (k + future(ctx, &p, g.backtrack_depth - 1), p)).collect();
        top.sort_by(|a, b| b.0.total_cmp(&a.0));
        // Keep the rest behind the re-ranked top; only the order of the top matters from here.
        top.extend(cands);
        cands = top;
    }
    match rng {
        None => cands.swap_remove(0).1,
        Some(rng) => {
            let best = cands[0].0;
            let eligible = cands.iter().take_while(|(k, _)| *k >= best - g.reject_margin).count().max(1);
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
pub(crate) fn extend(ctx: &Ctx, out: &mut Vec<Placement>, lookahead: bool, mut rng: Option<&mut ChaCha8Rng>) {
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
