//! The learned models behind the planner's seams (feature `learned`): the time predictor
//! behind the travel-time seam and the trajectory Transformer behind the generator seam, and
//! the default models committed in this package's `models/` (embedded in the binary).

use std::path::Path;
use std::sync::{Arc, Mutex, OnceLock};

use stl_learn::generator::{SubTask, SubTaskKind};
use stl_learn::{
    Device, GenTask, GeneratorModel, LearnError, TimeModel, load_generator, load_generator_bytes,
    load_time_model, load_time_model_bytes,
};
use stl_maze::{Cell, CellRect, Maze};

use crate::chaining::Chaining;
use crate::error::{BuildError, GenerationError};
use crate::seams::{Generated, GenerationRequest, TrajectoryGenerator, TravelTime};

const TIME_CARD: &str = include_str!("../models/time/time-predictor.json");
const TIME_WEIGHTS: &[u8] = include_bytes!("../models/time/time-predictor.bpk");
const GEN_CARD: &str = include_str!("../models/generator/generator.json");
const GEN_WEIGHTS: &[u8] = include_bytes!("../models/generator/generator.bpk");

/// Travel times from a trained [`TimeModel`]: one batched forward pass per scheduling call.
pub struct LearnedTravelTime {
    model: Mutex<TimeModel>,
    device: Device,
}

impl LearnedTravelTime {
    /// Loads a record (`STEM.bpk` and `STEM.json`) onto the device called `device`.
    pub fn load(stem: &Path, device: &str) -> Result<Self, LearnError> {
        let device = stl_learn::device(device)?;
        let (model, _) = load_time_model(stem, None, &device)?;
        Ok(LearnedTravelTime {
            model: Mutex::new(model),
            device,
        })
    }

    /// The default model (`models/time/time-predictor` of this package, built into the
    /// binary) on `flex`.
    pub fn embedded() -> Result<Self, LearnError> {
        let device = stl_learn::device("flex")?;
        let (model, _) = load_time_model_bytes(
            TIME_CARD,
            TIME_WEIGHTS.to_vec(),
            None,
            &device,
            "embedded time-predictor",
        )?;
        Ok(LearnedTravelTime {
            model: Mutex::new(model),
            device,
        })
    }
}

impl LearnedTravelTime {
    /// Every quantile output for the reachable pairs (`None` for the others): one batched
    /// forward pass. Unreachable pairs stay unreachable: the model is asked only about the
    /// others.
    fn rows(&self, maze: &Maze, pairs: &[([f64; 2], [f64; 2])]) -> Vec<Option<Vec<f32>>> {
        let reachable: Vec<bool> = super::seams::bfs_path_lengths(maze, pairs)
            .iter()
            .map(Option::is_some)
            .collect();
        let asked: Vec<([f64; 2], [f64; 2])> = pairs
            .iter()
            .zip(&reachable)
            .filter(|(_, r)| **r)
            .map(|(p, _)| *p)
            .collect();
        // A poisoned lock only means another thread panicked mid-prediction; the model's
        // weights are not changed by predicting, so it is still good to use.
        let pred = match self.model.lock() {
            Ok(m) => m.predict_quantiles(maze, &asked, &self.device),
            Err(poisoned) => poisoned
                .into_inner()
                .predict_quantiles(maze, &asked, &self.device),
        };
        let mut it = pred.into_iter();
        reachable
            .iter()
            .map(|r| if *r { it.next() } else { None })
            .collect()
    }

    /// The output read as typical (the quantile nearest the median).
    fn typical_output(&self) -> usize {
        match self.model.lock() {
            Ok(m) => m.config.typical_output(),
            Err(poisoned) => poisoned.into_inner().config.typical_output(),
        }
    }
}

