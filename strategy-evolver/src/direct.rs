//! The baselines (beyond the paper, `--mode`): strategy search without models. Each strategy
//! is tried in a real episode and scored by the internal state the environment reports in
//! its action-perception pair, so one fitness evaluation costs one real iteration, the unit
//! in which every mode is compared.
//!
//! * `model-free`: the strategy GA of the mechanism, same population, operators and rates,
//!   but generational over real episodes: each unevaluated individual is tried once, then the
//!   population breeds (elites keep their fitness and are not tried again).
//! * `random`: a strategy drawn uniformly from the gene range every iteration.
//! * `hill-climb`: a (1+1) evolution strategy: every gene of the best strategy so far moved by
//!   a Gaussian of `strategy.mutation_sigma` × the gene range, kept if it does better.
//! * `cmaes`: CMA-ES (the `cmaes` crate, default population 4 + 3 ln n, initial step a quarter
//!   of the gene range, from a uniformly random mean), restarted from the best strategy so far
//!   when it stops by its own criteria. The crate evaluates a whole generation through a
//!   callback, so the next trial is found by replaying the run from its seed with the scores
//!   already known: the same state every time, and nothing to checkpoint but the scores.
//! * `bo`: efficient global optimisation (the `egobox-ego` crate's ask-and-tell service:
//!   Gaussian-process surrogate, expected improvement) from [`BO_DOE`] uniformly random trials;
//!   each next trial is suggested from every scored one.

use mdb_core::ga::{nudge, GeneRange, Population};
use mdb_experiment::config::{Config, Mode};
use mdb_experiment::Stream;
use mdb_wire::{StoredPair, Task};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// A strategy sent to the environment and not yet scored.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Trial {
    pub iteration: u64,
    pub genes: Vec<f32>,
    /// Model-free: the individual being tried.
    pub individual: Option<usize>,
}

/// What a baseline must remember to resume.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DirectState {
    pub rng: ChaCha8Rng,
    /// The best strategy met so far and its fitness (the internal state, signed so that
    /// larger is better).
    pub best: Option<(Vec<f32>, f32)>,
    pub trial: Option<Trial>,
    /// The last iteration whose pair has been scored.
    pub scored: u64,
    /// Every scored trial, oldest first (what CMA-ES replays and BO fits).
    #[serde(default)]
    pub history: Vec<(Vec<f32>, f32)>,
    /// The seed of CMA-ES's and BO's own random streams.
    #[serde(default)]
    pub seed: u64,
}

/// Trials of the initial design of `bo`, drawn uniformly before the surrogate is used.
pub const BO_DOE: usize = 10;

impl DirectState {
    pub fn new(cfg: &Config) -> Self {
        let seed = cfg.stream(Stream::Direct);
        Self { rng: ChaCha8Rng::seed_from_u64(seed), best: None, trial: None, scored: 0, history: Vec::new(), seed }
    }
}

/// The strategy to try in real iteration `k`.
pub fn propose(mode: Mode, task: Task, sigma: f32, pop: &mut Population, st: &mut DirectState, k: u64) -> Vec<f32> {
    let range: GeneRange = task.gene_range();
    let n = task.n_genes();
    let (genes, individual) = match mode {
        Mode::ModelFree => {
            let i = match pop.first_unevaluated() {
                Some(i) => i,
                None => {
                    pop.breed();
                    pop.first_unevaluated().unwrap_or(0)
                }
            };
            (pop.individual(i).to_vec(), Some(i))
        }
        Mode::HillClimb if st.best.is_some() => {
            let parent = st.best.as_ref().map(|b| b.0.clone()).unwrap_or_default();
            let sd = sigma * range.width();
            let genes = parent.iter().map(|g| nudge(&range, *g, sd, &mut st.rng)).collect();
            (genes, None)
        }
        Mode::Cmaes => (cmaes_next(n, &range, &st.history, st.seed), None),
        #[cfg(feature = "bo")]
        Mode::Bo if st.history.len() >= BO_DOE => (bo_next(&range, &st.history, st.seed ^ k), None),
        _ => ((0..n).map(|_| st.rng.random_range(range.min..range.max)).collect(), None),
    };
    st.trial = Some(Trial { iteration: k, genes: genes.clone(), individual });
    genes
}

/// Scores the trial with its pair. A pair of another iteration, or one the environment ran
/// with an older strategy (stale), scores nothing: the individual is tried again.
pub fn observe(task: Task, pop: &mut Population, st: &mut DirectState, pair: &StoredPair, stale: bool) {
    let Some(trial) = &st.trial else { return };
    if pair.iteration != trial.iteration {
        return;
    }
    st.scored = pair.iteration;
    if !stale {
        let f = task.objective().sign() * pair.internal_state;
        if let Some(i) = trial.individual {
            pop.set_fitness(i, f);
        }
        if st.best.as_ref().is_none_or(|b| f > b.1) {
            st.best = Some((trial.genes.clone(), f));
        }
        st.history.push((trial.genes.clone(), f));
    }
    st.trial = None;
}

