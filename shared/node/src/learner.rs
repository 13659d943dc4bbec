//! The process loop of a model evolver (world or internal), for any transport: resume from
//! the checkpoint and the pair log, publish the current model when the orchestrator says
//! `Run` (the initial one, or the last one after a restart), then one current model per
//! action-perception pair, checkpointing each. The evolvers' cores implement [`Learner`].

use crate::checkpoint;
use crate::error::RoleError;
use crate::shell::Shell;
use crate::transport::Wake;
use iceoryx2::prelude::Service;
use mdb_wire::messages::{CurrentModel, RoleState};
use mdb_wire::topics::{self, Topic};
use mdb_wire::{ActionPerceptionPair, Role, StoredPair};
use serde::{de::DeserializeOwned, Serialize};
use std::path::Path;
use std::time::{Duration, Instant};

/// What the process loop needs of a model evolver's core.
pub trait Learner {
    /// Everything the core must remember to resume.
    type State: Serialize + DeserializeOwned;
    /// The checkpoint kind of that state.
    const CHECKPOINT: &'static str;
    /// A new pair: the next current model (Sec. 3).
    fn learn(&mut self, pair: &ActionPerceptionPair) -> CurrentModel;
    fn current(&self) -> CurrentModel;
    /// The iteration of the last pair learnt.
    fn iteration(&self) -> u64;
    fn generation(&self) -> u64;
    fn state(&self) -> &Self::State;
    fn restore(&mut self, state: Self::State) -> Result<(), RoleError>;
}

/// Implements [`Learner`] for a newtype over a core whose methods have the trait's names
/// (`mdb_core::ModelEvolver`): `learner_newtype!(WorldEvolver, ModelEvolverState, "model-evolver",
/// "the world evolver's checkpoint")`. Both model evolvers wrap the same core this way.
#[macro_export]
macro_rules! learner_newtype {
    ($t:ty, $state:ty, $kind:literal, $what:literal) => {
        impl $crate::learner::Learner for $t {
            type State = $state;
            const CHECKPOINT: &'static str = $kind;
            fn learn(&mut self, pair: &$crate::wire::ActionPerceptionPair) -> $crate::wire::CurrentModel {
                self.0.learn(pair)
            }
            fn current(&self) -> $crate::wire::CurrentModel {
                self.0.current()
            }
            fn iteration(&self) -> u64 {
                self.0.iteration()
            }
            fn generation(&self) -> u64 {
                self.0.generation()
            }
            fn state(&self) -> &$state {
                self.0.state()
            }
            fn restore(&mut self, state: $state) -> Result<(), $crate::RoleError> {
                self.0.restore(state).map_err(|e| $crate::RoleError::core($what, e))
            }
        }
    };
}

/// Restores the role's checkpoint in `run_dir`, if there is one (a checkpoint that cannot be
/// read is an error, and is left as it is). Returns whether one was found.
pub fn restore<L: Learner>(learner: &mut L, run_dir: &Path, role: Role) -> Result<bool, RoleError> {
    match checkpoint::load::<L::State>(&checkpoint::path(run_dir, role), L::CHECKPOINT)? {
        Some(state) => {
            learner.restore(state)?;
            Ok(true)
        }
        None => Ok(false),
    }
}

/// Learns every pair of the run's pair log after the learner's iteration, up to and including
/// `until` (what happened while this role was down), and returns the model of each.
pub fn catch_up<L: Learner>(learner: &mut L, run_dir: &Path, until: u64) -> Result<Vec<CurrentModel>, RoleError> {
    let pairs: Vec<StoredPair> = checkpoint::read_pairs(&checkpoint::pairs_log(run_dir))?;
    let from = learner.iteration();
    Ok(pairs
        .iter()
        .filter(|p| p.iteration > from && p.iteration <= until)
        .map(|p| learner.learn(&p.to_message()))
        .collect())
}

/// Saves the learner's state as the role's checkpoint.
pub fn save<L: Learner>(learner: &L, run_dir: &Path, role: Role) -> Result<(), RoleError> {
    Ok(checkpoint::save(&checkpoint::path(run_dir, role), L::CHECKPOINT, learner.state())?)
}

/// Serves models on `topic` until shut down.
pub fn serve<S: Service, L: Learner>(
    mut shell: Shell<S>,
    mut learner: L,
    topic: &Topic<CurrentModel>,
    peer_timeout: Duration,
    run_dir: Option<&Path>,
) -> Result<(), RoleError> {
    let role = shell.ep.role();
    if let Some(dir) = run_dir {
        let ckpts = dir.join("checkpoints");
        std::fs::create_dir_all(&ckpts).map_err(|source| RoleError::Io { path: ckpts, action: "create", source })?;
        restore(&mut learner, dir, role)?;
    }
    let mut pairs = shell.ep.subscriber(&topics::PAIRS)?;
    let out = shell.ep.publisher(topic)?;
    shell.report(RoleState::Ready, learner.iteration(), learner.generation(), 0, 0)?;
    let mut started = false;
    let mut since = Instant::now();
    loop {
        if shell.wait(peer_timeout)? == Wake::Terminate {
            break;
        }
        if !started {
            if shell.last_iteration().is_none() {
                continue;
            }
            started = true;
            since = Instant::now();
            // Restarted: what happened while this role was down, each model published (the
            // records need the model of every iteration), then the current one.
            if let Some(dir) = run_dir {
                for m in catch_up(&mut learner, dir, u64::MAX)? {
                    out.send(&m)?;
                }
                save(&learner, dir, role)?;
            }
            out.send(&learner.current())?;
        }
        if shell.take_resync() {
            out.resync()?;
        }
        for p in pairs.drain()? {
            if p.iteration <= learner.iteration() {
                continue; // a pair already learnt (a repeated sample after a restart)
            }
            shell.report(RoleState::Working, p.iteration, learner.generation(), 0, pairs.invalid())?;
            if p.iteration > learner.iteration() + 1 {
                // Pairs were missed (this role was down or stopped): learn them from the log first.
                if let Some(dir) = run_dir {
                    for m in catch_up(&mut learner, dir, p.iteration - 1)? {
                        out.send(&m)?;
                    }
                }
            }
            let m = learner.learn(&p);
            out.send(&m)?;
            if let Some(dir) = run_dir {
                save(&learner, dir, role)?;
            }
            since = Instant::now();
        }
        let late = since.elapsed() > peer_timeout && shell.last_iteration().is_some_and(|l| learner.iteration() < l);
        let state = if late { RoleState::PeerLate } else { RoleState::Waiting };
        let invalid = pairs.invalid() + shell.invalid_control();
        shell.report(state, learner.iteration(), learner.generation(), Role::Environment.bit(), invalid)?;
    }
    Ok(shell.report(RoleState::Done, learner.iteration(), learner.generation(), 0, pairs.invalid())?)
}
