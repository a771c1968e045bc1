//! What the time predictor's and the generator's records share: reading a JSON card, checking
//! its kind and configuration, and turning burnpack bytes into a module's weights.

use burn::module::Module;
use burn::prelude::*;
use serde::de::DeserializeOwned;

use crate::error::LearnError;

/// A [`LearnError::Record`] for `path`.
pub(crate) fn record_error(path: &str, reason: impl ToString) -> LearnError {
    LearnError::Record {
        path: path.to_string(),
        reason: reason.to_string(),
    }
}

/// Parses a model card; `name` names the record in errors.
pub(crate) fn parse_card<C: DeserializeOwned>(text: &str, name: &str) -> Result<C, LearnError> {
    serde_json::from_str(text).map_err(|e| record_error(name, format!("bad model card: {e}")))
}

/// Checks a card's `kind` against `want` and its configuration against `expected`.
pub(crate) fn check_kind_and_config<T: PartialEq + std::fmt::Debug>(
    kind: &str,
    want: &str,
    config: &T,
    expected: Option<&T>,
    name: &str,
) -> Result<(), LearnError> {
    if kind != want {
        return Err(LearnError::ConfigMismatch {
            path: name.to_string(),
            reason: format!("a `{kind}` record, not a `{want}`"),
        });
    }
    if let Some(e) = expected
        && e != config
    {
        return Err(LearnError::ConfigMismatch {
            path: name.to_string(),
            reason: format!("expected {e:?}, found {config:?}"),
        });
    }
    Ok(())
}

/// Loads burnpack `weights` into `module` (fresh weights of the card's configuration).
pub(crate) fn load_weights<M: Module>(
    module: M,
    weights: Vec<u8>,
    name: &str,
) -> Result<M, LearnError> {
    let record =
        burn::store::ModuleRecord::from_bytes(burn::tensor::Bytes::from_bytes_vec(weights))
            .map_err(|e| record_error(name, e))?;
    module
        .try_load_record(record)
        .map_err(|e| record_error(name, e))
}

/// Reads a record's card text and weight bytes from `STEM.json` and `STEM.bpk`.
pub(crate) fn read_record(stem: &std::path::Path) -> Result<(String, Vec<u8>, String), LearnError> {
    let (weights, json) = crate::time::record::record_paths(stem);
    let name = json.display().to_string();
    let text = std::fs::read_to_string(&json).map_err(|e| record_error(&name, e))?;
    let bytes = std::fs::read(&weights).map_err(|e| {
        let reason = if e.kind() == std::io::ErrorKind::NotFound {
            "missing".to_string()
        } else {
            e.to_string()
        };
        record_error(&weights.display().to_string(), reason)
    })?;
    Ok((text, bytes, name))
}

/// Writes `net`'s weights to `STEM.bpk` and `card` to `STEM.json`.
pub(crate) fn write_record<M: Module, C: serde::Serialize>(
    net: &M,
    card: &C,
    stem: &std::path::Path,
) -> Result<(), LearnError> {
    let (weights, json) = crate::time::record::record_paths(stem);
    net.clone()
        .save_file(&weights)
        .map_err(|e| record_error(&weights.display().to_string(), e))?;
    std::fs::write(&json, serde_json::to_string_pretty(card)?)?;
    Ok(())
}

/// The value of a one-element tensor (NaN when it has none).
pub(crate) fn scalar(t: Tensor<1>) -> f64 {
    f64::from(
        t.into_data()
            .try_to_vec::<f32>()
            .unwrap_or_default()
            .first()
            .copied()
            .unwrap_or(f32::NAN),
    )
}