/// The objective CMA-ES sees in a replay: the scores already known (negated: the crate
/// minimises), then NaN at the first unknown point, which it records and which ends the run.
struct Replay<'a> {
    known: &'a [(Vec<f32>, f32)],
    used: usize,
    wanted: Option<Vec<f64>>,
}

impl cmaes::ObjectiveFunction for &mut Replay<'_> {
    fn evaluate(&mut self, x: &cmaes::DVector<f64>) -> f64 {
        if let Some((_, f)) = self.known.get(self.used) {
            self.used += 1;
            return -(*f as f64);
        }
        if self.wanted.is_none() {
            self.wanted = Some(x.iter().copied().collect());
        }
        f64::NAN
    }
}

/// CMA-ES's next trial after the scored `history`: its runs replayed from `seed`, each later
/// run (after one stopped by its own criteria) from the best strategy of the history so far.
fn cmaes_next(n: usize, range: &GeneRange, history: &[(Vec<f32>, f32)], seed: u64) -> Vec<f32> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut mean: Vec<f64> = (0..n).map(|_| rng.random_range(range.min..range.max) as f64).collect();
    let mut used = 0;
    for run in 0..1000u64 {
        let mut replay = Replay { known: &history[used..], used: 0, wanted: None };
        let options = cmaes::CMAESOptions::new(mean.clone(), 0.25 * range.width() as f64).seed(seed.wrapping_add(run));
        let Ok(mut es) = options.build(&mut replay) else { break };
        while es.next().is_none() {}
        drop(es);
        if let Some(x) = replay.wanted {
            return x.iter().map(|&v| range.confine(v as f32)).collect();
        }
        used += replay.used;
        let best = history[..used].iter().max_by(|a, b| a.1.total_cmp(&b.1));
        mean = best.map_or(mean, |b| b.0.iter().map(|&g| g as f64).collect());
    }
    // Unreachable in practice (a run uses at least one point); a random trial keeps it going.
    (0..n).map(|_| rng.random_range(range.min..range.max)).collect()
}

/// Whether this build can run `mode` (`bo` needs the cargo feature `bo`).
pub fn supports(mode: Mode) -> bool {
    mode != Mode::Bo || cfg!(feature = "bo")
}

/// BO's next trial: the point of best expected improvement of a Gaussian-process surrogate
/// fitted to every scored trial (the objective negated: egobox minimises).
#[cfg(feature = "bo")]
fn bo_next(range: &GeneRange, history: &[(Vec<f32>, f32)], seed: u64) -> Vec<f32> {
    use egobox_ego::EgorServiceBuilder;
    let n = history[0].0.len();
    let limits =
        ndarray::Array2::from_shape_fn((n, 2), |(_, c)| if c == 0 { range.min as f64 } else { range.max as f64 });
    let x = ndarray::Array2::from_shape_fn((history.len(), n), |(i, j)| history[i].0[j] as f64);
    let y = ndarray::Array2::from_shape_fn((history.len(), 1), |(i, _)| -(history[i].1 as f64));
    let suggested =
        EgorServiceBuilder::optimize().configure(|c| c.seed(seed)).min_within(&limits).map(|egor| egor.suggest(&x, &y));
    match suggested {
        Ok(s) if s.nrows() > 0 && s.row(0).iter().all(|v| v.is_finite()) => {
            s.row(0).iter().map(|&v| range.confine(v as f32)).collect()
        }
        // A surrogate that cannot be fitted: the best trial so far, moved a little.
        _ => {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let best = history.iter().max_by(|a, b| a.1.total_cmp(&b.1)).map(|b| b.0.clone()).unwrap_or_default();
            best.iter().map(|g| nudge(range, *g, 0.05 * range.width(), &mut rng)).collect()
        }
    }
}

/// The internal state of the best strategy met so far (what a baseline "predicts").
pub fn best_internal_state(task: Task, st: &DirectState) -> f32 {
    st.best.as_ref().map_or(0.0, |b| task.objective().sign() * b.1)
}

#[cfg(test)]
mod tests {
    use super::*;
    use mdb_core::ga::GaParams;

    fn pair(iteration: u64, genes: &[f32], internal_state: f32) -> StoredPair {
        StoredPair { iteration, before: vec![1.0], genes: genes.to_vec(), after: vec![internal_state], internal_state }
    }

    /// A stand-in for the real world: the distance left is the mean distance of the phases
    /// from 1 rad.
    fn world(genes: &[f32]) -> f32 {
        genes.iter().map(|g| (g - 1.0).abs()).sum::<f32>() / genes.len() as f32
    }

