//! The Internal Model Evolver of Fig. 1: it evolves internal models I, networks that predict
//! the internal state from the sensed values s(t+1) (Sec. 4.3: distance and angle in, the
//! internal state out, 2-3-3-1), against its short-term memory.
//!
//! In the walk task the paper uses no evolved internal model: "the internal state is, in this
//! case, directly the predicted distance". That is `internal_model.kind = "identity"` in the
//! experiment file, served by the same process as an identity model (it still keeps the
//! short-term memory and reports the identity's error on it, which is 0 when the internal
//! state really is the sensed distance).

use iceoryx2::prelude::Service;
use mdb_shared::config::{Config, InternalKind};
use mdb_shared::messages::ModelKind;
use mdb_shared::model_evolver::{serve, ModelEvolver};
use mdb_shared::node::Shell;
use mdb_shared::stm::StoredPair;
use mdb_shared::task::Codec;
use mdb_shared::transport::{topics, Role};
use std::path::Path;
use std::time::Duration;

/// A training row of the internal model: s(t+1) → I(t+1), in network units.
pub fn row(c: &Codec, p: &StoredPair, x: &mut [f32], y: &mut [f32]) {
    c.task.encode_sensed(&p.after, x);
    y[0] = p.internal_state;
}

pub fn seed(cfg: &Config) -> u64 {
    cfg.seed ^ 0x494e_5445_524e_414c
}

/// The internal-model evolver of a run: identity or an evolved network, as configured.
pub fn internal_evolver(cfg: &Config) -> Result<ModelEvolver, String> {
    match cfg.internal_model.kind {
        InternalKind::Identity => {
            ModelEvolver::identity(ModelKind::Internal, cfg.codec(), cfg.task.n_sensed(), cfg.new_stm(), row)
        }
        InternalKind::Network => ModelEvolver::network(
            ModelKind::Internal,
            cfg.codec(),
            &cfg.internal_layers(),
            &cfg.internal_model.network,
            cfg.new_stm(),
            seed(cfg),
            row,
        ),
    }
}

/// Joins the run `prefix` and serves internal models until shut down.
pub fn run<S: Service>(cfg: &Config, prefix: &str, run_dir: Option<&Path>) -> Result<(), String> {
    let shell = Shell::<S>::open(Role::InternalEvolver, prefix).map_err(|e| e.to_string())?;
    serve(
        shell,
        internal_evolver(cfg)?,
        &topics::INTERNAL_MODEL,
        Duration::from_secs_f32(cfg.timeouts.peer_seconds),
        run_dir,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use mdb_shared::messages::{ActionPerceptionPair, ModelForm, Validate};
    use mdb_shared::task::Task;

    #[test]
    fn walk_uses_an_identity_model_with_zero_error() {
        let cfg = Config::paper(Task::Walk);
        let mut e = internal_evolver(&cfg).unwrap();
        let m = e.learn(&ActionPerceptionPair::new(1, &[1.0], &[0.0; 6], &[0.3], 0.3, false));
        assert_eq!(m.model_form(), Some(ModelForm::Identity));
        assert_eq!(m.mse, 0.0);
        assert!(m.validate().is_ok());
    }

    #[test]
    fn turn_evolves_a_2_3_3_1_network() {
        let cfg = Config::paper(Task::Turn);
        let mut e = internal_evolver(&cfg).unwrap();
        let m = e.learn(&ActionPerceptionPair::new(1, &[0.8, 0.2], &[0.1], &[0.6, 0.1], 0.37, false));
        assert_eq!((m.model_form(), m.layers(), m.weights().len()), (Some(ModelForm::Network), vec![2, 3, 3, 1], 25));
        assert!(m.validate().is_ok());
    }
}
