//! The context pass and the per-token step of the trained Transformer in plain `f32` loops,
//! for generation.
//!
//! Why not burn: a generation step feeds one token per row of a small batch (4-32 rows, 64
//! wide) through three blocks, some seventy tensor operations of a few hundred numbers each.
//! In burn each of them allocates and dispatches, and the key/value cache is concatenated
//! anew at every token; measured with `perf` on the default pipeline, that overhead (with the
//! GELU's `erff`) took more of the step's time than the arithmetic. Here the weights are read
//! out of the burn module once per rollout ([`DecodeWeights`]), the cache grows in place
//! ([`DecodeCache`]) and a step is a handful of loops, compiled a second time for AVX2 + FMA
//! and picked at run time. The arithmetic is burn's up to rounding: the same layer norm, the
//! GELU with an `erf` within 5e-7 of the correctly rounded one ([`erf`]), the softmax over
//! the unmasked keys with an `exp` within 3e-7 relative ([`exp`]). Training, the time
//! predictor and the reference stay in burn:
//! [`super::model::TrajectoryTransformer::prefill`] and
//! [`super::model::TrajectoryTransformer::step`], which this module is tested against.

use std::ops::Range;
use std::sync::Arc;

use burn::nn::{LayerNorm, Linear};
use burn::prelude::*;

use super::features::ContextBatch;

/// The epsilon of every layer norm of the generator (burn's default, set explicitly in
/// [`super::model::GeneratorConfig::init`] so that the two cannot drift apart).
pub const LAYER_NORM_EPSILON: f64 = 1e-5;

/// A tensor's values as `f32`, in order (a copy when they already are `f32`, which is what
/// makes reading a model's weights out per rollout cheap).
pub(crate) fn values<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    let data = t.into_data().convert::<f32>();
    match data.try_to_vec::<f32>() {
        Ok(v) => v,
        Err(_) => data.iter::<f32>().collect(),
    }
}

/// A linear layer: `y = x W + b`, `W` row-major `[input, output]` as burn stores it.
#[derive(Clone, Debug)]
pub(crate) struct Dense {
    w: Vec<f32>,
    b: Vec<f32>,
    input: usize,
    output: usize,
}

impl Dense {
    pub(crate) fn from_linear(l: &Linear) -> Self {
        let [input, output] = l.weight.dims();
        let b = l
            .bias
            .as_ref()
            .map_or_else(|| vec![0.0; output], |b| values(b.val()));
        Dense {
            w: values(l.weight.val()),
            b,
            input,
            output,
        }
    }

    /// `rows` inputs of `self.input` values each into `out` (`rows * self.output` values).
    /// Blocks of [`LANES`] outputs are summed in a fixed-size accumulator, which the compiler
    /// keeps in vector registers over the whole input row; `FUSED` uses fused multiply-adds
    /// (only where the CPU has them, see [`DecodeWeights::step`]). Rows go two at a time, so
    /// that each block of weights loaded serves both (measured: 6% less planning time for the
    /// default pipeline on 9x9 maps; four rows at a time was no faster); every output is summed
    /// in the same order as one row alone, so the result does not depend on the batch.
    #[inline(always)]
    fn apply<const FUSED: bool>(&self, x: &[f32], rows: usize, out: &mut Vec<f32>) {
        let (input, output) = (self.input, self.output);
        out.clear();
        out.resize(rows * output, 0.0);
        let mut r = 0;
        while r + 2 <= rows {
            let x0 = &x[r * input..(r + 1) * input];
            let x1 = &x[(r + 1) * input..(r + 2) * input];
            let (y0, y1) = out[r * output..(r + 2) * output].split_at_mut(output);
            let mut c = 0;
            while c + LANES <= output {
                let mut a0 = [0.0f32; LANES];
                a0.copy_from_slice(&self.b[c..c + LANES]);
                let mut a1 = a0;
                for (i, (&u, &v)) in x0.iter().zip(x1).enumerate() {
                    let w = &self.w[i * output + c..i * output + c + LANES];
                    for ((s0, s1), &wi) in a0.iter_mut().zip(a1.iter_mut()).zip(w) {
                        *s0 = madd::<FUSED>(u, wi, *s0);
                        *s1 = madd::<FUSED>(v, wi, *s1);
                    }
                }
                y0[c..c + LANES].copy_from_slice(&a0);
                y1[c..c + LANES].copy_from_slice(&a1);
                c += LANES;
            }
            self.tail::<FUSED>(x0, c, y0);
            self.tail::<FUSED>(x1, c, y1);
            r += 2;
        }
        if r < rows {
            let xr = &x[r * input..(r + 1) * input];
            let yr = &mut out[r * output..(r + 1) * output];
            let mut c = 0;
            // One row alone: twice the outputs at a time, so that as many sums are in flight
            // as with two rows (each output's sum is the same either way).
            while c + 2 * LANES <= output {
                self.block::<FUSED, { 2 * LANES }>(xr, c, yr);
                c += 2 * LANES;
            }
            while c + LANES <= output {
                self.block::<FUSED, LANES>(xr, c, yr);
                c += LANES;
            }
            self.tail::<FUSED>(xr, c, yr);
        }
    }

    /// Outputs `c..c + W` of one row, summed in a fixed-size accumulator.
    #[inline(always)]
    fn block<const FUSED: bool, const W: usize>(&self, xr: &[f32], c: usize, yr: &mut [f32]) {
        let output = self.output;
        let mut acc = [0.0f32; W];
        acc.copy_from_slice(&self.b[c..c + W]);
        for (i, &a) in xr.iter().enumerate() {
            let w = &self.w[i * output + c..i * output + c + W];
            for (s, &wi) in acc.iter_mut().zip(w) {
                *s = madd::<FUSED>(a, wi, *s);
            }
        }
        yr[c..c + W].copy_from_slice(&acc);
    }

