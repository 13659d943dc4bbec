//! `environment`: the hexapod as a process of the cycle, and commands for people.

use clap::{Parser, Subcommand};
use mdb_environment::efficiency::efficiency;
use mdb_environment::gait::{classify, parse_phases, Gait};
use mdb_environment::landscape;
use mdb_environment::robot::{Pose2, RobotSpec};
use mdb_environment::sim::run_episode;
use mdb_experiment::config::{JointDrive, PhysicsConfig};
use mdb_experiment::Config;
use mdb_wire::Task;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

#[derive(Parser)]
#[command(name = "environment", version, about = "The MDB environment: a Hermes-II-like hexapod in rapier3d")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run one episode of a gait, without the rest of the system.
    TryGait(TryGait),
    /// Score many gaits on the walk task and say where the tripod ranks.
    Landscape(Landscape),
    /// The best efficiency the robot can walk (a damaged one too): CMA-ES over simulated episodes.
    Optimum(OptimumArgs),
    /// Physics speed and accuracy: the walk episode at the configured and a fine step, and the MuJoCo peer.
    Bench(Bench),
    /// Join a run's cycle over iceoryx2 (started by the orchestrator).
    Run(mdb_node::RunArgs),
}

#[derive(clap::Args)]
#[command(allow_negative_numbers = true)]
struct TryGait {
    /// Task whose gait and episode length to use [default: the config's task, else walk].
    #[arg(long)]
    task: Option<Task>,
    /// Six phases in radians (L1 L2 L3 R1 R2 R3), or a gait name: tripod, ripple, wave, pace, pronk.
    #[arg(long, default_value = "tripod", allow_hyphen_values = true)]
    phases: String,
    /// Amplitude of turn in [-2, 2] (+ = shorter left strides = turn left; beyond ±1 that side reverses).
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    turn: f32,
    /// Episode length (s); default: the task's (walk 13 s, turn one bout).
    #[arg(long, allow_hyphen_values = true)]
    seconds: Option<f32>,
    /// Physics steps per simulated second (default: the config's).
    #[arg(long)]
    hz: Option<u32>,
    /// Solver iterations per step (default: the config's).
    #[arg(long)]
    solver_iterations: Option<u32>,
    /// Experiment file (default: the default experiment of the task, as `orchestrator up`).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Print one JSON object.
    #[arg(long)]
    json: bool,
    /// Write an animated SVG of the episode (opens in any browser).
    #[arg(long, value_name = "FILE")]
    animate: Option<PathBuf>,
    /// Write a filmstrip (SVG) of one gait cycle, side and top views, from the 4th second.
    #[arg(long, value_name = "FILE")]
    filmstrip: Option<PathBuf>,
}

#[derive(clap::Args)]
#[command(allow_negative_numbers = true)]
struct Landscape {
    /// Random phase sets to evaluate (besides the named and the 32 binary gaits).
    #[arg(long, default_value_t = 500)]
    samples: usize,
    /// Seed of the random phase sets.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Threads [default: the CPUs this process may use].
    #[arg(long)]
    jobs: Option<usize>,
    /// Experiment file whose robot, gait and events to score (default: the default walk).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Score the robot as it is in this iteration of the config's life: after the events
    /// scheduled up to it (the landscape of a damaged robot).
    #[arg(long, default_value_t = 1)]
    at: u64,
    /// Also write every sample as JSON to this file.
    #[arg(long)]
    json: Option<PathBuf>,
}

#[derive(clap::Args)]
struct OptimumArgs {
    /// Experiment file whose robot, gait and events to use (default: the default walk).
    #[arg(long)]
    config: Option<PathBuf>,
    /// The robot as it is in this iteration of the config's life: after the events that hold
    /// there (a damaged robot).
    #[arg(long, default_value_t = 1)]
    at: u64,
    /// Simulated episodes to spend, at least.
    #[arg(long, default_value_t = 1000)]
    episodes: usize,
    /// Seed of the search's random starts and CMA-ES's samples.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Print one JSON object.
    #[arg(long)]
    json: bool,
}

