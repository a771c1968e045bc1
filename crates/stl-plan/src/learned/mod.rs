//! The learned models behind the planner's seams (feature `learned`): the time predictor
//! behind the travel-time seam and the trajectory Transformer behind the generator seam, and
//! the default models committed in this package's `models/` (embedded in the binary).

mod models;
mod post;
mod task;

pub use models::{LearnedModels, LearnedTravelTime};
pub use post::{PostProcess, cut_loops, fit_to_length, keep_clear, smooth, smooth_and_retime};
pub use task::{eager_visits, request_task};

use post::loop_regions;
use task::arrivals;

use std::sync::Arc;

use stl_learn::generator::features::seen_whole;
use stl_learn::{
    Device, GenTask, GeneratorModel, RolloutMode, RolloutOptions, Stop, TokenAllowance,
};
use stl_maze::Maze;

use crate::chaining::Chaining;
use crate::error::GenerationError;
use crate::generator_config::{
    LearnedGeneratorConfig, LegwiseRollout, PostConfig, RolloutConfig, Timing,
};
use crate::seams::{Generated, GenerationRequest, TrajectoryGenerator};
use crate::tuning::{MAX_CANDIDATES, NOMINAL_CRUISE};

/// The trajectory Transformer behind the generator seam, set by a [`LearnedGeneratorConfig`]:
/// a request becomes timed sub-tasks (eager legs where the rollout asks for them,
/// [`request_task`]), the model rolls out a batch of candidates in the config's
/// [`RolloutConfig`] mode ([`stl_learn::GeneratorModel::roll_out`]), and each rollout is
/// post-processed ([`PostProcess`]: loops cut, smoothed, moved off the walls, re-timed to the
/// schedule); the planner keeps the candidate with the best nominal robustness.
#[derive(Clone)]
pub struct LearnedGenerator {
    model: Arc<GeneratorModel>,
    device: Device,
    /// Its settings.
    pub config: LearnedGeneratorConfig,
}

impl LearnedGenerator {
    /// A generator around a loaded model, with the default settings.
    pub fn new(model: GeneratorModel, device: Device) -> Self {
        LearnedGenerator {
            model: Arc::new(model),
            device,
            config: LearnedGeneratorConfig::default(),
        }
    }

    /// The same model with `config`.
    pub fn with_config(&self, config: LearnedGeneratorConfig) -> Self {
        LearnedGenerator {
            config,
            ..self.clone()
        }
    }

    /// The same model with `pipeline`'s settings ([`crate::Pipeline::settings`]; the defaults
    /// for a pipeline without the Transformer).
    pub fn for_pipeline(&self, pipeline: crate::Pipeline) -> Self {
        self.with_config(pipeline.settings().generator.unwrap_or_default())
    }

    /// The same model generating one leg at a time, `candidates` per leg, keeping the
    /// model's timing (the leg-wise selection already keeps the candidate nearest each leg's
    /// schedule): what stands behind the whole-trajectory Transformer in the Transformer-alone
    /// pipelines ([`crate::PipelineSettings::legwise_fallback`]).
    pub fn as_legwise(&self, candidates: usize) -> Self {
        let config = LearnedGeneratorConfig {
            candidates: candidates.max(1),
            rollout: RolloutConfig::Legwise(LegwiseRollout::default()),
            post: PostConfig {
                timing: Timing::Model,
                ..self.config.post.clone()
            },
            ..self.config.clone()
        };
        self.with_config(config)
    }

    /// The candidates draw `draw` of a request samples: the config's candidates times its
    /// resample growth to the power `draw`, at least 1 and at most [`MAX_CANDIDATES`] (or
    /// the candidates, where that is more).
    ///
    /// ```
    /// # fn main() -> Result<(), Box<dyn std::error::Error>> {
    /// let mut g = stl_plan::LearnedGenerator::embedded()?;
    /// g.config.candidates = 4;
    /// g.config.resample_growth = 2;
    /// assert_eq!([0, 1, 2].map(|a| g.draw_size(a)), [4, 8, 16]);
    /// assert_eq!(g.draw_size(40), stl_plan::MAX_CANDIDATES);
    /// g.config.resample_growth = 1;
    /// assert_eq!(g.draw_size(3), 4);
    /// # Ok(())
    /// # }
    /// ```
    pub fn draw_size(&self, draw: usize) -> usize {
        let n = self.config.candidates.max(1);
        let cap = MAX_CANDIDATES.max(n);
        let mut size = n;
        for _ in 0..draw {
            size = size.saturating_mul(self.config.resample_growth.max(1));
            if size >= cap {
                return cap;
            }
        }
        size
    }

    /// The model.
    pub fn model(&self) -> &GeneratorModel {
        &self.model
    }

