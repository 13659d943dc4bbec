//! The long-term memory of a life of several starts (`[restarts]`, beyond the paper; the
//! authors' later MDB keeps models that stayed good for reuse): each start's memories as they
//! stood at its end, the best real internal state of each start, and the fresh memories the
//! starts to come begin from. At the last phase the memories of the start with the best real
//! episode come back, and the life goes on from them.
//!
//! Generic over what a role remembers (a model evolver's state, the strategy memory): the
//! schedule ([`mdb_experiment::restarts`]) says when to turn, the pairs' internal states which
//! start to go back to — the same in every role, with no message of its own.

use mdb_experiment::{Phase, Restarts, Turn};
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LongTermMemory<T> {
    schedule: Restarts,
    /// +1 when a larger internal state is better, −1 when a smaller one is.
    sign: f32,
    /// The best sign × internal state of each start's real episodes (−∞: none yet).
    best: Vec<f32>,
    /// The memories of the starts that ended, in order (emptied at the last phase).
    kept: Vec<T>,
    /// The start the last phase went on from.
    returned: Option<u64>,
    /// The fresh memories of starts 1.., a pure function of the experiment: not saved, given
    /// again to a restored one ([`LongTermMemory::adopt_fresh`]).
    #[serde(skip, default = "Vec::new")]
    fresh: Vec<T>,
}

impl<T: Clone> LongTermMemory<T> {
    /// A long-term memory for `schedule`, with the fresh memories of every start after the
    /// first (`fresh.len()` = starts − 1), for a task whose better internal state has `sign`.
    pub fn new(schedule: Restarts, sign: f32, fresh: Vec<T>) -> Self {
        debug_assert_eq!(fresh.len() as u64 + 1, schedule.starts);
        Self {
            schedule,
            sign,
            best: vec![f32::NEG_INFINITY; schedule.starts as usize],
            kept: Vec::new(),
            returned: None,
            fresh,
        }
    }

    pub fn schedule(&self) -> Restarts {
        self.schedule
    }

    /// The memories of the starts that ended (none once the last phase began).
    pub fn kept(&self) -> &[T] {
        &self.kept
    }

    /// The start the last phase went on from, once it began.
    pub fn returned(&self) -> Option<u64> {
        self.returned
    }

    /// Takes the fresh memories of `other` (the one built from the experiment) into this one
    /// (restored from a checkpoint, which does not hold them).
    pub fn adopt_fresh(&mut self, other: &mut Self) {
        self.fresh = std::mem::take(&mut other.fresh);
    }

    /// The real internal state of iteration `k`'s episode. Seeing one twice changes nothing
    /// (a restarted role reads the pair log again).
    pub fn observe(&mut self, k: u64, internal_state: f32) {
        if let (Phase::Start { index, .. }, true) = (self.schedule.phase(k), internal_state.is_finite()) {
            if let Some(b) = self.best.get_mut(index as usize) {
                *b = b.max(self.sign * internal_state);
            }
        }
    }

    /// The best real internal state of each start so far (±∞ for a start with none).
    pub fn bests(&self) -> Vec<f32> {
        self.best.iter().map(|b| b * self.sign).collect()
    }

    /// The start with the best real episode (the first of equals).
    pub fn best_start(&self) -> u64 {
        let mut at = 0;
        for (i, b) in self.best.iter().enumerate() {
            if *b > self.best[at] {
                at = i;
            }
        }
        at as u64
    }

    /// Entering iteration `k` with the memories `current`: the memories to go on with when `k`
    /// begins a start (its fresh ones) or the last phase (the best start's, kept at its end);
    /// `current` is kept as its start's. None: no turn at `k`.
    pub fn enter(&mut self, k: u64, current: &T) -> Option<T> {
        match self.schedule.turn_at(k)? {
            Turn::Fresh(index) => {
                self.kept.push(current.clone());
                self.fresh.get(index as usize - 1).cloned()
            }
            Turn::Last => {
                self.kept.push(current.clone());
                let b = self.best_start();
                self.returned = Some(b);
                let back = self.kept.get(b as usize).cloned();
                self.kept.clear();
                back
            }
        }
    }
}

/// A role's restore of a saved long-term memory over the one built from the experiment: the
/// schedules must agree (else `mismatch(saved starts, built starts)`), every kept start must
/// pass `fits`, and the saved one then takes the built one's fresh memories.
pub fn restore<T: Clone, E>(
    saved: &mut Option<Box<LongTermMemory<T>>>,
    built: &mut Option<Box<LongTermMemory<T>>>,
    fits: impl Fn(&T) -> Result<(), E>,
    mismatch: impl FnOnce(u64, u64) -> E,
) -> Result<(), E> {
    let starts = |l: &Option<Box<LongTermMemory<T>>>| l.as_ref().map_or(1, |l| l.schedule.starts);
    if saved.as_ref().map(|l| l.schedule) != built.as_ref().map(|l| l.schedule) {
        return Err(mismatch(starts(saved), starts(built)));
    }
    for kept in saved.iter().flat_map(|l| l.kept()) {
        fits(kept)?;
    }
    if let (Some(saved), Some(built)) = (saved.as_mut(), built.as_mut()) {
        saved.adopt_fresh(built);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Memories that are just a name, three starts of 10, lower internal states better.
    #[test]
    fn goes_back_to_the_start_with_the_best_real_episode() {
        let schedule = Restarts { starts: 3, length: 10 };
        let mut ltm = LongTermMemory::new(schedule, -1.0, vec!["fresh 1", "fresh 2"]);
        let mut now = "start 0";
        for k in 1..=35 {
            if let Some(next) = ltm.enter(k, &now) {
                now = next;
            }
            assert_eq!(
                now,
                match k {
                    1..=10 => "start 0",
                    11..=20 => "fresh 1",
                    21..=30 => "fresh 2",
                    _ => "fresh 1", // the best start, as it was at its end
                },
                "iteration {k}"
            );
            // Start 1 has the lowest internal state (0.2 at iteration 15), the others 0.5;
            // the last phase's episodes do not count.
            let real = if k == 15 {
                0.2
            } else if k > 30 {
                0.0
            } else {
                0.5
            };
            ltm.observe(k, real);
            ltm.observe(k, real);
        }
        assert_eq!((ltm.best_start(), ltm.returned()), (1, Some(1)));
        assert_eq!(ltm.bests(), [0.5, 0.2, 0.5]);
        ltm.observe(3, f32::NAN);
        assert_eq!(ltm.best_start(), 1, "a NaN outcome is no outcome");
    }
}
