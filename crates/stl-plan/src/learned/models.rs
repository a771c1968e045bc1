//! The models: the committed defaults embedded in the binary, loading, and the time
//! predictor behind the travel-time seam.

use std::path::Path;
use std::sync::{Arc, Mutex, OnceLock};

use stl_learn::{
    Device, LearnError, TimeModel, load_generator, load_generator_bytes, load_time_model,
    load_time_model_bytes,
};
use stl_maze::Maze;

use crate::error::BuildError;
use crate::seams::{BfsTravelTime, TravelTime};
use crate::tuning::DEFAULT_TIME_MODEL_LARGEST_SIDE;

use super::LearnedGenerator;

const TIME_CARD: &str = include_str!("../../models/time/time-predictor.json");
const TIME_WEIGHTS: &[u8] = include_bytes!("../../models/time/time-predictor.bpk");
const GEN_CARD: &str = include_str!("../../models/generator/generator.json");
const GEN_WEIGHTS: &[u8] = include_bytes!("../../models/generator/generator.bpk");

/// Travel times from a trained [`TimeModel`]: one batched forward pass per scheduling call,
/// on maps up to [`LearnedTravelTime::largest_side`] cells a side; on larger ones the BFS
/// estimates ([`BfsTravelTime`]) answer, since a model asked far outside the map sizes it was
/// checked on is not worth its cost.
pub struct LearnedTravelTime {
    model: Mutex<TimeModel>,
    device: Device,
    largest_side: usize,
    beyond: BfsTravelTime,
}

impl LearnedTravelTime {
    /// Loads a record (`STEM.bpk` and `STEM.json`) onto the device called `device`.
    pub fn load(stem: &Path, device: &str) -> Result<Self, LearnError> {
        let device = stl_learn::device(device)?;
        let (model, _) = load_time_model(stem, None, &device)?;
        Ok(Self::new(model, device))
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
        Ok(Self::new(model, device))
    }
}

impl LearnedTravelTime {
    fn new(model: TimeModel, device: Device) -> Self {
        LearnedTravelTime {
            model: Mutex::new(model),
            device,
            largest_side: DEFAULT_TIME_MODEL_LARGEST_SIDE,
            beyond: BfsTravelTime::default(),
        }
    }

    /// The same model answering on maps up to `cells` a side (the default is
    /// [`DEFAULT_TIME_MODEL_LARGEST_SIDE`]; `usize::MAX`: every map).
    ///
    /// ```no_run
    /// use stl_plan::LearnedTravelTime;
    /// let everywhere = LearnedTravelTime::embedded()?.with_largest_side(usize::MAX);
    /// assert_eq!(everywhere.largest_side(), usize::MAX);
    /// # Ok::<(), stl_learn::LearnError>(())
    /// ```
    pub fn with_largest_side(mut self, cells: usize) -> Self {
        self.largest_side = cells;
        self
    }

    /// The longest map side, cells, the model answers for; larger maps get BFS estimates.
    pub fn largest_side(&self) -> usize {
        self.largest_side
    }

    /// Whether `maze` is beyond the model's sizes.
    fn beyond(&self, maze: &Maze) -> bool {
        maze.rows().max(maze.cols()) > self.largest_side
    }

    /// Every quantile output for the reachable pairs (`None` for the others): one batched
    /// forward pass. Unreachable pairs stay unreachable: the model is asked only about the
    /// others.
    fn rows(&self, maze: &Maze, pairs: &[([f64; 2], [f64; 2])]) -> Vec<Option<Vec<f32>>> {
        let reachable: Vec<bool> = crate::seams::bfs_path_lengths(maze, pairs)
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
        if self.beyond(maze) {
            return self.beyond.estimate(maze, pairs);
        }
        let k = self.typical_output();
        self.rows(maze, pairs)
            .into_iter()
            .map(|row| row.and_then(|r| r.get(k).copied()).map(f64::from))
            .collect()
    }

    /// The lowest quantile as the fast time and the one nearest the median as the typical
    /// time; a single-output model gives one duration. The speed bound is used only beyond the
    /// model's sizes (by the BFS estimates): the fast quantile is what the vehicles were
    /// observed to do.
    fn estimate_range(
        &self,
        maze: &Maze,
        pairs: &[([f64; 2], [f64; 2])],
        speed_bound: f64,
    ) -> Vec<Option<crate::LegTime>> {
        if self.beyond(maze) {
            return self.beyond.estimate_range(maze, pairs, speed_bound);
        }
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

impl LearnedGenerator {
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
