//! When the learned generator rolls a trajectory out one leg at a time: a setting by name.

use serde::{Deserialize, Serialize};

/// When the learned generator (`LearnedGenerator`, feature `learned`) rolls a whole
/// trajectory out one leg at a time, each leg from a fresh context (`generate_chained` of
/// stl-learn), rather than in one rollout of the whole task.
///
/// ```
/// use stl_plan::Chaining;
/// assert_eq!("long".parse::<Chaining>(), Ok(Chaining::Long));
/// assert_eq!(Chaining::default().to_string(), "never");
/// assert!("sometimes".parse::<Chaining>().is_err());
/// ```
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Chaining {
    /// Never: one rollout of the whole task (which may overrun past its last step).
    #[default]
    Never,
    /// For a long task only: one with more legs than the model is shown at a time (three, the
    /// most its training tasks had) or with a leg split at waypoints; the others as with
    /// [`Chaining::Never`].
    Long,
    /// Always.
    Always,
}

impl Chaining {
    /// Every setting.
    pub const ALL: [Chaining; 3] = [Chaining::Never, Chaining::Long, Chaining::Always];

    /// Its name: `never`, `long` or `always`.
    pub fn name(self) -> &'static str {
        match self {
            Chaining::Never => "never",
            Chaining::Long => "long",
            Chaining::Always => "always",
        }
    }
}

impl std::fmt::Display for Chaining {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Chaining {
    type Err = crate::pipeline::UnknownName;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        crate::pipeline::by_name(Chaining::ALL, Chaining::name, "chaining", s)
    }
}
