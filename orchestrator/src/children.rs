//! The roles as child processes (multi-process runs over `ipc::Service`) or as threads of this
//! process (`--in-process`, over `local::Service`).

use crate::cycle::{Member, Supervisor};
use crate::record::Recorder;
use iceoryx2::prelude::local;
use mdb_shared::config::Config;
use mdb_shared::messages::Status;
use mdb_shared::transport::Role;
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
    child: Child,
    restarts: u32,
}

/// The four roles as child processes.
pub struct Processes {
    kids: Vec<Kid>,
    run_dir: PathBuf,
}

impl Processes {
    /// Starts every role with `run --prefix P --config C --run-dir D`; each one's output goes
    /// to `D/logs/ROLE.log`.
    pub fn spawn(prefix: &str, config: &Path, run_dir: &Path, rec: &mut Recorder) -> Result<Self, String> {
        let bins: Vec<(Role, PathBuf)> =
            Role::CHILDREN.iter().map(|&r| binary(r).map(|b| (r, b))).collect::<Result<_, _>>()?;
        let mut me = Self { kids: Vec::new(), run_dir: run_dir.to_path_buf() };
        for (role, bin) in bins {
            let log_path = run_dir.join("logs").join(format!("{}.log", role.name()));
            let log =
                std::fs::File::create(&log_path).map_err(|e| format!("cannot create {}: {e}", log_path.display()))?;
            let err = log.try_clone().map_err(|e| format!("cannot share {}: {e}", log_path.display()))?;
            let child = Command::new(&bin)
                .arg("run")
                .arg("--prefix")
                .arg(prefix)
                .arg("--config")
                .arg(config)
                .arg("--run-dir")
                .arg(run_dir)
                .stdin(Stdio::null())
                .stdout(log)
                .stderr(err)
                // Own process group: a Ctrl-C in the terminal reaches the orchestrator only,
                // which then shuts the roles down in order.
                .process_group(0)
                .spawn()
                .map_err(|e| format!("cannot start {}: {e}", bin.display()))?;
            rec.event(
                "start",
                json!({ "role": role.name(), "pid": child.id(), "log": log_path.display().to_string() }),
            );
            me.kids.push(Kid { role, child, restarts: 0 });
        }
        Ok(me)
    }

    pub fn pids(&self) -> Vec<(Role, u32)> {
        self.kids.iter().map(|k| (k.role, k.child.id())).collect()
    }
}

impl Supervisor for Processes {
    fn members(&self, _: &HashMap<Role, Status>) -> Vec<Member> {
        self.kids.iter().map(|k| Member { role: k.role, pid: k.child.id(), tid: None, restarts: k.restarts }).collect()
    }

    fn check(&mut self, rec: &mut Recorder) -> Result<(), String> {
        for k in &mut self.kids {
            // try_wait reaps: a dead child never lingers as a zombie that iceoryx2 would still
            // count as alive.
            if let Ok(Some(status)) = k.child.try_wait() {
                rec.event("exit", json!({ "role": k.role.name(), "pid": k.child.id(), "status": status.to_string() }));
                let log = self.run_dir.join("logs").join(format!("{}.log", k.role.name()));
                return Err(format!(
                    "{} (pid {}) exited unexpectedly ({status}); its log is {}",
                    k.role.name(),
                    k.child.id(),
                    log.display()
                ));
            }
        }
        Ok(())
    }

    fn stop(&mut self, rec: &mut Recorder, timeout: Duration) {
        let deadline = Instant::now() + timeout;
        for k in &mut self.kids {
            loop {
                match k.child.try_wait() {
                    Ok(Some(status)) => {
                        rec.event(
                            "exit",
                            json!({ "role": k.role.name(), "pid": k.child.id(), "status": status.to_string() }),
                        );
                        break;
                    }
                    Ok(None) if Instant::now() < deadline => std::thread::sleep(Duration::from_millis(20)),
                    _ => {
                        let _ = k.child.kill();
                        let _ = k.child.wait();
                        rec.event(
                            "killed",
                            json!({ "role": k.role.name(), "pid": k.child.id(), "why": "did not exit after Shutdown" }),
                        );
                        break;
                    }
                }
            }
        }
    }
}

impl Drop for Processes {
    fn drop(&mut self) {
        for k in &mut self.kids {
            if let Ok(None) = k.child.try_wait() {
                let _ = k.child.kill();
                let _ = k.child.wait();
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
type RoleThread = JoinHandle<Result<(), String>>;

impl Threads {
    pub fn spawn(cfg: &Config, prefix: &str, rec: &mut Recorder) -> Result<Self, String> {
        let mut threads = Vec::new();
        for role in Role::CHILDREN {
            let (cfg, prefix) = (cfg.clone(), prefix.to_string());
            let h = std::thread::Builder::new()
                .name(role.name().to_string())
                .spawn(move || match role {
                    Role::Environment => mdb_environment::node::run::<local::Service>(&cfg, &prefix),
                    Role::WorldEvolver => mdb_world_evolver::run::<local::Service>(&cfg, &prefix),
                    Role::InternalEvolver => mdb_internal_evolver::run::<local::Service>(&cfg, &prefix),
                    _ => mdb_strategy_evolver::run::<local::Service>(&cfg, &prefix),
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
                    Some(Ok(Err(e))) => e,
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
