//! Autoregressive generation: the context once, then one cached step per trajectory token; a
//! batch may hold several tasks (or several candidates of one task).

use std::borrow::Cow;

use burn::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use stl_maze::Maze;

use super::decode::{DecodeCache, DecodeWeights, retain_flagged, values};
use super::features::{GuidanceFields, TokenFeaturizer, context_batch, traj_tensors};
use super::model::{GeneratorConfig, TrajectoryTransformer};
use super::stop::Stop;
use super::task::{GenSubTask, GenSubTaskKind, GenTask};

/// A trained generator with its configuration.
#[derive(Clone, Debug)]
pub struct GeneratorModel {
    /// The weights.
    pub net: TrajectoryTransformer,
    /// The sizes.
    pub config: GeneratorConfig,
}

/// Tokens of its own history a chained rollout is primed with at each restart
/// ([`GeneratorModel::generate_chained`]): two tokens (8 steps with 4 steps per token) show the
/// model the speed and heading it has.
pub const CHAINED_HISTORY_TOKENS: usize = 2;

/// Legs a chained rollout shows the model at each restart ([`GenTask::first_legs`]): the most
/// keypoints of the hindsight tasks it trained on ([`crate::HindsightConfig::max_keypoints`] by
/// default), so that a sequence of four visits, or a leg split at waypoints, does not ask it for
/// more legs at once than it saw.
pub const CHAINED_LOOKAHEAD_LEGS: usize = 3;

/// One standard normal draw (Box-Muller).
fn normal(rng: &mut ChaCha8Rng) -> f64 {
    let u: f64 = rng.random_range(f64::EPSILON..1.0);
    let v: f64 = rng.random::<f64>();
    (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
}

/// Turns `[B, G, 2k]` offsets (cell units) of token `g` into positions after `fed[i][g*k]`.
#[allow(clippy::too_many_arguments)]
fn push_offsets(
    fed: &mut [Vec<[f64; 2]>],
    offsets: &[f32],
    g: usize,
    k: usize,
    cells: &[f64],
    noise: &[f64],
    shield: Option<&[&Maze]>,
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
            let q = [last[0] + dx * cells[i], last[1] + dy * cells[i]];
            let q = match shield {
                Some(maps) => shielded(maps[i], f[g * k + j], q),
                None => q,
            };
            f.push(q);
        }
    }
}

/// Where a shielded step from `p` towards `q` lands: `q` when the segment is free, else the
/// free one of the two axis-aligned slides (along the wall it would cross) nearer `q`, else
/// `p` (the step held). The walls of a grid map are axis-aligned, so a slide keeps the motion
/// along the corridor that the model meant.
fn shielded(maze: &Maze, p: [f64; 2], q: [f64; 2]) -> [f64; 2] {
    if maze.segment_free(p, q) {
        return q;
    }
    let d = |a: &[f64; 2]| (a[0] - q[0]).hypot(a[1] - q[1]);
    [[q[0], p[1]], [p[0], q[1]]]
        .into_iter()
        .filter(|s| maze.segment_free(p, *s))
        .min_by(|a, b| d(a).total_cmp(&d(b)))
        .unwrap_or(p)
}

