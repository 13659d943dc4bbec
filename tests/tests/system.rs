//! System tests: the real binaries, as a user runs them, over iceoryx2 shared memory.

use mdb_node::transport::run_files;
use mdb_tests::*;
use mdb_wire::Role;
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

#[test]
fn a_twenty_iteration_life_over_ipc_in_five_processes() {
    let dir = scratch("life");
    let out = up(&dir, &["--iterations", "20", "--seed", "5"]);
    assert_ok(&out);
    assert!(String::from_utf8_lossy(&out.stdout).contains(&dir.display().to_string()), "says where the results are");

    let info = json(&dir.join("run.json"));
    let mut pids = vec![info["orchestrator_pid"].as_u64().unwrap()];
    for line in std::fs::read_to_string(dir.join("events.jsonl")).unwrap().lines() {
        let e: Value = serde_json::from_str(line).unwrap();
        if e["event"] == "start" {
            pids.push(e["pid"].as_u64().unwrap());
        }
    }
    pids.sort();
    pids.dedup();
    assert_eq!(pids.len(), 5, "five distinct processes: {pids:?}");

    let (h, rows) = csv(&dir.join("iterations.csv"));
    assert_eq!(rows.len(), 20);
    assert_eq!(column(&h, &rows, "iteration"), one_to(20));
    let mut phases = column(&h, &rows, "phase_L1");
    phases.dedup();
    assert!(phases.len() > 2, "strategies change over time: {phases:?}");
    let mut mse = column(&h, &rows, "world_model_mse");
    mse.dedup();
    assert!(mse.len() > 2, "world models change over time");
    let gens: Vec<u64> = column(&h, &rows, "world_model_generation").iter().map(|g| g.parse().unwrap()).collect();
    assert!(gens.windows(2).all(|w| w[1] > w[0]), "the world-model population keeps evolving: {gens:?}");
    assert_eq!(json(&dir.join("summary.json"))["iterations"], 20);
    let (_, traj) = csv(&dir.join("trajectory.csv"));
    assert!(traj.len() > 20 * 100);

    let prefix = info["prefix"].as_str().unwrap();
    assert!(run_files(prefix).is_empty(), "left behind: {:?}", run_files(prefix));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_in_process_life_is_bit_identical_to_the_multi_process_one() {
    let (a, b) = (scratch("ident-ipc"), scratch("ident-local"));
    assert_ok(&up(&a, &["--iterations", "12", "--seed", "9"]));
    assert_ok(&up(&b, &["--iterations", "12", "--seed", "9", "--in-process"]));
    for f in ["iterations.csv", "trajectory.csv"] {
        let (x, y) = (std::fs::read(a.join(f)).unwrap(), std::fs::read(b.join(f)).unwrap());
        assert!(x == y, "{f} differs between ipc and in-process runs of the same seed");
    }
    assert_eq!(json(&b.join("summary.json"))["transport"], "local");
    let _ = std::fs::remove_dir_all(&a);
    let _ = std::fs::remove_dir_all(&b);
}

#[test]
fn two_runs_side_by_side_do_not_interfere() {
    let (a, b) = (scratch("side-a"), scratch("side-b"));
    let spawn = |d: &Path| {
        Command::new(bin("orchestrator"))
            .args(["up", "--iterations", "15", "--seed", "4", "--run-dir"])
            .arg(d)
            .output()
            .expect("orchestrator runs")
    };
    let (ra, rb) = std::thread::scope(|s| {
        let ha = s.spawn(|| spawn(&a));
        let hb = s.spawn(|| spawn(&b));
        (ha.join().unwrap(), hb.join().unwrap())
    });
    assert_ok(&ra);
    assert_ok(&rb);
    assert_ne!(json(&a.join("run.json"))["prefix"], json(&b.join("run.json"))["prefix"]);
    assert_eq!(
        std::fs::read(a.join("iterations.csv")).unwrap(),
        std::fs::read(b.join("iterations.csv")).unwrap(),
        "the same seed gives the same life even with another run beside it"
    );
    let _ = std::fs::remove_dir_all(&a);
    let _ = std::fs::remove_dir_all(&b);
}

fn cpu_ticks(pid: u64) -> u64 {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap();
    let f: Vec<&str> = stat[stat.rfind(')').unwrap() + 2..].split_whitespace().collect();
    f[11].parse::<u64>().unwrap() + f[12].parse::<u64>().unwrap()
}

/// While the environment spends seconds in one long episode, the three evolvers wait for it:
/// their CPU time over that second, read from /proc, must be (next to) nothing.
#[test]
fn roles_waiting_on_a_slow_peer_use_no_cpu_and_own_their_files_and_no_network_socket() {
    let dir = scratch("idle");
    let cfg = slow_config(&dir, 600.0);
    let run = dir.join("run");
    let mut child = spawn_up(&run, &["--iterations", "3", "--config", cfg.to_str().unwrap()]);
    // Wait until the cycle runs and the environment is in its long episode.
    let t0 = Instant::now();
    let evolvers: Vec<u64> = loop {
        assert!(t0.elapsed() < Duration::from_secs(30), "the run did not start");
        std::thread::sleep(Duration::from_millis(50));
        let Ok(text) = std::fs::read_to_string(run.join("status.json")) else { continue };
        let Ok(st) = serde_json::from_str::<Value>(&text) else { continue };
        let roles = st["roles"].as_array().cloned().unwrap_or_default();
        let env_working = roles.iter().any(|r| r["role"] == "environment" && r["state"] == "working");
        if env_working {
            break roles.iter().filter(|r| r["role"] != "environment").map(|r| r["pid"].as_u64().unwrap()).collect();
        }
    };
    assert_eq!(evolvers.len(), 3);
    let before: Vec<u64> = evolvers.iter().map(|&p| cpu_ticks(p)).collect();
    std::thread::sleep(Duration::from_millis(1000));
    let after: Vec<u64> = evolvers.iter().map(|&p| cpu_ticks(p)).collect();
    let used: Vec<u64> = before.iter().zip(&after).map(|(b, a)| a - b).collect();
    eprintln!("CPU ticks (1/100 s) used by the waiting evolvers over 1 s: {used:?}");
    assert!(used.iter().all(|&t| t <= 2), "waiting evolvers used CPU: {used:?} ticks in 1 s");

    // Security basics, checked on the live run: its shared-memory files are the owner's only,
    // and no role holds a network (TCP/UDP) socket.
    use std::os::unix::fs::PermissionsExt;
    let prefix = json(&run.join("run.json"))["prefix"].as_str().unwrap().to_string();
    let files = run_files(&prefix);
    assert!(!files.is_empty());
    for f in files.iter().filter(|f| f.starts_with("/dev/shm")) {
        let mode = std::fs::metadata(f).unwrap().permissions().mode();
        assert_eq!(mode & 0o077, 0, "{} is open to others: {mode:o}", f.display());
    }
    let mut net = String::new();
    for t in ["tcp", "tcp6", "udp", "udp6"] {
        net += &std::fs::read_to_string(format!("/proc/net/{t}")).unwrap_or_default();
    }
    let net_inodes: Vec<&str> = net.lines().skip(1).filter_map(|l| l.split_whitespace().nth(9)).collect();
    let mut pids = evolvers.clone();
    pids.push(json(&run.join("run.json"))["orchestrator_pid"].as_u64().unwrap());
    for pid in pids {
        for fd in std::fs::read_dir(format!("/proc/{pid}/fd")).unwrap().flatten() {
            let target = std::fs::read_link(fd.path()).map(|t| t.display().to_string()).unwrap_or_default();
            if let Some(inode) = target.strip_prefix("socket:[").and_then(|t| t.strip_suffix(']')) {
                assert!(!net_inodes.contains(&inode), "process {pid} holds a network socket");
            }
        }
    }
    assert!(child.wait().unwrap().success());
    let _ = std::fs::remove_dir_all(&dir);
}

/// Kill every role once with SIGKILL during a life: the run completes every iteration, with
/// no gap and no duplicate, every restart is logged, and the life is the same as an
/// undisturbed one with the same seed (checkpoints + the pair log make restarts exact).
#[test]
fn chaos_kill_every_role_and_the_life_is_unchanged() {
    let (calm, chaos) = (scratch("calm"), scratch("chaos"));
    assert_ok(&up(&calm, &["--iterations", "60", "--seed", "11"]));
    let mut child = spawn_up(&chaos, &["--iterations", "60", "--seed", "11"]);
    let mut killed = Vec::new();
    for (i, role) in ["world-evolver", "environment", "strategy-evolver", "internal-evolver"].iter().enumerate() {
        // Kill at different points of the life: after 6, 18, 30 and 42 iterations.
        let pid = kill_after(&chaos, 6 + 12 * i, role);
        killed.push((role.to_string(), pid));
    }
    assert!(child.wait().unwrap().success(), "the disturbed run completes");
    let (h, rows) = csv(&chaos.join("iterations.csv"));
    assert_eq!(column(&h, &rows, "iteration"), one_to(60), "no gap, no duplicate");
    let ev = events(&chaos);
    for (role, pid) in &killed {
        assert!(ev.iter().any(|e| e["event"] == "exit" && e["pid"] == *pid), "exit of {role} logged");
        assert!(ev.iter().any(|e| e["event"] == "restart" && e["role"] == role.as_str()), "restart of {role} logged");
        assert!(ev.iter().any(|e| e["event"] == "rejoined" && e["role"] == role.as_str()), "{role} rejoined");
    }
    assert_eq!(
        std::fs::read(calm.join("iterations.csv")).unwrap(),
        std::fs::read(chaos.join("iterations.csv")).unwrap(),
        "four SIGKILLs change nothing in the robot's life"
    );
    assert!(run_files(json(&chaos.join("run.json"))["prefix"].as_str().unwrap()).is_empty());
    let _ = std::fs::remove_dir_all(&calm);
    let _ = std::fs::remove_dir_all(&chaos);
}

/// Stop every role in turn with SIGSTOP for longer than the watchdog: each is
/// declared hung, killed and restarted, the run completes with no gap, and the life is the
/// same as an undisturbed one (the watchdog, 3 s, fires before the strategy's peer timeout,
/// 10 s, so no stale strategy is applied).
#[test]
fn stop_every_role_past_the_watchdog_and_the_life_is_unchanged() {
    let (calm, stopped) = (scratch("calm-stop"), scratch("stopped"));
    let cfg = std::env::temp_dir().join(format!("mdb-watchdog-{}.toml", std::process::id()));
    std::fs::write(&cfg, "task = \"walk\"\n[timeouts]\nwatchdog_seconds = 3.0\n").unwrap();
    let args = ["--iterations", "200", "--seed", "12", "--config", cfg.to_str().unwrap()];
    assert_ok(&up(&calm, &args));
    let mut child = spawn_up(&stopped, &args);
    let rows_now = || std::fs::read_to_string(stopped.join("iterations.csv")).map_or(0, |t| t.lines().count());
    let mut paused = Vec::new();
    for role in ["world-evolver", "environment", "strategy-evolver", "internal-evolver"] {
        let at = rows_now() + 5;
        wait_for("the life to progress", || rows_now() > at);
        let pid = pid_of(&stopped, role).expect("the role's pid");
        // SAFETY: stopping a child of the run under test.
        unsafe { libc::kill(pid as i32, libc::SIGSTOP) };
        let t0 = Instant::now();
        while pid_of(&stopped, role) == Some(pid) && t0.elapsed() < Duration::from_secs(10) {
            std::thread::sleep(Duration::from_millis(20));
        }
        if pid_of(&stopped, role) == Some(pid) {
            // SAFETY: the same child, still the role's process: let it go on (the test fails below).
            unsafe { libc::kill(pid as i32, libc::SIGCONT) };
        }
        paused.push((role.to_string(), pid));
    }
    assert!(child.wait().unwrap().success(), "the disturbed run completes");
    let (h, rows) = csv(&stopped.join("iterations.csv"));
    assert_eq!(column(&h, &rows, "iteration"), one_to(200), "no gap, no duplicate");
    let ev = events(&stopped);
    for (role, pid) in &paused {
        assert!(ev.iter().any(|e| e["event"] == "hung" && e["pid"] == *pid), "{role} declared hung: {ev:?}");
        assert!(ev.iter().any(|e| e["event"] == "restart" && e["role"] == role.as_str()), "restart of {role} logged");
    }
    assert_eq!(
        std::fs::read(calm.join("iterations.csv")).unwrap(),
        std::fs::read(stopped.join("iterations.csv")).unwrap(),
        "four stops past the watchdog change nothing in the robot's life"
    );
    let _ = std::fs::remove_file(&cfg);
    let _ = std::fs::remove_dir_all(&calm);
    let _ = std::fs::remove_dir_all(&stopped);
}

/// The stale path: the strategy evolver stopped longer than the peer timeout. The
/// robot acts on its last strategy, marked stale (no prediction recorded), the watchdog
/// replaces the evolver, and the record goes on to the end (it used to wait forever for a
/// strategy of the stale iteration, which a restarted evolver never proposes).
#[test]
fn a_silent_strategy_evolver_leaves_stale_iterations_and_the_life_completes() {
    let dir = scratch("stale");
    let cfg = std::env::temp_dir().join(format!("mdb-stale-{}.toml", std::process::id()));
    std::fs::write(&cfg, "task = \"walk\"\n[timeouts]\npeer_seconds = 0.3\nwatchdog_seconds = 3.0\n").unwrap();
    let mut child = spawn_up(&dir, &["--iterations", "120", "--seed", "9", "--config", cfg.to_str().unwrap()]);
    wait_for("the life to progress", || {
        std::fs::read_to_string(dir.join("iterations.csv")).is_ok_and(|t| t.lines().count() > 20)
    });
    let pid = pid_of(&dir, "strategy-evolver").expect("the strategy evolver's pid");
    // SAFETY: stopping a child of the run under test (the watchdog kills it).
    unsafe { libc::kill(pid as i32, libc::SIGSTOP) };
    assert!(child.wait().unwrap().success(), "the life completes");
    let (h, rows) = csv(&dir.join("iterations.csv"));
    assert_eq!(column(&h, &rows, "iteration"), one_to(120), "no gap");
    let stale: Vec<usize> =
        column(&h, &rows, "stale").iter().enumerate().filter(|(_, s)| **s == "1").map(|(i, _)| i).collect();
    assert!(!stale.is_empty(), "the robot acted on its last strategy while the evolver was stopped");
    let predicted = column(&h, &rows, "predicted_internal_state");
    assert!(stale.iter().all(|&i| predicted[i] == "NaN"), "a stale iteration has no prediction");
    let ev = events(&dir);
    assert!(ev.iter().any(|e| e["event"] == "hung" && e["pid"] == pid), "the stopped evolver declared hung");
    assert!(ev.iter().any(|e| e["event"] == "rejoined" && e["role"] == "strategy-evolver"));
    let _ = std::fs::remove_file(&cfg);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_role_that_always_crashes_stops_the_run_at_the_intensity_limit() {
    let dir = scratch("crash");
    let crash = format!("world-evolver={}", bin("always-crash").display());
    let t0 = Instant::now();
    let out = up(&dir, &["--iterations", "20", "--role-binary", &crash]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("world-evolver kept dying") && err.contains("world-evolver.log"), "{err}");
    assert!(t0.elapsed() < Duration::from_secs(20), "gives up, does not loop");
    let restarts = events(&dir).iter().filter(|e| e["event"] == "restart").count();
    assert_eq!(restarts, 5, "max_restarts = 5 within the window");
    assert!(std::fs::read_to_string(dir.join("logs/world-evolver.log")).unwrap().contains("dying on start"));
    assert!(run_files(json(&dir.join("run.json"))["prefix"].as_str().unwrap()).is_empty());
    let _ = std::fs::remove_dir_all(&dir);
}

/// kill -9 of the orchestrator: every role notices within 2 s and exits; `down` (or the next
/// `up`) removes what was left in shared memory.
#[test]
fn when_the_orchestrator_dies_its_roles_exit_and_nothing_is_left() {
    let dir = scratch("orphan");
    let cfg = slow_config(&dir, 600.0);
    let run = dir.join("run");
    let mut orch = spawn_up(&run, &["--iterations", "5", "--config", cfg.to_str().unwrap()]);
    let pids = role_pids(&run);
    orch.kill().unwrap();
    orch.wait().unwrap();
    let t0 = Instant::now();
    wait_for("the roles to exit", || pids.iter().all(|&p| !alive(p)));
    eprintln!("roles exited {:.0} ms after the orchestrator was killed", t0.elapsed().as_secs_f64() * 1e3);
    assert!(t0.elapsed() < Duration::from_secs(2));
    let out = Command::new(bin("orchestrator")).args(["down"]).arg(&run).output().unwrap();
    assert_ok(&out);
    assert!(run_files(json(&run.join("run.json"))["prefix"].as_str().unwrap()).is_empty());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn an_unusable_run_directory_is_named() {
    let out = up(Path::new("/proc/mdb-cannot-be-here"), &["--iterations", "2"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("/proc/mdb-cannot-be-here"));
}

/// A sweep hears SIGTERM (or Ctrl-C): the running life stops, no further life starts, and the
/// sweep fails saying how far it got. The same command then resumes the interrupted life from
/// its checkpoints and runs the rest; every life is the one an unbroken sweep makes.
#[test]
fn a_sweep_stops_on_sigterm_and_the_same_command_finishes_it() {
    let dir = scratch("sweep-sigterm");
    let (agg, whole) = (dir.join("agg"), dir.join("whole"));
    let iterations = 40;
    let sweep = |into: &Path| {
        let mut c = Command::new(bin("orchestrator"));
        c.args(["sweep", "--seeds", "1..2", "--iterations", &iterations.to_string(), "--jobs", "1", "--in-process"]);
        c.arg("--dir").arg(into);
        c
    };
    let child = sweep(&agg).stdout(std::process::Stdio::null()).stderr(std::process::Stdio::piped()).spawn().unwrap();
    let first = agg.join("seed-1/iterations.csv");
    wait_for("seed 1's fifth iteration", || std::fs::read_to_string(&first).is_ok_and(|t| t.lines().count() > 5));
    // SAFETY: a signal to the sweep this test started.
    unsafe { libc::kill(child.id() as i32, libc::SIGTERM) };
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("sweep interrupted: 0 of 2 lives finished"), "{err}");
    let (_, rows) = csv(&first);
    assert!(rows.len() < iterations, "seed 1 was stopped ({} iterations)", rows.len());
    assert!(!agg.join("seed-2").exists(), "no life starts after the signal");
    assert_ok(&sweep(&agg).output().unwrap());
    assert_ok(&sweep(&whole).output().unwrap());
    for seed in 1..=2 {
        let life = |d: &Path| std::fs::read(d.join(format!("seed-{seed}/iterations.csv"))).unwrap();
        assert_eq!(life(&agg), life(&whole), "seed {seed}: the resumed sweep's life is the unbroken one");
    }
    // A life of another experiment in the way, finished or not, is refused (not counted as
    // this sweep's), named, and left as it is.
    let cfg = agg.join("seed-2/config.toml");
    let before = std::fs::read_to_string(&cfg).unwrap();
    std::fs::write(&cfg, before.replace("seed = 2\n", "seed = 7\n")).unwrap();
    for summary in [None, Some("{}")] {
        if let Some(s) = summary {
            std::fs::write(agg.join("seed-2/summary.json"), s).unwrap();
        }
        let out = sweep(&agg).output().unwrap();
        let text = String::from_utf8_lossy(&out.stdout).to_string() + &String::from_utf8_lossy(&out.stderr);
        assert!(text.contains("seed-2 holds a life of another experiment"), "{text}");
    }
    assert!(std::fs::read_to_string(&cfg).unwrap().contains("seed = 7\n"), "left as it is");
    // One whose experiment file this build cannot read (another build's option) is named so.
    std::fs::write(&cfg, before.replace("[strategy]\n", "[strategy]\nof_another_build = 0\n")).unwrap();
    let out = sweep(&agg).output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout).to_string() + &String::from_utf8_lossy(&out.stderr);
    assert!(text.contains("seed-2 holds a life this build cannot read") && text.contains("of_another_build"), "{text}");
    assert!(std::fs::read_to_string(&cfg).unwrap().contains("of_another_build = 0\n"), "left as it is");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A sweep in shards (an array job on a cluster) and their merge equal the sweep
/// run in one go: every life byte for byte, and the aggregate except its wall times.
#[test]
fn a_sweep_in_shards_merged_equals_the_sweep_in_one_go() {
    let dir = scratch("shards");
    let sweep = |extra: &[&str], out: &str| {
        Command::new(bin("orchestrator"))
            .args(["sweep", "--seeds", "1..3", "--iterations", "15", "--in-process", "--dir"])
            .arg(dir.join(out))
            .args(extra)
            .output()
            .unwrap()
    };
    assert_ok(&sweep(&[], "whole"));
    assert_ok(&sweep(&["--shard", "1/2"], "shard-1"));
    assert_ok(&sweep(&["--shard", "2/2"], "shard-2"));
    let has = |d: &str, seed: u64| dir.join(d).join(format!("seed-{seed}")).join("iterations.csv").is_file();
    assert!(has("shard-1", 1) && has("shard-1", 3) && !has("shard-1", 2) && has("shard-2", 2));
    assert!(!dir.join("shard-1").join("sweep.md").exists(), "a shard writes no aggregate");
    let (one, two) = (dir.join("shard-1"), dir.join("shard-2"));
    let err = String::from_utf8_lossy(&sweep(&["--merge", one.to_str().unwrap()], "partial").stderr).to_string();
    assert!(err.contains("not whole") && err.contains("shard 2/2") && err.contains("--allow-missing"), "{err}");
    let other = Command::new(bin("orchestrator"))
        .args(["sweep", "--seeds", "1..4", "--iterations", "15", "--dir"])
        .arg(dir.join("other"))
        .args(["--merge", one.to_str().unwrap(), two.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&other.stderr).contains("not one sweep"), "{other:?}");
    // The merge needs no option again: the seeds, modes and experiment are the shards'.
    let merge = |shards: &[&Path], out: &str| {
        Command::new(bin("orchestrator"))
            .args(["sweep", "--in-process", "--dir"])
            .arg(dir.join(out))
            .arg("--merge")
            .args(shards)
            .output()
            .unwrap()
    };
    // A merge that fails on a life leaves nothing of the others behind, and is run again.
    let bad = dir.join("shard-2-bad");
    std::fs::create_dir_all(bad.join("seed-2")).unwrap();
    for entry in std::fs::read_dir(two.join("seed-2")).unwrap() {
        let p = entry.unwrap().path();
        if p.is_file() {
            std::fs::copy(&p, bad.join("seed-2").join(p.file_name().unwrap())).unwrap();
        }
    }
    std::fs::copy(two.join("shard.json"), bad.join("shard.json")).unwrap();
    let cfg = std::fs::read_to_string(bad.join("seed-2").join("config.toml")).unwrap();
    std::fs::write(bad.join("seed-2").join("config.toml"), cfg.replace("seed = 2", "seed = 9")).unwrap();
    let failed = merge(&[&one, &bad], "merged");
    assert!(!failed.status.success(), "a shard's life of another experiment is refused");
    let left: Vec<_> =
        std::fs::read_dir(dir.join("merged")).map(|d| d.flatten().map(|e| e.file_name()).collect()).unwrap_or_default();
    assert!(left.is_empty(), "a failed merge leaves nothing behind: {left:?}");
    assert_ok(&merge(&[&one, &two], "merged"));
    for seed in 1..=3 {
        let life = |d: &str| std::fs::read(dir.join(d).join(format!("seed-{seed}")).join("iterations.csv")).unwrap();
        assert_eq!(life("whole"), life("merged"), "seed {seed}");
    }
    let aggregate = |d: &str| {
        let mut v = json(&dir.join(d).join("sweep.json"));
        for s in v["seeds"].as_array_mut().unwrap() {
            s["wall_seconds"] = Value::Null;
        }
        v
    };
    assert_eq!(aggregate("whole"), aggregate("merged"));
    // One row per life, the same in both but for the wall time, with every column documented.
    let lives = |d: &str| {
        let (h, mut rows) = csv(&dir.join(d).join("lives.csv"));
        let wall = h.iter().position(|c| c == "life_wall_seconds").unwrap();
        rows.iter_mut().for_each(|r| r[wall].clear());
        (h, rows)
    };
    let (h, rows) = lives("whole");
    assert_eq!((rows.len(), lives("merged")), (3, (h.clone(), rows.clone())));
    assert_eq!(column(&h, &rows, "seed"), ["1", "2", "3"]);
    assert!(column(&h, &rows, "experiment").windows(2).all(|w| w[0] == w[1]), "one experiment, the seed aside");
    let columns = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/columns.md")).unwrap();
    assert!(h.iter().all(|c| columns.contains(&format!("| `{c}` |"))), "lives.csv's columns are in docs/columns.md");
    // Two sweeps compared: the median of their lives each, and the same experiment.
    let cmp = Command::new(bin("orchestrator"))
        .args(["compare"])
        .args([dir.join("whole"), dir.join("merged")])
        .arg("--dir")
        .arg(dir.join("compare"))
        .output()
        .unwrap();
    assert_ok(&cmp);
    let said = String::from_utf8_lossy(&cmp.stdout);
    assert!(said.contains("| whole | walk | 3 | 15 |") && said.contains("the same experiment"), "{said}");
    // The counts of lives come with the interval of the rate they say.
    let v = json(&dir.join("whole").join("sweep.json"));
    let settled = v["seeds"].as_array().unwrap().iter().filter(|s| !s["settled_at"].is_null()).count();
    let rate = &v["settled"];
    assert_eq!((rate["count"].as_u64(), rate["lives"].as_u64()), (Some(settled as u64), Some(3)), "{rate}");
    let (low, high) = (rate["low"].as_f64().unwrap(), rate["high"].as_f64().unwrap());
    assert!(low <= settled as f64 / 3.0 && settled as f64 / 3.0 <= high && high - low > 0.3, "{rate}");
    let md = std::fs::read_to_string(dir.join("whole").join("sweep.md")).unwrap();
    assert!(md.contains(&format!("{settled} of 3 (median iteration")) && md.contains("at 95 %"), "{md}");
    // Every unsettled life is counted once by how it ends, in sweep.md and in sweep.json.
    let row = md.lines().find(|l| l.starts_with("| how the unsettled lives end")).unwrap_or_else(|| panic!("{md}"));
    let counts: Vec<usize> = row.split(['|', ',']).filter_map(|w| w.split_whitespace().next()?.parse().ok()).collect();
    assert_eq!((counts.len(), counts.iter().sum::<usize>()), (3, 3 - settled), "{row}");
    let endings: Vec<&str> = v["seeds"].as_array().unwrap().iter().filter_map(|s| s["ending"].as_str()).collect();
    assert_eq!(endings.len(), 3, "{v}");
    assert_eq!(endings.iter().filter(|e| **e == "settled").count(), settled, "{endings:?}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// `orchestrator chaos --faults kill,disk`: SIGKILLs and full disks
/// at random moments of a life; every faulted role is restarted and rejoins, and the life is
/// the undisturbed one.
#[test]
fn chaos_with_kills_and_disk_faults_lives_the_undisturbed_life() {
    let dir = scratch("chaos-disk");
    let out = Command::new(bin("orchestrator"))
        .args(["chaos", "--faults", "kill,disk", "--kills", "6", "--iterations", "50", "--seed", "3", "--chaos-seed"])
        .args(["2", "--max-restarts", "20", "--run-dir"])
        .arg(&dir)
        .output()
        .unwrap();
    assert_ok(&out);
    let report = json(&dir.join("disturbed").join("chaos.json"));
    assert_eq!(report["completed"], true);
    assert_eq!(report["iterations_csv_identical"], true, "{report}");
    let faults = report["kills_detail"].as_array().unwrap();
    let disk: Vec<&Value> = faults.iter().filter(|f| f["fault"] == "disk").collect();
    assert!(!disk.is_empty() && faults.len() >= 5, "{report}");
    assert!(faults.iter().all(|f| f["rejoined_after_ms"].is_number()), "every faulted role rejoined: {report}");
    for f in disk {
        // A write past the lowered file-size limit: EFBIG, "File too large (os error 27)".
        let role = f["role"].as_str().unwrap();
        let log = std::fs::read_to_string(dir.join("disturbed").join("logs").join(format!("{role}.log"))).unwrap();
        let named = log.contains(&format!("{role}.tmp")) || log.contains("pairs.log");
        assert!(named && log.contains("os error 27"), "{role}'s log names the file and the error: {log}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// A foreign process of the same user publishes garbage (NaN weights, genes and sensed
/// values; messages with every bit set) onto every service the run reads, all through a
/// life: each message is dropped and counted, and the life is the undisturbed one.
#[test]
fn garbage_from_a_foreign_process_is_dropped_and_counted_and_the_life_is_unchanged() {
    let (calm, noisy) = (scratch("calm-garbage"), scratch("noisy-garbage"));
    assert_ok(&up(&calm, &["--iterations", "40", "--seed", "6"]));
    let mut child = spawn_up(&noisy, &["--iterations", "40", "--seed", "6"]);
    let mut prefix = String::new();
    wait_for("the run's prefix", || {
        prefix = std::fs::read_to_string(noisy.join("run.json"))
            .ok()
            .and_then(|t| serde_json::from_str::<Value>(&t).ok())
            .and_then(|v| v["prefix"].as_str().map(String::from))
            .unwrap_or_default();
        !prefix.is_empty() && role_pids(&noisy).len() == 4
    });
    let mut garbage = Command::new(bin("garbage-publisher"))
        .args(["--prefix", &prefix, "--interval-ms", "10"])
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    assert!(child.wait().unwrap().success(), "the life completes");
    // SAFETY: ending our own child, which publishes until it is stopped.
    unsafe { libc::kill(garbage.id() as i32, libc::SIGTERM) };
    let _ = garbage.wait();
    assert_eq!(
        std::fs::read(calm.join("iterations.csv")).unwrap(),
        std::fs::read(noisy.join("iterations.csv")).unwrap(),
        "the garbage changed nothing"
    );
    let dropped = json(&noisy.join("summary.json"))["invalid_messages"].clone();
    let count = |role: &str| dropped[role].as_u64().unwrap_or(0);
    eprintln!("dropped: {dropped}");
    for role in ["orchestrator", "environment", "world-evolver", "internal-evolver", "strategy-evolver"] {
        assert!(count(role) > 0, "{role} dropped and counted the garbage on its topics: {dropped}");
    }
    assert_eq!(json(&calm.join("summary.json"))["invalid_messages"]["orchestrator"], 0);
    let _ = std::fs::remove_dir_all(&calm);
    let _ = std::fs::remove_dir_all(&noisy);
}

/// A checkpoint of another experiment, or of another build's format, is refused at once
///: the role exits with `EX_CONFIG`, the run stops without a restart, and the error
/// names the file and both fingerprints or formats; the run's own files are left as they are.
#[test]
fn a_foreign_or_old_checkpoint_is_refused_at_once_naming_the_file_and_both_versions() {
    let (mine, other) = (scratch("mine"), scratch("other"));
    assert_ok(&up(&mine, &["--iterations", "8", "--seed", "3"]));
    assert_ok(&up(&other, &["--iterations", "8", "--seed", "4"]));
    let ckpt = mdb_node::checkpoint::path(&mine, Role::WorldEvolver);
    let own = std::fs::read(&ckpt).unwrap();
    std::fs::copy(mdb_node::checkpoint::path(&other, Role::WorldEvolver), &ckpt).unwrap();
    let resume = || {
        Command::new(bin("orchestrator")).args(["up", "--iterations", "12", "--resume"]).arg(&mine).output().unwrap()
    };
    let t0 = Instant::now();
    let out = resume();
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(!out.status.success(), "{err}");
    let (a, b) = (format!("{:016x}", experiment(&other)), format!("{:016x}", experiment(&mine)));
    assert!(err.contains("world-evolver refused") && err.contains("world-evolver.ckpt"), "{err}");
    assert!(err.contains("another experiment") && err.contains(&a) && err.contains(&b), "{err}");
    assert!(!events(&mine).iter().any(|e| e["event"] == "restart"), "no restart: it cannot help");
    assert!(t0.elapsed() < Duration::from_secs(10), "refused at once");
    // A checkpoint of format 1 (another build): named with both formats.
    let mut old = own.clone();
    old[7] = b'1';
    std::fs::write(&ckpt, &old).unwrap();
    let err = String::from_utf8_lossy(&resume().stderr).to_string();
    let format = format!("reads format {}", mdb_node::checkpoint::FORMAT);
    assert!(err.contains("world-evolver.ckpt") && err.contains("format 1") && err.contains(&format), "{err}");
    // Its own checkpoint back: the run resumes and extends its life.
    std::fs::write(&ckpt, &own).unwrap();
    assert_ok(&resume());
    assert_eq!(csv(&mine.join("iterations.csv")).1.len(), 12);
    let _ = std::fs::remove_dir_all(&mine);
    let _ = std::fs::remove_dir_all(&other);
}

/// A write that fails: the world evolver's checkpoint cannot be written (its
/// temporary file's place is taken by a directory, as a full disk would refuse it). The run
/// stops at the intensity limit, the role's log names the file and the OS error, the last
/// good checkpoint and the pair log stay readable, and once the obstacle is gone `up --resume`
/// lives the same life as an undisturbed run.
#[test]
fn a_failed_checkpoint_write_stops_the_run_cleanly_and_it_resumes_to_the_same_life() {
    let (calm, broken) = (scratch("calm-disk"), scratch("broken-disk"));
    assert_ok(&up(&calm, &["--iterations", "60", "--seed", "7"]));
    let mut child = spawn_up(&broken, &["--iterations", "60", "--seed", "7"]);
    wait_for("the life to progress", || {
        std::fs::read_to_string(broken.join("iterations.csv")).is_ok_and(|t| t.lines().count() > 10)
    });
    let obstacle = broken.join("checkpoints").join("world-evolver.tmp");
    wait_for("the obstacle to be placed", || std::fs::create_dir(&obstacle).is_ok());
    assert!(!child.wait().unwrap().success(), "a role that cannot save stops the run");
    let log = std::fs::read_to_string(broken.join("logs").join("world-evolver.log")).unwrap();
    assert!(log.contains("world-evolver.tmp") && log.contains("os error"), "the log names the file: {log}");
    let rows = std::fs::read_to_string(broken.join("iterations.csv")).unwrap().lines().count() - 1;
    assert!(rows < 60, "the run stopped ({rows} rows)");
    let pairs =
        mdb_node::checkpoint::read_pairs(&mdb_node::checkpoint::pairs_log(&broken), experiment(&broken)).unwrap();
    assert!(pairs.len() >= rows, "every recorded pair is in the log");
    std::fs::remove_dir(&obstacle).unwrap();
    let out = Command::new(bin("orchestrator")).args(["up", "--resume"]).arg(&broken).output().unwrap();
    assert_ok(&out);
    assert_eq!(
        std::fs::read(calm.join("iterations.csv")).unwrap(),
        std::fs::read(broken.join("iterations.csv")).unwrap(),
        "resumed after the fault, the same life"
    );
    let _ = std::fs::remove_dir_all(&calm);
    let _ = std::fs::remove_dir_all(&broken);
}

/// kill -9 of the orchestrator mid-life, then `up --resume`: the life goes on from the
/// checkpoints and is the same life as an uninterrupted one.
#[test]
fn a_run_resumed_after_the_orchestrator_was_killed_is_the_same_life() {
    let (whole, cut) = (scratch("whole"), scratch("cut"));
    assert_ok(&up(&whole, &["--iterations", "50", "--seed", "13"]));
    let mut orch = spawn_up(&cut, &["--iterations", "50", "--seed", "13"]);
    wait_for("20 iterations", || {
        std::fs::read_to_string(cut.join("iterations.csv")).is_ok_and(|t| t.lines().count() > 20)
    });
    orch.kill().unwrap();
    orch.wait().unwrap();
    std::thread::sleep(Duration::from_millis(300));
    let out = Command::new(bin("orchestrator")).args(["up", "--resume"]).arg(&cut).output().unwrap();
    assert_ok(&out);
    assert_eq!(
        std::fs::read(whole.join("iterations.csv")).unwrap(),
        std::fs::read(cut.join("iterations.csv")).unwrap()
    );
    assert!(events(&cut).iter().any(|e| e["event"] == "resume"));
    let bad = Command::new(bin("orchestrator")).args(["up", "--seed", "3", "--resume"]).arg(&cut).output().unwrap();
    assert!(!bad.status.success() && String::from_utf8_lossy(&bad.stderr).contains("--resume"));
    let _ = std::fs::remove_dir_all(&whole);
    let _ = std::fs::remove_dir_all(&cut);
}

#[test]
fn down_stops_a_running_run_cleanly_and_it_can_be_resumed() {
    let dir = scratch("down");
    std::fs::create_dir_all(&dir).unwrap();
    let cfg = dir.join("slow.toml");
    std::fs::write(&cfg, "[walk]\nepisode_seconds = 200.0\n").unwrap();
    let run = dir.join("run");
    let orch = Command::new(bin("orchestrator"))
        .args(["up", "--iterations", "3", "--config"])
        .arg(&cfg)
        .arg("--run-dir")
        .arg(&run)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let pids = role_pids(&run);
    let out = Command::new(bin("orchestrator")).args(["down"]).arg(&run).output().unwrap();
    assert_ok(&out);
    let up_out = orch.wait_with_output().unwrap();
    assert!(!up_out.status.success() && String::from_utf8_lossy(&up_out.stderr).contains("interrupted"));
    assert!(pids.iter().all(|&p| !alive(p)), "every role has exited");
    assert!(run_files(json(&run.join("run.json"))["prefix"].as_str().unwrap()).is_empty());
    assert!(events(&run).iter().any(|e| e["event"] == "interrupted"));
    let resumed = Command::new(bin("orchestrator")).args(["up", "--resume"]).arg(&run).output().unwrap();
    assert_ok(&resumed);
    let (_, rows) = csv(&run.join("iterations.csv"));
    assert_eq!(rows.len(), 3, "the resumed run completes its iterations");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Each baseline over ipc runs as two processes (environment and strategy evolver, no model
/// evolvers), and says in every iteration the best internal state it has met before.
#[test]
fn each_baseline_mode_runs_without_models_and_keeps_its_best_real_result() {
    let bo: &[&str] = if cfg!(feature = "bo") { &["bo"] } else { &[] };
    for &mode in ["model-free", "random", "hill-climb", "cmaes"].iter().chain(bo) {
        let run = scratch(&format!("mode-{mode}"));
        assert_ok(&up(&run, &["--iterations", "12", "--seed", "4", "--mode", mode]));
        let started: Vec<String> = events(&run)
            .iter()
            .filter(|e| e["event"] == "start")
            .filter_map(|e| e["role"].as_str().map(String::from))
            .collect();
        assert_eq!(started, ["environment", "strategy-evolver"], "{mode} starts only what it needs");
        let (h, rows) = csv(&run.join("iterations.csv"));
        assert_eq!(rows.len(), 12, "{mode}");
        assert!(column(&h, &rows, "world_model_mse").iter().all(|m| *m == "NaN"), "{mode} has no world model");
        let real: Vec<f32> = column(&h, &rows, "internal_state").iter().map(|v| v.parse().unwrap()).collect();
        let said: Vec<f32> = column(&h, &rows, "predicted_internal_state").iter().map(|v| v.parse().unwrap()).collect();
        for k in 1..12 {
            let best = real[..k].iter().copied().fold(f32::INFINITY, f32::min);
            assert_eq!(said[k], best, "{mode}, iteration {}: the best distance met before", k + 1);
        }
        let genes = column(&h, &rows, "phase_L1");
        assert!(genes.iter().collect::<std::collections::HashSet<_>>().len() > 6, "{mode} tries new strategies");
        let md = std::fs::read_to_string(run.join("report.md")).unwrap();
        assert!(md.contains(&format!("mode **{mode}**")) && md.contains("reaches efficiency 0.9"), "{mode} report");
        let _ = std::fs::remove_dir_all(&run);
    }
}

/// A build without the `bo` feature refuses `--mode bo` before it makes a run directory,
/// and says how to get it.
#[cfg(not(feature = "bo"))]
#[test]
fn a_build_without_bo_refuses_it_and_says_which_feature() {
    let run = scratch("mode-bo-missing");
    let out = up(&run, &["--iterations", "12", "--mode", "bo"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("bo") && err.contains("--features"), "{err}");
    assert!(!run.exists(), "no run directory for a run that cannot start");
}

/// The model-free GA is the same life in-process and over ipc, and after a SIGKILL of its
/// strategy evolver (it resumes its population and scores its last trial from the pair log).
#[test]
fn the_model_free_baseline_is_reproducible_across_transports_and_kills() {
    let (a, b, c) = (scratch("mf-ipc"), scratch("mf-local"), scratch("mf-kill"));
    let args = ["--iterations", "40", "--seed", "5", "--mode", "model-free"];
    assert_ok(&up(&a, &args));
    assert_ok(&up(&b, &[&args[..], &["--in-process"]].concat()));
    let mut child = spawn_up(&c, &args);
    for at in [10, 25] {
        kill_after(&c, at, "strategy-evolver");
    }
    assert!(child.wait().unwrap().success(), "the disturbed run completes");
    let life = |d: &Path| std::fs::read(d.join("iterations.csv")).unwrap();
    assert!(life(&a) == life(&b), "model-free: in-process and ipc lives differ");
    assert!(life(&a) == life(&c), "model-free: two SIGKILLs changed the life");
    for d in [a, b, c] {
        let _ = std::fs::remove_dir_all(&d);
    }
}

/// The mechanism with a bootstrap ensemble and optimism on surprise
/// (`experiments/archive/walk-optimism.toml`): the members' memories and the last outcome that
/// sets the optimism survive SIGKILLs of the world and strategy evolvers.
#[test]
fn the_optimistic_bootstrap_mechanism_is_unchanged_by_kills() {
    let (a, c) = (scratch("opt-calm"), scratch("opt-kill"));
    let file = shipped("archive/walk-optimism.toml");
    let args = ["--iterations", "40", "--seed", "3", "--config", file.to_str().unwrap()];
    assert_ok(&up(&a, &args));
    let mut child = spawn_up(&c, &args);
    for (at, role) in [(10, "world-evolver"), (25, "strategy-evolver")] {
        kill_after(&c, at, role);
    }
    assert!(child.wait().unwrap().success(), "the disturbed run completes");
    let life = |d: &Path| std::fs::read(d.join("iterations.csv")).unwrap();
    assert!(life(&a) == life(&c), "two SIGKILLs changed the life");
    let (h, rows) = csv(&a.join("iterations.csv"));
    let phases: std::collections::BTreeSet<&str> = column(&h, &rows, "phase_L1").into_iter().collect();
    assert!(phases.len() > 10, "the strategies change");
    for d in [a, c] {
        let _ = std::fs::remove_dir_all(&d);
    }
}

/// Seed 3, 30 iterations of `walk-optimism.toml`: `[one, calm, killed, cfg]`, the run
/// directories of the life as shipped, of the life with `[restarts]` `restarts`, and of the
/// same with `kills` (after iteration, role) — checked to be the calm one's, byte for byte —
/// and the directory of the file written.
fn lives_with_restarts(name: &str, restarts: &str, kills: &[(usize, &str)]) -> [PathBuf; 4] {
    let dirs = ["one", "calm", "kill", "cfg"].map(|d| scratch(&format!("{name}-{d}")));
    let [one, calm, killed, cfg] = &dirs;
    let base = std::fs::read_to_string(shipped("archive/walk-optimism.toml")).unwrap();
    std::fs::create_dir_all(cfg).unwrap();
    let file = cfg.join("restarts.toml");
    std::fs::write(&file, format!("{base}\n[restarts]\n{restarts}")).unwrap();
    let args =
        |file: &Path| ["--iterations", "30", "--seed", "3", "--config", file.to_str().unwrap()].map(String::from);
    let (a1, a2) = (args(&shipped("archive/walk-optimism.toml")), args(&file));
    let a2: Vec<&str> = a2.iter().map(String::as_str).collect();
    assert_ok(&up(one, &a1.iter().map(String::as_str).collect::<Vec<_>>()));
    assert_ok(&up(calm, &a2));
    let mut child = spawn_up(killed, &a2);
    for (at, role) in kills {
        kill_after(killed, *at, role);
    }
    assert!(child.wait().unwrap().success(), "the disturbed run completes");
    let life = |d: &Path| std::fs::read_to_string(d.join("iterations.csv")).unwrap();
    assert!(life(calm) == life(killed), "{} SIGKILLs changed the life of [restarts] {restarts:?}", kills.len());
    dirs
}

/// A life of two starts of 12 (`[restarts]`) over five processes: up to the turn it
/// is the life of one start; iteration 12's world model is a fresh memory's (generation 0) and
/// strategy 13 a fresh strategy memory's; the last phase's first model (iteration 24) is the
/// first start's as it stood at its end, since its best episode was the better (a fact of seed
/// 3: if the physics changes, pick a seed whose first start wins). Every role turns on its own,
/// from the pairs; SIGKILLs of the world evolver, the strategy evolver (in the second start,
/// with the first one's memories in their checkpoints) and the internal evolver (in the last
/// phase) change nothing.
#[test]
fn a_life_of_two_starts_turns_every_role_at_once_and_is_unchanged_by_kills() {
    let kills = [(5, "world-evolver"), (16, "strategy-evolver"), (26, "internal-evolver")];
    let [one, calm, killed, cfg] = lives_with_restarts("starts", "starts = 2\nlength = 12\n", &kills);
    let life = |d: &Path| std::fs::read_to_string(d.join("iterations.csv")).unwrap();
    assert_eq!(
        life(&one).lines().take(12).collect::<Vec<_>>(),
        life(&calm).lines().take(12).collect::<Vec<_>>(),
        "up to iteration 11, the life of one start"
    );
    let (h, rows) = csv(&calm.join("iterations.csv"));
    let (_, alone) = csv(&one.join("iterations.csv"));
    let at = |rows: &[Vec<String>], name: &str, k: usize| column(&h, rows, name)[k - 1].to_string();
    assert_eq!(at(&rows, "world_model_generation", 12), "0", "iteration 12: the second start's fresh world model");
    assert_ne!(at(&rows, "phase_L1", 13), at(&alone, "phase_L1", 13), "strategy 13 from a fresh strategy memory");
    let best = |from: usize, to: usize| -> f32 {
        column(&h, &rows, "internal_state")[from - 1..to]
            .iter()
            .map(|v| v.parse::<f32>().unwrap())
            .fold(f32::INFINITY, f32::min)
    };
    assert!(best(1, 12) < best(13, 24), "seed 3: the first start's best episode is the better");
    for name in ["world_model_mse", "world_model_generation"] {
        assert_eq!(
            at(&rows, name, 24),
            at(&alone, name, 12),
            "iteration 24: back to the first start's world model ({name})"
        );
    }
    let md = std::fs::read_to_string(calm.join("report.md")).unwrap();
    let line = md.lines().find(|l| l.contains("the last phase went on from")).unwrap_or_else(|| panic!("{md}"));
    assert!(line.contains(&format!("{:.3}, {:.3}; start 0", best(1, 12), best(13, 24))), "{line}");
    for d in [one, calm, killed, cfg] {
        let _ = std::fs::remove_dir_all(&d);
    }
}

/// A life whose starts are abandoned when poor (`[restarts] check`, `poor`): every role gives up
/// a start at the same iteration, on its own, from the internal states it has seen. With
/// `poor = 0` no walk episode is good enough (its internal state is a distance ≥ 0), so every
/// start is abandoned at its 4th iteration while one full start of 12 still fits in 30: at 5,
/// 9, 13 and 17 (4 × 4 + 12 = 28 ≤ 29). Kills of two roles change nothing.
#[test]
fn starts_abandoned_when_poor_turn_every_role_at_once_and_are_unchanged_by_kills() {
    let kills = [(6, "world-evolver"), (11, "strategy-evolver")];
    let [one, calm, killed, cfg] = lives_with_restarts("poor", "length = 12\ncheck = 4\npoor = 0.0\n", &kills);
    let life = |d: &Path| std::fs::read_to_string(d.join("iterations.csv")).unwrap();
    assert_eq!(
        life(&one).lines().take(4).collect::<Vec<_>>(),
        life(&calm).lines().take(4).collect::<Vec<_>>(),
        "up to iteration 3, the life of one start (row 4 has the next start's model)"
    );
    let (h, rows) = csv(&calm.join("iterations.csv"));
    let (_, alone) = csv(&one.join("iterations.csv"));
    let at = |rows: &[Vec<String>], name: &str, k: usize| column(&h, rows, name)[k - 1].to_string();
    for k in [4, 8, 12, 16] {
        assert_eq!(at(&rows, "world_model_generation", k), "0", "iteration {k}: the next start's fresh world model");
    }
    assert_ne!(at(&rows, "world_model_generation", 20), "0", "start 4 is not abandoned: no room for another");
    assert_ne!(at(&rows, "phase_L1", 5), at(&alone, "phase_L1", 5), "strategy 5 from a fresh strategy memory");
    let md = std::fs::read_to_string(calm.join("report.md")).unwrap();
    let line = md.lines().find(|l| l.contains("the last phase went on from")).unwrap_or_else(|| panic!("{md}"));
    assert!(
        line.contains("abandoned (no better than 0 by their iteration 4): start 0, start 1, start 2, start 3"),
        "{line}"
    );
    assert!(line.ends_with("; start 4 |"), "{line}");
    for d in [one, calm, killed, cfg] {
        let _ = std::fs::remove_dir_all(&d);
    }
}

/// The walk with an inclinometer (`experiments/walk-tilt.toml`) runs its five processes: the
/// tilt is sensed and recorded, the internal model is evolved and predicts the internal state,
/// and the report reads the file back.
#[test]
fn the_walk_with_tilt_records_and_learns_its_internal_state() {
    let run = scratch("walk-tilt");
    let file = shipped("walk-tilt.toml");
    assert_ok(&up(&run, &["--iterations", "12", "--seed", "2", "--config", file.to_str().unwrap()]));
    let (h, rows) = csv(&run.join("iterations.csv"));
    assert_eq!(rows.len(), 12);
    let num = |name| -> Vec<f32> { column(&h, &rows, name).iter().map(|v| v.parse().unwrap()).collect() };
    let (d, tilt, i) = (num("distance_after"), num("tilt_deg_after"), num("internal_state"));
    assert!(tilt.iter().all(|t| (0.0..90.0).contains(t)) && tilt.iter().any(|t| *t > 0.5), "{tilt:?}");
    for k in 0..12 {
        assert!((i[k] - d[k] - 0.005 * tilt[k]).abs() < 1e-4, "iteration {}: I = d + 0.005 tilt", k + 1);
    }
    assert!(num("internal_model_mse").iter().skip(1).all(|m| m.is_finite()), "the internal model is evolved");
    let started: Vec<String> = events(&run)
        .iter()
        .filter(|e| e["event"] == "start")
        .filter_map(|e| e["role"].as_str().map(String::from))
        .collect();
    assert_eq!(started.len(), 4, "{started:?}");
    assert!(started.iter().any(|r| r == "internal-evolver"), "{started:?}");
    let md = std::fs::read_to_string(run.join("report.md")).unwrap();
    assert!(md.contains("walk-tilt"), "{md}");
    let _ = std::fs::remove_dir_all(&run);
}

/// A leg locked at an iteration, and the models' memories emptied then: the report marks both
/// on the curves and measures the dip and the recovery after the damage; the world evolver's
/// memory holds only the pairs from then on.
#[test]
fn a_scheduled_damage_is_applied_marked_and_measured() {
    let run = scratch("damage");
    std::fs::create_dir_all(&run).unwrap();
    let cfg = run.join("damage.toml");
    let events = "[[events]]\nat = 9\nkind = \"lock-leg\"\nleg = \"R2\"\n[[events]]\nat = 9\nkind = \"clear-memory\"\n";
    std::fs::write(&cfg, format!("iterations = 16\n{events}")).unwrap();
    let life = run.join("life");
    assert_ok(&up(&life, &["--config", cfg.to_str().unwrap(), "--in-process"]));
    for fig in ["fig5_efficiency", "fig4_world_model_mse"] {
        let svg = std::fs::read_to_string(life.join(format!("figures/{fig}.svg"))).unwrap();
        assert!(svg.contains("lock-leg R2") && svg.contains("clear-memory"), "the events are marked on {fig}");
    }
    let ckpt = mdb_node::checkpoint::path(&life, Role::WorldEvolver);
    let state: mdb_core::model::ModelEvolverState =
        mdb_node::checkpoint::load(&ckpt, "model-evolver", experiment(&life))
            .unwrap()
            .expect("a world-evolver checkpoint");
    let kept: Vec<u64> = state.stm.iter().map(|p| p.iteration).collect();
    assert_eq!(kept, (9..=16).collect::<Vec<_>>(), "the memory was emptied before pair 9");
    let h = mdb_orchestrator_report(&life);
    assert_eq!(h["adaptation"].as_array().map(Vec::len), Some(1), "adaptation to the damage only");
    let a = &h["adaptation"][0];
    assert_eq!((a["at"].as_u64(), a["event"].as_str()), (Some(9), Some("lock-leg R2")));
    assert!(a["before"].as_f64().is_some() && a["dip"].as_f64().is_some());
    let md = std::fs::read_to_string(life.join("report.md")).unwrap();
    assert!(md.contains("event at 9: lock-leg R2"), "{md}");
    let _ = std::fs::remove_dir_all(&run);
}

fn mdb_orchestrator_report(dir: &Path) -> Value {
    let out = Command::new(bin("orchestrator")).arg("report").arg(dir).output().expect("orchestrator report runs");
    assert_ok(&out);
    let s = std::fs::read_to_string(dir.join("report.json")).unwrap_or_default();
    serde_json::from_str(&s).unwrap_or(Value::Null)
}

/// One command compares modes on a changing world: every life, the per-mode aggregates with
/// the adaptation table, and `modes.md`; run again, it keeps the lives it has.
#[test]
fn a_sweep_over_modes_runs_in_one_command_and_keeps_finished_lives() {
    let dir = scratch("sweep-modes");
    std::fs::create_dir_all(&dir).unwrap();
    let cfg = dir.join("damage.toml");
    std::fs::write(&cfg, "iterations = 8\n[[events]]\nat = 5\nkind = \"lock-leg\"\nleg = \"L2\"\n").unwrap();
    let agg = dir.join("agg");
    let sweep = || {
        Command::new(bin("orchestrator"))
            .args(["sweep", "--modes", "mdb,hill-climb", "--seeds", "1..2", "--in-process", "--config"])
            .arg(&cfg)
            .arg("--dir")
            .arg(&agg)
            .output()
            .expect("orchestrator sweep runs")
    };
    assert_ok(&sweep());
    let md = std::fs::read_to_string(agg.join("modes.md")).unwrap();
    for row in ["| mdb |", "| hill-climb |", "| mdb | lock-leg L2 at 5 |", "| hill-climb | lock-leg L2 at 5 |"] {
        assert!(md.contains(row), "modes.md has a row {row}:\n{md}");
    }
    assert!(md.contains("| mean efficiency, episodes 1–25 | 1–50 | 1–100 | whole life |"), "{md}");
    let (h, rows) = csv(&agg.join("lives.csv"));
    assert_eq!(column(&h, &rows, "mode"), ["mdb", "mdb", "hill-climb", "hill-climb"], "one row per life and mode");
    let svg = std::fs::read_to_string(agg.join("modes_applied.svg")).unwrap();
    assert!(svg.contains("lock-leg L2"), "the event is marked on the modes' curves");
    for mode in ["mdb", "hill-climb"] {
        let (_, rows) = csv(&agg.join(mode).join("seed-2/iterations.csv"));
        assert_eq!(rows.len(), 8, "{mode}, seed 2");
        let s = std::fs::read_to_string(agg.join(mode).join("sweep.md")).unwrap();
        assert!(s.contains("lock-leg L2 at 5"), "{mode}: the adaptation table");
    }
    let png = std::fs::read(agg.join("modes_efficiency.png")).unwrap();
    assert!(png.starts_with(b"\x89PNG"));
    // Every mode's finished lives are kept (a baseline's summary, whose world-model error is
    // NaN, was not read back, so its lives were taken for unfinished ones).
    let lives = ["mdb/seed-1", "hill-climb/seed-1", "hill-climb/seed-2"].map(|l| agg.join(l).join("iterations.csv"));
    let mtime = |p: &Path| std::fs::metadata(p).unwrap().modified().unwrap();
    let before = lives.clone().map(|l| mtime(&l));
    assert_ok(&sweep());
    assert_eq!(lives.map(|l| mtime(&l)), before, "a finished life is kept");
    for mode in ["mdb", "hill-climb"] {
        let s = std::fs::read_to_string(agg.join(mode).join("sweep.md")).unwrap();
        assert!(!s.contains("Lives that failed"), "{mode}: every life counted as finished, none run again:\n{s}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// `diagnose` replays the life from its pair log and checks every replayed strategy against the
/// one the robot applied: a log whose third pair was changed (a well-formed record of this
/// experiment, so no header or checksum catches it) is refused, naming the iteration.
#[test]
fn diagnose_refuses_a_pair_log_that_is_not_the_life() {
    let dir = scratch("diagnose-tampered");
    assert_ok(&up(&dir, &["--iterations", "6", "--seed", "2", "--in-process"]));
    let diagnose = || {
        Command::new(bin("orchestrator"))
            .arg("diagnose")
            .arg(&dir)
            .args(["--every", "3"])
            .output()
            .expect("orchestrator diagnose runs")
    };
    assert_ok(&diagnose());
    let cfg = mdb_node::files::load_config(&dir.join("config.toml")).unwrap();
    let files = mdb_node::checkpoint::RunFiles::new(&dir, &cfg);
    let pairs = files.read_pairs().unwrap();
    assert_eq!(pairs.len(), 6);
    files.truncate_pairs(2).unwrap();
    for p in &pairs[2..] {
        let mut p = p.clone();
        if p.iteration == 3 {
            p.genes[0] = (p.genes[0] + 0.5) % std::f32::consts::TAU;
        }
        files.append_pair(&p).unwrap();
    }
    let out = diagnose();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("the replay is not the life: strategy 3"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A sweep over an experiment no life can run (a value out of range only with the file's other
/// values) is refused before any life starts, with the error `up` would give; nothing is made.
/// (It used to run every life to a failure and end with "nothing to draw".)
#[test]
fn a_sweep_of_an_invalid_experiment_is_refused_at_once_naming_the_field() {
    let dir = scratch("sweep-invalid");
    std::fs::create_dir_all(&dir).unwrap();
    let cfg = dir.join("big.toml");
    std::fs::write(&cfg, "[world_model]\nhidden = [8, 8]\nbootstrap = 5\n").unwrap();
    let agg = dir.join("agg");
    let out = Command::new(bin("orchestrator"))
        .args(["sweep", "--seeds", "1..3", "--in-process", "--config"])
        .arg(&cfg)
        .arg("--dir")
        .arg(&agg)
        .output()
        .expect("orchestrator sweep runs");
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("big.toml") && err.contains("world_model.bootstrap") && err.contains("145 weights"), "{err}");
    assert!(!agg.exists(), "no sweep directory, no life started");
    let _ = std::fs::remove_dir_all(&dir);
}

/// `sweep --config A --config B`: a grid, the sweep of each file in DIR/NAME and `grid.md`
/// with one row per change, measured against the changed robot's best (CMA-ES, cached), with
/// the healing; files of the same name, and a grid on Slurm, are refused before any life.
#[test]
fn a_sweep_of_several_files_is_a_grid_with_one_row_per_change() {
    let dir = scratch("sweep-grid");
    std::fs::create_dir_all(dir.join("other")).unwrap();
    let lock = dir.join("lock.toml");
    std::fs::write(&lock, "[[events]]\nat = 12\nuntil = 22\nkind = \"lock-leg\"\nleg = \"R2\"\n").unwrap();
    let slip = dir.join("slip.toml");
    std::fs::write(&slip, "[[events]]\nat = 12\nuntil = 22\nkind = \"friction\"\nvalue = 0.5\n").unwrap();
    let agg = dir.join("agg");
    let grid = |files: &[&Path], extra: &[&str]| {
        let mut c = Command::new(bin("orchestrator"));
        c.args(["sweep", "--seeds", "2", "--iterations", "30", "--in-process", "--optimum-episodes", "60", "--dir"]);
        c.arg(&agg).args(extra);
        for f in files {
            c.arg("--config").arg(f);
        }
        c.output().expect("orchestrator sweep runs")
    };
    let same = dir.join("other").join("lock.toml");
    std::fs::copy(&lock, &same).unwrap();
    let out = grid(&[&lock, &same], &[]);
    assert!(!out.status.success() && String::from_utf8_lossy(&out.stderr).contains("its own name"));
    let out = grid(&[&lock, &slip], &["--slurm", "2"]);
    assert!(!out.status.success() && String::from_utf8_lossy(&out.stderr).contains("--slurm takes one --config"));
    assert!(!agg.exists(), "refused before any life");
    let out = grid(&[&lock, &slip], &[]);
    assert_ok(&out);
    let md = std::fs::read_to_string(agg.join("grid.md")).unwrap();
    assert!(md.contains("| lock | lock-leg R2 at 12 |") && md.contains("| slip | friction 0.5 at 12 |"), "{md}");
    assert!(md.contains("CMA-ES over 60 simulated episodes"), "{md}");
    let rows: serde_json::Value = serde_json::from_slice(&std::fs::read(agg.join("grid.json")).unwrap()).unwrap();
    let rows = rows.as_array().unwrap();
    assert_eq!(rows.len(), 2);
    for row in rows {
        let t = &row[3];
        assert_eq!((t["lives"].as_u64(), t["healings"].as_u64()), (Some(1), Some(1)), "{row}");
        let best = t["optimum"].as_f64().unwrap();
        assert!(best > 0.5 && best <= 1.0, "the changed robot walks, at best {best}");
    }
    for name in ["lock", "slip"] {
        let optima: serde_json::Value =
            serde_json::from_slice(&std::fs::read(agg.join(name).join("optima.json")).unwrap()).unwrap();
        assert!(optima["episodes"] == 60 && optima["optima"][0]["episodes"].as_u64().unwrap() >= 60, "{optima}");
        let sweep_md = std::fs::read_to_string(agg.join(name).join("sweep.md")).unwrap();
        assert!(sweep_md.contains("| healed after |"), "{sweep_md}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// A life that fails is named in sweep.md with its error, and the others are aggregated; when
/// every life fails, the sweep fails with one of their errors. (A failed life used to be listed
/// by seed only, and a sweep of failed lives ended in "nothing to draw".)
#[test]
fn a_sweep_names_each_failed_life_and_why() {
    let dir = scratch("sweep-failed");
    let sweep = |agg: &Path| {
        Command::new(bin("orchestrator"))
            .args(["sweep", "--seeds", "1..2", "--iterations", "3", "--in-process", "--dir"])
            .arg(agg)
            .output()
            .expect("orchestrator sweep runs")
    };
    // A file where seed 2's run directory should be: that life cannot start.
    let some = dir.join("some");
    std::fs::create_dir_all(&some).unwrap();
    std::fs::write(some.join("seed-2"), "not a directory").unwrap();
    assert_ok(&sweep(&some));
    let md = std::fs::read_to_string(some.join("sweep.md")).unwrap();
    assert!(md.contains("- seed 2: cannot create the run directory") && md.contains("Not a directory"), "{md}");
    assert!(md.contains("| 1 | never |"), "seed 1 is aggregated:\n{md}");
    let all = dir.join("all");
    std::fs::create_dir_all(&all).unwrap();
    for s in [1, 2] {
        std::fs::write(all.join(format!("seed-{s}")), "not a directory").unwrap();
    }
    let out = sweep(&all);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("every life failed") && err.contains("cannot create the run directory"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// `sweep --diagnose K --peer-python`: every life of the mechanism is replayed by `diagnose`
/// (which checks each replayed strategy against the applied one, so a replay of another seed
/// is refused), the medians are drawn and tabled; every final gait is walked in the peer.
/// The peer here is a stand-in (`/bin/sh` and a script that checks it is asked for a batch at
/// 480 Hz and answers fixed episodes) so the verdicts are known: one gait at 90 % of the
/// tripod and 5 cm off the line walks, one at 50 % does not.
#[test]
fn a_sweep_diagnoses_its_lives_and_walks_their_final_gaits_in_the_peer() {
    let dir = scratch("sweep-diagnose");
    std::fs::create_dir_all(&dir).unwrap();
    let peer = dir.join("peer.sh");
    let answer = r#"[{"final_x": 1.0, "final_y": 0.0, "max_tilt_deg": 1.0},
{"final_x": 0.9, "final_y": 0.05, "max_tilt_deg": 2.0},
{"final_x": 0.5, "final_y": 0.01, "max_tilt_deg": 9.0}]"#;
    let script = format!(
        "case \"$*\" in *--batch*--hz\\ 480*) test -s \"$2\" && echo '{answer}';; *) echo \"bad args: $*\" >&2; exit 2;; esac\n"
    );
    std::fs::write(&peer, script).unwrap();
    let file = shipped("archive/walk-optimism.toml");
    let agg = dir.join("agg");
    let out = Command::new(bin("orchestrator"))
        .args(["sweep", "--seeds", "1..2", "--iterations", "30", "--diagnose", "10", "--in-process"])
        .args(["--peer-python", "/bin/sh", "--peer-script"])
        .arg(&peer)
        .arg("--config")
        .arg(&file)
        .arg("--dir")
        .arg(&agg)
        .output()
        .expect("orchestrator sweep runs");
    assert_ok(&out);
    for seed in [1, 2] {
        let life = agg.join(format!("seed-{seed}"));
        let (h, rows) = csv(&life.join("diagnose/diagnose.csv"));
        assert_eq!(column(&h, &rows, "iteration"), ["10", "20", "30"], "seed {seed}");
        let (ih, irows) = csv(&life.join("iterations.csv"));
        let eff: Vec<f64> = column(&ih, &irows, "efficiency").iter().map(|v| v.parse().unwrap()).collect();
        for (r, at) in column(&h, &rows, "best_efficiency_so_far").iter().zip([10, 20, 30]) {
            let best = eff[..at].iter().copied().fold(f64::NEG_INFINITY, f64::max);
            assert!((r.parse::<f64>().unwrap() - best).abs() < 1e-3, "seed {seed}, iteration {at}");
        }
        for c in column(&h, &rows, "probe_rank_correlation").iter().chain(&column(&h, &rows, "local_rank_correlation"))
        {
            assert!((-1.0..=1.0).contains(&c.parse::<f64>().unwrap()), "seed {seed}: {c}");
        }
        // The neighbours are scored by real episodes in the life's world (diagnose checks that
        // the applied gait scores as it did in the life): their best is at most 1 better.
        for g in column(&h, &rows, "local_efficiency_gain") {
            assert!((-1.0..=1.0).contains(&g.parse::<f64>().unwrap()), "seed {seed}: {g}");
        }
        for (d, rim) in column(&h, &rows, "tripod_distance").iter().zip(column(&h, &rows, "tripod_predicted_rim")) {
            assert!(
                (0.0..=std::f64::consts::PI + 1e-3).contains(&d.parse::<f64>().unwrap()),
                "seed {seed}: tripod {d} rad away"
            );
            assert!(rim.parse::<f64>().unwrap() >= 0.0, "seed {seed}: a rim is a rise, {rim}");
        }
    }
    let md = std::fs::read_to_string(agg.join("sweep.md")).unwrap();
    assert!(md.contains("Where the lives stall") && md.contains("| 30 |") && md.contains("best neighbour"), "{md}");
    assert!(md.contains("0.900 m (90 %), +0.050 m |") && md.contains("0.500 m (50 %), +0.010 m ✗"), "{md}");
    assert!(md.contains("MuJoCo peer (≥ 80 % of its tripod's distance, < 0.15 m lateral) | 1 of 2"), "{md}");
    assert!(std::fs::read(agg.join("diagnose.png")).unwrap().starts_with(b"\x89PNG"));
    // A replay of another experiment (config.toml edited to another seed) is refused, and says
    // so: the pair log belongs to the experiment that wrote it.
    let life = agg.join("seed-1");
    let cfg = std::fs::read_to_string(life.join("config.toml")).unwrap().replace("seed = 1\n", "seed = 5\n");
    std::fs::write(life.join("config.toml"), cfg).unwrap();
    let out = Command::new(bin("orchestrator")).arg("diagnose").arg(&life).output().unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("pairs.log") && err.contains("belongs to another experiment"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// `experiments/walk-2002.toml`, the paper's mechanism, lives the life `orchestrator up` lived
/// with no file before the default moved beyond the paper (seed 1, 15 iterations,
/// recorded in `tests/golden/`), byte for byte: the paper's mechanism does not drift when the
/// default moves. The network kernels give the same bits on every x86-64 (nn.rs); a machine whose
/// libm differs in the physics' sin/cos would fail here, and that is worth knowing too.
#[test]
fn the_papers_mechanism_file_lives_the_former_default_life() {
    let a = scratch("paper-file");
    let file = shipped("walk-2002.toml");
    assert_ok(&up(&a, &["--iterations", "15", "--config", file.to_str().unwrap(), "--in-process"]));
    let golden = Path::new(env!("CARGO_MANIFEST_DIR")).join("golden/walk-2002-seed1-15-iterations.csv");
    assert!(
        std::fs::read(a.join("iterations.csv")).unwrap() == std::fs::read(golden).unwrap(),
        "iterations.csv differs from the paper's recorded life"
    );
    let _ = std::fs::remove_dir_all(&a);
}

/// `orchestrator up` with no file lives `experiments/walk.toml`'s life, byte for byte, and so
/// does a file that holds only `seed = 1`: a file is read over the default. A file with one
/// change differs from the default's `config.toml` in exactly that value, and `up` says so.
#[test]
fn the_default_file_and_a_file_of_one_seed_live_the_default_life() {
    let (a, b, c, d) =
        (scratch("default-file"), scratch("default-none"), scratch("default-seed"), scratch("one-change"));
    let file = shipped("walk.toml");
    std::fs::create_dir_all(&c).unwrap();
    let (seed_only, one_change) = (c.join("seed.toml"), c.join("one.toml"));
    std::fs::write(&seed_only, "seed = 1\n").unwrap();
    std::fs::write(&one_change, "[strategy]\npopulation = 60\n").unwrap();
    assert_ok(&up(&a, &["--iterations", "15", "--config", file.to_str().unwrap(), "--in-process"]));
    assert_ok(&up(&b, &["--iterations", "15", "--in-process"]));
    let seeded = up(&c.join("run"), &["--iterations", "15", "--config", seed_only.to_str().unwrap(), "--in-process"]);
    assert_ok(&seeded);
    assert!(String::from_utf8_lossy(&seeded.stdout).contains("experiment: default walk\n"), "up says what it runs");
    for f in ["iterations.csv", "trajectory.csv", "config.toml"] {
        let bytes = |dir: &Path| std::fs::read(dir.join(f)).unwrap();
        assert!(bytes(&a) == bytes(&b), "{f} differs between walk.toml and no file");
        assert!(bytes(&c.join("run")) == bytes(&b), "{f} differs between a file of `seed = 1` and no file");
    }
    let cfg = std::fs::read_to_string(b.join("config.toml")).unwrap();
    assert!(cfg.contains("explore_every = 5") && cfg.contains("steps_per_second = 60"), "{cfg}");
    // Every column a real run writes is in the column reference.
    let columns = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/columns.md")).unwrap();
    for file in ["iterations.csv", "trajectory.csv", "timings.csv", "processes.csv"] {
        let text = std::fs::read_to_string(b.join(file)).unwrap();
        for c in text.lines().next().unwrap().split(',') {
            assert!(columns.contains(&format!("| `{c}` |")), "{file}: column `{c}` is not in docs/columns.md");
        }
    }
    let changed = up(&d, &["--iterations", "2", "--config", one_change.to_str().unwrap(), "--in-process"]);
    assert_ok(&changed);
    let said = String::from_utf8_lossy(&changed.stdout);
    assert!(said.contains("experiment: default walk + 1 change: strategy.population = 60"), "{said}");
    let lines = |dir: &Path| -> Vec<String> {
        std::fs::read_to_string(dir.join("config.toml")).unwrap().lines().map(String::from).collect()
    };
    let (default, mine) = (lines(&b), lines(&d));
    assert_eq!(default.len(), mine.len(), "the same keys");
    let differ: Vec<(&String, &String)> = default.iter().zip(&mine).filter(|(x, y)| x != y).collect();
    assert_eq!(differ.len(), 2, "iterations (the command line's) and the one change: {differ:?}");
    assert!(differ.iter().any(|(x, y)| x.as_str() == "iterations = 15" && y.as_str() == "iterations = 2"));
    let in_strategy = |l: &Vec<String>, i: usize| l[..i].iter().rev().find(|h| h.starts_with('[')).cloned();
    let at = mine.iter().position(|l| l == "population = 60").expect("the change is in config.toml");
    assert_eq!((default[at].as_str(), in_strategy(&mine, at).as_deref()), ("population = 120", Some("[strategy]")));
    for dir in [a, b, c, d] {
        let _ = std::fs::remove_dir_all(&dir);
    }
}

/// The concurrent lives of these tests, one at a time: each one's evolvers run free on every
/// core they get, so two of them at once leave each a fraction of what the first test
/// measures (generations per episode).
static FREE_RUNNING: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// A concurrent experiment file: every evolver runs free, episodes paced to
/// 13 s / 50 = 0.26 s.
fn concurrent_config(name: &str) -> PathBuf {
    let cfg = std::env::temp_dir().join(format!("mdb-concurrent-{name}-{}.toml", std::process::id()));
    // Over the paper's mechanism: the cycle's mechanics, with the cheaper evolvers of the
    // paper (experiments/walk-concurrent.toml is the same cycle over the default).
    std::fs::write(&cfg, "base = \"paper\"\ntask = \"walk\"\ncycle = \"concurrent\"\nrealtime = 50.0\n").unwrap();
    cfg
}

fn numbers(h: &[String], rows: &[Vec<String>], name: &str) -> Vec<f64> {
    column(h, rows, name).iter().map(|v| v.parse().unwrap()).collect()
}

/// The concurrent cycle over ipc: the model versions advance several times within
/// single episodes, the evolvers' CPU overlaps the environment's, no pair is lost, and the
/// world evolver's short-term memory holds the last pairs in order.
#[test]
fn a_concurrent_life_over_ipc_evolves_while_the_robot_walks() {
    let _alone = FREE_RUNNING.lock().unwrap_or_else(|e| e.into_inner());
    let dir = scratch("concurrent");
    let cfg = concurrent_config("life");
    assert_ok(&up(&dir, &["--iterations", "40", "--seed", "3", "--config", cfg.to_str().unwrap()]));
    let (h, rows) = csv(&dir.join("iterations.csv"));
    assert_eq!(column(&h, &rows, "iteration"), one_to(40), "no gap");
    // The lock-step cycle evolves 10 world-model generations per episode; free, many more.
    let world = numbers(&h, &rows, "world_generations");
    let strategy = numbers(&h, &rows, "strategy_generations");
    let several = world.iter().skip(2).filter(|g| **g > 20.0).count();
    assert!(several >= 30, "world-model versions advance several times within episodes: {world:?}");
    assert!(strategy.iter().skip(1).filter(|g| **g > 20.0).count() >= 30, "{strategy:?}");
    let versions = numbers(&h, &rows, "strategy_world_model_generation");
    assert!(versions.windows(2).skip(2).all(|w| w[1] >= w[0]), "strategies use ever newer models: {versions:?}");
    assert!(versions.last() > versions.get(2), "{versions:?}");
    // No pair lost: the pair log and the rows agree, in order.
    let pairs = mdb_node::checkpoint::read_pairs(&mdb_node::checkpoint::pairs_log(&dir), experiment(&dir)).unwrap();
    assert_eq!(pairs.iter().map(|p| p.iteration).collect::<Vec<_>>(), (1..=40).collect::<Vec<_>>());
    for (p, g) in pairs.iter().zip(numbers(&h, &rows, "phase_L1")) {
        assert!((f64::from(p.genes[0]) - g).abs() < 1e-5, "rows and the pair log agree");
    }
    // The short-term memory holds the last 40 pairs in order.
    let state: mdb_core::model::ModelEvolverState = mdb_node::checkpoint::load(
        &mdb_node::checkpoint::path(&dir, Role::WorldEvolver),
        "model-evolver",
        experiment(&dir),
    )
    .unwrap()
    .expect("the world evolver's checkpoint");
    assert_eq!(state.stm.iter().map(|p| p.iteration).collect::<Vec<_>>(), (1..=40).collect::<Vec<_>>());
    // The evolvers work while the environment does: samples where both used CPU.
    let (ph, prow) = csv(&dir.join("processes.csv"));
    let mut by_time: std::collections::BTreeMap<&str, Vec<(&str, f64)>> = Default::default();
    for r in &prow {
        let cpu: f64 = r[ph.iter().position(|c| c == "cpu_percent").unwrap()].parse().unwrap();
        by_time.entry(r[0].as_str()).or_default().push((r[1].as_str(), cpu));
    }
    let overlapping = by_time
        .values()
        .filter(|v| {
            let busy = |role: &str| v.iter().any(|(r, c)| *r == role && *c > 1.0);
            busy("environment") && busy("world-evolver") && busy("strategy-evolver")
        })
        .count();
    assert!(overlapping >= 3, "environment and evolvers busy at the same time in {overlapping} samples: {by_time:?}");
    let _ = std::fs::remove_file(&cfg);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The concurrent cycle over the default mechanism, thinking once per new input and walking
/// only strategies evolved on the last episode (`think_steps`, `fresh_seconds`, as
/// experiments/walk-concurrent.toml): each pair gives the world model one step of 10
/// generations, and the strategy of episode k was evolved on the model that learnt pair k - 1
/// (without the wait it is the one before: a strategy chosen before the last outcome came).
#[test]
fn a_concurrent_life_that_thinks_once_per_input_walks_strategies_of_the_last_episode() {
    let _alone = FREE_RUNNING.lock().unwrap_or_else(|e| e.into_inner());
    let dir = scratch("concurrent-think");
    let cfg = std::env::temp_dir().join(format!("mdb-concurrent-think-{}.toml", std::process::id()));
    // A wait longer than any load on the machine, so that every episode waits for its strategy.
    let text = "cycle = \"concurrent\"\nrealtime = 50.0\nthink_steps = 1\nfresh_seconds = 20.0\n";
    std::fs::write(&cfg, text).unwrap();
    assert_ok(&up(&dir, &["--iterations", "30", "--seed", "5", "--config", cfg.to_str().unwrap()]));
    let (h, rows) = csv(&dir.join("iterations.csv"));
    assert_eq!(column(&h, &rows, "iteration"), one_to(30), "no gap");
    let world = numbers(&h, &rows, "world_generations");
    assert!(world.iter().skip(1).all(|g| *g == 10.0), "one step of 10 generations per pair: {world:?}");
    let known = numbers(&h, &rows, "strategy_world_model_generation");
    let expected: Vec<f64> = (0..30).map(|k| 10.0 * f64::from(k)).collect();
    assert_eq!(known, expected, "episode k walks a strategy evolved on the model of pair k - 1");
    let stale = numbers(&h, &rows, "stale");
    assert!(stale.iter().all(|s| *s == 0.0), "{stale:?}");
    let _ = std::fs::remove_file(&cfg);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A concurrent life with one SIGKILL of each evolver completes with no gap: the
/// robot goes on with its last strategy while the strategy evolver is away.
#[test]
fn a_concurrent_life_survives_a_sigkill_of_each_evolver() {
    let _alone = FREE_RUNNING.lock().unwrap_or_else(|e| e.into_inner());
    let dir = scratch("concurrent-kill");
    let cfg = concurrent_config("kill");
    let mut child = spawn_up(&dir, &["--iterations", "40", "--seed", "4", "--config", cfg.to_str().unwrap()]);
    let mut killed = Vec::new();
    for (i, role) in ["world-evolver", "strategy-evolver", "internal-evolver"].iter().enumerate() {
        killed.push((role.to_string(), kill_after(&dir, 6 + 10 * i, role)));
    }
    assert!(child.wait().unwrap().success(), "the disturbed concurrent run completes");
    let (h, rows) = csv(&dir.join("iterations.csv"));
    assert_eq!(column(&h, &rows, "iteration"), one_to(40), "no gap");
    let ev = events(&dir);
    for (role, pid) in &killed {
        assert!(ev.iter().any(|e| e["event"] == "exit" && e["pid"] == *pid), "exit of {role} logged");
        assert!(ev.iter().any(|e| e["event"] == "rejoined" && e["role"] == role.as_str()), "{role} rejoined");
    }
    let _ = std::fs::remove_file(&cfg);
    std::fs::remove_dir_all(&dir).unwrap();
}
