//! Every topic of the mechanism (Fig. 1's arrows): service name, payload type, who subscribes,
//! and how many samples are kept. One table; the transport (`mdb_node::transport`) opens
//! services from it and nothing else.

use crate::messages::*;
use crate::role::Role::{self, *};
use std::marker::PhantomData;

/// A topic: service name, payload type, who listens, and how many samples are kept.
pub struct Topic<T> {
    pub name: &'static str,
    /// Who sends on it (a bridge between hosts forwards a topic toward the hosts of its
    /// subscribers from the host of its publisher).
    pub publishers: &'static [Role],
    pub subscribers: &'static [Role],
    /// Samples a subscriber can hold before the oldest is overwritten.
    pub buffer: usize,
    /// Samples a late-joining subscriber receives on connection.
    pub history: usize,
    _payload: PhantomData<fn() -> T>,
}

impl<T> Topic<T> {
    const fn new(
        name: &'static str,
        publishers: &'static [Role],
        subscribers: &'static [Role],
        buffer: usize,
        history: usize,
    ) -> Self {
        Self { name, publishers, subscribers, buffer, history, _payload: PhantomData }
    }
}

/// environment → strategy evolver: what the robot senses before strategy k.
pub const PERCEPTION: Topic<Perception> =
    Topic::new("perception", &[Environment], &[StrategyEvolver, Orchestrator], 64, 1);
/// environment → model evolvers (their short-term memories): pair k; and the strategy
/// evolver, which scores strategies by it in the model-free baselines.
pub const PAIRS: Topic<ActionPerceptionPair> =
    Topic::new("pairs", &[Environment], &[WorldEvolver, InternalEvolver, StrategyEvolver, Orchestrator], 64, 1);
/// world evolver → strategy evolver: Current World Model.
pub const WORLD_MODEL: Topic<CurrentModel> =
    Topic::new("world-model", &[WorldEvolver], &[StrategyEvolver, Orchestrator], 64, 1);
/// internal evolver → strategy evolver: Current Internal Model.
pub const INTERNAL_MODEL: Topic<CurrentModel> =
    Topic::new("internal-model", &[InternalEvolver], &[StrategyEvolver, Orchestrator], 64, 1);
/// strategy evolver → environment (effectors): Current Strategy.
pub const STRATEGY: Topic<CurrentStrategy> =
    Topic::new("strategy", &[StrategyEvolver], &[Environment, Orchestrator], 64, 1);
/// environment → orchestrator: efficiency and trajectory, for the records only.
pub const EPISODE: Topic<EpisodeReport> = Topic::new("episode", &[Environment], &[Orchestrator], 64, 0);
/// orchestrator → everyone.
pub const CONTROL: Topic<Control> =
    Topic::new("control", &[Orchestrator], &[Environment, WorldEvolver, InternalEvolver, StrategyEvolver], 16, 1);
/// everyone → orchestrator.
pub const STATUS: Topic<Status> =
    Topic::new("status", &[Environment, WorldEvolver, InternalEvolver, StrategyEvolver], &[Orchestrator], 256, 0);
