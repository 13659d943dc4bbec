//! One genetic algorithm for world models, internal models and strategies; only the fitness
//! differs (Sec. 4.2 gives populations and rates; the selection scheme is ours: tournament).
//!
//! A [`Population`] is the paper's *model memory*: it persists between calls, so every
//! iteration continues from the population the previous one left ("these contents are
//! maintained from one iteration to the next in order to obtain a generally good population of
//! models and not a superindividual"). Fitness is maximised. The RNG is part of the
//! population's state, so saving and restoring a population resumes the exact same run.

pub use mdb_experiment::config::Crossover;
use mdb_experiment::config::{ModelConfig, StrategyConfig};
use mdb_experiment::seeds::standard_normal;
pub use mdb_wire::GeneRange;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Parameters of one GA (one block of the config file).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GaParams {
    /// Individuals in the population.
    pub population: usize,
    /// Probability that a pair of selected parents is recombined (the paper: 0.6).
    pub crossover: f32,
    /// Per-gene mutation probability (the paper: 0.02 for models, 0.06 for strategies).
    pub mutation: f32,
    /// Standard deviation of a mutation, as a fraction of the gene's range.
    pub mutation_sigma: f32,
    /// Individuals per selection tournament.
    pub tournament: usize,
    /// Best individuals copied unchanged into the next generation.
    pub elite: usize,
    pub crossover_kind: Crossover,
}

/// `v` moved by a Gaussian of deviation `sd`, then brought into `range`.
pub fn nudge(range: &GeneRange, v: f32, sd: f32, rng: &mut impl Rng) -> f32 {
    range.confine(v + sd * standard_normal(rng))
}

impl From<&ModelConfig> for GaParams {
    fn from(c: &ModelConfig) -> Self {
        Self {
            population: c.population,
            crossover: c.crossover,
            mutation: c.mutation,
            mutation_sigma: c.mutation_sigma,
            tournament: c.tournament,
            elite: c.elite,
            crossover_kind: c.crossover_kind,
        }
    }
}

impl From<&StrategyConfig> for GaParams {
    fn from(c: &StrategyConfig) -> Self {
        Self {
            population: c.population,
            crossover: c.crossover,
            mutation: c.mutation,
            mutation_sigma: c.mutation_sigma,
            tournament: c.tournament,
            elite: c.elite,
            crossover_kind: c.crossover_kind,
        }
    }
}

/// A population of real-valued genomes with their fitness, persisting between calls.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Population {
    params: GaParams,
    n_genes: usize,
    ranges: Vec<GeneRange>,
    /// `genes[i * n_genes..][..n_genes]` is individual `i`.
    genes: Vec<f32>,
    fitness: Vec<f32>,
    evaluated: Vec<bool>,
    generation: u64,
    rng: ChaCha8Rng,
    #[serde(skip)]
    scratch: Vec<f32>,
    #[serde(skip)]
    scratch_fitness: Vec<f32>,
    #[serde(skip)]
    scratch_evaluated: Vec<bool>,
    #[serde(skip)]
    order: Vec<usize>,
    /// Each child of the last [`Population::breed`]: the parent it was copied from before
    /// crossover and mutation, and what changed it since.
    #[serde(skip)]
    lineage: Vec<(usize, Change)>,
}

/// What happened to a child after it was copied from its parent.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Change {
    /// Nothing: it is its parent.
    None,
    /// Recombined, which leaves it its parent when the two parents agree past the cut.
    Recombined,
    Mutated,
}

impl Population {
    /// A random population: gene `g` uniform in `init[g]` (or `init[0]` for all if one range is
    /// given), later kept within `bounds` the same way.
    pub fn random(params: GaParams, n_genes: usize, init: &[GeneRange], bounds: &[GeneRange], seed: u64) -> Self {
        assert!(n_genes > 0 && params.population >= 2 && !init.is_empty() && !bounds.is_empty());
        let ranges: Vec<GeneRange> = (0..n_genes).map(|g| bounds[g.min(bounds.len() - 1)]).collect();
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let n = params.population;
        let mut genes = Vec::with_capacity(n * n_genes);
        for _ in 0..n {
            for g in 0..n_genes {
                let r = init[g.min(init.len() - 1)];
                genes.push(rng.random_range(r.min..r.max));
            }
        }
        Self {
            params,
            n_genes,
            ranges,
            genes,
            fitness: vec![f32::NEG_INFINITY; n],
            evaluated: vec![false; n],
            generation: 0,
            rng,
            scratch: Vec::new(),
            scratch_fitness: Vec::new(),
            scratch_evaluated: Vec::new(),
            order: Vec::new(),
            lineage: Vec::new(),
        }
    }

