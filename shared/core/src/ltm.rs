//! The long-term memory of a life of several starts (`[restarts]`, beyond the paper; the
//! authors' later MDB keeps models that stayed good for reuse): the memories of each start
//! that ran its full length as they stood at its end, the best real internal state of each
//! start, where each start began, and the fresh memories the starts to come begin from. A
//! start that has found nothing better than `poor` by its `check`-th iteration is given up for
//! a fresh one. At the last phase the memories of the full start with the best real episode
//! come back, and the life goes on from them.
//!
//! Generic over what a role remembers (a model evolver's state, the strategy memory): the
//! schedule ([`mdb_experiment::restarts`]) and the pairs' internal states say when to turn and
//! which start to go back to — the same in every role, with no message of its own.

use mdb_experiment::{Config, Phase, Restarts};
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LongTermMemory<T> {
    schedule: Restarts,
    /// The life's iterations: whether an abandoned start leaves room for the rest.
    iterations: u64,
    /// +1 when a larger internal state is better, −1 when a smaller one is.
    sign: f32,
    /// The first iteration of each start begun, in order (abandoned ones too).
    firsts: Vec<u64>,
    /// The best sign × internal state of each start begun (−∞: none yet).
    best: Vec<f32>,
    /// The starts given up early (`[restarts] check`), by index.
    abandoned: Vec<u64>,
    /// The starts that ran their full length, with their memories as they stood at its end
    /// (emptied at the last phase).
    kept: Vec<(u64, T)>,
    /// The first iteration of the last phase, once it began.
    last_first: Option<u64>,
    /// The start the last phase went on from.
    returned: Option<u64>,
    /// The fresh memories of starts 1.., a pure function of the experiment: not saved, given
    /// again to a restored one ([`LongTermMemory::adopt_fresh`]).
    #[serde(skip, default = "Vec::new")]
    fresh: Vec<T>,
}

impl<T: Clone> LongTermMemory<T> {
    /// A long-term memory for `schedule` in a life of `iterations`, with the fresh memories of
    /// every start after the first it may begin (`fresh.len()` =
    /// [`Restarts::later_starts`]), for a task whose better internal state has `sign`.
    pub fn new(schedule: Restarts, iterations: u64, sign: f32, fresh: Vec<T>) -> Self {
        debug_assert_eq!(fresh.len() as u64, schedule.later_starts(iterations));
        Self {
            schedule,
            iterations,
            sign,
            firsts: vec![1],
            best: vec![f32::NEG_INFINITY],
            abandoned: Vec::new(),
            kept: Vec::new(),
            last_first: None,
            returned: None,
            fresh,
        }
    }

    /// The long-term memory a life of `cfg` needs, None when `cfg.restarts` is off: the fresh
    /// memories of every later start it may begin are `fresh(cfg.for_start(j))` (the same
    /// experiment, start `j`'s seed), and the better internal state is the task's.
    pub fn of_experiment<E>(
        cfg: &Config,
        mut fresh: impl FnMut(&Config) -> Result<T, E>,
    ) -> Result<Option<Box<Self>>, E> {
        if !cfg.restarts.on() {
            return Ok(None);
        }
        let later = (1..=cfg.restarts.later_starts(cfg.iterations)).map(|j| fresh(&cfg.for_start(j)));
        let later = later.collect::<Result<Vec<_>, E>>()?;
        let sign = cfg.task.objective().sign();
        Ok(Some(Box::new(Self::new(cfg.restarts, cfg.iterations, sign, later))))
    }

    pub fn schedule(&self) -> Restarts {
        self.schedule
    }

    /// The memories of the starts that ran their full length (none once the last phase began).
    pub fn kept(&self) -> impl Iterator<Item = &T> {
        self.kept.iter().map(|(_, t)| t)
    }

    /// The start the last phase went on from, once it began.
    pub fn returned(&self) -> Option<u64> {
        self.returned
    }

    /// The starts abandoned so far.
    pub fn abandoned(&self) -> &[u64] {
        &self.abandoned
    }

