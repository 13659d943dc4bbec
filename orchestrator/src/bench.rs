//! `orchestrator bench`: the cost of a whole life and of its parts, in one run.
//!
//! * the wall time of a full default life over `ipc::Service` and in-process, medians of
//!   repeated runs, and their ratio (the price of separate processes);
//! * CPU per iteration of every process, and the physics time per episode;
//! * event-driven round-trip latency between two processes over our transport;
//! * peak resident memory of every process.

use iceoryx2::prelude::ipc;
use mdb_node::transport::{new_prefix, remove_run_files, Endpoint, Wake};
use mdb_wire::messages::{Command, Control, RoleState, Status};
use mdb_wire::{topics, Code, Role};
use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use std::process::{Command as Proc, Stdio};
use std::time::{Duration, Instant};

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    if v.is_empty() {
        f64::NAN
    } else {
        v[v.len() / 2]
    }
}

fn percentile(mut v: Vec<f64>, q: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    if v.is_empty() {
        f64::NAN
    } else {
        v[((v.len() - 1) as f64 * q).round() as usize]
    }
}

fn life(dir: &Path, iterations: u64, in_process: bool) -> Result<Value, String> {
    let me = std::env::current_exe().map_err(|e| e.to_string())?;
    let mut cmd = Proc::new(me);
    cmd.args(["up", "--iterations", &iterations.to_string(), "--run-dir"]).arg(dir);
    if in_process {
        cmd.arg("--in-process");
    }
    let st = cmd.stdout(Stdio::null()).stderr(Stdio::null()).status().map_err(|e| e.to_string())?;
    if !st.success() {
        return Err(format!("a benchmark life failed; see {}", dir.display()));
    }
    let text = std::fs::read_to_string(dir.join("summary.json")).map_err(|e| e.to_string())?;
    serde_json::from_str(&text).map_err(|e| e.to_string())
}

/// The echo side of the latency measurement: answers every `Control` with a `Status`.
pub fn echo(prefix: &str) -> Result<(), String> {
    let e = |x: mdb_node::TransportError| x.to_string();
    let ep = Endpoint::<ipc::Service>::open(Role::Environment, prefix).map_err(e)?;
    let mut inbox = ep.subscriber(&topics::CONTROL).map_err(e)?;
    let out = ep.publisher(&topics::STATUS).map_err(e)?;
    let mut reply = Status {
        role: 0,
        state: RoleState::Ready.code(),
        pid: std::process::id(),
        waiting_on: 0,
        iteration: 0,
        generation: 0,
        invalid_messages: 0,
    };
    out.send(&reply).map_err(e)?;
    loop {
        match ep.wait(Duration::from_secs(5)).map_err(e)? {
            Wake::Terminate | Wake::Timeout => return Ok(()),
            Wake::Event => {}
        }
        for c in inbox.drain().map_err(e)? {
            if c.command() == Some(Command::Shutdown) {
                return Ok(());
            }
            reply.iteration = c.last_iteration;
            out.send(&reply).map_err(e)?;
        }
    }
}

