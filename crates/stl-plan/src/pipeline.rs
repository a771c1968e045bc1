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
    /// Measured (standard split, DI, U / M / L): the Transformer alone meets 85.0 / 74.4 /
    /// 66.2% with 0 rounds, 92.5 / 81.1 / 73.2% with 1, 94.5 / 86.6 / 77.2% with 2, 95.5 /
    /// 88.7 / 80.5% with 4 and 95.9 / 89.7 / 82.3% with 8 (at twice the planning time of 4 on
    /// L). In the default pipeline one round raises the Transformer's share of the plans from
    /// 82.1 / 73.2 / 64.4% to 92.3 / 83.3 / 73.6% and loses no task on the standard, tight,
    /// rooms and large splits; with the generation step in plain loops
    /// (`stl_learn::generator::decode`) it costs 0.70 / 0.72 / 0.87x the planning time that 0
    /// rounds cost with burn's step (release, one core, alternated runs; `docs/history/`).
    /// Two rounds raised the share further but lost three tasks of the tight split; since
    /// the Transformer's rollouts run on to late targets ([`crate::LearnedGenerator::overrun`])
    /// two rounds lose none against one on the standard, tight, rooms, large and dynamic
    /// splits and raise the share to 97.3 / 91.4 / 85.4% (from 96.4 / 89.7 / 83.1%) at
    /// 6.7-8.1 ms per task on L (6.1-7.2 with one round; issue 13, eighth round). Each round
    /// draws more candidates than the last where the fallback stands behind the Transformer
    /// ([`Pipeline::resample_growth`]).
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
    /// but costs more than the default pipeline's time budget allows on 9x9 maps. Measured
    /// with the model committed before 2026-12-14's sixth round of issue 13 (standard split,
    /// DI, U / M / L, 4 resampling rounds, shielded, no leg-wise second try):
    /// the Transformer alone meets 98.8 / 96.4 / 92.0% with 16 candidates (8 rounds: 98.9 /
    /// 96.6 / 92.8%), 99.4 / 97.5 / 93.7% with 32 and 99.8 / 98.1 / 95.1% with 64, at about
    /// 30, 45 and 100 ms per task on L.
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
    /// Transformer alone (32 every round). Measured (`docs/history/`, issue 13, eleventh
    /// round; DI, U / M / L): the Transformer's share of the default's plans on the rooms
    /// split rises from 82.5 / 76.4 / 68.8% (growth 1) to 86.8 / 81.1 / 76.0% (2), 89.1 /
    /// 84.4 / 79.7% (3) and 90.5 / 85.4 / 82.0% (4), on the standard split from 98.0 / 93.0
    /// / 90.2% to 99.1 / 95.4 / 93.3% (2) and 99.0 / 96.5 / 95.2% (4). The planning time
    /// per task over all 1100 tasks of the standard split's L (9x9 maps, one core) rises from
    /// 3.8 ms to 4.9 (2), 6.2 (3) and 7.0 ms (4) on a quiet machine, from 5.2 to 6.8, 8.9 and
    /// 9.7-10.0 ms beside two benchmarks: growth 4 would leave the default's 10 ms budget no
    /// margin under load, and its slowest task takes 143 ms (63 ms at growth 2). With legs of
    /// at most 30 steps and pieces selected ([`Pipeline::chaining`],
    /// [`Pipeline::select_pieces`]; twelfth round) growth 3 raises the share on the rooms split
    /// from 94.8 / 92.4 / 89.0% to 96.3 / 92.7 / 90.6% and on the tight split from 97.4 / 92.6
    /// / 90.4% to 98.1 / 94.4 / 91.0% for 5.1 against 4.5 ms per task on the standard split's
    /// L, but loses runs on the dynamic split that growth 2 keeps (events waiting, M with the
    /// unicycle: 97.9 against plain's 98.1%, growth 2 98.1%). The Transformer alone meets 97 /
    /// 92 / 83% of the large split's first 100 tasks with growth 2 and two rounds, 97 / 93 /
    /// 82% with growth 1 and four, in two thirds of the time (eleventh round).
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
    /// ([`Pipeline::select_pieces`]). Measured (`docs/history/`, issue 13, twelfth round; DI,
    /// U / M / L, pieces selected): the Transformer's share of the default's plans on the rooms
    /// split is 88.9 / 85.3 / 82.1% with legs of at most 80 steps, 92.0 / 89.9 / 85.0% with 50,
    /// 94.2 / 90.1 / 87.5% with 40, 94.8 / 92.3 / 89.1% with 30 and 96.2 / 92.6 / 89.7% with 20
    /// (which loses a run against plain); on the tight split 97.3 / 89.1 / 83.4% (80), 97.3 /
    /// 90.9 / 88.8% (40) and 97.4 / 92.6 / 90.5% (30); with legs entered ahead of their piece
    /// counted, on the large split's first 100 tasks 91 / 89 / 68.7% with 30 and 93 / 88 /
    /// 70.7% with 40. The Transformer alone meets 99.5 / 98.8 / 98.4% of the rooms split with
    /// 30 and 99.3 / 98.5 / 98.5% with 50.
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
    /// Transformer alone. Measured (`docs/history/`, issue 13, tenth round; DI, U / M / L):
    /// behind the fallback it raises the Transformer's share of the default's plans on the
    /// large split from 67.3 / 62.6 / 50.8% to 75.4 / 69.4 / 52.5% and on the rooms split
    /// from 81.1 / 72.3 / 61.8% to 82.6 / 76.6 / 69.1% (a context per row both); the
    /// Transformer alone meets 95 / 91 / 76% of the large split with it, 97 / 93 / 82%
    /// without (one context per piece both).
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
    /// pipeline with a Transformer. Measured (`docs/history/`, issue 13, twelfth round; DI,
    /// U / M / L): with legs of at most 30 steps, the Transformer's share of the default's
    /// plans on the large split's first 100 tasks is 91 / 89 / 68.7% with pieces selected and
    /// 89 / 80 / 65.7% without, on the rooms split 94.8 / 92.4 / 89.0% and 94.1 / 87.0 /
    /// 82.1%; with each piece's overrun capped at its own steps as committed, 94 / 88 / 73.7%
    /// and 95.2 / 91.9 / 90.8%.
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
    /// leg ended); `None` elsewhere. Measured (standard split, 1100 tasks per scale, U / M /
    /// L): with the previous model the Transformer alone met 99.6 / 98.2 / 95.6% (DI) and
    /// 99.6 / 97.5 / 95.5% (UNI) with it, 99.4 / 97.5 / 93.7% and 99.4 / 96.8 / 93.6%
    /// without, losing no task, at 83 against 54 ms per task on L; 4 or 8 per leg gave 94.6
    /// and 94.8% on L (DI). With the committed model: 99.7 / 98.6 / 96.0% (DI), 99.5 / 98.5 /
    /// 95.5% (UNI) (`docs/history/`, issue 13, sixth round).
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
