//! One strategy generation at the paper's size: 120 strategies of 6 phases through the current
//! 7-4-4-1 world model and the identity internal model (`cargo bench -p mdb-strategy-evolver`).

use criterion::{criterion_group, criterion_main, Criterion};
use mdb_experiment::Config;
use mdb_strategy_evolver::StrategyEvolver;
use mdb_wire::messages::{CurrentModel, ModelKind};
use mdb_wire::Task;
use std::hint::black_box;

fn strategy_generation(c: &mut Criterion) {
    let mut cfg = Config::paper(Task::Walk);
    let w: Vec<f32> = (0..57).map(|i| ((i * 37 % 19) as f32 - 9.0) / 9.0).collect();
    let mut g = c.benchmark_group("strategy");
    for generations in [0usize, 1, 20] {
        cfg.strategy.generations = generations;
        let mut s = StrategyEvolver::new(&cfg);
        s.set_model(&CurrentModel::network(ModelKind::World, 0, &[7, 4, 4, 1], &w, 0.0, 0)).unwrap();
        s.set_model(&CurrentModel::identity(ModelKind::Internal, 0, 1)).unwrap();
        let mut k = 0;
        g.bench_function(format!("propose_120x6_{generations}_generations"), |b| {
            b.iter(|| {
                k += 1;
                black_box(s.propose(k, &[1.0]).unwrap())
            })
        });
    }
    g.finish();
}

criterion_group!(benches, strategy_generation);
criterion_main!(benches);