    /// Takes the fresh memories of `other` (the one built from the experiment) into this one
    /// (restored from a checkpoint, which does not hold them), and its life's length.
    pub fn adopt_fresh(&mut self, other: &mut Self) {
        self.fresh = std::mem::take(&mut other.fresh);
        self.iterations = other.iterations;
    }

    /// Where iteration `k` is, for a `k` up to the one entered last ([`Self::enter`]).
    pub fn phase(&self, k: u64) -> Phase {
        if let Some(first) = self.last_first.filter(|f| k >= *f) {
            return Phase::Last { local: k - first + 1 + self.schedule.length };
        }
        let index = self.firsts.iter().rposition(|f| *f <= k).unwrap_or(0);
        Phase::Start { index: index as u64, local: k + 1 - self.firsts[index] }
    }

    /// The real internal state of iteration `k`'s episode. Seeing one twice changes nothing
    /// (a restarted role reads the pair log again).
    pub fn observe(&mut self, k: u64, internal_state: f32) {
        if let (Phase::Start { index, .. }, true) = (self.phase(k), internal_state.is_finite()) {
            if let Some(b) = self.best.get_mut(index as usize) {
                *b = b.max(self.sign * internal_state);
            }
        }
    }

    /// The best real internal state of each start begun so far (±∞ for a start with none).
    pub fn bests(&self) -> Vec<f32> {
        self.best.iter().map(|b| b * self.sign).collect()
    }

    /// The start that ran its full length with the best real episode (the first of equals).
    fn best_start(&self) -> Option<u64> {
        let mut at: Option<u64> = None;
        for (i, _) in &self.kept {
            if at.is_none_or(|a| self.best[*i as usize] > self.best[a as usize]) {
                at = Some(*i);
            }
        }
        at
    }

    /// Entering iteration `k` (each `k` once, in order) with the memories `current`: the
    /// memories to go on with when `k` begins a start (fresh ones) or the last phase (the best
    /// start's, kept at its end). A start that ran its full length keeps `current`; an
    /// abandoned one leaves nothing. None: no turn at `k`.
    pub fn enter(&mut self, k: u64, current: &T) -> Option<T> {
        if !self.schedule.on() || self.last_first.is_some() {
            return None;
        }
        let index = self.firsts.len().checked_sub(1)?;
        // A `k` before the current start's first (entered again after a restore): no turn.
        let done = k.checked_sub(self.firsts[index])?;
        let r = self.schedule;
        let to_come = r.starts.saturating_sub(self.kept.len() as u64);
        let poor = r.poor.is_some_and(|p| self.best[index] <= self.sign * p);
        if r.check > 0 && done == r.check && poor && k - 1 + to_come * r.length < self.iterations {
            self.abandoned.push(index as u64);
            return self.begin(k);
        }
        if done != r.length {
            return None;
        }
        self.kept.push((index as u64, current.clone()));
        if to_come > 1 {
            return self.begin(k);
        }
        let b = self.best_start()?;
        self.returned = Some(b);
        self.last_first = Some(k);
        let back = self.kept.iter().find(|(i, _)| *i == b).map(|(_, t)| t.clone());
        self.kept.clear();
        back
    }

    /// A fresh start begins at `k`.
    fn begin(&mut self, k: u64) -> Option<T> {
        self.firsts.push(k);
        self.best.push(f32::NEG_INFINITY);
        self.fresh.get(self.firsts.len() - 2).cloned()
    }
}

