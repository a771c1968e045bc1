//! Offline, task-agnostic trajectory data (in the manner of D4RL's maze2d): points move along
//! BFS paths between random goals on many seeded maps, executed by each motion model; plus
//! hindsight samples of travel times for the time predictor.

use std::collections::HashMap;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use stl_maze::{BuildingLayout, Cell, Maze, perfect_maze, random_obstacles};

use crate::error::DynamicsError;
use crate::reference::{SpeedProfile, follow_polyline};
use crate::rollout::{DynamicsKind, Vehicle};

/// What to generate.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DatasetConfig {
    /// Map sizes (square, in cells); each map picks one at random.
    pub sizes: Vec<usize>,
    /// Number of maps.
    pub maps: usize,
    /// Trajectories per map.
    pub trajectories_per_map: usize,
    /// Goals visited by one trajectory, at least 1.
    pub goals_per_trajectory: usize,
    /// Models that execute the trajectories, in turn.
    pub dynamics: Vec<DynamicsKind>,
    /// Cell size in metres.
    pub cell_size: f64,
    /// Share of braided mazes; the rest are random-obstacle maps.
    pub maze_share: f64,
    /// Waypoint jitter, as a fraction of the cell size (at most 0.3, so segments keep clear).
    pub jitter: f64,
    /// Cruise speed range, metres per step.
    pub speed: (f64, f64),
    /// Seed of everything.
    pub seed: u64,
    /// Building floors after the `maps` others (maps `maps..maps + buildings`): each a
    /// warehouse, an office floor or a hall ([`BuildingLayout`], drawn), so that a dataset
    /// with them holds every map of the same configuration without them.
    #[serde(default)]
    pub buildings: usize,
    /// The sides (cells) a building floor draws its rows and its columns from, each on its
    /// own; every one at least 9.
    #[serde(default = "default_building_sizes")]
    pub building_sizes: Vec<usize>,
}

/// Building floors from 9 to 200 cells a side.
fn default_building_sizes() -> Vec<usize> {
    vec![9, 15, 25, 40, 50, 80, 110, 150, 200]
}

impl Default for DatasetConfig {
    fn default() -> Self {
        DatasetConfig {
            sizes: vec![5, 7, 9, 11, 13, 15],
            maps: 200,
            trajectories_per_map: 8,
            goals_per_trajectory: 3,
            dynamics: DynamicsKind::ALL.to_vec(),
            cell_size: 12.0,
            maze_share: 0.75,
            jitter: 0.2,
            speed: (1.0, 3.0),
            seed: 0,
            buildings: 0,
            building_sizes: default_building_sizes(),
        }
    }
}

/// One executed trajectory on map `map` of its dataset.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Trajectory {
    /// Index of its map.
    pub map: u32,
    /// The motion model that executed it.
    pub dynamics: DynamicsKind,
    /// Executed positions, one per step.
    pub positions: Vec<[f32; 2]>,
}

/// A generated dataset.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Dataset {
    /// The configuration that produced it.
    pub config: DatasetConfig,
    /// The maps.
    pub maps: Vec<Maze>,
    /// The trajectories.
    pub trajectories: Vec<Trajectory>,
}

impl Dataset {
    /// Total number of trajectory steps (positions).
    pub fn steps(&self) -> usize {
        self.trajectories.iter().map(|t| t.positions.len()).sum()
    }

    /// The `q`-quantile (`q` in `[0, 1]`, clamped) of the executed per-step speeds over every
    /// trajectory, metres per step: with `q` near 1, the fastest the vehicles were observed to
    /// move, the data's figure for a planner's speed bound. `None` without any step.
    ///
    /// ```
    /// use stl_dynamics::{DatasetConfig, generate_dataset};
    /// let cfg = DatasetConfig { maps: 2, trajectories_per_map: 2, ..DatasetConfig::default() };
    /// let d = generate_dataset(&cfg, |_, _| {}).unwrap();
    /// let (median, top) = (d.observed_speed(0.5).unwrap(), d.observed_speed(1.0).unwrap());
    /// assert!(0.0 < median && median <= top);
    /// ```
    pub fn observed_speed(&self, q: f64) -> Option<f64> {
        let mut speeds: Vec<f32> = self
            .trajectories
            .iter()
            .flat_map(|t| {
                t.positions
                    .windows(2)
                    .map(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]))
            })
            .collect();
        if speeds.is_empty() {
            return None;
        }
        speeds.sort_by(f32::total_cmp);
        let k = (q.clamp(0.0, 1.0) * (speeds.len() - 1) as f64).round() as usize;
        Some(f64::from(speeds[k]))
    }
}

