//! The paper's virtual environment (Sec. 3): "the current world model provides the sensory
//! inputs in instant t+1 for the strategy we want to test. The current internal model uses
//! these predicted values as input to predict the internal state". The whole strategy
//! population is run through the models as one batch, so a generation costs two small matrix
//! passes.

use crate::codec::Codec;
use crate::nn::{stride, BatchEvaluator, Topology, TopologyError};
use mdb_wire::messages::{CurrentModel, ModelForm, ModelKind, MAX_GENES, MAX_SENSED};
use mdb_wire::Task;
use std::fmt;

/// Why the virtual environment cannot take a model, or cannot predict yet.
#[derive(Debug, Clone, PartialEq)]
pub enum VenvError {
    /// A model of an unknown kind or form.
    Unknown,
    /// A model of the wrong input or output width for the task.
    Shape {
        kind: ModelKind,
        task: Task,
        want: (usize, usize),
        got: (usize, usize),
    },
    /// An identity model where only a network will do (a world model).
    Identity(ModelKind),
    Topology(TopologyError),
    /// Strategies asked for before both current models came in.
    NoModels,
}

impl fmt::Display for VenvError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Unknown => f.write_str("a model of unknown kind or form"),
            Self::Shape { kind, task, want, got } => write!(
                f,
                "a {kind} model for task {task} must map {} values to {}, this one maps {} to {}",
                want.0, want.1, got.0, got.1
            ),
            Self::Identity(kind) => write!(f, "a {kind} model cannot be an identity"),
            Self::Topology(e) => e.fmt(f),
            Self::NoModels => f.write_str("no current world or internal model yet"),
        }
    }
}

impl std::error::Error for VenvError {}

/// A current model as the virtual environment uses it.
#[derive(Debug, Clone, PartialEq)]
enum Model {
    /// One network, or an ensemble of `members` networks whose outputs are averaged.
    Network {
        topo: Topology,
        weights: Vec<f32>,
        members: usize,
    },
    Identity,
}

/// The paper's virtual environment: the current world model followed by the current
/// internal model, evaluated for a whole population at once.
pub struct VirtualEnvironment {
    task: Task,
    codec: Codec,
    /// The current models with their iteration and generation (version).
    world: Option<(Model, u64, u64)>,
    internal: Option<(Model, u64, u64)>,
    eval_w: BatchEvaluator,
    eval_i: BatchEvaluator,
    inputs: Vec<f32>,
    mean_i: Vec<f32>,
    /// Per genome of the last prediction: the mean internal state over the world model's
    /// members, and their standard deviation (0 for a single network).
    mean: Vec<f32>,
    spread: Vec<f32>,
}

/// The outputs of a network, or the mean outputs of an ensemble, for a feature-major batch
/// (an internal model's).
fn ensemble_forward<'a>(
    eval: &mut BatchEvaluator,
    mean: &'a mut Vec<f32>,
    (topo, weights, members): (&Topology, &[f32], &usize),
    inputs: &[f32],
    n: usize,
) -> &'a [f32] {
    let per = topo.n_weights();
    mean.clear();
    for m in 0..*members {
        let out = eval.forward(topo, &weights[m * per..(m + 1) * per], inputs, n);
        if m == 0 {
            mean.extend_from_slice(out);
        } else {
            mean.iter_mut().zip(out).for_each(|(a, o)| *a += o);
        }
    }
    if *members > 1 {
        let k = *members as f32;
        mean.iter_mut().for_each(|a| *a /= k);
    }
    mean
}

impl VirtualEnvironment {
    pub fn new(codec: Codec) -> Self {
        Self {
            task: codec.task,
            codec,
            world: None,
            internal: None,
            eval_w: BatchEvaluator::new(),
            eval_i: BatchEvaluator::new(),
            inputs: Vec::new(),
            mean_i: Vec::new(),
            mean: Vec::new(),
            spread: Vec::new(),
        }
    }

