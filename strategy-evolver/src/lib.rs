//! The Strategy Evolver of Fig. 1: it evolves strategies (Sec. 4.2: 120 individuals, 6 genes,
//! the initial phases; Sec. 4.3: the amplitude of turn) in a virtual environment made of the
//! current models (`mdb_core::venv`): "the current world model provides the sensory inputs in
//! instant t+1 for the strategy we want to test. The current internal model uses these
//! predicted values as input to predict the internal state". The best becomes the Current
//! Strategy.
//!
//! * this module: the core, [`StrategyEvolver`]: models and a perception in, a strategy out;
//! * [`options`]: what the mechanism may do beyond the paper (optimism where the models
//!   disagree, after a surprise), off in the paper's experiment;
//! * [`direct`]: the baselines without models (`--mode`);
//! * `node`: the process loop ([`run`]).

use mdb_core::ga::{GaParams, Population};
use mdb_core::ltm::LongTermMemory;
use mdb_core::{Codec, VenvError, VirtualEnvironment};
use mdb_experiment::config::{Config, Mode, StrategyConfig};
use mdb_experiment::{Cycle, Phase, Stream};
use mdb_wire::messages::{CurrentModel, CurrentStrategy};
use mdb_wire::{StoredPair, Task};
use serde::{Deserialize, Serialize};
use std::convert::Infallible;
use std::fmt;

pub mod direct;
mod node;
pub mod options;

use direct::DirectState;
pub use node::run;
use options::Explore;

/// Why the strategy evolver cannot go on.
#[derive(Debug, Clone, PartialEq)]
pub enum StrategyError {
    /// The virtual environment refused (no models yet, a model that does not fit).
    Venv(VenvError),
    /// A saved state that does not fit this evolver.
    Shape(String),
}

impl fmt::Display for StrategyError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Venv(e) => e.fmt(f),
            Self::Shape(s) => f.write_str(s),
        }
    }
}

impl std::error::Error for StrategyError {}

impl From<VenvError> for StrategyError {
    fn from(e: VenvError) -> Self {
        Self::Venv(e)
    }
}

/// What the strategy evolver must remember to resume: its strategy memory.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StrategyEvolverState {
    pub population: Population,
    pub iteration: u64,
    /// The last strategies, one per iteration, the newest last (two in lock-step, three in
    /// the concurrent cycle), sent again after a restart: a strategy is saved before it is
    /// sent, so a kill in between must not lose it, and a resumed run's records may still lack
    /// the one before.
    pub last: Vec<SavedStrategy>,
    /// The baselines' state (modes other than `mdb`, see [`direct`]).
    #[serde(default)]
    pub direct: Option<DirectState>,
    /// Optimism on surprise (`strategy.optimism_surprise`): the last real outcome and the last
    /// exploration.
    #[serde(default)]
    pub explore: Option<Explore>,
    /// A life of several starts (`[restarts]`; beyond the paper): the other starts' memories.
    #[serde(default)]
    pub long_term: Option<Box<LongTermMemory<StrategyEvolverState>>>,
}

/// A [`CurrentStrategy`] as kept in a checkpoint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SavedStrategy {
    pub iteration: u64,
    pub genes: Vec<f32>,
    pub predicted: f32,
    pub world_model_iteration: u64,
    pub internal_model_iteration: u64,
    pub world_model_generation: u64,
    pub internal_model_generation: u64,
    pub generation: u64,
}

impl SavedStrategy {
    fn of(s: &CurrentStrategy) -> Self {
        Self {
            iteration: s.iteration,
            genes: s.genes().to_vec(),
            predicted: s.predicted_internal_state,
            world_model_iteration: s.world_model_iteration,
            internal_model_iteration: s.internal_model_iteration,
            world_model_generation: s.world_model_generation,
            internal_model_generation: s.internal_model_generation,
            generation: s.generation,
        }
    }
    pub fn message(&self) -> CurrentStrategy {
        CurrentStrategy {
            world_model_generation: self.world_model_generation,
            internal_model_generation: self.internal_model_generation,
            generation: self.generation,
            ..CurrentStrategy::new(
                self.iteration,
                &self.genes,
                self.predicted,
                self.world_model_iteration,
                self.internal_model_iteration,
            )
        }
    }
}

pub struct StrategyEvolver {
    task: Task,
    mode: Mode,
    params: StrategyConfig,
    state: StrategyEvolverState,
    venv: VirtualEnvironment,
    /// The first strategies of each start (`strategy.design`), in their order.
    design: Vec<Vec<f32>>,
    /// With `strategy.recall`: the strategies of the last `stm_capacity` pairs and their real
    /// internal states, by iteration. Not saved: a restarted evolver reads them again from the
    /// pair log.
    tried: std::collections::BTreeMap<u64, (Vec<f32>, f32)>,
    /// With `strategy.long_term_memory`: the best-walked strategies `tried` has forgotten
    /// (iteration, genes, real internal state), best first. Rebuilt from the pair log too.
    forgotten: Vec<(u64, Vec<f32>, f32)>,
    stm_capacity: usize,
    /// Strategies kept in `state.last`: two in lock-step, three in the concurrent cycle
    /// (whose robot may walk the one before the newest chosen).
    kept: usize,
}

