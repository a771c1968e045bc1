//! # stl-branch
//!
//! From an STL formula to something a planner can schedule:
//! 1. [`dnf`]: the paper's rewrite rules turn a PNF formula into disjunction-free branches,
//!    each marked exact or strengthened;
//! 2. [`HeuristicSelector`]: ranks branches by `S = a C_op + b C_map - g C_slack` on a map, with
//!    one BFS shared by all branches ([`RandomSelector`] is the unguided baseline);
//! 3. [`decompose`]: turns a branch into timed sub-tasks (reach, stay, reach-then-stay, avoid,
//!    until, sequences).
//!
//! ```
//! use stl_branch::{BranchSelector, HeuristicSelector, SelectionContext, decompose, dnf};
//! use stl_core::parse;
//! use stl_maze::{Cell, Maze};
//!
//! let maze = Maze::from_text("A.#..\n..#.B\n.....", 12.0).unwrap();
//! let reach = maze.bfs(Cell::new(0, 1)).unwrap();
//! let phi = parse("F[0,20] (in(A) | in(B))").unwrap();
//! let branches = dnf(&phi, 64).unwrap();
//! let ranking = HeuristicSelector::default()
//!     .rank(&branches.branches, SelectionContext { maze: &maze, reach: &reach })
//!     .unwrap();
//! // A is one step away, B six: A wins.
//! assert_eq!(ranking.best().unwrap().branch.formula.to_string(), "F[0,20] in(A)");
//! let tasks = decompose(&ranking.best().unwrap().branch.formula).unwrap();
//! assert_eq!(tasks.tasks[0].region, "A");
//! ```

#![warn(missing_docs)]

mod decompose;
mod dnf;
mod error;
mod lazy;
mod score;
mod select;

pub use decompose::{
    After, Decomposition, Pattern, PatternKind, SubTask, SubTaskKind, decompose, plannable,
};
pub use dnf::{Branch, Dnf, branch_count, conjuncts, dnf, flatten};
pub use error::BranchError;
pub use lazy::{
    BestBranches, LazyStats, MAX_FACTOR_BRANCHES, MAX_SEARCH_NODES, SCORE_RESOLUTION, rank_lazily,
    sample_branches,
};
pub use score::{BranchScore, HeuristicWeights, required_regions, score_branch, time_gaps};
pub use select::{
    BranchSelector, HeuristicSelector, RandomSelector, RankedBranch, Ranking, RuleOut,
    SelectionContext,
};
