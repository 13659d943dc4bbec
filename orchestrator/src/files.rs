//! The run directory's files, typed: each defined once here, with one writer and one reader,
//! used by `up`, `status`, `report`, `sweep`, `chaos`, `bench`, `compare` and `diagnose`.
//!
//! | file | type | written by |
//! |---|---|---|
//! | `run.json` | [`RunInfo`] | `up`, at the start |
//! | `status.json` | [`LiveStatus`] | the cycle, every second, and at the end |
//! | `summary.json` | [`Summary`] | the cycle, at the end |
//! | `report.json` | [`Headline`] | `report` |
//! | `events.jsonl` | [`EventLine`] ([`RunEvent`]) | everyone in the orchestrator, as things happen |
//! | `iterations.csv` | [`IterationRow`] | the recorder: one row per iteration, deterministic |
//! | `trajectory.csv` | [`TrajectoryRow`] | the recorder: (iteration, t, x, y, heading) at 10 Hz |
//! | `timings.csv` | [`TimingRow`] | the recorder: wall-clock times per iteration |
//! | `processes.csv` | [`ProcessRow`] | the cycle: CPU and memory samples per process |
//!
//! Units: seconds (s), metres (m), radians unless a column says `_deg`; MB = 2^20 bytes.

use crate::adapt::Adaptation;
use mdb_wire::messages::ConeEvent;
use mdb_wire::Task;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};

/// A run file that cannot be read, parsed or written: which file, and what was wrong.
#[derive(Debug)]
pub enum RunFileError {
    Io {
        path: PathBuf,
        action: &'static str,
        source: std::io::Error,
    },
    Json {
        path: PathBuf,
        source: serde_json::Error,
    },
    /// A CSV file whose header or a row is not what its type says.
    Csv {
        path: PathBuf,
        line: usize,
        problem: String,
    },
}

impl fmt::Display for RunFileError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Io { path, action, source } => write!(f, "cannot {action} {}: {source}", path.display()),
            Self::Json { path, source } => write!(f, "{} is not what it should be: {source}", path.display()),
            Self::Csv { path, line, problem } => write!(f, "{} line {line}: {problem}", path.display()),
        }
    }
}

impl std::error::Error for RunFileError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Io { source, .. } => Some(source),
            Self::Json { source, .. } => Some(source),
            Self::Csv { .. } => None,
        }
    }
}

fn io<'a>(path: &'a Path, action: &'static str) -> impl FnOnce(std::io::Error) -> RunFileError + 'a {
    move |source| RunFileError::Io { path: path.to_path_buf(), action, source }
}

/// Reads a JSON run file.
pub fn read_json<T: DeserializeOwned>(path: &Path) -> Result<T, RunFileError> {
    let text = std::fs::read_to_string(path).map_err(io(path, "read"))?;
    serde_json::from_str(&text).map_err(|source| RunFileError::Json { path: path.to_path_buf(), source })
}

/// Writes a JSON run file whole (a temporary file renamed into place: a reader never sees
/// half of it).
pub fn write_json<T: Serialize>(path: &Path, value: &T) -> Result<(), RunFileError> {
    let text = serde_json::to_string_pretty(value)
        .map_err(|source| RunFileError::Json { path: path.to_path_buf(), source })?;
    let tmp = path.with_extension("json.tmp");
    std::fs::write(&tmp, text).map_err(io(path, "write"))?;
    std::fs::rename(&tmp, path).map_err(io(path, "write"))
}

/// `run.json`: what `status` and `down` need to find a run's processes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunInfo {
    /// `ipc` (processes) or `local` (threads, `--in-process`).
    pub transport: String,
    /// The run's iceoryx2 prefix.
    pub prefix: String,
    pub orchestrator_pid: u32,
    /// Local time, `YYYYMMDD-HHMMSS`.
    pub started: String,
    pub task: Task,
    pub seed: u64,
    pub iterations: u64,
}

/// What a run is doing, as `status.json` says.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RunState {
    Running,
    /// Every planned iteration is recorded.
    Finished,
    /// Stopped before the end (Ctrl-C, `down`, an error): resumable with `up --resume`.
    Interrupted,
}

/// `status.json`: the live state of every role, rewritten every second.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LiveStatus {
    pub state: RunState,
    pub task: Task,
    pub seed: u64,
    pub transport: String,
    pub prefix: String,
    pub orchestrator_pid: u32,
    pub run_dir: String,
    /// Iterations recorded so far, of `of`.
    pub iterations: u64,
    pub of: u64,
    pub elapsed_seconds: f64,
    pub roles: Vec<RoleStatus>,
}

/// One role in [`LiveStatus`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RoleStatus {
    pub role: String,
    /// Process id, or thread id in-process.
    pub pid: u32,
    /// `starting`, or the role's last [`mdb_wire::messages::RoleState`] name; `hung` when the
    /// watchdog gave up on it; `gone` when its policy let it end.
    pub state: String,
    pub restarts: u32,
    /// % of one core over the last second.
    pub cpu_percent: Option<f64>,
    pub rss_mb: Option<f64>,
    pub iteration: Option<u64>,
    pub generation: Option<u64>,
    pub waiting_on: Vec<String>,
    pub invalid_messages: Option<u64>,
    /// The host of [hosts] it runs on; absent: the orchestrator's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub host: Option<String>,
}

