//! Drives one life of the robot, for any transport: waits until every role is ready, tells them
//! to run N iterations, records every iteration as its messages come in, watches the roles
//! (a watchdog kills a hung one so that it is restarted), and shuts them down at the end or on
//! Ctrl-C / `orchestrator down`.

use crate::concurrent::Versions;
use crate::error::{Error, SupervisionError};
use crate::files::{LiveStatus, ProcessTotal, RoleStatus, RunEvent, RunState, Summary};
use crate::procs;
use crate::record::{Recorder, Row};
use iceoryx2::prelude::Service;
use mdb_experiment::Config;
use mdb_node::transport::{Endpoint, Inlet, Outlet, Wake};
use mdb_wire::messages::{
    ActionPerceptionPair, Command, Control, CurrentModel, CurrentStrategy, EpisodeReport, Perception, RoleState, Status,
};
use mdb_wire::{topics, Role};
use std::collections::{BTreeMap, HashMap};
use std::io::{IsTerminal, Write};
use std::time::{Duration, Instant};

/// How often the orchestrator wakes with nothing to do, to reap and restart children quickly.
/// It sleeps in its inbox in between: ten wake-ups a second cost next to no CPU.
const TICK: Duration = Duration::from_millis(100);

/// One supervised role as the driver sees it.
#[derive(Debug, Clone, PartialEq)]
pub struct Member {
    pub role: Role,
    /// Process id (multi-process) or the process that holds the thread (in-process).
    pub pid: u32,
    /// Thread id, in-process.
    pub tid: Option<u32>,
    pub restarts: u32,
    /// Whether a process (or thread) plays the role now.
    pub running: bool,
    /// Ended for good: its policy did not restart it.
    pub gone: bool,
    /// The host it runs on, when not this one (its process is sampled there, not here).
    pub host: Option<String>,
}

/// Who runs the roles: child processes or threads.
pub trait Supervisor {
    /// The roles as they run now.
    fn members(&self, statuses: &HashMap<Role, Status>) -> Vec<Member>;
    /// Notices roles that ended, and restarts them per their policy; an error stops the run.
    fn check(&mut self, rec: &mut Recorder) -> Result<(), Error>;
    /// Kills a role (the watchdog's verdict); [`Supervisor::check`] then restarts it.
    fn kill(&mut self, role: Role);
    /// Waits for the roles to exit after `Shutdown`, forcing them after `timeout`. Returns
    /// what each role's processes used in all (exactly, from their rusage), where known.
    fn stop(&mut self, rec: &mut Recorder, timeout: Duration) -> BTreeMap<String, ProcessTotal>;
}

/// How the run ended, for `drive`.
struct Ended {
    done: u64,
    interrupted: bool,
    samples: HashMap<Role, procs::Sample>,
    /// The highest resident memory (VmHWM) sampled of each role's processes, MB.
    peaks: HashMap<Role, f64>,
    /// The roles as the last status saw them.
    roles: Vec<RoleStatus>,
}

struct Progress {
    quiet: bool,
    tty: bool,
    last_line: Instant,
    started: Instant,
}

impl Progress {
    fn show(&mut self, done: u64, total: u64, eff: f32, mse: f32) {
        let now = Instant::now();
        if self.quiet || (!self.tty && done != total && now.duration_since(self.last_line) < Duration::from_secs(5)) {
            return;
        }
        self.last_line = now;
        let el = self.started.elapsed().as_secs_f64();
        let eta = if done > 0 { el / done as f64 * (total - done) as f64 } else { f64::NAN };
        let width = 30;
        let filled = (done as usize * width).checked_div(total as usize).unwrap_or(0).min(width);
        let bar: String = "=".repeat(filled) + &" ".repeat(width - filled);
        let line =
            format!("[{bar}] {done:>4}/{total}  efficiency {eff:5.3}  world-model MSE {mse:9.3e}  ETA {eta:5.0} s");
        let mut err = std::io::stderr();
        if self.tty {
            let _ = write!(err, "\r{line}");
            if done == total {
                let _ = writeln!(err);
            }
        } else {
            let _ = writeln!(err, "{line}");
        }
        let _ = err.flush();
    }
}

