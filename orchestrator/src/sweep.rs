//! `orchestrator sweep`: one life per seed (J at a time), and the aggregate: learning curves
//! as median with interquartile band, the iteration each seed settled at, the final gait
//! class per seed, and `sweep.md` beside the paper's numbers.

use crate::adapt::{
    adaptation, best_so_far, ending, first_reaching, mean_of_first, settled_at, Adaptation, Ending, Life, HEALED,
};
use crate::diagnose::{DiagnoseOptions, DiagnoseRow};
use crate::error::Error;
use crate::files::{read_iterations, read_json, write_json, Summary};
use crate::report::{event_marks, line_chart_marked, png_beside};
use crate::UpOptions;
use mdb_experiment::config::{Config, Mode};
use mdb_experiment::stats::{median, quantile, sliding_median, wilson};
use mdb_wire::Task;
use plotters::style::RGBColor;
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;

#[derive(Debug, Clone)]
pub struct SweepOptions {
    pub seeds: Vec<u64>,
    /// Modes to compare (`dir/MODE/seed-S` each, and `modes.md`); empty: the experiment's
    /// own mode, in `dir/seed-S`.
    pub modes: Vec<Mode>,
    pub task: Option<Task>,
    pub config: Option<PathBuf>,
    pub iterations: Option<u64>,
    pub jobs: usize,
    pub in_process: bool,
    pub dir: PathBuf,
    /// Replay every life of the mechanism (walk) with `diagnose` every K iterations, and draw
    /// the median over lives (`diagnose.svg`).
    pub diagnose: Option<u64>,
    /// Walk every life's final gait in the MuJoCo peer (walk).
    pub peer: Option<crate::peer::Peer>,
    /// Overrides of every life's cycle and pace (as `up --cycle`, `--realtime`).
    pub cycle: Option<mdb_experiment::Cycle>,
    pub realtime: Option<f32>,
    /// Run only shard `I` of `N` (1-based): the lives whose place in the sweep's list is
    /// `I - 1` modulo `N`, without the aggregate (`sweep --merge` builds it).
    pub shard: Option<(usize, usize)>,
    /// Build the aggregate from these shards' directories: their lives are copied into `dir`.
    pub merge: Vec<PathBuf>,
    /// Submit the sweep to Slurm instead of running it here.
    pub slurm: Option<Slurm>,
    /// A merge of shards with failed or missing lives writes the aggregate of the others.
    pub allow_missing: bool,
    /// Simulated episodes the changed robot's best is searched over ([`OPTIMUM_EPISODES`]).
    pub optimum_episodes: usize,
}

/// `sweep --slurm N [--wait]`.
#[derive(Debug, Clone, Copy)]
pub struct Slurm {
    pub tasks: usize,
    pub wait: bool,
}

impl SweepOptions {
    /// The `up` of the sweep's life of `mode` and `seed` in `dir`.
    fn life(&self, mode: Option<Mode>, seed: u64, dir: &Path) -> UpOptions {
        UpOptions {
            task: self.task,
            mode,
            iterations: self.iterations,
            seed: Some(seed),
            config: self.config.clone(),
            run_dir: Some(dir.to_path_buf()),
            in_process: self.in_process,
            quiet: true,
            cycle: self.cycle,
            realtime: self.realtime,
            ..UpOptions::default()
        }
    }

    /// Whether `dir` holds the life of (`mode`, `seed`), finished (kept when a sweep is run
    /// again). A finished life of another experiment there is not it.
    fn done(&self, mode: Option<Mode>, seed: u64, dir: &Path) -> bool {
        finished(dir)
            && crate::effective_config(&self.life(mode, seed, dir))
                .is_ok_and(|want| mdb_node::files::load_config(&dir.join("config.toml")).is_ok_and(|c| c == want))
    }

    /// The life of (`mode`, `seed`) in `dir`: a new one, or, when `dir` holds an unfinished life
    /// of the same experiment (a sweep interrupted), that life resumed from its checkpoints
    /// (lock-step: the same life as one run without a break). A life of another experiment
    /// there is refused, and left as it is.
    fn resumed(&self, mode: Option<Mode>, seed: u64, dir: &Path) -> Result<UpOptions, Error> {
        let new = self.life(mode, seed, dir);
        if !dir.join("run.json").exists() {
            return Ok(new);
        }
        let want = crate::effective_config(&new)?;
        match mdb_node::files::load_config(&dir.join("config.toml")) {
            Ok(there) if there == want => Ok(UpOptions {
                resume: Some(dir.to_path_buf()),
                in_process: self.in_process,
                quiet: true,
                ..UpOptions::default()
            }),
            Ok(_) => Err(Error::Usage(format!(
                "{} holds a life of another experiment: remove it, or sweep into another --dir",
                dir.display()
            ))),
            // Written by another build (an option since removed) or damaged: say which.
            Err(e) => Err(Error::Usage(format!(
                "{} holds a life this build cannot read ({e}): remove it, or sweep into another --dir",
                dir.display()
            ))),
        }
    }
}

/// Parses `--shard I/N` (1 ≤ I ≤ N), or reads the shard from the cluster engine's environment
/// (`env` looks a variable up):
///
/// * `--shard auto`: a Slurm array task, shard `SLURM_ARRAY_TASK_ID − SLURM_ARRAY_TASK_MIN + 1`
///   of `SLURM_ARRAY_TASK_COUNT` (so `--array=1-8` and `--array=0-7` both make shards 1..8);
/// * `--shard auto/N`: a Kubernetes Indexed Job of N completions, shard
///   `JOB_COMPLETION_INDEX + 1` of N (or a Slurm array task, checked to be one of N).
pub fn parse_shard(s: &str, env: impl Fn(&str) -> Option<String>) -> Result<(usize, usize), Error> {
    let bad = || Error::Usage(format!("--shard {s}: expected I/N with 1 ≤ I ≤ N (e.g. 3/8), auto or auto/N"));
    let number = |name: &str| -> Result<Option<usize>, Error> {
        env(name)
            .map(|v| {
                v.trim().parse().map_err(|_| Error::Usage(format!("--shard {s}: {name}={v} is not a whole number")))
            })
            .transpose()
    };
    let slurm = || -> Result<Option<(usize, usize)>, Error> {
        let (Some(id), Some(count)) = (number("SLURM_ARRAY_TASK_ID")?, number("SLURM_ARRAY_TASK_COUNT")?) else {
            return Ok(None);
        };
        let min = number("SLURM_ARRAY_TASK_MIN")?.unwrap_or(1).min(id);
        Ok(Some((id - min + 1, count)))
    };
    let (i, n) = match s.trim().split_once('/') {
        None if s.trim() == "auto" => slurm()?.ok_or_else(|| {
            Error::Usage(
                "--shard auto: no Slurm array task here (SLURM_ARRAY_TASK_ID and SLURM_ARRAY_TASK_COUNT are unset); \
                 submit with sbatch --array, or give I/N"
                    .into(),
            )
        })?,
        Some(("auto", n)) => {
            let n: usize = n.trim().parse().map_err(|_| bad())?;
            match (number("JOB_COMPLETION_INDEX")?, slurm()?) {
                (Some(k), _) => (k + 1, n),
                (None, Some((i, count))) if count == n => (i, n),
                (None, Some((_, count))) => {
                    return Err(Error::Usage(format!("--shard {s}: this Slurm array has {count} tasks, not {n}")))
                }
                (None, None) => {
                    return Err(Error::Usage(format!(
                        "--shard {s}: neither JOB_COMPLETION_INDEX (a Kubernetes Indexed Job) nor a Slurm array task is set"
                    )))
                }
            }
        }
        Some((i, n)) => (i.trim().parse().map_err(|_| bad())?, n.trim().parse().map_err(|_| bad())?),
        None => return Err(bad()),
    };
    if i == 0 || i > n {
        return Err(Error::Usage(format!("--shard {s}: shard {i} of {n}: expected 1 ≤ I ≤ N")));
    }
    Ok((i, n))
}

