//! `orchestrator bench`: the cost of a whole life and of its parts, in one run.
//!
//! * the wall time of a full default life over `ipc::Service` and in-process, medians of
//!   repeated runs, and their ratio (the price of separate processes);
//! * CPU per iteration of every process, and the physics time per episode;
//! * event-driven round-trip latency between two processes over our transport;
//! * peak resident memory of every process.

use crate::error::Error;
use crate::files::{read_timings, write_json, ProcessTotal};
use crate::UpOptions;
use iceoryx2::prelude::ipc;
use mdb_experiment::stats::{median, quantile};
use mdb_node::transport::{new_prefix, remove_run_files, Endpoint, Wake};
use mdb_wire::messages::{Command, Control, RoleState, Status};
use mdb_wire::{topics, Code, Role};
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command as Proc, Stdio};
use std::time::{Duration, Instant};

/// One life of the benchmark: its wall time and what its processes used.
fn life(dir: &Path, iterations: u64, in_process: bool) -> Result<(f64, BTreeMap<String, ProcessTotal>), Error> {
    let _ = std::fs::remove_dir_all(dir);
    let o = UpOptions {
        iterations: Some(iterations),
        run_dir: Some(dir.to_path_buf()),
        in_process,
        quiet: true,
        ..UpOptions::default()
    };
    let life = crate::up(&o).map_err(|e| Error::Life { dir: dir.to_path_buf(), source: Box::new(e) })?;
    Ok((life.summary.wall_seconds, life.summary.processes))
}

/// The echo side of the latency measurement: answers every `Control` with a `Status`.
pub fn echo(prefix: &str) -> Result<(), Error> {
    let ep = Endpoint::<ipc::Service>::open(Role::Environment, prefix)?;
    let mut inbox = ep.subscriber(&topics::CONTROL)?;
    let out = ep.publisher(&topics::STATUS)?;
    let mut reply = Status {
        role: 0,
        state: RoleState::Ready.code(),
        pid: std::process::id(),
        waiting_on: 0,
        iteration: 0,
        generation: 0,
        invalid_messages: 0,
    };
    out.send(&reply)?;
    loop {
        match ep.wait(Duration::from_secs(5))? {
            Wake::Terminate | Wake::Timeout => return Ok(()),
            Wake::Event => {}
        }
        for c in inbox.drain()? {
            if c.command() == Some(Command::Shutdown) {
                return Ok(());
            }
            reply.iteration = c.last_iteration;
            out.send(&reply)?;
        }
    }
}

/// Round trips of a `Control` to another process and its `Status` back, each side waiting on
/// its inbox (no polling). Returns the round-trip times in µs.
fn latency(messages: usize) -> Result<Vec<f64>, Error> {
    let prefix = new_prefix();
    let ep = Endpoint::<ipc::Service>::open(Role::Orchestrator, &prefix)?;
    let out = ep.publisher(&topics::CONTROL)?;
    let mut back = ep.subscriber(&topics::STATUS)?;
    let me = std::env::current_exe().map_err(|e| Error::Internal(format!("cannot locate the orchestrator: {e}")))?;
    let mut child = Proc::new(me)
        .args(["bench-echo", "--prefix", &prefix])
        .stdout(Stdio::null())
        .spawn()
        .map_err(|e| Error::Internal(format!("cannot start the echo process: {e}")))?;
    let t0 = Instant::now();
    while back.drain()?.is_empty() {
        if t0.elapsed() > Duration::from_secs(10) {
            let _ = child.kill();
            return Err(Error::Internal("the echo process did not come up".into()));
        }
        ep.wait(Duration::from_millis(100))?;
    }
    let mut rtt = Vec::with_capacity(messages);
    for k in 0..messages as u64 {
        let t = Instant::now();
        out.send(&Control::new(Command::Run, k))?;
        loop {
            if back.drain()?.iter().any(|s| s.iteration == k) {
                break;
            }
            if ep.wait(Duration::from_secs(2))? == Wake::Timeout {
                return Err(Error::Internal(format!("no echo of message {k}")));
            }
        }
        rtt.push(t.elapsed().as_secs_f64() * 1e6);
    }
    let _ = out.send(&Control::new(Command::Shutdown, 0));
    let _ = child.wait();
    drop((back, out, ep));
    remove_run_files(&prefix);
    Ok(rtt)
}

