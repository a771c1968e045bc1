//! # stl-core
//!
//! Signal Temporal Logic for discrete signals: the syntax tree ([`Formula`]), a parser for
//! symbolic and keyword text ([`parse`]), positive normal form ([`pnf`]), and exact robustness and
//! Boolean semantics ([`Monitor`]) with linear-time `F`, `G`, `U` and `R`.
//!
//! It depends on serde and thiserror only, so any robotics crate can use it.
//!
//! ```
//! use stl_core::{Monitor, MonitorOptions, RegionMap, Shape, Signal, parse, pnf};
//!
//! let phi = parse("F[0,4] (in(A) | in(B)) & G[0,4] !in(C)").unwrap();
//! let mut env = RegionMap::default();
//! env.insert("A", Shape::Box { min: [3.0, -1.0], max: [5.0, 1.0] }).unwrap();
//! env.insert("B", Shape::Circle { center: [0.0, 9.0], radius: 1.0 }).unwrap();
//! env.insert("C", Shape::Box { min: [0.0, 3.0], max: [1.0, 4.0] }).unwrap();
//!
//! let path = Signal::from_xy(&[[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [3.0, 0.0], [4.0, 0.0]]).unwrap();
//! let monitor = Monitor::new(&pnf(&phi), &env, MonitorOptions::default()).unwrap();
//! assert_eq!(monitor.robustness(&path).unwrap(), 1.0);
//! ```
//!
//! ## Semantics
//!
//! Robustness follows the paper's Sec. III-A: atoms `mu(x) >= 0`, `min` for `&`, `max` for `|`,
//! negation flips the sign, `F[a,b]`/`G[a,b]` take the max/min over `[t+a, t+b]`, and
//! `l U[a,b] r` at `t` is `max over t' in [t+a,t+b]` of `min(r(t'), min over [t+a,t'] of l)`.
//! [`UntilSemantics::Rtamt`] instead takes `l` over `[t, t')`, as rtamt does. Traces are defined
//! for `t = 0 ..= len - 1 - horizon`; a shorter signal is an error.
//!
//! For monitoring, rtamt's forms are there too, with rtamt's definitions: `once[a,b]` and
//! `historically[a,b]` take the max/min over the steps of `[t-b, t-a]` that exist, `l since[a,b]
//! r` is `r` at some `t'` there with `l` on `(t', t]`, and `G`/`F` without a bound run to the end
//! of the signal. The crate README holds the grammar and the correspondence with rtamt.

#![warn(missing_docs)]

mod error;
mod formula;
mod interval;
mod lexer;
mod monitor;
mod parser;
mod pnf;
mod print;
mod progress;
mod regions;
mod signal;
pub mod window;

#[cfg(feature = "proptest")]
pub mod strategies;

pub use error::{IntervalError, ParseError, StlError};
pub use formula::{
    AbsPredicate, Atom, Cmp, Formula, LABEL_SIGIL, LinearPredicate, OperatorCounts,
    RegionPredicate, Term,
};
pub use interval::Interval;
pub use monitor::{Monitor, MonitorOptions, UntilSemantics, Workspace, robustness, satisfied};
pub use parser::{Bounds, ParseOptions, RESERVED, is_valid_name, parse, parse_with};
pub use pnf::{is_pnf, pnf};
pub use progress::{MAX_PROGRESSION_NODES, progress};
pub use regions::{NoRegions, RegionMap, Regions, Shape};
pub use signal::Signal;
