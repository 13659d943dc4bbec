//! `orchestrator compare RUN_DIR...`: the learning curves of any runs on one figure (two
//! configurations on one seed, two builds, a run and its resumed copy), and a table of their
//! headline numbers.

use crate::adapt::{first_reaching, settled_at};
use crate::error::Error;
use crate::files::read_iterations;
use crate::report::{line_chart, png_beside, Series};
use mdb_experiment::stats::{median, sliding_median};
use plotters::style::RGBColor;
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

/// Draws `compare_efficiency.svg` and `compare_mse.svg` (and PNGs) in `out` and writes
/// `compare.md`; returns its text.
pub fn compare(o: &CompareOptions) -> Result<String, Error> {
    if o.runs.len() < 2 {
        return Err(Error::Usage("compare: give at least two run directories".into()));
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
    let mut effs = Vec::new();
    let mut mses = Vec::new();
    let mut md = String::from(
        "# Compare\n\n| run | task | iterations | first episode ≥ 0.9 | settled (median of 20 ≥ 0.9 to the end) | final efficiency (median of the last 20) | final world-model MSE |\n|---|---|---|---|---|---|---|\n",
    );
    for ((run, label), color) in o.runs.iter().zip(&labels).zip(palette.iter().cycle()) {
        let (task, rows) = read_iterations(&run.join("iterations.csv"))?;
        let eff: Vec<f64> = rows.iter().map(|r| r.efficiency as f64).collect();
        let xy = |v: &[f64]| -> Vec<(f64, f64)> {
            rows.iter().zip(v).map(|(r, y)| (r.iteration as f64, *y)).filter(|p| p.1.is_finite()).collect()
        };
        let mse: Vec<f64> = rows.iter().map(|r| r.world_model_mse as f64).collect();
        let last20 = &eff[eff.len().saturating_sub(20)..];
        let _ = writeln!(
            md,
            "| {label} | {} | {} | {} | {} | {:.3} | {} |",
            task.name(),
            rows.len(),
            first_reaching(&eff, 0.9).map_or("never".into(), |k| k.to_string()),
            settled_at(&eff, 0.9, 20).map_or("never".into(), |k| k.to_string()),
            median(last20),
            mse.last().filter(|m| m.is_finite()).map_or("-".into(), |m| format!("{m:.1e}")),
        );
        effs.push((label.as_str(), xy(&sliding_median(&eff, 20)), *color));
        mses.push((label.as_str(), xy(&mse), *color));
    }
    std::fs::create_dir_all(&o.out).map_err(|source| crate::files::RunFileError::Io {
        path: o.out.clone(),
        action: "create",
        source,
    })?;
    let eff_path = o.out.join("compare_efficiency.svg");
    line_chart(&eff_path, "Efficiency (sliding median of 20)", "efficiency", &effs, false)?;
    png_beside(&eff_path)?;
    let _ = writeln!(md, "\n![efficiency](compare_efficiency.svg)");
    let with_models: Vec<Series> = mses.into_iter().filter(|s| !s.1.is_empty()).collect();
    if !with_models.is_empty() {
        let mse_path = o.out.join("compare_mse.svg");
        line_chart(&mse_path, "World-model MSE on the short-term memory", "MSE", &with_models, true)?;
        png_beside(&mse_path)?;
        let _ = writeln!(md, "\n![world-model MSE](compare_mse.svg)");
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
}
