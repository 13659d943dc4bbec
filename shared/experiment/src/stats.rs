//! The statistics every report, sweep and benchmark uses, written once: nearest-rank
//! quantiles (so a median is a value that occurred), sliding medians, spreads.

use serde::Serialize;

/// The nearest-rank `q`-quantile of `values` (NaN ignored; ±∞ kept, so "never" can be
/// counted as beyond every value); NaN when nothing is left. The median of an even count
/// is the upper of the two middle values.
pub fn quantile(values: &[f64], q: f64) -> f64 {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| !x.is_nan()).collect();
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q.clamp(0.0, 1.0)).round() as usize]
}

pub fn median(values: &[f64]) -> f64 {
    quantile(values, 0.5)
}

/// [`quantile`] of `f32` values.
pub fn quantile32(values: &[f32], q: f64) -> f32 {
    quantile(&values.iter().map(|&x| x as f64).collect::<Vec<_>>(), q) as f32
}

/// The median of each window of the last `window` values, at every index (a shorter window
/// at the start).
pub fn sliding_median(values: &[f64], window: usize) -> Vec<f64> {
    let w = window.max(1);
    (0..values.len()).map(|k| median(&values[(k + 1).saturating_sub(w)..=k])).collect()
}

/// Quartiles, extremes and mean of a set of values.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Spread {
    pub min: f64,
    pub q1: f64,
    pub median: f64,
    pub q3: f64,
    pub max: f64,
    pub mean: f64,
}

impl Spread {
    pub fn of(values: &[f64]) -> Self {
        let finite: Vec<f64> = values.iter().copied().filter(|x| !x.is_nan()).collect();
        let q = |f| quantile(&finite, f);
        Self {
            min: q(0.0),
            q1: q(0.25),
            median: q(0.5),
            q3: q(0.75),
            max: q(1.0),
            mean: finite.iter().sum::<f64>() / finite.len().max(1) as f64,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_rank_quantiles_and_sliding_medians() {
        assert_eq!(median(&[3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&[4.0, 1.0, 3.0, 2.0]), 3.0, "the upper middle value");
        assert_eq!(median(&[f64::NAN, 1.0, 5.0]), 5.0, "NaN ignored");
        assert!(median(&[]).is_nan());
        assert_eq!(median(&[1.0, f64::INFINITY, f64::INFINITY]), f64::INFINITY);
        assert_eq!(quantile(&[1.0, 2.0, 3.0, 4.0, 5.0], 0.25), 2.0);
        assert_eq!(sliding_median(&[1.0, 9.0, 2.0, 8.0], 3), vec![1.0, 9.0, 2.0, 8.0]);
        let s = Spread::of(&[1.0, 2.0, 3.0, 4.0, 10.0]);
        assert_eq!((s.min, s.q1, s.median, s.q3, s.max, s.mean), (1.0, 2.0, 3.0, 4.0, 10.0, 4.0));
    }
}
