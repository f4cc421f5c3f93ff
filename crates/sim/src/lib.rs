//! # drivelab-sim
//!
//! Builds a vehicle from its parameters, wires its components to the bus and the driveline
//! solver, and runs it through a drive cycle at a fixed step, recording chosen signals.
//!
//! **Key design decision:** the step loop is the one place that knows the step order
//! (ARCHITECTURE.md, "Step order"); components and controllers only see their own inputs.
//! The loop allocates nothing and looks up no string: names are resolved to ids when the
//! vehicle is assembled. A whole simulation is a plain value, so a snapshot is a clone and
//! restoring it continues bit for bit.

pub mod consistency;
pub mod cycle;
pub mod faults;
pub mod following;
pub mod mission;
pub mod plausibility;
pub mod recorder;
pub mod shift_monitor;
pub mod signals;
pub mod simulation;
pub mod vehicle;

pub use cycle::DriveCycle;
pub use simulation::{RunConfig, RunResult, Simulation, Snapshot};
pub use vehicle::{Assembly, FuelParams, Vehicle, VehicleParams};
