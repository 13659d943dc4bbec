//! The two tasks of the paper as an environment the mechanism acts on: it senses, it applies a
//! strategy, it senses again and feels an internal state.
//!
//! **Walk** (Sec. 4.2). Every iteration the robot starts at the origin facing +X with a cone
//! `cone_distance` (1 m) ahead, and walks for `episode_seconds` (13 s) with the six phases of
//! the strategy. Sensed: the distance to the cone. Internal state: that distance, to be
//! minimised. Frequency 0.5 Hz and swing amplitude 0.4 rad are chosen so that the best gait
//! just reaches the cone at the end of the episode: a triangle-swing tripod covers ≈ 0.99 m in
//! 13 s (the no-slip cap is 4·r·f·sin A·T = 4·0.10·0.5·sin 0.4·13 = 1.01 m), so the distance left
//! at the end measures speed and straightness together; a faster gait would overshoot and be
//! punished for it, a slower one could not separate good gaits from perfect ones.
//!
//! **Turn** (Sec. 4.3). The tripod is fixed; the strategy is the amplitude of turn in [-2, 2]
//! (see [`crate::gait::Gait::with_turn`]). A cone stands at a random point of the semicircle in
//! front of the robot, 0.5–1.0 m away. Every iteration is one bout of `bout_seconds` (4 s, two
//! strides at 0.5 Hz, ≈ 0.3 m: a cone needs several bouts, so the robot must keep re-aiming).
//! The bout ends early when the robot comes within `reach_radius` of the cone. Then, if the
//! cone is within `reach_radius` (reached) or beyond `lose_radius` (lost), it is moved to a
//! new random point in front of the robot. The robot's pose carries over between bouts: each
//! bout rebuilds the robot standing at the previous bout's end pose (legs reset, so a bout
//! starts with the same 0.5 s ramp; this keeps a bout a pure function of pose and strategy,
//! which checkpoints and restarts rely on). Sensed: distance (m) and angle (rad, positive =
//! cone to the left). Internal state I = 1 − d / lose_radius − |angle| / π: maximal (1) at zero
//! distance and angle.
//!
//! **Sensor.** The paper's virtual sensor [12] gives distance (and angle) from the legs'
//! infrared readings; we read them from the simulation, plus Gaussian noise of configurable
//! deviation (default 0: the paper reports the virtual sensor as its clean input and gives no
//! noise figure).

use crate::efficiency::efficiency;
use crate::gait::{wrap_pi, Gait};
use crate::robot::Frame;
use crate::robot::{Pose2, RobotSpec};
use crate::sim::{film_episode, run_episode, Diverged, Episode};
use mdb_experiment::events::Conditions;
use mdb_experiment::Config;
use mdb_wire::messages::ConeEvent;
use mdb_wire::Task;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::f32::consts::PI;

/// Walk-tilt's internal state, `distance + walk.tilt_cost × peak tilt` (m, with the tilt in
/// degrees; the default 0.005: a robot that cares about staying level values a degree of
/// rocking like 5 mm of distance still to go). The gaits that tie with the tripod by distance
/// rock 9–15° (at 0.005 they pay 4.5–7.5 cm); the tripod tilts about 1° (0.5 cm). Minimised,
/// like the walk's distance.
pub fn tilt_internal_state(cfg: &Config, distance: f32, tilt_deg: f32) -> f32 {
    distance + cfg.walk.tilt_cost * tilt_deg
}

/// What an environment must remember to resume exactly where it was.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EnvironmentState {
    /// Iterations completed.
    pub iteration: u64,
    pub pose: [f32; 3],
    pub cone: [f32; 2],
    pub rng: ChaCha8Rng,
    /// Turn task: cones reached and lost so far.
    pub reached: u64,
    pub lost: u64,
}

/// The result of applying one strategy.
#[derive(Debug, Clone, PartialEq)]
pub struct Outcome {
    pub before: Vec<f32>,
    pub after: Vec<f32>,
    pub internal_state: f32,
    pub efficiency: f32,
    /// True distance to the cone at the end of the episode (no noise).
    pub distance_to_cone: f32,
    /// The cone during the episode.
    pub cone: [f32; 2],
    pub cone_event: ConeEvent,
    pub episode: Episode,
}

