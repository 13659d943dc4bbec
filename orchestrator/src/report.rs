//! `orchestrator report RUN_DIR`: the paper's figures for one run, as SVG and PNG files under
//! `RUN_DIR/figures/`, and `RUN_DIR/report.md` with the headline numbers (also as
//! `RUN_DIR/report.json`). Scheduled events are marked on the efficiency curve, with the dip
//! and the recovery after each; a baseline's curve also shows its best so far.
//!
//! Walk: Fig. 4 (world-model MSE per iteration), Fig. 5 (efficiency), Figs. 6/7 (the initial
//! phases at an early iteration and at the end, as a gait diagram labelled L1..R3). Turn:
//! Fig. 8 (world-model MSE of predicted distance and angle), Figs. 9/10 (top-view paths of
//! consecutive early and late iterations, with the cones). Both: CPU share per process.

use crate::adapt::{adaptation, best_so_far, first_reaching, settled_at, Life, ALARM_WINDOW, HEALED};
use crate::error::Error;
use crate::files::{read_iterations, read_json, read_processes, read_trajectory, ConeWindow, Headline, Summary};
use mdb_core::ltm::LongTermMemory;
use mdb_environment::gait::classify;
use mdb_experiment::config::{Config, Mode};
use mdb_experiment::events::LEGS;
use mdb_experiment::stats::sliding_median;
use mdb_wire::messages::ConeEvent;
use plotters::prelude::*;
use std::collections::BTreeMap;
use std::convert::Infallible;
use std::fmt::Write as _;
use std::path::Path;

/// A figure error for `path`.
fn fig(path: &Path) -> impl Fn(String) -> Error + '_ {
    move |problem| Error::Figure { path: path.to_path_buf(), problem }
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
            let chosen = preferred
                .iter()
                .find(|p| families.iter().any(|f| f == *p))
                .map(|p| p.to_string())
                .or_else(|| families.first().cloned());
            if let Some(f) = chosen {
                in_memory(&mut db, &f);
                db.set_sans_serif_family(f);
            }
            std::sync::Arc::new(db)
        })
        .clone()
}

/// Reads the files of `family`'s faces into memory once. Faces from files are otherwise read
/// whole from disk for every glyph drawn (fontdb without its memory-mapping feature): 55 % of
/// the CPU of `report`, and of the end of every life, went to copying font files.
fn in_memory(db: &mut resvg::usvg::fontdb::Database, family: &str) {
    use resvg::usvg::fontdb::Source;
    let files: std::collections::BTreeSet<std::path::PathBuf> = db
        .faces()
        .filter(|f| f.families.iter().any(|(name, _)| name == family))
        .filter_map(|f| match &f.source {
            Source::File(path) => Some(path.clone()),
            _ => None,
        })
        .collect();
    for path in files {
        // A file that cannot be read now stays as it was: read (or not) when drawn.
        let Ok(data) = std::fs::read(&path) else { continue };
        let from_it: Vec<_> =
            db.faces().filter(|f| matches!(&f.source, Source::File(p) if *p == path)).map(|f| f.id).collect();
        for id in from_it {
            db.remove_face(id);
        }
        db.load_font_data(data);
    }
}

