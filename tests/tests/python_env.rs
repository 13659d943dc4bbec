//! A foreign environment: the MuJoCo hexapod in Python (`python/mdb_env`), started and
//! supervised by the orchestrator as the environment role over the same iceoryx2 shared memory.
//!
//! The lives need a Python with `python/requirements.txt` (iceoryx2 0.10, MuJoCo), named by
//! `MDB_ENV_PYTHON`; they are ignored without one, and CI makes one and runs them:
//! `MDB_ENV_PYTHON=.venv-env/bin/python cargo test --release --test python_env -- --ignored`.

use mdb_tests::*;
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

fn python() -> String {
    std::env::var("MDB_ENV_PYTHON")
        .expect("MDB_ENV_PYTHON must name a Python with python/requirements.txt installed (pip install -r python/requirements.txt)")
}

/// An experiment over the default walk whose environment is the MuJoCo one, at `hz`.
fn mujoco_config(name: &str, py: &str, extra: &str) -> PathBuf {
    let p = std::env::temp_dir().join(format!("mdb-mujoco-{name}-{}.toml", std::process::id()));
    let text = format!("[environment]\ncommand = [{py:?}, \"-m\", \"mdb_env.mujoco\", \"--hz\", \"480\"]\n{extra}");
    std::fs::write(&p, text).unwrap();
    p
}

/// The orchestrator with `args`, and `python/` on the Python path of its children (the
/// package is not installed, only its requirements).
fn orchestrator(args: &[&str]) -> Command {
    let mut c = Command::new(bin("orchestrator"));
    c.args(args).env("PYTHONPATH", Path::new(env!("CARGO_MANIFEST_DIR")).join("../python"));
    c
}

/// `orchestrator up --run-dir RUN_DIR ARGS`.
fn up_in(run_dir: &Path, args: &[&str]) -> Command {
    let mut c = orchestrator(&["up"]);
    c.arg("--run-dir").arg(run_dir).args(args);
    c
}

fn life(run_dir: &Path, args: &[&str]) -> Output {
    up_in(run_dir, args).output().expect("orchestrator runs")
}

fn spawn(run_dir: &Path, args: &[&str]) -> Child {
    up_in(run_dir, args).stdout(Stdio::null()).stderr(Stdio::null()).spawn().expect("orchestrator starts")
}

fn rows(run: &Path) -> usize {
    std::fs::read_to_string(run.join("iterations.csv")).map_or(0, |t| t.lines().count().saturating_sub(1))
}

/// A lock-step MuJoCo life is a function of its seed: the same seed gives the same
/// iterations.csv and pair log, byte for byte; another seed another life. The environment's CPU
/// is profiled like any role's.
#[test]
#[ignore = "needs MDB_ENV_PYTHON, a Python with python/requirements.txt"]
fn a_mujoco_life_is_a_function_of_its_seed() {
    let py = python();
    let cfg = mujoco_config("seed", &py, "");
    let c = cfg.to_str().unwrap();
    let (a, b, other) = (scratch("mujoco-a"), scratch("mujoco-b"), scratch("mujoco-other"));
    assert_ok(&life(&a, &["--config", c, "--iterations", "25", "--seed", "5"]));
    assert_ok(&life(&b, &["--config", c, "--iterations", "25", "--seed", "5"]));
    assert_ok(&life(&other, &["--config", c, "--iterations", "25", "--seed", "6"]));
    let (h, r) = csv(&a.join("iterations.csv"));
    assert_eq!(column(&h, &r, "iteration"), one_to(25), "no gap");
    for f in ["iterations.csv", "pairs.log"] {
        assert_eq!(
            std::fs::read(a.join(f)).unwrap(),
            std::fs::read(b.join(f)).unwrap(),
            "{f}: the same seed, the same life"
        );
    }
    assert_ne!(std::fs::read(a.join("iterations.csv")).unwrap(), std::fs::read(other.join("iterations.csv")).unwrap());
    let efficiency: Vec<f64> = column(&h, &r, "efficiency").iter().map(|v| v.parse().unwrap()).collect();
    assert!(
        efficiency.iter().all(|e| (0.0..=1.0).contains(e)) && efficiency.iter().any(|e| *e > 0.0),
        "{efficiency:?}"
    );
    let (ph, pr) = csv(&a.join("processes.csv"));
    let env_cpu: f64 = pr
        .iter()
        .filter(|row| column(&ph, std::slice::from_ref(row), "role")[0] == "environment")
        .map(|row| column(&ph, std::slice::from_ref(row), "cpu_seconds")[0].parse::<f64>().unwrap())
        .sum();
    assert!(env_cpu > 0.5, "the Python environment's CPU is in processes.csv: {env_cpu} s");
    let log = std::fs::read_to_string(a.join("logs/environment.log")).unwrap();
    assert!(!log.contains("Traceback"), "{log}");
    // The figures are drawn, but rapier cannot film a MuJoCo episode, and says so.
    let md = std::fs::read_to_string(a.join("report.md")).unwrap();
    assert!(md.contains("The robot is not filmed") && md.contains("lived by its own environment"), "{md}");
    assert!(a.join("figures/fig5_efficiency.svg").is_file());
    let out = Command::new(bin("orchestrator"))
        .args(["replay", "--iteration", "3", "--animate"])
        .arg(a.join("third.svg"))
        .arg(&a)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("[environment] command"), "{err}");
    for d in [a, b, other] {
        let _ = std::fs::remove_dir_all(d);
    }
    let _ = std::fs::remove_file(cfg);
}

