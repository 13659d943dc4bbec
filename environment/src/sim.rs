//! One episode of physics: build the robot at a pose, drive its motors with a gait for a fixed
//! time, record the trajectory.

use crate::gait::Gait;
use crate::robot::{ground_world, Frame, Hexapod, Pose2, RobotSpec};
use mdb_experiment::config::PhysicsConfig;

/// Samples per simulated second kept in a trajectory.
pub const TRAJECTORY_HZ: f32 = 10.0;

/// Physics that left the plausible during an episode: rapier quarantined a body (its state
/// went non-finite), or the body's state is not finite, fell through the ground, or flew off.
/// Such an episode is an error, never a result: no pair is made of it.
#[derive(Debug, Clone, PartialEq)]
pub struct Diverged {
    /// Simulated seconds into the episode.
    pub at_seconds: f32,
    pub what: String,
}

impl std::fmt::Display for Diverged {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "the physics diverged {:.2} s into the episode: {} (a step too coarse for this robot? physics.steps_per_second)",
            self.at_seconds, self.what
        )
    }
}

impl std::error::Error for Diverged {}

/// The body is where a walking robot can be: finite, above the ground, below 2 m.
fn check(world: &rapier3d::prelude::PhysicsWorld, robot: &Hexapod, t: f32) -> Result<(), Diverged> {
    let fail = |what: String| Err(Diverged { at_seconds: t, what });
    if !world.quarantine().is_empty() {
        return fail(format!("rapier quarantined {} non-finite bodies", world.quarantine().bodies().len()));
    }
    let p = robot.pose(world);
    let h = robot.height(world);
    if !(p.x.is_finite() && p.y.is_finite() && p.heading.is_finite() && h.is_finite()) {
        return fail(format!("the body's pose is not finite ({}, {}, {h}, heading {})", p.x, p.y, p.heading));
    }
    if !(-0.05..2.0).contains(&h) {
        return fail(format!("the body's centre is {h:.3} m above the ground"));
    }
    Ok(())
}

#[derive(Debug, Clone, PartialEq)]
pub struct Episode {
    /// (t, x, y, heading) at [`TRAJECTORY_HZ`], first sample at t = 0, last at the end.
    pub trajectory: Vec<[f32; 4]>,
    pub end: Pose2,
    pub max_tilt_deg: f32,
    pub min_height: f32,
    /// Simulated seconds actually run (less than asked if `stop` ended it early).
    pub seconds: f32,
}

impl Episode {
    pub fn path(&self) -> Vec<[f32; 2]> {
        self.trajectory.iter().map(|s| [s[1], s[2]]).collect()
    }
}

/// Runs `gait` from `start` for `seconds`, or until `stop(pose)` says so (checked at every
/// trajectory sample); an error if the physics diverges (checked every step).
pub fn run_episode(
    spec: &RobotSpec,
    physics: &PhysicsConfig,
    start: Pose2,
    gait: &Gait,
    seconds: f32,
    stop: impl FnMut(Pose2) -> bool,
) -> Result<Episode, Diverged> {
    run(spec, physics, start, gait, seconds, stop, None)
}

/// [`run_episode`], and a [`Frame`] of the robot at every trajectory sample (10 per simulated
/// second). Recording reads the world and changes nothing: the episode is the same.
pub fn film_episode(
    spec: &RobotSpec,
    physics: &PhysicsConfig,
    start: Pose2,
    gait: &Gait,
    seconds: f32,
    stop: impl FnMut(Pose2) -> bool,
) -> Result<(Episode, Vec<Frame>), Diverged> {
    let mut frames = Vec::new();
    let ep = run(spec, physics, start, gait, seconds, stop, Some(&mut frames))?;
    Ok((ep, frames))
}

fn run(
    spec: &RobotSpec,
    physics: &PhysicsConfig,
    start: Pose2,
    gait: &Gait,
    seconds: f32,
    mut stop: impl FnMut(Pose2) -> bool,
    mut film: Option<&mut Vec<Frame>>,
) -> Result<Episode, Diverged> {
    let dt = 1.0 / physics.steps_per_second as f32;
    let mut world = ground_world(dt, physics.solver_iterations as usize, spec.friction);
    let robot = Hexapod::build(&mut world, spec, start);
    let steps = (seconds / dt).round() as usize;
    let every = ((1.0 / TRAJECTORY_HZ) / dt).round().max(1.0) as usize;
    let sample = |world: &rapier3d::prelude::PhysicsWorld, t: f32| {
        let p = robot.pose(world);
        [t, p.x, p.y, p.heading]
    };
    let mut trajectory = vec![sample(&world, 0.0)];
    if let Some(f) = film.as_deref_mut() {
        f.push(robot.frame(&world, 0.0));
    }
    let (mut max_tilt, mut min_height) = (0.0f32, f32::INFINITY);
    let mut heading_turns = 0.0f32;
    let mut last_heading = start.heading;
    let mut ran = steps;
    for k in 1..=steps {
        let t = k as f32 * dt;
        robot.set_targets(&mut world, &gait.targets(t));
        world.step();
        check(&world, &robot, t)?;
        max_tilt = max_tilt.max(robot.tilt_deg(&world));
        min_height = min_height.min(robot.height(&world));
        if k % every == 0 || k == steps {
            let mut s = sample(&world, t);
            // Unwrap the heading so a trajectory can turn more than half a circle.
            let raw = s[3];
            let d = crate::gait::wrap_pi(raw - last_heading);
            heading_turns += d;
            last_heading = raw;
            s[3] = start.heading + heading_turns;
            let pose = Pose2 { x: s[1], y: s[2], heading: s[3] };
            trajectory.push(s);
            if let Some(f) = film.as_deref_mut() {
                f.push(robot.frame(&world, t));
            }
            if stop(pose) {
                ran = k;
                break;
            }
        }
    }
    let last = *trajectory.last().unwrap_or(&[0.0, start.x, start.y, start.heading]);
    Ok(Episode {
        end: Pose2 { x: last[1], y: last[2], heading: last[3] },
        trajectory,
        max_tilt_deg: max_tilt,
        min_height,
        seconds: ran as f32 * dt,
    })
}