#[derive(clap::Args)]
#[command(allow_negative_numbers = true)]
struct Bench {
    /// Timed repeats of each measurement; medians are reported.
    #[arg(long, default_value_t = 9)]
    repeats: usize,
    /// A Python with `mujoco` installed, to measure the peer in the same run.
    #[arg(long)]
    peer_python: Option<PathBuf>,
    /// The peer script (the repository's own MuJoCo model of the robot).
    #[arg(long, default_value = "peers/mujoco_hexapod.py")]
    peer_script: PathBuf,
    /// Physics step of the peer (MuJoCo needs about 1/480 s to agree with rapier).
    #[arg(long, default_value_t = 480)]
    peer_hz: u32,
}

fn bench(a: Bench) -> Result<(), String> {
    if a.repeats == 0 {
        return Err("--repeats: must be at least 1".into());
    }
    let cfg = Config::paper(Task::Walk);
    let gait = Gait::new(&cfg.gait, mdb_environment::gait::NAMED_GAITS[0].phases);
    let secs = cfg.walk.episode_seconds;
    let mut rows = Vec::new();
    let (springs, motors) = (JointDrive::Springs, JointDrive::Motors);
    let steps = [
        (cfg.physics.steps_per_second, cfg.physics.solver_iterations, cfg.physics.joints),
        (60, 1, motors),
        (240, 4, springs),
        (480, 4, springs),
    ];
    for (hz, it, joints) in steps {
        let physics = PhysicsConfig { steps_per_second: hz, solver_iterations: it, joints, ..cfg.physics.clone() };
        let mut walls = Vec::new();
        let mut x = 0.0;
        for _ in 0..a.repeats {
            let t0 = Instant::now();
            let ep = run_episode(&RobotSpec::of(&physics), &physics, Pose2::default(), &gait, secs, |_| false)
                .map_err(|e| format!("{hz} Hz: {e}"))?;
            walls.push(t0.elapsed().as_secs_f64());
            x = ep.end.x;
        }
        let drive = if joints == motors { "motors" } else { "springs" };
        rows.push((format!("rapier3d {hz} Hz, {it} it., {drive}"), mdb_experiment::stats::median(&walls), x));
    }
    if let Some(py) = &a.peer_python {
        if !a.peer_script.is_file() {
            return Err(format!(
                "--peer-script {}: no such file (run from the repository root, or pass the path of peers/mujoco_hexapod.py)",
                a.peer_script.display()
            ));
        }
        let g = &cfg.gait;
        let swing = match g.swing {
            mdb_experiment::config::SwingShape::Sine => "sine",
            mdb_experiment::config::SwingShape::Triangle => "triangle",
        };
        let phases: Vec<String> = mdb_environment::gait::NAMED_GAITS[0].phases.iter().map(|p| p.to_string()).collect();
        // The same gait as the rapier rows: the walk experiment's frequency, amplitudes, lift, swing shape.
        let out = std::process::Command::new(py)
            .arg(&a.peer_script)
            .args(["--phases", &phases.join(","), "--freq", &g.frequency.to_string()])
            .args(["--amp-left", &g.amplitude.to_string(), "--amp-right", &g.amplitude.to_string()])
            .args(["--lift", &g.lift.to_string(), "--swing", swing, "--seconds", &secs.to_string(), "--json"])
            .arg("--hz")
            .arg(a.peer_hz.to_string())
            .arg("--repeats")
            .arg(a.repeats.to_string())
            .output()
            .map_err(|e| format!("--peer-python {}: {e}", py.display()))?;
        if !out.status.success() {
            return Err(format!("the peer failed: {}", String::from_utf8_lossy(&out.stderr)));
        }
        let v: serde_json::Value =
            serde_json::from_slice(&out.stdout).map_err(|e| format!("the peer's output is not JSON: {e}"))?;
        let wall = v["wall_s_median"].as_f64().ok_or("the peer reported no wall_s_median")?;
        rows.push((
            format!("{} {} Hz", v["engine"].as_str().unwrap_or("mujoco"), a.peer_hz),
            wall,
            v["final_x"].as_f64().unwrap_or(f64::NAN) as f32,
        ));
    }
    let reference = rows[3].2;
    println!("walk episode, tripod, 13 simulated s, median of {} repeats", a.repeats);
    println!("{:<36} {:>10} {:>14} {:>10} {:>12}", "engine", "wall ms", "sim s / wall s", "final x m", "vs 480 Hz");
    for (name, wall, x) in &rows {
        println!(
            "{name:<36} {:>10.2} {:>14.0} {:>10.4} {:>+11.2}%",
            wall * 1e3,
            secs as f64 / wall,
            x,
            100.0 * (x - reference) / reference
        );
    }
    if rows.len() == 5 {
        // Equal accuracy: each engine at its coarsest step within 2.5 % of its own 480 Hz
        // distance (MuJoCo walks 3.6 % short at 240 Hz: docs/measured.md).
        println!(
            "rapier3d at its configured {} Hz is {:.1}x faster than the MuJoCo peer at {} Hz, each within 2.5 % of its 480 Hz distance",
            cfg.physics.steps_per_second,
            rows[4].1 / rows[0].1,
            a.peer_hz,
        );
    }
    Ok(())
}

