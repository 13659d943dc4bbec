//! The roles as child processes (multi-process runs over `ipc::Service`) or as threads of this
//! process (`--in-process`, over `local::Service`), supervised the Erlang/OTP way: each role
//! has a restart policy (`permanent`, `transient`, `temporary`), restarts back off
//! exponentially, and more than `max_restarts` restarts within `window_seconds` stop the run.

use crate::cycle::{Member, Supervisor};
use crate::error::{Error, SupervisionError};
use crate::files::{ProcessTotal, RunEvent};
use crate::record::Recorder;
use iceoryx2::prelude::{ipc, local};
use mdb_experiment::config::{Config, RestartPolicy, SupervisionConfig};
use mdb_node::transport::cleanup_dead_nodes;
use mdb_node::RoleError;
use mdb_wire::messages::Status;
use mdb_wire::Role;
use std::collections::{BTreeMap, HashMap};
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Where the role binaries are: next to this executable.
pub fn binary(role: Role) -> Result<PathBuf, SupervisionError> {
    let fail = |binary: PathBuf, problem: String| SupervisionError::Start { role: role.name().into(), binary, problem };
    let me =
        std::env::current_exe().map_err(|e| fail(PathBuf::new(), format!("cannot locate the orchestrator: {e}")))?;
    let p = me.with_file_name(role.name());
    if !p.is_file() {
        return Err(fail(p, "no such file: build every role with `cargo build --release --workspace`".into()));
    }
    Ok(p)
}

/// How a reaped child ended, with the CPU time it used.
struct Ended {
    status: std::process::ExitStatus,
    cpu_seconds: f64,
}

/// Reaps child `pid` if it has ended (`wait4`, which also gives its rusage: its exact CPU
/// time; not its peak memory, whose `ru_maxrss` counts the parent's pages shared between fork
/// and exec). Reaping at once matters: a zombie keeps iceoryx2 thinking its node is alive.
fn reap(pid: u32, block: bool) -> Option<Ended> {
    use std::os::unix::process::ExitStatusExt;
    let mut status = 0;
    // SAFETY: rusage is plain data that wait4 fills in.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    // SAFETY: waiting on our own child; status and usage are valid for writes.
    let r = unsafe { libc::wait4(pid as i32, &mut status, if block { 0 } else { libc::WNOHANG }, &mut usage) };
    if r != pid as i32 {
        return None;
    }
    let secs = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    Some(Ended {
        status: std::process::ExitStatus::from_raw(status),
        cpu_seconds: secs(usage.ru_utime) + secs(usage.ru_stime),
    })
}

