//! Small feed-forward networks whose weights are one flat gene vector (Sec. 4.2: "57 genes
//! corresponding to the weights and bias of the 7-4-4-1 neural network").
//!
//! Layout of the gene vector: layer after layer; within a layer, neuron after neuron; each
//! neuron is its bias followed by one weight per input. Hidden layers use `tanh`; the output
//! layer is linear, so a model can predict any range of sensed values.
//!
//! Evaluation is batched over the whole short-term memory in a feature-major layout: for
//! each neuron, one pass over all samples, so the innermost loop runs over the samples and the
//! compiler vectorises it. A [`BatchEvaluator`] owns its scratch buffers: evaluating a model
//! allocates nothing.

use std::fmt;

/// Layer sizes, inputs first and outputs last, e.g. `[7, 4, 4, 1]`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Topology {
    layers: Vec<usize>,
}

/// Layer sizes that make no network.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum TopologyError {
    /// Fewer than an input and an output layer.
    TooFewLayers(Vec<usize>),
    /// A layer without neurons.
    EmptyLayer(Vec<usize>),
}

impl fmt::Display for TopologyError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::TooFewLayers(l) => write!(f, "a network needs an input and an output layer, got {l:?}"),
            Self::EmptyLayer(l) => write!(f, "every layer needs at least one neuron, got {l:?}"),
        }
    }
}
impl std::error::Error for TopologyError {}

impl Topology {
    pub fn new(layers: &[usize]) -> Result<Self, TopologyError> {
        if layers.len() < 2 {
            return Err(TopologyError::TooFewLayers(layers.to_vec()));
        }
        if layers.contains(&0) {
            return Err(TopologyError::EmptyLayer(layers.to_vec()));
        }
        Ok(Self { layers: layers.to_vec() })
    }
    pub fn layers(&self) -> &[usize] {
        &self.layers
    }
    pub fn inputs(&self) -> usize {
        self.layers[0]
    }
    pub fn outputs(&self) -> usize {
        self.layers[self.layers.len() - 1]
    }
    /// Weights and biases, i.e. the number of genes.
    pub fn n_weights(&self) -> usize {
        mdb_wire::messages::network_weights(&self.layers)
    }
    fn widest(&self) -> usize {
        self.layers.iter().copied().max().unwrap_or(1)
    }
}

/// `tanh` as a clamped [7/6] Padé approximant (max. abs. error ≈ 1e-4, at the clamp).
/// Branch-free, so it vectorises; and it is ours, so every process and build computes the
/// same bits.
#[inline(always)]
pub fn tanh(x: f32) -> f32 {
    let x = x.clamp(-4.97, 4.97);
    let x2 = x * x;
    let p = x * (135135.0 + x2 * (17325.0 + x2 * (378.0 + x2)));
    let q = 135135.0 + x2 * (62370.0 + x2 * (3150.0 + x2 * 28.0));
    (p / q).clamp(-1.0, 1.0)
}

/// Samples per block of the batched kernels: a block's accumulators stay in registers.
pub const LANES: usize = 8;

/// `n` rounded up to whole [`LANES`] blocks: the stride of feature-major batches.
pub fn stride(n: usize) -> usize {
    n.div_ceil(LANES) * LANES
}

/// Samples in feature-major order: `inputs[f * stride(n) + s]` is feature `f` of sample `s`;
/// the padding samples are zero and never counted. A resample keeps each distinct sample once,
/// with how many times it counts: the network runs once per distinct sample.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Dataset {
    n: usize,
    n_inputs: usize,
    n_targets: usize,
    inputs: Vec<f32>,
    targets: Vec<f32>,
    /// How many times each sample counts (empty: once each).
    counts: Vec<usize>,
    /// The samples counted: `n`, or the sum of `counts`.
    counted: usize,
}

