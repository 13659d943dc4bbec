//! `orchestrator sweep`: one life per seed (J at a time), and the aggregate: learning curves
//! as median with interquartile band, the iteration each seed settled at, the final gait
//! class per seed, and `sweep.md` beside the paper's numbers.

use crate::report::{line_chart, Table};
use plotters::style::RGBColor;
use serde_json::{json, Value};
use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::{Command, Stdio};

#[derive(Debug, Clone)]
pub struct SweepOptions {
    pub seeds: Vec<u64>,
    pub task: Option<String>,
    pub config: Option<PathBuf>,
    pub iterations: Option<u64>,
    pub jobs: usize,
    pub in_process: bool,
    pub dir: PathBuf,
}

/// Parses `1..10` (inclusive), `3` or `1,4,9`.
pub fn parse_seeds(s: &str) -> Result<Vec<u64>, String> {
    let bad = || format!("--seeds {s}: expected A..B, N or a comma list");
    if let Some((a, b)) = s.split_once("..") {
        let (a, b): (u64, u64) = (a.trim().parse().map_err(|_| bad())?, b.trim().parse().map_err(|_| bad())?);
        if b < a || b - a > 10_000 {
            return Err(bad());
        }
        return Ok((a..=b).collect());
    }
    s.split(',').map(|x| x.trim().parse().map_err(|_| bad())).collect()
}

fn quantile(v: &mut [f64], q: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    if v.is_empty() {
        return f64::NAN;
    }
    v[((v.len() - 1) as f64 * q).round() as usize]
}

pub fn sweep(o: &SweepOptions) -> Result<String, String> {
    if o.seeds.is_empty() {
        return Err("--seeds: no seeds".into());
    }
    std::fs::create_dir_all(&o.dir).map_err(|e| format!("cannot create {}: {e}", o.dir.display()))?;
    let me = std::env::current_exe().map_err(|e| format!("cannot locate the orchestrator: {e}"))?;
    let dirs: Vec<PathBuf> = o.seeds.iter().map(|s| o.dir.join(format!("seed-{s}"))).collect();
    let jobs = o.jobs.clamp(1, 16);
    let mut failures = Vec::new();
    for chunk in o.seeds.iter().zip(&dirs).collect::<Vec<_>>().chunks(jobs) {
        let children: Vec<_> = chunk
            .iter()
            .map(|(seed, dir)| {
                let mut cmd = Command::new(&me);
                cmd.args(["up", "--seed", &seed.to_string(), "--run-dir"]).arg(dir);
                if let Some(t) = &o.task {
                    cmd.args(["--task", t]);
                }
                if let Some(c) = &o.config {
                    cmd.arg("--config").arg(c);
                }
                if let Some(n) = o.iterations {
                    cmd.args(["--iterations", &n.to_string()]);
                }
                if o.in_process {
                    cmd.arg("--in-process");
                }
                (seed, cmd.stdout(Stdio::null()).stderr(Stdio::null()).spawn())
            })
            .collect();
        for (seed, child) in children {
            match child.map(|mut c| c.wait()) {
                Ok(Ok(st)) if st.success() => {}
                _ => failures.push(**seed),
            }
        }
    }
    aggregate(o, &dirs, &failures)
}

