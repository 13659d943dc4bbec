//! `orchestrator chaos`: a whole life with roles disturbed at random moments — killed by
//! SIGKILL, stopped by SIGSTOP for longer than the watchdog (which must declare them hung,
//! kill and restart them), or refused their next write as by a full disk — beside an
//! undisturbed life of the same seed. Reports every fault,
//! the time from the fault to the restarted process rejoining the cycle, and how the two lives
//! compare.

use crate::error::Error;
use crate::files::{read_events, read_iterations, read_json, write_json, LiveStatus, RunEvent};
use crate::UpOptions;
use mdb_experiment::stats::median;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// A way of disturbing a role.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Fault {
    /// SIGKILL.
    Kill,
    /// SIGSTOP until the watchdog replaces the role, or one second longer than the
    /// watchdog, then SIGCONT if it was not replaced.
    Stop,
    /// The role's next write to disk fails, as on a full disk: its file-size limit
    /// (`RLIMIT_FSIZE`, set on the running process with `prlimit(2)`) drops to what its log
    /// needs for the error, so its next checkpoint or pair-log write stops short with EFBIG.
    /// The role stops naming the file; its restarted process has the disk back.
    Disk,
}

impl Fault {
    pub fn name(self) -> &'static str {
        match self {
            Fault::Kill => "kill",
            Fault::Stop => "stop",
            Fault::Disk => "disk",
        }
    }
}

/// `--faults kill,stop`.
pub fn parse_faults(s: &str) -> Result<Vec<Fault>, Error> {
    let mut out = Vec::new();
    for f in s.split(',').map(str::trim) {
        let fault = match f {
            "kill" => Fault::Kill,
            "stop" => Fault::Stop,
            "disk" => Fault::Disk,
            other => return Err(Error::Usage(format!("--faults {s}: unknown fault {other:?} (kill, stop, disk)"))),
        };
        if !out.contains(&fault) {
            out.push(fault);
        }
    }
    Ok(out)
}

#[derive(Debug, Clone)]
pub struct ChaosOptions {
    /// Faults during the life.
    pub kills: usize,
    /// What the faults are, drawn uniformly for each.
    pub faults: Vec<Fault>,
    pub iterations: u64,
    pub seed: u64,
    pub chaos_seed: u64,
    pub config: Option<PathBuf>,
    pub run_dir: PathBuf,
    /// Overrides of the experiment's intensity limit and watchdog, for both lives.
    pub max_restarts: Option<u32>,
    pub watchdog_seconds: Option<f32>,
}

/// `chaos.json`: what the disturbed life went through.
#[derive(Debug, Clone, Serialize)]
pub struct ChaosReport {
    pub kills: usize,
    /// Faults by kind.
    pub by_fault: Vec<(Fault, usize)>,
    /// Stopped roles the watchdog declared hung.
    pub hung: usize,
    pub completed: bool,
    pub iterations: usize,
    pub median_rejoin_ms: Option<f64>,
    pub max_rejoin_ms: Option<f64>,
    pub final_efficiency_undisturbed: f64,
    pub final_efficiency_disturbed: f64,
    pub iterations_csv_identical: bool,
    pub kills_detail: Vec<Kill>,
}

/// One fault of the disturbed life.
#[derive(Debug, Clone, Serialize)]
pub struct Kill {
    pub fault: Fault,
    pub iteration: usize,
    pub role: String,
    pub pid: u32,
    /// Milliseconds from the kill to the restarted role rejoining the cycle.
    pub rejoined_after_ms: Option<f64>,
}

fn unix_now() -> f64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_secs_f64()).unwrap_or(0.0)
}

/// Iterations recorded so far in `dir` (lines of `iterations.csv` after the header).
fn rows(dir: &Path) -> usize {
    std::fs::read_to_string(dir.join("iterations.csv")).map(|t| t.lines().count().saturating_sub(1)).unwrap_or(0)
}

fn pid_of(dir: &Path, role: &str) -> Option<u32> {
    let st: LiveStatus = read_json(&dir.join("status.json")).ok()?;
    st.roles.iter().find(|r| r.role == role).map(|r| r.pid)
}

/// Whether process `pid` exists (and so can be signalled).
fn alive(pid: u32) -> bool {
    // SAFETY: signal 0 only checks that the process exists and may be signalled.
    unsafe { libc::kill(pid as i32, 0) == 0 }
}

/// Sets the soft file-size limit of process `pid` (at most its hard limit); whether it was set.
fn set_file_size_limit(pid: u32, bytes: u64) -> bool {
    // SAFETY: rlimit is plain data that prlimit fills in.
    let mut old: libc::rlimit = unsafe { std::mem::zeroed() };
    // SAFETY: reading, then setting, the soft file-size limit of a role process of the run this
    // command started; both pointers are valid for the call.
    unsafe {
        libc::prlimit(pid as i32, libc::RLIMIT_FSIZE, std::ptr::null(), &mut old) == 0 && {
            let new = libc::rlimit { rlim_cur: bytes.min(old.rlim_max), rlim_max: old.rlim_max };
            libc::prlimit(pid as i32, libc::RLIMIT_FSIZE, &new, std::ptr::null_mut()) == 0
        }
    }
}

