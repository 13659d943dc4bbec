//! The Strategy Evolver of Fig. 1: it evolves strategies (Sec. 4.2: 120 individuals, 6 genes,
//! the initial phases; Sec. 4.3: the amplitude of turn) in a virtual environment made of the
//! current models: "the current world model provides the sensory inputs in instant t+1 for the
//! strategy we want to test. The current internal model uses these predicted values as input
//! to predict the internal state". The best becomes the Current Strategy.
//!
//! The whole population is run through the models as one batch, so a generation costs two
//! small matrix passes.

use iceoryx2::prelude::Service;
use mdb_shared::checkpoint;
use mdb_shared::config::{Config, Mode, StrategyConfig};
use mdb_shared::ga::Population;
use mdb_shared::messages::{CurrentModel, CurrentStrategy, ModelForm, ModelKind, Perception, RoleState};
use mdb_shared::nn::{BatchEvaluator, Topology};
use mdb_shared::node::Shell;
use mdb_shared::stm::StoredPair;
use mdb_shared::task::{Codec, Task};
use mdb_shared::transport::{topics, Role, Wake};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;
use std::time::{Duration, Instant};

pub mod direct;
use direct::DirectState;

/// A current model as the strategy evolver uses it.
#[derive(Debug, Clone, PartialEq)]
enum Model {
    /// One network, or an ensemble of `members` networks whose outputs are averaged.
    Network {
        topo: Topology,
        weights: Vec<f32>,
        members: usize,
    },
    Identity,
}

/// What the strategy evolver must remember to resume: its strategy memory.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StrategyEvolverState {
    pub population: Population,
    pub iteration: u64,
    /// The last two strategies (the newest last), sent again after a restart: a strategy is
    /// saved before it is sent, so a kill in between must not lose it, and a resumed run's
    /// records may still lack the one before.
    pub last: Vec<SavedStrategy>,
    /// The baselines' state (modes other than `mdb`, see [`direct`]).
    #[serde(default)]
    pub direct: Option<DirectState>,
    /// Exploration or fallback on surprise (`strategy.explore_sigma`, `fallback_surprise`):
    /// their random stream and the recent real outcomes.
    #[serde(default)]
    pub explore: Option<Explore>,
}

/// What exploration and fallback on surprise remember.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Explore {
    pub rng: rand_chacha::ChaCha8Rng,
    /// The last `fallback_window` strategies applied: (iteration, genes, real internal
    /// state), the newest last.
    pub recent: Vec<(u64, Vec<f32>, f32)>,
}

/// A [`CurrentStrategy`] as kept in a checkpoint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SavedStrategy {
    pub iteration: u64,
    pub genes: Vec<f32>,
    pub predicted: f32,
    pub world_model_iteration: u64,
    pub internal_model_iteration: u64,
}

impl SavedStrategy {
    fn of(s: &CurrentStrategy) -> Self {
        Self {
            iteration: s.iteration,
            genes: s.genes().to_vec(),
            predicted: s.predicted_internal_state,
            world_model_iteration: s.world_model_iteration,
            internal_model_iteration: s.internal_model_iteration,
        }
    }
    fn message(&self) -> CurrentStrategy {
        CurrentStrategy::new(
            self.iteration,
            &self.genes,
            self.predicted,
            self.world_model_iteration,
            self.internal_model_iteration,
        )
    }
}

/// The paper's virtual environment: the current world model followed by the current
/// internal model, evaluated for a whole population at once.
pub struct VirtualEnvironment {
    task: Task,
    codec: Codec,
    world: Option<(Model, u64)>,
    internal: Option<(Model, u64)>,
    eval_w: BatchEvaluator,
    eval_i: BatchEvaluator,
    inputs: Vec<f32>,
    mean_i: Vec<f32>,
    /// Per genome of the last prediction: the mean internal state over the world model's
    /// members, and their standard deviation (0 for a single network).
    mean: Vec<f32>,
    spread: Vec<f32>,
}

