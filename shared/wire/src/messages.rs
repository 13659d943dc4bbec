//! Messages that cross process boundaries, as fixed-size `#[repr(C)]` zero-copy types.
//!
//! Each type has a stable `#[type_name]` so two crates that see it under different module
//! paths still open the same iceoryx2 service, and a [`Validate`] implementation that every
//! receiver calls before it trusts a sample (another process may be buggy, killed mid-write or
//! simply a different build).
//!
//! Capacities are sized for both tasks of the paper with room to spare: walk needs 1 sensed
//! value and 6 genes and a 57-weight world model (7-4-4-1); turn needs 2 sensed values, 1 gene,
//! a 46-weight world model (3-4-4-2) and a 25-weight internal model (2-3-3-1).

use crate::code::Code;
use crate::role::Role;
use iceoryx2_bb_derive_macros::ZeroCopySend;
use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;
use std::fmt;

/// Most sensed values a perception may carry (walk: distance; turn: distance, angle).
pub const MAX_SENSED: usize = 4;
/// Most genes a strategy may carry (walk: six phases; turn: one amplitude of turn).
pub const MAX_GENES: usize = 8;
/// Most layers (input and output included) of a network that crosses processes.
pub const MAX_LAYERS: usize = 8;
/// Most weights and biases of a network that crosses processes.
pub const MAX_WEIGHTS: usize = 512;
/// Most trajectory samples an episode report carries.
pub const MAX_TRAJECTORY: usize = 512;

/// A message that failed validation: which message, which field, what was wrong.
#[derive(Debug, Clone, PartialEq)]
pub struct MessageError {
    pub message: &'static str,
    pub field: &'static str,
    pub problem: String,
}

impl fmt::Display for MessageError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "invalid {} message: field `{}` {}", self.message, self.field, self.problem)
    }
}

impl std::error::Error for MessageError {}

/// Every message type checks itself before a receiver uses it.
pub trait Validate {
    fn validate(&self) -> Result<(), MessageError>;
}

fn check_len(message: &'static str, field: &'static str, len: u32, cap: usize) -> Result<usize, MessageError> {
    if len as usize > cap {
        return Err(MessageError { message, field, problem: format!("is {len}, more than the capacity {cap}") });
    }
    Ok(len as usize)
}

fn check_finite(message: &'static str, field: &'static str, values: &[f32]) -> Result<(), MessageError> {
    match values.iter().position(|v| !v.is_finite()) {
        Some(i) => {
            Err(MessageError { message, field, problem: format!("has a non-finite value {} at index {i}", values[i]) })
        }
        None => Ok(()),
    }
}

fn check_code<C: Code>(message: &'static str, field: &'static str, code: u32) -> Result<C, MessageError> {
    C::from_code(code).ok_or_else(|| MessageError {
        message,
        field,
        problem: format!("is {code}, not a known {}", C::WHAT),
    })
}

fn fill<const N: usize>(values: &[f32]) -> ([f32; N], u32) {
    let mut out = [0.0; N];
    let n = values.len().min(N);
    out[..n].copy_from_slice(&values[..n]);
    (out, n as u32)
}

/// What the robot perceives at the start of an iteration: the input the strategy evolver
/// feeds its virtual environment (the current world model) with. Published by the
/// environment before it waits for the strategy of `iteration`.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("mdb::Perception")]
pub struct Perception {
    pub iteration: u64,
    pub n_sensed: u32,
    pub sensed: [f32; MAX_SENSED],
}

impl Perception {
    pub fn new(iteration: u64, sensed: &[f32]) -> Self {
        let (s, n) = fill(sensed);
        Self { iteration, n_sensed: n, sensed: s }
    }
    pub fn sensed(&self) -> &[f32] {
        &self.sensed[..(self.n_sensed as usize).min(MAX_SENSED)]
    }
}

impl Validate for Perception {
    fn validate(&self) -> Result<(), MessageError> {
        let n = check_len("Perception", "n_sensed", self.n_sensed, MAX_SENSED)?;
        check_finite("Perception", "sensed", &self.sensed[..n])
    }
}