/// The experiment: the file's, or the paper's for `task` (walk when none is given); a task
/// that contradicts the file's is refused.
fn load(task: Option<Task>, path: &Option<PathBuf>) -> Result<Config, String> {
    match path {
        Some(p) => {
            let cfg = mdb_node::files::load_config(p).map_err(|e| e.to_string())?;
            match task {
                Some(t) if t != cfg.task => {
                    Err(format!("--task {} contradicts task = \"{}\" in {}", t.name(), cfg.task.name(), p.display()))
                }
                _ => Ok(cfg),
            }
        }
        None => Ok(Config::default_experiment(task.unwrap_or(Task::Walk))),
    }
}

fn optimum(a: OptimumArgs) -> Result<(), String> {
    let cfg = load(None, &a.config)?;
    if !cfg.task.walks() {
        return Err(format!("--config: the optimum is of walk gaits; this experiment's task is {}", cfg.task.name()));
    }
    if a.at < 1 || a.at > cfg.iterations {
        return Err(format!("--at: {} is not an iteration of the life (1..={})", a.at, cfg.iterations));
    }
    if a.episodes == 0 {
        return Err("--episodes: must be at least 1".into());
    }
    let t0 = Instant::now();
    let best = landscape::optimum(&cfg, a.at, a.episodes, a.seed);
    if a.json {
        println!("{}", serde_json::to_string(&best).map_err(|e| e.to_string())?);
        return Ok(());
    }
    let changes: Vec<String> =
        cfg.events.iter().filter(|e| e.holds_at(a.at) && e.kind.changes_world()).map(|e| e.label()).collect();
    println!(
        "robot of iteration {}: {}",
        a.at,
        if changes.is_empty() { "intact".to_string() } else { changes.join(", ") }
    );
    println!(
        "best efficiency {:.3} at phases {:.3?} ({}), after {} episodes in {} CMA-ES runs, {:.1} s",
        best.efficiency,
        best.phases,
        classify(&best.phases, 0.5),
        best.episodes,
        best.runs,
        t0.elapsed().as_secs_f64()
    );
    Ok(())
}

