//! `orchestrator report RUN_DIR`: the paper's figures for one run, as SVG and PNG files under
//! `RUN_DIR/figures/`, and `RUN_DIR/report.md` with the headline numbers (also as
//! `RUN_DIR/report.json`). Scheduled events are marked on the efficiency curve, with the dip
//! and the recovery after each; a baseline's curve also shows its best so far.
//!
//! Walk: Fig. 4 (world-model MSE per iteration), Fig. 5 (efficiency), Figs. 6/7 (the initial
//! phases at an early iteration and at the end, as a gait diagram labelled L1..R3). Turn:
//! Fig. 8 (world-model MSE of predicted distance and angle), Figs. 9/10 (top-view paths of
//! consecutive early and late iterations, with the cones). Both: CPU share per process.

use crate::adapt::{adaptation, best_so_far, first_reaching};
use crate::record::settled_at;
use mdb_environment::gait::classify;
use mdb_experiment::config::{Config, Mode};
use mdb_experiment::events::LEGS;
use plotters::prelude::*;
use serde_json::{json, Value};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

/// A CSV file as columns of text.
pub struct Table {
    pub header: Vec<String>,
    pub rows: Vec<Vec<String>>,
}

impl Table {
    pub fn read(path: &Path) -> Result<Self, String> {
        let text = std::fs::read_to_string(path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
        let mut lines = text.lines();
        let header =
            lines.next().ok_or_else(|| format!("{} is empty", path.display()))?.split(',').map(String::from).collect();
        Ok(Self { header, rows: lines.map(|l| l.split(',').map(String::from).collect()).collect() })
    }
    pub fn col(&self, name: &str) -> Option<usize> {
        self.header.iter().position(|h| h == name)
    }
    /// A numeric column (non-numbers become NaN).
    pub fn num(&self, name: &str) -> Result<Vec<f64>, String> {
        let i = self.col(name).ok_or_else(|| format!("no column `{name}`"))?;
        Ok(self.rows.iter().map(|r| r.get(i).and_then(|v| v.parse().ok()).unwrap_or(f64::NAN)).collect())
    }
    pub fn text(&self, name: &str) -> Vec<String> {
        let i = self.col(name);
        self.rows.iter().map(|r| i.and_then(|i| r.get(i).cloned()).unwrap_or_default()).collect()
    }
}

fn err(e: impl std::fmt::Display) -> String {
    format!("cannot draw: {e}")
}

/// The system's fonts, loaded once (text is left out of the PNG where there are none).
fn fonts() -> std::sync::Arc<resvg::usvg::fontdb::Database> {
    static FONTS: std::sync::OnceLock<std::sync::Arc<resvg::usvg::fontdb::Database>> = std::sync::OnceLock::new();
    FONTS
        .get_or_init(|| {
            let mut db = resvg::usvg::fontdb::Database::new();
            db.load_system_fonts();
            // The figures ask for `sans-serif`; fontdb maps it to Arial unless told otherwise.
            let families: Vec<String> =
                db.faces().flat_map(|f| f.families.iter().map(|(name, _)| name.clone())).collect();
            let preferred = ["DejaVu Sans", "Liberation Sans", "Noto Sans", "FreeSans", "Arial"];
            if let Some(f) = preferred.iter().find(|p| families.iter().any(|f| f == *p)).map(|p| p.to_string()) {
                db.set_sans_serif_family(f);
            } else if let Some(f) = families.first() {
                db.set_sans_serif_family(f.clone());
            }
            std::sync::Arc::new(db)
        })
        .clone()
}

/// Renders the SVG file `svg` to a PNG beside it (same name, `.png`).
pub fn png_beside(svg: &Path) -> Result<(), String> {
    let png = svg.with_extension("png");
    let fail = |e: String| format!("cannot render {} to {}: {e}", svg.display(), png.display());
    let data = std::fs::read(svg).map_err(|e| fail(e.to_string()))?;
    let opt = resvg::usvg::Options { fontdb: fonts(), ..Default::default() };
    let tree = resvg::usvg::Tree::from_data(&data, &opt).map_err(|e| fail(e.to_string()))?;
    let size = tree.size().to_int_size();
    let mut pixmap =
        resvg::tiny_skia::Pixmap::new(size.width(), size.height()).ok_or_else(|| fail("empty picture".into()))?;
    pixmap.fill(resvg::tiny_skia::Color::WHITE);
    resvg::render(&tree, resvg::tiny_skia::Transform::default(), &mut pixmap.as_mut());
    pixmap.save_png(&png).map_err(|e| fail(e.to_string()))
}

/// A named series of (x, y) points and its colour.
pub type Series<'a> = (&'a str, Vec<(f64, f64)>, RGBColor);

