//! The genetic algorithm: a population of valid walks of the motion graph.
//!
//! An individual is a walk laid out on the song by [`Ctx::place`] (so its timing is a function of
//! the walk). Its fitness is the plan [`score`](super::score) measured on the resulting
//! choreography, less a charge when it uses fewer distinct figures than `variety_floor` times the
//! greedy plan does (the variety asked of this search; the reported score is the plain one). The
//! first generation is the greedy plan and `seeds` probabilistic-greedy plans whose reuse charge
//! runs from 0 to twice `greedy.reuse_cost`, so it spans the trade between beats and variety; with
//! elitism the result is never worse than the best of them. Children come from tournament
//! selection, crossover at a figure both parents share at nearly the same song time (the child
//! keeps the first parent's walk up to it and the second's after it), mutation that replaces one
//! figure by another figure or a two-figure sequence with the same predecessor and successor
//! (similar start and end frames), or regrows the walk's tail — drawing, with probability
//! `novelty`, from figures the walk does not use yet — and, with probability `redance_rate` (less on
//! a graph whose figures have more than `redance_degree` successors on average), a
//! re-dance: `window_s` seconds danced anew by the probabilistic greedy with look-ahead, charging
//! the figures the rest of the plan uses, rejoining the plan where it falls back into step. A walk
//! that runs out before the song ends is completed by the probabilistic greedy without look-ahead.
//! The best `elite` individuals survive unchanged.
//!
//! With `islands` above 1 the population is split into islands that evolve apart from their own
//! seeds (see [`run_best`]), so the search's best plans come from separate searches. With a judge
//! of the plans' performed beat alignment ([`run_judged`]), the `rerank` best distinct plans are
//! judged, children bred from them by the same crossover and mutation are judged too, and the
//! best judged plan that matches as many beats as the search's best is kept.
//!
//! Every random choice of a child is drawn from its own `ChaCha8Rng`, seeded in order from the run's
//! generator, and children are evaluated in parallel with rayon: the result does not depend on the
//! number of threads.

use super::greedy;
use super::timing::{Ctx, Placement};
use crate::beats::BeatTrack;
use crate::mocap::MotionGraph;
use crate::synth::SynthOptions;
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

/// Multiples of `greedy.reuse_cost` that the first generation and the re-dances charge.
const SPREAD: [f64; 6] = [0.0, 0.25, 0.5, 1.0, 1.5, 2.0];

#[derive(Clone)]
pub(crate) struct Individual {
    pub placements: Vec<Placement>,
    pub fitness: f64,
}

#[derive(Clone)]
struct World<'c, 'a> {
    ctx: &'c Ctx<'a>,
    track: &'c BeatTrack,
    graph: &'c MotionGraph,
    /// Distinct figures a plan should use (`variety_floor` × the greedy plan's); 0 for none.
    floor: f64,
    /// `redance_rate` scaled to the graph (see [`redance_rate`]).
    redance_rate: f64,
    /// The options the fitness scores with: `ctx.opts`, or an island's own off-beat charge.
    fit: std::borrow::Cow<'c, SynthOptions>,
}

/// The re-dance rate for a graph: `redance_rate` where figures have at most `redance_degree`
/// successors on average, less in proportion where they have more. A re-dance looks ahead through
/// every successor, so on a dense graph it costs that much more, and there it is needed less:
/// mutations and crossover alone find figures not danced yet (on the shipped library, mean 42
/// successors, the search without re-dances was 3.4× faster with as many distinct figures).
fn redance_rate(ctx: &Ctx) -> f64 {
    let ga = &ctx.opts.genetic;
    let n = ctx.succ.len().max(1);
    let mean = ctx.succ.iter().map(Vec::len).sum::<usize>() as f64 / n as f64;
    if mean <= ga.redance_degree {
        ga.redance_rate
    } else {
        ga.redance_rate * ga.redance_degree / mean
    }
}

impl World<'_, '_> {
    /// The plan score, less `variety_shortfall` per unit of the share of `floor` that the plan's
    /// distinct figures fall short of.
    fn fitness(&self, ps: &[Placement]) -> f64 {
        let plan = super::timing::to_choreography(self.ctx.end, ps);
        let m = super::metrics_with(self.track, self.graph, &plan, &self.fit);
        let short = if self.floor > 0.0 {
            (1.0 - m.distinct_figures as f64 / self.floor).max(0.0)
        } else {
            0.0
        };
        super::score(&m, &self.fit) - self.fit.genetic.variety_shortfall * short
    }

