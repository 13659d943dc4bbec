//! The strategy evolver as a role of the cycle, in lock-step (for each iteration k, wait for
//! perception k and models k − 1, a baseline: pair k − 1, then publish strategy k) or free
//! (the concurrent cycle). A model evolver that stays silent longer than the peer timeout is
//! reported, and the strategy is evolved with the last models it sent.

use crate::{StrategyEvolver, StrategyEvolverState};
use iceoryx2::prelude::Service;
use mdb_experiment::{Config, Cycle};
use mdb_node::checkpoint::RunFiles;
use mdb_node::learner::{Budget, CONCURRENT_SAVE, CONCURRENT_STATUS};
use mdb_node::transport::{Inlet, Outlet};
use mdb_node::{RoleError, Shell, Wake};
use mdb_wire::messages::{CurrentModel, CurrentStrategy};
use mdb_wire::messages::{Perception, RoleState};
use mdb_wire::ActionPerceptionPair;
use mdb_wire::{topics, Role, StoredPair};
use std::collections::BTreeMap;
use std::path::Path;
use std::time::{Duration, Instant};

/// The checkpoint kind of the strategy evolver's state.
const CHECKPOINT: &str = "strategy-evolver";

/// Joins the run `prefix` as the strategy evolver and serves strategies until shut down.
pub fn run<S: Service>(cfg: &Config, prefix: &str, run_dir: Option<&Path>) -> Result<(), RoleError> {
    if !crate::direct::supports(cfg.mode) {
        return Err(RoleError::Usage(format!("mode {}: built without the `bo` feature", cfg.mode.name())));
    }
    let mut shell = Shell::<S>::open(Role::StrategyEvolver, prefix)?;
    let inlets = Inlets {
        perceptions: shell.ep.subscriber(&topics::PERCEPTION)?,
        worlds: shell.ep.subscriber(&topics::WORLD_MODEL)?,
        internals: shell.ep.subscriber(&topics::INTERNAL_MODEL)?,
        pairs: shell.ep.subscriber(&topics::PAIRS)?,
        rejected: 0,
    };
    let out = shell.ep.publisher(&topics::STRATEGY)?;
    let mut core = StrategyEvolver::new(cfg);
    let files = run_dir.map(|d| RunFiles::create(d, cfg)).transpose()?;
    if let Some(files) = files {
        if let Some(state) = files.load::<StrategyEvolverState>(Role::StrategyEvolver, CHECKPOINT)? {
            let path = files.checkpoint(Role::StrategyEvolver);
            core.restore(state).map_err(|e| RoleError::core(format!("checkpoint {}", path.display()), e))?;
        }
        if core.observes_pairs() {
            // A baseline killed between a trial and its score finds the score in the log (and
            // so does the mechanism the outcome it explores on).
            for p in files.read_pairs()? {
                core.observe(&p, false);
            }
        }
    }
    shell.report(RoleState::Ready, core.state().iteration, generation(&core), 0, 0)?;
    let timeout = Duration::from_secs_f32(cfg.timeouts.peer_seconds);
    let role = Served { shell, inlets, out, core, files, timeout };
    match cfg.cycle {
        Cycle::LockStep => run_lock_step(role),
        Cycle::Concurrent => {
            run_concurrent(role, Duration::from_secs_f32(cfg.publish_seconds), Budget::new(cfg.think_steps))
        }
    }
}

fn generation(core: &StrategyEvolver) -> u64 {
    core.state().population.generation()
}

/// What the strategy evolver listens to, and the models it had to drop.
struct Inlets<S: Service> {
    perceptions: Inlet<S, Perception>,
    worlds: Inlet<S, CurrentModel>,
    internals: Inlet<S, CurrentModel>,
    pairs: Inlet<S, ActionPerceptionPair>,
    rejected: u64,
}

impl<S: Service> Inlets<S> {
    /// Takes in the models and (when the core watches outcomes) the pairs that arrived, and
    /// returns the perceptions.
    fn take_in(&mut self, core: &mut StrategyEvolver) -> Result<Vec<Perception>, RoleError> {
        for m in self.worlds.drain()?.iter().chain(self.internals.drain()?.iter()) {
            if let Err(err) = core.set_model(m) {
                self.rejected += 1;
                eprintln!("strategy-evolver: dropped a model: {err}");
            }
        }
        let observes = core.observes_pairs();
        for p in self.pairs.drain()?.iter().filter(|_| observes) {
            core.observe(&StoredPair::from(p), p.stale == 1);
        }
        Ok(self.perceptions.drain()?)
    }
    /// Messages refused so far, the shell's control included.
    fn invalid(&self, shell: &Shell<S>) -> u64 {
        self.perceptions.invalid()
            + self.worlds.invalid()
            + self.internals.invalid()
            + self.pairs.invalid()
            + self.rejected
            + shell.invalid_control()
    }
}

