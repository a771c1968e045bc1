//! # stl-zero
//!
//! Zero-shot Signal Temporal Logic planning on variable maps. This crate is the facade: it
//! re-exports the lower crates and hosts the `stl-zero` command line.

#![warn(missing_docs)]

mod error;
mod signal_csv;

pub use error::ZeroError;
pub use signal_csv::read_signal_csv;
pub use stl_core as core;