/// Sec. 3: "a set of values made up by the sensorial inputs and the internal state obtained
/// after the execution of a strategy in the real world". Pair `k` is what strategy `k` did.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("mdb::ActionPerceptionPair")]
pub struct ActionPerceptionPair {
    pub iteration: u64,
    pub n_sensed: u32,
    pub n_genes: u32,
    /// s(t): sensed before the strategy was applied.
    pub sensed_before: [f32; MAX_SENSED],
    /// A(t): the strategy's genes, as applied.
    pub genes: [f32; MAX_GENES],
    /// s(t+1): sensed after the strategy was applied.
    pub sensed_after: [f32; MAX_SENSED],
    /// I(t+1): the internal state actually obtained.
    pub internal_state: f32,
    /// 1 when the environment applied an old strategy because a fresh one did not come in time.
    pub stale: u32,
}

impl ActionPerceptionPair {
    pub fn new(iteration: u64, before: &[f32], genes: &[f32], after: &[f32], internal_state: f32, stale: bool) -> Self {
        let (sensed_before, n_sensed) = fill(before);
        let (g, n_genes) = fill(genes);
        let (sensed_after, _) = fill(after);
        Self {
            iteration,
            n_sensed,
            n_genes,
            sensed_before,
            genes: g,
            sensed_after,
            internal_state,
            stale: stale as u32,
        }
    }
    pub fn before(&self) -> &[f32] {
        &self.sensed_before[..(self.n_sensed as usize).min(MAX_SENSED)]
    }
    pub fn after(&self) -> &[f32] {
        &self.sensed_after[..(self.n_sensed as usize).min(MAX_SENSED)]
    }
    pub fn genes(&self) -> &[f32] {
        &self.genes[..(self.n_genes as usize).min(MAX_GENES)]
    }
}

impl Validate for ActionPerceptionPair {
    fn validate(&self) -> Result<(), MessageError> {
        const M: &str = "ActionPerceptionPair";
        let n = check_len(M, "n_sensed", self.n_sensed, MAX_SENSED)?;
        let g = check_len(M, "n_genes", self.n_genes, MAX_GENES)?;
        check_finite(M, "sensed_before", &self.sensed_before[..n])?;
        check_finite(M, "genes", &self.genes[..g])?;
        check_finite(M, "sensed_after", &self.sensed_after[..n])?;
        check_finite(M, "internal_state", &[self.internal_state])?;
        if self.stale > 1 {
            return Err(MessageError { message: M, field: "stale", problem: format!("is {}, not 0 or 1", self.stale) });
        }
        Ok(())
    }
}

crate::codes! {
    /// Which of the two model evolvers a [`CurrentModel`] comes from.
    pub enum ModelKind: "model kind" {
        World = 0 => "world",
        Internal = 1 => "internal",
    }
}

crate::codes! {
    /// How a [`CurrentModel`] computes its output.
    pub enum ModelForm: "model form" {
        /// A feed-forward network with `layers` and `weights`.
        Network = 0 => "network",
        /// Output = input: the walk task's internal model (Sec. 4.2: "the internal state is, in this
        /// case, directly the predicted distance").
        Identity = 1 => "identity",
    }
}

/// Weights and biases of a feed-forward network of `layers` (inputs first): each neuron has
/// a bias and one weight per input (Sec. 4.2: 57 for 7-4-4-1).
pub fn network_weights(layers: &[usize]) -> usize {
    layers.windows(2).map(|w| (w[0] + 1) * w[1]).sum()
}

/// The best model of an evolver after iteration `iteration` (Fig. 1: Current World Model,
/// Current Internal Model). Iteration 0 is the random initial population's first individual.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("mdb::CurrentModel")]
pub struct CurrentModel {
    pub iteration: u64,
    pub kind: u32,
    pub form: u32,
    pub n_layers: u32,
    pub layers: [u32; MAX_LAYERS],
    /// Networks in this message, all of `layers`: 1 for the paper's single current model,
    /// K for an ensemble of the K best, whose predictions a receiver averages.
    pub members: u32,
    pub n_weights: u32,
    /// `members` weight vectors, one after the other.
    pub weights: [f32; MAX_WEIGHTS],
    /// Mean squared error of the best member on the short-term memory it was evolved against
    /// (0 when the memory was empty).
    pub mse: f32,
    /// Generations evolved so far by the population this model comes from.
    pub generation: u64,
}