fn check(config: &DatasetConfig) -> Result<(), DynamicsError> {
    let bad = |m: &str| Err(DynamicsError::Config(m.to_string()));
    if config.sizes.is_empty() || config.sizes.iter().any(|s| *s < 3) {
        return bad("sizes must be non-empty and at least 3");
    }
    if config.dynamics.is_empty() {
        return bad("at least one motion model (dynamics) is needed");
    }
    if config.goals_per_trajectory == 0 {
        return bad("goals_per_trajectory must be at least 1");
    }
    if !(0.0..=0.3).contains(&config.jitter) {
        return bad("jitter must lie in [0, 0.3]");
    }
    if !(config.speed.0 > 0.0 && config.speed.0 <= config.speed.1) {
        return bad("speed range must be positive and ordered");
    }
    if !(0.0..=1.0).contains(&config.maze_share) {
        return bad("maze_share must lie in [0, 1]");
    }
    if config.buildings > 0
        && (config.building_sizes.is_empty()
            || config
                .building_sizes
                .iter()
                .any(|s| *s < BuildingLayout::MIN_SIDE))
    {
        return bad(&format!(
            "building_sizes must be non-empty and at least {} when there are buildings",
            BuildingLayout::MIN_SIDE
        ));
    }
    Ok(())
}

/// The map of index `k`: seeded by the dataset seed and `k` alone, so any map can be rebuilt
/// (a building floor from `k = config.maps` on).
pub fn dataset_map(config: &DatasetConfig, k: usize) -> Result<Maze, DynamicsError> {
    let mut rng =
        ChaCha8Rng::seed_from_u64(config.seed ^ (k as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15));
    if k >= config.maps {
        let side = |rng: &mut ChaCha8Rng| {
            config.building_sizes[rng.random_range(0..config.building_sizes.len())]
        };
        let (rows, cols) = (side(&mut rng), side(&mut rng));
        let layout = BuildingLayout::ALL[rng.random_range(0..BuildingLayout::ALL.len())];
        return Ok(layout.generate(rows, cols, config.cell_size, rng.random())?);
    }
    let size = config.sizes[rng.random_range(0..config.sizes.len())];
    let seed = rng.random::<u64>();
    Ok(if rng.random_bool(config.maze_share) {
        perfect_maze(size, size, config.cell_size, 0.25, seed)?
    } else {
        random_obstacles(size, size, config.cell_size, 0.25, seed)?
    })
}

/// Generates the dataset, calling `progress(done, total)` after each map.
///
/// ```
/// use stl_dynamics::{DatasetConfig, generate_dataset};
/// let cfg = DatasetConfig { maps: 2, trajectories_per_map: 2, ..DatasetConfig::default() };
/// let d = generate_dataset(&cfg, |_, _| {}).unwrap();
/// assert_eq!((d.maps.len(), d.trajectories.len()), (2, 4));
/// ```
pub fn generate_dataset(
    config: &DatasetConfig,
    mut progress: impl FnMut(usize, usize),
) -> Result<Dataset, DynamicsError> {
    check(config)?;
    let total = config.maps + config.buildings;
    let mut maps = Vec::with_capacity(total);
    let mut trajectories = Vec::with_capacity(total * config.trajectories_per_map);
    for k in 0..total {
        let maze = dataset_map(config, k)?;
        let mut rng =
            ChaCha8Rng::seed_from_u64(config.seed.wrapping_add(k as u64).rotate_left(17) ^ 0xDA7A);
        let free: Vec<Cell> = maze.free_cells().collect();
        if free.len() < 2 {
            maps.push(maze);
            progress(k + 1, total);
            continue;
        }
        for j in 0..config.trajectories_per_map {
            let dynamics = config.dynamics[j % config.dynamics.len()];
            // A collision (rare: tracking error near a corner) redraws the trajectory.
            for _attempt in 0..8 {
                let reference = random_reference(&maze, &free, config, &mut rng)?;
                let run = Vehicle::new(dynamics).execute(&reference, Some(&maze))?;
                if run.collision.is_none() {
                    trajectories.push(Trajectory {
                        map: k as u32,
                        dynamics,
                        positions: run
                            .positions()
                            .iter()
                            .map(|p| [p[0] as f32, p[1] as f32])
                            .collect(),
                    });
                    break;
                }
            }
        }
        maps.push(maze);
        progress(k + 1, total);
    }
    Ok(Dataset {
        config: config.clone(),
        maps,
        trajectories,
    })
}