/// `shard.json`: what a shard of a sweep ran, for `sweep --merge`: which shard, and every
/// option that defines the sweep's lives, so that the merge needs none of them again.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ShardRecord {
    pub shard: usize,
    pub of: usize,
    pub seeds: Vec<u64>,
    pub modes: Vec<String>,
    /// The lives of this shard, relative to its directory (`seed-S` or `MODE/seed-S`).
    pub lives: Vec<PathBuf>,
    #[serde(default)]
    pub task: Option<Task>,
    /// The experiment file, as the shard was given it.
    #[serde(default)]
    pub config: Option<PathBuf>,
    #[serde(default)]
    pub iterations: Option<u64>,
    #[serde(default)]
    pub cycle: Option<mdb_experiment::Cycle>,
    #[serde(default)]
    pub realtime: Option<f32>,
    /// The lives of this shard that failed (not in `lives`), and why.
    #[serde(default)]
    pub failed: Vec<FailedLife>,
}

/// A life a shard could not run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FailedLife {
    /// The mode's name, empty for the experiment's own.
    pub mode: String,
    pub seed: u64,
    pub why: String,
}

impl SweepOptions {
    /// A merge's options: what defines the lives is read from the first shard's `shard.json`,
    /// where the command line did not give it (what it gave is checked against every shard).
    fn with_shard_options(&self) -> Result<SweepOptions, Error> {
        let Some(first) = self.merge.first() else { return Ok(self.clone()) };
        let r: ShardRecord = read_json(&first.join("shard.json"))
            .map_err(|e| Error::Usage(format!("--merge {}: not a shard's directory ({e})", first.display())))?;
        let modes = r.modes.iter().filter(|m| !m.is_empty()).map(|m| m.parse()).collect::<Result<Vec<Mode>, _>>();
        let modes = modes.map_err(|e: mdb_wire::UnknownName| {
            Error::Usage(format!("--merge {}: shard.json: {e}", first.display()))
        })?;
        Ok(SweepOptions {
            seeds: if self.seeds.is_empty() { r.seeds } else { self.seeds.clone() },
            modes: if self.modes.is_empty() { modes } else { self.modes.clone() },
            task: self.task.or(r.task),
            config: self.config.clone().or(r.config),
            iterations: self.iterations.or(r.iterations),
            cycle: self.cycle.or(r.cycle),
            realtime: self.realtime.or(r.realtime),
            ..self.clone()
        })
    }
}

/// Parses `1..10` (inclusive), `3` or `1,4,9`.
pub fn parse_seeds(s: &str) -> Result<Vec<u64>, Error> {
    let bad = || Error::Usage(format!("--seeds {s}: expected A..B, N or a comma list"));
    if let Some((a, b)) = s.split_once("..") {
        let (a, b): (u64, u64) = (a.trim().parse().map_err(|_| bad())?, b.trim().parse().map_err(|_| bad())?);
        if b < a || b - a > 10_000 {
            return Err(bad());
        }
        return Ok((a..=b).collect());
    }
    s.split(',').map(|x| x.trim().parse().map_err(|_| bad())).collect()
}

/// Parses `mdb,model-free,random`.
pub fn parse_modes(s: &str) -> Result<Vec<Mode>, Error> {
    s.split(',')
        .map(|m| m.trim().parse().map_err(|e: mdb_wire::UnknownName| Error::Usage(format!("--modes: {e}"))))
        .collect()
}

/// What the sweep keeps of each life (`sweep.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SeedResult {
    pub seed: u64,
    pub settled_at: Option<u64>,
    pub final_efficiency: f64,
    pub final_gait_class: Option<String>,
    pub late_cones_reached_share: Option<f64>,
    pub mse_180: Option<f64>,
    pub wall_seconds: f64,
    /// The strategy of the last iteration.
    #[serde(default)]
    pub final_strategy: Vec<f32>,
    /// The final gait in the MuJoCo peer (`--peer-python`).
    #[serde(default)]
    pub peer: Option<crate::peer::PeerWalk>,
    /// The final gait in the rapier hexapod, for a life of a foreign environment.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rapier: Option<crate::peer::PeerWalk>,
    /// How the life ends against efficiency 0.9 (medians of 20, as `settled_at`).
    #[serde(default)]
    pub ending: Option<Ending>,
}

/// `sweep.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepRecord {
    pub task: Task,
    pub seeds: Vec<SeedResult>,
    pub adaptation: Vec<(u64, Adaptation)>,
    /// Lives settled at efficiency ≥ 0.9, and lives whose final gait is a tripod.
    pub settled: Rate,
    pub tripods: Rate,
}

/// `count` of `lives`, and the 95 % (Wilson) interval of the rate they were drawn at.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Rate {
    pub count: usize,
    pub lives: usize,
    pub low: f64,
    pub high: f64,
}

impl Rate {
    fn of(count: usize, lives: usize) -> Self {
        let (low, high) = wilson(count, lives);
        Self { count, lives, low, high }
    }
}

/// The interval, in per cent: `53–89 %`.
impl std::fmt::Display for Rate {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{:.0}–{:.0} %", 100.0 * self.low, 100.0 * self.high)
    }
}

/// Whether `dir` holds a life that ran to its planned end (kept when a sweep is run again).
fn finished(dir: &Path) -> bool {
    let summary: Option<Summary> = read_json(&dir.join("summary.json")).ok();
    let planned = mdb_node::files::load_config(&dir.join("config.toml")).ok().map(|c| c.iterations);
    summary.is_some_and(|s| !s.interrupted && Some(s.iterations) == planned)
}

/// Runs `lives` (mode, seed, directory), `jobs` at a time, each `up` on a thread of this
/// process; returns the (mode, seed) of those that failed, with why. A life interrupted (Ctrl-C,
/// SIGTERM: every running life hears it) stops the sweep: no further life is started, and
/// [`Error::SweepInterrupted`] says how far it got. The finished lives are kept: the same
/// command runs the rest.
fn run_lives(
    o: &SweepOptions,
    lives: &[(Option<Mode>, u64, PathBuf)],
) -> Result<Vec<(Option<Mode>, u64, String)>, Error> {
    let queue = Mutex::new(lives.iter().filter(|l| !o.done(l.0, l.1, &l.2)));
    let failures = Mutex::new(Vec::new());
    let stop = AtomicBool::new(false);
    std::thread::scope(|scope| {
        for _ in 0..o.jobs.clamp(1, 64) {
            scope.spawn(|| loop {
                if stop.load(Ordering::SeqCst) {
                    break;
                }
                let next = queue.lock().ok().and_then(|mut q| q.next());
                let Some((mode, seed, dir)) = next else { break };
                match o.resumed(*mode, *seed, dir).and_then(|life| crate::up(&life)) {
                    Ok(_) => {}
                    Err(Error::Interrupted { .. }) => stop.store(true, Ordering::SeqCst),
                    Err(e) => {
                        if let Ok(mut f) = failures.lock() {
                            f.push((*mode, *seed, e.to_string()));
                        }
                    }
                }
            });
        }
    });
    if stop.into_inner() {
        let done = lives.iter().filter(|l| finished(&l.2)).count();
        return Err(Error::SweepInterrupted { finished: done, of: lives.len(), dir: o.dir.clone() });
    }
    Ok(failures.into_inner().unwrap_or_default())
}

