//! The roles as child processes (multi-process runs over `ipc::Service`) or as threads of this
//! process (`--in-process`, over `local::Service`).

use crate::cycle::{Member, Supervisor};
use crate::record::Recorder;
use iceoryx2::prelude::{ipc, local};
use mdb_experiment::config::{Config, RestartPolicy, SupervisionConfig};
use mdb_node::transport::cleanup_dead_nodes;
use mdb_wire::messages::Status;
use mdb_wire::Role;
use serde_json::json;
use std::collections::HashMap;
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Where the role binaries are: next to this executable.
pub fn binary(role: Role) -> Result<PathBuf, String> {
    let me = std::env::current_exe().map_err(|e| format!("cannot locate the orchestrator executable: {e}"))?;
    let dir = me.parent().ok_or("the orchestrator executable has no directory")?;
    let p = dir.join(role.name());
    if !p.is_file() {
        return Err(format!(
            "cannot find the `{}` binary next to {}: build every role with `cargo build --release --workspace`",
            role.name(),
            me.display()
        ));
    }
    Ok(p)
}

struct Kid {
    role: Role,
    bin: PathBuf,
    child: Option<Child>,
    pid: u32,
    restarts: u32,
    /// When recent restarts happened (for the intensity limit and the backoff).
    recent: Vec<Instant>,
    /// A restart waiting for its backoff to pass.
    restart_at: Option<Instant>,
    /// Ended for good (its policy said not to restart it).
    gone: bool,
}

/// How the children are started.
#[derive(Debug, Clone, Default)]
pub struct Launch {
    /// Pin every child to these CPUs (sched_setaffinity).
    pub cpus: Option<Vec<usize>>,
    /// Run this binary instead of the one next to the orchestrator for a role (a user's own
    /// implementation, or a misbehaving one in tests).
    pub binaries: Vec<(Role, PathBuf)>,
}

/// The four roles as child processes, supervised: reaped as soon as they end, restarted per
/// their policy with exponential backoff, and given up on past the intensity limit.
pub struct Processes {
    kids: Vec<Kid>,
    prefix: String,
    config: PathBuf,
    run_dir: PathBuf,
    supervision: SupervisionConfig,
    launch: Launch,
}

impl Processes {
    /// Starts every role with `run --prefix P --config C --run-dir D`; each one's output goes
    /// to `D/logs/ROLE.log`.
    pub fn spawn(
        cfg: &Config,
        prefix: &str,
        config: &Path,
        run_dir: &Path,
        launch: Launch,
        rec: &mut Recorder,
    ) -> Result<Self, String> {
        let mut kids = Vec::new();
        for &role in cfg.mode.roles() {
            let bin = match launch.binaries.iter().find(|(r, _)| *r == role) {
                Some((_, b)) => b.clone(),
                None => binary(role)?,
            };
            kids.push(Kid {
                role,
                bin,
                child: None,
                pid: 0,
                restarts: 0,
                recent: Vec::new(),
                restart_at: None,
                gone: false,
            });
        }
        let mut me = Self {
            kids,
            prefix: prefix.to_string(),
            config: config.to_path_buf(),
            run_dir: run_dir.to_path_buf(),
            supervision: cfg.supervision.clone(),
            launch,
        };
        for i in 0..me.kids.len() {
            me.start(i, rec)?;
        }
        Ok(me)
    }

    fn log_path(&self, role: Role) -> PathBuf {
        self.run_dir.join("logs").join(format!("{}.log", role.name()))
    }

