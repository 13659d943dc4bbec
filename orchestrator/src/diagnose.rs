//! `orchestrator diagnose RUN_DIR`: where a life stalls — model, memory or search.
//!
//! The life is replayed in this process from its pair log and its seed: the same evolvers'
//! cores are fed the same pairs in the same order, so they pass through the very states they
//! had (each replayed strategy is checked, bit for bit, against the one the robot applied).
//! Every `every` iterations the replay measures:
//!
//! * **model**: how well the current world model (with the internal model) ranks gaits it has
//!   never tried — its Spearman correlation with the true outcome over a fixed probe set (200
//!   random phase sets, the 32 gaits with every leg at 0 or π, the named gaits; each scored
//!   once by a real episode, cached per robot in `RUN_DIR/diagnose/probes.json`) — and the
//!   gaits it has (the short-term memory's own pairs);
//! * **memory**: how diverse the short-term memory is (mean distance between its gaits, after
//!   the common phase shift that aligns them, rad);
//! * **search**: how diverse the strategy memory is (the same over the 120 strategies), the
//!   best true outcome seen so far, and how wrong the models were about the strategy chosen;
//! * **the neighbourhood** of the gait applied: each leg's phase moved ±0.1 rad alone, and 12
//!   gaits within a Gaussian of 0.3 rad in every leg, each scored by a real episode in the
//!   world of that iteration: how much better the best of them is (is the life at a local
//!   optimum of the true landscape, or is a better gait within reach?) and how well the models
//!   rank them (do they know which way is up, where the robot is?);
//! * **the way to the tripod**: the straight line of phases from the gait applied to its
//!   nearest tripod (after the common shift that aligns them), as the models see it — whether
//!   they believe the tripod is better, and whether a rim on the way or the members'
//!   disagreement (what pessimism charges) keeps the strategy search from it.
//!
//! Written to `RUN_DIR/diagnose/diagnose.csv` and drawn in `diagnose.svg`/`.png`.

use crate::error::Error;
use crate::files::{read_iterations, RunFileError};
use crate::report::{line_chart, png_beside};
use mdb_core::{Codec, VirtualEnvironment};
use mdb_environment::gait::{aligning_shift, phase_distance, wrap_pi, NAMED_GAITS};
use mdb_environment::landscape::{evaluate, phase_sets};
use mdb_experiment::config::{Config, Mode};
use mdb_internal_evolver::InternalEvolver;
use mdb_node::learner::Learner;
use mdb_strategy_evolver::StrategyEvolver;
use mdb_wire::StoredPair;
use mdb_world_evolver::WorldEvolver;
use plotters::style::RGBColor;
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// One measurement of the replayed life.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DiagnoseRow {
    pub iteration: u64,
    /// Spearman correlation of the models' predicted internal state with the true one over the
    /// probe set (1: the model ranks unseen gaits as the world does).
    pub probe_rank_correlation: f64,
    /// The same over the short-term memory's own pairs.
    pub stm_rank_correlation: f64,
    /// Mean distance between the short-term memory's gaits (rad, after the aligning shift).
    pub stm_diversity: f64,
    /// Mean distance between the strategy memory's gaits (rad).
    pub population_diversity: f64,
    /// The best efficiency of any episode so far.
    pub best_efficiency_so_far: f64,
    /// |predicted − real| internal state of the strategy applied in this iteration.
    pub chosen_error: f64,
    /// The true internal state of the probe the models rank best, and of the best probe.
    pub probe_predicted_best: f64,
    pub probe_true_best: f64,
    /// The true internal state of the gait applied minus that of its best neighbour (> 0: a
    /// better gait within reach; ≤ 0: a local optimum of the true landscape).
    pub local_headroom: f64,
    /// The best neighbour's efficiency minus the applied gait's.
    pub local_efficiency_gain: f64,
    /// Spearman correlation of the models' predictions with the truth over the neighbours.
    pub local_rank_correlation: f64,
    /// How far the gait applied is from the nearest tripod (rad, largest leg, after the shift).
    pub tripod_distance: f64,
    /// The tripod's true internal state (the probe) minus the gait applied's real one (< 0: the
    /// tripod is better).
    pub tripod_true_gap: f64,
    /// The same as the models predict it (the members' mean; < 0: they believe it is better).
    pub tripod_predicted_gap: f64,
    /// The most the models' prediction rises on the straight line to the tripod above the
    /// gait applied's (≥ 0; > 0: a rim the search must cross).
    pub tripod_predicted_rim: f64,
    /// The members' spread at the tripod minus at the gait applied (what pessimism charges).
    pub tripod_spread_gap: f64,
}

