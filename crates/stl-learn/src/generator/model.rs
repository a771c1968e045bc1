//! The map-conditioned autoregressive Transformer of the paper's Sec. V-C: context tokens (start,
//! map patches, one region and one time token per sub-task) and trajectory tokens (`k` steps
//! each) through pre-norm Transformer blocks whose mask lets every token see the context and
//! trajectory tokens see only earlier ones; a head regresses the next `k` positions as offsets
//! (cell units) from the last fed position.
//!
//! The attention is written out here, rather than taken from `burn::nn::transformer`, so that
//! the key/value cache of [`TrajectoryTransformer::step`] attends with one query per new token
//! over cached keys (burn's cached encoder still scores every query at every step).

use burn::module::Param;
use burn::nn::{LayerNorm, LayerNormConfig, Linear, LinearConfig};
use burn::prelude::*;
use burn::tensor::Distribution;
use burn::tensor::activation::{gelu, softmax};
use serde::{Deserialize, Serialize};

use super::decode::{
    ContextWeights, DecodeBlock, DecodeWeights, Dense, LAYER_NORM_EPSILON, Norm, values,
};
use super::features::ContextBatch;

/// Sizes of the generator. Saved beside the weights and checked on load.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GeneratorConfig {
    /// Format version (bump when the architecture or features change).
    pub version: u32,
    /// Token width.
    pub d_model: usize,
    /// Attention heads (`d_model` must be a multiple).
    pub heads: usize,
    /// Transformer blocks.
    pub layers: usize,
    /// Hidden width of the feed-forward parts.
    pub d_ff: usize,
    /// Side of a map patch, in cells.
    pub patch: usize,
    /// Trajectory steps per token.
    pub steps_per_token: usize,
    /// Radius (cells) of the occupancy window in trajectory tokens.
    pub local: usize,
    /// Sub-task slots (region and time tokens) the model accepts.
    pub max_subtasks: usize,
    /// Whether trajectory tokens carry BFS guidance toward each sub-task's region.
    pub guidance: bool,
}

impl Default for GeneratorConfig {
    fn default() -> Self {
        GeneratorConfig {
            version: 2,
            d_model: 64,
            heads: 4,
            layers: 3,
            d_ff: 128,
            patch: 3,
            steps_per_token: 4,
            local: 2,
            max_subtasks: 6,
            guidance: true,
        }
    }
}

/// Token types, for the learned type embedding.
const TYPES: usize = 5;

impl GeneratorConfig {
    /// Checks the sizes: `d_model` a multiple of `heads` and of 4 (the 2-D encoding splits it),
    /// and every count at least 1.
    pub fn validate(&self) -> Result<(), crate::LearnError> {
        let bad = |m: &str| Err(crate::LearnError::Data(format!("generator config: {m}")));
        if self.heads == 0 || self.d_model == 0 || !self.d_model.is_multiple_of(self.heads) {
            return bad("d_model must be a positive multiple of heads");
        }
        if !self.d_model.is_multiple_of(4) {
            return bad("d_model must be a multiple of 4");
        }
        if self.layers == 0 || self.d_ff == 0 || self.patch == 0 || self.steps_per_token == 0 {
            return bad("layers, d_ff, patch and steps_per_token must be at least 1");
        }
        if self.max_subtasks == 0 {
            return bad("max_subtasks must be at least 1");
        }
        Ok(())
    }

    /// The model with fresh weights on `device` (seed the device first for determinism).
    pub fn init(&self, device: &Device) -> TrajectoryTransformer {
        let w = self.widths();
        let d = self.d_model;
        let lin = |i: usize, o: usize| LinearConfig::new(i, o).init(device);
        let norm = || {
            LayerNormConfig::new(d)
                .with_epsilon(LAYER_NORM_EPSILON)
                .init(device)
        };
        let emb = |n: usize| {
            Param::from_tensor(Tensor::random(
                [n, d],
                Distribution::Normal(0.0, 0.02),
                device,
            ))
        };
        TrajectoryTransformer {
            start: lin(w.start, d),
            patch: lin(w.patch, d),
            region: lin(w.region, d),
            time1: lin(w.time, d),
            time2: lin(d, d),
            traj: lin(w.traj, d),
            types: emb(TYPES),
            slots: emb(self.max_subtasks.max(1)),
            blocks: (0..self.layers.max(1))
                .map(|_| Block {
                    norm1: norm(),
                    qkv: lin(d, 3 * d),
                    out: lin(d, d),
                    norm2: norm(),
                    ff1: lin(d, self.d_ff),
                    ff2: lin(self.d_ff, d),
                })
                .collect(),
            norm: norm(),
            head: lin(d, 2 * self.steps_per_token),
            heads: self.heads.max(1),
        }
    }
}

/// One pre-norm Transformer block.
#[derive(Module, Debug)]
pub struct Block {
    norm1: LayerNorm,
    qkv: Linear,
    out: Linear,
    norm2: LayerNorm,
    ff1: Linear,
    ff2: Linear,
}

