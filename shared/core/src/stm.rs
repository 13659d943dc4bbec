//! The Short-Term Memory of Fig. 1: the last action-perception pairs, a FIFO (Sec. 4.2: "the
//! short-term memory contains 40 action-perception pairs and ... works like a FIFO memory").
//! It is the fitness function of the world and internal models.

use crate::codec::{encode_genes, encode_sensed};
use mdb_experiment::config::{Config, StmForget};
use mdb_wire::{ActionPerceptionPair, StoredPair, Task};
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ShortTermMemory {
    capacity: usize,
    pairs: VecDeque<StoredPair>,
    /// What it forgets beyond the oldest pair (beyond the paper).
    #[serde(default)]
    forget: Forget,
    /// The iterations whose pair finds the memory emptied first (`clear-memory` events).
    #[serde(default)]
    clear_at: Vec<u64>,
}

/// When a new pair contradicts an older one (beyond the paper; `stm_forget = "contradicted"`):
/// both applied the same action from the same perception — every gene and every sensed value
/// within `same`, in network units, phases compared around the circle — and their outcomes
/// differ by more than `differ` in some sensed value. The episodes are deterministic, so
/// this means the world has changed for that action, and the older pair now teaches the
/// models something false: it is dropped, instead of being left for up to a whole FIFO's
/// length of iterations.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Contradiction {
    pub task: Task,
    pub same: f32,
    pub differ: f32,
}

/// What a memory forgets besides its oldest pair when full.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub enum Forget {
    /// The paper's FIFO: only the oldest pair.
    #[default]
    Oldest,
    /// Also, at once, the older pairs the newest contradicts.
    Contradicted(Contradiction),
    /// When full, not the oldest pair but the older of the two most alike ones (the authors'
    /// later MDB: the memory keeps what is novel in action space); the newest `recent` pairs
    /// are never forgotten for it.
    Redundant { task: Task, recent: usize },
}

fn encoded(task: Task, f: fn(Task, &[f32], &mut [f32]), v: &[f32]) -> Vec<f32> {
    let mut o = vec![0.0; v.len()];
    f(task, v, &mut o);
    o
}

/// The distance between two values of one gene or sensed value, in network units; encoded
/// phases span [-1, 1): a circle of width 2.
fn gap(x: f32, y: f32, circular: bool) -> f32 {
    let d = (x - y).abs();
    if circular {
        d.min(2.0 - d)
    } else {
        d
    }
}

impl Contradiction {
    pub fn contradicts(&self, old: &StoredPair, new: &StoredPair) -> bool {
        let enc = |f, v: &[f32]| encoded(self.task, f, v);
        let far = |a: &[f32], b: &[f32], circular: bool, limit: f32| {
            a.len() != b.len() || a.iter().zip(b).any(|(x, y)| gap(*x, *y, circular) > limit)
        };
        let circular = self.task.gene_range().wrap;
        let (ob, nb) = (enc(encode_sensed, &old.before), enc(encode_sensed, &new.before));
        let (og, ng) = (enc(encode_genes, &old.genes), enc(encode_genes, &new.genes));
        let (oa, na) = (enc(encode_sensed, &old.after), enc(encode_sensed, &new.after));
        !far(&ob, &nb, false, self.same) && !far(&og, &ng, circular, self.same) && far(&oa, &na, false, self.differ)
    }
}

/// Where a pair stands in action space: its perception before and its genes, in network
/// units, and which of them are phases.
fn situation(task: Task, p: &StoredPair) -> Vec<(f32, bool)> {
    let circular = task.gene_range().wrap;
    let before = encoded(task, encode_sensed, &p.before).into_iter().map(|v| (v, false));
    before.chain(encoded(task, encode_genes, &p.genes).into_iter().map(|v| (v, circular))).collect()
}

/// Of `pairs` (oldest first), the index of the one nearest another (squared Euclidean
/// distance of [`situation`]s), among all but the newest `recent`; the older on ties, so with
/// `recent` 0 it is the older of the two closest pairs.
fn most_redundant(task: Task, pairs: &[&StoredPair], recent: usize) -> usize {
    let at: Vec<Vec<(f32, bool)>> = pairs.iter().map(|p| situation(task, p)).collect();
    let dist = |i: usize, j: usize| -> f32 { at[i].iter().zip(&at[j]).map(|(a, b)| gap(a.0, b.0, a.1).powi(2)).sum() };
    let mut best = (f32::INFINITY, 0);
    for i in 0..at.len().saturating_sub(recent) {
        let nearest = (0..at.len()).filter(|&j| j != i).map(|j| dist(i, j)).fold(f32::INFINITY, f32::min);
        if nearest < best.0 {
            best = (nearest, i);
        }
    }
    best.1
}

