//! `orchestrator compare DIR...`: the learning curves of any runs or sweeps on one figure (two
//! configurations on one seed, two builds, a run and its resumed copy, two sweeps), a table of
//! their headline numbers, and how their experiments differ. A sweep (a directory of
//! `seed-S` lives) is drawn as the median over its lives with a 25–75 % band.

use crate::adapt::{first_reaching, settled_at};
use crate::error::Error;
use crate::files::read_iterations;
use crate::report::{line_chart, png_beside, Series};
use mdb_experiment::stats::{median, sliding_median};
use mdb_experiment::Config;
use plotters::style::RGBColor;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// What `compare` was asked for.
#[derive(Debug, Clone)]
pub struct CompareOptions {
    pub runs: Vec<PathBuf>,
    /// Where the figures and `compare.md` go.
    pub out: PathBuf,
}

/// A run's label: its directory's name, with its parent's where two runs share a name
/// (`sweep/a/seed-1` and `sweep/b/seed-1`).
fn labels(runs: &[PathBuf]) -> Vec<String> {
    let name = |p: &Path, parents: usize| -> String {
        let parts: Vec<String> =
            p.components().rev().take(parents + 1).map(|c| c.as_os_str().to_string_lossy().into_owned()).collect();
        parts.into_iter().rev().collect::<Vec<_>>().join("/")
    };
    let short: Vec<String> = runs.iter().map(|r| name(r, 0)).collect();
    runs.iter()
        .zip(&short)
        .map(|(r, s)| if short.iter().filter(|x| *x == s).count() > 1 { name(r, 1) } else { s.clone() })
        .collect()
}

/// The lives of a sweep directory (`seed-S` with an `iterations.csv`), by seed; none for a run.
fn lives_of(dir: &Path) -> Vec<PathBuf> {
    if dir.join("iterations.csv").is_file() {
        return Vec::new();
    }
    let mut lives: Vec<(u64, PathBuf)> = std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .filter_map(|e| {
            let seed = e.file_name().to_str()?.strip_prefix("seed-")?.parse().ok()?;
            e.path().join("iterations.csv").is_file().then(|| (seed, e.path()))
        })
        .collect();
    lives.sort();
    lives.into_iter().map(|l| l.1).collect()
}

/// A lighter shade of a colour, for a band's edges.
fn light(c: RGBColor) -> RGBColor {
    let up = |v: u8| v + (255 - v) / 2;
    RGBColor(up(c.0), up(c.1), up(c.2))
}

/// The keys in which the experiments differ, each with every run's value (the seed left out:
/// it is what tells lives apart, not experiments).
fn differences(configs: &[Option<Config>]) -> Vec<(String, Vec<String>)> {
    let values: Vec<BTreeMap<String, String>> = configs
        .iter()
        .map(|c| {
            c.as_ref().map(|c| mdb_experiment::options::values(&Config { seed: 0, ..c.clone() })).unwrap_or_default()
        })
        .collect();
    let mut keys: Vec<&String> = values.iter().flat_map(|v| v.keys()).collect();
    keys.sort();
    keys.dedup();
    keys.into_iter()
        .filter_map(|k| {
            let row: Vec<String> = values.iter().map(|v| v.get(k).cloned().unwrap_or_else(|| "–".into())).collect();
            row.iter().any(|x| *x != row[0]).then(|| (k.clone(), row))
        })
        .collect()
}

