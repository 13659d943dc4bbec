//! A Hermes-II-like hexapod in rapier3d (Sec. 4.1, Fig. 2).
//!
//! Z is up, +X is forward, +Y is left. A 0.40 × 0.20 × 0.05 m body of 1.5 kg carries six legs,
//! three a side, named L1 L2 L3 / R1 R2 R3 from front to rear. Each leg is a chain of two
//! revolute joints driven by PD position motors:
//!
//! * **swing**, about the vertical axis at the hip: positive = foot forward;
//! * **lift**, about the leg's horizontal (fore-aft) axis at the end of a 4 cm coxa:
//!   positive = foot up;
//!
//! then a rigid leg that goes 6 cm out and 10 cm down to a 12 mm foot sphere, the only part of
//! a leg that touches the ground. The body box collides with the ground too, so a gait that
//! lets the body sag is charged for it by friction.
//!
//! The robot is one multibody with the body as its dynamic root: rapier's impulse joints let
//! these light links sag and creep, multibody joints do not (measured, docs/measured.md).
//!
//! **Each joint is a PD position controller** (kp = 15 N·m/rad, kd = 0.3 N·m·s/rad, at most
//! 2 N·m). At full strength it is integrated *implicitly*, as a joint spring of stiffness kp
//! whose rest angle is the target, with joint damping kd (rapier's multibody springs): stable
//! at a coarse step, and no velocity constraint to solve per joint. The 2 N·m limit never
//! binds while walking (measured: the tripod, ripple, wave and two random gaits end at the same
//! bits with a 100 N·m limit), so the spring is the same controller. A weakened leg
//! (`weak-motor`) is what the limit is for: its joints are force-based motors with the same
//! gains and a reduced limit, which saturate.

use mdb_experiment::config::{JointDrive, PhysicsConfig};
use mdb_experiment::events::{Conditions, LegCondition};
use rapier3d::prelude::*;

/// Leg order everywhere in this project.
pub use mdb_experiment::events::LEGS as LEG_NAMES;

/// The robot at one moment, for pictures: the body box's eight corners and, per leg (order
/// [`LEG_NAMES`]), its hip, knee (the end of the coxa) and foot centre, in world
/// coordinates (m), and whether the foot is on the ground (its sphere within 3 mm of it).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Frame {
    pub t: f32,
    pub body: [[f32; 3]; 8],
    pub legs: [[[f32; 3]; 3]; 6],
    pub on_ground: [bool; 6],
}

/// Dimensions, masses and motor gains of the robot.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotSpec {
    /// Half extents of the body box (m).
    pub body_half: [f32; 3],
    pub body_mass: f32,
    /// Hip positions along the body, front to rear (m); hips are at ±body_half[1] sideways.
    pub hip_x: [f32; 3],
    pub coxa_length: f32,
    pub coxa_mass: f32,
    /// The rigid leg: out from the lift joint, then down to the foot centre.
    pub leg_out: f32,
    pub leg_down: f32,
    pub leg_mass: f32,
    pub foot_radius: f32,
    pub friction: f32,
    /// PD gains of every joint motor and its torque limit.
    pub kp: f32,
    pub kd: f32,
    pub max_torque: f32,
    /// Damage per leg (order [`LEG_NAMES`]): intact by default.
    pub legs: [LegCondition; 6],
    /// How the joints' PD controllers are integrated.
    pub joints: JointDrive,
}

impl Default for RobotSpec {
    fn default() -> Self {
        Self {
            body_half: [0.20, 0.10, 0.025],
            body_mass: 1.5,
            hip_x: [0.15, 0.0, -0.15],
            coxa_length: 0.04,
            coxa_mass: 0.03,
            leg_out: 0.06,
            leg_down: 0.10,
            leg_mass: 0.05,
            foot_radius: 0.012,
            friction: 1.0,
            kp: 15.0,
            kd: 0.3,
            max_torque: 2.0,
            legs: [LegCondition::default(); 6],
            joints: JointDrive::Springs,
        }
    }
}