impl Dataset {
    pub fn new(n_inputs: usize, n_targets: usize) -> Self {
        Self { n: 0, n_inputs, n_targets, inputs: Vec::new(), targets: Vec::new(), counts: Vec::new(), counted: 0 }
    }
    /// Rebuilds from sample-major rows (reusing the buffers).
    pub fn fill<'a>(&mut self, rows: impl IntoIterator<Item = (&'a [f32], &'a [f32])>) {
        let rows: Vec<_> = rows.into_iter().collect();
        self.counts.clear();
        self.counted = rows.len();
        self.store(&rows);
    }
    /// Rebuilds from sample-major rows each counted the given number of times: the same error
    /// as [`Dataset::fill`] with each row repeated that many times in a row, to the bit.
    pub fn fill_counted<'a>(&mut self, rows: impl IntoIterator<Item = (&'a [f32], &'a [f32], usize)>) {
        let (rows, counts): (Vec<_>, Vec<usize>) =
            rows.into_iter().filter(|r| r.2 > 0).map(|(x, y, c)| ((x, y), c)).unzip();
        self.counted = counts.iter().sum();
        self.counts = counts;
        self.store(&rows);
    }
    fn store(&mut self, rows: &[(&[f32], &[f32])]) {
        self.n = rows.len();
        let st = stride(self.n);
        self.inputs.clear();
        self.inputs.resize(st * self.n_inputs, 0.0);
        self.targets.clear();
        self.targets.resize(st * self.n_targets, 0.0);
        for (s, (x, y)) in rows.iter().enumerate() {
            for (f, v) in x.iter().take(self.n_inputs).enumerate() {
                self.inputs[f * st + s] = *v;
            }
            for (f, v) in y.iter().take(self.n_targets).enumerate() {
                self.targets[f * st + s] = *v;
            }
        }
    }
    /// The samples counted (a resample's repeats included).
    pub fn len(&self) -> usize {
        self.counted
    }
    pub fn is_empty(&self) -> bool {
        self.counted == 0
    }
    pub fn n_inputs(&self) -> usize {
        self.n_inputs
    }
    pub fn inputs(&self) -> &[f32] {
        &self.inputs
    }
    pub fn targets(&self) -> &[f32] {
        &self.targets
    }
}

/// Scratch space for batched forward passes.
#[derive(Debug, Clone, Default)]
pub struct BatchEvaluator {
    a: Vec<f32>,
    b: Vec<f32>,
}

impl BatchEvaluator {
    pub fn new() -> Self {
        Self::default()
    }

    /// Runs the network on `n` samples given feature-major in `inputs` with stride
    /// [`stride`]`(n)`; returns the outputs, feature-major with the same stride
    /// (`out[o * stride(n) + s]`).
    pub fn forward(&mut self, topo: &Topology, weights: &[f32], inputs: &[f32], n: usize) -> &[f32] {
        let st = stride(n);
        assert_eq!(weights.len(), topo.n_weights(), "weights do not fit the topology");
        assert!(inputs.len() >= topo.inputs() * st, "inputs must hold stride(n) samples per feature");
        let cap = topo.widest() * st;
        if self.a.len() < cap {
            self.a.resize(cap, 0.0);
            self.b.resize(cap, 0.0);
        }
        let in_a = forward_layers_dispatch(&topo.layers, weights, inputs, st, &mut self.a, &mut self.b);
        let out = if in_a { &self.a } else { &self.b };
        &out[..topo.outputs() * st]
    }

    /// Mean squared error of the network over the dataset, averaged over samples and outputs.
    /// An empty dataset has error 0.
    pub fn mse(&mut self, topo: &Topology, weights: &[f32], data: &Dataset) -> f32 {
        if data.counted == 0 {
            return 0.0;
        }
        let (n, st) = (data.n, stride(data.n));
        let out = self.forward(topo, weights, &data.inputs, n);
        let mut sum = 0.0f32;
        for o in 0..data.n_targets {
            let pairs = out[o * st..o * st + n].iter().zip(&data.targets[o * st..o * st + n]);
            if data.counts.is_empty() {
                for (p, t) in pairs {
                    let d = p - t;
                    sum += d * d;
                }
            } else {
                for ((p, t), &c) in pairs.zip(&data.counts) {
                    let d = p - t;
                    for _ in 0..c {
                        sum += d * d;
                    }
                }
            }
        }
        sum / (data.counted * data.n_targets) as f32
    }
}

