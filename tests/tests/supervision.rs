//! Supervision, one misbehaving fixture per failure (`tests/fixtures`): restart policies,
//! exponential backoff, the intensity window, and the watchdog.

use mdb_tests::*;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// An experiment file in `dir` with these lines added to the paper's walk.
fn config(dir: &Path, text: &str) -> PathBuf {
    std::fs::create_dir_all(dir).unwrap();
    let p = dir.join("experiment.toml");
    std::fs::write(&p, text).unwrap();
    p
}

fn of_kind<'a>(ev: &'a [serde_json::Value], kind: &str) -> Vec<&'a serde_json::Value> {
    ev.iter().filter(|e| e["event"] == kind).collect()
}

/// `orchestrator up` with `fixture` as the world evolver, its config in a directory beside
/// the run's.
fn up_with(name: &str, fixture: &str, toml: &str, env: &[(&str, &str)]) -> (PathBuf, std::process::Output) {
    let dir = scratch(name);
    let cfg = config(&dir.with_extension("cfg"), toml);
    let out = std::process::Command::new(bin("orchestrator"))
        .args(["up", "--iterations", "20", "--seed", "4", "--config"])
        .arg(&cfg)
        .arg("--run-dir")
        .arg(&dir)
        .arg("--role-binary")
        .arg(format!("world-evolver={}", bin(fixture).display()))
        .envs(env.iter().copied())
        .output()
        .expect("orchestrator runs");
    (dir, out)
}

/// Catches: `transient` not restarting an abnormal exit, or a restarted evolver not catching
/// up. A world evolver that crashes once (status 3) after 5 pairs is restarted, catches up
/// from its checkpoint and the pair log, and the life is the undisturbed one.
#[test]
fn transient_restarts_an_abnormal_exit_and_the_life_is_unchanged() {
    let toml = "[supervision]\nrestart = \"transient\"\n";
    let marker = scratch("crash-once-marker");
    let (dir, out) = up_with(
        "transient-crash",
        "crash-once",
        toml,
        &[("MDB_FIXTURE_AFTER", "5"), ("MDB_FIXTURE_MARKER", marker.to_str().unwrap())],
    );
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let ev = events(&dir);
    assert!(of_kind(&ev, "exit")
        .iter()
        .any(|e| e["role"] == "world-evolver" && e["status"].as_str().unwrap().contains("3")));
    assert_eq!(of_kind(&ev, "restart").len(), 1, "restarted once");
    assert!(std::fs::read_to_string(dir.join("logs/world-evolver.log")).unwrap().contains("crashing, as designed"));
    let calm = scratch("transient-calm");
    let cfg = config(&calm.with_extension("cfg"), toml);
    assert_ok(&up(&calm, &["--iterations", "20", "--seed", "4", "--config", cfg.to_str().unwrap()]));
    assert_eq!(
        std::fs::read(calm.join("iterations.csv")).unwrap(),
        std::fs::read(dir.join("iterations.csv")).unwrap(),
        "a crash and a restart change nothing"
    );
    for d in [dir, calm, marker] {
        let _ = std::fs::remove_dir_all(&d);
        let _ = std::fs::remove_file(&d);
    }
}