impl CurrentModel {
    pub fn network(
        kind: ModelKind,
        iteration: u64,
        layers: &[usize],
        weights: &[f32],
        mse: f32,
        generation: u64,
    ) -> Self {
        let mut l = [0u32; MAX_LAYERS];
        for (d, s) in l.iter_mut().zip(layers) {
            *d = *s as u32;
        }
        let (w, n_weights) = fill(weights);
        Self {
            iteration,
            kind: kind as u32,
            form: ModelForm::Network as u32,
            n_layers: layers.len().min(MAX_LAYERS) as u32,
            layers: l,
            members: 1,
            n_weights,
            weights: w,
            mse,
            generation,
        }
    }
    pub fn identity(kind: ModelKind, iteration: u64, width: usize) -> Self {
        let mut m = Self::network(kind, iteration, &[width, width], &[], 0.0, 0);
        m.form = ModelForm::Identity as u32;
        m
    }
    pub fn model_kind(&self) -> Option<ModelKind> {
        ModelKind::from_code(self.kind)
    }
    pub fn model_form(&self) -> Option<ModelForm> {
        ModelForm::from_code(self.form)
    }
    pub fn layers(&self) -> Vec<usize> {
        self.layers[..(self.n_layers as usize).min(MAX_LAYERS)].iter().map(|&l| l as usize).collect()
    }
    pub fn weights(&self) -> &[f32] {
        &self.weights[..(self.n_weights as usize).min(MAX_WEIGHTS)]
    }

    /// An ensemble of networks of the same `layers`; `weights` holds them one after the other.
    pub fn ensemble(
        kind: ModelKind,
        iteration: u64,
        layers: &[usize],
        weights: &[f32],
        members: usize,
        mse: f32,
        generation: u64,
    ) -> Self {
        let mut m = Self::network(kind, iteration, layers, weights, mse, generation);
        m.members = members as u32;
        m
    }
}

impl Validate for CurrentModel {
    fn validate(&self) -> Result<(), MessageError> {
        const M: &str = "CurrentModel";
        if self.model_kind().is_none() {
            return Err(MessageError {
                message: M,
                field: "kind",
                problem: format!("is {}, not a known model kind", self.kind),
            });
        }
        let form = self.model_form().ok_or_else(|| MessageError {
            message: M,
            field: "form",
            problem: format!("is {}, not a known model form", self.form),
        })?;
        let nl = check_len(M, "n_layers", self.n_layers, MAX_LAYERS)?;
        let nw = check_len(M, "n_weights", self.n_weights, MAX_WEIGHTS)?;
        if nl < 2 {
            return Err(MessageError {
                message: M,
                field: "n_layers",
                problem: format!("is {nl}, a model needs at least 2"),
            });
        }
        let layers = &self.layers[..nl];
        if let Some(i) = layers.iter().position(|&l| l == 0) {
            return Err(MessageError {
                message: M,
                field: "layers",
                problem: format!("has an empty layer at index {i}"),
            });
        }
        match form {
            ModelForm::Network => {
                if self.members == 0 {
                    return Err(MessageError {
                        message: M,
                        field: "members",
                        problem: "is 0: a model has at least one network".into(),
                    });
                }
                let sizes: Vec<usize> = layers.iter().map(|&l| l as usize).collect();
                let expected = network_weights(&sizes) * self.members as usize;
                if expected != nw {
                    return Err(MessageError {
                        message: M,
                        field: "n_weights",
                        problem: format!(
                            "is {nw}, but {} network(s) of layers {layers:?} need {expected}",
                            self.members
                        ),
                    });
                }
            }
            ModelForm::Identity => {
                if layers[0] != layers[nl - 1] || nw != 0 {
                    return Err(MessageError {
                        message: M,
                        field: "layers",
                        problem: "of an identity model must map n to n with no weights".into(),
                    });
                }
            }
        }
        check_finite(M, "weights", &self.weights[..nw])?;
        check_finite(M, "mse", &[self.mse])
    }
}