pub fn sweep(o: &SweepOptions) -> Result<String, Error> {
    let merged = o.with_shard_options()?;
    let o = &merged;
    if o.seeds.is_empty() {
        return Err(Error::Usage("--seeds: no seeds".into()));
    }
    if o.diagnose == Some(0) {
        return Err(Error::Usage("--diagnose: must be at least 1 (measure every K iterations)".into()));
    }
    if let Some(p) = o.peer.as_ref().filter(|p| !p.script.is_file()) {
        return Err(Error::Usage(format!("--peer-script {}: no such file", p.script.display())));
    }
    let modes: Vec<Option<Mode>> =
        if o.modes.is_empty() { vec![None] } else { o.modes.iter().copied().map(Some).collect() };
    let mode_dir = |m: Option<Mode>| m.map_or(o.dir.clone(), |m| o.dir.join(m.name()));
    let lives: Vec<(Option<Mode>, u64, PathBuf)> = modes
        .iter()
        .flat_map(|&m| o.seeds.iter().map(move |&s| (m, s)))
        .map(|(m, s)| (m, s, mode_dir(m).join(format!("seed-{s}"))))
        .collect();
    // Every mode's experiment is checked before any life runs (the seed never makes one
    // invalid): a bad file or value is one clear error now, not as many failed lives and an
    // aggregate with nothing in it.
    for &m in &modes {
        crate::effective_config(&o.life(m, o.seeds[0], &o.dir))?;
    }
    std::fs::create_dir_all(&o.dir).map_err(|source| crate::files::RunFileError::Io {
        path: o.dir.clone(),
        action: "create",
        source,
    })?;
    if let Some(s) = o.slurm {
        return crate::slurm::submit(o, s.tasks, s.wait);
    }
    if let Some((i, n)) = o.shard {
        return run_shard(o, &modes, &lives, i, n);
    }
    let failures = if o.merge.is_empty() { run_lives(o, &lives)? } else { merge_shards(o, &modes, &lives)? };
    if let Some((m, seed, why)) = failures.first().filter(|_| failures.len() == lives.len()) {
        let mode = m.map_or(String::new(), |m| format!("{} ", m.name()));
        return Err(Error::Internal(format!("every life failed ({mode}seed {seed}: {why})")));
    }
    let mut out = String::new();
    let mut per_mode = Vec::new();
    let mut table = crate::files::LivesTable::default();
    for &m in &modes {
        let dir = mode_dir(m);
        let dirs: Vec<PathBuf> = o.seeds.iter().map(|s| dir.join(format!("seed-{s}"))).collect();
        let failed: Vec<(u64, &str)> = failures.iter().filter(|f| f.0 == m).map(|f| (f.1, f.2.as_str())).collect();
        let Aggregate { md, lives, seeds } = aggregate(o, &dir, &dirs, &failed)?;
        for (s, l) in seeds.iter().zip(&lives) {
            table.add(&dir.join(format!("seed-{}", s.seed)), s, &l.efficiency)?;
        }
        out += &md;
        out.push('\n');
        per_mode.push((m.unwrap_or_default(), lives));
    }
    table.write(&o.dir.join("lives.csv"))?;
    if !o.modes.is_empty() {
        let cfg = lives.first().and_then(|l| mdb_node::files::load_config(&l.2.join("config.toml")).ok());
        out += &compare_modes(o, &per_mode, cfg.as_ref())?;
    }
    Ok(out)
}

/// A sweep of several experiment files (a grid of conditions: one damage per file, say): the
/// sweep of each in `dir/STEM` (its lives, shards and merges as one sweep's), then `grid.md`
/// and `grid.json`, one row per file and scheduled change, and `grid.md` printed.
pub fn grid(o: &SweepOptions, configs: &[PathBuf]) -> Result<String, Error> {
    if o.slurm.is_some() {
        return Err(Error::Usage(
            "--slurm takes one --config; for a grid of files, run an array of `sweep --shard auto` and one `sweep --merge`".into(),
        ));
    }
    let mut stems: Vec<(PathBuf, String)> = Vec::new();
    for c in configs {
        let stem = c.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
        if stem.is_empty() || stems.iter().any(|(_, s)| *s == stem) {
            return Err(Error::Usage(format!(
                "--config {}: each file of a grid needs its own name (its directory is DIR/NAME)",
                c.display()
            )));
        }
        stems.push((c.clone(), stem));
    }
    let sub = |c: &Path, stem: &str| SweepOptions {
        config: Some(c.to_path_buf()),
        dir: o.dir.join(stem),
        merge: o.merge.iter().map(|m| m.join(stem)).collect(),
        ..o.clone()
    };
    // Every file is checked before any life runs.
    for (c, stem) in &stems {
        let s = sub(c, stem);
        for m in s.modes.iter().copied().map(Some).chain(s.modes.is_empty().then_some(None)) {
            crate::effective_config(&s.life(m, o.seeds.first().copied().unwrap_or(1), &s.dir))?;
        }
    }
    let mut out = String::new();
    for (c, stem) in &stems {
        out += &sweep(&sub(c, stem))?;
        out.push('\n');
    }
    if o.shard.is_some() {
        return Ok(out);
    }
    let mut md = format!(
        "# Grid: {} experiment files, seeds {:?}\n\nEach change of the world as `sweep.md` measures it (the files' directories have one each). Recovered: the median of the last 5 episodes back at 80 % of the lower of the level before and the changed robot's best (CMA-ES over {} simulated episodes). Noticed: the robot's own surprise (|real − predicted|) sustained. Healed: back at {HEALED} after the change is undone. Medians count a life that never got there as beyond every other; minutes are the robot's, at the experiment's episode length.\n\n| experiment | change | changed robot's best | recovered within {RECOVERY_LIMIT} | median recovery, episodes (robot min) | noticed after (median) | false alarms / intact episodes | healed within {HEALED_LIMIT} | median healing, episodes (robot min) | healing noticed after |\n|---|---|---|---|---|---|---|---|---|---|\n",
        stems.len(),
        o.seeds,
        o.optimum_episodes
    );
    let mut rows = Vec::new();
    for (c, stem) in &stems {
        let dir = o.dir.join(stem);
        let seconds = crate::effective_config(&sub(c, stem).life(None, 1, &dir))
            .map_or(f64::NAN, |c| c.walk.episode_seconds as f64);
        let parts: Vec<(String, PathBuf)> = if o.modes.is_empty() {
            vec![(stem.clone(), dir)]
        } else {
            o.modes.iter().map(|m| (format!("{stem} ({})", m.name()), dir.join(m.name()))).collect()
        };
        for (name, d) in parts {
            let record: SweepRecord = read_json(&d.join("sweep.json"))?;
            let mut events: Vec<(u64, String)> =
                record.adaptation.iter().map(|(_, a)| (a.at, a.event.clone())).collect();
            events.dedup();
            for (at, event) in events {
                let v: Vec<(u64, Adaptation)> =
                    record.adaptation.iter().filter(|(_, a)| a.at == at && a.event == event).cloned().collect();
                let t = Tally::of(&v);
                let count = |n: usize, of: usize| format!("{n} of {of}");
                let _ = writeln!(
                    md,
                    "| {name} | {event} at {at} | {} | {} | {} | {} | {} / {} | {} | {} | {} |",
                    t.optimum.map_or("-".into(), |v| format!("{v:.3}")),
                    count(t.recovered, t.lives),
                    episodes(t.median_recovery, seconds),
                    never_or(t.median_noticed),
                    t.false_alarms,
                    crate::adapt::ALARM_WINDOW * t.lives,
                    if t.healings == 0 { "-".into() } else { count(t.healed, t.healings) },
                    if t.healings == 0 { "-".into() } else { episodes(t.median_healing, seconds) },
                    if t.healings == 0 { "-".into() } else { never_or(t.median_heal_noticed) },
                );
                rows.push((name.clone(), event, at, t));
            }
        }
    }
    write_text(&o.dir.join("grid.md"), &md)?;
    write_json(&o.dir.join("grid.json"), &rows)?;
    Ok(out + &md + &format!("\ngrid in {}", o.dir.join("grid.md").display()))
}

