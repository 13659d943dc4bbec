//! `orchestrator`: the command line users live in.

use clap::{Parser, Subcommand};
use mdb_experiment::Mode;
use mdb_orchestrator::children::{available_cpus, Launch};
use mdb_orchestrator::{down, resolve_run_dir, status, up, Error, Life, UpOptions};
use mdb_wire::Role;
use mdb_wire::Task;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "orchestrator",
    version,
    about = "Runs the Multilevel Darwinist Brain: environment and three evolvers over iceoryx2"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Start every role, run the cycle for N iterations, record the run. Without a file: the default
    /// walk (experiments/walk.toml; experiments/walk-2002.toml is the paper's mechanism).
    #[command(allow_negative_numbers = true)]
    Up {
        /// walk (Sec. 4.2), turn (Sec. 4.3) or walk-tilt (beyond the paper) [default: the file's, else walk].
        #[arg(long)]
        task: Option<Task>,
        /// How strategies are found: mdb (the paper), or a baseline: model-free, random, hill-climb, cmaes,
        /// bo (a build with `--features mdb-strategy-evolver/bo`) [default: the file's, else mdb].
        #[arg(long)]
        mode: Option<Mode>,
        /// Iterations of the cycle (default: the experiment's; walk 300, turn 500).
        #[arg(long, value_parser = whole)]
        iterations: Option<u64>,
        /// The seed that determines the whole run [default: the file's, else 1].
        #[arg(long, value_parser = whole)]
        seed: Option<u64>,
        /// Experiment file (TOML): its values over the default's, or over the paper's with
        /// `base = "paper"` (`orchestrator options` lists every key) [default: the default walk].
        #[arg(long)]
        config: Option<PathBuf>,
        /// Run directory (default: runs/<time>-<task>-seed<S>/).
        #[arg(long)]
        run_dir: Option<PathBuf>,
        /// Run every role as a thread of this process over iceoryx2's local service.
        #[arg(long)]
        in_process: bool,
        /// Pin every role's process to these CPUs, e.g. `0` or `0,1`.
        #[arg(long, value_delimiter = ',')]
        cpus: Option<Vec<usize>>,
        /// Run another binary for a role, e.g. `world-evolver=/path/to/mine` (repeatable).
        #[arg(long = "role-binary", value_name = "ROLE=PATH")]
        role_binaries: Vec<String>,
        /// Continue the interrupted run in RUN_DIR from its checkpoints (with --iterations: extend it).
        #[arg(long, value_name = "RUN_DIR")]
        resume: Option<PathBuf>,
        /// lock-step or concurrent (Sec. 3) [default: the file's, else lock-step].
        #[arg(long)]
        cycle: Option<mdb_experiment::Cycle>,
        /// Concurrent: an episode lasts its simulated time / F (1 = the robot's pace).
        #[arg(long, value_name = "F")]
        realtime: Option<f32>,
    },
    /// Show the roles of a run: pid, state, restarts, CPU, memory, progress.
    Status {
        /// The run directory [default: runs/latest].
        #[arg(value_name = "RUN_DIR")]
        run_dir: Option<PathBuf>,
    },
    /// Stop a running run cleanly.
    Down {
        /// The run directory [default: runs/latest].
        #[arg(value_name = "RUN_DIR")]
        run_dir: Option<PathBuf>,
    },
    /// Draw the paper's figures of a run (RUN_DIR/figures/*.svg) and write RUN_DIR/report.md.
    Report {
        /// The run directory [default: runs/latest].
        #[arg(value_name = "RUN_DIR")]
        run_dir: Option<PathBuf>,
    },
    /// Every key of an experiment file: its meaning, type, range, the default's and the paper's value.
    Options {
        /// Only the keys that contain this, e.g. `strategy` or `population`.
        filter: Option<String>,
        /// The reference as Markdown (docs/options.md).
        #[arg(long)]
        markdown: bool,
    },
    /// Every column of a run directory's CSV files, with its meaning (Markdown: docs/columns.md).
    Columns,
    /// One life per seed and the aggregate: curves over seeds, settled iterations, gait classes, sweep.md.
    #[command(allow_negative_numbers = true)]
    Sweep {
        /// Seeds: `11..30` (both ends included), `3` or `1,4,9` [default: 1..10; with --merge, the
        /// shards'].
        #[arg(long)]
        seeds: Option<String>,
        /// Compare modes, e.g. `mdb,model-free,random,hill-climb` (one directory each, and modes.md).
        #[arg(long)]
        modes: Option<String>,
        /// The task of every life (as `up --task`).
        #[arg(long)]
        task: Option<Task>,
        /// Experiment file of every life (as `up --config`). Given more than once, a grid: the
        /// sweep of each file in DIR/NAME (its name without .toml), and grid.md across them.
        #[arg(long)]
        config: Vec<PathBuf>,
        /// Iterations of every life (default: the experiment's).
        #[arg(long, value_parser = whole)]
        iterations: Option<u64>,
        /// Lives at a time (the default: the CPUs this process may use).
        #[arg(long, default_value_t = available_cpus())]
        jobs: usize,
        /// Run each life in-process (same results, a little less overhead).
        #[arg(long)]
        in_process: bool,
        /// Aggregate directory (default: runs/sweep-<task>-<pid>).
        #[arg(long)]
        dir: Option<PathBuf>,
        /// Replay each life of the mechanism with `diagnose` every K iterations and draw the
        /// median over lives (walk).
        #[arg(long, value_name = "K")]
        diagnose: Option<u64>,
        /// A Python with `mujoco` (pip install -r peers/requirements.txt): walk each life's
        /// final gait in the MuJoCo peer (walk).
        #[arg(long)]
        peer_python: Option<PathBuf>,
        /// The peer script.
        #[arg(long, default_value = "peers/mujoco_hexapod.py")]
        peer_script: PathBuf,
        /// The cycle of every life (as `up --cycle`).
        #[arg(long)]
        cycle: Option<mdb_experiment::Cycle>,
        /// The pace of every concurrent life (as `up --realtime`).
        #[arg(long, value_name = "F")]
        realtime: Option<f32>,
        /// Run only shard I of N of the lives (a cluster's array task), without the aggregate;
        /// `auto`: a Slurm array task's shard, `auto/N`: a Kubernetes Indexed Job's of N.
        #[arg(long, value_name = "I/N", conflicts_with = "merge")]
        shard: Option<String>,
        /// Build the aggregate in --dir from every shard's directory (the seeds, modes and
        /// experiment are read from the shards).
        #[arg(long, value_name = "DIR", num_args = 1..)]
        merge: Vec<PathBuf>,
        /// With --merge: when a shard failed lives or did not finish, write the aggregate of the
        /// others (the missing lives are listed as failed) instead of refusing.
        #[arg(long, requires = "merge")]
        allow_missing: bool,
        /// Submit the sweep to Slurm: an array of N tasks (`sweep --shard auto` each, --jobs
        /// CPUs) and a merge job after them; prints both job ids.
        #[arg(long, value_name = "N", conflicts_with_all = ["shard", "merge"])]
        slurm: Option<usize>,
        /// With --slurm: return when the merge has ended, with the aggregate.
        #[arg(long, requires = "slurm")]
        wait: bool,
        /// Simulated episodes over which the best of a robot changed by an event is searched
        /// (CMA-ES, once per sweep directory: `optima.json`).
        #[arg(long, value_name = "N", default_value_t = mdb_orchestrator::sweep::OPTIMUM_EPISODES, value_parser = clap::value_parser!(usize))]
        optimum_episodes: usize,
    },
    /// Overlay the efficiency and MSE curves of runs or sweeps, with their numbers and how their experiments differ.
    Compare {
        /// Two or more run directories, or sweep directories (a sweep: the median over its
        /// lives, with a 25–75 % band).
        #[arg(required = true, num_args = 2..)]
        runs: Vec<PathBuf>,
        /// Where the figures and compare.md go (as `sweep --dir` and `bench --dir`).
        #[arg(long, alias = "out", default_value = "runs/compare")]
        dir: PathBuf,
    },
    /// Where a life stalls: replay it from its pair log and measure the models, the memory and the search.
    #[command(allow_negative_numbers = true)]
    Diagnose {
        /// The run directory, a walk life of the mechanism [default: runs/latest].
        #[arg(value_name = "RUN_DIR")]
        run_dir: Option<PathBuf>,
        /// Measure every K iterations.
        #[arg(long, default_value_t = 10)]
        every: u64,
    },
    /// Re-run any episode of a run exactly (checked against the record) and film it.
    #[command(allow_negative_numbers = true)]
    Replay {
        /// The run directory [default: runs/latest].
        #[arg(value_name = "RUN_DIR")]
        run_dir: Option<PathBuf>,
        /// The iteration to replay.
        #[arg(long)]
        iteration: u64,
        /// Write an animated SVG of the episode (opens in any browser).
        #[arg(long, value_name = "FILE")]
        animate: Option<PathBuf>,
        /// Write a filmstrip (SVG) of one gait cycle, side and top views.
        #[arg(long, value_name = "FILE")]
        filmstrip: Option<PathBuf>,
    },
    /// Export a run, or some of its episodes, to a rerun recording (.rrd): the robot's body, legs and
    /// feet at every trajectory sample, the path and the cone, and the efficiency and MSE curves, all on
    /// one `life` timeline. Each episode is replayed exactly from the run.
    ExportRerun {
        /// The run directory [default: runs/latest].
        #[arg(value_name = "RUN_DIR")]
        run_dir: Option<PathBuf>,
        /// The recording to write (open it with `rerun FILE.rrd`).
        #[arg(long, value_name = "FILE.rrd")]
        out: PathBuf,
        /// An iteration to export (repeat the flag for several) [default: every iteration].
        #[arg(long)]
        iteration: Vec<u64>,
        /// A Python with rerun-sdk (pip install -r tools/rerun/requirements.txt).
        #[arg(long, default_value = "python3")]
        python: PathBuf,
        /// The exporter script.
        #[arg(long, default_value = "tools/rerun/export_rrd.py")]
        script: PathBuf,
    },
    /// A life with roles killed or stopped at random moments, beside an undisturbed one.
    #[command(allow_negative_numbers = true)]
    Chaos {
        /// Faults during the life.
        #[arg(long, default_value_t = 12)]
        kills: usize,
        /// Any of kill (SIGKILL), stop (SIGSTOP past the watchdog), disk (its next write refused, as on a full disk), comma-separated.
        #[arg(long, default_value = "kill")]
        faults: String,
        /// Override supervision.max_restarts.
        #[arg(long, value_name = "N")]
        max_restarts: Option<u32>,
        /// Override timeouts.watchdog_seconds (≥ 3).
        #[arg(long, value_name = "S")]
        watchdog_seconds: Option<f32>,
        /// Iterations of each life.
        #[arg(long, value_parser = whole, default_value_t = 300)]
        iterations: u64,
        /// Seed of both lives.
        #[arg(long, value_parser = whole, default_value_t = 1)]
        seed: u64,
        /// Seed of the kill schedule.
        #[arg(long, value_parser = whole, default_value_t = 1)]
        chaos_seed: u64,
        /// Experiment file of both lives (default: as `up`'s).
        #[arg(long)]
        config: Option<PathBuf>,
        /// Directory for both lives (default: runs/chaos-<pid>).
        #[arg(long)]
        run_dir: Option<PathBuf>,
    },
    /// Measure a whole life and its parts: ipc vs in-process wall, CPU per iteration, latency, memory.
    #[command(allow_negative_numbers = true)]
    Bench {
        /// Lives per transport (the medians are reported).
        #[arg(long, default_value_t = 3)]
        repeats: usize,
        /// Iterations of each life.
        #[arg(long, value_parser = whole, default_value_t = 300)]
        iterations: u64,
        /// Round trips for the latency measurement.
        #[arg(long, default_value_t = 10_000)]
        messages: usize,
        /// Where the lives are recorded.
        #[arg(long, default_value = "runs/bench")]
        dir: PathBuf,
        /// Experiment file of the lives (default: as `up`'s). With a foreign [environment], the
        /// lives run as processes only (in-process refuses it).
        #[arg(long)]
        config: Option<PathBuf>,
        /// Also time the round trip to a Python process over iceoryx2's Python bindings: this
        /// interpreter, with the package of python/ (mdb_env) importable, runs its echo.
        #[arg(long, value_name = "PYTHON")]
        echo_python: Option<PathBuf>,
        /// Also live each repeat with the roles of another build (the directory of its
        /// environment and evolvers, e.g. a copy of its target/release), in turn with this
        /// build's, and print their ratios: on a shared machine, the comparison to trust.
        #[arg(long, value_name = "DIR")]
        baseline: Option<PathBuf>,
    },
    /// Serve runs whose experiment places roles on this host ([hosts], [placement]): start,
    /// supervise and restart them, and bridge their topics to the orchestrator over zenoh
    /// (a build with `--features mdb-orchestrator/zenoh`).
    Agent {
        /// The zenoh endpoint to listen on; anything beyond this host is an explicit choice.
        #[arg(long, default_value = "tcp/127.0.0.1:7447")]
        listen: String,
        /// Answer only for this host name of [hosts] [default: any].
        #[arg(long)]
        host: Option<String>,
        /// Where each run's files go (one directory per run).
        #[arg(long, default_value = "runs/agent")]
        work_dir: PathBuf,
        /// Mutual TLS (a tls/ endpoint): the certificate authority peers must be signed by.
        #[arg(long, requires_all = ["tls_cert", "tls_key"])]
        tls_ca: Option<PathBuf>,
        /// This host's certificate (PEM), signed by --tls-ca.
        #[arg(long, requires_all = ["tls_ca", "tls_key"])]
        tls_cert: Option<PathBuf>,
        /// This host's private key (PEM).
        #[arg(long, requires_all = ["tls_ca", "tls_cert"])]
        tls_key: Option<PathBuf>,
    },
    /// (internal) The echo process of `bench`.
    #[command(hide = true)]
    BenchEcho {
        #[arg(long)]
        prefix: String,
        /// Across hosts: listen on this zenoh endpoint and bridge the run `--key`.
        #[arg(long, requires = "key")]
        listen: Option<String>,
        #[arg(long)]
        key: Option<String>,
    },
}