    fn start(&mut self, i: usize, rec: &mut Recorder) -> Result<(), String> {
        let role = self.kids[i].role;
        let log_path = self.log_path(role);
        let log = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&log_path)
            .map_err(|e| format!("cannot open {}: {e}", log_path.display()))?;
        let err = log.try_clone().map_err(|e| format!("cannot share {}: {e}", log_path.display()))?;
        let mut cmd = Command::new(&self.kids[i].bin);
        cmd.arg("run")
            .arg("--prefix")
            .arg(&self.prefix)
            .arg("--config")
            .arg(&self.config)
            .arg("--run-dir")
            .arg(&self.run_dir)
            .stdin(Stdio::null())
            .stdout(log)
            .stderr(err)
            // Own process group: a Ctrl-C in the terminal reaches the orchestrator only,
            // which then shuts the roles down in order.
            .process_group(0);
        if let Some(cpus) = self.launch.cpus.clone() {
            // SAFETY: between fork and exec only async-signal-safe calls: CPU_SET macros
            // and sched_setaffinity on this (the child's) process.
            unsafe {
                cmd.pre_exec(move || {
                    let mut set: libc::cpu_set_t = std::mem::zeroed();
                    for &c in &cpus {
                        libc::CPU_SET(c, &mut set);
                    }
                    if libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) != 0 {
                        return Err(std::io::Error::last_os_error());
                    }
                    Ok(())
                });
            }
        }
        let child = cmd.spawn().map_err(|e| format!("cannot start {}: {e}", self.kids[i].bin.display()))?;
        let kid = &mut self.kids[i];
        kid.pid = child.id();
        kid.child = Some(child);
        kid.restart_at = None;
        let kind = if kid.restarts == 0 { "start" } else { "restart" };
        rec.event(kind, json!({ "role": role.name(), "pid": kid.pid, "restarts": kid.restarts, "log": log_path.display().to_string() }));
        Ok(())
    }
}

impl Supervisor for Processes {
    fn members(&self, _: &HashMap<Role, Status>) -> Vec<Member> {
        self.kids
            .iter()
            .filter(|k| k.child.is_some())
            .map(|k| Member { role: k.role, pid: k.pid, tid: None, restarts: k.restarts })
            .collect()
    }

    fn check(&mut self, rec: &mut Recorder) -> Result<(), String> {
        let sv = self.supervision.clone();
        for i in 0..self.kids.len() {
            let role = self.kids[i].role;
            // try_wait reaps: a dead child never lingers as a zombie that iceoryx2 would
            // still count as alive.
            let exited = match self.kids[i].child.as_mut().map(|c| c.try_wait()) {
                Some(Ok(Some(status))) => Some(status),
                _ => None,
            };
            if let Some(status) = exited {
                let log = self.log_path(role);
                let kid = &mut self.kids[i];
                kid.child = None;
                rec.event("exit", json!({ "role": role.name(), "pid": kid.pid, "status": status.to_string() }));
                // What the dead process left in shared memory goes before its successor comes.
                let cleaned = cleanup_dead_nodes::<ipc::Service>(&self.prefix);
                let restart = match sv.policy(role.name()) {
                    RestartPolicy::Permanent => true,
                    RestartPolicy::Transient => !status.success(),
                    RestartPolicy::Temporary => false,
                };
                if !restart {
                    kid.gone = true;
                    rec.event("gone", json!({ "role": role.name(), "policy": format!("{:?}", sv.policy(role.name())).to_lowercase() }));
                    if role == Role::Environment {
                        return Err(format!(
                            "the environment ended ({status}) and its policy does not restart it: the run cannot go on"
                        ));
                    }
                    continue;
                }
                let now = Instant::now();
                let window = Duration::from_secs_f32(sv.window_seconds);
                kid.recent.retain(|t| now.duration_since(*t) < window);
                if kid.recent.len() as u32 >= sv.max_restarts {
                    return Err(format!(
                        "{} kept dying: {} restarts within {:.0} s (last: {status}); giving up. Its log is {}",
                        role.name(),
                        kid.recent.len(),
                        sv.window_seconds,
                        log.display()
                    ));
                }
                let delay = match kid.recent.len() {
                    0 => 0.0,
                    k => (sv.backoff_initial_seconds * 2f32.powi(k as i32 - 1)).min(sv.backoff_max_seconds),
                };
                kid.recent.push(now);
                kid.restarts += 1;
                kid.restart_at = Some(now + Duration::from_secs_f32(delay));
                rec.event("backoff", json!({ "role": role.name(), "delay_s": delay, "cleaned_nodes": cleaned }));
            }
            if self.kids[i].restart_at.is_some_and(|t| Instant::now() >= t) {
                self.start(i, rec)?;
            }
        }
        Ok(())
    }

