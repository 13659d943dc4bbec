//! The process loop of a model evolver (world or internal), for any transport: resume from
//! the checkpoint and the pair log, publish the current model when the orchestrator says
//! `Run` (the initial one, or the last one after a restart), then one current model per
//! action-perception pair, checkpointing every [`LOCK_STEP_SAVE`] and when it stops. The evolvers' cores implement [`Learner`].

use crate::checkpoint::RunFiles;
use crate::error::RoleError;
use crate::shell::Shell;
use crate::transport::{Inlet, Outlet, Wake};
use iceoryx2::prelude::Service;
use mdb_experiment::{Config, Cycle};
use mdb_wire::messages::{CurrentModel, RoleState};
use mdb_wire::topics::{self, Topic};
use mdb_wire::{ActionPerceptionPair, Role, StoredPair};
use std::path::Path;
use std::time::{Duration, Instant};

/// What the process loop needs of a model evolver's core.
pub trait Learner {
    /// Everything the core must remember to resume.
    type State;
    /// A new pair: the next current model (Sec. 3) — it enters the short-term memory, then
    /// the lock-step cycle's generations.
    fn learn(&mut self, pair: &ActionPerceptionPair) -> CurrentModel {
        self.push(pair);
        self.evolve(self.generations())
    }
    /// A new pair enters the short-term memory, without evolving.
    fn push(&mut self, pair: &ActionPerceptionPair);
    /// `generations` more against the short-term memory as it is.
    fn evolve(&mut self, generations: usize) -> CurrentModel;
    /// Generations evolved per pair in the lock-step cycle (what the concurrent one publishes
    /// after).
    fn generations(&self) -> usize;
    fn current(&self) -> CurrentModel;
    /// The iteration of the last pair learnt.
    fn iteration(&self) -> u64;
    fn generation(&self) -> u64;
    fn state(&self) -> &Self::State;
    fn restore(&mut self, state: Self::State) -> Result<(), RoleError>;
    /// Writes the state as `role`'s checkpoint. [`learner_newtype!`] implements this and
    /// [`Learner::load`] in the role's own crate, so that the state's encoding is compiled
    /// there once, optimised as that crate is, and not again in each crate that runs the
    /// process loop (the orchestrator, for its in-process roles).
    fn save(&self, files: RunFiles, role: Role) -> Result<(), RoleError>;
    /// `role`'s checkpoint, if there is one.
    fn load(files: RunFiles, role: Role) -> Result<Option<Self::State>, RoleError>;
}

