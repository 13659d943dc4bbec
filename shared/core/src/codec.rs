//! How the tasks' sensed values and genes become network units: the world model's input rows
//! and targets, the internal model's inputs.

use mdb_experiment::config::{Config, GeneInputs, NEIGHBOURS};
use mdb_wire::Task;
use serde::{Deserialize, Serialize};
use std::f32::consts::PI;

/// Degrees of tilt that make one network unit.
const TILT_UNIT_DEG: f32 = 30.0;

/// Scales sensed values into network units (distance in m, angle in units of π, tilt in
/// units of 30°).
pub fn encode_sensed(task: Task, sensed: &[f32], out: &mut [f32]) {
    for (i, (o, s)) in out.iter_mut().zip(sensed).enumerate() {
        *o = match (task, i) {
            (Task::Turn, 1) => s / PI,
            (Task::WalkTilt, 1) => s / TILT_UNIT_DEG,
            _ => *s,
        };
    }
}

/// Scales genes into network units: phases to [-1, 1), the turn as it is (the paper's one
/// input per gene; see [`Codec`] for the circular alternative).
pub fn encode_genes(task: Task, genes: &[f32], out: &mut [f32]) {
    for (o, g) in out.iter_mut().zip(genes) {
        *o = match task {
            Task::Walk | Task::WalkTilt => g / PI - 1.0,
            Task::Turn => *g,
        };
    }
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
    /// The layout of an experiment.
    pub fn of(cfg: &Config) -> Self {
        Self { task: cfg.task, genes: cfg.gene_inputs }
    }
    /// Width of the world model's input layer: sensed values then genes (Sec. 4.2: 7 inputs).
    pub fn world_inputs(&self) -> usize {
        self.genes.world_inputs(self.task)
    }
    /// The world model's input row for a perception and a strategy.
    pub fn world_input(&self, sensed: &[f32], genes: &[f32], out: &mut [f32]) {
        let n = self.task.n_sensed();
        encode_sensed(self.task, sensed, &mut out[..n]);
        if self.genes.relative(self.task) {
            for (i, &(a, b)) in NEIGHBOURS.iter().enumerate() {
                let d = genes[a] - genes[b];
                out[n + 2 * i] = d.cos();
                out[n + 2 * i + 1] = d.sin();
            }
        } else if self.genes.circular(self.task) {
            for (i, g) in genes.iter().enumerate() {
                out[n + 2 * i] = g.cos();
                out[n + 2 * i + 1] = g.sin();
            }
        } else {
            encode_genes(self.task, genes, &mut out[n..n + self.task.n_genes()]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f32::consts::TAU;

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
        encode_sensed(Task::Turn, &[0.7, -PI / 2.0], &mut e);
        assert_eq!(e, [0.7, -0.5], "the angle in units of π");
        let rel = |task| Codec { task, genes: GeneInputs::Relative };
        assert_eq!((rel(Task::WalkTilt).world_inputs(), rel(Task::Turn).world_inputs()), (16, 3));
        let (mut a, mut b) = ([0.0; 16], [0.0; 16]);
        let tripod = [0.0, PI, 0.0, PI, 0.0, PI];
        rel(Task::WalkTilt).world_input(&[1.0, 0.3], &tripod, &mut a);
        rel(Task::WalkTilt).world_input(&[1.0, 0.3], &tripod.map(|p| (p + 1.0) % TAU), &mut b);
        assert!(a.iter().zip(&b).all(|(x, y)| (x - y).abs() < 1e-5), "a common shift is the same gait: {a:?} {b:?}");
        let cos: Vec<f32> = a[2..].iter().step_by(2).map(|c| c.round()).collect();
        assert_eq!(cos, [-1.0; 7], "in a tripod every neighbour is half a cycle away");
        let mut row = [0.0; 7];
        Codec::paper(Task::Walk).world_input(&[1.0], &[0.0, PI, 0.0, PI, 0.0, PI], &mut row);
        assert_eq!(row, [1.0, -1.0, 0.0, -1.0, 0.0, -1.0, 0.0]);
    }
}