impl GeneratorModel {
    /// Trajectories for `items` (map, task), `task.steps + 1` points each, from one context pass
    /// and one cached step per token. `noise[i]` (cell units, 0 = the mean prediction) perturbs
    /// item `i`'s predicted offsets, seeded by `seed`, so that a batch of copies of one task gives
    /// distinct candidates.
    ///
    /// ```
    /// use stl_learn::generator::{GenSubTask, GenSubTaskKind};
    /// use stl_learn::{GenTask, GeneratorConfig, GeneratorModel, device};
    /// use stl_maze::{Cell, CellRect, Maze};
    /// let maze = Maze::from_text("#####\n#...#\n#.#.#\n#...#\n#####", 12.0).unwrap();
    /// let dev = device("flex").unwrap();
    /// let config = GeneratorConfig { d_model: 16, heads: 2, layers: 1, ..Default::default() };
    /// let model = GeneratorModel { net: config.init(&dev), config }; // untrained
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
        self.generate_with(items, noise, seed, &RolloutOptions::default(), device)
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
        if items.is_empty() {
            return Vec::new();
        }
        let cfg = &self.config;
        let k = cfg.steps_per_token.max(1);
        let b = items.len();
        let mut fed: Vec<Vec<[f64; 2]>> = items.iter().map(|(_, t)| vec![t.start]).collect();
        let noise = row_noise(noise, b);
        let cells: Vec<f64> = items.iter().map(|(m, _)| m.cell_size()).collect();
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let feat: Vec<TokenFeaturizer<'_>> = items
            .iter()
            .map(|(m, t)| TokenFeaturizer::new(m, t, cfg))
            .collect();
        let ctx = context_batch(items, cfg, device);
        for g in 0..token_count(items, k) {
            let (mut f, mut p) = (Vec::new(), Vec::new());
            for (fz, fd) in feat.iter().zip(&fed) {
                for h in 0..=g {
                    fz.token(fd, h, &mut f, &mut p);
                }
            }
            let (f, p) = traj_tensors(f, p, b, g + 1, cfg, device);
            let offsets = values(self.net.forward(&ctx, f, p).narrow(1, g, 1));
            push_offsets(&mut fed, &offsets, g, k, &cells, &noise, None, &mut rng);
        }
        truncated(fed, items)
    }

    /// [`GeneratorModel::generate`] with a shield: a step whose segment would cross a wall
    /// slides along it (or holds), and the model continues from where the step landed, so
    /// that the drift of a long rollout does not carry it through walls (constrained
    /// decoding; the model's offsets are otherwise unchanged).
    pub fn generate_shielded(
        &self,
        items: &[(&Maze, &GenTask)],
        noise: &[f64],
        seed: u64,
        device: &Device,
    ) -> Vec<Vec<[f64; 2]>> {
        let options = RolloutOptions {
            shield: true,
            overrun: 0.0,
            ..Default::default()
        };
        self.generate_with(items, noise, seed, &options, device)
    }

    /// [`GeneratorModel::generate`] with [`RolloutOptions`]: shielded steps, and a rollout
    /// that goes on past `task.steps` while a row has not yet entered every leg's region (its
    /// reach and stay sub-tasks, in order), by up to `overrun` times the task's steps. A row
    /// that entered them all by `task.steps` keeps `task.steps + 1` points, as without the
    /// overrun; one that entered its last leg later keeps its points up to that token; one
    /// that never did keeps all. With `overrun` 0 it is [`GeneratorModel::generate`] (or
    /// [`GeneratorModel::generate_shielded`]) point for point.
    ///
    /// The model drives at its own pace, which on long legs is often slower
    /// than a schedule at a faster cruise: cut at the last scheduled step, such a path ends
    /// short of its target, while a path that gets there late can be re-timed to the schedule
    /// by whoever asked for it (`stl_plan::retime_to_schedule`).
    ///
    /// ```
    /// use stl_learn::generator::{GenSubTask, GenSubTaskKind};
    /// use stl_learn::{GenTask, GeneratorConfig, GeneratorModel, RolloutOptions, device};
    /// use stl_maze::{Cell, CellRect, Maze};
    /// let maze = Maze::from_text("#####\n#...#\n#.#.#\n#...#\n#####", 12.0).unwrap();
    /// let dev = device("flex").unwrap();
    /// let config = GeneratorConfig { d_model: 16, heads: 2, layers: 1, ..Default::default() };
    /// let model = GeneratorModel { net: config.init(&dev), config }; // untrained
    /// let goal = Cell::new(3, 3);
    /// let task = GenTask {
    ///     start: maze.centre_of(Cell::new(1, 1)),
    ///     subtasks: vec![GenSubTask {
    ///         kind: GenSubTaskKind::Reach,
    ///         rect: CellRect::single(goal),
    ///         target: maze.centre_of(goal),
    ///         window: (6, 10),
    ///         time: 8,
    ///     }],
    ///     steps: 8,
    /// };
    /// let options = RolloutOptions { shield: true, overrun: 1.0, ..Default::default() };
    /// let out = model.generate_with(&[(&maze, &task)], &[0.0], 7, &options, &dev);
    /// // 8 steps, or up to 8 more (whole tokens of 4) while the goal is not reached.
    /// assert!((9..=17).contains(&out[0].len()));
    /// ```
    ///
    /// All three are one rollout of every item to its last token (one context pass and one
    /// cached step per token), then, with an overrun, token by token while a row has legs
    /// left to enter.
    pub fn generate_with(
        &self,
        items: &[(&Maze, &GenTask)],
        noise: &[f64],
        seed: u64,
        options: &RolloutOptions,
        device: &Device,
    ) -> Vec<Vec<[f64; 2]>> {
        let k = self.config.steps_per_token.max(1);
        let tokens = token_count(items, k);
        if tokens == 0 {
            return items.iter().map(|(_, t)| vec![t.start]).collect();
        }
        let noise = row_noise(noise, items.len());
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut roll = Rollout::new(
            self,
            Cow::Owned(self.net.decode_weights()),
            items,
            &options.stop,
            &GuidanceFields::default(),
            device,
        );
        roll.shield = options.shield;
        roll.cache.reserve(tokens);
        roll.advance(tokens, &noise, &mut rng);
        if roll.stopped() {
            return Vec::new();
        }
        // Each row's last step: what the overrun allows, in whole tokens.
        let caps: Vec<usize> = items
            .iter()
            .map(|(_, t)| (t.steps + overrun_steps(t.steps, options.overrun)).div_ceil(k) * k)
            .collect();
        if caps.iter().all(|&c| c <= tokens * k) {
            return truncated(roll.fed, items);
        }
        let mut progress: Vec<LegProgress> =
            items.iter().map(|(m, t)| LegProgress::new(m, t)).collect();
        roll_on(&mut roll, &mut progress, &caps, &noise, &mut rng)
    }

    /// Whole trajectories of one task generated one leg at a time, each leg from a fresh
    /// context: at the end of a leg the task is [`GenTask::rebased`] to what is left, starting
    /// [`CHAINED_HISTORY_TOKENS`] tokens back (those tokens fed as the model's own history, so
    /// that it knows the speed it has), and the next leg is rolled out from there; the context
    /// shows the next [`CHAINED_LOOKAHEAD_LEGS`] legs ([`GenTask::first_legs`]). The model then
    /// never sees a step count longer than one leg's plus the history, nor more legs than its
    /// training tasks had, which keeps long tasks (several visits, large maps) within what it
    /// trained on; with legs split at waypoints ([`GenTask::with_waypoints`]) also long legs.
    /// One row per entry of `noise` (as in [`GeneratorModel::generate`]: 0 is the mean
    /// prediction), all rows in one batch, `task.steps + 1` points each; seeded by `seed`.
    /// Each piece has one context for all rows, the rest of the task from the first row's
    /// point, and each row is primed with its own history. With one leg it is
    /// [`GeneratorModel::generate`] of `noise.len()` copies of the task.
    ///
    /// ```
    /// use stl_learn::generator::{GenSubTask, GenSubTaskKind};
    /// use stl_learn::{GenTask, GeneratorConfig, GeneratorModel, device};
    /// use stl_maze::{Cell, CellRect, Maze};
    /// let maze = Maze::from_text("#####\n#...#\n#.#.#\n#...#\n#####", 12.0).unwrap();
    /// let dev = device("flex").unwrap();
    /// let config = GeneratorConfig { d_model: 16, heads: 2, layers: 1, ..Default::default() };
    /// let model = GeneratorModel { net: config.init(&dev), config }; // untrained
    /// let reach = |c: Cell, time: usize| GenSubTask {
    ///     kind: GenSubTaskKind::Reach, rect: CellRect::single(c), target: maze.centre_of(c),
    ///     window: (time - 2, time + 2), time,
    /// };
    /// let task = GenTask {
    ///     start: maze.centre_of(Cell::new(1, 1)),
    ///     subtasks: vec![reach(Cell::new(3, 3), 20), reach(Cell::new(1, 3), 40)],
    ///     steps: 42,
    /// };
    /// let out = model.generate_chained(&maze, &task, &[0.0, 0.1], 7, false, &dev);
    /// assert_eq!((out.len(), out[0].len()), (2, 43));
    /// assert_eq!(out[0][0], task.start);
    /// ```
    pub fn generate_chained(
        &self,
        maze: &Maze,
        task: &GenTask,
        noise: &[f64],
        seed: u64,
        shield: bool,
        device: &Device,
    ) -> Vec<Vec<[f64; 2]>> {
        let options = RolloutOptions {
            shield,
            ..Default::default()
        };
        self.generate_chained_with(maze, task, noise, seed, &options, device)
    }

    /// [`GeneratorModel::generate_chained`] with [`RolloutOptions`]: with an overrun, each
    /// piece goes on past its scheduled end while a row has not yet entered the piece's legs
    /// (as [`GeneratorModel::generate_with`] does for the whole trajectory), one token past
    /// the entry, and the rest of the task is shifted by what the row is late, so that each
    /// later leg keeps its scheduled duration. A row's pieces together run on by at most
    /// `overrun` times the task's steps, and each piece by at most its own scheduled steps (in
    /// whole tokens), so a row has `task.steps + 1` points when every piece was on time and at
    /// most the budget in whole tokens more, plus less than a token where the last piece does
    /// not end on a token boundary; a piece that a row misses altogether leaves the rest of its
    /// budget to the later pieces. Re-timing to the schedule
    /// (`stl_plan::retime_to_schedule`) takes out what is late. A leg a row entered in an
    /// earlier piece, ahead of its schedule, counts as entered. With
    /// [`RolloutOptions::select_pieces`], after each piece but the last the rows that missed it
    /// go on from copies of rows that met it (verified best-of-N between pieces). With
    /// `overrun` 0 and no selection it is [`GeneratorModel::generate_chained`] point for point.
    ///
    /// ```
    /// use stl_learn::generator::{GenSubTask, GenSubTaskKind};
    /// use stl_learn::{GenTask, GeneratorConfig, GeneratorModel, RolloutOptions, device};
    /// use stl_maze::{Cell, CellRect, Maze};
    /// let maze = Maze::from_text("#####\n#...#\n#.#.#\n#...#\n#####", 12.0).unwrap();
    /// let dev = device("flex").unwrap();
    /// let config = GeneratorConfig { d_model: 16, heads: 2, layers: 1, ..Default::default() };
    /// let model = GeneratorModel { net: config.init(&dev), config }; // untrained
    /// let reach = |c: Cell, time: usize| GenSubTask {
    ///     kind: GenSubTaskKind::Reach, rect: CellRect::single(c), target: maze.centre_of(c),
    ///     window: (time - 2, time + 2), time,
    /// };
    /// let task = GenTask {
    ///     start: maze.centre_of(Cell::new(1, 1)),
    ///     subtasks: vec![reach(Cell::new(3, 3), 20), reach(Cell::new(1, 3), 40)],
    ///     steps: 42,
    /// };
    /// let options = RolloutOptions { shield: true, overrun: 0.5, ..Default::default() };
    /// let out = model.generate_chained_with(&maze, &task, &[0.0, 0.1], 7, &options, &dev);
    /// // 42 steps, or up to 21 more while the legs are entered late: 24 in whole tokens of 4,
    /// // and up to 3 where the last piece (steps 16 to 42) is rounded up to whole tokens.
    /// assert!(out.iter().all(|row| row[0] == task.start && (43..=70).contains(&row.len())));
    /// ```
    pub fn generate_chained_with(
        &self,
        maze: &Maze,
        task: &GenTask,
        noise: &[f64],
        seed: u64,
        options: &RolloutOptions,
        device: &Device,
    ) -> Vec<Vec<[f64; 2]>> {
        let k = self.config.steps_per_token.max(1);
        let rows = noise.len().max(1);
        let noise = row_noise(noise, rows);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let budget = overrun_steps(task.steps, options.overrun);
        let mut fed: Vec<Vec<[f64; 2]>> = vec![vec![task.start]; rows];
        let ends = leg_ends(task, k);
        // The pieces' tasks name the same regions over and over: each guidance field is
        // searched once for the whole rollout.
        let fields = GuidanceFields::default();
        // And the step's weights are read out of the model once, not once a piece.
        let weights = self.net.decode_weights();
        // Each row's progress through the whole task, over the points it has had so far.
        let mut whole = vec![LegProgress::new(maze, task); rows];
        // The task's step at which the piece starts (the last one's scheduled end): every row
        // has got there, some of them late, on token boundaries.
        let mut now = 0;
        for (j, &(end, _)) in ends.iter().enumerate() {
            let history = (now / k).min(CHAINED_HISTORY_TOKENS) * k;
            let base = now - history;
            // Each row's own step for `base`: its points go on from there, what it is late
            // shifts its rest of the task.
            let from: Vec<usize> = fed.iter().map(|f| f.len() - 1 - history).collect();
            // One context for every row: the rest of the task from the first row's point.
            // The rows' rests differ only in where they start (each primed with its own
            // history), and one context pass per piece instead of one per row is what makes
            // chaining affordable on large maps (the pass is most of a piece's cost there), at
            // no loss against a context per row.
            let rest = task
                .rebased(base, now, fed[0][from[0]])
                .first_legs(CHAINED_LOOKAHEAD_LEGS);
            let items: Vec<(&Maze, &GenTask)> = vec![(maze, &rest); rows];
            let mut roll = Rollout::new(
                self,
                Cow::Borrowed(&weights),
                &items,
                &options.stop,
                &fields,
                device,
            );
            fields.keep_used();
            roll.shield = options.shield;
            let piece = end - base;
            roll.cache.reserve(piece.div_ceil(k) + 1);
            roll.prime(
                fed.iter()
                    .zip(&from)
                    .map(|(f, &at)| f[at..].to_vec())
                    .collect(),
            );
            let last = j + 1 == ends.len();
            let early = entered_early(task, (k, now), &fed, &from, &mut whole);
            roll.advance(piece.div_ceil(k), &noise, &mut rng);
            if roll.stopped() {
                return Vec::new();
            }
            let pieces = if budget == 0 {
                roll.fed
            } else {
                let caps = run_on_caps(&fed, (now, end), piece, budget, k);
                let mut progress: Vec<LegProgress> = early
                    .iter()
                    .map(|&n| {
                        let mut p = LegProgress::piece(maze, &rest, k, (history, piece), last);
                        p.skip(n);
                        p
                    })
                    .collect();
                let pieces = roll_on(&mut roll, &mut progress, &caps, &noise, &mut rng);
                if roll.stopped() {
                    return Vec::new();
                }
                pieces
            };
            // Which rows met the piece (judged before the pieces join their rows' histories).
            let met: Vec<bool> = if options.select_pieces && !last {
                pieces
                    .iter()
                    .zip(&early)
                    .map(|(p, &n)| piece_met(maze, &rest, k, (history, piece), n, p))
                    .collect()
            } else {
                Vec::new()
            };
            for ((f, r), &at) in fed.iter_mut().zip(pieces).zip(&from) {
                f.truncate(at);
                f.extend(r);
            }
            if !met.is_empty() {
                for (row, donor) in continue_from_met(&mut fed, &met) {
                    whole[row] = whole[donor].clone();
                }
            }
            now = end;
        }
        if budget == 0 {
            for f in &mut fed {
                f.truncate(task.steps + 1);
            }
        }
        fed
    }

    /// Leg-wise generation with verified best-of-N: one leg (up to a reach's scheduled step or
    /// a stay's last step) at a time, continuing from the kept prefix; each leg's `candidates`
    /// are sampled in one batch (the first the mean prediction), and the kept one is
    /// collision-free and meets the leg's target, the avoid regions and the corridors so far,
    /// nearest its scheduled arrival, then farthest from obstacles. A leg whose candidates all
    /// fail is sampled again (`retries` times) before the best failing one is kept. The batch's
    /// key/value cache is carried from leg to leg (the kept row copied to every row), so the
    /// cost is that of one rollout of `candidates` plus the retries. With
    /// [`LegwiseOptions::shield`] the steps are shielded as in
    /// [`GeneratorModel::generate_shielded`]. Returns the final leg's candidates (of every
    /// sampling round it took), best first.
    pub fn generate_legwise(
        &self,
        maze: &Maze,
        task: &GenTask,
        options: &LegwiseOptions,
        seed: u64,
        device: &Device,
    ) -> Vec<Vec<[f64; 2]>> {
        let k = self.config.steps_per_token.max(1);
        let n = options.candidates.max(1);
        let ends = leg_ends(task, k);
        let items: Vec<(&Maze, &GenTask)> = (0..n).map(|_| (maze, task)).collect();
        let mut roll = Rollout::new(
            self,
            Cow::Owned(self.net.decode_weights()),
            &items,
            &options.stop,
            &GuidanceFields::default(),
            device,
        );
        roll.shield = options.shield;
        roll.cache.reserve(task.steps.div_ceil(k) + 1);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        for (j, &(end, leg)) in ends.iter().enumerate() {
            let from = roll.fed[0].len() - 1;
            let saved = roll.clone_state();
            let mut scored: Vec<Candidate> = Vec::new();
            // The rollout state after each sampling round, shared by that round's candidates.
            let mut states: Vec<RolloutState> = Vec::new();
            for attempt in 0..=options.retries {
                if attempt > 0 {
                    roll.restore(saved.clone());
                }
                let noise: Vec<f64> = (0..n)
                    .map(|i| {
                        if i == 0 && attempt == 0 {
                            0.0
                        } else {
                            options.noise
                        }
                    })
                    .collect();
                roll.advance(end.div_ceil(k), &noise, &mut rng);
                if roll.stopped() {
                    return Vec::new();
                }
                states.push(roll.clone_state());
                for (i, f) in roll.fed.iter().enumerate() {
                    let mut points = f.clone();
                    points.truncate(end + 1);
                    scored.push(Candidate {
                        score: leg_score(maze, task, leg, from, &points),
                        row: i,
                        points,
                        round: attempt,
                    });
                }
                if scored.iter().any(|c| c.score.ok) {
                    break;
                }
            }
            scored.sort_by(|a, b| b.score.cmp_key(&a.score));
            if j + 1 == ends.len() {
                return scored.into_iter().map(|c| c.points).collect();
            }
            let best = scored.swap_remove(0);
            roll.restore(states.swap_remove(best.round));
            roll.keep(best.row);
        }
        Vec::new()
    }
}

