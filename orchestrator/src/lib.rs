//! The orchestrator: starts the four roles of Fig. 1 (as processes over `ipc::Service`, or as
//! threads over `local::Service`), drives the cycle, watches the roles and records the run.
//!
//! * [`cycle`]: the driver, generic over the transport;
//! * [`children`]: the roles as child processes or as threads;
//! * [`record`]: the recorder of a run directory; [`files`]: its files, typed;
//! * [`procs`]: CPU and memory from `/proc`;
//! * [`report`], [`replay`], [`rerun`], [`sweep`], [`chaos`], [`bench`]: what is made of runs;
//! * [`up`], [`status`], [`down`]: the commands; [`error`]: why one failed.

pub mod adapt;
pub mod bench;
pub mod chaos;
pub mod children;
pub mod compare;
pub mod concurrent;
pub mod cycle;
pub mod diagnose;
pub mod error;
pub mod files;
pub mod netns;
pub mod peer;
pub mod procs;
pub mod record;
#[cfg(feature = "zenoh")]
pub mod remote;
pub mod replay;
pub mod report;
pub mod rerun;
pub mod slurm;
pub mod sweep;

pub use error::Error;

use files::{read_json, LiveStatus, RunEvent, RunInfo, RunState, Summary};
use iceoryx2::prelude::{ipc, local};
use mdb_experiment::config::{Config, Mode};
use mdb_node::transport::{new_prefix, remove_run_files};
use mdb_wire::Task;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// What `orchestrator up` was asked for.
#[derive(Debug, Clone, Default)]
pub struct UpOptions {
    pub task: Option<Task>,
    /// How strategies are found (`mdb` = the paper; the baselines).
    pub mode: Option<Mode>,
    pub iterations: Option<u64>,
    pub seed: Option<u64>,
    pub config: Option<PathBuf>,
    pub run_dir: Option<PathBuf>,
    pub in_process: bool,
    pub launch: children::Launch,
    /// Continue the interrupted run in this directory from its checkpoints.
    pub resume: Option<PathBuf>,
    /// No progress line on stderr (lives run by `sweep`, `chaos`, `bench`).
    pub quiet: bool,
    /// Lock-step or concurrent (`--cycle`), and the concurrent cycle's pace (`--realtime`).
    pub cycle: Option<mdb_experiment::Cycle>,
    pub realtime: Option<f32>,
    /// Overrides `supervision.max_restarts` (`chaos --max-restarts`).
    pub max_restarts: Option<u32>,
    /// Overrides `timeouts.watchdog_seconds` (`chaos --watchdog-seconds`).
    pub watchdog_seconds: Option<f32>,
}

/// The experiment of a run: the file (or `Config::default_experiment`), then the command-line
/// overrides.
pub fn effective_config(o: &UpOptions) -> Result<Config, Error> {
    let mut cfg = match &o.config {
        // Checked after the overrides: `--iterations 400` may make an event at 350 valid.
        Some(p) => mdb_node::files::load_config_unchecked(p)?,
        None => Config::default_experiment(o.task.unwrap_or(Task::Walk)),
    };
    if let Some(t) = o.task {
        if o.config.is_some() && t != cfg.task {
            return Err(Error::Usage(format!(
                "--task {} contradicts task = \"{}\" in the config file",
                t.name(),
                cfg.task.name()
            )));
        }
    }
    if let Some(n) = o.iterations {
        cfg.iterations = n;
    }
    if let Some(m) = o.mode {
        cfg.mode = m;
    }
    if let Some(s) = o.seed {
        cfg.seed = s;
    }
    if let Some(c) = o.cycle {
        cfg.cycle = c;
    }
    if let Some(r) = o.realtime {
        cfg.realtime = r;
    }
    if let Some(n) = o.max_restarts {
        cfg.supervision.max_restarts = n;
    }
    if let Some(w) = o.watchdog_seconds {
        cfg.timeouts.watchdog_seconds = w;
    }
    cfg.validate().map_err(|mut e| {
        let given = [
            ("iterations", o.iterations.is_some(), "--iterations"),
            ("mode", o.mode.is_some(), "--mode"),
            ("seed", o.seed.is_some(), "--seed"),
            ("cycle", o.cycle.is_some(), "--cycle"),
            ("realtime", o.realtime.is_some(), "--realtime"),
            ("supervision.max_restarts", o.max_restarts.is_some(), "--max-restarts"),
            ("timeouts.watchdog_seconds", o.watchdog_seconds.is_some(), "--watchdog-seconds"),
        ];
        if let Some((_, _, flag)) = given.iter().find(|(field, set, _)| *set && *field == e.field) {
            e.allowed += &format!(" (given on the command line: {flag})");
        } else if let Some(p) = &o.config {
            if o.iterations.is_some() && (e.field.starts_with("events") || e.field.starts_with("restarts")) {
                e.allowed += " (with --iterations from the command line)";
            }
            let text = std::fs::read_to_string(p).unwrap_or_default();
            e = e.at(Some(p), &mdb_experiment::keys::KeyLines::of(&text));
        }
        e
    })?;
    Ok(cfg)
}