impl ShortTermMemory {
    pub fn new(capacity: usize) -> Self {
        assert!(capacity > 0, "a short-term memory needs room for at least one pair");
        Self { capacity, pairs: VecDeque::with_capacity(capacity), forget: Forget::Oldest, clear_at: Vec::new() }
    }
    /// An empty memory as the experiment configures it: its capacity (Sec. 4.2: 40), what it
    /// forgets, and the iterations whose pair finds it emptied (`clear-memory` events).
    pub fn of(cfg: &Config) -> Self {
        let forget = match cfg.stm_forget {
            StmForget::Oldest => Forget::Oldest,
            StmForget::Contradicted => Forget::Contradicted(Contradiction {
                task: cfg.task,
                same: cfg.stm_same_action,
                differ: cfg.stm_contradiction,
            }),
            StmForget::Redundant => Forget::Redundant { task: cfg.task, recent: cfg.stm_recent },
        };
        Self::forgetting(cfg.stm_capacity, forget, cfg.clear_memory_at())
    }
    /// A memory that also forgets what `forget` says, and everything before the pairs of the
    /// iterations `clear_at`.
    pub fn forgetting(capacity: usize, forget: Forget, clear_at: Vec<u64>) -> Self {
        Self { forget, clear_at, ..Self::new(capacity) }
    }
    /// Adds the newest pair, forgetting the oldest when full (with a contradiction rule, also
    /// every older pair the new one contradicts; with the redundancy rule, the older of the
    /// two most alike pairs instead of the oldest). Returns how many pairs were forgotten by
    /// contradiction.
    pub fn push(&mut self, pair: &ActionPerceptionPair) -> usize {
        let new = StoredPair::from(pair);
        if self.clear_at.contains(&new.iteration) {
            self.pairs.clear();
        }
        let before = self.pairs.len();
        if let Forget::Contradicted(rule) = self.forget {
            self.pairs.retain(|old| !rule.contradicts(old, &new));
        }
        let contradicted = before - self.pairs.len();
        if self.pairs.len() == self.capacity {
            let forgotten = match self.forget {
                Forget::Redundant { task, recent } => {
                    let all: Vec<&StoredPair> = self.pairs.iter().chain(std::iter::once(&new)).collect();
                    most_redundant(task, &all, recent)
                }
                _ => 0,
            };
            self.pairs.remove(forgotten);
        }
        self.pairs.push_back(new);
        contradicted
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
        let mut stm = ShortTermMemory::forgetting(40, Forget::Oldest, vec![5]);
        for k in 1..=9u64 {
            stm.push(&ActionPerceptionPair::new(k, &[1.0], &[k as f32], &[0.5], 0.5, false));
        }
        let its: Vec<u64> = stm.iter().map(|p| p.iteration).collect();
        assert_eq!(its, (5..=9).collect::<Vec<_>>(), "pairs 1-4 forgotten, the later ones kept");
    }

    #[test]
    fn a_contradicting_pair_replaces_the_same_action_and_nothing_else() {
        use std::f32::consts::PI;
        let rule = Contradiction { task: Task::Walk, same: 0.05, differ: 0.05 };
        let mut stm = ShortTermMemory::forgetting(40, Forget::Contradicted(rule), Vec::new());
        let tripod = [0.0, PI, 0.0, PI, 0.0, PI];
        // The same gait written with a phase at 2π − 0.01: the same action around the circle.
        let wrapped = [6.27, PI, 0.0, PI, 0.0, PI];
        let other = [0.0, 0.0, PI, PI, 0.0, PI];
        assert_eq!(stm.push(&ActionPerceptionPair::new(1, &[1.0], &tripod, &[0.02], 0.02, false)), 0);
        assert_eq!(stm.push(&ActionPerceptionPair::new(2, &[1.0], &wrapped, &[0.03], 0.03, false)), 0, "agrees");
        assert_eq!(stm.push(&ActionPerceptionPair::new(3, &[1.0], &other, &[0.5], 0.5, false)), 0, "other gait");
        // The robot is damaged: the tripod now ends 0.4 m short.
        assert_eq!(stm.push(&ActionPerceptionPair::new(4, &[1.0], &tripod, &[0.4], 0.4, false)), 2);
        let its: Vec<u64> = stm.iter().map(|p| p.iteration).collect();
        assert_eq!(its, vec![3, 4]);
        let mut fifo = ShortTermMemory::new(40);
        fifo.push(&ActionPerceptionPair::new(1, &[1.0], &tripod, &[0.02], 0.02, false));
        assert_eq!(fifo.push(&ActionPerceptionPair::new(2, &[1.0], &tripod, &[0.4], 0.4, false)), 0, "the paper");
        assert_eq!(fifo.len(), 2);
    }

    #[test]
    fn a_redundant_memory_forgets_the_older_of_its_two_closest_pairs() {
        use std::f32::consts::PI;
        let mut stm = ShortTermMemory::forgetting(3, Forget::Redundant { task: Task::Walk, recent: 0 }, Vec::new());
        let tripod = [0.0, PI, 0.0, PI, 0.0, PI];
        let wave = [0.0, 1.0, 2.0, 3.0, 4.0, 5.0];
        let near_tripod = [6.27, PI, 0.0, PI, 0.0, PI]; // 0.013 rad from the tripod, around the circle
        let far = [PI, 0.0, PI, 0.0, PI, 0.0];
        for (k, g) in [(1, tripod), (2, wave), (3, far)] {
            stm.push(&ActionPerceptionPair::new(k, &[1.0], &g, &[0.5], 0.5, false));
        }
        // Full: the new near-tripod and the tripod of iteration 1 are the closest two.
        stm.push(&ActionPerceptionPair::new(4, &[1.0], &near_tripod, &[0.5], 0.5, false));
        let its: Vec<u64> = stm.iter().map(|p| p.iteration).collect();
        assert_eq!(its, [2, 3, 4], "the older of the two alike is forgotten; the newest always enters");
        // The wave of 2 and its near-copy 5 are the closest (2 is also the oldest).
        let wave2 = [0.1, 1.0, 2.0, 3.0, 4.0, 5.0];
        stm.push(&ActionPerceptionPair::new(5, &[1.0], &wave2, &[0.5], 0.5, false));
        let its: Vec<u64> = stm.iter().map(|p| p.iteration).collect();
        assert_eq!(its, [3, 4, 5]);
        // 6 is near the wave of 5: 5 goes, not the oldest (3), which a FIFO would forget.
        stm.push(&ActionPerceptionPair::new(6, &[1.0], &[0.1, 1.0, 2.1, 3.0, 4.0, 5.0], &[0.5], 0.5, false));
        let its: Vec<u64> = stm.iter().map(|p| p.iteration).collect();
        assert_eq!(its, [3, 4, 6]);
    }
}
