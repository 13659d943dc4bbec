//! The World Model Evolver of Fig. 1: it evolves world models W, networks that predict the
//! sensed values s(t+1) from the sensed values s(t) and the strategy A(t) (Sec. 4.2: 7 inputs,
//! the distance and the six phases; one output, the predicted distance; Sec. 4.3: distance,
//! angle and amplitude of turn in, distance and angle out), against its short-term memory.
//!
//! The core is [`mdb_shared::model_evolver::ModelEvolver`] with the world's [`row`]; the
//! binary wires it to the transport with [`run`].

use iceoryx2::prelude::Service;
use mdb_shared::config::Config;
use mdb_shared::messages::ModelKind;
use mdb_shared::model_evolver::{serve, ModelEvolver};
use mdb_shared::node::Shell;
use mdb_shared::stm::StoredPair;
use mdb_shared::task::Codec;
use mdb_shared::transport::{topics, Role};
use std::path::Path;
use std::time::Duration;

/// A training row of the world model: (s(t), A(t)) → s(t+1), in network units.
pub fn row(c: &Codec, p: &StoredPair, x: &mut [f32], y: &mut [f32]) {
    c.world_input(&p.before, &p.genes, x);
    c.task.encode_sensed(&p.after, y);
}

/// The RNG stream of this role, derived from the run's seed.
pub fn seed(cfg: &Config) -> u64 {
    cfg.seed ^ 0x574f_524c_445f_4d4f
}

/// The world-model evolver of a run, with a random initial population (the paper: "the
/// contents of these memories are random for the first iteration").
pub fn world_evolver(cfg: &Config) -> Result<ModelEvolver, String> {
    ModelEvolver::network(
        ModelKind::World,
        cfg.codec(),
        &cfg.world_layers(),
        &cfg.world_model,
        cfg.new_stm(),
        seed(cfg),
        row,
    )
}

/// Joins the run `prefix` and serves world models until shut down.
pub fn run<S: Service>(cfg: &Config, prefix: &str, run_dir: Option<&Path>) -> Result<(), String> {
    let shell = Shell::<S>::open(Role::WorldEvolver, prefix).map_err(|e| e.to_string())?;
    serve(shell, world_evolver(cfg)?, &topics::WORLD_MODEL, Duration::from_secs_f32(cfg.timeouts.peer_seconds), run_dir)
}

#[cfg(test)]
mod tests {
    use super::*;
    use mdb_shared::messages::{ActionPerceptionPair, Validate};
    use mdb_shared::task::Task;

    #[test]
    fn learns_from_pairs_and_publishes_valid_models_of_the_papers_shape() {
        let cfg = Config::paper(Task::Walk);
        let mut w = world_evolver(&cfg).unwrap();
        let m0 = w.current();
        assert_eq!((m0.iteration, m0.layers(), m0.weights().len()), (0, vec![7, 4, 4, 1], 57));
        let pair = ActionPerceptionPair::new(1, &[1.0], &[0.0, 3.1, 0.0, 3.1, 0.0, 3.1], &[0.1], 0.1, false);
        let m1 = w.learn(&pair);
        assert!(m1.validate().is_ok());
        assert_eq!(m1.iteration, 1);
        assert_eq!(m1.generation, cfg.world_model.generations as u64);
        assert!(m1.mse.is_finite() && m1.mse >= 0.0);
    }
}