/// Fig. 1 "Current Strategy": the strategy to apply at iteration `iteration`, with the
/// internal state the current models predict for it.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("mdb::CurrentStrategy")]
pub struct CurrentStrategy {
    pub iteration: u64,
    pub n_genes: u32,
    pub genes: [f32; MAX_GENES],
    pub predicted_internal_state: f32,
    /// Iterations of the world and internal models it was evolved with.
    pub world_model_iteration: u64,
    pub internal_model_iteration: u64,
    /// Generations of those models' populations (their versions: several per iteration in
    /// the concurrent cycle).
    pub world_model_generation: u64,
    pub internal_model_generation: u64,
    /// Generations of the strategy population when it was sent (unique per strategy sent:
    /// what an episode report names as the strategy it applied).
    pub generation: u64,
}

impl CurrentStrategy {
    pub fn new(
        iteration: u64,
        genes: &[f32],
        predicted: f32,
        world_model_iteration: u64,
        internal_model_iteration: u64,
    ) -> Self {
        let (g, n_genes) = fill(genes);
        Self {
            iteration,
            n_genes,
            genes: g,
            predicted_internal_state: predicted,
            world_model_iteration,
            internal_model_iteration,
            world_model_generation: 0,
            internal_model_generation: 0,
            generation: 0,
        }
    }
    pub fn genes(&self) -> &[f32] {
        &self.genes[..(self.n_genes as usize).min(MAX_GENES)]
    }
}

impl Validate for CurrentStrategy {
    fn validate(&self) -> Result<(), MessageError> {
        const M: &str = "CurrentStrategy";
        let g = check_len(M, "n_genes", self.n_genes, MAX_GENES)?;
        check_finite(M, "genes", &self.genes[..g])?;
        check_finite(M, "predicted_internal_state", &[self.predicted_internal_state])
    }
}

crate::codes! {
    /// What happened to the cone at the end of an iteration (turn task).
    pub enum ConeEvent: "cone event" {
        None = 0 => "none",
        Reached = 1 => "reached",
        Lost = 2 => "lost",
    }
}

/// The environment's report of one episode, for the orchestrator's records only: the
/// mechanism never sees it (the efficiency of Sec. 4.2 "is never used by the cognitive mechanism").
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("mdb::EpisodeReport")]
pub struct EpisodeReport {
    pub iteration: u64,
    /// The `generation` of the strategy applied (which one it was, in the concurrent cycle).
    pub strategy_generation: u64,
    pub efficiency: f32,
    pub distance_to_cone: f32,
    /// Cone position during the episode, world frame (m).
    pub cone_x: f32,
    pub cone_y: f32,
    /// [`ConeEvent`] as u32.
    pub cone_event: u32,
    pub max_tilt_deg: f32,
    /// Wall time the physics took (s).
    pub physics_seconds: f32,
    pub n_trajectory: u32,
    /// Samples of (time s, x m, y m, heading rad), world frame.
    pub trajectory: [[f32; 4]; MAX_TRAJECTORY],
}

impl EpisodeReport {
    pub fn event(&self) -> Option<ConeEvent> {
        ConeEvent::from_code(self.cone_event)
    }
    pub fn trajectory(&self) -> &[[f32; 4]] {
        &self.trajectory[..(self.n_trajectory as usize).min(MAX_TRAJECTORY)]
    }
}

impl Validate for EpisodeReport {
    fn validate(&self) -> Result<(), MessageError> {
        const M: &str = "EpisodeReport";
        let n = check_len(M, "n_trajectory", self.n_trajectory, MAX_TRAJECTORY)?;
        check_finite(
            M,
            "efficiency",
            &[self.efficiency, self.distance_to_cone, self.cone_x, self.cone_y, self.max_tilt_deg],
        )?;
        check_code::<ConeEvent>(M, "cone_event", self.cone_event)?;
        check_finite(M, "trajectory", self.trajectory[..n].as_flattened())
    }
}

crate::codes! {
    /// Commands of the orchestrator to every role.
    pub enum Command: "command" {
        /// Run the cycle up to and including iteration `last_iteration`.
        Run = 1 => "run",
        /// Finish the current work and exit.
        Shutdown = 2 => "shutdown",
    }
}

#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("mdb::Control")]
pub struct Control {
    pub command: u32,
    pub last_iteration: u64,
}