    /// The outputs from `from` on (fewer than [`LANES`]) of one row: eight at a time (one
    /// vector register; the head's eight offsets), the rest one at a time.
    #[inline(always)]
    fn tail<const FUSED: bool>(&self, xr: &[f32], mut from: usize, yr: &mut [f32]) {
        let output = self.output;
        while from + 8 <= output {
            self.block::<FUSED, 8>(xr, from, yr);
            from += 8;
        }
        for (o, y) in yr.iter_mut().enumerate().skip(from) {
            let mut s = self.b[o];
            for (i, &a) in xr.iter().enumerate() {
                s = madd::<FUSED>(a, self.w[i * output + o], s);
            }
            *y = s;
        }
    }
}

/// Outputs summed together in [`Dense::apply`]: four 8-wide vector registers.
const LANES: usize = 32;

/// `a . b`, summed in eight lanes (one vector register) and then across them: the attention
/// score's arithmetic, which [`scores_into`] does for eight keys at a time (this one is the
/// tests' reference).
#[cfg(test)]
#[inline(always)]
fn dot<const FUSED: bool>(a: &[f32], b: &[f32]) -> f32 {
    let mut acc = [0.0f32; 8];
    let (ca, cb) = (a.chunks_exact(8), b.chunks_exact(8));
    let tail: f32 = ca
        .remainder()
        .iter()
        .zip(cb.remainder())
        .map(|(x, y)| x * y)
        .sum();
    for (x, y) in ca.zip(cb) {
        for l in 0..8 {
            acc[l] = madd::<FUSED>(x[l], y[l], acc[l]);
        }
    }
    acc.iter().sum::<f32>() + tail
}

/// `a * b + c`, fused when `FUSED`.
#[inline(always)]
fn madd<const FUSED: bool>(a: f32, b: f32, c: f32) -> f32 {
    if FUSED { a.mul_add(b, c) } else { a * b + c }
}

/// A layer norm over the last axis: population variance, `epsilon`, scale and shift.
#[derive(Clone, Debug)]
pub(crate) struct Norm {
    gamma: Vec<f32>,
    beta: Vec<f32>,
}

impl Norm {
    pub(crate) fn from_layer_norm(n: &LayerNorm) -> Self {
        let gamma = values(n.gamma.val());
        let beta = n
            .beta
            .as_ref()
            .map_or_else(|| vec![0.0; gamma.len()], |b| values(b.val()));
        Norm { gamma, beta }
    }

    #[inline(always)]
    fn apply(&self, x: &[f32], out: &mut Vec<f32>) {
        let d = self.gamma.len();
        out.clear();
        for row in x.chunks(d) {
            let mean = row.iter().sum::<f32>() / d as f32;
            let var = row.iter().map(|v| (v - mean) * (v - mean)).sum::<f32>() / d as f32;
            let inv = 1.0 / (var + LAYER_NORM_EPSILON as f32).sqrt();
            out.extend(
                row.iter()
                    .zip(self.gamma.iter().zip(&self.beta))
                    .map(|(v, (g, b))| (v - mean) * inv * g + b),
            );
        }
    }
}

/// The type of trajectory tokens, the last of the type embedding's rows (as in
/// [`super::model::TrajectoryTransformer::embed_traj`]).
const TRAJ_TYPE: usize = 4;

/// One block's weights.
#[derive(Clone, Debug)]
pub(crate) struct DecodeBlock {
    pub(crate) norm1: Norm,
    pub(crate) qkv: Dense,
    pub(crate) out: Dense,
    pub(crate) norm2: Norm,
    pub(crate) ff1: Dense,
    pub(crate) ff2: Dense,
}

/// The weights a generation step needs, read out of a [`super::model::TrajectoryTransformer`]
/// by [`super::model::TrajectoryTransformer::decode_weights`].
#[derive(Clone, Debug)]
pub struct DecodeWeights {
    pub(crate) traj: Dense,
    pub(crate) blocks: Vec<DecodeBlock>,
    pub(crate) norm: Norm,
    pub(crate) head: Dense,
    pub(crate) heads: usize,
    pub(crate) context: ContextWeights,
}

/// The context embedding's weights (start, map patches, regions, times) and the learned type
/// and slot embeddings, `TYPES x d` and `max_subtasks x d`.
#[derive(Clone, Debug)]
pub(crate) struct ContextWeights {
    pub(crate) start: Dense,
    pub(crate) patch: Dense,
    pub(crate) region: Dense,
    pub(crate) time1: Dense,
    pub(crate) time2: Dense,
    pub(crate) types: Vec<f32>,
    pub(crate) slots: Vec<f32>,
}

/// One block's cached keys and values: the tokens every row shares (a context fed for one row
/// and repeated, [`DecodeCache::repeat_row`]), then each row's own, grown in place. A row sees
/// the shared tokens first: the candidates of one task read one copy of their context's keys
/// and values, which then stays in the CPU's cache from one row to the next, instead of a copy
/// each.
#[derive(Clone, Debug, Default)]
struct LayerKv {
    shared: Arc<KeyValues>,
    rows: Vec<KeyValues>,
}

/// Cached tokens' keys and values. Values: `len` tokens of `d` values (heads side by side, as
/// the `qkv` layer writes them). Keys: in blocks of [`KEYS`] tokens laid out by dimension
/// ([`KeyBlocks`]), so that a query's scores against a block are vector operations
/// ([`scores_into`]).
#[derive(Clone, Debug, Default)]
struct KeyValues {
    k: KeyBlocks,
    v: Vec<f32>,
}

impl KeyValues {
    /// None yet, of `dims` values a token.
    fn empty(dims: usize) -> Self {
        KeyValues {
            k: KeyBlocks {
                dims,
                ..Default::default()
            },
            v: Vec::new(),
        }
    }

    /// Appends one token's key and value.
    fn push(&mut self, key: &[f32], value: &[f32]) {
        self.k.push(key);
        self.v.extend_from_slice(value);
    }

    /// `self` followed by `more`'s tokens.
    fn joined(&self, more: &KeyValues) -> KeyValues {
        if self.k.len == 0 {
            return more.clone();
        }
        let mut out = self.clone();
        let dims = more.k.dims;
        for t in 0..more.k.len {
            out.push(&more.k.key(t), &more.v[t * dims..(t + 1) * dims]);
        }
        out
    }
}