/// The layers of a forward pass over `st`-strided samples (see [`BatchEvaluator::forward`]);
/// returns whether the output ended in `a` (else in `b`).
#[inline(always)]
fn forward_layers(layers: &[usize], weights: &[f32], inputs: &[f32], st: usize, a: &mut [f32], b: &mut [f32]) -> bool {
    let last = layers.len() - 2;
    let mut w = weights;
    let (mut src, mut dst) = (a, b);
    for (l, pair) in layers.windows(2).enumerate() {
        let (n_in, n_out) = (pair[0], pair[1]);
        for j in 0..n_out {
            let (neuron, rest) = w.split_at(n_in + 1);
            w = rest;
            let (bias, wj) = (neuron[0], &neuron[1..]);
            let x: &[f32] = if l == 0 { &inputs[..n_in * st] } else { &src[..n_in * st] };
            for (blk, out) in dst[j * st..(j + 1) * st].chunks_exact_mut(LANES).enumerate() {
                // One block of samples: the accumulators live in registers across inputs.
                let mut acc = [bias; LANES];
                for (i, &wi) in wj.iter().enumerate() {
                    let xi = &x[i * st + blk * LANES..][..LANES];
                    for k in 0..LANES {
                        acc[k] += wi * xi[k];
                    }
                }
                if l != last {
                    for a in &mut acc {
                        *a = tanh(*a);
                    }
                }
                out.copy_from_slice(&acc);
            }
        }
        std::mem::swap(&mut src, &mut dst);
    }
    // The first layer writes into `b`, the next into `a`, and so on.
    (layers.len() - 1).is_multiple_of(2)
}

/// The weights of a network of two hidden layers, layer by layer (see [`Topology`] for the
/// layout), for the SIMD kernels.
#[cfg(target_arch = "x86_64")]
fn two_hidden_weights<const NI: usize, const H1: usize, const H2: usize, const NO: usize>(
    weights: &[f32],
) -> (&[f32], &[f32], &[f32]) {
    let (w1, rest) = weights.split_at(H1 * (NI + 1));
    let (w2, w3) = rest.split_at(H2 * (H1 + 1));
    assert!(w3.len() == NO * (H2 + 1), "weights do not fit the topology");
    (w1, w2, w3)
}

/// [`forward_layers`] compiled for AVX2 where the CPU has it: the same operations in the same
/// order, eight lanes at once instead of four (no fused multiply-add: the bits are the same
/// as the baseline build's on every machine).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn forward_layers_avx2(
    layers: &[usize],
    weights: &[f32],
    inputs: &[f32],
    st: usize,
    a: &mut [f32],
    b: &mut [f32],
) -> bool {
    forward_layers(layers, weights, inputs, st, a, b)
}

/// The AVX2 kernels of the networks the shipped experiments use: a block of eight samples
/// goes through the whole network in registers. Each lane does exactly what
/// [`forward_layers`] does for its sample, in the same order (the bias, then each input's
/// product added in turn, no fused multiply-add, then [`tanh`] term by term), so the bits are
/// the same.
#[cfg(target_arch = "x86_64")]
mod avx2 {
    use super::LANES;
    use std::arch::x86_64::*;

    // Every function here carries the target feature itself, and none takes a closure: a
    // helper compiled without AVX2 cannot inline the intrinsics, and each becomes a call (a
    // build with other codegen units once ran thirty times slower so).

