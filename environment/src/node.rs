//! The environment as a role of the cycle: for each iteration k it publishes what the robot
//! senses, waits for strategy k, applies it in the physics, and publishes action-perception
//! pair k (for the model evolvers) and episode report k (for the orchestrator's records).
//!
//! If no fresh strategy comes within the peer timeout (the strategy evolver is down), the robot
//! keeps acting with the last strategy it has, and the pair says so (`stale`), as a robot in
//! the world would.

use crate::tasks::{Environment, EnvironmentState, Outcome};
use iceoryx2::prelude::Service;
use mdb_experiment::{Config, Cycle};
use mdb_node::checkpoint::{CheckpointError, RunFiles};
use mdb_node::Wake;
use mdb_node::{RoleError, RunArgs, Shell};
use mdb_wire::messages::{ActionPerceptionPair, CurrentStrategy, EpisodeReport, Perception, RoleState, MAX_TRAJECTORY};
use mdb_wire::StoredPair;
use mdb_wire::{topics, Role};
use std::path::Path;
use std::time::{Duration, Instant};

/// Outlets of different payloads, resynced alike.
trait Resync {
    fn resync(&self) -> Result<(), mdb_node::transport::TransportError>;
}

impl<S: Service, T: std::fmt::Debug + iceoryx2::prelude::ZeroCopySend + 'static> Resync
    for mdb_node::transport::Outlet<S, T>
{
    fn resync(&self) -> Result<(), mdb_node::transport::TransportError> {
        mdb_node::transport::Outlet::resync(self)
    }
}

/// The episode report of an outcome (trajectory decimated to fit the message).
pub fn report(iteration: u64, o: &Outcome, physics_seconds: f32) -> EpisodeReport {
    let traj = &o.episode.trajectory;
    let step = traj.len().div_ceil(MAX_TRAJECTORY).max(1);
    let mut r = EpisodeReport {
        iteration,
        strategy_generation: 0,
        efficiency: o.efficiency,
        distance_to_cone: o.distance_to_cone,
        cone_x: o.cone[0],
        cone_y: o.cone[1],
        cone_event: o.cone_event as u32,
        max_tilt_deg: o.episode.max_tilt_deg,
        physics_seconds,
        n_trajectory: 0,
        trajectory: [[0.0; 4]; MAX_TRAJECTORY],
    };
    for (slot, s) in r.trajectory.iter_mut().zip(traj.iter().step_by(step)) {
        *slot = *s;
        r.n_trajectory += 1;
    }
    r
}

