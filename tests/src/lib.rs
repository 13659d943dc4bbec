//! Workspace-level tests live in `tests/tests/`; this library holds checks that several crates'
//! own tests share.

use std::process::Command;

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