/// `noise` for `rows` rows: the given values, 0 (the mean prediction) for rows past its end.
fn row_noise(noise: &[f64], rows: usize) -> Vec<f64> {
    (0..rows)
        .map(|i| noise.get(i).copied().unwrap_or(0.0))
        .collect()
}

/// Tokens of `k` steps that cover the longest of `items`' tasks.
fn token_count(items: &[(&Maze, &GenTask)], k: usize) -> usize {
    items
        .iter()
        .map(|(_, t)| t.steps.div_ceil(k))
        .max()
        .unwrap_or(0)
}

/// Each row of `fed` cut to its task's `steps + 1` points.
fn truncated(mut fed: Vec<Vec<[f64; 2]>>, items: &[(&Maze, &GenTask)]) -> Vec<Vec<[f64; 2]>> {
    for (f, (_, t)) in fed.iter_mut().zip(items) {
        f.truncate(t.steps + 1);
    }
    fed
}

/// Where the legs of `task` end, on token boundaries of `k` steps, increasing (a reach a token
/// after its scheduled step, a stay at its last step), each with its leg; the last at the
/// task's end, with none.
fn leg_ends(task: &GenTask, k: usize) -> Vec<(usize, Option<&GenSubTask>)> {
    let mut ends: Vec<(usize, Option<&GenSubTask>)> = Vec::new();
    for s in task.legs() {
        let end = leg_end(s, k);
        let last = ends.last().map_or(0, |e| e.0);
        if end > last && end < task.steps {
            ends.push((end, Some(s)));
        }
    }
    ends.push((task.steps, None));
    ends
}