impl DiagnoseRow {
    pub const HEADER: &'static str = "iteration,probe_rank_correlation,stm_rank_correlation,stm_diversity,population_diversity,best_efficiency_so_far,chosen_error,probe_predicted_best,probe_true_best,local_headroom,local_efficiency_gain,local_rank_correlation,tripod_distance,tripod_true_gap,tripod_predicted_gap,tripod_predicted_rim,tripod_spread_gap";
    fn to_line(&self) -> String {
        format!(
            "{},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4}",
            self.iteration,
            self.probe_rank_correlation,
            self.stm_rank_correlation,
            self.stm_diversity,
            self.population_diversity,
            self.best_efficiency_so_far,
            self.chosen_error,
            self.probe_predicted_best,
            self.probe_true_best,
            self.local_headroom,
            self.local_efficiency_gain,
            self.local_rank_correlation,
            self.tripod_distance,
            self.tripod_true_gap,
            self.tripod_predicted_gap,
            self.tripod_predicted_rim,
            self.tripod_spread_gap
        )
    }
}

/// Spearman's rank correlation (ties get the mean rank); NaN for fewer than 3 values.
pub fn spearman(a: &[f64], b: &[f64]) -> f64 {
    fn ranks(v: &[f64]) -> Vec<f64> {
        let mut idx: Vec<usize> = (0..v.len()).collect();
        idx.sort_by(|&i, &j| v[i].total_cmp(&v[j]));
        let mut r = vec![0.0; v.len()];
        let mut k = 0;
        while k < idx.len() {
            let mut e = k;
            while e + 1 < idx.len() && v[idx[e + 1]] == v[idx[k]] {
                e += 1;
            }
            for &i in &idx[k..=e] {
                r[i] = (k + e) as f64 / 2.0;
            }
            k = e + 1;
        }
        r
    }
    if a.len() < 3 || a.len() != b.len() {
        return f64::NAN;
    }
    let (ra, rb) = (ranks(a), ranks(b));
    let n = a.len() as f64;
    let (ma, mb) = (ra.iter().sum::<f64>() / n, rb.iter().sum::<f64>() / n);
    let cov: f64 = ra.iter().zip(&rb).map(|(x, y)| (x - ma) * (y - mb)).sum();
    let (va, vb): (f64, f64) = (ra.iter().map(|x| (x - ma).powi(2)).sum(), rb.iter().map(|y| (y - mb).powi(2)).sum());
    if va == 0.0 || vb == 0.0 {
        return 0.0;
    }
    cov / (va * vb).sqrt()
}

/// The mean distance between the gaits of a set (rad; see [`phase_distance`]).
fn diversity<'a>(gaits: impl Iterator<Item = &'a [f32]>) -> f64 {
    let g: Vec<[f32; 6]> = gaits.filter_map(|x| <[f32; 6]>::try_from(x).ok()).collect();
    let (mut sum, mut n) = (0.0, 0usize);
    for i in 0..g.len() {
        for j in i + 1..g.len() {
            sum += phase_distance(&g[i], &g[j]) as f64;
            n += 1;
        }
    }
    if n == 0 {
        0.0
    } else {
        sum / n as f64
    }
}

/// How far a neighbour's leg is moved alone (rad), and the spread of the neighbours moved in
/// every leg.
const STEP: f32 = 0.1;
const NEAR_SD: f32 = 0.3;
const NEAR: usize = 12;

/// The neighbourhood of `gait` (see the module): first `gait` itself, then each leg ±[`STEP`],
/// then [`NEAR`] gaits moved by a Gaussian of [`NEAR_SD`] in every leg, drawn from a stream of
/// `iteration` (the same neighbours for the same replay).
fn neighbours(gait: [f32; 6], iteration: u64) -> Vec<(String, [f32; 6])> {
    let range = mdb_wire::Task::Walk.gene_range();
    let mut out = vec![("applied".to_string(), gait)];
    for leg in 0..6 {
        for d in [-STEP, STEP] {
            let mut g = gait;
            g[leg] = range.confine(g[leg] + d);
            out.push(("step".into(), g));
        }
    }
    let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(0x6e65_6967_6862_6f72 ^ iteration);
    for _ in 0..NEAR {
        out.push(("near".into(), gait.map(|p| mdb_core::ga::nudge(&range, p, NEAR_SD, &mut rng))));
    }
    out
}