/// CPU and memory of one process over a whole run (in [`Summary`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ProcessTotal {
    /// User + system CPU time of every process that played the role (restarts included).
    pub cpu_seconds: f64,
    /// Peak resident memory of any process that played the role (none for a thread).
    pub peak_rss_mb: Option<f64>,
}

/// `summary.json`: the headline numbers, written at the end of `up`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub task: Task,
    pub seed: u64,
    /// Iterations recorded.
    pub iterations: u64,
    /// Median efficiency of the last 20 iterations.
    #[serde(deserialize_with = "nan_if_null")]
    pub final_efficiency: f64,
    pub last_efficiency: Option<f64>,
    pub final_strategy: Vec<f32>,
    pub final_gait_class: Option<String>,
    /// First iteration after which every 20-iteration median efficiency is ≥ 0.9.
    pub efficiency_settled_at: Option<u64>,
    /// NaN (`null` in the file) in the modes without models.
    #[serde(deserialize_with = "nan_if_null")]
    pub final_world_model_mse: f64,
    pub wall_seconds: f64,
    pub run_dir: String,
    pub transport: String,
    pub interrupted: bool,
    pub processes: BTreeMap<String, ProcessTotal>,
    /// Messages dropped because they failed validation (NaN, out of range, another
    /// process's garbage), by the role that received them, the orchestrator included.
    #[serde(default)]
    pub invalid_messages: BTreeMap<String, u64>,
}

/// JSON has no NaN: serde_json writes one as `null`, and this reads `null` back as NaN (a
/// baseline's summary, with no world model, could not be read back, so `sweep` took its
/// finished lives for unfinished ones).
fn nan_if_null<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

/// Cones reached and lost in a window of iterations (turn task), in [`Headline`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ConeWindow {
    pub from: u64,
    pub to: u64,
    pub reached: u64,
    pub lost: u64,
}

/// `report.json`: the numbers of `report.md`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Headline {
    pub iterations: u64,
    pub mode: String,
    pub efficiency_settled_at: Option<u64>,
    pub first_reached_0_9: Option<u64>,
    /// The world model's MSE at iterations 50, 100, 180, 300 (the keys).
    pub world_model_mse_at: BTreeMap<String, Option<f64>>,
    pub adaptation: Vec<Adaptation>,
    pub final_gait_class: Option<String>,
    pub final_phases: Option<[f64; 6]>,
    pub cones_per_100_iterations: Option<Vec<ConeWindow>>,
    pub late_cones_reached_share: Option<f64>,
}

/// Something that happened to a run (`events.jsonl`, one JSON object a line).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "event", rename_all = "kebab-case")]
pub enum RunEvent {
    /// A role was started (a process, or a thread in-process).
    Start {
        role: String,
        pid: Option<u32>,
        restarts: u32,
        log: Option<String>,
    },
    /// A role was started again after it ended.
    Restart {
        role: String,
        pid: u32,
        restarts: u32,
        log: String,
    },
    /// A role's first status came in.
    Ready {
        role: String,
        pid: u32,
    },
    /// The orchestrator told the roles to run.
    Run {
        iterations: u64,
        transport: String,
    },
    /// A restarted role reported: it is back in the cycle.
    Rejoined {
        role: String,
        pid: u32,
        iteration: u64,
    },
    /// A role has waited longer than the peer timeout.
    PeerLate {
        role: String,
        waiting_on: Vec<String>,
        iteration: u64,
    },
    /// A role made no progress for the watchdog's time while its peers waited on it.
    Hung {
        role: String,
        pid: u32,
        iteration: u64,
        silent_seconds: f64,
    },
    /// A role's process ended (`status`) or thread stopped (`why`).
    Exit {
        role: String,
        pid: Option<u32>,
        status: String,
    },
    /// A restart waits for its backoff.
    Backoff {
        role: String,
        delay_s: f64,
        cleaned_nodes: usize,
    },
    /// A role ended and its policy does not restart it.
    Gone {
        role: String,
        policy: String,
    },
    /// A role did not exit after `Shutdown` and was killed, or a thread was left behind.
    Killed {
        role: String,
        pid: Option<u32>,
        why: String,
    },
    /// A stopped run was continued from its checkpoints.
    Resume {
        from_iteration: u64,
    },
    /// What a run whose orchestrator died left in shared memory was removed.
    Cleaned {
        prefix: String,
        why: String,
    },
    /// Ctrl-C or `down`.
    Interrupted {
        at_iteration: u64,
    },
    /// The cycle ended.
    Stopped {
        iterations: u64,
        interrupted: bool,
    },
    /// The run's shared-memory files were removed.
    Cleanup {
        removed_files: usize,
    },
    Error {
        message: String,
    },
    /// The agent of a host of `[hosts]` is gone, and its roles with it.
    HostLost {
        host: String,
    },
    /// The agent answered again: its roles resume from their checkpoints there.
    HostBack {
        host: String,
        pids: Vec<(String, u32)>,
    },
}