/// The echo process of `bench`: on this host, or behind a bridge of its own (zenoh).
fn bench_echo(prefix: &str, listen: Option<&str>, key: Option<&str>) -> Result<(), Error> {
    match (listen, key) {
        #[cfg(feature = "zenoh")]
        (Some(l), Some(k)) => mdb_orchestrator::bench::hosts::echo(prefix, l, k),
        #[cfg(not(feature = "zenoh"))]
        (Some(_), _) => Err(Error::Usage("this build has no zenoh".into())),
        _ => mdb_node::latency::echo(prefix).map_err(Error::from),
    }
}

/// `orchestrator agent`, in a build with zenoh.
#[cfg(feature = "zenoh")]
fn agent(
    listen: &str,
    host: Option<&str>,
    work: &std::path::Path,
    tls: Option<mdb_experiment::config::TlsConfig>,
) -> Result<String, Error> {
    mdb_orchestrator::remote::agent(listen, host, work, tls.as_ref()).map(|_| String::new())
}

#[cfg(not(feature = "zenoh"))]
fn agent(
    _: &str,
    _: Option<&str>,
    _: &std::path::Path,
    _: Option<mdb_experiment::config::TlsConfig>,
) -> Result<String, Error> {
    Err(Error::Usage(
        "this build has no zenoh: build it with `cargo build --release --workspace --features mdb-orchestrator/zenoh`"
            .into(),
    ))
}

