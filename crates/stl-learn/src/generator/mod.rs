//! The map-conditioned autoregressive Transformer trajectory generator (the paper's Sec. V-C):
//! tasks as timed sub-tasks ([`task`]), host-side token features ([`features`]), the model
//! ([`model`]), its context pass and generation step in plain loops ([`decode`]), cached
//! generation ([`infer`]), training with scheduled sampling ([`train`]) and records
//! ([`record`]).

pub mod decode;
pub mod features;
pub mod infer;
pub mod model;
pub mod record;
pub mod stop;
pub mod task;
pub mod train;

pub use task::{GenSubTask, GenSubTaskKind, GenTask};
