//! The efficiency of a gait (Sec. 4.2): "the normalized distance in the direction of the
//! objective covered by the robot in a fixed simulation time, weighted by the distance that its
//! trajectory is separated from a straight line". Reporting only: no part of the mechanism
//! ever reads it.
//!
//! With start p₀, cone c, unit direction u = (c − p₀)/|c − p₀|, trajectory p(t), t ∈ [0, T],
//! and a normalising distance D (walk: the cone's distance, 1 m; turn: what one bout can
//! cover, at most the distance to the cone):
//!
//! ```text
//! along   = (p(T) − p₀) · u                      progress toward the cone
//! lateral = max_t |(p(t) − p₀) × u|              farthest excursion from the straight line
//! e       = clamp(along / D, 0, 1) · max(0, 1 − lateral / D)
//! ```
//!
//! Reaching the cone along the straight line gives 1; walking away, or sideways as far as
//! the cone is, gives 0.

/// Efficiency of `path` (x, y samples, first = start) toward `cone`, normalised by `norm` (m).
pub fn efficiency(path: &[[f32; 2]], cone: [f32; 2], norm: f32) -> f32 {
    let (Some(start), Some(end)) = (path.first(), path.last()) else { return 0.0 };
    let (dx, dy) = (cone[0] - start[0], cone[1] - start[1]);
    let d0 = (dx * dx + dy * dy).sqrt();
    if d0 <= f32::EPSILON || norm <= f32::EPSILON {
        return 0.0;
    }
    let (ux, uy) = (dx / d0, dy / d0);
    let along = (end[0] - start[0]) * ux + (end[1] - start[1]) * uy;
    let lateral = path.iter().map(|p| ((p[0] - start[0]) * uy - (p[1] - start[1]) * ux).abs()).fold(0.0, f32::max);
    (along / norm).clamp(0.0, 1.0) * (1.0 - lateral / norm).max(0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn straight_to_the_cone_is_one_and_detours_cost() {
        let straight: Vec<[f32; 2]> = (0..=10).map(|i| [i as f32 / 10.0, 0.0]).collect();
        assert!((efficiency(&straight, [1.0, 0.0], 1.0) - 1.0).abs() < 1e-6);
        let half: Vec<[f32; 2]> = (0..=5).map(|i| [i as f32 / 10.0, 0.0]).collect();
        assert!((efficiency(&half, [1.0, 0.0], 1.0) - 0.5).abs() < 1e-6);
        let arc: Vec<[f32; 2]> = (0..=10).map(|i| [i as f32 / 10.0, 0.2 * (i as f32 * 0.314).sin()]).collect();
        let e = efficiency(&arc, [1.0, 0.0], 1.0);
        assert!(e < 0.81 && e > 0.79, "{e}");
        let back: Vec<[f32; 2]> = (0..=10).map(|i| [-(i as f32) / 10.0, 0.0]).collect();
        assert_eq!(efficiency(&back, [1.0, 0.0], 1.0), 0.0);
        assert_eq!(efficiency(&[], [1.0, 0.0], 1.0), 0.0);
    }
}