/// The role, joined and restored, ready for its loop.
struct Served<'a, S: Service> {
    shell: Shell<S>,
    inlets: Inlets<S>,
    out: Outlet<S, CurrentStrategy>,
    core: StrategyEvolver,
    files: Option<RunFiles<'a>>,
    timeout: Duration,
}

/// Saves the strategy evolver's checkpoint, if the run has a directory.
fn save(files: Option<RunFiles>, core: &StrategyEvolver) -> Result<(), RoleError> {
    Ok(files.map_or(Ok(()), |f| f.save(Role::StrategyEvolver, CHECKPOINT, core.state()))?)
}

/// Once the orchestrator has said `Run`, the strategies saved last go out again: a restarted
/// or resumed environment may still be waiting for one. Not before: the orchestrator says
/// `Run` once every role is ready, and so subscribed, while a strategy sent earlier can
/// reach no one (iceoryx2 hands a late subscriber the history only at the next send; a
/// resumed life then waited for ever, the environment on strategy k, this role on
/// perception k).
fn resend_saved<S: Service>(
    resent: &mut bool,
    shell: &Shell<S>,
    core: &StrategyEvolver,
    out: &Outlet<S, CurrentStrategy>,
) -> Result<(), RoleError> {
    if !*resent && shell.last_iteration().is_some() {
        *resent = true;
        for last in &core.state().last {
            out.send(&last.message())?;
        }
    }
    Ok(())
}

/// The lock-step cycle: strategy k from perception k and models k − 1 (a baseline: pair
/// k − 1). A model evolver silent longer than the peer timeout is reported, and the strategy
/// is evolved with the last models it sent.
fn run_lock_step<S: Service>(role: Served<'_, S>) -> Result<(), RoleError> {
    let Served { mut shell, mut inlets, out, mut core, files, timeout } = role;
    let mut pending: BTreeMap<u64, Perception> = BTreeMap::new();
    let mut waiting_since = Instant::now();
    let mut resent = false;
    loop {
        if shell.wait(timeout)? == Wake::Terminate {
            break;
        }
        resend_saved(&mut resent, &shell, &core, &out)?;
        if shell.take_resync() {
            out.resync()?;
        }
        for p in inlets.take_in(&mut core)? {
            if p.iteration > core.state().iteration {
                pending.insert(p.iteration, p);
            }
        }
        let invalid = inlets.invalid(&shell);
        // Strategy k needs perception k and models k - 1 (a baseline: pair k - 1).
        let mut state = RoleState::Waiting;
        let mut waiting_on = Role::Environment.bit();
        if let Some((&k, p)) = pending.iter().next() {
            let late = waiting_since.elapsed() > timeout;
            let go = if core.uses_models() {
                let (w, i) = core.model_iterations();
                let fresh = w.is_some_and(|w| w + 1 >= k) && i.is_some_and(|i| i + 1 >= k);
                waiting_on = if w.is_none_or(|w| w + 1 < k) { Role::WorldEvolver.bit() } else { 0 }
                    | if i.is_none_or(|i| i + 1 < k) { Role::InternalEvolver.bit() } else { 0 };
                fresh || (w.is_some() && i.is_some() && late)
            } else {
                // A baseline's strategy k needs the score of strategy k - 1: pair k - 1.
                core.scored() + 1 >= k || late
            };
            if go {
                let p = *p;
                shell.report(RoleState::Working, k, generation(&core), 0, invalid)?;
                let s = core.propose(k, p.sensed()).map_err(|e| RoleError::core(format!("strategy {k}"), e))?;
                save(files, &core)?;
                out.send(&s)?;
                pending.remove(&k);
                waiting_since = Instant::now();
                waiting_on = Role::Environment.bit();
            } else if late {
                state = RoleState::PeerLate;
            }
        } else {
            waiting_since = Instant::now();
        }
        shell.report(state, core.state().iteration, generation(&core), waiting_on, invalid)?;
    }
    let invalid = inlets.invalid(&shell);
    Ok(shell.report(RoleState::Done, core.state().iteration, generation(&core), 0, invalid)?)
}

