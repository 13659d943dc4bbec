//! The gait landscape: how the walk task scores many phase sets. The paper's result (the tripod
//! emerges) is only meaningful if this model makes straight fast walking pay and the tripod is
//! a real optimum of it; this measures that.
//!
//! Measured with `environment landscape --samples 500` (13 s, 0.5 Hz, A = 0.4 rad, triangle
//! swing, 60 Hz physics; 500 uniform random phase sets, the 32 sets with every leg at 0 or π,
//! and the named gaits; 537 in all):
//!
//! | foot lift B | tripod: distance / efficiency / tilt | tripod rank (of 537) | best gait |
//! |---|---|---|---|
//! | 0.5 rad | 0.020 m / 0.969 / 0.8° | 2 (by distance), 3 (by efficiency) | L1 0, L2 π, L3 0, R1 0, R2 π, R3 0: 0.004 m, 0.992, 16° tilt |
//! | **0.8 rad (default)** | 0.013 m / 0.985 / 0.8° | **1 and 1** | the tripod |
//!
//! Random sets at 0.8 rad: distance median 0.45 m (quartiles 0.32–0.63), efficiency median
//! 0.48, heading change median 27°, tilt median 15°; only 4 of 500 reach efficiency 0.9.
//! Among the 0/π gaits the ranking flips at about 0.75 rad: with a low lift the swinging feet
//! prop up a body that the two middle legs alone cannot hold, so a statically unstable 4-2 gait
//! rocks by 16–24° and still walks slightly farther than the tripod; with a real foot clearance
//! it tips and loses. (Sine swing at 0.5 rad: the tripod ranks 5th of the 32 0/π gaits.)

use crate::efficiency::efficiency;
use crate::gait::{Gait, NAMED_GAITS};
use crate::robot::Pose2;
use crate::sim::{run_episode, Diverged};
use crate::tasks::World;
use mdb_experiment::Config;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use std::f32::consts::{PI, TAU};

/// One evaluated gait.
#[derive(Debug, Clone, Serialize)]
pub struct Sample {
    /// `random`, `binary` (every leg at 0 or π) or a gait name.
    pub kind: String,
    pub phases: [f32; 6],
    pub distance_to_cone: f32,
    pub efficiency: f32,
    pub forward: f32,
    pub lateral: f32,
    pub heading_change_deg: f32,
    pub max_tilt_deg: f32,
    /// The internal state of the experiment's task (walk: the distance; walk-tilt: the
    /// distance and the tilt as `walk.tilt_cost` weighs them), minimised.
    pub internal_state: f32,
}

/// Scores one phase set on the walk task of `cfg`, in the world of iteration `at` (which
/// the scheduled events may have changed: a damaged robot's landscape).
pub fn score(cfg: &Config, at: u64, phases: [f32; 6], kind: &str) -> Result<Sample, Diverged> {
    let world = World::of(cfg, at);
    let gait = Gait::new(&cfg.gait, phases);
    let ep = run_episode(&world.spec, &cfg.physics, Pose2::default(), &gait, cfg.walk.episode_seconds, |_| false)?;
    let cone = [world.cone_distance, 0.0];
    let e = ep.end;
    let d = ((cone[0] - e.x).powi(2) + (cone[1] - e.y).powi(2)).sqrt();
    Ok(Sample {
        kind: kind.to_string(),
        phases,
        distance_to_cone: d,
        internal_state: match cfg.task {
            mdb_wire::Task::WalkTilt => crate::tasks::tilt_internal_state(cfg, d, ep.max_tilt_deg),
            _ => d,
        },
        efficiency: efficiency(&ep.path(), cone, world.cone_distance),
        forward: e.x,
        lateral: e.y,
        heading_change_deg: e.heading.to_degrees(),
        max_tilt_deg: ep.max_tilt_deg,
    })
}

/// The phase sets of a landscape: the named gaits, the 32 gaits with every leg at 0 or π
/// (L1 fixed at 0: a common shift is the same gait), and `n` uniform random sets.
pub fn phase_sets(n: usize, seed: u64) -> Vec<(String, [f32; 6])> {
    let mut sets: Vec<(String, [f32; 6])> = NAMED_GAITS.iter().map(|g| (g.name.to_string(), g.phases)).collect();
    for bits in 0..32u32 {
        let mut p = [0.0; 6];
        for (leg, v) in p.iter_mut().enumerate().skip(1) {
            *v = if bits & (1 << (leg - 1)) != 0 { PI } else { 0.0 };
        }
        sets.push(("binary".into(), p));
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    for _ in 0..n {
        sets.push(("random".into(), std::array::from_fn(|_| rng.random_range(0.0..TAU))));
    }
    sets
}

/// Scores every set, on `jobs` threads; the result keeps the order of `sets`. A gait whose
/// physics diverged is an error that names it.
pub fn evaluate(cfg: &Config, at: u64, sets: &[(String, [f32; 6])], jobs: usize) -> Result<Vec<Sample>, Diverged> {
    let scored = on_threads(sets, jobs, |(k, p)| {
        score(cfg, at, *p, k).map_err(|e| Diverged { what: format!("gait {k} {p:.3?}: {}", e.what), ..e })
    });
    scored
        .ok_or_else(|| Diverged { at_seconds: 0.0, what: "a landscape thread panicked".into() })?
        .into_iter()
        .collect()
}

/// `f` of every item, on `jobs` threads (each a contiguous part), in the items' order; `None`
/// if a thread panicked.
fn on_threads<I: Sync, O: Send>(items: &[I], jobs: usize, f: impl Fn(&I) -> O + Sync) -> Option<Vec<O>> {
    let chunk = items.len().div_ceil(jobs.clamp(1, 64)).max(1);
    let f = &f;
    std::thread::scope(|s| {
        let handles: Vec<_> =
            items.chunks(chunk).map(|part| s.spawn(move || part.iter().map(f).collect::<Vec<O>>())).collect();
        let mut out = Vec::with_capacity(items.len());
        for h in handles {
            out.extend(h.join().ok()?);
        }
        Some(out)
    })
}

/// The best walk the robot of one iteration can reach, as [`optimum`] found it.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct Optimum {
    pub efficiency: f32,
    pub phases: [f32; 6],
    /// Simulated episodes spent on the search.
    pub episodes: usize,
    /// CMA-ES runs (restarts) within them.
    pub runs: usize,
}