/// Runs shard `i` of `n` of the sweep's lives and writes `shard.json`; no aggregate.
fn run_shard(
    o: &SweepOptions,
    modes: &[Option<Mode>],
    lives: &[(Option<Mode>, u64, PathBuf)],
    i: usize,
    n: usize,
) -> Result<String, Error> {
    let mine: Vec<(Option<Mode>, u64, PathBuf)> =
        lives.iter().enumerate().filter(|(k, _)| k % n == i - 1).map(|(_, l)| l.clone()).collect();
    let failures = run_lives(o, &mine)?;
    let failed: Vec<FailedLife> = failures
        .iter()
        .map(|(m, seed, why)| FailedLife { mode: m.map_or("", |m| m.name()).into(), seed: *seed, why: why.clone() })
        .collect();
    let ran = |l: &&(Option<Mode>, u64, PathBuf)| !failures.iter().any(|f| f.0 == l.0 && f.1 == l.1);
    let record = ShardRecord {
        shard: i,
        of: n,
        seeds: o.seeds.clone(),
        modes: modes.iter().map(|m| m.map_or("", |m| m.name()).to_string()).collect(),
        lives: mine.iter().filter(ran).filter_map(|l| l.2.strip_prefix(&o.dir).ok().map(Path::to_path_buf)).collect(),
        task: o.task,
        config: o.config.clone(),
        iterations: o.iterations,
        cycle: o.cycle,
        realtime: o.realtime,
        failed,
    };
    // Written with the failures too: the merge names them.
    write_json(&o.dir.join("shard.json"), &record)?;
    if !failures.is_empty() {
        let why: Vec<String> = failures.iter().map(|(_, seed, e)| format!("seed {seed}: {e}")).collect();
        return Err(Error::Usage(format!("shard {i}/{n}: lives failed: {}", why.join("; "))));
    }
    Ok(format!(
        "shard {i}/{n}: {} lives in {}; build the aggregate with `sweep --merge DIR... --dir OUT` over every shard's directory",
        mine.len(),
        o.dir.display()
    ))
}

/// Copies the lives of every shard in `o.merge` into `o.dir`, after checking that the shards
/// are one sweep (the same seeds and modes, shards 1..N each once) and that every life is
/// the life this sweep would run (its config.toml). The aggregate is then built as for a
/// sweep whose lives are all finished.
fn merge_shards(
    o: &SweepOptions,
    modes: &[Option<Mode>],
    lives: &[(Option<Mode>, u64, PathBuf)],
) -> Result<Vec<(Option<Mode>, u64, String)>, Error> {
    let names: Vec<String> = modes.iter().map(|m| m.map_or("", |m| m.name()).to_string()).collect();
    let mut seen = Vec::new();
    let mut shards = Vec::new();
    let mut of = None;
    let mut problems = Vec::new();
    let mut absent: Vec<(Option<Mode>, u64, String)> = Vec::new();
    for d in &o.merge {
        let r: ShardRecord = match read_json(&d.join("shard.json")) {
            Ok(r) => r,
            // A shard whose task never ended writes no shard.json; its lives are counted missing below.
            Err(_) if o.allow_missing && d.is_dir() => continue,
            Err(e) => return Err(Error::Usage(format!("--merge {}: not a shard's directory ({e})", d.display()))),
        };
        if r.seeds != o.seeds || r.modes != names {
            return Err(Error::Usage(format!(
                "--merge {}: shard of seeds {:?}, modes {:?}; this merge is of seeds {:?}, modes {:?} (the shards are not one sweep)",
                d.display(),
                r.seeds,
                r.modes,
                o.seeds,
                names
            )));
        }
        let expected: Vec<&Path> = lives.iter().filter_map(|l| l.2.strip_prefix(&o.dir).ok()).collect();
        if let Some(odd) = r.lives.iter().find(|l| !expected.contains(&l.as_path())) {
            return Err(Error::Usage(format!(
                "--merge {}: life {} is not one of this sweep's",
                d.display(),
                odd.display()
            )));
        }
        if of.is_some_and(|n| n != r.of) || seen.contains(&r.shard) || r.shard == 0 || r.shard > r.of {
            return Err(Error::Usage(format!(
                "--merge {}: shard {}/{} does not fit the others",
                d.display(),
                r.shard,
                r.of
            )));
        }
        for f in &r.failed {
            let mode = if f.mode.is_empty() { String::new() } else { format!(" ({})", f.mode) };
            problems.push(format!(
                "shard {}/{} ({}): seed {}{mode} failed: {}",
                r.shard,
                r.of,
                d.display(),
                f.seed,
                f.why
            ));
            absent.push((f.mode.parse().ok(), f.seed, f.why.clone()));
        }
        of = Some(r.of);
        seen.push(r.shard);
        shards.push((d, r.lives));
    }
    let n = of.ok_or_else(|| Error::Usage("--merge: none of the directories is a shard's".into()))?;
    for i in (1..=n).filter(|i| !seen.contains(i)) {
        problems.push(format!("shard {i}/{n}: not among the merged directories, or it did not finish (no shard.json)"));
        for (_, (m, seed, _)) in lives.iter().enumerate().filter(|(k, _)| k % n == i - 1) {
            absent.push((*m, *seed, format!("its shard ({i}/{n}) did not finish")));
        }
    }
    if !problems.is_empty() && !o.allow_missing {
        return Err(Error::Usage(format!(
            "--merge: the sweep is not whole:\n  {}\nmerge the rest anyway, without those lives, with --allow-missing",
            problems.join("\n  ")
        )));
    }
    let present: Vec<(Option<Mode>, u64, PathBuf)> =
        lives.iter().filter(|l| !absent.iter().any(|a| a.0 == l.0 && a.1 == l.1)).cloned().collect();
    let lives = &present[..];
    // Every life is copied into a staging directory and checked there; only then are they
    // moved into place, so a merge that fails leaves nothing half-copied, and the same merge
    // can be run again. A life already in place that is this sweep's, finished, is kept.
    let staging = o.dir.join(format!(".merging-{}", std::process::id()));
    let staged = stage_shards(o, &shards, lives, &staging);
    let moved = staged.and_then(|moves| {
        for (from, to) in moves {
            if let Some(parent) = to.parent() {
                std::fs::create_dir_all(parent).map_err(|source| crate::files::RunFileError::Io {
                    path: parent.into(),
                    action: "create",
                    source,
                })?;
            }
            std::fs::rename(&from, &to).map_err(|source| crate::files::RunFileError::Io {
                path: to.clone(),
                action: "move into place",
                source,
            })?;
        }
        Ok(())
    });
    let _ = std::fs::remove_dir_all(&staging);
    moved.map(|_| absent)
}

/// Copies every shard's lives that are not in place yet into `staging`, and checks that every
/// life of the sweep (in place or staged) is a finished life of its experiment. Returns the
/// moves that put the staged lives in place.
fn stage_shards(
    o: &SweepOptions,
    shards: &[(&PathBuf, Vec<PathBuf>)],
    lives: &[(Option<Mode>, u64, PathBuf)],
    staging: &Path,
) -> Result<Vec<(PathBuf, PathBuf)>, Error> {
    let mut moves = Vec::new();
    let sources: std::collections::BTreeMap<&Path, &PathBuf> =
        shards.iter().flat_map(|(d, ls)| ls.iter().map(move |l| (l.as_path(), *d))).collect();
    for (mode, seed, dir) in lives {
        let expected = crate::effective_config(&o.life(*mode, *seed, dir))?;
        let is_it = |d: &Path| {
            mdb_node::files::load_config(&d.join("config.toml")).ok().as_ref() == Some(&expected) && finished(d)
        };
        if dir.exists() {
            if is_it(dir) {
                continue;
            }
            return Err(Error::Usage(format!(
                "--merge: {} exists and is not a finished life of this sweep: remove it, or merge into another --dir",
                dir.display()
            )));
        }
        let rel = dir.strip_prefix(&o.dir).unwrap_or(dir);
        let Some(shard) = sources.get(rel) else {
            return Err(Error::Usage(format!("--merge: no shard holds {}", rel.display())));
        };
        let stage = staging.join(rel);
        copy_dir(&shard.join(rel), &stage)?;
        if !is_it(&stage) {
            return Err(Error::Usage(format!(
                "--merge: {} is not a finished life of this sweep's experiment (was the shard's experiment file changed since?)",
                shard.join(rel).display()
            )));
        }
        moves.push((stage, dir.clone()));
    }
    Ok(moves)
}

