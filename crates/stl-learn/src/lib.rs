//! # stl-learn
//!
//! The learned parts of stl-zero, in burn 0.22: the time predictor of the paper's Sec. V-B
//! ([`time`]). The backend is chosen at run time ([`device`]): `flex` (burn-flex, the default
//! feature) or `ndarray` (burn-ndarray, feature `ndarray`).

#![warn(missing_docs)]

mod device;
mod error;
pub mod time;

pub use burn::prelude::Device;
pub use device::{available_devices, device};
pub use error::LearnError;
pub use time::model::{MapQueries, TimeBatch, TimePredictor, TimePredictorConfig, sample_at};
pub use time::record::{ModelCard, load_time_model, save_time_model};
pub use time::train::{
    Metrics, TimeModel, TrainConfig, TrainProgress, TrainReport, metrics, train_time_predictor,
};
