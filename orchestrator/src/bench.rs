//! `orchestrator bench`: the cost of a whole life and of its parts, in one run.
//!
//! * the wall time of a full life (the default experiment, or `--config`'s) over
//!   `ipc::Service` and in-process, medians of repeated runs, and their ratio (the price of
//!   separate processes);
//! * CPU per iteration of every process, and the physics time per episode;
//! * event-driven round-trip latency between two processes over our transport;
//! * peak resident memory of every process;
//! * with `--baseline`, the same lives with another build's roles, in turn with these, and
//!   the ratios (the comparison to trust on a shared machine, whose speed drifts).

use crate::children::Launch;
use crate::error::Error;
use crate::files::{read_timings, write_json, ProcessTotal};
use crate::UpOptions;
use mdb_experiment::stats::{median, quantile};
use mdb_node::latency::{LatencyError, Pinger};
use mdb_node::transport::{new_prefix, remove_run_files};
use mdb_wire::Role;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command as Proc, Stdio};

/// One life of the benchmark (the experiment of `config`, or the default): its wall time and
/// what its processes used.
fn life_of(
    dir: &Path,
    iterations: u64,
    in_process: bool,
    config: Option<&Path>,
    launch: &Launch,
) -> Result<(f64, BTreeMap<String, ProcessTotal>), Error> {
    let _ = std::fs::remove_dir_all(dir);
    let o = UpOptions {
        iterations: Some(iterations),
        run_dir: Some(dir.to_path_buf()),
        in_process,
        quiet: true,
        config: config.map(Path::to_path_buf),
        launch: launch.clone(),
        ..UpOptions::default()
    };
    let life = crate::up(&o).map_err(|e| Error::Life { dir: dir.to_path_buf(), source: Box::new(e) })?;
    Ok((life.summary.wall_seconds, life.summary.processes))
}

/// The multiply-adds a second this core sustains as the network kernels compute them
/// ([`mdb_core::nn::madd_chains`], timed for `time`).
fn peak_madds_per_second(time: std::time::Duration) -> f64 {
    let rounds = 100_000;
    let start = std::time::Instant::now();
    let mut done = 0usize;
    while start.elapsed() < time {
        std::hint::black_box(mdb_core::nn::madd_chains(std::hint::black_box(rounds)));
        done += rounds;
    }
    (done * mdb_core::nn::PEAK_MADDS_PER_ROUND) as f64 / start.elapsed().as_secs_f64()
}

/// Round trips of a `Control` to another process and its `Status` back, each side waiting on
/// its inbox (no polling): the echo is this program's, or with `python` the Python one of
/// python/mdb_env/echo.py. Returns the round-trip times in µs.
fn latency(messages: usize, python: Option<&Path>) -> Result<Vec<f64>, Error> {
    let prefix = new_prefix();
    let cmd = match python {
        None => {
            let me =
                std::env::current_exe().map_err(|e| Error::Internal(format!("cannot locate the orchestrator: {e}")))?;
            let mut c = Proc::new(me);
            c.args(["bench-echo", "--prefix", &prefix]);
            c
        }
        Some(py) => {
            let mut c = Proc::new(py);
            c.args(["-m", "mdb_env.echo", "--prefix", &prefix]);
            c
        }
    };
    let r = round_trips(&prefix, cmd, messages);
    remove_run_files(&prefix);
    r
}

/// [`latency`] with the echo process started by `echo`, on the run `prefix` of this side
/// (whose files the caller removes).
fn round_trips(prefix: &str, mut echo: Proc, messages: usize) -> Result<Vec<f64>, Error> {
    let mut pinger = Pinger::open(prefix)?;
    let mut child = echo
        .stdout(Stdio::null())
        .spawn()
        .map_err(|e| Error::Internal(format!("cannot start the echo process: {e}")))?;
    let rtt = pinger.round_trips(messages);
    if rtt.is_err() {
        let _ = child.kill();
    }
    let _ = child.wait();
    rtt.map_err(|e| match e {
        LatencyError::Transport(e) => e.into(),
        e => Error::Internal(e.to_string()),
    })
}