impl StrategyEvolver {
    /// A random strategy memory ("random for the first iteration"); with `[restarts]`, the
    /// fresh memories of every later start too (those of the experiment with the start's seed).
    pub fn new(cfg: &Config) -> Self {
        let mut state = Self::fresh(cfg);
        let Ok(long_term) = LongTermMemory::of_experiment(cfg, |c| Ok::<_, Infallible>(Self::fresh(c)));
        state.long_term = long_term;
        Self {
            task: cfg.task,
            mode: cfg.mode,
            params: cfg.strategy.clone(),
            state,
            venv: VirtualEnvironment::new(Codec::of(cfg)),
            design: options::design(cfg),
            tried: Default::default(),
            forgotten: Vec::new(),
            stm_capacity: cfg.stm_capacity,
            kept: match cfg.cycle {
                Cycle::LockStep => 2,
                Cycle::Concurrent => 3,
            },
        }
    }

    /// The memories a life of `cfg` begins with.
    fn fresh(cfg: &Config) -> StrategyEvolverState {
        let range = [cfg.task.gene_range()];
        let ga = GaParams::from(&cfg.strategy);
        let population = Population::random(ga, cfg.task.n_genes(), &range, &range, cfg.stream(Stream::Strategy));
        let direct = (!cfg.mode.uses_models()).then(|| DirectState::new(cfg));
        let explore = cfg.mode.uses_models().then(|| Explore::new(cfg)).flatten();
        StrategyEvolverState { population, iteration: 0, last: Vec::new(), direct, explore, long_term: None }
    }

    pub fn state(&self) -> &StrategyEvolverState {
        &self.state
    }
    /// Replaces the state with a saved one, checking that it fits this evolver (and so do the
    /// starts its long-term memory kept).
    pub fn restore(&mut self, mut state: StrategyEvolverState) -> Result<(), StrategyError> {
        self.fits(&state)?;
        // The evolver's own long-term memory is out while `fits` borrows the evolver.
        let mut built = self.state.long_term.take();
        let checked = mdb_core::ltm::restore(
            &mut state.long_term,
            &mut built,
            |kept| self.fits(kept),
            |why| StrategyError::Shape(format!("saved strategies: {why}")),
        );
        self.state.long_term = built;
        checked?;
        self.state = state;
        Ok(())
    }

    /// Whether saved strategies have this task's genes and this mode's state.
    fn fits(&self, state: &StrategyEvolverState) -> Result<(), StrategyError> {
        if state.population.n_genes() != self.task.n_genes() {
            return Err(StrategyError::Shape(format!(
                "saved strategies have {} genes, task {} needs {}",
                state.population.n_genes(),
                self.task.name(),
                self.task.n_genes()
            )));
        }
        if state.direct.is_some() == self.mode.uses_models() {
            return Err(StrategyError::Shape(format!(
                "saved strategies are of another mode than {}",
                self.mode.name()
            )));
        }
        Ok(())
    }

    /// Whether strategies come from the models (the mechanism) or from real episodes.
    pub fn uses_models(&self) -> bool {
        self.mode.uses_models()
    }

    /// The last iteration whose pair a baseline has scored.
    pub fn scored(&self) -> u64 {
        self.state.direct.as_ref().map_or(0, |d| d.scored)
    }

    /// Whether pairs matter to this evolver: a baseline's scores, or the outcomes the
    /// mechanism explores on. The paper's mechanism ignores them.
    pub fn observes_pairs(&self) -> bool {
        self.state.direct.is_some()
            || self.state.explore.is_some()
            || self.state.long_term.is_some()
            || self.remembers_tried()
    }

    /// Whether the strategies walked are remembered (`recall`, `long_term_memory`,
    /// `distance_cost`).
    fn remembers_tried(&self) -> bool {
        self.params.recall > 0 || self.params.long_term_memory > 0 || self.params.distance_cost > 0.0
    }

    /// A baseline scores its last trial with pair `p`; the mechanism, when it explores on
    /// surprise, remembers the outcome.
    pub fn observe(&mut self, p: &StoredPair, stale: bool) {
        if let Some(d) = &mut self.state.direct {
            direct::observe(self.task, &mut self.state.population, d, p, stale);
        }
        if let Some(x) = &mut self.state.explore {
            x.remember(p);
        }
        if let Some(l) = &mut self.state.long_term {
            l.observe(p.iteration, p.internal_state);
        }
        if self.remembers_tried() {
            self.tried.insert(p.iteration, (p.genes.clone(), p.internal_state));
            while self.tried.len() > self.stm_capacity {
                if let Some((it, (genes, real))) = self.tried.pop_first() {
                    self.forget(it, genes, real);
                }
            }
        }
    }

    pub fn set_model(&mut self, m: &CurrentModel) -> Result<(), VenvError> {
        self.venv.set_model(m)
    }
    pub fn model_iterations(&self) -> (Option<u64>, Option<u64>) {
        self.venv.model_iterations()
    }
    /// The generations of the current models (a new version of a model changes them).
    pub fn model_generations(&self) -> (u64, u64) {
        self.venv.model_generations()
    }

