//! One walk episode of physics (13 simulated seconds, the tripod) at the default step and at a
//! finer one. `cargo bench -p mdb-environment`; simulated seconds per wall second = 13 / time.
//! `environment bench` prints the same as a table, with the accuracy check and the MuJoCo peer.

use criterion::{criterion_group, criterion_main, Criterion};
use mdb_environment::gait::{Gait, NAMED_GAITS};
use mdb_environment::robot::{Pose2, RobotSpec};
use mdb_environment::sim::run_episode;
use mdb_experiment::Config;
use mdb_wire::Task;

fn episode(c: &mut Criterion) {
    let cfg = Config::paper(Task::Walk);
    let gait = Gait::new(&cfg.gait, NAMED_GAITS[0].phases);
    let mut g = c.benchmark_group("walk_episode_13s");
    g.sample_size(20);
    for (hz, it) in [(cfg.physics.steps_per_second, cfg.physics.solver_iterations), (480, 4)] {
        let mut physics = cfg.physics.clone();
        physics.steps_per_second = hz;
        physics.solver_iterations = it;
        g.bench_function(format!("{hz}Hz_{it}iter"), |b| {
            b.iter(|| {
                run_episode(&RobotSpec::default(), &physics, Pose2::default(), &gait, cfg.walk.episode_seconds, |_| {
                    false
                })
                .expect("sane physics")
            })
        });
    }
    g.finish();
}

criterion_group!(benches, episode);
criterion_main!(benches);