/// Renders the SVG file `svg` to a PNG beside it (same name, `.png`).
pub fn png_beside(svg: &Path) -> Result<(), Error> {
    let png = svg.with_extension("png");
    let fail =
        |e: String| Error::Figure { path: png.clone(), problem: format!("cannot render {}: {e}", svg.display()) };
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
pub fn line_chart(path: &Path, title: &str, y_label: &str, series: &[Series], log_y: bool) -> Result<(), Error> {
    line_chart_marked(path, title, y_label, series, log_y, &[])
}

/// A line chart over wall-clock seconds (the CPU share).
fn line_chart_seconds(path: &Path, title: &str, y_label: &str, series: &[Series]) -> Result<(), Error> {
    chart(path, title, "time since the start (s)", y_label, series, false, &[]).map_err(fig(path))
}

/// The scheduled events of an experiment (and their healings) as marks for
/// [`line_chart_marked`].
pub fn event_marks(cfg: &Config) -> Vec<(f64, String)> {
    let heals = cfg.events.iter().filter_map(|e| Some((e.until? as f64, format!("{} heals", e.label()))));
    cfg.events.iter().map(|e| (e.at as f64, e.label())).chain(heals).collect()
}

/// [`line_chart`] with labelled vertical marks (scheduled events) at the given iterations.
pub fn line_chart_marked(
    path: &Path,
    title: &str,
    y_label: &str,
    series: &[Series],
    log_y: bool,
    marks: &[(f64, String)],
) -> Result<(), Error> {
    chart(path, title, "iteration", y_label, series, log_y, marks).map_err(fig(path))
}

fn chart(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
    log_y: bool,
    marks: &[(f64, String)],
) -> Result<(), String> {
    chart_with_dots(path, title, x_label, y_label, series, &[], log_y, marks)
}

/// An axis label: a whole number without a decimal point (iterations, seconds).
fn tick(v: &f64) -> String {
    if v.fract() == 0.0 {
        format!("{v:.0}")
    } else {
        format!("{v}")
    }
}

/// The corner of the plot whose quarter-by-quarter box holds the fewest points, for the legend
/// (so that it covers as little of the curves as it can).
fn emptiest_corner(pts: &[(f64, f64)], x: (f64, f64), y: (f64, f64), log_y: bool) -> SeriesLabelPosition {
    let fy = |v: f64| if log_y { v.max(f64::MIN_POSITIVE).ln() } else { v };
    let (y0, y1) = (fy(y.0), fy(y.1));
    let inside = |p: &(f64, f64), right: bool, top: bool| {
        let u = (p.0 - x.0) / (x.1 - x.0).max(f64::EPSILON);
        let v = (fy(p.1) - y0) / (y1 - y0).max(f64::EPSILON);
        (if right { u > 0.7 } else { u < 0.3 }) && (if top { v > 0.7 } else { v < 0.3 })
    };
    let corners = [
        (SeriesLabelPosition::UpperRight, true, true),
        (SeriesLabelPosition::LowerRight, true, false),
        (SeriesLabelPosition::UpperLeft, false, true),
        (SeriesLabelPosition::LowerLeft, false, false),
    ];
    corners
        .into_iter()
        .min_by_key(|(_, right, top)| pts.iter().filter(|p| inside(p, *right, *top)).count())
        .map_or(SeriesLabelPosition::UpperRight, |c| c.0)
}

/// [`chart`] with some series drawn as dots (points that are events, not a curve).
#[allow(clippy::too_many_arguments)]
fn chart_with_dots(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
    dots: &[Series],
    log_y: bool,
    marks: &[(f64, String)],
) -> Result<(), String> {
    let shown = |p: &(f64, f64)| p.1.is_finite() && (!log_y || p.1 > 0.0);
    let pts: Vec<(f64, f64)> = series.iter().flat_map(|s| s.1.iter().copied()).filter(shown).collect();
    if pts.is_empty() {
        return Err(format!("{title}: nothing to draw"));
    }
    let x_max = pts.iter().map(|p| p.0).fold(1.0, f64::max);
    let (mut lo, mut hi) = pts.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| (a.min(p.1), b.max(p.1)));
    if hi <= lo {
        hi = lo + 1.0;
    }
    if log_y {
        // The first iterations' errors on a memory of one or two pairs are near zero (1e-12):
        // the axis starts at the 2nd percentile, not at them.
        let mut ys: Vec<f64> = pts.iter().map(|p| p.1).collect();
        ys.sort_by(f64::total_cmp);
        lo = ys[(ys.len() / 50).min(ys.len() - 1)].max(1e-12);
    }
    let (y0, y1) = if log_y { (lo * 0.8, hi * 1.25) } else { (lo - 0.05 * (hi - lo), hi + 0.05 * (hi - lo)) };
    let corner = emptiest_corner(&pts, (0.0, x_max), (y0, y1), log_y);
    let root = SVGBackend::new(path, (900, 480)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let mut builder = ChartBuilder::on(&root);
    let chart = builder.caption(title, ("sans-serif", 20)).margin(12).x_label_area_size(40).y_label_area_size(70);
    macro_rules! draw {
        ($c:expr) => {{
            let c = &mut $c;
            draw_marks(c, marks, (y0, y1), hi)?;
            for (name, s, color) in series {
                let data: Vec<(f64, f64)> = s.iter().copied().filter(shown).collect();
                let drawn = c.draw_series(LineSeries::new(data, color)).map_err(err)?;
                // A series without a name (a band's second edge) has no legend entry.
                if !name.is_empty() {
                    drawn.label(*name).legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color));
                }
            }
            for (name, s, color) in dots {
                let data: Vec<(f64, f64)> = s.iter().copied().filter(shown).collect();
                c.draw_series(data.into_iter().map(|p| Circle::new(p, 3, color.filled())))
                    .map_err(err)?
                    .label(*name)
                    .legend(move |(x, y)| Circle::new((x + 10, y), 3, color.filled()));
            }
            c.configure_series_labels()
                .position(corner)
                .border_style(BLACK)
                .background_style(WHITE)
                .draw()
                .map_err(err)?;
        }};
    }
    if log_y {
        let mut c = chart.build_cartesian_2d(0f64..x_max, (y0..y1).log_scale()).map_err(err)?;
        c.configure_mesh()
            .x_desc(x_label)
            .y_desc(y_label)
            .x_label_formatter(&tick)
            .y_label_formatter(&|v| format!("{v:.0e}"))
            .draw()
            .map_err(err)?;
        draw!(c);
    } else {
        let mut c = chart.build_cartesian_2d(0f64..x_max, y0..y1).map_err(err)?;
        c.configure_mesh().x_desc(x_label).y_desc(y_label).x_label_formatter(&tick).draw().map_err(err)?;
        draw!(c);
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

/// Figs. 9/10 (and the walk's paths): top view of the robot's paths in the iterations `its`,
/// each with its cone. The legend stands beside the plot, not on it, and a cone is labelled
/// only where something happened to it (reached, lost).
pub(crate) fn paths(
    path: &Path,
    title: &str,
    traj: &BTreeMap<u64, Vec<(f64, f64)>>,
    cones: &BTreeMap<u64, (f64, f64, ConeEvent)>,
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
    let root = SVGBackend::new(path, (860, 640)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let (plot, side) = root.split_horizontally(640);
    let mut c = ChartBuilder::on(&plot)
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
            c.draw_series(LineSeries::new(t.clone(), color.stroke_width(2))).map_err(err)?;
        }
        if let Some((x, y, ev)) = cones.get(k) {
            c.draw_series(std::iter::once(TriangleMarker::new((*x, *y), 8, color.filled()))).map_err(err)?;
            if *ev != ConeEvent::None {
                let label = Text::new(format!(" {k} {}", ev.name()), (*x, *y), ("sans-serif", 12));
                c.draw_series(std::iter::once(label)).map_err(err)?;
            }
        }
    }
    side.draw(&Text::new("iteration (cone ▲)", (8, 44), ("sans-serif", 14))).map_err(err)?;
    for (n, k) in its.iter().enumerate() {
        let color = palette[n % palette.len()];
        let y = 70 + 22 * n as i32;
        side.draw(&PathElement::new(vec![(8, y), (36, y)], color.stroke_width(3))).map_err(err)?;
        let ev = cones.get(k).map_or(String::new(), |c| {
            if c.2 == ConeEvent::None {
                String::new()
            } else {
                format!(", {}", c.2.name())
            }
        });
        side.draw(&Text::new(format!("{k}{ev}"), (44, y - 7), ("sans-serif", 13))).map_err(err)?;
    }
    root.present().map_err(err)
}

