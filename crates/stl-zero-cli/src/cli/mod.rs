//! Subcommands of the `stl-zero` command line.

pub mod dataset;
pub mod plan;
pub mod progress;
pub mod scale;
pub mod simulate;
pub mod suite;
#[cfg(feature = "learned")]
pub mod train;