    pub fn len(&self) -> usize {
        self.params.population
    }
    pub fn is_empty(&self) -> bool {
        false
    }
    pub fn n_genes(&self) -> usize {
        self.n_genes
    }
    pub fn generation(&self) -> u64 {
        self.generation
    }
    pub fn params(&self) -> &GaParams {
        &self.params
    }
    pub fn individual(&self, i: usize) -> &[f32] {
        &self.genes[i * self.n_genes..(i + 1) * self.n_genes]
    }
    pub fn fitness(&self, i: usize) -> f32 {
        self.fitness[i]
    }
    pub fn all_genes(&self) -> &[f32] {
        &self.genes
    }

    /// The data the fitness depends on changed (a new pair in the STM, new current models):
    /// every individual must be evaluated again.
    pub fn invalidate(&mut self) {
        self.evaluated.fill(false);
    }

    /// Evaluates every individual whose fitness is not known. A non-finite fitness counts as
    /// the worst possible.
    pub fn evaluate(&mut self, mut fitness: impl FnMut(&[f32]) -> f32) {
        for i in 0..self.params.population {
            if !self.evaluated[i] {
                let f = fitness(&self.genes[i * self.n_genes..(i + 1) * self.n_genes]);
                self.fitness[i] = if f.is_finite() { f } else { f32::NEG_INFINITY };
                self.evaluated[i] = true;
            }
        }
    }

    /// Evaluates the whole population in one call: `fitness(genes, out)` gets every genome
    /// (individual `i` at `genes[i * n_genes..]`) and fills `out[i]`. For fitness functions
    /// that are cheaper in a batch (a network run once over all candidates).
    pub fn evaluate_batch(&mut self, fitness: impl FnOnce(&[f32], &mut [f32])) {
        fitness(&self.genes, &mut self.fitness);
        for f in &mut self.fitness {
            if !f.is_finite() {
                *f = f32::NEG_INFINITY;
            }
        }
        self.evaluated.fill(true);
    }

    /// The first individual whose fitness is not known, if any (for fitness that arrives one
    /// individual at a time, as a real episode's does).
    pub fn first_unevaluated(&self) -> Option<usize> {
        self.evaluated.iter().position(|e| !e)
    }

    /// Records individual `i`'s fitness (non-finite counts as the worst).
    pub fn set_fitness(&mut self, i: usize, f: f32) {
        self.fitness[i] = if f.is_finite() { f } else { f32::NEG_INFINITY };
        self.evaluated[i] = true;
    }

    /// Index of the fittest individual (lowest index among equals). Call after [`evaluate`].
    ///
    /// [`evaluate`]: Population::evaluate
    pub fn best(&self) -> usize {
        let mut best = 0;
        for i in 1..self.params.population {
            if self.fitness[i] > self.fitness[best] {
                best = i;
            }
        }
        best
    }

    /// Indices of the `k` fittest individuals, best first.
    pub fn best_k(&self, k: usize) -> Vec<usize> {
        let mut order: Vec<usize> = (0..self.params.population).collect();
        order.sort_by(|&a, &b| self.fitness[b].total_cmp(&self.fitness[a]).then(a.cmp(&b)));
        order.truncate(k);
        order
    }

    fn tournament(&mut self) -> usize {
        let n = self.params.population;
        let mut winner = self.rng.random_range(0..n);
        for _ in 1..self.params.tournament.max(1) {
            let c = self.rng.random_range(0..n);
            if self.fitness[c] > self.fitness[winner] || (self.fitness[c] == self.fitness[winner] && c < winner) {
                winner = c;
            }
        }
        winner
    }

    fn gaussian(&mut self) -> f32 {
        standard_normal(&mut self.rng)
    }

    /// Replaces the `k` least fit individuals (the unevaluated first) by genomes uniform in the
    /// gene bounds, unevaluated: random immigrants, so a population that has collapsed onto
    /// one genome keeps offering others.
    pub fn immigrate(&mut self, k: usize) {
        if k == 0 {
            return;
        }
        let (n, g) = (self.params.population, self.n_genes);
        for i in self.least_fit_first().into_iter().take(k.min(n)) {
            for (gene, r) in self.genes[i * g..(i + 1) * g].iter_mut().zip(&self.ranges) {
                *gene = self.rng.random_range(r.min..r.max);
            }
            self.fitness[i] = f32::NEG_INFINITY;
            self.evaluated[i] = false;
        }
    }

