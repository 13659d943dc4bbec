//! CPU time and resident memory of processes (or threads) from `/proc`, keyed by pid and start
//! time so that a restarted process under a recycled pid never shows up as a spike.

use std::path::PathBuf;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    pub pid: u32,
    /// Start time in clock ticks since boot: with the pid, the identity of a process.
    pub start_ticks: u64,
    /// User + system CPU time (s).
    pub cpu_seconds: f64,
    pub rss_mb: f64,
    /// Peak resident memory so far (VmHWM), MB.
    pub peak_rss_mb: f64,
}

fn ticks_per_second() -> f64 {
    // SAFETY: sysconf has no preconditions.
    let t = unsafe { libc::sysconf(libc::_SC_CLK_TCK) };
    if t > 0 {
        t as f64
    } else {
        100.0
    }
}

fn page_mb() -> f64 {
    // SAFETY: sysconf has no preconditions.
    let p = unsafe { libc::sysconf(libc::_SC_PAGESIZE) };
    (if p > 0 { p as f64 } else { 4096.0 }) / (1024.0 * 1024.0)
}

/// Samples process `pid`, or thread `tid` of process `pid` when `tid` is given.
pub fn sample(pid: u32, tid: Option<u32>) -> Option<Sample> {
    let base = match tid {
        Some(t) if t != pid => PathBuf::from(format!("/proc/{pid}/task/{t}")),
        _ => PathBuf::from(format!("/proc/{pid}")),
    };
    let stat = std::fs::read_to_string(base.join("stat")).ok()?;
    // The command name is in parentheses and may contain spaces: fields start after the last ')'.
    let rest = &stat[stat.rfind(')')? + 2..];
    let fields: Vec<&str> = rest.split_whitespace().collect();
    // Field numbers of proc(5), minus 3 for pid, comm and the offset: utime 14, stime 15, starttime 22.
    let utime: u64 = fields.get(11)?.parse().ok()?;
    let stime: u64 = fields.get(12)?.parse().ok()?;
    let start_ticks: u64 = fields.get(19)?.parse().ok()?;
    let statm = std::fs::read_to_string(format!("/proc/{pid}/statm")).ok()?;
    let rss_pages: f64 = statm.split_whitespace().nth(1)?.parse().ok()?;
    let thread = tid.is_some_and(|t| t != pid);
    let peak_kb: f64 = std::fs::read_to_string(format!("/proc/{pid}/status"))
        .ok()
        .and_then(|s| s.lines().find(|l| l.starts_with("VmHWM:"))?.split_whitespace().nth(1)?.parse().ok())
        .unwrap_or(f64::NAN);
    Some(Sample {
        peak_rss_mb: if thread { f64::NAN } else { peak_kb / 1024.0 },
        pid: tid.unwrap_or(pid),
        start_ticks,
        cpu_seconds: (utime + stime) as f64 / ticks_per_second(),
        rss_mb: if tid.is_some_and(|t| t != pid) { f64::NAN } else { rss_pages * page_mb() },
    })
}

/// CPU share (% of one core) between two samples of the same process; `None` when they are of
/// different processes (a restart reused the pid) or no time passed.
pub fn cpu_percent(prev: &Sample, now: &Sample, wall_seconds: f64) -> Option<f64> {
    if prev.pid != now.pid || prev.start_ticks != now.start_ticks || wall_seconds <= 0.0 {
        return None;
    }
    Some(100.0 * (now.cpu_seconds - prev.cpu_seconds).max(0.0) / wall_seconds)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn samples_this_process_and_refuses_a_recycled_pid() {
        let me = sample(std::process::id(), None).expect("/proc/self is readable");
        assert!(me.rss_mb > 0.1 && me.cpu_seconds >= 0.0);
        let other = Sample { start_ticks: me.start_ticks + 1, ..me };
        assert_eq!(cpu_percent(&me, &other, 1.0), None);
        assert_eq!(cpu_percent(&me, &Sample { cpu_seconds: me.cpu_seconds + 0.5, ..me }, 1.0), Some(50.0));
        assert!(sample(u32::MAX - 1, None).is_none());
    }
}