/// Catches: `transient` or `temporary` restarting a clean exit, and a record that waits
/// forever for a role that is gone. A world evolver that exits 0 after 5 pairs stays gone;
/// the life goes on with the last models (the strategy evolver's peer timeout), its world
/// model columns NaN from then on.
#[test]
fn transient_and_temporary_leave_a_clean_exit_gone_and_the_life_completes() {
    for policy in ["transient", "temporary"] {
        let toml = format!("[supervision]\nrestart = \"{policy}\"\n[timeouts]\npeer_seconds = 0.2\n");
        let (dir, out) = up_with(&format!("gone-{policy}"), "exit-cleanly", &toml, &[("MDB_FIXTURE_AFTER", "5")]);
        assert!(out.status.success(), "{policy}: {}", String::from_utf8_lossy(&out.stderr));
        let ev = events(&dir);
        assert!(of_kind(&ev, "restart").is_empty(), "{policy} does not restart a clean exit");
        let gone = of_kind(&ev, "gone");
        assert!(gone.len() == 1 && gone[0]["role"] == "world-evolver" && gone[0]["policy"] == policy, "{gone:?}");
        let (h, rows) = csv(&dir.join("iterations.csv"));
        assert_eq!(rows.len(), 20, "{policy}: every iteration recorded without the world evolver");
        let mse = column(&h, &rows, "world_model_mse");
        assert!(mse[..5].iter().all(|m| *m != "NaN") && mse[6..].iter().all(|m| *m == "NaN"), "{mse:?}");
        let st = json(&dir.join("status.json"));
        let world = st["roles"].as_array().unwrap().iter().find(|r| r["role"] == "world-evolver").cloned();
        assert_eq!(world.map(|w| w["state"].clone()), Some("gone".into()));
        let _ = std::fs::remove_dir_all(&dir);
    }
}

/// Catches: restarts without backoff. Each restart within the window waits twice as long as
/// the last, from `backoff_initial_seconds` up to `backoff_max_seconds`, and the sixth death
/// within the window gives up.
#[test]
fn restarts_back_off_exponentially_up_to_the_limit() {
    let toml = "[supervision]\nbackoff_initial_seconds = 0.1\nbackoff_max_seconds = 0.3\nwindow_seconds = 60\n";
    let (dir, out) = up_with("backoff", "always-crash", toml, &[]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("kept dying"));
    let delays: Vec<f64> = of_kind(&events(&dir), "backoff").iter().map(|e| e["delay_s"].as_f64().unwrap()).collect();
    assert_eq!(delays.len(), 5);
    let want = [0.0, 0.1, 0.2, 0.3, 0.3];
    assert!(delays.iter().zip(want).all(|(d, w)| (d - w).abs() < 1e-6), "delays {delays:?}, expected {want:?}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Catches: an intensity limit that counts restarts forever instead of within its window.
/// Restarts spaced by more than `window_seconds` never reach the limit: the run ends by
/// its startup timeout instead, after more restarts than the limit.
#[test]
fn restarts_spread_beyond_the_window_do_not_reach_the_limit() {
    let toml = "[supervision]\nmax_restarts = 3\nwindow_seconds = 0.2\nbackoff_initial_seconds = 0.3\n[timeouts]\nstartup_seconds = 3\n";
    let (dir, out) = up_with("window", "always-crash", toml, &[]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("not ready") && !err.contains("kept dying"), "{err}");
    assert!(
        of_kind(&events(&dir), "restart").len() > 3,
        "more restarts than max_restarts, each in a window of its own"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// Catches: a hung role freezing the life. A world evolver that says it is ready and then
/// never speaks again is declared hung by the watchdog, killed and restarted; it hangs again
/// every time, so the intensity limit ends the run, naming it.
#[test]
fn the_watchdog_kills_a_silent_role_and_the_restarts_count_toward_the_limit() {
    let toml = "[supervision]\nmax_restarts = 2\n[timeouts]\nwatchdog_seconds = 3\n";
    let t0 = Instant::now();
    let (dir, out) = up_with("hang", "hang-after-init", toml, &[]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("world-evolver kept dying"), "{err}");
    assert!(t0.elapsed() < Duration::from_secs(40));
    let ev = events(&dir);
    let hung = of_kind(&ev, "hung");
    assert!(hung.len() >= 2 && hung.iter().all(|e| e["role"] == "world-evolver"), "{hung:?}");
    assert!(of_kind(&ev, "exit").iter().any(|e| e["status"].as_str().unwrap().contains("signal: 9")));
    assert_eq!(of_kind(&ev, "restart").len(), 2);
    let _ = std::fs::remove_dir_all(&dir);
}
