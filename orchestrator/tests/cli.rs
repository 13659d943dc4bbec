//! The `orchestrator` command line refuses bad input with a message naming it. (Having an
//! integration test also makes `cargo test` build this binary fresh, which the workspace's
//! system tests in `tests/` run.)

use std::process::Command;

fn orch(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_orchestrator")).args(args).output().expect("orchestrator runs");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn every_command_has_help() {
    let commands =
        ["up", "status", "down", "sweep", "chaos", "bench", "diagnose", "report", "compare", "replay", "options"];
    for c in std::iter::once(vec!["--help"]).chain(commands.iter().map(|c| vec![*c, "--help"])) {
        let (ok, out, _) = orch(&c);
        assert!(ok && out.contains("Usage"), "{c:?}");
        // Every option says what it is: no line of the options list is a bare flag.
        for line in out.lines().filter(|l| l.trim_start().starts_with("--")) {
            let flag_and_value = line.trim_start().split("  ").next().unwrap_or_default();
            assert!(line.trim_start().len() > flag_and_value.len() + 2, "{c:?}: `{line}` has no description");
        }
    }
    let (_, up, _) = orch(&["up", "--help"]);
    for default in ["else walk]", "else mdb]", "else 1]"] {
        assert!(up.contains(default), "up --help shows its default {default}");
    }
}

/// A negative number after a flag is read as that flag's value, and refused as a value.
#[test]
fn a_negative_number_is_a_bad_value_not_an_unknown_argument() {
    for args in [["up", "--iterations", "-3"], ["sweep", "--iterations", "-3"], ["chaos", "--kills", "-3"]] {
        let (ok, _, err) = orch(&args);
        assert!(!ok && err.contains("invalid value '-3'") && err.contains(args[1]), "{args:?}: {err}");
    }
}