/// The robot and the walk task's cone as they are in iteration `k` of a life: the configured
/// ones changed by every scheduled event up to `k` (see [`mdb_experiment::events`]).
#[derive(Debug, Clone, PartialEq)]
pub struct World {
    pub spec: RobotSpec,
    pub cone_distance: f32,
}

impl World {
    pub fn of(cfg: &Config, k: u64) -> Self {
        let c = Conditions::at(&cfg.events, k);
        let intact = RobotSpec::of(&cfg.physics);
        Self { spec: intact.changed(&c), cone_distance: c.cone_distance.unwrap_or(cfg.walk.cone_distance) }
    }
}

/// What an iteration runs for the strategy `genes` (validated by the caller): the gait, for how
/// long, and whether it ends early at the cone (a turn bout).
fn plan(cfg: &Config, genes: &[f32]) -> (Gait, f32, bool) {
    match cfg.task {
        Task::Walk | Task::WalkTilt => {
            let mut phases = [0.0; 6];
            phases.iter_mut().zip(genes).for_each(|(p, g)| *p = *g);
            (Gait::new(&cfg.gait, phases), cfg.walk.episode_seconds, false)
        }
        Task::Turn => {
            let turn = genes.first().copied().unwrap_or(0.0).clamp(-2.0, 2.0);
            (Gait::new(&cfg.gait, cfg.turn.phases).with_turn(turn), cfg.turn.bout_seconds, true)
        }
    }
}

/// Whether the robot at `p` has reached the cone.
fn at_cone(p: Pose2, cone: [f32; 2], reach: f32) -> bool {
    let (dx, dy) = (cone[0] - p.x, cone[1] - p.y);
    (dx * dx + dy * dy).sqrt() < reach
}

/// The episode of iteration `k` of a life under `cfg` (its world: the robot as changed by the
/// events up to `k`), from `start` with the cone at `cone`, for the strategy `genes`, filmed:
/// the physics, gait and stop of [`Environment::apply`], so the same episode, bit for bit.
pub fn film_iteration(
    cfg: &Config,
    k: u64,
    start: Pose2,
    cone: [f32; 2],
    genes: &[f32],
) -> Result<(Episode, Vec<Frame>), Diverged> {
    let world = World::of(cfg, k);
    let (gait, seconds, stops_at_cone) = plan(cfg, genes);
    let reach = cfg.turn.reach_radius;
    film_episode(&world.spec, &cfg.physics, start, &gait, seconds, |p| stops_at_cone && at_cone(p, cone, reach))
}

/// The environment of Fig. 1: robot, cone, sensor and the internal state.
pub struct Environment {
    cfg: Config,
    /// The world the next iteration runs in.
    world: World,
    state: EnvironmentState,
    /// The perception the next strategy will start from.
    before: Vec<f32>,
}

impl Environment {
    /// A new environment for `cfg.task`, seeded from `cfg.seed`.
    pub fn new(cfg: &Config) -> Self {
        let world = World::of(cfg, 1);
        let rng = ChaCha8Rng::seed_from_u64(cfg.stream(mdb_experiment::Stream::Environment));
        let state = EnvironmentState {
            iteration: 0,
            pose: [0.0; 3],
            cone: [world.cone_distance, 0.0],
            rng,
            reached: 0,
            lost: 0,
        };
        let mut env = Self { cfg: cfg.clone(), world, state, before: Vec::new() };
        if cfg.task == Task::Turn {
            env.place_cone();
        }
        env.before = env.sense(env.pose(), 0.0);
        env
    }

    /// Resumes from a saved state.
    pub fn restore(cfg: &Config, state: EnvironmentState) -> Self {
        let mut env = Self::new(cfg);
        env.state = state;
        env.world = World::of(cfg, env.state.iteration + 1);
        env.before = env.sense(env.pose(), 0.0);
        env
    }

    /// The world the next iteration runs in.
    pub fn world(&self) -> &World {
        &self.world
    }

    pub fn state(&self) -> &EnvironmentState {
        &self.state
    }
    pub fn task(&self) -> Task {
        self.cfg.task
    }
    /// What the robot senses now: the perception the next strategy starts from.
    pub fn perception(&self) -> &[f32] {
        &self.before
    }

    fn pose(&self) -> Pose2 {
        Pose2 { x: self.state.pose[0], y: self.state.pose[1], heading: self.state.pose[2] }
    }