impl TravelTime for LearnedTravelTime {
    fn name(&self) -> &'static str {
        "learned"
    }

    fn estimate(&self, maze: &Maze, pairs: &[([f64; 2], [f64; 2])]) -> Vec<Option<f64>> {
        let k = self.typical_output();
        self.rows(maze, pairs)
            .into_iter()
            .map(|row| row.and_then(|r| r.get(k).copied()).map(f64::from))
            .collect()
    }

    /// The lowest quantile as the fast time and the one nearest the median as the typical
    /// time; a single-output model gives one duration. The speed bound is not used: the fast
    /// quantile is what the vehicles were observed to do.
    fn estimate_range(
        &self,
        maze: &Maze,
        pairs: &[([f64; 2], [f64; 2])],
        _speed_bound: f64,
    ) -> Vec<Option<crate::LegTime>> {
        let k = self.typical_output();
        self.rows(maze, pairs)
            .into_iter()
            .map(|row| {
                let r = row?;
                let typical = f64::from(*r.get(k)?);
                Some(crate::LegTime::new(f64::from(r[0]), typical))
            })
            .collect()
    }
}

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

    /// Loads a record (`STEM.bpk` and `STEM.json`) onto the device called `device`.
    pub fn load(stem: &Path, device: &str) -> Result<Self, LearnError> {
        let device = stl_learn::device(device)?;
        let (model, _) = load_generator(stem, None, &device)?;
        Ok(Self::new(model, device))
    }

    /// The default model (`models/generator/generator` of this package, built into the
    /// binary) on `flex`.
    pub fn embedded() -> Result<Self, LearnError> {
        let device = stl_learn::device("flex")?;
        let (model, _) = load_generator_bytes(
            GEN_CARD,
            GEN_WEIGHTS.to_vec(),
            None,
            &device,
            "embedded generator",
        )?;
        Ok(Self::new(model, device))
    }

    /// The model.
    pub fn model(&self) -> &GeneratorModel {
        &self.model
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

/// The sub-tasks of a request, in the model's order, and the steps to generate (up to the last
/// visit's departure, at most the horizon).
pub fn request_task(req: &GenerationRequest<'_>) -> Result<GenTask, GenerationError> {
    let maze = req.maze;
    let rect = |name: &str| {
        maze.region(name)
            .map(|r| r.rect)
            .ok_or_else(|| GenerationError::UnknownRegion {
                region: name.to_string(),
            })
    };
    let centre = |r: &stl_maze::CellRect| stl_learn::generator::task::rect_centre(maze, r);
    let mut subtasks = Vec::new();
    let mut prev = 0usize;
    for v in req.visits {
        let r = rect(&v.region)?;
        if let Some(c) = &v.corridor {
            let cr = rect(c)?;
            let end = v.arrive_by.saturating_sub(1).max(prev);
            subtasks.push(SubTask {
                kind: SubTaskKind::Until,
                rect: cr,
                target: centre(&cr),
                window: (prev, end),
                time: end,
            });
        }
        let stay = v.depart > v.arrive_by;
        subtasks.push(SubTask {
            kind: if stay {
                SubTaskKind::Stay
            } else {
                SubTaskKind::Reach
            },
            rect: r,
            target: v.target,
            window: (v.arrive_by, v.depart.max(v.arrive_by)),
            time: v.arrive_by,
        });
        prev = v.depart.max(v.arrive_by);
    }
    let steps = prev.clamp(1, req.horizon.max(1));
    for a in req.avoid {
        let r = rect(&a.region)?;
        if a.window.start() > steps {
            continue;
        }
        subtasks.push(SubTask {
            kind: SubTaskKind::Avoid,
            rect: r,
            target: centre(&r),
            window: (a.window.start(), a.window.end().min(steps)),
            time: a.window.start(),
        });
    }
    let mut task = GenTask {
        start: req.start,
        subtasks,
        steps,
    };
    task.sort();
    Ok(task)
}

/// How long [`LearnedGenerator::eager`] asks a leg to take at the most, as a multiple of its
/// BFS travel time at the nominal cruise ([`crate::BfsTravelTime`]): brisk enough that the
/// model is not left steps to fill with a detour, slow enough to leave it room.
pub const EAGER_PACE: f64 = 1.25;

/// The request's visits as [`LearnedGenerator::eager`] asks the model for them: each arrival
/// no later than [`EAGER_PACE`] times the leg's BFS travel time at the nominal cruise after the
/// visit before (and never later than scheduled, nor inside a window that keeps the robot out
/// of the visit's region), and a stay in the region from there until the
/// scheduled arrival or departure, whichever is later; the next leg sets off then, as
/// scheduled.
///
/// ```
/// use stl_maze::{Cell, CellRect, Maze, Region};
/// use stl_plan::{GenerationRequest, Visit, eager_visits};
/// let mut maze = Maze::from_text("#######\n#.....#\n#######", 10.0).unwrap();
/// let rect = CellRect::single(Cell::new(1, 5));
/// maze.add_region(Region { name: "goal".into(), label: "goal".into(), rect }).unwrap();
/// let target = maze.centre_of(Cell::new(1, 5));
/// let visit = Visit {
///     task: 0, key: 0, region: "goal".into(), target, anchor: 90,
///     arrive_by: 90, depart: 90, corridor: None,
/// };
/// let req = GenerationRequest {
///     maze: &maze, start: [15.0, 15.0], start_velocity: [0.0, 0.0],
///     visits: std::slice::from_ref(&visit), avoid: &[], horizon: 100, speed_bound: 3.0,
///     attempt: 0, deadline: None,
/// };
/// // 40 m at the nominal 2 m/step plus 4 steps of ramps: 24 steps, asked for in 30, then a
/// // stay until the scheduled step 90.
/// let eager = eager_visits(&req);
/// assert_eq!((eager[0].arrive_by, eager[0].depart), (30, 90));
/// ```
pub fn eager_visits(req: &GenerationRequest<'_>) -> Vec<crate::Visit> {
    let mut from = req.start;
    let pairs: Vec<([f64; 2], [f64; 2])> = req
        .visits
        .iter()
        .map(|v| {
            let leg = (from, v.target);
            from = v.target;
            leg
        })
        .collect();
    let travel = crate::BfsTravelTime::default().estimate(req.maze, &pairs);
    let mut prev = 0usize;
    req.visits
        .iter()
        .zip(travel)
        .map(|(v, t)| {
            let mut v = v.clone();
            let held = v.depart.max(v.arrive_by);
            if let Some(t) = t {
                let mut soonest = prev + (EAGER_PACE * t).ceil() as usize;
                // Not into the region while it is to be avoided.
                for a in req.avoid.iter().filter(|a| a.region == v.region) {
                    if a.window.end() < v.arrive_by {
                        soonest = soonest.max(a.window.end() + 1);
                    }
                }
                v.arrive_by = v.arrive_by.min(soonest);
            }
            v.depart = held;
            prev = held;
            v
        })
        .collect()
}

/// The step each visit's region was first entered (after the previous visit's), or the
/// trajectory's length when never.
fn arrivals(req: &GenerationRequest<'_>, points: &[[f64; 2]]) -> Vec<usize> {
    let mut from = 0;
    req.visits
        .iter()
        .map(|v| {
            let t = (from..points.len())
                .find(|&t| {
                    req.maze
                        .cell_of(points[t])
                        .is_some_and(|c| crate::seams::rect_contains(req.maze, &v.region, c))
                })
                .unwrap_or(points.len());
            from = t.min(points.len());
            t
        })
        .collect()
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
        let out = if self.legwise {
            let options = stl_learn::LegwiseOptions {
                candidates: n,
                noise: self.sampling_noise(),
                retries: self.leg_retries,
                shield: self.shield,
                deadline: req.deadline,
            };
            self.model
                .generate_legwise(req.maze, &task, &options, seed, &self.device)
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
                    &task,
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
                let items: Vec<(&Maze, &GenTask)> = (0..n).map(|_| (req.maze, &task)).collect();
                self.model
                    .generate_with(&items, &noise, seed, &options, &self.device)
            }
        };
        // A rollout that reached the deadline stopped without its trajectories.
        if out_of_time() {
            return Err(GenerationError::TimeBudgetSpent);
        }
        // A path that may have run on past its steps is cut at the horizon once re-timed.
        let cut = self.overrun > 0.0 || self.chained_overrun > 0.0;
        // The regions a loop may not pass through to be cut ([`cut_loops`]).
        let kept = (self.cut_loops && self.retime).then(|| loop_regions(req));
        // The request's visits as legs to re-time, once for every candidate; eager legs drive
        // their path at the nominal cruise and hold where they get early, or, hurried, keep
        // its shape.
        let cruise = eager_legs.then_some(crate::planner::NOMINAL_CRUISE);
        let legs = if self.retime {
            crate::retime::legs_of(req, cruise)
        } else {
            None
        };
        Ok(out
            .into_iter()
            .map(|raw| {
                let raw = match &kept {
                    Some(kept) => cut_loops(req.maze, kept, &raw),
                    None => raw,
                };
                let start_speed = req.start_speed_along(&raw);
                let retimed = smooth_and_retime(
                    req.maze,
                    &raw,
                    self.smoothing,
                    legs.as_deref(),
                    req.speed_bound,
                    start_speed,
                    self.clearance,
                );
                let points = fit_to_length(retimed, req.horizon + 1, req.start, cut);
                Generated {
                    arrivals: arrivals(req, &points),
                    points,
                }
            })
            .collect())
    }
}

