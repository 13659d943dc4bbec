//! The rerun export (`orchestrator export-rerun`) round-trips: the recording, read back with
//! the rerun SDK, holds every replayed frame where the run recorded the robot, each episode's
//! cone, and the run's curves.
//!
//! It needs a Python with rerun-sdk (`pip install -r tools/rerun/requirements.txt`), named by
//! `MDB_RERUN_PYTHON`, so it is ignored by default; `.ci/run` makes that Python and runs it
//! with `--ignored`.

use mdb_tests::*;
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;

fn python() -> PathBuf {
    PathBuf::from(
        std::env::var_os("MDB_RERUN_PYTHON")
            .expect("MDB_RERUN_PYTHON must name a Python with rerun-sdk (pip install -r tools/rerun/requirements.txt)"),
    )
}

fn script() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../tools/rerun/export_rrd.py")
}

fn export(run: &Path, out: &Path, extra: &[&str]) -> std::process::Output {
    Command::new(bin("orchestrator"))
        .arg("export-rerun")
        .arg(run)
        .arg("--out")
        .arg(out)
        .arg("--python")
        .arg(python())
        .arg("--script")
        .arg(script())
        .args(extra)
        .output()
        .expect("orchestrator runs")
}

/// What the recording holds, per entity, as the rerun SDK reads it back.
fn summary(rrd: &Path) -> Value {
    let out = Command::new(python()).arg(script()).arg("--summary").arg(rrd).output().expect("python runs");
    assert!(out.status.success(), "summary failed: {}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).unwrap()
}

fn floats(v: &Value) -> Vec<f64> {
    v.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect()
}

#[test]
#[ignore = "needs a Python with rerun-sdk in MDB_RERUN_PYTHON; .ci/run runs it"]
fn a_run_exported_to_rerun_reads_back_frame_for_frame() {
    let dir = scratch("rerun");
    // The turn task: the cone moves and an episode ends early at the cone, so episodes differ.
    assert_ok(&up(&dir, &["--task", "turn", "--iterations", "6", "--seed", "3", "--in-process"]));
    let rrd = dir.join("run.rrd");
    assert_ok(&export(&dir, &rrd, &[]));
    let s = summary(&rrd);

    let (th, trows) = csv(&dir.join("trajectory.csv"));
    let t_it: Vec<u64> = column(&th, &trows, "iteration").iter().map(|v| v.parse().unwrap()).collect();
    let t_x: Vec<f64> = column(&th, &trows, "x").iter().map(|v| v.parse().unwrap()).collect();
    let t_y: Vec<f64> = column(&th, &trows, "y").iter().map(|v| v.parse().unwrap()).collect();
    let body = &s["/world/robot/body"];
    assert_eq!(body["rows"].as_u64().unwrap() as usize, trows.len(), "one body pose per trajectory sample");
    let b_it: Vec<u64> = body["iteration"].as_array().unwrap().iter().map(|v| v.as_u64().unwrap()).collect();
    assert_eq!(b_it, t_it, "the frames are the run's episodes, in order");
    // Each pose's box (12 edges, each corner in 3 of them) is centred where the run says the robot was.
    for (i, strips) in body["points"].as_array().unwrap().iter().enumerate() {
        let edges = strips.as_array().unwrap();
        assert_eq!(edges.len(), 12, "frame {i}: the body's 12 edges");
        let (mut cx, mut cy) = (0.0, 0.0);
        for p in edges.iter().flat_map(|e| e.as_array().unwrap()) {
            cx += p[0].as_f64().unwrap() / 24.0;
            cy += p[1].as_f64().unwrap() / 24.0;
        }
        assert!(
            (cx - t_x[i]).abs() < 1e-4 && (cy - t_y[i]).abs() < 1e-4,
            "frame {i}: ({cx}, {cy}) vs ({}, {})",
            t_x[i],
            t_y[i]
        );
    }
    for e in ["/world/robot/legs", "/world/robot/feet"] {
        assert_eq!(s[e]["rows"].as_u64().unwrap() as usize, trows.len(), "{e}");
        assert!(s[e]["points"].as_array().unwrap().iter().all(|p| p.as_array().unwrap().len() == 6), "{e}: six legs");
    }

    let (h, rows) = csv(&dir.join("iterations.csv"));
    let parse = |name: &str| -> Vec<f64> { column(&h, &rows, name).iter().map(|v| v.parse().unwrap()).collect() };
    let eff = floats(&s["/curves/efficiency"]["scalars"]);
    assert_eq!(eff.len(), rows.len());
    for (a, b) in eff.iter().zip(parse("efficiency")) {
        assert!((a - b).abs() <= 1e-6 * b.abs().max(1.0), "efficiency {a} vs {b}");
    }
    let mse = floats(&s["/curves/world_model_mse"]["scalars"]);
    let recorded: Vec<f64> = parse("world_model_mse").into_iter().filter(|v| v.is_finite()).collect();
    assert_eq!(mse.len(), recorded.len());
    // The curves sit at the end of their episode on the robot's timeline.
    let life = floats(&s["/curves/efficiency"]["life"]);
    let body_life = floats(&body["life"]);
    for (k, at) in life.iter().enumerate() {
        let last = b_it.iter().rposition(|&it| it == k as u64 + 1).unwrap();
        assert!(
            (at - body_life[last]).abs() < 1e-3,
            "iteration {}: curve at {at}, its last frame at {}",
            k + 1,
            body_life[last]
        );
    }
    let cones = s["/world/cone"]["points"].as_array().unwrap();
    assert_eq!(cones.len(), rows.len());
    for (c, (x, y)) in cones.iter().zip(parse("cone_x").into_iter().zip(parse("cone_y"))) {
        let p = &c[0];
        assert!(
            (p[0].as_f64().unwrap() - x).abs() < 1e-5 && (p[1].as_f64().unwrap() - y).abs() < 1e-5,
            "cone {c} vs ({x}, {y})"
        );
    }

    // Chosen episodes only; an iteration the run does not have is refused, naming the range.
    let some = dir.join("some.rrd");
    assert_ok(&export(&dir, &some, &["--iteration", "2", "--iteration", "5"]));
    let s = summary(&some);
    let mut its: Vec<u64> =
        s["/world/robot/body"]["iteration"].as_array().unwrap().iter().map(|v| v.as_u64().unwrap()).collect();
    its.dedup();
    assert_eq!(its, [2, 5]);
    let bad = export(&dir, &dir.join("bad.rrd"), &["--iteration", "7"]);
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("the run has iterations 1..=6"), "{bad:?}");
    assert!(!dir.join("bad.rrd").exists(), "nothing written");
    let _ = std::fs::remove_dir_all(&dir);
}
