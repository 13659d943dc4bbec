//! Measures of a life beyond the paper's: how the robot adapts to a scheduled change of its
//! world, and how many real iterations a mode needs to reach an efficiency.

use mdb_experiment::stats::{median, sliding_median};
use serde::{Deserialize, Serialize};

/// Iterations before an event whose median efficiency is the level to recover.
pub const PRE_WINDOW: usize = 20;
/// Iterations after an event searched for the dip.
pub const DIP_WINDOW: usize = 20;
/// The sliding window whose median must be back at the target: short, so that the measure
/// says when the robot walks well again rather than when a long median catches up.
pub const RECOVERY_WINDOW: usize = 5;
/// The share of the level before the event that counts as recovered.
pub const RECOVERED_SHARE: f64 = 0.8;

/// The efficiency a healed robot must walk at again (its median of [`RECOVERY_WINDOW`]).
pub const HEALED: f64 = 0.9;
/// A surprise is sustained when the median of this many episodes' surprises is high: one odd
/// episode (an exploration) is not a change of the world.
pub const SURPRISE_WINDOW: usize = 3;
/// High: this many times the median surprise of the [`PRE_WINDOW`] episodes before.
pub const SURPRISE_FACTOR: f64 = 4.0;
/// The smallest median surprise a threshold is made from (the internal state's unit: walk, m),
/// so that a robot that predicted perfectly is not alarmed by the last millimetre.
pub const SURPRISE_FLOOR: f64 = 0.005;
/// The intact episodes before an event on which the detector is also run, to count its false
/// alarms.
pub const ALARM_WINDOW: usize = 100;

/// How the robot fared across one event.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Adaptation {
    pub at: u64,
    pub event: String,
    /// Median efficiency of the [`PRE_WINDOW`] iterations before the event.
    pub before: f64,
    /// Lowest efficiency within [`DIP_WINDOW`] iterations from the event.
    pub dip: f64,
    /// Best efficiency the changed robot can reach, when measured (CMA-ES offline).
    pub optimum: Option<f64>,
    /// [`RECOVERED_SHARE`] of the lower of `before` and `optimum`.
    pub target: f64,
    /// Iterations from the event (which is iteration 1 of the count) until the median of the
    /// last [`RECOVERY_WINDOW`] is at the target, before any healing; `None` if it never is.
    pub recovered_after: Option<u64>,
    /// Episodes from the event until the robot's own surprise was sustained ([`noticed`]).
    #[serde(default)]
    pub noticed_after: Option<u64>,
    /// Of the [`ALARM_WINDOW`] episodes before the event, those at which the same detector
    /// started to fire (each measured against the [`PRE_WINDOW`] before it).
    #[serde(default)]
    pub false_alarms: u64,
    /// When the change is undone (`until`): how the robot fared across the healing.
    #[serde(default)]
    pub healing: Option<Healing>,
}

/// How the robot fared when its damage healed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Healing {
    /// The first iteration of the healed body.
    pub at: u64,
    /// Median efficiency of the [`RECOVERY_WINDOW`] iterations before the healing.
    pub before: f64,
    /// Episodes from the healing until the median of the last [`RECOVERY_WINDOW`] is at
    /// [`HEALED`]; `None` if it never is.
    pub healed_after: Option<u64>,
    pub noticed_after: Option<u64>,
}

/// A life's per-episode efficiency and surprise (|real − predicted internal state|), both
/// indexed from iteration 1.
#[derive(Debug, Clone, Copy)]
pub struct Life<'a> {
    pub efficiency: &'a [f64],
    pub surprise: &'a [f64],
}

/// The first `j` (1-based) from which the median of the last `window` of `v` is at `target`.
fn back_at(v: &[f64], target: f64, window: usize) -> Option<u64> {
    (window..=v.len()).find(|&j| median(&v[j - window..j]) >= target).map(|j| j as u64)
}

/// Whether the robot's surprise at episode index `i` (0-based) is sustained: the median of
/// the [`SURPRISE_WINDOW`] ending there is [`SURPRISE_FACTOR`] times the median of the
/// [`PRE_WINDOW`] before index `from` (the last quiet stretch it knows).
fn surprised(surprise: &[f64], from: usize, i: usize) -> bool {
    let quiet = &surprise[from.saturating_sub(PRE_WINDOW)..from];
    if quiet.is_empty() || i + 1 < SURPRISE_WINDOW {
        return false;
    }
    let threshold = SURPRISE_FACTOR * median(quiet).max(SURPRISE_FLOOR);
    median(&surprise[i + 1 - SURPRISE_WINDOW..=i]) > threshold
}

