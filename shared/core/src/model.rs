//! What the World Model Evolver and the Internal Model Evolver have in common (Sec. 3): a
//! population of networks (the model memory), a short-term memory of action-perception pairs
//! that is their fitness function, and, after every new pair, a few generations of evolution
//! whose best individual becomes the current model. The two differ in how a pair becomes a
//! training row, which their crates supply as a [`RowFn`], and in their form (the walk
//! task's internal model is the identity). Ensembles of model memories (the K best of one,
//! or a bootstrap of K, beyond the paper) are model-memory mechanics and live here too,
//! since both evolvers read the same `ModelConfig`.
//!
//! A functional core: a pair in, the next current model out; no files, no transport. The
//! process loop is `mdb_node::learner`.

use crate::codec::Codec;
use crate::ga::{GaParams, GeneRange, Population};
use crate::ltm::LongTermMemory;
use crate::nn::{BatchEvaluator, Dataset, Topology, TopologyError};
use crate::stm::ShortTermMemory;
use mdb_experiment::config::{mirror, ModelConfig};
use mdb_experiment::Config;
use mdb_wire::messages::{CurrentModel, ModelKind, MAX_WEIGHTS};
use mdb_wire::{ActionPerceptionPair, StoredPair};
use serde::{Deserialize, Serialize};
use std::fmt;

/// Why a model evolver cannot be made, or cannot take a saved state.
#[derive(Debug, Clone, PartialEq)]
pub enum ModelError {
    Topology(TopologyError),
    /// An ensemble that does not fit one [`CurrentModel`] message.
    TooManyNetworks {
        networks: usize,
        weights: usize,
    },
    /// A saved state of another shape than this evolver's.
    Shape(String),
}

impl fmt::Display for ModelError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Topology(e) => e.fmt(f),
            Self::TooManyNetworks { networks, weights } => write!(
                f,
                "an ensemble of {networks} networks of {weights} weights does not fit a message ({MAX_WEIGHTS} weights at most)"
            ),
            Self::Shape(s) => f.write_str(s),
        }
    }
}

impl std::error::Error for ModelError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Topology(e) => Some(e),
            _ => None,
        }
    }
}

impl From<TopologyError> for ModelError {
    fn from(e: TopologyError) -> Self {
        Self::Topology(e)
    }
}

/// Writes the network input row and the target row for one stored pair.
pub type RowFn = fn(&Codec, &StoredPair, &mut [f32], &mut [f32]);

/// How the evolver's model computes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Form {
    Network,
    /// Output = input (walk's internal model): nothing to evolve.
    Identity,
}

/// Everything a model evolver must remember to resume: the model memory, its RNG (inside the
/// population), the short-term memory and where it is.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModelEvolverState {
    pub population: Option<Population>,
    pub stm: ShortTermMemory,
    pub iteration: u64,
    pub best: usize,
    pub mse: f32,
    /// The other model memories of a bootstrap ensemble (`bootstrap` > 1; beyond the paper).
    #[serde(default)]
    pub members: Vec<Member>,
    /// A life of several starts (`[restarts]`; beyond the paper): the other starts' memories.
    #[serde(default)]
    pub long_term: Option<Box<LongTermMemory<ModelEvolverState>>>,
}

/// One more model memory of a bootstrap ensemble, evolved against its own resample of the
/// short-term memory, and its best individual.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Member {
    pub population: Population,
    pub best: usize,
}

