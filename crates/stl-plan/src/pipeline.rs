//! Named planner configurations: the [`Pipeline`]s the command line and the benchmark harness
//! offer, and the branch selectors by name ([`SelectorKind`]).

use crate::chaining::Chaining;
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
    /// ([`Pipeline::legwise_fallback`]).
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

    /// Its [`crate::PlannerConfig::resample_rounds`]: 4 for the Transformer alone, whose draws
    /// are the only chance of a branch; 2 where the geometric fallback stands behind it and
    /// the default pipeline's time budget (10 ms per task on 9x9) allows two more batches.
    /// Each round draws more candidates than the last where the fallback stands behind the
    /// Transformer ([`Pipeline::resample_growth`]). How these values were chosen is in
    /// `docs/history/` (the resampling rounds).
    ///
    /// ```
    /// use stl_plan::Pipeline;
    /// assert_eq!(Pipeline::TransformerBfs.resample_rounds(), 4);
    /// assert_eq!(Pipeline::Learned.resample_rounds(), 2);
    /// assert_eq!(Pipeline::Plain.resample_rounds(), 0);
    /// ```
    pub fn resample_rounds(self) -> usize {
        match self {
            Pipeline::Transformer | Pipeline::TransformerBfs => 4,
            Pipeline::Learned | Pipeline::LearnedBfs => 2,
            Pipeline::Plain => 0,
        }
    }

    /// The Transformer's candidates per request in this pipeline
    /// ([`crate::LearnedGenerator::candidates`]; the plain pipeline has no Transformer): 32
    /// for the Transformer alone, 4 where the geometric fallback stands behind it. A larger
    /// first batch helps more than more rounds (a round is drawn only when no leg ran late),
    /// but costs more than the default pipeline's time budget allows on 9x9 maps.
    ///
    /// ```
    /// use stl_plan::Pipeline;
    /// assert_eq!(Pipeline::TransformerBfs.candidates(), 32);
    /// assert_eq!(Pipeline::Learned.candidates(), 4);
    /// ```
    pub fn candidates(self) -> usize {
        match self {
            Pipeline::Transformer | Pipeline::TransformerBfs => 32,
            Pipeline::Plain | Pipeline::Learned | Pipeline::LearnedBfs => 4,
        }
    }

    /// How many times the previous draw's candidates each of this pipeline's resampling
    /// rounds draws ([`crate::LearnedGenerator::resample_growth`]): 2 where the geometric
    /// fallback stands behind the Transformer (draws of 4, 8 and 16 candidates: a task whose
    /// first batch passes, most of them on 9x9 maps, pays for that batch alone), 1 for the
    /// Transformer alone (32 every round). A larger growth raises the Transformer's share of
    /// the default's plans further, but takes the slowest tasks past the default's time per
    /// task on 9x9 maps and loses runs on the dynamic split.
    ///
    /// ```
    /// use stl_plan::Pipeline;
    /// assert_eq!(Pipeline::Learned.resample_growth(), 2);
    /// assert_eq!(Pipeline::TransformerBfs.resample_growth(), 1);
    /// ```
    pub fn resample_growth(self) -> usize {
        match self {
            Pipeline::Learned | Pipeline::LearnedBfs => 2,
            Pipeline::Plain | Pipeline::Transformer | Pipeline::TransformerBfs => 1,
        }
    }

    /// When this pipeline's Transformer generates a whole trajectory one leg at a time
    /// ([`crate::LearnedGenerator::chaining`]), and the longest leg, in scheduled steps, it is
    /// asked for before the leg is split at waypoints ([`crate::LearnedGenerator::waypoints`];
    /// 0: never split). Every Transformer pipeline chains long tasks and splits legs of more
    /// than 30 steps, so that a long task becomes short pieces, each verified before the next
    /// ([`Pipeline::select_pieces`]). Shorter legs raise the Transformer's share of the
    /// default's plans on the rooms and tight splits; at 20 steps a run is lost against plain.
    ///
    /// ```
    /// use stl_plan::{Chaining, Pipeline};
    /// assert_eq!(Pipeline::TransformerBfs.chaining(), (Chaining::Long, 30));
    /// assert_eq!(Pipeline::Learned.chaining(), (Chaining::Long, 30));
    /// assert_eq!(Pipeline::Plain.chaining(), (Chaining::Never, 0));
    /// ```
    pub fn chaining(self) -> (Chaining, usize) {
        match self {
            Pipeline::Plain => (Chaining::Never, 0),
            Pipeline::Learned
            | Pipeline::LearnedBfs
            | Pipeline::Transformer
            | Pipeline::TransformerBfs => (Chaining::Long, 30),
        }
    }

    /// How far the pieces of this pipeline's chained rollouts may run on past their scheduled
    /// ends, all together, as a fraction of the task's steps
    /// ([`crate::LearnedGenerator::chained_overrun`]): half the steps (as a whole rollout's
    /// overrun) where the geometric fallback stands behind the Transformer, none for the
    /// Transformer alone: behind the fallback a late piece may still make its target, while
    /// the Transformer alone meets more tasks when its pieces keep their schedule.
    ///
    /// ```
    /// use stl_plan::Pipeline;
    /// assert_eq!(Pipeline::Learned.chained_overrun(), 0.5);
    /// assert_eq!(Pipeline::TransformerBfs.chained_overrun(), 0.0);
    /// ```
    pub fn chained_overrun(self) -> f64 {
        match self {
            Pipeline::Learned | Pipeline::LearnedBfs => 0.5,
            Pipeline::Plain | Pipeline::Transformer | Pipeline::TransformerBfs => 0.0,
        }
    }

    /// Whether this pipeline's chained rollouts continue the candidates that missed a piece
    /// from copies of those that met it ([`crate::LearnedGenerator::select_pieces`]): every
    /// pipeline with a Transformer: the batch's samples are spent on the paths that can
    /// still make the task.
    ///
    /// ```
    /// use stl_plan::Pipeline;
    /// assert!(Pipeline::Learned.select_pieces() && Pipeline::TransformerBfs.select_pieces());
    /// assert!(!Pipeline::Plain.select_pieces());
    /// ```
    pub fn select_pieces(self) -> bool {
        self.learned_generator()
    }

    /// Candidates per leg of the leg-wise Transformer that stands behind the whole-trajectory
    /// one when every whole-trajectory candidate and resampling round fails
    /// ([`crate::LearnedGenerator::as_legwise`]): 16 for the Transformer alone, which has no
    /// geometric fallback (the same model, asked one leg at a time from where the last good
    /// leg ended); `None` elsewhere. It meets tasks the whole-trajectory draws miss and loses
    /// none.
    ///
    /// ```
    /// use stl_plan::Pipeline;
    /// assert_eq!(Pipeline::TransformerBfs.legwise_fallback(), Some(16));
    /// assert_eq!(Pipeline::Learned.legwise_fallback(), None);
    /// ```
    pub fn legwise_fallback(self) -> Option<usize> {
        match self {
            Pipeline::Transformer | Pipeline::TransformerBfs => Some(16),
            Pipeline::Plain | Pipeline::Learned | Pipeline::LearnedBfs => None,
        }
    }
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
