//! The World Model Evolver of Fig. 1: it evolves world models W, networks that predict the
//! sensed values s(t+1) from the sensed values s(t) and the strategy A(t) (Sec. 4.2: 7 inputs,
//! the distance and the six phases; one output, the predicted distance; Sec. 4.3: distance,
//! angle and amplitude of turn in, distance and angle out), against its short-term memory.
//!
//! What this crate owns: what a world model learns from a pair ([`row`]), its random stream,
//! its memory as the experiment configures it (a FIFO, emptied by `clear-memory`, the ensemble or the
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
    /// for the first iteration"); with `[restarts]`, the fresh memories of every later start too.
    pub fn new(cfg: &Config) -> Result<Self, ModelError> {
        ModelEvolver::with_starts(cfg, |cfg| {
            ModelEvolver::network(
                ModelKind::World,
                Codec::of(cfg),
                &cfg.world_layers(),
                &cfg.world_model,
                ShortTermMemory::of(cfg),
                cfg.stream(Stream::World),
                row,
            )
        })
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

    /// The default walk's recorded life (seed 1, 60 iterations, `tests/golden/`): its pairs
    /// learnt again give the models it published, to the bit. A faster world evolver must
    /// stay this exact.
    #[test]
    fn the_recorded_default_life_gives_its_recorded_models_to_the_bit() {
        let life = mdb_tests::recorded_walk("walk-seed1-60-iterations.csv");
        let mut w = WorldEvolver::new(&Config::default_experiment(Task::Walk)).unwrap();
        for (k, pair) in life.pairs.iter().enumerate() {
            let m = w.learn(pair);
            assert_eq!(m.mse.to_bits(), life.mse[k].to_bits(), "iteration {}: {} vs {}", k + 1, m.mse, life.mse[k]);
            assert_eq!(m.generation, life.generation[k], "iteration {}", k + 1);
        }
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
    /// A life of two starts of 3 (`[restarts]`): up to the turn it is the life of one; the
    /// model of iteration 3 (the one strategy 4 is evolved on) is the fresh memory's, drawn
    /// from start 1's seed; the model of iteration 6 is the first start's as it stood at its
    /// end, because its best pair had the lower internal state. Killed in the second start, the
    /// evolver resumes from its checkpoint (which holds the first start's memories) and the
    /// pair log to the same models; a checkpoint of a life of one start is refused.
    #[test]
    fn a_life_of_two_starts_goes_on_from_the_start_with_the_better_episode() {
        use mdb_experiment::config::ModelConfig;
        use mdb_experiment::Restarts;
        use mdb_node::checkpoint;
        let one = Config::paper(Task::Walk);
        let cfg = Config {
            restarts: Restarts { starts: 2, length: 3, ..Restarts::default() },
            iterations: 10,
            ..one.clone()
        };
        // The first start's pairs reach 0.2 m, the second's 0.4 m at best.
        let pairs: Vec<ActionPerceptionPair> = (1..=8u64)
            .map(|k| {
                let d = if k <= 3 { 0.1 + 0.1 * k as f32 } else { 0.4 + 0.01 * k as f32 };
                ActionPerceptionPair::new(k, &[1.0], &[k as f32, 1.0, 2.0, 3.0, 4.0, 5.0], &[d], d, false)
            })
            .collect();
        let (mut two, mut single) = (WorldEvolver::new(&cfg).unwrap(), WorldEvolver::new(&one).unwrap());
        let models: Vec<CurrentModel> = pairs.iter().map(|p| two.learn(p)).collect();
        let alone: Vec<CurrentModel> = pairs[..3].iter().map(|p| single.learn(p)).collect();
        assert_eq!(models[..2], alone[..2], "the first start is the life of one");
        let fresh = WorldEvolver::new(&cfg.for_start(1)).unwrap().current();
        assert_eq!((models[2].iteration, models[2].weights()), (3, fresh.weights()), "start 1: fresh memories");
        assert_ne!(fresh.weights(), alone[0].weights(), "drawn from another seed");
        assert_eq!((models[5].iteration, models[5].weights()), (6, alone[2].weights()), "back to start 0's end");
        assert_eq!((models[5].mse, models[5].generation), (alone[2].mse, alone[2].generation));
        assert_ne!(models[6].weights(), models[5].weights(), "and on from there");

        let dir = std::env::temp_dir().join(format!("mdb-world-starts-{}", std::process::id()));
        std::fs::create_dir_all(dir.join("checkpoints")).unwrap();
        let files = checkpoint::RunFiles::new(&dir, &cfg);
        let _ = std::fs::remove_file(files.pairs_log());
        let mut killed = WorldEvolver::new(&cfg).unwrap();
        for p in &pairs[..4] {
            killed.learn(p);
        }
        mdb_node::learner::save(&killed, files, Role::WorldEvolver).unwrap();
        for p in &pairs {
            checkpoint::append_pair(&files.pairs_log(), files.experiment, &StoredPair::from(p)).unwrap();
        }
        let mut again = WorldEvolver::new(&cfg).unwrap();
        assert!(mdb_node::learner::restore(&mut again, files, Role::WorldEvolver).unwrap());
        let published = mdb_node::learner::catch_up(&mut again, files, u64::MAX).unwrap();
        assert_eq!(published, models[4..], "resumed in the second start: the same turn, the same models");
        let err = single.restore(two.state().clone()).unwrap_err().to_string();
        assert!(err.contains("2 starts") && err.contains("1"), "{err}");
        // A checkpoint whose current memories fit but whose kept start does not is refused too.
        let other = Config { world_model: ModelConfig { hidden: vec![3], ..cfg.world_model.clone() }, ..cfg.clone() };
        let mut small = WorldEvolver::new(&other).unwrap();
        let mut mixed = killed.state().clone();
        (mixed.population, mixed.members) = (small.state().population.clone(), small.state().members.clone());
        let err = small.restore(mixed).unwrap_err().to_string();
        assert!(err.contains("genes per individual"), "{err}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