impl RunEvent {
    /// The role the event is about, if any.
    pub fn role(&self) -> Option<&str> {
        match self {
            Self::Start { role, .. }
            | Self::Restart { role, .. }
            | Self::Ready { role, .. }
            | Self::Rejoined { role, .. }
            | Self::PeerLate { role, .. }
            | Self::Hung { role, .. }
            | Self::Exit { role, .. }
            | Self::Backoff { role, .. }
            | Self::Gone { role, .. }
            | Self::Killed { role, .. } => Some(role),
            _ => None,
        }
    }
}

/// A line of `events.jsonl`: seconds since the orchestrator started (`t`), the Unix time, and
/// the event.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EventLine {
    pub t: f64,
    pub unix: f64,
    #[serde(flatten)]
    pub event: RunEvent,
}

/// Every event of a run, in order (a torn last line is left out).
pub fn read_events(path: &Path) -> Result<Vec<EventLine>, RunFileError> {
    let text = std::fs::read_to_string(path).map_err(io(path, "read"))?;
    let lines: Vec<&str> = text.lines().collect();
    let mut out = Vec::with_capacity(lines.len());
    for (i, l) in lines.iter().enumerate() {
        match serde_json::from_str(l) {
            Ok(e) => out.push(e),
            Err(_) if i + 1 == lines.len() => {}
            Err(source) => return Err(RunFileError::Json { path: path.to_path_buf(), source }),
        }
    }
    Ok(out)
}

/// `f32` as the shortest text that reads back to the same bits (deterministic across runs).
fn f(v: f32) -> String {
    format!("{v}")
}

/// A CSV file's rows as text: the header and the cells.
struct Csv {
    path: PathBuf,
    header: Vec<String>,
    rows: Vec<Vec<String>>,
}

impl Csv {
    fn read(path: &Path) -> Result<Self, RunFileError> {
        let text = std::fs::read_to_string(path).map_err(io(path, "read"))?;
        let mut lines = text.lines();
        let header = lines
            .next()
            .ok_or_else(|| RunFileError::Csv { path: path.to_path_buf(), line: 1, problem: "empty file".into() })?
            .split(',')
            .map(String::from)
            .collect();
        let rows = lines.map(|l| l.split(',').map(String::from).collect()).collect();
        Ok(Self { path: path.to_path_buf(), header, rows })
    }
    fn bad(&self, line: usize, problem: impl Into<String>) -> RunFileError {
        RunFileError::Csv { path: self.path.clone(), line, problem: problem.into() }
    }
    fn expect_header(&self, want: &[String]) -> Result<(), RunFileError> {
        if self.header != want {
            return Err(self.bad(1, format!("header is {:?}, expected {want:?}", self.header)));
        }
        Ok(())
    }
    /// Cell `col` of data row `r` parsed as `T`.
    fn cell<T: std::str::FromStr>(&self, r: usize, col: usize) -> Result<T, RunFileError> {
        let text = self.rows[r].get(col).ok_or_else(|| self.bad(r + 2, format!("no column {}", col + 1)))?;
        text.parse().map_err(|_| self.bad(r + 2, format!("column `{}` = `{text}` is not a number", self.header[col])))
    }
}

/// One row of `iterations.csv`: what the cycle produced in one iteration. Deterministic: the
/// same seed gives the same rows, byte for byte, over any transport and across restarts.
#[derive(Debug, Clone, PartialEq)]
pub struct IterationRow {
    pub iteration: u64,
    /// Sec. 4.2's efficiency of the episode (reporting only: the mechanism never sees it).
    pub efficiency: f32,
    /// MSE of the current world model on its short-term memory (network units; NaN without models).
    pub world_model_mse: f32,
    pub internal_model_mse: f32,
    /// The internal state the models predicted for the applied strategy, and the one obtained.
    pub predicted_internal_state: f32,
    pub internal_state: f32,
    /// The applied strategy (`phase_L1`..`phase_R3`, rad, or `turn`).
    pub genes: Vec<f32>,
    /// Sensed before and after (`distance_before` m, `angle_before` rad, …).
    pub before: Vec<f32>,
    pub after: Vec<f32>,
    /// The environment applied an older strategy because none came in time.
    pub stale: bool,
    /// True distance to the cone at the end (m), and where the cone stood.
    pub distance_to_cone: f32,
    pub cone_x: f32,
    pub cone_y: f32,
    pub cone_event: ConeEvent,
    pub max_tilt_deg: f32,
    /// Generations the model populations had evolved when they made their models.
    pub world_model_generation: u64,
    pub internal_model_generation: u64,
    /// The concurrent cycle's columns (absent in lock-step, which keeps its header).
    pub concurrent: Option<ConcurrentColumns>,
}

impl IterationRow {
    /// The robot's surprise at the episode: how far the internal state it reached is from
    /// the one its models predicted (0 when a value is missing).
    pub fn surprise(&self) -> f64 {
        let s = (self.internal_state - self.predicted_internal_state).abs() as f64;
        if s.is_finite() {
            s
        } else {
            0.0
        }
    }
}