/// The outputs of a network, or the mean outputs of an ensemble, for a feature-major batch
/// (an internal model's).
fn ensemble_forward<'a>(
    eval: &mut BatchEvaluator,
    mean: &'a mut Vec<f32>,
    model: &Model,
    inputs: &[f32],
    n: usize,
) -> Result<&'a [f32], String> {
    let Model::Network { topo, weights, members } = model else { return Err("not a network".into()) };
    let per = topo.n_weights();
    mean.clear();
    for m in 0..*members {
        let out = eval.forward(topo, &weights[m * per..(m + 1) * per], inputs, n);
        if m == 0 {
            mean.extend_from_slice(out);
        } else {
            mean.iter_mut().zip(out).for_each(|(a, o)| *a += o);
        }
    }
    if *members > 1 {
        let k = *members as f32;
        mean.iter_mut().for_each(|a| *a /= k);
    }
    Ok(mean)
}

impl VirtualEnvironment {
    pub fn new(codec: Codec) -> Self {
        Self {
            task: codec.task,
            codec,
            world: None,
            internal: None,
            eval_w: BatchEvaluator::new(),
            eval_i: BatchEvaluator::new(),
            inputs: Vec::new(),
            mean_i: Vec::new(),
            mean: Vec::new(),
            spread: Vec::new(),
        }
    }

    /// Takes a current model, after checking it fits the task.
    pub fn set_model(&mut self, m: &CurrentModel) -> Result<(), String> {
        let kind = m.model_kind().ok_or("unknown model kind")?;
        let layers = m.layers();
        let (want_in, want_out) = match kind {
            ModelKind::World => (self.codec.world_inputs(), self.task.n_sensed()),
            ModelKind::Internal => (
                self.task.n_sensed(),
                if m.model_form() == Some(ModelForm::Identity) { self.task.n_sensed() } else { 1 },
            ),
        };
        let (got_in, got_out) = (layers[0], layers[layers.len() - 1]);
        if (got_in, got_out) != (want_in, want_out) {
            return Err(format!("a {kind:?} model for task {} must map {want_in} values to {want_out}, this one maps {got_in} to {got_out}", self.task.name()));
        }
        let model = match m.model_form() {
            Some(ModelForm::Identity) if kind == ModelKind::Internal => Model::Identity,
            Some(ModelForm::Network) => Model::Network {
                topo: Topology::new(&layers).map_err(|e| e.to_string())?,
                weights: m.weights().to_vec(),
                members: m.members.max(1) as usize,
            },
            _ => return Err(format!("a {kind:?} model cannot be an identity")),
        };
        match kind {
            ModelKind::World => self.world = Some((model, m.iteration)),
            ModelKind::Internal => self.internal = Some((model, m.iteration)),
        }
        Ok(())
    }

    /// Iterations of the current world and internal models, if any.
    pub fn model_iterations(&self) -> (Option<u64>, Option<u64>) {
        (self.world.as_ref().map(|w| w.1), self.internal.as_ref().map(|i| i.1))
    }

