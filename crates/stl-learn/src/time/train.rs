//! Training the time predictor on hindsight samples of an offline dataset.

use std::time::Instant;

use burn::optim::{AdamConfig, GradientsParams};
use burn::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use stl_dynamics::{Dataset, TimeSample, hindsight_samples};
use stl_maze::Maze;

use super::loss::{l1, pinball, triangle, trl};
use super::model::{MapQueries, TimeBatch, TimePredictor, TimePredictorConfig};
use crate::error::LearnError;

/// Training settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrainConfig {
    /// The model's sizes.
    pub model: TimePredictorConfig,
    /// Weight `lambda` of the TRL ranking loss (0: L1 only).
    pub lambda: f64,
    /// TRL margin `m`, in steps.
    pub margin: f64,
    /// Weight of the triangle term (0: off; on, batches are made of triples).
    pub triangle: f64,
    /// Adam learning rate.
    pub learning_rate: f64,
    /// Maps per minibatch.
    pub maps_per_batch: usize,
    /// Queries per map in a minibatch (a multiple of 3 with the triangle term).
    pub queries_per_map: usize,
    /// Largest number of optimiser steps.
    pub max_steps: usize,
    /// Validate every this many steps.
    pub eval_every: usize,
    /// Stop after this many validations without improvement.
    pub patience: usize,
    /// Largest step gap of a sample along its trajectory.
    pub max_gap: usize,
    /// Every `holdout`-th map (by index) is held out for validation.
    pub holdout: usize,
    /// Hindsight samples drawn per trajectory of the held-out maps for validation (more:
    /// a steadier choice of the kept weights).
    #[serde(default = "default_val_samples")]
    pub val_samples: usize,
    /// Seed of the weights and of the sampling.
    pub seed: u64,
    /// Draw each minibatch's maps from one band of sizes ([`size_band`]: cells, to the next
    /// power of two): a batch is padded to its largest map, so that one building floor among
    /// small mazes makes the whole batch cost what eight floors do. `false` by default (the
    /// committed model was trained without, and its command must reproduce it) and in records
    /// from before it.
    #[serde(default)]
    pub size_buckets: bool,
}

/// The band of sizes a map's minibatches are drawn from with [`TrainConfig::size_buckets`]:
/// its cells, rounded up to a power of two (so a batch is padded to at most about twice the
/// area of any of its maps, where each side does not differ by more).
pub fn size_band(maze: &Maze) -> usize {
    (maze.rows() * maze.cols()).next_power_of_two()
}

impl Default for TrainConfig {
    fn default() -> Self {
        TrainConfig {
            model: TimePredictorConfig::default(),
            lambda: 0.5,
            margin: 1.0,
            triangle: 0.0,
            learning_rate: 1e-3,
            maps_per_batch: 8,
            queries_per_map: 24,
            max_steps: 6000,
            eval_every: 200,
            patience: 6,
            max_gap: 80,
            holdout: 5,
            val_samples: 16,
            seed: 0,
            size_buckets: false,
        }
    }
}

fn default_val_samples() -> usize {
    4
}

/// Where training stands, for progress bars.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrainProgress {
    /// Steps done.
    pub step: usize,
    /// Step limit.
    pub max_steps: usize,
    /// Loss of the last minibatch.
    pub loss: f64,
    /// Last validation MAE in steps of the typical output (NaN before the first validation).
    pub val_mae: f64,
}

/// Calibration of one quantile output on hindsight samples.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct QuantileCoverage {
    /// The nominal level `q`.
    pub level: f64,
    /// Share of true durations at or below the prediction (calibrated: close to `level`).
    pub coverage: f64,
    /// Mean pinball loss at `level`, steps.
    pub pinball: f64,
}

/// Accuracy of predictions against hindsight samples.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Metrics {
    /// Samples evaluated.
    pub samples: usize,
    /// Mean absolute error, steps.
    pub mae: f64,
    /// Mean of `|pred - steps| / steps`.
    pub relative_error: f64,
    /// Share of sample pairs (different targets, same map) whose predicted order is right.
    pub order_accuracy: f64,
    /// Share of true durations at or below the prediction: a calibration figure (a prediction
    /// meant as the q-quantile should cover a share q). Records written before it read 0.
    #[serde(default)]
    pub coverage: f64,
    /// Per quantile output, its coverage and pinball loss (empty for a single-output model).
    #[serde(default)]
    pub quantiles: Vec<QuantileCoverage>,
}

