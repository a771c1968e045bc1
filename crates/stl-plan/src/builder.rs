//! Building planners: part by part, or from a named [`Pipeline`].

use std::sync::Arc;

use stl_branch::{BranchSelector, HeuristicSelector};

use crate::error::BuildError;
use crate::pipeline::{Pipeline, SelectorKind};
use crate::planner::{Planner, PlannerConfig};
use crate::seams::{BfsTravelTime, GeometricGenerator, TrajectoryGenerator, TravelTime};
#[cfg(feature = "learned")]
use crate::tuning::{DEFAULT_PRIMARY_MARGIN, DEFAULT_PRIMARY_TIME_MARGIN};

/// A planner under construction. [`PlannerBuilder::new`] starts from the plain parts (heuristic
/// selection, BFS travel times, the geometric generator, no fallbacks, default settings); each
/// method replaces one part. The parts are shared (`Arc`), so a builder is cheap to clone: the
/// benchmark harness clones one per task to give each its own seeded selector.
///
/// ```
/// use stl_plan::{BfsTravelTime, GeometricGenerator, PlannerBuilder};
/// let planner = PlannerBuilder::new()
///     .travel(BfsTravelTime::default())
///     .generator(GeometricGenerator { shortcut_margin_cells: 0.4, ..GeometricGenerator::default() })
///     .budget(2)
///     .build();
/// assert_eq!(planner.config().branch_budget, 2);
/// assert_eq!(planner.generator_name(), "geometric");
/// ```
#[derive(Clone)]
pub struct PlannerBuilder {
    pub(crate) selector: Arc<dyn BranchSelector + Send + Sync>,
    pub(crate) travel: Arc<dyn TravelTime>,
    pub(crate) travel_fallback: Option<Arc<dyn TravelTime>>,
    pub(crate) generator: Arc<dyn TrajectoryGenerator>,
    pub(crate) fallback: Option<Arc<dyn TrajectoryGenerator>>,
    pub(crate) config: PlannerConfig,
    pub(crate) pipeline: Option<Pipeline>,
}

impl Default for PlannerBuilder {
    fn default() -> Self {
        Self::new()
    }
}

impl PlannerBuilder {
    /// The plain parts: heuristic selection, BFS travel times over the nominal speed, the
    /// geometric generator, no fallbacks.
    pub fn new() -> Self {
        PlannerBuilder {
            selector: Arc::new(HeuristicSelector::default()),
            travel: Arc::new(BfsTravelTime::default()),
            travel_fallback: None,
            generator: Arc::new(GeometricGenerator::default()),
            fallback: None,
            config: PlannerConfig::default(),
            pipeline: None,
        }
    }

    /// The parts of `pipeline`, with the committed default models where it needs learned ones;
    /// an error when this build has no learned models or they do not load.
    pub fn pipeline(pipeline: Pipeline) -> Result<Self, BuildError> {
        if !pipeline.needs_learned() {
            let mut b = Self::new();
            b.pipeline = Some(pipeline);
            return Ok(b);
        }
        #[cfg(feature = "learned")]
        {
            let models = crate::learned::LearnedModels::embedded()?;
            Ok(Self::pipeline_with(pipeline, &models))
        }
        #[cfg(not(feature = "learned"))]
        Err(BuildError::LearnedUnavailable(pipeline))
    }

    /// The parts of `pipeline` around the given learned models, with the pipeline's settings
    /// ([`Pipeline::settings`]: the generator's, the resampling rounds, and the leg-wise
    /// Transformer behind it where the pipeline has one). To keep a generator's own settings,
    /// give it with [`PlannerBuilder::generator`] afterwards.
    #[cfg(feature = "learned")]
    pub fn pipeline_with(pipeline: Pipeline, models: &crate::learned::LearnedModels) -> Self {
        let mut b = Self::new();
        b.pipeline = Some(pipeline);
        let settings = pipeline.settings();
        b.config.resample_rounds = settings.resample_rounds;
        if pipeline.learned_travel() {
            b.travel = models.travel.clone();
        }
        if let Some(config) = settings.generator {
            b.generator = Arc::new(models.generator.with_config(config));
        }
        if let Some(per_leg) = settings.legwise_fallback {
            // The same model again, leg by leg: a fallback with no margin asked of the
            // primary (`primary_margin` stays 0), since no geometric plan stands behind it.
            b.fallback = Some(Arc::new(models.generator.as_legwise(per_leg)));
        }
        if pipeline.has_fallback() {
            b.fallback = Some(Arc::new(GeometricGenerator::default()));
            b.config.primary_margin = DEFAULT_PRIMARY_MARGIN;
            b.config.primary_time_margin = DEFAULT_PRIMARY_TIME_MARGIN;
        }
        if pipeline == Pipeline::Learned {
            b.travel_fallback = Some(Arc::new(BfsTravelTime::default()));
        }
        b
    }