    /// The internal state the current models predict for each of `n` genomes (`genes`
    /// individual-major) applied from `perception`: with a world model of several members,
    /// the mean over them of what the internal model makes of each member's prediction
    /// ([`VirtualEnvironment::spread`] is how much they disagree).
    pub fn predict(&mut self, perception: &[f32], genes: &[f32], n: usize) -> Result<&[f32], String> {
        let (Some((world, _)), Some((internal, _))) = (&self.world, &self.internal) else {
            return Err("no current world or internal model yet".into());
        };
        let Model::Network { topo, weights, members } = world else {
            return Err("the world model must be a network".into());
        };
        let (ni, g, st) = (self.codec.world_inputs(), self.task.n_genes(), mdb_shared::nn::stride(n));
        self.inputs.clear();
        self.inputs.resize(ni * st, 0.0);
        let mut row = [0.0; mdb_shared::messages::MAX_SENSED + 2 * mdb_shared::messages::MAX_GENES];
        for s in 0..n {
            self.codec.world_input(perception, &genes[s * g..(s + 1) * g], &mut row[..ni]);
            for (f, v) in row[..ni].iter().enumerate() {
                self.inputs[f * st + s] = *v;
            }
        }
        let per = topo.n_weights();
        self.mean.clear();
        self.mean.resize(n, 0.0);
        self.spread.clear();
        self.spread.resize(n, 0.0);
        for m in 0..*members {
            let sensed = self.eval_w.forward(topo, &weights[m * per..(m + 1) * per], &self.inputs, n);
            let state = match internal {
                Model::Identity => &sensed[..n],
                Model::Network { .. } => {
                    &ensemble_forward(&mut self.eval_i, &mut self.mean_i, internal, sensed, n)?[..n]
                }
            };
            for ((a, q), i) in self.mean.iter_mut().zip(self.spread.iter_mut()).zip(state) {
                *a += i;
                *q += i * i;
            }
        }
        if *members > 1 {
            let k = *members as f32;
            for (a, q) in self.mean.iter_mut().zip(self.spread.iter_mut()) {
                *a /= k;
                *q = (*q / k - *a * *a).max(0.0).sqrt();
            }
        } else {
            self.spread.fill(0.0);
        }
        Ok(&self.mean)
    }

    /// The last [`VirtualEnvironment::predict`] per genome: the mean internal state and how
    /// much the world model's members disagree about it (the standard deviation).
    pub fn last_prediction(&self) -> (&[f32], &[f32]) {
        (&self.mean, &self.spread)
    }
}

pub struct StrategyEvolver {
    task: Task,
    mode: Mode,
    params: StrategyConfig,
    state: StrategyEvolverState,
    venv: VirtualEnvironment,
}

/// The checkpoint kind of the strategy evolver's state.
const CHECKPOINT: &str = "strategy-evolver";

pub fn seed(cfg: &Config) -> u64 {
    cfg.seed ^ 0x5354_5241_5445_4759
}

impl StrategyEvolver {
    /// A random strategy memory ("random for the first iteration").
    pub fn new(cfg: &Config) -> Self {
        let range = [cfg.task.gene_range()];
        let population = Population::random(cfg.strategy.ga(), cfg.task.n_genes(), &range, &range, seed(cfg));
        let direct = (!cfg.mode.uses_models()).then(|| DirectState::new(cfg));
        let st = &cfg.strategy;
        let on = st.explore_sigma > 0.0 || st.fallback_surprise > 0.0 || st.optimism_surprise > 0.0;
        let explore = (cfg.mode.uses_models() && on).then(|| Explore {
            rng: rand::SeedableRng::seed_from_u64(cfg.seed ^ 0x0045_5850_4c4f_5245),
            recent: Vec::new(),
        });
        Self {
            task: cfg.task,
            mode: cfg.mode,
            params: cfg.strategy.clone(),
            state: StrategyEvolverState { population, iteration: 0, last: Vec::new(), direct, explore },
            venv: VirtualEnvironment::new(cfg.codec()),
        }
    }

    pub fn state(&self) -> &StrategyEvolverState {
        &self.state
    }
    pub fn restore(&mut self, state: StrategyEvolverState) -> Result<(), String> {
        if state.population.n_genes() != self.task.n_genes() {
            return Err(format!(
                "saved strategies have {} genes, task {} needs {}",
                state.population.n_genes(),
                self.task.name(),
                self.task.n_genes()
            ));
        }
        if state.direct.is_some() == self.mode.uses_models() {
            return Err(format!("saved strategies are of another mode than {}", self.mode.name()));
        }
        self.state = state;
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
        self.state.direct.is_some() || self.state.explore.is_some()
    }

