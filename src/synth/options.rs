//! The synthesizer's weights and limits (`config/synth.toml`), with documented defaults.
//!
//! Every field has a default (`SynthOptions::default()`), and the shipped `config/synth.toml` holds
//! exactly those defaults with a comment on each; a file may set any subset of them.

use super::SynthError;
use serde::{Deserialize, Serialize};

/// The weights of the plan score (the paper's `Score(S)` plus beat strength and variety).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ScoreWeights {
    /// w1: weight of the fraction of song beats that have a move on them.
    pub beat: f64,
    /// w2: weight of the fraction of dance moves that fall on a beat.
    pub moves: f64,
    /// w3: weight of the fraction of the song that the dance covers.
    pub length: f64,
    /// w4: weight of the average speed deviation (subtracted).
    pub speed_dev: f64,
    /// Weight of beat strength × move strength over the matched beats, normalised by the song's
    /// total beat strength (strong moves on strong beats).
    pub strength: f64,
    /// Weight of the entropy of figure use, normalised by log2 of the number of usable figures.
    pub variety: f64,
    /// Average speed deviation allowed before the steep penalty below starts.
    pub speed_dev_limit: f64,
    /// Penalty per unit of average speed deviation above `speed_dev_limit`.
    pub speed_dev_excess: f64,
    /// Largest share of the segments that one figure may take before the penalty below starts (so
    /// a search cannot win by looping one short figure that happens to fit the tempo).
    pub repeat_limit: f64,
    /// Penalty per unit of the most used figure's share above `repeat_limit`.
    pub repeat: f64,
    /// Penalty per strong move off the beat, per song beat (see `off_beat_strength`): a dance that
    /// accents the "and" as much as the beat looks off the beat however many beats it hits.
    pub off_beat: f64,
    /// Moves at least this strong count as accents for `off_beat`, in [0, 1].
    pub off_beat_strength: f64,
    /// Moves at least this deep count as accents for `off_beat` too, however weak: a move's rise
    /// in the measure's own units per second (rad/s on a robot's joint angles), so a deep accent
    /// inside a fast stroke, whose strength is low, costs the plan as the viewer sees it; 0: only
    /// `off_beat_strength` counts.
    pub off_beat_rise: f64,
}

impl Default for ScoreWeights {
    fn default() -> Self {
        ScoreWeights {
            beat: 1.0,
            moves: 0.2,
            length: 1.0,
            speed_dev: 1.0,
            strength: 0.2,
            variety: 0.05,
            speed_dev_limit: 0.15,
            speed_dev_excess: 10.0,
            repeat_limit: 0.2,
            repeat: 2.0,
            off_beat: 0.5,
            off_beat_strength: 0.25,
            off_beat_rise: 0.0,
        }
    }
}

/// The weights of the local objective that greedy search maximises figure by figure (one
/// figure placed on the song, its moves pinned to beats by the time warp).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LocalWeights {
    /// Gain of a beat that gets a move.
    pub hit: f64,
    /// Cost of a beat that passes with no move on it.
    pub miss: f64,
    /// Extra gain of a hit, times beat strength × move strength.
    pub strength: f64,
    /// Cost per song second of `|speed − 1|`.
    pub speed_dev: f64,
    /// Cost per unit of speed change between consecutive warp pieces.
    pub speed_step: f64,
    /// Cost per song second of `|speed − 1|` beyond `score.speed_dev_limit` on average over a figure.
    pub speed_dev_excess: f64,
    /// Cost of a strong move (`off_beat_strength`) that the warp leaves off the beat (farther
    /// than the match window from every beat, within a beat period of one).
    pub off_beat: f64,
    /// Moves at least this strong count as accents for `off_beat`, in [0, 1].
    pub off_beat_strength: f64,
    /// Moves at least this deep count as accents for `off_beat` too (see
    /// [`ScoreWeights::off_beat_rise`]); 0: only `off_beat_strength` counts.
    pub off_beat_rise: f64,
}

impl Default for LocalWeights {
    fn default() -> Self {
        LocalWeights {
            hit: 1.0,
            miss: 1.0,
            strength: 0.5,
            speed_dev: 0.7,
            speed_step: 0.5,
            speed_dev_excess: 20.0,
            off_beat: 0.3,
            off_beat_strength: 0.5,
            off_beat_rise: 0.0,
        }
    }
}