    /// [`super::tanh`] on eight lanes. `max(lo, x)` and `min(hi, x)` return `x` when it is
    /// NaN, as `f32::clamp` does.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn tanh(x: __m256) -> __m256 {
        let x = _mm256_min_ps(_mm256_set1_ps(4.97), _mm256_max_ps(_mm256_set1_ps(-4.97), x));
        let x2 = _mm256_mul_ps(x, x);
        let p = _mm256_mul_ps(
            x,
            _mm256_add_ps(
                _mm256_set1_ps(135135.0),
                _mm256_mul_ps(
                    x2,
                    _mm256_add_ps(_mm256_set1_ps(17325.0), _mm256_mul_ps(x2, _mm256_add_ps(_mm256_set1_ps(378.0), x2))),
                ),
            ),
        );
        let q = _mm256_add_ps(
            _mm256_set1_ps(135135.0),
            _mm256_mul_ps(
                x2,
                _mm256_add_ps(
                    _mm256_set1_ps(62370.0),
                    _mm256_mul_ps(x2, _mm256_add_ps(_mm256_set1_ps(3150.0), _mm256_mul_ps(x2, _mm256_set1_ps(28.0)))),
                ),
            ),
        );
        _mm256_min_ps(_mm256_set1_ps(1.0), _mm256_max_ps(_mm256_set1_ps(-1.0), _mm256_div_ps(p, q)))
    }

    /// One layer of `NO` neurons over `NI` inputs, `tanh` if `hidden`.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn dense<const NI: usize, const NO: usize>(w: &[f32], x: &[__m256; NI], hidden: bool) -> [__m256; NO] {
        let mut out = [_mm256_setzero_ps(); NO];
        for (j, o) in out.iter_mut().enumerate() {
            let neuron = &w[j * (NI + 1)..(j + 1) * (NI + 1)];
            let mut acc = _mm256_set1_ps(neuron[0]);
            for (xi, &wi) in x.iter().zip(&neuron[1..]) {
                acc = _mm256_add_ps(acc, _mm256_mul_ps(_mm256_set1_ps(wi), *xi));
            }
            *o = if hidden { tanh(acc) } else { acc };
        }
        out
    }

    /// A network of two hidden layers, `st`-strided samples in, the outputs to `out` with the
    /// same stride.
    ///
    /// # Safety
    /// The CPU must have AVX2.
    #[target_feature(enable = "avx2")]
    pub unsafe fn two_hidden<const NI: usize, const H1: usize, const H2: usize, const NO: usize>(
        weights: &[f32],
        inputs: &[f32],
        st: usize,
        out: &mut [f32],
    ) {
        let (w1, w2, w3) = super::two_hidden_weights::<NI, H1, H2, NO>(weights);
        assert!(inputs.len() >= NI * st && out.len() >= NO * st);
        for at in (0..st).step_by(LANES) {
            let mut x = [_mm256_setzero_ps(); NI];
            for (i, xi) in x.iter_mut().enumerate() {
                *xi = _mm256_loadu_ps(inputs[i * st + at..][..LANES].as_ptr());
            }
            let h1 = dense::<NI, H1>(w1, &x, true);
            let h2 = dense::<H1, H2>(w2, &h1, true);
            let y = dense::<H2, NO>(w3, &h2, false);
            for (o, yo) in y.iter().enumerate() {
                _mm256_storeu_ps(out[o * st + at..][..LANES].as_mut_ptr(), *yo);
            }
        }
    }
}

/// The 7-4-4-1 kernel of [`avx2`] on sixteen lanes, two blocks of them at a time (so that one
/// block's chain of dependent operations fills the other's waits): the same operations on
/// each lane in the same order, so the same bits. What is left of the stride at the end, 16
/// or 8 samples, is one block, loaded and stored under a mask.
#[cfg(target_arch = "x86_64")]
mod avx512 {
    use std::arch::x86_64::*;

    // As in `avx2`: the target feature on every function that touches an intrinsic.

    /// [`super::tanh`] on `B` blocks of sixteen lanes (`max(lo, x)` and `min(hi, x)` return `x`
    /// when it is NaN).
    #[inline]
    #[target_feature(enable = "avx512f")]
    fn tanh<const B: usize>(v: [__m512; B]) -> [__m512; B] {
        let mut out = v;
        for o in &mut out {
            let x = _mm512_min_ps(_mm512_set1_ps(4.97), _mm512_max_ps(_mm512_set1_ps(-4.97), *o));
            let x2 = _mm512_mul_ps(x, x);
            let p = _mm512_mul_ps(
                x,
                _mm512_add_ps(
                    _mm512_set1_ps(135135.0),
                    _mm512_mul_ps(
                        x2,
                        _mm512_add_ps(
                            _mm512_set1_ps(17325.0),
                            _mm512_mul_ps(x2, _mm512_add_ps(_mm512_set1_ps(378.0), x2)),
                        ),
                    ),
                ),
            );
            let q = _mm512_add_ps(
                _mm512_set1_ps(135135.0),
                _mm512_mul_ps(
                    x2,
                    _mm512_add_ps(
                        _mm512_set1_ps(62370.0),
                        _mm512_mul_ps(
                            x2,
                            _mm512_add_ps(_mm512_set1_ps(3150.0), _mm512_mul_ps(x2, _mm512_set1_ps(28.0))),
                        ),
                    ),
                ),
            );
            *o = _mm512_min_ps(_mm512_set1_ps(1.0), _mm512_max_ps(_mm512_set1_ps(-1.0), _mm512_div_ps(p, q)));
        }
        out
    }