fn jittered(maze: &Maze, c: Cell, jitter: f64, rng: &mut ChaCha8Rng) -> [f64; 2] {
    let p = maze.centre_of(c);
    let j = jitter * maze.cell_size();
    if j == 0.0 {
        return p;
    }
    [
        p[0] + rng.random_range(-j..=j),
        p[1] + rng.random_range(-j..=j),
    ]
}

/// A reference through BFS paths from a random start to random goals, with jittered
/// waypoints (each inside its own cell, so every segment stays in the two cells it joins),
/// a random cruise speed and short random dwells at the goals.
fn random_reference(
    maze: &Maze,
    free: &[Cell],
    config: &DatasetConfig,
    rng: &mut ChaCha8Rng,
) -> Result<Vec<[f64; 2]>, DynamicsError> {
    let mut at = free[rng.random_range(0..free.len())];
    let cruise = rng.random_range(config.speed.0..=config.speed.1);
    let profile = SpeedProfile {
        cruise,
        accel: 0.5,
        corner: 0.5 * cruise,
    };
    let mut reference = vec![jittered(maze, at, config.jitter, rng)];
    for _ in 0..config.goals_per_trajectory {
        // Any other free cell (the caller guarantees two or more).
        let mut goal = free[rng.random_range(0..free.len() - 1)];
        if goal == at {
            goal = free[free.len() - 1];
        }
        let path = maze
            .bfs(at)?
            .path_to(maze, goal)
            .ok_or_else(|| DynamicsError::Config("generated map is not connected".into()))?;
        let mut waypoints = vec![*reference.last().expect("non-empty")];
        waypoints.extend(
            path[1..]
                .iter()
                .map(|c| jittered(maze, *c, config.jitter, rng)),
        );
        let leg = follow_polyline(&waypoints, &profile);
        reference.extend_from_slice(&leg[1..]);
        let dwell = rng.random_range(0..4);
        let last = *reference.last().expect("non-empty");
        reference.extend(std::iter::repeat_n(last, dwell));
        at = goal;
    }
    Ok(reference)
}

/// A hindsight travel-time sample: on map `map`, going from `start` to `goal` took `steps`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TimeSample {
    /// Map index.
    pub map: u32,
    /// Start position.
    pub start: [f32; 2],
    /// Goal position.
    pub goal: [f32; 2],
    /// Steps between them along one trajectory.
    pub steps: u32,
    /// The fewest steps between the same start and goal cells over the whole dataset.
    pub min_steps: u32,
}

/// Draws `per_trajectory` (start, goal) pairs from each trajectory, at most `max_gap` steps
/// apart, seeded; `min_steps` is the minimum over all drawn pairs between the same cells.
pub fn hindsight_samples(
    data: &Dataset,
    per_trajectory: usize,
    max_gap: usize,
    seed: u64,
) -> Vec<TimeSample> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut samples = Vec::with_capacity(data.trajectories.len() * per_trajectory);
    let mut keys = Vec::with_capacity(samples.capacity());
    for tr in &data.trajectories {
        let n = tr.positions.len();
        if n < 2 {
            continue;
        }
        let maze = &data.maps[tr.map as usize];
        for _ in 0..per_trajectory {
            let i = rng.random_range(0..n - 1);
            let j = rng.random_range(i + 1..=(i + max_gap.max(1)).min(n - 1));
            let (s, g) = (tr.positions[i], tr.positions[j]);
            let cell = |p: [f32; 2]| maze.cell_of([p[0] as f64, p[1] as f64]);
            keys.push((tr.map, cell(s), cell(g)));
            samples.push(TimeSample {
                map: tr.map,
                start: s,
                goal: g,
                steps: (j - i) as u32,
                min_steps: (j - i) as u32,
            });
        }
    }
    let mut best: HashMap<_, u32> = HashMap::new();
    for (k, s) in keys.iter().zip(&samples) {
        let e = best.entry(*k).or_insert(u32::MAX);
        *e = (*e).min(s.steps);
    }
    for (k, s) in keys.iter().zip(samples.iter_mut()) {
        s.min_steps = best[k];
    }
    samples
}
