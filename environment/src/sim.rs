//! One episode of physics: build the robot at a pose, drive its motors with a gait for a fixed
//! time, record the trajectory.

use crate::gait::Gait;
use crate::robot::{ground_world, Hexapod, Pose2, RobotSpec};
use mdb_experiment::config::PhysicsConfig;

/// Samples per simulated second kept in a trajectory.
pub const TRAJECTORY_HZ: f32 = 10.0;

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
/// trajectory sample).
pub fn run_episode(
    spec: &RobotSpec,
    physics: &PhysicsConfig,
    start: Pose2,
    gait: &Gait,
    seconds: f32,
    mut stop: impl FnMut(Pose2) -> bool,
) -> Episode {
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
    let (mut max_tilt, mut min_height) = (0.0f32, f32::INFINITY);
    let mut heading_turns = 0.0f32;
    let mut last_heading = start.heading;
    let mut ran = steps;
    for k in 1..=steps {
        let t = k as f32 * dt;
        robot.set_targets(&mut world, &gait.targets(t));
        world.step();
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
            if stop(pose) {
                ran = k;
                break;
            }
        }
    }
    let last = *trajectory.last().unwrap_or(&[0.0, start.x, start.y, start.heading]);
    Episode {
        end: Pose2 { x: last[1], y: last[2], heading: last[3] },
        trajectory,
        max_tilt_deg: max_tilt,
        min_height,
        seconds: ran as f32 * dt,
    }
}
