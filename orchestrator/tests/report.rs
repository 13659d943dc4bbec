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
    let summary = up(&o).expect("the life runs");
    assert_eq!(summary["iterations"], iterations);
    assert!(summary["report"].is_string(), "up draws the report: {summary}");
    dir
}

fn assert_figure(dir: &std::path::Path, name: &str) {
    let p = dir.join("figures").join(format!("{name}.svg"));
    let svg = std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    assert!(
        svg.len() > 2000 && svg.contains("<svg") && svg.contains("polyline") || svg.contains("<rect"),
        "{name} looks empty"
    );
    let png = std::fs::read(dir.join("figures").join(format!("{name}.png"))).expect("a PNG beside the SVG");
    assert!(png.starts_with(b"\x89PNG") && png.len() > 5000, "{name}.png looks empty ({} bytes)", png.len());
    let md = std::fs::read_to_string(dir.join("report.md")).unwrap();
    assert!(md.contains(&format!("figures/{name}.svg")), "report.md embeds {name}");
    assert!(md.contains(&format!("figures/{name}.png")), "report.md links {name}.png");
}

#[test]
fn a_walk_report_has_figures_4_to_7_and_its_headline_numbers() {
    let dir = life(Task::Walk, 30, "walk");
    for f in ["fig4_world_model_mse", "fig5_efficiency", "fig6_phases_early", "fig7_phases_final"] {
        assert_figure(&dir, f);
    }
    let h = mdb_orchestrator::report::report(&dir).unwrap();
    assert!(h["world_model_mse_at"]["50"].is_null(), "no iteration 50 in a 30-iteration life");
    assert!(h["final_gait_class"].as_str().is_some_and(|c| !c.is_empty()));
    assert_eq!(h["final_phases"].as_array().map(Vec::len), Some(6));
    let md = std::fs::read_to_string(dir.join("report.md")).unwrap();
    assert!(md.contains("final gait class"));
    assert!(md.contains("share of the 2 cores"), "the CPU table is in the report");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_turn_report_has_figures_8_to_10_and_counts_cones() {
    let dir = life(Task::Turn, 60, "turn");
    for f in ["fig8_world_model_mse", "fig9_paths_early", "fig10_paths_late"] {
        assert_figure(&dir, f);
    }
    let h = mdb_orchestrator::report::report(&dir).unwrap();
    let windows = h["cones_per_100_iterations"].as_array().unwrap();
    assert_eq!(windows.len(), 1);
    assert!(
        windows[0]["reached"].as_u64().unwrap() + windows[0]["lost"].as_u64().unwrap() > 0,
        "60 bouts move some cone"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
