//! What the orchestrator keeps of a concurrent life to complete its rows: in lock-step every
//! message names its iteration; in the concurrent cycle models and strategies come many per
//! episode, and an episode names the strategy it applied by that strategy's generation.
//!
//! Tags: a model sent after pair j is tagged j, and is evolved while episode j + 1 runs; a
//! strategy tagged k (the perception it started from) is evolved while episode k runs. So the
//! generations an evolver ran during episode k are the difference of the highest generation
//! sent under consecutive tags — to within one send (`publish_seconds`).

use crate::files::ConcurrentColumns;
use crate::record::Row;
use mdb_wire::messages::{CurrentModel, CurrentStrategy, ModelKind};
use std::collections::BTreeMap;

/// The newest models, the strategies sent, and the highest generation sent under each tag.
#[derive(Debug, Default)]
pub struct Versions {
    strategies: BTreeMap<u64, CurrentStrategy>,
    strategy_tags: BTreeMap<u64, u64>,
    world: Option<CurrentModel>,
    internal: Option<CurrentModel>,
    world_tags: BTreeMap<u64, u64>,
    internal_tags: BTreeMap<u64, u64>,
}

fn raise(tags: &mut BTreeMap<u64, u64>, tag: u64, generation: u64) {
    let g = tags.entry(tag).or_insert(generation);
    *g = (*g).max(generation);
}

/// Generations between the highest sent under `tag - 1` and under `tag` (0 if unknown).
fn during(tags: &BTreeMap<u64, u64>, tag: u64) -> u64 {
    let now = tags.range(..=tag).next_back().map_or(0, |(_, g)| *g);
    let before = tag.checked_sub(1).and_then(|t| tags.range(..=t).next_back()).map_or(0, |(_, g)| *g);
    now.saturating_sub(before)
}

impl Versions {
    pub fn strategy(&mut self, s: CurrentStrategy) {
        raise(&mut self.strategy_tags, s.iteration, s.generation);
        // A restarted strategy evolver may send a generation again: the newest stands.
        self.strategies.insert(s.generation, s);
    }

    pub fn model(&mut self, m: CurrentModel) {
        let (newest, tags) = match m.model_kind() {
            Some(ModelKind::World) => (&mut self.world, &mut self.world_tags),
            Some(ModelKind::Internal) => (&mut self.internal, &mut self.internal_tags),
            None => return,
        };
        raise(tags, m.iteration, m.generation);
        if newest.is_none_or(|n| (m.iteration, m.generation) >= (n.iteration, n.generation)) {
            *newest = Some(m);
        }
    }

    /// Fills every row from `from` on whose pair and episode are in: the strategy its episode
    /// applied, the newest models, and the cycle's columns. A strategy that never came (its
    /// sample overwritten, or lost with a restarted evolver) once a later one has is recorded
    /// with the pair's genes and no prediction.
    pub fn complete(&mut self, rows: &mut BTreeMap<u64, Row>, from: u64) {
        for (&k, r) in rows.range_mut(from..) {
            let (Some(p), Some(ep)) = (&r.pair, &r.episode) else { continue };
            if r.strategy.is_some() {
                continue;
            }
            let g = ep.strategy_generation;
            let s = match self.strategies.get(&g) {
                Some(s) => *s,
                None if self.strategies.range(g + 1..).next().is_some() => Row::unpredicted(k, p, g),
                None => continue,
            };
            r.world = self.world;
            r.internal = self.internal;
            r.concurrent = Some(ConcurrentColumns {
                strategy_generation: g,
                strategy_world_model_generation: s.world_model_generation,
                strategy_internal_model_generation: s.internal_model_generation,
                world_generations: k.checked_sub(1).map_or(0, |t| during(&self.world_tags, t)),
                internal_generations: k.checked_sub(1).map_or(0, |t| during(&self.internal_tags, t)),
                strategy_generations: during(&self.strategy_tags, k),
            });
            r.strategy = Some(s);
        }
    }

    /// Forgets what rows before `next` (all written) no longer need.
    pub fn prune(&mut self, next: u64, applied: u64) {
        self.strategies = self.strategies.split_off(&applied);
        for tags in [&mut self.strategy_tags, &mut self.world_tags, &mut self.internal_tags] {
            *tags = tags.split_off(&next.saturating_sub(3));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mdb_wire::messages::{ActionPerceptionPair, EpisodeReport};

    fn model(kind: ModelKind, iteration: u64, generation: u64) -> CurrentModel {
        CurrentModel::network(kind, iteration, &[7, 4, 4, 1], &[0.0; 57], 0.5, generation)
    }

    fn strategy(tag: u64, generation: u64) -> CurrentStrategy {
        CurrentStrategy { generation, ..CurrentStrategy::new(tag, &[0.5; 6], 0.2, tag, tag) }
    }

    fn row(k: u64, applied: u64) -> Row {
        let pair = ActionPerceptionPair::new(k, &[1.0], &[0.1; 6], &[0.3], 0.3, false);
        // SAFETY: EpisodeReport is plain old data; zeroes are a valid value of every field.
        let mut ep: EpisodeReport = unsafe { std::mem::zeroed() };
        ep.iteration = k;
        ep.strategy_generation = applied;
        Row { pair: Some(pair), episode: Some(Box::new(ep)), ..Row::default() }
    }

    #[test]
    fn rows_get_the_strategy_they_applied_and_the_generations_run_during_their_episode() {
        let mut v = Versions::default();
        // Episode 1 runs on models tagged 0 (generation 0) with strategies tagged 1.
        v.model(model(ModelKind::World, 0, 0));
        v.strategy(strategy(1, 20));
        v.strategy(strategy(1, 60));
        // Pair 1: models tagged 1 evolve during episode 2 (generations 10..=70).
        v.model(model(ModelKind::World, 1, 10));
        v.model(model(ModelKind::World, 1, 70));
        v.strategy(strategy(2, 100));
        v.strategy(strategy(2, 140));
        let mut rows: BTreeMap<u64, Row> = [(1, row(1, 20)), (2, row(2, 60)), (3, row(3, 999))].into();
        v.complete(&mut rows, 1);
        let c1 = rows[&1].concurrent.expect("row 1 complete");
        assert_eq!((c1.strategy_generation, c1.world_generations, c1.strategy_generations), (20, 0, 60));
        let c2 = rows[&2].concurrent.expect("row 2 complete");
        assert_eq!((c2.world_generations, c2.strategy_generations), (70, 80));
        assert_eq!(rows[&2].strategy.map(|s| s.generation), Some(60));
        assert!(rows[&3].strategy.is_none(), "a strategy not seen yet, and none later: the row waits");
        v.strategy(strategy(3, 1000));
        v.complete(&mut rows, 3);
        let s3 = rows[&3].strategy.expect("a later strategy came: the lost one is recorded without prediction");
        assert!(s3.predicted_internal_state.is_nan() && s3.generation == 999);
        v.prune(3, 999);
        assert!(v.strategies.keys().all(|g| *g >= 999));
    }
}
