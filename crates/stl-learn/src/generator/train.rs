//! Training the generator on hindsight tasks of an offline dataset, with scheduled sampling
//! (the parallel form: a teacher-forced pass gives the model's own one-token predictions, which
//! replace the fed-back prefix tokens with probability epsilon in a second pass that trains).

use std::time::Instant;

use burn::grad_clipping::GradientClippingConfig;
use burn::optim::{AdamConfig, GradientsParams};
use burn::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use stl_dynamics::Dataset;
use stl_maze::Maze;

use super::features::{TokenFeaturizer, context_batch, traj_tensors, view_shape};
use super::infer::{GeneratorModel, RolloutOptions};
use super::model::{GeneratorConfig, TrajectoryTransformer};
use super::task::{GenTask, HindsightConfig, hindsight_task};
use crate::error::LearnError;
use crate::time::train::is_holdout;

/// Training settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GenTrainConfig {
    /// The model's sizes.
    pub model: GeneratorConfig,
    /// How tasks are cut from the data.
    pub hindsight: HindsightConfig,
    /// Adam learning rate (decayed linearly to a tenth over the last 30% of the steps).
    pub learning_rate: f64,
    /// Tasks per minibatch.
    pub batch: usize,
    /// Optimiser steps.
    pub steps: usize,
    /// Final scheduled-sampling probability epsilon (0 = teacher forcing throughout).
    pub epsilon: f64,
    /// Epsilon rises linearly from 0 to its final value between these fractions of training.
    pub epsilon_ramp: (f64, f64),
    /// Validate every this many steps.
    pub eval_every: usize,
    /// Held-out validation tasks.
    pub eval_tasks: usize,
    /// Every `holdout`-th map (by index) is held out for validation.
    pub holdout: usize,
    /// Seed of the weights and of the sampling.
    pub seed: u64,
    /// Weight of the smoothness term: the mean squared second difference of the position error
    /// along each token's steps (the predicted acceleration's error against the truth's), added
    /// to the position loss. 0 by default (the committed model's setting) and in records from
    /// before the term.
    #[serde(default)]
    pub smoothness: f64,
    /// Draw each minibatch from maps of one size (the size of a random training trajectory's
    /// map, or of the window a larger map is seen through): a batch is padded to its largest
    /// map, so mixing sizes would make every batch cost what the largest map costs. `false` by
    /// default (the committed model was trained without, and its command must reproduce it)
    /// and in records from before it.
    #[serde(default)]
    pub size_buckets: bool,
}

impl Default for GenTrainConfig {
    fn default() -> Self {
        GenTrainConfig {
            model: GeneratorConfig::default(),
            hindsight: HindsightConfig::default(),
            learning_rate: 1e-3,
            batch: 16,
            steps: 3000,
            epsilon: 0.5,
            epsilon_ramp: (0.2, 0.7),
            eval_every: 250,
            eval_tasks: 96,
            holdout: 5,
            seed: 0,
            smoothness: 0.0,
            size_buckets: false,
        }
    }
}

impl GenTrainConfig {
    /// Epsilon at `step` of `steps`.
    pub fn epsilon_at(&self, step: usize) -> f64 {
        let u = step as f64 / self.steps.max(1) as f64;
        let (a, b) = self.epsilon_ramp;
        let r = if b <= a {
            f64::from(u8::from(u >= a))
        } else {
            ((u - a) / (b - a)).clamp(0.0, 1.0)
        };
        self.epsilon * r
    }

    fn lr_at(&self, step: usize) -> f64 {
        let u = step as f64 / self.steps.max(1) as f64;
        let decay = ((u - 0.7) / 0.3).clamp(0.0, 1.0);
        self.learning_rate * (1.0 - 0.9 * decay)
    }
}

/// A hindsight training example: map index, task, and the trajectory that meets it.
#[derive(Clone, Debug)]
pub struct GenSample {
    /// Index of the map in its dataset.
    pub map: usize,
    /// The task.
    pub task: GenTask,
    /// Positions, `task.steps + 1`.
    pub truth: Vec<[f64; 2]>,
}