impl RobotSpec {
    /// The robot as an experiment's physics makes it: its ground friction and joint drive.
    pub fn of(physics: &PhysicsConfig) -> Self {
        Self { friction: physics.friction, joints: physics.joints, ..Self::default() }
    }
    /// Whether leg `i`'s joints are saturating motors rather than implicit springs.
    pub fn motors(&self, i: usize) -> bool {
        self.joints == JointDrive::Motors || self.legs[i].torque < 1.0
    }
    /// Height of the body centre when standing on straight legs, with 2 mm of clearance.
    pub fn standing_height(&self) -> f32 {
        self.leg_down + self.foot_radius + 0.002
    }
    /// Horizontal distance from the swing axis to the foot: the lever of a stride.
    pub fn stride_radius(&self) -> f32 {
        self.coxa_length + self.leg_out
    }
    pub fn total_mass(&self) -> f32 {
        self.body_mass + 6.0 * (self.coxa_mass + self.leg_mass)
    }
    /// This robot as changed by `c`: damaged legs, and the ground friction if it changed.
    pub fn changed(&self, c: &Conditions) -> Self {
        Self { legs: c.legs, friction: c.friction.unwrap_or(self.friction), ..self.clone() }
    }
    /// Where leg `i` (0..6, order [`LEG_NAMES`]) is attached, in the body frame, and which
    /// side it is on (+1 left, −1 right).
    pub fn hip(&self, leg: usize) -> (Vector, f32) {
        let side = if leg < 3 { 1.0 } else { -1.0 };
        (Vector::new(self.hip_x[leg % 3], side * self.body_half[1], 0.0), side)
    }
}

/// Where to put the robot: position on the ground and heading (rad, about +Z).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Pose2 {
    pub x: f32,
    pub y: f32,
    pub heading: f32,
}

/// Handles of one leg's parts.
#[derive(Debug, Clone, Copy)]
pub struct Leg {
    pub coxa: RigidBodyHandle,
    pub leg: RigidBodyHandle,
    pub swing: MultibodyJointHandle,
    pub lift: MultibodyJointHandle,
    /// Its joints are saturating motors (a weakened leg), not implicit springs.
    pub motors: bool,
}

/// A revolute multibody joint's one coordinate: AngX of its frame, whatever axis it was built
/// with (rapier maps the axis onto X), in the 6-DoF spatial layout of `set_spring`.
const ANG_X: usize = 3;

/// The damping rapier gives every free angular joint coordinate by default; the joints keep
/// it on top of the controller's kd, as the force-based motors had it.
const DEFAULT_JOINT_DAMPING: f32 = 0.1;

/// The robot in a world: the body and its six legs.
#[derive(Debug, Clone)]
pub struct Hexapod {
    pub body: RigidBodyHandle,
    pub legs: [Leg; 6],
    pub spec: RobotSpec,
}

const ROBOT: Group = Group::GROUP_1;
const GROUND: Group = Group::GROUP_2;

fn robot_groups() -> InteractionGroups {
    InteractionGroups::new(ROBOT, GROUND, InteractionTestMode::And)
}

/// Mass carriers that must not collide with anything.
fn ghost() -> InteractionGroups {
    InteractionGroups::new(Group::NONE, Group::NONE, InteractionTestMode::And)
}

/// A world with gravity along −Z and a flat ground without end (a half-space: a robot that
/// walks for an hour does not walk off it) of the given friction.
pub fn ground_world(dt: f32, solver_iterations: usize, friction: f32) -> PhysicsWorld {
    let mut world = PhysicsWorld::new();
    world.gravity = Vector::new(0.0, 0.0, -9.81);
    world.integration_parameters.dt = dt;
    world.integration_parameters.num_solver_iterations = solver_iterations;
    let ground = ColliderBuilder::halfspace(rapier3d::na::Unit::new_unchecked(Vector::Z))
        .friction(friction)
        .collision_groups(InteractionGroups::new(GROUND, ROBOT, InteractionTestMode::And));
    world.insert_collider(ground, None);
    world
}