/// What the concurrent cycle adds to a row: which strategy the episode applied, the model
/// versions (generations) it was evolved on, and the generations each evolver ran during the
/// episode (counted from the models and strategies sent for it, to within one send).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ConcurrentColumns {
    pub strategy_generation: u64,
    pub strategy_world_model_generation: u64,
    pub strategy_internal_model_generation: u64,
    pub world_generations: u64,
    pub internal_generations: u64,
    pub strategy_generations: u64,
}

impl ConcurrentColumns {
    /// In the order of [`CONCURRENT`].
    fn values(&self) -> [u64; 6] {
        [
            self.strategy_generation,
            self.strategy_world_model_generation,
            self.strategy_internal_model_generation,
            self.world_generations,
            self.internal_generations,
            self.strategy_generations,
        ]
    }
    fn from_values(v: [u64; 6]) -> Self {
        let [strategy_generation, strategy_world_model_generation, strategy_internal_model_generation, world_generations, internal_generations, strategy_generations] =
            v;
        Self {
            strategy_generation,
            strategy_world_model_generation,
            strategy_internal_model_generation,
            world_generations,
            internal_generations,
            strategy_generations,
        }
    }
}

/// The concurrent cycle's columns, after the task's.
const CONCURRENT: [&str; 6] = [
    "strategy_generation",
    "strategy_world_model_generation",
    "strategy_internal_model_generation",
    "world_generations",
    "internal_generations",
    "strategy_generations",
];

const FIRST: [&str; 6] =
    ["iteration", "efficiency", "world_model_mse", "internal_model_mse", "predicted_internal_state", "internal_state"];
const LAST: [&str; 8] = [
    "stale",
    "distance_to_cone",
    "cone_x",
    "cone_y",
    "cone_event",
    "max_tilt_deg",
    "world_model_generation",
    "internal_model_generation",
];

impl IterationRow {
    /// The columns of a task's `iterations.csv`.
    pub fn header(task: Task) -> Vec<String> {
        let mut h: Vec<String> = FIRST.iter().map(|s| s.to_string()).collect();
        h.extend(task.gene_names().iter().map(|s| s.to_string()));
        h.extend(task.sensed_names().iter().map(|s| format!("{s}_before")));
        h.extend(task.sensed_names().iter().map(|s| format!("{s}_after")));
        h.extend(LAST.iter().map(|s| s.to_string()));
        h
    }

    /// The columns of a concurrent life's `iterations.csv`: the task's, then the cycle's.
    pub fn header_concurrent(task: Task) -> Vec<String> {
        let mut h = Self::header(task);
        h.extend(CONCURRENT.iter().map(|s| s.to_string()));
        h
    }

    pub fn to_line(&self) -> String {
        let mut cols = vec![
            self.iteration.to_string(),
            f(self.efficiency),
            f(self.world_model_mse),
            f(self.internal_model_mse),
            f(self.predicted_internal_state),
            f(self.internal_state),
        ];
        cols.extend(self.genes.iter().map(|g| f(*g)));
        cols.extend(self.before.iter().map(|g| f(*g)));
        cols.extend(self.after.iter().map(|g| f(*g)));
        cols.extend([
            (self.stale as u8).to_string(),
            f(self.distance_to_cone),
            f(self.cone_x),
            f(self.cone_y),
            self.cone_event.name().to_string(),
            f(self.max_tilt_deg),
            self.world_model_generation.to_string(),
            self.internal_model_generation.to_string(),
        ]);
        if let Some(c) = &self.concurrent {
            cols.extend(c.values().map(|v| v.to_string()));
        }
        cols.join(",")
    }
}

