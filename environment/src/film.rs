//! Pictures of the robot from its [`Frame`]s (the paper's Figs. 2 and 7 show the simulated
//! robot): a filmstrip of chosen moments, side and top views, and an animated SVG of a whole
//! episode that any browser plays. Plain SVG text, nothing to install.
//!
//! Left legs are blue, right legs red; a foot on the ground is a filled dot, a foot in the air
//! a ring. The filmstrip's views follow the body (positions relative to its centre); the
//! animation's top view is the world, with the path so far and the cone.

use crate::robot::Frame;
use std::fmt::Write as _;

/// Pixels per metre of the views.
const SCALE: f32 = 420.0;
const LEFT: &str = "#1f4fc8";
const RIGHT: &str = "#c8281e";
const BODY: &str = "#555555";

/// The body's side face (y < 0) and top face, as corner indices of [`Frame::body`].
const SIDE_FACE: [usize; 4] = [0, 1, 5, 4];
const TOP_FACE: [usize; 4] = [4, 5, 7, 6];

/// A view: which world axes go right and up, and the point at the panel's centre.
#[derive(Clone, Copy)]
struct View {
    /// World axis shown left to right, and bottom to top (0 x, 1 y, 2 z).
    h: usize,
    v: usize,
    centre: [f32; 2],
    /// Panel origin in the picture (px) and its size.
    at: [f32; 2],
    size: [f32; 2],
}

impl View {
    fn px(&self, p: &[f32; 3]) -> (f32, f32) {
        (
            self.at[0] + self.size[0] / 2.0 + SCALE * (p[self.h] - self.centre[0]),
            self.at[1] + self.size[1] / 2.0 - SCALE * (p[self.v] - self.centre[1]),
        )
    }
    fn points(&self, ps: impl Iterator<Item = [f32; 3]>) -> String {
        ps.map(|p| {
            let (x, y) = self.px(&p);
            format!("{x:.1},{y:.1}")
        })
        .collect::<Vec<_>>()
        .join(" ")
    }
}

fn centre(f: &Frame) -> [f32; 3] {
    let mut c = [0.0; 3];
    for p in &f.body {
        (0..3).for_each(|i| c[i] += p[i] / 8.0);
    }
    c
}

fn leg_colour(leg: usize) -> &'static str {
    if leg < 3 {
        LEFT
    } else {
        RIGHT
    }
}

