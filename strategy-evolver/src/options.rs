//! What the mechanism may do beyond the paper, off in the paper's experiment (`[strategy]` of
//! the experiment file; docs/options.md): **optimism** (`optimism`, `optimism_surprise`,
//! `pessimism`, `explore_once`, `explore_every`, `explore_until`). With a world model of
//! several members (`world_model.bootstrap`), a strategy is scored toward the objective by
//! `optimism` × the members' disagreement, the optimism scaled by the last surprise, and away
//! from it by `pessimism` as far as the models were right; it is sent with their mean. The
//! surprise is |real − predicted internal state| of the last strategy, at most 1.
//!
//! And a **design** of the first strategies (`design`): gaits spread over the whole gene space
//! instead of the models' choice from random beginnings; and a **long-term memory** of the
//! best-walked strategies the short-term memory forgot (`long_term_memory`), recalled after a
//! surprise; and a cost per rad of the distance to the nearest gait walked (`distance_cost`,
//! with [`gait_distance`]).

use mdb_experiment::config::{Config, StrategyConfig};
use mdb_experiment::Stream;
use mdb_wire::StoredPair;
use rand::seq::SliceRandom;
use rand::SeedableRng;
use serde::{Deserialize, Serialize};

use crate::SavedStrategy;

/// The optimism a strategy is scored with, given the last surprise: `optimism` scaled by
/// how surprised the models were (`optimism_surprise`), and, as far as they were not,
/// `pessimism` the other way (explore where the models were wrong, exploit where they were
/// right).
pub fn optimism(params: &StrategyConfig, surprise: f32) -> f32 {
    match params.optimism_surprise {
        s if s > 0.0 => {
            let u = (surprise / s).min(1.0);
            params.optimism * u - params.pessimism * (1.0 - u)
        }
        _ => params.optimism - params.pessimism,
    }
}

/// What optimism on surprise remembers.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Explore {
    /// The newest strategy applied: its iteration, real internal state and genes.
    pub last: Option<(u64, f32, Vec<f32>)>,
    /// The last iterations whose strategies were chosen optimistic (explorations), oldest
    /// first, at most [`Explore::KEPT`].
    pub explored: Vec<u64>,
}

impl Explore {
    /// Explorations remembered: in the concurrent cycle the strategy walked may be an older
    /// one than the newest chosen.
    const KEPT: usize = 3;

    /// The state of the options that watch the real outcomes, if any is on.
    pub fn new(cfg: &Config) -> Option<Self> {
        (cfg.strategy.optimism_surprise > 0.0).then_some(Self { last: None, explored: Vec::new() })
    }

    /// Remembers the real outcome of a strategy (each iteration once).
    pub fn remember(&mut self, p: &StoredPair) {
        if self.last.as_ref().is_none_or(|(it, ..)| p.iteration > *it) {
            self.last = Some((p.iteration, p.internal_state, p.genes.clone()));
        }
    }

    /// Remembers that the strategy of `iteration` is an exploration.
    pub fn explore(&mut self, iteration: u64) {
        if self.explored.last() != Some(&iteration) {
            self.explored.push(iteration);
        }
        if self.explored.len() > Self::KEPT {
            self.explored.remove(0);
        }
    }

    /// How wrong the models were about the strategy walked in iteration `k - 1` (0 if
    /// unknown; 0 with `explore_once` if that strategy was an exploration, whose outcome the
    /// models were not expected to know). The strategy is the one sent for that iteration, or,
    /// when the robot walked another (the concurrent cycle's environment walks the newest it
    /// has, an older one when a robot acts before the next is evolved), the one sent with the
    /// genes it walked.
    pub fn surprise(&self, params: &StrategyConfig, sent: &[SavedStrategy], k: u64) -> f32 {
        let Some((it, real, genes)) = &self.last else { return 0.0 };
        if *it + 1 != k {
            return 0.0;
        }
        let walked = sent
            .iter()
            .find(|s| s.iteration == *it && s.genes == *genes)
            .or_else(|| sent.iter().rev().find(|s| s.genes == *genes))
            // Lock-step after a stale episode: the models' prediction for this iteration.
            .or_else(|| sent.iter().find(|s| s.iteration == *it));
        match walked {
            Some(s) if !(params.explore_once && self.explored.contains(&s.iteration)) => {
                (real - s.predicted).abs().min(1.0)
            }
            _ => 0.0,
        }
    }
}