/// Joins the run `prefix` as the environment and acts until shut down. Lock-step: episode k
/// applies strategy k. Concurrent: episodes run back to back, each with the newest strategy
/// at its start (stale when no new one came since the last episode), paced to
/// `realtime` × the simulated time if set.
pub fn run<S: Service>(cfg: &Config, prefix: &str, run_dir: Option<&Path>) -> Result<(), RoleError> {
    let concurrent = cfg.cycle == Cycle::Concurrent;
    let mut shell = Shell::<S>::open(Role::Environment, prefix)?;
    let mut strategies = shell.ep.subscriber(&topics::STRATEGY)?;
    let perception_out = shell.ep.publisher(&topics::PERCEPTION)?;
    let pairs_out = shell.ep.publisher(&topics::PAIRS)?;
    let episodes_out = shell.ep.publisher(&topics::EPISODE)?;
    let timeout = Duration::from_secs_f32(cfg.timeouts.peer_seconds);
    let mut env = Environment::new(cfg);
    let mut last: Option<LastIteration> = None;
    let files = run_dir.map(|d| RunFiles::create(d, cfg)).transpose()?;
    if let Some(files) = files {
        if let Some(saved) = Saved::load(files)? {
            env = Environment::restore(cfg, saved.state);
            last = saved.last;
        }
        // What the log holds beyond this checkpoint (a torn record, a pair whose checkpoint a
        // kill or a full disk stopped) is about to be run again.
        files.truncate_pairs(env.state().iteration)?;
    }
    let mut current: Option<CurrentStrategy> = None;
    let mut rejected = 0u64;
    let mut started = false;
    let mut since = Instant::now();
    // The strategy the last episode applied (concurrent: a repeat of it is stale).
    let mut applied = last.as_ref().map(|l| l.strategy_generation);
    shell.report(RoleState::Ready, 0, 0, 0, 0)?;
    // Concurrent (`fresh_seconds`): how much longer to wait for a strategy evolved on models
    // that learnt the last episode, before episode `next` walks an older one.
    let fresh_wait = Duration::from_secs_f32(cfg.fresh_seconds);
    let fresh_pause = |s: &CurrentStrategy, next: u64, since: Instant| {
        if s.world_model_iteration + 1 >= next {
            Duration::ZERO
        } else {
            fresh_wait.saturating_sub(since.elapsed())
        }
    };
    loop {
        let go_on =
            concurrent && current.is_some() && shell.last_iteration().is_some_and(|l| env.state().iteration < l);
        let next = env.state().iteration + 1;
        let pause = current.as_ref().filter(|_| go_on).map_or(Duration::ZERO, |c| fresh_pause(c, next, since));
        if shell.wait(if go_on { pause } else { timeout })? == Wake::Terminate {
            break;
        }
        let Some(last_iteration) = shell.last_iteration() else { continue };
        let next = env.state().iteration + 1;
        if !started {
            started = true;
            if let Some(l) = &last {
                // Restarted: what the last iteration published may not have gone out.
                pairs_out.send(&l.pair.to_message_stale(l.stale))?;
                episodes_out.send(&l.report())?;
            }
            perception_out.send(&Perception::new(next, env.perception()))?;
            since = Instant::now();
        }
        if shell.take_resync() {
            for o in [&pairs_out as &dyn Resync, &episodes_out, &perception_out] {
                o.resync()?;
            }
        }
        let mut fresh = None;
        for s in strategies.drain()? {
            if s.genes().len() != cfg.task.n_genes() {
                rejected += 1;
                continue;
            }
            if s.iteration == next {
                fresh = Some(s);
            }
            if current.is_none_or(|c| s.iteration >= c.iteration) {
                current = Some(s);
            }
        }
        let invalid = strategies.invalid() + rejected + shell.invalid_control();
        if next > last_iteration {
            shell.report(RoleState::Done, next - 1, 0, 0, invalid)?;
            continue;
        }
        let stale_ok = since.elapsed() > timeout && current.is_some();
        let (strategy, stale) = match (fresh, current) {
            (_, Some(s)) if concurrent && !fresh_pause(&s, next, since).is_zero() => {
                shell.report(RoleState::Waiting, next - 1, 0, Role::StrategyEvolver.bit(), invalid)?;
                continue;
            }
            (_, Some(s)) if concurrent => (s, applied == Some(s.generation)),
            (Some(s), _) => (s, false),
            (None, Some(s)) if stale_ok => (s, true),
            _ => {
                let state = if since.elapsed() > timeout { RoleState::PeerLate } else { RoleState::Waiting };
                shell.report(state, next - 1, 0, Role::StrategyEvolver.bit(), invalid)?;
                continue;
            }
        };
        shell.report(RoleState::Working, next, 0, 0, invalid)?;
        let t0 = Instant::now();
        let episode = env.apply_unless(strategy.genes(), &mut || told_to_stop(&shell.ep));
        // A diverged episode is never a pair: the role stops, naming it (its restart would try
        // the same episode again, so the intensity limit ends the run with this message).
        let episode =
            episode.map_err(|e| RoleError::core(format!("iteration {next}, strategy {:?}", strategy.genes()), e))?;
        let Some(o) = episode else {
            break; // told to stop mid-episode: the checkpoint still says the last finished iteration
        };
        let physics = t0.elapsed().as_secs_f32();
        if concurrent && cfg.realtime > 0.0 {
            // A robot's episode takes its time: the evolvers think meanwhile.
            let simulated = o.episode.trajectory.last().map_or(0.0, |s| s[0]);
            let pace = Duration::from_secs_f32(simulated / cfg.realtime);
            while t0.elapsed() < pace && !told_to_stop(&shell.ep) {
                std::thread::sleep((pace - t0.elapsed()).min(Duration::from_millis(20)));
            }
        }
        applied = Some(strategy.generation);
        let pair = ActionPerceptionPair::new(next, &o.before, strategy.genes(), &o.after, o.internal_state, stale);
        let episode = EpisodeReport { strategy_generation: strategy.generation, ..report(next, &o, physics) };
        // On disk before anyone acts on it: the pair in the log, then the state with this
        // iteration's outputs, which a restarted environment sends again (a kill between the
        // save and the sends must not lose them).
        if let Some(files) = files {
            files.append_pair(&StoredPair::from(&pair))?;
            let saved = Saved { state: env.state().clone(), last: Some(LastIteration::of(&pair, &episode)) };
            saved.save(files)?;
        }
        pairs_out.send(&pair)?;
        episodes_out.send(&episode)?;
        if next < last_iteration {
            perception_out.send(&Perception::new(next + 1, env.perception()))?;
        }
        since = Instant::now();
        shell.report(RoleState::Waiting, next, 0, Role::StrategyEvolver.bit(), invalid)?;
    }
    let invalid = strategies.invalid() + rejected + shell.invalid_control();
    Ok(shell.report(RoleState::Done, env.state().iteration, 0, 0, invalid)?)
}