/// Replays the first, an early (the walk's Fig. 6 iteration) and the last episode and draws
/// `filmstrip_early`, `filmstrip_final` (static) and `animation_first`, `animation_last`;
/// returns the names of the filmstrips and of the animations.
fn film(dir: &Path, figs: &Path, walk: bool, n: u64) -> Result<(Vec<&'static str>, Vec<&'static str>), Error> {
    let write = |name: &str, svg: String| {
        let p = figs.join(format!("{name}.svg"));
        std::fs::write(&p, svg).map_err(|source| crate::files::RunFileError::Io { path: p, action: "write", source })
    };
    let record = crate::replay::Record::load(dir)?;
    let (first, last) = (record.replay(1)?, record.replay(n)?);
    write("animation_first", first.animation())?;
    write("animation_last", last.animation())?;
    let early = if walk { 6.min(n) } else { 1 };
    let early_film = if early == 1 { first } else { record.replay(early)? };
    write("filmstrip_early", early_film.filmstrip())?;
    write("filmstrip_final", last.filmstrip())?;
    Ok((vec!["filmstrip_early", "filmstrip_final"], vec!["animation_first", "animation_last"]))
}

/// Each iteration's path (x, y) from `trajectory.csv`.
fn trajectories(dir: &Path) -> Result<BTreeMap<u64, Vec<(f64, f64)>>, Error> {
    let mut traj: BTreeMap<u64, Vec<(f64, f64)>> = BTreeMap::new();
    for t in read_trajectory(&dir.join("trajectory.csv"))? {
        traj.entry(t.iteration).or_default().push((t.x as f64, t.y as f64));
    }
    Ok(traj)
}