/// Cached keys in blocks of [`KEYS`] tokens: in a block, dimension `i` of its
/// tokens side by side (`KEYS` values), dimension after dimension; the last block filled as
/// far as there are tokens.
#[derive(Clone, Debug, Default)]
struct KeyBlocks {
    dims: usize,
    len: usize,
    data: Vec<f32>,
}

impl KeyBlocks {
    /// Appends one key of `dims` values (the first key sets `dims`).
    fn push(&mut self, key: &[f32]) {
        if self.len == 0 {
            self.dims = key.len();
        }
        let lane = self.len % KEYS;
        if lane == 0 {
            self.data.resize(self.data.len() + self.dims * KEYS, 0.0);
        }
        let block = self.data.len() - self.dims * KEYS;
        for (i, &k) in key.iter().enumerate() {
            self.data[block + i * KEYS + lane] = k;
        }
        self.len += 1;
    }

    /// Key `t`'s values.
    fn key(&self, t: usize) -> Vec<f32> {
        let block = (t / KEYS) * self.dims * KEYS;
        (0..self.dims)
            .map(|i| self.data[block + i * KEYS + t % KEYS])
            .collect()
    }
}

/// The key/value cache of a generation in progress: per block and row, every token fed so
/// far; and which of them are padding (context slots a task does not use).
#[derive(Clone, Debug)]
pub struct DecodeCache {
    layers: Vec<LayerKv>,
    /// Per row, per cached token (the shared ones first), `true` = padding.
    pad: Vec<Vec<bool>>,
}

impl DecodeCache {
    /// Rows in the batch.
    pub fn rows(&self) -> usize {
        self.pad.len()
    }

    /// Cached tokens per row.
    pub fn len(&self) -> usize {
        self.pad.first().map_or(0, Vec::len)
    }

    /// Whether nothing is cached.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Room for `tokens` more tokens in every row, so that generating them moves no cached
    /// keys and values (the rows grow by a token a step).
    pub fn reserve(&mut self, tokens: usize) {
        for l in &mut self.layers {
            for kv in &mut l.rows {
                let dims = kv.k.dims;
                kv.k.data.reserve(tokens.div_ceil(KEYS) * KEYS * dims);
                kv.v.reserve(tokens * dims);
            }
        }
        for p in &mut self.pad {
            p.reserve(tokens);
        }
    }

    /// A cache of one row made `rows` copies of it (candidates of one task share a context):
    /// the row's tokens join those every row shares, read from one copy.
    pub fn repeat_row(&mut self, rows: usize) {
        for l in &mut self.layers {
            if let Some(first) = l.rows.first().filter(|kv| kv.k.len > 0) {
                l.shared = Arc::new(l.shared.joined(first));
            }
            l.rows = vec![KeyValues::empty(l.shared.k.dims); rows];
        }
        self.pad.truncate(1);
        self.pad
            .resize(rows, self.pad.first().cloned().unwrap_or_default());
    }

    /// Only the rows whose flag in `keep` is set stay, in their order (a row that needs no
    /// more tokens leaves the batch).
    pub fn retain_rows(&mut self, keep: &[bool]) {
        for l in &mut self.layers {
            retain_flagged(&mut l.rows, keep);
        }
        retain_flagged(&mut self.pad, keep);
    }

    /// Every row continues from row `i`'s cache (leg-wise generation keeps one candidate).
    pub fn keep_row(&mut self, i: usize) {
        for l in &mut self.layers {
            keep_one(&mut l.rows, i);
        }
        let row = self.pad[i].clone();
        for p in &mut self.pad {
            p.clone_from(&row);
        }
    }
}

/// Whether the CPU has AVX2 and FMA, for which the loops of [`DecodeWeights`] are also
/// compiled (detected at run time; the standard library caches the answer).
#[cfg(target_arch = "x86_64")]
fn fast_cpu() -> bool {
    std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
}

/// `e^x` for `x <= 0` (the softmax's shifted scores and the `erf` fit's exponent; `-inf` and
/// anything below -87 give 0, which `e^-87` = 1.6e-38 nearly is): `x = n ln 2 + r` with `|r| <= ln 2 / 2` (ln 2 in two parts, so that `r` is exact), a degree-6 Taylor
/// polynomial for `e^r` (relative error below 2e-7) and `2^n` written into the exponent bits.
/// No branch and no call, so that the loops over the scores vectorise, which `f32::exp` (a
/// call into the C library per value) does not: the softmax's `exp` took 9% of the default
/// pipeline's planning time. A test holds it within 3e-7 relative of `f32::exp`.
#[inline(always)]
pub fn exp(x: f32) -> f32 {
    let y = x.clamp(-87.0, 0.0);
    let n = (y * std::f32::consts::LOG2_E).round();
    // ln 2 in two parts (Cody and Waite): `n * LN2_HI` is exact, so `r` keeps its bits.
    const LN2_HI: f32 = 0.693_359_4;
    const LN2_LO: f32 = -2.121_944_4e-4;
    let r = (y - n * LN2_HI) - n * LN2_LO;
    let p = 1.0
        + r * (1.0
            + r * (0.5
                + r * (1.0 / 6.0 + r * (1.0 / 24.0 + r * (1.0 / 120.0 + r * (1.0 / 720.0))))));
    // `2^n` from the bits of `n + 127` (an integer in 1..=127) added to 1.5 * 2^23, whose
    // last mantissa bits are then that integer: float arithmetic only, where `n as i32` (a
    // saturating conversion) would make the compiler convert one value at a time.
    const SHIFTER: f32 = 12_582_912.0;
    let biased = (n + (127.0 + SHIFTER)).to_bits() - SHIFTER.to_bits();
    let scale = f32::from_bits(biased << 23);
    // Below -87 the scale would leave the normal range; such weights are 0 in f32 anyway.
    if x < -87.0 { 0.0 } else { p * scale }
}

/// The GELU of burn (`x / 2 (1 + erf(x / sqrt 2))`, not the tanh approximation).
#[inline(always)]
fn gelu(x: f32) -> f32 {
    0.5 * x * (1.0 + erf(x / std::f32::consts::SQRT_2))
}