/// Draws `compare_efficiency.svg` and `compare_mse.svg` (and PNGs) in `out` and writes
/// `compare.md`; returns its text.
pub fn compare(o: &CompareOptions) -> Result<String, Error> {
    if o.runs.len() < 2 {
        return Err(Error::Usage("compare: give at least two run or sweep directories".into()));
    }
    let palette = [
        RGBColor(200, 30, 30),
        RGBColor(30, 60, 200),
        RGBColor(30, 150, 60),
        RGBColor(200, 120, 30),
        RGBColor(140, 40, 160),
        RGBColor(90, 90, 90),
    ];
    let labels = labels(&o.runs);
    let band_labels: Vec<String> = labels.iter().map(|l| format!("{l}: 25–75 % of lives")).collect();
    let mut effs: Vec<Series> = Vec::new();
    let mut mses: Vec<Series> = Vec::new();
    let mut configs = Vec::new();
    let mut md = String::from(
        "# Compare\n\nA sweep's numbers are medians over its lives; *settled* counts its lives that settle.\n\n| run | task | lives | iterations | first episode ≥ 0.9 | settled (median of 20 ≥ 0.9 to the end) | final efficiency (median of the last 20) | final world-model MSE |\n|---|---|---|---|---|---|---|---|\n",
    );
    for (i, ((run, label), color)) in o.runs.iter().zip(&labels).zip(palette.iter().cycle()).enumerate() {
        let lives = lives_of(run);
        let dirs = if lives.is_empty() { vec![run.clone()] } else { lives.clone() };
        let (mut task, mut curves, mut mse_curves) = (None, Vec::new(), Vec::new());
        let (mut firsts, mut settles, mut finals, mut last_mse, mut n) =
            (Vec::new(), Vec::new(), Vec::new(), Vec::new(), 0);
        for d in &dirs {
            let (t, rows) = read_iterations(&d.join("iterations.csv"))?;
            task = Some(t);
            let eff: Vec<f64> = rows.iter().map(|r| r.efficiency as f64).collect();
            let mse: Vec<f64> = rows.iter().map(|r| r.world_model_mse as f64).collect();
            n = n.max(rows.len());
            firsts.push(first_reaching(&eff, 0.9).map_or(f64::INFINITY, |k| k as f64));
            settles.push(settled_at(&eff, 0.9, 20));
            finals.push(median(&eff[eff.len().saturating_sub(20)..]));
            last_mse.extend(mse.last().copied().filter(|m| m.is_finite()));
            curves.push(sliding_median(&eff, 20));
            mse_curves.push(mse);
        }
        configs.push(mdb_node::files::load_config(&dirs[0].join("config.toml")).ok());
        let whole = |v: f64| if v.is_finite() { format!("{v:.0}") } else { "never".into() };
        let settled: Vec<f64> = settles.iter().flatten().map(|k| *k as f64).collect();
        let settled_text = match (lives.is_empty(), settles[0]) {
            (true, s) => s.map_or("never".into(), |k| k.to_string()),
            (false, _) => format!(
                "{} of {}{}",
                settled.len(),
                dirs.len(),
                if settled.is_empty() { String::new() } else { format!(" (median iteration {:.0})", median(&settled)) }
            ),
        };
        let _ = writeln!(
            md,
            "| {label} | {} | {} | {n} | {} | {settled_text} | {:.3} | {} |",
            task.map_or("?", |t| t.name()),
            dirs.len(),
            whole(median(&firsts)),
            median(&finals),
            if last_mse.is_empty() { "-".into() } else { format!("{:.1e}", median(&last_mse)) },
        );
        effs.push((label.as_str(), crate::sweep::across_seeds(&curves, 0.5), *color));
        mses.push((label.as_str(), crate::sweep::across_seeds(&mse_curves, 0.5), *color));
        if !lives.is_empty() {
            effs.push((band_labels[i].as_str(), crate::sweep::across_seeds(&curves, 0.25), light(*color)));
            effs.push(("", crate::sweep::across_seeds(&curves, 0.75), light(*color)));
        }
    }
    std::fs::create_dir_all(&o.out).map_err(|source| crate::files::RunFileError::Io {
        path: o.out.clone(),
        action: "create",
        source,
    })?;
    let eff_path = o.out.join("compare_efficiency.svg");
    line_chart(
        &eff_path,
        "Efficiency (sliding median of 20; a sweep: the median over its lives)",
        "efficiency",
        &effs,
        false,
    )?;
    png_beside(&eff_path)?;
    let _ = writeln!(md, "\n![efficiency](compare_efficiency.svg)");
    let with_models: Vec<Series> = mses.into_iter().filter(|s| !s.1.is_empty()).collect();
    if !with_models.is_empty() {
        let mse_path = o.out.join("compare_mse.svg");
        line_chart(&mse_path, "World-model MSE on the short-term memory", "MSE", &with_models, true)?;
        png_beside(&mse_path)?;
        let _ = writeln!(md, "\n![world-model MSE](compare_mse.svg)");
    }
    let diff = differences(&configs);
    let _ = writeln!(md, "\n## How the experiments differ\n");
    if diff.is_empty() {
        let _ = writeln!(md, "They are the same experiment (but for their seeds).");
    } else {
        let _ = writeln!(md, "| key | {} |\n|---|{}", labels.join(" | "), "---|".repeat(labels.len()));
        for (k, row) in &diff {
            let _ =
                writeln!(md, "| `{k}` | {} |", row.iter().map(|v| format!("`{v}`")).collect::<Vec<_>>().join(" | "));
        }
    }
    let md_path = o.out.join("compare.md");
    std::fs::write(&md_path, &md).map_err(|source| crate::files::RunFileError::Io {
        path: md_path.clone(),
        action: "write",
        source,
    })?;
    Ok(md + &format!("\nin {}", o.out.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn runs_are_labelled_by_name_and_by_parent_where_names_repeat() {
        let runs: Vec<PathBuf> = ["s/a/seed-1", "s/b/seed-1", "runs/mine"].iter().map(PathBuf::from).collect();
        assert_eq!(labels(&runs), ["a/seed-1", "b/seed-1", "mine"]);
    }

    #[test]
    fn the_experiments_differences_leave_the_seed_out() {
        use mdb_wire::Task;
        let (a, b) = (Config::default_experiment(Task::Walk), Config::paper(Task::Walk));
        let d = differences(&[Some(Config { seed: 3, ..a.clone() }), Some(a.clone())]);
        assert!(d.is_empty(), "{d:?}");
        let d = differences(&[Some(a), Some(b)]);
        let bootstrap = d.iter().find(|(k, _)| k == "world_model.bootstrap").map(|(_, v)| v.clone());
        assert_eq!(bootstrap, Some(vec!["5".to_string(), "1".to_string()]));
        assert!(d.iter().all(|(k, _)| k != "seed"));
    }

    #[test]
    fn a_band_is_the_quantile_over_lives_at_each_iteration() {
        let curves = vec![vec![0.0, 1.0], vec![2.0, 3.0], vec![4.0]];
        assert_eq!(crate::sweep::across_seeds(&curves, 0.5), vec![(1.0, 2.0), (2.0, 3.0)]);
    }
}
