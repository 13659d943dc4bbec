//! The Short-Term Memory of Fig. 1: the last action-perception pairs, a FIFO (Sec. 4.2: "the
//! short-term memory contains 40 action-perception pairs and ... works like a FIFO memory").
//! It is the fitness function of the world and internal models.

use mdb_experiment::config::Config;
use mdb_wire::{ActionPerceptionPair, StoredPair};
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ShortTermMemory {
    capacity: usize,
    pairs: VecDeque<StoredPair>,
    /// The iterations whose pair finds the memory emptied first (`clear-memory` events).
    clear_at: Vec<u64>,
}

impl ShortTermMemory {
    pub fn new(capacity: usize) -> Self {
        assert!(capacity > 0, "a short-term memory needs room for at least one pair");
        Self { capacity, pairs: VecDeque::with_capacity(capacity), clear_at: Vec::new() }
    }
    /// An empty memory as the experiment configures it: its capacity (Sec. 4.2: 40), and the
    /// iterations whose pair finds it emptied (`clear-memory` events).
    pub fn of(cfg: &Config) -> Self {
        Self::clearing(cfg.stm_capacity, cfg.clear_memory_at())
    }
    /// A memory that also forgets everything before the pairs of the iterations `clear_at`.
    pub fn clearing(capacity: usize, clear_at: Vec<u64>) -> Self {
        Self { clear_at, ..Self::new(capacity) }
    }
    /// Adds the newest pair, forgetting the oldest when full.
    pub fn push(&mut self, pair: &ActionPerceptionPair) {
        let new = StoredPair::from(pair);
        if self.clear_at.contains(&new.iteration) {
            self.pairs.clear();
        }
        if self.pairs.len() == self.capacity {
            self.pairs.pop_front();
        }
        self.pairs.push_back(new);
    }
    pub fn len(&self) -> usize {
        self.pairs.len()
    }
    pub fn is_empty(&self) -> bool {
        self.pairs.is_empty()
    }
    pub fn capacity(&self) -> usize {
        self.capacity
    }
    /// Oldest first.
    pub fn iter(&self) -> impl Iterator<Item = &StoredPair> {
        self.pairs.iter()
    }
    /// Iteration of the newest pair, if any.
    pub fn last_iteration(&self) -> Option<u64> {
        self.pairs.back().map(|p| p.iteration)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keeps_exactly_the_last_capacity_pairs_in_order() {
        let mut stm = ShortTermMemory::new(40);
        for k in 1..=100u64 {
            stm.push(&ActionPerceptionPair::new(k, &[1.0], &[k as f32], &[0.5], 0.5, false));
        }
        assert_eq!(stm.len(), 40);
        let its: Vec<u64> = stm.iter().map(|p| p.iteration).collect();
        assert_eq!(its, (61..=100).collect::<Vec<_>>());
        assert_eq!(stm.iter().next().unwrap().genes, vec![61.0]);
        assert_eq!(stm.last_iteration(), Some(100));
    }

    #[test]
    fn the_configured_memory_is_emptied_by_a_clear_memory_event() {
        let clear = "[[events]]\nat = 150\nkind = \"clear-memory\"\n";
        let mut stm = ShortTermMemory::of(&Config::from_toml_str(clear, None).unwrap());
        for k in [149, 150] {
            stm.push(&ActionPerceptionPair::new(k, &[1.0], &[0.0; 6], &[0.5], 0.5, false));
        }
        assert_eq!(stm.len(), 1, "the memory was emptied before pair 150");
        assert_eq!(stm.capacity(), 40);
    }

    #[test]
    fn a_clear_memory_event_empties_it_before_its_pair_only() {
        let mut stm = ShortTermMemory::clearing(40, vec![5]);
        for k in 1..=9u64 {
            stm.push(&ActionPerceptionPair::new(k, &[1.0], &[k as f32], &[0.5], 0.5, false));
        }
        let its: Vec<u64> = stm.iter().map(|p| p.iteration).collect();
        assert_eq!(its, (5..=9).collect::<Vec<_>>(), "pairs 1-4 forgotten, the later ones kept");
    }
}
