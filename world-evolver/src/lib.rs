//! The World Model Evolver of Fig. 1: it evolves world models W, networks that predict the
//! sensed values s(t+1) from the sensed values s(t) and the strategy A(t) (Sec. 4.2: 7 inputs,
//! the distance and the six phases; one output, the predicted distance; Sec. 4.3: distance,
//! angle and amplitude of turn in, distance and angle out), against its short-term memory.
//!
//! What this crate owns: what a world model learns from a pair ([`row`]), its random stream,
//! its memory as the experiment configures it (FIFO or forgetting, the ensemble or the
//! bootstrap of model memories), and its process ([`run`]). The evolution itself is the
//! core's ([`mdb_core::ModelEvolver`]); the process loop is the node's
//! ([`mdb_node::learner::serve`]).

use iceoryx2::prelude::Service;
use mdb_core::codec::encode_sensed;
use mdb_core::model::ModelEvolverState;
use mdb_core::{Codec, ModelError, ModelEvolver, ShortTermMemory};
use mdb_experiment::{Config, Stream};
use mdb_node::learner::serve;
use mdb_node::{RoleError, Shell};
use mdb_wire::messages::ModelKind;
use mdb_wire::{topics, Role, StoredPair};
use std::path::Path;

/// A training row of the world model: (s(t), A(t)) → s(t+1), in network units.
pub fn row(c: &Codec, p: &StoredPair, x: &mut [f32], y: &mut [f32]) {
    c.world_input(&p.before, &p.genes, x);
    encode_sensed(c.task, &p.after, y);
}

/// The world-model evolver of a run.
pub struct WorldEvolver(pub ModelEvolver);

impl WorldEvolver {
    /// A random initial population (the paper: "the contents of these memories are random
    /// for the first iteration").
    pub fn new(cfg: &Config) -> Result<Self, ModelError> {
        ModelEvolver::network(
            ModelKind::World,
            Codec::of(cfg),
            &cfg.world_layers(),
            &cfg.world_model,
            ShortTermMemory::of(cfg),
            cfg.stream(Stream::World),
            row,
        )
        .map(Self)
    }
}

mdb_node::learner_newtype!(WorldEvolver, ModelEvolverState, "model-evolver", "the world evolver's checkpoint");

/// Joins the run `prefix` and serves world models until shut down.
pub fn run<S: Service>(cfg: &Config, prefix: &str, run_dir: Option<&Path>) -> Result<(), RoleError> {
    let shell = Shell::<S>::open(Role::WorldEvolver, prefix)?;
    let evolver = WorldEvolver::new(cfg).map_err(|e| RoleError::core("the world model", e))?;
    serve(shell, evolver, &topics::WORLD_MODEL, cfg, run_dir)
}

#[cfg(test)]
mod tests {
    use super::*;
    use mdb_node::learner::Learner;
    use mdb_wire::{ActionPerceptionPair, CurrentModel, Task, Validate};

    #[test]
    fn learns_from_pairs_and_publishes_valid_models_of_the_papers_shape() {
        let cfg = Config::paper(Task::Walk);
        let mut w = WorldEvolver::new(&cfg).unwrap();
        let m0 = w.current();
        assert_eq!((m0.iteration, m0.layers(), m0.weights().len()), (0, vec![7, 4, 4, 1], 57));
        let pair = ActionPerceptionPair::new(1, &[1.0], &[0.0, 3.1, 0.0, 3.1, 0.0, 3.1], &[0.1], 0.1, false);
        let m1 = w.learn(&pair);
        assert!(m1.validate().is_ok());
        assert_eq!(m1.iteration, 1);
        assert_eq!(m1.generation, cfg.world_model.generations as u64);
        assert!(m1.mse.is_finite() && m1.mse >= 0.0);
    }

    /// The process loop's resume: a checkpoint after pair 3, pairs 4 and 5 in the log
    /// meanwhile: the restarted evolver is where a never-interrupted one is; a truncated
    /// checkpoint is refused naming the file, and left as it is.
    #[test]
    fn a_restarted_evolver_resumes_from_its_checkpoint_and_the_pair_log() {
        use mdb_node::checkpoint;
        let cfg = Config::paper(Task::Walk);
        let dir = std::env::temp_dir().join(format!("mdb-world-resume-{}", std::process::id()));
        std::fs::create_dir_all(dir.join("checkpoints")).unwrap();
        let files = checkpoint::RunFiles::new(&dir, &cfg);
        let log = files.pairs_log();
        let _ = std::fs::remove_file(&log);
        let pairs: Vec<ActionPerceptionPair> = (1..=5u64)
            .map(|k| {
                ActionPerceptionPair::new(
                    k,
                    &[1.0],
                    &[k as f32, 1.0, 2.0, 3.0, 4.0, 5.0],
                    &[0.1 * k as f32],
                    0.1 * k as f32,
                    false,
                )
            })
            .collect();
        let mut straight = WorldEvolver::new(&cfg).unwrap();
        let expected: Vec<CurrentModel> = pairs.iter().map(|p| straight.learn(p)).collect();
        let mut first = WorldEvolver::new(&cfg).unwrap();
        for p in &pairs[..3] {
            first.learn(p);
        }
        mdb_node::learner::save(&first, files, Role::WorldEvolver).unwrap();
        for p in &pairs {
            checkpoint::append_pair(&log, files.experiment, &StoredPair::from(p)).unwrap();
        }
        let mut again = WorldEvolver::new(&cfg).unwrap();
        assert!(mdb_node::learner::restore(&mut again, files, Role::WorldEvolver).unwrap());
        let published = mdb_node::learner::catch_up(&mut again, files, u64::MAX).unwrap();
        assert_eq!(published, expected[3..5], "every caught-up model is published");
        assert_eq!(again.current(), expected[4], "resumed + caught up = never interrupted");
        let ck = files.checkpoint(Role::WorldEvolver);
        let bytes = std::fs::read(&ck).unwrap();
        std::fs::write(&ck, &bytes[..bytes.len() / 2]).unwrap();
        let err = mdb_node::learner::restore(&mut WorldEvolver::new(&cfg).unwrap(), files, Role::WorldEvolver)
            .unwrap_err()
            .to_string();
        assert!(err.contains("world-evolver.ckpt") && err.contains("truncated"), "{err}");
        assert_eq!(std::fs::read(&ck).unwrap().len(), bytes.len() / 2);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
