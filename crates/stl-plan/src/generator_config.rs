//! The learned generator's settings as one serialisable value: how many candidates a request
//! draws, how the model rolls them out, and what becomes of each rollout.

use serde::{Deserialize, Serialize};

use crate::chaining::Chaining;
use crate::tuning::{
    DEFAULT_LEG_NOISE, DEFAULT_OVERRUN, DEFAULT_SAMPLING_NOISE, DEFAULT_SMOOTHING,
    DEFAULT_TOKENS_PER_STEP, DEFAULT_WALL_CLEARANCE,
};

/// Everything the learned generator (`LearnedGenerator`, feature `learned`) is set with besides
/// its model; a named pipeline's is in [`crate::Pipeline::settings`]. Fields left out of its
/// JSON take the defaults below.
///
/// ```
/// use stl_plan::{LearnedGeneratorConfig, RolloutConfig, Timing};
/// let config: LearnedGeneratorConfig =
///     serde_json::from_str(r#"{"candidates": 8, "rollout": {"legwise": {"retries": 1}}}"#).unwrap();
/// assert_eq!(config.candidates, 8);
/// let RolloutConfig::Legwise(legwise) = &config.rollout else { panic!() };
/// assert_eq!((legwise.retries, legwise.noise), (1, stl_plan::DEFAULT_LEG_NOISE));
/// assert_eq!(config.post.timing, Timing::Schedule { cut_loops: true });
/// assert!(serde_json::from_str::<LearnedGeneratorConfig>(r#"{"candidate": 8}"#).is_err());
/// ```
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LearnedGeneratorConfig {
    /// Trajectories the first draw of a request samples (the first of them the mean rollout).
    pub candidates: usize,
    /// How many times the previous draw's candidates each resampling round draws (1: the same
    /// number every round), up to [`crate::MAX_CANDIDATES`].
    pub resample_growth: usize,
    /// Seed of the sampling.
    pub seed: u64,
    /// Shield the rollout's steps: one that would cross a wall slides along it or holds, and
    /// the model continues from there.
    pub shield: bool,
    /// How the model rolls out a request.
    pub rollout: RolloutConfig,
    /// What becomes of each rollout.
    pub post: PostConfig,
    /// Model tokens one draw may feed through the model per step of the request's horizon
    /// and per candidate it samples, all its rollouts together (each pass's context once,
    /// then one token per row and generated step); a draw that needs more stops and returns
    /// nothing, and the planner's fallback plans. A plan's work then grows with its length
    /// and its candidates and no faster, the same on every machine (which a time budget
    /// cannot promise); `None`: no limit.
    pub tokens_per_step: Option<f64>,
}

impl Default for LearnedGeneratorConfig {
    fn default() -> Self {
        LearnedGeneratorConfig {
            candidates: 4,
            resample_growth: 1,
            seed: 0,
            shield: true,
            rollout: RolloutConfig::default(),
            post: PostConfig::default(),
            tokens_per_step: Some(DEFAULT_TOKENS_PER_STEP),
        }
    }
}

impl LearnedGeneratorConfig {
    /// The standard deviation its candidates are sampled with, cells per step.
    pub fn noise(&self) -> f64 {
        match &self.rollout {
            RolloutConfig::Whole(w) => w.noise,
            RolloutConfig::Legwise(l) => l.noise,
        }
    }

    /// The first setting that means nothing: a count of 0 candidates or growth, a negative or
    /// non-finite noise, overrun or wall clearance.
    ///
    /// ```
    /// use stl_plan::LearnedGeneratorConfig;
    /// let mut config = LearnedGeneratorConfig::default();
    /// assert!(config.validate().is_ok());
    /// config.post.wall_clearance = -1.0;
    /// assert_eq!(config.validate().unwrap_err().setting, "post.wall_clearance");
    /// ```
    pub fn validate(&self) -> Result<(), SettingError> {
        at_least_one("candidates", self.candidates)?;
        at_least_one("resample_growth", self.resample_growth)?;
        if let Some(tokens) = self.tokens_per_step {
            positive("tokens_per_step", tokens)?;
        }
        match &self.rollout {
            RolloutConfig::Whole(w) => {
                non_negative("rollout.whole.noise", w.noise)?;
                non_negative("rollout.whole.overrun", w.overrun)?;
                non_negative("rollout.whole.chained_overrun", w.chained_overrun)?;
            }
            RolloutConfig::Legwise(l) => non_negative("rollout.legwise.noise", l.noise)?,
        }
        non_negative("post.wall_clearance", self.post.wall_clearance)
    }

    /// Whether the post-processing cuts each trajectory at the request's horizon: where a
    /// whole rollout may run past it (an overrun), and always for leg-wise ones.
    pub fn cuts_at_horizon(&self) -> bool {
        match &self.rollout {
            RolloutConfig::Whole(w) => w.overrun > 0.0 || w.chained_overrun > 0.0,
            RolloutConfig::Legwise(_) => true,
        }
    }
}

/// How the model rolls out a request.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RolloutConfig {
    /// The whole trajectory, in one context or chained leg by leg (`stl_learn::RolloutMode`'s
    /// whole and chained modes).
    Whole(WholeRollout),
    /// One leg at a time, each leg's best verified candidate kept.
    Legwise(LegwiseRollout),
}