/// How many times the pair of `iteration` counts in the resample of bootstrap member
/// `member` (online bagging: a Poisson(1) draw). A pure function of its arguments, so a
/// restarted evolver that learns the logged pairs again resamples them the same way.
pub fn bootstrap_count(seed: u64, member: usize, iteration: u64) -> usize {
    let mut x = seed ^ ((member as u64) << 48) ^ iteration.wrapping_mul(0x9e37_79b9_7f4a_7c15);
    x ^= x >> 33;
    x = x.wrapping_mul(0xff51_afd7_ed55_8ccd);
    x ^= x >> 33;
    x = x.wrapping_mul(0xc4ce_b9fe_1a85_ec53);
    x ^= x >> 33;
    let u = (x >> 11) as f64 / (1u64 << 53) as f64;
    // Inverse CDF of Poisson(1): P(k) = e^-1 / k!.
    let (mut k, mut p, mut cdf) = (0, (-1.0f64).exp(), (-1.0f64).exp());
    while u >= cdf && k < 16 {
        k += 1;
        p /= k as f64;
        cdf += p;
    }
    k
}

#[derive(Clone)]
pub struct ModelEvolver {
    kind: ModelKind,
    codec: Codec,
    form: Form,
    topo: Topology,
    generations: usize,
    ensemble: usize,
    row: RowFn,
    state: ModelEvolverState,
    data: Dataset,
    eval: BatchEvaluator,
    /// The scratch of the other pieces of work that evolve bootstrap members.
    spare: Vec<BatchEvaluator>,
    /// Where the bootstrap members' resamples come from, and their training rows.
    bootstrap_seed: u64,
    /// `bootstrap_every_pair`: each pair counts once more in every member's resample.
    every_pair: usize,
    member_data: Vec<Dataset>,
    /// Every pair also teaches its mirror image (`world_model.mirror`).
    mirror: bool,
}

impl ModelEvolver {
    /// An evolver of networks with `layers`, starting from a random population.
    pub fn network(
        kind: ModelKind,
        codec: Codec,
        layers: &[usize],
        cfg: &ModelConfig,
        stm: ShortTermMemory,
        seed: u64,
        row: RowFn,
    ) -> Result<Self, ModelError> {
        let topo = Topology::new(layers)?;
        let init = [GeneRange::clamped(-cfg.init_range, cfg.init_range.max(1e-6))];
        let bounds = [GeneRange::clamped(-cfg.weight_limit, cfg.weight_limit)];
        let ga = GaParams::from(cfg);
        let population = Population::random(ga.clone(), topo.n_weights(), &init, &bounds, seed);
        let members: Vec<Member> = (1..cfg.bootstrap)
            .map(|m| Member {
                population: Population::random(ga.clone(), topo.n_weights(), &init, &bounds, bootstrap_seed(seed, m)),
                best: 0,
            })
            .collect();
        let member_data = members.iter().map(|_| Dataset::new(topo.inputs(), topo.outputs())).collect();
        let state = ModelEvolverState {
            population: Some(population),
            stm,
            iteration: 0,
            best: 0,
            mse: 0.0,
            members,
            long_term: None,
        };
        let data = Dataset::new(topo.inputs(), topo.outputs());
        let networks = cfg.ensemble.max(cfg.bootstrap);
        if networks * topo.n_weights() > MAX_WEIGHTS {
            return Err(ModelError::TooManyNetworks { networks, weights: topo.n_weights() });
        }
        Ok(Self {
            kind,
            codec,
            form: Form::Network,
            topo,
            generations: cfg.generations,
            ensemble: cfg.ensemble,
            row,
            state,
            data,
            eval: BatchEvaluator::new(),
            spare: Vec::new(),
            bootstrap_seed: seed,
            every_pair: cfg.bootstrap_every_pair as usize,
            member_data,
            mirror: cfg.mirror,
        })
    }

    /// An identity model of `width` values: keeps the STM (to report its error) and evolves nothing.
    pub fn identity(
        kind: ModelKind,
        codec: Codec,
        width: usize,
        stm: ShortTermMemory,
        row: RowFn,
    ) -> Result<Self, ModelError> {
        let topo = Topology::new(&[width, width])?;
        let state = ModelEvolverState {
            population: None,
            stm,
            iteration: 0,
            best: 0,
            mse: 0.0,
            members: Vec::new(),
            long_term: None,
        };
        let data = Dataset::new(width, width);
        Ok(Self {
            kind,
            codec,
            form: Form::Identity,
            topo,
            generations: 0,
            ensemble: 1,
            row,
            state,
            data,
            eval: BatchEvaluator::new(),
            spare: Vec::new(),
            bootstrap_seed: 0,
            every_pair: 0,
            mirror: false,
            member_data: Vec::new(),
        })
    }