/// The concurrent cycle (Sec. 3: "when the agent needs one, provides it"): the strategy
/// memory evolves without pause against the newest models from the newest perception, and
/// the best strategy, evolved in steps of `strategy.generations` generations, is sent at most
/// every `publish` (at once for a new perception), named for the newest perception's
/// iteration (the environment walks the newest strategy it has). It waits (sleeps in its
/// inbox) until it has a perception and both models, and, with `think` steps per input
/// (`think_steps`; 0: without pause), after that many strategies until a new model or
/// perception comes.
fn run_concurrent<S: Service>(role: Served<'_, S>, publish: Duration, mut think: Budget) -> Result<(), RoleError> {
    let Served { mut shell, mut inlets, out, mut core, files, timeout } = role;
    let mut newest: Option<Perception> = None;
    let mut saved = Instant::now();
    let mut sent = Instant::now();
    let mut told = Instant::now() - CONCURRENT_STATUS;
    let mut resent = false;
    loop {
        let (w, i) = core.model_iterations();
        let ready = newest.is_some() && w.is_some() && i.is_some() && !think.spent();
        if shell.wait(if ready { Duration::ZERO } else { timeout })? == Wake::Terminate {
            break;
        }
        resend_saved(&mut resent, &shell, &core, &out)?;
        if shell.take_resync() {
            out.resync()?;
        }
        let mut fresh = false;
        let models = core.model_generations();
        for p in inlets.take_in(&mut core)? {
            if newest.is_none_or(|n| p.iteration >= n.iteration) {
                fresh |= newest.is_none_or(|n| p.iteration > n.iteration);
                newest = Some(p);
            }
        }
        if fresh || core.model_generations() != models {
            think.input();
        }
        let invalid = inlets.invalid(&shell);
        let (w, i) = core.model_iterations();
        if think.spent() {
            let waiting_on = Role::WorldEvolver.bit() | Role::Environment.bit();
            shell.report(RoleState::Waiting, core.state().iteration, generation(&core), waiting_on, invalid)?;
            continue;
        }
        let Some(p) = newest.filter(|_| w.is_some() && i.is_some()) else {
            let waiting_on = if newest.is_none() { Role::Environment.bit() } else { 0 }
                | if w.is_none() { Role::WorldEvolver.bit() } else { 0 }
                | if i.is_none() { Role::InternalEvolver.bit() } else { 0 };
            shell.report(RoleState::Waiting, core.state().iteration, generation(&core), waiting_on, invalid)?;
            continue;
        };
        let s = core
            .propose(p.iteration, p.sensed())
            .map_err(|e| RoleError::core(format!("strategy {}", p.iteration), e))?;
        think.step();
        // The last strategy before a rest is sent whatever the clock says.
        if fresh || sent.elapsed() >= publish || think.spent() {
            out.send(&s)?;
            sent = Instant::now();
        }
        if saved.elapsed() >= CONCURRENT_SAVE {
            save(files, &core)?;
            saved = Instant::now();
        }
        if told.elapsed() >= CONCURRENT_STATUS {
            told = Instant::now();
            shell.report(RoleState::Working, core.state().iteration, generation(&core), 0, invalid)?;
        }
    }
    save(files, &core)?;
    let invalid = inlets.invalid(&shell);
    Ok(shell.report(RoleState::Done, core.state().iteration, generation(&core), 0, invalid)?)
}

#[cfg(test)]
mod tests {
    use super::*;
    use iceoryx2::prelude::local;
    use mdb_experiment::Mode;
    use mdb_node::transport::{new_prefix, Endpoint};
    use mdb_wire::messages::{Command, Control};
    use mdb_wire::Task;

    /// Resumed, this role resends the strategies it saved last, and they reach an environment
    /// that subscribed only after this role was ready (as when the two start side by side).
    /// Sent before `Run`, they reached no one, and the resumed life waited for ever (1 run in
    /// about 9 of the SIGTERM sweep test).
    #[test]
    fn the_strategy_saved_last_reaches_an_environment_that_subscribes_late() {
        let dir = std::env::temp_dir().join(format!("mdb-strategy-resend-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let cfg = Config { mode: Mode::Random, ..Config::paper(Task::Walk) };
        let mut core = StrategyEvolver::new(&cfg);
        let saved = core.propose(1, &[1.0]).unwrap();
        RunFiles::create(&dir, &cfg).unwrap().save(Role::StrategyEvolver, CHECKPOINT, core.state()).unwrap();
        let prefix = format!("{}rs_", new_prefix());
        let orch = Endpoint::<local::Service>::open(Role::Orchestrator, &prefix).unwrap();
        let mut statuses = orch.subscriber(&topics::STATUS).unwrap();
        let control = orch.publisher(&topics::CONTROL).unwrap();
        let role = {
            let (cfg, prefix, dir) = (cfg.clone(), prefix.clone(), dir.clone());
            std::thread::spawn(move || run::<local::Service>(&cfg, &prefix, Some(&dir)))
        };
        let t = Instant::now();
        while !statuses.drain().unwrap().iter().any(|s| s.state() == Some(RoleState::Ready)) {
            assert!(t.elapsed() < Duration::from_secs(20), "the role never said it was ready");
            orch.wait(Duration::from_millis(100)).unwrap();
        }
        let env = Endpoint::<local::Service>::open(Role::Environment, &prefix).unwrap();
        let mut strategies = env.subscriber(&topics::STRATEGY).unwrap();
        control.send(&Control::new(Command::Run, 5)).unwrap();
        let t = Instant::now();
        let mut got = Vec::new();
        while got.is_empty() && t.elapsed() < Duration::from_secs(10) {
            env.wait(Duration::from_millis(100)).unwrap();
            got = strategies.drain().unwrap();
        }
        control.send(&Control::new(Command::Shutdown, 0)).unwrap();
        role.join().unwrap().unwrap();
        let _ = std::fs::remove_dir_all(&dir);
        assert_eq!(got.last(), Some(&saved), "the environment got {got:?}");
    }
}