    fn gaussian(&mut self, sigma: f32) -> f32 {
        if sigma <= 0.0 {
            return 0.0;
        }
        sigma * mdb_experiment::seeds::standard_normal(&mut self.state.rng)
    }

    /// True distance and bearing (rad, + = left) of the cone from pose `p`.
    fn geometry(&self, p: Pose2) -> (f32, f32) {
        let (dx, dy) = (self.state.cone[0] - p.x, self.state.cone[1] - p.y);
        ((dx * dx + dy * dy).sqrt(), wrap_pi(dy.atan2(dx) - p.heading))
    }

    /// The virtual sensor at pose `p`: distance (and angle for turn), with noise; walk-tilt's
    /// inclinometer gives `tilt`, the peak tilt of the body over the episode (deg).
    fn sense(&mut self, p: Pose2, tilt: f32) -> Vec<f32> {
        let (d, a) = self.geometry(p);
        let d = (d + self.gaussian(self.cfg.sensor.distance_noise)).max(0.0);
        match self.cfg.task {
            Task::Walk => vec![d],
            Task::Turn => {
                let a = wrap_pi(a + self.gaussian(self.cfg.sensor.angle_noise));
                vec![d, a]
            }
            Task::WalkTilt => vec![d, tilt],
        }
    }

    fn internal_state(&self, sensed: &[f32]) -> f32 {
        match self.cfg.task {
            Task::Walk => sensed[0],
            Task::Turn => 1.0 - sensed[0] / self.cfg.turn.lose_radius - sensed[1].abs() / PI,
            Task::WalkTilt => tilt_internal_state(&self.cfg, sensed[0], sensed[1]),
        }
    }

    /// Puts the cone at a random point of the semicircle in front of the robot.
    fn place_cone(&mut self) {
        let t = &self.cfg.turn;
        let d = self.state.rng.random_range(t.min_distance..=t.max_distance);
        let a = self.state.rng.random_range(-PI / 2.0..=PI / 2.0);
        let p = self.pose();
        self.state.cone = [p.x + d * (p.heading + a).cos(), p.y + d * (p.heading + a).sin()];
    }

    /// Distance a bout of the fixed gait covers at most (the no-slip cap), m.
    fn bout_reach(&self) -> f32 {
        let g = &self.cfg.gait;
        4.0 * self.world.spec.stride_radius() * g.frequency * g.amplitude.sin() * self.cfg.turn.bout_seconds
    }

    /// Applies a strategy for one episode (walk) or bout (turn). Genes: six phases (walk) or
    /// the amplitude of turn (turn); the caller has validated their count and finiteness.
    /// An episode whose physics diverged is an error, and changes nothing.
    pub fn apply(&mut self, genes: &[f32]) -> Result<Outcome, Diverged> {
        self.apply_unless(genes, &mut || false).map(|o| o.expect("an episode that is never aborted always ends"))
    }