    /// Evolves the strategy memory against the current models and returns the best strategy
    /// for `iteration`, starting from `perception` (a baseline: its next real trial), and
    /// remembers it.
    pub fn propose(&mut self, iteration: u64, perception: &[f32]) -> Result<CurrentStrategy, StrategyError> {
        if let Some(d) = &mut self.state.direct {
            // The hill climber may begin with the mechanism's design (`strategy.design`), and
            // climbs from the best of it.
            let designed = match self.mode {
                Mode::HillClimb => iteration.checked_sub(1).and_then(|i| self.design.get(i as usize)).cloned(),
                _ => None,
            };
            let genes = match designed {
                Some(genes) => {
                    d.trial = Some(direct::Trial { iteration, genes: genes.clone(), individual: None });
                    genes
                }
                None => direct::propose(
                    self.mode,
                    self.task,
                    self.params.mutation_sigma,
                    &mut self.state.population,
                    d,
                    iteration,
                ),
            };
            self.state.iteration = iteration;
            let s = CurrentStrategy {
                generation: self.state.population.generation(),
                ..CurrentStrategy::new(iteration, &genes, direct::best_internal_state(self.task, d), 0, 0)
            };
            self.remember(&s);
            return Ok(s);
        }
        self.turn(iteration);
        let surprise =
            self.state.explore.as_ref().map_or(0.0, |x| x.surprise(&self.params, &self.state.last, iteration));
        // The warm-up is each start's, counted from its first iteration; in the last phase the
        // start kept goes on counting its own.
        let local = match self.state.long_term.as_ref().map(|l| l.phase(iteration)) {
            Some(Phase::Start { local, .. } | Phase::Last { local }) => local,
            None => iteration,
        };
        if let Some(genes) = local.checked_sub(1).and_then(|i| self.design.get(i as usize)).cloned() {
            return self.send_designed(iteration, perception, genes);
        }
        if let Some(genes) = self.recalled(surprise) {
            return self.send_designed(iteration, perception, genes);
        }
        let warm = self.params.explore_every > 0
            && local.is_multiple_of(self.params.explore_every)
            && local <= self.params.explore_until;
        let optimism = options::optimism(&self.params, if warm { f32::INFINITY } else { surprise });
        if let Some(x) = self.state.explore.as_mut() {
            if optimism > 0.0 {
                x.explore(iteration);
            }
        }
        let (genes, predicted) = self.evolve(perception, optimism)?;
        Ok(self.send(iteration, &genes, predicted))
    }

    /// A strategy the short-term memory forgot, kept in the long-term memory
    /// (`long_term_memory` best, by their real internal state).
    fn forget(&mut self, iteration: u64, genes: Vec<f32>, real: f32) {
        let k = self.params.long_term_memory;
        if k == 0 {
            return;
        }
        let sign = self.task.objective().sign();
        let at = self.forgotten.partition_point(|f| sign * f.2 >= sign * real);
        if at < k {
            self.forgotten.insert(at, (iteration, genes, real));
            self.forgotten.truncate(k);
        }
    }

    /// After a full surprise, the best-walked forgotten strategy that is another gait than the
    /// last one sent and is not in the short-term memory (walked again lately), if any.
    fn recalled(&self, surprise: f32) -> Option<Vec<f32>> {
        if self.params.long_term_memory == 0 || surprise < self.params.optimism_surprise {
            return None;
        }
        let last = self.state.last.last()?;
        let width = self.task.gene_range().width();
        self.forgotten
            .iter()
            .find(|(_, genes, _)| {
                options::gait_distance(genes, &last.genes, width) > options::OTHER_GAIT
                    && !self.tried.values().any(|t| t.0 == *genes)
            })
            .map(|f| f.1.clone())
    }

    /// Strategy `iteration` is one of the design's: sent with the models' prediction for it,
    /// and, like an exploration, its outcome is no surprise (the models were not asked).
    fn send_designed(
        &mut self,
        iteration: u64,
        perception: &[f32],
        genes: Vec<f32>,
    ) -> Result<CurrentStrategy, StrategyError> {
        let predicted = self.venv.predict(perception, &genes, 1)?[0];
        if let Some(x) = self.state.explore.as_mut() {
            x.explore(iteration);
        }
        Ok(self.send(iteration, &genes, predicted))
    }

    /// The strategy of `iteration` from the models' current versions, remembered.
    fn send(&mut self, iteration: u64, genes: &[f32], predicted: f32) -> CurrentStrategy {
        self.state.iteration = iteration;
        let (w, i) = self.model_iterations();
        let (wg, ig) = self.venv.model_generations();
        let s = CurrentStrategy {
            world_model_generation: wg,
            internal_model_generation: ig,
            generation: self.state.population.generation(),
            ..CurrentStrategy::new(iteration, genes, predicted, w.unwrap_or(0), i.unwrap_or(0))
        };
        self.remember(&s);
        s
    }