/// `iterations.csv`: its task (from the header) and its rows, checked to run 1, 2, 3, …
pub fn read_iterations(path: &Path) -> Result<(Task, Vec<IterationRow>), RunFileError> {
    let csv = Csv::read(path)?;
    let task = match (csv.header.iter().any(|h| h == "phase_L1"), csv.header.iter().any(|h| h == "tilt_deg_after")) {
        (true, true) => Task::WalkTilt,
        (true, false) => Task::Walk,
        _ => Task::Turn,
    };
    let concurrent = csv.header == IterationRow::header_concurrent(task);
    if !concurrent {
        csv.expect_header(&IterationRow::header(task))?;
    }
    let (g, s) = (task.n_genes(), task.n_sensed());
    let mut rows = Vec::with_capacity(csv.rows.len());
    for r in 0..csv.rows.len() {
        let vec =
            |from: usize, n: usize| (from..from + n).map(|c| csv.cell::<f32>(r, c)).collect::<Result<Vec<_>, _>>();
        let l = 6 + g + 2 * s;
        let event: String = csv.cell(r, l + 4)?;
        let row = IterationRow {
            iteration: csv.cell(r, 0)?,
            efficiency: csv.cell(r, 1)?,
            world_model_mse: csv.cell(r, 2)?,
            internal_model_mse: csv.cell(r, 3)?,
            predicted_internal_state: csv.cell(r, 4)?,
            internal_state: csv.cell(r, 5)?,
            genes: vec(6, g)?,
            before: vec(6 + g, s)?,
            after: vec(6 + g + s, s)?,
            stale: csv.cell::<u8>(r, l)? == 1,
            distance_to_cone: csv.cell(r, l + 1)?,
            cone_x: csv.cell(r, l + 2)?,
            cone_y: csv.cell(r, l + 3)?,
            cone_event: event.parse().map_err(|e: mdb_wire::UnknownName| csv.bad(r + 2, e.to_string()))?,
            max_tilt_deg: csv.cell(r, l + 5)?,
            world_model_generation: csv.cell(r, l + 6)?,
            internal_model_generation: csv.cell(r, l + 7)?,
            concurrent: if concurrent {
                let mut v = [0u64; 6];
                for (i, x) in v.iter_mut().enumerate() {
                    *x = csv.cell(r, l + 8 + i)?;
                }
                Some(ConcurrentColumns::from_values(v))
            } else {
                None
            },
        };
        if row.iteration != r as u64 + 1 {
            return Err(csv.bad(r + 2, "iterations must run 1, 2, 3, ..."));
        }
        rows.push(row);
    }
    Ok((task, rows))
}

/// One sample of `trajectory.csv`: the body's pose on the ground at 10 Hz (s, m, m, rad).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrajectoryRow {
    pub iteration: u64,
    pub time: f32,
    pub x: f32,
    pub y: f32,
    pub heading: f32,
}

impl TrajectoryRow {
    pub const HEADER: &'static str = "iteration,time,x,y,heading";
    pub fn to_line(&self) -> String {
        format!("{},{},{},{},{}", self.iteration, f(self.time), f(self.x), f(self.y), f(self.heading))
    }
}

pub fn read_trajectory(path: &Path) -> Result<Vec<TrajectoryRow>, RunFileError> {
    let csv = Csv::read(path)?;
    csv.expect_header(&TrajectoryRow::HEADER.split(',').map(String::from).collect::<Vec<_>>())?;
    (0..csv.rows.len())
        .map(|r| {
            Ok(TrajectoryRow {
                iteration: csv.cell(r, 0)?,
                time: csv.cell(r, 1)?,
                x: csv.cell(r, 2)?,
                y: csv.cell(r, 3)?,
                heading: csv.cell(r, 4)?,
            })
        })
        .collect()
}

/// One row of `timings.csv`: wall-clock times, kept out of the deterministic `iterations.csv`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TimingRow {
    pub iteration: u64,
    /// Seconds since the orchestrator started when the iteration was recorded (cumulative).
    pub elapsed_seconds: f64,
    /// Seconds since the previous iteration was recorded (per iteration).
    pub wall_seconds: f64,
    /// Seconds the environment spent in the physics of this iteration's episode.
    pub physics_seconds: f64,
}

impl TimingRow {
    pub const HEADER: &'static str = "iteration,elapsed_seconds,wall_seconds,physics_seconds";
    pub fn to_line(&self) -> String {
        format!("{},{:.4},{:.4},{:.5}", self.iteration, self.elapsed_seconds, self.wall_seconds, self.physics_seconds)
    }
}

pub fn read_timings(path: &Path) -> Result<Vec<TimingRow>, RunFileError> {
    let csv = Csv::read(path)?;
    csv.expect_header(&TimingRow::HEADER.split(',').map(String::from).collect::<Vec<_>>())?;
    (0..csv.rows.len())
        .map(|r| {
            Ok(TimingRow {
                iteration: csv.cell(r, 0)?,
                elapsed_seconds: csv.cell(r, 1)?,
                wall_seconds: csv.cell(r, 2)?,
                physics_seconds: csv.cell(r, 3)?,
            })
        })
        .collect()
}

/// One sample of `processes.csv`: a role's process (or thread) at a moment.
#[derive(Debug, Clone, PartialEq)]
pub struct ProcessRow {
    /// Seconds since the orchestrator started.
    pub time_s: f64,
    pub role: String,
    pub pid: u32,
    /// Start time in clock ticks since boot: with the pid, the identity of a process.
    pub start_ticks: u64,
    /// CPU time of this process so far (user + system).
    pub cpu_seconds: f64,
    /// % of one core since the last sample (the final sample: over the whole process's life).
    pub cpu_percent: f64,
    pub rss_mb: f64,
}

impl ProcessRow {
    pub const HEADER: &'static str = "time_s,role,pid,start_ticks,cpu_seconds,cpu_percent,rss_mb";
    pub fn to_line(&self) -> String {
        format!(
            "{:.2},{},{},{},{:.3},{:.1},{:.2}",
            self.time_s, self.role, self.pid, self.start_ticks, self.cpu_seconds, self.cpu_percent, self.rss_mb
        )
    }
}