/// The cells of a request's visits and of the regions it keeps out of: a loop through one may be
/// how a path visits it, or waits for its window, so [`cut_loops`] leaves it.
fn loop_regions(req: &GenerationRequest<'_>) -> Vec<CellRect> {
    let names = req
        .visits
        .iter()
        .map(|v| v.region.as_str())
        .chain(req.avoid.iter().map(|a| a.region.as_str()));
    names
        .filter_map(|name| req.maze.region(name).map(|r| r.rect))
        .collect()
}

/// A loop is a stretch of a path that comes back to within this share of a cell of where it
/// began ([`cut_loops`]) ...
const LOOP_CLOSE_CELLS: f64 = 0.25;

/// ... after at least this many cells of travel.
const LOOP_LENGTH_CELLS: f64 = 2.0;

/// `path` with its loops cut out: wherever the path comes back to within a quarter of a cell
/// of a point after at least two cells of travel, touching none of the cells of `keep` (the
/// regions it visits or keeps out of) on the way, it goes straight from that point to the
/// last such return (when that step is free of obstacles). The first point stays. A path that
/// drives a loop spends steps going nowhere; once the loop is cut, the re-timing
/// ([`smooth_and_retime`]) spends them where the schedule says, holding in a region rather
/// than driving around outside it.
///
/// ```
/// use stl_maze::Maze;
/// use stl_plan::cut_loops;
/// let maze = Maze::from_text("#######\n#.....#\n#.....#\n#######", 10.0).unwrap();
/// // East 30 m, around a 10 m square back to x = 40, then on east: the square is cut.
/// let mut path: Vec<[f64; 2]> = (0..=30).map(|t| [10.0 + t as f64, 15.0]).collect();
/// path.extend((1..=10).map(|t| [40.0, 15.0 + t as f64]));
/// path.extend((1..=10).map(|t| [40.0 - t as f64, 25.0]));
/// path.extend((1..=10).map(|t| [30.0, 25.0 - t as f64]));
/// path.extend((1..=20).map(|t| [30.0 + t as f64, 15.0]));
/// let out = cut_loops(&maze, &[], &path);
/// // From x = 28, 2 m before the square, straight on to x = 30 after it (within a quarter of
/// // the 10 m cells): x = 10..=28, then 30..=50.
/// assert_eq!(out.len(), 19 + 21);
/// assert!(out.windows(2).all(|w| w[1][0] > w[0][0] && w[1][1] == 15.0));
/// ```
pub fn cut_loops(maze: &Maze, keep: &[CellRect], path: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let n = path.len();
    let cell = maze.cell_size();
    let (close, long) = (LOOP_CLOSE_CELLS * cell, LOOP_LENGTH_CELLS * cell);
    let cells: Vec<Option<Cell>> = path.iter().map(|&p| maze.cell_of(p)).collect();
    let kept = |t: usize| cells[t].is_some_and(|c| keep.iter().any(|r| r.contains(c)));
    // The first kept point from each point on (`n` when none): a loop ends before it.
    let mut next_kept = vec![n; n + 1];
    for t in (0..n).rev() {
        next_kept[t] = if kept(t) { t } else { next_kept[t + 1] };
    }
    let mut arc = vec![0.0; n];
    for t in 1..n {
        arc[t] = arc[t - 1] + (path[t][0] - path[t - 1][0]).hypot(path[t][1] - path[t - 1][1]);
    }
    // The points in each cell, in order: a return within a quarter of a cell lies in the
    // same cell or a neighbour.
    let mut by_cell: std::collections::HashMap<Cell, Vec<usize>> = Default::default();
    for (t, c) in cells.iter().enumerate() {
        if let Some(c) = c {
            by_cell.entry(*c).or_default().push(t);
        }
    }
    let mut out = Vec::with_capacity(n);
    let mut i = 0;
    while i < n {
        out.push(path[i]);
        let end = next_kept[i];
        let mut back: Option<usize> = None;
        if let Some(c) = cells[i].filter(|_| end > i) {
            for (dr, dc) in (-1i64..=1).flat_map(|dr| (-1i64..=1).map(move |dc| (dr, dc))) {
                let (row, col) = (c.row as i64 + dr, c.col as i64 + dc);
                if row < 0 || col < 0 {
                    continue;
                }
                let Some(ts) = by_cell.get(&Cell::new(row as usize, col as usize)) else {
                    continue;
                };
                // The latest return in this cell beyond the best so far.
                let found = ts.iter().rev().copied().find(|&j| {
                    j > back.unwrap_or(i)
                        && j < end
                        && (path[j][0] - path[i][0]).hypot(path[j][1] - path[i][1]) < close
                        && arc[j] - arc[i] > long
                        && maze.segment_free(path[i], path[j])
                });
                if found.is_some() {
                    back = found;
                }
            }
        }
        i = back.unwrap_or(i + 1);
    }
    out
}