    /// The evolver `build` makes of `cfg`, for a life of `cfg.restarts` starts: start 0 is
    /// `build(cfg)`, and the fresh memories of each later start `j` are those of
    /// `build(cfg.for_start(j))` (the same experiment, another seed).
    pub fn with_starts(cfg: &Config, build: impl Fn(&Config) -> Result<Self, ModelError>) -> Result<Self, ModelError> {
        let mut first = build(cfg)?;
        first.state.long_term = LongTermMemory::of_experiment(cfg, |c| build(c).map(|e| e.state))?;
        Ok(first)
    }

    /// Replaces the state with a saved one, checking that it fits this evolver (and so do the
    /// starts its long-term memory kept).
    pub fn restore(&mut self, mut state: ModelEvolverState) -> Result<(), ModelError> {
        self.fits(&state)?;
        // The evolver's own long-term memory is out while `fits` borrows the evolver.
        let mut built = self.state.long_term.take();
        let checked = crate::ltm::restore(
            &mut state.long_term,
            &mut built,
            |kept| self.fits(kept),
            |why| ModelError::Shape(format!("saved state: {why}")),
        );
        self.state.long_term = built;
        checked?;
        self.state = state;
        self.rebuild_dataset();
        Ok(())
    }

    /// Whether a saved state's populations have this evolver's form and sizes.
    fn fits(&self, state: &ModelEvolverState) -> Result<(), ModelError> {
        match (&state.population, self.form) {
            (Some(p), Form::Network) if p.n_genes() == self.topo.n_weights() => {}
            (None, Form::Identity) => {}
            (Some(p), _) => {
                return Err(ModelError::Shape(format!(
                    "saved population has {} genes per individual, this model needs {}",
                    p.n_genes(),
                    self.topo.n_weights()
                )))
            }
            (None, _) => {
                return Err(ModelError::Shape("saved state has no population but this model is a network".into()))
            }
        }
        let n = self.topo.n_weights();
        if state.members.len() != self.member_data.len() || state.members.iter().any(|m| m.population.n_genes() != n) {
            return Err(ModelError::Shape(format!(
                "saved state has {} bootstrap members, this model evolver has {} of {n} genes",
                state.members.len(),
                self.member_data.len()
            )));
        }
        Ok(())
    }

    pub fn state(&self) -> &ModelEvolverState {
        &self.state
    }
    pub fn iteration(&self) -> u64 {
        self.state.iteration
    }
    /// Generations evolved per new pair (0 for the identity).
    pub fn generations(&self) -> usize {
        self.generations
    }
    pub fn generation(&self) -> u64 {
        self.state.population.as_ref().map_or(0, |p| p.generation())
    }

    /// The current model (iteration 0: the random population's first individual).
    pub fn current(&self) -> CurrentModel {
        match (&self.state.population, self.form) {
            (Some(p), Form::Network) if self.ensemble > 1 || !self.state.members.is_empty() => {
                // The best of each bootstrap member's memory, or the best few of the one memory.
                let nets: Vec<&[f32]> = if self.state.members.is_empty() {
                    p.best_k(self.ensemble).into_iter().map(|i| p.individual(i)).collect()
                } else {
                    let others = self.state.members.iter().map(|m| m.population.individual(m.best));
                    std::iter::once(p.individual(self.state.best)).chain(others).collect()
                };
                let (it, layers) = (self.state.iteration, self.topo.layers());
                CurrentModel::ensemble(
                    self.kind,
                    it,
                    layers,
                    &nets.concat(),
                    nets.len(),
                    self.state.mse,
                    p.generation(),
                )
            }
            (Some(p), Form::Network) => CurrentModel::network(
                self.kind,
                self.state.iteration,
                self.topo.layers(),
                p.individual(self.state.best),
                self.state.mse,
                p.generation(),
            ),
            _ => {
                let mut m = CurrentModel::identity(self.kind, self.state.iteration, self.topo.inputs());
                m.mse = self.state.mse;
                m
            }
        }
    }