#[test]
fn bad_input_is_named_and_nothing_starts() {
    let dir = std::env::temp_dir().join(format!("mdb-orch-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, "[world_model]\nmutation = 3.0\n").unwrap();
    let typo = dir.join("typo.toml");
    std::fs::write(&typo, "[world_model]\npopulaton = 10\n").unwrap();
    let noleg = dir.join("noleg.toml");
    std::fs::write(&noleg, "[[events]]\nat = 150\nkind = \"lock-leg\"\n").unwrap();
    let late = dir.join("late.toml");
    std::fs::write(&late, "[[events]]\nat = 301\nkind = \"friction\"\nvalue = 0.5\n").unwrap();
    let run = dir.join("run");
    let run_s = run.to_str().unwrap();
    for (args, needle) in [
        (vec!["up", "--iterations", "0", "--run-dir", run_s], "iterations"),
        (vec!["up", "--config", bad.to_str().unwrap(), "--run-dir", run_s], "world_model.mutation"),
        (vec!["up", "--config", typo.to_str().unwrap(), "--run-dir", run_s], "populaton"),
        (vec!["up", "--config", "/nonexistent.toml", "--run-dir", run_s], "/nonexistent.toml"),
        (vec!["up", "--task", "fly"], "fly"),
        (vec!["up", "--mode", "lazy"], "lazy"),
        (vec!["up", "--config", noleg.to_str().unwrap(), "--run-dir", run_s], "events[0].leg"),
        (vec!["up", "--config", late.to_str().unwrap(), "--run-dir", run_s], "events[0].at"),
        (vec!["sweep", "--modes", "mdb,lazy"], "lazy"),
        (vec!["status", "/nonexistent-run"], "/nonexistent-run"),
        (vec!["down", "/nonexistent-run"], "/nonexistent-run"),
        (vec!["report", "/nonexistent-run"], "/nonexistent-run"),
        (vec!["up", "--seed", "-1"], "a whole number ≥ 0"),
    ] {
        let (ok, _, err) = orch(&args);
        assert!(!ok, "{args:?} should fail");
        assert!(err.contains(needle), "{args:?}: `{err}` does not name {needle}");
    }
    assert!(!run.join("iterations.csv").exists(), "a bad config starts nothing");
    // Overrides come before the checks: a longer life makes a late event valid...
    let short = dir.join("short.toml");
    std::fs::write(&short, "iterations = 4\n[[events]]\nat = 5\nkind = \"friction\"\nvalue = 0.5\n").unwrap();
    let short_s = short.to_str().unwrap();
    let (ok, _, err) = orch(&["up", "--config", short_s, "--iterations", "6", "--in-process", "--run-dir", run_s]);
    assert!(ok, "--iterations 6 makes an event at 5 valid: {err}");
    // ...and an override that makes it invalid is named with the file.
    let (ok, _, err) = orch(&["up", "--config", short_s, "--iterations", "3", "--run-dir", run_s]);
    assert!(!ok && err.contains("short.toml:3") && err.contains("events[0].at"), "{err}");
    assert!(err.contains("--iterations"), "the command line's part is said: {err}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Where no run was ever made, the commands that read one say so plainly.
#[test]
fn with_no_runs_yet_the_commands_say_so() {
    let dir = std::env::temp_dir().join(format!("mdb-cli-empty-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for c in ["status", "down", "report", "diagnose"] {
        let out = Command::new(env!("CARGO_BIN_EXE_orchestrator")).arg(c).current_dir(&dir).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success() && err.contains("no runs yet"), "{c}: {err}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `orchestrator columns` is docs/columns.md.
#[test]
fn the_column_reference_is_the_one_in_docs() {
    let (ok, out, err) = orch(&["columns"]);
    assert!(ok, "{err}");
    let docs = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/columns.md");
    let page = std::fs::read_to_string(&docs).unwrap_or_default();
    assert!(
        page.trim_end() == out.trim_end(),
        "docs/columns.md is not `orchestrator columns`: regenerate it with \
         `./target/release/orchestrator columns > docs/columns.md`"
    );
}

/// `orchestrator options` lists every key, and docs/options.md is its Markdown, unchanged.
#[test]
fn the_options_reference_is_the_one_in_docs() {
    let (ok, out, err) = orch(&["options", "--markdown"]);
    assert!(ok, "{err}");
    let docs = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/options.md");
    let page = std::fs::read_to_string(&docs).unwrap_or_default();
    assert!(
        page.trim_end() == out.trim_end(),
        "docs/options.md is not `orchestrator options --markdown`: regenerate it with \
         `./target/release/orchestrator options --markdown > docs/options.md`"
    );
    let (ok, out, _) = orch(&["options", "population"]);
    assert!(ok && out.contains("strategy.population  = 120 (paper 120)") && !out.contains("gait."), "{out}");
}

/// `bench --config` benchmarks that experiment's lives (both transports), not the default's.
#[test]
fn bench_runs_the_experiment_it_is_given() {
    let dir = std::env::temp_dir().join(format!("mdb-cli-bench-{}", std::process::id()));
    let paper = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../experiments/walk-2002.toml");
    let d = dir.to_str().unwrap();
    let args = ["bench", "--repeats", "1", "--iterations", "2", "--messages", "20", "--dir", d, "--config"];
    let (ok, out, err) = orch(&[&args[..], &[paper.to_str().unwrap()]].concat());
    assert!(ok, "{err}");
    assert!(out.contains("walk-2002.toml") && out.contains("in-process / multi-process"), "{out}");
    // Each row reads what, median, target: the physics row's median is a time in ms.
    let physics = out.lines().find(|l| l.starts_with("| physics per 13 s episode |")).expect(&out);
    let cells: Vec<&str> = physics.split('|').map(str::trim).collect();
    let ms: f64 = cells[2].strip_suffix(" ms").and_then(|v| v.parse().ok()).unwrap_or_else(|| panic!("{physics}"));
    assert!(ms > 0.0 && cells[3] == "≤ 30 ms", "{physics}");
    for life in ["ipc-0", "local-0"] {
        let cfg = std::fs::read_to_string(dir.join(life).join("config.toml")).unwrap();
        assert!(cfg.contains("steps_per_second = 30") && !cfg.contains("explore_every = 5"), "{life}: {cfg}");
    }
    // With a baseline (here this build's own roles), each repeat lives it too, in turn.
    let bins = std::path::Path::new(env!("CARGO_BIN_EXE_orchestrator")).parent().unwrap();
    let (ok, out, err) = orch(&[&args[..], &[paper.to_str().unwrap(), "--baseline", bins.to_str().unwrap()]].concat());
    assert!(ok, "{err}");
    let full = out.lines().find(|l| l.starts_with("| full life | ")).unwrap_or_else(|| panic!("{out}"));
    let ratio: f64 = full.split('|').nth(4).and_then(|c| c.trim().parse().ok()).unwrap_or_else(|| panic!("{full}"));
    assert!(ratio > 0.0 && out.contains("| CPU per iteration: world-evolver |"), "{out}");
    assert!(dir.join("baseline-0").join("iterations.csv").is_file());
    let (ok, _, err) = orch(&["bench", "--dir", d, "--baseline", "/nonexistent"]);
    assert!(!ok && err.contains("--baseline /nonexistent: no environment there"), "{err}");
    let (ok, _, err) = orch(&["bench", "--dir", d, "--config", "/nonexistent.toml"]);
    assert!(!ok && err.contains("/nonexistent.toml"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}
