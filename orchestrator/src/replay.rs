//! `orchestrator replay RUN_DIR --iteration K`: any episode of a run, re-run and filmed.
//!
//! A lock-step run is deterministic, so an episode is re-run exactly from what the run
//! recorded: the robot of iteration K (the experiment's events up to K), the strategy applied
//! (`iterations.csv`), where the robot stood (walk: the start; turn: where iteration K − 1
//! ended, `trajectory.csv`) and the cone. The replay checks itself: it must end where the
//! recorded episode ended, to the bit.

use crate::error::Error;
use crate::files::{read_iterations, read_trajectory, IterationRow, TrajectoryRow};
use mdb_environment::robot::Frame;
use mdb_environment::robot::Pose2;
use mdb_experiment::Config;
use std::path::{Path, PathBuf};

/// One recorded episode, re-run.
pub struct Replayed {
    pub cfg: Config,
    pub iteration: u64,
    pub row: IterationRow,
    pub frames: Vec<Frame>,
    pub cone: [f32; 2],
}

impl Replayed {
    /// A title for its pictures.
    pub fn title(&self) -> String {
        let genes: Vec<String> = self.row.genes.iter().map(|g| format!("{g:.2}")).collect();
        format!(
            "iteration {} ({}): strategy [{}], efficiency {:.3}",
            self.iteration,
            self.cfg.task.name(),
            genes.join(", "),
            self.row.efficiency
        )
    }
    pub fn animation(&self) -> String {
        mdb_environment::film::animation(&self.title(), &self.frames, self.cone)
    }
    /// One gait cycle from the 4th second (or the middle of a shorter episode).
    pub fn filmstrip(&self) -> String {
        let from = 4.0_f32.min(self.frames.last().map_or(0.0, |f| f.t) / 2.0);
        let pick = mdb_environment::film::one_cycle(&self.frames, self.cfg.gait.frequency, from, 10);
        mdb_environment::film::filmstrip(&self.title(), &self.frames, &pick)
    }
}

/// What a run recorded, for replaying its episodes.
pub struct Record {
    pub cfg: Config,
    pub rows: Vec<IterationRow>,
    trajectory: Vec<TrajectoryRow>,
}

impl Record {
    /// Reads the run in `dir`: its config, `iterations.csv` and `trajectory.csv`.
    pub fn load(dir: &Path) -> Result<Self, Error> {
        let cfg = mdb_node::files::load_config(&dir.join("config.toml"))?;
        if let Some(env) = &cfg.environment {
            return Err(Error::Usage(format!(
                "{}: its episodes were lived by its own environment ({:?}, the experiment's [environment] command); \
                 a replay re-runs an episode in the rapier hexapod, which would not be the recorded one",
                dir.display(),
                env.command.join(" ")
            )));
        }
        let (_, rows) = read_iterations(&dir.join("iterations.csv"))?;
        let trajectory = read_trajectory(&dir.join("trajectory.csv"))?;
        Ok(Record { cfg, rows, trajectory })
    }

    /// Re-runs iteration `k` with its frames; an error if the run has no such iteration or the
    /// replay does not end where the recorded episode did.
    pub fn replay(&self, k: u64) -> Result<Replayed, Error> {
        let cfg = &self.cfg;
        let Some(row) = k.checked_sub(1).and_then(|i| self.rows.get(i as usize)).cloned() else {
            return Err(Error::Usage(format!("--iteration {k}: the run has iterations 1..={}", self.rows.len())));
        };
        let of = |it: u64| -> Vec<&TrajectoryRow> { self.trajectory.iter().filter(|t| t.iteration == it).collect() };
        let start = match (cfg.task.walks(), of(k - 1).last()) {
            (false, Some(prev)) => Pose2 { x: prev.x, y: prev.y, heading: prev.heading },
            _ => Pose2::default(),
        };
        let cone = [row.cone_x, row.cone_y];
        let (episode, frames) = mdb_environment::tasks::film_iteration(cfg, k, start, cone, &row.genes)
            .map_err(|e| Error::Internal(format!("replayed iteration {k}: {e}")))?;
        let recorded = of(k);
        let end = episode.end;
        let same = recorded.last().is_some_and(|r| r.x == end.x && r.y == end.y && r.heading == end.heading)
            && recorded.len() == episode.trajectory.len();
        if !same {
            return Err(Error::Internal(format!(
                "the replay of iteration {k} is not the recorded episode: it ends at ({}, {}, {}) after {} samples, the run at {:?} after {} (another build?)",
                end.x,
                end.y,
                end.heading,
                episode.trajectory.len(),
                recorded.last().map(|r| (r.x, r.y, r.heading)),
                recorded.len()
            )));
        }
        Ok(Replayed { cfg: cfg.clone(), iteration: k, row, frames, cone })
    }
}

/// Re-runs iteration `k` of the run in `dir` ([`Record::replay`]).
pub fn replay(dir: &Path, k: u64) -> Result<Replayed, Error> {
    Record::load(dir)?.replay(k)
}

/// What `orchestrator replay` was asked for.
#[derive(Debug, Clone)]
pub struct ReplayOptions {
    pub run_dir: PathBuf,
    pub iteration: u64,
    pub animate: Option<PathBuf>,
    pub filmstrip: Option<PathBuf>,
}

/// Replays and writes the pictures asked for; returns a line saying what was written.
pub fn replay_to_files(o: &ReplayOptions) -> Result<String, Error> {
    if o.animate.is_none() && o.filmstrip.is_none() {
        return Err(Error::Usage("replay: nothing to write (give --animate FILE and/or --filmstrip FILE)".into()));
    }
    let r = replay(&o.run_dir, o.iteration)?;
    let mut wrote = Vec::new();
    for (path, svg) in
        [(&o.animate, Replayed::animation as fn(&Replayed) -> String), (&o.filmstrip, Replayed::filmstrip)]
            .into_iter()
            .filter_map(|(p, f)| p.as_ref().map(|p| (p, f)))
    {
        std::fs::write(path, svg(&r)).map_err(|source| crate::files::RunFileError::Io {
            path: path.clone(),
            action: "write",
            source,
        })?;
        wrote.push(path.display().to_string());
    }
    Ok(format!("{}: replayed exactly; wrote {}", r.title(), wrote.join(", ")))
}
