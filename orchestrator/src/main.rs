//! `orchestrator`: the command line users live in.

use clap::{Parser, Subcommand};
use mdb_orchestrator::{down, status, up, UpOptions};
use mdb_shared::task::Task;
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
    /// Start every role, run the cycle for N iterations, record the run. Defaults: the paper's walk experiment.
    Up {
        /// walk (Sec. 4.2) or turn (Sec. 4.3).
        #[arg(long)]
        task: Option<Task>,
        /// Iterations of the cycle (default: the experiment's; walk 300, turn 500).
        #[arg(long)]
        iterations: Option<u64>,
        /// The seed that determines the whole run.
        #[arg(long)]
        seed: Option<u64>,
        /// Experiment file (TOML); values not in it are the paper's.
        #[arg(long)]
        config: Option<PathBuf>,
        /// Run directory (default: runs/<time>-<task>-seed<S>/).
        #[arg(long)]
        run_dir: Option<PathBuf>,
        /// Run every role as a thread of this process over iceoryx2's local service.
        #[arg(long)]
        in_process: bool,
    },
    /// Show the roles of a run: pid, state, restarts, CPU, memory, progress.
    Status {
        /// Run directory (default: runs/latest).
        #[arg(long)]
        run_dir: Option<PathBuf>,
    },
    /// Stop a running run cleanly.
    Down {
        /// Run directory (default: runs/latest).
        #[arg(long)]
        run_dir: Option<PathBuf>,
    },
}

fn main() -> ExitCode {
    iceoryx2::prelude::set_log_level_from_env_or(iceoryx2::prelude::LogLevel::Error);
    let r = match Cli::parse().command {
        Command::Up { task, iterations, seed, config, run_dir, in_process } => {
            up(&UpOptions { task, iterations, seed, config, run_dir, in_process }).map(|s| {
                format!(
                    "done: {} iterations in {} s, final efficiency {} (median of the last 20), final strategy {}\nresults in {}",
                    s["iterations"], s["wall_seconds"], s["final_efficiency"], s["final_strategy"], s["run_dir"].as_str().unwrap_or("?")
                )
            })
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