/// A role's restore of a saved long-term memory over the one built from the experiment: the
/// schedules must agree, the saved one must hold together ([`LongTermMemory::inconsistency`]),
/// every kept start must pass `fits`, and the saved one then takes the built one's fresh
/// memories. `bad` turns what is wrong into the role's error.
pub fn restore<T: Clone, E>(
    saved: &mut Option<Box<LongTermMemory<T>>>,
    built: &mut Option<Box<LongTermMemory<T>>>,
    fits: impl Fn(&T) -> Result<(), E>,
    bad: impl FnOnce(String) -> E,
) -> Result<(), E> {
    let starts = |l: &Option<Box<LongTermMemory<T>>>| l.as_ref().map_or(1, |l| l.schedule.starts);
    if saved.as_ref().map(|l| l.schedule) != built.as_ref().map(|l| l.schedule) {
        return Err(bad(format!("of a life of {} starts, this one has {} (restarts)", starts(saved), starts(built))));
    }
    if let Some(why) = saved.as_ref().and_then(|l| l.inconsistency()) {
        return Err(bad(format!("its long-term memory does not hold together: {why}")));
    }
    for kept in saved.iter().flat_map(|l| l.kept()) {
        fits(kept)?;
    }
    if let (Some(saved), Some(built)) = (saved.as_mut(), built.as_mut()) {
        saved.adopt_fresh(built);
    }
    Ok(())
}