/// Draws `count` hindsight samples from the trajectories whose map passes `keep`.
pub fn hindsight_samples_for(
    data: &Dataset,
    cfg: &HindsightConfig,
    count: usize,
    keep: impl Fn(u32) -> bool,
    rng: &mut ChaCha8Rng,
) -> Vec<GenSample> {
    let pool: Vec<usize> = (0..data.trajectories.len())
        .filter(|&t| {
            let tr = &data.trajectories[t];
            keep(tr.map) && tr.positions.len() > cfg.min_steps
        })
        .collect();
    let mut out = Vec::with_capacity(count);
    if pool.is_empty() {
        return out;
    }
    let mut tries = 0;
    while out.len() < count && tries < count * 20 {
        tries += 1;
        let tr = &data.trajectories[pool[rng.random_range(0..pool.len())]];
        let maze = &data.maps[tr.map as usize];
        if let Some((task, truth)) = hindsight_task(maze, &tr.positions, cfg, rng) {
            out.push(GenSample {
                map: tr.map as usize,
                task,
                truth,
            });
        }
    }
    out
}

/// A batch's teacher-forced (or mixed) inputs and targets.
struct Prepared {
    feats: Vec<f32>,
    pe: Vec<f32>,
    target: Vec<f32>,
    weight: Vec<f32>,
    g: usize,
}

/// Features of every token of every sample from the fed positions, and the targets: the true
/// positions as offsets (cell units) from each token's last fed position.
fn prepare(
    maps: &[Maze],
    samples: &[GenSample],
    fed: &[Vec<[f64; 2]>],
    cfg: &GeneratorConfig,
) -> Prepared {
    let k = cfg.steps_per_token.max(1);
    let g = samples
        .iter()
        .map(|s| s.task.steps.div_ceil(k))
        .max()
        .unwrap_or(1)
        .max(1);
    let (mut feats, mut pe) = (Vec::new(), Vec::new());
    let mut target = Vec::with_capacity(samples.len() * g * 2 * k);
    let mut weight = Vec::with_capacity(target.capacity());
    for (s, f) in samples.iter().zip(fed) {
        let maze = &maps[s.map];
        let cs = maze.cell_size();
        let fz = TokenFeaturizer::new(maze, &s.task, cfg);
        let mut f = f.clone();
        let last = *f.last().expect("non-empty");
        f.resize(g * k + 1, last);
        for h in 0..g {
            fz.token(&f, h, &mut feats, &mut pe);
            let base = f[h * k];
            for j in 0..k {
                let i = h * k + j + 1;
                let valid = i < s.truth.len();
                let t = s.truth[i.min(s.truth.len() - 1)];
                target.extend([
                    ((t[0] - base[0]) / cs) as f32,
                    ((t[1] - base[1]) / cs) as f32,
                ]);
                let w = if valid { 1.0 } else { 0.0 };
                weight.extend([w, w]);
            }
        }
    }
    Prepared {
        feats,
        pe,
        target,
        weight,
        g,
    }
}

/// Mean squared position error (cell units) of `pred` `[B, G, 2k]` against the targets, over
/// the real (not padded) steps, plus `smoothness` times the mean squared second difference of
/// that error along each token's steps ([`second_difference`]).
fn l2_loss(
    pred: Tensor<3>,
    target: Vec<f32>,
    weight: Vec<f32>,
    smoothness: f64,
    device: &Device,
) -> Tensor<1> {
    let shape = pred.dims();
    let n = weight.iter().sum::<f32>().max(1.0) / 2.0;
    let target = Tensor::<3>::from_data(TensorData::new(target, shape), device);
    let weight = Tensor::<3>::from_data(TensorData::new(weight, shape), device);
    let err = pred - target;
    let position = (err.clone().powi_scalar(2) * weight.clone()).sum() / f64::from(n);
    if smoothness <= 0.0 {
        return position;
    }
    let [b, g, w] = shape;
    let k = w / 2;
    let d = Tensor::<2>::from_data(TensorData::new(second_difference(k), [k, k]), device);
    // [B, G, 2k] -> [B*G, k, 2]: steps along the middle axis, then D (k x k) along it.
    let e = err.reshape([b * g, k, 2]);
    let dd = d.unsqueeze::<3>().expand([b * g, k, k]).matmul(e);
    let wt = weight.reshape([b * g, k, 2]);
    let rough = (dd.powi_scalar(2) * wt).sum() / f64::from(n);
    position + rough * smoothness
}

