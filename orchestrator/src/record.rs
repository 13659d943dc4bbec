//! The recorder: writes a run directory as the cycle goes (the files and their types are
//! [`crate::files`]); `config.toml` is the effective experiment, `logs/ROLE.log` what each
//! child printed.

use crate::error::Error;
use crate::files::{
    write_json, ConcurrentColumns, EventLine, IterationRow, LiveStatus, ProcessRow, ProcessTotal, RunEvent,
    RunFileError, RunInfo, Summary, TimingRow, TrajectoryRow,
};
use mdb_experiment::{Config, Cycle};
use mdb_wire::messages::{ActionPerceptionPair, ConeEvent, CurrentModel, CurrentStrategy, EpisodeReport};
use std::collections::BTreeMap;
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
    /// The concurrent cycle's columns.
    pub concurrent: Option<ConcurrentColumns>,
}

impl Row {
    /// The strategy recorded for iteration `k` when its own never came (a stale iteration, or
    /// one lost with a restarted evolver): the genes the pair applied, no prediction.
    pub fn unpredicted(k: u64, pair: &ActionPerceptionPair, generation: u64) -> CurrentStrategy {
        CurrentStrategy { generation, ..CurrentStrategy::new(k, pair.genes(), f32::NAN, 0, 0) }
    }

    /// Whether every message of the iteration that is awaited is in: the models only from
    /// the model evolvers that run (the baselines have none, and a role its policy let end
    /// sends no more).
    pub fn complete(&self, world: bool, internal: bool) -> bool {
        self.pair.is_some()
            && self.episode.is_some()
            && self.strategy.is_some()
            && (!world || self.world.is_some())
            && (!internal || self.internal.is_some())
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
    /// When the last row was written.
    last_row: f64,
    /// Efficiency and strategy genes of every iteration written so far.
    pub efficiencies: Vec<f32>,
    pub last_genes: Vec<f32>,
    pub last_world_mse: f32,
    pub rows: u64,
}

fn io<'a>(path: &'a Path, action: &'static str) -> impl FnOnce(std::io::Error) -> Error + 'a {
    move |source| Error::RunFile(RunFileError::Io { path: path.to_path_buf(), action, source })
}

fn create(dir: &Path, name: &str) -> Result<BufWriter<File>, Error> {
    let p = dir.join(name);
    File::create(&p).map(BufWriter::new).map_err(io(&p, "create"))
}

impl Recorder {
    /// Creates the run directory `dir` (which must not hold a run already) and its files.
    pub fn create(dir: &Path, cfg: &Config, info: &RunInfo) -> Result<Self, Error> {
        if dir.join("iterations.csv").exists() {
            return Err(Error::Usage(format!("{} already holds a run; choose another --run-dir", dir.display())));
        }
        std::fs::create_dir_all(dir.join("logs")).map_err(io(dir, "create the run directory"))?;
        let config = dir.join("config.toml");
        std::fs::write(&config, cfg.to_toml()).map_err(io(&config, "write"))?;
        write_json(&dir.join("run.json"), info)?;
        let mut iterations = create(dir, "iterations.csv")?;
        let p = dir.join("iterations.csv");
        let header = match cfg.cycle {
            Cycle::LockStep => IterationRow::header(cfg.task),
            Cycle::Concurrent => IterationRow::header_concurrent(cfg.task),
        };
        writeln!(iterations, "{}", header.join(",")).map_err(io(&p, "write"))?;
        let mut trajectory = create(dir, "trajectory.csv")?;
        writeln!(trajectory, "{}", TrajectoryRow::HEADER).map_err(io(&p, "write"))?;
        let mut timings = create(dir, "timings.csv")?;
        writeln!(timings, "{}", TimingRow::HEADER).map_err(io(&p, "write"))?;
        let mut processes = create(dir, "processes.csv")?;
        writeln!(processes, "{}", ProcessRow::HEADER).map_err(io(&p, "write"))?;
        let ev = dir.join("events.jsonl");
        let events = BufWriter::new(OpenOptions::new().create(true).append(true).open(&ev).map_err(io(&ev, "create"))?);
        Ok(Self {
            dir: dir.to_path_buf(),
            cfg: cfg.clone(),
            iterations,
            trajectory,
            timings,
            processes,
            events,
            started: Instant::now(),
            last_row: 0.0,
            efficiencies: Vec::new(),
            last_genes: Vec::new(),
            last_world_mse: f32::NAN,
            rows: 0,
        })
    }

    /// Reopens the run directory `dir` of an interrupted run to go on recording it: the files
    /// are appended to, and what the summary needs is read back from `iterations.csv`.
    pub fn resume(dir: &Path, cfg: &Config, info: &RunInfo) -> Result<Self, Error> {
        let csv = dir.join("iterations.csv");
        let (task, rows) = crate::files::read_iterations(&csv)?;
        if task != cfg.task {
            return Err(Error::Usage(format!("{} is not the record of a {} run", csv.display(), cfg.task.name())));
        }
        write_json(&dir.join("run.json"), info)?;
        let append = |name: &str| -> Result<BufWriter<File>, Error> {
            let p = dir.join(name);
            OpenOptions::new().create(true).append(true).open(&p).map(BufWriter::new).map_err(io(&p, "open"))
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
            last_row: 0.0,
            efficiencies: rows.iter().map(|r| r.efficiency).collect(),
            last_genes: rows.last().map(|r| r.genes.clone()).unwrap_or_default(),
            last_world_mse: rows.last().map_or(f32::NAN, |r| r.world_model_mse),
            rows: rows.len() as u64,
        })
    }

