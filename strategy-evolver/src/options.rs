//! What the mechanism may do beyond the paper, all off by default (`[strategy]` of the
//! experiment file; each measured in the README):
//!
//! * **optimism** (`optimism`, `optimism_surprise`, `pessimism`): with a world model of several
//!   members (`world_model.bootstrap`), a strategy is scored toward the objective by
//!   `optimism` × the members' disagreement, the optimism scaled by the last surprise, and
//!   away from it by `pessimism` as far as the models were right; sent with their mean;
//! * **exploration on surprise** (`explore_sigma`): the strategy sent is the models' best moved
//!   by a Gaussian in proportion to how wrong the models were about the last one;
//! * **fallback on surprise** (`fallback_surprise`, walk only): after a surprise above the
//!   threshold, a hill-climbing step from the best of the last `fallback_window` real outcomes
//!   instead of the models' pick.
//!
//! The surprise is |real − predicted internal state| of the last strategy, at most 1.

use mdb_core::ga::nudge;
use mdb_experiment::config::{Config, StrategyConfig};
use mdb_experiment::Stream;
use mdb_wire::{StoredPair, Task};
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

/// What exploration and fallback on surprise remember.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Explore {
    pub rng: rand_chacha::ChaCha8Rng,
    /// The last `fallback_window` strategies applied: (iteration, genes, real internal
    /// state), the newest last.
    pub recent: Vec<(u64, Vec<f32>, f32)>,
    /// The last iteration whose strategy was chosen optimistic (an exploration).
    #[serde(default)]
    pub explored: Option<u64>,
}

impl Explore {
    /// The state of the options that watch the real outcomes, if any is on.
    pub fn new(cfg: &Config) -> Option<Self> {
        let st = &cfg.strategy;
        let on = st.explore_sigma > 0.0 || st.fallback_surprise > 0.0 || st.optimism_surprise > 0.0;
        on.then(|| Self {
            rng: rand::SeedableRng::seed_from_u64(cfg.stream(Stream::Explore)),
            recent: Vec::new(),
            explored: None,
        })
    }

    /// Remembers the real outcome of a strategy (each iteration once).
    pub fn remember(&mut self, p: &StoredPair, window: usize) {
        if self.recent.last().is_none_or(|r| p.iteration > r.0) {
            self.recent.push((p.iteration, p.genes.clone(), p.internal_state));
            if self.recent.len() > window {
                self.recent.remove(0);
            }
        }
    }

    /// How wrong the models were about the strategy of iteration `k - 1` (0 if unknown; 0
    /// with `explore_once` if that strategy was an exploration, whose outcome the models
    /// were not expected to know).
    pub fn surprise(&self, params: &StrategyConfig, sent: &[SavedStrategy], k: u64) -> f32 {
        let Some((it, _, real)) = self.recent.last() else { return 0.0 };
        if params.explore_once && self.explored == Some(*it) {
            return 0.0;
        }
        match sent.iter().find(|s| s.iteration == *it) {
            Some(s) if it + 1 == k => (real - s.predicted).abs().min(1.0),
            _ => 0.0,
        }
    }

    /// After a surprise, the strategy to send instead of the models' `best`: a hill-climbing
    /// step from the best recent real outcome (fallback), or `best` moved in proportion to
    /// the surprise (exploration). `None`: send `best` (no surprise, or neither option on;
    /// optimism watches the outcomes but moves nothing after the fact).
    pub fn after_surprise(
        &mut self,
        params: &StrategyConfig,
        task: Task,
        best: &[f32],
        surprise: f32,
    ) -> Option<Vec<f32>> {
        let moves = params.explore_sigma > 0.0 || params.fallback_surprise > 0.0;
        if !moves || surprise <= 0.0 {
            return None;
        }
        let sign = task.objective().sign();
        let range = task.gene_range();
        let fallback = params.fallback_surprise > 0.0 && surprise > params.fallback_surprise;
        let parent = self.recent.iter().max_by(|a, b| (sign * a.2).total_cmp(&(sign * b.2))).map(|r| r.1.clone());
        let (from, sd) = match parent {
            Some(p) if fallback => (p, params.mutation_sigma * range.width()),
            _ => (best.to_vec(), params.explore_sigma * range.width() * surprise),
        };
        Some(from.iter().map(|g| nudge(&range, *g, sd, &mut self.rng)).collect())
    }
}
