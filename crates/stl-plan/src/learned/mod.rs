//! The learned models behind the planner's seams (feature `learned`): the time predictor
//! behind the travel-time seam and the trajectory Transformer behind the generator seam, and
//! the default models committed in this package's `models/` (embedded in the binary).

mod models;
mod post;
mod task;

pub use models::{LearnedModels, LearnedTravelTime};
pub use post::{PostProcess, cut_loops, fit_to_length, keep_clear, smooth, smooth_and_retime};
pub use task::{EAGER_PACE, eager_visits, request_task};

use post::loop_regions;
use task::arrivals;

use std::sync::Arc;

use stl_learn::{Device, GenTask, GeneratorModel};
use stl_maze::Maze;

use crate::chaining::Chaining;
use crate::error::GenerationError;
use crate::seams::{Generated, GenerationRequest, TrajectoryGenerator};

/// Half-width of [`LearnedGenerator`]'s moving average by default, steps.
pub const DEFAULT_SMOOTHING: usize = 2;

/// [`LearnedGenerator::clearance`] by default, metres: half a metre more than the planner's
/// default margin ([`crate::DEFAULT_PRIMARY_MARGIN`], `--margin`), so that a moved point
/// passes the margin check with room to spare (a metre less keeps fewer of the Transformer's
/// plans on large maps, more gains nothing).
pub const DEFAULT_CLEARANCE: f64 = crate::DEFAULT_PRIMARY_MARGIN + 0.5;

/// [`LearnedGenerator::overrun`] by default: a rollout may go on for half its steps again
/// while a visit is not yet reached.
pub const DEFAULT_OVERRUN: f64 = 0.5;