/// Each iteration's cone and what happened to it.
fn cones_of(rows: &[crate::files::IterationRow]) -> BTreeMap<u64, (f64, f64, ConeEvent)> {
    rows.iter().map(|r| (r.iteration, (r.cone_x as f64, r.cone_y as f64, r.cone_event))).collect()
}

fn at(v: &[f64], k: usize) -> Option<f64> {
    v.get(k.checked_sub(1)?).copied().filter(|x| x.is_finite())
}

/// Draws the figures and writes `report.md`; returns the headline numbers (also in
/// `report.json`).
pub fn report(dir: &Path) -> Result<Headline, Error> {
    let (task, rows) = read_iterations(&dir.join("iterations.csv"))?;
    if rows.is_empty() {
        return Err(Error::Usage(format!("{} has no iterations", dir.join("iterations.csv").display())));
    }
    let summary: Option<Summary> = read_json(&dir.join("summary.json")).ok();
    let figs = dir.join("figures");
    std::fs::create_dir_all(&figs).map_err(|e| Error::Figure { path: figs.clone(), problem: e.to_string() })?;
    let iters: Vec<f64> = rows.iter().map(|r| r.iteration as f64).collect();
    let eff: Vec<f64> = rows.iter().map(|r| r.efficiency as f64).collect();
    let mse: Vec<f64> = rows.iter().map(|r| r.world_model_mse as f64).collect();
    let walk = task.walks();
    let xy = |v: &[f64]| iters.iter().copied().zip(v.iter().copied()).collect::<Vec<_>>();
    let sliding = sliding_median(&eff, 20);
    let mut md = String::new();
    let mut figures = Vec::new();
    let n = rows.len();
    let settled = settled_at(&eff, 0.9, 20);
    // The run's own experiment: its mode and scheduled events.
    let cfg = mdb_node::files::load_config(&dir.join("config.toml")).ok();
    let mode = cfg.as_ref().map_or(Mode::Mdb, |c| c.mode);
    let events = cfg.as_ref().map(|c| c.events.clone()).unwrap_or_default();
    let marks = cfg.as_ref().map(event_marks).unwrap_or_default();
    let surprise: Vec<f64> = rows.iter().map(|r| r.surprise()).collect();
    let life = Life { efficiency: &eff, surprise: &surprise };
    let adaptations: Vec<_> = events
        .iter()
        .filter(|e| e.kind.changes_world())
        .filter_map(|e| adaptation(life, e.at, e.until, &e.label(), None))
        .collect();
    let has_models = mse.iter().any(|m| m.is_finite());
    let mut headline = Headline {
        iterations: n as u64,
        mode: mode.name().into(),
        efficiency_settled_at: settled,
        first_reached_0_9: first_reaching(&eff, 0.9),
        world_model_mse_at: [50, 100, 180, 300].iter().map(|&k| (k.to_string(), at(&mse, k))).collect(),
        adaptation: adaptations.clone(),
        ..Headline::default()
    };
    let mut eff_series: Vec<Series> =
        vec![("per iteration", xy(&eff), RGBColor(150, 150, 220)), ("median of 20", xy(&sliding), RED)];
    if mode != Mode::Mdb {
        eff_series.push(("best so far", xy(&best_so_far(&eff)), BLACK));
    }
    if walk || !events.is_empty() {
        let mut fig5_marks = marks.clone();
        if let Some(k) = settled {
            fig5_marks.push((k as f64, format!("settled at {k}")));
        }
        // The warm-up's explorations (every k-th iteration up to its end; a life of several
        // starts counts them in each start, which these records do not say).
        let warm: Vec<(f64, f64)> = match cfg.as_ref().map(|c| (&c.strategy, c.restarts.on(), c.mode)) {
            Some((st, false, Mode::Mdb)) if st.explore_every > 0 => iters
                .iter()
                .zip(&eff)
                .filter(|(k, _)| (**k as u64).is_multiple_of(st.explore_every) && **k as u64 <= st.explore_until)
                .map(|(k, e)| (*k, *e))
                .collect(),
            _ => Vec::new(),
        };
        let dots: Vec<Series> =
            if warm.is_empty() { Vec::new() } else { vec![("warm-up exploration", warm, RGBColor(230, 140, 0))] };
        let path = figs.join("fig5_efficiency.svg");
        chart_with_dots(
            &path,
            &format!("Fig. 5 — efficiency of the applied strategies ({})", mode.name()),
            "iteration",
            "efficiency",
            &eff_series,
            &dots,
            false,
            &fig5_marks,
        )
        .map_err(fig(&path))?;
        figures.push("fig5_efficiency");
    }
    if has_models {
        let (name, title, unit) = if walk {
            ("fig4_world_model_mse", "Fig. 4 — world-model MSE on the short-term memory", "MSE (m²)")
        } else {
            ("fig8_world_model_mse", "Fig. 8 — world-model MSE (distance and angle)", "MSE")
        };
        let series = [("world model", xy(&mse), BLUE)];
        line_chart_marked(&figs.join(format!("{name}.svg")), title, unit, &series, true, &marks)?;
        figures.push(name);
    }
    if walk {
        let phase =
            |row: usize| -> [f64; 6] { std::array::from_fn(|l| rows[row].genes.get(l).map_or(0.0, |&g| g as f64)) };
        let early = 6.min(n);
        let path = figs.join("fig6_phases_early.svg");
        phase_diagram(&path, &format!("Fig. 6 — phases at iteration {early}"), &phase(early - 1))
            .map_err(fig(&path))?;
        let final_phases = phase(n - 1);
        let path = figs.join("fig7_phases_final.svg");
        phase_diagram(&path, &format!("Fig. 7 — phases at iteration {n}"), &final_phases).map_err(fig(&path))?;
        headline.final_gait_class = Some(classify(&final_phases.map(|p| p as f32), 0.5));
        headline.final_phases = Some(final_phases);
        figures.extend(["fig6_phases_early", "fig7_phases_final"]);
        // The walk's paths, as Figs. 9/10 show the turn's: the first three, then three spread
        // over the life (the last ones of a settled life walk one path, and would hide each other).
        let (traj, cones) = (trajectories(dir)?, cones_of(&rows));
        let last = n as u64;
        let mut its: Vec<u64> = (1..=3.min(last)).collect();
        its.extend([last / 3, 2 * last / 3, last].into_iter().filter(|k| *k > 3));
        its.dedup();
        let path = figs.join("walk_paths.svg");
        let named: Vec<String> = its.iter().map(u64::to_string).collect();
        let title = format!("Paths toward the cone: iterations {}", named.join(", "));
        paths(&path, &title, &traj, &cones, &its).map_err(fig(&path))?;
        figures.push("walk_paths");
    } else {
        let (traj, cones) = (trajectories(dir)?, cones_of(&rows));
        let early: Vec<u64> = (53..=64).filter(|k| (*k as usize) <= n).collect();
        let early = if early.is_empty() { (1..=5.min(n as u64)).collect() } else { early };
        let late: Vec<u64> = ((n as u64).saturating_sub(11).max(1)..=n as u64).collect();
        for (name, title, its) in [("fig9_paths_early", "Fig. 9", &early), ("fig10_paths_late", "Fig. 10", &late)] {
            let path = figs.join(format!("{name}.svg"));
            let title = format!("{title} — paths, iterations {}-{}", its[0], its[its.len() - 1]);
            paths(&path, &title, &traj, &cones, its).map_err(fig(&path))?;
        }
        let ev: Vec<ConeEvent> = rows.iter().map(|r| r.cone_event).collect();
        let count = |w: &[ConeEvent], e: ConeEvent| w.iter().filter(|x| **x == e).count() as u64;
        let per100 = (0..n)
            .step_by(100)
            .map(|start| {
                let w = &ev[start..(start + 100).min(n)];
                ConeWindow {
                    from: start as u64 + 1,
                    to: (start + 100).min(n) as u64,
                    reached: count(w, ConeEvent::Reached),
                    lost: count(w, ConeEvent::Lost),
                }
            })
            .collect();
        let after = if n > 400 { &ev[400..] } else { &ev[n / 2..] };
        let (r, l) = (count(after, ConeEvent::Reached), count(after, ConeEvent::Lost));
        headline.cones_per_100_iterations = Some(per100);
        headline.late_cones_reached_share = (r + l > 0).then(|| r as f64 / (r + l) as f64);
        figures.extend(["fig9_paths_early", "fig10_paths_late"]);
    }
    // The concurrent cycle: how much each evolver thought during each episode.
    let thinking: Vec<_> = rows.iter().filter_map(|r| r.concurrent.map(|c| (r.iteration as f64, c))).collect();
    if !thinking.is_empty() {
        let per = |f: fn(&crate::files::ConcurrentColumns) -> u64| -> Vec<(f64, f64)> {
            thinking.iter().map(|(k, c)| (*k, f(c) as f64)).collect()
        };
        let series = [
            ("world model", per(|c| c.world_generations), BLUE),
            ("internal model", per(|c| c.internal_generations), GREEN),
            ("strategy", per(|c| c.strategy_generations), RED),
        ];
        line_chart(
            &figs.join("generations_per_episode.svg"),
            "Concurrent cycle — generations each evolver ran during each episode",
            "generations",
            &series,
            false,
        )?;
        figures.push("generations_per_episode");
    }
    let cores = crate::children::available_cpus();
    // CPU share per process over the run.
    if let Ok(p) = read_processes(&dir.join("processes.csv")) {
        let mut by: BTreeMap<String, Vec<(f64, f64)>> = BTreeMap::new();
        for r in &p {
            by.entry(r.role.clone()).or_default().push((r.time_s, r.cpu_percent / cores as f64));
        }
        let colors = [BLUE, RED, GREEN, MAGENTA];
        let series: Vec<Series> =
            by.iter().enumerate().map(|(i, (r, v))| (r.as_str(), v.clone(), colors[i % 4])).collect();
        if !series.is_empty()
            && line_chart_seconds(
                &figs.join("cpu_share.svg"),
                &format!("CPU share of the {cores} cores per process"),
                &format!("% of {cores} cores"),
                &series,
            )
            .is_ok()
        {
            figures.push("cpu_share");
        }
    }
    let _ = writeln!(md, "# Run report: {}\n", dir.display());
    let (seed, wall, transport) = summary.as_ref().map_or(("?".into(), "?".into(), "?".into()), |s| {
        (s.seed.to_string(), s.wall_seconds.to_string(), s.transport.clone())
    });
    let _ = writeln!(
        md,
        "task **{}**, mode **{}**, seed {seed}, {n} iterations, {wall} s wall, transport {transport}\n",
        task.name(),
        mode.name(),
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
        headline.first_reached_0_9.map_or("never".into(), |s| s.to_string())
    );
    let episodes = |v: Option<u64>| v.map_or("never".into(), |r| format!("{r} episodes"));
    for a in &adaptations {
        let _ = writeln!(
            md,
            "| event at {}: {} | efficiency before {:.3}, dip {:.3}; surprise noticed after {} ({} false alarms in the {ALARM_WINDOW} before); back to {:.3} (80 % of before; the sweep also uses the changed robot's best) after {} |",
            a.at,
            a.event,
            a.before,
            a.dip,
            episodes(a.noticed_after),
            a.false_alarms,
            a.target,
            episodes(a.recovered_after)
        );
        if let Some(h) = &a.healing {
            let _ = writeln!(
                md,
                "| healed at {}: {} | efficiency before {:.3}; surprise noticed after {}; back to {HEALED} after {} |",
                h.at,
                a.event,
                h.before,
                episodes(h.noticed_after),
                episodes(h.healed_after)
            );
        }
    }
    let mut mse_at: Vec<(&String, &Option<f64>)> = headline.world_model_mse_at.iter().collect();
    mse_at.sort_by_key(|(k, _)| k.parse::<u64>().unwrap_or(u64::MAX));
    for (k, v) in mse_at {
        if let Some(v) = v {
            let _ = writeln!(md, "| world-model MSE at iteration {k} | {v:.3e} |");
        }
    }
    if let Some(c) = &headline.final_gait_class {
        let _ = writeln!(md, "| final gait class | {c} |");
    }
    // The roles' choice, made again from the record: the same pure function of the pairs.
    let replayed = cfg.as_ref().and_then(|c| {
        let Ok(ltm) = LongTermMemory::of_experiment(c, |_| Ok::<_, Infallible>(()));
        ltm.map(|l| (c.restarts, l))
    });
    if let Some((r, mut ltm)) = replayed {
        for row in &rows {
            ltm.observe(row.iteration, row.internal_state);
            let _ = ltm.enter(row.iteration + 1, &());
        }
        let bests: Vec<String> = ltm.bests().iter().map(|b| format!("{b:.3}")).collect();
        let back = ltm.returned().map_or("(not reached)".into(), |b| format!("start {b}"));
        let abandoned = match ltm.abandoned() {
            [] => String::new(),
            a => format!(
                "; abandoned (no better than {} by their iteration {}): {}",
                r.poor.map_or("-".into(), |p| format!("{p}")),
                r.check,
                a.iter().map(|i| format!("start {i}")).collect::<Vec<_>>().join(", ")
            ),
        };
        let _ = writeln!(
            md,
            "| best real internal state of each start ({} of {} iterations in full){abandoned}; the last phase went on from | {}; {back} |",
            r.starts,
            r.length,
            bests.join(", ")
        );
    }
    let med = |f: fn(&crate::files::ConcurrentColumns) -> u64| {
        let v: Vec<f64> = rows.iter().filter_map(|r| r.concurrent.as_ref().map(|c| f(c) as f64)).collect();
        (!v.is_empty()).then(|| mdb_experiment::stats::median(&v))
    };
    if let (Some(w), Some(s)) = (med(|c| c.world_generations), med(|c| c.strategy_generations)) {
        let _ = writeln!(
            md,
            "| generations per episode, median: world model / strategy (concurrent cycle) | {w:.0} / {s:.0} |"
        );
    }
    for w in headline.cones_per_100_iterations.iter().flatten() {
        let _ = writeln!(md, "| cones reached / lost, iterations {}-{} | {} / {} |", w.from, w.to, w.reached, w.lost);
    }
    if let Some(s) = headline.late_cones_reached_share {
        let _ = writeln!(md, "| share of cones reached (not lost) late in the life | {:.0} % |", s * 100.0);
    }
    if let Some(s) = summary.as_ref().filter(|s| !s.processes.is_empty()) {
        let wall = s.wall_seconds.max(1e-9);
        let _ = writeln!(md, "\n| process | CPU seconds | share of the {cores} cores | peak MB |\n|---|---|---|---|");
        for (role, v) in &s.processes {
            let peak = v.peak_rss_mb.map_or("-".to_string(), |m| format!("{m:.1}"));
            let _ = writeln!(
                md,
                "| {role} | {:.2} | {:.1} % | {peak} |",
                v.cpu_seconds,
                100.0 * v.cpu_seconds / (cores as f64 * wall)
            );
        }
    }
    let _ = writeln!(md);
    // The robot itself (the paper's Figs. 2 and 7): filmstrips beside the phase diagrams, and
    // the first and last episodes animated, each replayed exactly from the record.
    let films = film(dir, &figs, walk, n as u64);
    if let Err(e) = &films {
        let _ = writeln!(md, "The robot is not filmed: {e}\n");
    }
    let (strips, animations) = films.unwrap_or_default();
    let at = figures.iter().position(|f| *f == "fig7_phases_final").map_or(figures.len(), |i| i + 1);
    figures.splice(at..at, strips);
    for f in &figures {
        png_beside(&figs.join(format!("{f}.svg")))?;
        let _ = writeln!(md, "![{f}](figures/{f}.svg)\n([PNG](figures/{f}.png))\n");
    }
    for f in &animations {
        let _ = writeln!(md, "![{f}](figures/{f}.svg) (animated SVG: open it in a browser)\n");
    }
    let p = dir.join("report.md");
    std::fs::write(&p, md).map_err(|source| crate::files::RunFileError::Io { path: p, action: "write", source })?;
    crate::files::write_json(&dir.join("report.json"), &headline)?;
    Ok(headline)
}