/// Whether the environment is told to stop (checked during an episode, and while it paces one).
fn told_to_stop<S: Service>(ep: &mdb_node::transport::Endpoint<S>) -> bool {
    ep.termination_requested() || mdb_node::shell::orphaned()
}

/// `environment run`.
pub fn main(args: RunArgs) -> Result<(), RoleError> {
    mdb_node::shell::die_with_parent();
    let cfg = args.load_config()?;
    run::<iceoryx2::prelude::ipc::Service>(&cfg, &args.prefix, args.run_dir.as_deref())
}

/// The checkpoint kind of the environment's state.
const CHECKPOINT: &str = "environment";

/// The environment's checkpoint: where the robot and the cone are, and what the last
/// iteration published.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
struct Saved {
    state: EnvironmentState,
    last: Option<LastIteration>,
}

// Not generic, so that its encoding is compiled here, not in each crate that runs `run`.
impl Saved {
    fn load(files: RunFiles) -> Result<Option<Self>, CheckpointError> {
        files.load(Role::Environment, CHECKPOINT)
    }
    fn save(&self, files: RunFiles) -> Result<(), CheckpointError> {
        files.save(Role::Environment, CHECKPOINT, self)
    }
}

/// An iteration's outputs, as kept in the checkpoint.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
struct LastIteration {
    pair: StoredPair,
    stale: bool,
    strategy_generation: u64,
    efficiency: f32,
    distance_to_cone: f32,
    cone: [f32; 2],
    cone_event: u32,
    max_tilt_deg: f32,
    physics_seconds: f32,
    trajectory: Vec<[f32; 4]>,
}

impl LastIteration {
    fn of(pair: &ActionPerceptionPair, r: &EpisodeReport) -> Self {
        Self {
            pair: StoredPair::from(pair),
            stale: pair.stale == 1,
            strategy_generation: r.strategy_generation,
            efficiency: r.efficiency,
            distance_to_cone: r.distance_to_cone,
            cone: [r.cone_x, r.cone_y],
            cone_event: r.cone_event,
            max_tilt_deg: r.max_tilt_deg,
            physics_seconds: r.physics_seconds,
            trajectory: r.trajectory().to_vec(),
        }
    }
    fn report(&self) -> EpisodeReport {
        let mut r = EpisodeReport {
            iteration: self.pair.iteration,
            strategy_generation: self.strategy_generation,
            efficiency: self.efficiency,
            distance_to_cone: self.distance_to_cone,
            cone_x: self.cone[0],
            cone_y: self.cone[1],
            cone_event: self.cone_event,
            max_tilt_deg: self.max_tilt_deg,
            physics_seconds: self.physics_seconds,
            n_trajectory: 0,
            trajectory: [[0.0; 4]; MAX_TRAJECTORY],
        };
        for (slot, s) in r.trajectory.iter_mut().zip(&self.trajectory) {
            *slot = *s;
            r.n_trajectory += 1;
        }
        r
    }
}
