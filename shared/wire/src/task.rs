//! The two tasks of the paper as every role agrees on them: what is sensed, what a strategy's
//! genes are and their range, and whether the internal state is minimised or maximised. How
//! they become network inputs is the core's business (`mdb_core::codec`); their physics is
//! the environment's.

use serde::{Deserialize, Serialize};
use std::f32::consts::TAU;

crate::codes! {
    #[derive(Serialize, Deserialize)]
    #[serde(rename_all = "kebab-case")]
    pub enum Task: "task" {
        /// Sec. 4.2: learn to walk. Sensed: distance to the cone (m). Genes: the six initial swing
        /// phases (rad, order L1 L2 L3 R1 R2 R3). Internal state: the distance itself, minimised.
        Walk = 0 => "walk",
        /// Sec. 4.3: learn to turn. Sensed: distance (m) and angle (rad, + = cone to the left) to the
        /// cone. Gene: the amplitude of turn in [-2, 2] (+ = shorter left strides = turn left; beyond
        /// ±1 that side swings in reverse, turning on the spot at ±2).
        /// Internal state: maximal at minimal distance and angle.
        Turn = 1 => "turn",
        /// Beyond the paper: the walk of Sec. 4.2 with an inclinometer (Hermes II has them,
        /// Sec. 4.1). Sensed: the distance to the cone (m) and the body's peak tilt during the
        /// episode (deg; 0 before it, standing). Genes: the six phases. Internal state: a fixed
        /// function of both that the internal model learns (`environment::tasks`), minimised.
        WalkTilt = 2 => "walk-tilt",
    }
}

/// Whether the strategy evolver seeks low or high internal states.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Objective {
    Minimise,
    Maximise,
}

impl Objective {
    /// +1 when larger internal states are better, −1 when smaller are: fitness = sign × I.
    pub fn sign(self) -> f32 {
        match self {
            Objective::Minimise => -1.0,
            Objective::Maximise => 1.0,
        }
    }
}

/// Bounds of one gene. `wrap` genes are angles: they wrap around instead of being clamped.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GeneRange {
    pub min: f32,
    pub max: f32,
    pub wrap: bool,
}

impl GeneRange {
    pub fn clamped(min: f32, max: f32) -> Self {
        Self { min, max, wrap: false }
    }
    pub fn circular(min: f32, max: f32) -> Self {
        Self { min, max, wrap: true }
    }
    pub fn width(&self) -> f32 {
        self.max - self.min
    }
    /// `v` brought into the range: wrapped if circular, clamped otherwise.
    pub fn confine(&self, v: f32) -> f32 {
        if self.wrap {
            self.min + (v - self.min).rem_euclid(self.width())
        } else {
            v.clamp(self.min, self.max)
        }
    }
}

impl Task {
    /// Whether the task is a walk to the cone 1 m ahead whose strategy is the six phases
    /// (the walk, with or without the inclinometer).
    pub fn walks(self) -> bool {
        matches!(self, Task::Walk | Task::WalkTilt)
    }
    pub fn n_sensed(self) -> usize {
        self.sensed_names().len()
    }
    pub fn n_genes(self) -> usize {
        self.gene_names().len()
    }
    pub fn sensed_names(self) -> &'static [&'static str] {
        match self {
            Task::Walk => &["distance"],
            Task::Turn => &["distance", "angle"],
            Task::WalkTilt => &["distance", "tilt_deg"],
        }
    }
    pub fn gene_names(self) -> &'static [&'static str] {
        match self {
            Task::Walk | Task::WalkTilt => &["phase_L1", "phase_L2", "phase_L3", "phase_R1", "phase_R2", "phase_R3"],
            Task::Turn => &["turn"],
        }
    }
    pub fn gene_range(self) -> GeneRange {
        match self {
            Task::Walk | Task::WalkTilt => GeneRange::circular(0.0, TAU),
            Task::Turn => GeneRange::clamped(-2.0, 2.0),
        }
    }
    pub fn objective(self) -> Objective {
        match self {
            Task::Walk | Task::WalkTilt => Objective::Minimise,
            Task::Turn => Objective::Maximise,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tasks_parse_and_circular_genes_wrap_and_clamped_genes_clamp() {
        assert_eq!("turn".parse::<Task>(), Ok(Task::Turn));
        assert!("crawl".parse::<Task>().unwrap_err().to_string().contains("walk, turn or walk-tilt"));
        assert_eq!((Task::WalkTilt.n_sensed(), Task::WalkTilt.n_genes()), (2, 6));
        let c = GeneRange::circular(0.0, 10.0);
        assert!((c.confine(12.5) - 2.5).abs() < 1e-6);
        assert!((c.confine(-1.0) - 9.0).abs() < 1e-6);
        assert_eq!(GeneRange::clamped(-1.0, 1.0).confine(3.0), 1.0);
        assert_eq!(Task::Walk.gene_names().len(), Task::Walk.n_genes());
    }
}
