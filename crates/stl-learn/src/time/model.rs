//! The time predictor of the paper's Sec. V-B: a CNN maze encoder (a dense feature map and a
//! global embedding), features sampled bilinearly at the start and goal after the world-to-grid
//! conversion, geometric features of the pair (offsets, distances, Fourier encodings), and an
//! MLP regressor with a softplus output.
//!
//! With [`TimePredictorConfig::quantiles`] the head has one output per quantile of the executed
//! duration: the first is a softplus, each next one adds a softplus to the previous,
//! so the quantiles never cross. With no quantiles it is the paper's single output.
//!
//! Any map size works: the convolutions use `same` padding and the global embedding is a mean
//! over the map's own cells (a mask excludes the padding that batches of different sizes need).

use burn::nn::conv::{Conv2d, Conv2dConfig};
use burn::nn::{Linear, LinearConfig, PaddingConfig2d};
use burn::prelude::*;
use burn::tensor::activation::{relu, softplus};
use burn::tensor::ops::{GridSampleOptions, GridSamplePaddingMode, InterpolateMode};
use serde::{Deserialize, Serialize};
use stl_maze::Maze;

/// Sizes of the time predictor. Saved beside the weights and checked on load.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TimePredictorConfig {
    /// Format version of the model (bump when the architecture changes).
    pub version: u32,
    /// Channels of every convolution.
    pub channels: usize,
    /// Number of 3x3 convolutions.
    pub conv_layers: usize,
    /// Width of the MLP's hidden layers.
    pub hidden: usize,
    /// Fourier frequencies per offset component.
    pub fourier: usize,
    /// The softplus output is multiplied by this many steps.
    pub output_scale: f64,
    /// Quantile levels of the outputs, strictly increasing in (0, 1); empty: the paper's single
    /// output (trained with L1). Cards written before quantiles existed read empty.
    #[serde(default)]
    pub quantiles: Vec<f64>,
    /// Guidance features beside the paper's: the BFS path length between the start and goal
    /// cells and the map's rows and columns (each in cells, over 10). Four 3x3 convolutions see
    /// 9 cells across, too few to find the way around a wall on a large map, and a mean over
    /// the cells does not tell a map's size. Cards written before it read `false`.
    #[serde(default)]
    pub guidance: bool,
    /// Post-hoc calibration per quantile output: `[a, b]` adds `a + b * size / 10` steps, `size`
    /// the map's larger side in cells, fitted on held-out maps so that each quantile covers its
    /// level at every map size (`fit_calibration`). Empty: none.
    #[serde(default)]
    pub calibration: Vec<[f64; 2]>,
}

impl Default for TimePredictorConfig {
    fn default() -> Self {
        TimePredictorConfig {
            version: 2,
            channels: 16,
            conv_layers: 4,
            hidden: 64,
            fourier: 4,
            output_scale: 10.0,
            quantiles: vec![0.1, 0.5],
            guidance: true,
            calibration: Vec::new(),
        }
    }
}

impl TimePredictorConfig {
    /// Number of outputs per query: one per quantile, or one.
    pub fn outputs(&self) -> usize {
        self.quantiles.len().max(1)
    }

    /// The output read as the typical duration: the quantile nearest the median (the single
    /// output without quantiles).
    pub fn typical_output(&self) -> usize {
        (0..self.quantiles.len())
            .min_by(|&a, &b| {
                let d = |k: usize| (self.quantiles[k] - 0.5).abs();
                d(a).total_cmp(&d(b))
            })
            .unwrap_or(0)
    }

    /// The calibrated outputs of one query on a map whose larger side is `size` cells: each
    /// output moved by its calibration, then kept non-negative and non-decreasing.
    pub fn calibrated(&self, row: &mut [f32], size: usize) {
        let s = size as f64 / 10.0;
        let mut floor = 0.0f32;
        for (k, v) in row.iter_mut().enumerate() {
            if let Some([a, b]) = self.calibration.get(k) {
                *v += (a + b * s) as f32;
            }
            *v = v.max(floor);
            floor = *v;
        }
    }

    /// Whether the quantile levels are valid: strictly increasing, inside (0, 1).
    pub fn quantiles_valid(&self) -> bool {
        self.quantiles.iter().all(|q| *q > 0.0 && *q < 1.0)
            && self.quantiles.windows(2).all(|w| w[0] < w[1])
    }

    /// Number of geometric features.
    pub fn geometric_features(&self) -> usize {
        4 + 4 * self.fourier + 3 * usize::from(self.guidance)
    }