/// Settings of greedy search with backtracking and of the probabilistic greedy.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GreedyOptions {
    /// Before each choice, look this many seconds of song ahead (0: plain greedy)...
    pub lookahead_s: f64,
    /// ...keeping this many best partial paths.
    pub beam_width: usize,
    /// Probabilistic greedy: a candidate is rejected with probability `1 − exp(−reject_rate · uses)`,
    /// `uses` being how often its figure is already in the dance.
    pub reject_rate: f64,
    /// Probabilistic greedy: only candidates whose local objective is within this margin of the best
    /// may replace it (so variety does not cost beats).
    pub reject_margin: f64,
    /// Probabilistic greedy: a figure already used costs up to this much in the local objective of
    /// the choice and of the look-ahead paths, `reuse_cost · (1 − exp(−reject_rate · uses))` (so the
    /// search looks for paths through figures not danced yet; a beat hit is worth `local.hit`).
    pub reuse_cost: f64,
    /// Probabilistic greedy: the best look-ahead path of each of this many best next figures stays
    /// in the beam, so the rejection chooses among that many valued candidates.
    pub candidates: usize,
    /// Probabilistic greedy: the variety asked of its plan, this many times the distinct figures of
    /// the greedy plan (at most every usable figure; 0: no floor)...
    pub variety_floor: f64,
    /// ...which, while the plan falls short of it, dances again with the reuse charge doubled, at
    /// most this many times (keeping the first plan that reaches the floor, or the most varied).
    pub escalations: usize,
}

impl Default for GreedyOptions {
    fn default() -> Self {
        GreedyOptions {
            lookahead_s: 4.0,
            beam_width: 8,
            reject_rate: 0.7,
            reject_margin: 1.0,
            reuse_cost: 1.0,
            candidates: 6,
            variety_floor: 2.1,
            escalations: 4,
        }
    }
}

/// Settings of the genetic algorithm.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GeneticOptions {
    /// Individuals per generation.
    pub population: usize,
    /// Probabilistic-greedy plans in the first generation, besides the greedy plan (their reuse
    /// charges spread from 0 to twice `greedy.reuse_cost`); children of these fill the rest.
    pub seeds: usize,
    /// Generations at most.
    pub generations: usize,
    /// Stop early after this many generations without a better plan.
    pub stall_generations: usize,
    /// Best individuals copied unchanged into the next generation.
    pub elite: usize,
    /// Individuals drawn per tournament when choosing a parent.
    pub tournament: usize,
    /// Probability that a child is bred by crossover (otherwise it is a copy of one parent).
    pub crossover_rate: f64,
    /// Probability that a child is mutated (once, and again with the same probability, up to 3 times).
    pub mutation_rate: f64,
    /// Crossover only at a shared figure whose start times in the two parents are at most this far
    /// apart, seconds (so the child keeps both parents' timing).
    pub crossover_window_s: f64,
    /// Probability that a mutation draws its new figures from those the walk does not use yet
    /// (when any fit), rather than from all that fit.
    pub novelty: f64,
    /// Probability that a child also has `window_s` seconds danced anew by the probabilistic
    /// greedy with look-ahead (charging the figures the rest of the plan uses).
    pub redance_rate: f64,
    /// ...on a graph whose figures have at most this many successors on average; on a denser one
    /// the rate falls in proportion (a re-dance costs more there, and is needed less).
    pub redance_degree: f64,
    /// Length of the passage a re-dance replaces, seconds.
    pub window_s: f64,
    /// A re-danced passage rejoins the plan at a figure that was due at most this far from where
    /// the passage ends, seconds (it dances on until one is; the rest is then laid out again from there).
    pub rejoin_s: f64,
    /// Variety asked of the genetic plan: at least this many times the distinct figures of the
    /// greedy plan (at most every usable figure; 0: no floor)...
    pub variety_floor: f64,
    /// ...with the fitness (not the reported score) charged this much per unit of the share of
    /// that floor the plan falls short of.
    pub variety_shortfall: f64,
    /// With a robot: how many of the search's best distinct plans are retargeted onto its watched
    /// joints and re-ranked by the beat alignment of their own accents (`metrics::performed_bas`);
    /// the best of them that matches as many beats as the search's best is kept. 0 or 1: off.
    pub rerank: usize,
    /// Islands the population (and its elite) is split into, each evolving apart from its own
    /// seeds for the same generations (no migration): about the same cost as one population, but
    /// separate searches whose best plans differ, for `rerank` to choose among. 1: one population.
    pub islands: usize,
    /// Island i's fitness charges `score.off_beat` times the i-th of these (cycling), so islands
    /// also trade beats for quiet between them differently; its plans are still ranked by the
    /// search's own objective. Empty or all 1: every island the same objective.
    pub island_off_beat: Vec<f64>,
    /// With `rerank`: generations of children bred from the re-ranked plans by crossover and
    /// mutation and judged the same way (the best as many as the candidates kept). 0: none.
    pub rerank_generations: usize,
    /// Children per such generation.
    pub rerank_children: usize,
    /// A child may be kept when its fitness is at most this much below the worst candidate's (and
    /// it matches as many beats as the search's best).
    pub rerank_slack: f64,
}