/// Where a leg of a chained or leg-wise rollout ends, on a token boundary of `k` steps: a reach
/// a token after its scheduled step (within its window), a stay at its last step.
fn leg_end(s: &GenSubTask, k: usize) -> usize {
    let end = match s.kind {
        GenSubTaskKind::Stay => s.window.1,
        _ => (s.time + k).min(s.window.1),
    };
    end.div_ceil(k) * k
}

/// For each row of `fed` (its points up to `from`), how many of the piece's legs from step
/// `now` (on `k`-step tokens) it entered before the piece, ahead of their schedule on the way
/// to a later one: they count as entered, so that a row ahead is not taken for one that
/// missed them. `whole` is each row's progress through the whole task ([`LegProgress::new`]),
/// taken on over the points it has not seen yet ([`entered_before`]).
fn entered_early(
    task: &GenTask,
    (k, now): (usize, usize),
    fed: &[Vec<[f64; 2]>],
    from: &[usize],
    whole: &mut [LegProgress<'_>],
) -> Vec<usize> {
    let before = legs_over_by(task, k, now);
    fed.iter()
        .zip(from)
        .zip(whole)
        .map(|((f, &at), progress)| entered_before(progress, before, &f[..=at]))
        .collect()
}

/// What is left of each row's run-on budget for the piece from step `now` to `end` (`piece`
/// steps from its history's start), each row of `fed` as late as it is: all a row's pieces
/// together run on by at most `budget` (in whole tokens of `k` steps, as a whole rollout's
/// cap), and a piece at most by its own steps: a row that misses a piece (wandering past a
/// waypoint it skipped) would otherwise spend all of it there and leave every later piece
/// late.
fn run_on_caps(
    fed: &[Vec<[f64; 2]>],
    (now, end): (usize, usize),
    piece: usize,
    budget: usize,
    k: usize,
) -> Vec<usize> {
    fed.iter()
        .map(|f| {
            let late = f.len() - 1 - now;
            piece_cap(piece, end - now, budget.saturating_sub(late), k)
        })
        .collect()
}

/// The last step (from the piece's history start) a row of a chained rollout may roll its
/// piece of `piece` steps (`own` of them its own, the rest history) on to, with `left` steps of
/// its overrun budget left: at most the budget, at most the piece's own steps again, in whole
/// tokens of `k` steps.
fn piece_cap(piece: usize, own: usize, left: usize, k: usize) -> usize {
    (piece + left.min(own)).div_ceil(k) * k
}

/// Whether `points`, a chained rollout's piece from step `span.0` (the piece's history) of
/// its rebased task `rest` to the piece's scheduled end `span.1`, met the piece: collision-free,
/// every leg that ends within the piece entered in order ([`LegProgress::piece`]; the first
/// `early` of them before the piece, [`entered_before`]), the avoid windows kept and the
/// corridors held.
fn piece_met(
    maze: &Maze,
    rest: &GenTask,
    k: usize,
    span: (usize, usize),
    early: usize,
    points: &[[f64; 2]],
) -> bool {
    let mut progress = LegProgress::piece(maze, rest, k, span, false);
    progress.skip(early);
    progress.update(points);
    progress.entered_last.is_some()
        && maze.first_collision(points).is_none()
        && constraints_kept(maze, rest, points)
}

/// How many of `task`'s first legs end by step `now` ([`leg_end`] with `k` steps per token):
/// those of the pieces before the one that starts there.
fn legs_over_by(task: &GenTask, k: usize, now: usize) -> usize {
    task.legs()
        .iter()
        .take_while(|s| leg_end(s, k) <= now)
        .count()
}

/// How many legs of the task after its first `before` ([`legs_over_by`]: the later pieces') a
/// row whose points so far are `points` entered, in order, after every leg before them: a row
/// ahead of its schedule reaches the next piece's first legs in the last one. `progress` is
/// the row's progress through the whole task ([`LegProgress::new`]) over a start of `points`
/// (a chained row's points before a piece stay as they are), so that each point is scanned
/// once a rollout rather than once a piece; it counts what a scan from the first point would.
fn entered_before(progress: &mut LegProgress<'_>, before: usize, points: &[[f64; 2]]) -> usize {
    progress.update(points);
    progress.next.saturating_sub(before)
}

/// Every row that did not meet its piece (`met`) goes on from a copy of one that did: the rows
/// that met it in turn, the least late (fewest points) first, so that the batch's later
/// pieces are sampled from paths that can still make the task. Nothing changes when every row
/// or none met it. Returns the copies made, `(row, donor)`.
fn continue_from_met(fed: &mut [Vec<[f64; 2]>], met: &[bool]) -> Vec<(usize, usize)> {
    let mut donors: Vec<usize> = (0..fed.len()).filter(|&i| met[i]).collect();
    if donors.is_empty() || donors.len() == fed.len() {
        return Vec::new();
    }
    // Stable: rows as late keep their order.
    donors.sort_by_key(|&i| fed[i].len());
    let failed = (0..fed.len()).filter(|&i| !met[i]);
    let copies: Vec<(usize, usize)> = failed.zip(donors.iter().copied().cycle()).collect();
    for &(i, donor) in &copies {
        fed[i] = fed[donor].clone();
    }
    copies
}

/// Rolls `roll` on token by token from where it is while a row has not settled
/// ([`LegProgress::settled`]) and is short of its cap (`caps`, steps); a row that is done
/// leaves the batch, so that the others' steps cost only their own rows. Returns every row's
/// points up to its end ([`LegProgress::end`]), in order.
fn roll_on(
    roll: &mut Rollout<'_>,
    progress: &mut [LegProgress<'_>],
    caps: &[usize],
    noise: &[f64],
    rng: &mut ChaCha8Rng,
) -> Vec<Vec<[f64; 2]>> {
    let k = roll.model.config.steps_per_token.max(1);
    // The rows still rolled out (their indices), and the points of those done.
    let mut active: Vec<usize> = (0..progress.len()).collect();
    let mut noise = noise.to_vec();
    let mut done: Vec<Vec<[f64; 2]>> = vec![Vec::new(); progress.len()];
    let mut g = (roll.fed[0].len() - 1) / k;
    loop {
        if roll.stopped() {
            return Vec::new();
        }
        let fed = g * k;
        let keep: Vec<bool> = active
            .iter()
            .zip(&roll.fed)
            .map(|(&i, f)| {
                progress[i].update(f);
                !progress[i].settled(fed, k) && fed < caps[i]
            })
            .collect();
        if keep.iter().any(|&x| !x) {
            for (j, &i) in active.iter().enumerate() {
                if !keep[j] {
                    done[i] = std::mem::take(&mut roll.fed[j]);
                }
            }
            retain_flagged(&mut active, &keep);
            retain_flagged(&mut noise, &keep);
            roll.retain_rows(&keep);
        }
        if active.is_empty() {
            for ((f, p), &cap) in done.iter_mut().zip(progress.iter()).zip(caps) {
                f.truncate(p.end(cap, k) + 1);
            }
            return done;
        }
        g += 1;
        roll.advance(g, &noise, rng);
    }
}

/// One candidate of a leg: its score, its row in the batch, its points and the sampling round
/// it came from (a retry's candidates come from another rollout state than the first round's).
struct Candidate {
    score: LegScore,
    row: usize,
    points: Vec<[f64; 2]>,
    round: usize,
}

/// The state of an incremental rollout: the points so far per row and the model's cache.
#[derive(Clone)]
struct RolloutState {
    fed: Vec<Vec<[f64; 2]>>,
    cache: DecodeCache,
}

/// A batch rolled out token by token, which can stop, keep one row and go on.
struct Rollout<'a> {
    model: &'a GeneratorModel,
    feat: Vec<TokenFeaturizer<'a>>,
    fed: Vec<Vec<[f64; 2]>>,
    /// The step's weights, read out of the model once per rollout (or per chained rollout).
    weights: Cow<'a, DecodeWeights>,
    cache: DecodeCache,
    cells: Vec<f64>,
    /// Each row's map, for the shield.
    maps: Vec<&'a Maze>,
    /// Whether steps are shielded ([`GeneratorModel::generate_shielded`]).
    shield: bool,
    /// When the rollout stops generating ([`RolloutOptions::stop`]).
    stop: Stop,
}

impl<'a> Rollout<'a> {
    fn new(
        model: &'a GeneratorModel,
        weights: Cow<'a, DecodeWeights>,
        items: &[(&'a Maze, &'a GenTask)],
        stop: &Stop,
        fields: &GuidanceFields,
        device: &'a Device,
    ) -> Self {
        let cfg = &model.config;
        // Candidates of one task are copies of one item: their context pass and BFS guidance
        // are computed once and shared (the rows differ only in their sampling noise).
        let copies = items.iter().all(|(m, t)| {
            std::ptr::eq(*m, items[0].0) && (std::ptr::eq(*t, items[0].1) || *t == items[0].1)
        });
        let (cache, feat) = if copies && items.len() > 1 {
            let one = TokenFeaturizer::with_fields(items[0].0, items[0].1, cfg, fields);
            let ctx = context_batch(&items[..1], cfg, device);
            stop.spend(ctx.len() as u64);
            let mut cache = weights.prefill(&ctx);
            cache.repeat_row(items.len());
            (cache, vec![one; items.len()])
        } else {
            let ctx = context_batch(items, cfg, device);
            stop.spend((ctx.len() * items.len()) as u64);
            let feat = items
                .iter()
                .map(|(m, t)| TokenFeaturizer::with_fields(m, t, cfg, fields))
                .collect();
            (weights.prefill(&ctx), feat)
        };
        Rollout {
            model,
            feat,
            fed: items.iter().map(|(_, t)| vec![t.start]).collect(),
            cache,
            weights,
            cells: items.iter().map(|(m, _)| m.cell_size()).collect(),
            maps: items.iter().map(|(m, _)| *m).collect(),
            shield: false,
            stop: stop.clone(),
        }
    }

    /// Whether the rollout has to stop ([`Stop::reached`]): it generates no further token.
    fn stopped(&self) -> bool {
        self.stop.reached()
    }

    /// Feeds `history` (a whole number of tokens per row, from each row's task start, all rows
    /// as long) through the model as if it had generated it, so that the next token continues it.
    fn prime(&mut self, history: Vec<Vec<[f64; 2]>>) {
        let k = self.model.config.steps_per_token.max(1);
        self.fed = history;
        for g in 0..(self.fed[0].len() - 1) / k {
            // The prediction is not needed: the step fills the cache.
            let _ = self.step(g);
        }
    }

    /// Feeds token `g` of every row (from the points fed so far) through the cached model and
    /// returns the predicted offsets, `B x 2k`.
    fn step(&mut self, g: usize) -> Vec<f32> {
        let (mut f, mut p) = (Vec::new(), Vec::new());
        for (fz, fd) in self.feat.iter().zip(&self.fed) {
            fz.token(fd, g, &mut f, &mut p);
        }
        self.stop.spend(self.fed.len() as u64);
        self.weights.step(&mut self.cache, &f, &p)
    }

    /// Generates tokens until `tokens` have been fed.
    fn advance(&mut self, tokens: usize, noise: &[f64], rng: &mut ChaCha8Rng) {
        let k = self.model.config.steps_per_token.max(1);
        let mut g = (self.fed[0].len() - 1) / k;
        while g < tokens {
            if self.stopped() {
                return;
            }
            let offsets = self.step(g);
            let shield = self.shield.then_some(self.maps.as_slice());
            push_offsets(
                &mut self.fed,
                &offsets,
                g,
                k,
                &self.cells,
                noise,
                shield,
                rng,
            );
            g += 1;
        }
    }

    /// Only the rows whose flag in `keep` is set go on, in their order.
    fn retain_rows(&mut self, keep: &[bool]) {
        retain_flagged(&mut self.feat, keep);
        retain_flagged(&mut self.fed, keep);
        retain_flagged(&mut self.cells, keep);
        retain_flagged(&mut self.maps, keep);
        self.cache.retain_rows(keep);
    }

    /// Every row continues from row `i`.
    fn keep(&mut self, i: usize) {
        let row = self.fed[i].clone();
        for f in &mut self.fed {
            f.clone_from(&row);
        }
        self.cache.keep_row(i);
    }

    fn clone_state(&self) -> RolloutState {
        RolloutState {
            fed: self.fed.clone(),
            cache: self.cache.clone(),
        }
    }

    fn restore(&mut self, state: RolloutState) {
        self.fed = state.fed;
        self.cache = state.cache;
    }
}

/// Whether the point of step `t` lies in the sub-task's box.
fn inside_at(maze: &Maze, s: &GenSubTask, points: &[[f64; 2]], t: usize) -> bool {
    points
        .get(t)
        .and_then(|p| maze.cell_of(*p))
        .is_some_and(|c| s.rect.contains(c))
}

/// Avoid windows kept and corridors held up to the last point.
fn constraints_kept(maze: &Maze, task: &GenTask, points: &[[f64; 2]]) -> bool {
    let last = points.len().saturating_sub(1);
    let inside = |s: &GenSubTask, t: usize| inside_at(maze, s, points, t);
    task.subtasks.iter().all(|s| {
        let (a, b) = (s.window.0, s.window.1.min(last));
        a > b
            || match s.kind {
                GenSubTaskKind::Avoid => (a..=b).all(|t| !inside(s, t)),
                GenSubTaskKind::Until => (a..=b).all(|t| inside(s, t)),
                _ => true,
            }
    })
}

/// Steps a rollout of `steps` may go on past them with an overrun of `overrun` (a fraction of
/// the steps; 0 or less, or not a number: none).
fn overrun_steps(steps: usize, overrun: f64) -> usize {
    if overrun.is_finite() && overrun > 0.0 {
        (steps as f64 * overrun).ceil() as usize
    } else {
        0
    }
}

/// Tokens an overrunning rollout goes on after a row entered its last leg's region: enough for
/// the model's path to get from the region's edge to near its target.
const SETTLE_TOKENS: usize = 4;

/// How far a row of an overrunning rollout has got through its task's legs: the next leg to
/// enter, the step the search goes on from, and the step it entered the last one.
#[derive(Clone)]
struct LegProgress<'a> {
    maze: &'a Maze,
    /// The steps the row is scheduled to take.
    steps: usize,
    legs: Vec<&'a GenSubTask>,
    next: usize,
    from: usize,
    entered_last: Option<usize>,
    /// Tokens the row goes on after a late entry into its last leg.
    settle: usize,
}

