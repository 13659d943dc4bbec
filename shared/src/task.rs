//! The two tasks of the paper, as the mechanism sees them: how many values are sensed, what a
//! strategy's genes are, how both are scaled into network inputs, and whether the internal
//! state is to be minimised or maximised. The physics of the tasks lives in `environment`.

use crate::ga::GeneRange;
use serde::{Deserialize, Serialize};
use std::f32::consts::{PI, TAU};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Task {
    /// Sec. 4.2: learn to walk. Sensed: distance to the cone (m). Genes: the six initial swing
    /// phases (rad, order L1 L2 L3 R1 R2 R3). Internal state: the distance itself, minimised.
    Walk,
    /// Sec. 4.3: learn to turn. Sensed: distance (m) and angle (rad, + = cone to the left) to the
    /// cone. Gene: the amplitude of turn in [-2, 2] (+ = shorter left strides = turn left; beyond
    /// ±1 that side swings in reverse, turning on the spot at ±2).
    /// Internal state: maximal at minimal distance and angle.
    Turn,
}

/// Whether the strategy evolver seeks low or high internal states.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Objective {
    Minimise,
    Maximise,
}

impl Task {
    pub fn name(self) -> &'static str {
        match self {
            Task::Walk => "walk",
            Task::Turn => "turn",
        }
    }
    pub fn n_sensed(self) -> usize {
        match self {
            Task::Walk => 1,
            Task::Turn => 2,
        }
    }
    pub fn n_genes(self) -> usize {
        match self {
            Task::Walk => 6,
            Task::Turn => 1,
        }
    }
    pub fn sensed_names(self) -> &'static [&'static str] {
        match self {
            Task::Walk => &["distance"],
            Task::Turn => &["distance", "angle"],
        }
    }
    pub fn gene_names(self) -> &'static [&'static str] {
        match self {
            Task::Walk => &["phase_L1", "phase_L2", "phase_L3", "phase_R1", "phase_R2", "phase_R3"],
            Task::Turn => &["turn"],
        }
    }
    pub fn gene_range(self) -> GeneRange {
        match self {
            Task::Walk => GeneRange::circular(0.0, TAU),
            Task::Turn => GeneRange::clamped(-2.0, 2.0),
        }
    }
    pub fn objective(self) -> Objective {
        match self {
            Task::Walk => Objective::Minimise,
            Task::Turn => Objective::Maximise,
        }
    }
    /// Width of the world model's input layer: sensed values then genes (Sec. 4.2: 7 inputs).
    pub fn world_inputs(self) -> usize {
        self.n_sensed() + self.n_genes()
    }

    /// Scales sensed values into network units (distance in m, angle in units of π).
    pub fn encode_sensed(self, sensed: &[f32], out: &mut [f32]) {
        for (i, (o, s)) in out.iter_mut().zip(sensed).enumerate() {
            *o = if self == Task::Turn && i == 1 { s / PI } else { *s };
        }
    }
    pub fn decode_sensed(self, encoded: &[f32], out: &mut [f32]) {
        for (i, (o, e)) in out.iter_mut().zip(encoded).enumerate() {
            *o = if self == Task::Turn && i == 1 { e * PI } else { *e };
        }
    }
    /// Scales genes into network units: phases to [-1, 1), the turn as it is.
    pub fn encode_genes(self, genes: &[f32], out: &mut [f32]) {
        for (o, g) in out.iter_mut().zip(genes) {
            *o = match self {
                Task::Walk => g / PI - 1.0,
                Task::Turn => *g,
            };
        }
    }
    /// The world model's input row for a perception and a strategy.
    pub fn world_input(self, sensed: &[f32], genes: &[f32], out: &mut [f32]) {
        let n = self.n_sensed();
        self.encode_sensed(sensed, &mut out[..n]);
        self.encode_genes(genes, &mut out[n..n + self.n_genes()]);
    }
}

impl std::str::FromStr for Task {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "walk" => Ok(Task::Walk),
            "turn" => Ok(Task::Turn),
            other => Err(format!("unknown task `{other}`: expected `walk` or `turn`")),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn encodings_round_trip_and_match_the_papers_layer_widths() {
        assert_eq!(Task::Walk.world_inputs(), 7);
        assert_eq!(Task::Turn.world_inputs(), 3);
        let mut e = [0.0; 2];
        let mut d = [0.0; 2];
        Task::Turn.encode_sensed(&[0.7, -1.0], &mut e);
        Task::Turn.decode_sensed(&e, &mut d);
        assert!((d[1] + 1.0).abs() < 1e-6 && d[0] == 0.7);
        let mut row = [0.0; 7];
        Task::Walk.world_input(&[1.0], &[0.0, PI, 0.0, PI, 0.0, PI], &mut row);
        assert_eq!(row, [1.0, -1.0, 0.0, -1.0, 0.0, -1.0, 0.0]);
        assert!("crawl".parse::<Task>().is_err());
    }
}