    pub fn elapsed(&self) -> f64 {
        self.started.elapsed().as_secs_f64()
    }

    /// Appends one event to `events.jsonl` (and flushes: events matter most when things break).
    pub fn event(&mut self, event: RunEvent) {
        let unix =
            std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_secs_f64()).unwrap_or(0.0);
        let line = EventLine { t: (self.elapsed() * 1000.0).round() / 1000.0, unix, event };
        if let Ok(text) = serde_json::to_string(&line) {
            let _ = writeln!(self.events, "{text}");
            let _ = self.events.flush();
        }
    }

    /// Writes a complete row of iteration `k`.
    pub fn row(&mut self, k: u64, r: &Row) -> Result<(), Error> {
        let (Some(p), Some(ep), Some(s)) = (&r.pair, &r.episode, &r.strategy) else {
            return Err(Error::Internal(format!("iteration {k} is incomplete")));
        };
        // A baseline has no models: their columns are NaN and generation 0.
        let (wm_mse, wm_gen) = r.world.as_ref().map_or((f32::NAN, 0), |m| (m.mse, m.generation));
        let (im_mse, im_gen) = r.internal.as_ref().map_or((f32::NAN, 0), |m| (m.mse, m.generation));
        let row = IterationRow {
            iteration: k,
            efficiency: ep.efficiency,
            world_model_mse: wm_mse,
            internal_model_mse: im_mse,
            predicted_internal_state: s.predicted_internal_state,
            internal_state: p.internal_state,
            genes: p.genes().to_vec(),
            before: p.before().to_vec(),
            after: p.after().to_vec(),
            stale: p.stale == 1,
            distance_to_cone: ep.distance_to_cone,
            cone_x: ep.cone_x,
            cone_y: ep.cone_y,
            cone_event: ep.event().unwrap_or(ConeEvent::None),
            max_tilt_deg: ep.max_tilt_deg,
            world_model_generation: wm_gen,
            internal_model_generation: im_gen,
            concurrent: r.concurrent,
        };
        let path = self.dir.join("iterations.csv");
        writeln!(self.iterations, "{}", row.to_line()).map_err(io(&path, "write"))?;
        for t in ep.trajectory() {
            let t = TrajectoryRow { iteration: k, time: t[0], x: t[1], y: t[2], heading: t[3] };
            writeln!(self.trajectory, "{}", t.to_line()).map_err(io(&path, "write"))?;
        }
        let elapsed = self.elapsed();
        let timing = TimingRow {
            iteration: k,
            elapsed_seconds: elapsed,
            wall_seconds: elapsed - self.last_row,
            physics_seconds: ep.physics_seconds as f64,
        };
        self.last_row = elapsed;
        writeln!(self.timings, "{}", timing.to_line()).map_err(io(&path, "write"))?;
        self.iterations.flush().map_err(io(&path, "write"))?;
        self.efficiencies.push(ep.efficiency);
        self.last_genes = p.genes().to_vec();
        self.last_world_mse = wm_mse;
        self.rows += 1;
        Ok(())
    }

    pub fn process_sample(&mut self, role: &str, s: &crate::procs::Sample, cpu_percent: f64) {
        let row = ProcessRow {
            time_s: self.elapsed(),
            role: role.to_string(),
            pid: s.pid,
            start_ticks: s.start_ticks,
            cpu_seconds: s.cpu_seconds,
            cpu_percent,
            rss_mb: s.rss_mb,
        };
        let _ = writeln!(self.processes, "{}", row.to_line());
    }

    /// Rewrites `status.json` (a failure to is not worth stopping a life for: it is said on
    /// the next write that works).
    pub fn write_status(&self, status: &LiveStatus) {
        let _ = write_json(&self.dir.join("status.json"), status);
    }

    /// Writes `summary.json` and returns it.
    pub fn finish(
        &mut self,
        transport: &str,
        interrupted: bool,
        processes: BTreeMap<String, ProcessTotal>,
        invalid_messages: BTreeMap<String, u64>,
    ) -> Result<Summary, Error> {
        let _ = self.iterations.flush();
        let _ = self.trajectory.flush();
        let _ = self.timings.flush();
        let _ = self.processes.flush();
        let n = self.efficiencies.len();
        let tail: Vec<f64> = self.efficiencies[n.saturating_sub(20)..].iter().map(|&e| e as f64).collect();
        let gait_class = match <[f32; 6]>::try_from(self.last_genes.as_slice()) {
            Ok(p) if self.cfg.task.walks() => Some(mdb_environment::gait::classify(&p, 0.5)),
            _ => None,
        };
        let effs: Vec<f64> = self.efficiencies.iter().map(|&e| e as f64).collect();
        let summary = Summary {
            task: self.cfg.task,
            seed: self.cfg.seed,
            iterations: self.rows,
            final_efficiency: mdb_experiment::stats::median(&tail),
            last_efficiency: self.efficiencies.last().map(|&e| e as f64),
            final_strategy: self.last_genes.clone(),
            final_gait_class: gait_class,
            efficiency_settled_at: crate::adapt::settled_at(&effs, 0.9, 20),
            final_world_model_mse: self.last_world_mse as f64,
            wall_seconds: (self.elapsed() * 100.0).round() / 100.0,
            run_dir: self.dir.display().to_string(),
            transport: transport.to_string(),
            interrupted,
            invalid_messages,
            processes,
        };
        write_json(&self.dir.join("summary.json"), &summary)?;
        Ok(summary)
    }
}