/// What the watchdog knows of one role: when it last spoke and when it last made progress.
struct Watch {
    heard: Instant,
    progressed: Instant,
    last: Option<Status>,
}

impl Watch {
    fn new() -> Self {
        Self { heard: Instant::now(), progressed: Instant::now(), last: None }
    }
    fn heard(&mut self, s: &Status) {
        self.heard = Instant::now();
        let moved =
            self.last.is_none_or(|l| (l.iteration, l.generation, l.state) != (s.iteration, s.generation, s.state));
        if moved {
            self.progressed = self.heard;
        }
        self.last = Some(*s);
    }
}

/// The orchestrator's ports, opened before any role starts so that nothing a role says is
/// missed.
pub struct Cycle<S: Service> {
    ep: Endpoint<S>,
    control: Outlet<S, Control>,
    statuses_in: Inlet<S, Status>,
    pairs: Inlet<S, ActionPerceptionPair>,
    episodes: Inlet<S, EpisodeReport>,
    strategies: Inlet<S, CurrentStrategy>,
    worlds: Inlet<S, CurrentModel>,
    internals: Inlet<S, CurrentModel>,
    perceptions: Inlet<S, Perception>,
}

/// Where a run is, for [`Cycle::status`].
struct Where<'a> {
    cfg: &'a Config,
    prefix: &'a str,
    transport: &'a str,
}

impl<S: Service> Cycle<S> {
    pub fn open(prefix: &str) -> Result<Self, Error> {
        let ep = Endpoint::<S>::open(Role::Orchestrator, prefix)?;
        Ok(Self {
            control: ep.publisher(&topics::CONTROL)?,
            statuses_in: ep.subscriber(&topics::STATUS)?,
            pairs: ep.subscriber(&topics::PAIRS)?,
            episodes: ep.subscriber(&topics::EPISODE)?,
            strategies: ep.subscriber(&topics::STRATEGY)?,
            worlds: ep.subscriber(&topics::WORLD_MODEL)?,
            internals: ep.subscriber(&topics::INTERNAL_MODEL)?,
            perceptions: ep.subscriber(&topics::PERCEPTION)?,
            ep,
        })
    }

    /// Messages the orchestrator dropped because they failed validation.
    fn invalid(&self) -> u64 {
        self.statuses_in.invalid()
            + self.pairs.invalid()
            + self.episodes.invalid()
            + self.strategies.invalid()
            + self.worlds.invalid()
            + self.internals.invalid()
            + self.perceptions.invalid()
    }

    /// Runs the cycle to its end and shuts the roles down, also when it fails. Returns the
    /// summary (also written to `summary.json`).
    pub fn drive(
        mut self,
        cfg: &Config,
        prefix: &str,
        transport: &str,
        quiet: bool,
        rec: &mut Recorder,
        sup: &mut dyn Supervisor,
    ) -> Result<Summary, Error> {
        let at = Where { cfg, prefix, transport };
        let result = self.run(&at, quiet, rec, sup);
        let _ = self.control.send(&Control::new(Command::Shutdown, cfg.iterations));
        let mut totals = sup.stop(rec, Duration::from_secs(10));
        let (done, interrupted) = match &result {
            Ok(e) => (e.done, e.interrupted),
            Err(_) => (rec.rows, false),
        };
        if let Ok(e) = &result {
            for (role, s) in &e.samples {
                // Roles without rusage (threads): their last /proc sample is their CPU total.
                let t = totals
                    .entry(role.name().to_string())
                    .or_insert(ProcessTotal { cpu_seconds: s.cpu_seconds, peak_rss_mb: None });
                // The peak is the highest VmHWM sampled: a child's ru_maxrss also counts the
                // orchestrator's pages it shared between fork and exec.
                t.peak_rss_mb = e.peaks.get(role).copied();
            }
        }
        rec.event(RunEvent::Stopped { iterations: done, interrupted });
        let mut invalid: BTreeMap<String, u64> = match &result {
            Ok(e) => e.roles.iter().filter_map(|r| Some((r.role.clone(), r.invalid_messages?))).collect(),
            Err(_) => BTreeMap::new(),
        };
        invalid.insert(Role::Orchestrator.name().into(), self.invalid());
        let summary = rec.finish(transport, interrupted || result.is_err(), totals, invalid)?;
        let state = if done >= cfg.iterations { RunState::Finished } else { RunState::Interrupted };
        let roles = result.as_ref().map_or(Vec::new(), |e| e.roles.clone());
        let none = HashMap::new();
        rec.write_status(&LiveStatus {
            state,
            roles,
            ..Self::status(&at, rec, &[], &none, &HashMap::new(), &HashMap::new(), done)
        });
        result?;
        if interrupted {
            return Err(Error::Interrupted { done, of: cfg.iterations, dir: rec.dir.clone() });
        }
        Ok(summary)
    }