/// The `k x k` matrix (row-major) of second differences along a token's steps, the step before
/// the token and the one before that counted as exact: row `j` gives
/// `e[j] - 2 e[j-1] + e[j-2]` with `e[-1] = e[-2] = 0`. On position errors it is the error of
/// the predicted accelerations (the fed positions cancel).
pub fn second_difference(k: usize) -> Vec<f32> {
    let mut m = vec![0f32; k * k];
    for j in 0..k {
        m[j * k + j] = 1.0;
        if j >= 1 {
            m[j * k + j - 1] = -2.0;
        }
        if j >= 2 {
            m[j * k + j - 2] = 1.0;
        }
    }
    m
}

/// Hindsight samples and the maps they index.
#[derive(Clone, Copy, Debug)]
pub struct Minibatch<'a> {
    /// The dataset's maps.
    pub maps: &'a [Maze],
    /// The samples.
    pub samples: &'a [GenSample],
}

/// The loss of one minibatch at scheduled-sampling probability `epsilon`, on the device of
/// `net`; `inner` is the same weights without autodiff for the first (prediction) pass.
/// At `epsilon = 0` it is exactly the teacher-forced loss; `smoothness` weighs the
/// acceleration-error term ([`GenTrainConfig::smoothness`]).
#[allow(clippy::too_many_arguments)]
pub fn minibatch_loss(
    net: &TrajectoryTransformer,
    inner: Option<&TrajectoryTransformer>,
    batch: Minibatch<'_>,
    cfg: &GeneratorConfig,
    epsilon: f64,
    smoothness: f64,
    rng: &mut ChaCha8Rng,
    device: &Device,
) -> Tensor<1> {
    let Minibatch { maps, samples } = batch;
    let items: Vec<(&Maze, &GenTask)> = samples.iter().map(|s| (&maps[s.map], &s.task)).collect();
    let mut fed: Vec<Vec<[f64; 2]>> = samples.iter().map(|s| s.truth.clone()).collect();
    let k = cfg.steps_per_token.max(1);
    if epsilon > 0.0 {
        let first = inner.unwrap_or(net);
        let p = prepare(maps, samples, &fed, cfg);
        let first_device = first.devices().into_iter().next().unwrap_or(device.clone());
        let ctx = context_batch(&items, cfg, &first_device);
        let (f, e) = traj_tensors(p.feats, p.pe, samples.len(), p.g, cfg, &first_device);
        let off = first
            .forward(&ctx, f, e)
            .into_data()
            .try_to_vec::<f32>()
            .unwrap_or_default();
        for (i, s) in samples.iter().enumerate() {
            let cs = maps[s.map].cell_size();
            for h in 1..p.g {
                if h * k > s.task.steps || !rng.random_bool(epsilon.min(1.0)) {
                    continue;
                }
                // Group h-1's positions as the model predicted them from the true prefix.
                let base = s.truth[(h - 1) * k];
                for j in 0..k {
                    let idx = (h - 1) * k + j + 1;
                    if idx >= fed[i].len() {
                        break;
                    }
                    let o = ((i * p.g + h - 1) * k + j) * 2;
                    fed[i][idx] = [
                        base[0] + f64::from(off[o]) * cs,
                        base[1] + f64::from(off[o + 1]) * cs,
                    ];
                }
            }
        }
    }
    let Prepared {
        feats,
        pe,
        target,
        weight,
        g,
    } = prepare(maps, samples, &fed, cfg);
    let ctx = context_batch(&items, cfg, device);
    let (f, e) = traj_tensors(feats, pe, samples.len(), g, cfg, device);
    let pred = net.forward(&ctx, f, e);
    l2_loss(pred, target, weight, smoothness, device)
}

