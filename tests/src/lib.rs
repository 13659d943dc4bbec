//! Workspace-level tests live in `tests/tests/`; this library holds what they and several
//! crates' own tests share: the binaries of this build, scratch run directories, `up` as a
//! user runs it, and readers of what a run wrote.

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

/// A role binary of this build (cargo builds them all before the tests run).
pub fn bin(name: &str) -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    let dir = exe.parent().and_then(Path::parent).expect("target/<profile>/deps/..");
    let p = dir.join(name);
    assert!(
        p.is_file(),
        "{} is missing: run the tests with `cargo test --workspace`, which builds every binary",
        p.display()
    );
    p
}

/// A shipped experiment file, `experiments/<name>` at the top of the repository.
pub fn shipped(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../experiments").join(name)
}

/// "1", "2", …, "n": the `iteration` column of a life of n iterations with no gap.
pub fn one_to(n: u64) -> Vec<String> {
    (1..=n).map(|i| i.to_string()).collect()
}

pub fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("mdb-system-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

pub fn up(run_dir: &Path, extra: &[&str]) -> Output {
    Command::new(bin("orchestrator"))
        .arg("up")
        .arg("--run-dir")
        .arg(run_dir)
        .args(extra)
        .output()
        .expect("orchestrator runs")
}

/// `orchestrator up ARGS --run-dir DIR` in the background, quiet.
pub fn spawn_up(run_dir: &Path, args: &[&str]) -> std::process::Child {
    Command::new(bin("orchestrator"))
        .arg("up")
        .args(args)
        .arg("--run-dir")
        .arg(run_dir)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .expect("orchestrator starts")
}

/// A config file in `dir` whose walk episodes last `seconds` (a slow peer for the others).
pub fn slow_config(dir: &Path, seconds: f32) -> PathBuf {
    std::fs::create_dir_all(dir).unwrap();
    let cfg = dir.join("slow.toml");
    std::fs::write(&cfg, format!("[walk]\nepisode_seconds = {seconds:.1}\n")).unwrap();
    cfg
}

/// The experiment a run directory's checkpoints and pair log belong to (from its config.toml).
pub fn experiment(run: &Path) -> u64 {
    let cfg = mdb_node::files::load_config(&run.join("config.toml")).unwrap();
    mdb_node::checkpoint::experiment(&cfg)
}

pub fn json(p: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))).unwrap()
}

pub fn csv(p: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(p).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap().split(',').map(String::from).collect();
    (header, lines.map(|l| l.split(',').map(String::from).collect()).collect())
}

pub fn column<'a>(h: &[String], rows: &'a [Vec<String>], name: &str) -> Vec<&'a str> {
    let i = h.iter().position(|c| c == name).unwrap_or_else(|| panic!("no column {name}"));
    rows.iter().map(|r| r[i].as_str()).collect()
}