/// Metrics of predictions `pred` against `samples` (pairs counted within each map).
pub fn metrics(samples: &[TimeSample], pred: &[f32]) -> Metrics {
    let n = samples.len();
    if n == 0 {
        return Metrics::default();
    }
    let mut mae = 0.0;
    let mut rel = 0.0;
    let mut covered = 0usize;
    for (s, p) in samples.iter().zip(pred) {
        let e = (f64::from(*p) - f64::from(s.steps)).abs();
        mae += e;
        rel += e / f64::from(s.steps.max(1));
        covered += usize::from(f64::from(s.steps) <= f64::from(*p));
    }
    let (mut right, mut pairs) = (0usize, 0usize);
    for i in 0..n {
        for j in i + 1..n {
            let (a, b) = (&samples[i], &samples[j]);
            if a.map != b.map || a.steps == b.steps {
                continue;
            }
            pairs += 1;
            if (a.steps > b.steps) == (pred[i] > pred[j]) {
                right += 1;
            }
        }
    }
    Metrics {
        samples: n,
        mae: mae / n as f64,
        relative_error: rel / n as f64,
        coverage: covered as f64 / n as f64,
        order_accuracy: if pairs == 0 {
            1.0
        } else {
            right as f64 / pairs as f64
        },
        quantiles: Vec::new(),
    }
}

/// Coverage and pinball loss of each quantile column of `rows` (one row per sample, one
/// column per level of `levels`) against `samples`.
pub fn quantile_coverage(
    samples: &[TimeSample],
    rows: &[Vec<f32>],
    levels: &[f64],
) -> Vec<QuantileCoverage> {
    let n = samples.len().max(1) as f64;
    levels
        .iter()
        .enumerate()
        .map(|(k, &q)| {
            let (mut covered, mut loss) = (0usize, 0.0);
            for (s, row) in samples.iter().zip(rows) {
                let (t, p) = (f64::from(s.steps), f64::from(row[k]));
                covered += usize::from(t <= p);
                loss += if t >= p {
                    q * (t - p)
                } else {
                    (1.0 - q) * (p - t)
                };
            }
            QuantileCoverage {
                level: q,
                coverage: covered as f64 / n,
                pinball: loss / n,
            }
        })
        .collect()
}

/// [`metrics`] of the typical output plus each quantile's [`QuantileCoverage`].
pub fn model_metrics(
    model: &TimeModel,
    maps: &[Maze],
    samples: &[TimeSample],
    device: &Device,
) -> Metrics {
    let rows = model.predict_samples_quantiles(maps, samples, device);
    let typical = model.config.typical_output();
    let point: Vec<f32> = rows.iter().map(|r| r[typical]).collect();
    let mut m = metrics(samples, &point);
    m.quantiles = quantile_coverage(samples, &rows, &model.config.quantiles);
    m
}

/// The trained model with its configuration.
#[derive(Clone, Debug)]
pub struct TimeModel {
    /// The weights.
    pub net: TimePredictor,
    /// The sizes.
    pub config: TimePredictorConfig,
}

impl TimeModel {
    /// Predicted typical steps (the output nearest the median) for every `(start, goal)` pair
    /// on `maze`.
    pub fn predict(
        &self,
        maze: &Maze,
        pairs: &[([f64; 2], [f64; 2])],
        device: &Device,
    ) -> Vec<f32> {
        let k = self.config.typical_output();
        self.predict_quantiles(maze, pairs, device)
            .into_iter()
            .map(|row| row[k])
            .collect()
    }

