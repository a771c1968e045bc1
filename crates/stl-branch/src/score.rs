//! The branch heuristic of the paper's Sec. V-A.

use serde::{Deserialize, Serialize};
use stl_core::{Atom, Formula, OperatorCounts};
use stl_maze::{Maze, Reachability};

use crate::error::BranchError;

/// Weights of `S = alpha C_op + beta C_map - gamma C_slack` and of
/// `C_op = w_F N_F + w_G N_G + w_U N_U + w_R N_R`. Defaults are the paper's; release (which PNF
/// makes of a negated until) is weighted like until.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct HeuristicWeights {
    /// `alpha`, weight of the operator cost.
    pub alpha: f64,
    /// `beta`, weight of the map cost.
    pub beta: f64,
    /// `gamma`, weight of the slack reward.
    pub gamma: f64,
    /// `w_F`.
    pub w_eventually: f64,
    /// `w_G`.
    pub w_always: f64,
    /// `w_U`.
    pub w_until: f64,
    /// `w_R`.
    pub w_release: f64,
}

impl Default for HeuristicWeights {
    fn default() -> Self {
        HeuristicWeights {
            alpha: 0.2,
            beta: 0.2,
            gamma: 0.1,
            w_eventually: 10.0,
            w_always: 20.0,
            w_until: 30.0,
            w_release: 30.0,
        }
    }
}

/// The score of one branch, term by term.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BranchScore {
    /// Temporal operators of the branch.
    pub counts: OperatorCounts,
    /// `C_op`.
    pub c_op: f64,
    /// `C_map = sum of d_M(R)` over the regions the branch requires (`in(R)` atoms).
    pub c_map: f64,
    /// `C_slack = sum of sqrt(delta)` over interval widths and gaps between consecutive
    /// sub-task starts.
    pub c_slack: f64,
    /// `S`; lower is better.
    pub score: f64,
    /// Required regions with their BFS cost; `None` when unreachable.
    pub region_costs: Vec<(String, Option<u32>)>,
}

impl BranchScore {
    /// Whether every required region is reachable.
    pub fn feasible(&self) -> bool {
        self.region_costs.iter().all(|(_, c)| c.is_some())
    }

    /// The required regions that are unreachable.
    pub fn unreachable(&self) -> Vec<&str> {
        self.region_costs
            .iter()
            .filter(|(_, c)| c.is_none())
            .map(|(n, _)| n.as_str())
            .collect()
    }
}

/// The regions a branch requires: those under a positive `in(R)` atom (avoided `out(R)`
/// regions need not be reached), sorted, without repeats.
pub fn required_regions(f: &Formula) -> Vec<String> {
    let mut names = Vec::new();
    f.visit(&mut |g| {
        if let Formula::Atom(Atom::Region(r)) = g
            && r.inside
        {
            names.push(r.region.clone());
        }
    });
    names.sort();
    names.dedup();
    names
}

/// The time gaps `Delta(phi)`: the width `b - a` of every temporal operator, and the positive
/// differences between consecutive absolute start times `a` of the temporal operators (a nested
/// operator starts at its parent's start plus its own `a`).
pub fn time_gaps(f: &Formula) -> Vec<usize> {
    let mut widths = Vec::new();
    let mut starts = Vec::new();
    operator_times(f, 0, &mut widths, &mut starts);
    starts.sort_unstable();
    starts.dedup();
    widths.extend(starts.windows(2).map(|w| w[1] - w[0]));
    widths
}

/// The widths and absolute start times (`offset` plus each enclosing operator's start) of the
/// temporal operators of `f`, in tree order.
pub(crate) fn operator_times(
    f: &Formula,
    offset: usize,
    widths: &mut Vec<usize>,
    starts: &mut Vec<usize>,
) {
    match f {
        Formula::True | Formula::False | Formula::Atom(_) => {}
        // The monitoring forms are never planned: nothing to schedule.
        Formula::Once(..)
        | Formula::Historically(..)
        | Formula::Since(..)
        | Formula::AlwaysUnbounded(_)
        | Formula::EventuallyUnbounded(_) => {}
        Formula::Not(g) => operator_times(g, offset, widths, starts),
        Formula::And(l, r) | Formula::Or(l, r) | Formula::Implies(l, r) => {
            operator_times(l, offset, widths, starts);
            operator_times(r, offset, widths, starts);
        }
        Formula::Eventually(i, g) | Formula::Always(i, g) => {
            widths.push(i.width());
            starts.push(offset + i.start());
            operator_times(g, offset + i.start(), widths, starts);
        }
        Formula::Until(i, l, r) | Formula::Release(i, l, r) => {
            widths.push(i.width());
            starts.push(offset + i.start());
            operator_times(l, offset + i.start(), widths, starts);
            operator_times(r, offset + i.start(), widths, starts);
        }
    }
}

/// Scores one branch against a map and the BFS from the start.
///
/// ```
/// use stl_branch::{HeuristicWeights, score_branch};
/// use stl_maze::{Cell, Maze};
/// let maze = Maze::from_text("A...B", 12.0).unwrap();
/// let reach = maze.bfs(Cell::new(0, 0)).unwrap();
/// let s = score_branch(&stl_core::parse("F[0,9] in(B)").unwrap(), &maze, &reach,
///                      &HeuristicWeights::default()).unwrap();
/// // C_op = 10, C_map = 4, C_slack = sqrt(9) = 3: S = 2 + 0.8 - 0.3.
/// assert!((s.score - 2.5).abs() < 1e-12);
/// ```
pub fn score_branch(
    f: &Formula,
    maze: &Maze,
    reach: &Reachability,
    w: &HeuristicWeights,
) -> Result<BranchScore, BranchError> {
    let counts = f.operator_counts();
    let c_op = w.w_eventually * counts.eventually as f64
        + w.w_always * counts.always as f64
        + w.w_until * counts.until as f64
        + w.w_release * counts.release as f64;
    let mut region_costs = Vec::new();
    for name in required_regions(f) {
        let region = maze
            .region(&name)
            .ok_or_else(|| BranchError::UnknownRegion(name.clone()))?;
        region_costs.push((name, reach.region_cost(region)));
    }
    let c_map = region_costs
        .iter()
        .map(|(_, c)| c.map_or(0.0, f64::from))
        .sum::<f64>();
    let c_slack = time_gaps(f).iter().map(|d| (*d as f64).sqrt()).sum::<f64>();
    let score = w.alpha * c_op + w.beta * c_map - w.gamma * c_slack;
    Ok(BranchScore {
        counts,
        c_op,
        c_map,
        c_slack,
        score,
        region_costs,
    })
}