/// A whole number ≥ 0, said plainly when it is not one.
fn whole(s: &str) -> Result<u64, String> {
    s.parse().map_err(|_| "a whole number ≥ 0 (e.g. 7)".to_string())
}

fn parse_binaries(specs: &[String]) -> Result<Vec<(Role, PathBuf)>, Error> {
    specs
        .iter()
        .map(|s| {
            let usage = |what: String| Error::Usage(format!("--role-binary {s}: {what}"));
            let (role, path) = s.split_once('=').ok_or_else(|| usage("expected ROLE=PATH".into()))?;
            let role: Role = role.parse().map_err(|e: mdb_wire::UnknownName| usage(e.to_string()))?;
            if role == Role::Orchestrator {
                return Err(usage("the orchestrator is this program".into()));
            }
            Ok((role, PathBuf::from(path)))
        })
        .collect()
}

/// What `up` prints at the end: the headline and the CPU table of the run.
fn summary_text(life: &Life) -> String {
    let s = &life.summary;
    let genes: Vec<String> = s.final_strategy.iter().map(|v| format!("{v:.2}")).collect();
    let class = s.final_gait_class.as_ref().map_or(String::new(), |c| format!(", gait {c}"));
    let mut out = format!(
        "done: {} iterations in {} s, final efficiency {:.3} (median of the last 20), final strategy [{}]{class}\n",
        s.iterations,
        s.wall_seconds,
        s.final_efficiency,
        genes.join(", ")
    );
    if !s.processes.is_empty() {
        let cores = available_cpus();
        let wall = s.wall_seconds.max(1e-9);
        out += &format!(
            "{:<17} {:>12} {:>16} {:>8}\n",
            "process",
            "CPU seconds",
            format!("share of {cores} cores"),
            "peak MB"
        );
        for (role, v) in &s.processes {
            let mb = v.peak_rss_mb.map_or("-".into(), |m| format!("{m:.1}"));
            out += &format!(
                "{role:<17} {:>12.2} {:>15.1}% {mb:>8}\n",
                v.cpu_seconds,
                100.0 * v.cpu_seconds / (cores as f64 * wall)
            );
        }
    }
    match &life.report {
        Ok(r) => out += &format!("report: {}\n", r.display()),
        Err(e) => out += &format!("report: not drawn: {e}\n"),
    }
    out + &format!("results in {}", s.run_dir)
}

