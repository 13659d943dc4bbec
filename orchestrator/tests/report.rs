//! The report of a short life: the figures exist and are drawn, the numbers parse.

use mdb_orchestrator::{up, UpOptions};
use mdb_wire::Task;
use std::path::PathBuf;

fn life(task: Task, iterations: u64, name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("mdb-report-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let o = UpOptions {
        task: Some(task),
        iterations: Some(iterations),
        seed: Some(2),
        run_dir: Some(dir.clone()),
        in_process: true,
        ..Default::default()
    };
    let life = up(&o).expect("the life runs");
    assert_eq!(life.summary.iterations, iterations);
    assert_eq!(life.report.as_ref().ok(), Some(&dir.join("report.md")), "up draws the report");
    dir
}

/// The figure `name` holds at least `min` drawn `element`s (`polyline` for a curve or a path,
/// `rect` for a gait diagram's stance bars beside its one background rectangle).
fn assert_figure(dir: &std::path::Path, name: &str, element: &str, min: usize) {
    let p = dir.join("figures").join(format!("{name}.svg"));
    let svg = std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    let n = svg.matches(&format!("<{element}")).count();
    assert!(svg.starts_with("<svg") && n >= min, "{name}: {n} <{element}> elements, expected at least {min}");
    let png = std::fs::read(dir.join("figures").join(format!("{name}.png"))).expect("a PNG beside the SVG");
    assert!(png.starts_with(b"\x89PNG") && png.len() > 5000, "{name}.png looks empty ({} bytes)", png.len());
    let md = std::fs::read_to_string(dir.join("report.md")).unwrap();
    assert!(md.contains(&format!("figures/{name}.svg")), "report.md embeds {name}");
    assert!(md.contains(&format!("figures/{name}.png")), "report.md links {name}.png");
}

/// The robot is filmed: two filmstrips of ten moments (six feet in two views each, each a
/// filled dot or a ring) and two animations of every frame of the first and last episodes.
fn assert_films(dir: &std::path::Path) {
    for f in ["filmstrip_early", "filmstrip_final"] {
        assert_figure(dir, f, "circle", 10 * 6 * 2);
    }
    let md = std::fs::read_to_string(dir.join("report.md")).unwrap();
    for f in ["animation_first", "animation_last"] {
        let svg = std::fs::read_to_string(dir.join("figures").join(format!("{f}.svg"))).unwrap();
        assert!(svg.matches("<animate ").count() >= 30, "{f} animates the body, the legs and the feet");
        assert!(md.contains(&format!("figures/{f}.svg")), "report.md links {f}");
    }
    assert!(!md.contains("not filmed"), "{md}");
}