    fn individual(&self, placements: Vec<Placement>) -> Individual {
        let fitness = self.fitness(&placements);
        Individual {
            placements,
            fitness,
        }
    }

    /// Keeps `prefix`, lays out `rest` after it, and completes the walk with the probabilistic
    /// greedy (without look-ahead, charging reused figures) if it ends early. A figure that one of
    /// the `parents` played from the same time and speed is copied, not laid out again (the layout
    /// is a function of figure, start and speed, and a changed walk often falls back into step).
    fn realize(
        &self,
        prefix: &[Placement],
        rest: &[usize],
        parents: &[&[Placement]],
        rng: &mut ChaCha8Rng,
    ) -> Vec<Placement> {
        let mut out: Vec<Placement> = prefix.to_vec();
        if !out.last().is_some_and(|p| p.is_final) {
            for &f in rest {
                let (t, s) = out.last().map_or((0.0, 1.0), |p| (p.t_end, p.s_out));
                let p = parents
                    .iter()
                    .find_map(|ps| {
                        let k = ps.partition_point(|q| q.t0 < t);
                        let q = ps.get(k)?;
                        let s_in = if k == 0 { 1.0 } else { ps[k - 1].s_out };
                        (q.figure == f && q.t0 == t && s_in == s).then(|| q.clone())
                    })
                    .unwrap_or_else(|| self.ctx.place(f, t, s));
                let fin = p.is_final;
                out.push(p);
                if fin {
                    break;
                }
            }
        }
        let reuse = self.ctx.opts.greedy.reuse_cost;
        greedy::extend(self.ctx, &mut out, false, Some(rng), reuse);
        out
    }

