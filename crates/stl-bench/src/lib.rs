//! # stl-bench
//!
//! The stl-zero benchmark: a seeded suite of planning tasks on generated maps whose time
//! windows come from an executed demonstration, so that every task is feasible by
//! construction ([`suite`]), and the harness that plans each task once, executes the plan under
//! each motion model and summarises the paper's Table I columns ([`harness`]); and the
//! scaling series (planning time against map size and disjunctions, robustness cost against
//! signal length and window, with peak memory, as tables and SVG plots: [`scale`]).
//!
//! ```
//! use stl_bench::harness::run_suite;
//! use stl_bench::suite::generate_suite;
//! use stl_dynamics::DynamicsKind;
//! use stl_maze::MapPreset;
//! use stl_plan::{PlannerBuilder, SelectorKind, SimulateOptions};
//! let suite = generate_suite(MapPreset::U5, 9, 7);
//! let rows = run_suite(&suite, &PlannerBuilder::new(), "plain", SelectorKind::Heuristic,
//!     &[DynamicsKind::DoubleIntegrator], 1, None, &SimulateOptions::default(), &|| {});
//! let (row, results) = &rows[0];
//! assert_eq!((row.tasks, results.len()), (9, 9));
//! assert!(row.success_rate > 50.0);
//! ```

#![warn(missing_docs)]

pub mod harness;
pub mod scale;
pub mod suite;
pub mod team;