/// The tripod, the first named gait (and the first probe).
const TRIPOD: mdb_environment::gait::NamedGait = NAMED_GAITS[0];
/// How many steps the straight line to the tripod is cut into.
const WAY: usize = 10;

/// The straight line of phases from `gait` to its nearest tripod: `WAY` + 1 gaits, `gait`
/// first, the tripod shifted to align with it last ([`aligning_shift`], as `phase_distance`
/// aligns them), each leg moved the short way round.
fn toward_tripod(gait: [f32; 6]) -> Vec<[f32; 6]> {
    let range = mdb_wire::Task::Walk.gene_range();
    let tripod = TRIPOD.phases;
    let shift = aligning_shift(&gait, &tripod);
    let step: [f32; 6] = std::array::from_fn(|leg| wrap_pi(tripod[leg] + shift - gait[leg]));
    (0..=WAY)
        .map(|i| {
            let l = i as f32 / WAY as f32;
            std::array::from_fn(|leg| range.confine(gait[leg] + l * step[leg]))
        })
        .collect()
}

/// The probe set of a run's robot and its true outcomes (the task's internal state), cached
/// in `dir/probes.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Probes {
    /// What the cache was made for: the experiment's robot, gait and episode.
    pub key: String,
    pub phases: Vec<[f32; 6]>,
    pub internal_state: Vec<f32>,
}

/// The part of an experiment that decides a probe's true outcome.
fn probe_key(cfg: &Config) -> String {
    format!("{:?} {:?} {:?} {:?} {:?}", cfg.task, cfg.gait, cfg.walk, cfg.physics, cfg.sensor)
}

/// The probes of `cfg`'s robot (the world of its first iteration), from `cache` when it was
/// made for the same robot, else measured and cached there.
pub fn probes(cfg: &Config, cache: &Path) -> Result<Probes, Error> {
    let key = probe_key(cfg);
    if let Ok(p) = crate::files::read_json::<Probes>(cache) {
        if p.key == key {
            return Ok(p);
        }
    }
    let sets: Vec<(String, [f32; 6])> = phase_sets(200, 7);
    let jobs = crate::children::available_cpus();
    let samples = evaluate(cfg, 1, &sets, jobs).map_err(|e| Error::Usage(format!("the probe set: {e}")))?;
    let internal_state = samples.iter().map(|s| s.internal_state).collect();
    let p = Probes { key, phases: sets.into_iter().map(|s| s.1).collect(), internal_state };
    if let Some(dir) = cache.parent() {
        std::fs::create_dir_all(dir).map_err(|source| RunFileError::Io {
            path: dir.to_path_buf(),
            action: "create",
            source,
        })?;
    }
    crate::files::write_json(cache, &p)?;
    Ok(p)
}

/// What `diagnose` was asked for.
#[derive(Debug, Clone)]
pub struct DiagnoseOptions {
    pub run_dir: PathBuf,
    pub every: u64,
    /// Where the probes' true outcomes are cached (default: `RUN_DIR/diagnose/probes.json`;
    /// a sweep shares one for all its lives).
    pub probe_cache: Option<PathBuf>,
}

