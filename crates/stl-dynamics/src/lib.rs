//! # stl-dynamics
//!
//! The execution side of stl-zero: motion models the planner is not told about, the tracking
//! controllers that drive them along a nominal trajectory, rollouts with collision checks, and
//! offline trajectory data for learning.
//!
//! - [`DoubleIntegrator`] (exact integration) and [`Unicycle`] behind the [`Dynamics`] trait;
//! - [`PdTracker`] and [`KanayamaTracker`], and [`Vehicle`], which pairs a model with its tracker;
//! - [`follow_polyline`]: a polyline sampled at one point per step with speed limits;
//! - [`TimedTrajectory`]: positions stamped with time, velocity and heading for a robot;
//! - [`generate_dataset`], [`hindsight_samples`] and the binary file format ([`write_dataset`],
//!   [`DatasetReader`]).
//!
//! ```
//! use stl_dynamics::{DynamicsKind, SpeedProfile, Vehicle, follow_polyline};
//! use stl_maze::Maze;
//! let maze = Maze::from_text("...\n.#.\n...", 12.0).unwrap();
//! let reference = follow_polyline(&[[6.0, 6.0], [30.0, 6.0], [30.0, 30.0]], &SpeedProfile::default());
//! for kind in DynamicsKind::ALL {
//!     let run = Vehicle::new(kind).execute(&reference, Some(&maze)).unwrap();
//!     assert!(run.collision.is_none());
//! }
//! ```

#![warn(missing_docs)]

mod data;
mod error;
mod format;
mod model;
mod reference;
mod rollout;
mod timed;
mod track;

pub use data::{
    Dataset, DatasetConfig, TimeSample, Trajectory, dataset_map, generate_dataset,
    hindsight_samples,
};
pub use error::DynamicsError;
pub use format::{DatasetReader, FORMAT_VERSION, MAGIC, Record, read_dataset, write_dataset};
pub use model::{DoubleIntegrator, Dynamics, Unicycle, wrap_angle};
pub use reference::{
    SpeedProfile, follow_polyline, follow_polyline_from, longest_step, point_at_step,
};
pub use rollout::{Collision, DynamicsKind, Rollout, Vehicle, rollout};
pub use timed::{TimedSample, TimedTrajectory};
pub use track::{KanayamaTracker, PdTracker, Tracker, initial_heading};
