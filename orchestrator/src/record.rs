//! The run directory: plain files a researcher opens in pandas.
//!
//! | file | content |
//! |---|---|
//! | `config.toml` | the effective experiment |
//! | `run.json` | transport, prefix, orchestrator pid, start time (for `status` and `down`) |
//! | `iterations.csv` | one row per iteration (see [`Row`]) |
//! | `trajectory.csv` | iteration, time, x, y, heading of every episode |
//! | `timings.csv` | wall-clock timings per iteration (kept out of `iterations.csv`, which is deterministic) |
//! | `processes.csv` | CPU and memory samples per process |
//! | `events.jsonl` | starts, stops, restarts, warnings |
//! | `status.json` | the live state of every role, rewritten every second |
//! | `summary.json` | the headline numbers, written at the end |
//! | `logs/ROLE.log` | what each child printed |

use mdb_experiment::Config;
use mdb_wire::messages::{ActionPerceptionPair, CurrentModel, CurrentStrategy, EpisodeReport};
use serde_json::{json, Value};
use std::fs::{File, OpenOptions};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Everything the cycle produced about one iteration.
#[derive(Debug, Clone, Default)]
pub struct Row {
    pub pair: Option<ActionPerceptionPair>,
    pub episode: Option<Box<EpisodeReport>>,
    pub strategy: Option<CurrentStrategy>,
    pub world: Option<CurrentModel>,
    pub internal: Option<CurrentModel>,
}

impl Row {
    /// Whether every message of the iteration is in (the baselines send no models).
    pub fn complete(&self, models: bool) -> bool {
        self.pair.is_some()
            && self.episode.is_some()
            && self.strategy.is_some()
            && (!models || (self.world.is_some() && self.internal.is_some()))
    }
}

pub struct Recorder {
    pub dir: PathBuf,
    cfg: Config,
    iterations: BufWriter<File>,
    trajectory: BufWriter<File>,
    timings: BufWriter<File>,
    processes: BufWriter<File>,
    events: BufWriter<File>,
    started: Instant,
    /// Efficiency and strategy genes of every iteration written so far.
    pub efficiencies: Vec<f32>,
    pub last_genes: Vec<f32>,
    pub last_world_mse: f32,
    pub rows: u64,
}

fn create(dir: &Path, name: &str) -> Result<BufWriter<File>, String> {
    let p = dir.join(name);
    File::create(&p).map(BufWriter::new).map_err(|e| format!("cannot create {}: {e}", p.display()))
}

/// `f32` as the shortest text that reads back to the same bits (deterministic across runs).
fn f(v: f32) -> String {
    format!("{v}")
}

impl Recorder {
    /// Creates the run directory `dir` (which must not hold a run already) and its files.
    pub fn create(dir: &Path, cfg: &Config, run_info: &Value) -> Result<Self, String> {
        if dir.join("iterations.csv").exists() {
            return Err(format!("{} already holds a run; choose another --run-dir", dir.display()));
        }
        std::fs::create_dir_all(dir.join("logs"))
            .map_err(|e| format!("cannot create run directory {}: {e}", dir.display()))?;
        std::fs::write(dir.join("config.toml"), cfg.to_toml())
            .map_err(|e| format!("cannot write {}: {e}", dir.join("config.toml").display()))?;
        std::fs::write(dir.join("run.json"), serde_json::to_string_pretty(run_info).unwrap_or_default())
            .map_err(|e| format!("cannot write {}: {e}", dir.join("run.json").display()))?;
        let mut iterations = create(dir, "iterations.csv")?;
        let mut header = vec![
            "iteration",
            "efficiency",
            "world_model_mse",
            "internal_model_mse",
            "predicted_internal_state",
            "internal_state",
        ]
        .into_iter()
        .map(String::from)
        .collect::<Vec<_>>();
        header.extend(cfg.task.gene_names().iter().map(|s| s.to_string()));
        header.extend(cfg.task.sensed_names().iter().map(|s| format!("{s}_before")));
        header.extend(cfg.task.sensed_names().iter().map(|s| format!("{s}_after")));
        header.extend(
            [
                "stale",
                "distance_to_cone",
                "cone_x",
                "cone_y",
                "cone_event",
                "max_tilt_deg",
                "world_model_generation",
                "internal_model_generation",
            ]
            .iter()
            .map(|s| s.to_string()),
        );
        let w = |e: std::io::Error| format!("cannot write to {}: {e}", dir.display());
        writeln!(iterations, "{}", header.join(",")).map_err(w)?;
        let mut trajectory = create(dir, "trajectory.csv")?;
        writeln!(trajectory, "iteration,time,x,y,heading").map_err(w)?;
        let mut timings = create(dir, "timings.csv")?;
        writeln!(timings, "iteration,wall_seconds,physics_seconds").map_err(w)?;
        let mut processes = create(dir, "processes.csv")?;
        writeln!(processes, "time_s,role,pid,start_ticks,cpu_seconds,cpu_percent,rss_mb").map_err(w)?;
        let events = BufWriter::new(
            OpenOptions::new()
                .create(true)
                .append(true)
                .open(dir.join("events.jsonl"))
                .map_err(|e| format!("cannot create events.jsonl: {e}"))?,
        );
        Ok(Self {
            dir: dir.to_path_buf(),
            cfg: cfg.clone(),
            iterations,
            trajectory,
            timings,
            processes,
            events,
            started: Instant::now(),
            efficiencies: Vec::new(),
            last_genes: Vec::new(),
            last_world_mse: f32::NAN,
            rows: 0,
        })
    }