/// `bench.json`.
#[derive(Debug, Clone, Serialize)]
pub struct BenchReport {
    pub iterations: u64,
    pub ipc_wall_seconds: Vec<f64>,
    pub local_wall_seconds: Vec<f64>,
    pub ratio_local_over_ipc: f64,
    pub physics_episode_ms_median: f64,
    pub round_trip_us_median: f64,
    pub round_trip_us_p99: f64,
    pub processes: BTreeMap<String, ProcessTotal>,
}

pub fn bench(dir: &Path, repeats: usize, iterations: u64, messages: usize) -> Result<String, Error> {
    if repeats == 0 || iterations == 0 || messages == 0 {
        return Err(Error::Usage("--repeats, --iterations and --messages must each be at least 1".into()));
    }
    std::fs::create_dir_all(dir).map_err(|source| crate::files::RunFileError::Io {
        path: dir.to_path_buf(),
        action: "create",
        source,
    })?;
    let (mut ipc_walls, mut local_walls) = (Vec::new(), Vec::new());
    let mut last_ipc = BTreeMap::new();
    let mut physics = Vec::new();
    for r in 0..repeats {
        let d: PathBuf = dir.join(format!("ipc-{r}"));
        let (wall, processes) = life(&d, iterations, false)?;
        ipc_walls.push(wall);
        physics.extend(read_timings(&d.join("timings.csv"))?.iter().map(|t| t.physics_seconds));
        last_ipc = processes;
        local_walls.push(life(&dir.join(format!("local-{r}")), iterations, true)?.0);
    }
    let rtt = latency(messages)?;
    let (wi, wl) = (median(&ipc_walls), median(&local_walls));
    let mut out = format!(
        "orchestrator bench: {repeats} repeats of a {iterations}-iteration walk life, {messages} round trips\n\n"
    );
    out += "| what | median | detail |\n|---|---|---|\n";
    out += &format!("| full life, 5 processes over ipc | {wi:.2} s | runs {ipc_walls:.2?} |\n");
    out += &format!("| full life, in-process (local) | {wl:.2} s | runs {local_walls:.2?} |\n");
    out += &format!("| in-process / multi-process wall | {:.3} | |\n", wl / wi);
    out += &format!("| wall per iteration (ipc) | {:.1} ms | |\n", 1e3 * wi / iterations as f64);
    out += &format!(
        "| physics per 13 s episode | {:.1} ms | median of {} episodes |\n",
        1e3 * median(&physics),
        physics.len()
    );
    for (role, v) in &last_ipc {
        out += &format!(
            "| CPU per iteration: {role} | {:.2} ms | peak RSS {} MB |\n",
            1e3 * v.cpu_seconds / iterations as f64,
            v.peak_rss_mb.map_or("-".into(), |m| format!("{m:.1}"))
        );
    }
    let min = rtt.iter().copied().fold(f64::INFINITY, f64::min);
    out += &format!(
        "| round trip between two processes, event-driven | {:.1} µs | p99 {:.1} µs, min {min:.1} µs |\n",
        median(&rtt),
        quantile(&rtt, 0.99),
    );
    let report = BenchReport {
        iterations,
        ratio_local_over_ipc: wl / wi,
        ipc_wall_seconds: ipc_walls,
        local_wall_seconds: local_walls,
        physics_episode_ms_median: 1e3 * median(&physics),
        round_trip_us_median: median(&rtt),
        round_trip_us_p99: quantile(&rtt, 0.99),
        processes: last_ipc,
    };
    write_json(&dir.join("bench.json"), &report)?;
    Ok(out + &format!("\n(also {})", dir.join("bench.json").display()))
}