impl Default for RolloutConfig {
    fn default() -> Self {
        RolloutConfig::Whole(WholeRollout::default())
    }
}

/// Whole-trajectory rollouts: every sub-task in one context, or (with [`WholeRollout::chaining`])
/// one leg at a time from fresh contexts.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct WholeRollout {
    /// Standard deviation of the sampled candidates' offsets, cells per step.
    pub noise: f64,
    /// Ask for each visit as soon as the eager pace gets there and a stay until the schedule's
    /// time ([`crate::eager_visits`]), and drive the re-timed path at the nominal cruise: given
    /// far more steps than a leg needs, the model fills them with a detour.
    pub eager: bool,
    /// How far past the last scheduled step a rollout in one context may go on while a visit
    /// is not reached, as a fraction of its steps (the re-timing hurries it back); 0: cut there.
    pub overrun: f64,
    /// When a task is chained leg by leg instead of rolled out in one context.
    pub chaining: Chaining,
    /// Longest leg, in scheduled steps, the model is asked for: longer legs are split at
    /// waypoints on their shortest path (kept in one context only while they fit); 0: never.
    pub waypoints: usize,
    /// Longest leg, in scheduled steps, the model is asked for on a map it sees through a
    /// window (more than `stl_learn::generator::features::MAX_VIEW_CELLS` cells a side, where
    /// each chained piece's context is a window around that piece); `None`: `waypoints`.
    pub windowed_waypoints: Option<usize>,
    /// How far a chained rollout's pieces may go on past their scheduled ends, all together,
    /// as a fraction of the task's steps; 0: each piece ends at its scheduled end.
    pub chained_overrun: f64,
    /// In a chained rollout, the candidates that missed a piece go on from copies of those
    /// that met it.
    pub select_pieces: bool,
}

impl Default for WholeRollout {
    fn default() -> Self {
        WholeRollout {
            noise: DEFAULT_SAMPLING_NOISE,
            eager: true,
            overrun: DEFAULT_OVERRUN,
            chaining: Chaining::Never,
            waypoints: 0,
            windowed_waypoints: None,
            chained_overrun: 0.0,
            select_pieces: false,
        }
    }
}

/// Leg-wise rollouts with verified best-of-N.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LegwiseRollout {
    /// Standard deviation of the sampled candidates' offsets, cells per step.
    pub noise: f64,
    /// Extra sampling rounds for a leg none of whose candidates passes.
    pub retries: usize,
}

impl Default for LegwiseRollout {
    fn default() -> Self {
        LegwiseRollout {
            noise: DEFAULT_LEG_NOISE,
            retries: 2,
        }
    }
}

/// What becomes of each rollout: smoothed, moved off the walls, and timed.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PostConfig {
    /// Half-width, steps, of the centred moving average over the points (0: the raw output).
    pub smoothing: usize,
    /// How far, metres, the points are moved off the walls where the map allows (0: off).
    pub wall_clearance: f64,
    /// Whose timing the trajectory keeps.
    pub timing: Timing,
}

impl Default for PostConfig {
    fn default() -> Self {
        PostConfig {
            smoothing: DEFAULT_SMOOTHING,
            wall_clearance: DEFAULT_WALL_CLEARANCE,
            timing: Timing::Schedule { cut_loops: true },
        }
    }
}

/// Whose timing a generated trajectory keeps.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Timing {
    /// The model's own.
    Model,
    /// The schedule's: the path re-timed to the request's visits ([`crate::retime_legs`]),
    /// with `cut_loops` its loops that visit nothing cut out first ([`crate::cut_loops`]).
    Schedule {
        /// Cut the loops out before re-timing.
        cut_loops: bool,
    },
}

impl Timing {
    /// Whether the path is re-timed to the schedule.
    pub fn retimes(self) -> bool {
        matches!(self, Timing::Schedule { .. })
    }

    /// Whether its loops are cut out before re-timing.
    pub fn cuts_loops(self) -> bool {
        matches!(self, Timing::Schedule { cut_loops: true })
    }
}

/// A setting whose value means nothing.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{setting}: `{value}` {problem}")]
pub struct SettingError {
    /// The setting, as its JSON path (`rollout.whole.noise`).
    pub setting: &'static str,
    /// Its value.
    pub value: String,
    /// What is wrong with it.
    pub problem: &'static str,
}

/// `value` of `setting` when it is at least 1.
pub(crate) fn at_least_one(setting: &'static str, value: usize) -> Result<(), SettingError> {
    if value >= 1 {
        Ok(())
    } else {
        Err(SettingError {
            setting,
            value: value.to_string(),
            problem: "must be at least 1",
        })
    }
}

/// `value` of `setting` when it is finite and above 0.
pub(crate) fn positive(setting: &'static str, value: f64) -> Result<(), SettingError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(SettingError {
            setting,
            value: value.to_string(),
            problem: "is not a number > 0",
        })
    }
}

/// `value` of `setting` when it is finite and not negative.
pub(crate) fn non_negative(setting: &'static str, value: f64) -> Result<(), SettingError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(SettingError {
            setting,
            value: value.to_string(),
            problem: "is not a number >= 0",
        })
    }
}
