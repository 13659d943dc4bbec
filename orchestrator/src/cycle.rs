//! Drives one life of the robot, for any transport: waits until every role is ready, tells them
//! to run N iterations, records every iteration as its messages come in, watches the roles, and
//! shuts them down at the end or on Ctrl-C / `orchestrator down`.

use crate::procs;
use crate::record::{Recorder, Row};
use iceoryx2::prelude::Service;
use mdb_experiment::Config;
use mdb_node::transport::{Endpoint, Inlet, Outlet, TransportError, Wake};
use mdb_wire::messages::{
    ActionPerceptionPair, Command, Control, CurrentModel, CurrentStrategy, EpisodeReport, Perception, RoleState, Status,
};
use mdb_wire::{topics, Role};
use serde_json::{json, Value};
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
}

/// Who runs the roles: child processes or threads.
pub trait Supervisor {
    /// The roles as they run now.
    fn members(&self, statuses: &HashMap<Role, Status>) -> Vec<Member>;
    /// Notices roles that ended; an error stops the run with its message.
    fn check(&mut self, rec: &mut Recorder) -> Result<(), String>;
    /// Waits for the roles to exit after `Shutdown`, forcing them after `timeout`.
    fn stop(&mut self, rec: &mut Recorder, timeout: Duration);
}

fn terr(e: TransportError) -> String {
    e.to_string()
}

struct Progress {
    tty: bool,
    last_line: Instant,
    started: Instant,
}