pub fn read_processes(path: &Path) -> Result<Vec<ProcessRow>, RunFileError> {
    let csv = Csv::read(path)?;
    csv.expect_header(&ProcessRow::HEADER.split(',').map(String::from).collect::<Vec<_>>())?;
    (0..csv.rows.len())
        .map(|r| {
            Ok(ProcessRow {
                time_s: csv.cell(r, 0)?,
                role: csv.cell(r, 1)?,
                pid: csv.cell(r, 2)?,
                start_ticks: csv.cell(r, 3)?,
                cpu_seconds: csv.cell(r, 4)?,
                cpu_percent: csv.cell(r, 5)?,
                rss_mb: csv.cell(r, 6)?,
            })
        })
        .collect()
}

/// `lives.csv` of a sweep: one row per life, every mode's, with what defines it (seed, mode,
/// the experiment's fingerprint, the build's commit) and its measures: the table to load into
/// pandas or R.
#[derive(Debug, Default)]
pub struct LivesTable {
    rows: Vec<String>,
}

impl LivesTable {
    pub const HEADER: &'static str = "seed,mode,experiment,commit,iterations,settled_at,first_0_9,mean_efficiency_25,mean_efficiency_50,mean_efficiency_100,mean_efficiency,final_efficiency,final_gait,late_cones_reached,mse_180,peer_share_of_tripod,rapier_share_of_tripod,life_wall_seconds";

    /// The life in `dir`, whose sweep measures are `s` and efficiency curve `eff`.
    pub fn add(&mut self, dir: &Path, s: &crate::sweep::SeedResult, eff: &[f64]) -> Result<(), crate::error::Error> {
        let cfg = mdb_node::files::load_config(&dir.join("config.toml"))?;
        let opt = |v: Option<String>| v.unwrap_or_default();
        let mean = |k: usize| crate::adapt::mean_of_first(eff, k).map(|m| m.to_string());
        let fields = [
            s.seed.to_string(),
            cfg.mode.name().to_string(),
            format!("{:016x}", mdb_node::checkpoint::experiment(&mdb_experiment::Config { seed: 0, ..cfg.clone() })),
            env!("MDB_COMMIT").to_string(),
            eff.len().to_string(),
            opt(s.settled_at.map(|v| v.to_string())),
            opt(crate::adapt::first_reaching(eff, 0.9).map(|v| v.to_string())),
            opt(mean(25)),
            opt(mean(50)),
            opt(mean(100)),
            opt(mean(eff.len())),
            format!("{}", s.final_efficiency),
            opt(s.final_gait_class.clone()),
            opt(s.late_cones_reached_share.map(|v| v.to_string())),
            opt(s.mse_180.map(|v| v.to_string())),
            opt(s.peer.map(|p| p.share_of_tripod.to_string())),
            opt(s.rapier.map(|p| p.share_of_tripod.to_string())),
            format!("{}", s.wall_seconds),
        ];
        self.rows.push(fields.join(","));
        Ok(())
    }

    pub fn write(&self, path: &Path) -> Result<(), RunFileError> {
        let mut text = format!("{}\n", Self::HEADER);
        for r in &self.rows {
            text += r;
            text.push('\n');
        }
        std::fs::write(path, text).map_err(|source| RunFileError::Io {
            path: path.to_path_buf(),
            action: "write",
            source,
        })
    }
}