/// A line chart of several series over the iterations.
pub fn line_chart(path: &Path, title: &str, y_label: &str, series: &[Series], log_y: bool) -> Result<(), String> {
    line_chart_marked(path, title, y_label, series, log_y, &[])
}

/// The scheduled events of an experiment as marks for [`line_chart_marked`].
pub fn event_marks(cfg: &Config) -> Vec<(f64, String)> {
    cfg.events.iter().map(|e| (e.at as f64, e.label())).collect()
}

/// [`line_chart`] with labelled vertical marks (scheduled events) at the given iterations.
pub fn line_chart_marked(
    path: &Path,
    title: &str,
    y_label: &str,
    series: &[Series],
    log_y: bool,
    marks: &[(f64, String)],
) -> Result<(), String> {
    let pts: Vec<(f64, f64)> =
        series.iter().flat_map(|s| s.1.iter().copied()).filter(|p| p.1.is_finite() && (!log_y || p.1 > 0.0)).collect();
    if pts.is_empty() {
        return Err(format!("{title}: nothing to draw"));
    }
    let x_max = pts.iter().map(|p| p.0).fold(1.0, f64::max);
    let (mut lo, mut hi) = pts.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| (a.min(p.1), b.max(p.1)));
    if hi <= lo {
        hi = lo + 1.0;
    }
    let root = SVGBackend::new(path, (900, 480)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let mut builder = ChartBuilder::on(&root);
    let chart = builder.caption(title, ("sans-serif", 20)).margin(12).x_label_area_size(40).y_label_area_size(70);
    if log_y {
        lo = lo.max(1e-9);
        let (y0, y1) = (lo * 0.8, hi * 1.25);
        let mut c = chart.build_cartesian_2d(0f64..x_max, (y0..y1).log_scale()).map_err(err)?;
        c.configure_mesh()
            .x_desc("iteration")
            .y_desc(y_label)
            .y_label_formatter(&|v| format!("{v:.0e}"))
            .draw()
            .map_err(err)?;
        draw_marks(&mut c, marks, (y0, y1), hi)?;
        for (name, s, color) in series {
            let data: Vec<(f64, f64)> = s.iter().copied().filter(|p| p.1.is_finite() && p.1 > 0.0).collect();
            c.draw_series(LineSeries::new(data, color))
                .map_err(err)?
                .label(*name)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color));
        }
        c.configure_series_labels().border_style(BLACK).background_style(WHITE).draw().map_err(err)?;
    } else {
        let pad = 0.05 * (hi - lo);
        let mut c = chart.build_cartesian_2d(0f64..x_max, (lo - pad)..(hi + pad)).map_err(err)?;
        c.configure_mesh().x_desc("iteration").y_desc(y_label).draw().map_err(err)?;
        draw_marks(&mut c, marks, (lo - pad, hi + pad), hi)?;
        for (name, s, color) in series {
            let data: Vec<(f64, f64)> = s.iter().copied().filter(|p| p.1.is_finite()).collect();
            c.draw_series(LineSeries::new(data, color))
                .map_err(err)?
                .label(*name)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color));
        }
        c.configure_series_labels().border_style(BLACK).background_style(WHITE).draw().map_err(err)?;
    }
    root.present().map_err(err)
}