    /// The cycle proper.
    fn run(&mut self, at: &Where, quiet: bool, rec: &mut Recorder, sup: &mut dyn Supervisor) -> Result<Ended, Error> {
        let Self { ep, control, statuses_in, pairs, episodes, strategies, worlds, internals, perceptions } = self;
        let cfg = at.cfg;
        let total = cfg.iterations;
        let mut statuses: HashMap<Role, Status> = HashMap::new();

        // 1. Everyone ready.
        let startup = Instant::now();
        let startup_limit = Duration::from_secs_f32(cfg.timeouts.startup_seconds);
        let children = cfg.mode.roles();
        while statuses.len() < children.len() {
            if ep.wait(TICK)? == Wake::Terminate {
                return Ok(Ended {
                    done: rec.rows,
                    interrupted: true,
                    samples: HashMap::new(),
                    peaks: HashMap::new(),
                    roles: Vec::new(),
                });
            }
            for s in statuses_in.drain()? {
                if let Some(r) = s.role() {
                    if !statuses.contains_key(&r) {
                        rec.event(RunEvent::Ready { role: r.name().into(), pid: s.pid });
                    }
                    statuses.insert(r, s);
                }
            }
            sup.check(rec)?;
            if startup.elapsed() > startup_limit {
                let roles =
                    children.iter().filter(|r| !statuses.contains_key(r)).map(|r| r.name().to_string()).collect();
                let logs = rec.dir.join("logs");
                return Err(SupervisionError::NotReady { roles, seconds: startup_limit.as_secs_f32(), logs }.into());
            }
        }

        // 2. Run.
        control.send(&Control::new(Command::Run, total))?;
        rec.event(RunEvent::Run { iterations: total, transport: at.transport.to_string() });
        let mut rows: BTreeMap<u64, Row> = BTreeMap::new();
        let mut next_row = rec.rows + 1;
        let mut progress = Progress {
            quiet,
            tty: std::io::stderr().is_terminal(),
            last_line: Instant::now(),
            started: Instant::now(),
        };
        let mut last_sample = Instant::now() - Duration::from_secs(2);
        let mut prev: HashMap<Role, procs::Sample> = HashMap::new();
        let mut cpu: HashMap<Role, f64> = HashMap::new();
        let mut peaks: HashMap<Role, f64> = HashMap::new();
        let mut watch: HashMap<Role, Watch> = children.iter().map(|r| (*r, Watch::new())).collect();
        let mut hung: HashMap<Role, u32> = HashMap::new();
        let watchdog = Duration::from_secs_f32(cfg.timeouts.watchdog_seconds);
        let mut interrupted = false;
        let concurrent = cfg.cycle == mdb_experiment::Cycle::Concurrent;
        let mut versions = Versions::default();
        while next_row <= total {
            if ep.wait(TICK)? == Wake::Terminate {
                interrupted = true;
                rec.event(RunEvent::Interrupted { at_iteration: next_row - 1 });
                break;
            }
            for s in statuses_in.drain()? {
                let Some(r) = s.role() else { continue };
                if statuses.get(&r).is_some_and(|o| o.pid != s.pid) {
                    // A restarted role: tell it to run, and every peer to resend its history.
                    rec.event(RunEvent::Rejoined { role: r.name().into(), pid: s.pid, iteration: s.iteration });
                    control.send(&Control::new(Command::Run, total))?;
                    hung.remove(&r);
                    // status.json names the new process at once, not within the second.
                    last_sample = Instant::now() - Duration::from_secs(2);
                }
                if s.state() == Some(RoleState::PeerLate) && statuses.get(&r).is_none_or(|o| o.state != s.state) {
                    let waiting_on = Role::in_mask(s.waiting_on).iter().map(|r| r.name().to_string()).collect();
                    rec.event(RunEvent::PeerLate { role: r.name().into(), waiting_on, iteration: s.iteration });
                }
                watch.entry(r).or_insert_with(Watch::new).heard(&s);
                statuses.insert(r, s);
            }
            let _ = perceptions.drain()?;
            // Messages of iterations already written are repeats sent by a restarted role.
            for p in pairs.drain()?.into_iter().filter(|p| p.iteration >= next_row) {
                rows.entry(p.iteration).or_default().pair = Some(p);
            }
            for e in episodes.drain()?.into_iter().filter(|e| e.iteration >= next_row) {
                rows.entry(e.iteration).or_default().episode = Some(Box::new(e));
            }
            if concurrent {
                strategies.drain()?.into_iter().for_each(|s| versions.strategy(s));
                worlds.drain()?.into_iter().chain(internals.drain()?).for_each(|m| versions.model(m));
                versions.complete(&mut rows, next_row);
            } else {
                for s in strategies.drain()?.into_iter().filter(|s| s.iteration >= next_row) {
                    rows.entry(s.iteration).or_default().strategy = Some(s);
                }
                for m in worlds.drain()? {
                    if m.iteration > 0 && m.iteration >= next_row {
                        rows.entry(m.iteration).or_default().world = Some(m);
                    }
                }
                for m in internals.drain()? {
                    if m.iteration > 0 && m.iteration >= next_row {
                        rows.entry(m.iteration).or_default().internal = Some(m);
                    }
                }
                // A stale pair: the strategy evolver was away and the robot acted on an older
                // strategy. No strategy of this iteration may come (a restarted evolver
                // proposes for the newest perception), and one that came too late was not
                // applied: the row has no prediction.
                for (k, r) in rows.range_mut(next_row..) {
                    if let Some(p) = r.pair.as_ref().filter(|p| p.stale == 1) {
                        r.strategy = Some(Row::unpredicted(*k, p, 0));
                    }
                }
            }
            let members = sup.members(&statuses);
            // Concurrent: a row holds whatever models were newest (none before the first).
            let awaited =
                |role| !concurrent && cfg.mode.uses_models() && !members.iter().any(|m| m.role == role && m.gone);
            let (world, internal) = (awaited(Role::WorldEvolver), awaited(Role::InternalEvolver));
            while rows.get(&next_row).is_some_and(|r| r.complete(world, internal)) {
                if let Some(r) = rows.remove(&next_row) {
                    if let Some(ep) = r.episode.as_ref().filter(|_| concurrent) {
                        versions.prune(next_row, ep.strategy_generation);
                    }
                    rec.row(next_row, &r)?;
                    let eff = r.episode.as_ref().map_or(f32::NAN, |e| e.efficiency);
                    let mse = r.world.as_ref().map_or(f32::NAN, |m| m.mse);
                    progress.show(next_row, total, eff, mse);
                }
                next_row += 1;
            }
            // The watchdog: a role silent (a stopped process sends no heartbeat) or standing
            // still while a peer waits on it is hung: killed, so that it is restarted.
            // A role that has done its part (the last iteration) is finished, not hung.
            let done = |r: &Role| watch.get(r).and_then(|w| w.last).is_some_and(|s| s.state() == Some(RoleState::Done));
            let suspects: Vec<&Member> =
                members.iter().filter(|m| m.running && !hung.contains_key(&m.role) && !done(&m.role)).collect();
            for m in suspects {
                let Some(w) = watch.get(&m.role) else { continue };
                // Standing still counts only for a role that waits on nobody itself: one that
                // waits on a hung peer is blocked, not hung.
                let awaited = statuses.values().any(|s| s.waiting_on & m.role.bit() != 0);
                let blocked = w.last.is_some_and(|s| s.waiting_on != 0);
                let silent = w.heard.elapsed();
                let still = w.progressed.elapsed();
                if silent > watchdog || (awaited && !blocked && still > watchdog) {
                    let iteration = w.last.map_or(0, |s| s.iteration);
                    rec.event(RunEvent::Hung {
                        role: m.role.name().into(),
                        pid: m.tid.unwrap_or(m.pid),
                        iteration,
                        silent_seconds: (silent.min(still).as_secs_f64() * 10.0).round() / 10.0,
                    });
                    hung.insert(m.role, m.pid);
                    sup.kill(m.role);
                }
            }
            if last_sample.elapsed() >= Duration::from_secs(1) {
                let wall = last_sample.elapsed().as_secs_f64();
                last_sample = Instant::now();
                sample(rec, &members, &mut prev, &mut cpu, &mut peaks, wall);
                rec.write_status(&Self::status(at, rec, &members, &statuses, &cpu, &prev, next_row - 1));
                for (r, w) in watch.iter_mut() {
                    // A role that is not running (restarting) is not silent.
                    if !members.iter().any(|m| m.role == *r && m.running) {
                        *w = Watch::new();
                    }
                }
            }
            sup.check(rec)?;
        }
        // One last sample, so that a short run has its CPU in processes.csv too.
        let members = sup.members(&statuses);
        sample(rec, &members, &mut prev, &mut cpu, &mut peaks, last_sample.elapsed().as_secs_f64());
        let roles = Self::status(at, rec, &members, &statuses, &cpu, &prev, next_row - 1).roles;
        Ok(Ended { done: next_row - 1, interrupted, samples: prev, peaks, roles })
    }