/// The error function from the Chebyshev fit of `erfc` in Numerical Recipes (`erfcc`,
/// fractional error below 1.2e-7 everywhere): one `exp` and a polynomial, about half the time
/// of the correctly rounded `erff` that burn-flex calls, which took a seventh of the planning
/// time of the default pipeline. A test holds it within 5e-7 of `libm::erff`.
#[inline(always)]
pub fn erf(x: f32) -> f32 {
    let z = x.abs();
    let t = 1.0 / (1.0 + 0.5 * z);
    let p = -1.265_512_2
        + t * (1.000_023_7
            + t * (0.374_091_96
                + t * (0.096_784_18
                    + t * (-0.186_288_06
                        + t * (0.278_868_07
                            + t * (-1.135_204
                                + t * (1.488_515_9 + t * (-0.822_152_23 + t * 0.170_872_77))))))));
    let erfc = t * exp(-z * z + p);
    if x >= 0.0 { 1.0 - erfc } else { erfc - 1.0 }
}

impl DecodeWeights {
    /// Token width.
    pub fn d_model(&self) -> usize {
        self.traj.output
    }

    /// The learned embedding of token type `t` (start, patch, region, time, trajectory).
    fn type_row(&self, t: usize) -> &[f32] {
        let d = self.d_model();
        &self.context.types[t * d..(t + 1) * d]
    }

    /// Runs the context tokens of `ctx` through the blocks once (each sees every context token
    /// of its row but the padding) and returns the cache for [`DecodeWeights::step`], the same
    /// as [`super::model::TrajectoryTransformer::prefill`].
    pub fn prefill(&self, ctx: &ContextBatch) -> DecodeCache {
        #[cfg(target_arch = "x86_64")]
        if fast_cpu() {
            // SAFETY: the CPU has the features `prefill_avx2` is compiled for.
            return unsafe { self.prefill_avx2(ctx) };
        }
        self.prefill_with::<false>(ctx)
    }

