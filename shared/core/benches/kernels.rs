//! The hot kernels of the mechanism at the paper's sizes, and how they scale.
//!
//! `cargo bench -p mdb-core` — criterion reports the median of many samples.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use mdb_core::ga::{GaParams, GeneRange, Population};
use mdb_core::nn::{BatchEvaluator, Dataset, Topology};
use mdb_experiment::Config;
use mdb_wire::Task;
use std::hint::black_box;

/// A short-term memory of `n` walk pairs, as the world model sees it.
fn stm(n: usize) -> Dataset {
    let rows: Vec<(Vec<f32>, Vec<f32>)> = (0..n)
        .map(|s| ((0..7).map(|f| ((s * 7 + f) as f32 * 0.37).sin()).collect(), vec![(s as f32 * 0.11).cos().abs()]))
        .collect();
    let mut d = Dataset::new(7, 1);
    d.fill(rows.iter().map(|(x, y)| (x.as_slice(), y.as_slice())));
    d
}

fn population(size: usize, genes: usize) -> Population {
    let mut ga = GaParams::from(&Config::paper(Task::Walk).world_model);
    ga.population = size;
    let r = [GeneRange::clamped(-5.0, 5.0)];
    Population::random(ga, genes, &r, &r, 1)
}

/// One world-model generation at the paper's size: breed 700 networks of 57 genes and evaluate
/// each on the 40 pairs of the short-term memory.
fn world_model_generation(c: &mut Criterion) {
    let topo = Topology::new(&[7, 4, 4, 1]).unwrap();
    let data = stm(40);
    let mut pop = population(700, topo.n_weights());
    let mut ev = BatchEvaluator::new();
    pop.evaluate(|w| -ev.mse(&topo, w, &data));
    let mut g = c.benchmark_group("world_model_generation");
    g.throughput(Throughput::Elements(700));
    g.bench_function("700x57x40", |b| {
        b.iter(|| {
            pop.breed();
            pop.evaluate(|w| -ev.mse(&topo, black_box(w), &data));
        })
    });
    g.bench_function("700x57x40_evaluation_only", |b| {
        b.iter(|| {
            pop.invalidate();
            pop.evaluate(|w| -ev.mse(&topo, black_box(w), &data));
        })
    });
    g.finish();
}

/// Cost against population size (STM 40) and against STM size (population 700).
fn scaling(c: &mut Criterion) {
    let topo = Topology::new(&[7, 4, 4, 1]).unwrap();
    let mut ev = BatchEvaluator::new();
    let mut g = c.benchmark_group("world_model_generation_scaling");
    g.sample_size(20);
    for size in [100usize, 300, 700, 1500, 3000] {
        let data = stm(40);
        let mut pop = population(size, topo.n_weights());
        pop.evaluate(|w| -ev.mse(&topo, w, &data));
        g.bench_with_input(BenchmarkId::new("population", size), &size, |b, _| {
            b.iter(|| {
                pop.breed();
                pop.evaluate(|w| -ev.mse(&topo, w, &data));
            })
        });
    }
    for n in [10usize, 40, 100, 200, 400] {
        let data = stm(n);
        let mut pop = population(700, topo.n_weights());
        pop.evaluate(|w| -ev.mse(&topo, w, &data));
        g.bench_with_input(BenchmarkId::new("stm", n), &n, |b, _| {
            b.iter(|| {
                pop.breed();
                pop.evaluate(|w| -ev.mse(&topo, w, &data));
            })
        });
    }
    g.finish();
}

criterion_group!(benches, world_model_generation, scaling);
criterion_main!(benches);