/// Copies directory `from` into `to` (which must not exist yet).
fn copy_dir(from: &Path, to: &Path) -> Result<(), Error> {
    let io = |path: &Path, action: &'static str| {
        let path = path.to_path_buf();
        move |source| Error::from(crate::files::RunFileError::Io { path, action, source })
    };
    if to.exists() {
        return Err(Error::Usage(format!("--merge: {} exists already (two shards ran the same life?)", to.display())));
    }
    std::fs::create_dir_all(to).map_err(io(to, "create"))?;
    for entry in std::fs::read_dir(from).map_err(io(from, "read"))? {
        let entry = entry.map_err(io(from, "read"))?;
        let (src, dst) = (entry.path(), to.join(entry.file_name()));
        if entry.file_type().map_err(io(&src, "read"))?.is_dir() {
            copy_dir(&src, &dst)?;
        } else {
            std::fs::copy(&src, &dst).map_err(io(&src, "copy"))?;
        }
    }
    Ok(())
}

/// The modes against real iterations: `modes.md`, `modes_efficiency.svg`, `modes_applied.svg`.
/// `per_mode`: each mode's lives.
/// `cfg`: the experiment of the lives (their scheduled events are marked and measured).
fn compare_modes(o: &SweepOptions, per_mode: &[(Mode, Vec<Lived>)], cfg: Option<&Config>) -> Result<String, Error> {
    let palette = [
        RGBColor(200, 30, 30),
        RGBColor(30, 60, 200),
        RGBColor(120, 120, 120),
        RGBColor(30, 150, 60),
        RGBColor(200, 120, 30),
        RGBColor(140, 40, 160),
    ];
    let mut series = Vec::new();
    let mut applied = Vec::new();
    let mut md = format!(
        "# Modes against real iterations: seeds {:?}\n\nReal iterations (episodes in the environment) until an episode first reaches efficiency 0.9; `settled`: from some iteration on, the median of every 20 stays ≥ 0.9; the mean efficiency of a life's first 25, 50 and 100 episodes and of the whole life is what the robot walked (the mean over lives). A rate comes with its 95 % interval; a median counts a life that never got there as beyond every other.\n\n| mode | first ≥ 0.9 (median) | lives that reached it | settled (median) | lives settled | mean efficiency, episodes 1–25 | 1–50 | 1–100 | whole life | first ≥ 0.9, per life |\n|---|---|---|---|---|---|---|---|---|---|\n",
        o.seeds
    );
    let mut medians = Vec::new();
    for (i, (mode, lives)) in per_mode.iter().enumerate() {
        let effs = || lives.iter().map(|l| l.efficiency.as_slice());
        let firsts: Vec<Option<u64>> = effs().map(|e| first_reaching(e, 0.9)).collect();
        let settled: Vec<Option<u64>> = effs().map(|e| settled_at(e, 0.9, 20)).collect();
        let bests: Vec<Vec<f64>> = effs().map(best_so_far).collect();
        let n = bests.iter().map(Vec::len).max().unwrap_or(0);
        series.push((mode.name(), across_seeds(&bests, 0.5), palette[i % palette.len()]));
        // What the robot did: the sliding median of 20 of its episodes, median over seeds.
        applied.push((mode.name(), across_seeds(&sliding_medians(lives), 0.5), palette[i % palette.len()]));
        // Seeds that never got there count as beyond the life (the median is then a bound).
        let med = |v: &[Option<u64>]| finite_or_beyond(median_beyond(v.iter().copied()), n);
        let rate = |v: &[Option<u64>]| {
            let r = Rate::of(v.iter().flatten().count(), v.len());
            format!("{} of {} ({r})", r.count, r.lives)
        };
        // The mean over lives of each life's mean of its first k episodes (`-` when a life is shorter).
        let walked = |k: Option<usize>| {
            let means: Option<Vec<f64>> = effs().map(|e| mean_of_first(e, k.unwrap_or(e.len()))).collect();
            means
                .filter(|m| !m.is_empty())
                .map_or("-".into(), |m| format!("{:.2}", m.iter().sum::<f64>() / m.len() as f64))
        };
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            mode.name(),
            med(&firsts),
            rate(&firsts),
            med(&settled),
            rate(&settled),
            walked(Some(25)),
            walked(Some(50)),
            walked(Some(100)),
            walked(None),
            firsts.iter().map(|f| f.map_or("-".into(), |x| x.to_string())).collect::<Vec<_>>().join(" "),
        );
        medians.push((mode.name(), median_beyond(firsts.iter().copied())));
    }
    if let Some(mdb) = medians.iter().find(|m| m.0 == "mdb") {
        let others: Vec<&(&str, f64)> = medians.iter().filter(|m| m.0 != "mdb").collect();
        if !others.is_empty() {
            let _ = writeln!(
                md,
                "\nReal iterations to a first 0.9, medians, against the mechanism's ({}):\n\n| mode | its median | its / mdb's | target |\n|---|---|---|---|",
                finite_or_beyond(mdb.1, n_iterations(per_mode))
            );
            for (name, theirs) in others {
                let ratio = if mdb.1.is_finite() && theirs.is_finite() {
                    format!("{:.2}", theirs / mdb.1)
                } else {
                    "undefined (a median is beyond the life)".into()
                };
                let target = match *name {
                    "model-free" => "≥ 3 (the MDB's at most ⅓ of the model-free GA's)",
                    "hill-climb" | "cmaes" | "bo" => "≥ 2 (the MDB's at most ½ of the best real-world search's)",
                    _ => "-",
                };
                let _ = writeln!(
                    md,
                    "| {name} | {} | {ratio} | {target} |",
                    finite_or_beyond(*theirs, n_iterations(per_mode))
                );
            }
        }
    }
    if let Some(cfg) = cfg.filter(|c| c.events.iter().any(|e| e.kind.changes_world())) {
        let _ = writeln!(
            md,
            "\nAdaptation to the scheduled changes (each mode's target: 80 % of the lower of its own median of the 20 iterations before and the changed robot's best; see each mode's sweep.md):\n\n| mode | event | recovery |\n|---|---|---|"
        );
        for (mode, lives) in per_mode {
            for (e, v) in adaptations(o, cfg, lives) {
                let _ = writeln!(md, "| {} | {} at {} | {} |", mode.name(), e.label(), e.at, recovery(&v));
            }
        }
    }
    let marks = cfg.map(event_marks).unwrap_or_default();
    line_chart_marked(
        &o.dir.join("modes_efficiency.svg"),
        "Best efficiency so far against real iterations: median over seeds",
        "efficiency",
        &series,
        false,
        &marks,
    )?;
    line_chart_marked(
        &o.dir.join("modes_applied.svg"),
        "Efficiency of the applied strategies (sliding median of 20): median over seeds",
        "efficiency",
        &applied,
        false,
        &marks,
    )?;
    let _ = writeln!(md, "\n![modes](modes_efficiency.svg)\n\n![applied](modes_applied.svg)");
    write_text(&o.dir.join("modes.md"), &md)?;
    for f in ["modes_efficiency", "modes_applied"] {
        png_beside(&o.dir.join(format!("{f}.svg")))?;
    }
    Ok(md)
}

fn write_text(path: &Path, text: &str) -> Result<(), Error> {
    std::fs::write(path, text)
        .map_err(|source| crate::files::RunFileError::Io { path: path.to_path_buf(), action: "write", source }.into())
}

/// Quantile `q` over seeds, iteration by iteration (a seed shorter than the others drops out).
pub(crate) fn across_seeds(curves: &[Vec<f64>], q: f64) -> Vec<(f64, f64)> {
    let n = curves.iter().map(Vec::len).max().unwrap_or(0);
    (0..n)
        .filter_map(|k| {
            let v: Vec<f64> = curves.iter().filter_map(|c| c.get(k).copied()).filter(|x| x.is_finite()).collect();
            (!v.is_empty()).then(|| ((k + 1) as f64, quantile(&v, q)))
        })
        .collect()
}