    /// Reopens the run directory `dir` of an interrupted run to go on recording it: the files
    /// are appended to, and what the summary needs is read back from `iterations.csv`.
    pub fn resume(dir: &Path, cfg: &Config, run_info: &Value) -> Result<Self, String> {
        let csv = dir.join("iterations.csv");
        let text = std::fs::read_to_string(&csv).map_err(|e| format!("cannot resume {}: {e}", csv.display()))?;
        let mut lines = text.lines();
        let header: Vec<&str> = lines.next().unwrap_or_default().split(',').collect();
        let genes: Vec<usize> =
            cfg.task.gene_names().iter().filter_map(|g| header.iter().position(|h| h == g)).collect();
        if header.get(1) != Some(&"efficiency") || genes.len() != cfg.task.n_genes() {
            return Err(format!("{} is not the record of a {} run", csv.display(), cfg.task.name()));
        }
        let mse_col = header.iter().position(|h| *h == "world_model_mse");
        let (mut efficiencies, mut last_genes, mut last_world_mse, mut rows) = (Vec::new(), Vec::new(), f32::NAN, 0u64);
        for (n, line) in lines.enumerate() {
            let cols: Vec<&str> = line.split(',').collect();
            let num = |i: usize| cols.get(i).and_then(|v| v.parse::<f32>().ok());
            if cols.first().and_then(|v| v.parse::<u64>().ok()) != Some(n as u64 + 1) {
                return Err(format!("{} line {}: iterations must run 1, 2, 3, ...", csv.display(), n + 2));
            }
            efficiencies.push(num(1).unwrap_or(f32::NAN));
            last_genes = genes.iter().map(|&i| num(i).unwrap_or(f32::NAN)).collect();
            last_world_mse = mse_col.and_then(num).unwrap_or(f32::NAN);
            rows += 1;
        }
        std::fs::write(dir.join("run.json"), serde_json::to_string_pretty(run_info).unwrap_or_default())
            .map_err(|e| format!("cannot write {}: {e}", dir.join("run.json").display()))?;
        let append = |name: &str| -> Result<BufWriter<File>, String> {
            let p = dir.join(name);
            OpenOptions::new()
                .create(true)
                .append(true)
                .open(&p)
                .map(BufWriter::new)
                .map_err(|e| format!("cannot open {}: {e}", p.display()))
        };
        Ok(Self {
            dir: dir.to_path_buf(),
            cfg: cfg.clone(),
            iterations: append("iterations.csv")?,
            trajectory: append("trajectory.csv")?,
            timings: append("timings.csv")?,
            processes: append("processes.csv")?,
            events: append("events.jsonl")?,
            started: Instant::now(),
            efficiencies,
            last_genes,
            last_world_mse,
            rows,
        })
    }

    pub fn elapsed(&self) -> f64 {
        self.started.elapsed().as_secs_f64()
    }

    /// Appends one event to `events.jsonl` (and flushes: events matter most when things break).
    pub fn event(&mut self, kind: &str, mut detail: Value) {
        if let Value::Object(m) = &mut detail {
            m.insert("t".into(), json!((self.elapsed() * 1000.0).round() / 1000.0));
            let unix = std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map(|d| d.as_secs_f64())
                .unwrap_or(0.0);
            m.insert("unix".into(), json!(unix));
            m.insert("event".into(), json!(kind));
        }
        let _ = writeln!(self.events, "{detail}");
        let _ = self.events.flush();
    }