/// Replays the life and measures it; returns the rows (also written, and drawn).
pub fn diagnose(o: &DiagnoseOptions) -> Result<Vec<DiagnoseRow>, Error> {
    if o.every == 0 {
        return Err(Error::Usage("--every: must be at least 1".into()));
    }
    let dir = &o.run_dir;
    let cfg = mdb_node::files::load_config(&dir.join("config.toml"))?;
    if !cfg.task.walks() || cfg.mode != Mode::Mdb {
        return Err(Error::Usage(format!(
            "diagnose replays the mechanism's walk: this run is task {}, mode {}",
            cfg.task.name(),
            cfg.mode.name()
        )));
    }
    if cfg.cycle != mdb_experiment::Cycle::LockStep {
        return Err(Error::Usage(
            "diagnose replays a lock-step life (a concurrent one depends on the clock and cannot be replayed)".into(),
        ));
    }
    let pairs: Vec<StoredPair> =
        mdb_node::checkpoint::RunFiles::new(dir, &cfg).read_pairs().map_err(|e| Error::Usage(format!("{e}")))?;
    let (_, rows) = read_iterations(&dir.join("iterations.csv"))?;
    let out_dir = dir.join("diagnose");
    let probes = probes(&cfg, &o.probe_cache.clone().unwrap_or_else(|| out_dir.join("probes.json")))?;
    let model = |e: mdb_core::ModelError| Error::Internal(format!("the replayed models: {e}"));
    let mut world = WorldEvolver::new(&cfg).map_err(model)?;
    let mut internal = InternalEvolver::new(&cfg).map_err(model)?;
    let mut strategy = StrategyEvolver::new(&cfg);
    let mut venv = VirtualEnvironment::new(Codec::of(&cfg));
    let flat: Vec<f32> = probes.phases.iter().flatten().copied().collect();
    let true_best = probes.internal_state.iter().copied().fold(f32::INFINITY, f32::min) as f64;
    let tripod_truth = match (probes.phases.first(), probes.internal_state.first()) {
        (Some(first), Some(&truth)) if *first == TRIPOD.phases => truth,
        _ => return Err(Error::Internal("the probe set does not start with the tripod".into())),
    };
    let mut best_eff = f64::NEG_INFINITY;
    let mut out = Vec::new();
    let venv_err = |e: mdb_core::VenvError| Error::Internal(format!("the replayed virtual environment: {e}"));
    for (i, p) in pairs.iter().enumerate() {
        let k = p.iteration;
        if k != i as u64 + 1 {
            return Err(Error::Usage(format!("pairs.log: pair {} is iteration {k}", i + 1)));
        }
        let (w, m) = (world.current(), internal.current());
        strategy.set_model(&w).map_err(venv_err)?;
        strategy.set_model(&m).map_err(venv_err)?;
        let s = strategy.propose(k, &p.before).map_err(|e| Error::Internal(format!("replayed strategy {k}: {e}")))?;
        let stale = rows.get(i).is_some_and(|r| r.stale);
        if !stale && s.genes() != p.genes.as_slice() {
            return Err(Error::Internal(format!(
                "the replay is not the life: strategy {k} is {:?}, the robot applied {:?} (another build?)",
                s.genes(),
                p.genes
            )));
        }
        best_eff = best_eff.max(rows.get(i).map_or(f64::NAN, |r| r.efficiency as f64));
        if k % o.every == 0 || k == pairs.len() as u64 {
            venv.set_model(&w).map_err(venv_err)?;
            venv.set_model(&m).map_err(venv_err)?;
            let predicted: Vec<f64> = venv
                .predict(&p.before, &flat, probes.phases.len())
                .map_err(venv_err)?
                .iter()
                .map(|&x| x as f64)
                .collect();
            let truth: Vec<f64> = probes.internal_state.iter().map(|&x| x as f64).collect();
            let stm: Vec<&StoredPair> = world.0.state().stm.iter().collect();
            let stm_genes: Vec<f32> = stm.iter().flat_map(|q| q.genes.iter().copied()).collect();
            let stm_pred: Vec<f64> = if stm.is_empty() {
                Vec::new()
            } else {
                venv.predict(&p.before, &stm_genes, stm.len()).map_err(venv_err)?.iter().map(|&x| x as f64).collect()
            };
            let stm_true: Vec<f64> = stm.iter().map(|q| q.internal_state as f64).collect();
            let pop = &strategy.state().population;
            let best_probe =
                (0..predicted.len()).min_by(|&a, &b| predicted[a].total_cmp(&predicted[b])).unwrap_or_default();
            let Ok(gait) = <[f32; 6]>::try_from(p.genes.as_slice()) else {
                return Err(Error::Usage(format!("pairs.log: pair {k} has {} genes, a walk has 6", p.genes.len())));
            };
            let local = local(&cfg, k, gait, p, &mut venv)?;
            let way = way(gait, tripod_truth, p, &mut venv)?;
            out.push(DiagnoseRow {
                iteration: k,
                probe_rank_correlation: spearman(&predicted, &truth),
                stm_rank_correlation: spearman(&stm_pred, &stm_true),
                stm_diversity: diversity(stm.iter().map(|q| q.genes.as_slice())),
                population_diversity: diversity((0..pop.len()).map(|j| pop.individual(j))),
                best_efficiency_so_far: best_eff,
                chosen_error: (s.predicted_internal_state - p.internal_state).abs() as f64,
                probe_predicted_best: truth[best_probe],
                probe_true_best: true_best,
                local_headroom: local.headroom,
                local_efficiency_gain: local.efficiency_gain,
                local_rank_correlation: local.rank_correlation,
                tripod_distance: way.distance,
                tripod_true_gap: way.true_gap,
                tripod_predicted_gap: way.predicted_gap,
                tripod_predicted_rim: way.rim,
                tripod_spread_gap: way.spread_gap,
            });
        }
        let msg = p.to_message_stale(stale);
        world.learn(&msg);
        internal.learn(&msg);
        if strategy.observes_pairs() {
            strategy.observe(p, stale);
        }
    }
    write(&out_dir, &out)?;
    Ok(out)
}