/// CMA-ES's population in [`optimum`]: larger than its default (10 in six dimensions), for a
/// landscape with many local optima.
const OPTIMUM_POPULATION: usize = 16;
/// Each run's initial step (rad) and its budget of episodes.
const OPTIMUM_STEP: f64 = 0.6;
const OPTIMUM_RUN: usize = 320;

/// The best efficiency the robot of iteration `at` (after the events up to it: a damaged
/// robot) can walk, searched offline over at least `episodes` simulated episodes: the named
/// and the 32 binary gaits, then CMA-ES runs from the three best of them and from random phase
/// sets (seeded), each of up to [`OPTIMUM_RUN`] episodes, until the budget is spent. A gait
/// whose physics diverged scores 0. One seed gives one result, whatever the threads.
pub fn optimum(cfg: &Config, at: u64, episodes: usize, seed: u64) -> Optimum {
    let eff = |p: [f32; 6]| score(cfg, at, p, "optimum").map_or(0.0, |s| s.efficiency);
    let structured: Vec<[f32; 6]> = phase_sets(0, seed).into_iter().map(|(_, p)| p).collect();
    let scored = on_threads(&structured, 2, |p| eff(*p)).unwrap_or_else(|| vec![0.0; structured.len()]);
    let mut order: Vec<usize> = (0..structured.len()).collect();
    order.sort_by(|&a, &b| scored[b].total_cmp(&scored[a]));
    let mut best =
        Optimum { efficiency: scored[order[0]], phases: structured[order[0]], episodes: scored.len(), runs: 0 };
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let wrap = |x: &cmaes::DVector<f64>| -> [f32; 6] { std::array::from_fn(|i| (x[i] as f32).rem_euclid(TAU)) };
    while best.episodes < episodes {
        let start: [f32; 6] = match order.get(best.runs).filter(|_| best.runs < 3) {
            Some(&i) => structured[i],
            None => std::array::from_fn(|_| rng.random_range(0.0..TAU)),
        };
        let budget = OPTIMUM_RUN.min(episodes - best.episodes).max(OPTIMUM_POPULATION);
        let objective = |x: &cmaes::DVector<f64>| -(eff(wrap(x)) as f64);
        let options = cmaes::CMAESOptions::new(start.map(f64::from).to_vec(), OPTIMUM_STEP)
            .population_size(OPTIMUM_POPULATION)
            .max_function_evals(budget)
            .seed(seed.wrapping_add(best.runs as u64));
        let Ok(mut es) = options.build(objective) else { break };
        let end = es.run_parallel();
        best.episodes += es.function_evals();
        best.runs += 1;
        if let Some(b) = end.overall_best.filter(|b| (-b.value as f32) > best.efficiency) {
            best.efficiency = -b.value as f32;
            best.phases = wrap(&b.point);
        }
    }
    best
}

/// Quartiles and mean of a set of values.
#[derive(Debug, Clone, Serialize)]
pub struct Spread {
    pub min: f32,
    pub q1: f32,
    pub median: f32,
    pub q3: f32,
    pub max: f32,
    pub mean: f32,
}

pub fn spread(values: &[f32]) -> Spread {
    let mut v = values.to_vec();
    v.sort_by(f32::total_cmp);
    let q = |f: f32| if v.is_empty() { f32::NAN } else { v[((v.len() - 1) as f32 * f).round() as usize] };
    Spread {
        min: q(0.0),
        q1: q(0.25),
        median: q(0.5),
        q3: q(0.75),
        max: q(1.0),
        mean: v.iter().sum::<f32>() / v.len().max(1) as f32,
    }
}

/// Where `sample` ranks among `all` (1 = best) by distance to the cone (lower is better).
pub fn rank_by_distance(all: &[Sample], sample: &Sample) -> usize {
    1 + all.iter().filter(|s| s.distance_to_cone < sample.distance_to_cone).count()
}

/// Where `sample` ranks among `all` (1 = best) by the task's internal state (lower is better).
pub fn rank_by_internal_state(all: &[Sample], sample: &Sample) -> usize {
    1 + all.iter().filter(|s| s.internal_state < sample.internal_state).count()
}

/// Where `sample` ranks among `all` (1 = best) by efficiency (higher is better).
pub fn rank_by_efficiency(all: &[Sample], sample: &Sample) -> usize {
    1 + all.iter().filter(|s| s.efficiency > sample.efficiency).count()
}