impl<'a> LegProgress<'a> {
    /// A whole trajectory's progress: every leg of `task`.
    fn new(maze: &'a Maze, task: &'a GenTask) -> Self {
        let legs = task.legs();
        LegProgress {
            maze,
            steps: task.steps,
            entered_last: legs.is_empty().then_some(0),
            legs,
            next: 0,
            from: 0,
            settle: SETTLE_TOKENS,
        }
    }

    /// A piece of a chained rollout of `task` (rebased, so that the piece's history starts at
    /// step 0) from step `span.0` to its scheduled end `span.1`: the legs that end within the
    /// piece ([`leg_end`] with `k` steps per token), or with `last` every leg left. A piece
    /// goes on one token past a late entry (the next piece heads on from there), the last
    /// [`SETTLE_TOKENS`] as a whole rollout.
    fn piece(
        maze: &'a Maze,
        task: &'a GenTask,
        k: usize,
        span: (usize, usize),
        last: bool,
    ) -> Self {
        let legs: Vec<&GenSubTask> = task
            .legs()
            .into_iter()
            .filter(|s| {
                let end = leg_end(s, k);
                end > span.0 && (last || end <= span.1)
            })
            .collect();
        LegProgress {
            maze,
            steps: span.1,
            entered_last: legs.is_empty().then_some(0),
            legs,
            next: 0,
            from: span.0,
            settle: if last { SETTLE_TOKENS } else { 1 },
        }
    }