    /// The individuals from the least fit (the unevaluated first) to the fittest, ties by index.
    fn least_fit_first(&self) -> Vec<usize> {
        let score = |i: usize| if self.evaluated[i] { self.fitness[i] } else { f32::NEG_INFINITY };
        let mut order: Vec<usize> = (0..self.params.population).collect();
        order.sort_by(|&a, &b| score(a).total_cmp(&score(b)).then(a.cmp(&b)));
        order
    }

    /// Replaces the least fit individuals (the unevaluated first) by `strategies`, one each,
    /// as [`Population::immigrate`] does with random ones; each is confined to the bounds.
    pub fn implant(&mut self, strategies: &[&[f32]]) {
        let g = self.n_genes;
        for (i, genes) in self.least_fit_first().into_iter().zip(strategies) {
            for ((gene, v), r) in self.genes[i * g..(i + 1) * g].iter_mut().zip(genes.iter()).zip(&self.ranges) {
                *gene = r.confine(*v);
            }
            self.fitness[i] = f32::NEG_INFINITY;
            self.evaluated[i] = false;
        }
    }

    /// Breeds the next generation from the current, evaluated one: elites survive with their
    /// fitness; the rest are children of tournament winners, recombined and mutated.
    pub fn breed(&mut self) {
        let n = self.params.population;
        let g = self.n_genes;
        let elite = self.params.elite.min(n);
        let mut next = std::mem::take(&mut self.scratch);
        next.clear();
        next.resize(n * g, 0.0);
        let mut next_fitness = std::mem::take(&mut self.scratch_fitness);
        next_fitness.clear();
        next_fitness.resize(n, f32::NEG_INFINITY);
        let mut next_evaluated = std::mem::take(&mut self.scratch_evaluated);
        next_evaluated.clear();
        next_evaluated.resize(n, false);

        // The elite: a partial selection of the best, then sorted (O(n), not a full sort).
        let mut order = std::mem::take(&mut self.order);
        order.clear();
        order.extend(0..n);
        let better = |a: &usize, b: &usize| self.fitness[*b].total_cmp(&self.fitness[*a]).then(a.cmp(b));
        if elite > 0 && elite < n {
            order.select_nth_unstable_by(elite - 1, better);
        }
        order[..elite].sort_by(better);
        self.lineage.clear();
        self.lineage.extend(order[..elite].iter().map(|&i| (i, Change::None)));
        for (slot, &i) in order.iter().take(elite).enumerate() {
            next[slot * g..(slot + 1) * g].copy_from_slice(&self.genes[i * g..(i + 1) * g]);
            next_fitness[slot] = self.fitness[i];
            next_evaluated[slot] = self.evaluated[i];
        }
        self.order = order;

        let mut slot = elite;
        while slot < n {
            let (pa, pb) = (self.tournament(), self.tournament());
            let recombine = self.rng.random::<f32>() < self.params.crossover;
            let second = slot + 1 < n;
            let change = if recombine { Change::Recombined } else { Change::None };
            next[slot * g..(slot + 1) * g].copy_from_slice(&self.genes[pa * g..(pa + 1) * g]);
            self.lineage.push((pa, change));
            if second {
                next[(slot + 1) * g..(slot + 2) * g].copy_from_slice(&self.genes[pb * g..(pb + 1) * g]);
                self.lineage.push((pb, change));
            }
            if recombine {
                self.recombine(&mut next, slot, pa, pb, second);
            }
            slot += 2;
        }
        self.mutate(&mut next[elite * g..]);
        self.scratch = std::mem::replace(&mut self.genes, next);
        self.scratch_fitness = std::mem::replace(&mut self.fitness, next_fitness);
        self.scratch_evaluated = std::mem::replace(&mut self.evaluated, next_evaluated);
        self.generation += 1;
    }