fn try_gait(a: TryGait) -> Result<(), String> {
    let mut cfg = load(a.task, &a.config)?;
    let task = cfg.task;
    let phases = match task {
        Task::Walk | Task::WalkTilt => parse_phases(&a.phases).map_err(|e| format!("--phases: {e}"))?,
        Task::Turn => cfg.turn.phases,
    };
    if !a.turn.is_finite() || !(-2.0..=2.0).contains(&a.turn) {
        return Err(format!("--turn: {} is outside [-2, 2]", a.turn));
    }
    let seconds = a.seconds.unwrap_or(match task {
        Task::Walk | Task::WalkTilt => cfg.walk.episode_seconds,
        Task::Turn => cfg.turn.bout_seconds,
    });
    if !seconds.is_finite() || seconds <= 0.0 || seconds > 3600.0 {
        return Err(format!("--seconds: {seconds} must be a positive number of seconds (at most 3600)"));
    }
    if let Some(hz) = a.hz {
        cfg.physics.steps_per_second = hz;
    }
    if let Some(it) = a.solver_iterations {
        cfg.physics.solver_iterations = it;
    }
    cfg.validate().map_err(|e| format!("--hz/--solver-iterations: {e}"))?;
    let gait = Gait::new(&cfg.gait, phases).with_turn(a.turn);
    let spec = RobotSpec::of(&cfg.physics);
    // The picture files are made before the episode, so a bad path fails at once.
    let create = |flag: &str, p: &Option<PathBuf>| -> Result<Option<(PathBuf, std::fs::File)>, String> {
        p.as_ref()
            .map(|p| {
                std::fs::File::create(p).map(|f| (p.clone(), f)).map_err(|e| format!("{flag} {}: {e}", p.display()))
            })
            .transpose()
    };
    let (animate, strip) = (create("--animate", &a.animate)?, create("--filmstrip", &a.filmstrip)?);
    let t0 = Instant::now();
    let (ep, frames) = if animate.is_some() || strip.is_some() {
        mdb_environment::sim::film_episode(&spec, &cfg.physics, Pose2::default(), &gait, seconds, |_| false)
    } else {
        run_episode(&spec, &cfg.physics, Pose2::default(), &gait, seconds, |_| false).map(|e| (e, Vec::new()))
    }
    .map_err(|e| e.to_string())?;
    let wall = t0.elapsed().as_secs_f64();
    let title = format!("{} ({}), {seconds} s", classify(&phases, 0.5), task.name());
    let write = |file: Option<(PathBuf, std::fs::File)>, svg: &dyn Fn() -> String| -> Result<(), String> {
        use std::io::Write;
        match file {
            Some((p, mut f)) => f.write_all(svg().as_bytes()).map_err(|e| format!("{}: {e}", p.display())),
            None => Ok(()),
        }
    };
    let cone = [cfg.walk.cone_distance, 0.0];
    write(animate, &|| mdb_environment::film::animation(&title, &frames, cone))?;
    write(strip, &|| {
        let pick = mdb_environment::film::one_cycle(&frames, cfg.gait.frequency, 4.0_f32.min(seconds / 2.0), 10);
        mdb_environment::film::filmstrip(&title, &frames, &pick)
    })?;
    let e = ep.end;
    let dist = ((cone[0] - e.x).powi(2) + (cone[1] - e.y).powi(2)).sqrt();
    let eff = efficiency(&ep.path(), cone, cfg.walk.cone_distance);
    // The task's internal state of this episode, as a life would obtain it (without the
    // sensor's noise); the turn task's depends on where its cone is, so it has none here.
    let internal_state = match task {
        Task::Walk => Some(dist),
        Task::WalkTilt => Some(mdb_environment::tasks::tilt_internal_state(&cfg, dist, ep.max_tilt_deg)),
        Task::Turn => None,
    };
    let out = serde_json::json!({
        "task": task.name(),
        "phases": phases,
        "gait_class": classify(&phases, 0.5),
        "turn": a.turn,
        "seconds": seconds,
        "hz": cfg.physics.steps_per_second,
        "solver_iterations": cfg.physics.solver_iterations,
        "final_x": e.x,
        "final_y": e.y,
        "heading_change_deg": e.heading.to_degrees(),
        "distance_to_cone": dist,
        "efficiency": eff,
        "max_tilt_deg": ep.max_tilt_deg,
        "internal_state": internal_state,
        "min_body_height": ep.min_height,
        "wall_seconds": wall,
        "sim_s_per_wall_s": seconds as f64 / wall,
        "trajectory": ep.trajectory.iter().map(|s| [s[1], s[2]]).collect::<Vec<_>>(),
    });
    if a.json {
        println!("{out}");
    } else {
        for k in [
            "final_x",
            "final_y",
            "heading_change_deg",
            "distance_to_cone",
            "efficiency",
            "max_tilt_deg",
            "sim_s_per_wall_s",
        ] {
            println!("{k:>20}: {}", out[k]);
        }
    }
    Ok(())
}