    /// The training rows of the short-term memory: the whole of it for the model memory of
    /// the paper, and each bootstrap member's resample of it (with `mirror`, each pair and its
    /// mirror image, resampled together).
    fn rebuild_dataset(&mut self) {
        let (ni, no) = (self.topo.inputs(), self.topo.outputs());
        let mut rows = Vec::with_capacity(self.state.stm.len() * if self.mirror { 2 } else { 1 });
        for p in self.state.stm.iter() {
            let mirrored = self.mirror.then(|| StoredPair { genes: mirror(&p.genes), ..p.clone() });
            for p in std::iter::once(p).chain(&mirrored) {
                let (mut x, mut y) = (vec![0.0; ni], vec![0.0; no]);
                (self.row)(&self.codec, p, &mut x, &mut y);
                rows.push((p.iteration, x, y));
            }
        }
        self.data.fill(rows.iter().map(|(_, x, y)| (x.as_slice(), y.as_slice())));
        for (m, data) in self.member_data.iter_mut().enumerate() {
            let (seed, every) = (self.bootstrap_seed, self.every_pair);
            data.fill_counted(
                rows.iter().map(|(k, x, y)| (x.as_slice(), y.as_slice(), every + bootstrap_count(seed, m + 1, *k))),
            );
        }
    }

    /// Sec. 3: a new pair enters the short-term memory; the population evolves against it;
    /// the best individual becomes the current model of this iteration.
    /// In a life of several starts, the pair's outcome counts for its start, and the pair
    /// that ends a start turns the memories ([`ModelEvolver::turn`]).
    pub fn learn(&mut self, pair: &ActionPerceptionPair) -> CurrentModel {
        self.learn_in(pair, 1, run_in_turn)
    }

