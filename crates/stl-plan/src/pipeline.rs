//! Named planner configurations: the [`Pipeline`]s the command line and the benchmark harness
//! offer, and the branch selectors by name ([`SelectorKind`]).

use crate::chaining::Chaining;
use crate::generator_config::{LearnedGeneratorConfig, RolloutConfig, WholeRollout};
use crate::tuning::{DEFAULT_WAYPOINTS, DEFAULT_WINDOWED_WAYPOINTS};
use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};
use stl_branch::{BranchSelector, HeuristicSelector, RandomSelector};

/// A named composition of the planner's parts. Every pipeline uses the selector it is given
/// (the heuristic by default); they differ in travel times and generators.
///
/// ```
/// use stl_plan::Pipeline;
/// let p: Pipeline = "transformer-bfs".parse().unwrap();
/// assert_eq!(p, Pipeline::TransformerBfs);
/// assert_eq!(p.to_string(), "transformer-bfs");
/// assert!(p.needs_learned() && !Pipeline::Plain.needs_learned());
/// assert!("fast".parse::<Pipeline>().is_err());
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Pipeline {
    /// BFS travel times over the nominal speed, the geometric generator, no learned parts.
    Plain,
    /// The paper's pipeline: learned travel times (BFS estimates when they leave no schedule),
    /// the Transformer (the geometric generator when no candidate passes the nominal check with
    /// [`crate::DEFAULT_PRIMARY_MARGIN`]; it is scheduled with BFS times first, as in
    /// [`Pipeline::Plain`], see [`crate::FallbackTimes`]).
    Learned,
    /// BFS travel times, the Transformer with the geometric fallback.
    LearnedBfs,
    /// Learned travel times and the Transformer, no fallback of either kind from the plain
    /// planner: whole trajectories first, then the same model leg by leg
    /// ([`PipelineSettings::legwise_fallback`]).
    Transformer,
    /// BFS travel times and the Transformer (whole trajectories, then leg by leg), no
    /// geometric fallback.
    TransformerBfs,
}

impl Pipeline {
    /// Every pipeline, in the order the command line lists them.
    pub const ALL: [Pipeline; 5] = [
        Pipeline::Plain,
        Pipeline::Learned,
        Pipeline::LearnedBfs,
        Pipeline::Transformer,
        Pipeline::TransformerBfs,
    ];

    /// Its name: `plain`, `learned`, `learned-bfs`, `transformer`, `transformer-bfs`.
    pub fn name(self) -> &'static str {
        match self {
            Pipeline::Plain => "plain",
            Pipeline::Learned => "learned",
            Pipeline::LearnedBfs => "learned-bfs",
            Pipeline::Transformer => "transformer",
            Pipeline::TransformerBfs => "transformer-bfs",
        }
    }

    /// Whether it needs the learned models (feature `learned`).
    pub fn needs_learned(self) -> bool {
        self != Pipeline::Plain
    }

    /// Whether its travel times come from the time predictor.
    pub fn learned_travel(self) -> bool {
        matches!(self, Pipeline::Learned | Pipeline::Transformer)
    }

    /// Whether its generator is the Transformer.
    pub fn learned_generator(self) -> bool {
        self != Pipeline::Plain
    }

    /// Whether a fallback of the plain planner's (the geometric generator) stands behind its
    /// learned parts.
    pub fn has_fallback(self) -> bool {
        matches!(self, Pipeline::Learned | Pipeline::LearnedBfs)
    }

    /// Its settings, one table for every pipeline: resampling rounds, the Transformer's
    /// settings and the leg-wise second try. Where the geometric fallback stands behind the
    /// Transformer a request draws 4, 8 and 16 candidates (two resampling rounds, each
    /// drawing twice the last) and chained pieces may run late by half the task's steps; the
    /// Transformer alone draws 32 every round, four rounds, keeps its pieces on time and
    /// is asked again leg by leg (16 candidates a leg) when every draw failed. Every
    /// Transformer chains long tasks leg by leg, splits legs of more than 30 steps at waypoints
    /// (60 on a map larger than the model's window) and goes on from the candidates that met
    /// each piece. How these were chosen is in `docs/history/`.
    ///
    /// ```
    /// use stl_plan::{Chaining, Pipeline, RolloutConfig};
    /// let default = Pipeline::Learned.settings();
    /// let g = default.generator.unwrap();
    /// assert_eq!((default.resample_rounds, g.candidates, g.resample_growth), (2, 4, 2));
    /// let RolloutConfig::Whole(w) = &g.rollout else { panic!() };
    /// assert_eq!((w.chaining, w.waypoints, w.chained_overrun), (Chaining::Long, 30, 0.5));
    /// assert_eq!(w.windowed_waypoints, Some(60));
    /// assert_eq!(default.legwise_fallback, None);
    /// let alone = Pipeline::TransformerBfs.settings();
    /// assert_eq!((alone.resample_rounds, alone.legwise_fallback), (4, Some(16)));
    /// assert_eq!(alone.generator.unwrap().candidates, 32);
    /// assert!(Pipeline::Plain.settings().generator.is_none());
    /// ```
    pub fn settings(self) -> PipelineSettings {
        let transformer = |candidates, resample_growth, chained_overrun| LearnedGeneratorConfig {
            candidates,
            resample_growth,
            rollout: RolloutConfig::Whole(WholeRollout {
                chaining: Chaining::Long,
                waypoints: DEFAULT_WAYPOINTS,
                windowed_waypoints: Some(DEFAULT_WINDOWED_WAYPOINTS),
                chained_overrun,
                select_pieces: true,
                ..WholeRollout::default()
            }),
            ..LearnedGeneratorConfig::default()
        };
        match self {
            Pipeline::Plain => PipelineSettings {
                resample_rounds: 0,
                generator: None,
                legwise_fallback: None,
            },
            Pipeline::Learned | Pipeline::LearnedBfs => PipelineSettings {
                resample_rounds: 2,
                generator: Some(transformer(4, 2, 0.5)),
                legwise_fallback: None,
            },
            Pipeline::Transformer | Pipeline::TransformerBfs => PipelineSettings {
                resample_rounds: 4,
                generator: Some(transformer(32, 1, 0.0)),
                legwise_fallback: Some(16),
            },
        }
    }
}