/// Closed-loop quality of generated trajectories against hindsight samples.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct GenMetrics {
    /// Samples evaluated.
    pub samples: usize,
    /// Mean distance to the true position over all steps, cells.
    pub ade: f64,
    /// Mean distance at the last step, cells.
    pub fde: f64,
    /// Share of trajectories without a collision.
    pub collision_free: f64,
    /// Share meeting every sub-task.
    pub subtasks_met: f64,
    /// Share collision-free and meeting every sub-task.
    pub valid: f64,
    /// Sub-tasks per kind (reach, stay, avoid, until).
    #[serde(default)]
    pub kind_count: [usize; 4],
    /// Share of the sub-tasks of each kind that were met.
    #[serde(default)]
    pub kind_met: [f64; 4],
    /// Legs (reach and stay sub-tasks) whose arrival was measured.
    #[serde(default)]
    pub arrival_legs: usize,
    /// Median of `|arrival - scheduled|` over the legs, steps ([`arrival_errors`]).
    #[serde(default)]
    pub arrival_median: f64,
    /// Its 90th percentile, steps.
    #[serde(default)]
    pub arrival_p90: f64,
    /// Legs never entered (counted with the error of arriving after the last step).
    #[serde(default)]
    pub arrival_never: usize,
    /// Median of `|arrival - scheduled|` over the legs that were entered only, steps: how
    /// well the pace is kept where the path is right.
    #[serde(default)]
    pub arrival_reached_median: f64,
    /// Its 90th percentile, steps.
    #[serde(default)]
    pub arrival_reached_p90: f64,
}

/// Per-leg arrival error of `points` on `task`, steps (positive: late): for each reach or stay
/// sub-task in order of its scheduled step, the step nearest the scheduled one, at or after the
/// previous leg's, at which the trajectory is inside the region, minus the scheduled step (0
/// when it is inside at that step; the earlier of two equally near); a leg never entered from
/// there on is `None`. Each with the leg's scheduled step, in that order.
///
/// Nearest rather than first entry, because a hindsight task's step is a moment its
/// demonstration was inside the cell, not the moment it entered: measured by first entry the
/// demonstrations themselves scored a median of 4 steps and a 90th percentile of 12 on unseen
/// maps (`stl-zero eval generator`, its `TRUTH` row); measured this way they score 0.
pub fn arrival_errors(
    maze: &Maze,
    task: &GenTask,
    points: &[[f64; 2]],
) -> Vec<(usize, Option<i64>)> {
    let mut from = 0;
    task.legs()
        .iter()
        .map(|s| {
            let t = (from..points.len())
                .filter(|&t| maze.cell_of(points[t]).is_some_and(|c| s.rect.contains(c)))
                .min_by_key(|&t| t.abs_diff(s.time));
            if let Some(t) = t {
                from = t;
            }
            (s.time, t.map(|t| t as i64 - s.time as i64))
        })
        .collect()
}