    /// The branch selector.
    pub fn selector(mut self, selector: impl BranchSelector + Send + Sync + 'static) -> Self {
        self.selector = Arc::new(selector);
        self
    }

    /// The selector called `kind`; `seed` seeds the random one.
    pub fn selector_kind(mut self, kind: SelectorKind, seed: u64) -> Self {
        self.selector = Arc::from(kind.build(seed));
        self
    }

    /// The travel-time estimates used for scheduling.
    pub fn travel(mut self, travel: impl TravelTime + 'static) -> Self {
        self.travel = Arc::new(travel);
        self
    }

    /// Estimates to schedule with when the main ones leave no schedule inside the windows.
    pub fn travel_fallback(mut self, travel: impl TravelTime + 'static) -> Self {
        self.travel_fallback = Some(Arc::new(travel));
        self
    }

    /// No travel-time fallback.
    pub fn no_travel_fallback(mut self) -> Self {
        self.travel_fallback = None;
        self
    }

    /// The trajectory generator.
    pub fn generator(mut self, generator: impl TrajectoryGenerator + 'static) -> Self {
        self.generator = Arc::new(generator);
        self
    }

    /// The generator tried when every candidate of the main one fails the nominal check; the
    /// main generator's trajectories must then keep [`PlannerConfig::primary_margin`].
    pub fn fallback(mut self, generator: impl TrajectoryGenerator + 'static) -> Self {
        self.fallback = Some(Arc::new(generator));
        self
    }

    /// No fallback generator.
    pub fn no_fallback(mut self) -> Self {
        self.fallback = None;
        self
    }

    /// The planner settings it holds so far (a pipeline's, or the defaults).
    pub fn planner_config(&self) -> &PlannerConfig {
        &self.config
    }

    /// All settings at once.
    pub fn config(mut self, config: PlannerConfig) -> Self {
        self.config = config;
        self
    }

    /// Branches tried before giving up (at least 1).
    pub fn budget(mut self, budget: usize) -> Self {
        self.config.branch_budget = budget.max(1);
        self
    }

    /// [`PlannerConfig::schedulable_first`]: try the branches that can be scheduled first.
    pub fn schedulable_first(mut self, on: bool) -> Self {
        self.config.schedulable_first = on;
        self
    }

    /// [`PlannerConfig::time_budget`]: how long the primary generator may take per plan.
    pub fn time_budget(mut self, budget: Option<std::time::Duration>) -> Self {
        self.config.time_budget = budget;
        self
    }

    /// [`PlannerConfig::max_horizon`], steps.
    pub fn max_horizon(mut self, steps: usize) -> Self {
        self.config.max_horizon = steps;
        self
    }

    /// [`PlannerConfig::speed_bound`], metres per step.
    pub fn speed_bound(mut self, metres_per_step: f64) -> Self {
        self.config.speed_bound = metres_per_step;
        self
    }

    /// [`PlannerConfig::fallback_times`]: which travel estimates schedule the fallback
    /// generator.
    pub fn fallback_times(mut self, times: crate::FallbackTimes) -> Self {
        self.config.fallback_times = times;
        self
    }

    /// [`PlannerConfig::resample_rounds`]: extra sampling rounds for a sampling generator.
    pub fn resample_rounds(mut self, rounds: usize) -> Self {
        self.config.resample_rounds = rounds;
        self
    }

    /// [`PlannerConfig::primary_margin`], metres (negative values count as 0).
    pub fn primary_margin(mut self, margin: f64) -> Self {
        self.config.primary_margin = margin.max(0.0);
        self
    }

    /// [`PlannerConfig::primary_time_margin`], steps (0: off).
    pub fn primary_time_margin(mut self, steps: usize) -> Self {
        self.config.primary_time_margin = steps;
        self
    }

    /// The planner.
    pub fn build(self) -> Planner {
        Planner::from_builder(self)
    }
}