    /// The model with freshly initialised weights on `device` (seed it first for determinism).
    pub fn init(&self, device: &Device) -> TimePredictor {
        let mut convs = Vec::with_capacity(self.conv_layers);
        let mut c_in = 2;
        for _ in 0..self.conv_layers.max(1) {
            convs.push(
                Conv2dConfig::new([c_in, self.channels], [3, 3])
                    .with_padding(PaddingConfig2d::Same)
                    .init(device),
            );
            c_in = self.channels;
        }
        let input = 3 * self.channels + self.geometric_features();
        TimePredictor {
            convs,
            hidden1: LinearConfig::new(input, self.hidden).init(device),
            hidden2: LinearConfig::new(self.hidden, self.hidden).init(device),
            output: LinearConfig::new(self.hidden, self.outputs()).init(device),
        }
    }
}

/// The network's weights.
#[derive(Module, Debug)]
pub struct TimePredictor {
    convs: Vec<Conv2d>,
    hidden1: Linear,
    hidden2: Linear,
    output: Linear,
}

/// The queries of one map: `(start, goal)` in world coordinates.
#[derive(Clone, Copy, Debug)]
pub struct MapQueries<'a> {
    /// The map.
    pub maze: &'a Maze,
    /// Start and goal positions.
    pub pairs: &'a [([f64; 2], [f64; 2])],
}

/// A batch as tensors: maps padded to a common size, sampling grids and geometric features.
#[derive(Clone, Debug)]
pub struct TimeBatch {
    /// `[M, 2, H, W]`: obstacle channel, valid-cell channel.
    pub maps: Tensor<4>,
    /// `[M, K, 1, 2]`: start positions in grid_sample coordinates.
    pub start: Tensor<4>,
    /// `[M, K, 1, 2]`: goal positions.
    pub goal: Tensor<4>,
    /// `[M * K, G]`.
    pub geometric: Tensor<2>,
    /// Maps and queries per map.
    pub shape: (usize, usize),
}

/// Grid coordinates (cell units, cell centres at `k + 0.5`) to `grid_sample` coordinates with
/// `align_corners = true` on a padded map of `w x h` cells.
pub fn normalised(cells: [f64; 2], w: usize, h: usize) -> [f32; 2] {
    let n = |v: f64, size: usize| {
        if size <= 1 {
            0.0
        } else {
            2.0 * (v - 0.5) / (size as f64 - 1.0) - 1.0
        }
    };
    [n(cells[0], w) as f32, n(cells[1], h) as f32]
}