    /// Feeds one trajectory token per row (`feats` `rows x F`, `pe` `rows x d`, row-major)
    /// through the blocks, attending over the cache (which it joins) and itself, and returns
    /// the head's output per row (`rows x 2k`: offsets in cell units from the row's last fed
    /// position), the same as [`super::model::TrajectoryTransformer::step`].
    ///
    /// On an x86-64 CPU with AVX2 and FMA (detected at run time) the loops are compiled for
    /// them; elsewhere for the baseline instruction set. The two differ only in rounding.
    ///
    /// ```
    /// use stl_learn::generator::features::{TokenFeaturizer, context_batch};
    /// use stl_learn::generator::{GenSubTask, GenSubTaskKind};
    /// use stl_learn::{GenTask, GeneratorConfig, device};
    /// use stl_maze::{Cell, CellRect, Maze};
    /// let maze = Maze::from_text("#####\n#...#\n#.#.#\n#...#\n#####", 12.0).unwrap();
    /// let dev = device("flex").unwrap();
    /// let cfg = GeneratorConfig { d_model: 16, heads: 2, layers: 1, ..Default::default() };
    /// let net = cfg.init(&dev); // untrained
    /// let goal = Cell::new(3, 3);
    /// let task = GenTask {
    ///     start: maze.centre_of(Cell::new(1, 1)),
    ///     subtasks: vec![GenSubTask {
    ///         kind: GenSubTaskKind::Reach,
    ///         rect: CellRect::single(goal),
    ///         target: maze.centre_of(goal),
    ///         window: (20, 24),
    ///         time: 22,
    ///     }],
    ///     steps: 22,
    /// };
    /// // The context once, then the first trajectory token (fed: the start alone).
    /// let weights = net.decode_weights();
    /// let mut cache = weights.prefill(&context_batch(&[(&maze, &task)], &cfg, &dev));
    /// let context = cache.len();
    /// let (mut feats, mut pe) = (Vec::new(), Vec::new());
    /// TokenFeaturizer::new(&maze, &task, &cfg).token(&[task.start], 0, &mut feats, &mut pe);
    /// let offsets = weights.step(&mut cache, &feats, &pe);
    /// assert_eq!(offsets.len(), 2 * cfg.steps_per_token); // k offsets (x, y), cell units
    /// assert_eq!(cache.len(), context + 1);
    /// ```
    pub fn step(&self, cache: &mut DecodeCache, feats: &[f32], pe: &[f32]) -> Vec<f32> {
        #[cfg(target_arch = "x86_64")]
        if fast_cpu() {
            // SAFETY: the CPU has the features `step_avx2` is compiled for.
            return unsafe { self.step_avx2(cache, feats, pe) };
        }
        self.step_with::<false>(cache, feats, pe)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn prefill_avx2(&self, ctx: &ContextBatch) -> DecodeCache {
        self.prefill_with::<true>(ctx)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn step_avx2(&self, cache: &mut DecodeCache, feats: &[f32], pe: &[f32]) -> Vec<f32> {
        self.step_with::<true>(cache, feats, pe)
    }

    #[inline(always)]
    fn prefill_with<const FUSED: bool>(&self, ctx: &ContextBatch) -> DecodeCache {
        let (rows, p, s) = ctx.shape;
        let c = ctx.len();
        let d = self.d_model();
        let w = &self.context;
        let (mut start, mut patches, mut regions, mut t1, mut times) =
            (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
        w.start
            .apply::<FUSED>(&values(ctx.start.clone()), rows, &mut start);
        w.patch
            .apply::<FUSED>(&values(ctx.patches.clone()), rows * p, &mut patches);
        w.region
            .apply::<FUSED>(&values(ctx.regions.clone()), rows * s, &mut regions);
        w.time1
            .apply::<FUSED>(&values(ctx.times.clone()), rows * s, &mut t1);
        for v in &mut t1 {
            *v = gelu(*v);
        }
        w.time2.apply::<FUSED>(&t1, rows * s, &mut times);
        let (patch_pe, region_pe, time_pe) = (
            values(ctx.patch_pe.clone()),
            values(ctx.region_pe.clone()),
            values(ctx.time_pe.clone()),
        );
        let slot = |j: usize| &w.slots[j * d..(j + 1) * d];
        // The tokens in the order of `embed_context`: start, patches, regions, times.
        let mut x = Vec::with_capacity(rows * c * d);
        for r in 0..rows {
            let sum = |x: &mut Vec<f32>, parts: &[&[f32]]| {
                x.extend((0..d).map(|i| parts.iter().map(|q| q[i]).sum::<f32>()));
            };
            sum(&mut x, &[&start[r * d..(r + 1) * d], self.type_row(0)]);
            for j in 0..p {
                let at = (r * p + j) * d..(r * p + j + 1) * d;
                sum(
                    &mut x,
                    &[&patches[at.clone()], &patch_pe[at], self.type_row(1)],
                );
            }
            for j in 0..s {
                let at = (r * s + j) * d..(r * s + j + 1) * d;
                sum(
                    &mut x,
                    &[
                        &regions[at.clone()],
                        &region_pe[at],
                        slot(j),
                        self.type_row(2),
                    ],
                );
            }
            for j in 0..s {
                let at = (r * s + j) * d..(r * s + j + 1) * d;
                sum(
                    &mut x,
                    &[&times[at.clone()], &time_pe[at], slot(j), self.type_row(3)],
                );
            }
        }
        let mut cache = DecodeCache {
            layers: vec![
                LayerKv {
                    shared: Arc::default(),
                    rows: vec![KeyValues::default(); rows],
                };
                self.blocks.len()
            ],
            pad: vec![Vec::new(); rows],
        };
        self.blocks_with::<FUSED>(&mut cache, x, c, &ctx.pad, Feed::Context);
        cache
    }

    #[inline(always)]
    fn step_with<const FUSED: bool>(
        &self,
        cache: &mut DecodeCache,
        feats: &[f32],
        pe: &[f32],
    ) -> Vec<f32> {
        let rows = cache.rows();
        let d = self.d_model();
        let mut x = Vec::new();
        self.traj.apply::<FUSED>(feats, rows, &mut x);
        for (r, xr) in x.chunks_mut(d).enumerate() {
            for ((v, p), t) in xr
                .iter_mut()
                .zip(&pe[r * d..(r + 1) * d])
                .zip(self.type_row(TRAJ_TYPE))
            {
                *v += p + t;
            }
        }
        let x = self.blocks_with::<FUSED>(cache, x, 1, &vec![false; rows], Feed::Step);
        let mut n = Vec::new();
        self.norm.apply(&x, &mut n);
        let mut out = Vec::new();
        self.head.apply::<FUSED>(&n, rows, &mut out);
        out
    }

    /// Feeds `x` (`rows x n` new tokens of `d` values, with `pad` `rows x n`) through the
    /// blocks, their keys and values joining the cache; a new token attends over the cached
    /// tokens and the new ones up to itself ([`Feed::Step`]) or all of them
    /// ([`Feed::Context`]), never over padding. Returns the new tokens after the last block.
    /// For the context, whose outputs nothing reads, the last block makes only its keys and
    /// values (its attention and feed-forward pass would be thrown away), and what is returned
    /// is that block's input.
    #[inline(always)]
    fn blocks_with<const FUSED: bool>(
        &self,
        cache: &mut DecodeCache,
        mut x: Vec<f32>,
        n: usize,
        pad: &[bool],
        feed: Feed,
    ) -> Vec<f32> {
        let causal = feed == Feed::Step;
        let rows = cache.rows();
        let d = self.d_model();
        let h = self.heads.max(1);
        let dh = d / h;
        let scale = 1.0 / (dh as f32).sqrt();
        let base = cache.len();
        for (r, p) in cache.pad.iter_mut().enumerate() {
            p.extend_from_slice(&pad[r * n..(r + 1) * n]);
        }
        let (mut nx, mut qkv, mut ctx, mut y, mut hid) =
            (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
        let (mut scores, mut totals) = (Vec::new(), Vec::new());
        let last = self.blocks.len().saturating_sub(1);
        for (b, (blk, kv)) in self.blocks.iter().zip(&mut cache.layers).enumerate() {
            blk.norm1.apply(&x, &mut nx);
            blk.qkv.apply::<FUSED>(&nx, rows * n, &mut qkv);
            for r in 0..rows {
                for j in 0..n {
                    let t = &qkv[(r * n + j) * 3 * d..(r * n + j + 1) * 3 * d];
                    kv.rows[r].push(&t[d..2 * d], &t[2 * d..]);
                }
            }
            if feed == Feed::Context && b == last {
                break;
            }
            ctx.clear();
            ctx.resize(rows * n * d, 0.0);
            // Every new token sees the shared tokens, then its row's own.
            let shared = &*kv.shared;
            let ns = shared.k.len;
            for (r, own) in kv.rows.iter().enumerate() {
                for j in 0..n {
                    let t = &qkv[(r * n + j) * 3 * d..(r * n + j + 1) * 3 * d];
                    let seen = if causal { base + j + 1 } else { base + n };
                    let blocked = &cache.pad[r][..seen];
                    // Every head's scores, `h x seen`, made its softmax's weights.
                    scores.clear();
                    for head in 0..h {
                        let q = &t[head * dh..(head + 1) * dh];
                        for (keys, blocked) in
                            [(&shared.k, &blocked[..ns]), (&own.k, &blocked[ns..])]
                        {
                            let cols = HeadKeys {
                                keys,
                                first: head * dh,
                            };
                            scores_into::<FUSED>(q, &cols, blocked, scale, &mut scores);
                        }
                    }
                    softmax_rows(&mut scores, seen, &mut totals);
                    let out = &mut ctx[(r * n + j) * d..(r * n + j + 1) * d];
                    mix_heads::<FUSED>(&scores, seen, 0..ns, &shared.v, h, out);
                    mix_heads::<FUSED>(&scores, seen, ns..seen, &own.v, h, out);
                }
            }
            blk.out.apply::<FUSED>(&ctx, rows * n, &mut y);
            for (a, b) in x.iter_mut().zip(&y) {
                *a += b;
            }
            blk.norm2.apply(&x, &mut nx);
            blk.ff1.apply::<FUSED>(&nx, rows * n, &mut hid);
            for v in &mut hid {
                *v = gelu(*v);
            }
            blk.ff2.apply::<FUSED>(&hid, rows * n, &mut y);
            for (a, b) in x.iter_mut().zip(&y) {
                *a += b;
            }
        }
        x
    }
}

/// What [`DecodeWeights::blocks_with`] feeds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Feed {
    /// The task's context: its tokens attend to one another, and only the cache is kept.
    Context,
    /// One generated token a row: it attends to what came before, and its output is wanted.
    Step,
}

/// Every entry of `rows` made a copy of entry `i`.
fn keep_one<T: Clone>(rows: &mut [T], i: usize) {
    let row = rows[i].clone();
    for r in rows.iter_mut() {
        r.clone_from(&row);
    }
}

/// Each row of `scores` (rows of `seen`) made its softmax: `e^(s - top)` over the row's total,
/// the total summed in key order. The rows' totals (`totals`, one a row) are summed side by
/// side, so that the rows' additions overlap instead of each waiting for the one before it;
/// each row's total takes the steps it would alone.
#[inline(always)]
fn softmax_rows(scores: &mut [f32], seen: usize, totals: &mut Vec<f32>) {
    let seen = seen.max(1);
    for row in scores.chunks_exact_mut(seen) {
        let top = row.iter().fold(f32::NEG_INFINITY, |m, &v| m.max(v));
        for sc in row.iter_mut() {
            *sc = exp(*sc - top);
        }
    }
    let rows = scores.len() / seen;
    totals.clear();
    match rows {
        2 => totals.extend(row_totals::<2>(scores, seen)),
        4 => totals.extend(row_totals::<4>(scores, seen)),
        8 => totals.extend(row_totals::<8>(scores, seen)),
        _ => {
            totals.resize(rows, -0.0);
            for s in 0..seen {
                for (t, row) in totals.iter_mut().zip(scores.chunks_exact(seen)) {
                    *t += row[s];
                }
            }
        }
    }
    for (row, &total) in scores.chunks_exact_mut(seen).zip(totals.iter()) {
        for w in row.iter_mut() {
            *w /= total;
        }
    }
}

/// [`softmax_rows`]' totals of `R` rows, kept in registers.
#[inline(always)]
fn row_totals<const R: usize>(scores: &[f32], seen: usize) -> [f32; R] {
    let mut totals = [-0.0f32; R];
    let rows: [&[f32]; R] = std::array::from_fn(|r| &scores[r * seen..(r + 1) * seen]);
    for s in 0..seen {
        for (t, row) in totals.iter_mut().zip(rows) {
            *t += row[s];
        }
    }
    totals
}

/// Adds to `out` (one token's `d` values, heads side by side) every head's cached values of
/// the tokens `span` (of `seen`; `vals` holds them from `span.start` on, `d` values a token)
/// weighted by its row of `weights` (`heads x seen`, already divided by their total), in token
/// order, a weight of 0 skipped. Each head's sum goes on from `out`, so that mixing the tokens
/// before `span` first takes the same steps as one call over all of them. For the usual shapes
/// every head's sums are kept in registers together, so that the heads' additions overlap
/// instead of each token waiting for the previous token's; each head's sum takes the same steps
/// as it would alone.
#[inline(always)]
fn mix_heads<const FUSED: bool>(
    weights: &[f32],
    seen: usize,
    span: Range<usize>,
    vals: &[f32],
    heads: usize,
    out: &mut [f32],
) {
    match (heads, out.len()) {
        (4, 64) => mix_fixed::<FUSED, 4, 16>(weights, seen, span, vals, out),
        (2, 32) => mix_fixed::<FUSED, 2, 16>(weights, seen, span, vals, out),
        (2, 16) => mix_fixed::<FUSED, 2, 8>(weights, seen, span, vals, out),
        (8, 64) => mix_fixed::<FUSED, 8, 8>(weights, seen, span, vals, out),
        _ => {
            let (d, dh) = (out.len(), out.len() / heads.max(1));
            for (head, o) in out.chunks_mut(dh).take(heads).enumerate() {
                let w = &weights[head * seen + span.start..head * seen + span.end];
                for (s, &w) in w.iter().enumerate() {
                    if w == 0.0 {
                        continue;
                    }
                    let at = s * d + head * dh;
                    for (o, v) in o.iter_mut().zip(&vals[at..at + dh]) {
                        *o = madd::<FUSED>(w, *v, *o);
                    }
                }
            }
        }
    }
}

/// [`mix_heads`] for `H` heads of `W` values.
#[inline(always)]
fn mix_fixed<const FUSED: bool, const H: usize, const W: usize>(
    weights: &[f32],
    seen: usize,
    span: Range<usize>,
    vals: &[f32],
    out: &mut [f32],
) {
    let mut acc = [[0.0f32; W]; H];
    for (a, o) in acc.iter_mut().zip(out.chunks_exact(W)) {
        a.copy_from_slice(o);
    }
    for (s, v) in vals.chunks_exact(H * W).take(span.len()).enumerate() {
        for (head, (a, v)) in acc.iter_mut().zip(v.chunks_exact(W)).enumerate() {
            let w = weights[head * seen + span.start + s];
            if w == 0.0 {
                continue;
            }
            for (o, &v) in a.iter_mut().zip(v) {
                *o = madd::<FUSED>(w, v, *o);
            }
        }
    }
    for (a, o) in acc.iter().zip(out.chunks_exact_mut(W)) {
        o.copy_from_slice(a);
    }
}

/// Keys scored together by [`scores_into`]: one vector register of `f32`.
const KEYS: usize = 8;

/// One head's dimensions of a row's cached keys: columns `first..first + head width`.
struct HeadKeys<'a> {
    keys: &'a KeyBlocks,
    first: usize,
}

impl HeadKeys<'_> {
    /// The head's dimensions of the block of keys from key `s` (a multiple of [`KEYS`]) on:
    /// `width` runs of [`KEYS`] values, dimension after dimension (as [`KeyBlocks`] lays them out).
    #[inline(always)]
    fn block(&self, s: usize, width: usize) -> &[f32] {
        let k = self.keys;
        let at = (s / KEYS) * k.dims * KEYS + self.first * KEYS;
        &k.data[at..at + width * KEYS]
    }
}

/// The attention scores of query `q` (one head, `q.len()` values) against the first `seen`
/// keys of `cols` (the head's dimensions of the keys), each `scale` times the query's `dot`
/// with the key (the tests' reference), the same operations in the same order (so the same bits),
/// for [`KEYS`] keys at a time; a key flagged in `blocked` scores `-inf`. The scores are
/// appended to `out` (one head's after another's).
#[inline(always)]
fn scores_into<const FUSED: bool>(
    q: &[f32],
    cols: &HeadKeys<'_>,
    blocked: &[bool],
    scale: f32,
    out: &mut Vec<f32>,
) {
    let seen = blocked.len();
    let lanes = q.len() / 8 * 8;
    let mut s = 0;
    while s < seen {
        let n = (seen - s).min(KEYS);
        // A block's lanes past the last key hold zeros: scored, and left out.
        let mut sc = [0.0f32; KEYS];
        keys_dot::<FUSED>(q, cols, s, lanes, scale, &mut sc);
        for (v, &b) in sc[..n].iter_mut().zip(&blocked[s..s + n]) {
            if b {
                *v = f32::NEG_INFINITY;
            }
        }
        out.extend_from_slice(&sc[..n]);
        s += n;
    }
}

/// `scale` times `dot` of `q` with each key of the block from key `s` on: per key, eight lane sums
/// over the query's whole blocks of eight, added up lane by lane, plus the rest's plain
/// products.
#[inline(always)]
fn keys_dot<const FUSED: bool>(
    q: &[f32],
    cols: &HeadKeys<'_>,
    s: usize,
    lanes: usize,
    scale: f32,
    out: &mut [f32; KEYS],
) {
    let block = cols.block(s, q.len());
    let mut acc = [[0.0f32; KEYS]; 8];
    for (qb, kb) in q[..lanes]
        .chunks_exact(8)
        .zip(block[..lanes * KEYS].chunks_exact(8 * KEYS))
    {
        for ((a, &qv), col) in acc.iter_mut().zip(qb).zip(kb.chunks_exact(KEYS)) {
            for (x, &k) in a.iter_mut().zip(col) {
                *x = madd::<FUSED>(qv, k, *x);
            }
        }
    }
    let mut sum = [-0.0f32; KEYS];
    for a in &acc {
        for (x, &v) in sum.iter_mut().zip(a) {
            *x += v;
        }
    }
    let mut tail = [-0.0f32; KEYS];
    for (&qv, col) in q[lanes..]
        .iter()
        .zip(block[lanes * KEYS..].chunks_exact(KEYS))
    {
        for (x, &k) in tail.iter_mut().zip(col) {
            *x += qv * k;
        }
    }
    for ((o, a), t) in out.iter_mut().zip(sum).zip(tail) {
        *o = (a + t) * scale;
    }
}

/// Keeps the entries of `v` whose flag in `keep` is set (an entry past the flags is dropped):
/// the rows of a batch that go on, for the cache here and the rollout's own rows.
pub(super) fn retain_flagged<T>(v: &mut Vec<T>, keep: &[bool]) {
    let mut flags = keep.iter();
    v.retain(|_| flags.next().copied().unwrap_or(false));
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// A query of `dh` values and `keys` keys of `dh` values each, with a few exact zeros.
    fn draw(rng: &mut ChaCha8Rng, dh: usize, keys: usize) -> (Vec<f32>, Vec<Vec<f32>>) {
        let value = |rng: &mut ChaCha8Rng| {
            if rng.random_bool(0.05) {
                0.0
            } else {
                rng.random_range(-3.0f32..3.0)
            }
        };
        let q = (0..dh).map(|_| value(rng)).collect();
        let keys = (0..keys)
            .map(|_| (0..dh).map(|_| value(rng)).collect())
            .collect();
        (q, keys)
    }

    fn bits_of_scores<const FUSED: bool>(seed: u64) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut out = Vec::new();
        for (dh, keys) in [
            (16, 203),
            (16, 8),
            (16, 7),
            (8, 1),
            (12, 30),
            (5, 17),
            (24, 64),
        ] {
            let (q, drawn) = draw(&mut rng, dh, keys);
            // The head's keys sit after another head's `dh` dimensions.
            let mut cached = KeyBlocks::default();
            for key in &drawn {
                let other: Vec<f32> = key.iter().map(|v| v + 1.0).collect();
                cached.push(&[other, key.clone()].concat());
            }
            let cols = HeadKeys {
                keys: &cached,
                first: dh,
            };
            let blocked: Vec<bool> = (0..keys).map(|_| rng.random_bool(0.2)).collect();
            let scale = 0.25;
            out.clear();
            scores_into::<FUSED>(&q, &cols, &blocked, scale, &mut out);
            assert_eq!(out.len(), keys);
            for (s, &got) in out.iter().enumerate() {
                let want = if blocked[s] {
                    f32::NEG_INFINITY
                } else {
                    dot::<FUSED>(&q, &drawn[s]) * scale
                };
                assert_eq!(got.to_bits(), want.to_bits(), "dh {dh}, key {s} of {keys}");
            }
        }
    }