/// Labelled vertical lines at the marks' iterations, spanning `y`, labelled at `label_y`.
fn draw_marks<DB: DrawingBackend, Y: plotters::coord::ranged1d::Ranged<ValueType = f64>>(
    c: &mut ChartContext<'_, DB, Cartesian2d<plotters::coord::types::RangedCoordf64, Y>>,
    marks: &[(f64, String)],
    y: (f64, f64),
    label_y: f64,
) -> Result<(), String> {
    for (x, label) in marks {
        c.draw_series(std::iter::once(PathElement::new(vec![(*x, y.0), (*x, y.1)], BLACK.stroke_width(2))))
            .map_err(err)?;
        c.draw_series(std::iter::once(Text::new(format!(" {label}"), (*x, label_y), ("sans-serif", 14))))
            .map_err(err)?;
    }
    Ok(())
}

/// Figs. 6/7: one cycle of the gait, legs labelled as in Fig. 6; a bar where the foot is on
/// the ground (stance), and the initial phase in degrees.
fn phase_diagram(path: &Path, title: &str, phases: &[f64; 6]) -> Result<(), String> {
    let root = SVGBackend::new(path, (720, 360)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let mut c = ChartBuilder::on(&root)
        .caption(format!("{title} — class: {}", classify(&phases.map(|p| p as f32), 0.5)), ("sans-serif", 18))
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(50)
        .build_cartesian_2d(-80f64..360.0, 0f64..6.0)
        .map_err(err)?;
    c.configure_mesh()
        .x_desc("gait cycle (deg); bar = foot on the ground")
        .disable_y_axis()
        .disable_y_mesh()
        .draw()
        .map_err(err)?;
    for (i, p) in phases.iter().enumerate() {
        let row = 5.0 - i as f64;
        // Stance is where cos(θ + φ) < 0: θ + φ in (90°, 270°).
        let start = (90.0 - p.to_degrees()).rem_euclid(360.0);
        let color = if i < 3 { BLUE } else { RED };
        for (a, b) in [(start, (start + 180.0).min(360.0)), (0.0, (start + 180.0 - 360.0).max(0.0))] {
            if b > a {
                c.draw_series(std::iter::once(Rectangle::new([(a, row + 0.2), (b, row + 0.8)], color.filled())))
                    .map_err(err)?;
            }
        }
        let label = format!("{}  {:>3}°", LEGS[i], (p.to_degrees().round() as i64).rem_euclid(360));
        c.draw_series(std::iter::once(Text::new(label, (-75.0, row + 0.65), ("sans-serif", 14)))).map_err(err)?;
    }
    root.present().map_err(err)
}

/// Figs. 9/10: top view of the robot's paths in consecutive iterations, with the cones.
fn paths(
    path: &Path,
    title: &str,
    traj: &BTreeMap<u64, Vec<(f64, f64)>>,
    cones: &BTreeMap<u64, (f64, f64, String)>,
    its: &[u64],
) -> Result<(), String> {
    let mut pts: Vec<(f64, f64)> = its.iter().filter_map(|k| traj.get(k)).flatten().copied().collect();
    pts.extend(its.iter().filter_map(|k| cones.get(k)).map(|c| (c.0, c.1)));
    if pts.is_empty() {
        return Err(format!("{title}: no trajectory for iterations {its:?}"));
    }
    let (x0, x1, y0, y1) =
        pts.iter().fold((f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY), |a, p| {
            (a.0.min(p.0), a.1.max(p.0), a.2.min(p.1), a.3.max(p.1))
        });
    let span = (x1 - x0).max(y1 - y0).max(0.5) * 0.6 + 0.1;
    let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    let root = SVGBackend::new(path, (640, 640)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let mut c = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 18))
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(50)
        .build_cartesian_2d((cx - span)..(cx + span), (cy - span)..(cy + span))
        .map_err(err)?;
    c.configure_mesh().x_desc("x (m)").y_desc("y (m)").draw().map_err(err)?;
    let palette = [BLUE, RED, GREEN, MAGENTA, CYAN, BLACK];
    for (n, k) in its.iter().enumerate() {
        let color = palette[n % palette.len()];
        if let Some(t) = traj.get(k) {
            c.draw_series(LineSeries::new(t.clone(), color.stroke_width(2)))
                .map_err(err)?
                .label(format!("iteration {k}"))
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color));
        }
        if let Some((x, y, ev)) = cones.get(k) {
            c.draw_series(std::iter::once(TriangleMarker::new((*x, *y), 8, color.filled()))).map_err(err)?;
            c.draw_series(std::iter::once(Text::new(format!("{k} {ev}"), (*x, *y), ("sans-serif", 11))))
                .map_err(err)?;
        }
    }
    c.configure_series_labels().border_style(BLACK).background_style(WHITE).draw().map_err(err)?;
    root.present().map_err(err)
}