impl Progress {
    fn show(&mut self, done: u64, total: u64, eff: f32, mse: f32) {
        let now = Instant::now();
        if !self.tty && done != total && now.duration_since(self.last_line) < Duration::from_secs(5) {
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

impl<S: Service> Cycle<S> {
    pub fn open(prefix: &str) -> Result<Self, String> {
        let ep = Endpoint::<S>::open(Role::Orchestrator, prefix).map_err(terr)?;
        Ok(Self {
            control: ep.publisher(&topics::CONTROL).map_err(terr)?,
            statuses_in: ep.subscriber(&topics::STATUS).map_err(terr)?,
            pairs: ep.subscriber(&topics::PAIRS).map_err(terr)?,
            episodes: ep.subscriber(&topics::EPISODE).map_err(terr)?,
            strategies: ep.subscriber(&topics::STRATEGY).map_err(terr)?,
            worlds: ep.subscriber(&topics::WORLD_MODEL).map_err(terr)?,
            internals: ep.subscriber(&topics::INTERNAL_MODEL).map_err(terr)?,
            perceptions: ep.subscriber(&topics::PERCEPTION).map_err(terr)?,
            ep,
        })
    }

    /// Runs the cycle to its end and shuts the roles down, also when it fails. Returns the
    /// summary (also written to `summary.json`).
    pub fn drive(
        mut self,
        cfg: &Config,
        prefix: &str,
        transport: &str,
        rec: &mut Recorder,
        sup: &mut dyn Supervisor,
    ) -> Result<Value, String> {
        let result = self.run(cfg, prefix, transport, rec, sup);
        let _ = self.control.send(&Control::new(Command::Shutdown, cfg.iterations));
        sup.stop(rec, Duration::from_secs(10));
        let (done, interrupted, totals) = match &result {
            Ok(r) => (r.0, r.1, r.2.clone()),
            Err(_) => (rec.rows, false, Value::Null),
        };
        rec.event("stopped", json!({ "iterations": done, "interrupted": interrupted }));
        let summary = rec.finish(json!({ "transport": transport, "interrupted": interrupted, "processes": totals }))?;
        rec.write_status(&json!({ "state": "finished", "run_dir": rec.dir.display().to_string(), "iterations": done, "of": cfg.iterations }));
        result?;
        if interrupted {
            return Err(format!(
                "interrupted after {done} of {} iterations; what was recorded is in {}",
                cfg.iterations,
                rec.dir.display()
            ));
        }
        Ok(summary)
    }

    /// The cycle proper: returns (iterations done, interrupted, per-process totals).
    fn run(
        &mut self,
        cfg: &Config,
        prefix: &str,
        transport: &str,
        rec: &mut Recorder,
        sup: &mut dyn Supervisor,
    ) -> Result<(u64, bool, Value), String> {
        let Self { ep, control, statuses_in, pairs, episodes, strategies, worlds, internals, perceptions } = self;
        let total = cfg.iterations;
        let mut statuses: HashMap<Role, Status> = HashMap::new();

        // 1. Everyone ready.
        let startup = Instant::now();
        let startup_limit = Duration::from_secs_f32(cfg.timeouts.startup_seconds);
        let children = cfg.mode.roles();
        while statuses.len() < children.len() {
            if ep.wait(TICK).map_err(terr)? == Wake::Terminate {
                return Err("interrupted while the roles were starting".into());
            }
            for s in statuses_in.drain().map_err(terr)? {
                if let Some(r) = s.role() {
                    if !statuses.contains_key(&r) {
                        rec.event("ready", json!({ "role": r.name(), "pid": s.pid }));
                    }
                    statuses.insert(r, s);
                }
            }
            sup.check(rec)?;
            if startup.elapsed() > startup_limit {
                let missing: Vec<&str> =
                    children.iter().filter(|r| !statuses.contains_key(r)).map(|r| r.name()).collect();
                return Err(format!(
                    "{} not ready after {:.0} s (see {}/logs/)",
                    missing.join(", "),
                    startup_limit.as_secs_f32(),
                    rec.dir.display()
                ));
            }
        }

        // 2. Run.
        control.send(&Control::new(Command::Run, total)).map_err(terr)?;
        rec.event("run", json!({ "iterations": total, "transport": transport }));
        let mut rows: BTreeMap<u64, Row> = BTreeMap::new();
        let mut next_row = rec.rows + 1;
        let mut progress =
            Progress { tty: std::io::stderr().is_terminal(), last_line: Instant::now(), started: Instant::now() };
        let mut last_sample = Instant::now() - Duration::from_secs(2);
        let mut prev: HashMap<Role, procs::Sample> = HashMap::new();
        let mut cpu: HashMap<Role, f64> = HashMap::new();
        let mut interrupted = false;
        while next_row <= total {
            if ep.wait(TICK).map_err(terr)? == Wake::Terminate {
                interrupted = true;
                rec.event("interrupted", json!({ "at_iteration": next_row - 1 }));
                break;
            }
            for s in statuses_in.drain().map_err(terr)? {
                if let Some(r) = s.role() {
                    if statuses.get(&r).is_some_and(|o| o.pid != s.pid) {
                        // A restarted role: tell it to run, and every peer to resend its history.
                        rec.event("rejoined", json!({ "role": r.name(), "pid": s.pid, "iteration": s.iteration }));
                        control.send(&Control::new(Command::Run, total)).map_err(terr)?;
                    }
                    if s.state() == Some(RoleState::PeerLate) && statuses.get(&r).is_none_or(|o| o.state != s.state) {
                        rec.event("peer-late", json!({ "role": r.name(), "waiting_on": Role::in_mask(s.waiting_on).iter().map(|r| r.name()).collect::<Vec<_>>(), "iteration": s.iteration }));
                    }
                    statuses.insert(r, s);
                }
            }
            let _ = perceptions.drain().map_err(terr)?;
            // Messages of iterations already written are repeats sent by a restarted role.
            for p in pairs.drain().map_err(terr)?.into_iter().filter(|p| p.iteration >= next_row) {
                rows.entry(p.iteration).or_default().pair = Some(p);
            }
            for e in episodes.drain().map_err(terr)?.into_iter().filter(|e| e.iteration >= next_row) {
                rows.entry(e.iteration).or_default().episode = Some(Box::new(e));
            }
            for s in strategies.drain().map_err(terr)?.into_iter().filter(|s| s.iteration >= next_row) {
                rows.entry(s.iteration).or_default().strategy = Some(s);
            }
            for m in worlds.drain().map_err(terr)? {
                if m.iteration > 0 && m.iteration >= next_row {
                    rows.entry(m.iteration).or_default().world = Some(m);
                }
            }
            for m in internals.drain().map_err(terr)? {
                if m.iteration > 0 && m.iteration >= next_row {
                    rows.entry(m.iteration).or_default().internal = Some(m);
                }
            }
            while rows.get(&next_row).is_some_and(|r| r.complete(cfg.mode.uses_models())) {
                if let Some(r) = rows.remove(&next_row) {
                    rec.row(next_row, &r)?;
                    let eff = r.episode.as_ref().map_or(f32::NAN, |e| e.efficiency);
                    let mse = r.world.as_ref().map_or(f32::NAN, |m| m.mse);
                    progress.show(next_row, total, eff, mse);
                }
                next_row += 1;
            }
            if last_sample.elapsed() >= Duration::from_secs(1) {
                let wall = last_sample.elapsed().as_secs_f64();
                last_sample = Instant::now();
                for m in sup.members(&statuses) {
                    if let Some(s) = procs::sample(m.pid, m.tid) {
                        let pct = prev.get(&m.role).and_then(|p| procs::cpu_percent(p, &s, wall));
                        if let Some(p) = pct {
                            cpu.insert(m.role, p);
                            rec.process_sample(m.role.name(), &s, p);
                        }
                        prev.insert(m.role, s);
                    }
                }
                rec.write_status(&status_json(
                    cfg,
                    prefix,
                    transport,
                    rec,
                    &sup.members(&statuses),
                    &statuses,
                    &cpu,
                    &prev,
                    next_row - 1,
                ));
            }
            sup.check(rec)?;
        }

        let totals: serde_json::Map<String, Value> = prev
            .iter()
            .map(|(r, s)| {
                (
                    r.name().to_string(),
                    json!({ "cpu_seconds": s.cpu_seconds, "rss_mb": s.rss_mb, "peak_rss_mb": s.peak_rss_mb }),
                )
            })
            .collect();
        Ok((next_row - 1, interrupted, Value::Object(totals)))
    }
}

#[allow(clippy::too_many_arguments)]
fn status_json(
    cfg: &Config,
    prefix: &str,
    transport: &str,
    rec: &Recorder,
    members: &[Member],
    statuses: &HashMap<Role, Status>,
    cpu: &HashMap<Role, f64>,
    samples: &HashMap<Role, procs::Sample>,
    done: u64,
) -> Value {
    let roles: Vec<Value> = members
        .iter()
        .map(|m| {
            let s = statuses.get(&m.role);
            json!({
                "role": m.role.name(),
                "pid": m.tid.unwrap_or(m.pid),
                "state": s.and_then(|s| s.state()).map_or("starting", |x| x.name()),
                "restarts": m.restarts,
                "cpu_percent": cpu.get(&m.role),
                "rss_mb": samples.get(&m.role).map(|x| x.rss_mb).filter(|v| v.is_finite()),
                "iteration": s.map(|s| s.iteration),
                "generation": s.map(|s| s.generation),
                "waiting_on": s.map(|s| Role::in_mask(s.waiting_on).iter().map(|r| r.name()).collect::<Vec<_>>()),
                "invalid_messages": s.map(|s| s.invalid_messages),
            })
        })
        .collect();
    json!({
        "state": "running",
        "task": cfg.task.name(),
        "seed": cfg.seed,
        "transport": transport,
        "prefix": prefix,
        "orchestrator_pid": std::process::id(),
        "run_dir": rec.dir.display().to_string(),
        "iterations": done,
        "of": cfg.iterations,
        "elapsed_seconds": (rec.elapsed() * 10.0).round() / 10.0,
        "roles": roles,
    })
}