/// A pipeline's settings ([`Pipeline::settings`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PipelineSettings {
    /// Extra sampling rounds a branch gets when no candidate passes
    /// ([`crate::PlannerConfig::resample_rounds`]).
    pub resample_rounds: usize,
    /// The Transformer's settings; `None`: the pipeline has no Transformer.
    pub generator: Option<LearnedGeneratorConfig>,
    /// Candidates per leg of the leg-wise Transformer that stands behind the whole-trajectory
    /// one when every draw failed ([`crate::LearnedGenerator::as_legwise`]); `None`: none.
    pub legwise_fallback: Option<usize>,
}

impl Default for Pipeline {
    /// [`Pipeline::Learned`] where the `learned` feature is on, else [`Pipeline::Plain`].
    fn default() -> Self {
        if cfg!(feature = "learned") {
            Pipeline::Learned
        } else {
            Pipeline::Plain
        }
    }
}

impl fmt::Display for Pipeline {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A name that is no pipeline or selector.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("unknown {what} `{name}` (expected {expected})")]
pub struct UnknownName {
    /// What was asked for: `pipeline` or `selector`.
    pub what: &'static str,
    /// The name given.
    pub name: String,
    /// The names there are.
    pub expected: String,
}

fn expected(names: &[&str]) -> String {
    match names {
        [] => String::new(),
        [one] => one.to_string(),
        [init @ .., last] => format!("{} or {last}", init.join(", ")),
    }
}

/// The one of `all` whose name is `name`.
pub(crate) fn by_name<T: Copy, const N: usize>(
    all: [T; N],
    name_of: fn(T) -> &'static str,
    what: &'static str,
    name: &str,
) -> Result<T, UnknownName> {
    all.into_iter()
        .find(|t| name_of(*t) == name)
        .ok_or_else(|| UnknownName {
            what,
            name: name.to_string(),
            expected: expected(&all.map(name_of)),
        })
}

impl FromStr for Pipeline {
    type Err = UnknownName;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        by_name(Pipeline::ALL, Pipeline::name, "pipeline", s)
    }
}

/// A branch selector by name.
///
/// ```
/// use stl_plan::SelectorKind;
/// assert_eq!("random".parse::<SelectorKind>().unwrap(), SelectorKind::Random);
/// assert_eq!(SelectorKind::Heuristic.build(0).name(), "heuristic");
/// ```
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SelectorKind {
    /// The paper's heuristic.
    #[default]
    Heuristic,
    /// The seeded random baseline.
    Random,
}

impl SelectorKind {
    /// Both selectors.
    pub const ALL: [SelectorKind; 2] = [SelectorKind::Heuristic, SelectorKind::Random];

    /// The selector itself; `seed` seeds the random one.
    pub fn build(self, seed: u64) -> Box<dyn BranchSelector + Send + Sync> {
        match self {
            SelectorKind::Heuristic => Box::new(HeuristicSelector::default()),
            SelectorKind::Random => Box::new(RandomSelector { seed }),
        }
    }

    /// Its name: `heuristic` or `random`.
    pub fn name(self) -> &'static str {
        match self {
            SelectorKind::Heuristic => "heuristic",
            SelectorKind::Random => "random",
        }
    }
}

impl fmt::Display for SelectorKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for SelectorKind {
    type Err = UnknownName;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        by_name(SelectorKind::ALL, SelectorKind::name, "selector", s)
    }
}