/// `bench.json`.
#[derive(Debug, Clone, Serialize)]
pub struct BenchReport {
    pub iterations: u64,
    pub ipc_wall_seconds: Vec<f64>,
    pub local_wall_seconds: Vec<f64>,
    /// None with a foreign environment, which runs only as a process.
    pub ratio_local_over_ipc: Option<f64>,
    pub physics_episode_ms_median: f64,
    /// The world evolver's multiply-adds per iteration at a full memory, the multiply-adds a
    /// second this core sustains, and their quotient.
    pub world_madds_per_iteration: f64,
    pub peak_madds_per_second: f64,
    pub world_limit_ms: f64,
    pub round_trip_us_median: f64,
    pub round_trip_us_p99: f64,
    /// With `--echo-python`: the round trip to the Python echo.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub python_round_trip_us_median: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub python_round_trip_us_p99: Option<f64>,
    /// Each role's median over the lives over ipc.
    pub processes: BTreeMap<String, ProcessTotal>,
    /// With `--baseline`: the same lives with the baseline's roles, in turn with these.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub baseline: Option<BaselineReport>,
    /// Across hosts (a build with zenoh): round trips through the bridges, and split lives.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub hosts: Option<HostsReport>,
}

/// The `--baseline` part of [`BenchReport`]: the baseline's lives over ipc.
#[derive(Debug, Clone, Serialize)]
pub struct BaselineReport {
    pub binaries: PathBuf,
    pub ipc_wall_seconds: Vec<f64>,
    pub physics_episode_ms_median: f64,
    pub processes: BTreeMap<String, ProcessTotal>,
}

/// The roles' binaries of another build, in `dir` (a `target/release` of it, or a copy).
fn baseline_launch(dir: &Path) -> Result<Launch, Error> {
    let roles = [Role::Environment, Role::WorldEvolver, Role::InternalEvolver, Role::StrategyEvolver];
    let binaries = roles
        .into_iter()
        .map(|r| {
            let path = dir.join(r.name());
            if path.is_file() {
                Ok((r, path))
            } else {
                Err(Error::Usage(format!("--baseline {}: no {} there", dir.display(), r.name())))
            }
        })
        .collect::<Result<_, _>>()?;
    Ok(Launch { binaries, ..Launch::default() })
}

/// The lives over ipc of one build: their wall times, every episode's physics time, and what
/// each life's processes used.
#[derive(Default)]
struct IpcLives {
    walls: Vec<f64>,
    physics: Vec<f64>,
    processes: Vec<BTreeMap<String, ProcessTotal>>,
}

impl IpcLives {
    fn live(&mut self, dir: &Path, iterations: u64, config: Option<&Path>, launch: &Launch) -> Result<(), Error> {
        let (wall, processes) = life_of(dir, iterations, false, config, launch)?;
        self.walls.push(wall);
        self.physics.extend(read_timings(&dir.join("timings.csv"))?.iter().map(|t| t.physics_seconds));
        self.processes.push(processes);
        Ok(())
    }
}

/// Each role's median CPU and largest peak memory over several lives.
fn median_processes(lives: &[BTreeMap<String, ProcessTotal>]) -> BTreeMap<String, ProcessTotal> {
    let mut roles: BTreeMap<String, (Vec<f64>, Option<f64>)> = BTreeMap::new();
    for life in lives {
        for (role, p) in life {
            let e = roles.entry(role.clone()).or_default();
            e.0.push(p.cpu_seconds);
            e.1 = match (e.1, p.peak_rss_mb) {
                (Some(a), Some(b)) => Some(a.max(b)),
                (a, b) => a.or(b),
            };
        }
    }
    roles.into_iter().map(|(r, (cpu, rss))| (r, ProcessTotal { cpu_seconds: median(&cpu), peak_rss_mb: rss })).collect()
}

/// The cross-host part of [`BenchReport`].
#[derive(Debug, Clone, Serialize)]
pub struct HostsReport {
    pub loopback_round_trip_us_median: f64,
    pub loopback_round_trip_us_p99: f64,
    /// None without root or iproute2.
    pub veth_round_trip_us_median: Option<f64>,
    pub veth_round_trip_us_p99: Option<f64>,
    pub split_wall_seconds: Vec<f64>,
    pub split_over_ipc_wall: f64,
    /// Whether every split life's records equal the one-host life's, to the byte.
    pub split_identical: bool,
}