/// Each curve as the median of its last 20 values.
fn sliding_medians(lives: &[Lived]) -> Vec<Vec<f64>> {
    lives.iter().map(|l| sliding_median(&l.efficiency, 20)).collect()
}

/// Simulated episodes the changed robot's best is searched over (CMA-ES, offline), unless
/// `sweep --optimum-episodes` says otherwise: within 0.003 of a search three times as long.
pub const OPTIMUM_EPISODES: usize = 1000;

/// The changed robot's best efficiency at each scheduled event ([`landscape::optimum`] over
/// `episodes`), cached in `dir/optima.json` for the sweep's modes and later runs. None for a
/// foreign environment (its robot is not rapier's).
///
/// [`landscape::optimum`]: mdb_environment::landscape::optimum
fn damaged_optima(dir: &Path, cfg: &Config, episodes: usize) -> Vec<Option<f64>> {
    /// `optima.json`: the changed robot's best per event, for the events it was made for.
    #[derive(Serialize, Deserialize)]
    struct Optima {
        events: Vec<String>,
        episodes: usize,
        optima: Vec<Option<mdb_environment::landscape::Optimum>>,
    }
    let cache = dir.join("optima.json");
    let key: Vec<String> = cfg.events.iter().map(|e| format!("{} at {}", e.label(), e.at)).collect();
    let cached = read_json::<Optima>(&cache).ok().filter(|c| c.events == key && c.episodes == episodes);
    let optima = cached.map(|c| c.optima).unwrap_or_else(|| {
        let v: Vec<_> = cfg
            .events
            .iter()
            .map(|e| {
                (cfg.task.walks() && e.kind.changes_world() && cfg.environment.is_none())
                    .then(|| mdb_environment::landscape::optimum(cfg, e.at, episodes, 1))
            })
            .collect();
        let record = Optima { events: key, episodes, optima: v.clone() };
        let _ = crate::files::write_json(&cache, &record);
        v
    });
    optima.iter().map(|o| o.as_ref().map(|o| o.efficiency as f64)).collect()
}

/// Within how many iterations of an event a seed must recover to count.
const RECOVERY_LIMIT: u64 = 20;

/// The adaptation of each seed's curve to each scheduled change of the world, against the
/// changed robot's best (searched once, for the sweep's directory).
fn adaptations<'a>(
    o: &SweepOptions,
    cfg: &'a Config,
    lives: &[Lived],
) -> Vec<(&'a mdb_experiment::events::Event, Vec<(u64, Adaptation)>)> {
    let optima = damaged_optima(&o.dir, cfg, o.optimum_episodes);
    cfg.events
        .iter()
        .zip(optima)
        .filter(|(e, _)| e.kind.changes_world())
        .map(|(e, opt)| {
            let v = lives.iter().filter_map(|l| {
                let life = Life { efficiency: &l.efficiency, surprise: &l.surprise };
                Some((l.seed, adaptation(life, e.at, e.until, &e.label(), opt)?))
            });
            (e, v.collect())
        })
        .collect()
}

/// Within how many episodes of its healing a seed must walk at [`HEALED`] again to count.
const HEALED_LIMIT: u64 = 5;

/// What the lives of one event did, over seeds: the numbers of the grid's table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Tally {
    pub lives: usize,
    pub optimum: Option<f64>,
    /// Lives back at their target within [`RECOVERY_LIMIT`] episodes, and the median of all
    /// (a life that never recovered counts as beyond every other: `None` when the median is).
    pub recovered: usize,
    pub median_recovery: Option<f64>,
    pub median_noticed: Option<f64>,
    /// False alarms over every life's [`crate::adapt::ALARM_WINDOW`] intact episodes.
    pub false_alarms: u64,
    /// Lives healed: walking at [`HEALED`] within [`HEALED_LIMIT`] episodes of the healing.
    pub healings: usize,
    pub healed: usize,
    pub median_healing: Option<f64>,
    pub median_heal_noticed: Option<f64>,
}

impl Tally {
    fn of(v: &[(u64, Adaptation)]) -> Self {
        let med = |x: Vec<Option<u64>>| Some(median_beyond(x)).filter(|m| m.is_finite());
        let heals: Vec<&crate::adapt::Healing> = v.iter().filter_map(|(_, a)| a.healing.as_ref()).collect();
        Tally {
            lives: v.len(),
            optimum: v.iter().find_map(|(_, a)| a.optimum),
            recovered: v.iter().filter(|(_, a)| a.recovered_after.is_some_and(|x| x <= RECOVERY_LIMIT)).count(),
            median_recovery: med(v.iter().map(|(_, a)| a.recovered_after).collect()),
            median_noticed: med(v.iter().map(|(_, a)| a.noticed_after).collect()),
            false_alarms: v.iter().map(|(_, a)| a.false_alarms).sum(),
            healings: heals.len(),
            healed: heals.iter().filter(|h| h.healed_after.is_some_and(|x| x <= HEALED_LIMIT)).count(),
            median_healing: med(heals.iter().map(|h| h.healed_after).collect()),
            median_heal_noticed: med(heals.iter().map(|h| h.noticed_after).collect()),
        }
    }
}

/// The median of what lives reached, a life that never got there counting as beyond every
/// other (infinite when the median is such a life).
fn median_beyond(v: impl IntoIterator<Item = Option<u64>>) -> f64 {
    median(&v.into_iter().map(|x| x.map_or(f64::INFINITY, |x| x as f64)).collect::<Vec<_>>())
}

/// "never", or a median to the episode.
fn never_or(m: Option<f64>) -> String {
    m.map_or("never".into(), |m| format!("{m:.0}"))
}

/// "never", or a median of episodes with what it is in the robot's time.
fn episodes(v: Option<f64>, seconds: f64) -> String {
    v.map_or("never".into(), |e| format!("{e:.0} ({:.1} min)", e * seconds / 60.0))
}

/// "recovered within 20 iterations in 5 of 10 seeds; median 24 iterations; ..."
fn recovery(v: &[(u64, Adaptation)]) -> String {
    let t = Tally::of(v);
    let mut line = format!(
        "recovered within {RECOVERY_LIMIT} iterations in {} of {} seeds; median {} iterations; surprise noticed after a median of {} ({} false alarms in the {} intact episodes before)",
        t.recovered,
        t.lives,
        never_or(t.median_recovery),
        never_or(t.median_noticed),
        t.false_alarms,
        crate::adapt::ALARM_WINDOW * t.lives,
    );
    if t.healings > 0 {
        line += &format!(
            "; healed (back at {HEALED} within {HEALED_LIMIT}) in {} of {}, median {}, noticed after {}",
            t.healed,
            t.healings,
            never_or(t.median_healing),
            never_or(t.median_heal_noticed)
        );
    }
    line
}

/// What [`aggregate`] made of one mode's lives: `sweep.md`'s text, each life's curves and its
/// measures (in the same order).
struct Aggregate {
    md: String,
    lives: Vec<Lived>,
    seeds: Vec<SeedResult>,
}

/// One life of a sweep, as the comparisons read it: its efficiency and surprise per episode.
struct Lived {
    seed: u64,
    efficiency: Vec<f64>,
    surprise: Vec<f64>,
}