    fn stop(&mut self, rec: &mut Recorder, timeout: Duration) {
        let deadline = Instant::now() + timeout;
        for k in &mut self.kids {
            let Some(child) = k.child.as_mut() else { continue };
            loop {
                match child.try_wait() {
                    Ok(Some(status)) => {
                        rec.event("exit", json!({ "role": k.role.name(), "pid": k.pid, "status": status.to_string() }));
                        break;
                    }
                    Ok(None) if Instant::now() < deadline => std::thread::sleep(Duration::from_millis(20)),
                    _ => {
                        let _ = child.kill();
                        let _ = child.wait();
                        rec.event(
                            "killed",
                            json!({ "role": k.role.name(), "pid": k.pid, "why": "did not exit after Shutdown" }),
                        );
                        break;
                    }
                }
            }
            k.child = None;
        }
    }
}

impl Drop for Processes {
    fn drop(&mut self) {
        for k in &mut self.kids {
            if let Some(c) = k.child.as_mut() {
                if let Ok(None) = c.try_wait() {
                    let _ = c.kill();
                    let _ = c.wait();
                }
            }
        }
    }
}

/// The four roles as threads of this process, over `local::Service`: the same code as the
/// binaries run, for tests and for `orchestrator up --in-process`.
pub struct Threads {
    threads: Vec<(Role, Option<RoleThread>)>,
}

/// A role running as a thread; it ends with the role's result.
type RoleThread = JoinHandle<Result<(), mdb_node::RoleError>>;

impl Threads {
    pub fn spawn(cfg: &Config, prefix: &str, run_dir: &Path, rec: &mut Recorder) -> Result<Self, String> {
        let mut threads = Vec::new();
        for &role in cfg.mode.roles() {
            let (cfg, prefix, dir) = (cfg.clone(), prefix.to_string(), run_dir.to_path_buf());
            let h = std::thread::Builder::new()
                .name(role.name().to_string())
                .spawn(move || match role {
                    Role::Environment => mdb_environment::node::run::<local::Service>(&cfg, &prefix, Some(&dir)),
                    Role::WorldEvolver => mdb_world_evolver::run::<local::Service>(&cfg, &prefix, Some(&dir)),
                    Role::InternalEvolver => mdb_internal_evolver::run::<local::Service>(&cfg, &prefix, Some(&dir)),
                    _ => mdb_strategy_evolver::run::<local::Service>(&cfg, &prefix, Some(&dir)),
                })
                .map_err(|e| format!("cannot start the {} thread: {e}", role.name()))?;
            rec.event("start", json!({ "role": role.name(), "thread": true }));
            threads.push((role, Some(h)));
        }
        Ok(Self { threads })
    }
}

impl Supervisor for Threads {
    fn members(&self, statuses: &HashMap<Role, Status>) -> Vec<Member> {
        self.threads
            .iter()
            .map(|(r, _)| Member {
                role: *r,
                pid: std::process::id(),
                tid: statuses.get(r).map(|s| s.pid),
                restarts: 0,
            })
            .collect()
    }

    fn check(&mut self, rec: &mut Recorder) -> Result<(), String> {
        for (role, slot) in &mut self.threads {
            if slot.as_ref().is_some_and(|h| h.is_finished()) {
                let why = match slot.take().map(|h| h.join()) {
                    Some(Ok(Ok(()))) => "ended".to_string(),
                    Some(Ok(Err(e))) => e.to_string(),
                    _ => "panicked".to_string(),
                };
                rec.event("exit", json!({ "role": role.name(), "thread": true, "why": why }));
                return Err(format!("the {} thread stopped unexpectedly: {why}", role.name()));
            }
        }
        Ok(())
    }

    fn stop(&mut self, rec: &mut Recorder, timeout: Duration) {
        let deadline = Instant::now() + timeout;
        for (role, slot) in &mut self.threads {
            while slot.as_ref().is_some_and(|h| !h.is_finished()) && Instant::now() < deadline {
                std::thread::sleep(Duration::from_millis(20));
            }
            match slot.take() {
                Some(h) if h.is_finished() => {
                    let r = h.join();
                    rec.event("exit", json!({ "role": role.name(), "thread": true, "ok": matches!(r, Ok(Ok(()))) }));
                }
                Some(_) => rec.event("stuck", json!({ "role": role.name(), "thread": true })),
                None => {}
            }
        }
    }
}