/// What a column of a run's CSV files means, with its unit; `None` for a name no file has.
pub fn column_meaning(column: &str) -> Option<String> {
    let sensed = |s: &str| match s {
        "distance" => Some("the distance to the cone the robot senses (m)"),
        "angle" => Some("the angle to the cone the robot senses (rad, + = cone to the left)"),
        "tilt_deg" => Some("the body's peak tilt during the episode (degrees)"),
        _ => None,
    };
    if let Some(leg) = column.strip_prefix("phase_") {
        return Some(format!("the strategy applied: leg {leg}'s initial swing phase (rad, 0 to 2π)"));
    }
    if let Some(s) = column.strip_suffix("_before").and_then(sensed) {
        return Some(format!("{s}, before the episode"));
    }
    if let Some(s) = column.strip_suffix("_after").and_then(sensed) {
        return Some(format!("{s}, after it"));
    }
    let m = match column {
        "iteration" => "the iteration, from 1: one real episode each",
        "efficiency" => "Sec. 4.2's efficiency of the episode, 0 to 1: progress toward the cone as a share of its distance, times one minus the farthest sideways excursion (reporting only: the mechanism never sees it)",
        "world_model_mse" => "the current world model's mean squared error on the short-term memory (network units; empty for a baseline)",
        "internal_model_mse" => "the same for the internal model (0 for the identity)",
        "predicted_internal_state" => "the internal state the current models predicted for the strategy (walk: m from the cone)",
        "internal_state" => "the internal state the robot reached in the real world",
        "turn" => "the strategy applied: the amplitude of turn (−2 to 2, + = shorter left strides = turn left)",
        "stale" => "1 when the environment applied an older strategy because none came in time",
        "distance_to_cone" => "the true distance to the cone at the end (m)",
        "cone_x" | "cone_y" => "where the cone stood (m)",
        "cone_event" => "turn: `reached`, `lost` (then it moves) or `none`",
        "max_tilt_deg" => "the body's true peak tilt during the episode (degrees)",
        "world_model_generation" | "internal_model_generation" => "the generations the model's population had evolved when it made the current model",
        "strategy_generation" => "concurrent: the generation of the strategy applied",
        "strategy_world_model_generation" | "strategy_internal_model_generation" => "concurrent: the model generations that strategy was evolved on",
        "world_generations" | "internal_generations" | "strategy_generations" => "concurrent: the generations each evolver ran during the episode",
        "time" => "seconds since the episode began (samples at 10 Hz)",
        "x" | "y" => "the body's position on the ground (m; +x from the start toward the walk's cone)",
        "heading" => "the body's heading (rad)",
        "elapsed_seconds" => "seconds since the life began, over resumes too (cumulative)",
        "wall_seconds" => "wall seconds of this iteration",
        "physics_seconds" => "seconds the environment spent in the physics of this episode",
        "time_s" => "seconds since the orchestrator started",
        "role" => "the role of the process (or thread)",
        "pid" => "its process id",
        "start_ticks" => "its start time in clock ticks since boot: with the pid, which process it was",
        "cpu_seconds" => "its CPU time so far, user and system (s)",
        "cpu_percent" => "% of one core since the last sample (the last sample: over the process's life)",
        "rss_mb" => "its resident memory (MB)",
        "seed" => "the seed of the life",
        "mode" => "how its strategies were found: mdb, or a baseline",
        "experiment" => "the fingerprint of its experiment, the seed aside (hex: lives with the same one ran the same experiment)",
        "commit" => "the git commit the orchestrator was built from (`unknown` outside a git checkout)",
        "iterations" => "the iterations it lived",
        "settled_at" => "the iteration its efficiency settled at ≥ 0.9 (median of 20); empty: never",
        "first_0_9" => "the first real episode whose efficiency was ≥ 0.9; empty: none",
        "mean_efficiency_25" | "mean_efficiency_50" | "mean_efficiency_100" => "the mean efficiency of its first 25, 50 or 100 episodes: what the robot walked (empty for a shorter life)",
        "mean_efficiency" => "the mean efficiency over the whole life",
        "final_efficiency" => "the median efficiency of its last 20 iterations",
        "final_gait" => "the class of its final gait (walk: tripod, ...)",
        "late_cones_reached" => "turn: the share of cones reached after iteration 400",
        "mse_180" => "the world model's MSE at iteration 180",
        "peer_share_of_tripod" => "with --peer-python: its final gait's distance in the MuJoCo peer, as a share of the peer's tripod",
        "rapier_share_of_tripod" => "a life of a foreign [environment]: its final gait's distance in the rapier hexapod, as a share of rapier's tripod",
        "life_wall_seconds" => "the wall seconds of the life",
        _ => return None,
    };
    Some(m.to_string())
}

/// The run files' columns, file by file: `(file, its header)`, as the records write them.
pub fn run_file_headers() -> Vec<(String, Vec<String>)> {
    let split = |h: &str| h.split(',').map(String::from).collect::<Vec<_>>();
    let mut out = Vec::new();
    for task in [Task::Walk, Task::WalkTilt, Task::Turn] {
        out.push((format!("iterations.csv ({})", task.name()), IterationRow::header(task)));
    }
    let walk = IterationRow::header(Task::Walk);
    out.push((
        "iterations.csv (concurrent cycle: after the task's)".into(),
        IterationRow::header_concurrent(Task::Walk)[walk.len()..].to_vec(),
    ));
    out.push(("trajectory.csv".into(), split(TrajectoryRow::HEADER)));
    out.push(("timings.csv".into(), split(TimingRow::HEADER)));
    out.push(("processes.csv".into(), split(ProcessRow::HEADER)));
    out.push(("lives.csv (a sweep's directory: one row per life)".into(), split(LivesTable::HEADER)));
    out
}