impl Control {
    pub fn new(command: Command, last_iteration: u64) -> Self {
        Self { command: command.code(), last_iteration }
    }
    pub fn command(&self) -> Option<Command> {
        Command::from_code(self.command)
    }
}

impl Validate for Control {
    fn validate(&self) -> Result<(), MessageError> {
        check_code::<Command>("Control", "command", self.command).map(|_| ())
    }
}

crate::codes! {
    /// What a role is doing, as told in its [`Status`].
    pub enum RoleState: "role state" {
        Ready = 1 => "ready",
        Working = 2 => "working",
        Waiting = 3 => "waiting",
        /// Waited longer than the peer timeout for `waiting_on`.
        PeerLate = 4 => "peer-late",
        Done = 5 => "done",
    }
}

/// A role's heartbeat and progress, published on every change of state.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("mdb::Status")]
pub struct Status {
    pub role: u32,
    pub state: u32,
    pub pid: u32,
    /// Bit mask of roles ([`Role::bit`]) this role is waiting for.
    pub waiting_on: u32,
    pub iteration: u64,
    pub generation: u64,
    /// Received samples dropped because they failed validation.
    pub invalid_messages: u64,
}

impl Status {
    pub fn role(&self) -> Option<Role> {
        Role::from_code(self.role)
    }
    pub fn state(&self) -> Option<RoleState> {
        RoleState::from_code(self.state)
    }
}

impl Validate for Status {
    fn validate(&self) -> Result<(), MessageError> {
        check_code::<Role>("Status", "role", self.role)?;
        check_code::<RoleState>("Status", "state", self.state).map(|_| ())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pair_round_trips_its_slices_and_validates() {
        let p = ActionPerceptionPair::new(3, &[1.0], &[0.0, 3.1, 0.0, 3.1, 0.0, 3.1], &[0.2], 0.2, false);
        assert_eq!(p.before(), &[1.0]);
        assert_eq!(p.genes().len(), 6);
        assert_eq!(p.after(), &[0.2]);
        assert!(p.validate().is_ok());
    }

    #[test]
    fn nan_and_overlong_messages_are_rejected_with_the_field() {
        let mut p = ActionPerceptionPair::new(1, &[1.0], &[0.5; 6], &[0.2], 0.2, false);
        p.genes[2] = f32::NAN;
        let e = p.validate().unwrap_err();
        assert_eq!(e.field, "genes");
        assert!(e.to_string().contains("index 2"), "{e}");
        p.genes[2] = 0.0;
        p.n_genes = 99;
        assert_eq!(p.validate().unwrap_err().field, "n_genes");
    }

    #[test]
    fn model_weight_count_must_match_its_layers() {
        let w = vec![0.1; 57];
        let m = CurrentModel::network(ModelKind::World, 1, &[7, 4, 4, 1], &w, 0.5, 10);
        assert!(m.validate().is_ok());
        let bad = CurrentModel::network(ModelKind::World, 1, &[7, 4, 4, 1], &w[..50], 0.5, 10);
        assert_eq!(bad.validate().unwrap_err().field, "n_weights");
        let pair = CurrentModel::ensemble(ModelKind::World, 1, &[7, 4, 4, 1], &[0.1; 114], 2, 0.5, 10);
        assert!(pair.validate().is_ok());
        let short = CurrentModel::ensemble(ModelKind::World, 1, &[7, 4, 4, 1], &[0.1; 114], 3, 0.5, 10);
        assert_eq!(short.validate().unwrap_err().field, "n_weights");
        let mut unknown = m;
        unknown.kind = 7;
        assert_eq!(unknown.validate().unwrap_err().field, "kind");
        assert!(CurrentModel::identity(ModelKind::Internal, 0, 1).validate().is_ok());
    }

    #[test]
    fn control_and_status_reject_unknown_codes() {
        assert!(Control { command: 1, last_iteration: 3 }.validate().is_ok());
        assert!(Control { command: 9, last_iteration: 3 }.validate().is_err());
        let s = Status { role: 0, state: 1, pid: 1, waiting_on: 0, iteration: 0, generation: 0, invalid_messages: 0 };
        assert!(s.validate().is_ok());
        assert!(Status { state: 0, ..s }.validate().is_err());
    }
}