    /// Counts the first `n` legs as entered before the piece's first step (at most every leg).
    fn skip(&mut self, n: usize) {
        let n = n.min(self.legs.len());
        if n > self.next {
            self.next = n;
            if n == self.legs.len() {
                self.entered_last = Some(self.from);
            }
        }
    }

    /// Whether the row needs no more steps at `fed` steps generated: it entered its last leg
    /// within its scheduled steps, or `settle` tokens of `k` steps before `fed`, so that its
    /// path gets into the region and not just onto its edge.
    fn settled(&self, fed: usize, k: usize) -> bool {
        self.entered_last
            .is_some_and(|e| e <= self.steps || e + self.settle * k <= fed)
    }

    /// The row's last step once it is done, at most `cap`: its scheduled steps if it entered
    /// its last leg by then, `settle` tokens past a late entry, `cap` if it never entered.
    fn end(&self, cap: usize, k: usize) -> usize {
        let end = match self.entered_last {
            Some(e) if e <= self.steps => self.steps,
            Some(e) => (e.div_ceil(k) + self.settle) * k,
            None => cap,
        };
        end.min(cap)
    }

    /// Scans the points not seen yet (each leg entered after the previous one's entry).
    fn update(&mut self, points: &[[f64; 2]]) {
        while self.next < self.legs.len() && self.from < points.len() {
            let leg = self.legs[self.next];
            if inside_at(self.maze, leg, points, self.from) {
                self.next += 1;
                if self.next == self.legs.len() {
                    self.entered_last = Some(self.from);
                }
            } else {
                self.from += 1;
            }
        }
    }
}

/// How [`GeneratorModel::roll_out`] rolls out a task: the whole trajectory in one context,
/// chained leg by leg from fresh contexts, or leg-wise with verified best-of-N.
#[derive(Clone, Debug, PartialEq)]
pub enum RolloutMode {
    /// Every sub-task in the model's context ([`GeneratorModel::generate_with`]).
    Whole(RolloutOptions),
    /// One leg at a time, each from a fresh context primed with the path's last tokens
    /// ([`GeneratorModel::generate_chained_with`]).
    Chained(RolloutOptions),
    /// One leg at a time, the best verified candidate of each kept
    /// ([`GeneratorModel::generate_legwise`]).
    Legwise(LegwiseOptions),
}