/// A joint of leg `leg`, a PD position controller (a saturating motor on a weakened leg, else
/// an implicit spring set in [`Hexapod::build`]); a locked leg's joint is also limited to its
/// neutral angle, so it cannot move whatever the load.
fn joint(axis: Vector, anchor: Vector, spec: &RobotSpec, leg: usize) -> RevoluteJointBuilder {
    let c = spec.legs[leg];
    let mut j = RevoluteJointBuilder::new(axis).local_anchor1(anchor).local_anchor2(Vector::ZERO);
    if spec.motors(leg) {
        j = j
            .motor_model(MotorModel::ForceBased)
            .motor_position(0.0, spec.kp, spec.kd)
            .motor_max_force(spec.max_torque * c.torque);
    }
    if c.locked {
        j.limits([0.0, 0.0])
    } else {
        j
    }
}

/// A point mass `m` (kg) at `at` in a body's frame, as the small ball it stands for (1 cm):
/// the coxa and the leg have mass where no collider is.
fn point_mass(at: Vector, m: f32) -> MassProperties {
    let i = 0.4 * m * 0.01 * 0.01;
    MassProperties::new(at, m, Vector::new(i, i, i))
}

impl Hexapod {
    /// Builds the robot standing at `pose` in `world`.
    pub fn build(world: &mut PhysicsWorld, spec: &RobotSpec, pose: Pose2) -> Self {
        let rot = Rotation::from_rotation_z(pose.heading);
        let origin = Vector::new(pose.x, pose.y, spec.standing_height());
        let [hx, hy, hz] = spec.body_half;
        let body = world.insert_body(
            RigidBodyBuilder::dynamic()
                .translation(origin)
                .rotation(Vector::new(0.0, 0.0, pose.heading))
                .can_sleep(false),
        );
        world.insert_collider(
            ColliderBuilder::cuboid(hx, hy, hz)
                .mass(spec.body_mass)
                .friction(spec.friction)
                .collision_groups(robot_groups()),
            Some(body),
        );
        let legs = std::array::from_fn(|i| {
            let (hip, side) = spec.hip(i);
            let hip_world = origin + rot * hip;
            let coxa = world.insert_body(
                RigidBodyBuilder::dynamic()
                    .translation(hip_world)
                    .rotation(Vector::new(0.0, 0.0, pose.heading))
                    .additional_mass_properties(point_mass(
                        Vector::new(0.0, side * spec.coxa_length / 2.0, 0.0),
                        spec.coxa_mass,
                    ))
                    .can_sleep(false),
            );
            // Swing about −Z on the left, +Z on the right: positive swing moves the foot forward.
            let swing = world
                .multibody_joints
                .insert(body, coxa, joint(Vector::new(0.0, 0.0, -side), hip, spec, i), true)
                .expect("a new body and a new coxa always form a valid chain");
            let knee = Vector::new(0.0, side * spec.coxa_length, 0.0);
            let leg = world.insert_body(
                RigidBodyBuilder::dynamic()
                    .translation(hip_world + rot * knee)
                    .rotation(Vector::new(0.0, 0.0, pose.heading))
                    .additional_mass_properties(point_mass(
                        Vector::new(0.0, side * spec.leg_out / 2.0, -spec.leg_down / 2.0),
                        spec.leg_mass,
                    ))
                    .can_sleep(false),
            );
            world.insert_collider(
                ColliderBuilder::ball(spec.foot_radius)
                    .translation(Vector::new(0.0, side * spec.leg_out, -spec.leg_down))
                    .mass(0.002)
                    .friction(spec.friction)
                    // A removed leg touches nothing.
                    .collision_groups(if spec.legs[i].removed { ghost() } else { robot_groups() }),
                Some(leg),
            );
            // Lift about +X on the left, −X on the right: positive lift raises the foot.
            let lift = world
                .multibody_joints
                .insert(coxa, leg, joint(Vector::new(side, 0.0, 0.0), knee, spec, i), true)
                .expect("a new coxa and a new leg always form a valid chain");
            Leg { coxa, leg, swing, lift, motors: spec.motors(i) }
        });
        let robot = Self { body, legs, spec: spec.clone() };
        // The springs' damping, once every link is in (the damping vector grows with them).
        for leg in robot.legs.iter().filter(|l| !l.motors) {
            for j in [leg.swing, leg.lift] {
                if let Some((mb, link)) = world.multibody_joints.get_mut(j) {
                    if let Some(dof) = mb.link(link).map(|l| l.assembly_id()) {
                        mb.damping_mut()[dof] = spec.kd + DEFAULT_JOINT_DAMPING;
                    }
                }
            }
        }
        robot.set_targets(world, &[(0.0, 0.0); 6]);
        robot
    }

