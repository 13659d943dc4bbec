//! `orchestrator chaos`: a whole life with roles killed by SIGKILL at random moments, beside
//! an undisturbed life of the same seed. Reports every kill, the time from kill to the
//! restarted process rejoining the cycle, and how the two lives compare.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

#[derive(Debug, Clone)]
pub struct ChaosOptions {
    pub kills: usize,
    pub iterations: u64,
    pub seed: u64,
    pub chaos_seed: u64,
    pub config: Option<PathBuf>,
    pub run_dir: PathBuf,
}

fn unix_now() -> f64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_secs_f64()).unwrap_or(0.0)
}

fn rows(dir: &Path) -> usize {
    std::fs::read_to_string(dir.join("iterations.csv")).map(|t| t.lines().count().saturating_sub(1)).unwrap_or(0)
}

fn pid_of(dir: &Path, role: &str) -> Option<i32> {
    let st: Value = serde_json::from_str(&std::fs::read_to_string(dir.join("status.json")).ok()?).ok()?;
    st["roles"].as_array()?.iter().find(|r| r["role"] == role).and_then(|r| r["pid"].as_i64()).map(|p| p as i32)
}

fn up(dir: &Path, o: &ChaosOptions, extra: &[&str]) -> Result<std::process::Child, String> {
    let me = std::env::current_exe().map_err(|e| format!("cannot locate the orchestrator: {e}"))?;
    let mut cmd = Command::new(me);
    cmd.args(["up", "--iterations", &o.iterations.to_string(), "--seed", &o.seed.to_string(), "--run-dir"])
        .arg(dir)
        .args(extra);
    if let Some(c) = &o.config {
        cmd.arg("--config").arg(c);
    }
    cmd.stdout(Stdio::null()).stderr(Stdio::null()).spawn().map_err(|e| format!("cannot start a life: {e}"))
}

fn efficiencies(dir: &Path) -> Vec<f64> {
    let text = std::fs::read_to_string(dir.join("iterations.csv")).unwrap_or_default();
    text.lines().skip(1).filter_map(|l| l.split(',').nth(1)?.parse().ok()).collect()
}

fn median(mut v: Vec<f64>) -> Option<f64> {
    v.sort_by(f64::total_cmp);
    (!v.is_empty()).then(|| v[v.len() / 2])
}

/// Runs the reference life, then the disturbed one; writes `chaos.json` in the disturbed
/// run's directory and returns a table for people.
pub fn chaos(o: &ChaosOptions) -> Result<String, String> {
    if o.kills == 0 || o.iterations < 20 {
        return Err("--kills must be at least 1 and --iterations at least 20".into());
    }
    let calm_dir = o.run_dir.join("undisturbed");
    let chaos_dir = o.run_dir.join("disturbed");
    for d in [&calm_dir, &chaos_dir] {
        if d.exists() {
            return Err(format!("{} exists already; choose another --run-dir", d.display()));
        }
    }
    let calm = up(&calm_dir, o, &["--in-process"])?.wait().map_err(|e| e.to_string())?;
    if !calm.success() {
        return Err(format!("the undisturbed life failed; see {}", calm_dir.display()));
    }
    // Kill at random iterations (at least 3 apart), each time a random role.
    let mut rng = ChaCha8Rng::seed_from_u64(o.chaos_seed);
    let roles = ["environment", "world-evolver", "internal-evolver", "strategy-evolver"];
    let span = o.iterations as usize - 10;
    let mut at: Vec<usize> = (0..o.kills).map(|_| 5 + rng.random_range(0..span)).collect();
    at.sort_unstable();
    for i in 1..at.len() {
        at[i] = at[i].max(at[i - 1] + 3);
    }
    let plan: Vec<(usize, &str)> = at.into_iter().map(|k| (k, roles[rng.random_range(0..roles.len())])).collect();
    let mut child = up(&chaos_dir, o, &[])?;
    let mut kills: Vec<(usize, String, i32, f64)> = Vec::new();
    for (k, role) in &plan {
        let t0 = Instant::now();
        while rows(&chaos_dir) < *k {
            if child.try_wait().map_err(|e| e.to_string())?.is_some() || t0.elapsed() > Duration::from_secs(120) {
                break;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        if let Some(pid) = pid_of(&chaos_dir, role) {
            // SAFETY: killing a process of the run this command started.
            unsafe { libc::kill(pid, libc::SIGKILL) };
            kills.push((*k, role.to_string(), pid, unix_now()));
        }
    }
    let status = child.wait().map_err(|e| e.to_string())?;
    let events: Vec<Value> = std::fs::read_to_string(chaos_dir.join("events.jsonl"))
        .unwrap_or_default()
        .lines()
        .filter_map(|l| serde_json::from_str(l).ok())
        .collect();
    let mut latencies = Vec::new();
    let mut table = format!("{:>9}  {:<17} {:>8}  {:>14}\n", "iteration", "role killed", "pid", "rejoined after");
    for (k, role, pid, t) in &kills {
        let back = events
            .iter()
            .filter(|e| e["event"] == "rejoined" && e["role"] == role.as_str())
            .filter_map(|e| e["unix"].as_f64())
            .find(|u| *u > *t)
            .map(|u| u - t);
        if let Some(l) = back {
            latencies.push(l);
        }
        table += &format!(
            "{k:>9}  {role:<17} {pid:>8}  {:>14}\n",
            back.map_or("never".into(), |l| format!("{:.0} ms", l * 1e3))
        );
    }
    let (a, b) = (efficiencies(&calm_dir), efficiencies(&chaos_dir));
    let tail = |v: &[f64]| median(v[v.len().saturating_sub(20)..].to_vec());
    let identical =
        std::fs::read(calm_dir.join("iterations.csv")).ok() == std::fs::read(chaos_dir.join("iterations.csv")).ok();
    let report = json!({
        "kills": kills.len(),
        "completed": status.success(),
        "iterations": b.len(),
        "median_rejoin_ms": median(latencies.clone()).map(|m| m * 1e3),
        "max_rejoin_ms": latencies.iter().copied().fold(None, |m: Option<f64>, x| Some(m.map_or(x, |m| m.max(x)))).map(|m| m * 1e3),
        "final_efficiency_undisturbed": tail(&a),
        "final_efficiency_disturbed": tail(&b),
        "iterations_csv_identical": identical,
        "kills_detail": kills.iter().map(|(k, r, p, _)| json!({ "iteration": k, "role": r, "pid": p })).collect::<Vec<_>>(),
    });
    std::fs::write(chaos_dir.join("chaos.json"), serde_json::to_string_pretty(&report).unwrap_or_default())
        .map_err(|e| format!("cannot write chaos.json: {e}"))?;
    table += &format!(
        "{} kills; the disturbed life {} with {} of {} iterations; median kill-to-rejoin {}\n\
         final efficiency (median of the last 20): undisturbed {}, disturbed {}; iterations.csv identical: {identical}\n\
         details in {}",
        kills.len(),
        if status.success() { "completed" } else { "FAILED" },
        b.len(),
        o.iterations,
        report["median_rejoin_ms"].as_f64().map_or("-".into(), |m| format!("{m:.0} ms")),
        report["final_efficiency_undisturbed"],
        report["final_efficiency_disturbed"],
        chaos_dir.join("chaos.json").display()
    );
    if !status.success() {
        return Err(table);
    }
    Ok(table)
}