fn timestamp() -> String {
    let now = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_secs()).unwrap_or(0)
        as libc::time_t;
    // SAFETY: localtime_r writes only into `tm`, which lives on this stack frame.
    let mut tm: libc::tm = unsafe { std::mem::zeroed() };
    unsafe { libc::localtime_r(&now, &mut tm) };
    format!(
        "{:04}{:02}{:02}-{:02}{:02}{:02}",
        tm.tm_year + 1900,
        tm.tm_mon + 1,
        tm.tm_mday,
        tm.tm_hour,
        tm.tm_min,
        tm.tm_sec
    )
}

fn default_run_dir(cfg: &Config) -> PathBuf {
    let base = PathBuf::from("runs").join(format!("{}-{}-seed{}", timestamp(), cfg.task.name(), cfg.seed));
    let mut dir = base.clone();
    let mut n = 2;
    while dir.exists() {
        dir = PathBuf::from(format!("{}-{n}", base.display()));
        n += 1;
    }
    dir
}

/// Where runs register their prefix, so the next `up` can clean up after a run whose
/// orchestrator was killed.
fn registry() -> PathBuf {
    std::env::temp_dir().join("mdb-runs")
}

/// Whether process `pid` runs: it exists and is not a zombie (a killed process nobody has
/// reaped yet still answers signal 0).
fn alive(pid: i32) -> bool {
    if pid <= 0 {
        return false;
    }
    match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
        Ok(stat) => {
            stat.rfind(')').and_then(|i| stat.get(i + 2..i + 3)).is_some_and(|state| state != "Z" && state != "X")
        }
        Err(_) => false,
    }
}

/// A run's entry in the registry: run `prefix` is this process's, so that whoever starts next
/// cleans up after it if this process is killed. Dropped (once the run's files are removed),
/// the entry goes.
pub(crate) struct Registered(PathBuf);

impl Registered {
    pub(crate) fn new(prefix: &str) -> Self {
        let _ = std::fs::create_dir_all(registry());
        let entry = registry().join(prefix);
        let _ = std::fs::write(&entry, std::process::id().to_string());
        Self(entry)
    }
}