    /// [`Self::learn`] with the model memories of a bootstrap ensemble shared out into up to
    /// `parts` pieces of work, which `run` runs (side by side, in the lock-step cycle's
    /// process loop, where the other roles wait for this one). Each memory has its own random
    /// stream and resample, so the models are the same however the work is run.
    pub fn learn_in(&mut self, pair: &ActionPerceptionPair, parts: usize, run: impl FnOnce(Parts<'_>)) -> CurrentModel {
        if let Some(l) = self.state.long_term.as_mut() {
            l.observe(pair.iteration, pair.internal_state);
        }
        self.push(pair);
        let m = self.evolve_in(self.generations, parts, run);
        self.turn(pair.iteration + 1).unwrap_or(m)
    }

    /// Entering iteration `k` of a life of several starts: the memories of a start's first
    /// iteration are fresh, and those of the last phase the best start's; the current model,
    /// named for iteration `k − 1` (the models strategy `k` is evolved on), is theirs.
    fn turn(&mut self, k: u64) -> Option<CurrentModel> {
        let mut ltm = self.state.long_term.take()?;
        let next = ltm.enter(k, &self.state);
        match next {
            Some(mut state) => {
                state.iteration = k - 1;
                state.long_term = Some(ltm);
                self.state = state;
                self.rebuild_dataset();
                Some(self.current())
            }
            None => {
                self.state.long_term = Some(ltm);
                None
            }
        }
    }

    /// A new pair enters the short-term memory (the concurrent cycle: then [`Self::evolve`]
    /// as long as no other pair comes).
    pub fn push(&mut self, pair: &ActionPerceptionPair) {
        self.state.stm.push(pair);
        self.state.iteration = pair.iteration;
        self.rebuild_dataset();
        if let Some(pop) = self.state.population.as_mut() {
            pop.invalidate();
        }
        for m in &mut self.state.members {
            m.population.invalidate();
        }
    }

    /// Evolves the populations `generations` more against the short-term memory as it is;
    /// the best individual becomes the current model (the concurrent cycle's call).
    pub fn evolve(&mut self, generations: usize) -> CurrentModel {
        self.evolve_in(generations, 1, run_in_turn)
    }

    /// [`Self::evolve`] with the model memories shared out into up to `parts` pieces of work
    /// for `run`.
    fn evolve_in(&mut self, generations: usize, parts: usize, run: impl FnOnce(Parts<'_>)) -> CurrentModel {
        let (topo, data) = (&self.topo, &self.data);
        match self.state.population.as_mut() {
            Some(pop) => {
                // The first piece is the paper's memory and the first members, each other
                // piece as many of the rest.
                let per = (1 + self.state.members.len()).div_ceil(parts.max(1));
                let mut work: Vec<(&mut Member, &Dataset)> =
                    self.state.members.iter_mut().zip(&self.member_data).collect();
                let (mine, others) = work.split_at_mut((per - 1).min(self.member_data.len()));
                let evolve_members = move |eval: &mut BatchEvaluator, group: &mut [(&mut Member, &Dataset)]| {
                    for (m, data) in group {
                        // A resample with no pair yet leaves its member as it is.
                        if !data.is_empty() {
                            m.best = m.population.evolve(generations, |w| -eval.mse(topo, w, data));
                        }
                    }
                };
                self.spare.resize_with(others.len().div_ceil(per), BatchEvaluator::new);
                let (eval, spare) = (&mut self.eval, &mut self.spare);
                let mut best = 0;
                {
                    let first = &mut best;
                    let pop = &mut *pop;
                    let mut pieces: Parts<'_> = vec![Box::new(move || {
                        *first = pop.evolve(generations, |w| -eval.mse(topo, w, data));
                        evolve_members(eval, mine);
                    })];
                    for (group, ev) in others.chunks_mut(per).zip(spare.iter_mut()) {
                        pieces.push(Box::new(move || evolve_members(ev, group)));
                    }
                    run(pieces);
                }
                self.state.best = best;
                self.state.mse = -pop.fitness(best);
            }
            None => {
                // Identity: its error is the mean squared difference between input and target
                // (the padding samples are zero on both sides and add nothing).
                let (x, y) = (data.inputs(), data.targets());
                let count = (data.len() * self.topo.outputs()).max(1) as f32;
                self.state.mse = x.iter().zip(y).map(|(a, b)| (a - b) * (a - b)).sum::<f32>() / count;
            }
        }
        self.current()
    }
}

/// Pieces of one iteration's work that may run side by side (see [`ModelEvolver::learn_in`]).
pub type Parts<'a> = Vec<Box<dyn FnOnce() + Send + 'a>>;

/// Runs the pieces one after the other.
pub fn run_in_turn(parts: Parts<'_>) {
    parts.into_iter().for_each(|p| p());
}

/// The multiply-adds of one lock-step iteration of a model evolver of `layers` over a memory of
/// `samples` rows, counted as the paper's GA would spend them: every model memory evaluates
/// its whole population once on the new memory, then every child of each generation (the
/// elite keeps its fitness), each on every row, one multiply-add per weight. (The evolver
/// does less: a child equal to its parent, or a resample's repeated row, is not computed.)
pub fn madds_per_iteration(cfg: &ModelConfig, layers: &[usize], samples: usize) -> f64 {
    let per_row: usize = layers.windows(2).map(|w| w[0] * w[1]).sum();
    let per_memory = cfg.population + cfg.generations * cfg.population.saturating_sub(cfg.elite);
    (cfg.bootstrap.max(1) * per_memory * samples * per_row) as f64
}