    fn life(mode: Mode, n: u64) -> (Vec<f32>, DirectState) {
        let cfg = Config::paper(Task::Walk);
        let mut pop = Population::random(
            GaParams::from(&cfg.strategy),
            6,
            &[Task::Walk.gene_range()],
            &[Task::Walk.gene_range()],
            cfg.stream(Stream::Strategy),
        );
        let mut st = DirectState::new(&cfg);
        let mut seen = Vec::new();
        for k in 1..=n {
            let g = propose(mode, Task::Walk, cfg.strategy.mutation_sigma, &mut pop, &mut st, k);
            let d = world(&g);
            seen.push(d);
            observe(Task::Walk, &mut pop, &mut st, &pair(k, &g, d), false);
        }
        (seen, st)
    }

    #[test]
    fn every_baseline_keeps_the_best_real_result_and_the_searches_beat_random() {
        let best = |seen: &[f32]| seen.iter().copied().fold(f32::INFINITY, f32::min);
        let (random, st) = life(Mode::Random, 600);
        assert!((best_internal_state(Task::Walk, &st) - best(&random)).abs() < 1e-6);
        let (hill, _) = life(Mode::HillClimb, 600);
        let (ga, _) = life(Mode::ModelFree, 600);
        let (es, _) = life(Mode::Cmaes, 600);
        assert!(best(&hill) < best(&random), "hill-climb {} vs random {}", best(&hill), best(&random));
        assert!(best(&ga) < best(&random), "model-free GA {} vs random {}", best(&ga), best(&random));
        assert!(best(&es) < best(&random), "CMA-ES {} vs random {}", best(&es), best(&random));
        assert_ne!(random[..5], random[5..10], "random tries new strategies");
    }

    #[test]
    fn the_model_free_ga_tries_each_individual_once_then_breeds() {
        let cfg = Config::paper(Task::Walk);
        let range = [Task::Walk.gene_range()];
        let mut pop = Population::random(GaParams::from(&cfg.strategy), 6, &range, &range, 7);
        let mut st = DirectState::new(&cfg);
        for k in 1..=120 {
            let g = propose(Mode::ModelFree, Task::Walk, 0.1, &mut pop, &mut st, k);
            assert_eq!(g, pop.individual(k as usize - 1), "iteration {k} tries individual {}", k - 1);
            observe(Task::Walk, &mut pop, &mut st, &pair(k, &g, world(&g)), false);
        }
        assert_eq!(pop.generation(), 0);
        propose(Mode::ModelFree, Task::Walk, 0.1, &mut pop, &mut st, 121);
        assert_eq!(pop.generation(), 1, "a fully tried population breeds");
        // A pair of another iteration, or a stale one, scores nothing.
        let before = pop.first_unevaluated();
        observe(Task::Walk, &mut pop, &mut st, &pair(99, &[0.0; 6], 0.0), false);
        assert!(st.trial.is_some());
        let g = st.trial.as_ref().map(|t| t.genes.clone()).unwrap_or_default();
        observe(Task::Walk, &mut pop, &mut st, &pair(121, &g, 0.0), true);
        assert_eq!(pop.first_unevaluated(), before, "a stale pair is not the individual's score");
    }

    /// CMA-ES's state is its scores: a resumed search (a state rebuilt from the history)
    /// proposes what the uninterrupted one does, and its runs restart when they stop.
    #[test]
    fn cmaes_replays_its_scores_to_the_same_next_trial() {
        let (_, st) = life(Mode::Cmaes, 300);
        let range = Task::Walk.gene_range();
        let next = cmaes_next(6, &range, &st.history, st.seed);
        assert_eq!(next, cmaes_next(6, &range, &st.history, st.seed));
        assert!(next.iter().all(|g| (range.min..=range.max).contains(g)), "{next:?}");
        assert_ne!(next, cmaes_next(6, &range, &st.history[..299], st.seed), "each score moves the search");
        let distinct: std::collections::HashSet<Vec<u32>> =
            st.history.iter().map(|(g, _)| g.iter().map(|v| v.to_bits()).collect()).collect();
        assert_eq!(distinct.len(), 300, "a new strategy every iteration");
    }

    #[cfg(feature = "bo")]
    #[test]
    fn bo_starts_from_its_design_then_improves_on_it() {
        let (seen, st) = life(Mode::Bo, 30);
        let best = |s: &[f32]| s.iter().copied().fold(f32::INFINITY, f32::min);
        assert!(best(&seen[BO_DOE..]) < best(&seen[..BO_DOE]), "{seen:?}");
        assert_eq!(st.history.len(), 30);
        let (again, _) = life(Mode::Bo, 30);
        assert_eq!(seen, again, "BO is deterministic given its seed");
    }
}
