//! # stl-learn
//!
//! The learned parts of stl-zero, in burn 0.22: the time predictor of the paper's Sec. V-B
//! ([`time`]) and the map-conditioned autoregressive Transformer trajectory generator of its
//! Sec. V-C ([`generator`]). The backend is chosen at run time ([`device`]): `flex` (burn-flex, the default
//! feature) or `ndarray` (burn-ndarray, feature `ndarray`).

#![warn(missing_docs)]

mod device;
mod error;
pub mod generator;
mod records;
pub mod time;

pub use burn::prelude::Device;
pub use device::{available_devices, device};
pub use error::LearnError;
pub use generator::infer::{
    CHAINED_HISTORY_TOKENS, CHAINED_LOOKAHEAD_LEGS, DEFAULT_LEG_NOISE, DEFAULT_SAMPLING_NOISE,
    GeneratorModel, LegwiseOptions, RolloutMode, RolloutOptions,
};
pub use generator::model::{GeneratorConfig, TrajectoryTransformer};
pub use generator::record::{
    GENERATOR_KIND, GeneratorCard, load_generator, load_generator_bytes, save_generator,
};
pub use generator::stop::{Stop, TokenAllowance};
pub use generator::task::{GenTask, HindsightConfig, hindsight_task};
pub use generator::train::{
    GenMetrics, GenProgress, GenSample, GenTrainConfig, GenTrainReport, arrival_errors, evaluate,
    hindsight_samples_for, rollouts, rollouts_with, score, train_generator, validation_samples,
};
pub use time::model::{MapQueries, TimeBatch, TimePredictor, TimePredictorConfig, sample_at};
pub use time::record::{ModelCard, load_time_model, load_time_model_bytes, save_time_model};
pub use time::train::{
    Metrics, QuantileCoverage, TimeModel, TrainConfig, TrainProgress, TrainReport, fit_calibration,
    metrics, model_metrics, quantile_coverage, size_band, train_time_predictor,
};
