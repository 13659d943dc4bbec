//! What the robot does in rapier3d, measured: the tripod walks straight to the cone, random
//! gaits do worse, unequal amplitudes turn, and the same inputs give the same outputs.

use mdb_environment::efficiency::efficiency;
use mdb_environment::gait::{Gait, NAMED_GAITS};
use mdb_environment::landscape::{evaluate, phase_sets};
use mdb_environment::robot::{Pose2, RobotSpec};
use mdb_environment::sim::run_episode;
use mdb_experiment::Config;
use mdb_wire::Task;

fn walk(gait: &Gait, seconds: f32) -> mdb_environment::sim::Episode {
    let cfg = Config::paper(Task::Walk);
    run_episode(&RobotSpec::default(), &cfg.physics, Pose2::default(), gait, seconds, |_| false).expect("sane physics")
}

#[test]
fn the_tripod_walks_straight_to_the_cone() {
    let cfg = Config::paper(Task::Walk);
    let ep = walk(&Gait::new(&cfg.gait, NAMED_GAITS[0].phases), cfg.walk.episode_seconds);
    let e = efficiency(&ep.path(), [1.0, 0.0], 1.0);
    assert!(e >= 0.9, "tripod efficiency {e}");
    assert!(ep.end.x > 0.9, "tripod forward {} m", ep.end.x);
    let drift = ep.path().iter().map(|p| p[1].abs()).fold(0.0, f32::max);
    assert!(drift < 0.05, "lateral drift {drift} m");
    assert!(ep.end.heading.to_degrees().abs() < 5.0, "heading change {}°", ep.end.heading.to_degrees());
}

#[test]
fn random_gaits_are_clearly_worse_than_the_tripod() {
    let cfg = Config::paper(Task::Walk);
    let sets: Vec<_> = phase_sets(20, 7).into_iter().filter(|(k, _)| k == "random").collect();
    assert_eq!(sets.len(), 20);
    let samples = evaluate(&cfg, 1, &sets, 2).unwrap();
    let mean = samples.iter().map(|s| s.efficiency).sum::<f32>() / 20.0;
    let tripod = evaluate(&cfg, 1, &[("tripod".into(), NAMED_GAITS[0].phases)], 1).unwrap()[0].efficiency;
    assert!(mean < tripod - 0.2, "random mean {mean} vs tripod {tripod}");
}

#[test]
fn a_shorter_left_stride_turns_left_and_the_mirror_turns_right() {
    let cfg = Config::paper(Task::Turn);
    let base = Gait::new(&cfg.gait, cfg.turn.phases);
    let left = walk(&base.clone().with_turn(0.5), 8.0).end.heading.to_degrees();
    let right = walk(&base.clone().with_turn(-0.5), 8.0).end.heading.to_degrees();
    let straight = walk(&base, 8.0).end.heading.to_degrees();
    assert!(left > 15.0, "turn +0.5 changed heading by {left}°");
    assert!(right < -15.0, "turn -0.5 changed heading by {right}°");
    assert!((left + right).abs() < 0.25 * left.abs(), "not mirror-symmetric: {left}° vs {right}°");
    assert!(straight.abs() < 5.0);
}

#[test]
fn identical_inputs_give_identical_outputs() {
    let cfg = Config::paper(Task::Walk);
    let g = Gait::new(&cfg.gait, [0.3, 2.0, 4.1, 1.0, 5.5, 3.3]);
    assert_eq!(walk(&g, 5.0), walk(&g, 5.0));
}

/// Physics that goes non-finite is an error, never a result (here a joint stiffness of NaN:
/// rapier quarantines the bodies it makes non-finite, and the episode says when).
#[test]
fn a_diverging_episode_is_an_error_that_says_when() {
    let cfg = Config::paper(Task::Walk);
    let spec = RobotSpec { kp: f32::NAN, ..RobotSpec::default() };
    let g = Gait::new(&cfg.gait, NAMED_GAITS[0].phases);
    let e = run_episode(&spec, &cfg.physics, Pose2::default(), &g, 13.0, |_| false).unwrap_err();
    assert!(e.to_string().contains("diverged") && e.at_seconds < 13.0, "{e}");
}

/// The ground has no edge: an hour of the wave gait at the default step ends on the ground,
/// kilometres away (a 100 m ground plane once let it fall off and was taken for divergence).
#[test]
fn an_hour_of_walking_stays_on_the_ground() {
    let cfg = Config::paper(Task::Walk);
    let ep = walk(&Gait::new(&cfg.gait, NAMED_GAITS[2].phases), 3600.0);
    assert!(ep.min_height > 0.05 && ep.end.x.abs() + ep.end.y.abs() > 100.0, "{:?} {}", ep.end, ep.min_height);
}
