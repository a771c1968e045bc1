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
    crate::records::write_record(&model.net, card, stem)
}

/// Loads a record; with `expected`, its configuration must match.
pub fn load_time_model(
    stem: &Path,
    expected: Option<&TimePredictorConfig>,
    device: &Device,
) -> Result<(TimeModel, ModelCard), LearnError> {
    let (text, bytes, name) = crate::records::read_record(stem)?;
    load_time_model_bytes(&text, bytes, expected, device, &name)
}

/// Loads a record from its card's text and the weights' bytes (e.g. embedded in a binary);
/// `name` names it in errors.
pub fn load_time_model_bytes(
    card_text: &str,
    weights: Vec<u8>,
    expected: Option<&TimePredictorConfig>,
    device: &Device,
    name: &str,
) -> Result<(TimeModel, ModelCard), LearnError> {
    let card: ModelCard = crate::records::parse_card(card_text, name)?;
    crate::records::check_kind_and_config(
        &card.kind,
        "time_predictor",
        &card.config,
        expected,
        name,
    )?;
    let net = crate::records::load_weights(card.config.init(device), weights, name)?;
    Ok((
        TimeModel {
            net,
            config: card.config.clone(),
        },
        card,
    ))
}