    /// Takes a current model, after checking it fits the task.
    pub fn set_model(&mut self, m: &CurrentModel) -> Result<(), VenvError> {
        let kind = m.model_kind().ok_or(VenvError::Unknown)?;
        let layers = m.layers();
        let (want_in, want_out) = match kind {
            ModelKind::World => (self.codec.world_inputs(), self.task.n_sensed()),
            ModelKind::Internal => (
                self.task.n_sensed(),
                if m.model_form() == Some(ModelForm::Identity) { self.task.n_sensed() } else { 1 },
            ),
        };
        let (got_in, got_out) = (layers[0], layers[layers.len() - 1]);
        if (got_in, got_out) != (want_in, want_out) {
            return Err(VenvError::Shape { kind, task: self.task, want: (want_in, want_out), got: (got_in, got_out) });
        }
        let model = match m.model_form() {
            Some(ModelForm::Identity) if kind == ModelKind::Internal => Model::Identity,
            Some(ModelForm::Network) => Model::Network {
                topo: Topology::new(&layers).map_err(VenvError::Topology)?,
                weights: m.weights().to_vec(),
                members: m.members.max(1) as usize,
            },
            Some(ModelForm::Identity) => return Err(VenvError::Identity(kind)),
            None => return Err(VenvError::Unknown),
        };
        match kind {
            ModelKind::World => self.world = Some((model, m.iteration, m.generation)),
            ModelKind::Internal => self.internal = Some((model, m.iteration, m.generation)),
        }
        Ok(())
    }

    /// Iterations of the current world and internal models, if any.
    pub fn model_iterations(&self) -> (Option<u64>, Option<u64>) {
        (self.world.as_ref().map(|w| w.1), self.internal.as_ref().map(|i| i.1))
    }

    /// Generations (versions) of the current world and internal models (0 if none).
    pub fn model_generations(&self) -> (u64, u64) {
        (self.world.as_ref().map_or(0, |w| w.2), self.internal.as_ref().map_or(0, |i| i.2))
    }

    /// The internal state the current models predict for each of `n` genomes (`genes`
    /// individual-major) applied from `perception`: with a world model of several members,
    /// the mean over them of what the internal model makes of each member's prediction
    /// ([`VirtualEnvironment::spread`] is how much they disagree).
    pub fn predict(&mut self, perception: &[f32], genes: &[f32], n: usize) -> Result<&[f32], VenvError> {
        let (Some((world, ..)), Some((internal, ..))) = (&self.world, &self.internal) else {
            return Err(VenvError::NoModels);
        };
        let Model::Network { topo, weights, members } = world else {
            return Err(VenvError::Identity(ModelKind::World));
        };
        let (ni, g, st) = (self.codec.world_inputs(), self.task.n_genes(), stride(n));
        self.inputs.clear();
        self.inputs.resize(ni * st, 0.0);
        let mut row = [0.0; MAX_SENSED + 2 * MAX_GENES];
        for s in 0..n {
            self.codec.world_input(perception, &genes[s * g..(s + 1) * g], &mut row[..ni]);
            for (f, v) in row[..ni].iter().enumerate() {
                self.inputs[f * st + s] = *v;
            }
        }
        let per = topo.n_weights();
        self.mean.clear();
        self.mean.resize(n, 0.0);
        self.spread.clear();
        self.spread.resize(n, 0.0);
        for m in 0..*members {
            let sensed = self.eval_w.forward(topo, &weights[m * per..(m + 1) * per], &self.inputs, n);
            let state = match internal {
                Model::Identity => &sensed[..n],
                Model::Network { topo, weights, members } => {
                    &ensemble_forward(&mut self.eval_i, &mut self.mean_i, (topo, weights, members), sensed, n)[..n]
                }
            };
            for ((a, q), i) in self.mean.iter_mut().zip(self.spread.iter_mut()).zip(state) {
                *a += i;
                *q += i * i;
            }
        }
        if *members > 1 {
            let k = *members as f32;
            for (a, q) in self.mean.iter_mut().zip(self.spread.iter_mut()) {
                *a /= k;
                *q = (*q / k - *a * *a).max(0.0).sqrt();
            }
        } else {
            self.spread.fill(0.0);
        }
        Ok(&self.mean)
    }

    /// The last [`VirtualEnvironment::predict`] per genome: the mean internal state and how
    /// much the world model's members disagree about it (the standard deviation).
    pub fn last_prediction(&self) -> (&[f32], &[f32]) {
        (&self.mean, &self.spread)
    }
}
