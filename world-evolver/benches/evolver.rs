//! What a world-model evolver costs per iteration of the default walk: the recorded life's
//! pair 41 learnt by the evolver that learnt pairs 1–40 (a full 40-pair memory, five bootstrap
//! members of 700 networks, 10 generations each) (`cargo bench -p mdb-world-evolver`).

use criterion::{criterion_group, criterion_main, BatchSize, Criterion};
use mdb_experiment::Config;
use mdb_node::learner::Learner;
use mdb_wire::Task;
use mdb_world_evolver::WorldEvolver;
use std::hint::black_box;

fn learn_at_a_full_memory(c: &mut Criterion) {
    let life = mdb_tests::recorded_walk("walk-seed1-60-iterations.csv");
    let mut warm = WorldEvolver::new(&Config::default_experiment(Task::Walk)).unwrap();
    for p in &life.pairs[..40] {
        warm.learn(p);
    }
    let mut g = c.benchmark_group("world_evolver");
    g.sample_size(20);
    g.bench_function("default_walk_pair_41", |b| {
        b.iter_batched_ref(
            || WorldEvolver(warm.0.clone()),
            |w| black_box(w.learn(&life.pairs[40])),
            BatchSize::LargeInput,
        )
    });
    g.finish();
}

criterion_group!(benches, learn_at_a_full_memory);
criterion_main!(benches);