fn main() -> ExitCode {
    mdb_node::shell::quiet_broken_pipe();
    mdb_node::shell::write_errors_not_signals();
    iceoryx2::prelude::set_log_level_from_env_or(iceoryx2::prelude::LogLevel::Error);
    let r = match Cli::parse().command {
        Command::Up {
            task,
            mode,
            iterations,
            seed,
            config,
            run_dir,
            in_process,
            cpus,
            role_binaries,
            resume,
            cycle,
            realtime,
        } => parse_binaries(&role_binaries)
            .and_then(|binaries| {
                let launch = Launch { cpus, binaries };
                up(&UpOptions {
                    task,
                    mode,
                    iterations,
                    seed,
                    config,
                    run_dir,
                    in_process,
                    launch,
                    resume,
                    quiet: false,
                    cycle,
                    realtime,
                    max_restarts: None,
                    watchdog_seconds: None,
                })
            })
            .map(|life| summary_text(&life)),
        Command::Chaos {
            kills,
            faults,
            max_restarts,
            watchdog_seconds,
            iterations,
            seed,
            chaos_seed,
            config,
            run_dir,
        } => {
            let run_dir =
                run_dir.unwrap_or_else(|| PathBuf::from("runs").join(format!("chaos-{}", std::process::id())));
            mdb_orchestrator::chaos::parse_faults(&faults).and_then(|faults| {
                mdb_orchestrator::chaos::chaos(&mdb_orchestrator::chaos::ChaosOptions {
                    kills,
                    faults,
                    iterations,
                    seed,
                    chaos_seed,
                    config,
                    run_dir,
                    max_restarts,
                    watchdog_seconds,
                })
            })
        }
        Command::Sweep {
            seeds,
            modes,
            task,
            config,
            iterations,
            jobs,
            in_process,
            dir,
            diagnose,
            peer_python,
            peer_script,
            cycle,
            realtime,
            shard,
            merge,
            allow_missing,
            slurm,
            wait,
            optimum_episodes,
        } => {
            let modes = modes.as_deref().map_or(Ok(Vec::new()), mdb_orchestrator::sweep::parse_modes);
            let shard = shard
                .as_deref()
                .map(|s| mdb_orchestrator::sweep::parse_shard(s, |v| std::env::var(v).ok()))
                .transpose();
            let seeds = match (&seeds, merge.is_empty()) {
                (Some(s), _) => mdb_orchestrator::sweep::parse_seeds(s),
                (None, true) => mdb_orchestrator::sweep::parse_seeds("1..10"),
                (None, false) => Ok(Vec::new()),
            };
            seeds.and_then(|seeds| modes.map(|m| (seeds, m))).and_then(|(seeds, modes)| {
                let shard = shard?;
                let name = task.map_or("walk", |t| t.name());
                let dir =
                    dir.unwrap_or_else(|| PathBuf::from("runs").join(format!("sweep-{name}-{}", std::process::id())));
                let o = mdb_orchestrator::sweep::SweepOptions {
                    seeds,
                    modes,
                    task,
                    config: config.first().cloned(),
                    iterations,
                    jobs,
                    in_process,
                    dir,
                    diagnose,
                    peer: peer_python.map(|python| mdb_orchestrator::peer::Peer { python, script: peer_script }),
                    cycle,
                    realtime,
                    shard,
                    merge,
                    slurm: slurm.map(|tasks| mdb_orchestrator::sweep::Slurm { tasks, wait }),
                    allow_missing,
                    optimum_episodes,
                };
                if config.len() > 1 {
                    mdb_orchestrator::sweep::grid(&o, &config)
                } else {
                    mdb_orchestrator::sweep::sweep(&o)
                }
            })
        }
        Command::Bench { repeats, iterations, messages, dir, config, echo_python, baseline } => {
            mdb_orchestrator::bench::bench(
                &dir,
                repeats,
                iterations,
                messages,
                config.as_deref(),
                echo_python.as_deref(),
                baseline.as_deref(),
            )
        }
        Command::BenchEcho { prefix, listen, key } => {
            mdb_node::shell::die_with_parent();
            bench_echo(&prefix, listen.as_deref(), key.as_deref()).map(|_| String::new())
        }
        Command::Diagnose { run_dir, every } => resolve_run_dir(run_dir.as_deref()).and_then(|run_dir| {
            let o = mdb_orchestrator::diagnose::DiagnoseOptions { run_dir: run_dir.clone(), every, probe_cache: None };
            mdb_orchestrator::diagnose::diagnose(&o).map(|rows| {
                format!(
                    "{}\nin {}",
                    mdb_orchestrator::diagnose::table(&rows, every.max(25)),
                    run_dir.join("diagnose").display()
                )
            })
        }),
        Command::Compare { runs, dir } => {
            mdb_orchestrator::compare::compare(&mdb_orchestrator::compare::CompareOptions { runs, out: dir })
        }
        Command::Replay { run_dir, iteration, animate, filmstrip } => {
            resolve_run_dir(run_dir.as_deref()).and_then(|run_dir| {
                mdb_orchestrator::replay::replay_to_files(&mdb_orchestrator::replay::ReplayOptions {
                    run_dir,
                    iteration,
                    animate,
                    filmstrip,
                })
            })
        }
        Command::ExportRerun { run_dir, out, iteration, python, script } => resolve_run_dir(run_dir.as_deref())
            .and_then(|run_dir| {
                mdb_orchestrator::rerun::export(&mdb_orchestrator::rerun::RerunOptions {
                    run_dir,
                    out,
                    iterations: iteration,
                    python,
                    script,
                })
            }),
        Command::Report { run_dir } => resolve_run_dir(run_dir.as_deref()).and_then(|run_dir| {
            mdb_orchestrator::report::report(&run_dir).map(|h| {
                format!(
                    "{}\nreport in {}",
                    serde_json::to_string_pretty(&h).unwrap_or_default(),
                    run_dir.join("report.md").display()
                )
            })
        }),
        Command::Columns => Ok(mdb_orchestrator::files::column_reference()),
        Command::Options { filter, markdown } => Ok(match (markdown, filter) {
            (true, _) => mdb_experiment::options::markdown(),
            (false, f) => mdb_experiment::options::text(f.as_deref().unwrap_or_default()),
        }),
        Command::Agent { listen, host, work_dir, tls_ca, tls_cert, tls_key } => {
            let tls = match (tls_ca, tls_cert, tls_key) {
                (Some(ca), Some(cert), Some(key)) => Some(mdb_experiment::config::TlsConfig { ca, cert, key }),
                _ => None,
            };
            agent(&listen, host.as_deref(), &work_dir, tls)
        }
        Command::Status { run_dir } => status(run_dir.as_deref()),
        Command::Down { run_dir } => down(run_dir.as_deref()),
    };
    match r {
        Ok(text) => {
            println!("{}", text.trim_end());
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("orchestrator: error: {e}");
            ExitCode::FAILURE
        }
    }
}
