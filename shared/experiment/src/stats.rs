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

/// The 95 % Wilson score interval of a rate seen `k` times in `n` draws, as fractions: what
/// "15 of 20 lives settled" says about the rate a 21st life would settle at. (0, 1) for no
/// draws.
pub fn wilson(k: usize, n: usize) -> (f64, f64) {
    if n == 0 {
        return (0.0, 1.0);
    }
    const Z: f64 = 1.959_963_984_540_054;
    let (m, p) = (n as f64, k.min(n) as f64 / n as f64);
    let scale = 1.0 + Z * Z / m;
    let centre = (p + Z * Z / (2.0 * m)) / scale;
    let half = Z * (p * (1.0 - p) / m + Z * Z / (4.0 * m * m)).sqrt() / scale;
    // At the ends the bound is the end itself (the formula leaves a rounding error there).
    let low = if k == 0 { 0.0 } else { (centre - half).max(0.0) };
    let high = if k >= n { 1.0 } else { (centre + half).min(1.0) };
    (low, high)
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

    #[test]
    fn wilson_intervals() {
        let near = |(a, b): (f64, f64), (x, y): (f64, f64)| (a - x).abs() < 5e-4 && (b - y).abs() < 5e-4;
        // 15 of 20: 0.531–0.888 (Wilson 1927; e.g. R's prop.test without continuity correction).
        assert!(near(wilson(15, 20), (0.5313, 0.8881)), "{:?}", wilson(15, 20));
        assert!(near(wilson(0, 10), (0.0, 0.2775)), "{:?}", wilson(0, 10));
        assert!(near(wilson(10, 10), (0.7225, 1.0)), "{:?}", wilson(10, 10));
        assert_eq!(wilson(0, 0), (0.0, 1.0));
        assert_eq!((wilson(0, 3).0, wilson(3, 3).1), (0.0, 1.0), "exactly the ends, not a rounding off them");
        let (lo, hi) = wilson(75, 100);
        assert!(lo > 0.65 && hi < 0.83 && lo < 0.75 && hi > 0.75, "more draws, a narrower interval around the rate");
    }
}