impl<T> LongTermMemory<T> {
    /// What makes a saved memory impossible, if anything: starts that do not begin at 1 and
    /// go up, a best per start begun, kept and abandoned starts among those begun (never
    /// both, and no more kept than `starts`), a last phase after the last start's first
    /// iteration.
    pub fn inconsistency(&self) -> Option<String> {
        let n = self.firsts.len();
        if self.firsts.first() != Some(&1) || self.firsts.windows(2).any(|w| w[0] >= w[1]) {
            return Some(format!("the starts' first iterations {:?}", self.firsts));
        }
        if self.best.len() != n {
            return Some(format!("{} bests for {n} starts begun", self.best.len()));
        }
        let kept: Vec<u64> = self.kept.iter().map(|(i, _)| *i).collect();
        if let Some(i) = kept.iter().chain(&self.abandoned).find(|i| **i as usize >= n) {
            return Some(format!("start {i} of {n} begun"));
        }
        if kept.len() as u64 > self.schedule.starts {
            return Some(format!("{} full starts kept of {}", kept.len(), self.schedule.starts));
        }
        if let Some(i) = kept.iter().find(|i| self.abandoned.contains(i)) {
            return Some(format!("start {i} both kept and given up"));
        }
        if self.last_first.is_some_and(|f| f <= self.firsts[n - 1]) {
            return Some(format!("a last phase from {:?} before start {}'s first", self.last_first, n - 1));
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Memories that are just a name, three starts of 10, lower internal states better.
    #[test]
    fn goes_back_to_the_start_with_the_best_real_episode() {
        let schedule = Restarts { starts: 3, length: 10, check: 0, poor: None };
        let mut ltm = LongTermMemory::new(schedule, 35, -1.0, vec!["fresh 1", "fresh 2"]);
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
        assert_eq!((ltm.best_start(), ltm.returned()), (None, Some(1)), "the kept starts are out at the last phase");
        assert_eq!(ltm.bests(), [0.5, 0.2, 0.5]);
        assert_eq!(
            [ltm.phase(10), ltm.phase(11), ltm.phase(31), ltm.phase(35)],
            [
                Phase::Start { index: 0, local: 10 },
                Phase::Start { index: 1, local: 1 },
                Phase::Last { local: 11 },
                Phase::Last { local: 15 }
            ]
        );
        ltm.observe(3, f32::NAN);
        assert_eq!(ltm.bests()[0], 0.5, "a NaN outcome is no outcome");
    }

    /// One full start of 10 in a life of 40, abandoning at 4 a start that has not beaten 0.3:
    /// room for (40 − 1 − 10) / 4 = 7 abandoned starts.
    #[test]
    fn a_start_that_finds_nothing_by_its_check_gives_way_to_a_fresh_one() {
        let schedule = Restarts { starts: 1, length: 10, check: 4, poor: Some(0.3) };
        let fresh: Vec<String> = (1..=7).map(|j| format!("fresh {j}")).collect();
        let mut ltm = LongTermMemory::new(schedule, 40, -1.0, fresh);
        let mut now = "start 0".to_string();
        let mut starts_at = Vec::new();
        for k in 1..=40 {
            if let Some(next) = ltm.enter(k, &now) {
                starts_at.push((k, next.clone()));
                now = next;
            }
            // Starts 0 and 1 find 0.3 at best (no better than poor), start 2 finds 0.25 at its
            // 4th iteration (k = 12) and is kept to the end.
            let real = if k == 12 { 0.25 } else { 0.3 };
            ltm.observe(k, real);
        }
        let named: Vec<(u64, String)> =
            [(5, "fresh 1"), (9, "fresh 2"), (19, "fresh 2")].iter().map(|(k, s)| (*k, s.to_string())).collect();
        assert_eq!(starts_at, named, "abandoned at 5 and 9; start 2 goes on from 19 as itself");
        assert_eq!((ltm.abandoned(), ltm.returned()), (&[0, 1][..], Some(2)));
        assert_eq!(ltm.bests(), [0.3, 0.3, 0.25]);
        assert_eq!(ltm.phase(40), Phase::Last { local: 32 });
        assert_eq!(ltm.phase(12), Phase::Start { index: 2, local: 4 });

        // With every start poor, the abandoning stops where the full start would no longer fit.
        let fresh: Vec<String> = (1..=7).map(|j| format!("fresh {j}")).collect();
        let mut ltm = LongTermMemory::new(schedule, 40, -1.0, fresh);
        let mut now = "start 0".to_string();
        for k in 1..=40 {
            if let Some(next) = ltm.enter(k, &now) {
                now = next;
            }
            ltm.observe(k, 0.5);
        }
        assert_eq!(ltm.abandoned(), [0, 1, 2, 3, 4, 5, 6], "7 × 4 + 10 = 38 of the 39 before the last iteration");
        assert_eq!((ltm.returned(), now.as_str()), (Some(7), "fresh 7"));
    }

    #[test]
    fn a_saved_memory_that_does_not_hold_together_is_refused_naming_why() {
        let schedule = Restarts { starts: 1, length: 10, check: 4, poor: Some(0.3) };
        let fresh = || (1..=7).map(|j| format!("fresh {j}")).collect::<Vec<_>>();
        let mut good = LongTermMemory::new(schedule, 40, -1.0, fresh());
        for k in 1..=12 {
            let _ = good.enter(k, &"now".to_string());
            good.observe(k, 0.5);
        }
        assert_eq!(good.inconsistency(), None);
        let refused = |m: LongTermMemory<String>| {
            let mut built = Some(Box::new(LongTermMemory::new(schedule, 40, -1.0, fresh())));
            restore(&mut Some(Box::new(m)), &mut built, |_| Ok(()), |why| why).unwrap_err()
        };
        let mut m = good.clone();
        m.firsts = vec![1, 9, 5];
        assert!(refused(m).contains("first iterations [1, 9, 5]"));
        let mut m = good.clone();
        m.best.pop();
        assert!(refused(m).contains("2 bests for 3 starts begun"));
        let mut m = good.clone();
        m.abandoned.push(7);
        assert!(refused(m).contains("start 7 of 3 begun"));
        let mut m = good.clone();
        m.kept = vec![(2, "a".into()), (2, "b".into())];
        assert!(refused(m).contains("2 full starts kept of 1"));
        let mut m = good.clone();
        m.kept = vec![(1, "a".into())];
        assert!(refused(m).contains("start 1 both kept and given up"));
        let mut m = good.clone();
        m.firsts.clear();
        assert!(refused(m).contains("first iterations []"));
        let other = Restarts { check: 5, ..schedule };
        let mut built = Some(Box::new(LongTermMemory::new(other, 40, -1.0, vec![String::new(); 5])));
        let e = restore(&mut Some(Box::new(good.clone())), &mut built, |_| Ok(()), |why| why).unwrap_err();
        assert!(e.contains("this one has 1 (restarts)"), "{e}");
        let mut built = Some(Box::new(LongTermMemory::new(schedule, 40, -1.0, fresh())));
        let mut saved = Some(Box::new(good));
        assert!(restore(&mut saved, &mut built, |_| Ok::<(), String>(()), |why| why).is_ok());
    }
}