    #[test]
    fn scores_of_eight_keys_at_a_time_are_the_dot_products_bit_for_bit() {
        bits_of_scores::<false>(1);
        bits_of_scores::<true>(2);
    }

    /// `n` values in -3..3, a twentieth of them exact zeros.
    fn values_of(rng: &mut ChaCha8Rng, n: usize) -> Vec<f32> {
        (0..n)
            .map(|_| {
                if rng.random_bool(0.05) {
                    0.0
                } else {
                    rng.random_range(-3.0f32..3.0)
                }
            })
            .collect()
    }

    fn bits_of_dense<const FUSED: bool>(seed: u64) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        for (input, output) in [
            (64, 192),
            (64, 64),
            (128, 64),
            (64, 8),
            (5, 100),
            (3, 33),
            (16, 45),
        ] {
            let dense = Dense {
                w: values_of(&mut rng, input * output),
                b: values_of(&mut rng, output),
                input,
                output,
            };
            let rows = 3;
            let x = values_of(&mut rng, rows * input);
            let mut all = Vec::new();
            dense.apply::<FUSED>(&x, rows, &mut all);
            for r in 0..rows {
                let xr = &x[r * input..(r + 1) * input];
                let mut one = Vec::new();
                dense.apply::<FUSED>(xr, 1, &mut one);
                for o in 0..output {
                    // Each output: its bias, then the inputs in order.
                    let want = xr.iter().enumerate().fold(dense.b[o], |s, (i, &a)| {
                        madd::<FUSED>(a, dense.w[i * output + o], s)
                    });
                    let (got, alone) = (all[r * output + o], one[o]);
                    assert_eq!(
                        got.to_bits(),
                        want.to_bits(),
                        "{input}x{output} row {r} out {o}"
                    );
                    assert_eq!(
                        alone.to_bits(),
                        want.to_bits(),
                        "{input}x{output} alone, out {o}"
                    );
                }
            }
        }
    }

    #[test]
    fn a_dense_layer_sums_every_output_in_input_order_in_a_batch_and_alone() {
        bits_of_dense::<false>(3);
        bits_of_dense::<true>(4);
    }

    #[test]
    fn softmax_rows_summed_side_by_side_are_each_rows_own_bit_for_bit() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut totals = Vec::new();
        for rows in 1..=9 {
            for seen in [1, 7, 8, 9, 88, 117] {
                // A blocked key scores -inf; the first of a row never is (the start token).
                let scores: Vec<f32> = (0..rows * seen)
                    .map(|i| {
                        if i % seen > 0 && rng.random_bool(0.1) {
                            f32::NEG_INFINITY
                        } else {
                            rng.random_range(-30.0f32..30.0)
                        }
                    })
                    .collect();
                let mut got = scores.clone();
                softmax_rows(&mut got, seen, &mut totals);
                for (r, (g, row)) in got.chunks(seen).zip(scores.chunks(seen)).enumerate() {
                    // The row alone: its largest score, exp, the total in key order, division.
                    let top = row.iter().fold(f32::NEG_INFINITY, |m, &v| m.max(v));
                    let e: Vec<f32> = row.iter().map(|&v| exp(v - top)).collect();
                    let total: f32 = e.iter().sum();
                    for (s, (&a, &w)) in g.iter().zip(&e).enumerate() {
                        let want = w / total;
                        assert_eq!(
                            a.to_bits(),
                            want.to_bits(),
                            "{rows} rows of {seen}: {r}, {s}"
                        );
                    }
                }
            }
        }
    }

    fn bits_of_mix<const FUSED: bool>(seed: u64) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        for (heads, d) in [(4, 64), (2, 32), (2, 16), (8, 64), (3, 24), (1, 8)] {
            let dh = d / heads;
            for tokens in [1, 5, 88] {
                let weights = values_of(&mut rng, heads * tokens);
                // More values cached than weighed: the tokens after `tokens` are left out.
                let vals = values_of(&mut rng, (tokens + 2) * d);
                let start = values_of(&mut rng, d);
                let mut got = start.clone();
                mix_heads::<FUSED>(&weights, tokens, 0..tokens, &vals, heads, &mut got);
                // The tokens in two spans, the second's values on their own: the same sums.
                let cut = tokens / 3;
                let mut split = start.clone();
                mix_heads::<FUSED>(&weights, tokens, 0..cut, &vals, heads, &mut split);
                let rest = &vals[cut * d..];
                mix_heads::<FUSED>(&weights, tokens, cut..tokens, rest, heads, &mut split);
                let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(
                    bits(&split),
                    bits(&got),
                    "{heads}x{dh}, {tokens} tokens, cut"
                );
                for head in 0..heads {
                    // The head alone: token after token, a zero weight skipped.
                    let mut want = start[head * dh..(head + 1) * dh].to_vec();
                    for s in 0..tokens {
                        let w = weights[head * tokens + s];
                        if w == 0.0 {
                            continue;
                        }
                        for (o, &v) in want.iter_mut().zip(&vals[s * d + head * dh..]) {
                            *o = madd::<FUSED>(w, v, *o);
                        }
                    }
                    for (i, (&a, &b)) in got[head * dh..].iter().zip(&want).enumerate() {
                        assert_eq!(
                            a.to_bits(),
                            b.to_bits(),
                            "{heads}x{dh}, {tokens} tokens: {i}"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn heads_mixed_together_and_in_spans_are_each_heads_own_mix_bit_for_bit() {
        bits_of_mix::<false>(6);
        bits_of_mix::<true>(7);
    }

    #[test]
    fn exp_writes_its_power_of_two_as_a_float_to_integer_conversion_would() {
        // The same polynomial with `2^n` from `n as i32`.
        let reference = |x: f32| {
            let y = x.clamp(-87.0, 0.0);
            let n = (y * std::f32::consts::LOG2_E).round();
            let r = (y - n * 0.693_359_4) - n * -2.121_944_4e-4;
            let p = 1.0
                + r * (1.0
                    + r * (0.5
                        + r * (1.0 / 6.0
                            + r * (1.0 / 24.0 + r * (1.0 / 120.0 + r * (1.0 / 720.0))))));
            let scale = f32::from_bits(((n as i32 + 127) as u32) << 23);
            if x < -87.0 { 0.0 } else { p * scale }
        };
        let edges = [
            0.0,
            -0.0,
            -87.0,
            -86.999_99,
            -87.000_01,
            -0.346_573_6,
            -1e-30,
            -1e30,
        ];
        let sweep = (0..=1_000_000).map(|i| -(i as f32) * 9e-5);
        for x in edges.into_iter().chain(sweep).chain([f32::NEG_INFINITY]) {
            assert_eq!(exp(x).to_bits(), reference(x).to_bits(), "{x}");
        }
    }
}
