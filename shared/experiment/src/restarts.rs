//! Restarts with a long-term memory (beyond the paper): a life of several starts,
//! each from fresh memories drawn from the seed (the short-term memory, the model memories and
//! the strategy memory), then a last phase in which the start whose best real episode was best
//! goes on, from its memories as they stood at its end and counting its own iterations on (its
//! warm-up goes on where it stopped). Only the robot's memories restart: the world (the robot's
//! pose, the environment's random stream) goes on. With `check` and `poor`, a start that has
//! found nothing better than `poor` by its `check`-th iteration is abandoned for a fresh one
//! (it does not count among the `starts`, and cannot be gone back to).
//!
//! Why: a life's first strategies draw the basin its warm-up then explores (docs/notebook/2026-12-14-reproducing-the-paper.md, "Two starts
//! instead of one long life"); a second draw is a second chance, and the robot can tell the
//! better draw by its own best internal state — and, early, a draw that has found nothing.
//!
//! Every role turns at the same iteration, on its own, from the pairs it sees: what it does at
//! a turn is a pure function of the schedule and the pairs' internal states (kept by each
//! role's long-term memory, `mdb_core::ltm`), so no message is added.

use serde::{Deserialize, Serialize};

/// `[restarts]` of an experiment file. One start (the default) is one life, the paper's.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Restarts {
    /// How many starts run to their full length (abandoned ones do not count).
    pub starts: u64,
    /// Iterations of each start; the iterations after the last start are the last phase.
    pub length: u64,
    /// Abandon a start that is poor early (0: never): at its `check`-th iteration, a start
    /// whose best real internal state is no better than `poor` gives way to a fresh one, as
    /// long as the life still has room for every start to come (and one iteration after).
    #[serde(default)]
    pub check: u64,
    /// The internal state a start must have beaten by its `check`-th iteration (the task's
    /// units: the walks' metres from the cone, tilt included).
    #[serde(default)]
    pub poor: Option<f32>,
}

impl Default for Restarts {
    fn default() -> Self {
        Self { starts: 1, length: 0, check: 0, poor: None }
    }
}

/// Where an iteration is in a life of several starts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// Iteration `local` (from 1) of start `index` (from 0, abandoned starts counted).
    Start { index: u64, local: u64 },
    /// After the last start: the best one going on, at its own iteration `local` (its
    /// length + the iterations of the last phase so far).
    Last { local: u64 },
}

impl Restarts {
    /// More than one start, or starts that may be abandoned.
    pub fn on(&self) -> bool {
        self.starts > 1 || self.check > 0
    }

    /// The most starts a life of `iterations` can abandon: each costs `check` iterations, and
    /// every full start and one iteration after them must still fit.
    pub fn most_abandoned(&self, iterations: u64) -> u64 {
        if self.check == 0 {
            return 0;
        }
        iterations.saturating_sub(1 + self.starts * self.length) / self.check
    }

    /// How many starts after the first a life of `iterations` may begin: the fresh memories
    /// it needs drawn.
    pub fn later_starts(&self, iterations: u64) -> u64 {
        if !self.on() {
            return 0;
        }
        self.starts - 1 + self.most_abandoned(iterations)
    }
}

/// The seed of start `index` of a run seeded `seed`: the first start's is the run's own, so a
/// life of several starts is, up to the first turn, the life of one.
pub fn start_seed(seed: u64, index: u64) -> u64 {
    // "RESTARTS" in ASCII times the start: each start's streams differ from every other's.
    seed ^ index.wrapping_mul(0x5245_5354_4152_5453)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_starts_a_life_may_abandon_fit_beside_the_full_ones() {
        let two = Restarts { starts: 2, length: 140, check: 0, poor: None };
        assert_eq!((two.most_abandoned(300), two.later_starts(300)), (0, 1));
        let poor = Restarts { starts: 1, length: 140, check: 40, poor: Some(0.1) };
        // 4 × 40 + 140 = 300 > 299: three abandoned starts, then one of 140 and the rest.
        assert_eq!((poor.most_abandoned(300), poor.later_starts(300)), (3, 3));
        assert_eq!(Restarts { check: 40, ..two }.most_abandoned(300), 0);
        let one = Restarts::default();
        assert!(!one.on() && one.later_starts(300) == 0);
        assert!(poor.on());
        assert_eq!(start_seed(7, 0), 7);
        assert_ne!(start_seed(7, 1), start_seed(7, 2));
    }
}
