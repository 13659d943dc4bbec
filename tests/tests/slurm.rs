//! Sweeps on a real Slurm: `tests/slurm/up.sh` starts a one-node cluster on this machine
//! (`.ci/run` does, and stops it after). Without one, each test says so and passes: there is
//! nothing here to test against, and no mock stands in.
//!
//! `cargo test --release --test slurm` with `SLURM_CONF` exported (`eval "$(tests/slurm/up.sh)"`).

use mdb_tests::{assert_ok, bin, csv, json, scratch, up, wait_for};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::{Mutex, MutexGuard};
use std::time::{Duration, Instant};

/// One test on the cluster at a time: its two CPUs are the queue every test waits in.
static CLUSTER: Mutex<()> = Mutex::new(());

/// The cluster to this test alone, if a Slurm is up.
fn cluster() -> Option<MutexGuard<'static, ()>> {
    let guard = CLUSTER.lock().unwrap_or_else(|e| e.into_inner());
    slurm_is_up().then_some(guard)
}

/// Waits until none of `jobs` is in Slurm's queue any more (`squeue -j`).
fn until_gone(jobs: &str, within: Duration) {
    let t0 = Instant::now();
    while Command::new("squeue")
        .args(["-h", "-j", jobs])
        .output()
        .is_ok_and(|o| !o.status.success() || !String::from_utf8_lossy(&o.stdout).trim().is_empty())
    {
        assert!(t0.elapsed() < within, "jobs {jobs} still queued after {within:?}");
        std::thread::sleep(Duration::from_millis(200));
    }
}

/// The job ids `sweep --slurm` printed: (array, merge).
fn job_ids(said: &str) -> (String, String) {
    let after = |k: &str| said.split(k).nth(1).and_then(|s| s.split_whitespace().next()).unwrap().to_string();
    (after("array job "), after("merge job "))
}

/// Submits the sweep of seeds 1..4 × `iterations` to the cluster as 2 tasks and waits until
/// task 1 (seeds 1 and 3, one at a time) is more than `rows` iterations into seed 1's life;
/// returns the array's and the merge's job ids and that life's `iterations.csv`.
fn submitted_until_mid_life(cluster: &Path, iterations: &str, rows: usize) -> (String, String, PathBuf) {
    let out = sweep(cluster, "1..4", iterations, &["--slurm", "2"]);
    assert_ok(&out);
    let (array, merge) = job_ids(&String::from_utf8_lossy(&out.stdout));
    let life = cluster.join("shard-1").join("seed-1").join("iterations.csv");
    wait_for("task 1 in the middle of a life", || {
        std::fs::read_to_string(&life).is_ok_and(|t| t.lines().count() > rows)
    });
    (array, merge, life)
}

/// Whether a Slurm controller answers here with a node that can run jobs. Where
/// `SLURM_CONF` is set (`tests/slurm/up.sh` was run, as `.ci/run` does) one must: a cluster
/// that was meant to be up and is not fails the test rather than skipping it.
fn slurm_is_up() -> bool {
    let out = Command::new("sinfo").args(["-h", "-N", "-o", "%t"]).output();
    let states = out.as_ref().map(|o| String::from_utf8_lossy(&o.stdout).to_string()).unwrap_or_default();
    let up = out.as_ref().is_ok_and(|o| o.status.success()) && states.lines().any(|l| !l.trim().starts_with("down"));
    if !up {
        let why = out.map_or_else(|e| e.to_string(), |o| String::from_utf8_lossy(&o.stderr).to_string());
        assert!(std::env::var_os("SLURM_CONF").is_none(), "SLURM_CONF is set but no Slurm answers: {states}{why}");
        eprintln!("skipped: no Slurm is up here (eval \"$(tests/slurm/up.sh)\" starts one)");
    }
    up
}