struct Kid {
    role: Role,
    bin: PathBuf,
    /// Arguments before the role's own (`run --prefix …`): a foreign environment's.
    args: Vec<String>,
    /// The running process (reaped with [`reap`], never with `Child::wait`).
    child: Option<Child>,
    pid: u32,
    restarts: u32,
    /// When recent restarts happened (for the intensity limit and the backoff).
    recent: Vec<Instant>,
    /// A restart waiting for its backoff to pass.
    restart_at: Option<Instant>,
    /// Ended for good (its policy said not to restart it).
    gone: bool,
    /// CPU and peak memory of the processes of this role that have ended.
    used: ProcessTotal,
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

/// The roles as child processes, supervised: reaped as soon as they end, restarted per
/// their policy with exponential backoff, and given up on past the intensity limit.
pub struct Processes {
    kids: Vec<Kid>,
    /// The run's experiment fingerprint, given to every role as `MDB_EXPERIMENT` (the pair
    /// log's header: what an environment not of this build cannot compute).
    experiment: u64,
    prefix: String,
    config: PathBuf,
    run_dir: PathBuf,
    supervision: SupervisionConfig,
    launch: Launch,
}

impl Processes {
    /// Starts `roles` with `run --prefix P --config C --run-dir D`; each one's output goes to
    /// `D/logs/ROLE.log`.
    pub fn spawn(
        cfg: &Config,
        roles: &[Role],
        prefix: &str,
        config: &Path,
        run_dir: &Path,
        launch: Launch,
        rec: &mut Recorder,
    ) -> Result<Self, Error> {
        if let Some(cpus) = &launch.cpus {
            let n = available_cpus();
            if let Some(bad) = cpus.iter().find(|c| **c >= n) {
                return Err(Error::Usage(format!(
                    "--cpus: CPU {bad} does not exist: this machine offers CPUs 0..{} to this process",
                    n.saturating_sub(1)
                )));
            }
        }
        let mut kids = Vec::new();
        for &role in roles {
            let foreign = cfg.environment.as_ref().filter(|_| role == Role::Environment);
            let (bin, args) = match (launch.binaries.iter().find(|(r, _)| *r == role), foreign) {
                (Some((_, b)), _) => (b.clone(), Vec::new()),
                (None, Some(e)) => (PathBuf::from(&e.command[0]), e.command[1..].to_vec()),
                (None, None) => (binary(role)?, Vec::new()),
            };
            kids.push(Kid {
                role,
                bin,
                args,
                child: None,
                pid: 0,
                restarts: 0,
                recent: Vec::new(),
                restart_at: None,
                gone: false,
                used: ProcessTotal { cpu_seconds: 0.0, peak_rss_mb: None },
            });
        }
        let mut me = Self {
            kids,
            experiment: mdb_node::checkpoint::experiment(cfg),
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

    fn start(&mut self, i: usize, rec: &mut Recorder) -> Result<(), Error> {
        let role = self.kids[i].role;
        let log_path = self.log_path(role);
        let fail = |problem: String| SupervisionError::Start {
            role: role.name().into(),
            binary: self.kids[i].bin.clone(),
            problem,
        };
        let log = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&log_path)
            .map_err(|e| fail(format!("cannot open {}: {e}", log_path.display())))?;
        let err = log.try_clone().map_err(|e| fail(format!("cannot share {}: {e}", log_path.display())))?;
        let mut cmd = Command::new(&self.kids[i].bin);
        cmd.args(&self.kids[i].args)
            .env("MDB_EXPERIMENT", self.experiment.to_string())
            .arg("run")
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
        let child = cmd.spawn().map_err(|e| fail(e.to_string()))?;
        let kid = &mut self.kids[i];
        kid.pid = child.id();
        kid.child = Some(child);
        kid.restart_at = None;
        let log = log_path.display().to_string();
        rec.event(if kid.restarts == 0 {
            RunEvent::Start { role: role.name().into(), pid: Some(kid.pid), restarts: 0, log: Some(log) }
        } else {
            RunEvent::Restart { role: role.name().into(), pid: kid.pid, restarts: kid.restarts, log }
        });
        Ok(())
    }

    /// Accounts for a reaped process of kid `i` and decides, per its policy, whether and
    /// when it comes back.
    fn ended(&mut self, i: usize, e: Ended, rec: &mut Recorder) -> Result<(), Error> {
        let sv = &self.supervision;
        let log = self.log_path(self.kids[i].role);
        let kid = &mut self.kids[i];
        let role = kid.role.name();
        kid.child = None;
        kid.used.cpu_seconds += e.cpu_seconds;
        rec.event(RunEvent::Exit { role: role.into(), pid: Some(kid.pid), status: e.status.to_string() });
        // What the dead process left in shared memory goes before its successor comes.
        let cleaned = cleanup_dead_nodes::<ipc::Service>(&self.prefix);
        if e.status.code() == Some(mdb_node::error::EXIT_REFUSED.into()) {
            kid.gone = true;
            return Err(SupervisionError::Refused { role: role.into(), why: last_error(&log), log }.into());
        }
        let policy = sv.policy(role);
        let restart = match policy {
            RestartPolicy::Permanent => true,
            RestartPolicy::Transient => !e.status.success(),
            RestartPolicy::Temporary => false,
        };
        if !restart {
            kid.gone = true;
            rec.event(RunEvent::Gone { role: role.into(), policy: policy.name().into() });
            if kid.role == Role::Environment {
                return Err(SupervisionError::EnvironmentGone { status: e.status.to_string() }.into());
            }
            return Ok(());
        }
        let now = Instant::now();
        let window = Duration::from_secs_f32(sv.window_seconds);
        kid.recent.retain(|t| now.duration_since(*t) < window);
        if kid.recent.len() as u32 >= sv.max_restarts {
            return Err(SupervisionError::GaveUp {
                role: role.into(),
                restarts: kid.recent.len(),
                window: sv.window_seconds,
                last: e.status.to_string(),
                log,
            }
            .into());
        }
        let delay = match kid.recent.len() {
            0 => 0.0,
            k => (sv.backoff_initial_seconds * 2f32.powi(k as i32 - 1)).min(sv.backoff_max_seconds),
        };
        kid.recent.push(now);
        kid.restarts += 1;
        kid.restart_at = Some(now + Duration::from_secs_f32(delay));
        rec.event(RunEvent::Backoff { role: role.into(), delay_s: delay as f64, cleaned_nodes: cleaned });
        Ok(())
    }
}

/// The last error a role wrote to its log (what it refused), or a pointer to the log.
fn last_error(log: &Path) -> String {
    let text = std::fs::read_to_string(log).unwrap_or_default();
    text.lines().rev().find(|l| l.contains("error:")).map_or_else(|| "see its log".into(), |l| l.trim().to_string())
}

/// The CPUs this process may run on (its affinity), at least 1.
pub fn available_cpus() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

impl Supervisor for Processes {
    fn members(&self, _: &HashMap<Role, Status>) -> Vec<Member> {
        self.kids
            .iter()
            .map(|k| Member {
                role: k.role,
                pid: k.pid,
                tid: None,
                restarts: k.restarts,
                running: k.child.is_some(),
                gone: k.gone,
                host: None,
            })
            .collect()
    }