    /// One layer of `NO` neurons over `NI` inputs on `B` blocks, `tanh` if `hidden`.
    #[inline]
    #[target_feature(enable = "avx512f")]
    fn dense<const NI: usize, const NO: usize, const B: usize>(
        w: &[f32],
        x: &[[__m512; B]; NI],
        hidden: bool,
    ) -> [[__m512; B]; NO] {
        let mut out = [[_mm512_setzero_ps(); B]; NO];
        for (j, o) in out.iter_mut().enumerate() {
            let neuron = &w[j * (NI + 1)..(j + 1) * (NI + 1)];
            let mut acc = [_mm512_set1_ps(neuron[0]); B];
            for (xi, &wi) in x.iter().zip(&neuron[1..]) {
                let wv = _mm512_set1_ps(wi);
                for (a, xb) in acc.iter_mut().zip(xi) {
                    *a = _mm512_add_ps(*a, _mm512_mul_ps(wv, *xb));
                }
            }
            *o = if hidden { tanh(acc) } else { acc };
        }
        out
    }

    /// `B` blocks of sixteen samples from `at` on (the last one under `last`), through the
    /// network, to `out`.
    #[inline]
    #[target_feature(enable = "avx512f")]
    #[allow(clippy::too_many_arguments)]
    unsafe fn blocks<const NI: usize, const H1: usize, const H2: usize, const NO: usize, const B: usize>(
        (w1, w2, w3): (&[f32], &[f32], &[f32]),
        inputs: &[f32],
        st: usize,
        at: usize,
        last: __mmask16,
        out: &mut [f32],
    ) {
        let mask = |b: usize| if b + 1 == B { last } else { 0xffff };
        let mut x = [[_mm512_setzero_ps(); B]; NI];
        for (i, xi) in x.iter_mut().enumerate() {
            for (b, xb) in xi.iter_mut().enumerate() {
                // SAFETY: the caller's masks keep every lane read within `inputs`.
                *xb = unsafe { _mm512_maskz_loadu_ps(mask(b), inputs.as_ptr().add(i * st + at + 16 * b)) };
            }
        }
        let h1 = dense::<NI, H1, B>(w1, &x, true);
        let h2 = dense::<H1, H2, B>(w2, &h1, true);
        let y = dense::<H2, NO, B>(w3, &h2, false);
        for (o, yo) in y.iter().enumerate() {
            for (b, yb) in yo.iter().enumerate() {
                // SAFETY: as for the loads, within `out`.
                unsafe { _mm512_mask_storeu_ps(out.as_mut_ptr().add(o * st + at + 16 * b), mask(b), *yb) };
            }
        }
    }