    /// A baseline scores its last trial with pair `p`; the mechanism, when it explores on
    /// surprise, remembers the outcome.
    pub fn observe(&mut self, p: &StoredPair, stale: bool) {
        if let Some(d) = &mut self.state.direct {
            direct::observe(self.task, &mut self.state.population, d, p, stale);
        }
        if let Some(x) = &mut self.state.explore {
            if x.recent.last().is_none_or(|r| p.iteration > r.0) {
                x.recent.push((p.iteration, p.genes.clone(), p.internal_state));
                if x.recent.len() > self.params.fallback_window {
                    x.recent.remove(0);
                }
            }
        }
    }

    /// How wrong the models were about the strategy of iteration `k - 1` (0 if unknown).
    fn surprise(&self, k: u64) -> f32 {
        let Some((it, _, real)) = self.state.explore.as_ref().and_then(|x| x.recent.last()) else { return 0.0 };
        match self.state.last.iter().find(|s| s.iteration == *it) {
            Some(s) if it + 1 == k => (real - s.predicted).abs().min(1.0),
            _ => 0.0,
        }
    }

    pub fn set_model(&mut self, m: &CurrentModel) -> Result<(), String> {
        self.venv.set_model(m)
    }
    pub fn model_iterations(&self) -> (Option<u64>, Option<u64>) {
        self.venv.model_iterations()
    }

    /// Evolves the strategy memory against the current models and returns the best strategy
    /// for `iteration`, starting from `perception`.
    pub fn propose(&mut self, iteration: u64, perception: &[f32]) -> Result<CurrentStrategy, String> {
        if let Some(d) = &mut self.state.direct {
            let genes = direct::propose(
                self.mode,
                self.task,
                self.params.mutation_sigma,
                &mut self.state.population,
                d,
                iteration,
            );
            self.state.iteration = iteration;
            return Ok(CurrentStrategy::new(iteration, &genes, direct::best_internal_state(self.task, d), 0, 0));
        }
        let sign = self.task.objective().sign();
        let surprise = self.surprise(iteration);
        let optimism = match self.params.optimism_surprise {
            s if s > 0.0 => self.params.optimism * (surprise / s).min(1.0),
            _ => self.params.optimism,
        };
        let (pop, venv) = (&mut self.state.population, &mut self.venv);
        let n = pop.len();
        let mut evaluate = |pop: &mut Population| -> Result<(), String> {
            let mut result = Ok(());
            pop.evaluate_batch(|genes, fit| match venv.predict(perception, genes, n) {
                Ok(_) if optimism > 0.0 => {
                    let (mean, spread) = venv.last_prediction();
                    fit.iter_mut().zip(mean.iter().zip(spread)).for_each(|(f, (i, sd))| *f = sign * i + optimism * sd)
                }
                Ok(predicted) => fit.iter_mut().zip(predicted).for_each(|(f, i)| *f = sign * i),
                Err(e) => result = Err(e),
            });
            result
        };
        pop.invalidate();
        evaluate(pop)?;
        for _ in 0..self.params.generations {
            pop.breed();
            evaluate(pop)?;
        }
        let best = pop.best();
        let mut genes = pop.individual(best).to_vec();
        // Sent with what the models expect of it, not with the optimism it was chosen by.
        let mut predicted =
            if optimism > 0.0 { self.venv.predict(perception, &genes, 1)?[0] } else { sign * pop.fitness(best) };
        let range = self.task.gene_range();
        let fallback = self.params.fallback_surprise > 0.0 && surprise > self.params.fallback_surprise;
        // (Optimism on surprise also watches the outcomes, but moves nothing after the fact.)
        let moved = self.params.explore_sigma > 0.0 || self.params.fallback_surprise > 0.0;
        if let Some(x) = self.state.explore.as_mut().filter(|_| moved && surprise > 0.0) {
            // A hill-climbing step from the best recent real outcome, or the models' best
            // moved in proportion to the surprise.
            let parent = x.recent.iter().max_by(|a, b| (sign * a.2).total_cmp(&(sign * b.2))).map(|r| r.1.clone());
            let (from, sd) = match parent {
                Some(p) if fallback => (p, self.params.mutation_sigma * range.width()),
                _ => (genes, self.params.explore_sigma * range.width() * surprise),
            };
            genes = from.iter().map(|g| range.nudge(*g, sd, &mut x.rng)).collect();
            predicted = self.venv.predict(perception, &genes, 1)?[0];
        }
        self.state.iteration = iteration;
        let (w, i) = self.model_iterations();
        Ok(CurrentStrategy::new(iteration, &genes, predicted, w.unwrap_or(0), i.unwrap_or(0)))
    }

