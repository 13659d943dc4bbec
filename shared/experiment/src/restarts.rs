//! Restarts with a long-term memory (beyond the paper; issue 13): a life of several starts,
//! each from fresh memories drawn from the seed (the short-term memory, the model memories and
//! the strategy memory), then a last phase in which the start whose best real episode was best
//! goes on, from its memories as they stood at its end and counting its own iterations on (its
//! warm-up goes on where it stopped). Only the robot's memories restart: the world (the robot's
//! pose, the environment's random stream) goes on.
//!
//! Why: a life's first strategies draw the basin its warm-up then explores (README, "Two starts
//! instead of one long life"); a second draw is a second chance, and the robot can tell the
//! better draw by its own best internal state.
//!
//! Every role turns at the same iteration, on its own, from the pairs it sees: what it does at
//! a turn is a pure function of the schedule and the pairs, so no message is added.

use serde::{Deserialize, Serialize};

/// `[restarts]` of an experiment file. One start (the default) is one life, the paper's.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Restarts {
    /// How many starts.
    pub starts: u64,
    /// Iterations of each start; the iterations after the last start are the last phase.
    pub length: u64,
}

impl Default for Restarts {
    fn default() -> Self {
        Self { starts: 1, length: 0 }
    }
}

/// Where an iteration is in a life of several starts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// Iteration `local` (from 1) of start `index` (from 0).
    Start { index: u64, local: u64 },
    /// After the last start: the best one going on, at its own iteration `local` (its
    /// length + the iterations of the last phase so far).
    Last { local: u64 },
}

/// What the memories do on entering an iteration.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Turn {
    /// Start `index` (≥ 1) begins from fresh memories.
    Fresh(u64),
    /// The last phase begins from the best start's memories.
    Last,
}

impl Restarts {
    /// More than one start.
    pub fn on(&self) -> bool {
        self.starts > 1
    }

    /// Where iteration `k` (from 1) is. With one start, every iteration is in it.
    pub fn phase(&self, k: u64) -> Phase {
        if !self.on() {
            return Phase::Start { index: 0, local: k };
        }
        let index = k.saturating_sub(1) / self.length.max(1);
        if index < self.starts {
            Phase::Start { index, local: k - index * self.length }
        } else {
            Phase::Last { local: k - (self.starts - 1) * self.length }
        }
    }

    /// The turn on entering iteration `k`, if `k` begins a start after the first or the last
    /// phase.
    pub fn turn_at(&self, k: u64) -> Option<Turn> {
        if !self.on() || k <= 1 || !(k - 1).is_multiple_of(self.length.max(1)) {
            return None;
        }
        match self.phase(k) {
            Phase::Start { index, .. } => Some(Turn::Fresh(index)),
            Phase::Last { .. } => (k - 1 == self.starts * self.length).then_some(Turn::Last),
        }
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
    fn a_schedule_of_two_starts_of_100_in_300_iterations() {
        let r = Restarts { starts: 2, length: 100 };
        assert_eq!(r.phase(1), Phase::Start { index: 0, local: 1 });
        assert_eq!(r.phase(100), Phase::Start { index: 0, local: 100 });
        assert_eq!(r.phase(101), Phase::Start { index: 1, local: 1 });
        assert_eq!(r.phase(200), Phase::Start { index: 1, local: 100 });
        assert_eq!(r.phase(201), Phase::Last { local: 101 });
        assert_eq!(r.phase(300), Phase::Last { local: 200 });
        let turns: Vec<(u64, Turn)> = (1..=300).filter_map(|k| Some((k, r.turn_at(k)?))).collect();
        assert_eq!(turns, [(101, Turn::Fresh(1)), (201, Turn::Last)]);
        let one = Restarts::default();
        assert!(!one.on() && (1..=300).all(|k| one.turn_at(k).is_none()));
        assert_eq!(one.phase(250), Phase::Start { index: 0, local: 250 });
        assert_eq!(start_seed(7, 0), 7);
        assert_ne!(start_seed(7, 1), start_seed(7, 2));
    }
}