    /// Sets the motor targets of every leg: `(swing, lift)` in rad. A locked leg holds 0.
    pub fn set_targets(&self, world: &mut PhysicsWorld, targets: &[(f32, f32); 6]) {
        let (kp, kd) = (self.spec.kp, self.spec.kd);
        for ((leg, &(swing, lift)), c) in self.legs.iter().zip(targets).zip(&self.spec.legs) {
            let (swing, lift) = if c.locked { (0.0, 0.0) } else { (swing, lift) };
            for (joint, target) in [(leg.swing, swing), (leg.lift, lift)] {
                if let Some((mb, link)) = world.multibody_joints.get_mut(joint) {
                    if let Some(l) = mb.link_mut(link) {
                        if leg.motors {
                            l.joint.data.set_motor_position(JointAxis::AngX, target, kp, kd);
                        } else {
                            l.joint.set_spring(ANG_X, kp, target);
                        }
                    }
                }
            }
        }
    }

    /// Body position and heading on the ground plane.
    pub fn pose(&self, world: &PhysicsWorld) -> Pose2 {
        let b = &world.bodies[self.body];
        let t = b.translation();
        let q = b.rotation();
        let heading = (2.0 * (q.w * q.z + q.x * q.y)).atan2(1.0 - 2.0 * (q.y * q.y + q.z * q.z));
        Pose2 { x: t.x, y: t.y, heading }
    }

    /// Angle between the body's up axis and the world's (deg).
    pub fn tilt_deg(&self, world: &PhysicsWorld) -> f32 {
        let up = *world.bodies[self.body].rotation() * Vector::Z;
        up.z.clamp(-1.0, 1.0).acos().to_degrees()
    }

    /// Height of the body centre (m).
    pub fn height(&self, world: &PhysicsWorld) -> f32 {
        world.bodies[self.body].translation().z
    }

    /// Where the robot's parts are at time `t`, for pictures (see [`Frame`]).
    pub fn frame(&self, world: &PhysicsWorld, t: f32) -> Frame {
        let at = |h: RigidBodyHandle, local: Vector| -> [f32; 3] {
            let b = &world.bodies[h];
            let p = b.translation() + *b.rotation() * local;
            [p.x, p.y, p.z]
        };
        let [hx, hy, hz] = self.spec.body_half;
        let body = std::array::from_fn(|i| {
            let sign = |bit: usize| if i & (1 << bit) == 0 { -1.0 } else { 1.0 };
            at(self.body, Vector::new(sign(0) * hx, sign(1) * hy, sign(2) * hz))
        });
        let legs = std::array::from_fn(|i| {
            let (hip, side) = self.spec.hip(i);
            let foot = Vector::new(0.0, side * self.spec.leg_out, -self.spec.leg_down);
            [at(self.body, hip), at(self.legs[i].leg, Vector::ZERO), at(self.legs[i].leg, foot)]
        });
        let on_ground = std::array::from_fn(|i: usize| {
            !self.spec.legs[i].removed && legs[i][2][2] - self.spec.foot_radius < FOOT_CONTACT_M
        });
        Frame { t, body, legs, on_ground }
    }
}

/// A foot whose sphere is this close to the ground (m) is drawn as on it.
const FOOT_CONTACT_M: f32 = 0.003;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_robot_stands_still_without_sagging_or_creeping() {
        let spec = RobotSpec::default();
        assert!((spec.total_mass() - 1.98).abs() < 1e-4);
        let mut world = ground_world(1.0 / 120.0, 1, 1.0);
        let robot = Hexapod::build(&mut world, &spec, Pose2::default());
        for _ in 0..240 {
            robot.set_targets(&mut world, &[(0.0, 0.0); 6]);
            world.step();
        }
        let p = robot.pose(&world);
        let h = robot.height(&world);
        assert!(p.x.abs() < 0.005 && p.y.abs() < 0.005, "crept to {p:?}");
        assert!(h > spec.standing_height() - 0.02, "sagged to {h}");
        assert!(robot.tilt_deg(&world) < 2.0);
    }
}