/// The robot of frame `f` in view `v`: body face, legs, feet.
fn robot(out: &mut String, f: &Frame, v: &View, face: &[usize; 4]) {
    let _ = write!(
        out,
        r#"<polygon points="{}" fill="{BODY}" fill-opacity="0.25" stroke="{BODY}" stroke-width="1.5"/>"#,
        v.points(face.iter().map(|&i| f.body[i]))
    );
    for (i, leg) in f.legs.iter().enumerate() {
        let c = leg_colour(i);
        let _ = write!(
            out,
            r#"<polyline points="{}" fill="none" stroke="{c}" stroke-width="2.5"/>"#,
            v.points(leg.iter().copied())
        );
        let (x, y) = v.px(&leg[2]);
        let fill = if f.on_ground[i] { c } else { "white" };
        let _ = write!(out, r#"<circle cx="{x:.1}" cy="{y:.1}" r="4" fill="{fill}" stroke="{c}" stroke-width="1.5"/>"#);
    }
}

fn text(out: &mut String, x: f32, y: f32, size: u32, s: &str) {
    let _ = write!(out, r#"<text x="{x:.1}" y="{y:.1}" font-family="sans-serif" font-size="{size}">{s}</text>"#);
}

/// The frames `frames[i]` for each `i` in `pick`, left to right, each from the side (the ground
/// a line) and from above, following the body; `title` above.
pub fn filmstrip(title: &str, frames: &[Frame], pick: &[usize]) -> String {
    let (w, side_h, top_h) = (300.0, 150.0, 260.0);
    let width = 20.0 + w * pick.len() as f32;
    let height = 60.0 + side_h + top_h + 30.0;
    let mut out = format!(
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{width:.0}" height="{height:.0}" viewBox="0 0 {width:.0} {height:.0}"><rect width="100%" height="100%" fill="white"/>"#
    );
    text(&mut out, 10.0, 24.0, 16, title);
    for (col, &i) in pick.iter().enumerate() {
        let Some(f) = frames.get(i) else { continue };
        let c = centre(f);
        let x0 = 10.0 + w * col as f32;
        let side = View { h: 0, v: 2, centre: [c[0], 0.08], at: [x0, 50.0], size: [w, side_h] };
        let top = View { h: 0, v: 1, centre: [c[0], c[1]], at: [x0, 50.0 + side_h], size: [w, top_h] };
        let (gx0, gy) = side.px(&[c[0] - 0.35, 0.0, 0.0]);
        let (gx1, _) = side.px(&[c[0] + 0.35, 0.0, 0.0]);
        let _ = write!(
            out,
            r##"<line x1="{gx0:.1}" y1="{gy:.1}" x2="{gx1:.1}" y2="{gy:.1}" stroke="#888" stroke-width="1"/>"##
        );
        robot(&mut out, f, &side, &SIDE_FACE);
        robot(&mut out, f, &top, &TOP_FACE);
        let down = f.on_ground.iter().filter(|g| **g).count();
        text(&mut out, x0 + 8.0, 50.0 + side_h + top_h + 18.0, 13, &format!("t = {:.1} s, {down} feet down", f.t));
    }
    text(&mut out, 10.0, 44.0, 12, "side (top row) and top (bottom row) views, following the body; ● foot on the ground, ○ in the air; blue left, red right");
    out.push_str("</svg>\n");
    out
}

/// `n` frames spread over one gait cycle of `frequency` Hz (as evenly as whole frames allow),
/// starting at the first frame at or after `from` s.
pub fn one_cycle(frames: &[Frame], frequency: f32, from: f32, n: usize) -> Vec<usize> {
    let first = frames.iter().position(|f| f.t >= from - 1e-4).unwrap_or(0);
    let dt = frames.get(1).map_or(0.1, |f| f.t - frames[0].t).max(1e-3);
    let per_cycle = ((1.0 / frequency) / dt).round().max(1.0) as usize;
    let step = (per_cycle / n.max(1)).max(1);
    (0..n).map(|j| first + j * step).filter(|&i| i < frames.len()).collect()
}

/// An animated SVG of a whole episode, played in real time and looped: above, the world from
/// above with the path so far and the cone; below, the robot from the side, following it.
pub fn animation(title: &str, frames: &[Frame], cone: [f32; 2]) -> String {
    let Some(last) = frames.last() else {
        return String::from(r#"<svg xmlns="http://www.w3.org/2000/svg" width="10" height="10"/>"#);
    };
    let seconds = last.t.max(0.1);
    // The world view holds the start, every frame's body and the cone.
    let (mut lo, mut hi) = ([cone[0], cone[1]], [cone[0], cone[1]]);
    for f in frames {
        for leg in &f.legs {
            for p in leg {
                (0..2).for_each(|i| {
                    lo[i] = lo[i].min(p[i]);
                    hi[i] = hi[i].max(p[i]);
                });
            }
        }
    }
    let span = (hi[0] - lo[0]).max(hi[1] - lo[1]) + 0.2;
    let scale = (560.0 / span).min(SCALE);
    let (w, top_h, side_h) = (600.0, 600.0, 170.0);
    let mut out = format!(
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w:.0}" height="{:.0}" viewBox="0 0 {w:.0} {:.0}"><rect width="100%" height="100%" fill="white"/>"#,
        60.0 + top_h + side_h,
        60.0 + top_h + side_h
    );
    text(&mut out, 10.0, 24.0, 16, title);
    text(&mut out, 10.0, 44.0, 12, &format!("{seconds:.1} s, played in real time, looped; above: the world from above (the cone ▲); below: from the side, following the body"));
    let world_px = |p: &[f32; 3]| -> (f32, f32) {
        (w / 2.0 + scale * (p[0] - (lo[0] + hi[0]) / 2.0), 60.0 + top_h / 2.0 - scale * (p[1] - (lo[1] + hi[1]) / 2.0))
    };
    let (cx, cy) = world_px(&[cone[0], cone[1], 0.0]);
    let _ = write!(
        out,
        r##"<polygon points="{:.1},{:.1} {:.1},{:.1} {:.1},{:.1}" fill="#e08a00"/>"##,
        cx,
        cy - 9.0,
        cx - 8.0,
        cy + 6.0,
        cx + 8.0,
        cy + 6.0
    );
    let anim = |attr: &str, values: Vec<String>| -> String {
        format!(
            r#"<animate attributeName="{attr}" dur="{seconds:.2}s" repeatCount="indefinite" calcMode="discrete" values="{}"/>"#,
            values.join(";")
        )
    };
    // The path so far.
    let trail: Vec<String> = (0..frames.len())
        .map(|k| {
            frames[..=k]
                .iter()
                .map(|f| {
                    let (x, y) = world_px(&centre(f));
                    format!("{x:.1},{y:.1}")
                })
                .collect::<Vec<_>>()
                .join(" ")
        })
        .collect();
    let _ = write!(
        out,
        r##"<polyline points="{}" fill="none" stroke="#999" stroke-width="1.5">{}</polyline>"##,
        trail[0],
        anim("points", trail.clone())
    );
    let poly = |pts: &mut dyn Iterator<Item = (f32, f32)>| -> String {
        pts.map(|(x, y)| format!("{x:.1},{y:.1}")).collect::<Vec<_>>().join(" ")
    };
    // The body's top face and each leg, in the world view and in the side view.
    let side_of =
        |f: &Frame| View { h: 0, v: 2, centre: [centre(f)[0], 0.08], at: [0.0, 60.0 + top_h], size: [w, side_h] };
    let body_top: Vec<String> =
        frames.iter().map(|f| poly(&mut TOP_FACE.iter().map(|&i| world_px(&f.body[i])))).collect();
    let body_side: Vec<String> =
        frames.iter().map(|f| side_of(f).points(SIDE_FACE.iter().map(|&i| f.body[i]))).collect();
    for values in [body_top, body_side] {
        let _ = write!(
            out,
            r#"<polygon points="{}" fill="{BODY}" fill-opacity="0.25" stroke="{BODY}" stroke-width="1.5">{}</polygon>"#,
            values[0],
            anim("points", values.clone())
        );
    }
    let gy = 60.0 + top_h + side_h / 2.0 + SCALE * 0.08;
    let _ = write!(out, r##"<line x1="0" y1="{gy:.1}" x2="{w:.0}" y2="{gy:.1}" stroke="#888" stroke-width="1"/>"##);
    for leg in 0..6 {
        let c = leg_colour(leg);
        let top: Vec<String> = frames.iter().map(|f| poly(&mut f.legs[leg].iter().map(world_px))).collect();
        let side: Vec<String> = frames.iter().map(|f| side_of(f).points(f.legs[leg].iter().copied())).collect();
        for values in [top, side] {
            let _ = write!(
                out,
                r#"<polyline points="{}" fill="none" stroke="{c}" stroke-width="2">{}</polyline>"#,
                values[0],
                anim("points", values.clone())
            );
        }
        let fill: Vec<String> =
            frames.iter().map(|f| if f.on_ground[leg] { c.to_string() } else { "white".into() }).collect();
        let (fx, fy): (Vec<String>, Vec<String>) = frames
            .iter()
            .map(|f| {
                let (x, y) = side_of(f).px(&f.legs[leg][2]);
                (format!("{x:.1}"), format!("{y:.1}"))
            })
            .unzip();
        let _ = write!(
            out,
            r#"<circle cx="{}" cy="{}" r="4" fill="{}" stroke="{c}" stroke-width="1.5">{}{}{}</circle>"#,
            fx[0],
            fy[0],
            fill[0],
            anim("cx", fx.clone()),
            anim("cy", fy.clone()),
            anim("fill", fill.clone())
        );
    }
    out.push_str("</svg>\n");
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gait::{Gait, NAMED_GAITS};
    use crate::robot::{Pose2, RobotSpec};
    use crate::sim::{film_episode, run_episode};
    use mdb_experiment::Config;
    use mdb_wire::Task;

    fn tripod_film() -> (crate::sim::Episode, Vec<Frame>) {
        let cfg = Config::paper(Task::Walk);
        let gait = Gait::new(&cfg.gait, NAMED_GAITS[0].phases);
        film_episode(&RobotSpec::of(&cfg.physics), &cfg.physics, Pose2::default(), &gait, 4.0, |_| false).unwrap()
    }

    /// Filming changes nothing, and the frames are the robot: standing, all six feet are
    /// down; walking a tripod, three at a time are mostly in the air, left and right
    /// alternating.
    #[test]
    fn frames_show_the_tripod_stepping_and_filming_changes_nothing() {
        let cfg = Config::paper(Task::Walk);
        let gait = Gait::new(&cfg.gait, NAMED_GAITS[0].phases);
        let plain =
            run_episode(&RobotSpec::of(&cfg.physics), &cfg.physics, Pose2::default(), &gait, 4.0, |_| false).unwrap();
        let (filmed, frames) = tripod_film();
        assert_eq!(plain, filmed);
        assert_eq!(frames.len(), filmed.trajectory.len());
        assert_eq!(frames[0].on_ground, [true; 6], "standing at t = 0");
        let tripod_a = [0, 4, 2]; // L1 R2 L3
        let lifted: Vec<usize> = frames[10..].iter().map(|f| f.on_ground.iter().filter(|g| !**g).count()).collect();
        assert!(lifted.contains(&3), "three feet up at some time: {lifted:?}");
        let a_up = frames[10..].iter().filter(|f| tripod_a.iter().all(|&l| !f.on_ground[l])).count();
        let b_up = frames[10..].iter().filter(|f| [3, 1, 5].iter().all(|&l| !f.on_ground[l])).count();
        assert!(a_up > 0 && b_up > 0, "each tripod swings in turn: {a_up} / {b_up}");
        for f in &frames {
            for leg in &f.legs {
                let reach = ((leg[2][0] - leg[0][0]).powi(2) + (leg[2][1] - leg[0][1]).powi(2)).sqrt();
                assert!(reach < 0.25, "a foot stays within a leg's length of its hip");
            }
        }
    }

    #[test]
    fn the_pictures_hold_every_frame_and_mark_the_feet() {
        let (_, frames) = tripod_film();
        let pick = one_cycle(&frames, 0.5, 1.0, 6);
        assert_eq!(pick, [10, 13, 16, 19, 22, 25], "20 frames a cycle at 0.5 Hz, every third");
        assert!((frames[pick[0]].t - 1.0).abs() < 1e-3 && pick.windows(2).all(|w| w[1] > w[0]));
        let strip = filmstrip("tripod", &frames, &pick);
        assert_eq!(strip.matches("<circle").count(), 6 * 6 * 2, "six feet, two views, six moments");
        let animated = animation("tripod", &frames, [1.0, 0.0]);
        assert_eq!(animated.matches("<animate ").count(), 1 + 2 + 6 * 2 + 6 * 3, "trail, body ×2, legs ×2, feet ×3");
        let values = animated.split("values=\"").nth(1).unwrap_or_default();
        assert_eq!(values.split('"').next().unwrap_or_default().split(';').count(), frames.len());
    }
}
