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

/// How the robot fared across one event.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Adaptation {
    pub at: u64,
    pub event: String,
    /// Median efficiency of the [`PRE_WINDOW`] iterations before the event.
    pub before: f64,
    /// Lowest efficiency within [`DIP_WINDOW`] iterations from the event.
    pub dip: f64,
    /// Best efficiency the changed robot can reach, when measured (the landscape).
    pub optimum: Option<f64>,
    /// [`RECOVERED_SHARE`] of the lower of `before` and `optimum`.
    pub target: f64,
    /// Iterations from the event (which is iteration 1 of the count) until the median of the
    /// last [`RECOVERY_WINDOW`] is at the target; `None` if it never is.
    pub recovered_after: Option<u64>,
}

/// The adaptation to an event at iteration `at` of a life with per-iteration efficiencies
/// `eff` (`eff[0]` is iteration 1); `None` when there is no iteration before or after it.
pub fn adaptation(eff: &[f64], at: u64, event: &str, optimum: Option<f64>) -> Option<Adaptation> {
    let a = (at as usize).checked_sub(1)?;
    if a == 0 || a >= eff.len() {
        return None;
    }
    let before = median(&eff[a.saturating_sub(PRE_WINDOW)..a]);
    let after = &eff[a..];
    let dip = after.iter().take(DIP_WINDOW).copied().fold(f64::INFINITY, f64::min);
    let target = RECOVERED_SHARE * optimum.map_or(before, |o| before.min(o));
    let recovered_after =
        (RECOVERY_WINDOW..=after.len()).find(|&j| median(&after[j - RECOVERY_WINDOW..j]) >= target).map(|j| j as u64);
    Some(Adaptation { at, event: event.to_string(), before, dip, optimum, target, recovered_after })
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

/// The first iteration (1-based) whose episode reaches `threshold`: what a mode needs to find
/// a strategy that good at all, counted in real iterations.
/// The mean efficiency of the first `k` episodes (what the robot walked), if it lived so many.
pub fn mean_of_first(eff: &[f64], k: usize) -> Option<f64> {
    (k > 0 && eff.len() >= k).then(|| eff[..k].iter().sum::<f64>() / k as f64)
}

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

    #[test]
    fn a_dip_and_a_recovery_are_measured_from_the_event() {
        // 0.95 before the event at iteration 31, 0.2 for 6 iterations, then 0.85.
        let mut eff = vec![0.95; 30];
        eff.extend([0.2; 6]);
        eff.extend([0.85; 30]);
        let a = adaptation(&eff, 31, "lock-leg L2", None).unwrap();
        assert_eq!((a.before, a.dip), (0.95, 0.2));
        assert!((a.target - 0.76).abs() < 1e-9);
        // Iterations 7, 8, 9 (from the event) are good: the median of 5 is good at 9.
        assert_eq!(a.recovered_after, Some(9));
        // A damaged optimum below the level before lowers the target.
        let b = adaptation(&[vec![0.95; 30], vec![0.5; 30]].concat(), 31, "x", Some(0.6)).unwrap();
        assert!((b.target - 0.48).abs() < 1e-9 && b.recovered_after == Some(5));
        let never = adaptation(&[vec![0.95; 30], vec![0.1; 30]].concat(), 31, "x", None).unwrap();
        assert_eq!(never.recovered_after, None);
        assert!(adaptation(&eff, 1, "x", None).is_none() && adaptation(&eff, 500, "x", None).is_none());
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