/// What the learned generator makes of a raw rollout: smoothed by [`smooth`] (the raw points
/// kept where smoothing would cut into an obstacle) and its points moved `clearance` metres
/// clear of the walls where the map allows ([`keep_clear`]), then, with `legs`, re-timed to
/// them for a robot that starts at `start_speed` ([`crate::retime_legs`], after smoothing so
/// that the speed bound is checked on the steps the robot is asked to follow rather than on
/// the model's per-step noise), smoothed once more, since the warp changes pace at each knot
/// (unless that collides), and moved clear again (a move shifts a point by at most what it
/// lacked of the clearance, so a step's length changes little). A path the warp cannot use (its
/// first leg never reached) stays as smoothed and moved.
pub fn smooth_and_retime(
    maze: &Maze,
    raw: &[[f64; 2]],
    smoothing: usize,
    legs: Option<&[crate::TimedLeg]>,
    speed_bound: f64,
    start_speed: f64,
    clearance: f64,
) -> Vec<[f64; 2]> {
    let points = unless_it_collides(maze, smooth(raw, smoothing), raw);
    let points = keep_clear(maze, &points, clearance);
    let Some(warped) =
        legs.and_then(|l| crate::retime_legs(maze, l, speed_bound, start_speed, &points))
    else {
        return points;
    };
    let again = smooth(&warped, smoothing);
    let out = if maze.first_collision(&again).is_some() {
        warped
    } else {
        again
    };
    keep_clear(maze, &out, clearance)
}