/// Episodes from a change at index `a` (0-based; the change's episode counts 1) until the
/// robot's surprise is sustained, searched within [`DIP_WINDOW`] episodes and before `end`.
pub fn noticed(surprise: &[f64], a: usize, end: usize) -> Option<u64> {
    (a..end.min(a + DIP_WINDOW).min(surprise.len())).find(|&i| surprised(surprise, a, i)).map(|i| (i - a + 1) as u64)
}

/// The adaptation to an event (`at`, its `until`) of a life; `None` when there is no
/// iteration before or after it.
pub fn adaptation(life: Life, at: u64, until: Option<u64>, event: &str, optimum: Option<f64>) -> Option<Adaptation> {
    let eff = life.efficiency;
    let a = (at as usize).checked_sub(1)?;
    if a == 0 || a >= eff.len() {
        return None;
    }
    let end = until.map_or(eff.len(), |u| (u as usize - 1).min(eff.len()));
    let before = median(&eff[a.saturating_sub(PRE_WINDOW)..a]);
    let after = &eff[a..end];
    let dip = after.iter().take(DIP_WINDOW).copied().fold(f64::INFINITY, f64::min);
    let target = RECOVERED_SHARE * optimum.map_or(before, |o| before.min(o));
    let s = life.surprise;
    // An alarm is counted where it starts: a sustained surprise fires on consecutive episodes.
    let alarms: Vec<bool> = (a.saturating_sub(ALARM_WINDOW)..a).map(|i| surprised(s, i, i)).collect();
    let false_alarms = alarms.iter().enumerate().filter(|&(j, &f)| f && (j == 0 || !alarms[j - 1])).count() as u64;
    let healing = (end < eff.len()).then(|| Healing {
        at: end as u64 + 1,
        before: median(&eff[end.saturating_sub(RECOVERY_WINDOW).max(a)..end]),
        healed_after: back_at(&eff[end..], HEALED, RECOVERY_WINDOW),
        noticed_after: noticed(s, end, eff.len()),
    });
    Some(Adaptation {
        at,
        event: event.to_string(),
        before,
        dip,
        optimum,
        target,
        recovered_after: back_at(after, target, RECOVERY_WINDOW),
        noticed_after: noticed(s, a, end),
        false_alarms,
        healing,
    })
}

/// The first iteration (1-based) after which the median of every window of `window`
/// efficiencies is ≥ `threshold` (the walk's "settled"); `None` if the last window is below.
pub fn settled_at(eff: &[f64], threshold: f64, window: usize) -> Option<u64> {
    if eff.len() < window || window == 0 {
        return None;
    }
    let medians = &sliding_median(eff, window)[window - 1..];
    let good = medians.iter().rev().take_while(|m| **m >= threshold).count();
    (good > 0).then(|| (medians.len() - good) as u64 + 1)
}

/// How a life ends against a threshold, judged by its medians of `window` (as [`settled_at`]
/// judges): a sweep counts its unsettled lives by this, to tell a top that was held and lost
/// from a plateau below it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Ending {
    /// Every median from some iteration to the end is at the threshold.
    Settled,
    /// A median was at the threshold once, and the life ends below it.
    Lost,
    /// Some episode reached the threshold; no median did.
    Touched,
    /// No episode reached it.
    Never,
}

/// The [`Ending`] of a life with per-iteration efficiencies `eff`.
pub fn ending(eff: &[f64], threshold: f64, window: usize) -> Ending {
    if settled_at(eff, threshold, window).is_some() {
        Ending::Settled
    } else if window > 0
        && eff.len() >= window
        && sliding_median(eff, window)[window - 1..].iter().any(|m| *m >= threshold)
    {
        Ending::Lost
    } else if first_reaching(eff, threshold).is_some() {
        Ending::Touched
    } else {
        Ending::Never
    }
}

/// The mean efficiency of the first `k` episodes (what the robot walked), if it lived so many.
pub fn mean_of_first(eff: &[f64], k: usize) -> Option<f64> {
    (k > 0 && eff.len() >= k).then(|| eff[..k].iter().sum::<f64>() / k as f64)
}

/// The first iteration (1-based) whose episode reaches `threshold`: what a mode needs to find
/// a strategy that good at all, counted in real iterations.
pub fn first_reaching(eff: &[f64], threshold: f64) -> Option<u64> {
    eff.iter().position(|e| *e >= threshold).map(|i| i as u64 + 1)
}