/// Implements [`Learner`] for a newtype over a core whose methods have the trait's names
/// (`mdb_core::ModelEvolver`): `learner_newtype!(WorldEvolver, ModelEvolverState, "model-evolver",
/// "the world evolver's checkpoint")`. Both model evolvers wrap the same core this way.
#[macro_export]
macro_rules! learner_newtype {
    ($t:ty, $state:ty, $kind:literal, $what:literal) => {
        impl $crate::learner::Learner for $t {
            type State = $state;
            fn learn(&mut self, pair: &$crate::wire::ActionPerceptionPair) -> $crate::wire::CurrentModel {
                self.0.learn_in(pair, $crate::learner::cores(), $crate::learner::side_by_side)
            }
            fn push(&mut self, pair: &$crate::wire::ActionPerceptionPair) {
                self.0.push(pair)
            }
            fn evolve(&mut self, generations: usize) -> $crate::wire::CurrentModel {
                self.0.evolve(generations)
            }
            fn generations(&self) -> usize {
                self.0.generations()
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
            fn save(
                &self,
                files: $crate::checkpoint::RunFiles,
                role: $crate::wire::Role,
            ) -> Result<(), $crate::RoleError> {
                Ok(files.save(role, $kind, self.0.state())?)
            }
            fn load(
                files: $crate::checkpoint::RunFiles,
                role: $crate::wire::Role,
            ) -> Result<Option<$state>, $crate::RoleError> {
                Ok(files.load(role, $kind)?)
            }
        }
    };
}

/// Restores the role's checkpoint in `run_dir`, if there is one (a checkpoint that cannot be
/// read is an error, and is left as it is). Returns whether one was found.
pub fn restore<L: Learner>(learner: &mut L, files: RunFiles, role: Role) -> Result<bool, RoleError> {
    match L::load(files, role)? {
        Some(state) => {
            learner.restore(state)?;
            Ok(true)
        }
        None => Ok(false),
    }
}

/// Learns every pair of the run's pair log after the learner's iteration, up to and including
/// `until` (what happened while this role was down), and returns the model of each.
pub fn catch_up<L: Learner>(learner: &mut L, files: RunFiles, until: u64) -> Result<Vec<CurrentModel>, RoleError> {
    let pairs: Vec<StoredPair> = files.read_pairs()?;
    let from = learner.iteration();
    Ok(pairs
        .iter()
        .filter(|p| p.iteration > from && p.iteration <= until)
        .map(|p| learner.learn(&p.to_message()))
        .collect())
}

/// Saves the learner's state as the role's checkpoint.
pub fn save<L: Learner>(learner: &L, files: RunFiles, role: Role) -> Result<(), RoleError> {
    learner.save(files, role)
}

/// The CPUs this process may use: the pieces a lock-step model evolver's work is shared into
/// (its bootstrap members; the other roles wait for it meanwhile).
pub fn cores() -> usize {
    // Asked once: on Linux the answer reads the affinity and the cgroup's quota.
    static CORES: std::sync::OnceLock<usize> = std::sync::OnceLock::new();
    *CORES.get_or_init(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
}

/// Runs pieces of work side by side, the first on this thread and each other on its own, and
/// returns when all are done.
pub fn side_by_side(parts: Vec<Box<dyn FnOnce() + Send + '_>>) {
    std::thread::scope(|s| {
        let mut parts = parts.into_iter();
        let first = parts.next();
        for p in parts {
            s.spawn(p);
        }
        if let Some(p) = first {
            p();
        }
    })
}

/// How often a free-running evolver tells its status and saves its checkpoint (it evolves
/// thousands of generations a second; each pair is checkpointed at once anyway). The strategy
/// evolver's free loop uses the same.
pub const CONCURRENT_STATUS: Duration = Duration::from_millis(100);
pub const CONCURRENT_SAVE: Duration = Duration::from_millis(500);

/// How often a lock-step model evolver saves its checkpoint, and when it stops. Between
/// saves nothing is lost: every pair is in the pair log, and a restarted evolver learns the
/// ones after its checkpoint again, to the same models (at most this long's work). Saving
/// after every pair cost the world evolver a third of its time.
pub const LOCK_STEP_SAVE: Duration = Duration::from_secs(1);

/// What both process loops of a model evolver work with.
struct Ports<'a, S: Service> {
    pairs: Inlet<S, ActionPerceptionPair>,
    out: Outlet<S, CurrentModel>,
    role: Role,
    files: Option<RunFiles<'a>>,
    peer_timeout: Duration,
}

impl<S: Service> Ports<'_, S> {
    /// Learns, from the log, the pairs after the learner's iteration up to `until` (what
    /// happened while this role was down or stopped), sending the model of each (the records
    /// need the model of every iteration).
    fn catch_up<L: Learner>(&self, learner: &mut L, until: u64) -> Result<(), RoleError> {
        if let Some(files) = self.files {
            for m in catch_up(learner, files, until)? {
                self.out.send(&m)?;
            }
        }
        Ok(())
    }
    /// The orchestrator said `Run`: catch up with the whole log, save, send the current model.
    fn start<L: Learner>(&self, learner: &mut L) -> Result<(), RoleError> {
        self.catch_up(learner, u64::MAX)?;
        self.save(learner)?;
        Ok(self.out.send(&learner.current())?)
    }
    fn save<L: Learner>(&self, learner: &L) -> Result<(), RoleError> {
        self.files.map_or(Ok(()), |files| save(learner, files, self.role))
    }
}

/// Serves models on `topic` until shut down: one per pair (lock-step), or, in the concurrent
/// cycle, without pause (Sec. 3: "each moment of time selects the best one"), sent at most
/// every `publish_seconds`. Resumes from the role's checkpoint in `run_dir`, if any.
pub fn serve<S: Service, L: Learner>(
    mut shell: Shell<S>,
    mut learner: L,
    topic: &Topic<CurrentModel>,
    cfg: &Config,
    run_dir: Option<&Path>,
) -> Result<(), RoleError> {
    let role = shell.ep.role();
    let files = run_dir.map(|dir| RunFiles::create(dir, cfg)).transpose()?;
    if let Some(files) = files {
        restore(&mut learner, files, role)?;
    }
    let ports = Ports {
        pairs: shell.ep.subscriber(&topics::PAIRS)?,
        out: shell.ep.publisher(topic)?,
        role,
        files,
        peer_timeout: Duration::from_secs_f32(cfg.timeouts.peer_seconds),
    };
    let concurrent = (cfg.cycle == Cycle::Concurrent).then(|| Duration::from_secs_f32(cfg.publish_seconds));
    shell.report(RoleState::Ready, learner.iteration(), learner.generation(), 0, 0)?;
    match concurrent {
        Some(publish) if learner.generations() > 0 => {
            serve_concurrent(shell, learner, ports, publish, Budget::new(cfg.think_steps))
        }
        _ => serve_lock_step(shell, learner, ports),
    }
}

/// The concurrent cycle's thinking budget (`think_steps`): the steps a role evolves for each
/// new input before it rests until the next; 0 is without bound.
#[derive(Debug, Clone, Copy)]
pub struct Budget {
    per_input: u32,
    steps: u32,
}

impl Budget {
    pub fn new(per_input: u32) -> Self {
        Self { per_input, steps: 0 }
    }
    /// A new input came: the budget is whole again.
    pub fn input(&mut self) {
        self.steps = 0;
    }
    pub fn step(&mut self) {
        self.steps += 1;
    }
    /// No step is left for the inputs so far.
    pub fn spent(&self) -> bool {
        self.per_input > 0 && self.steps >= self.per_input
    }
}

