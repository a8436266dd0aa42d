//! The genetic algorithm: a population of valid walks of the motion graph.
//!
//! An individual is a walk laid out on the song by [`Ctx::place`] (so its timing is a function of
//! the walk), its fitness the plan [`score`](super::score) measured on the resulting choreography.
//! The first generation is the greedy plan and probabilistic-greedy plans. Children come from
//! tournament selection, crossover at a figure both parents share at nearly the same song time
//! (the child keeps the first parent's walk up to it and the second's after it), and mutation that
//! replaces one figure by another figure or a two-figure sequence with the same predecessor and
//! successor (similar start and end frames), or regrows the walk's tail. A walk that runs out before
//! the song ends is completed greedily. The best `elite` individuals survive unchanged.
//!
//! Every random choice of a child is drawn from its own `ChaCha8Rng`, seeded in order from the run's
//! generator, and children are evaluated in parallel with rayon: the result does not depend on the
//! number of threads.

use super::greedy;
use super::timing::{Ctx, Placement};
use crate::beats::BeatTrack;
use crate::mocap::MotionGraph;
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

#[derive(Clone)]
pub(crate) struct Individual {
    pub placements: Vec<Placement>,
    pub fitness: f64,
}

struct World<'c, 'a> {
    ctx: &'c Ctx<'a>,
    track: &'c BeatTrack,
    graph: &'c MotionGraph,
}

impl World<'_, '_> {
    fn fitness(&self, ps: &[Placement]) -> f64 {
        let plan = super::timing::to_choreography(self.ctx.end, ps);
        let m = super::metrics_with(self.track, self.graph, &plan, self.ctx.opts);
        super::score(&m, self.ctx.opts)
    }

    fn individual(&self, placements: Vec<Placement>) -> Individual {
        let fitness = self.fitness(&placements);
        Individual {
            placements,
            fitness,
        }
    }

    /// Keeps `prefix`, lays out `rest` after it, and completes the walk greedily if it ends early.
    fn realize(&self, prefix: &[Placement], rest: &[usize]) -> Vec<Placement> {
        let mut out: Vec<Placement> = prefix.to_vec();
        if !out.last().is_some_and(|p| p.is_final) {
            for &f in rest {
                let (t, s) = out.last().map_or((0.0, 1.0), |p| (p.t_end, p.s_out));
                let p = self.ctx.place(f, t, s);
                let fin = p.is_final;
                out.push(p);
                if fin {
                    break;
                }
            }
        }
        greedy::extend(self.ctx, &mut out, false, None);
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

    /// Mutates `walk` at a random position; returns the first position that changed.
    fn mutate(&self, walk: &mut Vec<usize>, rng: &mut ChaCha8Rng) -> usize {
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
            if let Some(&g) = alts.choose(rng) {
                walk[i] = g;
                return i;
            }
        }
        if r < 0.85 {
            // A two-figure detour between the same neighbours.
            let firsts = self.ctx.candidates(prev);
            for _ in 0..8 {
                let Some(&a) = firsts.choose(rng) else { break };
                let seconds: Vec<usize> = self.ctx.succ[a]
                    .iter()
                    .copied()
                    .filter(|&b| fits_next(b))
                    .collect();
                if let Some(&b) = seconds.choose(rng) {
                    walk.splice(i..=i, [a, b]);
                    return i;
                }
            }
        }
        // Regrow the tail from position i with a random walk (the greedy completion takes over
        // after a few figures).
        walk.truncate(i);
        let mut cur = prev;
        for _ in 0..rng.gen_range(1..=4) {
            let Some(&g) = self.ctx.candidates(cur).choose(rng) else {
                break;
            };
            walk.push(g);
            cur = Some(g);
        }
        i
    }

    fn child(&self, pop: &[Individual], seed: u64) -> Individual {
        let ga = &self.ctx.opts.genetic;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let a = self.tournament(pop, &mut rng);
        let mut walk: Vec<usize> = a.placements.iter().map(|p| p.figure).collect();
        let mut keep = walk.len();
        if rng.gen::<f64>() < ga.crossover_rate {
            let b = self.tournament(pop, &mut rng);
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
        let ps = self.realize(&a.placements[..keep], &walk[keep..]);
        self.individual(ps)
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
    let ga = &ctx.opts.genetic;
    let world = World { ctx, track, graph };
    let seeds: Vec<u64> = (1..ga.population).map(|_| rng.gen()).collect();
    let mut pop: Vec<Individual> = std::iter::once(None)
        .chain(seeds.into_iter().map(Some))
        .collect::<Vec<_>>()
        .into_par_iter()
        .map(|seed| match seed {
            None => world.individual(greedy::run(ctx, None)),
            Some(s) => {
                let mut r = ChaCha8Rng::seed_from_u64(s);
                let mut out = Vec::new();
                greedy::extend(ctx, &mut out, true, Some(&mut r));
                world.individual(out)
            }
        })
        .collect();
    let by_fitness = |a: &Individual, b: &Individual| b.fitness.total_cmp(&a.fitness);
    pop.sort_by(by_fitness);
    let mut best = pop[0].fitness;
    let mut stall = 0;
    for gen in 0..ga.generations {
        let seeds: Vec<u64> = (ga.elite..ga.population).map(|_| rng.gen()).collect();
        let children: Vec<Individual> = seeds.par_iter().map(|&s| world.child(&pop, s)).collect();
        pop.truncate(ga.elite);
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
    pop.swap_remove(0).placements
}