/// The `q` quantile (nearest rank) of `v`, 0 when empty.
fn quantile(v: &mut [f64], q: f64) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(f64::total_cmp);
    let k = ((q * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1;
    v[k]
}

/// Autoregressive rollouts (cached, mean prediction) of `samples`, in batches of 32.
pub fn rollouts(
    model: &GeneratorModel,
    maps: &[Maze],
    samples: &[GenSample],
    device: &Device,
) -> Vec<Vec<[f64; 2]>> {
    rollouts_with(model, maps, samples, &RolloutOptions::default(), device)
}

/// [`rollouts`] with [`RolloutOptions`] ([`GeneratorModel::generate_with`]): shielded steps, or
/// rollouts that go on past a task's steps while a leg is not yet entered.
pub fn rollouts_with(
    model: &GeneratorModel,
    maps: &[Maze],
    samples: &[GenSample],
    options: &RolloutOptions,
    device: &Device,
) -> Vec<Vec<[f64; 2]>> {
    let mut out = Vec::with_capacity(samples.len());
    for chunk in samples.chunks(32) {
        let items: Vec<(&Maze, &GenTask)> = chunk.iter().map(|s| (&maps[s.map], &s.task)).collect();
        out.extend(model.generate_with(&items, &[], 0, options, device));
    }
    out
}

/// Scores trajectories `trajs[i]` of `samples[i]` against their truth and sub-tasks.
pub fn score(maps: &[Maze], samples: &[GenSample], trajs: &[Vec<[f64; 2]>]) -> GenMetrics {
    let mut m = GenMetrics {
        samples: samples.len(),
        ..GenMetrics::default()
    };
    if samples.is_empty() {
        return m;
    }
    let mut arrival: Vec<f64> = Vec::new();
    let mut reached: Vec<f64> = Vec::new();
    for (s, pts) in samples.iter().zip(trajs) {
        let maze = &maps[s.map];
        for (time, e) in arrival_errors(maze, &s.task, pts) {
            match e {
                Some(e) => {
                    arrival.push(e.unsigned_abs() as f64);
                    reached.push(e.unsigned_abs() as f64);
                }
                None => {
                    m.arrival_never += 1;
                    arrival.push(pts.len().saturating_sub(time) as f64);
                }
            }
        }
        let cs = maze.cell_size();
        let err: Vec<f64> = pts
            .iter()
            .zip(&s.truth)
            .map(|(a, b)| (a[0] - b[0]).hypot(a[1] - b[1]) / cs)
            .collect();
        m.ade += err.iter().sum::<f64>() / err.len().max(1) as f64;
        m.fde += err.last().copied().unwrap_or(0.0);
        let free = maze.first_collision(pts).is_none();
        let met = s.task.met_by(maze, pts);
        for sub in &s.task.subtasks {
            let k = sub.kind.index();
            m.kind_count[k] += 1;
            m.kind_met[k] += f64::from(u8::from(sub.met_by(maze, pts)));
        }
        m.collision_free += f64::from(u8::from(free));
        m.subtasks_met += f64::from(u8::from(met));
        m.valid += f64::from(u8::from(free && met));
    }
    let n = samples.len() as f64;
    m.ade /= n;
    m.fde /= n;
    m.collision_free /= n;
    m.subtasks_met /= n;
    m.valid /= n;
    for k in 0..4 {
        m.kind_met[k] /= m.kind_count[k].max(1) as f64;
    }
    m.arrival_legs = arrival.len();
    m.arrival_median = quantile(&mut arrival, 0.5);
    m.arrival_p90 = quantile(&mut arrival, 0.9);
    m.arrival_reached_median = quantile(&mut reached, 0.5);
    m.arrival_reached_p90 = quantile(&mut reached, 0.9);
    m
}

/// Closed-loop quality: [`rollouts`] scored by [`score`].
pub fn evaluate(
    model: &GeneratorModel,
    maps: &[Maze],
    samples: &[GenSample],
    device: &Device,
) -> GenMetrics {
    score(maps, samples, &rollouts(model, maps, samples, device))
}

/// Where training stands, for progress bars.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GenProgress {
    /// Steps done.
    pub step: usize,
    /// Step limit.
    pub steps: usize,
    /// Loss of the last minibatch.
    pub loss: f64,
    /// Epsilon now.
    pub epsilon: f64,
    /// Last validation (closed-loop) metrics.
    pub validation: Option<GenMetrics>,
}

/// What training reports.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct GenTrainReport {
    /// Steps taken.
    pub steps: usize,
    /// Wall-clock seconds.
    pub seconds: f64,
    /// Validation metrics of the kept model.
    pub validation: GenMetrics,
    /// The step of the kept model.
    pub best_step: usize,
    /// `(step, minibatch loss, epsilon, validation ADE, validation valid share)`.
    pub history: Vec<(usize, f64, f64, f64, f64)>,
}

/// The held-out validation samples of a training run (fixed by its seed).
pub fn validation_samples(data: &Dataset, cfg: &GenTrainConfig) -> Vec<GenSample> {
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed ^ 0x9e11);
    hindsight_samples_for(
        data,
        &cfg.hindsight,
        cfg.eval_tasks,
        |m| is_holdout(m, cfg.holdout),
        &mut rng,
    )
}