/// The concurrent cycle: new pairs enter the short-term memory between generations, which
/// go on in steps of `generations()`; the current model is sent at most every `publish`. A
/// role waits (sleeps in its inbox) until the first pair, and, with `think` steps per pair
/// (`think_steps`; 0: without pause), after that many steps until the next.
fn serve_concurrent<S: Service, L: Learner>(
    mut shell: Shell<S>,
    mut learner: L,
    mut ports: Ports<'_, S>,
    publish: Duration,
    mut think: Budget,
) -> Result<(), RoleError> {
    let every = learner.generations();
    let mut sent = Instant::now();
    let mut started = false;
    let mut saved = Instant::now();
    let mut told = Instant::now() - CONCURRENT_STATUS;
    loop {
        let idle = !started || learner.iteration() == 0 || think.spent();
        if shell.wait(if idle { ports.peer_timeout } else { Duration::ZERO })? == Wake::Terminate {
            // What arrived before the end goes into the memory that is saved.
            for p in ports.pairs.drain()? {
                if started && p.iteration == learner.iteration() + 1 {
                    learner.push(&p);
                }
            }
            break;
        }
        if !started {
            if shell.last_iteration().is_none() {
                continue;
            }
            started = true;
            ports.start(&mut learner)?;
        }
        if shell.take_resync() {
            ports.out.resync()?;
        }
        let mut fresh = false;
        for p in ports.pairs.drain()? {
            if p.iteration <= learner.iteration() {
                continue;
            }
            if p.iteration > learner.iteration() + 1 {
                ports.catch_up(&mut learner, p.iteration - 1)?;
            }
            learner.push(&p);
            fresh = true;
        }
        if fresh {
            think.input();
        }
        if learner.iteration() == 0 || think.spent() {
            let invalid = ports.pairs.invalid() + shell.invalid_control();
            let (it, g) = (learner.iteration(), learner.generation());
            shell.report(RoleState::Waiting, it, g, Role::Environment.bit(), invalid)?;
            continue;
        }
        let m = learner.evolve(every);
        think.step();
        // The last model before a rest is sent whatever the clock says.
        if fresh || sent.elapsed() >= publish || think.spent() {
            ports.out.send(&m)?;
            sent = Instant::now();
        }
        if fresh || saved.elapsed() >= CONCURRENT_SAVE {
            ports.save(&learner)?;
            saved = Instant::now();
        }
        if told.elapsed() >= CONCURRENT_STATUS {
            told = Instant::now();
            let invalid = ports.pairs.invalid() + shell.invalid_control();
            shell.report(RoleState::Working, learner.iteration(), learner.generation(), 0, invalid)?;
        }
    }
    ports.save(&learner)?;
    let invalid = ports.pairs.invalid() + shell.invalid_control();
    Ok(shell.report(RoleState::Done, learner.iteration(), learner.generation(), 0, invalid)?)
}

/// The lock-step cycle: one current model per pair.
fn serve_lock_step<S: Service, L: Learner>(
    mut shell: Shell<S>,
    mut learner: L,
    mut ports: Ports<'_, S>,
) -> Result<(), RoleError> {
    let mut started = false;
    let mut since = Instant::now();
    let mut saved = Instant::now();
    loop {
        if shell.wait(ports.peer_timeout)? == Wake::Terminate {
            ports.save(&learner)?;
            break;
        }
        if !started {
            if shell.last_iteration().is_none() {
                continue;
            }
            started = true;
            since = Instant::now();
            ports.start(&mut learner)?;
        }
        if shell.take_resync() {
            ports.out.resync()?;
        }
        for p in ports.pairs.drain()? {
            if p.iteration <= learner.iteration() {
                continue; // a pair already learnt (a repeated sample after a restart)
            }
            shell.report(RoleState::Working, p.iteration, learner.generation(), 0, ports.pairs.invalid())?;
            if p.iteration > learner.iteration() + 1 {
                ports.catch_up(&mut learner, p.iteration - 1)?;
            }
            let m = learner.learn(&p);
            ports.out.send(&m)?;
            if saved.elapsed() >= LOCK_STEP_SAVE {
                ports.save(&learner)?;
                saved = Instant::now();
            }
            since = Instant::now();
        }
        let late =
            since.elapsed() > ports.peer_timeout && shell.last_iteration().is_some_and(|l| learner.iteration() < l);
        let state = if late { RoleState::PeerLate } else { RoleState::Waiting };
        let invalid = ports.pairs.invalid() + shell.invalid_control();
        shell.report(state, learner.iteration(), learner.generation(), Role::Environment.bit(), invalid)?;
    }
    let invalid = ports.pairs.invalid() + shell.invalid_control();
    Ok(shell.report(RoleState::Done, learner.iteration(), learner.generation(), 0, invalid)?)
}