    /// Every output for every pair: one row per pair, one column per quantile level of
    /// [`TimePredictorConfig::quantiles`] (non-decreasing), or a single column.
    pub fn predict_quantiles(
        &self,
        maze: &Maze,
        pairs: &[([f64; 2], [f64; 2])],
        device: &Device,
    ) -> Vec<Vec<f32>> {
        if pairs.is_empty() {
            return Vec::new();
        }
        let batch = TimeBatch::new(&[MapQueries { maze, pairs }], &self.config, device);
        let flat = self
            .net
            .forward(&batch, &self.config)
            .into_data()
            .try_to_vec::<f32>()
            .unwrap_or_default();
        let size = maze.rows().max(maze.cols());
        flat.chunks(self.config.outputs())
            .map(|c| {
                let mut row = c.to_vec();
                self.config.calibrated(&mut row, size);
                row
            })
            .collect()
    }

    /// Typical predictions for hindsight samples of a dataset's maps, one forward pass per map.
    pub fn predict_samples(
        &self,
        maps: &[Maze],
        samples: &[TimeSample],
        device: &Device,
    ) -> Vec<f32> {
        let k = self.config.typical_output();
        self.predict_samples_quantiles(maps, samples, device)
            .into_iter()
            .map(|row| row[k])
            .collect()
    }

    /// [`TimeModel::predict_quantiles`] for hindsight samples, one forward pass per map.
    pub fn predict_samples_quantiles(
        &self,
        maps: &[Maze],
        samples: &[TimeSample],
        device: &Device,
    ) -> Vec<Vec<f32>> {
        let mut out = vec![Vec::new(); samples.len()];
        let mut by_map: std::collections::BTreeMap<u32, Vec<usize>> = Default::default();
        for (k, s) in samples.iter().enumerate() {
            by_map.entry(s.map).or_default().push(k);
        }
        for (m, idx) in by_map {
            let pairs: Vec<_> = idx
                .iter()
                .map(|&k| (pos(samples[k].start), pos(samples[k].goal)))
                .collect();
            for (k, p) in idx
                .iter()
                .zip(self.predict_quantiles(&maps[m as usize], &pairs, device))
            {
                out[*k] = p;
            }
        }
        out
    }
}

fn pos(p: [f32; 2]) -> [f64; 2] {
    [f64::from(p[0]), f64::from(p[1])]
}

/// Fits [`TimePredictorConfig::calibration`] for `model` on the held-out maps of `data` (the
/// maps training validated on, by `cfg.holdout`; samples drawn as training's validation draws
/// them): per map size, the shift that makes each quantile output cover its level, then a
/// least-squares line of shift against size (weighted by samples), so any size gets one.
/// Returns the model with the calibration set; a single-output model is returned unchanged.
pub fn fit_calibration(
    mut model: TimeModel,
    data: &Dataset,
    cfg: &TrainConfig,
    device: &Device,
) -> Result<TimeModel, LearnError> {
    let levels = model.config.quantiles.clone();
    if levels.is_empty() {
        return Ok(model);
    }
    let val: Vec<TimeSample> =
        hindsight_samples(data, cfg.val_samples.max(1), cfg.max_gap, cfg.seed ^ 0x7a1)
            .into_iter()
            .filter(|s| is_holdout(s.map, cfg.holdout))
            .collect();
    if val.is_empty() {
        return Err(LearnError::Data(
            "no held-out samples to calibrate on".into(),
        ));
    }
    model.config.calibration.clear();
    let rows = model.predict_samples_quantiles(&data.maps, &val, device);
    let size_of = |s: &TimeSample| {
        let m = &data.maps[s.map as usize];
        m.rows().max(m.cols())
    };
    let mut sizes: Vec<usize> = val.iter().map(size_of).collect();
    sizes.sort_unstable();
    sizes.dedup();
    let mut calibration = Vec::with_capacity(levels.len());
    for (k, &q) in levels.iter().enumerate() {
        // (size / 10, shift, samples) per size: the q-quantile of the residuals.
        let mut points = Vec::with_capacity(sizes.len());
        for &z in &sizes {
            let mut r: Vec<f64> = val
                .iter()
                .zip(&rows)
                .filter(|(s, _)| size_of(s) == z)
                .map(|(s, row)| f64::from(s.steps) - f64::from(row[k]))
                .collect();
            r.sort_by(f64::total_cmp);
            let at = ((q * r.len() as f64).ceil() as usize).clamp(1, r.len()) - 1;
            points.push((z as f64 / 10.0, r[at], r.len() as f64));
        }
        let w: f64 = points.iter().map(|p| p.2).sum();
        let mx = points.iter().map(|p| p.0 * p.2).sum::<f64>() / w;
        let my = points.iter().map(|p| p.1 * p.2).sum::<f64>() / w;
        let sxx: f64 = points.iter().map(|p| p.2 * (p.0 - mx).powi(2)).sum();
        let sxy: f64 = points.iter().map(|p| p.2 * (p.0 - mx) * (p.1 - my)).sum();
        let b = if sxx > 1e-12 { sxy / sxx } else { 0.0 };
        calibration.push([my - b * mx, b]);
    }
    model.config.calibration = calibration;
    Ok(model)
}