/// The Python environment killed with SIGKILL, then stopped past the watchdog, with a foreign
/// process publishing garbage on every topic all the while: it is restarted twice (once declared
/// hung), drops and counts the garbage, and the life is the undisturbed one, with no gap.
#[test]
#[ignore = "needs MDB_ENV_PYTHON, a Python with python/requirements.txt"]
fn kills_stops_and_garbage_leave_a_mujoco_life_unchanged() {
    let py = python();
    let cfg = mujoco_config("faults", &py, "[timeouts]\nwatchdog_seconds = 3.0\n");
    let args = ["--config", cfg.to_str().unwrap(), "--iterations", "60", "--seed", "7"];
    let (calm, hurt) = (scratch("mujoco-calm"), scratch("mujoco-hurt"));
    assert_ok(&life(&calm, &args));
    let mut child = spawn(&hurt, &args);
    let mut prefix = String::new();
    wait_for("the run's prefix and its four roles", || {
        prefix = std::fs::read_to_string(hurt.join("run.json"))
            .ok()
            .and_then(|t| serde_json::from_str::<Value>(&t).ok())
            .and_then(|v| v["prefix"].as_str().map(String::from))
            .unwrap_or_default();
        !prefix.is_empty() && role_pids(&hurt).len() == 4
    });
    let mut garbage = Command::new(bin("garbage-publisher"))
        .args(["--prefix", &prefix, "--interval-ms", "20"])
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    let killed = kill_after(&hurt, 10, "environment");
    let at = rows(&hurt) + 10;
    wait_for("the life to go on after the kill", || rows(&hurt) > at);
    let stopped = pid_of(&hurt, "environment").expect("the environment's pid");
    // SAFETY: stopping a child of the run under test.
    unsafe { libc::kill(stopped as i32, libc::SIGSTOP) };
    let t0 = Instant::now();
    while pid_of(&hurt, "environment") == Some(stopped) && t0.elapsed() < Duration::from_secs(15) {
        std::thread::sleep(Duration::from_millis(20));
    }
    if pid_of(&hurt, "environment") == Some(stopped) {
        // SAFETY: the same child, still the role's process: let it go on (the test fails below).
        unsafe { libc::kill(stopped as i32, libc::SIGCONT) };
    }
    assert!(child.wait().unwrap().success(), "the disturbed life completes");
    // SAFETY: ending our own child, which publishes until it is stopped.
    unsafe { libc::kill(garbage.id() as i32, libc::SIGTERM) };
    let _ = garbage.wait();
    let (h, r) = csv(&hurt.join("iterations.csv"));
    assert_eq!(column(&h, &r, "iteration"), one_to(60), "no gap, no duplicate");
    let ev = events(&hurt);
    assert!(ev.iter().any(|e| e["event"] == "exit" && e["pid"] == killed), "the kill is logged: {ev:?}");
    assert!(ev.iter().any(|e| e["event"] == "hung" && e["pid"] == stopped), "the stop is declared a hang: {ev:?}");
    let restarts = ev.iter().filter(|e| e["event"] == "restart" && e["role"] == "environment").count();
    assert!(restarts >= 2, "restarted after the kill and the hang: {restarts}");
    for f in ["iterations.csv", "pairs.log"] {
        assert_eq!(
            std::fs::read(calm.join(f)).unwrap(),
            std::fs::read(hurt.join(f)).unwrap(),
            "{f}: a kill, a hang and the garbage change nothing in the robot's life"
        );
    }
    let dropped = json(&hurt.join("summary.json"))["invalid_messages"].clone();
    assert!(dropped["environment"].as_u64().unwrap_or(0) > 0, "the Python environment dropped and counted: {dropped}");
    let _ = std::fs::remove_dir_all(&calm);
    let _ = std::fs::remove_dir_all(&hurt);
    let _ = std::fs::remove_file(cfg);
}