/// `points` with each point but the first (the robot's) that lies nearer an obstacle than
/// `keep` metres moved straight away from the nearest one, out to `keep` where the map allows
/// (up to three moves, each only if it gains clearance: in a passage narrower than `2 * keep`
/// a point settles between the walls), so that a path that slid along a wall (the shield's
/// doing: the model's steps that would cross one) keeps a clearance a tracker can use. The
/// direction is the clearance's gradient, by central differences of
/// [`Maze::obstacle_distance`]. Unchanged when the moved path would cross a wall where
/// `points` does not, or when `keep` is not positive.
///
/// ```
/// use stl_maze::Maze;
/// use stl_plan::keep_clear;
/// let maze = Maze::from_text("#####\n#...#\n#####", 10.0).unwrap(); // free: y in 10..20
/// let path = [[15.0, 15.0], [20.0, 10.5], [25.0, 15.0]];
/// let out = keep_clear(&maze, &path, 2.0);
/// assert_eq!(out[0], path[0]);
/// assert!((out[1][1] - 12.0).abs() < 1e-6 && (out[1][0] - 20.0).abs() < 1e-6);
/// assert_eq!(out[2], path[2]);
/// ```
pub fn keep_clear(maze: &Maze, points: &[[f64; 2]], keep: f64) -> Vec<[f64; 2]> {
    if keep.is_nan() || keep <= 0.0 {
        return points.to_vec();
    }
    let mut out = points.to_vec();
    let e = 0.05;
    let clearance = |p: [f64; 2]| maze.obstacle_distance(p);
    for p in out.iter_mut().skip(1) {
        for _ in 0..3 {
            let d = clearance(*p);
            if d >= keep || d <= 0.0 {
                break;
            }
            let gx = clearance([p[0] + e, p[1]]) - clearance([p[0] - e, p[1]]);
            let gy = clearance([p[0], p[1] + e]) - clearance([p[0], p[1] - e]);
            let g = gx.hypot(gy);
            if g < 1e-9 {
                break;
            }
            let q = [p[0] + gx / g * (keep - d), p[1] + gy / g * (keep - d)];
            if clearance(q) > d {
                *p = q;
            } else {
                break;
            }
        }
    }
    unless_it_collides(maze, out, points)
}