    /// Writes a complete row of iteration `k`.
    pub fn row(&mut self, k: u64, r: &Row) -> Result<(), String> {
        let (Some(p), Some(ep), Some(s)) = (&r.pair, &r.episode, &r.strategy) else {
            return Err(format!("iteration {k} is incomplete"));
        };
        // A baseline has no models: their columns are NaN and generation 0.
        let (wm_mse, wm_gen) = r.world.as_ref().map_or((f32::NAN, 0), |m| (m.mse, m.generation));
        let (im_mse, im_gen) = r.internal.as_ref().map_or((f32::NAN, 0), |m| (m.mse, m.generation));
        let mut cols = vec![
            k.to_string(),
            f(ep.efficiency),
            f(wm_mse),
            f(im_mse),
            f(s.predicted_internal_state),
            f(p.internal_state),
        ];
        cols.extend(p.genes().iter().map(|g| f(*g)));
        cols.extend(p.before().iter().map(|g| f(*g)));
        cols.extend(p.after().iter().map(|g| f(*g)));
        cols.extend([
            p.stale.to_string(),
            f(ep.distance_to_cone),
            f(ep.cone_x),
            f(ep.cone_y),
            ["none", "reached", "lost"][ep.cone_event.min(2) as usize].to_string(),
            f(ep.max_tilt_deg),
            wm_gen.to_string(),
            im_gen.to_string(),
        ]);
        let w = |e: std::io::Error| format!("cannot write to {}: {e}", self.dir.display());
        writeln!(self.iterations, "{}", cols.join(",")).map_err(w)?;
        for t in ep.trajectory() {
            writeln!(self.trajectory, "{k},{},{},{},{}", f(t[0]), f(t[1]), f(t[2]), f(t[3])).map_err(w)?;
        }
        writeln!(self.timings, "{k},{:.4},{:.5}", self.elapsed(), ep.physics_seconds).map_err(w)?;
        self.iterations.flush().map_err(w)?;
        self.efficiencies.push(ep.efficiency);
        self.last_genes = p.genes().to_vec();
        self.last_world_mse = wm_mse;
        self.rows += 1;
        Ok(())
    }

    pub fn process_sample(&mut self, role: &str, s: &crate::procs::Sample, cpu_percent: f64) {
        let _ = writeln!(
            self.processes,
            "{:.2},{role},{},{},{:.3},{:.1},{:.2}",
            self.elapsed(),
            s.pid,
            s.start_ticks,
            s.cpu_seconds,
            cpu_percent,
            s.rss_mb
        );
    }

    pub fn write_status(&self, status: &Value) {
        let tmp = self.dir.join("status.json.tmp");
        if std::fs::write(&tmp, serde_json::to_string_pretty(status).unwrap_or_default()).is_ok() {
            let _ = std::fs::rename(&tmp, self.dir.join("status.json"));
        }
    }

    /// The first iteration after which the median efficiency of every sliding window of 20
    /// stays ≥ 0.9 (issue #5's headline), if any.
    pub fn settled_at(&self, threshold: f32, window: usize) -> Option<u64> {
        settled_at(&self.efficiencies, threshold, window)
    }

    pub fn finish(&mut self, extra: Value) -> Result<Value, String> {
        let _ = self.iterations.flush();
        let _ = self.trajectory.flush();
        let _ = self.timings.flush();
        let _ = self.processes.flush();
        let n = self.efficiencies.len();
        let tail = &self.efficiencies[n.saturating_sub(20)..];
        let mut sorted = tail.to_vec();
        sorted.sort_by(f32::total_cmp);
        let final_eff = sorted.get(sorted.len() / 2).copied().unwrap_or(f32::NAN);
        let gait_class = match (self.cfg.task, <[f32; 6]>::try_from(self.last_genes.as_slice())) {
            (mdb_wire::Task::Walk, Ok(p)) => json!(mdb_environment::gait::classify(&p, 0.5)),
            _ => Value::Null,
        };
        let mut summary = json!({
            "task": self.cfg.task.name(),
            "seed": self.cfg.seed,
            "iterations": self.rows,
            "final_efficiency": final_eff,
            "final_efficiency_note": "median over the last 20 iterations",
            "last_efficiency": self.efficiencies.last(),
            "final_strategy": self.last_genes,
            "final_gait_class": gait_class,
            "efficiency_settled_at": self.settled_at(0.9, 20),
            "final_world_model_mse": self.last_world_mse,
            "wall_seconds": (self.elapsed() * 100.0).round() / 100.0,
            "run_dir": self.dir.display().to_string(),
        });
        if let (Value::Object(s), Value::Object(e)) = (&mut summary, extra) {
            s.extend(e);
        }
        std::fs::write(self.dir.join("summary.json"), serde_json::to_string_pretty(&summary).unwrap_or_default())
            .map_err(|e| format!("cannot write summary.json: {e}"))?;
        Ok(summary)
    }
}

/// The first iteration i (1-based) such that the median of every window of `window`
/// efficiencies starting at or after i is ≥ `threshold`.
pub fn settled_at(eff: &[f32], threshold: f32, window: usize) -> Option<u64> {
    if eff.len() < window || window == 0 {
        return None;
    }
    let medians: Vec<f32> = eff
        .windows(window)
        .map(|w| {
            let mut s = w.to_vec();
            s.sort_by(f32::total_cmp);
            s[s.len() / 2]
        })
        .collect();
    let mut first = None;
    for (i, m) in medians.iter().enumerate().rev() {
        if *m >= threshold {
            first = Some(i as u64 + 1);
        } else {
            break;
        }
    }
    first
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn settled_is_the_start_of_the_last_good_stretch() {
        let mut e = vec![0.2f32; 30];
        e.extend(vec![0.95f32; 40]);
        assert_eq!(settled_at(&e, 0.9, 20), Some(21));
        e.push(0.1);
        assert_eq!(settled_at(&e, 0.9, 20), Some(21), "one bad iteration does not move the median");
        assert_eq!(settled_at(&[0.1; 50], 0.9, 20), None);
    }
}
