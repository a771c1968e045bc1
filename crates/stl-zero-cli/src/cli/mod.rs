//! Subcommands of the `stl-zero` command line.

pub mod dataset;
pub mod map;
pub mod plan;
pub mod progress;
pub mod replay;
pub mod scale;
pub mod settings;
pub mod simulate;
pub mod suite;
pub mod team;
pub mod team_bench;
#[cfg(feature = "learned")]
pub mod train;
pub mod values;