/// The trajectory Transformer behind the generator seam: a request becomes timed sub-tasks
/// (reach, stay, until corridors, avoid windows), the model rolls out `candidates` trajectories
/// in one batch (the first the mean prediction, the others sampled with Gaussian noise of
/// `noise` cells per step), and the planner keeps the candidate with the best nominal
/// robustness. The generated points are smoothed by a centred moving average of
/// `2 * smoothing + 1` steps (the model's per-step offsets carry noise that a tracker would
/// follow) and moved `clearance` metres clear of the walls where the map allows
/// ([`keep_clear`]); after the last visit the trajectory holds its position. With `legwise`,
/// the candidates are generated one leg at a time with verified best-of-N
/// ([`GeneratorModel::generate_legwise`]). With `retime` (the default) each candidate's path is
/// re-timed to the schedule ([`crate::retime_to_schedule`], between the smoothing passes,
/// [`smooth_and_retime`]): the model says where to go, the schedule when to be there.
#[derive(Clone)]
pub struct LearnedGenerator {
    model: Arc<GeneratorModel>,
    device: Device,
    /// Trajectories generated per request.
    pub candidates: usize,
    /// Standard deviation of the sampled candidates' offsets, in cells per step, when whole
    /// trajectories are generated ([`stl_learn::DEFAULT_SAMPLING_NOISE`]).
    pub noise: f64,
    /// The same when legs are generated one at a time ([`stl_learn::DEFAULT_LEG_NOISE`]).
    pub leg_noise: f64,
    /// Seed of the sampling.
    pub seed: u64,
    /// Half-width of the moving average, steps (0: the raw model output).
    pub smoothing: usize,
    /// Generate leg by leg, keeping each leg's best verified candidate.
    pub legwise: bool,
    /// When whole trajectories are generated one leg at a time, each leg from a fresh context
    /// primed with the path's last tokens ([`GeneratorModel::generate_chained`]), so that long
    /// tasks stay within the horizons the model trained on (whole-trajectory mode only).
    pub chaining: Chaining,
    /// Shield the rollout's steps (the default): one that would cross a wall slides along it
    /// or holds, and the model continues from there ([`GeneratorModel::generate_shielded`];
    /// whole-trajectory modes); it matters most on large maps, where an unshielded rollout
    /// meets a wall on most long tasks.
    pub shield: bool,
    /// Extra sampling rounds for a leg none of whose candidates passes (leg-wise only).
    pub leg_retries: usize,
    /// Re-time each candidate's path to the schedule ([`crate::retime_to_schedule`]).
    pub retime: bool,
    /// Ask the model for each visit as soon as a brisk pace gets there and a stay in the region
    /// until the schedule's time ([`eager_visits`]), as the geometric generator drives at the
    /// nominal cruise and holds at its targets, instead of for the scheduled arrival itself:
    /// given far more steps than a leg needs, the model fills them with a detour, and a robot
    /// that took one is far from its targets when the map changes. The re-timing then drives
    /// each leg along the model's path at the nominal cruise and holds in the region where that
    /// gets there sooner ([`crate::TimedLeg::cruise`]), rather than stretching it to the brisk
    /// pace (a robot that lags the cruise meets map events later than planned); a leg the
    /// schedule wants sooner keeps the cruise's shape, sped up. Whole-trajectory modes (the
    /// leg-wise one keeps the schedule's arrivals).
    pub eager: bool,
    /// Cut the loops out of each candidate's path before it is re-timed ([`cut_loops`]; only
    /// with [`LearnedGenerator::retime`], which puts the shortened path back on the schedule):
    /// asked for a leg with time to spare, the model still drives a loop now and then that
    /// visits nothing, and a robot on it is far from its targets when the map changes.
    pub cut_loops: bool,
    /// How far, in metres, each candidate's points are moved clear of the walls where the map
    /// allows ([`keep_clear`], [`DEFAULT_CLEARANCE`]; 0: off). The shield lets the model slide
    /// along a wall, and on long tasks some point of nearly every candidate comes within the
    /// planner's margin of one.
    pub clearance: f64,
    /// How far past the last scheduled step a whole-trajectory rollout may go on while a
    /// visit is not yet reached, as a fraction of the steps ([`stl_learn::RolloutOptions`];
    /// [`DEFAULT_OVERRUN`]; 0: cut at the last scheduled step). The model drives at its
    /// own pace whatever the schedule asks, on long legs often slower than the schedule; the
    /// re-timing then hurries the late leg to its scheduled arrival (within the speed
    /// bound). Whole-trajectory mode only, not chained ([`LearnedGenerator::chained_overrun`]
    /// is a chained rollout's). Half the steps again keeps most late paths; more adds little.
    pub overrun: f64,
    /// How far the pieces of a chained rollout ([`LearnedGenerator::chaining`]) may go on past
    /// their scheduled ends, all together, while a piece's legs are not entered, as a fraction
    /// of the task's steps ([`GeneratorModel::generate_chained_with`]: the rest of a late row's
    /// task is shifted by what it is late, and the re-timing hurries it back to the schedule;
    /// no piece runs on by more than its own scheduled steps); 0 (the default): each piece
    /// ends at its scheduled end. Behind the geometric fallback it keeps more of the
    /// Transformer's plans; alone, late pieces of long tasks add up past what the re-timing can
    /// hurry ([`crate::Pipeline::chained_overrun`]).
    pub chained_overrun: f64,
    /// Longest leg, in scheduled steps, the model is asked for: a longer one is split at
    /// waypoints on its shortest path ([`GenTask::with_waypoints`]); 0: legs are left whole.
    /// With chained generation every leg is split; otherwise only while the task with its
    /// waypoints fits the model's sub-task context.
    pub waypoints: usize,
    /// How many times the candidates of the previous draw a resampling round draws (1: every
    /// draw the same [`LearnedGenerator::candidates`]): draw `k` of a request samples
    /// `candidates * resample_growth^k`, at most [`MAX_CANDIDATES`]. A task whose first batch
    /// passes pays for that batch alone; one that needs more rounds gets more samples in each.
    pub resample_growth: usize,
    /// In a chained rollout, the candidates that missed a piece go on from copies of those
    /// that met it ([`stl_learn::RolloutOptions::select_pieces`]).
    pub select_pieces: bool,
}

/// The most candidates one draw of [`LearnedGenerator`] samples, whatever its
/// [`LearnedGenerator::resample_growth`].
pub const MAX_CANDIDATES: usize = 256;

impl LearnedGenerator {
    /// A generator around a loaded model.
    pub fn new(model: GeneratorModel, device: Device) -> Self {
        LearnedGenerator {
            model: Arc::new(model),
            device,
            candidates: 4,
            noise: stl_learn::DEFAULT_SAMPLING_NOISE,
            leg_noise: stl_learn::DEFAULT_LEG_NOISE,
            seed: 0,
            smoothing: DEFAULT_SMOOTHING,
            legwise: false,
            chaining: Chaining::Never,
            shield: true,
            leg_retries: 2,
            retime: true,
            eager: true,
            cut_loops: true,
            clearance: DEFAULT_CLEARANCE,
            overrun: DEFAULT_OVERRUN,
            chained_overrun: 0.0,
            waypoints: 0,
            resample_growth: 1,
            select_pieces: false,
        }
    }

