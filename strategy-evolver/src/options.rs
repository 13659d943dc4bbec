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
//!   instead of the models' pick;
//! * **a prior away from what was tried** (`revert_scale`, `revert_sd`, walk only): the
//!   models' prediction reverts to the mean real outcome of the strategies tried, the further
//!   a strategy is from the nearest of them, and that distance (not the members' spread) is
//!   what optimism and pessimism weigh — a Gaussian process's mean and uncertainty around the
//!   networks' prediction ([`Revert`]).
//!
//! The surprise is |real − predicted internal state| of the last strategy, at most 1.

use mdb_core::ga::nudge;
use mdb_core::Codec;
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
    /// With `revert_scale`: the last `stm_capacity` strategies applied, (genes, real internal
    /// state), the newest last.
    #[serde(default)]
    pub tried: Vec<(Vec<f32>, f32)>,
}

impl Explore {
    /// The state of the options that watch the real outcomes, if any is on.
    pub fn new(cfg: &Config) -> Option<Self> {
        let st = &cfg.strategy;
        let on =
            st.explore_sigma > 0.0 || st.fallback_surprise > 0.0 || st.optimism_surprise > 0.0 || st.revert_scale > 0.0;
        on.then(|| Self {
            rng: rand::SeedableRng::seed_from_u64(cfg.stream(Stream::Explore)),
            recent: Vec::new(),
            explored: None,
            tried: Vec::new(),
        })
    }

    /// Remembers the real outcome of a strategy (each iteration once): the last `window`
    /// for the surprise and the fallback, the last `tried` for the prior ([`Revert`]).
    pub fn remember(&mut self, p: &StoredPair, window: usize, tried: usize) {
        if self.recent.last().is_none_or(|r| p.iteration > r.0) {
            self.recent.push((p.iteration, p.genes.clone(), p.internal_state));
            if self.recent.len() > window {
                self.recent.remove(0);
            }
            if tried > 0 {
                self.tried.push((p.genes.clone(), p.internal_state));
                if self.tried.len() > tried {
                    self.tried.remove(0);
                }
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

/// Beyond the paper (`revert_scale`): what the mechanism believes of a strategy, given what it
/// has tried. Near a tried strategy the models' prediction stands; away from all of them it
/// gives way to their mean real outcome (a prior, as a Gaussian process reverts to its mean),
/// and the uncertainty grows from 0 to `revert_sd`. The distance is taken in the world
/// model's gene inputs (so with `gene_inputs = "relative"` a common shift of every phase
/// is no distance at all), to the nearest tried strategy.
pub struct Revert {
    codec: Codec,
    /// The tried strategies' gene inputs, row-major.
    rows: Vec<f32>,
    width: usize,
    prior: f32,
    /// −1 / 2ℓ².
    decay: f32,
    sd: f32,
    row: Vec<f32>,
}

impl Revert {
    /// The belief of [`Explore::tried`] under `params`, if the option is on and something
    /// has been tried.
    pub fn new(params: &StrategyConfig, codec: Codec, tried: &[(Vec<f32>, f32)]) -> Option<Self> {
        if params.revert_scale <= 0.0 || tried.is_empty() {
            return None;
        }
        let width = codec.gene_inputs();
        let mut rows = vec![0.0; width * tried.len()];
        for ((genes, _), row) in tried.iter().zip(rows.chunks_exact_mut(width)) {
            codec.gene_input(genes, row);
        }
        let prior = tried.iter().map(|t| t.1).sum::<f32>() / tried.len() as f32;
        let decay = -0.5 / (params.revert_scale * params.revert_scale);
        Some(Self { codec, rows, width, prior, decay, sd: params.revert_sd, row: vec![0.0; width] })
    }

    /// (belief, uncertainty) of `genes`, whose models' mean prediction is `mean`.
    pub fn belief(&mut self, genes: &[f32], mean: f32) -> (f32, f32) {
        self.codec.gene_input(genes, &mut self.row);
        let near = self
            .rows
            .chunks_exact(self.width)
            .map(|r| r.iter().zip(&self.row).map(|(a, b)| (a - b) * (a - b)).sum::<f32>())
            .fold(f32::INFINITY, f32::min);
        let k = (self.decay * near).exp();
        (k * mean + (1.0 - k) * self.prior, self.sd * (1.0 - k * k).max(0.0).sqrt())
    }
}
