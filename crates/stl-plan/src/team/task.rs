//! What a team must do together, beside each robot's own formula: a formula over the team
//! (`in(R)`: some robot is in `R`), handled by assigning its parts to robots, and exclusive
//! regions (never two robots in one at once).

use std::collections::BTreeSet;

use serde::Serialize;
use stl_branch::{conjuncts, dnf, required_regions};
use stl_core::{Atom, Formula, pnf};
use stl_maze::Maze;

use super::plan::{TeamError, TeamMember, TeamPlan, TeamPlanner};

/// Branches of a team formula tried at most.
const MAX_TEAM_BRANCHES: usize = 16;

/// Assignments tried per branch: each reach part to its best robot, then to its second best,
/// and so on.
const ASSIGNMENT_RANKS: usize = 3;

/// What a team must do together.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TeamTask {
    /// A formula over the team, `in(R)` meaning "some robot is in `R`": `F[0,80] in(A)` asks
    /// that some robot visits `A` by step 80, `G[0,200] !in(H)` that none enters `H`. Its
    /// disjunctive normal form is searched branch by branch; in a branch each part whose
    /// regions are all reached (`in`) goes to one robot (the one with the fewest cells to its
    /// regions, fewest parts first), each part that only keeps out (`!in` under `&` and `G`)
    /// goes to every robot.
    pub formula: Option<Formula>,
    /// Regions that hold at most one robot at any step.
    pub exclusive: Vec<String>,
}

/// Why a team task cannot be planned as asked.
#[derive(Debug, thiserror::Error)]
pub enum TeamTaskError {
    /// A region the task names is not on the map.
    #[error("the team task names region {0}, which is not on the map")]
    UnknownRegion(String),
    /// A part of the team formula that is neither all reach nor a keep-out under `&` and `G`
    /// (or that compares signals, which a team has no one value of).
    #[error(
        "the team formula's part `{0}` mixes reaching and keeping out, or is not a region formula; a team part must reach regions only, or keep out of them under & and G only"
    )]
    Unsupported(String),
    /// No branch and assignment gave a plan.
    #[error("no assignment of the team formula gave a team plan: {0}")]
    NoPlan(#[source] TeamError),
    /// The team itself is wrong (empty, starts too close, a bad separation).
    #[error(transparent)]
    Team(TeamError),
}

/// A part of a team formula and the robots it went to.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Assignment {
    /// The part, as text.
    pub part: String,
    /// The robots (team indices) that carry it.
    pub robots: Vec<usize>,
}

/// A team's plan for a [`TeamTask`]: the plan (each robot's formula its own and the parts it
/// carries), the branch of the team formula and who carries what.
#[derive(Clone, Debug)]
pub struct TeamTaskPlan {
    /// The plan; each robot's [`crate::Plan::formula`] is the conjunction it was planned for.
    pub plan: TeamPlan,
    /// The branch of the team formula planned for (`None` without one).
    pub branch: Option<Formula>,
    /// Who carries each part of it.
    pub assignments: Vec<Assignment>,
}

/// How a part of a team formula is carried.
enum Part {
    /// By one robot: it only reaches regions.
    Reach(Formula),
    /// By every robot: it only keeps out of regions, under `&` and `G`.
    KeepOut(Formula),
}

/// Classifies `f`, a conjunct of a branch in positive normal form.
fn classify(f: &Formula) -> Result<Part, TeamTaskError> {
    let (mut positive, mut negative, mut other) = (false, false, false);
    f.visit(&mut |g| match g {
        Formula::Atom(Atom::Region(r)) if r.inside => positive = true,
        Formula::Atom(Atom::Region(_)) => negative = true,
        Formula::Atom(_) => other = true,
        _ => {}
    });
    fn only_and_always(f: &Formula) -> bool {
        match f {
            Formula::Atom(_) | Formula::True => true,
            Formula::And(l, r) => only_and_always(l) && only_and_always(r),
            Formula::Always(_, b) | Formula::AlwaysUnbounded(b) => only_and_always(b),
            _ => false,
        }
    }
    match (positive, negative, other) {
        (true, false, false) => Ok(Part::Reach(f.clone())),
        (false, true, false) if only_and_always(f) => Ok(Part::KeepOut(f.clone())),
        (false, false, false) => Ok(Part::KeepOut(f.clone())),
        _ => Err(TeamTaskError::Unsupported(f.to_string())),
    }
}

/// Cells from each member's start to the nearest of `regions` (`u32::MAX`: none reachable).
fn cells_to(maze: &Maze, members: &[TeamMember], regions: &[String]) -> Vec<u32> {
    members
        .iter()
        .map(|m| {
            let Some(reach) = maze.cell_of(m.start).and_then(|c| maze.bfs(c).ok()) else {
                return u32::MAX;
            };
            regions
                .iter()
                .filter_map(|r| maze.region(r))
                .flat_map(|r| r.rect.cells().collect::<Vec<_>>())
                .filter_map(|c| reach.distance(c))
                .min()
                .unwrap_or(u32::MAX)
        })
        .collect()
}