    /// Mutates each gene of `children` with probability `mutation`. Instead of one draw per
    /// gene, draws the gap to the next mutated gene from the geometric distribution: the same
    /// law, one random number per mutation rather than per gene.
    fn mutate(&mut self, children: &mut [f32]) {
        let p = self.params.mutation;
        if p <= 0.0 {
            return;
        }
        let g = self.n_genes;
        let log_q = (1.0 - p.min(0.999_999)).ln();
        let mut i = 0usize;
        loop {
            if p < 1.0 {
                let u: f32 = 1.0 - self.rng.random::<f32>(); // (0, 1]
                i += (u.ln() / log_q).floor() as usize;
            }
            if i >= children.len() {
                break;
            }
            let r = self.ranges[i % g];
            let v = children[i] + self.gaussian() * self.params.mutation_sigma * r.width();
            children[i] = r.confine(v);
            if let Some(l) = self.lineage.get_mut(self.params.elite + i / g) {
                l.1 = Change::Mutated;
            }
            i += 1;
        }
    }

    fn recombine(&mut self, next: &mut [f32], slot: usize, pa: usize, pb: usize, second: bool) {
        let g = self.n_genes;
        let kind = if g == 1 { Crossover::Blend } else { self.params.crossover_kind };
        match kind {
            Crossover::OnePoint => {
                let cut = self.rng.random_range(1..g);
                for k in cut..g {
                    next[slot * g + k] = self.genes[pb * g + k];
                    if second {
                        next[(slot + 1) * g + k] = self.genes[pa * g + k];
                    }
                }
            }
            Crossover::Uniform => {
                for k in 0..g {
                    if self.rng.random::<bool>() {
                        next[slot * g + k] = self.genes[pb * g + k];
                        if second {
                            next[(slot + 1) * g + k] = self.genes[pa * g + k];
                        }
                    }
                }
            }
            Crossover::Blend => {
                for s in slot..(slot + if second { 2 } else { 1 }) {
                    for k in 0..g {
                        let (a, b) = (self.genes[pa * g + k], self.genes[pb * g + k]);
                        let u = self.rng.random_range(-0.25f32..1.25);
                        next[s * g + k] = self.ranges[k].confine(a + u * (b - a));
                    }
                }
            }
        }
    }

    /// Children of the last [`Population::breed`] that crossover and mutation left equal to
    /// the parent they were copied from, bit for bit, take its fitness: for a fitness that is a
    /// function of the genes alone, the very value evaluating them again would give.
    fn inherit_unchanged(&mut self) {
        let g = self.n_genes;
        let elite = self.params.elite.min(self.params.population);
        for (slot, &(p, change)) in self.lineage.iter().enumerate().skip(elite) {
            let same = match change {
                Change::None => true,
                Change::Mutated => false,
                Change::Recombined => {
                    let (child, parent) = (&self.genes[slot * g..(slot + 1) * g], &self.scratch[p * g..(p + 1) * g]);
                    child.iter().zip(parent).all(|(a, b)| a.to_bits() == b.to_bits())
                }
            };
            if same && self.scratch_evaluated[p] {
                self.fitness[slot] = self.scratch_fitness[p];
                self.evaluated[slot] = true;
            }
        }
    }