/// The first `strategy.design` strategies of a walk: the corners of the phase space, every leg
/// at the start or the middle of its range (phase 0 or π), L1 at 0 (a common shift of all six
/// phases is nearly the same gait), in an order drawn from the run's seed. Empty when off.
pub fn design(cfg: &Config) -> Vec<Vec<f32>> {
    let n = cfg.strategy.design as usize;
    if n == 0 {
        return Vec::new();
    }
    let (genes, range) = (cfg.task.n_genes(), cfg.task.gene_range());
    let half = range.width() / 2.0;
    let mut corners: Vec<Vec<f32>> = (0..1usize << (genes - 1))
        .map(|bits| {
            (0..genes).map(|g| if g > 0 && bits >> (g - 1) & 1 == 1 { range.min + half } else { range.min }).collect()
        })
        .collect();
    corners.shuffle(&mut rand_chacha::ChaCha8Rng::seed_from_u64(cfg.stream(Stream::Design)));
    corners.truncate(n);
    corners
}

/// How far apart two gaits are at least to be other gaits for the long-term memory (rad).
pub const OTHER_GAIT: f32 = 1.0;

/// The largest difference of one leg's phase relative to L1's between two gaits, on the circle
/// of `width` (a common shift of all six phases is the same gait).
pub fn gait_distance(a: &[f32], b: &[f32], width: f32) -> f32 {
    let (a0, b0) = (a.first().copied().unwrap_or(0.0), b.first().copied().unwrap_or(0.0));
    a.iter()
        .zip(b)
        .map(|(x, y)| {
            let d = ((x - a0) - (y - b0)).rem_euclid(width);
            d.min(width - d)
        })
        .fold(0.0, f32::max)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sent(iteration: u64, gene: f32, predicted: f32) -> SavedStrategy {
        SavedStrategy {
            iteration,
            genes: vec![gene; 6],
            predicted,
            world_model_iteration: 0,
            internal_model_iteration: 0,
            world_model_generation: 0,
            internal_model_generation: 0,
            generation: iteration,
        }
    }

    /// The concurrent cycle: the robot walked in episode 4 the strategy sent for 3 (the one
    /// for 4 came after the episode began). The surprise is measured against what it walked,
    /// and that strategy, an exploration, is no surprise with `explore_once`.
    #[test]
    fn the_surprise_is_that_of_the_strategy_walked() {
        let params = Config::default_experiment(mdb_wire::Task::Walk).strategy;
        assert!(params.explore_once && params.optimism_surprise > 0.0);
        let strategies = [sent(3, 1.0, 0.2), sent(4, 2.0, 0.5)];
        let walked =
            StoredPair { iteration: 4, before: vec![1.0], genes: vec![1.0; 6], after: vec![0.6], internal_state: 0.6 };
        let mut x = Explore { last: None, explored: Vec::new() };
        x.remember(&walked);
        assert!((x.surprise(&params, &strategies, 5) - 0.4).abs() < 1e-6, "against the prediction for 3");
        assert_eq!(x.surprise(&params, &strategies, 6), 0.0, "only for the next strategy");
        x.explore(3);
        x.explore(4);
        assert_eq!(x.surprise(&params, &strategies, 5), 0.0, "3 was an exploration");
        let mut y = Explore { last: None, explored: vec![3] };
        y.remember(&StoredPair { genes: vec![2.0; 6], ..walked });
        assert!((y.surprise(&params, &strategies, 5) - 0.1).abs() < 1e-6, "lock-step: the strategy of 4");
    }
}