    fn check(&mut self, rec: &mut Recorder) -> Result<(), Error> {
        for i in 0..self.kids.len() {
            if self.kids[i].child.is_some() {
                if let Some(e) = reap(self.kids[i].pid, false) {
                    self.ended(i, e, rec)?;
                }
            }
            if self.kids[i].restart_at.is_some_and(|t| Instant::now() >= t) {
                self.start(i, rec)?;
            }
        }
        Ok(())
    }

    fn kill(&mut self, role: Role) {
        if let Some(k) = self.kids.iter_mut().find(|k| k.role == role && k.child.is_some()) {
            // SAFETY: signalling our own child, which has not been reaped (its pid is ours).
            unsafe { libc::kill(k.pid as i32, libc::SIGKILL) };
        }
    }

    fn stop(&mut self, rec: &mut Recorder, timeout: Duration) -> BTreeMap<String, ProcessTotal> {
        let deadline = Instant::now() + timeout;
        for k in &mut self.kids {
            if k.child.take().is_none() {
                continue;
            }
            let ended = loop {
                if let Some(e) = reap(k.pid, false) {
                    rec.event(RunEvent::Exit {
                        role: k.role.name().into(),
                        pid: Some(k.pid),
                        status: e.status.to_string(),
                    });
                    break e;
                }
                if Instant::now() >= deadline {
                    // SAFETY: killing our own unreaped child.
                    unsafe { libc::kill(k.pid as i32, libc::SIGKILL) };
                    rec.event(RunEvent::Killed {
                        role: k.role.name().into(),
                        pid: Some(k.pid),
                        why: "did not exit after Shutdown".into(),
                    });
                    match reap(k.pid, true) {
                        Some(e) => break e,
                        None => break Ended { status: std::process::ExitStatus::default(), cpu_seconds: 0.0 },
                    }
                }
                std::thread::sleep(Duration::from_millis(20));
            };
            k.used.cpu_seconds += ended.cpu_seconds;
        }
        self.kids.iter().map(|k| (k.role.name().to_string(), k.used)).collect()
    }
}

impl Drop for Processes {
    fn drop(&mut self) {
        for k in &mut self.kids {
            if k.child.take().is_some() {
                // SAFETY: killing and reaping our own unreaped child.
                unsafe { libc::kill(k.pid as i32, libc::SIGKILL) };
                reap(k.pid, true);
            }
        }
    }
}

/// The roles as threads of this process, over `local::Service`: the same code as the
/// binaries run, for tests and for `orchestrator up --in-process`.
pub struct Threads {
    threads: Vec<(Role, Option<RoleThread>)>,
}

/// A role running as a thread; it ends with the role's result.
type RoleThread = JoinHandle<Result<(), RoleError>>;

impl Threads {
    pub fn spawn(cfg: &Config, prefix: &str, run_dir: &Path, rec: &mut Recorder) -> Result<Self, Error> {
        let mut threads = Vec::new();
        for &role in cfg.mode.roles() {
            let (cfg, prefix, dir) = (cfg.clone(), prefix.to_string(), run_dir.to_path_buf());
            let run = match role {
                Role::Environment => mdb_environment::node::run::<local::Service>,
                Role::WorldEvolver => mdb_world_evolver::run::<local::Service>,
                Role::InternalEvolver => mdb_internal_evolver::run::<local::Service>,
                Role::StrategyEvolver => mdb_strategy_evolver::run::<local::Service>,
                Role::Orchestrator => return Err(Error::Internal("the orchestrator is not a role it starts".into())),
            };
            let h = std::thread::Builder::new()
                .name(role.name().to_string())
                .spawn(move || run(&cfg, &prefix, Some(&dir)))
                .map_err(|e| SupervisionError::Start {
                    role: role.name().into(),
                    binary: PathBuf::from("(thread)"),
                    problem: e.to_string(),
                })?;
            rec.event(RunEvent::Start { role: role.name().into(), pid: None, restarts: 0, log: None });
            threads.push((role, Some(h)));
        }
        Ok(Self { threads })
    }
}

impl Supervisor for Threads {
    fn members(&self, statuses: &HashMap<Role, Status>) -> Vec<Member> {
        self.threads
            .iter()
            .map(|(r, h)| Member {
                role: *r,
                pid: std::process::id(),
                tid: statuses.get(r).map(|s| s.pid),
                restarts: 0,
                running: h.is_some(),
                gone: false,
                host: None,
            })
            .collect()
    }

