//! Saving and loading a trained time predictor: a burnpack file of the weights (`.bpk`) and a
//! JSON file of its configuration and training report beside it, checked on load.

use std::path::{Path, PathBuf};

use burn::prelude::*;
use serde::{Deserialize, Serialize};

use super::model::TimePredictorConfig;
use super::train::{TimeModel, TrainConfig, TrainReport};
use crate::error::LearnError;

/// The JSON side file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ModelCard {
    /// What this is.
    pub kind: String,
    /// The architecture.
    pub config: TimePredictorConfig,
    /// How it was trained.
    pub training: Option<TrainConfig>,
    /// Its training report.
    pub report: Option<TrainReport>,
    /// The command that made it.
    pub command: Option<String>,
}

/// The two files of a record named `stem`: weights and card.
pub fn record_paths(stem: &Path) -> (PathBuf, PathBuf) {
    (stem.with_extension("bpk"), stem.with_extension("json"))
}

/// Writes the weights and the card.
pub fn save_time_model(model: &TimeModel, card: &ModelCard, stem: &Path) -> Result<(), LearnError> {
    let (weights, json) = record_paths(stem);
    model
        .net
        .clone()
        .save_file(&weights)
        .map_err(|e| LearnError::Record {
            path: weights.display().to_string(),
            reason: e.to_string(),
        })?;
    std::fs::write(&json, serde_json::to_string_pretty(card)?)?;
    Ok(())
}

/// Loads a record; with `expected`, its configuration must match.
pub fn load_time_model(
    stem: &Path,
    expected: Option<&TimePredictorConfig>,
    device: &Device,
) -> Result<(TimeModel, ModelCard), LearnError> {
    let (weights, json) = record_paths(stem);
    let text = std::fs::read_to_string(&json).map_err(|e| LearnError::Record {
        path: json.display().to_string(),
        reason: e.to_string(),
    })?;
    let card: ModelCard = serde_json::from_str(&text).map_err(|e| LearnError::Record {
        path: json.display().to_string(),
        reason: format!("bad model card: {e}"),
    })?;
    if card.kind != "time_predictor" {
        return Err(LearnError::ConfigMismatch {
            path: json.display().to_string(),
            reason: format!("a `{}` record, not a time predictor", card.kind),
        });
    }
    if let Some(e) = expected
        && e != &card.config
    {
        return Err(LearnError::ConfigMismatch {
            path: json.display().to_string(),
            reason: format!("expected {e:?}, found {:?}", card.config),
        });
    }
    if !weights.exists() {
        return Err(LearnError::Record {
            path: weights.display().to_string(),
            reason: "missing".into(),
        });
    }
    let net = card
        .config
        .init(device)
        .try_load_file(&weights)
        .map_err(|e| LearnError::Record {
            path: weights.display().to_string(),
            reason: e.to_string(),
        })?;
    Ok((
        TimeModel {
            net,
            config: card.config.clone(),
        },
        card,
    ))
}