    /// One iteration's worth of evolution: evaluate, then `generations` times breed and
    /// evaluate. Returns the index of the best individual. `fitness` must be a function of the
    /// genes alone for the length of the call (a model's error on a fixed memory): a child
    /// equal to its parent is not evaluated again.
    pub fn evolve(&mut self, generations: usize, mut fitness: impl FnMut(&[f32]) -> f32) -> usize {
        self.evaluate(&mut fitness);
        for _ in 0..generations {
            self.breed();
            self.inherit_unchanged();
            self.evaluate(&mut fitness);
        }
        self.best()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params(n: usize) -> GaParams {
        GaParams {
            population: n,
            crossover: 0.6,
            mutation: 0.06,
            mutation_sigma: 0.1,
            tournament: 2,
            elite: 2,
            crossover_kind: Crossover::Uniform,
        }
    }

    #[test]
    fn evolves_toward_a_target_and_keeps_the_elite() {
        let target = [0.3f32, -0.7, 0.1, 0.9];
        let fit = |g: &[f32]| -g.iter().zip(&target).map(|(a, b)| (a - b).powi(2)).sum::<f32>();
        let r = [GeneRange::clamped(-1.0, 1.0)];
        let mut p = Population::random(params(60), 4, &r, &r, 7);
        p.evaluate(fit);
        let first = p.fitness(p.best());
        let mut last = first;
        for _ in 0..50 {
            let b = p.evolve(1, fit);
            assert!(p.fitness(b) >= last, "elitism: best fitness never drops");
            last = p.fitness(b);
        }
        assert!(last > first * 0.05, "{first} -> {last}");
        assert_eq!(p.generation(), 50);
    }

    #[test]
    fn same_seed_same_population_bit_for_bit_and_serde_resumes() {
        let fit = |g: &[f32]| g.iter().sum::<f32>();
        let r = [GeneRange::circular(0.0, std::f32::consts::TAU)];
        let mut a = Population::random(params(30), 6, &r, &r, 42);
        let mut b = Population::random(params(30), 6, &r, &r, 42);
        a.evolve(5, fit);
        b.evolve(5, fit);
        assert_eq!(a.all_genes(), b.all_genes());
        let saved = bincode::serde::encode_to_vec(&a, bincode::config::standard()).unwrap();
        let (mut c, _): (Population, _) =
            bincode::serde::decode_from_slice(&saved, bincode::config::standard()).unwrap();
        a.evolve(3, fit);
        c.evolve(3, fit);
        assert_eq!(a.all_genes(), c.all_genes(), "a restored population continues identically");
        assert!(a.all_genes().iter().all(|&v| (0.0..std::f32::consts::TAU).contains(&v)));
    }

    #[test]
    fn the_mutation_rate_is_the_configured_one() {
        let mut prm = params(1000);
        prm.crossover = 0.0;
        prm.elite = 0;
        prm.mutation = 0.02;
        let r = [GeneRange::clamped(-1.0, 1.0)];
        let mut p = Population::random(prm, 50, &r, &r, 3);
        p.evaluate(|_| 0.0);
        let mut children = vec![0.0f32; 1000 * 50];
        p.mutate(&mut children);
        let rate = children.iter().filter(|&&v| v != 0.0).count() as f32 / children.len() as f32;
        assert!((rate - 0.02).abs() < 0.003, "mutation rate {rate}");
    }

    #[test]
    fn immigrants_replace_the_least_fit_and_leave_the_best() {
        let mut p =
            Population::random(params(10), 3, &[GeneRange::clamped(0.0, 0.001)], &[GeneRange::clamped(0.0, 1.0)], 4);
        p.evaluate(|x| -x.iter().sum::<f32>());
        let fit: Vec<f32> = (0..10).map(|i| p.fitness(i)).collect();
        let mut worst: Vec<usize> = (0..10).collect();
        worst.sort_by(|&a, &b| fit[a].total_cmp(&fit[b]));
        let before = p.clone();
        p.immigrate(3);
        for (rank, &i) in worst.iter().enumerate() {
            let moved = p.individual(i) != before.individual(i);
            assert_eq!(moved, rank < 3, "individual {i} (rank {rank} from the worst)");
            if moved {
                // From the whole bound, not the narrow initial range.
                assert!(p.individual(i).iter().any(|&x| x > 0.001) && p.individual(i).iter().all(|&x| x < 1.0));
                assert!(p.first_unevaluated().is_some());
            }
        }
        assert_eq!(p.best(), before.best(), "the best stays");
    }

    #[test]
    fn implants_replace_the_least_fit_confined_to_the_bounds() {
        let mut p =
            Population::random(params(10), 2, &[GeneRange::clamped(0.0, 1.0)], &[GeneRange::clamped(0.0, 1.0)], 4);
        p.evaluate(|x| -x.iter().sum::<f32>());
        let fit: Vec<f32> = (0..10).map(|i| p.fitness(i)).collect();
        let mut worst: Vec<usize> = (0..10).collect();
        worst.sort_by(|&a, &b| fit[a].total_cmp(&fit[b]));
        let best = p.individual(p.best()).to_vec();
        p.implant(&[&[0.25, 0.5], &[2.0, -1.0]]);
        assert_eq!(p.individual(worst[0]), [0.25, 0.5]);
        assert_eq!(p.individual(worst[1]), [1.0, 0.0], "clamped into the bounds");
        assert!(p.first_unevaluated().is_some());
        assert_eq!(p.individual(p.best()), best, "the rest stay");
    }

    #[test]
    fn a_nan_fitness_ranks_last() {
        let r = [GeneRange::clamped(-1.0, 1.0)];
        let mut p = Population::random(params(4), 1, &r, &r, 1);
        let mut calls = 0;
        p.evaluate(|_| {
            calls += 1;
            if calls == 1 {
                f32::NAN
            } else {
                1.0
            }
        });
        assert_eq!(p.fitness(0), f32::NEG_INFINITY);
        assert_ne!(p.best(), 0);
    }
}
