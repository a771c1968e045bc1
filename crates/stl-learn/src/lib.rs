//! # stl-learn
//!
//! The learned parts of stl-zero, in burn 0.22: the time predictor and the trajectory
//! Transformer. (Work in progress.)

#![warn(missing_docs)]