/// Cached keys and values of one block, `[B, H, S, d_h]`.
#[derive(Clone, Debug, Default)]
pub struct LayerCache {
    kv: Option<(Tensor<4>, Tensor<4>)>,
}

/// The cache of a whole model: per block, plus the padding of the cached keys.
#[derive(Clone, Debug)]
pub struct KvCache {
    layers: Vec<LayerCache>,
    pad: Vec<bool>,
    batch: usize,
    len: usize,
}

impl KvCache {
    /// Cached tokens per sample.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether nothing is cached.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
}

fn split_heads(x: Tensor<3>, h: usize) -> Tensor<4> {
    let [b, s, d] = x.dims();
    x.reshape([b, s, h, d / h]).swap_dims(1, 2)
}

fn merge_heads(x: Tensor<4>) -> Tensor<3> {
    let [b, h, s, dh] = x.dims();
    x.swap_dims(1, 2).reshape([b, s, h * dh])
}

/// Attention of `q` over `k`, `v` with `mask` `[B, Sq, Sk]` (`true` = blocked).
fn attend(q: Tensor<4>, k: Tensor<4>, v: Tensor<4>, mask: Tensor<3, Bool>) -> Tensor<3> {
    let dh = q.dims()[3];
    let [b, sq, sk] = mask.dims();
    let scores = q.matmul(k.swap_dims(2, 3)) / (dh as f64).sqrt();
    let scores = scores.mask_fill(mask.reshape([b, 1, sq, sk]), -1.0e9);
    merge_heads(softmax(scores, 3).matmul(v))
}

impl Block {
    fn qkv(&self, x: Tensor<3>, h: usize) -> (Tensor<4>, Tensor<4>, Tensor<4>) {
        let d = x.dims()[2];
        let qkv = self.qkv.forward(self.norm1.forward(x));
        let q = qkv.clone().narrow(2, 0, d);
        let k = qkv.clone().narrow(2, d, d);
        let v = qkv.narrow(2, 2 * d, d);
        (split_heads(q, h), split_heads(k, h), split_heads(v, h))
    }

    fn finish(&self, x: Tensor<3>, context: Tensor<3>) -> Tensor<3> {
        let x = x + self.out.forward(context);
        let y = self
            .ff2
            .forward(gelu(self.ff1.forward(self.norm2.forward(x.clone()))));
        x + y
    }

    fn forward(&self, x: Tensor<3>, mask: Tensor<3, Bool>, h: usize) -> Tensor<3> {
        let (q, k, v) = self.qkv(x.clone(), h);
        let c = attend(q, k, v, mask);
        self.finish(x, c)
    }

    /// New tokens `x` `[B, n, d]` attending over the cache and themselves.
    fn step(
        &self,
        x: Tensor<3>,
        cache: &mut LayerCache,
        mask: Tensor<3, Bool>,
        h: usize,
    ) -> Tensor<3> {
        let (q, k, v) = self.qkv(x.clone(), h);
        let (k, v) = match cache.kv.take() {
            Some((ck, cv)) => (Tensor::cat(vec![ck, k], 2), Tensor::cat(vec![cv, v], 2)),
            None => (k, v),
        };
        cache.kv = Some((k.clone(), v.clone()));
        let c = attend(q, k, v, mask);
        self.finish(x, c)
    }
}

/// The generator's weights.
#[derive(Module, Debug)]
pub struct TrajectoryTransformer {
    start: Linear,
    patch: Linear,
    region: Linear,
    time1: Linear,
    time2: Linear,
    traj: Linear,
    types: Param<Tensor<2>>,
    slots: Param<Tensor<2>>,
    blocks: Vec<Block>,
    norm: LayerNorm,
    head: Linear,
    heads: usize,
}

fn bool3(v: Vec<bool>, shape: [usize; 3], device: &Device) -> Tensor<3, Bool> {
    Tensor::from_data(TensorData::new(v, shape), device)
}

/// The attention mask of `context` followed by `g` trajectory tokens: padding is blocked for
/// everyone, context tokens see only the context, trajectory token `j` sees the context and
/// trajectory tokens `0..=j`.
pub fn full_mask(ctx: &ContextBatch, g: usize, device: &Device) -> Tensor<3, Bool> {
    let (b, c) = (ctx.shape.0, ctx.len());
    let l = c + g;
    let mut m = vec![false; b * l * l];
    for i in 0..b {
        for q in 0..l {
            for k in 0..l {
                let pad = k < c && ctx.pad[i * c + k];
                let future = k >= c && (q < c || k > q);
                m[(i * l + q) * l + k] = pad || future;
            }
        }
    }
    bool3(m, [b, l, l], device)
}

impl TrajectoryTransformer {
    fn type_row(&self, t: usize) -> Tensor<3> {
        let d = self.types.dims()[1];
        self.types.val().narrow(0, t, 1).reshape([1, 1, d])
    }