    /// Keeps `s` among the last two strategies and saves the state, before `s` is sent.
    fn remember_and_save(&mut self, s: &CurrentStrategy, ckpt: Option<&Path>) -> Result<(), String> {
        self.state.last.push(SavedStrategy::of(s));
        if self.state.last.len() > 2 {
            self.state.last.remove(0);
        }
        match ckpt {
            Some(path) => checkpoint::save(path, CHECKPOINT, &self.state).map_err(|e| e.to_string()),
            None => Ok(()),
        }
    }
}

/// The process loop: for each iteration k, wait for perception k and models k − 1 (a
/// baseline: pair k − 1), then publish strategy k. A model evolver that stays silent longer
/// than the peer timeout is reported, and the strategy is evolved with the last models it sent.
pub fn run<S: Service>(cfg: &Config, prefix: &str, run_dir: Option<&Path>) -> Result<(), String> {
    let e = |x: mdb_shared::transport::TransportError| x.to_string();
    let mut shell = Shell::<S>::open(Role::StrategyEvolver, prefix).map_err(e)?;
    let mut perceptions = shell.ep.subscriber(&topics::PERCEPTION).map_err(e)?;
    let mut worlds = shell.ep.subscriber(&topics::WORLD_MODEL).map_err(e)?;
    let mut internals = shell.ep.subscriber(&topics::INTERNAL_MODEL).map_err(e)?;
    let mut pairs = shell.ep.subscriber(&topics::PAIRS).map_err(e)?;
    let out = shell.ep.publisher(&topics::STRATEGY).map_err(e)?;
    let mut core = StrategyEvolver::new(cfg);
    let ckpt = run_dir.map(|d| checkpoint::path(d, Role::StrategyEvolver));
    if let (Some(dir), Some(path)) = (run_dir, &ckpt) {
        if let Some(parent) = path.parent() {
            std::fs::create_dir_all(parent).map_err(|e| format!("cannot create {}: {e}", parent.display()))?;
        }
        if let Some(state) = checkpoint::load::<StrategyEvolverState>(path, CHECKPOINT).map_err(|e| e.to_string())? {
            core.restore(state).map_err(|e| format!("checkpoint {}: {e}", path.display()))?;
        }
        if core.observes_pairs() {
            // A baseline killed between a trial and its score finds the score in the log (and
            // so does the mechanism the outcome it explores on).
            for p in checkpoint::read_pairs(&checkpoint::pairs_log(dir)).map_err(|e| e.to_string())? {
                core.observe(&p, false);
            }
        }
    }
    let timeout = Duration::from_secs_f32(cfg.timeouts.peer_seconds);
    let mut pending: BTreeMap<u64, Perception> = BTreeMap::new();
    let mut rejected = 0u64;
    let mut waiting_since = Instant::now();
    shell.report(RoleState::Ready, core.state.iteration, core.state.population.generation(), 0, 0).map_err(e)?;
    for last in &core.state.last {
        // Restarted: the environment may still be waiting for the strategy saved last.
        out.send(&last.message()).map_err(e)?;
    }
    loop {
        if shell.wait(timeout).map_err(e)? == Wake::Terminate {
            break;
        }
        if shell.take_resync() {
            out.resync().map_err(e)?;
        }
        for m in worlds.drain().map_err(e)?.iter().chain(internals.drain().map_err(e)?.iter()) {
            if let Err(err) = core.set_model(m) {
                rejected += 1;
                eprintln!("strategy-evolver: dropped a model: {err}");
            }
        }
        let observes = core.observes_pairs();
        for p in pairs.drain().map_err(e)?.iter().filter(|_| observes) {
            core.observe(&StoredPair::from(p), p.stale == 1);
        }
        for p in perceptions.drain().map_err(e)? {
            if p.iteration > core.state.iteration {
                pending.insert(p.iteration, p);
            }
        }
        let invalid = perceptions.invalid()
            + worlds.invalid()
            + internals.invalid()
            + pairs.invalid()
            + rejected
            + shell.invalid_control();
        // Strategy k needs perception k and models k - 1 (a baseline: pair k - 1).
        let mut state = RoleState::Waiting;
        let mut waiting_on = Role::Environment.bit();
        if let Some((&k, p)) = pending.iter().next() {
            let late = waiting_since.elapsed() > timeout;
            let go = if core.uses_models() {
                let (w, i) = core.model_iterations();
                let fresh = w.is_some_and(|w| w + 1 >= k) && i.is_some_and(|i| i + 1 >= k);
                waiting_on = if w.is_none_or(|w| w + 1 < k) { Role::WorldEvolver.bit() } else { 0 }
                    | if i.is_none_or(|i| i + 1 < k) { Role::InternalEvolver.bit() } else { 0 };
                fresh || (w.is_some() && i.is_some() && late)
            } else {
                // A baseline's strategy k needs the score of strategy k - 1: pair k - 1.
                core.scored() + 1 >= k || late
            };
            if go {
                let p = *p;
                shell.report(RoleState::Working, k, core.state.population.generation(), 0, invalid).map_err(e)?;
                let s = core.propose(k, p.sensed())?;
                core.remember_and_save(&s, ckpt.as_deref())?;
                out.send(&s).map_err(e)?;
                pending.remove(&k);
                waiting_since = Instant::now();
                waiting_on = Role::Environment.bit();
            } else if late {
                state = RoleState::PeerLate;
            }
        } else {
            waiting_since = Instant::now();
        }
        shell
            .report(state, core.state.iteration, core.state.population.generation(), waiting_on, invalid)
            .map_err(e)?;
    }
    shell.report(RoleState::Done, core.state.iteration, core.state.population.generation(), 0, 0).map_err(e)
}

