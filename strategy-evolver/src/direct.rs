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
}

impl DirectState {
    pub fn new(cfg: &Config) -> Self {
        Self { rng: ChaCha8Rng::seed_from_u64(cfg.stream(Stream::Direct)), best: None, trial: None, scored: 0 }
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
    }
    st.trial = None;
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
        assert!(best(&hill) < best(&random), "hill-climb {} vs random {}", best(&hill), best(&random));
        assert!(best(&ga) < best(&random), "model-free GA {} vs random {}", best(&ga), best(&random));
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
}