impl TeamPlanner {
    /// Plans `members` on `maze` for their own formulas and `task`: the team formula's
    /// branches in turn, each with its parts assigned to robots ([`TeamTask::formula`]), the
    /// exclusive regions kept by every robot planned after one inside.
    ///
    /// ```
    /// use stl_maze::Maze;
    /// use stl_plan::{Planner, TeamConfig, TeamMember, TeamPlanner, TeamTask};
    /// let maze = Maze::from_text("A.........B", 12.0).unwrap();
    /// let member = |name: &str, x: f64| TeamMember {
    ///     name: name.into(),
    ///     start: [x, 6.0],
    ///     formula: stl_core::parse("G[0,5] !in(A)").unwrap(),
    /// };
    /// let team = [member("west", 30.0), member("east", 102.0)];
    /// // Some robot visits B by step 60: the one near it does.
    /// let task = TeamTask { formula: Some(stl_core::parse("F[0,60] in(B)").unwrap()), exclusive: vec![] };
    /// let planner = TeamPlanner::new(Planner::plain(), TeamConfig::new(6.0));
    /// let planned = planner.plan_task(&maze, &team, &task).unwrap();
    /// assert_eq!(planned.assignments[0].robots, vec![1]);
    /// ```
    pub fn plan_task(
        &self,
        maze: &Maze,
        members: &[TeamMember],
        task: &TeamTask,
    ) -> Result<TeamTaskPlan, TeamTaskError> {
        for name in &task.exclusive {
            if maze.region(name).is_none() {
                return Err(TeamTaskError::UnknownRegion(name.clone()));
            }
        }
        let exclusive: BTreeSet<String> = task.exclusive.iter().cloned().collect();
        let Some(formula) = &task.formula else {
            let plan = self
                .plan_exclusive(maze, members, &exclusive)
                .map_err(TeamTaskError::Team)?;
            return Ok(TeamTaskPlan {
                plan,
                branch: None,
                assignments: Vec::new(),
            });
        };
        for name in required_regions(formula) {
            if maze.region(&name).is_none() && !name.starts_with('@') {
                return Err(TeamTaskError::UnknownRegion(name));
            }
        }
        let branches = dnf(&pnf(&formula.expand_labels(maze)), MAX_TEAM_BRANCHES)
            .map_err(|_| TeamTaskError::Unsupported(formula.to_string()))?;
        let mut last = None;
        for branch in branches.branches.iter().take(MAX_TEAM_BRANCHES) {
            let parts = conjuncts(&branch.formula)
                .into_iter()
                .map(classify)
                .collect::<Result<Vec<_>, _>>()?;
            for rank in 0..ASSIGNMENT_RANKS.min(members.len()) {
                let (assigned, assignments) = assign(maze, members, &parts, rank);
                match self.plan_exclusive(maze, &assigned, &exclusive) {
                    Ok(plan) => {
                        return Ok(TeamTaskPlan {
                            plan,
                            branch: Some(branch.formula.clone()),
                            assignments,
                        });
                    }
                    Err(e @ (TeamError::Robot { .. } | TeamError::NoOrder { .. })) => {
                        last = Some(e)
                    }
                    Err(e) => return Err(TeamTaskError::Team(e)),
                }
            }
        }
        Err(TeamTaskError::NoPlan(last.unwrap_or(TeamError::Empty)))
    }
}

/// The members with the parts of a branch added to their formulas: each reach part to the
/// robot of rank `rank` by cells to its regions (a robot's parts so far count 20 cells each),
/// each keep-out part to all.
fn assign(
    maze: &Maze,
    members: &[TeamMember],
    parts: &[Part],
    rank: usize,
) -> (Vec<TeamMember>, Vec<Assignment>) {
    let mut out = members.to_vec();
    let mut load = vec![0u32; members.len()];
    let mut assignments = Vec::with_capacity(parts.len());
    for part in parts {
        match part {
            Part::KeepOut(f) => {
                for m in &mut out {
                    m.formula = Formula::and(m.formula.clone(), f.clone());
                }
                assignments.push(Assignment {
                    part: f.to_string(),
                    robots: (0..members.len()).collect(),
                });
            }
            Part::Reach(f) => {
                let cells = cells_to(maze, members, &required_regions(f));
                let mut by_cost: Vec<usize> = (0..members.len()).collect();
                by_cost.sort_by_key(|&i| (cells[i].saturating_add(20 * load[i]), i));
                let robot = by_cost[rank.min(by_cost.len() - 1)];
                load[robot] += 1;
                out[robot].formula = Formula::and(out[robot].formula.clone(), f.clone());
                assignments.push(Assignment {
                    part: f.to_string(),
                    robots: vec![robot],
                });
            }
        }
    }
    (out, assignments)
}