    /// A network of two hidden layers, `st`-strided samples in (`st` a multiple of eight), the
    /// outputs to `out` with the same stride.
    ///
    /// # Safety
    /// The CPU must have AVX-512F.
    #[target_feature(enable = "avx512f")]
    pub unsafe fn two_hidden<const NI: usize, const H1: usize, const H2: usize, const NO: usize>(
        weights: &[f32],
        inputs: &[f32],
        st: usize,
        out: &mut [f32],
    ) {
        let w = super::two_hidden_weights::<NI, H1, H2, NO>(weights);
        assert!(inputs.len() >= NI * st && out.len() >= NO * st && st.is_multiple_of(super::LANES));
        let mut at = 0;
        // SAFETY (each call): the blocks lie within the stride, the last under its mask.
        while at + 32 <= st {
            unsafe { blocks::<NI, H1, H2, NO, 2>(w, inputs, st, at, 0xffff, out) };
            at += 32;
        }
        let rest = st - at;
        let last = if rest.is_multiple_of(16) { 0xffff } else { 0x00ff };
        match rest.div_ceil(16) {
            0 => {}
            1 => unsafe { blocks::<NI, H1, H2, NO, 1>(w, inputs, st, at, last, out) },
            _ => unsafe { blocks::<NI, H1, H2, NO, 2>(w, inputs, st, at, last, out) },
        }
    }
}

fn forward_layers_dispatch(
    layers: &[usize],
    weights: &[f32],
    inputs: &[f32],
    st: usize,
    a: &mut [f32],
    b: &mut [f32],
) -> bool {
    #[cfg(target_arch = "x86_64")]
    if layers == [7, 4, 4, 1] && std::is_x86_feature_detected!("avx512f") {
        // SAFETY: the CPU has AVX-512F, checked just above.
        unsafe { avx512::two_hidden::<7, 4, 4, 1>(weights, inputs, st, a) };
        return true;
    }
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2, checked just above.
        unsafe {
            match layers {
                [7, 4, 4, 1] => avx2::two_hidden::<7, 4, 4, 1>(weights, inputs, st, a),
                _ => return forward_layers_avx2(layers, weights, inputs, st, a, b),
            }
        }
        return true;
    }
    forward_layers(layers, weights, inputs, st, a, b)
}

/// Independent chains of multiply-adds, computed as the network kernels compute theirs: eight
/// lanes, a multiply then an add (no fused multiply-add), twelve chains in registers so that
/// nothing waits. [`PEAK_MADDS_PER_ROUND`] a round. `orchestrator bench` times it: what this
/// core sustains, which a model evolver's arithmetic is divided by.
pub fn madd_chains(rounds: usize) -> f32 {
    #[inline(always)]
    fn run(rounds: usize) -> f32 {
        let (m, a) = (std::hint::black_box(0.999_9f32), std::hint::black_box(1e-4f32));
        let mut acc = [[1.0f32; LANES]; PEAK_CHAINS];
        for _ in 0..rounds {
            for chain in &mut acc {
                for v in chain.iter_mut() {
                    *v = *v * m + a;
                }
            }
        }
        acc.iter().flatten().sum()
    }
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn run_avx2(rounds: usize) -> f32 {
        run(rounds)
    }
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2, checked just above.
        return unsafe { run_avx2(rounds) };
    }
    run(rounds)
}

