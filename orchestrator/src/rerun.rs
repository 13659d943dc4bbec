//! `orchestrator export-rerun RUN_DIR --out FILE.rrd`: a run, or chosen episodes of it, as a
//! [rerun](https://rerun.io) recording: the body and the legs of the robot at every
//! trajectory sample, the feet on the ground, the path and the cone, and the efficiency and
//! model-MSE curves on the same `life` timeline.
//!
//! Every episode is replayed exactly from the run directory ([`Record::replay`], which checks
//! the replay against the record), and the frames go as one JSON document (a temporary file) to
//! `tools/rerun/export_rrd.py`, which writes the `.rrd` with the rerun SDK (`pip install -r
//! tools/rerun/requirements.txt`; the same package has the viewer: `rerun FILE.rrd`). The Rust
//! SDK is not used: its newest release needs a newer rustc than ours, and the newest that builds
//! adds ≈ 10–13 min to a cold build (docs/measured.md).

use crate::error::Error;
use crate::replay::Record;
use serde::Serialize;
use std::io::Write as _;
use std::path::PathBuf;
use std::process::Command;

/// What `orchestrator export-rerun` was asked for.
#[derive(Debug, Clone)]
pub struct RerunOptions {
    pub run_dir: PathBuf,
    pub out: PathBuf,
    /// The episodes to export; empty: every iteration of the run.
    pub iterations: Vec<u64>,
    /// A Python with `rerun-sdk`, and the exporter script.
    pub python: PathBuf,
    pub script: PathBuf,
}

#[derive(Serialize)]
struct FrameDoc<'a> {
    t: f32,
    body: &'a [[f32; 3]; 8],
    legs: &'a [[[f32; 3]; 3]; 6],
    on_ground: &'a [bool; 6],
}

#[derive(Serialize)]
struct EpisodeDoc<'a> {
    iteration: u64,
    cone: [f32; 2],
    frames: Vec<FrameDoc<'a>>,
}

/// A curve point; NaN (no model yet) goes as `null` and is not logged.
#[derive(Serialize)]
struct CurveDoc {
    iteration: u64,
    efficiency: f32,
    world_model_mse: f32,
    internal_model_mse: f32,
}

#[derive(Serialize)]
struct Doc<'a> {
    title: String,
    task: &'static str,
    episodes: Vec<EpisodeDoc<'a>>,
    curves: Vec<CurveDoc>,
}

/// Replays the episodes and writes the recording; returns a line saying what was written.
pub fn export(o: &RerunOptions) -> Result<String, Error> {
    if !o.script.is_file() {
        return Err(Error::Usage(format!(
            "--script {}: no such file (run from the repository root, or pass the path of tools/rerun/export_rrd.py)",
            o.script.display()
        )));
    }
    let record = Record::load(&o.run_dir)?;
    let all: Vec<u64> = (1..=record.rows.len() as u64).collect();
    let wanted = if o.iterations.is_empty() { &all } else { &o.iterations };
    let replayed = wanted.iter().map(|&k| record.replay(k)).collect::<Result<Vec<_>, _>>()?;
    let doc = Doc {
        title: format!("{} ({})", o.run_dir.display(), record.cfg.task.name()),
        task: record.cfg.task.name(),
        episodes: replayed
            .iter()
            .map(|r| EpisodeDoc {
                iteration: r.iteration,
                cone: r.cone,
                frames: r
                    .frames
                    .iter()
                    .map(|f| FrameDoc { t: f.t, body: &f.body, legs: &f.legs, on_ground: &f.on_ground })
                    .collect(),
            })
            .collect(),
        curves: record
            .rows
            .iter()
            .map(|r| CurveDoc {
                iteration: r.iteration,
                efficiency: r.efficiency,
                world_model_mse: r.world_model_mse,
                internal_model_mse: r.internal_model_mse,
            })
            .collect(),
    };
    let frames: usize = doc.episodes.iter().map(|e| e.frames.len()).sum();
    // Through a file, not a pipe: a Python that fails at once must not take a write with it.
    let batch = std::env::temp_dir().join(format!("mdb-rerun-{}.json", std::process::id()));
    let written = std::fs::File::create(&batch).and_then(|f| {
        let mut w = std::io::BufWriter::new(f);
        serde_json::to_writer(&mut w, &doc).map_err(std::io::Error::from)?;
        w.flush()
    });
    let out = match written {
        Ok(()) => Command::new(&o.python)
            .arg(&o.script)
            .arg(&o.out)
            .arg(&batch)
            .output()
            .map_err(|e| Error::Usage(format!("--python {}: {e}", o.python.display()))),
        Err(source) => Err(crate::files::RunFileError::Io { path: batch.clone(), action: "write", source }.into()),
    };
    let _ = std::fs::remove_file(&batch);
    let out = out?;
    if !out.status.success() {
        return Err(Error::Internal(format!(
            "the rerun exporter ({} {}) failed ({}): {}",
            o.python.display(),
            o.script.display(),
            out.status,
            String::from_utf8_lossy(&out.stderr).trim()
        )));
    }
    Ok(format!(
        "wrote {}: {} episodes replayed exactly ({frames} frames), {} curve points; open it with `rerun {}`",
        o.out.display(),
        doc.episodes.len(),
        doc.curves.len(),
        o.out.display()
    ))
}