impl TimeBatch {
    /// Builds a batch; every map must have the same number of queries.
    pub fn new(queries: &[MapQueries<'_>], config: &TimePredictorConfig, device: &Device) -> Self {
        let m = queries.len();
        let k = queries.first().map_or(0, |q| q.pairs.len());
        assert!(
            queries.iter().all(|q| q.pairs.len() == k),
            "equal queries per map"
        );
        let h = queries.iter().map(|q| q.maze.rows()).max().unwrap_or(1);
        let w = queries.iter().map(|q| q.maze.cols()).max().unwrap_or(1);
        let mut maps = vec![0f32; m * 2 * h * w];
        let mut start = Vec::with_capacity(m * k * 2);
        let mut goal = Vec::with_capacity(m * k * 2);
        let g = config.geometric_features();
        let mut geo = Vec::with_capacity(m * k * g);
        for (i, q) in queries.iter().enumerate() {
            let maze = q.maze;
            for r in 0..h {
                for c in 0..w {
                    let inside = r < maze.rows() && c < maze.cols();
                    let blocked = !inside || maze.is_obstacle(stl_maze::Cell::new(r, c));
                    maps[((i * 2) * h + r) * w + c] = if blocked { 1.0 } else { 0.0 };
                    maps[((i * 2 + 1) * h + r) * w + c] = if inside { 1.0 } else { 0.0 };
                }
            }
            let s = maze.cell_size();
            let size = maze.rows().max(maze.cols()) as f64;
            let mut searches = std::collections::HashMap::new();
            for (a, b) in q.pairs {
                let (ca, cb) = ([a[0] / s, a[1] / s], [b[0] / s, b[1] / s]);
                start.extend(normalised(ca, w, h));
                goal.extend(normalised(cb, w, h));
                let (dx, dy) = (cb[0] - ca[0], cb[1] - ca[1]);
                geo.extend([
                    (dx / 10.0) as f32,
                    (dy / 10.0) as f32,
                    (dx.hypot(dy) / 10.0) as f32,
                    ((dx.abs() + dy.abs()) / 10.0) as f32,
                ]);
                for f in 0..config.fourier {
                    let w = std::f64::consts::PI * (1u32 << f) as f64 / size;
                    geo.extend([
                        (w * dx).sin() as f32,
                        (w * dx).cos() as f32,
                        (w * dy).sin() as f32,
                        (w * dy).cos() as f32,
                    ]);
                }
                if config.guidance {
                    geo.extend([
                        path_cells(maze, *a, *b, &mut searches) / 10.0,
                        maze.rows() as f32 / 10.0,
                        maze.cols() as f32 / 10.0,
                    ]);
                }
            }
        }
        TimeBatch {
            maps: Tensor::from_data(TensorData::new(maps, [m, 2, h, w]), device),
            start: Tensor::from_data(TensorData::new(start, [m, k, 1, 2]), device),
            goal: Tensor::from_data(TensorData::new(goal, [m, k, 1, 2]), device),
            geometric: Tensor::from_data(TensorData::new(geo, [m * k, g]), device),
            shape: (m, k),
        }
    }
}

/// BFS distance in cells between the cells of `a` and `b` (one search per start cell, kept
/// in `searches`); a point off the map or an unreachable goal reads as the Manhattan distance,
/// a finite stand-in (the planner asks only about reachable pairs).
fn path_cells(
    maze: &Maze,
    a: [f64; 2],
    b: [f64; 2],
    searches: &mut std::collections::HashMap<stl_maze::Cell, Option<stl_maze::Reachability>>,
) -> f32 {
    let s = maze.cell_size();
    let manhattan = ((b[0] - a[0]).abs() + (b[1] - a[1]).abs()) / s;
    let (Some(ca), Some(cb)) = (maze.cell_of(a), maze.cell_of(b)) else {
        return manhattan as f32;
    };
    let reach = searches.entry(ca).or_insert_with(|| maze.bfs(ca).ok());
    reach
        .as_ref()
        .and_then(|r| r.distance(cb))
        .map_or(manhattan as f32, |d| d as f32)
}

fn sampling() -> GridSampleOptions {
    GridSampleOptions::new(InterpolateMode::Bilinear)
        .with_padding_mode(GridSamplePaddingMode::Border)
        .with_align_corners(true)
}

/// Bilinear samples of `features` `[M, C, H, W]` at `grid` `[M, K, 1, 2]`, as `[M * K, C]`.
pub fn sample_at(features: Tensor<4>, grid: Tensor<4>) -> Tensor<2> {
    let [m, c, _, _] = features.dims();
    let k = grid.dims()[1];
    // [M, C, K, 1] -> [M, K, C, 1] -> [M*K, C]
    features
        .grid_sample_2d(grid, sampling())
        .swap_dims(1, 2)
        .reshape([m * k, c])
}

impl TimePredictor {
    /// The encoder's convolution weights, flattened (for inspection, e.g. that training moves
    /// them).
    pub fn encoder_weights(&self) -> Vec<f32> {
        self.convs
            .iter()
            .flat_map(|c| {
                c.weight
                    .val()
                    .into_data()
                    .try_to_vec::<f32>()
                    .unwrap_or_default()
            })
            .collect()
    }

    /// Predicted steps `[M * K, Q]` (one column per quantile, non-decreasing along a row; `Q =
    /// 1` without quantiles), non-negative.
    pub fn forward(&self, batch: &TimeBatch, config: &TimePredictorConfig) -> Tensor<2> {
        let (m, k) = batch.shape;
        let valid = batch.maps.clone().narrow(1, 1, 1);
        let mut x = batch.maps.clone();
        for conv in &self.convs {
            x = relu(conv.forward(x));
        }
        let c = x.dims()[1];
        let count = valid.clone().sum_dims(&[2, 3]).clamp_min(1.0);
        let global = (x.clone() * valid).sum_dims(&[2, 3]) / count; // [M, C, 1, 1]
        let global = global
            .reshape([m, 1, c])
            .repeat_dim(1, k)
            .reshape([m * k, c]);
        let at_start = sample_at(x.clone(), batch.start.clone());
        let at_goal = sample_at(x, batch.goal.clone());
        let h = Tensor::cat(vec![at_start, at_goal, global, batch.geometric.clone()], 1);
        let h = relu(self.hidden1.forward(h));
        let h = relu(self.hidden2.forward(h));
        let increments = softplus(self.output.forward(h), 1.0) * config.output_scale;
        let q = config.outputs();
        if q == 1 {
            return increments;
        }
        // Cumulative sums along the row, as a product with an upper-triangular matrix of ones.
        let mut upper = vec![0f32; q * q];
        for i in 0..q {
            for j in i..q {
                upper[i * q + j] = 1.0;
            }
        }
        let device = increments.device();
        increments.matmul(Tensor::from_data(TensorData::new(upper, [q, q]), &device))
    }
}