impl Default for GeneticOptions {
    fn default() -> Self {
        GeneticOptions {
            population: 48,
            seeds: 47,
            generations: 80,
            stall_generations: 25,
            elite: 4,
            tournament: 3,
            crossover_rate: 0.9,
            mutation_rate: 0.4,
            crossover_window_s: 2.0,
            novelty: 0.8,
            redance_rate: 0.25,
            redance_degree: 8.0,
            window_s: 8.0,
            rejoin_s: 0.1,
            variety_floor: 2.0,
            variety_shortfall: 2.0,
            rerank: 0,
            islands: 1,
            island_off_beat: vec![1.0],
            rerank_generations: 0,
            rerank_children: 8,
            rerank_slack: 0.0,
        }
    }
}

/// Everything the synthesizer can be told. See `config/synth.toml` for the documented defaults.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SynthOptions {
    /// Slowest playback speed of a figure (figure seconds per song second).
    pub min_speed: f64,
    /// Fastest playback speed of a figure.
    pub max_speed: f64,
    /// Largest speed change between two consecutive pieces of the time warp, within a figure or
    /// across a figure boundary, so the robot can follow.
    pub max_speed_step: f64,
    /// A move is on a beat when it is at most this far from it, seconds (±50 ms).
    pub match_window_s: f64,
    /// σ of the AIST++ Beat Alignment Score, seconds.
    pub bas_sigma_s: f64,
    /// Figures shorter than this are never used (seconds at normal speed).
    pub min_figure_s: f64,
    pub score: ScoreWeights,
    pub local: LocalWeights,
    pub greedy: GreedyOptions,
    pub genetic: GeneticOptions,
}

impl Default for SynthOptions {
    fn default() -> Self {
        SynthOptions {
            min_speed: 0.75,
            max_speed: 1.33,
            max_speed_step: 0.5,
            match_window_s: 0.05,
            bas_sigma_s: 0.05,
            min_figure_s: 0.05,
            score: ScoreWeights::default(),
            local: LocalWeights::default(),
            greedy: GreedyOptions::default(),
            genetic: GeneticOptions::default(),
        }
    }
}

impl SynthOptions {
    /// Parses `config/synth.toml`-style text (any subset of the fields) and validates it. `file`
    /// names the source in errors.
    pub fn from_toml_str(text: &str, file: &str) -> Result<Self, SynthError> {
        let opts: SynthOptions = toml::from_str(text).map_err(|e| SynthError::Config {
            file: file.to_string(),
            message: e.message().to_string(),
        })?;
        opts.validate()
            .map_err(|(field, expected)| SynthError::BadOption {
                file: file.to_string(),
                field,
                expected,
            })?;
        Ok(opts)
    }