/// The neighbourhood measures of the gait applied in pair `p` (iteration `k`).
struct Local {
    headroom: f64,
    efficiency_gain: f64,
    rank_correlation: f64,
}

fn local(cfg: &Config, k: u64, gait: [f32; 6], p: &StoredPair, venv: &mut VirtualEnvironment) -> Result<Local, Error> {
    let sets = neighbours(gait, k);
    let jobs = crate::children::available_cpus();
    let scored = evaluate(cfg, k, &sets, jobs).map_err(|e| Error::Usage(format!("the neighbours of {k}: {e}")))?;
    let (applied, around) = scored.split_first().ok_or_else(|| Error::Internal("no neighbours".into()))?;
    if (applied.internal_state - p.internal_state).abs() > 1e-4 {
        return Err(Error::Internal(format!(
            "the neighbours of iteration {k} are not scored in the life's world: its gait gives {} here, {} in the life",
            applied.internal_state, p.internal_state
        )));
    }
    let flat: Vec<f32> = around.iter().flat_map(|s| s.phases).collect();
    let predicted: Vec<f64> = venv
        .predict(&p.before, &flat, around.len())
        .map_err(|e| Error::Internal(format!("the replayed virtual environment: {e}")))?
        .iter()
        .map(|&x| x as f64)
        .collect();
    let truth: Vec<f64> = around.iter().map(|s| s.internal_state as f64).collect();
    let best = around.iter().min_by(|a, b| a.internal_state.total_cmp(&b.internal_state)).unwrap_or(applied);
    let best_eff = around.iter().map(|s| s.efficiency).fold(f32::NEG_INFINITY, f32::max);
    Ok(Local {
        headroom: (applied.internal_state - best.internal_state) as f64,
        efficiency_gain: (best_eff - applied.efficiency) as f64,
        rank_correlation: spearman(&predicted, &truth),
    })
}

/// The way to the tripod from `gait`, applied in pair `p`, as the models see it; `tripod_truth`
/// is the tripod probe's true internal state.
struct Way {
    distance: f64,
    true_gap: f64,
    predicted_gap: f64,
    rim: f64,
    spread_gap: f64,
}

fn way(gait: [f32; 6], tripod_truth: f32, p: &StoredPair, venv: &mut VirtualEnvironment) -> Result<Way, Error> {
    let line = toward_tripod(gait);
    let flat: Vec<f32> = line.iter().flatten().copied().collect();
    venv.predict(&p.before, &flat, line.len())
        .map_err(|e| Error::Internal(format!("the replayed virtual environment: {e}")))?;
    let (mean, spread) = venv.last_prediction();
    let (first, last) = (mean[0] as f64, mean[WAY] as f64);
    Ok(Way {
        distance: phase_distance(&gait, &TRIPOD.phases) as f64,
        true_gap: (tripod_truth - p.internal_state) as f64,
        predicted_gap: last - first,
        rim: mean.iter().map(|&m| m as f64 - first).fold(0.0, f64::max),
        spread_gap: (spread[WAY] - spread[0]) as f64,
    })
}

fn write(out_dir: &Path, rows: &[DiagnoseRow]) -> Result<(), Error> {
    std::fs::create_dir_all(out_dir).map_err(|source| RunFileError::Io {
        path: out_dir.to_path_buf(),
        action: "create",
        source,
    })?;
    let text: Vec<String> =
        std::iter::once(DiagnoseRow::HEADER.to_string()).chain(rows.iter().map(|r| r.to_line())).collect();
    let csv = out_dir.join("diagnose.csv");
    std::fs::write(&csv, text.join("\n") + "\n").map_err(|source| RunFileError::Io {
        path: csv,
        action: "write",
        source,
    })?;
    draw(&out_dir.join("diagnose.svg"), "Where the life stalls", &[rows.to_vec()])
}