    fn check(&mut self, rec: &mut Recorder) -> Result<(), Error> {
        for (role, slot) in &mut self.threads {
            if slot.as_ref().is_some_and(|h| h.is_finished()) {
                let why = match slot.take().map(|h| h.join()) {
                    Some(Ok(Ok(()))) => "ended".to_string(),
                    Some(Ok(Err(e))) => e.to_string(),
                    _ => "panicked".to_string(),
                };
                rec.event(RunEvent::Exit { role: role.name().into(), pid: None, status: why.clone() });
                return Err(SupervisionError::ThreadStopped { role: role.name().into(), why }.into());
            }
        }
        Ok(())
    }

    /// A thread cannot be killed: a hung role in-process stops the run (the watchdog says so).
    fn kill(&mut self, _role: Role) {}

    fn stop(&mut self, rec: &mut Recorder, timeout: Duration) -> BTreeMap<String, ProcessTotal> {
        let deadline = Instant::now() + timeout;
        for (role, slot) in &mut self.threads {
            while slot.as_ref().is_some_and(|h| !h.is_finished()) && Instant::now() < deadline {
                std::thread::sleep(Duration::from_millis(20));
            }
            match slot.take() {
                Some(h) if h.is_finished() => {
                    let status = match h.join() {
                        Ok(Ok(())) => "ok".to_string(),
                        Ok(Err(e)) => e.to_string(),
                        Err(_) => "panicked".to_string(),
                    };
                    rec.event(RunEvent::Exit { role: role.name().into(), pid: None, status });
                }
                Some(_) => rec.event(RunEvent::Killed {
                    role: role.name().into(),
                    pid: None,
                    why: "a thread that did not stop after Shutdown (left behind)".into(),
                }),
                None => {}
            }
        }
        // Threads have no rusage of their own: the cycle's last /proc samples are the totals.
        BTreeMap::new()
    }
}