    /// The same model with `pipeline`'s generation settings: its candidates per request
    /// ([`crate::Pipeline::candidates`]), chaining and waypoints ([`crate::Pipeline::chaining`]),
    /// chained pieces' overrun ([`crate::Pipeline::chained_overrun`]), draws that grow
    /// ([`crate::Pipeline::resample_growth`]) and pieces selected
    /// ([`crate::Pipeline::select_pieces`]).
    pub fn for_pipeline(&self, pipeline: crate::Pipeline) -> Self {
        let (chaining, waypoints) = pipeline.chaining();
        LearnedGenerator {
            candidates: pipeline.candidates(),
            chaining,
            waypoints,
            chained_overrun: pipeline.chained_overrun(),
            resample_growth: pipeline.resample_growth(),
            select_pieces: pipeline.select_pieces(),
            ..self.clone()
        }
    }

    /// The same model generating one leg at a time, `candidates` per leg, its legs not
    /// re-timed (the leg-wise selection already keeps the candidate nearest each leg's
    /// schedule; re-timing cost 1-2.5 points there). What stands behind the whole-trajectory
    /// Transformer in the Transformer-alone pipelines ([`crate::Pipeline::legwise_fallback`]).
    pub fn as_legwise(&self, candidates: usize) -> Self {
        LearnedGenerator {
            candidates: candidates.max(1),
            legwise: true,
            chaining: Chaining::Never,
            retime: false,
            eager: false,
            ..self.clone()
        }
    }

    /// The candidates draw `attempt` of a request samples: [`LearnedGenerator::candidates`]
    /// times [`LearnedGenerator::resample_growth`] to the power `attempt`, at least 1 and at
    /// most [`MAX_CANDIDATES`] (or `candidates`, where that is more).
    ///
    /// ```
    /// # fn main() -> Result<(), Box<dyn std::error::Error>> {
    /// let mut g = stl_plan::LearnedGenerator::embedded()?;
    /// g.candidates = 4;
    /// g.resample_growth = 2;
    /// assert_eq!([0, 1, 2].map(|a| g.draw_size(a)), [4, 8, 16]);
    /// assert_eq!(g.draw_size(40), stl_plan::MAX_CANDIDATES);
    /// g.resample_growth = 1;
    /// assert_eq!(g.draw_size(3), 4);
    /// # Ok(())
    /// # }
    /// ```
    pub fn draw_size(&self, attempt: usize) -> usize {
        let n = self.candidates.max(1);
        let cap = MAX_CANDIDATES.max(n);
        let mut size = n;
        for _ in 0..attempt {
            size = size.saturating_mul(self.resample_growth.max(1));
            if size >= cap {
                return cap;
            }
        }
        size
    }

    /// The noise its candidates are sampled with: [`LearnedGenerator::leg_noise`] leg-wise,
    /// [`LearnedGenerator::noise`] otherwise.
    fn sampling_noise(&self) -> f64 {
        if self.legwise {
            self.leg_noise
        } else {
            self.noise
        }
    }

    /// The model.
    pub fn model(&self) -> &GeneratorModel {
        &self.model
    }

    /// What becomes of this generator's rollouts for `req` ([`PostProcess`]): loops cut (with
    /// re-timing, outside the request's regions), smoothed, clear of the walls, re-timed to the
    /// request's visits (`eager`: at the nominal cruise, holding where they get early, or,
    /// hurried, keeping its shape) and cut at the horizon when a rollout may have run on.
    pub fn post_process(&self, req: &GenerationRequest<'_>, eager: bool) -> PostProcess {
        let cruise = eager.then_some(crate::planner::NOMINAL_CRUISE);
        PostProcess {
            loops_kept_in: (self.cut_loops && self.retime).then(|| loop_regions(req)),
            smoothing: self.smoothing,
            clearance: self.clearance,
            legs: if self.retime {
                crate::retime::legs_of(req, cruise)
            } else {
                None
            },
            speed_bound: req.speed_bound,
            length: req.horizon + 1,
            start: req.start,
            start_velocity: req.start_velocity,
            cut: self.overrun > 0.0 || self.chained_overrun > 0.0,
        }
    }