/// The diagnostic figure: each measure over the iterations (median over lives when several).
pub fn draw(path: &Path, title: &str, lives: &[Vec<DiagnoseRow>]) -> Result<(), Error> {
    let med = |f: fn(&DiagnoseRow) -> f64| -> Vec<(f64, f64)> {
        let n = lives.iter().map(Vec::len).max().unwrap_or(0);
        (0..n)
            .filter_map(|i| {
                let it = lives.iter().find_map(|l| l.get(i))?.iteration as f64;
                let v: Vec<f64> = lives.iter().filter_map(|l| l.get(i)).map(f).collect();
                Some((it, mdb_experiment::stats::median(&v)))
            })
            .collect()
    };
    let series = [
        ("model: rank correlation on unseen probes", med(|r| r.probe_rank_correlation), RGBColor(30, 60, 200)),
        ("model: rank correlation on its memory", med(|r| r.stm_rank_correlation), RGBColor(120, 160, 240)),
        ("memory: STM diversity (rad / π)", med(|r| r.stm_diversity / std::f64::consts::PI), RGBColor(30, 150, 60)),
        (
            "search: strategy diversity (rad / π)",
            med(|r| r.population_diversity / std::f64::consts::PI),
            RGBColor(200, 120, 30),
        ),
        ("search: best efficiency so far", med(|r| r.best_efficiency_so_far), RGBColor(0, 0, 0)),
        ("search: |predicted − real| of the chosen (m)", med(|r| r.chosen_error), RGBColor(200, 30, 30)),
        ("neighbours: best one's efficiency gain", med(|r| r.local_efficiency_gain), RGBColor(150, 40, 160)),
        ("neighbours: models' rank correlation", med(|r| r.local_rank_correlation), RGBColor(220, 130, 220)),
    ];
    let n = if lives.len() > 1 { format!(" (median of {} lives)", lives.len()) } else { String::new() };
    line_chart(path, &format!("{title}{n}"), "measure", &series, false)?;
    png_beside(path)
}

/// The median over `lives` of each measure, every `step` iterations, as a table.
pub fn median_table(lives: &[Vec<DiagnoseRow>], step: u64) -> String {
    let n = lives.iter().map(Vec::len).max().unwrap_or(0);
    let rows: Vec<DiagnoseRow> = (0..n)
        .filter_map(|i| {
            let at: Vec<&DiagnoseRow> = lives.iter().filter_map(|l| l.get(i)).collect();
            let med = |f: fn(&DiagnoseRow) -> f64| {
                mdb_experiment::stats::median(&at.iter().map(|r| f(r)).collect::<Vec<_>>())
            };
            Some(DiagnoseRow {
                iteration: at.first()?.iteration,
                probe_rank_correlation: med(|r| r.probe_rank_correlation),
                stm_rank_correlation: med(|r| r.stm_rank_correlation),
                stm_diversity: med(|r| r.stm_diversity),
                population_diversity: med(|r| r.population_diversity),
                best_efficiency_so_far: med(|r| r.best_efficiency_so_far),
                chosen_error: med(|r| r.chosen_error),
                probe_predicted_best: med(|r| r.probe_predicted_best),
                probe_true_best: med(|r| r.probe_true_best),
                local_headroom: med(|r| r.local_headroom),
                local_efficiency_gain: med(|r| r.local_efficiency_gain),
                local_rank_correlation: med(|r| r.local_rank_correlation),
                tripod_distance: med(|r| r.tripod_distance),
                tripod_true_gap: med(|r| r.tripod_true_gap),
                tripod_predicted_gap: med(|r| r.tripod_predicted_gap),
                tripod_predicted_rim: med(|r| r.tripod_predicted_rim),
                tripod_spread_gap: med(|r| r.tripod_spread_gap),
            })
        })
        .collect();
    table(&rows, step)
}

