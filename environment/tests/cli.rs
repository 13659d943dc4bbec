//! `environment try-gait` as a person uses it.

use std::process::Command;

fn env(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_environment")).args(args).output().expect("the environment binary runs");
    (out.status.success(), String::from_utf8_lossy(&out.stdout).into(), String::from_utf8_lossy(&out.stderr).into())
}

#[test]
fn try_gait_prints_one_json_object_with_the_promised_fields() {
    let (ok, out, err) = env(&["try-gait", "--task", "walk", "--phases", "tripod", "--json"]);
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).expect("one JSON object");
    for k in ["final_x", "final_y", "heading_change_deg", "distance_to_cone", "efficiency"] {
        assert!(v[k].is_number(), "{k} missing in {out}");
    }
    assert!(v["trajectory"].as_array().is_some_and(|t| t.len() > 100 && t[0].as_array().is_some_and(|p| p.len() == 2)));
    let (ok, out, _) = env(&["try-gait", "--phases", "0,3.14,0,3.14,0,3.14", "--json"]);
    assert!(ok);
    let w: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert!((w["final_x"].as_f64().unwrap() - v["final_x"].as_f64().unwrap()).abs() < 0.05);
    assert_eq!(v["internal_state"], v["distance_to_cone"], "the walk's internal state is the distance");
    let (ok, out, _) = env(&["try-gait", "--task", "walk-tilt", "--phases", "0,0,3.14159,3.14159,3.14159,0", "--json"]);
    assert!(ok);
    let t: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    let f = |k: &str| t[k].as_f64().unwrap_or_else(|| panic!("{k} missing in {out}"));
    let tilt_priced = f("distance_to_cone") + 0.005 * f("max_tilt_deg");
    assert!(f("max_tilt_deg") > 3.0, "a rocking gait: {out}");
    assert!((f("internal_state") - tilt_priced).abs() < 1e-5, "walk-tilt prices the tilt: {out}");
    let (ok, out, _) = env(&["try-gait", "--task", "turn", "--turn", "0.3", "--json"]);
    assert!(ok);
    let turn: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert!(turn["heading_change_deg"].as_f64().unwrap() > 1.0);
    assert!(turn["internal_state"].is_null(), "the turn's internal state needs a cone: {out}");
}

#[test]
fn bad_arguments_fail_and_name_the_argument() {
    for (args, needle) in [
        (vec!["try-gait", "--phases", "0,1,2"], "--phases"),
        (vec!["try-gait", "--phases", "0,1,2,3,4,nan"], "R3"),
        (vec!["try-gait", "--seconds", "-3"], "--seconds"),
        (vec!["try-gait", "--task", "turn", "--turn", "2.5"], "--turn"),
        (vec!["try-gait", "--task", "swim"], "swim"),
        (vec!["try-gait", "--config", "/nonexistent.toml"], "/nonexistent.toml"),
        (vec!["landscape", "--samples", "0"], "--samples"),
        (vec!["optimum", "--at", "0"], "--at"),
        (vec!["optimum", "--episodes", "0"], "--episodes"),
    ] {
        let (ok, _, err) = env(&args);
        assert!(!ok, "{args:?} should fail");
        assert!(err.contains(needle), "{args:?}: message `{err}` does not name {needle}");
    }
}

/// `try-gait --animate/--filmstrip` draw the episode; a path that cannot be written is named
/// before any physics runs.
#[test]
fn try_gait_films_the_episode() {
    let dir = std::env::temp_dir().join(format!("mdb-env-film-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (anim, strip) = (dir.join("a.svg"), dir.join("s.svg"));
    let (ok, _, err) = env(&[
        "try-gait",
        "--phases",
        "tripod",
        "--seconds",
        "3",
        "--animate",
        anim.to_str().unwrap(),
        "--filmstrip",
        strip.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    let a = std::fs::read_to_string(&anim).unwrap();
    assert!(a.starts_with("<svg") && a.contains("<animate ") && a.contains("tripod"));
    let s = std::fs::read_to_string(&strip).unwrap();
    // From 1.5 s (half of a 3 s episode), one 2 s cycle would need 3.5 s: the frames that exist.
    assert_eq!(s.matches("<circle").count(), 8 * 6 * 2, "eight moments, six feet, two views");
    let (ok, _, err) = env(&["try-gait", "--animate", "/nonexistent-dir/a.svg"]);
    assert!(!ok && err.contains("--animate /nonexistent-dir/a.svg"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `optimum` searches the best walk of the robot of an iteration: the damaged robot's is below
/// the intact one's, whose best is at least the tripod's; one seed gives one answer.
#[test]
fn optimum_finds_the_damaged_robots_best_below_the_intact_one() {
    let dir = std::env::temp_dir().join(format!("mdb-env-optimum-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let cfg = dir.join("lock.toml");
    std::fs::write(&cfg, "[[events]]\nat = 5\nuntil = 9\nkind = \"lock-leg\"\nleg = \"L2\"\n").unwrap();
    let best = |at: &str| -> serde_json::Value {
        let (ok, out, err) =
            env(&["optimum", "--config", cfg.to_str().unwrap(), "--at", at, "--episodes", "60", "--json"]);
        assert!(ok, "{err}");
        serde_json::from_str(&out).unwrap()
    };
    let (intact, damaged, healed) = (best("1"), best("5"), best("9"));
    let eff = |v: &serde_json::Value| v["efficiency"].as_f64().unwrap();
    assert!(eff(&intact) >= 0.98, "at least the tripod's 0.987: {intact}");
    assert!(eff(&damaged) < eff(&intact) - 0.03, "a seized leg costs: {damaged}");
    assert_eq!(healed, intact, "healed, the same robot and the same search");
    assert!(damaged["episodes"].as_u64().unwrap() >= 60 && damaged["runs"].as_u64().unwrap() >= 1);
    let (ok, out, _) = env(&["optimum", "--config", cfg.to_str().unwrap(), "--at", "5", "--episodes", "40"]);
    assert!(ok && out.contains("robot of iteration 5: lock-leg L2") && out.contains("best efficiency"), "{out}");
    let _ = std::fs::remove_dir_all(&dir);
}