/// A full disk for process `pid`: its file-size limit drops to its log's size and 512 bytes
/// (room for the error it will write), so that its next checkpoint (≥ 1.6 KB) or pair-log
/// append fails with EFBIG. Whether the limit was set.
fn fill_disk(pid: u32, log: &Path) -> bool {
    set_file_size_limit(pid, std::fs::metadata(log).map_or(0, |m| m.len()) + 512)
}

/// The disk back for process `pid`: no file-size limit below its hard one.
fn free_disk(pid: u32) {
    set_file_size_limit(pid, u64::MAX);
}

fn life(dir: &Path, o: &ChaosOptions, in_process: bool) -> UpOptions {
    UpOptions {
        iterations: Some(o.iterations),
        seed: Some(o.seed),
        config: o.config.clone(),
        run_dir: Some(dir.to_path_buf()),
        in_process,
        quiet: true,
        max_restarts: o.max_restarts,
        watchdog_seconds: o.watchdog_seconds,
        ..UpOptions::default()
    }
}

fn efficiencies(dir: &Path) -> Vec<f64> {
    read_iterations(&dir.join("iterations.csv"))
        .map_or(Vec::new(), |(_, r)| r.iter().map(|r| r.efficiency as f64).collect())
}

/// Runs the reference life, then the disturbed one; writes `chaos.json` in the disturbed
/// run's directory and returns a table for people.
pub fn chaos(o: &ChaosOptions) -> Result<String, Error> {
    if o.kills == 0 || o.iterations < 20 || o.faults.is_empty() {
        return Err(Error::Usage("--kills must be at least 1, --iterations at least 20, --faults not empty".into()));
    }
    let calm_dir = o.run_dir.join("undisturbed");
    let chaos_dir = o.run_dir.join("disturbed");
    for d in [&calm_dir, &chaos_dir] {
        if d.exists() {
            return Err(Error::Usage(format!("{} exists already; choose another --run-dir", d.display())));
        }
    }
    let cfg = crate::effective_config(&life(&calm_dir, o, false))?;
    let calm =
        crate::up(&life(&calm_dir, o, true)).map_err(|e| Error::Life { dir: calm_dir.clone(), source: Box::new(e) })?;
    // The intensity limit counts restarts of one role within a window: warn when the faults,
    // spread over the undisturbed life's duration and the four roles, expect to reach it.
    let per_window = o.kills as f64 / mdb_wire::Role::CHILDREN.len() as f64 * f64::from(cfg.supervision.window_seconds)
        / calm.summary.wall_seconds.max(1e-3);
    if per_window >= 0.5 * f64::from(cfg.supervision.max_restarts) {
        eprintln!(
            "chaos: warning: {} faults over a life of about {:.0} s expect {per_window:.1} restarts of a role per {} s window against an intensity limit of {} (raise it with --max-restarts)",
            o.kills, calm.summary.wall_seconds, cfg.supervision.window_seconds, cfg.supervision.max_restarts
        );
    }
    let hold = Duration::from_secs_f32(cfg.timeouts.watchdog_seconds + 1.0);
    // Faults at random iterations (at least 3 apart), each time a random role and kind.
    let mut rng = ChaCha8Rng::seed_from_u64(o.chaos_seed);
    let roles = mdb_wire::Role::CHILDREN;
    let span = o.iterations as usize - 10;
    let mut at: Vec<usize> = (0..o.kills).map(|_| 5 + rng.random_range(0..span)).collect();
    at.sort_unstable();
    for i in 1..at.len() {
        at[i] = at[i].max(at[i - 1] + 3);
    }
    let plan: Vec<(usize, &str, Fault)> = at
        .into_iter()
        .map(|k| (k, roles[rng.random_range(0..roles.len())].name(), o.faults[rng.random_range(0..o.faults.len())]))
        .collect();
    let disturbed = life(&chaos_dir, o, false);
    let (kills, result) = std::thread::scope(|scope| {
        let child = scope.spawn(|| crate::up(&disturbed));
        let mut kills: Vec<(Fault, usize, String, u32, f64)> = Vec::new();
        // Waits while `busy` holds, at most `limit`, and never past the life's end.
        let wait_while = |limit: Duration, busy: &mut dyn FnMut() -> bool| {
            let t0 = Instant::now();
            while busy() && t0.elapsed() < limit && !child.is_finished() {
                std::thread::sleep(Duration::from_millis(5));
            }
        };
        for (k, role, fault) in &plan {
            wait_while(Duration::from_secs(120), &mut || rows(&chaos_dir) < *k);
            if child.is_finished() {
                break;
            }
            // The role's process as status.json names it now: a restarted role's new pid is
            // written when it rejoins; wait for it rather than signal one that is gone.
            let live = || pid_of(&chaos_dir, role).filter(|p| alive(*p));
            wait_while(Duration::from_secs(5), &mut || live().is_none());
            let Some(pid) = live() else { continue };
            let delivered = match fault {
                // SAFETY: signalling a role process of the run this command started.
                Fault::Kill => unsafe { libc::kill(pid as i32, libc::SIGKILL) == 0 },
                // SAFETY: as above.
                Fault::Stop => unsafe { libc::kill(pid as i32, libc::SIGSTOP) == 0 },
                Fault::Disk => fill_disk(pid, &chaos_dir.join("logs").join(format!("{role}.log"))),
            };
            if !delivered {
                continue;
            }
            let t = unix_now();
            if *fault == Fault::Disk {
                // Delivered once the role has met it (its next write failed and it exited);
                // a role that wrote nothing in 5 s gets its disk back, and the fault is not
                // counted.
                wait_while(Duration::from_secs(5), &mut || alive(pid));
                if alive(pid) {
                    free_disk(pid);
                    continue;
                }
            }
            kills.push((*fault, *k, role.to_string(), pid, t));
            if *fault == Fault::Stop {
                // Until the watchdog has replaced it (or one second past the watchdog).
                wait_while(hold, &mut || pid_of(&chaos_dir, role) == Some(pid));
                // The watchdog should have replaced it; if it did not, let it go on.
                if pid_of(&chaos_dir, role) == Some(pid) {
                    // SAFETY: as above; the pid is still the role's (status.json names it).
                    unsafe { libc::kill(pid as i32, libc::SIGCONT) };
                }
            }
        }
        (kills, child.join())
    });
    let completed = matches!(result, Ok(Ok(_)));
    let events = read_events(&chaos_dir.join("events.jsonl")).unwrap_or_default();
    let mut detail = Vec::new();
    let mut table =
        format!("{:>9}  {:<5} {:<17} {:>8}  {:>14}\n", "iteration", "fault", "role", "pid", "rejoined after");
    let mut hung = 0;
    for (fault, k, role, pid, t) in &kills {
        if *fault == Fault::Stop && events.iter().any(|e| matches!(&e.event, RunEvent::Hung { pid: p, .. } if p == pid))
        {
            hung += 1;
        }
        let back = events
            .iter()
            .filter(|e| matches!(&e.event, RunEvent::Rejoined { role: r, .. } if r == role) && e.unix > *t)
            .map(|e| (e.unix - t) * 1e3)
            .next();
        table += &format!(
            "{k:>9}  {:<5} {role:<17} {pid:>8}  {:>14}\n",
            fault.name(),
            back.map_or("never".into(), |l| format!("{l:.0} ms"))
        );
        detail.push(Kill { fault: *fault, iteration: *k, role: role.clone(), pid: *pid, rejoined_after_ms: back });
    }
    let latencies: Vec<f64> = detail.iter().filter_map(|k| k.rejoined_after_ms).collect();
    let (a, b) = (efficiencies(&calm_dir), efficiencies(&chaos_dir));
    let tail = |v: &[f64]| median(&v[v.len().saturating_sub(20)..]);
    let identical =
        std::fs::read(calm_dir.join("iterations.csv")).ok() == std::fs::read(chaos_dir.join("iterations.csv")).ok();
    let by_fault: Vec<(Fault, usize)> =
        o.faults.iter().map(|f| (*f, kills.iter().filter(|k| k.0 == *f).count())).collect();
    let report = ChaosReport {
        kills: kills.len(),
        by_fault: by_fault.clone(),
        hung,
        completed,
        iterations: b.len(),
        median_rejoin_ms: (!latencies.is_empty()).then(|| median(&latencies)),
        max_rejoin_ms: latencies.iter().copied().reduce(f64::max),
        final_efficiency_undisturbed: tail(&a),
        final_efficiency_disturbed: tail(&b),
        iterations_csv_identical: identical,
        kills_detail: detail,
    };
    write_json(&chaos_dir.join("chaos.json"), &report)?;
    let kinds: Vec<String> = by_fault.iter().map(|(f, n)| format!("{n} {}", f.name())).collect();
    table += &format!(
        "{} faults ({}; {hung} stopped roles declared hung); the disturbed life {} with {} of {} iterations; \
         median fault-to-rejoin {}\n\
         final efficiency (median of the last 20): undisturbed {:.4}, disturbed {:.4}; iterations.csv identical: {identical}\n\
         details in {}",
        kills.len(),
        kinds.join(", "),
        if completed { "completed" } else { "FAILED" },
        b.len(),
        o.iterations,
        report.median_rejoin_ms.map_or("-".into(), |m| format!("{m:.0} ms")),
        report.final_efficiency_undisturbed,
        report.final_efficiency_disturbed,
        chaos_dir.join("chaos.json").display()
    );
    match result {
        Ok(Ok(_)) => Ok(table),
        Ok(Err(e)) => Err(Error::Life { dir: chaos_dir, source: Box::new(e) }),
        Err(_) => Err(Error::Internal(format!("the disturbed life's thread panicked\n{table}"))),
    }
}