fn at(v: &[f64], k: usize) -> Option<f64> {
    v.get(k.checked_sub(1)?).copied().filter(|x| x.is_finite())
}

/// Draws the figures and writes `report.md`; returns the headline numbers.
pub fn report(dir: &Path) -> Result<Value, String> {
    let it = Table::read(&dir.join("iterations.csv"))?;
    if it.rows.is_empty() {
        return Err(format!("{} has no iterations", dir.join("iterations.csv").display()));
    }
    let summary: Value = std::fs::read_to_string(dir.join("summary.json"))
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok())
        .unwrap_or(json!({}));
    let figs = dir.join("figures");
    std::fs::create_dir_all(&figs).map_err(|e| format!("cannot create {}: {e}", figs.display()))?;
    let iters = it.num("iteration")?;
    let eff = it.num("efficiency")?;
    let mse = it.num("world_model_mse")?;
    let walk = it.col("phase_L1").is_some();
    let xy = |v: &[f64]| iters.iter().copied().zip(v.iter().copied()).collect::<Vec<_>>();
    let sliding: Vec<f64> = (0..eff.len())
        .map(|i| {
            let mut w: Vec<f64> = eff[i.saturating_sub(19)..=i].to_vec();
            w.sort_by(f64::total_cmp);
            w[w.len() / 2]
        })
        .collect();
    let mut md = String::new();
    let mut figures = Vec::new();
    let n = it.rows.len();
    let settled = settled_at(&eff.iter().map(|&e| e as f32).collect::<Vec<_>>(), 0.9, 20);
    // The run's own experiment: its mode and scheduled events.
    let cfg = mdb_node::files::load_config(&dir.join("config.toml")).ok();
    let mode = cfg.as_ref().map_or(Mode::Mdb, |c| c.mode);
    let events = cfg.as_ref().map(|c| c.events.clone()).unwrap_or_default();
    let marks = cfg.as_ref().map(event_marks).unwrap_or_default();
    let adaptations: Vec<_> = events
        .iter()
        .filter(|e| e.kind.changes_world())
        .filter_map(|e| adaptation(&eff, e.at, &e.label(), None))
        .collect();
    let has_models = mse.iter().any(|m| m.is_finite());
    let mut headline = json!({
        "iterations": n,
        "mode": mode.name(),
        "efficiency_settled_at": settled,
        "first_reached_0_9": first_reaching(&eff, 0.9),
        "world_model_mse_at": { "50": at(&mse, 50), "100": at(&mse, 100), "180": at(&mse, 180), "300": at(&mse, 300) },
        "adaptation": adaptations,
    });
    let mut eff_series: Vec<Series> =
        vec![("per iteration", xy(&eff), RGBColor(150, 150, 220)), ("median of 20", xy(&sliding), RED)];
    if mode != Mode::Mdb {
        eff_series.push(("best so far", xy(&best_so_far(&eff)), BLACK));
    }
    if walk || !events.is_empty() {
        line_chart_marked(
            &figs.join("fig5_efficiency.svg"),
            &format!("Fig. 5 — efficiency of the applied strategies ({})", mode.name()),
            "efficiency",
            &eff_series,
            false,
            &marks,
        )?;
        figures.push("fig5_efficiency");
    }
    if has_models {
        let (fig, title, unit) = if walk {
            ("fig4_world_model_mse", "Fig. 4 — world-model MSE on the short-term memory", "MSE (m²)")
        } else {
            ("fig8_world_model_mse", "Fig. 8 — world-model MSE (distance and angle)", "MSE")
        };
        let series = [("world model", xy(&mse), BLUE)];
        line_chart_marked(&figs.join(format!("{fig}.svg")), title, unit, &series, true, &marks)?;
        figures.push(fig);
    }
    if walk {
        let phase = |row: usize| -> [f64; 6] {
            std::array::from_fn(|l| {
                it.rows[row]
                    .get(it.col(&format!("phase_{}", LEGS[l])).unwrap_or(0))
                    .and_then(|v| v.parse().ok())
                    .unwrap_or(0.0)
            })
        };
        let early = 6.min(n);
        phase_diagram(
            &figs.join("fig6_phases_early.svg"),
            &format!("Fig. 6 — phases at iteration {early}"),
            &phase(early - 1),
        )?;
        let final_phases = phase(n - 1);
        phase_diagram(
            &figs.join("fig7_phases_final.svg"),
            &format!("Fig. 7 — phases at iteration {n}"),
            &final_phases,
        )?;
        let class = classify(&final_phases.map(|p| p as f32), 0.5);
        headline["final_gait_class"] = json!(class);
        headline["final_phases"] = json!(final_phases);
        figures.extend(["fig6_phases_early", "fig7_phases_final"]);
    } else {
        let tr = Table::read(&dir.join("trajectory.csv"))?;
        let (ti, tx, ty) = (tr.num("iteration")?, tr.num("x")?, tr.num("y")?);
        let mut traj: BTreeMap<u64, Vec<(f64, f64)>> = BTreeMap::new();
        for i in 0..ti.len() {
            traj.entry(ti[i] as u64).or_default().push((tx[i], ty[i]));
        }
        let (cx, cy, ev) = (it.num("cone_x")?, it.num("cone_y")?, it.text("cone_event"));
        let cones: BTreeMap<u64, (f64, f64, String)> =
            (0..n).map(|i| (iters[i] as u64, (cx[i], cy[i], ev[i].clone()))).collect();
        let early: Vec<u64> = (53..=64).filter(|k| (*k as usize) <= n).collect();
        let early = if early.is_empty() { (1..=5.min(n as u64)).collect() } else { early };
        let late: Vec<u64> = ((n as u64).saturating_sub(11).max(1)..=n as u64).collect();
        paths(
            &figs.join("fig9_paths_early.svg"),
            &format!("Fig. 9 — paths, iterations {}-{}", early[0], early[early.len() - 1]),
            &traj,
            &cones,
            &early,
        )?;
        paths(
            &figs.join("fig10_paths_late.svg"),
            &format!("Fig. 10 — paths, iterations {}-{}", late[0], late[late.len() - 1]),
            &traj,
            &cones,
            &late,
        )?;
        let mut per100 = Vec::new();
        for start in (0..n).step_by(100) {
            let w = &ev[start..(start + 100).min(n)];
            let (r, l) = (w.iter().filter(|e| *e == "reached").count(), w.iter().filter(|e| *e == "lost").count());
            per100.push(json!({ "from": start + 1, "to": (start + 100).min(n), "reached": r, "lost": l }));
        }
        let after = if n > 400 { &ev[400..] } else { &ev[n / 2..] };
        let (r, l) = (after.iter().filter(|e| *e == "reached").count(), after.iter().filter(|e| *e == "lost").count());
        headline["cones_per_100_iterations"] = json!(per100);
        headline["late_cones_reached_share"] = json!(if r + l > 0 { Some(r as f64 / (r + l) as f64) } else { None });
        figures.extend(["fig9_paths_early", "fig10_paths_late"]);
    }
    // CPU share per process over the run.
    if let Ok(p) = Table::read(&dir.join("processes.csv")) {
        let (t, cpu, roles) = (p.num("time_s")?, p.num("cpu_percent")?, p.text("role"));
        let mut by: BTreeMap<String, Vec<(f64, f64)>> = BTreeMap::new();
        for i in 0..t.len() {
            by.entry(roles[i].clone()).or_default().push((t[i], cpu[i] / 2.0));
        }
        let colors = [BLUE, RED, GREEN, MAGENTA];
        let series: Vec<Series> =
            by.iter().enumerate().map(|(i, (r, v))| (r.as_str(), v.clone(), colors[i % 4])).collect();
        if !series.is_empty()
            && line_chart(
                &figs.join("cpu_share.svg"),
                "CPU share of the 2 cores per process (x: seconds)",
                "% of 2 cores",
                &series,
                false,
            )
            .is_ok()
        {
            figures.push("cpu_share");
        }
    }
    let _ = writeln!(md, "# Run report: {}\n", dir.display());
    let _ = writeln!(
        md,
        "task **{}**, mode **{}**, seed {}, {} iterations, {} s wall, transport {}\n",
        summary["task"].as_str().unwrap_or(if walk { "walk" } else { "turn" }),
        mode.name(),
        summary["seed"],
        n,
        summary["wall_seconds"],
        summary["transport"]
    );
    let _ = writeln!(md, "| headline | value |\n|---|---|");
    let _ = writeln!(
        md,
        "| first iteration after which the 20-iteration median efficiency stays ≥ 0.9 | {} |",
        settled.map_or("never".into(), |s| s.to_string())
    );
    let _ = writeln!(
        md,
        "| first iteration whose episode reaches efficiency 0.9 | {} |",
        first_reaching(&eff, 0.9).map_or("never".into(), |s| s.to_string())
    );
    for a in &adaptations {
        let _ = writeln!(
            md,
            "| event at {}: {} | efficiency before {:.3}, dip {:.3}, back to {:.3} (80 % of before; the sweep also uses the changed robot's best) after {} |",
            a.at,
            a.event,
            a.before,
            a.dip,
            a.target,
            a.recovered_after.map_or("never".into(), |r| format!("{r} iterations"))
        );
    }
    for k in ["50", "100", "180", "300"] {
        if let Some(v) = headline["world_model_mse_at"][k].as_f64() {
            let _ = writeln!(md, "| world-model MSE at iteration {k} | {v:.3e} |");
        }
    }
    if let Some(c) = headline["final_gait_class"].as_str() {
        let _ = writeln!(md, "| final gait class | {c} |");
    }
    if let Some(arr) = headline["cones_per_100_iterations"].as_array() {
        for w in arr {
            let _ = writeln!(
                md,
                "| cones reached / lost, iterations {}-{} | {} / {} |",
                w["from"], w["to"], w["reached"], w["lost"]
            );
        }
        if let Some(s) = headline["late_cones_reached_share"].as_f64() {
            let _ = writeln!(md, "| share of cones reached (not lost) late in the life | {:.0} % |", s * 100.0);
        }
    }
    if let Some(p) = summary["processes"].as_object().filter(|p| !p.is_empty()) {
        let wall = summary["wall_seconds"].as_f64().unwrap_or(0.0).max(1e-9);
        let _ = writeln!(md, "\n| process | CPU seconds | share of the 2 cores | peak MB |\n|---|---|---|---|");
        for (role, v) in p {
            let cpu = v["cpu_seconds"].as_f64().unwrap_or(f64::NAN);
            let peak = v["peak_rss_mb"].as_f64().map_or("-".to_string(), |m| format!("{m:.1}"));
            let _ = writeln!(md, "| {role} | {cpu:.2} | {:.1} % | {peak} |", 100.0 * cpu / (2.0 * wall));
        }
    }
    let _ = writeln!(md);
    for f in &figures {
        png_beside(&figs.join(format!("{f}.svg")))?;
        let _ = writeln!(md, "![{f}](figures/{f}.svg)\n([PNG](figures/{f}.png))\n");
    }
    std::fs::write(dir.join("report.md"), md)
        .map_err(|e| format!("cannot write {}: {e}", dir.join("report.md").display()))?;
    std::fs::write(dir.join("report.json"), serde_json::to_string_pretty(&headline).unwrap_or_default())
        .map_err(|e| format!("cannot write {}: {e}", dir.join("report.json").display()))?;
    Ok(headline)
}
