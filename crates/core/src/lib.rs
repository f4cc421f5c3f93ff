//! # drivelab-core
//!
//! The sans-I/O heart of drivelab: typed units, mechanical ports, the signal registry and
//! bus, the rotating-body driveline solver, first-order lags and RK4, and validated look-up
//! tables.
//!
//! **Key design decision:** nothing in this crate reads a file, the clock, the network or the
//! environment. Every function is deterministic: the same inputs give bit-identical outputs,
//! which is what lets one core serve batch runs, real time, FMUs and Python alike.

pub mod component;
pub mod controller;
pub mod driveline;
pub mod drivetrain;
pub mod emission;
pub mod error;
pub mod lag;
pub mod plant;
pub mod port;
pub mod signal;
pub mod table;
pub mod trace;
pub mod units;

pub use error::CoreError;