/// The best efficiency met so far at each iteration.
pub fn best_so_far(eff: &[f64]) -> Vec<f64> {
    let mut best = f64::NEG_INFINITY;
    eff.iter()
        .map(|e| {
            if e.is_finite() {
                best = best.max(*e);
            }
            best
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A life of `eff` whose surprise is 0.01 everywhere.
    fn calm(eff: &[f64]) -> Vec<f64> {
        vec![0.01; eff.len()]
    }

    #[test]
    fn a_dip_and_a_recovery_are_measured_from_the_event() {
        // 0.95 before the event at iteration 31, 0.2 for 6 iterations, then 0.85.
        let mut eff = vec![0.95; 30];
        eff.extend([0.2; 6]);
        eff.extend([0.85; 30]);
        let s = calm(&eff);
        let life = Life { efficiency: &eff, surprise: &s };
        let a = adaptation(life, 31, None, "lock-leg L2", None).unwrap();
        assert_eq!((a.before, a.dip), (0.95, 0.2));
        assert!((a.target - 0.76).abs() < 1e-9);
        // Iterations 7, 8, 9 (from the event) are good: the median of 5 is good at 9.
        assert_eq!(a.recovered_after, Some(9));
        assert_eq!(
            (a.noticed_after, a.false_alarms, a.healing.clone()),
            (None, 0, None),
            "a calm robot noticed nothing"
        );
        // A damaged optimum below the level before lowers the target.
        let b = [vec![0.95; 30], vec![0.5; 30]].concat();
        let b = adaptation(Life { efficiency: &b, surprise: &calm(&b) }, 31, None, "x", Some(0.6)).unwrap();
        assert!((b.target - 0.48).abs() < 1e-9 && b.recovered_after == Some(5));
        let never = [vec![0.95; 30], vec![0.1; 30]].concat();
        let never = adaptation(Life { efficiency: &never, surprise: &calm(&never) }, 31, None, "x", None).unwrap();
        assert_eq!(never.recovered_after, None);
        assert!(adaptation(life, 1, None, "x", None).is_none() && adaptation(life, 500, None, "x", None).is_none());
    }

    #[test]
    fn the_robots_surprise_says_when_it_noticed_and_the_healing_is_measured_apart() {
        // Intact to 30, damaged 31..=50 (recovering at 41), healed from 51 (walking at 53).
        let eff = [vec![0.95; 30], vec![0.3; 10], vec![0.85; 10], vec![0.5; 2], vec![0.95; 20]].concat();
        let mut s = calm(&eff);
        s[12] = 0.5; // one odd episode (an exploration) of the intact robot
        s[30..35].fill(0.3); // the damaged body surprises from its first episode, then is learnt
        s[51..54].fill(0.2); // the healed one from its second
        let a = adaptation(Life { efficiency: &eff, surprise: &s }, 31, Some(51), "lock-leg L2", None).unwrap();
        assert_eq!(a.noticed_after, Some(2), "two surprising episodes of three");
        assert_eq!(a.false_alarms, 0, "one odd episode is no alarm");
        assert_eq!(a.recovered_after, Some(13), "recovered before the healing, from its own episodes");
        let h = a.healing.unwrap();
        assert_eq!((h.at, h.before, h.healed_after, h.noticed_after), (51, 0.85, Some(5), Some(3)));
        // Two odd episodes in a row are an alarm, counted once.
        s[12..14].fill(0.5);
        let a = adaptation(Life { efficiency: &eff, surprise: &s }, 31, Some(51), "x", None).unwrap();
        assert_eq!(a.false_alarms, 1);
        // A damage that heals before the robot recovers never recovered.
        let a = adaptation(Life { efficiency: &eff, surprise: &s }, 31, Some(41), "x", None).unwrap();
        assert_eq!(a.recovered_after, None);
    }

    #[test]
    fn settled_is_the_start_of_the_last_good_stretch() {
        let mut e = vec![0.2; 30];
        e.extend(vec![0.95; 40]);
        assert_eq!(settled_at(&e, 0.9, 20), Some(21));
        e.push(0.1);
        assert_eq!(settled_at(&e, 0.9, 20), Some(21), "one bad iteration does not move the median");
        assert_eq!(settled_at(&[0.1; 50], 0.9, 20), None);
        assert_eq!(settled_at(&[0.95; 20], 0.9, 20), Some(1));
        assert_eq!(ending(&e, 0.9, 20), Ending::Settled);
        let lost = [vec![0.95; 30], vec![0.8; 30]].concat();
        assert_eq!((settled_at(&lost, 0.9, 20), ending(&lost, 0.9, 20)), (None, Ending::Lost));
        let touched = [vec![0.8; 30], vec![0.95; 5], vec![0.8; 30]].concat();
        assert_eq!(ending(&touched, 0.9, 20), Ending::Touched, "five good episodes are no median of 20");
        assert_eq!(ending(&[0.85; 50], 0.9, 20), Ending::Never);
    }

    #[test]
    fn first_reaching_and_best_so_far() {
        let eff = [0.1, 0.5, f64::NAN, 0.3, 0.92, 0.4];
        assert_eq!(first_reaching(&eff, 0.9), Some(5));
        assert_eq!(first_reaching(&eff, 0.95), None);
        assert_eq!(best_so_far(&eff), vec![0.1, 0.5, 0.5, 0.5, 0.92, 0.92]);
    }
}