/// `docs/columns.md`: every column of every CSV file of a run, with its meaning.
pub fn column_reference() -> String {
    let mut s = String::from(
        "# The run directory's columns\n\n\
         Every column of the CSV files of a run directory, file by file, as the records write them\n\
         (generated from the code by `orchestrator columns`; a test keeps this page equal to it, and\n\
         another checks a real run's headers against it). Empty cells are values a role did not\n\
         have (a baseline has no models).\n",
    );
    for (file, header) in run_file_headers() {
        s += &format!("\n## {file}\n\n| column | meaning |\n|---|---|\n");
        for c in header {
            s += &format!("| `{c}` | {} |\n", column_meaning(&c).unwrap_or_default());
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_summary_without_a_world_model_reads_back() {
        let s = Summary {
            task: Task::Walk,
            seed: 3,
            iterations: 8,
            final_efficiency: f64::NAN,
            last_efficiency: None,
            final_strategy: vec![0.0; 6],
            final_gait_class: None,
            efficiency_settled_at: None,
            final_world_model_mse: f64::NAN,
            wall_seconds: 1.5,
            run_dir: "r".into(),
            transport: "local".into(),
            interrupted: false,
            processes: BTreeMap::new(),
            invalid_messages: BTreeMap::new(),
        };
        let text = serde_json::to_string(&s).unwrap();
        assert!(text.contains("\"final_world_model_mse\":null"), "{text}");
        let back: Summary = serde_json::from_str(&text).unwrap();
        assert!(back.final_world_model_mse.is_nan() && back.final_efficiency.is_nan());
        assert_eq!((back.iterations, back.wall_seconds), (8, 1.5));
        let bad = text.replace("\"final_world_model_mse\":null", "\"final_world_model_mse\":\"x\"");
        assert!(serde_json::from_str::<Summary>(&bad).is_err(), "a wrong value is still refused");
    }

    fn row(k: u64) -> IterationRow {
        IterationRow {
            iteration: k,
            efficiency: 0.9123,
            world_model_mse: f32::NAN,
            internal_model_mse: 0.0,
            predicted_internal_state: 0.1,
            internal_state: 0.2,
            genes: vec![0.0, 3.25, 0.0, 3.0, 0.0, 1.0e-7],
            before: vec![1.0],
            after: vec![0.2],
            stale: k == 2,
            distance_to_cone: 0.2,
            cone_x: 1.0,
            cone_y: 0.0,
            cone_event: ConeEvent::None,
            max_tilt_deg: 1.5,
            world_model_generation: 10 * k,
            internal_model_generation: 0,
            concurrent: None,
        }
    }

    #[test]
    fn every_run_file_round_trips_through_its_one_writer_and_reader() {
        let dir = std::env::temp_dir().join(format!("mdb-files-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("iterations.csv");
        let rows: Vec<IterationRow> = (1..=3).map(row).collect();
        let text: Vec<String> = std::iter::once(IterationRow::header(Task::Walk).join(","))
            .chain(rows.iter().map(|r| r.to_line()))
            .collect();
        std::fs::write(&p, text.join("\n") + "\n").unwrap();
        let (task, back) = read_iterations(&p).unwrap();
        assert_eq!(task, Task::Walk);
        assert_eq!(back.len(), 3);
        assert!(back[0].world_model_mse.is_nan() && back[1].stale && !back[0].stale);
        assert_eq!(back[2].to_line(), rows[2].to_line(), "the text reads back to the same bits");
        std::fs::write(&p, text[..2].join("\n").replace("0.9123", "x")).unwrap();
        let e = read_iterations(&p).unwrap_err().to_string();
        assert!(e.contains("line 2") && e.contains("efficiency"), "{e}");
        // A concurrent life's rows carry the cycle's columns, and read back with them.
        let c = ConcurrentColumns {
            strategy_generation: 120,
            strategy_world_model_generation: 70,
            strategy_internal_model_generation: 0,
            world_generations: 40,
            internal_generations: 0,
            strategy_generations: 60,
        };
        let rows: Vec<IterationRow> = (1..=2).map(|k| IterationRow { concurrent: Some(c), ..row(k) }).collect();
        let text: Vec<String> = std::iter::once(IterationRow::header_concurrent(Task::Walk).join(","))
            .chain(rows.iter().map(|r| r.to_line()))
            .collect();
        std::fs::write(&p, text.join("\n") + "\n").unwrap();
        let (_, back) = read_iterations(&p).unwrap();
        assert_eq!(back[1].concurrent, Some(c));
        assert_eq!(back[1].to_line(), rows[1].to_line());
        let t = dir.join("timings.csv");
        let tr = TimingRow { iteration: 1, elapsed_seconds: 2.5, wall_seconds: 0.05, physics_seconds: 0.04 };
        std::fs::write(&t, format!("{}\n{}\n", TimingRow::HEADER, tr.to_line())).unwrap();
        assert_eq!(read_timings(&t).unwrap(), vec![tr]);
        let e = dir.join("events.jsonl");
        let ev = EventLine {
            t: 1.0,
            unix: 2.0,
            event: RunEvent::Rejoined { role: "world-evolver".into(), pid: 7, iteration: 3 },
        };
        std::fs::write(&e, format!("{}\n{{\"t\": 1", serde_json::to_string(&ev).unwrap())).unwrap();
        assert_eq!(read_events(&e).unwrap(), vec![ev], "a torn last line is left out");
        let s = dir.join("run.json");
        let info = RunInfo {
            transport: "ipc".into(),
            prefix: "mdb_1_".into(),
            orchestrator_pid: 1,
            started: "x".into(),
            task: Task::Turn,
            seed: 3,
            iterations: 9,
        };
        write_json(&s, &info).unwrap();
        assert_eq!(read_json::<RunInfo>(&s).unwrap(), info);
        std::fs::write(&s, "{}").unwrap();
        assert!(read_json::<RunInfo>(&s).unwrap_err().to_string().contains("run.json"));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn every_column_of_every_run_file_has_a_meaning() {
        for (file, header) in run_file_headers() {
            for c in header {
                assert!(column_meaning(&c).is_some(), "{file}: column `{c}` has no meaning in the reference");
            }
        }
        assert!(column_meaning("no_such_column").is_none());
    }
}