    /// What becomes of this generator's rollouts for `req` ([`PostProcess`]): loops cut
    /// (re-timed to the schedule, outside the request's regions), smoothed, clear of the
    /// walls, re-timed to the request's visits (`eager`: at the nominal cruise, holding where
    /// they get early, or, hurried, keeping its shape) and cut at the horizon when a rollout
    /// may have run on.
    pub fn post_process(&self, req: &GenerationRequest<'_>, eager: bool) -> PostProcess {
        let cruise = eager.then_some(NOMINAL_CRUISE);
        let post = &self.config.post;
        PostProcess {
            loops_kept_in: post.timing.cuts_loops().then(|| loop_regions(req)),
            smoothing: post.smoothing,
            wall_clearance: post.wall_clearance,
            legs: if post.timing.retimes() {
                crate::retime::legs_of(req, cruise)
            } else {
                None
            },
            speed_bound: req.speed_bound,
            length: req.horizon + 1,
            start: req.start,
            start_velocity: req.start_velocity,
            cut: self.config.cuts_at_horizon(),
        }
    }

    /// How the model rolls out a task for `req`: leg-wise with `n` candidates a leg, or the
    /// whole trajectory (chained leg by leg when `chained`).
    fn mode(&self, stop: &Stop, chained: bool, n: usize) -> RolloutMode {
        let shield = self.config.shield;
        match &self.config.rollout {
            RolloutConfig::Legwise(l) => RolloutMode::Legwise(stl_learn::LegwiseOptions {
                candidates: n,
                noise: l.noise,
                retries: l.retries,
                shield,
                stop: stop.clone(),
            }),
            RolloutConfig::Whole(w) if chained => RolloutMode::Chained(RolloutOptions {
                shield,
                overrun: w.chained_overrun,
                select_pieces: w.select_pieces,
                stop: stop.clone(),
            }),
            RolloutConfig::Whole(w) => RolloutMode::Whole(RolloutOptions {
                shield,
                overrun: w.overrun,
                select_pieces: false,
                stop: stop.clone(),
            }),
        }
    }

    /// `n` rollouts of the model for `task` (built from `req`) from `seed`, the first of
    /// draw 0 the mean rollout and every other one noisy.
    fn rollouts(
        &self,
        req: &GenerationRequest<'_>,
        task: &GenTask,
        chained: bool,
        n: usize,
        seed: u64,
        stop: &Stop,
    ) -> Vec<Vec<[f64; 2]>> {
        let noise: Vec<f64> = (0..n)
            .map(|i| {
                if i == 0 && req.draw == 0 {
                    0.0
                } else {
                    self.config.noise()
                }
            })
            .collect();
        let mode = self.mode(stop, chained, n);
        self.model
            .roll_out(req.maze, task, &mode, &noise, seed, &self.device)
    }

    /// What the model is asked for `task`, and whether it is rolled out chained: the task
    /// with its long legs split at waypoints ([`crate::WholeRollout::waypoints`], or
    /// [`crate::WholeRollout::windowed_waypoints`] on a map larger than the window) and whether
    /// [`crate::WholeRollout::chaining`] chains it. A rollout in one context (and a leg-wise one)
    /// holds every sub-task in the model's context, so there the split is kept only while it
    /// fits; chained generation starts each piece from a fresh context holding what is left.
    fn prepared(&self, maze: &Maze, task: GenTask) -> (GenTask, bool) {
        let windowed = !seen_whole(maze.rows(), maze.cols());
        let (chaining, waypoints) = match &self.config.rollout {
            RolloutConfig::Whole(w) => (
                w.chaining,
                w.windowed_waypoints
                    .filter(|_| windowed)
                    .unwrap_or(w.waypoints),
            ),
            RolloutConfig::Legwise(_) => (Chaining::Never, 0),
        };
        // Without waypoints the task is asked as it is (no copy on the default's path).
        let split = (waypoints > 0)
            .then(|| task.with_waypoints(maze, waypoints))
            .filter(|s| s.subtasks.len() > task.subtasks.len());
        let legs = split.as_ref().unwrap_or(&task).legs().len();
        let long = split.is_some() || legs > stl_learn::CHAINED_LOOKAHEAD_LEGS;
        let chained = match chaining {
            Chaining::Never => false,
            Chaining::Long => long,
            Chaining::Always => true,
        };
        match split {
            Some(s) if chained || s.subtasks.len() <= self.model.config.max_subtasks => {
                (s, chained)
            }
            _ => (task, chained),
        }
    }

    /// Whether its rollouts ask for eager legs ([`crate::WholeRollout::eager`]).
    fn eager(&self) -> bool {
        matches!(&self.config.rollout, RolloutConfig::Whole(w) if w.eager)
    }
}