pub fn bench(
    dir: &Path,
    repeats: usize,
    iterations: u64,
    messages: usize,
    config: Option<&Path>,
    echo_python: Option<&Path>,
    baseline: Option<&Path>,
) -> Result<String, Error> {
    if repeats == 0 || iterations == 0 || messages == 0 {
        return Err(Error::Usage("--repeats, --iterations and --messages must each be at least 1".into()));
    }
    std::fs::create_dir_all(dir).map_err(|source| crate::files::RunFileError::Io {
        path: dir.to_path_buf(),
        action: "create",
        source,
    })?;
    let cfg = crate::effective_config(&UpOptions { config: config.map(Path::to_path_buf), ..UpOptions::default() })?;
    // A foreign environment is a program of its own: its lives run as processes only.
    let foreign = cfg.environment.is_some();
    let base = baseline.map(|d| baseline_launch(d).map(|launch| (d, launch))).transpose()?;
    let (mut ours, mut theirs, mut local_walls) = (IpcLives::default(), IpcLives::default(), Vec::new());
    for r in 0..repeats {
        // The baseline's life and this build's in turn, so that both see the machine alike.
        if let Some((_, launch)) = &base {
            theirs.live(&dir.join(format!("baseline-{r}")), iterations, config, launch)?;
        }
        ours.live(&dir.join(format!("ipc-{r}")), iterations, config, &Launch::default())?;
        if !foreign {
            let d = dir.join(format!("local-{r}"));
            local_walls.push(life_of(&d, iterations, true, config, &Launch::default())?.0);
        }
    }
    let (ipc_walls, physics) = (ours.walls, ours.physics);
    let processes = median_processes(&ours.processes);
    let rtt = latency(messages, None)?;
    let python_rtt = echo_python.map(|py| latency(messages, Some(py))).transpose()?;
    let wi = median(&ipc_walls);
    let wl = (!foreign).then(|| median(&local_walls));
    // The world evolver's arithmetic at a full memory, against what this core sustains.
    let rows = cfg.stm_capacity * if cfg.world_model.mirror { 2 } else { 1 };
    let madds = mdb_core::model::madds_per_iteration(&cfg.world_model, &cfg.world_layers(), rows);
    let peak = peak_madds_per_second(std::time::Duration::from_millis(300));
    let limit_ms = 1e3 * madds / peak;
    let mut out = format!(
        "orchestrator bench: {repeats} repeats of a {iterations}-iteration life of {}, {messages} round trips\n\n",
        config.map_or("the default walk (experiments/walk.toml)".into(), |p| p.display().to_string())
    );
    out += "| what | median | target | detail |\n|---|---|---|---|\n";
    // The targets are the default walk's, in this repository's rapier environment.
    let wall_target = if iterations == 300 && !foreign { "≤ 10 s" } else { "-" };
    out += &format!("| full life, 5 processes over ipc | {wi:.2} s | {wall_target} | runs {ipc_walls:.2?} |\n");
    match wl {
        Some(wl) => {
            out += &format!("| full life, in-process (local) | {wl:.2} s | - | runs {local_walls:.2?} |\n");
            out += &format!("| in-process / multi-process wall | {:.3} | ≤ 1.10 | |\n", wl / wi);
        }
        None => out += "| full life, in-process (local) | - | - | a foreign [environment] runs only as a process |\n",
    }
    out += &format!("| wall per iteration (ipc) | {:.1} ms | - | |\n", 1e3 * wi / iterations as f64);
    out += &format!(
        "| physics per {} s episode | {:.1} ms | {} | median of {} episodes |\n",
        cfg.walk.episode_seconds,
        1e3 * median(&physics),
        if foreign { "-" } else { "≤ 30 ms" },
        physics.len()
    );
    for (role, v) in &processes {
        let (target, limit) = if role == "world-evolver" {
            let l = format!(
                "; arithmetic limit {limit_ms:.2} ms ({:.1} M multiply-adds at a full memory, this core's {:.1} G/s)",
                madds / 1e6,
                peak / 1e9
            );
            ("≤ 5 ms", l)
        } else {
            ("-", String::new())
        };
        out += &format!(
            "| CPU per iteration: {role} | {:.2} ms | {target} | peak RSS {} MB{limit} |\n",
            1e3 * v.cpu_seconds / iterations as f64,
            v.peak_rss_mb.map_or("-".into(), |m| format!("{m:.1}"))
        );
    }
    let mut base_out = String::new();
    let baseline_report = base.map(|(bdir, _)| {
        let processes_before = median_processes(&theirs.processes);
        let bw = median(&theirs.walls);
        let per_iteration = |p: &ProcessTotal| 1e3 * p.cpu_seconds / iterations as f64;
        let bp = 1e3 * median(&theirs.physics);
        base_out += &format!(
            "\nThe baseline's roles ({}) and this build's, life by life in turn, over ipc:\n\n",
            bdir.display()
        );
        base_out += "| what | baseline | this build | this / baseline |\n|---|---|---|---|\n";
        base_out += &format!("| full life | {bw:.2} s | {wi:.2} s | {:.3} |\n", wi / bw);
        let ours_physics = 1e3 * median(&physics);
        base_out +=
            &format!("| physics per episode | {bp:.1} ms | {ours_physics:.1} ms | {:.3} |\n", ours_physics / bp);
        for (role, b) in &processes_before {
            if let Some(o) = processes.get(role) {
                let (b, o) = (per_iteration(b), per_iteration(o));
                base_out += &format!("| CPU per iteration: {role} | {b:.2} ms | {o:.2} ms | {:.3} |\n", o / b);
            }
        }
        BaselineReport {
            binaries: bdir.to_path_buf(),
            ipc_wall_seconds: theirs.walls,
            physics_episode_ms_median: bp,
            processes: processes_before,
        }
    });
    let min = rtt.iter().copied().fold(f64::INFINITY, f64::min);
    out += &format!(
        "| round trip between two processes, event-driven | {:.1} µs | - | p99 {:.1} µs, min {min:.1} µs |\n",
        median(&rtt),
        quantile(&rtt, 0.99),
    );
    if let Some(v) = &python_rtt {
        let min = v.iter().copied().fold(f64::INFINITY, f64::min);
        out += &format!(
            "| round trip to a Python process (iceoryx2's Python bindings), event-driven | {:.1} µs | - | p99 {:.1} µs, min {min:.1} µs, {:.2} × the Rust one |\n",
            median(v),
            quantile(v, 0.99),
            median(v) / median(&rtt)
        );
    }
    #[cfg(not(feature = "zenoh"))]
    let hosts_report = None;
    #[cfg(feature = "zenoh")]
    let hosts_report = {
        let n = messages.min(2000);
        let row = |what: &str, v: &[f64]| {
            let min = v.iter().copied().fold(f64::INFINITY, f64::min);
            format!(
                "| {what} | {:.1} µs | - | p99 {:.1} µs, min {min:.1} µs, {} round trips |\n",
                median(v),
                quantile(v, 0.99),
                v.len()
            )
        };
        let port = hosts::free_port()?;
        let lo_end = format!("tcp/127.0.0.1:{port}");
        let lo = hosts::latency(n, &[], &lo_end, &lo_end)?;
        out += &row("round trip across two hosts: bridge, zenoh tcp over loopback, bridge", &lo);
        let veth = match crate::netns::Netns::new(
            &format!("bench{}", std::process::id() % 100_000),
            "10.231.9.1",
            "10.231.9.2",
        ) {
            Some(ns) => {
                let end = "tcp/10.231.9.2:7447";
                let v = hosts::latency(n, &ns.exec(), end, end)?;
                out += &row("round trip across two hosts: bridge, zenoh tcp over a veth pair, bridge", &v);
                Some(v)
            }
            None => {
                out += "| round trip over a veth pair | - | - | needs root and iproute2 (a network namespace) |\n";
                None
            }
        };
        let (walls, same) = hosts::split_lives(dir, repeats, iterations, &dir.join("ipc-0"))?;
        let ws = median(&walls);
        out += &format!(
            "| full life, environment behind an agent (loopback) | {ws:.2} s | - | runs {walls:.2?}; {:.3} × the one-host life; records {} |\n",
            ws / wi,
            if same { "identical to it" } else { "DIFFER from it" }
        );
        Some(HostsReport {
            loopback_round_trip_us_median: median(&lo),
            loopback_round_trip_us_p99: quantile(&lo, 0.99),
            veth_round_trip_us_median: veth.as_deref().map(median),
            veth_round_trip_us_p99: veth.as_deref().map(|v| quantile(v, 0.99)),
            split_wall_seconds: walls,
            split_over_ipc_wall: ws / wi,
            split_identical: same,
        })
    };
    let report = BenchReport {
        iterations,
        ratio_local_over_ipc: wl.map(|wl| wl / wi),
        ipc_wall_seconds: ipc_walls,
        local_wall_seconds: local_walls,
        physics_episode_ms_median: 1e3 * median(&physics),
        world_madds_per_iteration: madds,
        peak_madds_per_second: peak,
        world_limit_ms: limit_ms,
        round_trip_us_median: median(&rtt),
        round_trip_us_p99: quantile(&rtt, 0.99),
        python_round_trip_us_median: python_rtt.as_deref().map(median),
        python_round_trip_us_p99: python_rtt.as_deref().map(|v| quantile(v, 0.99)),
        processes,
        baseline: baseline_report,
        hosts: hosts_report,
    };
    write_json(&dir.join("bench.json"), &report)?;
    Ok(out + &base_out + &format!("\n(also {})", dir.join("bench.json").display()))
}