#[cfg(test)]
mod tests {
    use super::*;
    use mdb_shared::messages::Validate;

    /// A hand-made world model that predicts distance = 1 − 0.5·(encoded phase of L1): the
    /// best strategy sets L1's phase to the top of its range. A 7-1 network: bias 1, weight 0
    /// on distance, −0.5 on phase L1, 0 elsewhere.
    fn climb() -> CurrentModel {
        CurrentModel::network(ModelKind::World, 0, &[7, 1], &[1.0, 0.0, -0.5, 0.0, 0.0, 0.0, 0.0, 0.0], 0.0, 0)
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

    /// Two world-model members that disagree about phase L1 (distance = ±0.3 × its encoded
    /// value): their mean is 0 everywhere, their spread grows toward the ends of the range.
    /// Optimism goes where they disagree, and the strategy is sent with their mean.
    #[test]
    fn optimism_seeks_where_the_members_disagree_and_sends_their_mean() {
        let mut cfg = Config::paper(Task::Walk);
        cfg.world_model.bootstrap = 2;
        cfg.strategy.optimism = 1.0;
        let (a, b) = ([0.0, 0.0, 0.3, 0.0, 0.0, 0.0, 0.0, 0.0], [0.0, 0.0, -0.3, 0.0, 0.0, 0.0, 0.0, 0.0]);
        let both: Vec<f32> = a.iter().chain(&b).copied().collect();
        let mut s = with_world(&cfg, &CurrentModel::ensemble(ModelKind::World, 0, &[7, 1], &both, 2, 0.0, 0));
        let st = s.propose(1, &[1.0]).unwrap();
        let l1 = st.genes()[0];
        let to_seam = l1.min(std::f32::consts::TAU - l1);
        assert!(to_seam < 0.6, "phase L1 goes where the members disagree most (0 = 2π), got {l1}");
        assert!(st.predicted_internal_state.abs() < 1e-6, "sent with the mean, {}", st.predicted_internal_state);
        let (_, spread) = s.venv.last_prediction();
        assert!(spread[0] > 0.2, "the chosen strategy is one they disagree on: {}", spread[0]);
    }

    #[test]
    fn exploration_moves_the_strategy_only_after_a_surprise() {
        let mut cfg = Config::paper(Task::Walk);
        cfg.strategy.explore_sigma = 0.3;
        let make = |cfg: &Config| with_world(cfg, &climb());
        let (mut calm, mut plain) = (make(&cfg), make(&Config::paper(Task::Walk)));
        let first = calm.propose(1, &[1.0]).unwrap();
        assert_eq!(first, plain.propose(1, &[1.0]).unwrap(), "nothing seen yet: no exploration");
        calm.state.last.push(SavedStrategy::of(&first));
        let outcome = |real: f32| StoredPair {
            iteration: 1,
            before: vec![1.0],
            genes: first.genes().to_vec(),
            after: vec![real],
            internal_state: real,
        };
        let mut surprised = make(&cfg);
        surprised.propose(1, &[1.0]).unwrap();
        surprised.state.last.push(SavedStrategy::of(&first));
        calm.observe(&outcome(first.predicted_internal_state), false);
        surprised.observe(&outcome(first.predicted_internal_state + 0.4), false);
        let (a, b) = (calm.propose(2, &[1.0]).unwrap(), surprised.propose(2, &[1.0]).unwrap());
        assert_eq!(a, plain.propose(2, &[1.0]).unwrap(), "a right prediction: the model's best");
        let moved: f32 = a.genes().iter().zip(b.genes()).map(|(x, y)| (x - y).abs()).sum();
        assert!(moved > 0.1, "a 0.4 m surprise moves the strategy: {moved}");
        assert!(b.validate().is_ok());
    }

    #[test]
    fn after_a_large_surprise_the_fallback_steps_from_the_best_recent_real_outcome() {
        let mut cfg = Config::paper(Task::Walk);
        cfg.strategy.fallback_surprise = 0.1;
        cfg.strategy.mutation_sigma = 0.01;
        let mut s = with_world(&cfg, &climb());
        let pair = |iteration, genes: &[f32], d: f32| StoredPair {
            iteration,
            before: vec![1.0],
            genes: genes.to_vec(),
            after: vec![d],
            internal_state: d,
        };
        let good = [1.0; 6];
        s.observe(&pair(1, &good, 0.1), false);
        let first = s.propose(2, &[1.0]).unwrap();
        assert!(first.genes()[0] > 5.5, "no surprise known yet: the models' best");
        s.state.last.push(SavedStrategy::of(&first));
        s.observe(&pair(2, first.genes(), first.predicted_internal_state + 0.5), false);
        let next = s.propose(3, &[1.0]).unwrap();
        let off: f32 = next.genes().iter().zip(&good).map(|(a, b)| (a - b).abs()).fold(0.0, f32::max);
        assert!(off < 0.3, "a 0.5 m surprise: a small step from the best real outcome, got {:?}", next.genes());
        assert!((next.predicted_internal_state - s.venv.predict(&[1.0], next.genes(), 1).unwrap()[0]).abs() < 1e-6);
        let mut turn = Config::paper(Task::Turn);
        turn.strategy.fallback_surprise = 0.1;
        assert_eq!(turn.validate().unwrap_err().field, "strategy.fallback_surprise");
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
