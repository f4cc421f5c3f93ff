//! Studies: many runs of one [`crate::RunRequest`] with values changed — a sweep over a
//! sampled plan, the identification of parameters from a measured trace, and the search for
//! the parameters or input trajectories that optimise a metric.

pub mod identify;
pub mod optimize;
pub mod sweep;
