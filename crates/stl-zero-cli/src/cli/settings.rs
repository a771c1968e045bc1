//! The settings file of `--config`: a pipeline's planner and generator settings as JSON, the
//! file's fields laid over the pipeline's own (`stl-zero config` prints them whole).

use std::path::Path;

use serde::{Deserialize, Serialize};
use serde_json::Value;
use stl_plan::{LearnedGeneratorConfig, Pipeline, PlannerConfig, SelectorKind};

use super::values::PipelineArg;
use crate::error::CliError;
use crate::files::read_json;

/// Everything a pipeline is set with besides its models: what `--config FILE` changes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Settings {
    /// The planner's settings ([`PlannerConfig`]).
    pub planner: PlannerConfig,
    /// The Transformer's settings ([`LearnedGeneratorConfig`]); absent for the plain pipeline.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub generator: Option<LearnedGeneratorConfig>,
    /// Candidates per leg of the leg-wise Transformer behind the Transformer-alone pipelines'
    /// whole-trajectory one (0: none); absent for the others.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub legwise_fallback: Option<usize>,
    /// The branch selector (`plan` and `simulate`; `bench` has `--selector`).
    pub selector: SelectorKind,
    /// Seed of the random selector.
    pub selector_seed: u64,
}

impl Settings {
    /// `pipeline`'s settings, its planner's being `planner`.
    pub fn of_pipeline(pipeline: Pipeline, planner: &PlannerConfig) -> Self {
        let own = pipeline.settings();
        Settings {
            planner: planner.clone(),
            generator: own.generator,
            legwise_fallback: own.legwise_fallback,
            selector: SelectorKind::default(),
            selector_seed: 0,
        }
    }

    /// These settings with those of the JSON file at `path` laid over them ([`lay_over`]), an
    /// error naming the file when it does not parse, names a setting there is none of, or
    /// sets one to what it cannot be.
    pub fn with_file(self, pipeline: Pipeline, path: &Path) -> Result<Self, CliError> {
        let over: Value = read_json(path)?;
        let bad = |problem: String| CliError::Settings {
            file: path.to_path_buf(),
            problem,
        };
        for (section, present) in [
            ("generator", self.generator.is_some()),
            ("legwise_fallback", self.legwise_fallback.is_some()),
        ] {
            if !present && over.get(section).is_some() {
                return Err(bad(format!("the {pipeline} pipeline has no `{section}`")));
            }
        }
        let mut merged = serde_json::to_value(&self).map_err(|e| bad(e.to_string()))?;
        lay_over(&mut merged, over);
        let settings: Settings = serde_json::from_value(merged).map_err(|e| bad(e.to_string()))?;
        settings
            .planner
            .validate()
            .map_err(|e| bad(format!("planner.{e}")))?;
        if let Some(g) = &settings.generator {
            g.validate().map_err(|e| bad(format!("generator.{e}")))?;
        }
        Ok(settings)
    }
}

/// Arguments of `stl-zero config`.
#[derive(clap::Args)]
pub struct ConfigArgs {
    /// The pipeline whose settings to print.
    #[arg(long, value_enum, default_value_t = PipelineArg::default())]
    pipeline: PipelineArg,
}

/// `stl-zero config`: prints the pipeline's whole settings file, the starting point of a
/// `--config` file (which needs only the settings it changes).
pub fn run(args: ConfigArgs) -> Result<(), CliError> {
    let pipeline = args.pipeline.into();
    let builder = stl_plan::PlannerBuilder::pipeline(pipeline)?;
    let settings = Settings::of_pipeline(pipeline, builder.planner_config());
    println!("{}", serde_json::to_string_pretty(&settings)?);
    Ok(())
}

/// `over` laid over `base`: an object's fields one by one, into the base's object of the same
/// name; anything else, and an object that names another variant of an enum (one field,
/// another name than the base's one field), replaces what the base has.
///
/// ```ignore
/// let mut base = json!({"a": 1, "rollout": {"whole": {"noise": 0.05, "eager": true}}});
/// lay_over(&mut base, json!({"rollout": {"whole": {"noise": 0.1}}}));
/// assert_eq!(base, json!({"a": 1, "rollout": {"whole": {"noise": 0.1, "eager": true}}}));
/// ```
pub fn lay_over(base: &mut Value, over: Value) {
    match (base, over) {
        (Value::Object(b), Value::Object(o)) => {
            let other_variant = b.len() == 1 && o.len() == 1 && b.keys().ne(o.keys());
            if other_variant {
                *b = o;
                return;
            }
            for (key, value) in o {
                match b.get_mut(&key) {
                    Some(slot) => lay_over(slot, value),
                    None => {
                        b.insert(key, value);
                    }
                }
            }
        }
        (slot, value) => *slot = value,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn a_file_changes_what_it_names_and_keeps_the_rest() {
        let mut base = json!({"a": 1, "rollout": {"whole": {"noise": 0.05, "eager": true}}});
        lay_over(
            &mut base,
            json!({"rollout": {"whole": {"noise": 0.1}}, "b": [2]}),
        );
        let kept = json!({"a": 1, "rollout": {"whole": {"noise": 0.1, "eager": true}}, "b": [2]});
        assert_eq!(base, kept);
        // Another variant replaces the base's; a value replaces an object.
        lay_over(
            &mut base,
            json!({"rollout": {"legwise": {"retries": 1}}, "a": {"c": 3}}),
        );
        let replaced = json!({"a": {"c": 3}, "rollout": {"legwise": {"retries": 1}}, "b": [2]});
        assert_eq!(base, replaced);
    }

    #[test]
    fn the_default_pipelines_settings_round_trip_through_json() {
        let planner = PlannerConfig::default();
        for pipeline in Pipeline::ALL {
            let settings = Settings::of_pipeline(pipeline, &planner);
            let text = serde_json::to_string(&settings).unwrap();
            let back: Settings = serde_json::from_str(&text).unwrap();
            assert_eq!(back, settings, "{pipeline}");
        }
    }
}