fn aggregate(o: &SweepOptions, dirs: &[PathBuf], failures: &[u64]) -> Result<String, String> {
    let mut per_seed = Vec::new();
    let mut curves: Vec<Vec<f64>> = Vec::new();
    let mut mses: Vec<Vec<f64>> = Vec::new();
    let mut task = String::new();
    for (seed, dir) in o.seeds.iter().zip(dirs) {
        let Ok(t) = Table::read(&dir.join("iterations.csv")) else { continue };
        let head = crate::report::report(dir)?;
        let s: Value = std::fs::read_to_string(dir.join("summary.json"))
            .ok()
            .and_then(|x| serde_json::from_str(&x).ok())
            .unwrap_or(json!({}));
        task = s["task"].as_str().unwrap_or("").to_string();
        curves.push(t.num("efficiency")?);
        mses.push(t.num("world_model_mse")?);
        per_seed.push(json!({
            "seed": seed,
            "settled_at": head["efficiency_settled_at"],
            "final_efficiency": s["final_efficiency"],
            "final_gait_class": head["final_gait_class"],
            "late_cones_reached_share": head["late_cones_reached_share"],
            "mse_180": head["world_model_mse_at"]["180"],
            "wall_seconds": s["wall_seconds"],
        }));
    }
    let n = curves.iter().map(Vec::len).max().unwrap_or(0);
    let band = |cs: &[Vec<f64>], q: f64| -> Vec<(f64, f64)> {
        (0..n)
            .map(|i| {
                let mut v: Vec<f64> = cs.iter().filter_map(|c| c.get(i).copied()).filter(|x| x.is_finite()).collect();
                ((i + 1) as f64, quantile(&mut v, q))
            })
            .collect()
    };
    let smooth = |cs: &[Vec<f64>]| -> Vec<Vec<f64>> {
        cs.iter()
            .map(|c| {
                (0..c.len())
                    .map(|i| {
                        let mut w = c[i.saturating_sub(19)..=i].to_vec();
                        quantile(&mut w, 0.5)
                    })
                    .collect()
            })
            .collect()
    };
    let sm = smooth(&curves);
    let (blue, grey) = (RGBColor(30, 60, 200), RGBColor(150, 150, 200));
    line_chart(
        &o.dir.join("efficiency.svg"),
        "Efficiency over seeds (sliding median of 20): median and interquartile band",
        "efficiency",
        &[("q1", band(&sm, 0.25), grey), ("median", band(&sm, 0.5), blue), ("q3", band(&sm, 0.75), grey)],
        false,
    )?;
    line_chart(
        &o.dir.join("world_model_mse.svg"),
        "World-model MSE over seeds: median and interquartile band",
        "MSE",
        &[("q1", band(&mses, 0.25), grey), ("median", band(&mses, 0.5), blue), ("q3", band(&mses, 0.75), grey)],
        true,
    )?;
    let settled: Vec<f64> = per_seed.iter().filter_map(|s| s["settled_at"].as_f64()).collect();
    let tripods = per_seed.iter().filter(|s| s["final_gait_class"] == "tripod").count();
    let mut md = format!("# Sweep: task {task}, seeds {:?}\n\n", o.seeds);
    let _ = writeln!(md, "| seed | settled at (eff. ≥ 0.9) | final efficiency | final gait | late cones reached | MSE at 180 | wall s |\n|---|---|---|---|---|---|---|");
    for s in &per_seed {
        let f = |v: &Value, p: usize| v.as_f64().map_or("-".into(), |x| format!("{x:.p$}"));
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} | {} |",
            s["seed"],
            s["settled_at"].as_u64().map_or("never".into(), |v| v.to_string()),
            f(&s["final_efficiency"], 3),
            s["final_gait_class"].as_str().unwrap_or("-"),
            s["late_cones_reached_share"].as_f64().map_or("-".into(), |v| format!("{:.0} %", v * 100.0)),
            s["mse_180"].as_f64().map_or("-".into(), |v| format!("{v:.1e}")),
            f(&s["wall_seconds"], 1),
        );
    }
    let mut st = settled.clone();
    let med_settled = if st.is_empty() { "never".into() } else { format!("{:.0}", quantile(&mut st, 0.5)) };
    let _ = writeln!(md, "\n| | ours | paper |\n|---|---|---|");
    if task == "walk" {
        let _ = writeln!(
            md,
            "| seeds whose final gait is a tripod | {tripods} of {} | the tripod, at iteration 300 (one robot) |",
            per_seed.len()
        );
        let _ = writeln!(
            md,
            "| seeds settled at efficiency ≥ 0.9 | {} of {} (median iteration {med_settled}) | tends to 1 by ~300 |",
            settled.len(),
            per_seed.len()
        );
        let _ = writeln!(
            md,
            "| world-model error small | median MSE at 180: {:.1e} | \"very small about iteration 180\" |",
            {
                let mut m: Vec<f64> = per_seed.iter().filter_map(|s| s["mse_180"].as_f64()).collect();
                quantile(&mut m, 0.5)
            }
        );
    } else {
        let mut sh: Vec<f64> = per_seed.iter().filter_map(|s| s["late_cones_reached_share"].as_f64()).collect();
        let _ = writeln!(
            md,
            "| share of cones reached (not lost) after iteration 400, median | {:.0} % | consistent by ~420 |",
            100.0 * quantile(&mut sh, 0.5)
        );
    }
    if !failures.is_empty() {
        let _ = writeln!(md, "\nSeeds whose life failed: {failures:?}");
    }
    let _ = writeln!(md, "\n![efficiency](efficiency.svg)\n\n![world-model MSE](world_model_mse.svg)");
    std::fs::write(o.dir.join("sweep.md"), &md).map_err(|e| format!("cannot write sweep.md: {e}"))?;
    std::fs::write(
        o.dir.join("sweep.json"),
        serde_json::to_string_pretty(&json!({ "task": task, "seeds": per_seed })).unwrap_or_default(),
    )
    .map_err(|e| format!("cannot write sweep.json: {e}"))?;
    Ok(md + &format!("\nsweep in {}", o.dir.display()))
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
}
