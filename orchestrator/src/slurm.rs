//! `orchestrator sweep --slurm N`: the sweep as a Slurm job array of N shards and a merge job
//! that waits for them (`--dependency=afterok`), submitted with `sbatch`. Each array task runs
//! `sweep --shard auto` (its shard from `SLURM_ARRAY_TASK_ID`) into `DIR/shard-<task>`; the
//! merge builds the aggregate in `DIR` exactly as one `sweep` would. A requeued or resubmitted
//! task finds its unfinished lives in its directory and resumes them from their checkpoints.
//!
//! sbatch's own environment variables choose the rest (`SBATCH_PARTITION`, `SBATCH_TIMELIMIT`,
//! `SBATCH_ACCOUNT`, …).

use crate::error::Error;
use crate::sweep::SweepOptions;
use std::path::{Path, PathBuf};
use std::process::Command;

/// `s` quoted for `sh` (sbatch `--wrap` runs its command with `sh -c`).
fn quoted(s: &str) -> String {
    format!("'{}'", s.replace('\'', r"'\''"))
}

/// The absolute form of `p` (the jobs run on other nodes, from the submission directory).
fn absolute(p: &Path) -> Result<PathBuf, Error> {
    std::path::absolute(p).map_err(|e| Error::Usage(format!("{}: {e}", p.display())))
}

/// The options that define the sweep's lives, for the array tasks' command line.
fn life_args(o: &SweepOptions) -> Result<Vec<String>, Error> {
    let seeds: Vec<String> = o.seeds.iter().map(u64::to_string).collect();
    let mut a = vec!["--seeds".to_string(), seeds.join(",")];
    if !o.modes.is_empty() {
        let modes: Vec<&str> = o.modes.iter().map(|m| m.name()).collect();
        a.extend(["--modes".into(), modes.join(",")]);
    }
    if let Some(t) = o.task {
        a.extend(["--task".into(), t.name().into()]);
    }
    if let Some(c) = &o.config {
        a.extend(["--config".into(), absolute(c)?.display().to_string()]);
    }
    if let Some(n) = o.iterations {
        a.extend(["--iterations".into(), n.to_string()]);
    }
    if let Some(c) = o.cycle {
        a.extend(["--cycle".into(), c.name().into()]);
    }
    if let Some(r) = o.realtime {
        a.extend(["--realtime".into(), r.to_string()]);
    }
    if o.in_process {
        a.push("--in-process".into());
    }
    Ok(a)
}

/// Runs `sbatch` with `args`; returns the job id it prints (`--parsable`: `ID[;cluster]`).
fn sbatch(args: &[String]) -> Result<String, Error> {
    let out = Command::new("sbatch")
        .arg("--parsable")
        .args(args)
        .output()
        .map_err(|e| Error::Usage(format!("--slurm: cannot run sbatch ({e}): is this a Slurm submission host?")))?;
    let said = String::from_utf8_lossy(&out.stdout).trim().to_string();
    if !out.status.success() {
        let err = String::from_utf8_lossy(&out.stderr).trim().to_string();
        return Err(Error::Usage(format!("--slurm: sbatch failed ({}): {err}{said}", out.status)));
    }
    Ok(said.split(';').next().unwrap_or_default().to_string())
}

/// The state Slurm gives job `id` (`COMPLETED`, `CANCELLED`, `FAILED`, …), while it remembers it.
fn job_state(id: &str) -> Option<String> {
    let out = Command::new("scontrol").args(["show", "job", "-o", id]).output().ok()?;
    let text = String::from_utf8_lossy(&out.stdout);
    let state = text.split_whitespace().find_map(|w| w.strip_prefix("JobState="))?;
    Some(state.to_string())
}

