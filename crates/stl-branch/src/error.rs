//! The error type of `stl-branch`.

use thiserror::Error;

/// Every error that `stl-branch` reports.
#[derive(Clone, Debug, PartialEq, Error)]
pub enum BranchError {
    /// The DNF would have more branches than the caller allows.
    #[error("the DNF has {count} branches, more than the limit of {limit}")]
    TooManyBranches {
        /// Branches the DNF would have (saturating at `u64::MAX`).
        count: u64,
        /// The caller's limit.
        limit: usize,
    },
    /// A region the formula names that the map does not have.
    #[error("the formula names region `{0}`, which the map does not have")]
    UnknownRegion(String),
    /// Every branch needs a region that is unreachable from the start.
    #[error("infeasible: every branch needs an unreachable region ({})", reasons.join("; "))]
    Infeasible {
        /// One reason per branch.
        reasons: Vec<String>,
    },
    /// A sub-formula outside the sub-task shapes that decomposition understands.
    #[error("cannot decompose `{formula}`: {reason}")]
    UnsupportedShape {
        /// The offending sub-formula, as text.
        formula: String,
        /// What shape was expected.
        reason: String,
    },
    /// A score weight that the lazy ranking's bounds cannot use.
    #[error("the weight {name} = {value} must be finite and non-negative for lazy ranking")]
    BadWeight {
        /// The weight's field name in `HeuristicWeights`.
        name: String,
        /// Its value.
        value: f64,
    },
    /// The lazy ranking's search outgrew its node limit (many branches tied with each other).
    #[error("lazy ranking gave up after {nodes} search nodes (too many tied branches)")]
    RankingTooHard {
        /// The node limit reached.
        nodes: usize,
    },
    /// No branches to choose from.
    #[error("no branches to rank")]
    NoBranches,
}