    /// Entering iteration `k` of a life of several starts: a start's first strategy comes
    /// from a fresh strategy memory, the last phase's from the best start's as it was at that
    /// start's end. The last two strategies sent stay (what a restart resends).
    fn turn(&mut self, k: u64) {
        let Some(mut ltm) = self.state.long_term.take() else { return };
        if let Some(mut next) = ltm.enter(k, &self.state) {
            next.iteration = k - 1;
            next.last = std::mem::take(&mut self.state.last);
            self.state = next;
        }
        self.state.long_term = Some(ltm);
    }

    /// Sec. 3: the strategy memory evolves in the virtual environment; the fittest individual
    /// and the internal state the models predict for it. With `optimism` (beyond the paper) a
    /// strategy is scored toward the objective by the spread of the world model's members,
    /// and with `distance_cost` away from it by its distance to the nearest gait walked, but
    /// sent with their mean.
    fn evolve(&mut self, perception: &[f32], optimism: f32) -> Result<(Vec<f32>, f32), StrategyError> {
        let sign = self.task.objective().sign();
        let (pop, venv) = (&mut self.state.population, &mut self.venv);
        let n = pop.len();
        let (cost, width, g) = (self.params.distance_cost, self.task.gene_range().width(), self.task.n_genes());
        let walked: Vec<&[f32]> =
            if cost > 0.0 { self.tried.values().map(|t| t.0.as_slice()).collect() } else { Vec::new() };
        let mut evaluate = |pop: &mut Population| -> Result<(), VenvError> {
            let mut result = Ok(());
            pop.evaluate_batch(|genes, fit| {
                match venv.predict(perception, genes, n) {
                    Ok(_) if optimism != 0.0 => {
                        let (mean, spread) = venv.last_prediction();
                        fit.iter_mut()
                            .zip(mean.iter().zip(spread))
                            .for_each(|(f, (i, sd))| *f = sign * i + optimism * sd)
                    }
                    Ok(predicted) => fit.iter_mut().zip(predicted).for_each(|(f, i)| *f = sign * i),
                    Err(e) => result = Err(e),
                }
                if !walked.is_empty() {
                    for (f, s) in fit.iter_mut().zip(genes.chunks_exact(g)) {
                        let near =
                            walked.iter().map(|w| options::gait_distance(s, w, width)).fold(f32::INFINITY, f32::min);
                        *f -= cost * near;
                    }
                }
            });
            result
        };
        pop.immigrate(self.params.immigrants);
        if self.params.recall > 0 {
            // The best walked so far, by the real internal state (signed: larger is better).
            let mut best: Vec<&(Vec<f32>, f32)> = self.tried.values().collect();
            best.sort_by(|a, b| (sign * b.1).total_cmp(&(sign * a.1)));
            let genes: Vec<&[f32]> = best.iter().take(self.params.recall).map(|t| t.0.as_slice()).collect();
            pop.implant(&genes);
        }
        pop.invalidate();
        evaluate(pop)?;
        for _ in 0..self.params.generations {
            pop.breed();
            evaluate(pop)?;
        }
        let best = pop.best();
        let genes = pop.individual(best).to_vec();
        let predicted = if optimism != 0.0 || !walked.is_empty() {
            self.venv.predict(perception, &genes, 1)?[0]
        } else {
            sign * pop.fitness(best)
        };
        Ok((genes, predicted))
    }