/// `bench` over a MuJoCo experiment: its lives run as processes only, said in the table, and
/// `--echo-python` times the round trip to a Python process beside the Rust one.
#[test]
#[ignore = "needs MDB_ENV_PYTHON, a Python with python/requirements.txt"]
fn bench_times_a_mujoco_life_and_the_round_trip_to_python() {
    let py = python();
    let cfg = mujoco_config("bench", &py, "");
    let dir = scratch("mujoco-bench");
    let out =
        orchestrator(&["bench", "--repeats", "1", "--iterations", "3", "--messages", "200", "--echo-python", &py])
            .arg("--dir")
            .arg(&dir)
            .arg("--config")
            .arg(&cfg)
            .output()
            .unwrap();
    assert_ok(&out);
    let table = String::from_utf8_lossy(&out.stdout);
    assert!(table.contains("a foreign [environment] runs only as a process"), "{table}");
    assert!(table.contains("round trip to a Python process"), "{table}");
    assert!(!dir.join("local-0").exists(), "no in-process life of a foreign environment");
    let report = json(&dir.join("bench.json"));
    let (rust, python) =
        (report["round_trip_us_median"].as_f64().unwrap(), report["python_round_trip_us_median"].as_f64().unwrap());
    assert!(rust > 0.0 && python > 0.0, "{report}");
    assert!(report["ratio_local_over_ipc"].is_null(), "{report}");
    let (h, r) = csv(&dir.join("ipc-0/iterations.csv"));
    assert_eq!(column(&h, &r, "iteration"), one_to(3));
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_file(cfg);
}

/// A sweep of MuJoCo lives walks their final gaits in rapier, beside rapier's tripod: the
/// reverse of the MuJoCo peer's check, in `sweep.md` and `lives.csv`.
#[test]
#[ignore = "needs MDB_ENV_PYTHON, a Python with python/requirements.txt"]
fn a_sweep_of_mujoco_lives_walks_their_final_gaits_in_rapier() {
    let py = python();
    let cfg = mujoco_config("sweep", &py, "");
    let dir = scratch("mujoco-sweep");
    let out = orchestrator(&["sweep", "--seeds", "3..4", "--iterations", "4", "--jobs", "1"])
        .arg("--config")
        .arg(&cfg)
        .arg("--dir")
        .arg(&dir)
        .output()
        .unwrap();
    assert_ok(&out);
    let md = std::fs::read_to_string(dir.join("sweep.md")).unwrap();
    assert!(md.contains("| final gaits that walk in rapier (≥ 80 % of its tripod's distance"), "{md}");
    let (h, r) = csv(&dir.join("lives.csv"));
    let shares: Vec<f64> = column(&h, &r, "rapier_share_of_tripod").iter().map(|v| v.parse().unwrap()).collect();
    assert_eq!(shares.len(), 2);
    assert!(shares.iter().all(|s| s.is_finite() && *s < 1.5), "{shares:?}");
    assert!(column(&h, &r, "peer_share_of_tripod").iter().all(|v| v.is_empty()), "no MuJoCo peer was asked for");
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_file(cfg);
}

/// A foreign environment is a program of its own: `--in-process` refuses it, saying why, before
/// anything is made of the run directory; an empty command is refused naming the key.
#[test]
fn in_process_refuses_a_foreign_environment_and_an_empty_command_is_named() {
    let cfg = mujoco_config("in-process", "python3", "");
    let dir = scratch("mujoco-in-process");
    let out = life(&dir, &["--config", cfg.to_str().unwrap(), "--in-process", "--iterations", "3"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("--in-process") && err.contains("[environment] command"), "{err}");
    assert!(!dir.join("iterations.csv").exists(), "nothing was run");
    std::fs::write(&cfg, "[environment]\ncommand = []\n").unwrap();
    let out = life(&dir, &["--config", cfg.to_str().unwrap(), "--iterations", "3"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("environment.command"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_file(cfg);
}