impl GeneratorModel {
    /// Rollouts of `task` on `maze` in `mode`, the one entry point for every mode: whole and
    /// chained give one trajectory per entry of `noise` (its offsets' standard deviation,
    /// cells per step; 0: the mean prediction); leg-wise gives the last leg's candidates, as
    /// many and as noisy as its [`LegwiseOptions`] say (`noise` is not read).
    ///
    /// ```
    /// use stl_learn::generator::{GenSubTask, GenSubTaskKind};
    /// use stl_learn::{GenTask, GeneratorConfig, GeneratorModel, RolloutMode, device};
    /// use stl_maze::{Cell, CellRect, Maze};
    /// let maze = Maze::from_text("#####\n#...#\n#.#.#\n#...#\n#####", 12.0).unwrap();
    /// let dev = device("flex").unwrap();
    /// let config = GeneratorConfig { d_model: 16, heads: 2, layers: 1, ..Default::default() };
    /// let model = GeneratorModel { net: config.init(&dev), config }; // untrained
    /// let goal = Cell::new(3, 3);
    /// let task = GenTask {
    ///     start: maze.centre_of(Cell::new(1, 1)),
    ///     subtasks: vec![GenSubTask {
    ///         kind: GenSubTaskKind::Reach,
    ///         rect: CellRect::single(goal),
    ///         target: maze.centre_of(goal),
    ///         window: (6, 10),
    ///         time: 8,
    ///     }],
    ///     steps: 8,
    /// };
    /// let whole = RolloutMode::Whole(Default::default());
    /// let out = model.roll_out(&maze, &task, &whole, &[0.0, 0.1], 7, &dev);
    /// assert_eq!(out, model.generate(&[(&maze, &task), (&maze, &task)], &[0.0, 0.1], 7, &dev));
    /// ```
    pub fn roll_out(
        &self,
        maze: &Maze,
        task: &GenTask,
        mode: &RolloutMode,
        noise: &[f64],
        seed: u64,
        device: &Device,
    ) -> Vec<Vec<[f64; 2]>> {
        match mode {
            RolloutMode::Whole(options) => {
                let items: Vec<(&Maze, &GenTask)> = noise.iter().map(|_| (maze, task)).collect();
                self.generate_with(&items, noise, seed, options, device)
            }
            RolloutMode::Chained(options) => {
                self.generate_chained_with(maze, task, noise, seed, options, device)
            }
            RolloutMode::Legwise(options) => {
                self.generate_legwise(maze, task, options, seed, device)
            }
        }
    }
}

/// Settings of [`GeneratorModel::generate_with`]: the whole-trajectory rollouts.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RolloutOptions {
    /// Shield the steps ([`GeneratorModel::generate_shielded`]).
    pub shield: bool,
    /// How far past the task's steps the rollout may go on while a leg is not yet entered,
    /// as a fraction of the steps (0: not at all).
    pub overrun: f64,
    /// In a chained rollout ([`GeneratorModel::generate_chained_with`]), the rows that missed
    /// a piece (a leg not entered, a collision, an avoid window or corridor broken) go on
    /// from copies of rows that met it, so that the batch's samples are spent on the paths
    /// that can still make the task: verified best-of-N between pieces. Off: every row goes
    /// on from its own piece.
    #[serde(default)]
    pub select_pieces: bool,
    /// When to stop ([`Stop`]: a planner's time or token budget): a rollout that reaches it
    /// generates no further token and the call returns no trajectories. Not serialised.
    #[serde(skip)]
    pub stop: Stop,
}

/// Settings of [`GeneratorModel::generate_legwise`].
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LegwiseOptions {
    /// Candidates sampled per leg, in one batch.
    pub candidates: usize,
    /// Standard deviation of the sampled candidates' offsets, cells per step.
    pub noise: f64,
    /// Extra rounds of sampling for a leg none of whose candidates passes.
    pub retries: usize,
    /// Shield the steps as [`GeneratorModel::generate_shielded`] does: a step whose segment
    /// would cross a wall slides along it or holds (on by default).
    #[serde(default = "shield_by_default")]
    pub shield: bool,
    /// When to stop, as [`RolloutOptions::stop`]. Not serialised.
    #[serde(skip)]
    pub stop: Stop,
}

fn shield_by_default() -> bool {
    true
}

/// The default standard deviation of whole-trajectory candidates' offsets, cells per step:
/// with too little noise the candidates are copies of the mean, with too much a whole
/// autoregressive rollout drifts.
pub const DEFAULT_SAMPLING_NOISE: f64 = 0.05;

/// The default standard deviation of leg-wise candidates' offsets, cells per step: more than
/// a whole trajectory's, since a leg is short and each is verified before the next.
pub const DEFAULT_LEG_NOISE: f64 = 0.08;

impl Default for LegwiseOptions {
    fn default() -> Self {
        LegwiseOptions {
            candidates: 4,
            noise: DEFAULT_LEG_NOISE,
            retries: 2,
            shield: true,
            stop: Stop::default(),
        }
    }
}

/// How one candidate of a leg fared.
#[derive(Clone, Copy, Debug)]
struct LegScore {
    ok: bool,
    /// `|arrival - scheduled|` at the leg's target (the in-window step inside it nearest the
    /// scheduled one), steps; the leg's length when not reached.
    lateness: f64,
    /// Smallest distance to an obstacle over the leg's new points, metres.
    clearance: f64,
}

impl LegScore {
    /// Orders better candidates greater.
    fn cmp_key(&self, other: &LegScore) -> std::cmp::Ordering {
        self.ok
            .cmp(&other.ok)
            .then(other.lateness.total_cmp(&self.lateness))
            .then(self.clearance.total_cmp(&other.clearance))
    }
}