    fn tournament<'p>(&self, pop: &'p [Individual], rng: &mut ChaCha8Rng) -> &'p Individual {
        let k = self.ctx.opts.genetic.tournament;
        (0..k)
            .map(|_| &pop[rng.gen_range(0..pop.len())])
            .max_by(|a, b| a.fitness.total_cmp(&b.fitness))
            .expect("k ≥ 1")
    }

    fn succ_has(&self, a: Option<usize>, b: usize) -> bool {
        self.ctx.candidates(a).contains(&b)
    }

    /// Mutates `walk` at a random position; returns the first position that changed. With
    /// probability `genetic.novelty` a replacement is drawn from the figures the walk does not
    /// use yet, when there are any that fit.
    fn mutate(&self, walk: &mut Vec<usize>, rng: &mut ChaCha8Rng) -> usize {
        let mut used = vec![false; self.ctx.figs.len()];
        for &f in walk.iter() {
            used[f] = true;
        }
        let novel = rng.gen::<f64>() < self.ctx.opts.genetic.novelty;
        // A random element of `v`, preferring figures the walk does not use when `novel`.
        let pick = |v: &[usize], rng: &mut ChaCha8Rng| -> Option<usize> {
            let fresh: Vec<usize> = v.iter().copied().filter(|&g| !used[g]).collect();
            if novel && !fresh.is_empty() {
                fresh.choose(rng).copied()
            } else {
                v.choose(rng).copied()
            }
        };
        let i = rng.gen_range(0..walk.len());
        let prev = if i == 0 { None } else { Some(walk[i - 1]) };
        let next = walk.get(i + 1).copied();
        let fits_next = |g: usize| next.is_none_or(|n| self.ctx.succ[g].contains(&n));
        let r: f64 = rng.gen();
        if r < 0.5 {
            let alts: Vec<usize> = self
                .ctx
                .candidates(prev)
                .iter()
                .copied()
                .filter(|&g| g != walk[i] && fits_next(g))
                .collect();
            if let Some(g) = pick(&alts, rng) {
                walk[i] = g;
                return i;
            }
        }
        if r < 0.85 {
            // A two-figure detour between the same neighbours.
            let firsts = self.ctx.candidates(prev);
            for _ in 0..8 {
                let Some(a) = pick(firsts, rng) else { break };
                let seconds: Vec<usize> = self.ctx.succ[a]
                    .iter()
                    .copied()
                    .filter(|&b| fits_next(b))
                    .collect();
                if let Some(b) = pick(&seconds, rng) {
                    walk.splice(i..=i, [a, b]);
                    return i;
                }
            }
        }
        // Regrow the tail from position i with a random walk (the completion takes over after a
        // few figures).
        walk.truncate(i);
        let mut cur = prev;
        for _ in 0..rng.gen_range(1..=4) {
            let Some(g) = pick(self.ctx.candidates(cur), rng) else {
                break;
            };
            walk.push(g);
            cur = Some(g);
        }
        i
    }

    fn child(&self, pop: &[Individual], seed: u64) -> Individual {
        let ps = self.breed(pop, seed);
        self.individual(ps)
    }

    /// A child's plan (see the module documentation); `pop`'s fitness picks the parents.
    fn breed(&self, pop: &[Individual], seed: u64) -> Vec<Placement> {
        let ga = &self.ctx.opts.genetic;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let a = self.tournament(pop, &mut rng);
        let mut walk: Vec<usize> = a.placements.iter().map(|p| p.figure).collect();
        let mut keep = walk.len();
        let mut second: Option<&Individual> = None;
        if rng.gen::<f64>() < ga.crossover_rate {
            let b = self.tournament(pop, &mut rng);
            second = Some(b);
            // Cut points: a figure both parents play at nearly the same time.
            let mut at_b: Vec<Vec<usize>> = vec![Vec::new(); self.ctx.figs.len()];
            for (j, p) in b.placements.iter().enumerate() {
                at_b[p.figure].push(j);
            }
            let cuts: Vec<(usize, usize)> = a
                .placements
                .iter()
                .enumerate()
                .flat_map(|(i, p)| {
                    at_b[p.figure]
                        .iter()
                        .filter(move |&&j| {
                            (b.placements[j].t0 - p.t0).abs() <= ga.crossover_window_s
                        })
                        .map(move |&j| (i, j))
                })
                .collect();
            if let Some(&(i, j)) = cuts.choose(&mut rng) {
                walk.truncate(i + 1);
                walk.extend(b.placements[j + 1..].iter().map(|p| p.figure));
                keep = i + 1;
            }
        }
        let mut n = 0;
        while n < 3 && rng.gen::<f64>() < ga.mutation_rate {
            if walk.is_empty() {
                break;
            }
            keep = keep.min(self.mutate(&mut walk, &mut rng));
            n += 1;
        }
        debug_assert!(walk.windows(2).all(|w| self.succ_has(Some(w[0]), w[1])));
        let keep = keep.min(a.placements.len()).min(walk.len());
        let parents = [
            a.placements.as_slice(),
            second.map_or(&[][..], |b| b.placements.as_slice()),
        ];
        let mut ps = self.realize(&a.placements[..keep], &walk[keep..], &parents, &mut rng);
        if rng.gen::<f64>() < self.redance_rate {
            ps = self.redance(&ps, &mut rng);
        }
        ps
    }

    /// Dances `window_s` seconds of a plan anew from a random figure on: the probabilistic greedy
    /// with look-ahead, charging the figures the rest of the plan uses (so it brings in figures not
    /// danced yet where they cost few beats); then the plan's own walk again from its first figure
    /// that may follow and was due within `crossover_window_s` of where the new part ends.
    fn redance(&self, plan: &[Placement], rng: &mut ChaCha8Rng) -> Vec<Placement> {
        let ga = &self.ctx.opts.genetic;
        let i = rng.gen_range(0..plan.len());
        let until = plan[i].t0 + ga.window_s;
        let mut uses = vec![0u32; self.ctx.figs.len()];
        for p in plan.iter().filter(|p| p.t0 < plan[i].t0 || p.t0 >= until) {
            uses[p.figure] += 1;
        }
        let mut out = plan[..i].to_vec();
        // Charging reuse more or less than the probabilistic greedy does, so a re-dance may trade
        // variety for beats as well as beats for variety.
        let reuse = self.ctx.opts.greedy.reuse_cost * SPREAD.choose(rng).expect("not empty");
        let mut memo = greedy::Memo::default();
        greedy::extend_until(self.ctx, &mut out, &mut uses, rng, reuse, until, &mut memo);
        // Rejoin where the plan's figure may follow and was due (nearly) when the new part ends,
        // so the rest plays as it did; dance on, one figure at a time, until such a point comes.
        let rejoin = loop {
            let last = out.last().expect("at least one figure");
            if last.is_final {
                return out;
            }
            let near = plan
                .iter()
                .enumerate()
                .skip(i)
                .filter(|(_, p)| {
                    (p.t0 - last.t_end).abs() <= ga.rejoin_s
                        && self.ctx.succ[last.figure].contains(&p.figure)
                })
                .min_by(|a, b| {
                    (a.1.t0 - last.t_end)
                        .abs()
                        .total_cmp(&(b.1.t0 - last.t_end).abs())
                })
                .map(|(j, _)| j);
            if let Some(j) = near {
                break j;
            }
            if last.t_end > until + ga.window_s {
                break plan.len();
            }
            let t = last.t_end + 1e-9;
            greedy::extend_until(self.ctx, &mut out, &mut uses, rng, reuse, t, &mut memo);
        };
        let rest: Vec<usize> = plan[rejoin..].iter().map(|p| p.figure).collect();
        self.realize(&out, &rest, &[plan], rng)
    }
}