/// Submits the sweep `o` as `tasks` array tasks and a merge job; with `wait`, returns when the
/// merge has ended (`sbatch --wait`), with its aggregate.
pub fn submit(o: &SweepOptions, tasks: usize, wait: bool) -> Result<String, Error> {
    if tasks == 0 || tasks > o.seeds.len() * o.modes.len().max(1) {
        return Err(Error::Usage(format!(
            "--slurm {tasks}: between 1 and the sweep's {} lives",
            o.seeds.len() * o.modes.len().max(1)
        )));
    }
    let me = std::env::current_exe().map_err(|e| Error::Internal(format!("cannot locate the orchestrator: {e}")))?;
    let (me, dir, cwd) = (me.display().to_string(), absolute(&o.dir)?, absolute(Path::new("."))?);
    let life = life_args(o)?;
    let shard_dir = dir.join("shard-");
    let shard = format!(
        "exec {} sweep {} --jobs {} --shard auto --dir {}\"$SLURM_ARRAY_TASK_ID\"",
        quoted(&me),
        life.iter().map(|a| quoted(a)).collect::<Vec<_>>().join(" "),
        o.jobs,
        quoted(&shard_dir.display().to_string()),
    );
    let at = |name: &str| dir.join(name).display().to_string();
    let array = sbatch(&[
        format!("--array=1-{tasks}"),
        "--job-name=mdb-sweep".into(),
        format!("--cpus-per-task={}", o.jobs),
        format!("--chdir={}", cwd.display()),
        format!("--output={}", at("slurm-%A_%a.out")),
        format!("--wrap={shard}"),
    ])?;
    let shards: Vec<String> = (1..=tasks).map(|i| quoted(&format!("{}{i}", shard_dir.display()))).collect();
    let mut merge_args = vec!["--merge".to_string()];
    merge_args.extend(shards);
    merge_args.extend(["--dir".into(), quoted(&dir.display().to_string())]);
    if let Some(k) = o.diagnose {
        merge_args.extend(["--diagnose".into(), k.to_string()]);
    }
    if o.optimum_episodes != crate::sweep::OPTIMUM_EPISODES {
        merge_args.extend(["--optimum-episodes".into(), o.optimum_episodes.to_string()]);
    }
    if let Some(p) = &o.peer {
        merge_args.extend(["--peer-python".into(), quoted(&absolute(&p.python)?.display().to_string())]);
        merge_args.extend(["--peer-script".into(), quoted(&absolute(&p.script)?.display().to_string())]);
    }
    let merge_cmd = format!("{} sweep {}", quoted(&me), merge_args.join(" "));
    let mut args = vec![
        format!("--dependency=afterok:{array}"),
        // A task that fails cancels the merge, rather than leaving it pending for ever.
        "--kill-on-invalid-dep=yes".into(),
        "--job-name=mdb-sweep-merge".into(),
        format!("--chdir={}", cwd.display()),
        format!("--output={}", at("slurm-merge-%j.out")),
        format!("--wrap=exec {merge_cmd}"),
    ];
    if wait {
        args.push("--wait".into());
    }
    let merge = sbatch(&args);
    // Said as the user gave the directory.
    let given = |name: &str| o.dir.join(name).display().to_string();
    let head = format!(
        "submitted: array job {array} ({tasks} tasks, shards in {}{{1..{tasks}}}), merge job {} after it\n\
         progress: squeue -j {array},{}   (each task's output: {})\n",
        given("shard-"),
        merge.as_deref().unwrap_or("-"),
        merge.as_deref().unwrap_or("-"),
        given("slurm-<array>_<task>.out"),
    );
    // `sbatch --wait` returns when the job ends, and also when it is cancelled before it ran
    // (a task failed): only a merge that completed made the aggregate.
    let merge = merge.and_then(|id| match wait.then(|| job_state(&id)).flatten() {
        Some(state) if state != "COMPLETED" => Err(Error::Usage(format!(
            "--slurm: the merge job {id} ended {state} (a task failed? see {})",
            at(&format!("slurm-{array}_*.out"))
        ))),
        _ => Ok(id),
    });
    match merge {
        Ok(_) if wait => {
            let md = std::fs::read_to_string(dir.join("sweep.md")).unwrap_or_default();
            Ok(format!("{head}\n{md}\nsweep in {}", dir.display()))
        }
        Ok(_) => Ok(format!("{head}the aggregate will be in {}", o.dir.display())),
        // `--wait` fails when the merge job fails, or never runs because a task failed.
        Err(e) => Err(Error::Usage(format!(
            "{head}{e}\nthe tasks' and the merge's output are in {}; merge by hand (naming what is missing; \
             --allow-missing for the rest) with: {merge_cmd}",
            dir.display()
        ))),
    }
}
