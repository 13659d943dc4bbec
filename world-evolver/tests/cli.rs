//! The `world-evolver` binary refuses bad input with a message that names it.

use std::process::Command;

fn run(args: &[&str]) -> (bool, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_world-evolver")).args(args).output().expect("the binary runs");
    (out.status.success(), String::from_utf8_lossy(&out.stderr).into_owned())
}

#[test]
fn help_works_and_bad_input_is_named() {
    assert!(run(&["run", "--help"]).0);
    let (ok, err) = run(&["run"]);
    assert!(!ok && err.contains("--prefix"), "{err}");
    let (ok, err) = run(&["run", "--prefix", "mdb_cli_test_", "--config", "/nonexistent/config.toml"]);
    assert!(!ok && err.contains("/nonexistent/config.toml"), "{err}");
    let dir = std::env::temp_dir().join(format!("mdb-cli-world-evolver-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, "[strategy]\npopulation = -4\n").unwrap();
    let (ok, err) = run(&["run", "--prefix", "mdb_cli_test_", "--config", bad.to_str().unwrap()]);
    assert!(!ok && err.contains("population"), "{err}");
    let good = dir.join("good.toml");
    std::fs::write(&good, "seed = 3\n").unwrap();
    let (ok, err) = run(&["run", "--prefix", "bad/prefix", "--config", good.to_str().unwrap()]);
    assert!(!ok && err.contains("bad/prefix"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}