    #[allow(clippy::too_many_arguments)]
    fn status(
        at: &Where,
        rec: &Recorder,
        members: &[Member],
        statuses: &HashMap<Role, Status>,
        cpu: &HashMap<Role, f64>,
        samples: &HashMap<Role, procs::Sample>,
        done: u64,
    ) -> LiveStatus {
        let roles = members
            .iter()
            .map(|m| {
                let s = statuses.get(&m.role);
                let state = match (m.gone, m.running, s.and_then(|s| s.state())) {
                    (true, _, _) => "gone",
                    (_, false, _) => "restarting",
                    (_, _, Some(st)) => st.name(),
                    _ => "starting",
                };
                RoleStatus {
                    role: m.role.name().into(),
                    pid: m.tid.unwrap_or(m.pid),
                    state: state.into(),
                    restarts: m.restarts,
                    cpu_percent: cpu.get(&m.role).copied(),
                    rss_mb: samples.get(&m.role).map(|x| x.rss_mb).filter(|v| v.is_finite()),
                    iteration: s.map(|s| s.iteration),
                    generation: s.map(|s| s.generation),
                    waiting_on: s
                        .map_or(Vec::new(), |s| Role::in_mask(s.waiting_on).iter().map(|r| r.name().into()).collect()),
                    invalid_messages: s.map(|s| s.invalid_messages),
                    host: m.host.clone(),
                }
            })
            .collect();
        LiveStatus {
            state: RunState::Running,
            task: at.cfg.task,
            seed: at.cfg.seed,
            transport: at.transport.into(),
            prefix: at.prefix.into(),
            orchestrator_pid: std::process::id(),
            run_dir: rec.dir.display().to_string(),
            iterations: done,
            of: at.cfg.iterations,
            elapsed_seconds: (rec.elapsed() * 10.0).round() / 10.0,
            roles,
        }
    }
}

/// Samples every running member's CPU and memory into `processes.csv`.
fn sample(
    rec: &mut Recorder,
    members: &[Member],
    prev: &mut HashMap<Role, procs::Sample>,
    cpu: &mut HashMap<Role, f64>,
    peaks: &mut HashMap<Role, f64>,
    wall: f64,
) {
    for m in members.iter().filter(|m| m.running && m.host.is_none()) {
        if let Some(s) = procs::sample(m.pid, m.tid) {
            if s.peak_rss_mb.is_finite() {
                let p = peaks.entry(m.role).or_insert(0.0);
                *p = p.max(s.peak_rss_mb);
            }
            if let Some(p) = prev.get(&m.role).and_then(|p| procs::cpu_percent(p, &s, wall)) {
                cpu.insert(m.role, p);
                rec.process_sample(m.role.name(), &s, p);
            }
            prev.insert(m.role, s);
        }
    }
}
