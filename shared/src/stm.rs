//! The Short-Term Memory of Fig. 1: the last action-perception pairs, a FIFO (Sec. 4.2: "the
//! short-term memory contains 40 action-perception pairs and ... works like a FIFO memory").
//! It is the fitness function of the world and internal models.

use crate::messages::ActionPerceptionPair;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ShortTermMemory {
    capacity: usize,
    pairs: VecDeque<StoredPair>,
}

/// A pair as kept in memory and on disk (the wire type is `repr(C)` and not serde).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StoredPair {
    pub iteration: u64,
    pub before: Vec<f32>,
    pub genes: Vec<f32>,
    pub after: Vec<f32>,
    pub internal_state: f32,
}

impl From<&ActionPerceptionPair> for StoredPair {
    fn from(p: &ActionPerceptionPair) -> Self {
        Self {
            iteration: p.iteration,
            before: p.before().to_vec(),
            genes: p.genes().to_vec(),
            after: p.after().to_vec(),
            internal_state: p.internal_state,
        }
    }
}

impl StoredPair {
    /// Back to the wire form (for learning a pair read from the log).
    pub fn to_message(&self) -> ActionPerceptionPair {
        self.to_message_stale(false)
    }
    /// Back to the wire form, with the flag saying whether the strategy was stale.
    pub fn to_message_stale(&self, stale: bool) -> ActionPerceptionPair {
        ActionPerceptionPair::new(self.iteration, &self.before, &self.genes, &self.after, self.internal_state, stale)
    }
}

impl ShortTermMemory {
    pub fn new(capacity: usize) -> Self {
        assert!(capacity > 0, "a short-term memory needs room for at least one pair");
        Self { capacity, pairs: VecDeque::with_capacity(capacity) }
    }
    /// Adds the newest pair, forgetting the oldest when full.
    pub fn push(&mut self, pair: &ActionPerceptionPair) {
        if self.pairs.len() == self.capacity {
            self.pairs.pop_front();
        }
        self.pairs.push_back(StoredPair::from(pair));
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
}