    /// Checks the limits: `Err((field, what was expected))`.
    pub fn validate(&self) -> Result<(), (String, String)> {
        let bad = |f: &str, e: &str| Err((f.to_string(), e.to_string()));
        let finite_pos = |x: f64| x.is_finite() && x > 0.0;
        if !finite_pos(self.min_speed) || self.min_speed > 1.0 {
            return bad("min_speed", "a number in (0, 1]");
        }
        if !self.max_speed.is_finite() || self.max_speed < 1.0 || self.max_speed <= self.min_speed {
            return bad("max_speed", "a finite number ≥ 1 and above min_speed");
        }
        if !finite_pos(self.max_speed_step) {
            return bad("max_speed_step", "a number above 0");
        }
        if !finite_pos(self.match_window_s) || self.match_window_s > 1.0 {
            return bad("match_window_s", "seconds in (0, 1]");
        }
        if !finite_pos(self.bas_sigma_s) {
            return bad("bas_sigma_s", "seconds above 0");
        }
        if !finite_pos(self.min_figure_s) {
            return bad("min_figure_s", "seconds above 0");
        }
        let w = &self.score;
        for (name, v) in [
            ("score.beat", w.beat),
            ("score.moves", w.moves),
            ("score.length", w.length),
            ("score.speed_dev", w.speed_dev),
            ("score.strength", w.strength),
            ("score.variety", w.variety),
            ("score.speed_dev_limit", w.speed_dev_limit),
            ("score.speed_dev_excess", w.speed_dev_excess),
            ("score.repeat_limit", w.repeat_limit),
            ("score.repeat", w.repeat),
            ("score.off_beat", w.off_beat),
        ] {
            if !v.is_finite() || v < 0.0 {
                return bad(name, "a finite weight ≥ 0");
            }
        }
        let l = &self.local;
        for (name, v) in [
            ("local.hit", l.hit),
            ("local.miss", l.miss),
            ("local.strength", l.strength),
            ("local.speed_dev", l.speed_dev),
            ("local.speed_step", l.speed_step),
            ("local.speed_dev_excess", l.speed_dev_excess),
            ("local.off_beat", l.off_beat),
        ] {
            if !v.is_finite() || v < 0.0 {
                return bad(name, "a finite weight ≥ 0");
            }
        }
        if !(0.0..=1.0).contains(&w.off_beat_strength) {
            return bad("score.off_beat_strength", "a move strength in [0, 1]");
        }
        if !(0.0..=1.0).contains(&l.off_beat_strength) {
            return bad("local.off_beat_strength", "a move strength in [0, 1]");
        }
        if !(w.off_beat_rise.is_finite() && w.off_beat_rise >= 0.0) {
            return bad("score.off_beat_rise", "a rise ≥ 0 (0: off)");
        }
        if !(l.off_beat_rise.is_finite() && l.off_beat_rise >= 0.0) {
            return bad("local.off_beat_rise", "a rise ≥ 0 (0: off)");
        }
        let g = &self.greedy;
        if g.beam_width == 0 || g.beam_width > 256 {
            return bad("greedy.beam_width", "between 1 and 256");
        }
        if !g.lookahead_s.is_finite() || !(0.0..=60.0).contains(&g.lookahead_s) {
            return bad("greedy.lookahead_s", "seconds in [0, 60]");
        }
        if !g.reject_rate.is_finite() || g.reject_rate < 0.0 {
            return bad("greedy.reject_rate", "a finite number ≥ 0");
        }
        if !g.reject_margin.is_finite() || g.reject_margin < 0.0 {
            return bad("greedy.reject_margin", "a finite number ≥ 0");
        }
        if !g.reuse_cost.is_finite() || g.reuse_cost < 0.0 {
            return bad("greedy.reuse_cost", "a finite number ≥ 0");
        }
        if !g.variety_floor.is_finite() || !(0.0..=100.0).contains(&g.variety_floor) {
            return bad("greedy.variety_floor", "a number in [0, 100]");
        }
        if g.escalations > 16 {
            return bad("greedy.escalations", "at most 16");
        }
        if g.candidates > 256 {
            return bad("greedy.candidates", "at most 256");
        }
        let ga = &self.genetic;
        if ga.population < 2 {
            return bad("genetic.population", "at least 2");
        }
        if ga.elite >= ga.population {
            return bad("genetic.elite", "fewer than genetic.population");
        }
        if ga.islands == 0 || ga.islands > ga.population / 2 {
            return bad(
                "genetic.islands",
                "at least 1 and at most half of genetic.population",
            );
        }
        if !(ga.rerank_slack.is_finite() && ga.rerank_slack >= 0.0) {
            return bad("genetic.rerank_slack", "finite and not negative");
        }
        if ga
            .island_off_beat
            .iter()
            .any(|v| !(v.is_finite() && *v >= 0.0))
        {
            return bad("genetic.island_off_beat", "finite and not negative");
        }
        if ga.tournament == 0 {
            return bad("genetic.tournament", "at least 1");
        }
        for (name, v) in [
            ("genetic.crossover_rate", ga.crossover_rate),
            ("genetic.mutation_rate", ga.mutation_rate),
            ("genetic.novelty", ga.novelty),
            ("genetic.redance_rate", ga.redance_rate),
        ] {
            if !(0.0..=1.0).contains(&v) {
                return bad(name, "a probability in [0, 1]");
            }
        }
        if !ga.variety_floor.is_finite() || !(0.0..=100.0).contains(&ga.variety_floor) {
            return bad("genetic.variety_floor", "a number in [0, 100]");
        }
        if !ga.variety_shortfall.is_finite() || ga.variety_shortfall < 0.0 {
            return bad("genetic.variety_shortfall", "a finite weight ≥ 0");
        }
        if !ga.redance_degree.is_finite() || ga.redance_degree < 1.0 {
            return bad("genetic.redance_degree", "a mean number of successors ≥ 1");
        }
        if !ga.rejoin_s.is_finite() || ga.rejoin_s < 0.0 {
            return bad("genetic.rejoin_s", "seconds ≥ 0");
        }
        if !ga.window_s.is_finite() || !(0.0..=600.0).contains(&ga.window_s) {
            return bad("genetic.window_s", "seconds in [0, 600]");
        }
        if !ga.crossover_window_s.is_finite() || ga.crossover_window_s < 0.0 {
            return bad("genetic.crossover_window_s", "seconds ≥ 0");
        }
        Ok(())
    }
}