const PEAK_CHAINS: usize = 12;
/// The multiply-adds of one round of [`madd_chains`].
pub const PEAK_MADDS_PER_ROUND: usize = PEAK_CHAINS * LANES;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn topology_counts_the_papers_gene_numbers() {
        assert_eq!(Topology::new(&[7, 4, 4, 1]).unwrap().n_weights(), 57);
        assert_eq!(Topology::new(&[3, 4, 4, 2]).unwrap().n_weights(), 46);
        assert_eq!(Topology::new(&[2, 3, 3, 1]).unwrap().n_weights(), 25);
        assert!(Topology::new(&[3]).is_err());
        assert!(Topology::new(&[3, 0, 1]).is_err());
    }

    #[test]
    fn fast_tanh_matches_std() {
        let mut worst = 0.0f32;
        for i in -1000..=1000 {
            let x = i as f32 / 100.0;
            worst = worst.max((tanh(x) - x.tanh()).abs());
        }
        assert!(worst < 2e-4, "worst error {worst}");
    }

    #[test]
    fn forward_pass_equals_hand_computation() {
        // 2-2-1: h_j = tanh(b_j + w_j0 x0 + w_j1 x1); y = c + v0 h0 + v1 h1.
        let topo = Topology::new(&[2, 2, 1]).unwrap();
        let w = [0.1, 0.5, -0.3, -0.2, 0.8, 0.4, 0.05, 1.5, -2.0];
        let (x0, x1) = (0.7f32, -1.2f32);
        let h0 = (0.1f32 + 0.5 * x0 - 0.3 * x1).tanh();
        let h1 = (-0.2f32 + 0.8 * x0 + 0.4 * x1).tanh();
        let y = 0.05 + 1.5 * h0 - 2.0 * h1;
        // y by hand: h0 = tanh(0.81) = 0.66959..., h1 = tanh(-0.12) = -0.11943..., y ≈ 1.2933
        assert!((y - 1.2933).abs() < 1e-3);
        let mut ev = BatchEvaluator::new();
        let mut input = [0.0; 2 * LANES];
        input[0] = x0;
        input[LANES] = x1;
        let out = ev.forward(&topo, &w, &input, 1);
        assert!((out[0] - y).abs() < 1e-5, "{} vs {y}", out[0]);
    }

    /// The kernel this CPU runs (AVX-512, AVX2 or portable) gives the portable code's bits, for
    /// every length of a batch (whole blocks, a masked tail), weights that saturate `tanh`, and
    /// a NaN input (it stays in its own sample).
    #[test]
    fn the_dispatched_kernel_gives_the_portable_bits() {
        let topo = Topology::new(&[7, 4, 4, 1]).unwrap();
        let mut x = 0x2545_f491_4f6c_dd1du64;
        let mut rnd = move |scale: f32| {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            ((x >> 40) as f32 / (1u64 << 24) as f32 - 0.5) * 2.0 * scale
        };
        let mut ev = BatchEvaluator::new();
        for n in 1..=100 {
            let st = stride(n);
            let w: Vec<f32> = (0..57).map(|i| rnd(if i % 5 == 0 { 5.0 } else { 1.5 })).collect();
            let mut inputs: Vec<f32> = (0..7 * st).map(|_| rnd(3.0)).collect();
            if n == 37 {
                inputs[3 * st + 20] = f32::NAN;
            }
            let fast = ev.forward(&topo, &w, &inputs, n).to_vec();
            let (mut a, mut b) = (vec![0.0; 4 * st], vec![0.0; 4 * st]);
            let in_a = forward_layers(topo.layers(), &w, &inputs, st, &mut a, &mut b);
            let slow = if in_a { &a[..st] } else { &b[..st] };
            for s in 0..n {
                assert_eq!(fast[s].to_bits(), slow[s].to_bits(), "n {n}, sample {s}: {} vs {}", fast[s], slow[s]);
            }
            if n == 37 {
                assert!(fast[20].is_nan() && fast[19].is_finite() && fast[21].is_finite());
            }
        }
    }

    #[test]
    fn batch_equals_one_sample_at_a_time_and_mse_is_mean() {
        let topo = Topology::new(&[3, 4, 2]).unwrap();
        let w: Vec<f32> = (0..topo.n_weights()).map(|i| ((i * 37 % 11) as f32 - 5.0) / 7.0).collect();
        let rows: Vec<(Vec<f32>, Vec<f32>)> =
            (0..5).map(|s| (vec![s as f32 * 0.1, 1.0 - s as f32 * 0.3, 0.5], vec![0.2 * s as f32, -0.1])).collect();
        let mut data = Dataset::new(3, 2);
        data.fill(rows.iter().map(|(x, y)| (x.as_slice(), y.as_slice())));
        let mut ev = BatchEvaluator::new();
        let batch = ev.forward(&topo, &w, data.inputs(), 5).to_vec();
        let mut sq = 0.0;
        for (s, (x, y)) in rows.iter().enumerate() {
            let mut one_in = vec![0.0; 3 * LANES];
            for (f, v) in x.iter().enumerate() {
                one_in[f * LANES] = *v;
            }
            let one = ev.forward(&topo, &w, &one_in, 1).to_vec();
            for o in 0..2 {
                assert!((one[o * LANES] - batch[o * LANES + s]).abs() < 1e-6);
                sq += (one[o * LANES] - y[o]).powi(2);
            }
        }
        assert!((ev.mse(&topo, &w, &data) - sq / 10.0).abs() < 1e-6);
    }
}