/// The random seed of bootstrap member `m` (the paper's memory, member 0, has `seed`).
fn bootstrap_seed(seed: u64, m: usize) -> u64 {
    seed ^ (m as u64).wrapping_mul(0x6a09_e667_f3bc_c909)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::codec::encode_sensed;
    use mdb_experiment::Config;
    use mdb_wire::Task;

    /// A hidden 7-4-4-1 network generates 40 pairs; the GA must find a model whose error is at
    /// least 10x below the first generation's.
    #[test]
    fn evolves_a_world_model_of_a_synthetic_world() {
        let mut cfg = Config::paper(Task::Walk).world_model;
        cfg.generations = 0;
        let layers = [7, 4, 4, 1];
        let topo = Topology::new(&layers).unwrap();
        let hidden: Vec<f32> = (0..57).map(|i| ((i * 7919 % 13) as f32 - 6.0) / 6.0).collect();
        let mut ev = BatchEvaluator::new();
        let mut rng = 12345u64;
        let mut rnd = || {
            rng = rng.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (rng >> 40) as f32 / (1u64 << 24) as f32
        };
        let mut w = walk_world(&layers, &cfg, 9, synthetic_row);
        let mut first = None;
        for k in 1..=40u64 {
            let genes: Vec<f32> = (0..6).map(|_| rnd() * std::f32::consts::TAU).collect();
            let mut x = [0.0; 7];
            Codec::paper(Task::Walk).world_input(&[1.0], &genes, &mut x);
            let mut padded = [0.0; 7 * crate::nn::LANES];
            x.iter().enumerate().for_each(|(f, v)| padded[f * crate::nn::LANES] = *v);
            let after = ev.forward(&topo, &hidden, &padded, 1)[0];
            let pair = ActionPerceptionPair::new(k, &[1.0], &genes, &[after], after, false);
            let m = w.learn(&pair);
            if k == 40 {
                first = Some(m.mse);
            }
        }
        let first = first.unwrap();
        let mut last = first;
        let pop = w.state.population.as_mut().unwrap();
        for _ in 0..300 {
            let b = pop.evolve(1, |g| -ev.mse(&topo, g, &w.data));
            last = -pop.fitness(b);
            if last * 10.0 < first {
                break;
            }
        }
        assert!(last * 10.0 < first, "MSE {first} -> {last}");
    }

    #[test]
    fn a_resumed_evolver_continues_exactly() {
        resumes_exactly(1);
    }

    /// The same with a bootstrap ensemble of 3: the members' memories are saved and resumed
    /// too, and their resamples of the caught-up pairs are the same.
    #[test]
    fn a_bootstrap_ensemble_sends_its_members_and_resumes_exactly() {
        resumes_exactly(3);
    }

    /// A bootstrap ensemble's memories evolved on 1, 2, 3 or 8 threads give the same models,
    /// to the bit.
    #[test]
    fn the_members_evolve_alike_on_any_number_of_threads() {
        let mut cfg = Config::paper(Task::Walk).world_model;
        (cfg.bootstrap, cfg.population, cfg.generations) = (5, 60, 3);
        let models = |threads: usize| {
            let mut w = walk_world(&[7, 4, 4, 1], &cfg, 11, synthetic_row);
            (1..=4u64)
                .map(|k| {
                    let genes = [k as f32, 1.0, 2.0, 3.0, 4.0, 0.5 * k as f32];
                    w.push(&ActionPerceptionPair::new(k, &[1.0], &genes, &[0.1 * k as f32], 0.1, false));
                    w.evolve_in(cfg.generations, threads, |parts| {
                        std::thread::scope(|s| parts.into_iter().for_each(|p| drop(s.spawn(p))))
                    })
                })
                .collect::<Vec<_>>()
        };
        let one = models(1);
        assert_eq!(one[3].members, 5);
        for threads in [2, 3, 8] {
            assert_eq!(models(threads), one, "{threads} threads");
        }
    }

    #[test]
    fn bootstrap_counts_are_a_fixed_poisson_draw_per_pair_and_member() {
        let draws: Vec<usize> = (0..20_000u64).map(|k| bootstrap_count(7, 1, k)).collect();
        let mean = draws.iter().sum::<usize>() as f64 / draws.len() as f64;
        let zeros = draws.iter().filter(|&&c| c == 0).count() as f64 / draws.len() as f64;
        assert!((mean - 1.0).abs() < 0.03, "mean {mean}");
        assert!((zeros - (-1.0f64).exp()).abs() < 0.02, "P(0) {zeros}");
        assert_eq!(bootstrap_count(7, 1, 42), bootstrap_count(7, 1, 42), "a pure function");
        let other: Vec<usize> = (0..200u64).map(|k| bootstrap_count(7, 2, k)).collect();
        assert_ne!(draws[..200], other[..], "each member resamples differently");
    }

    /// Learn 3 pairs, keep the state, "die"; restore the state, learn pairs 4 and 5 (the
    /// node layer reads them from the pair log), go on: the same models as a life never
    /// interrupted.
    fn resumes_exactly(bootstrap: usize) {
        let mut cfg = Config::paper(Task::Walk);
        cfg.world_model.bootstrap = bootstrap;
        let pairs: Vec<ActionPerceptionPair> = (1..=6u64)
            .map(|k| {
                ActionPerceptionPair::new(
                    k,
                    &[1.0],
                    &[k as f32, 1.0, 2.0, 3.0, 4.0, 5.0],
                    &[0.1 * k as f32],
                    0.1 * k as f32,
                    false,
                )
            })
            .collect();
        let make = || walk_world(&[7, 4, 4, 1], &cfg.world_model, 3, synthetic_row);
        let mut straight = make();
        let expected: Vec<CurrentModel> = pairs.iter().map(|p| straight.learn(p)).collect();
        let last = &expected[5];
        assert_eq!(last.members as usize, bootstrap, "one network per model memory");
        if bootstrap > 1 {
            let w = last.weights();
            let per = w.len() / bootstrap;
            assert_ne!(w[..per], w[per..2 * per], "the members learn different resamples");
        }
        let mut first = make();
        for p in &pairs[..3] {
            first.learn(p);
        }
        let saved = first.state().clone();
        let mut again = make();
        again.restore(saved).unwrap();
        for p in &pairs[3..5] {
            again.learn(p);
        }
        assert_eq!(again.iteration(), 5);
        assert_eq!(again.current(), expected[4], "resumed + caught up = never interrupted");
        assert_eq!(again.learn(&pairs[5]), expected[5]);
    }

    /// A walk world-model evolver of `layers` with a 40-pair memory.
    fn walk_world(layers: &[usize], cfg: &ModelConfig, seed: u64, row: RowFn) -> ModelEvolver {
        let stm = ShortTermMemory::new(40);
        ModelEvolver::network(ModelKind::World, Codec::paper(Task::Walk), layers, cfg, stm, seed, row).unwrap()
    }

    /// Rows of a stand-in world: (s(t), A(t)) → s(t+1), like the world evolver's.
    fn synthetic_row(c: &Codec, p: &StoredPair, x: &mut [f32], y: &mut [f32]) {
        c.world_input(&p.before, &p.genes, x);
        encode_sensed(c.task, &p.after, y);
    }

    /// With `mirror`, a pair teaches its mirror image too: two rows per pair, the second the
    /// left legs' and right legs' phases swapped, with the same sensed values; and a bootstrap
    /// member resamples the two together.
    #[test]
    fn a_mirrored_memory_teaches_each_pair_and_its_mirror_image() {
        let mut cfg = Config::paper(Task::Walk).world_model;
        (cfg.mirror, cfg.bootstrap) = (true, 3);
        let mut w = walk_world(&[7, 4, 4, 1], &cfg, 5, synthetic_row);
        let genes = [0.1, 0.2, 0.3, 4.0, 5.0, 6.0];
        for k in 1..=3 {
            w.push(&ActionPerceptionPair::new(k, &[1.0], &genes, &[0.7], 0.7, false));
        }
        assert_eq!(w.data.len(), 6, "three pairs, six rows");
        let st = crate::nn::stride(6);
        let feature = |f: usize, s: usize| w.data.inputs()[f * st + s];
        let mut want = [0.0; 7];
        Codec::paper(Task::Walk).world_input(&[1.0], &[4.0, 5.0, 6.0, 0.1, 0.2, 0.3], &mut want);
        assert!((0..7).all(|f| (feature(f, 1) - want[f]).abs() < 1e-6), "the second row is the mirror image");
        assert_eq!(w.data.targets()[1], w.data.targets()[0], "with the same distance");
        for member in &w.member_data {
            assert!(member.len() % 2 == 0, "a pair and its mirror are resampled together: {}", member.len());
        }
        cfg.mirror = false;
        let mut plain = walk_world(&[7, 4, 4, 1], &cfg, 5, synthetic_row);
        plain.push(&ActionPerceptionPair::new(1, &[1.0], &genes, &[0.7], 0.7, false));
        assert_eq!(plain.data.len(), 1);
    }

    /// With `bootstrap_every_pair`, each pair counts once more than its Poisson draw in every
    /// member's resample: none is missing from a member, and the draws are the same.
    #[test]
    fn every_pair_counts_at_least_once_in_each_member_with_bootstrap_every_pair() {
        let mut cfg = Config::paper(Task::Walk).world_model;
        cfg.bootstrap = 5;
        let pairs = 1..=30u64;
        let mut counted = |every: bool| {
            cfg.bootstrap_every_pair = every;
            let mut w = walk_world(&[7, 4, 4, 1], &cfg, 5, synthetic_row);
            for k in pairs.clone() {
                w.push(&ActionPerceptionPair::new(k, &[1.0], &[k as f32; 6], &[0.5], 0.5, false));
            }
            w.member_data.iter().map(|d| d.len()).collect::<Vec<_>>()
        };
        let draws: Vec<usize> = (1..5).map(|m| pairs.clone().map(|k| bootstrap_count(5, m, k)).sum()).collect();
        assert!(
            (1..5).any(|m| pairs.clone().any(|k| bootstrap_count(5, m, k) == 0)),
            "some member draws some pair 0 times"
        );
        assert_eq!(counted(false), draws, "Poisson(1) draws");
        assert_eq!(counted(true), draws.iter().map(|d| d + 30).collect::<Vec<_>>(), "1 + the same draws");
        let mut one = Config::paper(Task::Walk);
        one.world_model.bootstrap_every_pair = true;
        assert!(one.validate().unwrap_err().to_string().contains("world_model.bootstrap_every_pair"));
    }

    #[test]
    fn restore_rejects_a_state_of_another_shape() {
        fn row(_: &Codec, _: &StoredPair, _: &mut [f32], _: &mut [f32]) {}
        let cfg = Config::paper(Task::Walk).world_model;
        let a = walk_world(&[7, 4, 4, 1], &cfg, 1, row);
        let mut b = walk_world(&[7, 2, 1], &cfg, 1, row);
        assert!(b.restore(a.state().clone()).unwrap_err().to_string().contains("57 genes"));
        let mut three = cfg.clone();
        three.bootstrap = 3;
        let mut c = walk_world(&[7, 4, 4, 1], &three, 1, row);
        let e = c.restore(a.state().clone()).unwrap_err().to_string();
        assert!(e.contains("0 bootstrap members"), "a state without members: {e}");
    }
}