/// A sweep of `seeds` × `iterations` into `dir`: here (`extra` empty), or on the cluster, one
/// life at a time in each task.
fn sweep(dir: &Path, seeds: &str, iterations: &str, extra: &[&str]) -> Output {
    let jobs = if extra.is_empty() { "2" } else { "1" };
    Command::new(bin("orchestrator"))
        .args(["sweep", "--seeds", seeds, "--iterations", iterations, "--in-process", "--jobs", jobs, "--dir"])
        .arg(dir)
        .args(extra)
        .output()
        .unwrap()
}

/// Every life of `a` and `b` the same, byte for byte, and their aggregates but for wall times.
fn same_sweep(a: &Path, b: &Path, seeds: std::ops::RangeInclusive<u64>) {
    for seed in seeds {
        for f in ["iterations.csv", "trajectory.csv", "config.toml"] {
            let bytes = |d: &Path| std::fs::read(d.join(format!("seed-{seed}")).join(f)).unwrap();
            assert!(bytes(a) == bytes(b), "seed {seed}: {f} differs between {} and {}", a.display(), b.display());
        }
    }
    let aggregate = |d: &Path| {
        let mut v = json(&d.join("sweep.json"));
        for s in v["seeds"].as_array_mut().unwrap() {
            s["wall_seconds"] = Value::Null;
        }
        v
    };
    assert_eq!(aggregate(a), aggregate(b));
    let lives = |d: &Path| {
        let (h, mut rows) = csv(&d.join("lives.csv"));
        let wall = h.iter().position(|c| c == "life_wall_seconds").unwrap();
        rows.iter_mut().for_each(|r| r[wall].clear());
        (h, rows)
    };
    assert_eq!(lives(a), lives(b));
}

/// The README's cluster command: a 4-task array of 8 seeds × 30 iterations and its merge
/// job, submitted by `sweep --slurm 4 --wait`. The merged sweep equals the local one, life
/// for life.
#[test]
fn a_sweep_on_slurm_equals_the_local_sweep_life_for_life() {
    let Some(_cluster) = cluster() else { return };
    let dir = scratch("slurm-array");
    let (local, cluster) = (dir.join("local"), dir.join("cluster"));
    assert_ok(&sweep(&local, "1..8", "30", &[]));
    let out = sweep(&cluster, "1..8", "30", &["--slurm", "4", "--wait"]);
    assert_ok(&out);
    let said = String::from_utf8_lossy(&out.stdout);
    assert!(
        said.contains("submitted: array job") && said.contains("merge job") && said.contains("squeue -j"),
        "{said}"
    );
    for task in 1..=4 {
        let shard = json(&cluster.join(format!("shard-{task}")).join("shard.json"));
        assert_eq!((shard["shard"].as_u64(), shard["of"].as_u64()), (Some(task), Some(4)), "{shard}");
    }
    same_sweep(&local, &cluster, 1..=8);
    let (_, rows) = csv(&cluster.join("lives.csv"));
    assert_eq!(rows.len(), 8, "one row per life");
    let _ = std::fs::remove_dir_all(&dir);
}

