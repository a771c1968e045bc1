//! The learned time predictor (the paper's Sec. V-B).

pub mod loss;
pub mod model;
pub mod record;
pub mod train;