/// What training reports.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TrainReport {
    /// Optimiser steps taken.
    pub steps: usize,
    /// Wall-clock seconds.
    pub seconds: f64,
    /// Validation metrics of the kept (best) model (least MAE, or least mean pinball loss for a
    /// quantile model).
    pub validation: Metrics,
    /// `(step, minibatch loss, validation MAE)` at each validation.
    pub history: Vec<(usize, f64, f64)>,
}

/// The maps held out for validation.
pub fn is_holdout(map: u32, holdout: usize) -> bool {
    holdout > 0 && (map as usize).is_multiple_of(holdout)
}

/// Trains on `data`, validating on its held-out maps, and keeps the best model.
pub fn train_time_predictor(
    data: &Dataset,
    cfg: &TrainConfig,
    device: &Device,
    progress: &mut dyn FnMut(TrainProgress),
) -> Result<(TimeModel, TrainReport), LearnError> {
    let started = Instant::now();
    if cfg.triangle > 0.0 && !cfg.queries_per_map.max(3).is_multiple_of(3) {
        return Err(LearnError::Data(
            "with the triangle term, queries_per_map must be a multiple of 3".into(),
        ));
    }
    if !cfg.model.quantiles_valid() {
        return Err(LearnError::Data(format!(
            "quantile levels must increase strictly inside (0, 1), got {:?}",
            cfg.model.quantiles
        )));
    }
    let (by_map, train_maps) = training_trajectories(data, cfg.holdout);
    if train_maps.is_empty() {
        return Err(LearnError::Data(
            "no training trajectories (all maps held out?)".into(),
        ));
    }
    let val: Vec<TimeSample> =
        hindsight_samples(data, cfg.val_samples.max(1), cfg.max_gap, cfg.seed ^ 0x7a1)
            .into_iter()
            .filter(|s| is_holdout(s.map, cfg.holdout))
            .collect();

    let ad = device.clone().autodiff();
    ad.seed(cfg.seed);
    let mut net = cfg.model.init(&ad);
    let mut optim = AdamConfig::new().init();
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
    let mut best: Option<(f64, TimePredictor, Metrics)> = None;
    let mut report = TrainReport::default();
    let mut since_best = 0;
    let mut last_val = f64::NAN;
    for step in 1..=cfg.max_steps {
        let (maps, queries, targets) = draw_batch(data, &by_map, &train_maps, cfg, &mut rng);
        let mq: Vec<MapQueries<'_>> = maps
            .iter()
            .zip(&queries)
            .map(|(m, q)| MapQueries { maze: m, pairs: q })
            .collect();
        let batch = TimeBatch::new(&mq, &cfg.model, &ad);
        let pred = net.forward(&batch, &cfg.model);
        let loss = time_loss(pred, &targets, cfg, &ad);
        let loss_value = crate::records::scalar(loss.clone());
        let grads = GradientsParams::from_grads(loss.backward(), &net);
        net = optim.step(cfg.learning_rate, net, grads);
        report.steps = step;

        if step % cfg.eval_every.max(1) == 0 || step == cfg.max_steps {
            let model = TimeModel {
                net: net.valid(),
                config: cfg.model.clone(),
            };
            let m = model_metrics(&model, &data.maps, &val, device);
            last_val = m.mae;
            report.history.push((step, loss_value, m.mae));
            // Quantile models keep the weights of the least mean pinball loss, the others the
            // least MAE.
            let score = if m.quantiles.is_empty() {
                m.mae
            } else {
                m.quantiles.iter().map(|q| q.pinball).sum::<f64>() / m.quantiles.len() as f64
            };
            if best.as_ref().is_none_or(|(b, _, _)| score < *b) {
                best = Some((score, net.clone(), m));
                since_best = 0;
            } else {
                since_best += 1;
            }
        }
        progress(TrainProgress {
            step,
            max_steps: cfg.max_steps,
            loss: loss_value,
            val_mae: last_val,
        });
        if since_best >= cfg.patience.max(1) {
            break;
        }
    }
    let (_, net, validation) = best.unwrap_or((f64::NAN, net, Metrics::default()));
    report.validation = validation;
    report.seconds = started.elapsed().as_secs_f64();
    Ok((
        TimeModel {
            net: net.valid(),
            config: cfg.model.clone(),
        },
        report,
    ))
}