    /// [`Environment::apply`], abandoned (returning `None`, the state unchanged) as soon as
    /// `abort()` says so; it is asked every trajectory sample (0.1 simulated s), so a long
    /// episode does not keep a process alive that was told to stop.
    pub fn apply_unless(
        &mut self,
        genes: &[f32],
        abort: &mut dyn FnMut() -> bool,
    ) -> Result<Option<Outcome>, Diverged> {
        let cone = self.state.cone;
        let start = self.pose();
        let mut aborted = false;
        let mut check = || {
            aborted = aborted || abort();
            aborted
        };
        let (gait, seconds, stops_at_cone) = plan(&self.cfg, genes);
        let reach = self.cfg.turn.reach_radius;
        let episode = run_episode(&self.world.spec, &self.cfg.physics, start, &gait, seconds, |p| {
            check() || (stops_at_cone && at_cone(p, cone, reach))
        })?;
        let norm = match self.cfg.task {
            Task::Walk | Task::WalkTilt => self.world.cone_distance,
            Task::Turn => (self.geometry(start).0 - reach).min(self.bout_reach()).max(0.05),
        };
        if aborted {
            return Ok(None);
        }
        let before = std::mem::take(&mut self.before);
        let eff = efficiency(&episode.path(), cone, norm);
        let end = episode.end;
        self.state.pose = match self.cfg.task {
            Task::Walk | Task::WalkTilt => [0.0, 0.0, 0.0],
            Task::Turn => [end.x, end.y, end.heading],
        };
        let (true_d, _) = self.geometry(end);
        // Sense at the end of the episode, from where the robot stopped.
        let after = self.sense(end, episode.max_tilt_deg);
        let internal_state = self.internal_state(&after);
        let mut cone_event = ConeEvent::None;
        if self.cfg.task == Task::Turn {
            if true_d < self.cfg.turn.reach_radius {
                cone_event = ConeEvent::Reached;
                self.state.reached += 1;
            } else if true_d > self.cfg.turn.lose_radius {
                cone_event = ConeEvent::Lost;
                self.state.lost += 1;
            }
            if cone_event != ConeEvent::None {
                self.place_cone();
            }
        }
        self.state.iteration += 1;
        self.world = World::of(&self.cfg, self.state.iteration + 1);
        if self.cfg.task.walks() {
            self.state.cone = [self.world.cone_distance, 0.0];
        }
        self.before = self.sense(self.pose(), 0.0);
        Ok(Some(Outcome {
            before,
            after,
            internal_state,
            efficiency: eff,
            distance_to_cone: true_d,
            cone,
            cone_event,
            episode,
        }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn turn_cfg() -> Config {
        let mut c = Config::paper(Task::Turn);
        c.seed = 3;
        c
    }

    #[test]
    fn walk_resets_every_iteration_and_senses_the_cone_at_one_metre() {
        let cfg = Config::paper(Task::Walk);
        let mut env = Environment::new(&cfg);
        assert_eq!(env.perception(), &[1.0]);
        let o = env.apply(&crate::gait::NAMED_GAITS[0].phases).unwrap();
        assert_eq!(o.before, vec![1.0]);
        assert!((o.internal_state - o.after[0]).abs() < 1e-6, "walk: I is the distance");
        assert_eq!(env.perception(), &[1.0], "the robot is back at the start");
    }

    /// Walk-tilt senses the peak tilt after an episode (0 standing before it) and weighs it:
    /// the tripod, level, beats a binary gait that gets as close by rocking.
    #[test]
    fn walk_tilt_senses_the_peak_tilt_and_prefers_the_level_gait() {
        let cfg = Config::paper(Task::WalkTilt);
        let mut env = Environment::new(&cfg);
        assert_eq!(env.perception(), &[1.0, 0.0]);
        let tripod = env.apply(&crate::gait::NAMED_GAITS[0].phases).unwrap();
        let rocking = env.apply(&[0.0, 0.0, PI, PI, PI, 0.0]).unwrap();
        for o in [&tripod, &rocking] {
            assert!((o.after[1] - o.episode.max_tilt_deg).abs() < 1e-6, "sensed tilt {:?}", o.after);
            assert!((o.internal_state - (o.after[0] + 0.005 * o.after[1])).abs() < 1e-6);
        }
        assert!(rocking.distance_to_cone < 0.1 && tripod.distance_to_cone < 0.1);
        assert!(rocking.after[1] > 3.0 * tripod.after[1], "tilt {} vs {}", rocking.after[1], tripod.after[1]);
        assert!(tripod.internal_state < rocking.internal_state);
        assert_eq!(env.perception(), &[1.0, 0.0], "back at the start, standing");
    }

    /// `walk.tilt_cost` is the price of a degree in the internal state: the same episode, the
    /// same senses, a different internal state.
    #[test]
    fn walk_tilt_weighs_the_tilt_by_the_configured_cost() {
        let mut cfg = Config::paper(Task::WalkTilt);
        let rocking = [0.0, 0.0, PI, PI, PI, 0.0];
        let cheap = Environment::new(&cfg).apply(&rocking).unwrap();
        cfg.walk.tilt_cost = 0.02;
        let dear = Environment::new(&cfg).apply(&rocking).unwrap();
        assert_eq!(cheap.after, dear.after, "the senses do not depend on the cost");
        assert!((dear.internal_state - (dear.after[0] + 0.02 * dear.after[1])).abs() < 1e-6);
        assert!(
            dear.internal_state > cheap.internal_state + 0.01,
            "{} vs {}",
            dear.internal_state,
            cheap.internal_state
        );
    }

    #[test]
    fn scheduled_damage_changes_the_robot_from_its_iteration_on_and_survives_a_restore() {
        use mdb_experiment::events::{Event, EventKind};
        let tripod = crate::gait::NAMED_GAITS[0].phases;
        let mut cfg = Config::paper(Task::Walk);
        cfg.events = vec![
            Event { at: 2, kind: EventKind::LockLeg, leg: Some("L2".into()), value: None, until: None },
            Event { at: 3, kind: EventKind::ConeDistance, leg: None, value: Some(1.5), until: None },
        ];
        let mut env = Environment::new(&cfg);
        let intact = env.apply(&tripod).unwrap();
        let saved = env.state().clone();
        let locked = env.apply(&tripod).unwrap();
        assert!(env.world().spec.legs[1].locked);
        assert!(
            locked.distance_to_cone > intact.distance_to_cone + 0.05,
            "a locked leg drags: {} vs intact {}",
            locked.distance_to_cone,
            intact.distance_to_cone
        );
        assert_eq!(env.perception(), &[1.5], "iteration 3 senses the moved cone");
        let moved = env.apply(&tripod).unwrap();
        assert_eq!(moved.cone, [1.5, 0.0]);
        assert_eq!(
            Environment::restore(&cfg, saved).apply(&tripod).unwrap(),
            locked,
            "a restored environment is damaged too"
        );
    }

    #[test]
    fn a_removed_leg_and_a_weak_motor_change_the_walk() {
        use mdb_experiment::events::{Event, EventKind};
        let tripod = crate::gait::NAMED_GAITS[0].phases;
        let walk = |kind, value| {
            let mut cfg = Config::paper(Task::Walk);
            cfg.events = vec![Event { at: 1, kind, leg: Some("R2".into()), value, until: None }];
            Environment::new(&cfg).apply(&tripod).unwrap()
        };
        let intact = Environment::new(&Config::paper(Task::Walk)).apply(&tripod).unwrap();
        let removed = walk(EventKind::RemoveLeg, None);
        let weak = walk(EventKind::WeakMotor, Some(0.05));
        for (name, o) in [("removed", &removed), ("weak", &weak)] {
            assert!(o.episode.end != intact.episode.end, "{name} leg: the same walk as intact");
            assert!(o.efficiency < intact.efficiency, "{name}: {} vs intact {}", o.efficiency, intact.efficiency);
        }
    }

    #[test]
    fn turn_moves_the_cone_when_reached_and_when_lost() {
        let cfg = turn_cfg();
        // Lost: walk straight away from a cone placed behind the robot.
        let mut env = Environment::new(&cfg);
        env.state.cone = [-0.9, 0.0];
        let lost = env.apply(&[0.0]).unwrap();
        assert_eq!(lost.cone_event, ConeEvent::Lost);
        assert_ne!(env.state().cone, [-0.9, 0.0]);
        assert_eq!(env.state().lost, 1);
        // Reached: a cone just ahead.
        let mut env = Environment::new(&cfg);
        env.state.cone = [0.25, 0.0];
        let reached = env.apply(&[0.0]).unwrap();
        assert_eq!(reached.cone_event, ConeEvent::Reached);
        assert!(reached.episode.seconds < cfg.turn.bout_seconds, "the bout ends at the cone");
        let p = env.state().pose;
        let (d, a) = env.geometry(Pose2 { x: p[0], y: p[1], heading: p[2] });
        assert!((cfg.turn.min_distance - 1e-4..=cfg.turn.max_distance + 1e-4).contains(&d), "new cone at {d} m");
        assert!(a.abs() <= PI / 2.0 + 1e-4, "new cone in front, at {a} rad");
        assert_eq!(env.perception()[0], d);
    }

    #[test]
    fn the_pose_carries_over_between_bouts_and_state_restores() {
        let cfg = turn_cfg();
        let mut env = Environment::new(&cfg);
        env.state.cone = [0.9, 0.3];
        env.apply(&[0.3]).unwrap();
        let mid = env.state().clone();
        assert!(mid.pose[0] > 0.1, "the robot moved and stays where it stopped: {:?}", mid.pose);
        let a = env.apply(&[-0.2]).unwrap();
        let mut again = Environment::restore(&cfg, mid);
        let b = again.apply(&[-0.2]).unwrap();
        assert_eq!(a, b, "a restored environment does exactly what the original did");
    }
}
