//! What happened to each branch the planner tried: typed outcomes, so that callers (the
//! benchmark harness, a user's logs) match on variants rather than on message text.

use serde::Serialize;
use stl_branch::{BranchError, RuleOut};
use stl_core::{Formula, StlError};

use crate::error::{GenerationError, ScheduleError};
use crate::serde_text;

/// One branch the planner tried (or ruled out).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Attempt {
    /// The branch (serialised as its text).
    #[serde(serialize_with = "serde_text::display")]
    pub branch: Formula,
    /// Its index in the DNF.
    pub branch_index: usize,
    /// What became of it.
    pub outcome: AttemptOutcome,
}

/// What became of a branch.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum AttemptOutcome {
    /// A trajectory passed the nominal check; the plan is this branch's.
    Accepted {
        /// The generator whose trajectory the plan is.
        generator: String,
        /// The generators tried on this branch before it, each with why its trajectories were
        /// not accepted (the primary's, when the fallback made the plan): what kept the plan
        /// from the first generator.
        passed_over: Vec<Rejection>,
    },
    /// The selector ruled the branch out before planning.
    RuledOut {
        /// Why.
        reason: RuleOut,
    },
    /// The branch is outside the sub-task shapes that decomposition understands.
    NotDecomposable {
        /// The decomposition's error.
        #[serde(serialize_with = "serde_text::display")]
        error: BranchError,
    },
    /// Every generator failed; one rejection per generator, in the order tried.
    Rejected {
        /// The primary generator's, then the fallback's.
        rejections: Vec<Rejection>,
    },
}

impl AttemptOutcome {
    /// Whether the branch gave the plan.
    pub fn is_accepted(&self) -> bool {
        matches!(self, AttemptOutcome::Accepted { .. })
    }

    /// Whether the selector ruled the branch out (so that no planning time went into it).
    pub fn is_ruled_out(&self) -> bool {
        matches!(self, AttemptOutcome::RuledOut { .. })
    }
}

impl std::fmt::Display for AttemptOutcome {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            AttemptOutcome::Accepted {
                generator,
                passed_over,
            } => {
                write!(f, "ok ({generator}")?;
                for r in passed_over {
                    write!(f, "; after {r}")?;
                }
                f.write_str(")")
            }
            AttemptOutcome::RuledOut { reason } => write!(f, "ruled out: {reason}"),
            AttemptOutcome::NotDecomposable { error } => write!(f, "{error}"),
            AttemptOutcome::Rejected { rejections } => {
                for (k, r) in rejections.iter().enumerate() {
                    if k > 0 {
                        f.write_str("; then ")?;
                    }
                    write!(f, "{r}")?;
                }
                Ok(())
            }
        }
    }
}

/// One generator's failure on a branch: the last repair round's reason.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Rejection {
    /// The generator.
    pub generator: String,
    /// Why its trajectories were not accepted.
    pub reason: RejectReason,
}

impl std::fmt::Display for Rejection {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: {}", self.generator, self.reason)
    }
}

/// Why a generator's trajectories were not accepted.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum RejectReason {
    /// No schedule fits the windows with the travel estimates (and their fallback).
    NoSchedule {
        /// The scheduler's cause.
        cause: ScheduleError,
    },
    /// The generator made no trajectory.
    Generation {
        /// The generator's error.
        error: GenerationError,
    },
    /// The best candidate's nominal trajectory collides; `step` is the first colliding
    /// segment's start.
    Collision {
        /// The step.
        step: usize,
    },
    /// Nominal robustness not above the margin (0 for a lone or fallback generator).
    RobustnessBelowMargin {
        /// The robustness.
        robustness: f64,
        /// The margin it had to exceed.
        margin: f64,
    },
    /// Robustness is fine but a point comes closer to an obstacle than the margin.
    TooCloseToObstacle {
        /// The margin, metres.
        margin: f64,
    },
    /// Robustness and clearance are fine, but shifted in time (by the primary's time margin)
    /// the trajectory no longer meets the formula.
    FailsTimeShift {
        /// Steps shifted: positive later, negative earlier.
        shift: isize,
        /// Robustness of the shifted trajectory.
        robustness: f64,
    },
    /// The formula could not be evaluated on the trajectory.
    Check {
        /// The monitor's error.
        #[serde(serialize_with = "serde_text::display")]
        error: StlError,
    },
}

impl std::fmt::Display for RejectReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RejectReason::NoSchedule { cause } => write!(f, "no schedule: {cause}"),
            RejectReason::Generation { error } => write!(f, "generation failed: {error}"),
            RejectReason::Collision { step } => {
                write!(f, "nominal trajectory collides at step {step}")
            }
            RejectReason::RobustnessBelowMargin { robustness, margin } if *margin <= 0.0 => {
                write!(f, "nominal robustness {robustness:.3} is not positive")
            }
            RejectReason::RobustnessBelowMargin { robustness, margin } => {
                write!(
                    f,
                    "nominal robustness {robustness:.3} is not above {margin}"
                )
            }
            RejectReason::TooCloseToObstacle { margin } => {
                write!(f, "nominal trajectory within {margin} m of an obstacle")
            }
            RejectReason::FailsTimeShift { shift, robustness } => {
                let (n, way) = (
                    shift.unsigned_abs(),
                    if *shift > 0 { "later" } else { "earlier" },
                );
                let steps = if n == 1 { "step" } else { "steps" };
                write!(
                    f,
                    "nominal trajectory {n} {steps} {way} has robustness {robustness:.3}, not positive"
                )
            }
            RejectReason::Check { error } => write!(f, "check failed: {error}"),
        }
    }
}