/// One array task cancelled in the middle of a life (`scancel`), so the merge never runs; the
/// same command submitted again resumes that life from its checkpoints and keeps the finished
/// ones, and the merged sweep is byte-identical to the undisturbed one.
#[test]
fn a_cancelled_task_resubmitted_resumes_and_the_sweep_is_the_same() {
    let Some(_cluster) = cluster() else { return };
    let dir = scratch("slurm-cancel");
    let (local, cluster) = (dir.join("local"), dir.join("cluster"));
    assert_ok(&sweep(&local, "1..4", "60", &[]));
    let (array, _, life) = submitted_until_mid_life(&cluster, "60", 20);
    assert_ok(&Command::new("scancel").arg(format!("{array}_1")).output().unwrap());
    until_gone(&array, Duration::from_secs(120));
    let rows = std::fs::read_to_string(&life).unwrap().lines().count() - 1;
    assert!(rows < 60, "cancelled in the middle: {rows} iterations");
    assert!(!cluster.join("sweep.json").exists(), "no merge after a cancelled task");
    let again = sweep(&cluster, "1..4", "60", &["--slurm", "2", "--wait"]);
    assert_ok(&again);
    same_sweep(&local, &cluster, 1..=4);
    let events = std::fs::read_to_string(cluster.join("seed-1").join("events.jsonl")).unwrap();
    assert!(events.contains("resum"), "seed 1 was resumed: {events}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// `slurmd` killed for 10 s in the middle of a sweep: the tasks' steps go on without it, the
/// node comes back, and the sweep completes, the same as undisturbed.
#[test]
fn the_sweep_survives_slurmd_down_for_ten_seconds() {
    let Some(_cluster) = cluster() else { return };
    let dir = scratch("slurm-slurmd");
    let (local, cluster) = (dir.join("local"), dir.join("cluster"));
    assert_ok(&sweep(&local, "1..4", "40", &[]));
    let (array, merge, _) = submitted_until_mid_life(&cluster, "40", 5);
    let conf = PathBuf::from(std::env::var("SLURM_CONF").expect("tests/slurm/up.sh exports SLURM_CONF"));
    let pid = std::fs::read_to_string(conf.with_file_name("slurmd.pid")).unwrap();
    assert_ok(&Command::new("kill").arg("-9").arg(pid.trim()).output().unwrap());
    std::thread::sleep(Duration::from_secs(10));
    assert_ok(&Command::new("slurmd").arg("-f").arg(&conf).output().unwrap());
    until_gone(&format!("{array},{merge}"), Duration::from_secs(180));
    same_sweep(&local, &cluster, 1..=4);
    let _ = std::fs::remove_dir_all(&dir);
}

/// A task that fails for good (a life of another experiment in the way of its seed 2): the
/// merge job never runs, and a merge by hand names the shard, the seed and the error and
/// writes nothing; with `--allow-missing` it writes the aggregate of the other lives, listing
/// the missing one as failed.
#[test]
fn a_failed_task_is_named_and_the_merge_refuses_a_partial_sweep() {
    let Some(_cluster) = cluster() else { return };
    let dir = scratch("slurm-failed");
    let cluster = dir.join("cluster");
    // Shard 2 of 2 runs seeds 2 and 4.
    assert_ok(&up(&cluster.join("shard-2").join("seed-2"), &["--iterations", "2", "--seed", "9", "--in-process"]));
    let out = sweep(&cluster, "1..4", "20", &["--slurm", "2", "--wait"]);
    let said = String::from_utf8_lossy(&out.stdout).to_string() + &String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && said.contains("merge by hand"), "{said}");
    let shards = [cluster.join("shard-1"), cluster.join("shard-2")];
    let merge = |extra: &[&str]| {
        Command::new(bin("orchestrator"))
            .args(["sweep", "--dir"])
            .arg(&cluster)
            .arg("--merge")
            .args(&shards)
            .args(extra)
            .output()
            .unwrap()
    };
    let refused = merge(&[]);
    let err = String::from_utf8_lossy(&refused.stderr);
    assert!(!refused.status.success(), "{err}");
    assert!(err.contains("shard 2/2") && err.contains("seed 2") && err.contains("another experiment"), "{err}");
    assert!(err.contains("--allow-missing") && !cluster.join("sweep.json").exists(), "{err}");
    assert_ok(&merge(&["--allow-missing"]));
    let v = json(&cluster.join("sweep.json"));
    let seeds: Vec<u64> = v["seeds"].as_array().unwrap().iter().map(|s| s["seed"].as_u64().unwrap()).collect();
    assert_eq!(seeds, [1, 3, 4], "the aggregate of the lives that ran");
    let md = std::fs::read_to_string(cluster.join("sweep.md")).unwrap();
    assert!(md.contains("- seed 2: ") && md.contains("another experiment"), "{md}");
    let (_, rows) = csv(&cluster.join("lives.csv"));
    assert_eq!(rows.len(), 3);
    let _ = std::fs::remove_dir_all(&dir);
}