/// The trajectories to train on, by map (those of at least three points on maps not held
/// out), and the maps that have any.
fn training_trajectories(data: &Dataset, holdout: usize) -> (Vec<Vec<usize>>, Vec<usize>) {
    let mut by_map: Vec<Vec<usize>> = vec![Vec::new(); data.maps.len()];
    for (t, tr) in data.trajectories.iter().enumerate() {
        if tr.positions.len() >= 3 && !is_holdout(tr.map, holdout) {
            by_map[tr.map as usize].push(t);
        }
    }
    let train_maps: Vec<usize> = (0..by_map.len())
        .filter(|m| !by_map[*m].is_empty())
        .collect();
    (by_map, train_maps)
}

/// A query of the time predictor: from one point to another, metres.
type Query = ([f64; 2], [f64; 2]);

/// One batch: `cfg.maps_per_batch` maps drawn from `train_maps` (with size buckets, the
/// first one's band of sizes, [`size_band`], for the others), each with
/// `cfg.queries_per_map` (at least 3) queries between points of its trajectories at most
/// `cfg.max_gap` steps apart (as triples `a -> b`, `b -> c`, `a -> c` with the triangle term),
/// and the steps between them as targets.
fn draw_batch<'d>(
    data: &'d Dataset,
    by_map: &[Vec<usize>],
    train_maps: &[usize],
    cfg: &TrainConfig,
    rng: &mut ChaCha8Rng,
) -> (Vec<&'d Maze>, Vec<Vec<Query>>, Vec<f32>) {
    let k = cfg.queries_per_map.max(3);
    let mut queries: Vec<Vec<Query>> = Vec::with_capacity(cfg.maps_per_batch);
    let mut targets: Vec<f32> = Vec::with_capacity(cfg.maps_per_batch * k);
    let mut maps: Vec<&Maze> = Vec::with_capacity(cfg.maps_per_batch);
    let mut band: Option<Vec<usize>> = None;
    for _ in 0..cfg.maps_per_batch {
        let from = band.as_deref().unwrap_or(train_maps);
        let m = from[rng.random_range(0..from.len())];
        if cfg.size_buckets && band.is_none() {
            let size = size_band(&data.maps[m]);
            band = Some(
                train_maps
                    .iter()
                    .copied()
                    .filter(|&n| size_band(&data.maps[n]) == size)
                    .collect(),
            );
        }
        maps.push(&data.maps[m]);
        let mut q = Vec::with_capacity(k);
        while q.len() < k {
            let tr = &data.trajectories[by_map[m][rng.random_range(0..by_map[m].len())]];
            let n = tr.positions.len();
            let p = |i: usize| pos(tr.positions[i]);
            if cfg.triangle > 0.0 {
                let a = rng.random_range(0..n - 2);
                let c = rng.random_range(a + 2..=(a + cfg.max_gap).clamp(a + 2, n - 1));
                let b = rng.random_range(a + 1..c);
                q.extend([(p(a), p(b)), (p(b), p(c)), (p(a), p(c))]);
                targets.extend([(b - a) as f32, (c - b) as f32, (c - a) as f32]);
            } else {
                let a = rng.random_range(0..n - 1);
                let b = rng.random_range(a + 1..=(a + cfg.max_gap).min(n - 1));
                q.push((p(a), p(b)));
                targets.push((b - a) as f32);
            }
        }
        queries.push(q);
    }
    (maps, queries, targets)
}