impl Drop for Registered {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

/// Removes what runs whose orchestrator (or agent) is gone left in shared memory; returns their
/// prefixes.
pub fn clean_dead_runs() -> Vec<String> {
    let mut cleaned = Vec::new();
    let Ok(entries) = std::fs::read_dir(registry()) else { return cleaned };
    for e in entries.flatten() {
        let prefix = e.file_name().to_string_lossy().to_string();
        let pid: i32 = std::fs::read_to_string(e.path()).ok().and_then(|s| s.trim().parse().ok()).unwrap_or(0);
        if !alive(pid) {
            remove_run_files(&prefix);
            let _ = std::fs::remove_file(e.path());
            cleaned.push(prefix);
        }
    }
    cleaned
}

/// A life that ran to its end: its summary, and where its report is (or why it could not be
/// drawn: the life is on disk either way).
pub struct Life {
    pub summary: Summary,
    pub report: Result<PathBuf, Error>,
}

/// `orchestrator up`: one whole life of the robot.
pub fn up(o: &UpOptions) -> Result<Life, Error> {
    let (cfg, run_dir) = match &o.resume {
        Some(dir) => {
            if o.config.is_some() || o.task.is_some() || o.mode.is_some() || o.seed.is_some() || o.run_dir.is_some() {
                return Err(Error::Usage("--resume continues a run as it was configured: only --iterations (to extend it) may be given with it".into()));
            }
            let mut cfg = mdb_node::files::load_config(&dir.join("config.toml"))?;
            if let Some(n) = o.iterations {
                cfg.iterations = n;
            }
            cfg.validate()?;
            if o.iterations.is_some() {
                let p = dir.join("config.toml");
                std::fs::write(&p, cfg.to_toml()).map_err(|source| files::RunFileError::Io {
                    path: p,
                    action: "update",
                    source,
                })?;
            }
            (cfg, dir.clone())
        }
        None => {
            let cfg = effective_config(o)?;
            let dir = o.run_dir.clone().unwrap_or_else(|| default_run_dir(&cfg));
            (cfg, dir)
        }
    };
    // Refused before anything is made of the run directory.
    if !mdb_strategy_evolver::direct::supports(cfg.mode) {
        return Err(Error::Usage(format!(
            "mode {}: this build has no Bayesian optimisation; build it with `cargo build --release --workspace --features mdb-strategy-evolver/bo`",
            cfg.mode.name()
        )));
    }
    if let (Some(e), true) = (&cfg.environment, o.in_process) {
        return Err(Error::Usage(format!(
            "--in-process runs every role as a thread of this process, and the experiment's environment is a program \
             of its own ([environment] command = {:?}): run it without --in-process",
            e.command
        )));
    }
    if !cfg.hosts.is_empty() {
        if o.in_process {
            return Err(Error::Usage(
                "--in-process runs every role in this process: an experiment with [hosts] needs processes".into(),
            ));
        }
        if !cfg!(feature = "zenoh") {
            return Err(Error::Usage(
                "the experiment places roles on other hosts ([hosts]), and this build has no zenoh: build it with \
                 `cargo build --release --workspace --features mdb-orchestrator/zenoh`"
                    .into(),
            ));
        }
    }
    if let Some(cpus) = &o.launch.cpus {
        let n = children::available_cpus();
        if let Some(bad) = cpus.iter().find(|c| **c >= n) {
            return Err(Error::Usage(format!(
                "--cpus: CPU {bad} is not one this process may run on (it may use CPUs 0..{})",
                n.saturating_sub(1)
            )));
        }
    }
    let cleaned = clean_dead_runs();
    let prefix = new_prefix();
    let transport = match (o.in_process, cfg.hosts.is_empty()) {
        (true, _) => "local",
        (false, true) => "ipc",
        (false, false) => "ipc+zenoh",
    };
    let info = RunInfo {
        transport: transport.into(),
        prefix: prefix.clone(),
        orchestrator_pid: std::process::id(),
        started: timestamp(),
        task: cfg.task,
        seed: cfg.seed,
        iterations: cfg.iterations,
    };
    let mut rec = match &o.resume {
        Some(_) => record::Recorder::resume(&run_dir, &cfg, &info)?,
        None => record::Recorder::create(&run_dir, &cfg, &info)?,
    };
    if o.resume.is_some() {
        rec.event(RunEvent::Resume { from_iteration: rec.rows + 1 });
        if rec.rows >= cfg.iterations {
            return Err(Error::Usage(format!(
                "{} already holds {} iterations; pass --iterations N to extend it",
                run_dir.display(),
                rec.rows
            )));
        }
    }
    // So that `cd RUN_DIR && iox2 service list` (iceoryx2's own CLI) sees this run's services.
    let iox = run_dir.join("config");
    std::fs::create_dir_all(&iox)
        .and_then(|_| {
            std::fs::write(
                iox.join("iceoryx2.toml"),
                format!("# iceoryx2 configuration of this run, for the iox2 CLI\n[global]\nprefix = \"{prefix}\"\n"),
            )
        })
        .map_err(|source| files::RunFileError::Io { path: iox.clone(), action: "write", source })?;
    for p in cleaned {
        rec.event(RunEvent::Cleaned { prefix: p, why: "its orchestrator is gone".into() });
    }
    if o.run_dir.is_none() && o.resume.is_none() {
        let latest = PathBuf::from("runs").join("latest");
        let _ = std::fs::remove_file(&latest);
        if let Some(name) = run_dir.file_name() {
            let _ = std::os::unix::fs::symlink(name, &latest);
        }
    }
    if !o.quiet {
        println!(
            "experiment: {}\nseed {}, {} iterations, in {}",
            cfg.describe(),
            cfg.seed,
            cfg.iterations,
            run_dir.display()
        );
    }
    let registered = Registered::new(&prefix);
    let result = if o.in_process {
        cycle::Cycle::<local::Service>::open(&prefix).and_then(|c| {
            let mut t = children::Threads::spawn(&cfg, &prefix, &run_dir, &mut rec)?;
            c.drive(&cfg, &prefix, transport, o.quiet, &mut rec, &mut t)
        })
    } else {
        let config_path = run_dir.join("config.toml");
        cycle::Cycle::<ipc::Service>::open(&prefix).and_then(|c| {
            mdb_node::transport::restrict_run_files(&prefix);
            #[cfg(feature = "zenoh")]
            if !cfg.hosts.is_empty() {
                // The bridge and the other hosts' roles first, so that nothing local is missed.
                let mut hosts = remote::Hosts::start(&cfg, &prefix, &mut rec)?;
                let local: Vec<mdb_wire::Role> =
                    cfg.mode.roles().iter().copied().filter(|r| cfg.host_of(*r).is_none()).collect();
                let mut p = children::Processes::spawn(
                    &cfg,
                    &local,
                    &prefix,
                    &config_path,
                    &run_dir,
                    o.launch.clone(),
                    &mut rec,
                )?;
                let mut split = remote::Split { local: &mut p, hosts: &mut hosts };
                return c.drive(&cfg, &prefix, transport, o.quiet, &mut rec, &mut split);
            }
            let roles = cfg.mode.roles();
            let mut p =
                children::Processes::spawn(&cfg, roles, &prefix, &config_path, &run_dir, o.launch.clone(), &mut rec)?;
            c.drive(&cfg, &prefix, transport, o.quiet, &mut rec, &mut p)
        })
    };
    // Every role has exited (or been killed) by now: what is left of the prefix is ours to remove.
    let removed = remove_run_files(&prefix);
    drop(registered);
    rec.event(RunEvent::Cleanup { removed_files: removed });
    if let Err(e) = &result {
        rec.event(RunEvent::Error { message: e.to_string() });
    }
    let summary = result?;
    let report = report::report(&run_dir).map(|_| run_dir.join("report.md"));
    Ok(Life { summary, report })
}

/// The run directory a command refers to: the given one, or `runs/latest`.
pub fn resolve_run_dir(dir: Option<&Path>) -> Result<PathBuf, Error> {
    let latest = PathBuf::from("runs").join("latest");
    if dir.is_none() && std::fs::symlink_metadata(&latest).is_err() {
        return Err(Error::Usage(
            "no runs yet here (runs/latest does not exist): `orchestrator up` starts one, or name a RUN_DIR".into(),
        ));
    }
    let d = dir.map(Path::to_path_buf).unwrap_or(latest);
    if !d.join("run.json").is_file() {
        return Err(Error::Usage(format!("{} is not a run directory (it has no run.json)", d.display())));
    }
    Ok(d)
}

/// `orchestrator status`: the table of a run's roles.
pub fn status(dir: Option<&Path>) -> Result<String, Error> {
    let d = resolve_run_dir(dir)?;
    let info: RunInfo = read_json(&d.join("run.json"))?;
    let st: Option<LiveStatus> = read_json(&d.join("status.json")).ok();
    let running = st.as_ref().is_some_and(|s| s.state == RunState::Running) && alive(info.orchestrator_pid as i32);
    let (done, of) = st.as_ref().map_or((0, info.iterations), |s| (s.iterations, s.of));
    let elapsed = st.as_ref().map_or("-".to_string(), |s| format!("{:.1}", s.elapsed_seconds));
    let state = match st.as_ref().map(|s| s.state) {
        _ if running => "running",
        None => "starting (or never started)",
        Some(RunState::Finished) => "finished",
        Some(_) => "interrupted (continue it with `orchestrator up --resume`)",
    };
    let mut out = format!(
        "run {}  task {}  seed {}  transport {}  {state}: {done}/{of} iterations, {elapsed} s\n",
        d.display(),
        info.task.name(),
        info.seed,
        info.transport,
    );
    // A split run names each role's host; a one-host run's table is as it was.
    let split = st.iter().flat_map(|s| &s.roles).any(|r| r.host.is_some());
    let host = |h: Option<&str>| if split { format!(" {:<10}", h.unwrap_or("local")) } else { String::new() };
    out += &format!(
        "{:<17}{} {:>8} {:>10} {:>8} {:>6} {:>8} {:>9} {:>10}  waiting on\n",
        "role",
        if split { format!(" {:<10}", "host") } else { String::new() },
        "pid",
        "state",
        "restarts",
        "cpu%",
        "rss MB",
        "iteration",
        "generation"
    );
    out += &format!(
        "{:<17}{} {:>8} {:>10}\n",
        "orchestrator",
        host(None),
        info.orchestrator_pid,
        if running { "running" } else { "exited" }
    );
    let num = |v: Option<f64>, p: usize| v.map_or("-".to_string(), |x| format!("{x:.p$}"));
    let int = |v: Option<u64>| v.map_or("-".to_string(), |x| x.to_string());
    for r in st.iter().flat_map(|s| &s.roles) {
        out += &format!(
            "{:<17}{} {:>8} {:>10} {:>8} {:>6} {:>8} {:>9} {:>10}  {}\n",
            r.role,
            host(r.host.as_deref()),
            r.pid,
            if running { r.state.as_str() } else { "exited" },
            r.restarts,
            num(r.cpu_percent, 1),
            num(r.rss_mb, 1),
            int(r.iteration),
            int(r.generation),
            r.waiting_on.join(","),
        );
    }
    Ok(out)
}

/// `orchestrator down`: asks a running run to stop (SIGTERM), waits for it, and removes what
/// it left in shared memory.
pub fn down(dir: Option<&Path>) -> Result<String, Error> {
    let d = resolve_run_dir(dir)?;
    let info: RunInfo = read_json(&d.join("run.json"))?;
    let pid = info.orchestrator_pid as i32;
    if alive(pid) {
        // SAFETY: sending SIGTERM to the run's orchestrator, which handles it.
        unsafe { libc::kill(pid, libc::SIGTERM) };
        let t0 = std::time::Instant::now();
        while alive(pid) && t0.elapsed() < Duration::from_secs(20) {
            std::thread::sleep(Duration::from_millis(50));
        }
        if alive(pid) {
            return Err(Error::Usage(format!("the orchestrator (pid {pid}) did not stop within 20 s")));
        }
    }
    let removed = remove_run_files(&info.prefix);
    let _ = std::fs::remove_file(registry().join(&info.prefix));
    Ok(format!("run {} is down ({} leftover shared-memory files removed)", d.display(), removed))
}