impl TrajectoryGenerator for LearnedGenerator {
    fn name(&self) -> &'static str {
        match self.config.rollout {
            RolloutConfig::Legwise(_) => "transformer-legwise",
            RolloutConfig::Whole(_) => "transformer",
        }
    }

    fn generate(&self, request: &GenerationRequest<'_>) -> Result<Generated, GenerationError> {
        self.candidates(request)?
            .into_iter()
            .next()
            .ok_or(GenerationError::Empty)
    }

    fn resamples(&self) -> bool {
        self.config.noise() > 0.0
    }

    fn candidates(&self, req: &GenerationRequest<'_>) -> Result<Vec<Generated>, GenerationError> {
        let out_of_time = || req.deadline.is_some_and(|d| std::time::Instant::now() >= d);
        if out_of_time() {
            return Err(GenerationError::TimeBudgetSpent);
        }
        // Eager legs: the eager request ([`eager_visits`]), its visits living as long as `req`
        // is used, and the cruise its legs are re-timed at.
        let eager_legs = self.eager();
        let early;
        let eager;
        let req = if eager_legs {
            early = eager_visits(req);
            eager = GenerationRequest {
                visits: &early,
                ..req.clone()
            };
            &eager
        } else {
            req
        };
        let task = request_task(req)?;
        task.validate(req.maze)
            .map_err(|e| GenerationError::InvalidTask {
                reason: e.to_string(),
            })?;
        if task.subtasks.len() > self.model.config.max_subtasks {
            return Err(GenerationError::TooManySubTasks {
                count: task.subtasks.len(),
                max: self.model.config.max_subtasks,
            });
        }
        let (task, chained) = self.prepared(req.maze, task);
        let n = self.draw_size(req.draw);
        // Draw 0 samples with the generator's own seed (and its first candidate is the mean
        // rollout); a later draw samples others, all of them noisy.
        let seed = self
            .config
            .seed
            .wrapping_add((req.draw as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15));
        let stop = Stop {
            deadline: req.deadline,
            tokens: self.config.tokens_per_step.map(|per| {
                TokenAllowance::new((per * (req.horizon.max(1) * n) as f64).ceil() as u64)
            }),
        };
        let out = self.rollouts(req, &task, chained, n, seed, &stop);
        // A rollout that reached the deadline or spent the tokens stopped without its
        // trajectories.
        if out_of_time() {
            return Err(GenerationError::TimeBudgetSpent);
        }
        if let Some(tokens) = stop.tokens.as_ref().filter(|t| t.overdrawn()) {
            return Err(GenerationError::TokenBudgetSpent {
                budget: tokens.limit(),
            });
        }
        let post = self.post_process(req, eager_legs);
        Ok(out
            .into_iter()
            .map(|raw| {
                let points = post.apply(req.maze, &raw);
                Generated {
                    arrivals: arrivals(req, &points),
                    points,
                }
            })
            .collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{AvoidWindow, Visit};
    use stl_core::Interval;
    use stl_maze::{Cell, CellRect, Region};

    /// East along y = 15 from x = 10 to 40, around a square of side `side` (up, west, down)
    /// back to x = 40 - `side`, then east to x = 50, one metre per step.
    fn square_loop(side: usize) -> Vec<[f64; 2]> {
        let s = side as f64;
        let mut path: Vec<[f64; 2]> = (0..=30).map(|t| [10.0 + t as f64, 15.0]).collect();
        path.extend((1..=side).map(|t| [40.0, 15.0 + t as f64]));
        path.extend((1..=side).map(|t| [40.0 - t as f64, 15.0 + s]));
        path.extend((1..=side).map(|t| [40.0 - s, 15.0 + s - t as f64]));
        path.extend((1..=10 + side).map(|t| [40.0 - s + t as f64, 15.0]));
        path
    }

    #[test]
    fn loops_are_cut_unless_short_or_through_a_kept_region() {
        let maze = Maze::from_text("#######\n#.....#\n#.....#\n#######", 10.0).unwrap();
        // A 40 m loop is cut (the doctest's), a 16 m one is not (under two cells of travel).
        assert_eq!(cut_loops(&maze, &[], &square_loop(10)).len(), 40);
        let short = square_loop(4);
        assert_eq!(cut_loops(&maze, &[], &short), short);
        // Nor is a loop through a region the request visits or keeps out of: the square's top
        // runs along row 2 through column 3.
        let keep = [CellRect::single(Cell::new(2, 3))];
        let through = square_loop(10);
        assert_eq!(cut_loops(&maze, &keep, &through), through);
        // Nor a turn back that never comes within a quarter of a cell of where it turned:
        // east along y = 12, back west along y = 18.
        let mut u_turn: Vec<[f64; 2]> = (0..=30).map(|t| [10.0 + t as f64, 12.0]).collect();
        u_turn.extend((1..=6).map(|t| [40.0, 12.0 + t as f64]));
        u_turn.extend((1..=30).map(|t| [40.0 - t as f64, 18.0]));
        assert_eq!(cut_loops(&maze, &[], &u_turn), u_turn);
    }

    /// A corridor of 9 free cells of 10 m, regions a at column 3 and b at column 7.
    fn corridor() -> Maze {
        let mut maze = Maze::from_text("###########\n#.........#\n###########", 10.0).unwrap();
        for (name, col) in [("a", 3), ("b", 7)] {
            let rect = CellRect::single(Cell::new(1, col));
            let region = Region {
                name: name.into(),
                label: name.into(),
                rect,
            };
            maze.add_region(region).unwrap();
        }
        maze
    }

    fn visit(maze: &Maze, region: &str, col: usize, arrive_by: usize, depart: usize) -> Visit {
        Visit {
            task: 0,
            key: 0,
            region: region.into(),
            target: maze.centre_of(Cell::new(1, col)),
            anchor: arrive_by,
            arrive_by,
            depart,
            corridor: None,
        }
    }

    #[test]
    fn eager_visits_come_at_the_eager_pace_and_stay_until_the_schedule() {
        let maze = corridor();
        // From column 1: a is 20 m away (10 + 4 = 14 steps at the nominal cruise and its
        // ramps, asked for in 18), b 40 m further (24 steps, asked for in 30).
        let visits = [visit(&maze, "a", 3, 60, 70), visit(&maze, "b", 7, 150, 150)];
        let avoid = [];
        let req = GenerationRequest {
            maze: &maze,
            start: maze.centre_of(Cell::new(1, 1)),
            start_velocity: [0.0, 0.0],
            visits: &visits,
            avoid: &avoid,
            horizon: 150,
            speed_bound: 3.0,
            draw: 0,
            deadline: None,
        };
        let eager = eager_visits(&req);
        // a from step 18, held until its departure at 70; b 30 steps after that, held to 150.
        let times: Vec<(usize, usize)> = eager.iter().map(|v| (v.arrive_by, v.depart)).collect();
        assert_eq!(times, [(18, 70), (100, 150)]);
        // A schedule with no slack is asked for as it is.
        let tight = [visit(&maze, "a", 3, 10, 10), visit(&maze, "b", 7, 30, 30)];
        let req_tight = GenerationRequest {
            visits: &tight,
            ..req.clone()
        };
        let times: Vec<(usize, usize)> = eager_visits(&req_tight)
            .iter()
            .map(|v| (v.arrive_by, v.depart))
            .collect();
        assert_eq!(times, [(10, 10), (30, 30)]);
        // A region to be kept out of until step 40 is not asked for before step 41.
        let avoid = [AvoidWindow {
            region: "a".into(),
            window: Interval::new(0, 40).unwrap(),
        }];
        let req_avoid = GenerationRequest {
            avoid: &avoid,
            ..req
        };
        assert_eq!(eager_visits(&req_avoid)[0].arrive_by, 41);
    }

    #[test]
    fn a_map_larger_than_the_window_has_its_legs_split_at_the_windowed_length() {
        use stl_learn::generator::features::MAX_VIEW_CELLS;
        use stl_learn::generator::{GenSubTask, GenSubTaskKind};
        let settings = crate::Pipeline::Learned.settings().generator.unwrap();
        let generator = LearnedGenerator::embedded().unwrap().with_config(settings);
        // One leg of 36 cells in 240 steps along an open floor 41 and then 42 cells long.
        let task_on = |maze: &Maze| {
            let goal = Cell::new(1, 37);
            GenTask {
                start: maze.centre_of(Cell::new(1, 1)),
                subtasks: vec![GenSubTask {
                    kind: GenSubTaskKind::Reach,
                    rect: CellRect::single(goal),
                    target: maze.centre_of(goal),
                    window: (230, 240),
                    time: 240,
                }],
                steps: 240,
            }
        };
        for (cols, longest) in [(MAX_VIEW_CELLS, 30), (MAX_VIEW_CELLS + 1, 60)] {
            let maze = Maze::open(3, cols, 12.0).unwrap();
            let task = task_on(&maze);
            let (asked, chained) = generator.prepared(&maze, task.clone());
            assert!(chained, "{cols}");
            assert_eq!(asked, task.with_waypoints(&maze, longest), "{cols}");
        }
        // The two lengths split this leg differently (8 pieces against 4).
        let maze = Maze::open(3, 42, 12.0).unwrap();
        let pieces = |n| task_on(&maze).with_waypoints(&maze, n).subtasks.len();
        assert_eq!((pieces(30), pieces(60)), (8, 4));
    }
}
