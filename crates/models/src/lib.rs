//! # drivelab-models
//!
//! Physics of the powertrain components, one module each. Every component comes as a pair:
//! `XxxParams` — plain data read from a vehicle file (serde, the unit in every key name) — and
//! `Xxx`, the runtime model built from it by `XxxParams::build`, which validates once so that
//! the model's invariants (monotonic axes, positive inertias, efficiencies in (0, 1]) hold by
//! construction.
//!
//! **Key design decision:** components know nothing of the bus, the solver or each other. They
//! turn commands and the speeds the driveline hands back into torques, capacities and rates;
//! the assembler in `drivelab-sim` wires them to the bus and to the driveline solver. That keeps
//! each model testable on its own and free to be placed in any driveline topology.

pub mod automatic_gearbox;
pub mod auxiliaries;
pub mod battery;
pub mod brakes;
pub mod chassis;
pub mod clutch;
pub mod cross_wind;
pub mod drive_shaft;
pub mod electric_machine;
pub mod emissions;
pub mod engine;
pub mod final_drive;
pub mod gearbox;
pub mod loss_map;
pub mod params;
pub mod retarder;
pub mod torque_converter;
pub mod tyre;
pub mod wheel;