fn aggregate(o: &SweepOptions, out_dir: &Path, dirs: &[PathBuf], failures: &[(u64, &str)]) -> Result<Aggregate, Error> {
    let mut per_seed = Vec::new();
    let mut lives: Vec<Lived> = Vec::new();
    let mut mses: Vec<Vec<f64>> = Vec::new();
    let mut task = o.task.unwrap_or(Task::Walk);
    for (seed, dir) in o.seeds.iter().zip(dirs) {
        if failures.iter().any(|f| f.0 == *seed) {
            continue;
        }
        let Ok((t, rows)) = read_iterations(&dir.join("iterations.csv")) else { continue };
        task = t;
        let head = crate::report::report(dir)?;
        let s: Option<Summary> = read_json(&dir.join("summary.json")).ok();
        let eff: Vec<f64> = rows.iter().map(|r| r.efficiency as f64).collect();
        let end = ending(&eff, 0.9, 20);
        lives.push(Lived { seed: *seed, efficiency: eff, surprise: rows.iter().map(|r| r.surprise()).collect() });
        mses.push(rows.iter().map(|r| r.world_model_mse as f64).collect());
        per_seed.push(SeedResult {
            seed: *seed,
            settled_at: head.efficiency_settled_at,
            final_efficiency: s.as_ref().map_or(f64::NAN, |s| s.final_efficiency),
            final_gait_class: head.final_gait_class.clone(),
            late_cones_reached_share: head.late_cones_reached_share,
            mse_180: head.world_model_mse_at.get("180").copied().flatten(),
            wall_seconds: s.as_ref().map_or(f64::NAN, |s| s.wall_seconds),
            final_strategy: s.as_ref().map(|s| s.final_strategy.clone()).unwrap_or_default(),
            peer: None,
            rapier: None,
            ending: Some(end),
        });
    }
    let cfg = dirs.iter().find_map(|d| mdb_node::files::load_config(&d.join("config.toml")).ok());
    let walk_cfg = cfg.as_ref().filter(|c| c.task.walks());
    let gaits: Vec<[f32; 6]> =
        per_seed.iter().map(|s| <[f32; 6]>::try_from(s.final_strategy.as_slice()).unwrap_or([0.0; 6])).collect();
    if let (Some(peer), Some(cfg)) = (&o.peer, walk_cfg) {
        let walks = crate::peer::walk(peer, cfg, &gaits, out_dir)?;
        crate::peer::clean(out_dir)?;
        per_seed.iter_mut().zip(walks.into_iter().skip(1)).for_each(|(s, w)| s.peer = Some(w));
    }
    // Lives learnt in a foreign environment: do their gaits walk in rapier?
    if let Some(cfg) = walk_cfg.filter(|c| c.environment.is_some()) {
        let walks = crate::peer::walk_in_rapier(cfg, &gaits)?;
        per_seed.iter_mut().zip(walks.into_iter().skip(1)).for_each(|(s, w)| s.rapier = Some(w));
    }
    let diagnosed = match (o.diagnose, cfg.as_ref()) {
        (Some(every), Some(c)) if c.task.walks() && c.mode == Mode::Mdb => diagnose_lives(o, out_dir, dirs, every)?,
        _ => Vec::new(),
    };
    let sm = sliding_medians(&lives);
    let (blue, grey) = (RGBColor(30, 60, 200), RGBColor(150, 150, 200));
    // Median and interquartile band over seeds.
    let quartiles = |c: &[Vec<f64>]| {
        [
            ("25–75 % of lives", across_seeds(c, 0.25), grey),
            ("median over lives", across_seeds(c, 0.5), blue),
            ("", across_seeds(c, 0.75), grey),
        ]
    };
    let marks = cfg.as_ref().map(event_marks).unwrap_or_default();
    line_chart_marked(
        &out_dir.join("efficiency.svg"),
        "Efficiency over seeds (sliding median of 20): median and interquartile band",
        "efficiency",
        &quartiles(&sm),
        false,
        &marks,
    )?;
    // The baselines have no world model.
    let has_models = mses.iter().flatten().any(|m| m.is_finite());
    if has_models {
        line_chart_marked(
            &out_dir.join("world_model_mse.svg"),
            "World-model MSE over seeds: median and interquartile band",
            "MSE",
            &quartiles(&mses),
            true,
            &marks,
        )?;
    }
    let settled: Vec<f64> = per_seed.iter().filter_map(|s| s.settled_at.map(|x| x as f64)).collect();
    let tripods = per_seed.iter().filter(|s| s.final_gait_class.as_deref() == Some("tripod")).count();
    let (settled_rate, tripod_rate) = (Rate::of(settled.len(), per_seed.len()), Rate::of(tripods, per_seed.len()));
    let mut md = format!("# Sweep: task {}, seeds {:?}\n\n", task.name(), o.seeds);
    let in_rapier = per_seed.iter().any(|s| s.rapier.is_some());
    let (rapier_head, rapier_rule) =
        if in_rapier { (" in rapier: forward (share of its tripod), lateral |", "---|") } else { ("", "") };
    let _ = writeln!(md, "| seed | settled at (eff. ≥ 0.9) | final efficiency | final gait | late cones reached | MSE at 180 | in the MuJoCo peer: forward (share of its tripod), lateral |{rapier_head} wall s |\n|---|---|---|---|---|---|---|{rapier_rule}---|");
    let walked = |w: Option<crate::peer::PeerWalk>| {
        w.map_or("-".into(), |p| {
            format!(
                "{:.3} m ({:.0} %), {:+.3} m{}",
                p.forward,
                100.0 * p.share_of_tripod,
                p.lateral,
                if p.walks() { "" } else { " ✗" }
            )
        })
    };
    for s in &per_seed {
        let rapier = if in_rapier { format!(" {} |", walked(s.rapier)) } else { String::new() };
        let _ = writeln!(
            md,
            "| {} | {} | {:.3} | {} | {} | {} | {} |{rapier} {:.1} |",
            s.seed,
            s.settled_at.map_or("never".into(), |v| v.to_string()),
            s.final_efficiency,
            s.final_gait_class.as_deref().unwrap_or("-"),
            s.late_cones_reached_share.map_or("-".into(), |v| format!("{:.0} %", v * 100.0)),
            s.mse_180.map_or("-".into(), |v| format!("{v:.1e}")),
            walked(s.peer),
            s.wall_seconds,
        );
    }
    let med_settled = if settled.is_empty() { "never".into() } else { format!("{:.0}", median(&settled)) };
    let _ = writeln!(md, "\n| | ours | paper |\n|---|---|---|");
    if task.walks() {
        let _ = writeln!(
            md,
            "| seeds whose final gait is a tripod | {} of {} (rate {} at 95 %) | the tripod, at iteration 300 (one robot) |",
            tripod_rate.count, tripod_rate.lives, tripod_rate
        );
        let _ = writeln!(
            md,
            "| seeds settled at efficiency ≥ 0.9 | {} of {} (median iteration {med_settled}; rate {} at 95 %) | tends to 1 by ~300 |",
            settled_rate.count, settled_rate.lives, settled_rate
        );
        let count = |k: Ending| per_seed.iter().filter(|s| s.ending == Some(k)).count();
        let _ = writeln!(
            md,
            "| how the unsettled lives end | {} lost a median of 20 ≥ 0.9 they had held, {} reached 0.9 in episodes only, {} never reached it | – |",
            count(Ending::Lost),
            count(Ending::Touched),
            count(Ending::Never)
        );
        let m: Vec<f64> = per_seed.iter().filter_map(|s| s.mse_180).collect();
        let q = median(&m);
        let mse = match (q.is_finite(), has_models) {
            (true, _) => format!("{q:.1e}"),
            (false, true) => "- (lives shorter than 180)".into(),
            (false, false) => "- (no world model)".into(),
        };
        let _ =
            writeln!(md, "| world-model error small | median MSE at 180: {mse} | \"very small about iteration 180\" |");
        // The final gaits walked in the other engine: the MuJoCo peer, or rapier for a foreign
        // environment's lives.
        let engines = [
            ("the MuJoCo peer", per_seed.iter().filter_map(|s| s.peer).collect::<Vec<_>>()),
            ("rapier", per_seed.iter().filter_map(|s| s.rapier).collect()),
        ];
        for (engine, walked) in engines {
            if !walked.is_empty() {
                let _ = writeln!(
                    md,
                    "| final gaits that walk in {engine} (≥ {:.0} % of its tripod's distance, < {} m lateral) | {} of {} | (no second engine) |",
                    100.0 * crate::peer::SHARE_OF_TRIPOD,
                    crate::peer::MAX_LATERAL_M,
                    walked.iter().filter(|p| p.walks()).count(),
                    walked.len()
                );
            }
        }
    } else {
        let sh: Vec<f64> = per_seed.iter().filter_map(|s| s.late_cones_reached_share).collect();
        let _ = writeln!(
            md,
            "| share of cones reached (not lost) after iteration 400, median | {:.0} % | consistent by ~420 |",
            100.0 * median(&sh)
        );
    }
    let mut recoveries = Vec::new();
    if let Some(cfg) = cfg.filter(|c| !c.events.is_empty()) {
        let _ = writeln!(
            md,
            "\n## Adaptation to the scheduled events\n\nTarget: 80 % of the lower of the median efficiency of the 20 iterations before the event and the changed robot's best (CMA-ES, offline, over {} simulated episodes); recovered when the median of the last 5 iterations is back at the target (before any healing). Noticed: the median of the robot's last 3 surprises (|real − predicted internal state|) is 4 times the median of the 20 before the event. Healed: the median of the last 5 iterations after the healing is back at {HEALED}.\n\n| seed | event | before | dip | changed robot's best | target | recovered after (iterations) | noticed after | false alarms before | healed after | healing noticed after |\n|---|---|---|---|---|---|---|---|---|---|---|",
            o.optimum_episodes
        );
        let per_event = adaptations(o, &cfg, &lives);
        let never = |v: Option<u64>| v.map_or("never".into(), |r| r.to_string());
        for (seed, a) in per_event.iter().flat_map(|(_, v)| v) {
            let _ = writeln!(
                md,
                "| {seed} | {} at {} | {:.3} | {:.3} | {} | {:.3} | {} | {} | {} | {} | {} |",
                a.event,
                a.at,
                a.before,
                a.dip,
                a.optimum.map_or("-".into(), |v| format!("{v:.3}")),
                a.target,
                never(a.recovered_after),
                never(a.noticed_after),
                a.false_alarms,
                a.healing.as_ref().map_or("-".into(), |h| never(h.healed_after)),
                a.healing.as_ref().map_or("-".into(), |h| never(h.noticed_after)),
            );
            recoveries.push((*seed, a.clone()));
        }
        for (e, v) in &per_event {
            let _ = writeln!(md, "\n**{} at {}: {}.**", e.label(), e.at, recovery(v));
        }
    }
    if !failures.is_empty() {
        let _ = writeln!(md, "\nLives that failed (their run directories keep what they wrote):\n");
        for (seed, why) in failures {
            let _ = writeln!(md, "- seed {seed}: {why}");
        }
    }
    let _ = writeln!(md, "\n![efficiency](efficiency.svg)");
    if has_models {
        let _ = writeln!(md, "\n![world-model MSE](world_model_mse.svg)");
    }
    if !diagnosed.is_empty() {
        let _ = writeln!(
            md,
            "\n## Where the lives stall (`diagnose`, median over {} lives)\n\n{}\n![diagnose](diagnose.svg)",
            diagnosed.len(),
            crate::diagnose::median_table(&diagnosed, o.diagnose.map_or(50, |k| (50 / k).max(1) * k))
        );
    }
    write_text(&out_dir.join("sweep.md"), &md)?;
    png_beside(&out_dir.join("efficiency.svg"))?;
    if has_models {
        png_beside(&out_dir.join("world_model_mse.svg"))?;
    }
    let record =
        SweepRecord { task, settled: settled_rate, tripods: tripod_rate, seeds: per_seed, adaptation: recoveries };
    crate::files::write_json(&out_dir.join("sweep.json"), &record)?;
    Ok(Aggregate { md: md + &format!("\nsweep in {}", out_dir.display()), lives, seeds: record.seeds })
}