    /// The context tokens `[B, C, d]`.
    pub fn embed_context(&self, ctx: &ContextBatch) -> Tensor<3> {
        let (_, _, s) = ctx.shape;
        let d = self.types.dims()[1];
        let slots = self.slots.val().narrow(0, 0, s).reshape([1, s, d]);
        let start = self.start.forward(ctx.start.clone()) + self.type_row(0);
        let patches =
            self.patch.forward(ctx.patches.clone()) + ctx.patch_pe.clone() + self.type_row(1);
        let regions = self.region.forward(ctx.regions.clone())
            + ctx.region_pe.clone()
            + slots.clone()
            + self.type_row(2);
        let times = self
            .time2
            .forward(gelu(self.time1.forward(ctx.times.clone())))
            + ctx.time_pe.clone()
            + slots
            + self.type_row(3);
        Tensor::cat(vec![start, patches, regions, times], 1)
    }

    /// Trajectory tokens `[B, G, d]` from their features and encodings.
    pub fn embed_traj(&self, feats: Tensor<3>, pe: Tensor<3>) -> Tensor<3> {
        self.traj.forward(feats) + pe + self.type_row(4)
    }

    /// Offsets `[B, G, 2k]` (cell units, from each token's last fed position) for every
    /// trajectory token at once, as in training (teacher forcing or scheduled sampling).
    pub fn forward(&self, ctx: &ContextBatch, feats: Tensor<3>, pe: Tensor<3>) -> Tensor<3> {
        let g = feats.dims()[1];
        let c = ctx.len();
        let device = feats.device();
        let mut x = Tensor::cat(vec![self.embed_context(ctx), self.embed_traj(feats, pe)], 1);
        let mask = full_mask(ctx, g, &device);
        for b in &self.blocks {
            x = b.forward(x, mask.clone(), self.heads);
        }
        self.head.forward(self.norm.forward(x.narrow(1, c, g)))
    }

    /// The weights of [`DecodeWeights::prefill`] and [`DecodeWeights::step`], copied out of
    /// the module (each rollout reads them once).
    pub fn decode_weights(&self) -> DecodeWeights {
        DecodeWeights {
            traj: Dense::from_linear(&self.traj),
            blocks: self
                .blocks
                .iter()
                .map(|b| DecodeBlock {
                    norm1: Norm::from_layer_norm(&b.norm1),
                    qkv: Dense::from_linear(&b.qkv),
                    out: Dense::from_linear(&b.out),
                    norm2: Norm::from_layer_norm(&b.norm2),
                    ff1: Dense::from_linear(&b.ff1),
                    ff2: Dense::from_linear(&b.ff2),
                })
                .collect(),
            norm: Norm::from_layer_norm(&self.norm),
            head: Dense::from_linear(&self.head),
            heads: self.heads,
            context: ContextWeights {
                start: Dense::from_linear(&self.start),
                patch: Dense::from_linear(&self.patch),
                region: Dense::from_linear(&self.region),
                time1: Dense::from_linear(&self.time1),
                time2: Dense::from_linear(&self.time2),
                types: values(self.types.val()),
                slots: values(self.slots.val()),
            },
        }
    }

    /// Runs the context through the blocks once and returns the cache for [`Self::step`].
    pub fn prefill(&self, ctx: &ContextBatch) -> KvCache {
        let (b, c) = (ctx.shape.0, ctx.len());
        let device = ctx.start.device();
        let mut cache = KvCache {
            layers: vec![LayerCache::default(); self.blocks.len()],
            pad: ctx.pad.clone(),
            batch: b,
            len: c,
        };
        let mask = full_mask(ctx, 0, &device);
        let mut x = self.embed_context(ctx);
        for (blk, lc) in self.blocks.iter().zip(cache.layers.iter_mut()) {
            x = blk.step(x, lc, mask.clone(), self.heads);
        }
        cache
    }

    /// One new trajectory token per sample (`[B, 1, F]` features, `[B, 1, d]` encoding):
    /// its offsets `[B, 1, 2k]`, attending over the cache, which it joins.
    pub fn step(&self, cache: &mut KvCache, feats: Tensor<3>, pe: Tensor<3>) -> Tensor<3> {
        let device = feats.device();
        let (b, len) = (cache.batch, cache.len);
        let mut m = Vec::with_capacity(b * (len + 1));
        for i in 0..b {
            m.extend_from_slice(&cache.pad[i * len..(i + 1) * len]);
            m.push(false);
        }
        let mut pad = Vec::with_capacity(m.len());
        pad.extend_from_slice(&m);
        let mask = bool3(m, [b, 1, len + 1], &device);
        let mut x = self.embed_traj(feats, pe);
        for (blk, lc) in self.blocks.iter().zip(cache.layers.iter_mut()) {
            x = blk.step(x, lc, mask.clone(), self.heads);
        }
        cache.pad = pad;
        cache.len += 1;
        self.head.forward(self.norm.forward(x))
    }
}