pub fn assert_ok(out: &Output) {
    assert!(
        out.status.success(),
        "orchestrator failed:\nstdout: {}\nstderr: {}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

pub fn events(dir: &Path) -> Vec<Value> {
    std::fs::read_to_string(dir.join("events.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

pub fn pid_of(run: &Path, role: &str) -> Option<u64> {
    let st: Value = serde_json::from_str(&std::fs::read_to_string(run.join("status.json")).ok()?).ok()?;
    st["roles"].as_array()?.iter().find(|r| r["role"] == role).and_then(|r| r["pid"].as_u64())
}

pub fn wait_for(what: &str, mut f: impl FnMut() -> bool) {
    let t0 = Instant::now();
    while !f() {
        assert!(t0.elapsed() < Duration::from_secs(30), "timed out waiting for {what}");
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Waits until all four roles of the run have a pid in its status, and returns them.
pub fn role_pids(run: &Path) -> Vec<u64> {
    let mut pids = Vec::new();
    wait_for("every role to run", || {
        pids = ["environment", "world-evolver", "internal-evolver", "strategy-evolver"]
            .iter()
            .filter_map(|r| pid_of(run, r))
            .collect();
        pids.len() == 4
    });
    pids
}

pub fn alive(pid: u64) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat")).is_ok_and(|s| !s.contains(") Z "))
}

/// SIGKILLs `role` of the run in `run` once it has recorded more than `at` iterations;
/// returns the pid killed.
pub fn kill_after(run: &Path, at: usize, role: &str) -> u64 {
    wait_for("the life to progress", || {
        std::fs::read_to_string(run.join("iterations.csv")).is_ok_and(|t| t.lines().count() > at)
    });
    let pid = pid_of(run, role).expect("the role's pid");
    // SAFETY: killing a child of the run under test.
    unsafe { libc::kill(pid as i32, libc::SIGKILL) };
    pid
}

/// A role binary (`world-evolver`, …) refuses bad input with a message that names it: no
/// `--prefix`, a missing config file, a config value of the wrong type, a bad prefix.
pub fn assert_role_cli_rejects_bad_input(bin: &str, name: &str) {
    let run = |args: &[&str]| {
        let out = Command::new(bin).args(args).output().expect("the binary runs");
        (out.status.success(), String::from_utf8_lossy(&out.stderr).into_owned())
    };
    assert!(run(&["run", "--help"]).0);
    let (ok, err) = run(&["run"]);
    assert!(!ok && err.contains("--prefix"), "{err}");
    let (ok, err) = run(&["run", "--prefix", "mdb_cli_test_", "--config", "/nonexistent/config.toml"]);
    assert!(!ok && err.contains("/nonexistent/config.toml"), "{err}");
    let dir = std::env::temp_dir().join(format!("mdb-cli-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("a temp dir");
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, "[strategy]\npopulation = -4\n").expect("a temp file");
    let (ok, err) = run(&["run", "--prefix", "mdb_cli_test_", "--config", &bad.display().to_string()]);
    assert!(!ok && err.contains("population"), "{err}");
    let good = dir.join("good.toml");
    std::fs::write(&good, "seed = 3\n").expect("a temp file");
    let (ok, err) = run(&["run", "--prefix", "bad/prefix", "--config", &good.display().to_string()]);
    assert!(!ok && err.contains("bad/prefix"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A walk life recorded in `tests/golden/` (its `iterations.csv`), as what the world-model
/// evolver saw and published: each iteration's action-perception pair, and the error and the
/// generation of the model it answered with.
pub struct RecordedWalk {
    pub pairs: Vec<mdb_wire::ActionPerceptionPair>,
    pub mse: Vec<f32>,
    pub generation: Vec<u64>,
}

/// The recorded walk life `tests/golden/<name>`.
pub fn recorded_walk(name: &str) -> RecordedWalk {
    let (h, rows) = csv(&Path::new(env!("CARGO_MANIFEST_DIR")).join("golden").join(name));
    let col = |name: &str| -> Vec<f32> { column(&h, &rows, name).iter().map(|v| v.parse().unwrap()).collect() };
    let phases: Vec<Vec<f32>> = ["L1", "L2", "L3", "R1", "R2", "R3"].map(|l| col(&format!("phase_{l}"))).into();
    let (before, after, internal) = (col("distance_before"), col("distance_after"), col("internal_state"));
    let iteration: Vec<u64> = column(&h, &rows, "iteration").iter().map(|v| v.parse().unwrap()).collect();
    let pairs = (0..rows.len())
        .map(|r| {
            let genes: Vec<f32> = phases.iter().map(|p| p[r]).collect();
            mdb_wire::ActionPerceptionPair::new(iteration[r], &[before[r]], &genes, &[after[r]], internal[r], false)
        })
        .collect();
    let generation = column(&h, &rows, "world_model_generation").iter().map(|v| v.parse().unwrap()).collect();
    RecordedWalk { pairs, mse: col("world_model_mse"), generation }
}