    /// Keeps `s` among the last strategies (what a surprise is measured against): one per
    /// iteration, the newest (the concurrent cycle sends several for one episode).
    fn remember(&mut self, s: &CurrentStrategy) {
        if self.state.last.last().is_some_and(|l| l.iteration == s.iteration) {
            self.state.last.pop();
        }
        self.state.last.push(SavedStrategy::of(s));
        if self.state.last.len() > self.kept {
            self.state.last.remove(0);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mdb_experiment::Restarts;
    use mdb_wire::messages::ModelKind;
    use mdb_wire::Validate;

    /// A hand-made world model that predicts distance = 1 − 0.5·(encoded phase of L1): the
    /// best strategy sets L1's phase to the top of its range. A 7-1 network: bias 1, weight 0
    /// on distance, −0.5 on phase L1, 0 elsewhere.
    fn climb() -> CurrentModel {
        CurrentModel::network(ModelKind::World, 0, &[7, 1], &[1.0, 0.0, -0.5, 0.0, 0.0, 0.0, 0.0, 0.0], 0.0, 0)
    }

    /// Two world-model members that disagree about phase L1 (distance = ±0.3 × its encoded
    /// value): their mean is 0 everywhere, their spread grows toward the ends of the range
    /// (0 = 2π), and they agree at π.
    fn disagreeing() -> CurrentModel {
        let (a, b) = ([0.0, 0.0, 0.3, 0.0, 0.0, 0.0, 0.0, 0.0], [0.0, 0.0, -0.3, 0.0, 0.0, 0.0, 0.0, 0.0]);
        let both: Vec<f32> = a.iter().chain(&b).copied().collect();
        CurrentModel::ensemble(ModelKind::World, 0, &[7, 1], &both, 2, 0.0, 0)
    }

    /// The real outcome of strategy `s` at iteration `k`: distance (and internal state) `real`.
    fn outcome(k: u64, s: &CurrentStrategy, real: f32) -> StoredPair {
        pair(k, s.genes(), real)
    }

    /// The pair of iteration `k`: `genes` walked from 1 m to `real`.
    fn pair(k: u64, genes: &[f32], real: f32) -> StoredPair {
        StoredPair { iteration: k, before: vec![1.0], genes: genes.to_vec(), after: vec![real], internal_state: real }
    }

    /// A walk strategy evolver given `world` and the identity internal model.
    fn with_world(cfg: &Config, world: &CurrentModel) -> StrategyEvolver {
        let mut s = StrategyEvolver::new(cfg);
        s.set_model(world).unwrap();
        s.set_model(&CurrentModel::identity(ModelKind::Internal, 0, 1)).unwrap();
        s
    }

    #[test]
    fn strategies_climb_the_models_prediction() {
        let cfg = Config::paper(Task::Walk);
        assert!(StrategyEvolver::new(&cfg).propose(1, &[1.0]).is_err(), "no models yet");
        let mut s = with_world(&cfg, &climb());
        let st = s.propose(1, &[1.0]).unwrap();
        assert!(st.validate().is_ok());
        assert!(st.genes()[0] > 5.5, "phase L1 should approach 2π, got {}", st.genes()[0]);
        assert!(st.predicted_internal_state < 0.55, "{}", st.predicted_internal_state);
        let bad = CurrentModel::network(ModelKind::World, 0, &[3, 2], &[0.0; 8], 0.0, 0);
        assert!(s.set_model(&bad).is_err(), "a turn-task model is refused by a walk evolver");
    }

    /// Two members that disagree ([`disagreeing`]): optimism goes where they disagree, and the
    /// strategy is sent with their mean.
    #[test]
    fn optimism_seeks_where_the_members_disagree_and_sends_their_mean() {
        let mut cfg = Config::paper(Task::Walk);
        cfg.world_model.bootstrap = 2;
        cfg.strategy.optimism = 1.0;
        let mut s = with_world(&cfg, &disagreeing());
        let st = s.propose(1, &[1.0]).unwrap();
        let l1 = st.genes()[0];
        let to_seam = l1.min(std::f32::consts::TAU - l1);
        assert!(to_seam < 0.6, "phase L1 goes where the members disagree most (0 = 2π), got {l1}");
        assert!(st.predicted_internal_state.abs() < 1e-6, "sent with the mean, {}", st.predicted_internal_state);
        let (_, spread) = s.venv.last_prediction();
        assert!(spread[0] > 0.2, "the chosen strategy is one they disagree on: {}", spread[0]);
    }

    /// The same two members: pessimism keeps to where they agree (phase L1 = π, encoded 0),
    /// and with `optimism_surprise` the weight moves from pessimism to optimism as the last
    /// surprise grows.
    #[test]
    fn pessimism_keeps_to_where_the_members_agree_until_they_are_wrong() {
        let mut cfg = Config::paper(Task::Walk);
        cfg.world_model.bootstrap = 2;
        cfg.strategy.pessimism = 1.0;
        let mut s = with_world(&cfg, &disagreeing());
        let l1 = s.propose(1, &[1.0]).unwrap().genes()[0];
        assert!((l1 - std::f32::consts::PI).abs() < 0.3, "phase L1 where the members agree (π), got {l1}");
        cfg.strategy.optimism = 2.0;
        cfg.strategy.optimism_surprise = 0.1;
        let weight = |surprise| options::optimism(&cfg.strategy, surprise);
        assert_eq!((weight(0.0), weight(0.05), weight(0.1), weight(1.0)), (-1.0, 0.5, 2.0, 2.0));
    }

    /// With `explore_once`, the outcome of an exploration (a strategy chosen optimistic) is no
    /// surprise: the next strategy keeps to where the members agree, however far off it was.
    #[test]
    fn with_explore_once_an_exploration_is_followed_by_an_exploitation() {
        let mut cfg = Config::paper(Task::Walk);
        cfg.world_model.bootstrap = 2;
        (cfg.strategy.optimism, cfg.strategy.optimism_surprise, cfg.strategy.pessimism) = (1.0, 0.1, 1.0);
        let world = disagreeing();
        let (mut chain, mut once) = (with_world(&cfg, &world), {
            cfg.strategy.explore_once = true;
            with_world(&cfg, &world)
        });
        let agree = |s: &CurrentStrategy| (s.genes()[0] - std::f32::consts::PI).abs() < 0.3;
        for s in [&mut chain, &mut once] {
            let first = s.propose(1, &[1.0]).unwrap();
            assert!(agree(&first), "nothing seen: where the members agree");
            s.observe(&outcome(1, &first, first.predicted_internal_state + 0.5), false);
            let explored = s.propose(2, &[1.0]).unwrap();
            assert!(!agree(&explored), "a surprise: an exploration where they disagree");
            s.observe(&outcome(2, &explored, explored.predicted_internal_state + 0.5), false);
        }
        assert!(!agree(&chain.propose(3, &[1.0]).unwrap()), "without explore_once, another exploration");
        assert!(agree(&once.propose(3, &[1.0]).unwrap()), "with it, back to where the members agree");
    }

    /// A warm-up of explorations (`explore_every` 5, `explore_until` 10): iterations 5 and 10
    /// are chosen fully optimistic, with no surprise at all; the others, and every one after
    /// the warm-up, keep to where the members agree; in a life of several starts, in each, and
    /// the start kept goes on with its own in the last phase.
    #[test]
    fn a_warm_up_explores_every_kth_iteration_until_it_ends() {
        let mut cfg = Config::paper(Task::Walk);
        cfg.world_model.bootstrap = 2;
        (cfg.strategy.optimism, cfg.strategy.optimism_surprise, cfg.strategy.pessimism) = (1.0, 0.1, 1.0);
        (cfg.strategy.explore_every, cfg.strategy.explore_until) = (5, 10);
        let explores = |cfg: &Config, n: u64| -> Vec<u64> {
            let mut s = with_world(cfg, &disagreeing());
            let mut at = Vec::new();
            for k in 1..=n {
                let l1 = s.propose(k, &[1.0]).unwrap().genes()[0];
                if (l1 - std::f32::consts::PI).abs() >= 0.3 {
                    at.push(k);
                }
            }
            at
        };
        assert_eq!(explores(&cfg, 16), [5, 10]);
        // The warm-up is each start's (`[restarts]`, starts of 12): iterations 5 and 10 of
        // each; the last phase (the start kept, at its 13th iteration on) is past it.
        (cfg.restarts, cfg.iterations) = (Restarts { starts: 2, length: 12, ..Restarts::default() }, 40);
        assert!(cfg.validate().is_ok());
        assert_eq!(explores(&cfg, 40), [5, 10, 17, 22]);
        // Starts of 8: each explores at its 5th; the last phase begins at the start kept's
        // 9th, so its warm-up goes on to its 10th (iteration 18).
        cfg.restarts.length = 8;
        assert!(cfg.validate().is_ok());
        assert_eq!(explores(&cfg, 40), [5, 13, 18]);
    }

    /// A design of the first strategies (`strategy.design` 6): six distinct corners of the
    /// phase space (every phase 0 or π, L1 at 0), in an order that is the seed's, each sent
    /// with the models' prediction and no surprise after it; then the models choose again
    /// (here, where the members agree: L1 at π, which no corner has).
    #[test]
    fn a_design_comes_first_then_the_models_choose() {
        let mut cfg = Config::paper(Task::Walk);
        cfg.world_model.bootstrap = 2;
        (cfg.strategy.optimism, cfg.strategy.optimism_surprise, cfg.strategy.pessimism) = (1.0, 0.1, 1.0);
        (cfg.strategy.explore_once, cfg.strategy.design) = (true, 6);
        assert!(cfg.validate().is_ok());
        let designed = |cfg: &Config| -> Vec<Vec<f32>> {
            let mut s = with_world(cfg, &disagreeing());
            let mut sent = Vec::new();
            for k in 1..=7u64 {
                let st = s.propose(k, &[1.0]).unwrap();
                s.observe(&outcome(k, &st, st.predicted_internal_state + 0.5), false);
                sent.push(st.genes().to_vec());
            }
            sent
        };
        let a = designed(&cfg);
        let corner = |g: &[f32]| g[0] == 0.0 && g.iter().all(|p| *p == 0.0 || *p == std::f32::consts::PI);
        assert!(a[..6].iter().all(|g| corner(g)), "{a:?}");
        let distinct: std::collections::BTreeSet<Vec<u32>> =
            a[..6].iter().map(|g| g.iter().map(|p| p.to_bits()).collect()).collect();
        assert_eq!(distinct.len(), 6, "no corner twice: {a:?}");
        assert!(
            (a[6][0] - std::f32::consts::PI).abs() < 0.3,
            "then the models' choice, L1 where they agree: {:?}",
            a[6]
        );
        assert_eq!(designed(&cfg), a, "the seed's order");
        cfg.seed = 2;
        assert_ne!(designed(&cfg)[..6], a[..6], "another seed, another order");
        cfg.strategy.design = 33;
        assert!(cfg.validate().unwrap_err().to_string().contains("strategy.design"), "at most the 32 corners");
        (cfg.strategy.design, cfg.mode) = (6, Mode::Cmaes);
        assert!(
            cfg.validate().unwrap_err().to_string().contains("mode cmaes"),
            "the mechanism's and the hill climber's"
        );
        // The hill climber tries the design first, then climbs from the best of it.
        let mut hc = Config::paper(Task::Walk);
        (hc.mode, hc.strategy.design) = (Mode::HillClimb, 6);
        hc.validate().unwrap();
        let mut s = StrategyEvolver::new(&hc);
        let mut tried = Vec::new();
        for k in 1..=7u64 {
            let st = s.propose(k, &[1.0]).unwrap();
            // The 4th walks best (distance 0.1), the others 0.5.
            s.observe(&outcome(k, &st, if k == 4 { 0.1 } else { 0.5 }), false);
            tried.push(st.genes().to_vec());
        }
        assert_eq!(tried[..6], a[..6], "the same design as the mechanism's (the same seed)");
        let step: f32 =
            tried[6].iter().zip(&tried[3]).map(|(x, y)| (x - y).abs().min(std::f32::consts::TAU - (x - y).abs())).sum();
        assert!(step < 3.0, "the 7th is a step from the best of the design: {:?} from {:?}", tried[6], tried[3]);
        let mut turn = Config::paper(Task::Turn);
        turn.strategy.design = 1;
        assert!(turn.validate().is_err(), "the walk's phases only");
    }

    /// Recall (`strategy.recall` 1): the strategy of the short-term memory with the best real
    /// internal state joins the strategy memory, and is sent when the models score it best
    /// (here, with no breeding, a world model that prefers phase L1 near 2π); a worse-walked
    /// one is not recalled, nor one older than the short-term memory.
    #[test]
    fn recall_puts_the_best_walked_strategy_before_the_models() {
        let mut cfg = Config::paper(Task::Walk);
        (cfg.strategy.recall, cfg.strategy.generations) = (1, 0);
        assert!(cfg.validate().is_ok());
        let top = [std::f32::consts::TAU - 1e-4, 1.0, 2.0, 3.0, 4.0, 5.0];
        let sent = |cfg: &Config, top_real: f32, other_real: f32| -> Vec<f32> {
            let mut s = with_world(cfg, &climb());
            s.observe(&pair(1, &top, top_real), false);
            s.observe(&pair(2, &[3.0; 6], other_real), false);
            s.propose(3, &[1.0]).unwrap().genes().to_vec()
        };
        assert_eq!(sent(&cfg, 0.1, 0.5), top, "the best walked, scored best by the models, is sent again");
        assert_ne!(sent(&cfg, 0.5, 0.1), top, "the better-walked one is recalled instead");
        cfg.stm_capacity = 1;
        assert_ne!(sent(&cfg, 0.1, 0.5), top, "only the short-term memory's strategies are recalled");
        cfg.strategy.recall = 2;
        assert!(cfg.validate().unwrap_err().to_string().contains("strategy.recall"), "at most stm_capacity");
        (cfg.strategy.recall, cfg.mode) = (1, Mode::HillClimb);
        assert!(cfg.validate().unwrap_err().to_string().contains("mode hill-climb"));
    }

    /// The long-term memory (`strategy.long_term_memory` 2): the strategies the short-term
    /// memory forgot, best-walked first; after a full surprise the best that is another gait
    /// than the last one sent (not a common shift of it) and not walked lately is sent instead
    /// of the models' choice. No surprise, no recall.
    #[test]
    fn a_surprise_recalls_the_best_forgotten_gait() {
        let mut cfg = Config::default_experiment(Task::Walk);
        (cfg.strategy.long_term_memory, cfg.strategy.generations, cfg.stm_capacity) = (2, 0, 2);
        cfg.strategy.explore_every = 0;
        assert!(cfg.validate().is_ok());
        let (pi, tau) = (std::f32::consts::PI, std::f32::consts::TAU);
        let last = [0.5, 0.5 + pi, 0.5, 0.5 + pi, 0.5, 0.5 + pi];
        let same = last.map(|p| (p + 1.0) % tau);
        let other = [0.0, 0.0, pi, pi, 0.0, 0.0];
        let sent = |fourth: [f32; 6], real5: f32| -> (Vec<u64>, Vec<f32>) {
            let mut s = with_world(&cfg, &climb());
            for (k, g, real) in [(1, same, 0.01), (2, other, 0.02), (3, [3.0; 6], 0.5), (4, fourth, 0.4)] {
                s.observe(&pair(k, &g, real), false);
            }
            // Strategy 5 was `last`, predicted at 0.05 m from the cone.
            s.remember(&CurrentStrategy::new(5, &last, 0.05, 0, 0));
            s.observe(&pair(5, &last, real5), false);
            let kept = s.forgotten.iter().map(|f| f.0).collect();
            (kept, s.propose(6, &[1.0]).unwrap().genes().to_vec())
        };
        let (kept, genes) = sent([2.0; 6], 0.4);
        assert_eq!(kept, [1, 2], "the two best forgotten, best first (3 was worse)");
        assert_eq!(genes, other, "surprised by 0.35 m: another gait, the best forgotten one");
        assert_ne!(sent([2.0; 6], 0.06).1, other, "surprised by 0.01 m: the models choose");
        assert_ne!(sent(other, 0.4).1, other, "walked lately (in the short-term memory): not recalled");
        cfg.strategy.optimism_surprise = 0.0;
        assert!(cfg.validate().unwrap_err().to_string().contains("strategy.long_term_memory"));
    }

    /// `strategy.distance_cost`: the models (`climb`) promise most with L1's phase near 2π;
    /// the only strategy walked has every phase at 1 rad. Without the cost the robot is sent
    /// to the models' maximum, far from it; with a cost larger than anything the models promise
    /// it is sent a gait near the one walked, with the models' prediction for it.
    #[test]
    fn a_distance_cost_keeps_strategies_near_the_gaits_walked() {
        let walked = [1.0; 6];
        let width = Task::Walk.gene_range().width();
        let sent = |cost: f32| -> (f32, CurrentStrategy, StrategyEvolver) {
            let mut cfg = Config::paper(Task::Walk);
            cfg.strategy.distance_cost = cost;
            cfg.validate().unwrap();
            let mut s = with_world(&cfg, &climb());
            s.observe(&pair(1, &walked, 0.5), false);
            let st = s.propose(2, &[1.0]).unwrap();
            (options::gait_distance(st.genes(), &walked, width), st, s)
        };
        let (far, ..) = sent(0.0);
        let (near, st, mut s) = sent(10.0);
        assert!(far > 2.0, "without the cost, the models' maximum: {far} rad from the walked gait");
        assert!(near < 0.5, "with it, near the walked gait: {near} rad");
        let predicted = s.venv.predict(&[1.0], st.genes(), 1).unwrap()[0];
        assert_eq!(st.predicted_internal_state, predicted, "sent with the models' prediction, not the cost");
        let mut turn = Config::paper(Task::Turn);
        turn.strategy.distance_cost = 0.1;
        assert!(turn.validate().unwrap_err().to_string().contains("strategy.distance_cost"));
        let mut hc = Config::paper(Task::Walk);
        (hc.mode, hc.strategy.distance_cost) = (Mode::HillClimb, 0.1);
        assert!(hc.validate().unwrap_err().to_string().contains("mode hill-climb"));
    }

    /// Gaits are compared by their phases relative to L1's, on the circle.
    #[test]
    fn the_distance_of_gaits_is_relative_to_l1_and_on_the_circle() {
        let tau = std::f32::consts::TAU;
        let d = |a: &[f32], b: &[f32]| options::gait_distance(a, b, tau);
        assert!(d(&[0.0, 1.0, 2.0], &[1.0, 2.0, 3.0]) < 1e-6, "a common shift is the same gait");
        assert!((d(&[0.0, 0.0], &[0.0, 3.0]) - 3.0).abs() < 1e-6);
        assert!((d(&[0.0, 0.1], &[0.0, tau - 0.1]) - 0.2).abs() < 1e-5, "across 0");
    }

    /// A life of two starts of 2 (`[restarts]`): the first start is the life of one; strategy
    /// 3 comes from a fresh strategy memory (start 1's seed); the last phase's first strategy
    /// from the first start's memory as it stood after strategy 2, since its best outcome was
    /// the better; a checkpoint of a life of one start is refused.
    #[test]
    fn a_life_of_two_starts_turns_its_strategy_memory() {
        let one = Config::paper(Task::Walk);
        let cfg = Config {
            restarts: Restarts { starts: 2, length: 2, ..Restarts::default() },
            iterations: 10,
            ..one.clone()
        };
        let (mut two, mut single) = (with_world(&cfg, &climb()), with_world(&one, &climb()));
        assert!(two.observes_pairs(), "which start was best is in the pairs");
        let mut sent = Vec::new();
        for (k, d) in [(1, 0.2), (2, 0.3), (3, 0.5), (4, 0.6)] {
            let st = two.propose(k, &[1.0]).unwrap();
            two.observe(&outcome(k, &st, d), false);
            sent.push(st);
        }
        assert_eq!(sent[..2], [single.propose(1, &[1.0]).unwrap(), single.propose(2, &[1.0]).unwrap()]);
        let fresh = with_world(&Config { restarts: Restarts::default(), ..cfg.for_start(1) }, &climb())
            .propose(3, &[1.0])
            .unwrap();
        assert_eq!(sent[2], fresh, "start 1 begins from the memory of its own seed");
        assert_ne!(sent[2].genes(), sent[1].genes());
        let last = two.propose(5, &[1.0]).unwrap();
        assert_eq!(last, single.propose(5, &[1.0]).unwrap(), "back to the first start's memory");
        assert_eq!(two.state().long_term.as_ref().and_then(|l| l.returned()), Some(0));
        let err = single.restore(two.state().clone()).unwrap_err().to_string();
        assert!(err.contains("2 starts"), "{err}");
    }

    #[test]
    fn same_seed_same_strategies() {
        let cfg = Config::paper(Task::Turn);
        let run = || {
            let mut s = StrategyEvolver::new(&cfg);
            let w: Vec<f32> = (0..46).map(|i| ((i * 31 % 17) as f32 - 8.0) / 8.0).collect();
            s.set_model(&CurrentModel::network(ModelKind::World, 0, &[3, 4, 4, 2], &w, 0.0, 0)).unwrap();
            s.set_model(&CurrentModel::network(ModelKind::Internal, 0, &[2, 3, 3, 1], &w[..25], 0.0, 0)).unwrap();
            (1..=3).map(|k| s.propose(k, &[0.7, 0.3]).unwrap()).collect::<Vec<_>>()
        };
        assert_eq!(run(), run());
    }
}