    /// `n` rollouts of the model for `task` (built from `req`) from `seed`: leg-wise, or of the
    /// whole trajectory (chained through waypoints when `chained`), the first of attempt 0
    /// the mean rollout and every other one noisy.
    fn rollouts(
        &self,
        req: &GenerationRequest<'_>,
        task: &GenTask,
        chained: bool,
        n: usize,
        seed: u64,
    ) -> Vec<Vec<[f64; 2]>> {
        if self.legwise {
            let options = stl_learn::LegwiseOptions {
                candidates: n,
                noise: self.sampling_noise(),
                retries: self.leg_retries,
                shield: self.shield,
                deadline: req.deadline,
            };
            self.model
                .generate_legwise(req.maze, task, &options, seed, &self.device)
        } else {
            let noise: Vec<f64> = (0..n)
                .map(|i| {
                    if i == 0 && req.attempt == 0 {
                        0.0
                    } else {
                        self.sampling_noise()
                    }
                })
                .collect();
            if chained {
                let options = stl_learn::RolloutOptions {
                    shield: self.shield,
                    overrun: self.chained_overrun,
                    select_pieces: self.select_pieces,
                    deadline: req.deadline,
                };
                self.model.generate_chained_with(
                    req.maze,
                    task,
                    &noise,
                    seed,
                    &options,
                    &self.device,
                )
            } else {
                let options = stl_learn::RolloutOptions {
                    shield: self.shield,
                    overrun: self.overrun,
                    deadline: req.deadline,
                    ..Default::default()
                };
                let items: Vec<(&Maze, &GenTask)> = (0..n).map(|_| (req.maze, task)).collect();
                self.model
                    .generate_with(&items, &noise, seed, &options, &self.device)
            }
        }
    }

    /// What the model is asked for `task`, and whether it is rolled out chained: the task
    /// with its long legs split at waypoints ([`LearnedGenerator::waypoints`]) and whether
    /// [`LearnedGenerator::chaining`] chains it. A whole trajectory (and a leg-wise one) is
    /// rolled out with every sub-task in the model's context, so there the split is kept only
    /// while it fits; chained generation starts each piece from a fresh context holding what
    /// is left.
    fn prepared(&self, maze: &Maze, task: GenTask) -> (GenTask, bool) {
        // Without waypoints the task is asked as it is (no copy on the default's path).
        let split = (self.waypoints > 0)
            .then(|| task.with_waypoints(maze, self.waypoints))
            .filter(|s| s.subtasks.len() > task.subtasks.len());
        let legs = split.as_ref().unwrap_or(&task).legs().len();
        let long = split.is_some() || legs > stl_learn::CHAINED_LOOKAHEAD_LEGS;
        let chained = !self.legwise
            && match self.chaining {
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
}

impl TrajectoryGenerator for LearnedGenerator {
    fn name(&self) -> &'static str {
        if self.legwise {
            "transformer-legwise"
        } else {
            "transformer"
        }
    }

    fn generate(&self, request: &GenerationRequest<'_>) -> Result<Generated, GenerationError> {
        self.candidates(request)?
            .into_iter()
            .next()
            .ok_or(GenerationError::Empty)
    }

    fn resamples(&self) -> bool {
        self.sampling_noise() > 0.0
    }

    fn candidates(&self, req: &GenerationRequest<'_>) -> Result<Vec<Generated>, GenerationError> {
        let out_of_time = || req.deadline.is_some_and(|d| std::time::Instant::now() >= d);
        if out_of_time() {
            return Err(GenerationError::TimeBudgetSpent);
        }
        // Eager legs (whole-trajectory modes only): the eager request ([`eager_visits`]), its
        // visits living as long as `req` is used, and the cruise its legs are re-timed at.
        let eager_legs = self.eager && !self.legwise;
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
        let n = self.draw_size(req.attempt);
        // Attempt 0 draws with the generator's own seed (and its first candidate is the mean
        // rollout); a later attempt draws other samples, all of them noisy.
        let seed = self
            .seed
            .wrapping_add((req.attempt as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15));
        let out = self.rollouts(req, &task, chained, n, seed);
        // A rollout that reached the deadline stopped without its trajectories.
        if out_of_time() {
            return Err(GenerationError::TimeBudgetSpent);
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
    fn eager_visits_come_at_a_brisk_pace_and_stay_until_the_schedule() {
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
            attempt: 0,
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
}
