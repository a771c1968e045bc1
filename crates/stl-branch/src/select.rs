//! Ranking branches: the heuristic selector and the seeded random baseline.

use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use stl_maze::{Maze, Reachability};

use stl_core::Formula;

use crate::dnf::Branch;
use crate::error::BranchError;
use crate::lazy::{LazyStats, rank_lazily, sample_branches, score_key};
use crate::score::{BranchScore, HeuristicWeights, score_branch};

/// A branch with its score and its index in the DNF.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RankedBranch {
    /// Index in the DNF's branch list.
    pub index: usize,
    /// The branch.
    pub branch: Branch,
    /// Its score terms.
    pub score: BranchScore,
}

/// Branches in the order a planner should try them, and the ones ruled out.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Ranking {
    /// Candidates, best first.
    pub order: Vec<RankedBranch>,
    /// Branches ruled out, with the reason (a lazy ranking lists none: it never builds them).
    pub ruled_out: Vec<(RankedBranch, RuleOut)>,
    /// For a ranking made without building the DNF ([`rank_lazily`](crate::rank_lazily)):
    /// the size of the DNF and of the search; `None` for a full enumeration.
    #[serde(default)]
    pub lazy: Option<LazyStats>,
}

/// Why a selector ruled a branch out before any planning.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize, thiserror::Error)]
#[serde(rename_all = "snake_case")]
pub enum RuleOut {
    /// The branch needs regions that the BFS from the start never reaches.
    #[error("unreachable: {}", regions.join(", "))]
    Unreachable {
        /// The unreachable regions, as the score lists them.
        regions: Vec<String>,
    },
}

impl Ranking {
    /// The best candidate.
    pub fn best(&self) -> Option<&RankedBranch> {
        self.order.first()
    }

    /// A text explanation: one line per branch with its score terms.
    pub fn explain(&self) -> String {
        let mut s = String::new();
        for (k, r) in self.order.iter().enumerate() {
            s.push_str(&format!("#{} {}\n", k + 1, describe(r)));
        }
        for (r, why) in &self.ruled_out {
            s.push_str(&format!("ruled out ({why}): {}\n", describe(r)));
        }
        if let Some(l) = &self.lazy {
            s.push_str(&format!(
                "ranked lazily: the best {} of {} branches (before de-duplication), {} search nodes\n",
                self.order.len(),
                l.product,
                l.nodes
            ));
        }
        s
    }
}

fn describe(r: &RankedBranch) -> String {
    let sc = &r.score;
    format!(
        "S = {:.3} (C_op {:.1} [F{} G{} U{} R{}], C_map {:.1}, C_slack {:.3}){}: {}",
        sc.score,
        sc.c_op,
        sc.counts.eventually,
        sc.counts.always,
        sc.counts.until,
        sc.counts.release,
        sc.c_map,
        sc.c_slack,
        if r.branch.exact {
            ""
        } else {
            " [strengthened]"
        },
        r.branch.formula
    )
}

/// What a selector sees: the map and the one BFS from the start, shared by every branch.
#[derive(Clone, Copy, Debug)]
pub struct SelectionContext<'a> {
    /// The map.
    pub maze: &'a Maze,
    /// BFS from the start cell.
    pub reach: &'a Reachability,
}

/// The planner's branch-selection seam: orders the DNF's branches.
pub trait BranchSelector {
    /// Ranks `branches`; an error when none can be used.
    fn rank(&self, branches: &[Branch], ctx: SelectionContext<'_>) -> Result<Ranking, BranchError>;

    /// Ranks the branches of `formula` without building its DNF, keeping at most `limit`; for
    /// DNFs too large to enumerate. `None` when the selector cannot (the default).
    fn rank_lazily(
        &self,
        formula: &Formula,
        limit: usize,
        ctx: SelectionContext<'_>,
    ) -> Option<Result<Ranking, BranchError>> {
        let _ = (formula, limit, ctx);
        None
    }

    /// A short name for logs and tables.
    fn name(&self) -> &'static str;
}

fn scored(
    branches: &[Branch],
    ctx: SelectionContext<'_>,
    w: &HeuristicWeights,
) -> Result<Vec<RankedBranch>, BranchError> {
    if branches.is_empty() {
        return Err(BranchError::NoBranches);
    }
    branches
        .iter()
        .enumerate()
        .map(|(index, b)| {
            Ok(RankedBranch {
                index,
                branch: b.clone(),
                score: score_branch(&b.formula, ctx.maze, ctx.reach, w)?,
            })
        })
        .collect()
}

/// The paper's heuristic: branches needing an unreachable region are ruled out, the rest are
/// ordered by `S`, lowest first (scores within [`SCORE_RESOLUTION`](crate::SCORE_RESOLUTION) of each other are ties;
/// ties keep DNF order). DNFs too large to build are ranked lazily, best first
/// ([`rank_lazily`](crate::rank_lazily)), with the same order.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct HeuristicSelector {
    /// Score weights.
    pub weights: HeuristicWeights,
}

impl BranchSelector for HeuristicSelector {
    fn rank(&self, branches: &[Branch], ctx: SelectionContext<'_>) -> Result<Ranking, BranchError> {
        let all = scored(branches, ctx, &self.weights)?;
        let (mut order, out): (Vec<_>, Vec<_>) = all.into_iter().partition(|r| r.score.feasible());
        let ruled_out: Vec<(RankedBranch, RuleOut)> = out
            .into_iter()
            .map(|r| {
                let why = RuleOut::Unreachable {
                    regions: r
                        .score
                        .unreachable()
                        .into_iter()
                        .map(String::from)
                        .collect(),
                };
                (r, why)
            })
            .collect();
        if order.is_empty() {
            return Err(BranchError::Infeasible {
                reasons: ruled_out
                    .iter()
                    .map(|(r, why)| format!("branch {} {why}", r.index + 1))
                    .collect(),
            });
        }
        order.sort_by_key(|r| (score_key(r.score.score), r.index));
        Ok(Ranking {
            order,
            ruled_out,
            lazy: None,
        })
    }

    fn rank_lazily(
        &self,
        formula: &Formula,
        limit: usize,
        ctx: SelectionContext<'_>,
    ) -> Option<Result<Ranking, BranchError>> {
        Some(rank_lazily(formula, limit, ctx, &self.weights))
    }

    fn name(&self) -> &'static str {
        "heuristic"
    }
}

/// The baseline: an unguided, seeded random order of all branches (reachable or not), as prior
/// zero-shot pipelines resolve disjunctions; for a DNF too large to build, distinct branches
/// drawn uniformly from its product.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct RandomSelector {
    /// Seed of the shuffle.
    pub seed: u64,
}

impl BranchSelector for RandomSelector {
    fn rank(&self, branches: &[Branch], ctx: SelectionContext<'_>) -> Result<Ranking, BranchError> {
        let mut order = scored(branches, ctx, &HeuristicWeights::default())?;
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        order.shuffle(&mut rng);
        Ok(Ranking {
            order,
            ruled_out: Vec::new(),
            lazy: None,
        })
    }

    fn rank_lazily(
        &self,
        formula: &Formula,
        limit: usize,
        ctx: SelectionContext<'_>,
    ) -> Option<Result<Ranking, BranchError>> {
        Some(sample_branches(formula, limit, ctx, self.seed))
    }

    fn name(&self) -> &'static str {
        "random"
    }
}