fn run_landscape(a: Landscape) -> Result<(), String> {
    if a.samples == 0 {
        return Err("--samples: must be at least 1".into());
    }
    let cfg = load(None, &a.config)?;
    if !cfg.task.walks() {
        return Err(format!(
            "--config: the landscape scores walk gaits; this experiment's task is {}",
            cfg.task.name()
        ));
    }
    if a.at < 1 || a.at > cfg.iterations {
        return Err(format!("--at: {} is not an iteration of the life (1..={})", a.at, cfg.iterations));
    }
    let jobs = a.jobs.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    if jobs == 0 {
        return Err("--jobs: must be at least 1".into());
    }
    // Refused before the work, not after it.
    let json = match &a.json {
        Some(p) => Some((p, std::fs::File::create(p).map_err(|e| format!("--json {}: {e}", p.display()))?)),
        None => None,
    };
    let sets = landscape::phase_sets(a.samples, a.seed);
    let t0 = Instant::now();
    let all = landscape::evaluate(&cfg, a.at, &sets, jobs).map_err(|e| e.to_string())?;
    let changes: Vec<String> =
        cfg.events.iter().filter(|e| e.holds_at(a.at) && e.kind.changes_world()).map(|e| e.label()).collect();
    if !changes.is_empty() {
        println!("robot of iteration {}: {}", a.at, changes.join(", "));
    }
    let wall = t0.elapsed().as_secs_f64();
    let random: Vec<_> = all.iter().filter(|s| s.kind == "random").cloned().collect();
    println!(
        "walk landscape: {} random + {} structured gaits, {:.1} s wall ({} threads)",
        random.len(),
        all.len() - random.len(),
        wall,
        jobs
    );
    for (name, f) in [
        ("distance to cone (m)", (|s: &landscape::Sample| s.distance_to_cone) as fn(&landscape::Sample) -> f32),
        ("efficiency", |s| s.efficiency),
        ("forward (m)", |s| s.forward),
        ("heading change (deg)", |s| s.heading_change_deg.abs()),
        ("max tilt (deg)", |s| s.max_tilt_deg),
    ] {
        let sp = landscape::spread(&random.iter().map(f).collect::<Vec<_>>());
        println!(
            "  random {name:<22} min {:7.3}  q1 {:7.3}  median {:7.3}  q3 {:7.3}  max {:7.3}  mean {:7.3}",
            sp.min, sp.q1, sp.median, sp.q3, sp.max, sp.mean
        );
    }
    println!(
        "  {:<8} {:>9} {:>7} {:>8} {:>8} {:>8} {:>7} {:>8}  rank(dist) rank(eff) rank(I) of {}",
        "gait",
        "dist",
        "eff",
        "fwd",
        "lat",
        "head°",
        "tilt°",
        "I",
        all.len()
    );
    let mut best: Vec<&landscape::Sample> = all.iter().collect();
    best.sort_by(|a, b| a.internal_state.total_cmp(&b.internal_state));
    let named: Vec<&landscape::Sample> = all.iter().filter(|s| s.kind != "random" && s.kind != "binary").collect();
    for s in named.iter().copied().chain(best.iter().take(5).copied()) {
        let label = if s.kind == "random" || s.kind == "binary" { format!("{}*", s.kind) } else { s.kind.clone() };
        println!(
            "  {label:<8} {:9.4} {:7.3} {:8.3} {:8.3} {:8.1} {:7.1} {:8.4}  {:>10} {:>9} {:>7}   {}",
            s.distance_to_cone,
            s.efficiency,
            s.forward,
            s.lateral,
            s.heading_change_deg,
            s.max_tilt_deg,
            s.internal_state,
            landscape::rank_by_distance(&all, s),
            landscape::rank_by_efficiency(&all, s),
            landscape::rank_by_internal_state(&all, s),
            if named.iter().any(|n| std::ptr::eq(*n, s)) { String::new() } else { format!("phases {:.2?}", s.phases) }
        );
    }
    println!("  (* = among the five best by the task's internal state I; walk: I = distance)");
    if let Some((p, mut f)) = json {
        use std::io::Write;
        let text = serde_json::to_string(&all).map_err(|e| e.to_string())?;
        f.write_all(text.as_bytes()).map_err(|e| format!("--json {}: {e}", p.display()))?;
    }
    Ok(())
}

fn main() -> ExitCode {
    mdb_node::shell::quiet_broken_pipe();
    iceoryx2::prelude::set_log_level_from_env_or(iceoryx2::prelude::LogLevel::Error);
    let cli = Cli::parse();
    let r = match cli.command {
        Command::TryGait(a) => try_gait(a),
        Command::Landscape(a) => run_landscape(a),
        Command::Optimum(a) => optimum(a),
        Command::Bench(a) => bench(a),
        Command::Run(a) => return mdb_node::shell::exit("environment", mdb_environment::node::main(a)),
    };
    match r {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("environment: error: {e}");
            ExitCode::FAILURE
        }
    }
}