/// Trains on hindsight tasks of `data`'s training maps and keeps the model with the best
/// closed-loop validation score (valid share, then ADE) on its held-out maps.
pub fn train_generator(
    data: &Dataset,
    cfg: &GenTrainConfig,
    device: &Device,
    progress: &mut dyn FnMut(GenProgress),
) -> Result<(GeneratorModel, GenTrainReport), LearnError> {
    let started = Instant::now();
    cfg.model.validate()?;
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
    let probe = hindsight_samples_for(
        data,
        &cfg.hindsight,
        1,
        |m| !is_holdout(m, cfg.holdout),
        &mut rng,
    );
    if probe.is_empty() {
        return Err(LearnError::Data(format!(
            "no training trajectory longer than {} steps outside the held-out maps",
            cfg.hindsight.min_steps
        )));
    }
    let val = validation_samples(data, cfg);
    // The map of each usable training trajectory (so a size is drawn as often as its data).
    let train_maps: Vec<usize> = data
        .trajectories
        .iter()
        .filter(|t| !is_holdout(t.map, cfg.holdout) && t.positions.len() > cfg.hindsight.min_steps)
        .map(|t| t.map as usize)
        .collect();
    let ad = device.clone().autodiff();
    ad.seed(cfg.seed);
    let mut net = cfg.model.init(&ad);
    let mut optim = AdamConfig::new()
        .with_grad_clipping(Some(GradientClippingConfig::Norm(1.0)))
        .init();
    let mut report = GenTrainReport::default();
    let mut best: Option<((f64, f64), TrajectoryTransformer, GenMetrics, usize)> = None;
    let mut last_val = None;
    for step in 1..=cfg.steps {
        let eps = cfg.epsilon_at(step);
        let batch = draw_batch(data, cfg, &train_maps, &mut rng);
        let inner = (eps > 0.0).then(|| net.valid());
        let loss = minibatch_loss(
            &net,
            inner.as_ref(),
            Minibatch {
                maps: &data.maps,
                samples: &batch,
            },
            &cfg.model,
            eps,
            cfg.smoothness,
            &mut rng,
            &ad,
        );
        let loss_value = crate::records::scalar(loss.clone());
        let grads = GradientsParams::from_grads(loss.backward(), &net);
        net = optim.step(cfg.lr_at(step), net, grads);
        report.steps = step;
        if step % cfg.eval_every.max(1) == 0 || step == cfg.steps {
            let model = GeneratorModel {
                net: net.valid(),
                config: cfg.model.clone(),
            };
            let m = evaluate(&model, &data.maps, &val, device);
            report.history.push((step, loss_value, eps, m.ade, m.valid));
            let key = (m.valid, -m.ade);
            if best.as_ref().is_none_or(|(b, ..)| key > *b) {
                best = Some((key, net.clone(), m, step));
            }
            last_val = Some(m);
        }
        progress(GenProgress {
            step,
            steps: cfg.steps,
            loss: loss_value,
            epsilon: eps,
            validation: last_val,
        });
    }
    let (_, net, validation, best_step) =
        best.unwrap_or(((0.0, 0.0), net, GenMetrics::default(), cfg.steps));
    report.validation = validation;
    report.best_step = best_step;
    report.seconds = started.elapsed().as_secs_f64();
    Ok((
        GeneratorModel {
            net: net.valid(),
            config: cfg.model.clone(),
        },
        report,
    ))
}

/// One training batch of `cfg.batch` hindsight samples outside the held-out maps; with size
/// buckets, all of one map size, drawn as often as its data (a map of `train_maps`, one entry
/// per usable trajectory).
fn draw_batch(
    data: &Dataset,
    cfg: &GenTrainConfig,
    train_maps: &[usize],
    rng: &mut ChaCha8Rng,
) -> Vec<GenSample> {
    // A map larger than the window is seen through one (`MapView::for_task`), so its
    // batches cost what a map of the window's size costs.
    let dims = |m: &Maze| view_shape(m.rows(), m.cols());
    let size = if cfg.size_buckets {
        let m = train_maps[rng.random_range(0..train_maps.len())];
        Some(dims(&data.maps[m]))
    } else {
        None
    };
    hindsight_samples_for(
        data,
        &cfg.hindsight,
        cfg.batch.max(1),
        |m| !is_holdout(m, cfg.holdout) && size.is_none_or(|d| dims(&data.maps[m as usize]) == d),
        rng,
    )
}