/// Scores a candidate whose points `from..` are new: collision-free, the leg's target met (for
/// a reach: entered within its window up to the candidate's end), avoid windows kept and
/// corridors held up to its end.
fn leg_score(
    maze: &Maze,
    task: &GenTask,
    leg: Option<&GenSubTask>,
    from: usize,
    points: &[[f64; 2]],
) -> LegScore {
    let last = points.len().saturating_sub(1);
    let inside = |s: &GenSubTask, t: usize| inside_at(maze, s, points, t);
    let mut ok = maze.first_collision(points).is_none() && constraints_kept(maze, task, points);
    let lateness = match leg {
        Some(s) => {
            // The in-window step nearest the scheduled one, as `arrival_errors` measures it.
            let arrival = (from.max(s.window.0)..=s.window.1.min(last))
                .filter(|&t| inside(s, t))
                .min_by_key(|&t| t.abs_diff(s.time));
            let met = match s.kind {
                GenSubTaskKind::Stay => s.met_by(maze, points),
                _ => arrival.is_some(),
            };
            ok &= met;
            arrival.map_or(points.len(), |t| t.abs_diff(s.time)) as f64
        }
        None => {
            ok &= task.met_by(maze, points);
            0.0
        }
    };
    let clearance = points[from.min(last)..]
        .iter()
        .map(|p| maze.obstacle_distance(*p))
        .fold(f64::INFINITY, f64::min);
    LegScore {
        ok,
        lateness,
        clearance,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use stl_maze::Cell;

    fn reach(maze: &Maze, cell: Cell, time: usize) -> GenSubTask {
        GenSubTask::reach_cell(maze, cell, time)
    }

    /// A corridor of cell size 10 between walls: cell (1, c) spans x in [10c, 10c + 10).
    fn corridor() -> Maze {
        Maze::from_text("#######\n#.....#\n#######", 10.0).unwrap()
    }

    /// A task from the corridor's first cell: a reach of column `c` at step `t` per pair.
    fn corridor_task(maze: &Maze, reaches: &[(usize, usize)], steps: usize) -> GenTask {
        GenTask {
            start: [15.0, 15.0],
            subtasks: reaches
                .iter()
                .map(|&(c, t)| reach(maze, Cell::new(1, c), t))
                .collect(),
            steps,
        }
    }

    /// Steps `0..=last` along the corridor at 5 m per step from its first cell's centre.
    fn rightwards(last: usize) -> Vec<[f64; 2]> {
        (0..=last).map(|t| [15.0 + 5.0 * t as f64, 15.0]).collect()
    }

    #[test]
    fn leg_progress_enters_the_legs_in_order_and_settles_after_the_last() {
        let maze = corridor();
        // B (col 2) is scheduled before A (col 4): the order is by time.
        let task = corridor_task(&maze, &[(4, 8), (2, 4)], 8);
        // Col 2 at step 1, col 4 at step 5 (x = 40).
        let path = rightwards(12);
        let mut p = LegProgress::new(&maze, &task);
        p.update(&path[..=4]);
        assert_eq!((p.next, p.entered_last), (1, None));
        assert!(!p.settled(4, 4));
        p.update(&path);
        assert_eq!((p.next, p.entered_last), (2, Some(5)));
        // Entered within the task's 8 steps: settled at once.
        assert!(p.settled(8, 4));
        // Entered late (a task of 4 steps): settled 4 tokens of 4 steps after the entry.
        let short = GenTask {
            steps: 4,
            ..task.clone()
        };
        let mut q = LegProgress::new(&maze, &short);
        q.update(&path);
        assert!(!q.settled(20, 4));
        assert!(q.settled(21, 4));
        // The other order is never completed: col 4 (A first) lies past col 2.
        let reversed = corridor_task(&maze, &[(4, 4), (2, 8)], 8);
        let mut r = LegProgress::new(&maze, &reversed);
        r.update(&path);
        assert_eq!((r.next, r.entered_last), (1, None));
    }

    #[test]
    fn rows_that_missed_a_piece_go_on_from_those_that_met_it_least_late_first() {
        // Rows told apart by their first x and their length (lateness).
        let row = |x: f64, len: usize| vec![[x, 0.0]; len];
        let fed = vec![
            row(0.0, 5),
            row(1.0, 3),
            row(2.0, 4),
            row(3.0, 6),
            row(4.0, 2),
        ];
        let mut out = fed.clone();
        let copies = continue_from_met(&mut out, &[true, false, true, false, false]);
        // Donors by length: row 2 (4 points), then row 0 (5); the failed rows 1, 3 and 4 take
        // them in turn.
        assert_eq!(copies, [(1, 2), (3, 0), (4, 2)]);
        assert_eq!(
            out,
            vec![
                fed[0].clone(),
                fed[2].clone(),
                fed[2].clone(),
                fed[0].clone(),
                fed[2].clone()
            ]
        );
        // Every row met, or none: nothing changes.
        for met in [[true; 5], [false; 5]] {
            let mut same = fed.clone();
            assert!(continue_from_met(&mut same, &met).is_empty());
            assert_eq!(same, fed);
        }
    }

    #[test]
    fn a_piece_is_met_when_its_legs_are_entered_without_collision_or_broken_avoid() {
        let maze = corridor();
        let task = corridor_task(&maze, &[(3, 4), (5, 12)], 12);
        // Col 3 (x in [30, 40)) at steps 3 and 4.
        let right = rightwards(8);
        // A piece of 8 steps (k = 4) holds the first leg only (its end: step 8).
        assert!(piece_met(&maze, &task, 4, (0, 8), 0, &right));
        // Standing still misses it.
        assert!(!piece_met(&maze, &task, 4, (0, 8), 0, &[[15.0, 15.0]; 9]));
        // Entering it, then stepping into the wall beside the corridor: a collision.
        let mut through = right.clone();
        through[6] = [35.0, 5.0];
        assert!(!piece_met(&maze, &task, 4, (0, 8), 0, &through));
        // An avoid window over col 3 at steps 3-4 is broken by the same path.
        let avoid = GenSubTask {
            kind: GenSubTaskKind::Avoid,
            window: (3, 4),
            ..reach(&maze, Cell::new(1, 3), 3)
        };
        let avoiding = GenTask {
            subtasks: [task.subtasks.clone(), vec![avoid]].concat(),
            ..task.clone()
        };
        assert!(!piece_met(&maze, &avoiding, 4, (0, 8), 0, &right));
    }

    #[test]
    fn legs_entered_ahead_of_their_piece_count_as_entered() {
        // Legs at cols 2, 4 and 5, scheduled at steps 4, 12 and 20 (each leg ends at its step:
        // windows of one step, tokens of 4).
        let maze = corridor();
        let task = corridor_task(&maze, &[(2, 4), (4, 12), (5, 20)], 20);
        // Col 2 at step 1, col 4 at step 5, col 5 at step 7, far ahead.
        let path = rightwards(8);
        // At the piece from step 4 the first leg is behind; the row has entered both others.
        assert_eq!(legs_over_by(&task, 4, 4), 1);
        assert_eq!(legs_over_by(&task, 4, 0), 0);
        let fresh = || LegProgress::new(&maze, &task);
        assert_eq!(entered_before(&mut fresh(), 1, &path), 2);
        assert_eq!(entered_before(&mut fresh(), 1, &path[..=3]), 0);
        assert_eq!(entered_before(&mut fresh(), 0, &path[..=5]), 2);
        // Taken on over a longer path, a row's progress counts what a fresh scan does.
        let mut going = fresh();
        for (end, before, want) in [(1, 0, 1), (3, 1, 0), (5, 0, 2), (5, 1, 1), (7, 1, 2)] {
            assert_eq!(
                entered_before(&mut going, before, &path[..=end]),
                want,
                "{end}"
            );
            assert_eq!(entered_before(&mut fresh(), before, &path[..=end]), want);
        }
        // The piece of steps 0-12 holds the first two legs: both entered before it, it is
        // settled from its first step; one of them, not yet.
        let mut p = LegProgress::piece(&maze, &task, 4, (0, 12), false);
        p.skip(2);
        assert_eq!((p.next, p.entered_last), (2, Some(0)));
        assert!(p.settled(0, 4));
        let mut q = LegProgress::piece(&maze, &task, 4, (0, 12), false);
        q.skip(1);
        assert_eq!((q.next, q.entered_last), (1, None));
        // More than the piece holds: every leg.
        q.skip(7);
        assert_eq!((q.next, q.entered_last), (2, Some(0)));
        // A piece met only through its early entries: standing still at its start.
        assert!(piece_met(&maze, &task, 4, (0, 12), 2, &[path[0]; 13]));
        assert!(!piece_met(&maze, &task, 4, (0, 12), 1, &[path[0]; 13]));
    }

    #[test]
    fn a_piece_runs_on_by_at_most_its_own_steps_and_what_is_left_of_the_budget() {
        // A piece of 36 steps, 28 its own after 8 of history, tokens of 4.
        assert_eq!(piece_cap(36, 28, 100, 4), 64);
        assert_eq!(piece_cap(36, 28, 10, 4), 48);
        assert_eq!(piece_cap(36, 28, 0, 4), 36);
        // Rounded up to a whole token.
        assert_eq!(piece_cap(30, 30, 3, 4), 36);
    }

    #[test]
    fn overrun_steps_are_a_rounded_up_fraction_and_none_for_bad_values() {
        assert_eq!(overrun_steps(10, 0.5), 5);
        assert_eq!(overrun_steps(11, 0.5), 6);
        assert_eq!(overrun_steps(10, 0.0), 0);
        assert_eq!(overrun_steps(10, -1.0), 0);
        assert_eq!(overrun_steps(10, f64::NAN), 0);
    }
}