/// `changed`, unless it collides where `original` does not: then `original`.
fn unless_it_collides(maze: &Maze, changed: Vec<[f64; 2]>, original: &[[f64; 2]]) -> Vec<[f64; 2]> {
    if maze.first_collision(&changed).is_some() && maze.first_collision(original).is_none() {
        original.to_vec()
    } else {
        changed
    }
}

/// `points` made at least `len` long, held at their last point (`start` when empty); with
/// `cut`, what lies past `len` is dropped (what re-timing left of an overrun: a path that missed
/// a visit). The learned generator's candidates and `eval generator --retime` use the same rule.
///
/// ```
/// use stl_plan::fit_to_length;
/// let p = vec![[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]];
/// assert_eq!(fit_to_length(p.clone(), 4, [9.0, 9.0], false), [p.clone(), vec![[2.0, 0.0]]].concat());
/// assert_eq!(fit_to_length(p.clone(), 2, [9.0, 9.0], false), p);
/// assert_eq!(fit_to_length(p.clone(), 2, [9.0, 9.0], true), p[..2].to_vec());
/// assert_eq!(fit_to_length(Vec::new(), 2, [9.0, 9.0], false), vec![[9.0, 9.0]; 2]);
/// ```
pub fn fit_to_length(
    mut points: Vec<[f64; 2]>,
    len: usize,
    start: [f64; 2],
    cut: bool,
) -> Vec<[f64; 2]> {
    let last = *points.last().unwrap_or(&start);
    if cut {
        points.truncate(len);
    }
    points.resize(len.max(points.len()), last);
    points
}

/// Centred moving average of half-width `w`, the start kept: near the start the half-width
/// shrinks to the steps there are before the point (so a path that sets off from rest is not
/// pulled ahead of itself: clipped there, the first step came out half again as long, past
/// the speed bound on a hurried start); near the end the windows are clipped.
pub fn smooth(points: &[[f64; 2]], w: usize) -> Vec<[f64; 2]> {
    if w == 0 || points.len() < 3 {
        return points.to_vec();
    }
    let n = points.len();
    let mut out: Vec<[f64; 2]> = (0..n)
        .map(|t| {
            let h = w.min(t);
            let (a, b) = (t - h, (t + h).min(n - 1));
            let k = (b - a + 1) as f64;
            let s = points[a..=b]
                .iter()
                .fold([0.0, 0.0], |s, p| [s[0] + p[0], s[1] + p[1]]);
            [s[0] / k, s[1] / k]
        })
        .collect();
    out[0] = points[0];
    out
}

/// A time predictor and a Transformer, shared by every planner built around them.
#[derive(Clone)]
pub struct LearnedModels {
    /// Travel times.
    pub travel: Arc<LearnedTravelTime>,
    /// The generator.
    pub generator: Arc<LearnedGenerator>,
}

impl LearnedModels {
    /// The committed default models, loaded once per process (later calls share them); an
    /// error when they do not load.
    pub fn embedded() -> Result<Self, BuildError> {
        static MODELS: OnceLock<LearnedModels> = OnceLock::new();
        if let Some(m) = MODELS.get() {
            return Ok(m.clone());
        }
        let travel = LearnedTravelTime::embedded().map_err(|source| BuildError::Model {
            what: "embedded time predictor",
            source,
        })?;
        let generator = LearnedGenerator::embedded().map_err(|source| BuildError::Model {
            what: "embedded generator",
            source,
        })?;
        let loaded = LearnedModels {
            travel: Arc::new(travel),
            generator: Arc::new(generator),
        };
        Ok(MODELS.get_or_init(|| loaded).clone())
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