/// A short table of the rows every `step` iterations, for people.
pub fn table(rows: &[DiagnoseRow], step: u64) -> String {
    let mut t = String::from(
        "| iteration | rank corr. probes | rank corr. STM | STM diversity (rad) | strategy diversity (rad) | best eff. so far | |pred − real| of the chosen | best neighbour: eff. gain | rank corr. neighbours | to the tripod (rad) | tripod: predicted gap, rim |\n|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    let last = rows.last().map(|r| r.iteration);
    for r in rows.iter().filter(|r| r.iteration % step == 0 || Some(r.iteration) == last) {
        let _ = writeln!(
            t,
            "| {} | {:.2} | {:.2} | {:.2} | {:.2} | {:.3} | {:.3} | {:+.3} | {:.2} | {:.2} | {:+.3}, {:.3} |",
            r.iteration,
            r.probe_rank_correlation,
            r.stm_rank_correlation,
            r.stm_diversity,
            r.population_diversity,
            r.best_efficiency_so_far,
            r.chosen_error,
            r.local_efficiency_gain,
            r.local_rank_correlation,
            r.tripod_distance,
            r.tripod_predicted_gap,
            r.tripod_predicted_rim
        );
    }
    t
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f32::consts::TAU;

    #[test]
    fn spearman_ranks_and_ties() {
        assert!((spearman(&[1.0, 2.0, 3.0, 4.0], &[10.0, 20.0, 30.0, 40.0]) - 1.0).abs() < 1e-12);
        assert!((spearman(&[1.0, 2.0, 3.0, 4.0], &[4.0, 3.0, 2.0, 1.0]) + 1.0).abs() < 1e-12);
        assert!((spearman(&[1.0, 2.0, 3.0], &[1.0, 1.0, 2.0]) - 0.866).abs() < 1e-3, "ties share a rank");
        assert!(spearman(&[1.0, 2.0], &[1.0, 2.0]).is_nan());
    }

    #[test]
    fn neighbours_are_one_leg_steps_and_nearby_gaits_the_same_for_the_same_iteration() {
        let gait = [0.05, 3.0, 0.0, 3.1, 6.2, 3.2];
        let n = neighbours(gait, 40);
        assert_eq!(n.len(), 1 + 12 + NEAR);
        assert_eq!(n[0].1, gait, "the applied gait first");
        let gap = |a: &[f32; 6], b: &[f32; 6]| -> Vec<f32> {
            a.iter().zip(b).map(|(x, y)| (x - y).abs().min(std::f32::consts::TAU - (x - y).abs())).collect()
        };
        for (i, (kind, g)) in n[1..13].iter().enumerate() {
            let d = gap(g, &gait);
            assert_eq!(kind, "step");
            assert!((d[i / 2] - STEP).abs() < 1e-5, "leg {} moved by {STEP}: {d:?}", i / 2);
            assert!(d.iter().enumerate().all(|(leg, x)| leg == i / 2 || *x == 0.0), "{d:?}");
            assert!(g.iter().all(|p| (0.0..std::f32::consts::TAU).contains(p)), "wrapped into [0, 2π): {g:?}");
        }
        let near: Vec<f32> = n[13..].iter().flat_map(|(_, g)| gap(g, &gait)).collect();
        let mean = near.iter().sum::<f32>() / near.len() as f32;
        assert!(mean > 0.1 && mean < 0.4, "within about {NEAR_SD} rad: mean gap {mean}");
        assert_eq!(neighbours(gait, 40), n, "the same replay, the same neighbours");
        assert_ne!(neighbours(gait, 41)[13..], n[13..], "another iteration, other nearby gaits");
    }

    #[test]
    fn the_way_to_the_tripod_ends_on_a_shifted_tripod_and_moves_each_leg_the_short_way() {
        // A tripod a few tenths off, its legs L1, L3, R2 on both sides of the seam at 0 = 2π.
        let gait = [6.1, 3.0, 0.2, 3.5, 5.9, 2.9];
        let line = toward_tripod(gait);
        assert_eq!(line.len(), WAY + 1);
        assert_eq!(line[0], gait, "from the gait applied");
        let end = line[WAY];
        assert!(phase_distance(&end, &TRIPOD.phases) < 1e-4, "to a tripod: {end:?}");
        let d0 = phase_distance(&gait, &TRIPOD.phases);
        assert!(d0 > 0.2 && d0 < 0.5, "{d0}");
        for w in line.windows(2) {
            let step = w[0].iter().zip(&w[1]).map(|(a, b)| wrap_pi(b - a).abs()).fold(0.0, f32::max);
            assert!(step <= d0 / WAY as f32 + 1e-4, "even steps, none longer than the way / {WAY}: {step}");
            assert!(w[1].iter().all(|p| (0.0..TAU).contains(p)), "wrapped into [0, 2π): {:?}", w[1]);
        }
        assert_eq!(toward_tripod(TRIPOD.phases), vec![TRIPOD.phases; WAY + 1], "a tripod is there already");
    }
}
