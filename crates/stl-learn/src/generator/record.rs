//! Saving and loading a trained generator: burnpack weights (`STEM.bpk`) and a JSON card
//! (`STEM.json`) with its configuration, checked on load.

use std::path::Path;

use burn::prelude::*;
use serde::{Deserialize, Serialize};

use super::infer::GeneratorModel;
use super::model::GeneratorConfig;
use super::train::{GenTrainConfig, GenTrainReport};
use crate::error::LearnError;

/// The `kind` of a generator card.
pub const GENERATOR_KIND: &str = "trajectory_generator";

/// The JSON side file of a generator record.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GeneratorCard {
    /// What this is: [`GENERATOR_KIND`].
    pub kind: String,
    /// The architecture.
    pub config: GeneratorConfig,
    /// How it was trained.
    pub training: Option<GenTrainConfig>,
    /// Its training report.
    pub report: Option<GenTrainReport>,
    /// The command that made it.
    pub command: Option<String>,
}

/// Writes the weights and the card.
pub fn save_generator(
    model: &GeneratorModel,
    card: &GeneratorCard,
    stem: &Path,
) -> Result<(), LearnError> {
    crate::records::write_record(&model.net, card, stem)
}

/// Checks a card's kind and (with `expected`) its configuration; `path` names it in errors.
pub fn check_card(
    card: &GeneratorCard,
    expected: Option<&GeneratorConfig>,
    path: &str,
) -> Result<(), LearnError> {
    crate::records::check_kind_and_config(&card.kind, GENERATOR_KIND, &card.config, expected, path)
}

/// Loads a record from files; with `expected`, its configuration must match.
pub fn load_generator(
    stem: &Path,
    expected: Option<&GeneratorConfig>,
    device: &Device,
) -> Result<(GeneratorModel, GeneratorCard), LearnError> {
    let (text, bytes, name) = crate::records::read_record(stem)?;
    load_generator_bytes(&text, bytes, expected, device, &name)
}

/// Loads a record from its card's text and the weights' bytes (e.g. embedded in a binary);
/// `name` names it in errors.
pub fn load_generator_bytes(
    card_text: &str,
    weights: Vec<u8>,
    expected: Option<&GeneratorConfig>,
    device: &Device,
    name: &str,
) -> Result<(GeneratorModel, GeneratorCard), LearnError> {
    let card: GeneratorCard = crate::records::parse_card(card_text, name)?;
    check_card(&card, expected, name)?;
    card.config
        .validate()
        .map_err(|e| crate::records::record_error(name, e))?;
    let net = crate::records::load_weights(card.config.init(device), weights, name)?;
    Ok((
        GeneratorModel {
            net,
            config: card.config.clone(),
        },
        card,
    ))
}