#[test]
fn a_walk_report_has_figures_4_to_7_its_paths_and_its_headline_numbers() {
    let dir = life(Task::Walk, 30, "walk");
    for f in ["fig4_world_model_mse", "fig5_efficiency"] {
        assert_figure(&dir, f, "polyline", 1);
    }
    for f in ["fig6_phases_early", "fig7_phases_final"] {
        // A background and a stance bar (or two, where it wraps) per leg.
        assert_figure(&dir, f, "rect", 7);
    }
    // The paths of iterations 1-3 and 28-30, and their six legend samples.
    assert_figure(&dir, "walk_paths", "polyline", 12);
    assert_films(&dir);
    let h = mdb_orchestrator::report::report(&dir).unwrap();
    assert_eq!(h.world_model_mse_at.get("50"), Some(&None), "no iteration 50 in a 30-iteration life");
    assert!(!h.world_model_mse_at.contains_key("10") && h.world_model_mse_at["180"].is_none());
    assert!(h.final_gait_class.as_deref().is_some_and(|c| !c.is_empty()));
    assert!(h.final_phases.is_some());
    let md = std::fs::read_to_string(dir.join("report.md")).unwrap();
    assert!(md.contains("final gait class"));
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    assert!(md.contains(&format!("share of the {cores} cores")), "the CPU table is in the report");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_turn_report_has_figures_8_to_10_and_counts_cones() {
    let dir = life(Task::Turn, 60, "turn");
    assert_figure(&dir, "fig8_world_model_mse", "polyline", 1);
    for f in ["fig9_paths_early", "fig10_paths_late"] {
        // One path per iteration shown (the legend's samples are single lines).
        assert_figure(&dir, f, "polyline", 5);
    }
    // A bout starts where the last one ended: replays carry the pose over, exactly.
    assert_films(&dir);
    let r = mdb_orchestrator::replay::replay(&dir, 37).expect("bout 37 replays exactly");
    assert!(r.frames[0].legs[0][0][0] != 0.0 || r.frames[0].legs[0][0][1] != 0.0, "not from the origin");
    let h = mdb_orchestrator::report::report(&dir).unwrap();
    let windows = h.cones_per_100_iterations.unwrap();
    assert_eq!(windows.len(), 1);
    assert!(windows[0].reached + windows[0].lost > 0, "60 bouts move some cone");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `compare` overlays runs: one row and one curve per run, and a run without a world model
/// has no MSE curve.
#[test]
fn compare_overlays_runs_and_tables_their_numbers() {
    let a = life(Task::Walk, 25, "compare-a");
    let b = std::env::temp_dir().join(format!("mdb-report-compare-b-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&b);
    let o = UpOptions {
        mode: Some(mdb_experiment::Mode::HillClimb),
        iterations: Some(25),
        run_dir: Some(b.clone()),
        in_process: true,
        ..Default::default()
    };
    up(&o).expect("the baseline runs");
    let out = a.join("compare");
    let o = mdb_orchestrator::compare::CompareOptions { runs: vec![a.clone(), b.clone()], out: out.clone() };
    let md = mdb_orchestrator::compare::compare(&o).unwrap();
    let names = [a.file_name().unwrap().to_string_lossy(), b.file_name().unwrap().to_string_lossy()];
    for n in &names {
        assert!(md.contains(&format!("| {n} | walk | 1 | 25 |")), "{md}");
    }
    assert!(md.contains("| `mode` | `\"mdb\"` | `\"hill-climb\"` |"), "how the experiments differ: {md}");
    let svg = std::fs::read_to_string(out.join("compare_efficiency.svg")).unwrap();
    assert!(names.iter().all(|n| svg.contains(n.as_ref())), "both runs in the legend");
    let mse = std::fs::read_to_string(out.join("compare_mse.svg")).unwrap();
    assert!(mse.contains(names[0].as_ref()) && !mse.contains(names[1].as_ref()), "hill-climb has no world model");
    let one = mdb_orchestrator::compare::CompareOptions { runs: vec![a.clone()], out };
    assert!(mdb_orchestrator::compare::compare(&one).is_err(), "one run is nothing to compare");
    for d in [a, b] {
        std::fs::remove_dir_all(&d).unwrap();
    }
}

/// `replay` refuses an episode the record does not support: an iteration the run does not
/// have, and a trajectory that is not the one the strategy produces.
#[test]
fn a_replay_checks_itself_against_the_record() {
    let dir = life(Task::Walk, 8, "replay");
    let r = mdb_orchestrator::replay::replay(&dir, 8).expect("the last episode replays");
    assert_eq!(r.frames.len(), 131, "13 s at 10 frames a second and the start");
    assert!(mdb_orchestrator::replay::replay(&dir, 9).is_err() && mdb_orchestrator::replay::replay(&dir, 0).is_err());
    let t = dir.join("trajectory.csv");
    let text = std::fs::read_to_string(&t).unwrap();
    let last = text.lines().last().unwrap().to_string();
    let mut fields: Vec<String> = last.split(',').map(String::from).collect();
    fields[2] = format!("{}", fields[2].parse::<f32>().unwrap() + 0.001);
    std::fs::write(&t, text.replace(&last, &fields.join(","))).unwrap();
    let e = mdb_orchestrator::replay::replay(&dir, 8).err().expect("a changed record is not replayed");
    assert!(e.to_string().contains("not the recorded episode"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}