/// Across hosts: the round trip through two bridges and zenoh, over loopback and
/// over a veth pair into a network namespace, and the wall time of a split life.
#[cfg(feature = "zenoh")]
pub mod hosts {
    use super::*;
    use crate::remote::{open_session, run_key};
    use mdb_bridge::Bridge;
    use mdb_wire::Role;

    const ROLES: [Role; 2] = [Role::Environment, Role::Orchestrator];

    /// The echo side on its own "host": its own prefix, and a bridge listening on `listen`.
    pub fn echo(prefix: &str, listen: &str, key: &str) -> Result<(), Error> {
        let session = open_session(&[listen.to_string()], &[], None)?;
        let bridge = Bridge::start(&session, prefix, key, &ROLES, &[Role::Environment], None)?;
        let r = mdb_node::latency::echo(prefix).map_err(Error::from);
        drop(bridge);
        remove_run_files(prefix);
        r
    }

    /// Round trips through this side's bridge, zenoh on `connect`, and the echo's bridge
    /// (started under `wrapper`, listening on `listen`).
    pub fn latency(messages: usize, wrapper: &[&str], listen: &str, connect: &str) -> Result<Vec<f64>, Error> {
        let prefix = new_prefix();
        let key = run_key(&prefix);
        let session = open_session(&[], &[connect.to_string()], None)?;
        let bridge = Bridge::start(&session, &prefix, &key, &ROLES, &[Role::Orchestrator], None)?;
        let me =
            std::env::current_exe().map_err(|e| Error::Internal(format!("cannot locate the orchestrator: {e}")))?;
        let echo_prefix = format!("{}e_", new_prefix());
        let mut cmd = crate::netns::command(wrapper, &me);
        cmd.args(["bench-echo", "--prefix", &echo_prefix, "--listen", listen, "--key", &key]);
        let r = round_trips(&prefix, cmd, messages);
        // The bridge is woken to stop through the run's files: they go after it (before it,
        // its wake made a new inbox nobody listens on, and the drop waited minutes).
        drop(bridge);
        remove_run_files(&prefix);
        // An echo killed because it did not answer leaves its files (on success it removed them).
        remove_run_files(&echo_prefix);
        r
    }