/// The longest life of the modes' curves.
fn n_iterations(per_mode: &[(Mode, Vec<Lived>)]) -> usize {
    per_mode.iter().flat_map(|m| m.1.iter().map(|l| l.efficiency.len())).max().unwrap_or(0)
}

/// A median of iterations, or "> n" when it lies beyond the life.
fn finite_or_beyond(v: f64, n: usize) -> String {
    if v.is_finite() {
        format!("{v:.0}")
    } else {
        format!("> {n}")
    }
}

/// `diagnose` on every life in `dirs` (one probe set for all, cached in `out_dir`), and the
/// median figure `out_dir/diagnose.svg`.
fn diagnose_lives(
    o: &SweepOptions,
    out_dir: &Path,
    dirs: &[PathBuf],
    every: u64,
) -> Result<Vec<Vec<DiagnoseRow>>, Error> {
    let mut lives = Vec::new();
    for dir in dirs.iter().filter(|d| d.join("pairs.log").is_file()) {
        let d = DiagnoseOptions { run_dir: dir.clone(), every, probe_cache: Some(out_dir.join("probes.json")) };
        lives.push(crate::diagnose::diagnose(&d)?);
    }
    if !lives.is_empty() {
        let title = format!("Where the lives stall: seeds {:?}", o.seeds);
        crate::diagnose::draw(&out_dir.join("diagnose.svg"), &title, &lives)?;
    }
    Ok(lives)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seeds_parse() {
        assert_eq!(parse_seeds("1..4").unwrap(), vec![1, 2, 3, 4]);
        assert_eq!(parse_seeds("7").unwrap(), vec![7]);
        assert_eq!(parse_seeds("1,5,9").unwrap(), vec![1, 5, 9]);
        assert!(parse_seeds("5..1").is_err() && parse_seeds("x").is_err());
    }

    /// `--shard` given, or read from a Slurm array task's or a Kubernetes Indexed Job's
    /// environment; every way of getting it wrong is refused naming what is wrong.
    #[test]
    fn shards_are_given_or_read_from_the_cluster_engine() {
        let env = |vars: &'static [(&'static str, &'static str)]| {
            move |name: &str| vars.iter().find(|(k, _)| *k == name).map(|(_, v)| v.to_string())
        };
        let none = env(&[]);
        assert_eq!(parse_shard("3/8", none).unwrap(), (3, 8));
        for bad in ["0/8", "9/8", "3", "x/8", "auto/x"] {
            assert!(parse_shard(bad, none).is_err(), "{bad}");
        }
        let err = |s: &str, e: &dyn Fn(&str) -> Option<String>| parse_shard(s, e).unwrap_err().to_string();
        assert!(err("auto", &none).contains("SLURM_ARRAY_TASK_ID"), "{}", err("auto", &none));
        assert!(err("auto/4", &none).contains("JOB_COMPLETION_INDEX"));
        // Slurm: --array=1-8 and --array=0-7 are the same eight shards.
        let one_based =
            env(&[("SLURM_ARRAY_TASK_ID", "3"), ("SLURM_ARRAY_TASK_COUNT", "8"), ("SLURM_ARRAY_TASK_MIN", "1")]);
        let zero_based =
            env(&[("SLURM_ARRAY_TASK_ID", "2"), ("SLURM_ARRAY_TASK_COUNT", "8"), ("SLURM_ARRAY_TASK_MIN", "0")]);
        assert_eq!(parse_shard("auto", one_based).unwrap(), (3, 8));
        assert_eq!(parse_shard("auto", zero_based).unwrap(), (3, 8));
        assert_eq!(parse_shard("auto/8", one_based).unwrap(), (3, 8));
        assert!(err("auto/4", &one_based).contains("8 tasks, not 4"));
        let garbled = env(&[("SLURM_ARRAY_TASK_ID", "three"), ("SLURM_ARRAY_TASK_COUNT", "8")]);
        assert!(err("auto", &garbled).contains("SLURM_ARRAY_TASK_ID=three"));
        // Kubernetes: the completion index counts from 0.
        let k8s = env(&[("JOB_COMPLETION_INDEX", "0")]);
        assert_eq!(parse_shard("auto/5", k8s).unwrap(), (1, 5));
        assert!(err("auto/5", &env(&[("JOB_COMPLETION_INDEX", "5")])).contains("shard 6 of 5"));
    }
}
