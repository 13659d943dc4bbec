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

impl Objective {
    /// +1 when larger internal states are better, −1 when smaller are: fitness = sign × I.
    pub fn sign(self) -> f32 {
        match self {
            Objective::Minimise => -1.0,
            Objective::Maximise => 1.0,
        }
    }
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
    /// Scales genes into network units: phases to [-1, 1), the turn as it is (the paper's
    /// one input per gene; see [`Codec`] for the circular alternative).
    pub fn encode_genes(self, genes: &[f32], out: &mut [f32]) {
        for (o, g) in out.iter_mut().zip(genes) {
            *o = match self {
                Task::Walk => g / PI - 1.0,
                Task::Turn => *g,
            };
        }
    }
}

/// How phases enter the world model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum GeneInputs {
    /// One input per gene, a phase scaled to [-1, 1) (Sec. 4.2's 7 inputs). A phase just
    /// below 2π and one just above 0 are the same leg timing but opposite inputs.
    #[default]
    Linear,
    /// Beyond the paper: two inputs per circular gene, (cos φ, sin φ): no seam at 0 = 2π,
    /// at the cost of 6 more inputs (13 for walk). Genes that are not circular stay linear.
    Circular,
}

/// The world model's input layout for a task.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Codec {
    pub task: Task,
    pub genes: GeneInputs,
}

impl Codec {
    /// The paper's layout.
    pub fn paper(task: Task) -> Self {
        Self { task, genes: GeneInputs::Linear }
    }
    fn circular(&self) -> bool {
        self.genes == GeneInputs::Circular && self.task.gene_range().wrap
    }
    /// Width of the world model's input layer: sensed values then genes (Sec. 4.2: 7 inputs).
    pub fn world_inputs(&self) -> usize {
        self.task.n_sensed() + self.task.n_genes() * if self.circular() { 2 } else { 1 }
    }
    /// The world model's input row for a perception and a strategy.
    pub fn world_input(&self, sensed: &[f32], genes: &[f32], out: &mut [f32]) {
        let n = self.task.n_sensed();
        self.task.encode_sensed(sensed, &mut out[..n]);
        if self.circular() {
            for (i, g) in genes.iter().enumerate() {
                out[n + 2 * i] = g.cos();
                out[n + 2 * i + 1] = g.sin();
            }
        } else {
            self.task.encode_genes(genes, &mut out[n..n + self.task.n_genes()]);
        }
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
        assert_eq!(Codec::paper(Task::Walk).world_inputs(), 7);
        assert_eq!(Codec::paper(Task::Turn).world_inputs(), 3);
        let circ = |task| Codec { task, genes: GeneInputs::Circular };
        assert_eq!((circ(Task::Walk).world_inputs(), circ(Task::Turn).world_inputs()), (13, 3));
        let mut a = [0.0; 13];
        let mut b = [0.0; 13];
        circ(Task::Walk).world_input(&[1.0], &[0.001, PI, 0.0, PI, 0.0, PI], &mut a);
        circ(Task::Walk).world_input(&[1.0], &[TAU - 0.001, PI, 0.0, PI, 0.0, PI], &mut b);
        assert!(a.iter().zip(&b).all(|(x, y)| (x - y).abs() < 0.01), "no seam at 0 = 2π: {a:?} {b:?}");
        let mut e = [0.0; 2];
        let mut d = [0.0; 2];
        Task::Turn.encode_sensed(&[0.7, -1.0], &mut e);
        Task::Turn.decode_sensed(&e, &mut d);
        assert!((d[1] + 1.0).abs() < 1e-6 && d[0] == 0.7);
        let mut row = [0.0; 7];
        Codec::paper(Task::Walk).world_input(&[1.0], &[0.0, PI, 0.0, PI, 0.0, PI], &mut row);
        assert_eq!(row, [1.0, -1.0, 0.0, -1.0, 0.0, -1.0, 0.0]);
        assert!("crawl".parse::<Task>().is_err());
    }
}
