//! The Internal Model Evolver of Fig. 1: it evolves internal models I, networks that predict
//! the internal state from the sensed values s(t+1) (Sec. 4.3: distance and angle in, the
//! internal state out, 2-3-3-1), against its short-term memory.
//!
//! In the walk task the paper uses no evolved internal model: "the internal state is, in this
//! case, directly the predicted distance". That is `internal_model.kind = "identity"` in the
//! experiment file, served by the same process as an identity model (it still keeps the
//! short-term memory and reports the identity's error on it, which is 0 when the internal
//! state really is the sensed distance).
//!
//! What this crate owns: what an internal model learns from a pair ([`row`]), its form
//! (identity or network), its random stream and its process ([`run`]); the evolution is the
//! core's ([`mdb_core::ModelEvolver`]), the process loop the node's.

use iceoryx2::prelude::Service;
use mdb_core::codec::encode_sensed;
use mdb_core::model::ModelEvolverState;
use mdb_core::{Codec, ModelError, ModelEvolver, ShortTermMemory};
use mdb_experiment::config::InternalKind;
use mdb_experiment::{Config, Stream};
use mdb_node::learner::serve;
use mdb_node::{RoleError, Shell};
use mdb_wire::messages::ModelKind;
use mdb_wire::{topics, Role, StoredPair};
use std::path::Path;

/// A training row of the internal model: s(t+1) → I(t+1), in network units.
pub fn row(c: &Codec, p: &StoredPair, x: &mut [f32], y: &mut [f32]) {
    encode_sensed(c.task, &p.after, x);
    y[0] = p.internal_state;
}

/// The internal-model evolver of a run: identity or an evolved network, as configured.
pub struct InternalEvolver(pub ModelEvolver);

impl InternalEvolver {
    /// With `[restarts]`, the fresh memories of every later start too.
    pub fn new(cfg: &Config) -> Result<Self, ModelError> {
        ModelEvolver::with_starts(cfg, |cfg| {
            let (codec, stm) = (Codec::of(cfg), ShortTermMemory::of(cfg));
            match cfg.internal_model.kind {
                InternalKind::Identity => {
                    ModelEvolver::identity(ModelKind::Internal, codec, cfg.task.n_sensed(), stm, row)
                }
                InternalKind::Network => ModelEvolver::network(
                    ModelKind::Internal,
                    codec,
                    &cfg.internal_layers(),
                    &cfg.internal_model.network,
                    stm,
                    cfg.stream(Stream::Internal),
                    row,
                ),
            }
        })
        .map(Self)
    }
}

mdb_node::learner_newtype!(InternalEvolver, ModelEvolverState, "model-evolver", "the internal evolver's checkpoint");

/// Joins the run `prefix` and serves internal models until shut down.
pub fn run<S: Service>(cfg: &Config, prefix: &str, run_dir: Option<&Path>) -> Result<(), RoleError> {
    let shell = Shell::<S>::open(Role::InternalEvolver, prefix)?;
    let evolver = InternalEvolver::new(cfg).map_err(|e| RoleError::core("the internal model", e))?;
    serve(shell, evolver, &topics::INTERNAL_MODEL, cfg, run_dir)
}

#[cfg(test)]
mod tests {
    use super::*;
    use mdb_node::learner::Learner;
    use mdb_wire::messages::ModelForm;
    use mdb_wire::{ActionPerceptionPair, Task, Validate};

    #[test]
    fn walk_uses_an_identity_model_with_zero_error() {
        let cfg = Config::paper(Task::Walk);
        let mut e = InternalEvolver::new(&cfg).unwrap();
        let m = e.learn(&ActionPerceptionPair::new(1, &[1.0], &[0.0; 6], &[0.3], 0.3, false));
        assert_eq!(m.model_form(), Some(ModelForm::Identity));
        assert_eq!(m.mse, 0.0);
        assert!(m.validate().is_ok());
    }

    #[test]
    fn turn_evolves_a_2_3_3_1_network() {
        let cfg = Config::paper(Task::Turn);
        let mut e = InternalEvolver::new(&cfg).unwrap();
        let m = e.learn(&ActionPerceptionPair::new(1, &[0.8, 0.2], &[0.1], &[0.6, 0.1], 0.37, false));
        assert_eq!((m.model_form(), m.layers(), m.weights().len()), (Some(ModelForm::Network), vec![2, 3, 3, 1], 25));
        assert!(m.validate().is_ok());
    }
}