    /// A free TCP port on loopback.
    pub fn free_port() -> Result<u16, Error> {
        std::net::TcpListener::bind("127.0.0.1:0")
            .and_then(|l| l.local_addr())
            .map(|a| a.port())
            .map_err(|e| Error::Internal(format!("no free port on loopback: {e}")))
    }

    /// Split lives: the environment behind an `orchestrator agent` on loopback, `repeats`
    /// times, each the experiment of `reference` (its `config.toml`); their wall times, and
    /// whether each life's records equal `reference`'s.
    pub fn split_lives(
        dir: &Path,
        repeats: usize,
        iterations: u64,
        reference: &Path,
    ) -> Result<(Vec<f64>, bool), Error> {
        let port = free_port()?;
        let endpoint = format!("tcp/127.0.0.1:{port}");
        let cfg = dir.join("split.toml");
        let experiment = reference.join("config.toml");
        let base = std::fs::read_to_string(&experiment).map_err(|source| crate::files::RunFileError::Io {
            path: experiment.clone(),
            action: "read",
            source,
        })?;
        let text = format!("{base}\n[hosts.robot]\nendpoint = \"{endpoint}\"\n[placement]\nenvironment = \"robot\"\n");
        std::fs::write(&cfg, text).map_err(|source| crate::files::RunFileError::Io {
            path: cfg.clone(),
            action: "write",
            source,
        })?;
        let me =
            std::env::current_exe().map_err(|e| Error::Internal(format!("cannot locate the orchestrator: {e}")))?;
        let work = dir.join("agent");
        let _ = std::fs::remove_dir_all(&work);
        let mut agent = Proc::new(me)
            .args(["agent", "--listen", &endpoint, "--work-dir"])
            .arg(&work)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .map_err(|e| Error::Internal(format!("cannot start the agent: {e}")))?;
        let mut walls = Vec::new();
        let mut same = true;
        let mut result = Ok(());
        for r in 0..repeats {
            let d = dir.join(format!("split-{r}"));
            match life_of(&d, iterations, false, Some(&cfg), &Launch::default()) {
                Ok((wall, _)) => walls.push(wall),
                Err(e) => {
                    result = Err(e);
                    break;
                }
            }
            for f in ["iterations.csv", "trajectory.csv"] {
                same &= std::fs::read(d.join(f)).ok() == std::fs::read(reference.join(f)).ok();
            }
        }
        let _ = agent.kill();
        let _ = agent.wait();
        result.map(|_| (walls, same))
    }
}