/// The training loss of predictions `pred` for `targets`: L1 (or the mean pinball loss over
/// the quantile outputs), plus `lambda` times the ranking term averaged over the outputs, plus
/// the triangle term on the typical output's triples.
fn time_loss(pred: Tensor<2>, targets: &[f32], cfg: &TrainConfig, device: &Device) -> Tensor<1> {
    let b = targets.len();
    let target = Tensor::<2>::from_data(TensorData::new(targets.to_vec(), [b, 1]), device);
    let levels = &cfg.model.quantiles;
    let column = |k: usize| pred.clone().narrow(1, k, 1);
    let mut loss = if levels.is_empty() {
        l1(pred.clone(), target)
    } else {
        // The pinball loss per quantile output, averaged over the outputs.
        let mut sum = pinball(column(0), target.clone(), levels[0]);
        for (k, &q) in levels.iter().enumerate().skip(1) {
            sum = sum + pinball(column(k), target.clone(), q);
        }
        sum / levels.len() as f64
    };
    if cfg.lambda > 0.0 {
        // The ranking term on each output: every quantile should order the legs.
        let q = cfg.model.outputs();
        let mut sum = trl(column(0), targets, cfg.margin);
        for k in 1..q {
            sum = sum + trl(column(k), targets, cfg.margin);
        }
        loss = loss + sum * (cfg.lambda / q as f64);
    }
    if cfg.triangle > 0.0 {
        let t = b / 3;
        let legs = column(cfg.model.typical_output()).reshape([t, 3]);
        let ab = legs.clone().narrow(1, 0, 1);
        let bc = legs.clone().narrow(1, 1, 1);
        let ac = legs.narrow(1, 2, 1);
        loss = loss + triangle(ab, bc, ac) * cfg.triangle;
    }
    loss
}

#[cfg(test)]
mod tests {
    use super::*;
    use stl_dynamics::{DatasetConfig, generate_dataset};

    #[test]
    fn size_buckets_draw_a_batchs_maps_from_one_band_of_sizes() {
        // Mazes of 5 and 9 cells a side (bands of 32 and 128 cells) and floors of 25 to 40.
        let config = DatasetConfig {
            sizes: vec![5, 9],
            maps: 12,
            trajectories_per_map: 2,
            buildings: 4,
            building_sizes: vec![25, 40],
            seed: 3,
            ..Default::default()
        };
        let data = generate_dataset(&config, |_, _| ()).unwrap();
        let (by_map, train_maps) = training_trajectories(&data, 0);
        let bands = |maps: &[&Maze]| {
            let mut b: Vec<usize> = maps.iter().map(|m| size_band(m)).collect();
            b.dedup();
            b.len()
        };
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mixed = TrainConfig::default();
        let bucketed = TrainConfig {
            size_buckets: true,
            ..TrainConfig::default()
        };
        let (mut seen_mixed, mut all_bands) = (false, std::collections::BTreeSet::new());
        for _ in 0..40 {
            let (maps, queries, targets) =
                draw_batch(&data, &by_map, &train_maps, &bucketed, &mut rng);
            assert_eq!(bands(&maps), 1);
            assert_eq!((maps.len(), targets.len()), (8, 8 * 24));
            assert!(queries.iter().all(|q| q.len() == 24));
            all_bands.insert(size_band(maps[0]));
            let (maps, _, _) = draw_batch(&data, &by_map, &train_maps, &mixed, &mut rng);
            seen_mixed |= bands(&maps) > 1;
        }
        // Every band gets batches of its own; without buckets, bands mix in a batch.
        assert!(all_bands.len() >= 3, "{all_bands:?}");
        assert!(seen_mixed);
        assert_eq!(size_band(&Maze::open(5, 5, 1.0).unwrap()), 32);
        assert_eq!(size_band(&Maze::open(8, 8, 1.0).unwrap()), 64);
    }
}
