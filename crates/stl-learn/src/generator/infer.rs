//! Autoregressive generation: the context once, then one cached step per trajectory token; a
//! batch may hold several tasks (or several candidates of one task).

use burn::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use stl_maze::Maze;

use super::features::{TokenFeaturizer, context_batch, traj_tensors};
use super::model::{GeneratorConfig, TrajectoryTransformer};
use super::task::GenTask;

/// A trained generator with its configuration.
#[derive(Clone, Debug)]
pub struct GeneratorModel {
    /// The weights.
    pub net: TrajectoryTransformer,
    /// The sizes.
    pub config: GeneratorConfig,
}

/// One standard normal draw (Box-Muller).
fn normal(rng: &mut ChaCha8Rng) -> f64 {
    let u: f64 = rng.random_range(f64::EPSILON..1.0);
    let v: f64 = rng.random::<f64>();
    (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
}

/// Turns `[B, G, 2k]` offsets (cell units) of token `g` into positions after `fed[i][g*k]`.
fn push_offsets(
    fed: &mut [Vec<[f64; 2]>],
    offsets: &[f32],
    g: usize,
    k: usize,
    cells: &[f64],
    noise: &[f64],
    rng: &mut ChaCha8Rng,
) {
    for (i, f) in fed.iter_mut().enumerate() {
        let last = f[g * k];
        for j in 0..k {
            let o = &offsets[(i * k + j) * 2..(i * k + j) * 2 + 2];
            let (mut dx, mut dy) = (f64::from(o[0]), f64::from(o[1]));
            if noise[i] > 0.0 {
                dx += noise[i] * normal(rng);
                dy += noise[i] * normal(rng);
            }
            f.push([last[0] + dx * cells[i], last[1] + dy * cells[i]]);
        }
    }
}

fn to_vec(t: Tensor<3>) -> Vec<f32> {
    t.into_data().try_to_vec::<f32>().unwrap_or_default()
}

impl GeneratorModel {
    /// Trajectories for `items` (map, task), `task.steps + 1` points each, from one context pass
    /// and one cached step per token. `noise[i]` (cell units, 0 = the mean prediction) perturbs
    /// item `i`'s predicted offsets, seeded by `seed`, so that a batch of copies of one task gives
    /// distinct candidates.
    ///
    /// ```
    /// use stl_learn::generator::{SubTask, SubTaskKind};
    /// use stl_learn::{GenTask, GeneratorConfig, GeneratorModel, device};
    /// use stl_maze::{Cell, CellRect, Maze};
    /// let maze = Maze::from_text("#####\n#...#\n#.#.#\n#...#\n#####", 12.0).unwrap();
    /// let dev = device("flex").unwrap();
    /// let config = GeneratorConfig { d_model: 16, heads: 2, layers: 1, ..Default::default() };
    /// let model = GeneratorModel { net: config.init(&dev), config }; // untrained
    /// let goal = Cell::new(3, 3);
    /// let task = GenTask {
    ///     start: maze.centre_of(Cell::new(1, 1)),
    ///     subtasks: vec![SubTask {
    ///         kind: SubTaskKind::Reach,
    ///         rect: CellRect::single(goal),
    ///         target: maze.centre_of(goal),
    ///         window: (20, 24),
    ///         time: 22,
    ///     }],
    ///     steps: 22,
    /// };
    /// // The mean prediction and one sampled candidate, in one batch.
    /// let out = model.generate(&[(&maze, &task), (&maze, &task)], &[0.0, 0.1], 7, &dev);
    /// assert_eq!((out.len(), out[0].len()), (2, 23));
    /// assert_eq!(out[0][0], task.start);
    /// ```
    pub fn generate(
        &self,
        items: &[(&Maze, &GenTask)],
        noise: &[f64],
        seed: u64,
        device: &Device,
    ) -> Vec<Vec<[f64; 2]>> {
        self.run(items, noise, seed, device, true)
    }

    /// The same trajectories from a full pass over the whole prefix at every token (no cache):
    /// the reference for [`GeneratorModel::generate`], and its baseline in the benchmarks.
    pub fn generate_uncached(
        &self,
        items: &[(&Maze, &GenTask)],
        noise: &[f64],
        seed: u64,
        device: &Device,
    ) -> Vec<Vec<[f64; 2]>> {
        self.run(items, noise, seed, device, false)
    }

    fn run(
        &self,
        items: &[(&Maze, &GenTask)],
        noise: &[f64],
        seed: u64,
        device: &Device,
        cached: bool,
    ) -> Vec<Vec<[f64; 2]>> {
        if items.is_empty() {
            return Vec::new();
        }
        let cfg = &self.config;
        let k = cfg.steps_per_token.max(1);
        let b = items.len();
        let g_max = items
            .iter()
            .map(|(_, t)| t.steps.div_ceil(k))
            .max()
            .unwrap_or(0);
        let mut fed: Vec<Vec<[f64; 2]>> = items.iter().map(|(_, t)| vec![t.start]).collect();
        if g_max == 0 {
            return fed;
        }
        let noise: Vec<f64> = (0..b)
            .map(|i| noise.get(i).copied().unwrap_or(0.0))
            .collect();
        let cells: Vec<f64> = items.iter().map(|(m, _)| m.cell_size()).collect();
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let feat: Vec<TokenFeaturizer<'_>> = items
            .iter()
            .map(|(m, t)| TokenFeaturizer::new(m, t, cfg))
            .collect();
        let ctx = context_batch(items, cfg, device);
        let mut cache = cached.then(|| self.net.prefill(&ctx));
        for g in 0..g_max {
            let offsets = match cache.as_mut() {
                Some(cache) => {
                    let (mut f, mut p) = (Vec::new(), Vec::new());
                    for (fz, fd) in feat.iter().zip(&fed) {
                        fz.token(fd, g, &mut f, &mut p);
                    }
                    let (f, p) = traj_tensors(f, p, b, 1, cfg, device);
                    to_vec(self.net.step(cache, f, p))
                }
                None => {
                    let (mut f, mut p) = (Vec::new(), Vec::new());
                    for (fz, fd) in feat.iter().zip(&fed) {
                        for h in 0..=g {
                            fz.token(fd, h, &mut f, &mut p);
                        }
                    }
                    let (f, p) = traj_tensors(f, p, b, g + 1, cfg, device);
                    let out = self.net.forward(&ctx, f, p).narrow(1, g, 1);
                    to_vec(out)
                }
            };
            push_offsets(&mut fed, &offsets, g, k, &cells, &noise, &mut rng);
        }
        for (f, (_, t)) in fed.iter_mut().zip(items) {
            f.truncate(t.steps + 1);
        }
        fed
    }
}