/// Runs the genetic algorithm; `progress(generation, generations)` after each generation.
pub(crate) fn run(
    ctx: &Ctx,
    track: &BeatTrack,
    graph: &MotionGraph,
    rng: &mut ChaCha8Rng,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Vec<Placement> {
    run_best(ctx, track, graph, rng, progress, 1).swap_remove(0)
}

/// [`run`], returning the final population's `k` (at least 1) best distinct plans, best first
/// (fewer when the population holds fewer distinct ones). Two plans are the same when they place
/// the same figures at the same times.
///
/// With `genetic.islands` = N > 1 the population and its elite are split into N islands that
/// evolve apart (no migration), each from the greedy plan and its own probabilistic-greedy seeds
/// and random stream, for the same generations: about the same evaluations as one population,
/// but N separate searches whose best plans differ. The plans returned are then each island's
/// best, best first, then each island's second best, and so on; the first is the best of all.
pub(crate) fn run_best(
    ctx: &Ctx,
    track: &BeatTrack,
    graph: &MotionGraph,
    rng: &mut ChaCha8Rng,
    progress: &(dyn Fn(usize, usize) + Sync),
    k: usize,
) -> Vec<Vec<Placement>> {
    let greedy_plan = greedy::run(ctx, None);
    let world = World::new(ctx, track, graph, &greedy_plan);
    search(&world, &greedy_plan, rng, progress, k)
}

/// [`run_best`] in `world`, from `greedy_plan`.
fn search(
    world: &World,
    greedy_plan: &[Placement],
    rng: &mut ChaCha8Rng,
    progress: &(dyn Fn(usize, usize) + Sync),
    k: usize,
) -> Vec<Vec<Placement>> {
    let ctx = world.ctx;
    let ga = &ctx.opts.genetic;
    let n = ga.islands.clamp(1, ga.population / 2);
    if n == 1 {
        let pop = world.evolve(greedy_plan, ga.population, ga.elite, rng, progress);
        return distinct(pop.into_iter().map(|i| i.placements), k);
    }
    // Island i holds every n-th of the population (from i), and its share of the elite, at least 1.
    let islands: Vec<(usize, usize, u64)> = (0..n)
        .map(|i| {
            let size = (ga.population - i).div_ceil(n);
            let elite = (ga.elite * size / ga.population).max(1).min(size - 1);
            (size, elite, rng.gen())
        })
        .collect();
    let done = std::sync::atomic::AtomicUsize::new(0);
    let total = n * ga.generations;
    let tick = |_: usize, _: usize| {
        let d = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
        progress(d.min(total), total);
    };
    let pops: Vec<Vec<Individual>> = islands
        .into_par_iter()
        .enumerate()
        .map(|(i, (size, elite, seed))| {
            let mut r = ChaCha8Rng::seed_from_u64(seed);
            let scales = &ga.island_off_beat;
            let scale = scales.get(i % scales.len().max(1)).copied().unwrap_or(1.0);
            if scale == 1.0 {
                return world.evolve(greedy_plan, size, elite, &mut r, &tick);
            }
            let mut fit = ctx.opts.clone();
            fit.score.off_beat *= scale;
            let own = World {
                fit: std::borrow::Cow::Owned(fit),
                ..world.clone()
            };
            // Ranked by the search's own objective, as one population's plans are.
            let mut pop = own.evolve(greedy_plan, size, elite, &mut r, &tick);
            pop.par_iter_mut()
                .for_each(|ind| ind.fitness = world.fitness(&ind.placements));
            pop.sort_by(|a, b| b.fitness.total_cmp(&a.fitness));
            pop
        })
        .collect();
    // Rank by rank: every island's best (best first), then every island's second best, ...
    let deepest = pops.iter().map(Vec::len).max().unwrap_or(0);
    let by_fitness = |a: &&Individual, b: &&Individual| b.fitness.total_cmp(&a.fitness);
    let ranked = (0..deepest).flat_map(|r| {
        let mut row: Vec<&Individual> = pops.iter().filter_map(|p| p.get(r)).collect();
        row.sort_by(by_fitness);
        row.into_iter().map(|i| i.placements.clone())
    });
    distinct(ranked, k)
}

/// The first `k` (at least 1) distinct plans of `plans`: two are the same when they place the same
/// figures at the same times.
fn distinct(plans: impl Iterator<Item = Vec<Placement>>, k: usize) -> Vec<Vec<Placement>> {
    let mut out: Vec<Vec<Placement>> = Vec::new();
    for p in plans {
        if out.len() >= k.max(1) {
            break;
        }
        if !out.iter().any(|o| same_plan(o, &p)) {
            out.push(p);
        }
    }
    out
}

/// Whether two plans place the same figures at the same times.
fn same_plan(a: &[Placement], b: &[Placement]) -> bool {
    a.len() == b.len()
        && a.iter()
            .zip(b)
            .all(|(x, y)| x.figure == y.figure && (x.t0 - y.t0).abs() < 1e-9)
}

impl<'c, 'a> World<'c, 'a> {
    /// The search's world; the variety floor counts the greedy plan's distinct figures.
    fn new(
        ctx: &'c Ctx<'a>,
        track: &'c BeatTrack,
        graph: &'c MotionGraph,
        greedy_plan: &[Placement],
    ) -> Self {
        let ga = &ctx.opts.genetic;
        let mut used = vec![false; ctx.figs.len()];
        for p in greedy_plan {
            used[p.figure] = true;
        }
        let greedy_distinct = used.iter().filter(|&&u| u).count() as f64;
        World {
            ctx,
            track,
            graph,
            floor: (ga.variety_floor * greedy_distinct).min(ctx.starts.len() as f64),
            redance_rate: redance_rate(ctx),
            fit: std::borrow::Cow::Borrowed(ctx.opts),
        }
    }

    /// One population of `size` with `elite` kept unchanged, evolved from the greedy plan and
    /// `genetic.seeds` (at most `size` − 1) probabilistic-greedy plans whose reuse charges run
    /// over SPREAD times `greedy.reuse_cost`, so the first generation spans the trade between
    /// beats and variety; children of those fill the rest. Best first.
    fn evolve(
        &self,
        greedy_plan: &[Placement],
        size: usize,
        elite: usize,
        rng: &mut ChaCha8Rng,
        progress: &(dyn Fn(usize, usize) + Sync),
    ) -> Vec<Individual> {
        let ctx = self.ctx;
        let ga = &ctx.opts.genetic;
        let seeds: Vec<(u64, f64)> = (1..=ga.seeds.min(size - 1))
            .map(|k| {
                (
                    rng.gen(),
                    SPREAD[(k - 1) % SPREAD.len()] * ctx.opts.greedy.reuse_cost,
                )
            })
            .collect();
        let mut pop: Vec<Individual> = std::iter::once(None)
            .chain(seeds.into_iter().map(Some))
            .collect::<Vec<_>>()
            .into_par_iter()
            .map(|seed| match seed {
                None => self.individual(greedy_plan.to_vec()),
                Some((s, reuse)) => {
                    let mut r = ChaCha8Rng::seed_from_u64(s);
                    let mut out = Vec::new();
                    greedy::extend(ctx, &mut out, true, Some(&mut r), reuse);
                    self.individual(out)
                }
            })
            .collect();
        let fill: Vec<u64> = (pop.len()..size).map(|_| rng.gen()).collect();
        let children: Vec<Individual> = fill.par_iter().map(|&s| self.child(&pop, s)).collect();
        pop.extend(children);
        let by_fitness = |a: &Individual, b: &Individual| b.fitness.total_cmp(&a.fitness);
        pop.sort_by(by_fitness);
        let mut best = pop[0].fitness;
        let mut stall = 0;
        for gen in 0..ga.generations {
            let seeds: Vec<u64> = (elite..size).map(|_| rng.gen()).collect();
            let children: Vec<Individual> =
                seeds.par_iter().map(|&s| self.child(&pop, s)).collect();
            pop.truncate(elite);
            pop.extend(children);
            pop.sort_by(by_fitness);
            progress(gen + 1, ga.generations);
            if pop[0].fitness > best + 1e-12 {
                best = pop[0].fitness;
                stall = 0;
            } else {
                stall += 1;
                if stall >= ga.stall_generations {
                    break;
                }
            }
        }
        pop
    }
}

/// The search's `genetic.rerank` best distinct plans ([`run_best`]), judged by `judge` (higher is
/// better; in practice the beat alignment of the plan's accents as the robot performs them), then
/// `genetic.rerank_generations` generations of `genetic.rerank_children` children bred from them
/// by the search's own crossover and mutation and judged the same way, the best kept (as many as
/// the candidates). Only a plan that matches at least as many beats as the search's best, and
/// whose fitness is at least the worst candidate's less `genetic.rerank_slack`, may be kept; of equally judged plans the earlier (the search's order, then the children's) is. Returns
/// the best judged plan and its judgement.
pub(crate) fn run_judged(
    ctx: &Ctx,
    track: &BeatTrack,
    graph: &MotionGraph,
    rng: &mut ChaCha8Rng,
    progress: &(dyn Fn(usize, usize) + Sync),
    judge: &(dyn Fn(&super::Choreography) -> f64 + Sync),
) -> (Vec<Placement>, f64) {
    let ga = &ctx.opts.genetic;
    let greedy_plan = greedy::run(ctx, None);
    let world = World::new(ctx, track, graph, &greedy_plan);
    let candidates = search(&world, &greedy_plan, rng, progress, ga.rerank.max(1));
    let plan_of = |ps: &[Placement]| super::timing::to_choreography(ctx.end, ps);
    let matched =
        |ps: &[Placement]| super::metrics_with(track, graph, &plan_of(ps), ctx.opts).matched_beats;
    let floor = matched(&candidates[0]);
    // Children must also score, by the search's own objective, within `rerank_slack` of the worst
    // candidate.
    let least = candidates
        .iter()
        .map(|ps| world.fitness(ps))
        .fold(f64::INFINITY, f64::min);
    let judged = |ps: Vec<Placement>| {
        let fitness =
            if matched(&ps) >= floor && world.fitness(&ps) >= least - ga.rerank_slack - 1e-12 {
                judge(&plan_of(&ps))
            } else {
                f64::NEG_INFINITY
            };
        Individual {
            placements: ps,
            fitness,
        }
    };
    let mut pop: Vec<Individual> = candidates.into_par_iter().map(judged).collect();
    let by_fitness = |a: &Individual, b: &Individual| b.fitness.total_cmp(&a.fitness);
    // A stable sort: equal judgements keep the earlier plan first.
    pop.sort_by(by_fitness);
    let size = pop.len();
    for _ in 0..ga.rerank_generations {
        let seeds: Vec<u64> = (0..ga.rerank_children).map(|_| rng.gen()).collect();
        let children: Vec<Individual> = seeds
            .par_iter()
            .map(|&s| world.breed(&pop, s))
            .filter(|ps| !pop.iter().any(|i| same_plan(&i.placements, ps)))
            .map(judged)
            .collect();
        pop.extend(children);
        pop.sort_by(by_fitness);
        pop.truncate(size);
    }
    let best = pop.swap_remove(0);
    (best.placements, best.fitness)
}