/// Round trips of a `Control` to another process and its `Status` back, each side waiting on
/// its inbox (no polling). Returns the round-trip times in µs.
fn latency(messages: usize) -> Result<Vec<f64>, String> {
    let e = |x: mdb_node::TransportError| x.to_string();
    let prefix = new_prefix();
    let ep = Endpoint::<ipc::Service>::open(Role::Orchestrator, &prefix).map_err(e)?;
    let out = ep.publisher(&topics::CONTROL).map_err(e)?;
    let mut back = ep.subscriber(&topics::STATUS).map_err(e)?;
    let me = std::env::current_exe().map_err(|e| e.to_string())?;
    let mut child = Proc::new(me)
        .args(["bench-echo", "--prefix", &prefix])
        .stdout(Stdio::null())
        .spawn()
        .map_err(|e| e.to_string())?;
    let t0 = Instant::now();
    while back.drain().map_err(e)?.is_empty() {
        if t0.elapsed() > Duration::from_secs(10) {
            let _ = child.kill();
            return Err("the echo process did not come up".into());
        }
        ep.wait(Duration::from_millis(100)).map_err(e)?;
    }
    let mut rtt = Vec::with_capacity(messages);
    for k in 0..messages as u64 {
        let t = Instant::now();
        out.send(&Control::new(Command::Run, k)).map_err(e)?;
        loop {
            if back.drain().map_err(e)?.iter().any(|s| s.iteration == k) {
                break;
            }
            if ep.wait(Duration::from_secs(2)).map_err(e)? == Wake::Timeout {
                return Err(format!("no echo of message {k}"));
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

pub fn bench(dir: &Path, repeats: usize, iterations: u64, messages: usize) -> Result<String, String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
    let (mut ipc_walls, mut local_walls) = (Vec::new(), Vec::new());
    let mut last_ipc = Value::Null;
    let mut physics = Vec::new();
    for r in 0..repeats.max(1) {
        let d: PathBuf = dir.join(format!("ipc-{r}"));
        let s = life(&d, iterations, false)?;
        ipc_walls.push(s["wall_seconds"].as_f64().unwrap_or(f64::NAN));
        if let Ok(t) = crate::report::Table::read(&d.join("timings.csv")) {
            physics.extend(t.num("physics_seconds")?);
        }
        last_ipc = s;
        let s = life(&dir.join(format!("local-{r}")), iterations, true)?;
        local_walls.push(s["wall_seconds"].as_f64().unwrap_or(f64::NAN));
    }
    let rtt = latency(messages)?;
    let (wi, wl) = (median(ipc_walls.clone()), median(local_walls.clone()));
    let mut out = format!(
        "orchestrator bench: {} repeats of a {iterations}-iteration walk life, {messages} round trips\n\n",
        repeats.max(1)
    );
    out += "| what | median | detail |\n|---|---|---|\n";
    out += &format!("| full life, 5 processes over ipc | {wi:.2} s | runs {ipc_walls:.2?} |\n");
    out += &format!("| full life, in-process (local) | {wl:.2} s | runs {local_walls:.2?} |\n");
    out += &format!("| in-process / multi-process wall | {:.3} | |\n", wl / wi);
    out += &format!("| wall per iteration (ipc) | {:.1} ms | |\n", 1e3 * wi / iterations as f64);
    out += &format!(
        "| physics per 13 s episode | {:.1} ms | median of {} episodes |\n",
        1e3 * median(physics.clone()),
        physics.len()
    );
    if let Some(p) = last_ipc["processes"].as_object() {
        for (role, v) in p {
            out += &format!(
                "| CPU per iteration: {role} | {:.2} ms | peak RSS {:.1} MB |\n",
                1e3 * v["cpu_seconds"].as_f64().unwrap_or(f64::NAN) / iterations as f64,
                v["peak_rss_mb"].as_f64().unwrap_or(f64::NAN)
            );
        }
    }
    out += &format!(
        "| round trip between two processes, event-driven | {:.1} µs | p99 {:.1} µs, min {:.1} µs |\n",
        median(rtt.clone()),
        percentile(rtt.clone(), 0.99),
        rtt.iter().copied().fold(f64::INFINITY, f64::min)
    );
    let report = json!({
        "iterations": iterations,
        "ipc_wall_seconds": ipc_walls,
        "local_wall_seconds": local_walls,
        "ratio_local_over_ipc": wl / wi,
        "physics_episode_ms_median": 1e3 * median(physics),
        "round_trip_us": { "median": median(rtt.clone()), "p99": percentile(rtt.clone(), 0.99), "n": rtt.len() },
        "processes": last_ipc["processes"],
    });
    std::fs::write(dir.join("bench.json"), serde_json::to_string_pretty(&report).unwrap_or_default())
        .map_err(|e| e.to_string())?;
    Ok(out + &format!("\n(also {})", dir.join("bench.json").display()))
}
